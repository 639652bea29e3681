"""Where the learned lifter's error comes from: how far the evaluation poses lie from the
training takes, and how much of it is the 2D detector's. Measured on the evaluation data,
never trained or tuned on it.

    .venv/bin/python bench/lifter_ceiling.py [--candidates K] [--check N] [--quick]

Sets, read from the caches of the benches that made them (run those first):

* ``bench/pose3d.py``'s 12 synthetic evaluation clips (``bench/out/pose3d_cache/``) and its
  4 Human3.6M frames (MediaPipe run here, as there);
* for comparison, ``bench/lifter_blend.py``'s held-out CMU clips (the first 3 validation
  takes of ``bench/train_prior.py`` × 2 azimuths, ``bench/out/lifter_blend_cache/``): the
  kind of motion the training takes hold, never trained on.

Per clip, the mean over its frames of PA-MPJPE (mm) of

* ``nearest``: the 3D truth against its nearest pose among every frame of the 42 training
  takes and their mirror images (training mirrors them), the training pose aligned to the
  truth by :func:`animacy.eval.pose.pa_mpjpe`'s similarity transform: how far the pose is
  from anything the network was trained on. An upper bound of that distance: training
  also resizes bones per sample, which a similarity transform does not reproduce. The
  search: a rotation-, scale- and translation-invariant prefilter (the pairwise distances
  of the 15 free joints over their root mean square) keeps the ``K`` (default 4096) nearest
  training poses of each frame, which are then aligned exactly; ``--check N`` aligns ``N``
  random frames to every training pose and prints how often the prefilter found the
  nearest one and the largest miss;
* ``resized``: the same with every training pose's bones first resized to the clip's
  proportions (each of ``bench/train_prior.py``'s bone groups by the ratio of the clip's
  median length to the training takes', as training resizes them): the distance in pose
  alone. ``proportions %``: the largest of those ratios' departures from their mean (%;
  training varies each group by up to ±8 %);
* ``net MP 2D``: the learned network's raw pose from MediaPipe's 2D keypoints
  (``bench/pose3d.py``'s ``learned net`` row);
* ``net true 2D``: the same network fed the truth's exact projection (every joint seen,
  no detector error);
* ``lifted``: the whole lifting, :func:`~animacy.capture.lift.lift_track` with the learned
  prior as shipped (MediaPipe's 2D and landmarks; ``bench/pose3d.py``'s ``animacy learned``);
  ``lifted true 2D``: the same on the exact projection without landmarks (the network's
  prior alone).

Then every frame of the synthetic and held-out clips binned by its ``nearest`` distance,
with the network's error in each bin (both inputs): whether the network is worse where
the training takes hold nothing near.

Human3.6M (single photographs), on the 10 joints whose definitions agree (knees, ankles,
shoulders, elbows, wrists; ``bench/pose3d.py``): ``nearest`` on those joints;
``net MP 2D``; ``net true 2D`` with the annotated 2D of the hips and those 10 joints
(pelvis, neck, spine and chest re-derived from them), the head and toes (not annotated)
left MediaPipe's.

``--quick`` (the test): two takes as the training poses and one other take, seen by a
virtual camera, as the evaluation clip (its 2D: the exact projection plus 3 px noise in
place of MediaPipe's; no solver), plus the training frames themselves (nearest 0).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from pose3d import CACHE as POSE3D_CACHE, CLIPS, DATA, SAME_DEFINITION, SIZE, H36M_TO_SCHEMA  # noqa: E402
from pose3d import _mediapipe_track, clip_track, network_pose  # noqa: E402
from lifter_blend import AZIMUTHS, CACHE as BLEND_CACHE  # noqa: E402
from train_prior import GROUPS, RESIZE, _with_derived, resize_bones  # noqa: E402

from animacy import human  # noqa: E402
from animacy.capture.learned_lifter import load_weights, predict  # noqa: E402
from animacy.capture.lift import FREE, lift_track  # noqa: E402
from animacy.eval.pose import pa_mpjpe, procrustes_align  # noqa: E402

J = {n: k for k, n in enumerate(human.JOINTS)}
FREE_JOINTS = np.array([J[n] for n in FREE])
#: The renderer's vertical field of view (``CameraSpec(fov=50)`` in both benches), and
#: its focal length in pixels.
FOV_Y = 50.0
FOCAL = (SIZE[1] / 2) / np.tan(np.radians(FOV_Y) / 2)
#: Upper edges (mm) of the ``nearest``-distance bins.
BINS = (30.0, 40.0, 50.0, 60.0, np.inf)


def pa_errors(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """PA-MPJPE ``(...)`` of poses ``pred (..., J, 3)`` against ``truth`` (broadcast to
    them), each aligned by :func:`animacy.eval.pose.procrustes_align`, in the units of the input."""
    return np.linalg.norm(procrustes_align(pred, truth) - truth, axis=-1).mean(-1)


def descriptors(poses: np.ndarray) -> np.ndarray:
    """Rotation-, scale- and translation-invariant ``(F, P)``: the pairwise distances of
    the joints of ``poses (F, J, 3)`` divided by their root mean square."""
    upper = np.triu_indices(poses.shape[1], 1)
    dist = np.linalg.norm(poses[:, :, None] - poses[:, None], axis=-1)[:, upper[0], upper[1]]
    return dist / np.sqrt((dist ** 2).mean(1, keepdims=True))


def search_descriptors(poses: np.ndarray) -> np.ndarray:
    """:func:`descriptors` of the free joints when ``poses`` has the schema's 19 (the others
    are their means), of all joints otherwise: what the nearest-pose search compares."""
    return descriptors(poses[:, FREE_JOINTS if poses.shape[1] == len(human.JOINTS) else slice(None)])


@dataclass
class TrainingSet:
    """Training poses ``(N, J, 3)`` with their :func:`search_descriptors` and those
    descriptors' squared norms, made once for every search (:func:`training_set`)."""

    poses: np.ndarray
    desc: np.ndarray
    sq: np.ndarray


def training_set(poses: np.ndarray) -> TrainingSet:
    desc = search_descriptors(poses)
    return TrainingSet(poses, desc, (desc ** 2).sum(1))


def nearest_training(truth: np.ndarray, training: TrainingSet, candidates: int) -> np.ndarray:
    """For each pose of ``truth (F, J, 3)``: the PA-MPJPE ``(F,)`` of its nearest pose in
    ``training`` among the ``candidates`` nearest by :func:`descriptors`."""
    query = search_descriptors(truth)
    out = np.empty(len(truth))
    for start in range(0, len(truth), 32):
        q = query[start:start + 32]
        dist = training.sq[None] - 2 * q @ training.desc.T  # + |q|², the same along each row
        best = np.argpartition(dist, min(candidates, len(training.poses)) - 1, axis=1)[:, :candidates]
        out[start:start + len(q)] = pa_errors(training.poses[best], truth[start:start + len(q), None]).min(1)
    return out


def check_search(truth: np.ndarray, training: TrainingSet, candidates: int, count: int, seed: int = 0) -> dict:
    """``count`` random frames of ``truth`` aligned to every training pose: how often the
    prefiltered search found the same distance, its mean and its largest excess (m)."""
    rng = np.random.default_rng(seed)
    frames = rng.choice(len(truth), min(count, len(truth)), replace=False)
    exact = np.array([pa_errors(training.poses, truth[f]).min() for f in frames])
    found = nearest_training(truth[frames], training, candidates)
    return {"frames": len(frames), "agree": int(np.sum(found - exact < 1e-9)), "mean": float((found - exact).mean()),
            "worst": float((found - exact).max())}


def group_ratios(truth: np.ndarray, training: np.ndarray) -> dict[str, float]:
    """Per bone group of :data:`train_prior.RESIZE`: the mean over its bones of the
    clip's median length (``truth (F, 19, 3)``) over the training poses' median."""
    ratios: dict[str, list[float]] = {g: [] for g in GROUPS}
    for child, parent, g in RESIZE:
        def length(poses: np.ndarray) -> float:
            return float(np.median(np.linalg.norm(poses[:, J[child]] - poses[:, J[parent]], axis=-1)))
        ratios[g].append(length(truth) / length(training))
    return {g: float(np.mean(r)) for g, r in ratios.items()}


def project(cam: np.ndarray, focal: float) -> np.ndarray:
    """Exact keypoints ``(F, 19, 3)`` (pixels, confidence 1) of camera-space joints, the
    principal point at the image centre."""
    uv = focal * cam[..., :2] / cam[..., 2:] + np.array(SIZE) / 2
    return np.concatenate([uv, np.ones(cam.shape[:2] + (1,))], axis=-1)


def clip_rows(name: str, d: dict, training: TrainingSet, weights, candidates: int, solve: bool) -> dict:
    """Per-frame errors (mm) of one clip ``d`` (a bench cache: ``truth``, ``kp``, ``world``,
    ``stature``): ``nearest``, ``resized``, the network from both 2D inputs and, with
    ``solve``, both liftings; its ``proportions %`` and the median pixel distance of
    MediaPipe's 2D from the truth's projection (a few pixels when that projection is the
    renderer's camera)."""
    truth = d["truth"]
    true_kp = project(truth, FOCAL)
    ratios = group_ratios(truth, training.poses)
    mean_ratio = np.mean(list(ratios.values()))
    resized = resize_bones(training.poses[None], {g: np.array([r]) for g, r in ratios.items()})[0]
    row = {"clip": name, "nearest": 1000 * nearest_training(truth, training, candidates),
           "resized": 1000 * nearest_training(truth, training_set(resized), candidates),
           "proportions %": np.array([100 * max(abs(r / mean_ratio - 1) for r in ratios.values())]),
           "net MP 2D": 1000 * pa_errors(network_pose(weights, d["kp"]), truth),
           "net true 2D": 1000 * pa_errors(network_pose(weights, true_kp), truth)}
    if solve:
        stature = float(d["stature"])
        lifted = lift_track(clip_track(d["kp"], d["world"]), height=stature, lifter="learned")[0].joints3d
        exact = lift_track(clip_track(true_kp, None), height=stature, lifter="learned")[0].joints3d
        row["lifted"] = 1000 * pa_errors(lifted, truth)
        row["lifted true 2D"] = 1000 * pa_errors(exact, truth)
    gap = np.nanmedian(np.linalg.norm(true_kp[..., :2] - d["kp"][..., :2], axis=-1))
    row["2D gap px"] = np.array([gap])
    return row


COLUMNS = ("nearest", "resized", "proportions %", "net MP 2D", "net true 2D", "lifted", "lifted true 2D")


def print_table(title: str, rows: list[dict]) -> None:
    columns = [c for c in COLUMNS if c in rows[0]]
    print(f"\n## {title} (PA-MPJPE mm, mean over frames)\n")
    print("| clip | frames | " + " | ".join(columns) + " | MP 2D vs true 2D median px |")
    print("|---|---:|" + "---:|" * (len(columns) + 1))
    for row in rows:
        print(f"| {row['clip']} | {len(row['nearest'])} | " + " | ".join(f"{np.nanmean(row[c]):.1f}" for c in columns)
              + f" | {row['2D gap px'][0]:.1f} |")
    print(f"| **mean of clips** | {sum(len(r['nearest']) for r in rows)} | "
          + " | ".join(f"{np.mean([np.nanmean(r[c]) for r in rows]):.1f}" for c in columns) + " | |")


def print_bins(rows: list[dict]) -> list[dict]:
    """The network's error per ``nearest``-distance bin over the frames of ``rows``."""
    nearest = np.concatenate([r["nearest"] for r in rows])
    out = []
    print("\n### Frames of the synthetic and held-out clips by their nearest training pose\n")
    print("| nearest mm | frames | held-out share | nearest | resized | net MP 2D | net true 2D |\n"
          "|---|---:|---:|---:|---:|---:|---:|")
    held = np.concatenate([np.full(len(r["nearest"]), r["clip"].startswith("held-out")) for r in rows])
    low = 0.0
    for high in BINS:
        inside = (nearest >= low) & (nearest < high)
        if inside.any():
            cells = {c: float(np.nanmean(np.concatenate([r[c] for r in rows])[inside]))
                     for c in ("nearest", "resized", "net MP 2D", "net true 2D")}
            out.append({"range": (low, high), "frames": int(inside.sum()), **cells})
            print(f"| {low:g}–{high:g} | {inside.sum()} | {100 * held[inside].mean():.0f} % | "
                  + " | ".join(f"{v:.1f}" for v in cells.values()) + " |")
        low = high
    per_clip = np.array([[np.nanmean(r[c]) for c in ("nearest", "net MP 2D", "net true 2D")] for r in rows])
    print(f"\nAcross the {len(rows)} clips, correlation of the mean nearest distance with the network's error: "
          f"{np.corrcoef(per_clip[:, 0], per_clip[:, 1])[0, 1]:.2f} (MediaPipe 2D), "
          f"{np.corrcoef(per_clip[:, 0], per_clip[:, 2])[0, 1]:.2f} (true 2D).")
    return out


def h36m_rows(training: TrainingSet, weights, candidates: int) -> list[dict]:
    """The 4 Human3.6M frames on the 10 joints whose definitions agree."""
    from PIL import Image

    folder = DATA / "pose3d" / "h36m"
    npz = np.load(folder / "test_h36m_body3d.npz", allow_pickle=True)
    h_idx = list(H36M_TO_SCHEMA)
    s_idx = np.array([J[n] for n in H36M_TO_SCHEMA.values()])
    same = s_idx[SAME_DEFINITION]
    same_joints = training_set(training.poses[:, same])
    rows = []
    for k, rel in enumerate(npz["imgname"]):
        image = np.array(Image.open(folder / Path(str(rel)).name).convert("RGB"))
        track = _mediapipe_track(image[None], 50.0, static=True)
        if not track.detected[0]:
            continue
        truth = npz["S"][k, h_idx, :3][None]  # (1, 13, 3) in H36M_TO_SCHEMA order
        mediapipe = track.keypoints2d.copy()
        annotated = mediapipe.copy()
        annotated[0, s_idx, :2] = npz["part"][k, h_idx, :2]
        annotated[..., :2] = _with_derived(annotated[..., :2])  # pelvis, neck, spine, chest from hips and shoulders
        truth_same = truth[:, SAME_DEFINITION]
        rows.append({"clip": Path(str(rel)).stem,
                     "nearest": 1000 * nearest_training(truth_same, same_joints, candidates),
                     "net MP 2D": np.array([1000 * pa_mpjpe(predict(weights, mediapipe)[:, same], truth_same)]),
                     "net true 2D": np.array([1000 * pa_mpjpe(predict(weights, annotated)[:, same], truth_same)]),
                     "2D gap px": np.array([np.median(np.linalg.norm(mediapipe[0, same, :2] - annotated[0, same, :2],
                                                                     axis=-1))])})
    return rows


def training_poses(takes: list[np.ndarray]) -> np.ndarray:
    """Every frame of ``takes`` and its mirror image (x → −x, left ↔ right), ``(N, 19, 3)``."""
    poses = np.concatenate(takes).astype(float)
    return np.concatenate([poses, poses[:, human.MIRROR] * [-1.0, 1.0, 1.0]])


def quick(candidates: int, check: int) -> dict:
    """Two takes as training poses, a third seen by a virtual camera as the clip."""
    from train_prior import DATA as TAKES, cc_schema_positions

    takes = [cc_schema_positions(p) for p in sorted(TAKES.glob("*.bvh"))[:3]]
    training = training_set(training_poses(takes[:2]))
    world = takes[2][1:121:2]
    yaw = np.radians(40.0)
    rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    cam = ((world - world[:, J["pelvis"]].mean(0)) @ rot.T) * [1, -1, -1] + [0, 0.1, 4.5]
    noisy = project(cam, FOCAL)
    noisy[..., :2] += np.random.default_rng(0).normal(scale=3.0, size=noisy[..., :2].shape)
    rows = [clip_rows("held-out quick", {"truth": cam, "kp": noisy}, training, load_weights(), candidates, solve=False)]
    itself = nearest_training(training.poses[::50], training, candidates)
    print_table("Quick", rows)
    print(f"\nTraining frames against the training poses: nearest {1000 * itself.max():.4f} mm at most")
    searched = check_search(cam, training, candidates, check)
    print(f"Search check: {searched['agree']} of {searched['frames']} frames found the exact nearest pose "
          f"(excess {1000 * searched['mean']:.2f} mm on average, {1000 * searched['worst']:.2f} at most)")
    return {"rows": rows, "self": itself, "check": searched}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--candidates", type=int, default=4096, help="prefiltered training poses aligned per frame")
    parser.add_argument("--check", type=int, default=40, help="random frames checked against every training pose")
    parser.add_argument("--quick", action="store_true", help="a small self-contained run (the test)")
    args = parser.parse_args(argv)
    if args.quick:
        return quick(args.candidates, args.check)
    from train_prior import load_takes

    train, validation = load_takes()
    training, weights = training_set(training_poses(train)), load_weights()
    print(f"training poses: {len(training.poses)} (every frame of {len(train)} takes and its mirror image)")
    sets = {"synthetic": [(f"{name} az{az:g}", POSE3D_CACHE / f"{name}_az{az:g}.npz", "bench/pose3d.py")
                          for name, _, _, azimuths in CLIPS for az in azimuths],
            "held_out": [(f"held-out take{k} az{az:g}", BLEND_CACHE / f"take{k}_az{az:g}.npz", "bench/lifter_blend.py")
                         for k in range(3) for az in AZIMUTHS]}
    rows, truths = {}, []
    for key, clips in sets.items():
        rows[key] = []
        for name, path, bench in clips:
            if not path.exists():
                sys.exit(f"error: {path}: not cached; run {bench} first")
            data = dict(np.load(path))
            truths.append(data["truth"])
            rows[key].append(clip_rows(name, data, training, weights, args.candidates, solve=True))
    synthetic, held_out = rows["synthetic"], rows["held_out"]
    print_table("Synthetic evaluation clips (bench/pose3d.py)", synthetic)
    print_table("Held-out CMU takes (bench/lifter_blend.py), for comparison", held_out)
    bins = print_bins(synthetic + held_out)
    h36m = h36m_rows(training, weights, args.candidates)
    print_table("Human3.6M frames, 10 same-definition joints", h36m)
    searched = check_search(np.concatenate(truths), training, args.candidates, args.check)
    print(f"\nSearch check: {searched['agree']} of {searched['frames']} random frames of those clips found the exact "
          f"nearest pose (excess {1000 * searched['mean']:.2f} mm on average, {1000 * searched['worst']:.2f} at most)")
    return {"synthetic": synthetic, "held_out": held_out, "bins": bins, "h36m": h36m, "check": searched}


if __name__ == "__main__":
    main()
