"""Tracking speed at 640×480: decode + detect + inference, against a plain MediaPipe loop.

    .venv/bin/python bench/track_speed.py [--repeats 2]

Both loops decode the same 640×480 clip (made from ``../shared/data/video/openpose_video.avi``
into ``bench/out/speed_640x480.mp4``) in the same process. The live test replays the
decoded frames at 30 fps through the streaming API in its live setting (context 4,
look-ahead 0 or 1 frame) and measures latency from a frame's arrival to its pose.
CPU time per frame is reported too: unlike frames per second, it hardly depends on how
busy the machine is.
"""
from __future__ import annotations

import argparse
import os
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


def _timed(loop) -> tuple[int, float, float]:
    """(frames, wall seconds, CPU seconds of this process) of running ``loop()``."""
    t0, c0 = time.perf_counter(), time.process_time()
    n = loop()
    return n, time.perf_counter() - t0, time.process_time() - c0


def plain_mediapipe(path: Path) -> tuple[int, float, float]:
    return _timed(lambda: sum(1 for _ in mediapipe_frames(read_frames(path))))


def animacy_loop(path: Path, detector: BlazePose) -> tuple[int, float, float]:
    return _timed(lambda: sum(1 for _ in track_frames(read_frames(path), fps=50.0, detector=detector)))


def live_latency(path: Path, detector: BlazePose, lookahead: int, rate: float = 30.0) -> np.ndarray:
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
    for r in track_frames(camera(), fps=rate, window=5 + lookahead, context=4, lookahead=lookahead,
                          detector=detector):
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
        n, t_mp, c_mp = plain_mediapipe(clip)
        _, t_an, c_an = animacy_loop(clip, detector)
        rows.append((n / t_mp, n / t_an, 1000 * c_mp / n, 1000 * c_an / n))
    load = os.getloadavg()[0]
    print(f"\n640×480, {n} frames, {args.repeats} alternating repeats, 2 threads, load average {load:.1f} "
          f"on {os.cpu_count()} cores\n")
    print("| loop | fps (best) | fps (mean) | CPU ms/frame (mean) |")
    print("|---|---:|---:|---:|")
    mp_fps, an_fps, mp_cpu, an_cpu = np.array(rows).T
    print(f"| plain MediaPipe (decode + pose.process) | {mp_fps.max():.1f} | {mp_fps.mean():.1f} | {mp_cpu.mean():.1f} |")
    print(f"| animacy (decode + detect + inference) | {an_fps.max():.1f} | {an_fps.mean():.1f} | {an_cpu.mean():.1f} |")
    print(f"| ratio animacy / plain | {an_fps.max() / mp_fps.max():.2f} | {an_fps.mean() / mp_fps.mean():.2f} | "
          f"{an_cpu.mean() / mp_cpu.mean():.2f} |")
    print("\nlive (30 fps source), latency frame in → pose out:\n")
    print("| look-ahead | median ms | p95 ms | max ms |")
    print("|---|---:|---:|---:|")
    for lookahead in (0, 1):
        lat = live_latency(clip, detector, lookahead) * 1000
        print(f"| {lookahead} frame | {np.median(lat):.0f} | {np.percentile(lat, 95):.0f} | {lat.max():.0f} |")


if __name__ == "__main__":
    main()
