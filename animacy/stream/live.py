"""Live VMC streaming: each tracked frame's pose, lifted on its own, sent as it comes.

Lifting a whole clip (:mod:`animacy.capture.lift`) needs the frames after a frame; a
live stream cannot wait for them. :class:`LivePose` lifts one frame at a time from
``FrameResult.detector3d`` — MediaPipe's world landmarks, or with ``lifter="learned"``
(the default of :func:`stream_frames`) the causal learned lifter's pose from the frames up
to it joined with them (:class:`~animacy.capture.learned_lifter.LiveLifter`) — on one T-pose skeleton, sized
from the first frame with a person to the performer's height, and
:func:`~animacy.capture.rotations_from_joints.motion_from_positions` turns the joints into
local rotations. The landmarks are hip-centred, so the pelvis stays at its rest height
above the origin (no travel); feet are not locked. They are also in the camera's axes, so
a camera looking down on the performer would tilt them towards it: the camera's pitch is
taken from the first frame with a person (the pelvis → neck line is made vertical in the
camera's y-z plane; the performer is assumed upright then) and removed from every frame.

:func:`stream_frames` tracks frames with no look-ahead (each pose leaves with its own
frame) and sends every tracked frame (:class:`animacy.io.vmc.VmcSender`);
:func:`stream_video` plays a file at its own rate through it, as a camera would deliver it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from animacy import human
from animacy.capture.rotations_from_joints import bone_lengths_from_positions, human_skeleton, motion_from_positions, stature_of
from animacy.capture.tracking import FrameResult
from animacy.io.vmc import VmcSender
from animacy.skeleton import Skeleton

#: MediaPipe world landmarks (x right, y down, z away from the camera) to the lifted
#: motion's axes (y up, z towards the camera: a performer facing the camera faces +z).
_FROM_MEDIAPIPE = np.array([1.0, -1.0, -1.0])

#: A pose: local rotations ``(19, 4)`` and the root position ``(3,)``.
Pose = tuple[np.ndarray, np.ndarray]


class LivePose:
    """One frame's 3D pose from its tracking result, with no look-ahead.

    Parameters
    ----------
    height : float, default 1.70
        The performer's height in metres: the skeleton's size.
    fps : float, default 30
    """

    def __init__(self, height: float = 1.70, fps: float = 30.0):
        self.height, self.fps = height, fps
        self.skeleton: Skeleton | None = None
        self._scale = 1.0
        self._level = Rotation.identity()  # removes the camera's pitch (set on the first frame)

    def __call__(self, result: FrameResult) -> Pose | None:
        """The pose of ``result``'s person; None when nobody was detected."""
        if not result.detected or result.detector3d is None or not np.all(np.isfinite(result.detector3d)):
            return None
        joints = result.detector3d * _FROM_MEDIAPIPE
        if self.skeleton is None:
            lengths = bone_lengths_from_positions(joints[None])
            self._scale = self.height / stature_of(lengths)
            self.skeleton = human_skeleton(lengths * self._scale)
            torso = joints[human.JOINTS.index("neck")] - joints[human.JOINTS.index("pelvis")]
            pitch = np.arctan2(torso[2], torso[1])  # the torso's lean towards the camera
            self._level = Rotation.from_rotvec([-pitch, 0.0, 0.0])
        root = self.skeleton.root
        joints = self._level.apply(joints) * self._scale
        joints = joints + (self.skeleton.rest_positions[root] - joints[root])
        motion = motion_from_positions(joints[None], self.fps, self.skeleton)
        return motion.rotations[0], motion.root_positions[0]


class VmcStreamer:
    """Lift each tracked frame (:class:`LivePose`) and send it (:class:`VmcSender`).

    Calling it with a :class:`FrameResult` sends that frame (a frame without a person
    as ``OK``/``T`` only) and returns its pose, or None.
    """

    def __init__(self, sender: VmcSender, height: float = 1.70, fps: float = 30.0):
        self.sender = sender
        self.lift = LivePose(height, fps)

    def __call__(self, result: FrameResult) -> Pose | None:
        pose = self.lift(result)
        if pose is None:
            self.sender.send(None, None, None)
        else:
            self.sender.send(self.lift.skeleton, *pose)
        return pose


@dataclass
class StreamStats:
    """What :func:`stream_frames` did.

    Attributes
    ----------
    frames : int
        Frames tracked (each one sent).
    detected : int
        Frames with a person (sent with bones).
    seconds : float
        Wall time from the first frame in to the last frame sent.
    latencies_ms : (frames,) float
        Per frame, milliseconds from the frame's arrival to its bundle sent.
    """

    frames: int = 0
    detected: int = 0
    seconds: float = 0.0
    latencies_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def rate(self) -> float:
        """Frames sent per second of wall time."""
        return (self.frames - 1) / self.seconds if self.frames > 1 and self.seconds > 0 else 0.0


def paced(frames: Iterable[tuple[float, np.ndarray]]) -> Iterator[tuple[float, np.ndarray]]:
    """``frames`` released at their timestamps' rate (as a camera delivers them), not faster."""
    start = None
    for t, rgb in frames:
        now = time.monotonic()
        if start is None:
            start = now - t
        wait = start + t - now
        if wait > 0:
            time.sleep(wait)
        yield t, rgb


def stream_frames(frames: Iterable[tuple[float, np.ndarray]], streamer: VmcStreamer, fps: float = 30.0,
                  person: tuple[float, float] | None = None,
                  on_sent: Callable[[FrameResult, Pose | None], None] | None = None,
                  lifter: str = "learned") -> StreamStats:
    """Track ``frames`` with no look-ahead and stream every one through ``streamer``.

    Parameters
    ----------
    frames : iterable of (seconds, (H, W, 3) uint8 RGB)
    streamer : VmcStreamer
    fps : float, default 30
        The frames' nominal rate.
    person : (x, y) px, optional
        Follow the person nearest this point.
    on_sent : callable(FrameResult, pose or None), optional
        Called after each frame is sent.
    lifter : {"mediapipe", "learned"}, default "learned"
        Each frame's 3D pose: MediaPipe's world landmarks, or the causal learned lifter
        on the 2D keypoints up to it (:class:`~animacy.capture.learned_lifter.LiveLifter`).
    """
    from animacy.capture.learned_lifter import LiveLifter
    from animacy.capture.tracking import track_frames

    arrivals: dict[int, float] = {}

    def arriving():
        for k, item in enumerate(frames):
            arrivals[k] = time.monotonic()
            yield item

    stats, latencies, first = StreamStats(), [], None
    prior = LiveLifter() if lifter == "learned" else None
    for result in track_frames(arriving(), fps=fps, person=person, window=5, context=4, lookahead=0):
        pose = streamer(result if prior is None else prior(result))
        sent = time.monotonic()
        arrived = arrivals.pop(result.index)
        first = arrived if first is None else first
        latencies.append(1000.0 * (sent - arrived))
        stats.frames += 1
        stats.detected += pose is not None
        stats.seconds = sent - first
        if on_sent is not None:
            on_sent(result, pose)
    stats.latencies_ms = np.asarray(latencies)
    return stats


def stream_video(path: str | Path, streamer: VmcStreamer, person: tuple[float, float] | None = None,
                 on_sent: Callable[[FrameResult, Pose | None], None] | None = None,
                 lifter: str = "learned") -> StreamStats:
    """Play the video ``path`` at its own rate and stream every frame (see :func:`stream_frames`)."""
    from animacy.io.video import probe, read_frames

    info = probe(path)
    streamer.lift.fps = info.fps
    return stream_frames(paced(read_frames(path)), streamer, info.fps, person, on_sent, lifter)


def run_stream(video: Path, address: str, allow_remote: bool = False, person: tuple[float, float] | None = None,
               height: float = 1.70, console=None, lifter: str = "learned") -> StreamStats:
    """The ``animacy stream`` command: play ``video`` at its rate, stream it to ``address``
    (``HOST:PORT``), print what was sent."""
    from animacy.capture.lift import check_lifter
    from animacy.errors import InputError

    if not height > 0:
        raise InputError("--height", "must be positive")
    check_lifter(lifter)
    with VmcSender(address, allow_remote) as sender:
        if console is not None:
            console.print(f"streaming {video} to VMC {sender.host}:{sender.port}", highlight=False)
        stats = stream_video(video, VmcStreamer(sender, height), person, lifter=lifter)
    if console is not None:
        median = float(np.median(stats.latencies_ms)) if stats.frames else float("nan")
        console.print(f"sent {stats.frames} frames ({stats.detected} with a person) at {stats.rate:.1f} frames/s; "
                      f"frame → send latency median {median:.1f} ms", highlight=False)
    return stats
