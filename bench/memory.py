"""Peak memory of tracking long clips is independent of their length (issue 10, part 4).

    .venv/bin/python bench/memory.py [--minutes 1 10 60] [--fps 30] [--size 320x240] [--2d-only]
                                     [--progress LOG.jsonl]

For each length a synthetic clip of one performer (a 2-second rendered loop, repeated)
is encoded, streamed frame by frame, to ``bench/out/memory_<min>min_<fps>fps.mp4``
(kept for reuse; never held in memory). A fresh process then runs what ``animacy track
VIDEO -o OUT.json`` runs (:func:`animacy.capture.cli_track.write_track` on
:func:`animacy.capture.tracking.video_stream`: decode, track, lift to 3D unless
``--2d-only``, write the JSON frame by frame) while a thread samples its RSS (psutil)
every 0.2 s. The table gives the RSS after the first 2 s of clip (models loaded,
pipeline warm), the peak, the peak relative to the first length's peak, and the size of
the JSON written. ``--progress`` appends a JSON line of RSS figures every 1/20 of each
clip (and at least every clip minute), so a long run can be followed, and its figures
survive if it is stopped.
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
OUT = ROOT / "bench" / "out"


def make_video(path: Path, minutes: float, fps: float, size: tuple[int, int]) -> None:
    """Encode the looped performer clip (streamed: one frame in memory at a time)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from bad_inputs.corpus import performers, render_people

    from animacy.io.video import VideoWriter

    people = performers(1, seconds=2.0, fps=fps)
    loop = [image for _, image in render_people(people, size, eye=(0.0, 1.0, 3.6))]
    with VideoWriter(path, fps=fps) as out:
        for i in range(int(round(minutes * 60 * fps))):
            out.write(loop[i % len(loop)])


def child(video: Path, minutes: float, fps: float, two_d_only: bool, progress: Path | None) -> dict:
    import psutil

    from animacy.capture.cli_track import write_track
    from animacy.capture.tracking import video_stream

    process = psutil.Process()
    samples: list[tuple[int, int]] = []  # (frames done, rss)
    done = [0]
    stop = threading.Event()
    total = int(round(minutes * 60 * fps))
    every = max(min(total // 20, int(60 * fps)), 1)

    def sample() -> None:
        while not stop.is_set():
            samples.append((done[0], process.memory_info().rss))
            stop.wait(0.2)

    def counted(frames: int, _total) -> None:
        done[0] = frames
        if progress is not None and frames % every == 0:
            with open(progress, "a") as log:  # survives an interrupted run
                peak = max((rss for _, rss in samples), default=0)
                log.write(json.dumps({"minutes": minutes, "frames": frames, "clip_minutes": round(frames / fps / 60, 3),
                                      "seconds": round(time.perf_counter() - start, 1),
                                      "rss": process.memory_info().rss, "rss_peak": peak}) + "\n")

    output = OUT / f"memory_{minutes:g}min_{fps:g}fps.json"
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    start = time.perf_counter()
    stream = video_stream(video, progress=counted)
    write_track(stream, output, video, two_d_only=two_d_only)
    seconds = time.perf_counter() - start
    samples.append((stream.frames, process.memory_info().rss))
    stop.set()
    sampler.join()
    warm = next((rss for n, rss in samples if n >= min(2 * fps, stream.frames - 1)), samples[-1][1])
    return {"minutes": minutes, "frames": stream.frames, "detected": stream.detected, "seconds": seconds,
            "rss_warm": warm, "rss_peak": max(rss for _, rss in samples), "rss_end": samples[-1][1],
            "json_bytes": output.stat().st_size}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[1, 10, 60])
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--2d-only", dest="two_d_only", action="store_true", help="Skip 3D lifting (as track --2d-only).")
    parser.add_argument("--child", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--make-video", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--progress", type=Path, help="Append RSS checkpoints (JSON lines) to this file as it runs.")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))

    def video_of(minutes: float) -> Path:
        return OUT / f"memory_{minutes:g}min_{args.fps:g}fps_{args.size}.mp4"

    if args.make_video is not None:
        make_video(video_of(args.make_video), args.make_video, args.fps, size)
        return 0
    if args.child is not None:
        print(json.dumps(child(video_of(args.child), args.child, args.fps, args.two_d_only, args.progress)))
        return 0
    OUT.mkdir(parents=True, exist_ok=True)
    what = "2D tracking" if args.two_d_only else "tracking + 3D lifting"
    print(f"{what} of a synthetic {size[0]}x{size[1]} clip at {args.fps:g} fps, one fresh process per length")
    print(f"{'minutes':>7s} {'frames':>7s} {'detected':>8s} {'seconds':>8s} {'RSS warm MiB':>11s} {'RSS peak MiB':>11s} "
          f"{'peak vs first':>13s} {'JSON MiB':>8s}")
    first = None
    common = ["--fps", str(args.fps), "--size", args.size]
    for minutes in args.minutes:
        if not video_of(minutes).exists():
            subprocess.run([sys.executable, __file__, "--make-video", str(minutes)] + common, check=True)
        command = [sys.executable, __file__, "--child", str(minutes)] + common
        command += ["--2d-only"] if args.two_d_only else []
        command += ["--progress", str(args.progress)] if args.progress is not None else []
        out = subprocess.run(command, capture_output=True, text=True, check=True)
        row = json.loads(out.stdout.strip().splitlines()[-1])
        first = first or row["rss_peak"]
        print(f"{minutes:7g} {row['frames']:7d} {row['detected']:8d} {row['seconds']:8.0f} {row['rss_warm'] / 2**20:11.1f} "
              f"{row['rss_peak'] / 2**20:11.1f} {row['rss_peak'] / first:13.3f} {row['json_bytes'] / 2**20:8.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
