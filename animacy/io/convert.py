"""File format conversion behind ``animacy convert``.

============================================  =========================================
from                                          to
============================================  =========================================
character: glb gltf vrm fbx obj ply stl off   glb: the whole character (materials,
                                              textures, skin, clips; :mod:`animacy.io.asset_gltf`)
mesh: obj ply stl off glb gltf                mesh: obj ply stl off
skeleton: RigNet txt, tgf, json, bvh (rest)   skeleton: RigNet txt, tgf, json
RigNet txt with skin weights, plus ``mesh``   skinned glb (through :mod:`animacy.io.gltf`)
bvh                                           bvh (each joint keeps its Euler order)
============================================  =========================================
"""
from __future__ import annotations

import os
from pathlib import Path

from animacy.errors import InputError
from animacy.io import mesh as mesh_io
from animacy.io import skeleton_files

#: Character files ``convert`` writes whole to ``.glb``.
CHARACTER_SUFFIXES = (".glb", ".gltf", ".vrm", ".fbx", ".obj", ".ply", ".stl", ".off")


def convert_file(source: str | os.PathLike, target: str | os.PathLike, mesh: str | os.PathLike | None = None) -> list[str]:
    """Convert ``source`` into ``target``; the suffixes pick the formats.

    Parameters
    ----------
    source, target : str or PathLike
    mesh : str or PathLike, optional
        Mesh whose vertices a RigNet ``source``'s skin lines index; needed (only) to
        write a skinned ``.glb`` from a rig file.

    Returns
    -------
    list of str
        Lines describing what was written (and anything dropped on the way).
    """
    src, dst = Path(source).suffix.lower(), Path(target).suffix.lower()
    if src in CHARACTER_SUFFIXES and dst == ".glb" and mesh is None:
        return _character_to_glb(source, target)
    if src in mesh_io.READ_SUFFIXES and dst in mesh_io.WRITE_SUFFIXES and mesh is None:
        vertices, faces = mesh_io.load_mesh(source)
        mesh_io.save_mesh(target, vertices, faces)
        return [f"wrote {target}: {len(vertices)} vertices, {len(faces)} triangles"]
    if src == ".bvh" and dst == ".bvh":
        from animacy.io.bvh import read_bvh, write_bvh

        motion, orders = read_bvh(source, return_rotation_orders=True)
        write_bvh(motion, target, orders)
        return [f"wrote {target}: {motion.skeleton.num_joints} joints, {motion.num_frames} frames at {motion.fps:g} fps"]
    if src in skeleton_files.READ_SUFFIXES and dst == ".glb":
        return _rig_to_glb(source, target, mesh)
    if src in skeleton_files.READ_SUFFIXES and dst in skeleton_files.WRITE_SUFFIXES:
        skeleton, weights = skeleton_files.read_skeleton(source)
        notes = [f"wrote {target}: {skeleton.num_joints} joints"]
        if weights is not None and dst != ".txt":
            notes.append(f"note: {dst} holds no skin weights; the weights of {source} were not written")
            weights = None
        elif weights is not None:
            notes[0] += f", skin weights of {weights.shape[0]} vertices"
        skeleton_files.write_skeleton(target, skeleton, weights)
        return notes
    raise InputError(
        os.fspath(source),
        f"cannot convert {src or '(no suffix)'} to {dst or '(no suffix)'}: meshes convert among "
        f"{' '.join(mesh_io.READ_SUFFIXES)} -> {' '.join(mesh_io.WRITE_SUFFIXES)}; skeletons among "
        f"{' '.join(skeleton_files.READ_SUFFIXES)} -> {' '.join(skeleton_files.WRITE_SUFFIXES)}; "
        "a RigNet .txt with --mesh -> .glb; .bvh -> .bvh",
    )


def _character_to_glb(source: str | os.PathLike, target: str | os.PathLike) -> list[str]:
    from animacy.io.asset_gltf import read_asset, write_asset_glb

    asset = read_asset(source)
    write_asset_glb(target, asset, asset.rig)
    gltf = asset.document.gltf
    return [f"wrote {target}: {len(gltf.meshes)} meshes, {len(gltf.materials)} materials, {len(gltf.textures)} textures, "
            f"{0 if asset.rig is None else asset.rig.skeleton.num_joints} joints, {len(gltf.animations)} clips"]


def _rig_to_glb(source: str | os.PathLike, target: str | os.PathLike, mesh: str | os.PathLike | None) -> list[str]:
    from animacy.io.gltf import write_glb
    from animacy.rig import Rig

    if mesh is None:
        raise InputError(os.fspath(source), "writing a .glb from a skeleton file needs the mesh it skins (--mesh)")
    vertices, faces = mesh_io.load_mesh(mesh)
    skeleton, weights = skeleton_files.read_skeleton(source, num_vertices=len(vertices))
    if weights is None:
        raise InputError(os.fspath(source), "has no skin weights; compute them with `animacy skin` first")
    try:
        rig = Rig(vertices, faces, skeleton, weights)
    except InputError as err:
        raise InputError(os.fspath(source), f"does not skin {mesh}: {err.problem}") from None
    write_glb(target, rig)
    return [f"wrote {target}: {len(vertices)} vertices, {skeleton.num_joints} joints"]
