"""Video files through PyAV: a streaming reader and an H.264 writer.

Frames are ``(H, W, 3) uint8`` RGB arrays. Reading is streamed (one frame in memory at a
time), so a long video costs constant memory.
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Iterator

import numpy as np

from animacy.errors import InputError
from animacy.io.atomic import atomic_output


@dataclass(frozen=True)
class VideoInfo:
    """What a video file says about itself.

    ``width``/``height`` are the displayed size (after rotation metadata); ``frames`` is
    the container's count, which may be 0 (unknown) or approximate.
    """

    width: int
    height: int
    fps: float
    frames: int
    duration: float
    rotation: int


def _open(path: Path):
    import av

    if not path.exists():
        raise InputError(path, "file not found")
    if path.stat().st_size == 0:
        raise InputError(path, "the file is empty")
    try:
        container = av.open(str(path))
    except (av.error.FFmpegError, UnicodeDecodeError, ValueError) as err:
        raise InputError(path, f"not a readable video ({err.__class__.__name__})") from None
    if not container.streams.video:
        container.close()
        raise InputError(path, "contains no video stream")
    return container


def _rotation(stream) -> int:
    """Clockwise display rotation in degrees (0, 90, 180, 270) from the stream's metadata."""
    meta = getattr(stream, "metadata", {}) or {}
    try:
        angle = int(float(meta.get("rotate", 0)))
    except ValueError:
        angle = 0
    return angle % 360


def _frame_rotation(frame, fallback: int) -> int:
    """Clockwise display rotation of a decoded frame, from its display matrix.

    PyAV ≥ 13 no longer lists ``rotate`` in the stream metadata; the display matrix
    (phone videos) arrives as frame side data, which ``VideoFrame.rotation`` reads as a
    counter-clockwise angle.
    """
    ccw = getattr(frame, "rotation", 0) or 0
    if not ccw:
        return fallback
    return (-int(round(ccw / 90.0)) * 90) % 360


def probe(path: str | os.PathLike) -> VideoInfo:
    """Size, rate, frame count and rotation of a video, without decoding it."""
    path = Path(path)
    container = _open(path)
    try:
        stream = container.streams.video[0]
        rot = _rotation(stream)
        if not rot:
            import av

            try:
                rot = _frame_rotation(next(container.decode(stream)), rot)
            except (StopIteration, av.error.FFmpegError):
                pass
        w, h = stream.codec_context.width, stream.codec_context.height
        if rot in (90, 270):
            w, h = h, w
        rate = stream.average_rate or stream.guessed_rate or Fraction(30)
        duration = float(stream.duration * stream.time_base) if stream.duration else (
            container.duration / 1e6 if container.duration else 0.0)
        return VideoInfo(int(w), int(h), float(rate), int(stream.frames or 0), duration, rot)
    finally:
        container.close()


def read_frames(path: str | os.PathLike) -> Iterator[tuple[float, np.ndarray]]:
    """Yield ``(time_seconds, rgb)`` for every frame, rotation metadata applied.

    Raises InputError for a missing, empty, truncated-at-start or non-video file; a file
    truncated or damaged in the middle yields the frames before the damage, with a
    UserWarning when the iteration ends.
    """
    import av

    path = Path(path)
    container = _open(path)
    try:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        rot = _rotation(stream)
        count = 0
        try:
            for frame in container.decode(stream):
                rgb = frame.to_ndarray(format="rgb24")
                frame_rot = _frame_rotation(frame, rot)
                if frame_rot:
                    rgb = np.ascontiguousarray(np.rot90(rgb, k=-frame_rot // 90))
                t = float(frame.time) if frame.time is not None else count / float(stream.average_rate or 30)
                count += 1
                yield t, rgb
        except av.error.FFmpegError as err:
            if count == 0:
                raise InputError(path, f"no decodable frames ({err.__class__.__name__})") from None
            damaged = True
        else:
            damaged = False
        if count == 0:
            raise InputError(path, "contains no decodable frames")
        listed = int(stream.frames or 0)  # the container's count; 0 when unknown
        if damaged or (listed >= count + 2 and count < 0.9 * listed):
            of = f" of the {listed} frames the file lists" if listed > count else ""
            warnings.warn(f"{path.name}: only the first {count}{of} could be decoded (truncated or damaged file); "
                          "using those", UserWarning, stacklevel=2)
    finally:
        container.close()


class VideoWriter:
    """H.264 MP4 writer; the file appears at ``path`` only when :meth:`close` succeeds.

    Use as a context manager::

        with VideoWriter("out.mp4", fps=30) as out:
            out.write(rgb)

    ``crf`` is x264's constant rate factor (preset veryfast); ``threads`` its worker
    thread count (None: x264's own choice; 1 when the caller already keeps the cores busy,
    which also costs less CPU time in all).
    """

    def __init__(self, path: str | os.PathLike, fps: float, crf: int = 23, threads: int | None = None):
        self.path = Path(path)
        self.fps = fps
        self.crf = crf
        self.threads = threads  # x264's worker threads; None: its own choice (about 1.5 per core)
        self._atomic = None
        self._container = None
        self._stream = None

    def __enter__(self) -> "VideoWriter":
        import av

        self._atomic = atomic_output(self.path)
        tmp = self._atomic.__enter__()
        self._container = av.open(str(tmp), mode="w", format="mp4")
        return self

    def write(self, rgb: np.ndarray) -> None:
        """Append one ``(H, W, 3) uint8`` frame (H and W must be even)."""
        import av

        if self._stream is None:
            h, w = rgb.shape[:2]
            rate = Fraction(self.fps).limit_denominator(1001)
            self._stream = self._container.add_stream("libx264", rate=rate)
            self._stream.width, self._stream.height = w - w % 2, h - h % 2
            self._stream.pix_fmt = "yuv420p"
            self._stream.options = {"crf": str(self.crf), "preset": "veryfast"}
            if self.threads is not None:
                self._stream.codec_context.thread_count = int(self.threads)
        h, w = self._stream.height, self._stream.width
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb[:h, :w]), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            try:
                if exc_type is None and self._stream is not None:
                    for packet in self._stream.encode():
                        self._container.mux(packet)
            finally:
                self._container.close()
            if exc_type is None and self._stream is None:
                raise InputError(self.path, "no frames were written")
        except BaseException as err:
            # Failing (or interrupted) while finishing: still remove the temporary file.
            self._atomic.__exit__(type(err), err, err.__traceback__)
            raise
        self._atomic.__exit__(exc_type, exc, tb)
