"""3D lifting quality: raw MediaPipe world landmarks vs animacy, side by side.

    .venv/bin/python bench/pose3d.py [--synthetic-only | --h36m-only] [--fresh] [--lifter mediapipe|learned|both]
        [--ablation WEIGHTS.npz ...]

* Synthetic truth: motions (CMU 131 walks from ``../shared/data/mocap/`` and procedural
  ones from :mod:`animacy.synth.motions`) rendered by :func:`animacy.synth.clip.render_clip`
  from several cameras (front, oblique, side), 640×480, 30 fps. MediaPipe Pose
  (``model_complexity=1``, video mode, its own smoothing) runs on the rendered frames;
  its 2D landmarks and world landmarks, mapped to the schema, are the tracker output
  lifted by :func:`animacy.capture.lift.lift_track` (no intrinsics given: the focal
  length is estimated; ``--height`` is the mannequin's true stature).
  Metrics (:mod:`animacy.eval.pose`): MPJPE after root (pelvis) alignment, PA-MPJPE
  (per-frame Procrustes), acceleration error (mm/frame², root-aligned), bone-length
  coefficient of variation (schema parent links), foot skate (mean horizontal speed
  of the toe tip while the truth says the foot is planted). Raw MediaPipe is
  pelvis-centred, so for foot skate it is placed on the *true* pelvis trajectory in the
  true world (generous to it); animacy is measured in its own y-up world frame.
* Human3.6M: the 4 frames in ``../shared/data/pose3d/h36m/`` (static-image MediaPipe,
  each frame lifted alone). H36M's 17 joints are compared on the 13 it shares with the
  schema: pelvis (H36M 0, the root, ≈ mid-hips) ↔ pelvis, hips 4/1, knees 5/2,
  ankles 6/3, shoulders 11/14, elbows 12/15, wrists 13/16 (left/right). H36M's hip joints
  are not MediaPipe's: in these frames its pelvis (their midpoint) sits 0.14-0.17 torso
  lengths (≈ 6-8 cm) higher in the image than MediaPipe's, and they are 0.24-0.29 m apart against
  MediaPipe's 0.17-0.22 m, so the pelvis and hips carry a definition offset that no
  lifting removes; PA-MPJPE is also printed over the 10 joints whose definitions
  agree (knees, ankles, shoulders, elbows, wrists). H36M's spine, thorax, neck/nose
  and head top have no schema counterpart (the schema's neck is the shoulders'
  midpoint, its head the ears' midpoint) and are not compared.
* Speed: lifting time per frame (wall and process CPU time) over all synthetic clips, per
  lifter, and of the learned network alone (``learned net``).
* ``--lifter`` (default ``both``): the solver's 3D prior, MediaPipe's world landmarks
  (rows ``animacy``) and/or the learned lifter (:mod:`animacy.capture.learned_lifter`,
  rows ``animacy learned``; its raw network output is the ``learned net`` row).
  ``--ablation`` instead scores the raw output of other learned-lifter weights (from
  ``bench/train_prior.py`` with ablation flags) on the same clips, the shipped ones first.

MediaPipe results are cached in ``bench/out/pose3d_cache/`` (``--fresh`` recomputes).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy import human  # noqa: E402
from animacy.capture import ground  # noqa: E402
from animacy.capture.landmarks import schema_from_mediapipe  # noqa: E402
from animacy.capture.lift import lift_track  # noqa: E402
from animacy.eval.pose import acceleration_error, bone_length_cv, foot_skate, mpjpe, pa_mpjpe  # noqa: E402
from animacy.posetrack import PoseTrack  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
OUT = ROOT / "bench" / "out"
CACHE = OUT / "pose3d_cache"
FPS = 30.0
SIZE = (640, 480)
J = {n: k for k, n in enumerate(human.JOINTS)}
BONES = np.array([(p, c) for c, p in enumerate(human.PARENTS) if p >= 0])
TOES = (J["left_foot"], J["right_foot"])
#: Row name of the solver's output with each lifter's prior.
METHOD = {"mediapipe": "animacy", "learned": "animacy learned"}

#: (name, motion source, source frames or seconds, camera azimuths)
CLIPS = [
    ("cmu131_01", "mocap/cmu_131_01_scaled.bvh", (0, 480), (20, 90)),
    ("cmu131_02", "mocap/cmu_131_02_scaled.bvh", (0, 480), (45, 160)),
    ("walk_turn", "walk", 4.0, (0, 90)),
    ("wave", "wave", 3.0, (30, 90)),
    ("crouch", "crouch", 3.0, (0, 60)),
    ("jump", "jump", 3.0, (45, 100)),
]


def _motion(source: str, span):
    if source.endswith(".bvh"):
        from animacy.io.bvh import read_bvh

        return read_bvh(DATA / source).slice(*span)
    from animacy.synth.motions import generate_motion

    return generate_motion(source, seconds=span, fps=FPS, seed=3, turn_rate=0.4 if source == "walk" else 0.0)


def _mediapipe_track(frames: np.ndarray, fps: float, static: bool = False) -> PoseTrack:
    """MediaPipe Pose (full model) on RGB frames ``(F, H, W, 3)`` → schema PoseTrack."""
    import mediapipe as mp

    count, height, width = frames.shape[:3]
    kp = np.full((count, 19, 3), np.nan)
    world = np.full((count, 19, 3), np.nan)
    with mp.solutions.pose.Pose(static_image_mode=static, model_complexity=1) as pose:
        for f, rgb in enumerate(frames):
            res = pose.process(np.ascontiguousarray(rgb))
            if res.pose_landmarks is None:
                continue
            lm = np.array([[p.x * width, p.y * height] for p in res.pose_landmarks.landmark])
            vis = np.array([p.visibility for p in res.pose_landmarks.landmark])
            joints, conf = schema_from_mediapipe(lm, vis)
            kp[f] = np.concatenate([joints, conf[:, None]], axis=1)
            world[f] = schema_from_mediapipe(np.array([[p.x, p.y, p.z] for p in res.pose_world_landmarks.landmark]))[0]
    return PoseTrack(fps=fps, width=width, height=height, joints=list(human.JOINTS), times=np.arange(count) / fps,
                     detected=np.isfinite(kp[..., 0]).all(1), keypoints2d=kp, detector3d=world)


def _clip_data(name: str, source: str, span, azimuth: float, fresh: bool) -> dict:
    path = CACHE / f"{name}_az{azimuth:g}.npz"
    if path.exists() and not fresh:
        return dict(np.load(path))
    from animacy.synth.clip import render_clip
    from animacy.synth.scene import CameraSpec

    clip = render_clip(_motion(source, span), seed=7, camera=CameraSpec(azimuth=azimuth, elevation=8.0, fov=50.0),
                       size=SIZE, fps=FPS, keep_frames=True)
    track = _mediapipe_track(clip.frames, FPS)
    cam = clip.truth.meta["camera"]
    data = {"truth": clip.truth.joints3d, "kp": track.keypoints2d, "world": track.detector3d,
            "R": np.array(cam["R"]), "t": np.array(cam["t"]), "fx": cam["fx"], "stature": clip.truth.meta["performer_height"]}
    CACHE.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    return data


def network_pose(weights, kp: np.ndarray) -> np.ndarray:
    """The raw network of ``weights`` on keypoints ``kp (F, 19, 3)``, its frames without
    every joint seen filled from the nearest seen one (:func:`_filled`)."""
    from animacy.capture.learned_lifter import predict

    net = predict(weights, kp)
    net[~np.isfinite(kp[..., 0]).all(1)] = np.nan
    return _filled(net)


def clip_track(kp: np.ndarray, world: np.ndarray | None) -> PoseTrack:
    """A cached clip's track: keypoints ``kp (F, 19, 3)`` (detected where every joint is
    seen) and MediaPipe's landmarks ``world`` or None, at the benches' rate and size."""
    return PoseTrack(fps=FPS, width=SIZE[0], height=SIZE[1], joints=list(human.JOINTS), times=np.arange(len(kp)) / FPS,
                     detected=np.isfinite(kp[..., 0]).all(1), keypoints2d=kp, detector3d=world)


def _to_world(points_cam: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    return (points_cam - trans) @ rot  # p_world = Rᵀ (p_cam - t)


def _filled(a: np.ndarray) -> np.ndarray:
    """Undetected frames are filled by the nearest detected one (raw MediaPipe has none)."""
    out = a.copy()
    ok = np.isfinite(a).all(axis=(1, 2))
    idx = np.arange(len(a))
    nearest = np.flatnonzero(ok)[np.clip(np.searchsorted(np.flatnonzero(ok), idx), 0, ok.sum() - 1)]
    out[~ok] = a[nearest[~ok]]
    return out


def synthetic(fresh: bool, lifters: list[str]) -> dict[str, tuple[float, float, int]]:
    print("## Synthetic truth (MediaPipe on rendered mocap; 640x480, 30 fps)\n")
    print("| clip | azimuth | method | MPJPE mm | PA-MPJPE mm | accel err mm/f² | bone CV % | foot skate mm/f | focal err % |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|")
    rows: dict[str, list] = {"mediapipe": []} | {f"{METHOD[lifter]}": [] for lifter in lifters}
    if "learned" in lifters:
        from animacy.capture.learned_lifter import load_weights

        rows["learned net"] = []
        weights = load_weights()
    still_accel = []  # a motionless prediction's acceleration error = the truth's own mean acceleration
    speed = {lifter: [0.0, 0.0, 0] for lifter in lifters}  # wall s, CPU s, frames (and the network alone)
    for name, source, span, azimuths in CLIPS:
        for az in azimuths:
            d = _clip_data(name, source, span, az, fresh)
            truth, kp, raw = d["truth"], d["kp"], d["world"]
            count = len(truth)
            track = clip_track(kp, raw)
            solved = {}
            for lifter in lifters:
                t0, c0 = time.perf_counter(), time.process_time()
                solved[lifter] = lift_track(track, height=float(d["stature"]), lifter=lifter)
                speed[lifter][0] += time.perf_counter() - t0
                speed[lifter][1] += time.process_time() - c0
                speed[lifter][2] += count
            still_accel.append(1000 * acceleration_error(np.repeat(truth[:1], count, axis=0), truth))
            truth_world = _to_world(truth, d["R"], d["t"])
            truth_world = truth_world - [0, np.percentile(truth_world[:, TOES, 1], 2), 0]
            contacts = ground.foot_contacts(truth_world, FPS)
            raw_f = _filled(raw)
            raw_world = _to_world(raw_f + truth[:, [J["pelvis"]]], d["R"], d["t"])
            methods = [("mediapipe", raw_f, raw_world, float("nan"))]
            for lifter, (lifted, motion) in solved.items():
                focal_err = 100 * (lifted.meta["camera"]["fx"] / float(d["fx"]) - 1)
                methods.append((METHOD[lifter], lifted.joints3d, motion.world_positions(), focal_err))
            if "learned" in lifters:
                t0, c0 = time.perf_counter(), time.process_time()
                net = network_pose(weights, kp)
                speed["learned net"] = [a + b for a, b in zip(speed.get("learned net", [0.0, 0.0, 0]),
                                                              (time.perf_counter() - t0, time.process_time() - c0, count))]
                methods.append(("learned net", net, _to_world(net + truth[:, [J["pelvis"]]], d["R"], d["t"]),
                                float("nan")))
            for method, cam_joints, world_joints, fe in methods:
                row = [1000 * mpjpe(cam_joints, truth), 1000 * pa_mpjpe(cam_joints, truth),
                       1000 * acceleration_error(cam_joints, truth), 100 * bone_length_cv(cam_joints, BONES),
                       1000 * foot_skate(world_joints, contacts, TOES), fe]
                rows[method].append(row)
                print(f"| {name} | {az:g} | {method} | " + " | ".join(f"{v:.1f}" if k != 3 else f"{v:.2f}"
                                                               for k, v in enumerate(row)) + " |", flush=True)
    print("\n### Mean over clips\n")
    print("| method | MPJPE mm | PA-MPJPE mm | accel err mm/f² | bone CV % | foot skate mm/f |")
    print("|---|---:|---:|---:|---:|---:|")
    means = {m: np.nanmean(np.array(r)[:, :5], axis=0) for m, r in rows.items()}  # the focal error is per clip only
    for method, m in means.items():
        print(f"| {method} | {m[0]:.1f} | {m[1]:.1f} | {m[2]:.2f} | {m[3]:.2f} | {m[4]:.2f} |")
    a, b = means[METHOD[lifters[0]]], means["mediapipe"]
    print(f"\n{METHOD[lifters[0]]} vs raw: PA-MPJPE {100 * (1 - a[1] / b[1]):+.0f} % lower, accel error {100 * (1 - a[2] / b[2]):+.0f} % "
          f"lower, foot skate {100 * (1 - a[4] / b[4]):+.0f} % lower (targets: 30, 80, 50); bone CV {a[3]:.3f} % "
          f"(target < 1 %). fps {FPS:g}: 1 mm/frame² = {FPS ** 2 / 1000:.2f} m/s².")
    print(f"Reference: a motionless pose (the first true frame held) scores accel error {np.mean(still_accel):.2f} "
          "mm/f² (the truth's own mean acceleration); below it a method tracks real motion, not just less jitter.")
    return {lifter: tuple(v) for lifter, v in speed.items()}


def ablation(paths: list[Path]) -> None:
    """The raw network of each weights file (shipped first) on the cached synthetic clips."""
    from animacy.capture.learned_lifter import WEIGHTS, load_weights

    print("## Ablation: the learned network alone (no solver), mean over the synthetic clips\n")
    print("| weights | window | MPJPE mm | PA-MPJPE mm | accel err mm/f² |\n|---|---:|---:|---:|---:|")
    clips = [_clip_data(name, source, span, az, False) for name, source, span, azimuths in CLIPS for az in azimuths]
    for path in [WEIGHTS, *paths]:
        weights = load_weights(path)
        rows = []
        for d in clips:
            net = network_pose(weights, d["kp"])
            rows.append([1000 * f(net, d["truth"]) for f in (mpjpe, pa_mpjpe, acceleration_error)])
        m = np.mean(rows, axis=0)
        print(f"| {path.name} | {weights.window} | {m[0]:.1f} | {m[1]:.1f} | {m[2]:.2f} |", flush=True)


H36M_TO_SCHEMA = {0: "pelvis", 4: "left_hip", 5: "left_knee", 6: "left_ankle", 1: "right_hip", 2: "right_knee",
                  3: "right_ankle", 11: "left_shoulder", 12: "left_elbow", 13: "left_wrist", 14: "right_shoulder",
                  15: "right_elbow", 16: "right_wrist"}
#: Positions (in ``H36M_TO_SCHEMA`` order) of the joints whose H36M and MediaPipe definitions agree.
SAME_DEFINITION = [k for k, name in enumerate(H36M_TO_SCHEMA.values())
                   if name != "pelvis" and not name.endswith("_hip")]


def h36m(lifters: list[str]) -> None:
    from PIL import Image

    folder = DATA / "pose3d" / "h36m"
    npz = np.load(folder / "test_h36m_body3d.npz", allow_pickle=True)
    h_idx = list(H36M_TO_SCHEMA)
    s_idx = [J[n] for n in H36M_TO_SCHEMA.values()]
    print("\n## Human3.6M frames (13 shared joints, pelvis-aligned)\n")
    print("| frame | method | MPJPE mm | PA-MPJPE mm | PA-MPJPE 10 joints mm | focal px |")
    print("|---|---|---:|---:|---:|---:|")
    res: dict[str, list] = {"mediapipe": []} | {METHOD[lifter]: [] for lifter in lifters}
    for k, rel in enumerate(npz["imgname"]):
        image = np.array(Image.open(folder / Path(str(rel)).name).convert("RGB"))
        track = _mediapipe_track(image[None], 50.0, static=True)
        truth = npz["S"][k, h_idx, :3][None]
        if not track.detected[0]:
            print(f"| {Path(str(rel)).stem} | mediapipe | not detected | | | |")
            continue
        solved = {METHOD[lifter]: lift_track(track, lifter=lifter)[0] for lifter in lifters}
        for method, pred in [("mediapipe", track.detector3d)] + [(m, t.joints3d) for m, t in solved.items()]:
            p = pred[:, s_idx]
            row = [1000 * mpjpe(p, truth), 1000 * pa_mpjpe(p, truth),
                   1000 * pa_mpjpe(p[:, SAME_DEFINITION], truth[:, SAME_DEFINITION])]
            res[method].append(row)
            focal = f"{solved[method].meta['camera']['fx']:.0f}" if method in solved else ""
            print(f"| {Path(str(rel)).stem} | {method} | {row[0]:.1f} | {row[1]:.1f} | {row[2]:.1f} | {focal} |")
    for method, r in res.items():
        if r:
            m = np.mean(r, axis=0)
            print(f"| **mean** | {method} | {m[0]:.1f} | {m[1]:.1f} | {m[2]:.1f} | |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--synthetic-only", action="store_true")
    parser.add_argument("--h36m-only", action="store_true")
    parser.add_argument("--fresh", action="store_true", help="recompute cached MediaPipe results")
    parser.add_argument("--lifter", choices=["mediapipe", "learned", "both"], default="both",
                        help="the solver's 3D prior (default: both, in the same run)")
    parser.add_argument("--ablation", type=Path, nargs="+", metavar="WEIGHTS", help="score these lifter weights only")
    args = parser.parse_args()
    if args.ablation:
        ablation(args.ablation)
        return
    lifters = ["mediapipe", "learned"] if args.lifter == "both" else [args.lifter]
    if not args.h36m_only:
        for lifter, (wall, cpu, frames) in synthetic(args.fresh, lifters).items():
            print(f"\nLifting speed ({lifter}): {1000 * wall / frames:.2f} ms/frame wall, {1000 * cpu / frames:.2f} "
                  f"ms/frame process CPU, over {frames} frames (target ≤ 5 ms/frame on 2 cores).")
    if not args.synthetic_only:
        h36m(lifters)


if __name__ == "__main__":
    main()
