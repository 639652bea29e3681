"""How low can bone heat get the average L1 on the 12 RigNet characters? Oracle bounds.

Bone heat (:func:`animacy.rigging.skinning.bone_heat_weights`) is run on every character
with its ground-truth skeleton over a grid of its own parameters: the heat solve's
(``heat_scale``, ``leaf_heat``, ``joint_offset``, ``leaf_extent``), then the
post-processing's (``smooth_iterations`` at ``smooth_amount`` 0.5, ``shrink``,
``min_weight``, ``max_influences``). Every combination is scored against the artist
weights with the metrics of ``bench/skin_accuracy.py`` (average L1, influence
precision / recall). The table gives, per character and as the mean:

* ``default``   the shipped defaults (checked against ``bone_heat_weights`` itself);
* ``global``    the one grid point with the lowest mean L1 over the 12 (tuned on the
  test set: an optimistic figure for a general default);
* ``global*``   the same, among grid points whose mean precision and recall are ≥ 0.82;
* ``loo``       leave-one-character-out: the grid point best on the other 11, scored on
  the one left out (an honest estimate of what tuning on this set buys in general);
  ``loo*`` the same with ``global*``'s precision / recall constraint;
* ``oracle``    the grid point best for THIS character, chosen with its ground truth;
* ``oracle+``   that point refined off the grid by coordinate descent (finer steps, and
  ``smooth_amount`` too), scored by ``bone_heat_weights`` itself.

and what changes beyond those parameters could reach, computed from the default's
pre-threshold weights (smoothed, before ``shrink``):

* ``top1``/``top2``/``top4``  the lowest L1 of ANY weights that use only the 1 / 2 / 4
  joints bone heat ranks highest at each vertex (each vertex's blend chosen with the
  ground truth): ``(1 − g_S) + (Σg − g_S)`` with ``g_S`` the artist weight on that set;
* ``iso2``      the best monotone remapping (fitted per character with the truth,
  isotonic least squares) of bone heat's top-2 ratio ``w1 / (w1 + w2)`` into a
  two-joint blend: what a better sharpening curve of bone heat's own blend could reach;
* ``iso2-loo``  that curve fitted on the other 11 characters (an honest figure);
* ``dom``       the default weights with the artist's dominant joint swapped into bone
  heat's top place where they differ (the weight values kept): what fixing only the
  dominant-bone errors would give; ``wrong`` is the share of vertices whose dominant
  joint differs.

    .venv/bin/python bench/skin_ceiling.py [--models 2982 8210 ...] [--quick] [--post-only] [--no-refine]

``--quick`` uses a coarser grid (for iterating); ``--post-only`` keeps the heat solve at
its defaults and searches smoothing and thresholds only (then ``loo`` tells whether
re-tuning those alone would generalise); ``--no-refine`` skips ``oracle+``. The full
grid (252 heat solves per character, 7 smoothing levels, 196 thresholds) and the
refinement take about 20 minutes on two shared cores.
"""
from __future__ import annotations

import argparse
import inspect
import itertools
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import isotonic_regression

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from animacy.eval.skinning import average_l1, influence_precision_recall  # noqa: E402
from animacy.io.mesh import load_mesh  # noqa: E402
from animacy.io.rignet import read_rig_txt  # noqa: E402
from animacy.rigging.skinning import bone_heat_weights, smooth_over_edges, weld_vertices  # noqa: E402

DATA = HERE.parent.parent / "shared" / "data" / "rignet"

#: the shipped defaults of the searched parameters, read off ``bone_heat_weights`` itself
DEFAULT = {key: inspect.signature(bone_heat_weights).parameters[key].default
           for key in ("heat_scale", "leaf_heat", "joint_offset", "leaf_extent", "smooth_iterations", "shrink",
                       "min_weight", "max_influences")}
GRID = {
    "heat_scale": [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0],
    "leaf_heat": [0.25, 0.5, 1.0],
    "joint_offset": [0.0, 0.1, 0.2, 0.3],
    "leaf_extent": [0.0, 0.5, 1.0],
    "smooth_iterations": [0, 1, 2, 3, 4, 6, 8],
    "shrink": [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3],
    "min_weight": [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3],
    "max_influences": [1, 2, 3, 4],
}
QUICK = {
    "heat_scale": [1.0, 2.0, 4.0],
    "leaf_heat": [0.5, 1.0],
    "joint_offset": [0.1, 0.2],
    "leaf_extent": [0.5],
    "smooth_iterations": [0, 2, 4],
    "shrink": [0.0, 0.1, 0.2],
    "min_weight": [0.0, 0.1],
    "max_influences": [2, 4],
}
#: the oracle's refinement off the grid: key → (step, lowest, highest); heat_scale steps multiply
STEPS = {"heat_scale": (1.25, 0.1, 128.0), "leaf_heat": (0.125, 0.05, 2.0), "joint_offset": (0.05, 0.0, 0.6),
         "leaf_extent": (0.25, 0.0, 2.0), "smooth_iterations": (1, 0, 12), "smooth_amount": (0.125, 0.0, 1.0),
         "shrink": (0.025, 0.0, 0.4), "min_weight": (0.025, 0.0, 0.4), "max_influences": (1, 1, 4)}
SOLVE_KEYS = ("heat_scale", "leaf_heat", "joint_offset", "leaf_extent")
RANKED = 4  # joints kept per vertex at most (the largest max_influences of the grid)


def raw_weights(vertices, faces, skeleton, params) -> np.ndarray:
    """Bone heat's per-joint weights ``(V, J)`` before smoothing and thresholding
    (``bone_heat_weights`` with smoothing off, no shrink, no pruning)."""
    w = bone_heat_weights(vertices, faces, skeleton, max_influences=skeleton.num_joints, shrink=0.0, min_weight=0.0,
                          smooth_iterations=0, **{k: params[k] for k in SOLVE_KEYS})
    return w.toarray()


def threshold_scores(smoothed: np.ndarray, truth: np.ndarray, grid: dict) -> dict[str, np.ndarray]:
    """L1, precision hits and predicted-support sizes for every (shrink, min_weight,
    max_influences) of ``grid``, each ``(S, M, K)``.

    Re-implements the end of ``bone_heat_weights`` (subtract ``shrink``, a row left
    with nothing keeps its largest joint at 1, then ``limit_influences``: the
    ``max_influences`` largest above ``min_weight``, the largest always kept,
    renormalised) and the metrics' threshold (below 1e-3 or 0.15 × the row's largest)
    on each vertex's 4 largest weights, vectorised over the grid.
    """
    count = len(smoothed)
    order = np.argsort(-smoothed, axis=1, kind="stable")[:, :RANKED]
    top = np.take_along_axis(smoothed, order, axis=1)  # (V, 4) descending
    gt_top = np.take_along_axis(truth, order, axis=1)
    gt_sum = truth.sum(axis=1)
    shrink = np.asarray(grid["shrink"])[:, None, None, None, None]
    min_weight = np.asarray(grid["min_weight"])[None, :, None, None, None]
    limit = np.asarray(grid["max_influences"])[None, None, :, None, None]
    rank = np.arange(top.shape[1])[None, None, None, None, :]  # (fewer than 4 with fewer joints)
    values = top[None, None, None] - shrink  # (S, 1, 1, V, 4)
    empty = values[..., :1] <= 0  # nothing above the shrink: the largest joint at 1
    values = np.where(empty & (rank == 0), 1.0, values)
    keep = (values > 0) & (rank < limit) & ((values > min_weight) | (rank == 0))
    kept = np.where(keep, values, 0.0)
    kept = kept / kept.sum(axis=-1, keepdims=True)
    l1 = (np.abs(kept - gt_top) * keep).sum(axis=-1) + gt_sum - (gt_top * keep).sum(axis=-1)
    support = keep & (kept >= 1e-3) & (kept >= 0.15 * kept[..., :1])
    return {"l1": l1.sum(axis=-1) / count, "hits": (support & (gt_top > 0)).sum(axis=(-2, -1)),
            "predicted": support.sum(axis=(-2, -1))}


def support_floor(weights: np.ndarray, truth: np.ndarray, k: int) -> float:
    """Lowest average L1 of any weights that use only each vertex's ``k`` largest joints of ``weights``."""
    order = np.argsort(-weights, axis=1, kind="stable")[:, :k]
    on_set = np.take_along_axis(truth, order, axis=1).sum(axis=1)
    return float(np.mean((1.0 - on_set) + (truth.sum(axis=1) - on_set)))


def top2_ratio(weights: np.ndarray, truth: np.ndarray):
    """Bone heat's top-2 ratio ``w1 / (w1 + w2)`` ``(V,)``, the artist's ratio ``g1 / (g1 + g2)``
    on the same two joints ``(V,)``, its weight ``g1 + g2`` ``(V,)`` and ``(g1, g2)`` ``(V, 2)``."""
    order = np.argsort(-weights, axis=1, kind="stable")[:, :2]
    w = np.take_along_axis(weights, order, axis=1)
    g = np.take_along_axis(truth, order, axis=1)
    pair = g.sum(axis=1)
    return w[:, 0] / np.maximum(w.sum(axis=1), 1e-300), g[:, 0] / np.where(pair > 0, pair, 1.0), pair, g


def remapped_l1(ratio, g, truth_sum, curve_x, curve_y) -> float:
    """L1 of the two-joint blend ``f(ratio)``, ``1 − f(ratio)`` with ``f`` the piecewise
    linear curve through ``(curve_x, curve_y)``."""
    first = np.interp(ratio, curve_x, curve_y)
    l1 = np.abs(first - g[:, 0]) + np.abs(1.0 - first - g[:, 1]) + truth_sum - g.sum(axis=1)
    return float(l1.mean())


def fit_curve(ratio, target, weight):
    """Isotonic (non-decreasing) least-squares fit of ``target`` against ``ratio``, as a curve."""
    order = np.argsort(ratio, kind="stable")
    fitted = isotonic_regression(target[order], weights=np.maximum(weight[order], 1e-9)).x
    return ratio[order], fitted


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models", nargs="*", help="character ids (default: all 12)")
    parser.add_argument("--quick", action="store_true", help="a coarser grid")
    parser.add_argument("--post-only", action="store_true",
                        help="the heat solve at its defaults; the grid over smoothing and thresholds only")
    parser.add_argument("--no-refine", action="store_true", help="skip the oracle's refinement off the grid")
    args = parser.parse_args()
    grid = dict(QUICK if args.quick else GRID)
    refine_steps = {} if args.post_only or args.no_refine else STEPS
    if args.post_only:
        grid.update({k: [DEFAULT[k]] for k in SOLVE_KEYS})
    for key, value in DEFAULT.items():  # the defaults are always on the grid
        if value not in grid[key]:
            grid[key] = sorted(grid[key] + [value])
    solve_points = list(itertools.product(*(grid[k] for k in SOLVE_KEYS)))
    smooth_levels = grid["smooth_iterations"]
    post_shape = (len(grid["shrink"]), len(grid["min_weight"]), len(grid["max_influences"]))

    names = sorted(p.name.split("_")[0] for p in DATA.glob("*_ori.obj"))
    if args.models:
        names = [n for n in names if n in args.models]
    start = time.perf_counter()
    per_model = []
    for name in names:
        vertices, faces = load_mesh(DATA / f"{name}_ori.obj")
        skeleton, truth_sparse = read_rig_txt(DATA / f"{name}_ori_rig.txt", num_vertices=len(vertices))
        truth = truth_sparse.toarray()
        _, welded_faces, index = weld_vertices(vertices, faces)
        representative = np.empty(index.max() + 1, dtype=np.int64)
        representative[index] = np.arange(len(index))
        shape = (len(solve_points), len(smooth_levels)) + post_shape
        l1, hits, predicted = np.empty(shape), np.empty(shape), np.empty(shape)
        default_pre = None
        for i, point in enumerate(solve_points):
            params = dict(zip(SOLVE_KEYS, point))
            raw = raw_weights(vertices, faces, skeleton, params)[representative]
            for s, iterations in enumerate(smooth_levels):
                smoothed = smooth_over_edges(raw, welded_faces, iterations, 0.5)[index]
                scores = threshold_scores(smoothed, truth, grid)
                l1[i, s], hits[i, s], predicted[i, s] = scores["l1"], scores["hits"], scores["predicted"]
                if all(params[k] == DEFAULT[k] for k in SOLVE_KEYS) and iterations == DEFAULT["smooth_iterations"]:
                    default_pre = smoothed
        # the re-implemented threshold must reproduce bone_heat_weights' own defaults
        shipped = bone_heat_weights(vertices, faces, skeleton)
        at = default_index(grid, solve_points)
        precision, recall = influence_precision_recall(shipped, truth_sparse)
        assert abs(l1[at] - average_l1(shipped, truth_sparse)) < 1e-9, (name, l1[at], average_l1(shipped, truth_sparse))
        assert abs(hits[at] / predicted[at] - precision) < 1e-9, name
        per_model.append({"name": name, "V": len(vertices), "J": skeleton.num_joints, "l1": l1, "hits": hits,
                          "predicted": predicted, "gt_nnz": truth_sparse.nnz, "truth": truth,
                          "pre": default_pre, "shipped": shipped.toarray(),
                          "mesh": (vertices, faces, skeleton, truth_sparse)})
        print(f"  {name}: {len(solve_points)} solves, {time.perf_counter() - start:.0f} s", file=sys.stderr)

    def scores_at(model, at):
        return model["l1"][at], model["hits"][at] / max(model["predicted"][at], 1), model["hits"][at] / model["gt_nnz"]

    def params_at(at):
        i, s, a, b, c = at
        params = dict(zip(SOLVE_KEYS, solve_points[i]))
        params.update(smooth_iterations=smooth_levels[s], smooth_amount=0.5, shrink=grid["shrink"][a],
                      min_weight=grid["min_weight"][b], max_influences=grid["max_influences"][c])
        return params

    mean_l1 = np.mean([m["l1"] for m in per_model], axis=0)
    mean_precision = np.mean([m["hits"] / np.maximum(m["predicted"], 1) for m in per_model], axis=0)
    mean_recall = np.mean([m["hits"] / m["gt_nnz"] for m in per_model], axis=0)
    global_at = np.unravel_index(np.argmin(mean_l1), mean_l1.shape)
    allowed = np.where((mean_precision >= 0.82) & (mean_recall >= 0.82), mean_l1, np.inf)
    constrained_at = np.unravel_index(np.argmin(allowed), allowed.shape) if np.isfinite(allowed).any() else None
    default_at = default_index(grid, solve_points)

    rows = []
    for k, model in enumerate(per_model):
        others = [m["l1"] for j, m in enumerate(per_model) if j != k]
        loo_at = np.unravel_index(np.argmin(np.mean(others, axis=0)), mean_l1.shape) if others else global_at
        rest = [m for j, m in enumerate(per_model) if j != k] or per_model
        rest_allowed = np.where((np.mean([m["hits"] / np.maximum(m["predicted"], 1) for m in rest], axis=0) >= 0.82)
                                & (np.mean([m["hits"] / m["gt_nnz"] for m in rest], axis=0) >= 0.82),
                                np.mean([m["l1"] for m in rest], axis=0), np.inf)
        oracle_at = np.unravel_index(np.argmin(model["l1"]), mean_l1.shape)
        row = {"default": scores_at(model, default_at), "global": scores_at(model, global_at),
               "loo": scores_at(model, loo_at), "oracle": scores_at(model, oracle_at)}
        if constrained_at is not None:
            row["global*"] = scores_at(model, constrained_at)
        if np.isfinite(rest_allowed).any():
            row["loo*"] = scores_at(model, np.unravel_index(np.argmin(rest_allowed), rest_allowed.shape))
        truth, pre, shipped = model["truth"], model["pre"], model["shipped"]
        for top in (1, 2, 4):
            row[f"top{top}"] = support_floor(pre, truth, top)
        ratio, target, pair, g = top2_ratio(pre, truth)
        row["iso2"] = remapped_l1(ratio, g, truth.sum(axis=1), *fit_curve(ratio, target, pair))
        pooled = [top2_ratio(m["pre"], m["truth"]) for j, m in enumerate(per_model) if j != k]
        if pooled:
            curve = fit_curve(np.concatenate([p[0] for p in pooled]), np.concatenate([p[1] for p in pooled]),
                              np.concatenate([p[2] for p in pooled]))
            row["iso2-loo"] = remapped_l1(ratio, g, truth.sum(axis=1), *curve)
        ours, artist = shipped.argmax(axis=1), truth.argmax(axis=1)
        wrong = (ours != artist) & (truth.sum(axis=1) > 0)
        swapped = shipped.copy()
        rows_wrong = np.flatnonzero(wrong)
        swapped[rows_wrong, ours[rows_wrong]], swapped[rows_wrong, artist[rows_wrong]] = (
            shipped[rows_wrong, artist[rows_wrong]], shipped[rows_wrong, ours[rows_wrong]])
        row["dom"] = float(np.abs(swapped - truth).sum(axis=1).mean())
        row["wrong"] = float(wrong.mean())
        if refine_steps:
            *row["oracle+"], row["oracle_params"] = refine(*model["mesh"], params_at(oracle_at), refine_steps)
            print(f"  {model['name']}: refined, {time.perf_counter() - start:.0f} s", file=sys.stderr)
        else:
            row["oracle_params"] = params_at(oracle_at)
        rows.append(row)

    grid_columns = (["default", "global"] + (["global*"] if constrained_at is not None else []) + ["loo"]
                    + (["loo*"] if all("loo*" in r for r in rows) else []) + ["oracle"]
                    + (["oracle+"] if refine_steps else []))
    bound_columns = ["top1", "top2", "top4", "iso2"] + (["iso2-loo"] if len(per_model) > 1 else []) + ["dom", "wrong"]
    print(f"grid: {len(solve_points)} heat solves × {len(smooth_levels)} smoothing × {int(np.prod(post_shape))} "
          f"thresholds = {mean_l1.size} settings per character, {time.perf_counter() - start:.0f} s")
    print("\nAverage L1 (lower is better); precision / recall of the grid settings below")
    header = f"{'model':>6} {'V':>5} {'J':>3} " + " ".join(f"{c:>8}" for c in grid_columns + bound_columns)
    print(header)
    print("-" * len(header))
    for model, row in zip(per_model, rows):
        print(f"{model['name']:>6} {model['V']:5d} {model['J']:3d} "
              + " ".join(f"{row[c][0]:8.3f}" for c in grid_columns)
              + " " + " ".join(f"{row[c]:8.3f}" for c in bound_columns))
    print("-" * len(header))
    print(f"{'mean':>6} {'':5} {'':3} " + " ".join(f"{np.mean([r[c][0] for r in rows]):8.3f}" for c in grid_columns)
          + " " + " ".join(f"{np.mean([r[c] for r in rows]):8.3f}" for c in bound_columns))
    print(f"{'prec':>6} {'':5} {'':3} " + " ".join(f"{np.mean([r[c][1] for r in rows]):8.3f}" for c in grid_columns))
    print(f"{'recall':>6} {'':5} {'':3} " + " ".join(f"{np.mean([r[c][2] for r in rows]):8.3f}" for c in grid_columns))
    print(f"\nglobal : {describe(params_at(global_at))}")
    if constrained_at is not None:
        print(f"global*: {describe(params_at(constrained_at))}")
    print(f"{'oracle+' if refine_steps else 'oracle'}, per character:")
    for model, row in zip(per_model, rows):
        print(f"  {model['name']:>6}: {describe(row['oracle_params'])}")


def describe(params: dict) -> str:
    return " ".join(f"{k}={v:g}" for k, v in params.items())


def refine(vertices, faces, skeleton, truth, params: dict, steps: dict, max_rounds: int = 40):
    """Coordinate descent of the average L1 from ``params``, off the grid.

    Each round tries every parameter one step up and down (``steps``: key → (step,
    low, high); ``heat_scale`` steps multiply) with ``bone_heat_weights`` itself and
    moves to the best neighbour while any improves. Returns L1, precision, recall and
    the parameters reached.
    """
    def score(p):
        w = bone_heat_weights(vertices, faces, skeleton, **p)
        return average_l1(w, truth), w

    best, weights = score(params)
    for _ in range(max_rounds):
        candidates = []
        for key, (step, low, high) in steps.items():
            for direction in (-1, 1):
                moved = dict(params)
                value = params[key] * step ** direction if key == "heat_scale" else params[key] + direction * step
                if not low <= value <= high:
                    continue
                moved[key] = int(value) if key in ("smooth_iterations", "max_influences") else round(value, 6)
                candidates.append(moved)
        scored = [(score(p), p) for p in candidates]
        (l1, w), p = min(scored, key=lambda item: item[0][0])
        if l1 >= best - 1e-6:
            break
        best, weights, params = l1, w, p
    precision, recall = influence_precision_recall(weights, truth)
    return best, precision, recall, params


def default_index(grid: dict, solve_points: list) -> tuple:
    """Index of the shipped defaults in the score arrays."""
    point = tuple(DEFAULT[k] for k in SOLVE_KEYS)
    return (solve_points.index(point), grid["smooth_iterations"].index(DEFAULT["smooth_iterations"]),
            grid["shrink"].index(DEFAULT["shrink"]), grid["min_weight"].index(DEFAULT["min_weight"]),
            grid["max_influences"].index(DEFAULT["max_influences"]))


if __name__ == "__main__":
    main()
