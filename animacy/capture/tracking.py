"""Track one person's 2D pose through a video, an image or a live stream.

:func:`track_frames` is the streaming API (an iterator of :class:`FrameResult`, each
emitted ``lookahead`` frames after its frame arrived); :class:`TrackStream` turns it into
consecutive :class:`animacy.posetrack.PoseTrack` sections with short gaps interpolated
(:class:`GapFiller`), in memory independent of the clip's length (:func:`video_stream`,
:func:`image_stream`); :func:`track_video` and :func:`track_image` collect those into
one PoseTrack.

One person is followed: the most prominent at the start (largest detector crop × score),
or the one nearest ``person=(x, y)``; from then on the crop follows that person's own
landmarks (as MediaPipe tracks), and after a loss the detection nearest to where the
person was last seen is taken, so another person in view does not take over.
"""
from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

from animacy import human
from animacy.capture.detector import BlazePose, Detection, LandmarkResult, Roi, roi_from_alignment
from animacy.capture.inference import FrameEstimate, FrameObservation, InferenceParams, SlidingWindow
from animacy.capture.landmarks import schema_from_mediapipe
from animacy.errors import InputError
from animacy.posetrack import PoseTrack

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"}


@dataclass
class FrameResult:
    """The tracked pose of one frame.

    Attributes
    ----------
    index : int
    time : float
        Seconds (the source's timestamp).
    detected : bool
    keypoints2d : (19, 3) float or None
        Schema joints ``(x_px, y_px, confidence)`` in the original image's pixels.
    detector3d : (19, 3) float or None
        MediaPipe world landmarks mapped to the schema joints (metres, hip-centred,
        x right, y down, z forward along the ray through the person's crop rather than
        the optical axis), relabelled left/right like the 2D joints.
    landmarks : (33, 2) float or None
        The 33 BlazePose landmarks after inference, original pixels.
    raw_landmarks : (33, 2) float or None
        The detector's own (heatmap-refined) landmarks, before inference.
    """

    index: int
    time: float
    detected: bool
    keypoints2d: np.ndarray | None = None
    detector3d: np.ndarray | None = None
    landmarks: np.ndarray | None = None
    raw_landmarks: np.ndarray | None = None


class OneEuroFilter:
    """The one-euro filter (Casiez et al. 2012) as MediaPipe applies it to landmarks:
    the derivative is measured relative to the object's size, so the cut-off adapts
    the same way for a near and a far person.

    Parameters
    ----------
    min_cutoff : float, default 0.01
        Cut-off frequency (Hz) at rest.
    beta : float, default 10.0
        Cut-off increase per unit of scaled speed.
    derivative_cutoff : float, default 1.0
        Cut-off frequency (Hz) of the speed estimate.

    The defaults are MediaPipe Pose's for the auxiliary (crop) landmarks.
    """

    def __init__(self, min_cutoff: float = 0.01, beta: float = 10.0, derivative_cutoff: float = 1.0):
        self.min_cutoff, self.beta, self.derivative_cutoff = min_cutoff, beta, derivative_cutoff
        self.reset()

    def reset(self) -> None:
        self._x = self._dx = self._t = None

    @staticmethod
    def _alpha(cutoff: float, dt: float) -> float:
        tau = 1.0 / (2 * np.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def __call__(self, x: np.ndarray, t: float, scale: float) -> np.ndarray:
        """Filter ``x`` (any shape, px) observed at time ``t`` (s) on an object of size
        ``scale`` (px)."""
        x = np.asarray(x, float)
        if self._x is None or t <= self._t:
            self._x, self._dx, self._t = x.copy(), np.zeros_like(x), t
            return x
        dt = t - self._t
        dx = (x - self._x) / max(scale, 1e-9) / dt
        self._dx = self._dx + self._alpha(self.derivative_cutoff, dt) * (dx - self._dx)
        cutoff = self.min_cutoff + self.beta * np.abs(self._dx)
        a = 1.0 / (1.0 + 1.0 / (2 * np.pi * cutoff * dt))
        self._x = self._x + a * (x - self._x)
        self._t = t
        return self._x


class PersonFollower:
    """Per-frame detection of one followed person (crop tracking + re-detection).

    Parameters
    ----------
    detector : BlazePose
    person : (x, y) px, optional
        Follow the person nearest this point at the start (default: the most prominent).
    presence_threshold : float, default 0.5
        Below this landmark-model presence the person is lost and re-detected.
    static : bool, default False
        Detect afresh in every frame (independent images).
    """

    def __init__(self, detector: BlazePose, person: tuple[float, float] | None = None,
                 presence_threshold: float = 0.5, static: bool = False):
        self.detector = detector
        self.person = person
        self.presence_threshold = presence_threshold
        self.static = static
        self._roi: Roi | None = None
        self._last: Roi | None = None
        self._lost_since: float | None = None
        # The crop follows smoothed alignment points (as MediaPipe's), which keeps the
        # crop, and so the landmarks, from jittering.
        self._crop_filter = OneEuroFilter()

    def _choose(self, dets: list[Detection], now: float) -> Detection | None:
        if not dets:
            return None
        if self._last is None:
            if self.person is not None:
                px, py = self.person
                return min(dets, key=lambda d: np.hypot(d.roi.x - px, d.roi.y - py) / d.roi.size)
            return max(dets, key=lambda d: d.roi.size * d.score)
        last = np.array([self._last.x, self._last.y])
        dist = [np.hypot(*(np.array([d.roi.x, d.roi.y]) - last)) / self._last.size for d in dets]
        best = int(np.argmin(dist))
        long_lost = self._lost_since is not None and now - self._lost_since > 2.0
        return dets[best] if dist[best] < 1.0 or long_lost else None

    def step(self, rgb: np.ndarray, now: float) -> LandmarkResult | None:
        """Landmarks of the followed person in ``rgb``, or None when not found."""
        result = None
        if self._roi is not None and not self.static:
            result = self.detector.landmarks(rgb, self._roi)
            if result.presence < self.presence_threshold:
                result = None
        if result is None:
            det = self._choose(self.detector.detect(rgb), now)
            if det is not None:
                result = self.detector.landmarks(rgb, det.roi)
                if result.presence < self.presence_threshold:
                    result = None
        if result is None:
            self._roi = None
            self._crop_filter.reset()
            if self._lost_since is None:
                self._lost_since = now
            return None
        box = result.person_box()
        points = self._crop_filter(result.landmarks[33:35], now, 0.5 * (box[2] - box[0] + box[3] - box[1]))
        self._roi = roi_from_alignment(points[0], points[1])
        self._last = self._roi
        self._lost_since = None
        return result


def _observation(t: float, res: LandmarkResult | None, scale: float) -> FrameObservation:
    if res is None:
        return FrameObservation(t, False)
    return FrameObservation(
        time=t, detected=True, landmarks=res.landmarks[:33] * scale, visibility=res.visibility[:33],
        world=res.world, candidates=res.candidates * scale, scores=res.candidate_scores,
        valid=res.candidate_valid, colours=res.candidate_colours)


def track_frames(frames: Iterable[tuple[float, np.ndarray]], fps: float = 30.0,
                 person: tuple[float, float] | None = None, params: InferenceParams | None = None,
                 window: int = 24, context: int = 4, lookahead: int = 4, max_side: int = 1280,
                 static: bool = False, detector: BlazePose | None = None) -> Iterator[FrameResult]:
    """Track one person through a stream of frames.

    Parameters
    ----------
    frames : iterable of (time_seconds, (H, W, 3) uint8 RGB)
    fps : float, default 30
        Nominal rate (scales the temporal terms; timestamps are kept as given).
    person : (x, y) px, optional
        Follow the person nearest this point (default: the most prominent).
    params : InferenceParams, optional
        Factor-graph weights (defaults documented there).
    window, context, lookahead : int, default 24, 4, 4
        Sliding-window sizes (see :class:`animacy.capture.inference.SlidingWindow`);
        a frame comes out ``lookahead`` frames after it went in.
    max_side : int, default 1280
        Frames larger than this are downscaled for the models; results are reported in
        the original pixels.
    static : bool, default False
        Detect in every frame (unrelated images).
    detector : BlazePose, optional
        Reuse a loaded detector.

    Yields
    ------
    FrameResult, in frame order.
    """
    detector = detector or BlazePose()
    follower = PersonFollower(detector, person, static=static)
    windowed = SlidingWindow(params, window=window, context=context, lookahead=lookahead, fps=fps)
    raw: dict[int, np.ndarray | None] = {}
    index = 0

    def results(estimates: list[FrameEstimate]) -> Iterator[FrameResult]:
        nonlocal index
        for est in estimates:
            yield _frame_result(index, est, raw.pop(index))
            index += 1

    count = 0
    for t, rgb in frames:
        h, w = rgb.shape[:2]
        scale = max(h, w) / max_side if max(h, w) > max_side else 1.0
        work = cv2.resize(rgb, (round(w / scale), round(h / scale)), interpolation=cv2.INTER_AREA) if scale > 1 else rgb
        if follower.person is not None and count == 0 and scale > 1:
            follower.person = (person[0] / scale, person[1] / scale)
        res = follower.step(work, t)
        obs = _observation(t, res, scale)
        raw[count] = None if res is None else obs.landmarks
        count += 1
        yield from results(windowed.push(obs))
    yield from results(windowed.flush())


def _frame_result(index: int, est: FrameEstimate, raw: np.ndarray | None) -> FrameResult:
    if not est.detected:
        return FrameResult(index, est.time, False)
    joints, conf = schema_from_mediapipe(est.landmarks, est.visibility)
    world, _ = schema_from_mediapipe(est.world)
    kp = np.concatenate([joints, conf[:, None]], axis=1)
    return FrameResult(index, est.time, True, kp, world, est.landmarks, raw)


class GapFiller:
    """Streaming gap filling: frames go in one at a time and come out in order, each as
    soon as its values are final (a frame in a gap waits until the gap closes or grows
    past ``max_gap``, so at most ``max_gap`` seconds of frames are held).

    A gap of undetected frames no longer than ``max_gap`` seconds between two detections
    gets linearly interpolated keypoints (confidence the smaller of the two ends) and
    ``interpolated = True``; ``detected`` stays False. Longer gaps stay empty and get a
    warning (:attr:`warnings`, complete after :meth:`flush`).

    Parameters
    ----------
    max_gap : float, default 0.5
        Seconds.
    """

    def __init__(self, max_gap: float = 0.5):
        self.max_gap = max_gap
        self.warnings: list[str] = []
        self._gaps: list[str] = []
        self._first: str | None = None
        self._count = 0
        self._time = -np.inf
        self._anchor: tuple[int, float, np.ndarray, np.ndarray | None] | None = None  # last detection
        self._pending: list[list] = []  # the frames since it, while the gap may still be filled
        self._gap_start: tuple[int, float] | None = None  # first frame of the current gap
        self._gap_end = 0.0  # time of its latest frame
        self._long = False  # the current gap is already longer than max_gap

    def push(self, time: float, detected: bool, keypoints2d: np.ndarray,
             detector3d: np.ndarray | None = None) -> list[tuple]:
        """Add the next frame.

        Parameters
        ----------
        time : float
            Seconds; a time before the previous frame's is clamped to it (broken containers).
        detected : bool
        keypoints2d : (J, 3) float
            NaN where not detected.
        detector3d : (J, 3) float or None

        Returns
        -------
        list of ``(time, detected, interpolated, keypoints2d (J, 3), detector3d (J, 3) or None)``
            The frames finished by this one, in order.
        """
        index, self._count = self._count, self._count + 1
        self._time = time = max(float(time), self._time)
        frame = [time, bool(detected), False, keypoints2d, detector3d]
        if not detected:
            self._gap_end = time
            if self._anchor is None or self._long:
                return [tuple(frame)]
            if self._gap_start is None:
                self._gap_start = (index, time)
            self._pending.append(frame)
            if time - self._gap_start[1] > self.max_gap + 1e-9:  # it cannot be filled any more
                self._long = True
                out, self._pending = [tuple(f) for f in self._pending], []
                return out
            return []
        out = []
        if self._anchor is None:
            if index > 0:
                self._first = f"person not found in the first {index} frames; left empty"
        elif self._gap_start is not None:
            a, t_a, kp_a, d3_a = self._anchor
            span = time - t_a
            gap_len = self._gap_end - self._gap_start[1] + (span / (index - a))
            if gap_len <= self.max_gap + 1e-9:
                for f in self._pending:
                    u = (f[0] - t_a) / max(span, 1e-9)
                    kp = (1 - u) * kp_a + u * keypoints2d
                    kp[:, 2] = np.minimum(kp_a[:, 2], keypoints2d[:, 2])
                    f[3] = kp
                    if d3_a is not None and detector3d is not None:
                        f[4] = (1 - u) * d3_a + u * detector3d
                    f[2] = True
            else:
                self._gaps.append(f"person not found for {gap_len:.2f} s (frames {a + 1}-{index - 1}, "
                                  f"{self._gap_start[1]:.2f}-{self._gap_end:.2f} s); left empty")
            out = [tuple(f) for f in self._pending]
        self._pending, self._gap_start, self._long = [], None, False
        self._anchor = (index, time, keypoints2d, detector3d)
        out.append(tuple(frame))
        return out

    def flush(self) -> list[tuple]:
        """The frames still held (the end of the clip leaves them empty); completes
        :attr:`warnings`."""
        out, self._pending = [tuple(f) for f in self._pending], []
        if self._anchor is None:
            self.warnings = ["no person was detected in any frame"] if self._count else []
            return out
        last = self._anchor[0]
        self.warnings = self._gaps + ([self._first] if self._first else [])
        if last < self._count - 1:
            self.warnings.append(f"person not found in the last {self._count - 1 - last} frames; left empty")
        return out


def fill_gaps(track: PoseTrack, max_gap: float = 0.5) -> list[str]:
    """Interpolate gaps of undetected frames no longer than ``max_gap`` seconds (in place),
    as :class:`GapFiller` does.

    Returns
    -------
    list of str
        One warning per gap left empty.
    """
    filler = GapFiller(max_gap)
    d3 = track.detector3d
    done = []
    for f in range(track.num_frames):
        done += filler.push(track.times[f], track.detected[f], track.keypoints2d[f], None if d3 is None else d3[f])
    done += filler.flush()
    for f, (_, _, interpolated, kp, d) in enumerate(done):
        if interpolated:
            track.keypoints2d[f] = kp
            if d3 is not None:
                d3[f] = d
            track.interpolated[f] = True
    return filler.warnings


class TrackStream:
    """Streamed :class:`FrameResult` s → consecutive :class:`PoseTrack` sections of one
    clip, short gaps filled (:class:`GapFiller`), in memory independent of the clip's
    length.

    Parameters
    ----------
    results : iterable of FrameResult
    fps : float
    width, height : int
    max_gap : float, default 0.5
        Longest gap (seconds) that is interpolated.
    meta : dict, optional
        Each section's ``meta``.
    section_frames : int, default 256
        Frames per section (the last may be shorter; a clip of no frames gives one empty
        section).

    Iterate once. :attr:`warnings` (as :func:`fill_gaps` gives them for the whole clip)
    and :attr:`frames` / :attr:`detected` counts are complete when the last section is
    yielded.
    """

    def __init__(self, results: Iterable[FrameResult], fps: float, width: int, height: int, max_gap: float = 0.5,
                 meta: dict | None = None, section_frames: int = 256):
        self.results, self.fps, self.width, self.height = results, fps, width, height
        self.max_gap, self.meta, self.section_frames = max_gap, dict(meta or {}), section_frames
        self.warnings: list[str] = []
        self.frames = self.detected = 0

    def _section(self, frames: list[tuple]) -> PoseTrack:
        j = len(human.JOINTS)
        self.frames += len(frames)
        self.detected += sum(f[1] for f in frames)
        return PoseTrack(fps=self.fps, width=self.width, height=self.height, joints=list(human.JOINTS),
                         times=[f[0] for f in frames], detected=[f[1] for f in frames],
                         interpolated=[f[2] for f in frames],
                         keypoints2d=np.array([f[3] for f in frames]).reshape(-1, j, 3),
                         detector3d=np.array([f[4] for f in frames]).reshape(-1, j, 3), meta=dict(self.meta))

    def __iter__(self) -> Iterator[PoseTrack]:
        filler = GapFiller(self.max_gap)
        empty = np.full((len(human.JOINTS), 3), np.nan)
        done: list[tuple] = []
        sections = 0
        for r in self.results:
            done += filler.push(r.time, r.detected, r.keypoints2d if r.detected else empty.copy(),
                                r.detector3d if r.detected else empty.copy())
            if len(done) >= self.section_frames:
                yield self._section(done[:self.section_frames])
                done, sections = done[self.section_frames:], sections + 1
        done += filler.flush()
        self.warnings = filler.warnings
        while done or not sections:
            yield self._section(done[:self.section_frames])
            done, sections = done[self.section_frames:], sections + 1

    def collect(self) -> PoseTrack:
        """The whole clip as one track, ``meta["warnings"]`` set."""
        track = PoseTrack.concatenate(list(self))
        track.meta["warnings"] = self.warnings
        return track


def track_from_results(results: Iterable[FrameResult], fps: float, width: int, height: int,
                       max_gap: float = 0.5, meta: dict | None = None) -> PoseTrack:
    """Collect streamed results into a PoseTrack, interpolating short gaps.

    Warnings about long gaps go to ``track.meta["warnings"]``.
    """
    return TrackStream(results, fps, width, height, max_gap, meta).collect()


def video_stream(path: str | os.PathLike, person: tuple[float, float] | None = None,
                 params: InferenceParams | None = None, max_gap: float = 0.5, progress=None,
                 **kwargs) -> TrackStream:
    """Track one person through a video file as a :class:`TrackStream` (frames decoded,
    tracked and handed on one at a time; parameters as :func:`track_video`)."""
    from animacy.io.video import probe, read_frames

    info = probe(path)
    frames = read_frames(path)
    if progress is not None:
        frames = _counting(frames, progress, info.frames)
    results = track_frames(frames, fps=info.fps, person=person, params=params, **kwargs)
    return TrackStream(results, info.fps, info.width, info.height, max_gap,
                       meta={"source": str(path), "rotation": info.rotation, "tracker": "animacy"})


def track_video(path: str | os.PathLike, person: tuple[float, float] | None = None,
                params: InferenceParams | None = None, max_gap: float = 0.5, progress=None,
                **kwargs) -> PoseTrack:
    """Track one person through a video file (rotation metadata applied, timestamps kept).

    Parameters
    ----------
    path : path of the video
    person : (x, y) px in the displayed frame, optional
    params : InferenceParams, optional
    max_gap : float, default 0.5
        Longest gap (seconds) that is interpolated.
    progress : callable(done_frames, total_frames), optional
    **kwargs : passed to :func:`track_frames` (window, context, lookahead, max_side, ...).
    """
    return video_stream(path, person, params, max_gap, progress, **kwargs).collect()


def _counting(frames, progress, total):
    for i, item in enumerate(frames):
        yield item
        progress(i + 1, total)


def read_image(path: str | os.PathLike) -> np.ndarray:
    """``(H, W, 3) uint8`` RGB of an image file (EXIF orientation applied)."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "file not found")
    # OpenCV prints its own warnings about damaged images on stderr; the InputError below
    # is the one line the user sees (2 = OpenCV's LOG_LEVEL_ERROR).
    level = cv2.getLogLevel()
    cv2.setLogLevel(2)
    try:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    finally:
        cv2.setLogLevel(level)
    if bgr is None:
        raise InputError(path, "not a readable image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def track_image(path: str | os.PathLike, person: tuple[float, float] | None = None,
                params: InferenceParams | None = None) -> PoseTrack:
    """Pose of one person in an image: a one-frame track."""
    return image_stream(path, person, params).collect()


def image_stream(path: str | os.PathLike, person: tuple[float, float] | None = None,
                 params: InferenceParams | None = None) -> TrackStream:
    """:func:`track_image` as a one-frame :class:`TrackStream`."""
    rgb = read_image(path)
    h, w = rgb.shape[:2]
    results = track_frames([(0.0, rgb)], fps=30.0, person=person, params=params, static=True)
    return TrackStream(results, 30.0, w, h, meta={"source": str(path), "tracker": "animacy"})


def camera_frames(index: int, max_frames: int | None = None) -> Iterator[tuple[float, np.ndarray]]:
    """Frames of webcam ``index`` as ``(seconds since start, RGB)``."""
    cap = cv2.VideoCapture(index)
    if not cap.isOpened():
        raise InputError(f"--camera {index}", "cannot open the camera")
    start = _time.monotonic()
    try:
        n = 0
        while max_frames is None or n < max_frames:
            ok, bgr = cap.read()
            if not ok:
                break
            n += 1
            yield _time.monotonic() - start, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    finally:
        cap.release()
