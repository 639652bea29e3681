"""Live mode of the web app without a browser: frame → pose latency and pose rate.

Feeds a synthetic 640×480 performer clip (JPEG-encoded, as the page sends them) to
:class:`animacy.web.jobs.LiveSession` at 30 fps for the example creature, and prints the
median/90th-percentile delay from a frame's arrival to its pose message and the rate of
poses. The tracker alone (``track_frames`` with the same live window) is timed in the same
process as the baseline. Targets of the live mode: ≥ 25 poses/s, ≤ 100 ms. ``--lifter``
(default ``both``, one session each in the same run): the poses' source,
MediaPipe's world landmarks or the causal learned lifter.

    .venv/bin/python bench/web_live.py [--seconds 4] [--lifter mediapipe|learned|both]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="length of the synthetic clip")
    parser.add_argument("--lifter", choices=["mediapipe", "learned", "both"], default="both")
    args = parser.parse_args()
    lifters = ["mediapipe", "learned"] if args.lifter == "both" else [args.lifter]

    from animacy.capture.tracking import track_frames
    from animacy.io.video import read_frames
    from animacy.pipeline import correspondence, demo_video
    from animacy.retarget.creature import make_creature
    from animacy.rig import Rig
    from animacy.rigging.skeleton_extraction import extract_skeleton
    from animacy.rigging.skinning import bone_heat_weights
    from animacy.web.jobs import LiveSession

    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(tmp) / "clip.mp4"
        demo_video(clip, seconds=args.seconds)
        frames = [rgb for _, rgb in read_frames(clip)]
    jpegs = [cv2.imencode(".jpg", cv2.cvtColor(f, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80])[1].tobytes()
             for f in frames]
    vertices, faces = make_creature()
    skeleton = extract_skeleton(vertices, faces)
    rig = Rig(vertices, faces, skeleton, bone_heat_weights(vertices, faces, skeleton))
    pairs, _, chains = correspondence(rig)

    # baseline: the tracker alone, frames as fast as it takes them
    start = time.perf_counter()
    arrived, delays = [], []

    def timed():
        for k, f in enumerate(frames):
            arrived.append(time.perf_counter())
            yield k / 30.0, f

    for result in track_frames(timed(), window=5, context=4, lookahead=0):
        delays.append(time.perf_counter() - arrived[result.index])
    tracker_rate = len(frames) / (time.perf_counter() - start)
    tracker_ms = 1000 * float(np.median(delays))

    print(f"{len(frames)} frames 640x480 at 30 fps; character: {skeleton.num_joints} joints, {len(pairs)} pairs")
    print(f"{'':40} {'poses/s':>8} {'median ms':>10} {'p90 ms':>8}")
    print(f"{'tracker alone (baseline)':40} {tracker_rate:8.1f} {tracker_ms:10.0f} {'':>8}")
    for lifter in lifters:  # the live session, frames at 30 fps in real time
        messages = []
        session = LiveSession(rig, pairs, chains, lambda m: messages.append((time.perf_counter(), m)), lifter=lifter)
        sent = {}
        t0 = time.perf_counter()
        for k, data in enumerate(jpegs):
            while time.perf_counter() < t0 + k / 30.0:
                time.sleep(0.001)
            sent[k] = time.perf_counter()
            session.push(k, data)
        time.sleep(1.0)
        session.close()
        poses = [(t, m) for t, m in messages if m["type"] == "pose" and m["detected"]]
        lat = np.array([1000 * (t - sent[m["id"]]) for t, m in poses])
        span = (poses[-1][0] - poses[0][0]) if len(poses) > 1 else float("nan")
        rate = (len(poses) - 1) / span if len(poses) > 1 else 0.0
        dropped = sum(m["type"] == "dropped" for _, m in messages)
        print(f"{f'live session, --lifter {lifter}':40} {rate:8.1f} {np.median(lat):10.0f} {np.percentile(lat, 90):8.0f}"
              f"   ({dropped} frames dropped, tracker busy; live/tracker rate {rate / tracker_rate:.2f})")
    print(f"{'target':40} {25:8.1f} {100:10.0f}")


if __name__ == "__main__":
    main()
