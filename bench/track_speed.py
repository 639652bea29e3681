"""Tracking speed at 640×480: decode + detect + inference, against a plain MediaPipe loop.

    .venv/bin/python bench/track_speed.py [--repeats 2]

Both loops decode the same 640×480 clip (made from ``../shared/data/video/openpose_video.avi``
into ``bench/out/speed_640x480.mp4``) in the same process. The live test replays the
decoded frames at 30 fps through the streaming API in its live setting (window 6,
context 4, look-ahead 1) and measures latency from a frame's arrival to its pose.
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

from animacy.capture.baseline import mediapipe_frames  # noqa: E402
from animacy.capture.detector import BlazePose  # noqa: E402
from animacy.capture.tracking import track_frames  # noqa: E402
from animacy.io.video import VideoWriter, read_frames  # noqa: E402

SOURCE = ROOT.parent / "shared" / "data" / "video" / "openpose_video.avi"
CLIP = ROOT / "bench" / "out" / "speed_640x480.mp4"


def make_clip() -> Path:
    if not CLIP.exists():
        with VideoWriter(CLIP, fps=50) as out:
            for _, rgb in read_frames(SOURCE):
                h, w = rgb.shape[:2]
                x0 = (w - h * 4 // 3) // 2  # centre 4:3 crop, then 640×480
                out.write(cv2.resize(rgb[:, x0:x0 + h * 4 // 3], (640, 480), interpolation=cv2.INTER_AREA))
    return CLIP


def plain_mediapipe(path: Path) -> tuple[int, float]:
    t0 = time.perf_counter()
    n = sum(1 for _ in mediapipe_frames(read_frames(path)))
    return n, time.perf_counter() - t0


def animacy_loop(path: Path, detector: BlazePose) -> tuple[int, float]:
    t0 = time.perf_counter()
    n = sum(1 for _ in track_frames(read_frames(path), fps=50.0, detector=detector))
    return n, time.perf_counter() - t0


def live_latency(path: Path, detector: BlazePose, rate: float = 30.0) -> np.ndarray:
    frames = [rgb for _, rgb in read_frames(path)]
    arrival: list[float] = []
    start = time.perf_counter() + 0.1

    def camera():
        for i, rgb in enumerate(frames):
            due = start + i / rate
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            arrival.append(time.perf_counter())
            yield i / rate, rgb

    latency = []
    for r in track_frames(camera(), fps=rate, window=6, context=4, lookahead=1, detector=detector):
        latency.append(time.perf_counter() - arrival[r.index])
    return np.array(latency)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    clip = make_clip()
    detector = BlazePose(num_threads=2)
    animacy_loop(clip, detector)  # warm-up (model load, caches)
    rows = []
    for _ in range(args.repeats):
        n, t_mp = plain_mediapipe(clip)
        _, t_an = animacy_loop(clip, detector)
        rows.append((n / t_mp, n / t_an))
    print(f"\n640×480, {n} frames, {args.repeats} alternating repeats, 2 threads\n")
    print("| loop | fps (best) | fps (mean) |")
    print("|---|---:|---:|")
    mp_fps, an_fps = np.array(rows).T
    print(f"| plain MediaPipe (decode + pose.process) | {mp_fps.max():.1f} | {mp_fps.mean():.1f} |")
    print(f"| animacy (decode + detect + inference) | {an_fps.max():.1f} | {an_fps.mean():.1f} |")
    print(f"| ratio animacy / plain | {an_fps.max() / mp_fps.max():.2f} | {an_fps.mean() / mp_fps.mean():.2f} |")
    lat = live_latency(clip, detector) * 1000
    print(f"\nlive (30 fps source, look-ahead 1 frame): latency frame in → pose out: "
          f"median {np.median(lat):.0f} ms, p95 {np.percentile(lat, 95):.0f} ms, max {lat.max():.0f} ms")


if __name__ == "__main__":
    main()
