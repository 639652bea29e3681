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
from pathlib import Path

import numpy as np

from animacy.io.mesh import load_mesh
from animacy.rigging.skeleton_extraction import extract_skeleton
from animacy.skeleton import Skeleton

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
OUT = Path(__file__).resolve().parent / "out"
MESHES = (DATA / "meshes" / "c3d_homer.obj", DATA / "meshes" / "libigl_decimated-knight.off")
#: (title, horizontal axis, vertical axis)
VIEWS = (("front", 0, 1), ("side", 2, 1), ("top", 0, 2))


def draw(rows: list[tuple[str, np.ndarray, np.ndarray, Skeleton]], path: Path) -> None:
    """One row per ``(name, vertices (V, 3), faces (T, 3), skeleton)``: the mesh's
    triangles in light grey, bones in red, joints in black, in each of :data:`VIEWS`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, axes = plt.subplots(len(rows), len(VIEWS), figsize=(4 * len(VIEWS), 4.5 * len(rows)), squeeze=False)
    for (name, vertices, faces, skeleton), row in zip(rows, axes):
        joints = skeleton.rest_positions
        for ax, (title, u, v) in zip(row, VIEWS):
            triangles = vertices[faces][:, :, [u, v]]
            ax.add_collection(PolyCollection(triangles, facecolors="0.85", edgecolors="0.7", linewidths=0.1))
            for parent, child in skeleton.bones():
                ax.plot(joints[[parent, child], u], joints[[parent, child], v], "-", color="tab:red", lw=1.8)
            ax.scatter(joints[:, u], joints[:, v], s=8, c="k", zorder=3)
            ax.set_xlim(vertices[:, u].min(), vertices[:, u].max())
            ax.set_ylim(vertices[:, v].min(), vertices[:, v].max())
            ax.set_aspect("equal")
            ax.set_title(f"{name} {title} ({skeleton.num_joints} joints)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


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
