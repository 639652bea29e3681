"""Track one person's 2D pose through a video, an image or a live stream.

:func:`track_frames` is the streaming API (an iterator of :class:`FrameResult`, each
emitted ``lookahead`` frames after its frame arrived); :func:`track_video` and
:func:`track_image` build a :class:`animacy.posetrack.PoseTrack` from a file, with short
gaps interpolated (:func:`fill_gaps`).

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
        x right, y down, z forward), relabelled left/right like the 2D joints.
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


def fill_gaps(track: PoseTrack, max_gap: float = 0.5) -> list[str]:
    """Interpolate gaps of undetected frames no longer than ``max_gap`` seconds (in place).

    Filled frames get linearly interpolated keypoints (confidence the smaller of the two
    ends) and ``interpolated = True``; ``detected`` stays False. Longer gaps stay empty.

    Returns
    -------
    list of str
        One warning per gap left empty.
    """
    det = np.nonzero(track.detected)[0]
    warnings = []
    if len(det) == 0:
        return ["no person was detected in any frame"] if track.num_frames else []
    for a, b in zip(det[:-1], det[1:]):
        if b == a + 1:
            continue
        span = track.times[b] - track.times[a]
        gap_len = track.times[b - 1] - track.times[a + 1] + (span / (b - a))
        if gap_len <= max_gap + 1e-9:
            for f in range(a + 1, b):
                u = (track.times[f] - track.times[a]) / max(span, 1e-9)
                kp = (1 - u) * track.keypoints2d[a] + u * track.keypoints2d[b]
                kp[:, 2] = np.minimum(track.keypoints2d[a, :, 2], track.keypoints2d[b, :, 2])
                track.keypoints2d[f] = kp
                if track.detector3d is not None:
                    track.detector3d[f] = (1 - u) * track.detector3d[a] + u * track.detector3d[b]
                track.interpolated[f] = True
        else:
            warnings.append(f"person not found for {gap_len:.2f} s (frames {a + 1}-{b - 1}, "
                            f"{track.times[a + 1]:.2f}-{track.times[b - 1]:.2f} s); left empty")
    if det[0] > 0:
        warnings.append(f"person not found in the first {det[0]} frames; left empty")
    if det[-1] < track.num_frames - 1:
        warnings.append(f"person not found in the last {track.num_frames - 1 - det[-1]} frames; left empty")
    return warnings


def track_from_results(results: Iterable[FrameResult], fps: float, width: int, height: int,
                       max_gap: float = 0.5, meta: dict | None = None) -> PoseTrack:
    """Collect streamed results into a PoseTrack, interpolating short gaps.

    Warnings about long gaps go to ``track.meta["warnings"]``.
    """
    times, detected, kp, d3 = [], [], [], []
    j = len(human.JOINTS)
    for r in results:
        times.append(r.time)
        detected.append(r.detected)
        kp.append(r.keypoints2d if r.detected else np.full((j, 3), np.nan))
        d3.append(r.detector3d if r.detected else np.full((j, 3), np.nan))
    times_arr = np.array(times, float)
    # Timestamps must not go backwards (broken containers): keep order, clamp.
    if len(times_arr) > 1:
        times_arr = np.maximum.accumulate(times_arr)
    track = PoseTrack(fps=fps, width=width, height=height, joints=list(human.JOINTS), times=times_arr,
                      detected=np.array(detected, bool), keypoints2d=np.array(kp).reshape(-1, j, 3),
                      detector3d=np.array(d3).reshape(-1, j, 3), meta=dict(meta or {}))
    track.meta["warnings"] = fill_gaps(track, max_gap)
    return track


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
    from animacy.io.video import probe, read_frames

    info = probe(path)
    frames = read_frames(path)
    if progress is not None:
        frames = _counting(frames, progress, info.frames)
    results = track_frames(frames, fps=info.fps, person=person, params=params, **kwargs)
    return track_from_results(results, info.fps, info.width, info.height, max_gap,
                              meta={"source": str(path), "rotation": info.rotation, "tracker": "animacy"})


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
    rgb = read_image(path)
    h, w = rgb.shape[:2]
    results = track_frames([(0.0, rgb)], fps=30.0, person=person, params=params, static=True)
    return track_from_results(results, 30.0, w, h, meta={"source": str(path), "tracker": "animacy"})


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
