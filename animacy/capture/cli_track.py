"""The ``animacy track`` command: video, image or webcam → tracking JSON or BVH."""
from __future__ import annotations

import time
from pathlib import Path

from animacy.errors import InputError


def parse_point(text: str | None, name: str = "--person") -> tuple[float, float] | None:
    """``"x,y"`` → ``(x, y)``; InputError naming ``name`` when malformed."""
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(name, f"expected two numbers 'x,y' in pixels, got {text!r}") from None
    return x, y


def run_track(source: Path | None, output: Path, camera: int | None = None, person: str | None = None,
              two_d_only: bool = False, height: float = 1.70, max_frames: int | None = None, console=None) -> None:
    """Track, optionally lift to 3D, and write ``output`` (.json or .bvh)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from animacy.capture.tracking import (
        IMAGE_SUFFIXES, camera_frames, track_frames, track_from_results, track_image, track_video)
    from animacy.io.posetrack_json import write_posetrack

    console = console or Console(stderr=True)
    suffix = output.suffix.lower()
    if suffix not in (".json", ".bvh"):
        raise InputError(output, "output must end in .json (tracking schema) or .bvh")
    if suffix == ".bvh" and two_d_only:
        raise InputError(output, ".bvh output needs 3D; drop --2d-only or write .json")
    if (source is None) == (camera is None):
        raise InputError("track", "give either a video/image file or --camera N")
    if not height > 0:
        raise InputError("--height", "must be positive")
    point = parse_point(person)

    if camera is not None:
        frames = camera_frames(camera, max_frames)
        results, started = [], time.monotonic()
        info = {"w": 0, "h": 0}

        def sized(stream):
            for t, rgb in stream:
                info["h"], info["w"] = rgb.shape[:2]
                yield t, rgb

        console.print("tracking from the camera; press Ctrl-C to stop")
        try:
            # Live: no look-ahead (each pose comes out with its own frame; the temporal terms
            # use the 4 frames before it), which keeps latency to the processing time.
            for r in track_frames(sized(frames), fps=30.0, person=point, window=5, context=4, lookahead=0):
                results.append(r)
                if len(results) % 30 == 0:
                    rate = len(results) / max(time.monotonic() - started, 1e-9)
                    console.print(f"{len(results)} frames, {rate:.1f} fps", highlight=False)
        except KeyboardInterrupt:
            console.print("stopped")
        if not results:
            raise InputError(f"--camera {camera}", "no frames were read from the camera")
        span = results[-1].time - results[0].time
        fps = (len(results) - 1) / span if span > 0 else 30.0
        track = track_from_results(results, fps, info["w"], info["h"],
                                   meta={"source": f"camera {camera}", "tracker": "animacy"})
    elif source.suffix.lower() in IMAGE_SUFFIXES:
        track = track_image(source, person=point)
    else:
        with Progress(TextColumn("tracking"), BarColumn(), TextColumn("{task.completed}/{task.total} frames"),
                      TimeRemainingColumn(), console=console, transient=True) as bar:
            task = bar.add_task("track", total=None)

            def progress(done, total):
                bar.update(task, completed=done, total=total or None)

            track = track_video(source, person=point, progress=progress)
    for warning in track.meta.get("warnings", []):
        console.print(f"[yellow]warning:[/yellow] {warning}", highlight=False)
    detected = int(track.detected.sum())
    console.print(f"person found in {detected}/{track.num_frames} frames", highlight=False)

    motion = None
    if not two_d_only:
        try:
            from animacy.capture.lift import lift_track
        except ImportError:
            lift_track = None
        if lift_track is None:
            if suffix == ".bvh":
                raise InputError(output, "3D lifting is not available in this build; write .json")
        elif detected == 0:
            if suffix == ".bvh":
                raise InputError(source or f"--camera {camera}", "no person was detected, nothing to lift to 3D")
        else:
            with console.status("lifting to 3D"):
                track, motion = lift_track(track, height=height)
    if suffix == ".bvh":
        from animacy.io.bvh import write_bvh

        write_bvh(motion, output)
    else:
        write_posetrack(track, output)
    console.print(f"wrote {output}", highlight=False)
