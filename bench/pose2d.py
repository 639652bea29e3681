"""2D pose tracking quality: plain MediaPipe vs animacy, side by side.

    .venv/bin/python bench/pose2d.py [--real-only | --synthetic-only]

* Synthetic truth (:func:`animacy.synth.clip.render_clip` of the procedural motions walk,
  wave, crouch and turn, each from the front, the side and the back): mean 2D error (px),
  error on joints the truth marks occluded, PCK@0.05 of the person's box height per
  joint group, left/right swap rate, 2D acceleration error (px/frame²). Also the demo's
  performer (:func:`animacy.pipeline.demo_video`: a 10 s walk on a circle seen from the
  front, the side and the back in turn, ~120 px tall), view ``circle``.
* Real videos in ``../shared/data/video/`` (no truth): detection rate, swap events found
  by the symmetric-consistency check, jitter (mean 2D acceleration, px/frame²), and an
  overlay video per clip in ``bench/out/<clip>_overlay.mp4`` (animacy thick, MediaPipe
  thin; left limbs warm colours, right limbs cool).

Trackers: ``mediapipe`` = ``mediapipe.solutions.pose`` (full model, video mode, its own
landmark smoothing: the default loop); ``mediapipe-raw`` = the same without smoothing;
``animacy`` = :func:`animacy.capture.tracking.track_video`.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy import human  # noqa: E402
from animacy.capture.baseline import mediapipe_track_video  # noqa: E402
from animacy.capture.tracking import track_video  # noqa: E402
from animacy.eval.pose import acceleration_error, jitter_2d, swap_events, swap_rate  # noqa: E402
from animacy.io.video import VideoWriter, read_frames  # noqa: E402

VIDEO_DIR = ROOT.parent / "shared" / "data" / "video"
OUT = ROOT / "bench" / "out"

TRACKERS = {
    "mediapipe": lambda p: mediapipe_track_video(p, smooth=True),
    "mediapipe-raw": lambda p: mediapipe_track_video(p, smooth=False),
    "animacy": lambda p: track_video(p),
}

GROUPS = {
    "head/torso": ["pelvis", "spine", "chest", "neck", "head", "left_shoulder", "right_shoulder", "left_hip", "right_hip"],
    "arms": ["left_elbow", "right_elbow", "left_wrist", "right_wrist"],
    "legs": ["left_knee", "right_knee", "left_ankle", "right_ankle", "left_foot", "right_foot"],
}

BONES = [(human.JOINTS.index(c), human.JOINTS.index(p)) for c, p in human.PARENT.items() if p is not None]


def _side_colour(name: str, thick: bool) -> tuple[int, int, int]:
    if name.startswith("left_"):
        return (255, 120, 0) if thick else (255, 60, 200)
    if name.startswith("right_"):
        return (0, 160, 255) if thick else (0, 255, 200)
    return (255, 255, 255) if thick else (200, 200, 200)


def draw_pose(rgb: np.ndarray, kp: np.ndarray, thick: bool) -> None:
    """Draw schema joints ``(19, >=2)`` px on ``rgb`` in place."""
    if not np.isfinite(kp[:, :2]).all():
        return
    width = max(2, rgb.shape[0] // 180) if thick else 1
    for c, p in BONES:
        a, b = tuple(int(v) for v in kp[c, :2]), tuple(int(v) for v in kp[p, :2])
        cv2.line(rgb, a, b, _side_colour(human.JOINTS[c], thick), width, cv2.LINE_AA)
    for j, name in enumerate(human.JOINTS):
        cv2.circle(rgb, tuple(int(v) for v in kp[j, :2]), width + 1, _side_colour(name, thick), -1, cv2.LINE_AA)


def write_overlay(video: Path, tracks: dict, path: Path, max_height: int = 720) -> None:
    """Overlay animacy (thick) and MediaPipe (thin) on the video."""
    ours, theirs = tracks["animacy"], tracks["mediapipe"]
    with VideoWriter(path, fps=ours.fps) as out:
        for f, (_, rgb) in enumerate(read_frames(video)):
            img = rgb.copy()
            draw_pose(img, theirs.keypoints2d[f], thick=False)
            draw_pose(img, ours.keypoints2d[f], thick=True)
            cv2.putText(img, f"{f}  thick: animacy  thin: mediapipe  (warm = left)", (10, 30),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
            if img.shape[0] > max_height:
                s = max_height / img.shape[0]
                img = cv2.resize(img, (round(img.shape[1] * s) // 2 * 2, max_height), interpolation=cv2.INTER_AREA)
            out.write(img)


def real_videos() -> None:
    print("\n## Real videos (no truth)\n")
    print("| clip | tracker | frames | detected | swap events | jitter px/frame² | jitter ‰ height | time s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for video in sorted(VIDEO_DIR.iterdir()):
        tracks = {}
        for name, fn in TRACKERS.items():
            t0 = time.perf_counter()
            tr = fn(video)
            dt = time.perf_counter() - t0
            tracks[name] = tr
            kp = np.where(tr.detected[:, None, None], tr.keypoints2d, np.nan)
            events = int(swap_events(kp, tr.joints).sum())
            jit = jitter_2d(kp)
            height = np.nanmedian(np.nanmax(kp[..., 1], 1) - np.nanmin(kp[..., 1], 1))
            print(f"| {video.name} | {name} | {tr.num_frames} | {tr.detected.mean():.1%} | {events} | "
                  f"{jit:.2f} | {1000 * jit / height:.2f} | {dt:.1f} |", flush=True)
        OUT.mkdir(parents=True, exist_ok=True)
        write_overlay(video, tracks, OUT / f"{video.stem}_overlay.mp4")


def _height(kp: np.ndarray) -> np.ndarray:
    return np.nanmax(kp[..., 1], 1) - np.nanmin(kp[..., 1], 1)


MOTIONS = ("walk", "wave", "crouch", "turn")
VIEWS = {"front": 0.0, "side": 90.0, "back": 180.0}


def synthetic_clips(seconds: float = 3.0) -> list[tuple[str, str, Path]]:
    """Render (once; cached in ``bench/out/pose2d_synth/``) each motion from each view.

    Returns ``(clip name, view, folder with video.mp4 and truth.json)``.
    """
    from animacy.synth.clip import render_clip
    from animacy.synth.motions import generate_motion
    from animacy.synth.scene import CameraSpec

    clips = []
    for m, kind in enumerate(MOTIONS):
        for view, azimuth in VIEWS.items():
            folder = OUT / "pose2d_synth" / f"{kind}_{view}"
            if not (folder / "truth.json").exists():
                motion = generate_motion(kind, seconds=seconds, fps=30.0, seed=m)
                render_clip(motion, folder, seed=m, camera=CameraSpec(azimuth=azimuth, elevation=5.0), fps=30.0)
            clips.append((f"{kind}_{view}", view, folder))
    folder = OUT / "pose2d_synth" / "walk_circle"
    if not (folder / "truth.json").exists():  # the same clip as animacy.pipeline.demo_video
        motion = generate_motion("walk", 10.0, 30.0, 0, turn_rate=0.6)
        render_clip(motion, folder, seed=0, camera=CameraSpec(azimuth=30.0, elevation=10.0, fov=45.0), fps=30.0, msaa=2)
    clips.append(("walk_circle", "circle", folder))
    return clips


def synthetic() -> None:
    from animacy.io.posetrack_json import read_posetrack

    print("\n## Synthetic truth (640×480, 30 fps, 3 s per clip; walk_circle 10 s)\n")
    print("| clip | tracker | detected | mean err px | err occluded px | PCK@0.05 torso | arms | legs | swap rate | acc err px/f² |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    summary: dict = {}
    for name, view, folder in synthetic_clips():
        truth = read_posetrack(folder / "truth.json")
        g = truth.keypoints2d
        extras = truth.meta.get("frame_extras") or [{}] * truth.num_frames
        occluded = np.array([fr.get("occluded") or [False] * len(truth.joints) for fr in extras], bool)
        h = _height(g)
        for tracker, fn in TRACKERS.items():
            tr = fn(folder / "video.mp4")
            kp = np.where(tr.detected[:, None, None], tr.keypoints2d, np.nan)
            err = np.linalg.norm(kp[..., :2] - g[..., :2], axis=-1)  # (F, J)
            pck = [np.nanmean(np.where(np.isfinite(err[:, idx]), err[:, idx] <= 0.05 * h[:, None], np.nan))
                   for idx in ([human.JOINTS.index(j) for j in js] for js in GROUPS.values())]
            row = (tr.detected.mean(), np.nanmean(err), np.nanmean(np.where(occluded, err, np.nan)), *pck,
                   swap_rate(kp, g, tr.joints), acceleration_error(kp[..., :2], g[..., :2], root=None))
            summary.setdefault((view, tracker), []).append(row)
            print(f"| {name} | {tracker} | {row[0]:.0%} | {row[1]:.1f} | {row[2]:.1f} | {row[3]:.3f} | {row[4]:.3f} | "
                  f"{row[5]:.3f} | {row[6]:.1%} | {row[7]:.2f} |", flush=True)
    print("\n### Mean per view\n")
    print("| view | tracker | mean err px | err occluded px | PCK torso | arms | legs | swap rate | acc err px/f² |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for view in [*VIEWS, "circle"]:
        for tracker in TRACKERS:
            m = np.nanmean(np.array(summary[(view, tracker)]), axis=0)
            print(f"| {view} | {tracker} | {m[1]:.1f} | {m[2]:.1f} | {m[3]:.3f} | {m[4]:.3f} | {m[5]:.3f} | "
                  f"{m[6]:.1%} | {m[7]:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--real-only", action="store_true")
    ap.add_argument("--synthetic-only", action="store_true")
    args = ap.parse_args()
    if not args.synthetic_only:
        real_videos()
    if not args.real_only:
        synthetic()


if __name__ == "__main__":
    main()
