"""The ``animacy track`` command: video, image or webcam → tracking JSON or BVH."""
from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Callable

from animacy.errors import InputError
from animacy.io.bone_names import ExportOptions


def parse_point(text: str | None, name: str = "--person") -> tuple[float, float] | None:
    """``"x,y"`` → ``(x, y)``; InputError naming ``name`` when malformed."""
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(name, f"expected two numbers 'x,y' in pixels, got {text!r}") from None
    return x, y


def run_track(source: Path | None, output: Path | None, camera: int | None = None, person: str | None = None,
              two_d_only: bool = False, height: float = 1.70, max_frames: int | None = None, console=None,
              vmc: str | None = None, vmc_allow_remote: bool = False, names: str | None = None,
              root_motion: str | None = None, lifter: str = "learned") -> None:
    """Track, optionally lift to 3D, and write ``output`` (.json, .bvh or .fbx).

    A video is decoded, tracked, lifted (:class:`~animacy.capture.lift_stream.LiftStream`)
    and written frame by frame (:func:`write_track`), as JSON or BVH, so its length does
    not change the memory used. With ``vmc`` (``HOST:PORT``, live from ``camera`` only)
    each frame's pose is also streamed as it is tracked
    (:class:`animacy.stream.live.VmcStreamer`); ``output`` is then optional. ``names``
    and ``root_motion`` shape a .bvh/.fbx skeleton (:mod:`animacy.io.bone_names`).
    ``lifter`` is the lifting's 3D prior (:attr:`~animacy.capture.lift.LiftParams.lifter`);
    with ``vmc`` and ``"learned"`` the live poses come from the causal network
    (:class:`~animacy.capture.learned_lifter.LiveLifter`).
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from animacy.capture.lift import check_lifter
    from animacy.capture.tracking import (
        IMAGE_SUFFIXES, FrameResult, TrackStream, camera_frames, image_stream, track_frames, video_stream)

    console = console or Console(stderr=True)
    if output is None and vmc is None:
        raise InputError("track", "give the output file (-o OUT.json|.bvh|.fbx) or --vmc HOST:PORT")
    suffix = output.suffix.lower() if output is not None else None
    if suffix not in (".json", ".bvh", ".fbx", None):
        raise InputError(output, "output must end in .json (tracking schema), .bvh or .fbx")
    if suffix in (".bvh", ".fbx") and two_d_only:
        raise InputError(output, f"{suffix} output needs 3D; drop --2d-only or write .json")
    if (names is not None or root_motion is not None) and suffix not in (".bvh", ".fbx"):
        raise InputError("--names" if names is not None else "--root-motion", "shapes a .bvh or .fbx output only")
    export = ExportOptions.parse(names, root_motion, output)
    if (source is None) == (camera is None):
        raise InputError("track", "give either a video/image file or --camera N")
    if vmc is not None and camera is None:
        raise InputError("--vmc", "streams live from --camera N; for a video file use `animacy stream VIDEO --vmc HOST:PORT`")
    if not height > 0:
        raise InputError("--height", "must be positive")
    check_lifter(lifter)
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

        streamer = prior = None
        if vmc is not None:
            from animacy.capture.learned_lifter import LiveLifter
            from animacy.io.vmc import VmcSender
            from animacy.stream.live import VmcStreamer

            streamer = VmcStreamer(VmcSender(vmc, vmc_allow_remote), height)
            prior = LiveLifter() if lifter == "learned" else None
            console.print(f"streaming to VMC {streamer.sender.host}:{streamer.sender.port}", highlight=False)
        console.print("tracking from the camera; press Ctrl-C to stop")
        try:
            # Live: no look-ahead (each pose comes out with its own frame; the temporal terms
            # use the 4 frames before it), which keeps latency to the processing time.
            for r in track_frames(sized(frames), fps=30.0, person=point, window=5, context=4, lookahead=0):
                # Kept until the end, which measures the frame rate the header gives; the
                # 33-landmark arrays are not (the track is made of the schema joints).
                results.append(FrameResult(r.index, r.time, r.detected, r.keypoints2d, r.detector3d))
                if streamer is not None:
                    streamer(r if prior is None else prior(r))
                if len(results) % 30 == 0:
                    rate = len(results) / max(time.monotonic() - started, 1e-9)
                    console.print(f"{len(results)} frames, {rate:.1f} fps", highlight=False)
        except KeyboardInterrupt:
            console.print("stopped")
        finally:
            if streamer is not None:
                streamer.sender.close()
                console.print(f"sent {streamer.sender.sent} VMC frames", highlight=False)
        if not results:
            raise InputError(name, "no frames were read from the camera")
        span = results[-1].time - results[0].time
        fps = (len(results) - 1) / span if span > 0 else 30.0
        stream = TrackStream(results, fps, info["w"], info["h"],
                             meta={"source": f"camera {camera}", "tracker": "animacy"})
        if output is not None:
            write_track(stream, output, name, two_d_only, height, export=export, lifter=lifter)
    elif source.suffix.lower() in IMAGE_SUFFIXES:
        stream = image_stream(source, person=point)
        write_track(stream, output, name, two_d_only, height, export=export, lifter=lifter)
    else:
        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total} frames"),
                      TimeRemainingColumn(), console=console, transient=True) as bar:
            task = bar.add_task("tracking", total=None)

            def progress(done, total):
                bar.update(task, completed=done, total=total or None)

            stream = video_stream(source, person=point, progress=progress)
            write_track(stream, output, name, two_d_only, height, export=export, lifter=lifter,
                        tracked=lambda: bar.update(task, description="lifting to 3D" if not two_d_only else "writing"))
    for warning in stream.warnings:
        console.print(f"[yellow]warning:[/yellow] {warning}", highlight=False)
    console.print(f"person found in {stream.detected}/{stream.frames} frames", highlight=False)
    if output is not None:
        console.print(f"wrote {output}", highlight=False)


def write_track(stream, output: Path, name, two_d_only: bool = False, height: float = 1.70,
                tracked: Callable[[], None] | None = None, export: ExportOptions = ExportOptions(),
                lifter: str = "learned") -> None:
    """Lift (unless ``two_d_only``) and write a tracked clip, section by section.

    Parameters
    ----------
    stream : animacy.capture.tracking.TrackStream
    output : Path
        ``.json`` (tracking schema) or ``.bvh`` (the lifted motion), either written as
        the sections arrive, or ``.fbx`` (the BVH converted by Blender).
    name : str or Path
        What an error about the clip names (the video file, ``--camera N``).
    two_d_only : bool, default False
    height : float, default 1.70
        The performer's height in metres (3D scale).
    tracked : callable, optional
        Called once the last frame is tracked (a clip up to 30 s long is lifted then).
    export : ExportOptions, optional
        Bone names and root motion of a .bvh/.fbx skeleton.
    lifter : {"mediapipe", "learned"}, default "learned"
        The lifting's 3D prior (:attr:`~animacy.capture.lift.LiftParams.lifter`).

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
    lifted = LiftStream(sections(), height=height, lifter=lifter)
    if output.suffix.lower() == ".json":
        write_posetrack_sections((section for section, _ in lifted), output, meta=lambda: meta(lifted.meta))
        return
    from animacy.io.bvh import write_bvh_sections

    def motions():
        yield from (motion for _, motion in lifted if motion is not None)
        if not lifted.lifted:  # raised inside the writer, so no file is left
            raise InputError(name, "no person was detected, nothing to lift to 3D")

    if output.suffix.lower() == ".fbx":
        from animacy.io.motion_fbx import write_motion_fbx

        write_motion_fbx(motions(), output, export)
        return
    sections = motions()
    first = next(sections)
    write_bvh_sections(map(export.apply, itertools.chain([first], sections)), output,
                       moving=export.moving_joints(first.skeleton), position_channels="replace")
