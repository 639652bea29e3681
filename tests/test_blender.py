"""Blender 3.4 (headless) reads our glb and the original rigged files the way we do.

Blender's own importer and armature deformation are an implementation of glTF skinning
independent of ours: the deformed vertices it reports must equal :func:`animacy.rig.deform`
on what :func:`animacy.io.gltf.read_gltf` made of the same file.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from animacy import deform
from animacy.eval.blender import BlenderUnavailable, run_blender_script
from animacy.io.gltf import read_gltf, write_glb

pytestmark = pytest.mark.blender

SCRIPT = Path(__file__).with_name("blender_inspect.py")


def blender_inspect(path: Path, times: list[float]) -> dict:
    try:
        return run_blender_script(SCRIPT, path, *map(repr, times))
    except BlenderUnavailable as err:
        pytest.fail(str(err))


def read_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_gltf(path)


def test_blender_imports_exported_cesium_man(data_dir, tmp_path):
    rig, motions = read_quietly(data_dir / "rigged" / "CesiumMan.glb")
    (clip, motion), = motions.items()
    out = tmp_path / "cesium.glb"
    write_glb(out, rig, {clip: motion})
    frames = [0, motion.num_frames // 3, 2 * motion.num_frames // 3, motion.num_frames - 1]
    seen = blender_inspect(out, [f / motion.fps for f in frames])

    assert seen["bones"] == [rig.skeleton.num_joints]
    assert sorted(seen["bone_names"]) == sorted(rig.skeleton.names)
    # merge_vertices=False: Blender keeps one vertex per glTF vertex
    assert [m[1:] for m in seen["meshes"]] == [[rig.num_vertices, len(rig.faces)]]
    (action, frame_range), = seen["actions"].items()
    assert action.startswith(clip)
    assert frame_range == pytest.approx([0.0, motion.duration * seen["fps"]])
    # same order of vertices: compare one to one
    ours = deform(rig, motion.world_transforms()[frames])
    size = float(np.linalg.norm(np.ptp(rig.vertices, axis=0)))
    err = np.abs(np.asarray(seen["posed"]) - ours).max() / size
    print(f"Blender vs animacy skinning of our glb, frames {frames}: max error {err:.2e} of model size")
    assert err < 1e-5


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RobotExpressive.glb", "RiggedSimple.glb", "SimpleSkin.gltf"])
def test_blender_poses_the_original_file_like_our_import(data_dir, name):
    """Blender splits RobotExpressive into objects, so vertices are matched by nearest
    neighbour both ways (the largest distance, i.e. the Hausdorff distance)."""
    path = data_dir / "rigged" / name
    rig, motions = read_quietly(path)
    clip = next(iter(motions))
    motion = motions[clip]
    frames = [0, motion.num_frames // 3, 2 * motion.num_frames // 3, motion.num_frames - 1]
    seen = blender_inspect(path, [f / motion.fps for f in frames])
    assert sum(m[1] for m in seen["meshes"]) == rig.num_vertices
    ours = deform(rig, motion.world_transforms()[frames])
    size = float(np.linalg.norm(np.ptp(rig.vertices, axis=0)))
    for k, frame in enumerate(frames):
        theirs = np.asarray(seen["posed_all"][k])
        distance = max(cKDTree(theirs).query(ours[k])[0].max(), cKDTree(ours[k]).query(theirs)[0].max()) / size
        print(f"{name} {clip} frame {frame}: Blender vs animacy Hausdorff {distance:.2e} of model size")
        assert distance < 1e-5
