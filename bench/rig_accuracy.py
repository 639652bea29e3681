"""Skeleton extraction accuracy against ground-truth rigs.

Runs ``extract_skeleton`` (``--method default`` and ``paper``) on the 12 RigNet test
characters (ground truth ``*_ori_rig.txt``) and the libigl meshes with a ``.tgf``
skeleton, prints the standard auto-rigging metrics per model and their mean over the
RigNet set (distances in units of 1e-2 of the mesh bounding box's longest side), and
draws ``bench/out/skeletons.png``: each mesh in grey with the predicted skeletons beside
the ground truth.

    .venv/bin/python bench/rig_accuracy.py [--methods default,paper] [--param voxels=90000 ...]
                                           [--budgets 90000 95000 100000 105000 110000]

``--param NAME=VALUE`` (repeatable) passes a number to the default method's
``extract_skeleton`` call, to see how far the figures move off the tuned defaults.
``--budgets`` then also runs the default method on the 12 RigNet characters at each voxel
budget and prints each budget's means and their average: a single budget's figures
scatter by about ±0.07 IoU per model (where the grid happens to fall decides whether a
thin branch survives), so the average is the steadier measure of the method.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from animacy.eval.skeleton import drop_duplicate_joints, evaluate_skeleton
from animacy.io.mesh import load_mesh
from animacy.io.rignet import read_rig_txt
from animacy.io.tgf import read_tgf
from animacy.rigging.skeleton_extraction import extract_skeleton

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
OUT = Path(__file__).resolve().parent / "out"
METRICS = ("iou", "precision", "recall", "cd_j2j", "cd_j2b", "cd_b2b", "n_pred", "n_gt")


def models() -> list[tuple[str, str, Path, Path]]:
    """(name, set, mesh path, ground-truth path) of every benchmark model."""
    rows = [(p.name[: -len("_ori.obj")], "rignet", p, p.with_name(p.stem + "_rig.txt"))
            for p in sorted((DATA / "rignet").glob("*_ori.obj"))]
    rows += [(p.stem, "tgf", p.with_suffix(".obj"), p) for p in sorted((DATA / "meshes").glob("*.tgf"))]
    return rows


def ground_truth(path: Path):
    return read_rig_txt(path)[0] if path.suffix == ".txt" else read_tgf(path)


def contact_sheet(entries: list[tuple[str, np.ndarray, dict]], methods: list[str], path: Path) -> None:
    """One column per model: the mesh's vertices in grey, predicted skeletons (one row
    per method) and the ground truth, seen along the mesh's shortest extent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = len(methods) + 1
    cols = len(entries)
    per_row = 7
    blocks = int(np.ceil(cols / per_row))
    fig, axes = plt.subplots(rows * blocks, per_row, figsize=(3 * per_row, 3 * rows * blocks), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    colours = {"default": "tab:red", "paper": "tab:orange", "ground truth": "tab:blue"}
    for n, (name, vertices, skeletons) in enumerate(entries):
        extent = vertices.max(axis=0) - vertices.min(axis=0)
        u, v = np.argsort(extent)[::-1][:2]
        for r, label in enumerate(methods + ["ground truth"]):
            ax = axes[(n // per_row) * rows + r, n % per_row]
            ax.scatter(vertices[:, u], vertices[:, v], s=0.2, c="0.75", linewidths=0)
            skel = skeletons[label]
            draw_skeleton(ax, skel, u, v, f"{name} {label} ({skel.num_joints})", colours[label], 1.5, 6, 8)
    save_figure(fig, path, 80)


def draw_skeleton(ax, skeleton, u: int, v: int, title: str, colour: str, width: float, size: float,
                  fontsize: float) -> None:
    """``skeleton``'s rest pose on the axes ``ax`` (over what is drawn there), seen along
    the axis that is neither ``u`` (across) nor ``v`` (up): bones as ``colour`` lines
    ``width`` wide, joints as black dots of area ``size``; equal scales and ``title``."""
    pos = skeleton.rest_positions
    for p, c in skeleton.bones():
        ax.plot(pos[[p, c], u], pos[[p, c], v], "-", color=colour, lw=width)
    ax.scatter(pos[:, u], pos[:, v], s=size, c="k", zorder=3)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=fontsize)


def save_figure(fig, path: Path, dpi: int) -> None:
    """Lay ``fig`` out, write it to ``path`` (its folder made) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default="default,paper")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="a numeric parameter of the default method (repeatable)")
    parser.add_argument("--budgets", type=int, nargs="*", default=[], metavar="VOXELS",
                        help="voxel budgets for the default method's sensitivity table")
    args = parser.parse_args()
    methods = args.methods.split(",")
    # "90000" is an int (voxel budgets, iteration counts), "0.1" a float.
    params = {name: int(value) if value.lstrip("-").isdigit() else float(value)
              for name, value in (p.split("=", 1) for p in args.param)}
    results: dict[str, list[tuple[str, str, dict]]] = {m: [] for m in methods}
    sheet = []
    for name, group, mesh_path, gt_path in models():
        vertices, faces = load_mesh(mesh_path)
        gt = ground_truth(gt_path)
        skeletons = {"ground truth": drop_duplicate_joints(gt)}
        for method in methods:
            start = time.perf_counter()
            predicted = extract_skeleton(vertices, faces, method=method, **(params if method == "default" else {}))
            seconds = time.perf_counter() - start
            row = evaluate_skeleton(predicted, gt, vertices, faces)
            row["seconds"] = seconds
            results[method].append((name, group, row))
            skeletons[method] = predicted
        sheet.append((name, vertices, skeletons))

    header = f"{'model':<18}{'method':<9}" + "".join(f"{k:>10}" for k in METRICS) + f"{'seconds':>9}"
    print(header)
    print("-" * len(header))
    for method in methods:
        for name, _group, row in results[method]:
            print(f"{name:<18}{method:<9}" + "".join(f"{row[k]:>10.3g}" for k in METRICS) + f"{row['seconds']:>9.2f}")
        rignet = [row for _n, g, row in results[method] if g == "rignet"]
        mean = {k: np.mean([r[k] for r in rignet]) for k in METRICS}
        worst = max(r["cd_j2j"] for r in rignet)
        print(f"{'MEAN rignet(12)':<18}{method:<9}" + "".join(f"{mean[k]:>10.3g}" for k in METRICS)
              + f"   max CD-J2J {worst:.2f}")
        print("-" * len(header))
    contact_sheet(sheet, methods, OUT / "skeletons.png")
    print(f"contact sheet: {OUT / 'skeletons.png'}")
    if args.budgets:
        budget_sensitivity(args.budgets, params)


def budget_sensitivity(budgets: list[int], params: dict) -> None:
    """Print the default method's mean IoU / CD-J2J / max CD-J2J on the 12 RigNet
    characters at each voxel budget, and their average over the budgets."""
    rignet = [(mesh_path, gt_path) for _name, group, mesh_path, gt_path in models() if group == "rignet"]
    inputs = [(load_mesh(mesh_path), ground_truth(gt_path)) for mesh_path, gt_path in rignet]
    print(f"\n{'voxels':>9}{'iou':>8}{'cd_j2j':>8}{'max':>8}")
    table = []
    for budget in budgets:
        rows = [evaluate_skeleton(extract_skeleton(v, f, **{**params, "voxels": budget}), gt, v, f)
                for (v, f), gt in inputs]
        table.append((np.mean([r["iou"] for r in rows]), np.mean([r["cd_j2j"] for r in rows]),
                      max(r["cd_j2j"] for r in rows)))
        print(f"{budget:>9}" + "".join(f"{x:>8.3f}" for x in table[-1]))
    print(f"{'average':>9}" + "".join(f"{x:>8.3f}" for x in np.mean(table, axis=0)))


if __name__ == "__main__":
    main()
