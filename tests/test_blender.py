"""Blender 3.4 (headless) imports our glb: bones, vertices, the action, and the same pose."""
from __future__ import annotations

import json
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

from animacy import deform
from animacy.io.gltf import read_gltf, write_glb

pytestmark = pytest.mark.blender

SCRIPT = Path(__file__).with_name("blender_inspect.py")


def blender_inspect(path: Path, frames: list[int]) -> dict:
    blender = shutil.which("blender")
    if blender is None:
        pytest.fail("blender is not installed (Debian package `blender`, 3.4); the Blender integration test cannot run")
    done = subprocess.run(
        [blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(SCRIPT), "--", str(path), *map(str, frames)],
        capture_output=True, text=True, check=False,
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, f"Blender failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    return json.loads(lines[-1][len("RESULT "):])


def test_blender_imports_exported_cesium_man(data_dir, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rig, motions = read_gltf(data_dir / "rigged" / "CesiumMan.glb")
    (clip, motion), = motions.items()
    out = tmp_path / "cesium.glb"
    write_glb(out, rig, {clip: motion})
    frames = [0, motion.num_frames // 2, motion.num_frames - 1]
    seen = blender_inspect(out, frames)

    assert seen["bones"] == [rig.skeleton.num_joints]
    assert sorted(seen["bone_names"]) == sorted(rig.skeleton.names)
    # merge_vertices=False: Blender keeps one vertex per glTF vertex
    assert [m[1:] for m in seen["meshes"]] == [[rig.num_vertices, len(rig.faces)]]
    (action, frame_range), = seen["actions"].items()
    assert action.startswith(clip)
    assert frame_range == [0.0, float(motion.num_frames - 1)]
    assert seen["fps"] == pytest.approx(motion.fps)
    # Blender's armature deformation at those frames equals ours (float32 file, Blender's own skinning)
    ours = deform(rig, motion.world_transforms()[frames])
    size = float(np.linalg.norm(np.ptp(rig.vertices, axis=0)))
    err = np.abs(np.asarray(seen["posed"]) - ours).max() / size
    print(f"Blender vs animacy skinning, frames {frames}: max error {err:.2e} of model size")
    assert err < 1e-4
