"""Peak memory of tracking long clips is independent of their length (issue 10, part 4).

    .venv/bin/python bench/memory.py [--minutes 1 10 60] [--fps 30] [--size 320x240]

Each length runs in a fresh process: a synthetic clip of one performer (a 2-second
rendered loop, repeated, so frames are made on the fly and never held as a clip) is
streamed through :func:`animacy.capture.tracking.track_frames` and collected with
:func:`~animacy.capture.tracking.track_from_results` into the PoseTrack the ``track``
command writes. A thread samples the process RSS (psutil) every 0.2 s; the table gives
the RSS after the first 2 s of clip (models loaded, pipeline warm), the peak, and the
peak relative to the shortest clip's peak.

At 30 fps a 60-minute clip is 108 000 frames, hours of CPU on a small machine; use
``--fps`` to lower the frame rate (the clip keeps its length in minutes, with fewer
frames) and say so when reporting.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def child(minutes: float, fps: float, size: tuple[int, int], progress: Path | None = None) -> dict:
    import psutil

    sys.path.insert(0, str(ROOT / "tests"))
    from bad_inputs.corpus import performers, render_people

    from animacy.capture.tracking import track_frames, track_from_results

    process = psutil.Process()
    samples: list[tuple[int, int]] = []  # (frames done, rss)
    done = [0]
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            samples.append((done[0], process.memory_info().rss))
            stop.wait(0.2)

    people = performers(1, seconds=2.0, fps=fps)
    loop = [image for _, image in render_people(people, size, eye=(0.0, 1.0, 3.6))]
    total = int(round(minutes * 60 * fps))

    def frames():
        for i in range(total):
            done[0] = i
            if progress is not None and i % max(total // 20, 1) == 0:
                with open(progress, "a") as log:  # survives an interrupted run
                    peak = max((rss for _, rss in samples), default=0)
                    log.write(json.dumps({"minutes": minutes, "frames": i, "clip_minutes": i / fps / 60,
                                          "rss": process.memory_info().rss, "rss_peak": peak}) + "\n")
            yield i / fps, loop[i % len(loop)]

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    start = time.perf_counter()
    track = track_from_results(track_frames(frames(), fps=fps), fps, size[0], size[1])
    seconds = time.perf_counter() - start
    samples.append((total, process.memory_info().rss))
    stop.set()
    sampler.join()
    warm = next((rss for n, rss in samples if n >= min(2 * fps, total - 1)), samples[-1][1])
    return {"minutes": minutes, "frames": track.num_frames, "detected": int(track.detected.sum()),
            "seconds": seconds, "rss_warm": warm, "rss_peak": max(rss for _, rss in samples),
            "rss_end": samples[-1][1], "track_bytes": int(track.keypoints2d.nbytes + track.detector3d.nbytes)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[1, 10, 60])
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--child", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--progress", type=Path, help="Append RSS checkpoints (JSON lines) to this file as it runs.")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    if args.child is not None:
        print(json.dumps(child(args.child, args.fps, size, args.progress)))
        return 0
    print(f"tracking a synthetic {size[0]}x{size[1]} clip at {args.fps:g} fps, one fresh process per length")
    print(f"{'minutes':>7s} {'frames':>7s} {'detected':>8s} {'seconds':>8s} {'RSS warm MiB':>11s} {'RSS peak MiB':>11s} "
          f"{'peak vs first':>13s} {'track MiB':>8s}")
    first = None
    for minutes in args.minutes:
        command = [sys.executable, __file__, "--child", str(minutes), "--fps", str(args.fps), "--size", args.size]
        if args.progress is not None:
            command += ["--progress", str(args.progress)]
        out = subprocess.run(command, capture_output=True, text=True, check=True)
        row = json.loads(out.stdout.strip().splitlines()[-1])
        first = first or row["rss_peak"]
        print(f"{minutes:7g} {row['frames']:7d} {row['detected']:8d} {row['seconds']:8.0f} {row['rss_warm'] / 2**20:11.1f} "
              f"{row['rss_peak'] / 2**20:11.1f} {row['rss_peak'] / first:13.3f} {row['track_bytes'] / 2**20:8.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
