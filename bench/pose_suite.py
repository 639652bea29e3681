"""The fixed synthetic pose suite: render it once, run any tracker over it, print one table.

    .venv/bin/python bench/pose_suite.py [--tracker NAME=module:function ...] [--rerender]
                                         [--views front,45,side,back] [--clips 131_01,131_02]
                                         [--seeds 0,1] [--overlays] [--generated]

The suite is the two CMU clips in ``../shared/data/mocap/`` × 4 views (front 0°, 45°,
side 90°, back 180° of azimuth from the performer's mean facing; elevation 5°, fov 50°,
distance framed automatically) × 2 seeds (outfit, lighting; seed 0 on a gradient
background, seed 1 on smooth coloured noise), rendered at 640×480, 30 fps, into
``bench/out/pose_suite/<clip>_<view>_s<seed>/{video.mp4,truth.json}`` (reused unless
``--rerender``).

A tracker is any callable ``tracker(video_path) -> PoseTrack`` (schema joints); give it
as ``module:function`` (optionally ``NAME=module:function``), repeatable. The default is
plain MediaPipe (``animacy.capture.baseline:mediapipe_track_video``: the full model in
video mode with its own smoothing).

Columns: detection rate (frames with a detection / frames); mean 2D error over all 19
joints of detected frames and over the joints not occluded in the truth (px); PCK at
5 % of the person's height; 2D acceleration error (px/frame²); MPJPE and PA-MPJPE (mm)
of the tracker's 3D — ``joints3d`` if it has them, else ``detector3d`` (MediaPipe's
world landmarks) — against the truth in camera coordinates, both pelvis-centred.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from animacy.eval.pose import acceleration_error, mean_2d_error, mpjpe, pa_mpjpe, pck  # noqa: E402
from animacy.io.posetrack_json import read_posetrack  # noqa: E402
from animacy.posetrack import PoseTrack  # noqa: E402

MOCAP = ROOT.parent / "shared" / "data" / "mocap"
OUT = ROOT / "bench" / "out" / "pose_suite"
CLIPS = {"131_01": "cmu_131_01_scaled.bvh", "131_02": "cmu_131_02_scaled.bvh"}
VIEWS = {"front": 0.0, "45": 45.0, "side": 90.0, "back": 180.0}
SEEDS = (0, 1)
BACKGROUND_OF_SEED = {0: "gradient", 1: "noise"}
GENERATED = ("walk", "turn", "wave", "jump", "crouch")
DEFAULT_TRACKER = "mediapipe=animacy.capture.baseline:mediapipe_track_video"


@dataclass
class SuiteClip:
    """One rendered case of the suite."""

    name: str
    clip: str
    view: str
    seed: int
    video: Path
    truth: PoseTrack


def render_case(clip: str, view: str, seed: int, out_dir: Path) -> None:
    """Render one case to ``out_dir/video.mp4`` and ``out_dir/truth.json``; ``clip`` is a
    key of :data:`CLIPS` or ``gen_<kind>`` for a 4 s generated motion."""
    from animacy.io.bvh import read_bvh
    from animacy.synth import CameraSpec, generate_motion, render_clip

    if clip.startswith("gen_"):
        motion = generate_motion(clip[4:], seconds=4.0, fps=30.0, seed=seed)
    else:
        motion = read_bvh(MOCAP / CLIPS[clip])
    render_clip(motion, out_dir, seed=seed, camera=CameraSpec(VIEWS[view], 5.0, None, 50.0),
                size=(640, 480), fps=30.0, background=BACKGROUND_OF_SEED.get(seed, "gradient"))


def load_suite(clips=tuple(CLIPS), views=tuple(VIEWS), seeds=SEEDS, rerender: bool = False,
               out: Path = OUT, verbose: bool = True) -> list[SuiteClip]:
    """The suite's cases, rendering those missing (or all with ``rerender``)."""
    cases = []
    for clip in clips:
        for view in views:
            for seed in seeds:
                name = f"{clip}_{view}_s{seed}"
                folder = out / name
                if rerender or not (folder / "video.mp4").exists() or not (folder / "truth.json").exists():
                    start = time.perf_counter()
                    render_case(clip, view, seed, folder)
                    if verbose:
                        print(f"rendered {name} in {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
                cases.append(SuiteClip(name, clip, view, seed, folder / "video.mp4", read_posetrack(folder / "truth.json")))
    return cases


def load_tracker(spec: str) -> tuple[str, Callable[[Path], PoseTrack]]:
    """``[NAME=]module:function`` → (name, callable)."""
    name, _, target = spec.rpartition("=")
    module, _, function = target.partition(":")
    if not module or not function:
        raise SystemExit(f"--tracker {spec!r}: expected [NAME=]module:function")
    fn = getattr(importlib.import_module(module), function)
    return (name or function), fn


def occlusion_mask(truth: PoseTrack) -> np.ndarray:
    """``(F, 19)`` True where the truth marks a joint visible (not occluded, in view)."""
    extras = truth.meta.get("frame_extras") or [{} for _ in range(truth.num_frames)]
    occ = np.array([e.get("occluded", [False] * len(truth.joints)) for e in extras], bool)
    inside = np.array([e.get("in_view", [True] * len(truth.joints)) for e in extras], bool)
    return ~occ & inside


def evaluate(track: PoseTrack, truth: PoseTrack) -> dict:
    """Metrics of one tracked clip against its truth (see the module docstring)."""
    frames = min(track.num_frames, truth.num_frames)
    det = track.detected[:frames]
    kp = np.where(det[:, None, None], track.keypoints2d[:frames, :, :2], np.nan)
    gt = truth.keypoints2d[:frames, :, :2]
    height = np.nanmax(gt[..., 1], 1) - np.nanmin(gt[..., 1], 1)
    visible = occlusion_mask(truth)[:frames]
    pred3d = track.joints3d if track.joints3d is not None else track.detector3d
    row = {
        "detected": float(det.mean()),
        "err2d": mean_2d_error(kp, gt),
        "err2d_visible": mean_2d_error(kp, gt, mask=visible),
        "pck05": pck(kp, gt, 0.05 * height),
        "accel2d": acceleration_error(kp, gt, root=None),
        "mpjpe": float("nan"),
        "pa_mpjpe": float("nan"),
    }
    if pred3d is not None and truth.joints3d is not None:
        p3 = np.where(det[:, None, None], pred3d[:frames], np.nan)
        row["mpjpe"] = 1000 * mpjpe(p3, truth.joints3d[:frames], root=0)
        row["pa_mpjpe"] = 1000 * pa_mpjpe(p3, truth.joints3d[:frames])
    return row


COLUMNS = [("detected", "detected", "{:.1%}"), ("err2d", "2D err px", "{:.1f}"),
           ("err2d_visible", "2D err visible px", "{:.1f}"), ("pck05", "PCK@0.05h", "{:.3f}"),
           ("accel2d", "acc err px/f²", "{:.2f}"), ("mpjpe", "MPJPE mm", "{:.0f}"), ("pa_mpjpe", "PA-MPJPE mm", "{:.0f}")]


def _table_row(label: list[str], row: dict) -> str:
    return "| " + " | ".join(label + [fmt.format(row[key]) for key, _, fmt in COLUMNS]) + " |"


def save_overlays(case: SuiteClip, track: PoseTrack, out: Path, count: int = 3) -> list[Path]:
    """PNGs of ``count`` frames with the truth (thick; left limbs orange, right blue) and
    the tracker (thin, magenta/cyan) drawn over."""
    from PIL import Image, ImageDraw

    from animacy.human import JOINTS, PARENT
    from animacy.io.video import read_frames

    bones = [(JOINTS.index(c), JOINTS.index(p)) for c, p in PARENT.items() if p is not None]
    wanted = set(np.linspace(0, case.truth.num_frames - 1, count + 2).astype(int)[1:-1].tolist())
    paths = []
    for f, (_, rgb) in enumerate(read_frames(case.video)):
        if f not in wanted:
            continue
        im = Image.fromarray(rgb)
        draw = ImageDraw.Draw(im)
        for kp, width, colours in ((case.truth.keypoints2d[f], 3, ((255, 140, 0), (0, 120, 255), (255, 255, 255))),
                                   (track.keypoints2d[f] if f < track.num_frames and track.detected[f] else None, 1,
                                    ((255, 0, 255), (0, 255, 220), (220, 220, 220)))):
            if kp is None:
                continue
            for c, p in bones:
                name = JOINTS[c]
                colour = colours[0] if name.startswith("left_") else colours[1] if name.startswith("right_") else colours[2]
                if np.isfinite(kp[[c, p], :2]).all():
                    draw.line([tuple(kp[p, :2]), tuple(kp[c, :2])], fill=colour, width=width)
        path = out / f"{case.name}_f{f:03d}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        im.save(path)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tracker", action="append", help=f"[NAME=]module:function (default {DEFAULT_TRACKER})")
    ap.add_argument("--clips", default=",".join(CLIPS))
    ap.add_argument("--views", default=",".join(VIEWS))
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--rerender", action="store_true", help="render every case again")
    ap.add_argument("--overlays", action="store_true", help="save 3 frames per case with truth and tracker drawn")
    ap.add_argument("--generated", action="store_true",
                    help="instead of the CMU clips, the generated motions (gen_walk, gen_turn, ...; 4 s each)")
    args = ap.parse_args(argv)
    trackers = [load_tracker(s) for s in (args.tracker or [DEFAULT_TRACKER])]
    clips = [f"gen_{k}" for k in GENERATED] if args.generated else args.clips.split(",")
    cases = load_suite(clips, args.views.split(","), [int(s) for s in args.seeds.split(",")],
                       rerender=args.rerender)
    header = ["clip", "view", "seed", "tracker"] + [title for _, title, _ in COLUMNS] + ["s"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * 4 + "---:|" * (len(COLUMNS) + 1))
    rows: dict = {}
    for case in cases:
        for name, tracker in trackers:
            start = time.perf_counter()
            track = tracker(case.video)
            seconds = time.perf_counter() - start
            row = evaluate(track, case.truth)
            rows.setdefault((name, case.view), []).append(row)
            print(_table_row([case.clip, case.view, str(case.seed), name], row)[:-2] + f" | {seconds:.0f} |", flush=True)
            if args.overlays:
                save_overlays(case, track, OUT / "overlays" / name)
    print("\nMean per view (both clips, all seeds):\n")
    print("| view | tracker | " + " | ".join(title for _, title, _ in COLUMNS) + " |")
    print("|---|---|" + "---:|" * len(COLUMNS))
    for (name, view), group in sorted(rows.items(), key=lambda kv: (kv[0][0], list(VIEWS).index(kv[0][1]))):
        mean = {key: float(np.nanmean([g[key] for g in group])) for key, _, _ in COLUMNS}
        print(_table_row([view, name], mean))


if __name__ == "__main__":
    main()
