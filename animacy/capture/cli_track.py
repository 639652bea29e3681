"""The ``animacy track`` command: video, image or webcam → tracking JSON or BVH."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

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
    """Track, optionally lift to 3D, and write ``output`` (.json or .bvh).

    A video is decoded, tracked, lifted (:class:`~animacy.capture.lift_stream.LiftStream`)
    and written frame by frame (:func:`write_track`), as JSON or BVH, so its length does
    not change the memory used.
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from animacy.capture.tracking import (
        IMAGE_SUFFIXES, FrameResult, TrackStream, camera_frames, image_stream, track_frames, video_stream)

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
    name = source if camera is None else f"--camera {camera}"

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
                # Kept until the end, which measures the frame rate the header gives; the
                # 33-landmark arrays are not (the track is made of the schema joints).
                results.append(FrameResult(r.index, r.time, r.detected, r.keypoints2d, r.detector3d))
                if len(results) % 30 == 0:
                    rate = len(results) / max(time.monotonic() - started, 1e-9)
                    console.print(f"{len(results)} frames, {rate:.1f} fps", highlight=False)
        except KeyboardInterrupt:
            console.print("stopped")
        if not results:
            raise InputError(name, "no frames were read from the camera")
        span = results[-1].time - results[0].time
        fps = (len(results) - 1) / span if span > 0 else 30.0
        stream = TrackStream(results, fps, info["w"], info["h"],
                             meta={"source": f"camera {camera}", "tracker": "animacy"})
        write_track(stream, output, name, two_d_only, height)
    elif source.suffix.lower() in IMAGE_SUFFIXES:
        stream = image_stream(source, person=point)
        write_track(stream, output, name, two_d_only, height)
    else:
        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total} frames"),
                      TimeRemainingColumn(), console=console, transient=True) as bar:
            task = bar.add_task("tracking", total=None)

            def progress(done, total):
                bar.update(task, completed=done, total=total or None)

            stream = video_stream(source, person=point, progress=progress)
            write_track(stream, output, name, two_d_only, height,
                        tracked=lambda: bar.update(task, description="lifting to 3D" if not two_d_only else "writing"))
    for warning in stream.warnings:
        console.print(f"[yellow]warning:[/yellow] {warning}", highlight=False)
    console.print(f"person found in {stream.detected}/{stream.frames} frames", highlight=False)
    console.print(f"wrote {output}", highlight=False)


def write_track(stream, output: Path, name, two_d_only: bool = False, height: float = 1.70,
                tracked: Callable[[], None] | None = None) -> None:
    """Lift (unless ``two_d_only``) and write a tracked clip, section by section.

    Parameters
    ----------
    stream : animacy.capture.tracking.TrackStream
    output : Path
        ``.json`` (tracking schema) or ``.bvh`` (the lifted motion), either written as
        the sections arrive.
    name : str or Path
        What an error about the clip names (the video file, ``--camera N``).
    two_d_only : bool, default False
    height : float, default 1.70
        The performer's height in metres (3D scale).
    tracked : callable, optional
        Called once the last frame is tracked (a clip up to 30 s long is lifted then).

    A JSON of a clip in which nobody is detected has no 3D; a BVH of it is an error
    (raised after tracking; no file is written).
    """
    from animacy.capture.lift_stream import LiftStream
    from animacy.io.posetrack_json import write_posetrack_sections

    def meta(extra: dict) -> dict:
        return {**stream.meta, "warnings": stream.warnings, **extra}

    def sections():
        yield from stream
        if tracked is not None:
            tracked()

    if two_d_only:
        write_posetrack_sections(sections(), output, meta=lambda: meta({}))
        return
    lifted = LiftStream(sections(), height=height)
    if output.suffix.lower() == ".json":
        write_posetrack_sections((section for section, _ in lifted), output, meta=lambda: meta(lifted.meta))
        return
    from animacy.io.bvh import write_bvh_sections

    def motions():
        yield from (motion for _, motion in lifted if motion is not None)
        if not lifted.lifted:  # raised inside the writer, so no file is left
            raise InputError(name, "no person was detected, nothing to lift to 3D")

    write_bvh_sections(motions(), output)
