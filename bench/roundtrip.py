"""Write + read round trips of the file readers/writers on the real data in ../shared/data.

For every BVH in ``mocap/``: read, write (with the file's own per-joint Euler orders,
and again with ZYX everywhere), read back, and compare every joint's world position in
every frame. For every RigNet rig in ``rignet/``: read, write, read back, and compare
joint positions and skin weights. Prints one table, then a second one for the meshes
in ``meshes/`` and ``rigged/``: the largest vertex error after save + load in each
mesh format, relative to the mesh's size (STL compares triangle corners, since it
keeps no vertex list).

Run: ``.venv/bin/python bench/roundtrip.py``
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from animacy.io.bvh import read_bvh, write_bvh
from animacy.io.mesh import WRITE_SUFFIXES, load_mesh, save_mesh
from animacy.io.rignet import read_rig_txt, write_rig_txt

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def bvh_rows(folder: Path) -> list[tuple[str, str, str, str, str]]:
    rows = []
    for path in sorted((DATA / "mocap").glob("*.bvh")):
        start = time.perf_counter()
        motion, orders = read_bvh(path, return_rotation_orders=True)
        read_s = time.perf_counter() - start
        truth = motion.world_positions()
        for label, order in (("file orders", orders), ("ZYX", "ZYX")):
            out = folder / f"{path.stem}.{label.replace(' ', '_')}.bvh"
            write_bvh(motion, out, order)
            error = np.abs(read_bvh(out).world_positions() - truth).max()
            size = f"{motion.skeleton.num_joints} joints x {motion.num_frames} frames"
            rows.append((path.name, f"bvh, {label}", size, f"{error:.2e} m", f"{read_s:.2f}"))
    return rows


def rig_rows(folder: Path) -> list[tuple[str, str, str, str, str]]:
    rows = []
    for path in sorted((DATA / "rignet").glob("*_rig.txt")):
        start = time.perf_counter()
        skeleton, weights = read_rig_txt(path)
        read_s = time.perf_counter() - start
        out = folder / path.name
        write_rig_txt(out, skeleton, weights)
        again, again_weights = read_rig_txt(out, num_vertices=weights.shape[0])
        joint_error = np.abs(again.rest_positions - skeleton.rest_positions).max()
        weight_error = abs(again_weights - weights).max()
        size = f"{skeleton.num_joints} joints x {weights.shape[0]} vertices"
        rows.append((path.name, "rignet txt", size, f"{joint_error:.2e} (weights {weight_error:.1e})", f"{read_s:.3f}"))
    return rows


def mesh_rows(folder: Path) -> list[tuple[str, ...]]:
    rows = []
    paths = sorted(p for p in (DATA / "meshes").iterdir() if p.suffix in (".obj", ".off"))
    for path in paths + sorted((DATA / "rigged").iterdir()):
        vertices, faces = load_mesh(path)
        scale = np.ptp(vertices, axis=0).max()
        errors = []
        for suffix in WRITE_SUFFIXES:
            out = folder / f"mesh{suffix}"
            save_mesh(out, vertices, faces)
            again, again_faces = load_mesh(out)
            if suffix == ".stl":
                error = np.abs(again[again_faces] - vertices[faces]).max()
            elif not np.array_equal(again_faces, faces):
                errors.append("faces differ")
                continue
            else:
                error = np.abs(again - vertices).max()
            errors.append(f"{error / scale:.1e}")
        rows.append((path.name, f"{len(vertices)} v, {len(faces)} t", *errors))
    return rows


def print_table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> None:
    widths = [max(len(r[k]) for r in rows + [header]) for k in range(len(header))]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    print(line.format(*header))
    print("  ".join("-" * w for w in widths))
    for row in rows:
        print(line.format(*row))


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rows = bvh_rows(Path(tmp)) + rig_rows(Path(tmp))
        meshes = mesh_rows(Path(tmp))
    print_table(("file", "format", "size", "max joint position error", "read s"), rows)
    print()
    print_table(("mesh", "size", *(f"{s[1:]} error/size" for s in WRITE_SUFFIXES)), meshes)


if __name__ == "__main__":
    main()
