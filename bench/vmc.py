"""VMC streaming on loopback: rate, bones per frame, latency and the pose a receiver rebuilds.

    .venv/bin/python bench/vmc.py [--quick] [--seconds 10] [--lifter mediapipe|learned]

A synthetic performer clip (:func:`animacy.pipeline.demo_video`, 640×480 at 30 fps) is
played at its own rate through :func:`animacy.stream.live.stream_video` to a python-osc
receiver on 127.0.0.1 (:class:`animacy.io.vmc.VmcReceiver`). Printed: frames tracked and
received, messages per second, bones per frame, the frame → send latency (a frame's
arrival from the paced player to its bundle leaving), the stream's split (tracking vs.
lifting + sending), and the largest angle between each joint's world rotation rebuilt
from the received bones and the one sent. Baseline in the same run (not with ``--quick``):
the plain tracking loop (no lifting or sending) over the same frames, as fast as it goes.

Targets (issue 21): every tracked frame sent, ≥ 25 frames/s, median latency ≤ 30 ms,
max angle error ≤ 0.5°. The results go to ``bench/out/vmc.json``. ``--lifter learned``
poses each frame with the causal learned lifter (:class:`animacy.capture.learned_lifter.LiveLifter`,
inside the latency) instead of MediaPipe's world landmarks (``vmc_learned.json``).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from animacy import rotations
from animacy.io.vmc import SENT_BONES, VmcReceiver, VmcSender, pose_from_frame
from animacy.stream.live import VmcStreamer, stream_video

OUT = Path(__file__).resolve().parent / "out"


class TimedStreamer(VmcStreamer):
    """A VmcStreamer that keeps each frame's lift + send time (wall and this thread's CPU)
    and the pose it sent."""

    def __init__(self, sender: VmcSender):
        super().__init__(sender)
        self.ms: list[float] = []
        self.cpu_ms: list[float] = []
        self.poses: list = []

    def __call__(self, result):
        start, cpu = time.perf_counter(), time.thread_time()
        pose = super().__call__(result)
        self.ms.append(1000 * (time.perf_counter() - start))
        self.cpu_ms.append(1000 * (time.thread_time() - cpu))
        self.poses.append(pose)
        return pose


def clip(seconds: float) -> Path:
    """The synthetic clip of ``seconds`` (rendered once into bench/out)."""
    from animacy.pipeline import demo_video

    path = OUT / f"vmc_clip_{seconds:g}s.mp4"
    if not path.exists():
        OUT.mkdir(parents=True, exist_ok=True)
        demo_video(path, seconds=seconds, size=(640, 480))
    return path


def baseline_tracking(path: Path) -> float:
    """Frames per second of the plain live tracking loop over ``path``'s decoded frames."""
    from animacy.capture.tracking import track_frames
    from animacy.io.video import probe, read_frames

    frames = list(read_frames(path))
    start = time.perf_counter()
    count = sum(1 for _ in track_frames(iter(frames), fps=probe(path).fps, window=5, context=4, lookahead=0))
    return count / (time.perf_counter() - start)


def angle_errors(streamer: TimedStreamer, frames) -> np.ndarray:
    """Per received frame with bones, the largest world-rotation angle (degrees) between
    the pose sent and the one rebuilt from the received bones."""
    skeleton = streamer.lift.skeleton
    errors = []
    for frame, sent in zip(frames, streamer.poses):
        if sent is None:
            continue
        local, root = pose_from_frame(frame, skeleton)
        got, _ = skeleton.forward_kinematics(local, root)
        want, _ = skeleton.forward_kinematics(*sent)
        errors.append(np.degrees(rotations.angle(rotations.multiply(rotations.inverse(want), got))).max())
    return np.asarray(errors)


def run(seconds: float, baseline: bool = True, lifter: str = "mediapipe") -> dict:
    path = clip(seconds)
    base_fps = baseline_tracking(path) if baseline else float("nan")
    cpu = time.process_time()
    with VmcReceiver() as receiver:
        with VmcSender(receiver.address) as sender:
            streamer = TimedStreamer(sender)
            stats = stream_video(path, streamer, lifter=lifter)
    cpu = time.process_time() - cpu
    frames = receiver.frames[1:]  # the first is the sender's reachability probe (OK and T only)
    span = frames[-1].received - frames[0].received if len(frames) > 1 else float("nan")
    messages = sum(f.messages for f in frames)
    bones = np.array([len(f.bones) for f in frames])
    errors = angle_errors(streamer, frames)
    well_formed = all(set(f.bones) == set(SENT_BONES) and f.root is not None and f.ok == 1 and f.time is not None
                      for f in frames if f.bones)
    return {
        "clip_seconds": seconds, "lifter": lifter, "frames_tracked": stats.frames, "frames_with_person": stats.detected,
        "frames_received": len(frames), "receive_errors": len(receiver.errors), "well_formed": well_formed,
        "frames_per_s": stats.rate, "messages_per_s": (messages - frames[0].messages) / span if span > 0 else 0.0,
        "bones_per_frame_min": int(bones.min()), "bones_per_frame_mean": float(bones.mean()),
        "latency_ms_median": float(np.median(stats.latencies_ms)), "latency_ms_p95": float(np.percentile(stats.latencies_ms, 95)),
        "lift_send_ms_median": float(np.median(streamer.ms)),
        "lift_send_cpu_ms_median": float(np.median(streamer.cpu_ms)),
        "process_cpu_ms_per_frame": 1000 * cpu / max(stats.frames, 1),
        "baseline_tracking_fps": base_fps,
        "max_angle_error_deg": float(errors.max()) if len(errors) else float("nan"),
        "load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count(),
    }


def table(r: dict) -> str:
    def mark(ok: bool) -> str:
        return "✓" if ok else "✗"

    rows = [
        ("frames tracked → received", f"{r['frames_tracked']} → {r['frames_received']} ({r['frames_with_person']} with a person)",
         mark(r["frames_received"] == r["frames_tracked"] and r["well_formed"] and not r["receive_errors"])),
        ("frames per second", f"{r['frames_per_s']:.1f}", mark(r["frames_per_s"] >= 25)),
        ("messages per second", f"{r['messages_per_s']:.0f}", ""),
        ("bones per frame (min / mean)", f"{r['bones_per_frame_min']} / {r['bones_per_frame_mean']:.1f}", mark(r["bones_per_frame_min"] == len(SENT_BONES))),
        ("frame → send latency median / p95 ms", f"{r['latency_ms_median']:.1f} / {r['latency_ms_p95']:.1f}", mark(r["latency_ms_median"] <= 30)),
        ("  of which lift + send, median ms (CPU ms)", f"{r['lift_send_ms_median']:.1f} ({r['lift_send_cpu_ms_median']:.1f})", ""),
        ("process CPU ms per frame (all threads)", f"{r['process_cpu_ms_per_frame']:.1f}", ""),
        ("baseline: plain tracking loop fps", f"{r['baseline_tracking_fps']:.1f}", ""),
        ("max angle error, rebuilt pose °", f"{r['max_angle_error_deg']:.2g}", mark(r["max_angle_error_deg"] <= 0.5)),
        ("load average (1 min) / CPUs", f"{r['load_average_1min']:.1f} / {r['cpus']}", ""),
    ]
    width = max(len(a) for a, _, _ in rows)
    return "\n".join(f"{a:<{width}}  {b:<32} {c}" for a, b, c in rows)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 1 s clip instead of 10 s, no baseline")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--lifter", choices=["mediapipe", "learned"], default="mediapipe")
    args = parser.parse_args(argv)
    result = run(1.0 if args.quick else args.seconds, baseline=not args.quick, lifter=args.lifter)
    print(f"VMC loopback stream of a {result['clip_seconds']:g} s synthetic clip, 640×480 at 30 fps, "
          f"--lifter {args.lifter}")
    print(table(result))
    OUT.mkdir(parents=True, exist_ok=True)
    name = ("vmc_quick" if args.quick else "vmc") + ("" if args.lifter == "mediapipe" else f"_{args.lifter}")
    (OUT / f"{name}.json").write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
