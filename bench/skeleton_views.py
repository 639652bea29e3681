"""Extracted skeletons drawn over their meshes, in three views.

For each mesh (by default the unrigged humanoids of ``../shared/data/meshes/``: Homer
and the decimated knight), :func:`extract_skeleton` runs with its defaults and the
skeleton is drawn over the mesh's triangles seen from the front (x–y), the side (z–y)
and above (x–z), one row per mesh, into ``bench/out/skeleton_views.png``; the joints'
height range against the mesh's is printed per mesh.

    .venv/bin/python bench/skeleton_views.py [MESH ...] [--out PATH]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from animacy.io.mesh import load_mesh  # noqa: E402
from animacy.rigging.skeleton_extraction import extract_skeleton  # noqa: E402
from animacy.skeleton import Skeleton  # noqa: E402
from rig_accuracy import draw_skeleton, save_figure  # noqa: E402

DATA = HERE.parents[1] / "shared" / "data"
OUT = HERE / "out"
MESHES = (DATA / "meshes" / "c3d_homer.obj", DATA / "meshes" / "libigl_decimated-knight.off")
#: (title, horizontal axis, vertical axis)
VIEWS = (("front", 0, 1), ("side", 2, 1), ("top", 0, 2))


def draw(rows: list[tuple[str, np.ndarray, np.ndarray, Skeleton]], path: Path) -> None:
    """One row per ``(name, vertices (V, 3), faces (T, 3), skeleton)``: the mesh's
    triangles in light grey, bones in red, joints in black (:func:`rig_accuracy.draw_skeleton`),
    in each of :data:`VIEWS`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, axes = plt.subplots(len(rows), len(VIEWS), figsize=(4 * len(VIEWS), 4.5 * len(rows)), squeeze=False)
    for (name, vertices, faces, skeleton), row in zip(rows, axes):
        for ax, (title, u, v) in zip(row, VIEWS):
            triangles = vertices[faces][:, :, [u, v]]
            ax.add_collection(PolyCollection(triangles, facecolors="0.85", edgecolors="0.7", linewidths=0.1))
            draw_skeleton(ax, skeleton, u, v, f"{name} {title} ({skeleton.num_joints} joints)", "tab:red", 1.8, 8, 9)
            ax.set_xlim(vertices[:, u].min(), vertices[:, u].max())
            ax.set_ylim(vertices[:, v].min(), vertices[:, v].max())
    save_figure(fig, path, 90)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("meshes", nargs="*", type=Path, default=list(MESHES))
    parser.add_argument("--out", type=Path, default=OUT / "skeleton_views.png")
    args = parser.parse_args()
    rows = []
    for mesh_path in args.meshes:
        vertices, faces = load_mesh(mesh_path)
        skeleton = extract_skeleton(vertices, faces)
        low, high = vertices[:, 1].min(), vertices[:, 1].max()
        joints_y = (skeleton.rest_positions[:, 1] - low) / (high - low)
        print(f"{mesh_path.name}: {skeleton.num_joints} joints, height {joints_y.min():.2f}–{joints_y.max():.2f} of the mesh's")
        rows.append((mesh_path.name, vertices, faces, skeleton))
    draw(rows, args.out)
    print(f"drawn: {args.out}")


if __name__ == "__main__":
    main()
