"""Skin-weight accuracy on the 12 RigNet test characters, ours against Blender.

Both methods get each character's ground-truth skeleton and the same bone segments;
both are compared with the artist weights of ``*_ori_rig.txt`` by the metrics of
:mod:`animacy.eval.skinning` (influence precision / recall, average L1, deformation
error under 20 random poses of up to 45° per joint, seed 0). Blender 3.4's automatic
weights run headless in one subprocess (bench/blender_auto_weights.py).

    .venv/bin/python bench/skin_accuracy.py [--no-blender] [--no-render] [--large]

``--large`` checks the path of large meshes: every character is subdivided (midpoint
subdivision, which keeps its vertices first) past 25k triangles, so that ours solves on
a decimated copy and interpolates back; both methods are scored on the original vertices.

Prints one row per character and method, then the means; writes
``bench/out/weights.png`` (characters coloured by dominant joint: artist, ours, Blender).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from animacy.eval.skinning import average_l1, deformation_error, influence_precision_recall  # noqa: E402
from animacy.io.mesh import load_mesh  # noqa: E402
from animacy.io.rignet import read_rig_txt  # noqa: E402
from animacy.rigging.skinning import bone_heat_weights, bone_segments  # noqa: E402
from skin_common import blender_auto_weights, blender_available  # noqa: E402

DATA = HERE.parent.parent / "shared" / "data" / "rignet"
OUT = HERE / "out"
RENDERED = ("17364", "2982", "1347", "8210")


def metrics(vertices, skeleton, predicted, truth) -> dict:
    precision, recall = influence_precision_recall(predicted, truth)
    mean, largest = deformation_error(vertices, skeleton, predicted, truth, num_poses=20, max_angle_deg=45.0, seed=0)
    unweighted = int(np.sum(np.diff(predicted.tocsr().indptr) == 0))
    return {"precision": precision, "recall": recall, "l1": average_l1(predicted, truth),
            "deform_mean": mean, "deform_max": largest, "unweighted": unweighted}


def render(path: Path, models: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    columns = [("artist", "truth"), ("ours", "ours")] + ([("Blender", "blender")] if "blender" in models[0] else [])
    fig = plt.figure(figsize=(3.2 * len(columns), 3.4 * len(models)))
    cmap = plt.get_cmap("tab20")
    for row, model in enumerate(models):
        v, f = model["vertices"], model["faces"]
        axes_order = [0, 2, 1]  # the RigNet meshes are y-up, facing +z
        for col, (title, key) in enumerate(columns):
            ax = fig.add_subplot(len(models), len(columns), row * len(columns) + col + 1, projection="3d")
            dominant = np.asarray(model[key].argmax(axis=1)).ravel()
            empty = np.diff(model[key].tocsr().indptr) == 0
            colour = cmap(dominant % 20)
            colour[empty] = (0, 0, 0, 1)
            face_colour = colour[f[:, 0]]
            poly = Poly3DCollection(v[:, axes_order][f], facecolors=face_colour, edgecolors="none")
            ax.add_collection3d(poly)
            lo, hi = v.min(axis=0)[axes_order], v.max(axis=0)[axes_order]
            centre, half = (lo + hi) / 2, (hi - lo).max() / 2
            ax.set_xlim(centre[0] - half, centre[0] + half)
            ax.set_ylim(centre[1] - half, centre[1] + half)
            ax.set_zlim(centre[2] - half, centre[2] + half)
            ax.view_init(elev=10, azim=100)
            ax.set_axis_off()
            ax.set_title(f"{model['name']} {title}", fontsize=9)
    fig.tight_layout()
    OUT.mkdir(exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--no-blender", action="store_true", help="skip Blender's automatic weights")
    parser.add_argument("--no-render", action="store_true", help="skip bench/out/weights.png")
    parser.add_argument("--large", action="store_true", help="bind the characters subdivided past 25k faces")
    args = parser.parse_args()
    use_blender = blender_available() and not args.no_blender

    models = []
    for mesh_path in sorted(DATA.glob("*_ori.obj")):
        name = mesh_path.name.split("_")[0]
        vertices, faces = load_mesh(mesh_path)
        skeleton, truth = read_rig_txt(mesh_path.with_name(f"{name}_ori_rig.txt"), num_vertices=len(vertices))
        bound, bound_faces = vertices, faces
        while args.large and len(bound_faces) <= 25000:
            bound, bound_faces = trimesh.remesh.subdivide(bound, bound_faces)
        start = time.perf_counter()
        ours = bone_heat_weights(bound, bound_faces, skeleton)[:len(vertices)]
        seconds = time.perf_counter() - start
        models.append({"name": name, "vertices": vertices, "faces": faces, "skeleton": skeleton, "truth": truth,
                       "bound": bound, "bound_faces": bound_faces, "ours": ours, "ours_s": seconds})
    if use_blender:
        cases = [(m["bound"], m["bound_faces"], bone_segments(m["skeleton"]), m["skeleton"].num_joints) for m in models]
        weights, seconds, _, _ = blender_auto_weights(cases)
        for m, w, s in zip(models, weights, seconds):
            m["blender"], m["blender_s"] = w[:len(m["vertices"])], s

    methods = ["ours"] + (["blender"] if use_blender else [])
    header = f"{'model':>6} {'V':>5} {'J':>3} {'method':>8} {'prec':>6} {'recall':>6} {'L1':>6} {'def.mean':>8} {'def.max':>7} {'unweighted':>10} {'sec':>6}"
    print(header)
    print("-" * len(header))
    totals = {m: [] for m in methods}
    for m in models:
        for method in methods:
            row = metrics(m["vertices"], m["skeleton"], m[method], m["truth"])
            totals[method].append(row)
            print(f"{m['name']:>6} {len(m['vertices']):5d} {m['skeleton'].num_joints:3d} {method:>8} "
                  f"{row['precision']:6.3f} {row['recall']:6.3f} {row['l1']:6.3f} {row['deform_mean']:8.4f} "
                  f"{row['deform_max']:7.3f} {row['unweighted']:10d} {m[method + '_s']:6.2f}")
    print("-" * len(header))
    for method in methods:
        rows = totals[method]
        mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
        print(f"{'mean':>6} {'':5} {'':3} {method:>8} {mean['precision']:6.3f} {mean['recall']:6.3f} {mean['l1']:6.3f} "
              f"{mean['deform_mean']:8.4f} {mean['deform_max']:7.3f} {sum(r['unweighted'] for r in rows):10d}")
    if use_blender:
        # Blender fails outright on some meshes; compare on the ones where it produced weights
        worked = [i for i, m in enumerate(models) if totals["blender"][i]["unweighted"] < len(m["vertices"])]
        if len(worked) < len(models):
            for method in methods:
                rows = [totals[method][i] for i in worked]
                mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
                print(f"{'mean*':>6} {'':5} {'':3} {method:>8} {mean['precision']:6.3f} {mean['recall']:6.3f} "
                      f"{mean['l1']:6.3f} {mean['deform_mean']:8.4f} {mean['deform_max']:7.3f} "
                      f"{sum(r['unweighted'] for r in rows):10d}")
            print(f"mean*: the {len(worked)} characters where Blender's bone heat did not fail outright")
    else:
        print("(Blender not run)")
    if not args.no_render and not args.large:
        render(OUT / "weights.png", [m for m in models if m["name"] in RENDERED])
        print(f"wrote {OUT / 'weights.png'}")


if __name__ == "__main__":
    main()
