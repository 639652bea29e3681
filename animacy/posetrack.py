"""PoseTrack: per-frame 2D keypoints (and optionally 3D joints) of one person in a video."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from animacy import human
from animacy.errors import InputError


@dataclass
class PoseTrack:
    """A tracked person.

    Parameters
    ----------
    fps : float
        Nominal frame rate of the video.
    width, height : int
        Image size in pixels (after applying rotation metadata).
    joints : list of str, length J
        Joint names; :data:`animacy.human.JOINTS` for the tracking schema.
    times : (F,) float
        Timestamp of each frame in seconds (non-decreasing; variable frame rate kept).
    detected : (F,) bool
        Whether the person was found in each frame.
    keypoints2d : (F, J, 3) float
        ``(x_px, y_px, confidence)`` per joint; NaN where not detected.
    joints3d : (F, J, 3) float, optional
        3D joints in camera coordinates (metres; x right, y down, z forward), NaN where
        unknown; ``None`` before lifting.
    interpolated : (F,) bool
        Frames whose keypoints were filled in across a short gap.
    detector3d : (F, J, 3) float, optional
        The detector's own 3D estimate (MediaPipe world landmarks mapped to ``joints``:
        metres, pelvis-centred, x right, y down, z forward along the ray through the
        person's crop rather than the optical axis: the lifting stage turns them to the
        camera axes), NaN where undetected; the lifting stage's initialisation and weak prior.
    meta : dict
        Free-form extras written to JSON (camera intrinsics, source file, …).
    """

    fps: float
    width: int
    height: int
    joints: list[str]
    times: np.ndarray
    detected: np.ndarray
    keypoints2d: np.ndarray
    joints3d: np.ndarray | None = None
    interpolated: np.ndarray | None = None
    detector3d: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.joints = [str(j) for j in self.joints]
        self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        self.detected = np.asarray(self.detected, dtype=bool).reshape(-1)
        self.keypoints2d = np.asarray(self.keypoints2d, dtype=np.float64)
        if self.joints3d is not None:
            self.joints3d = np.asarray(self.joints3d, dtype=np.float64)
        if self.detector3d is not None:
            self.detector3d = np.asarray(self.detector3d, dtype=np.float64)
        if self.interpolated is None:
            self.interpolated = np.zeros(len(self.times), dtype=bool)
        self.interpolated = np.asarray(self.interpolated, dtype=bool).reshape(-1)
        self.validate()

    def validate(self) -> None:
        """Raise InputError when shapes disagree or times go backwards."""
        f, j = len(self.times), len(self.joints)
        if self.keypoints2d.shape != (f, j, 3):
            raise InputError("pose track", f"keypoints2d have shape {self.keypoints2d.shape}, expected ({f}, {j}, 3)")
        if self.detected.shape != (f,) or self.interpolated.shape != (f,):
            raise InputError("pose track", "detected/interpolated flags do not match the frame count")
        for label, arr in (("joints3d", self.joints3d), ("detector3d", self.detector3d)):
            if arr is not None and arr.shape != (f, j, 3):
                raise InputError("pose track", f"{label} have shape {arr.shape}, expected ({f}, {j}, 3)")
        if f > 1 and np.any(np.diff(self.times) < 0):
            raise InputError("pose track", "frame times go backwards")
        if not (self.fps > 0 and self.width > 0 and self.height > 0):
            raise InputError("pose track", "fps, width and height must be positive")

    @property
    def num_frames(self) -> int:
        return len(self.times)

    def joint_index(self, name: str) -> int:
        try:
            return self.joints.index(name)
        except ValueError:
            raise InputError("pose track", f"has no joint named {name!r}") from None

    def section(self, start: int, stop: int) -> "PoseTrack":
        """Frames ``start:stop`` as a new track (copies; same header and meta, with the
        per-frame ``meta["frame_extras"]`` cut to those frames)."""
        def part(arr):
            return None if arr is None else arr[start:stop].copy()
        meta = dict(self.meta)
        if meta.get("frame_extras") is not None:
            meta["frame_extras"] = list(meta["frame_extras"][start:stop])
        return replace(self, times=part(self.times), detected=part(self.detected), keypoints2d=part(self.keypoints2d),
                       joints3d=part(self.joints3d), interpolated=part(self.interpolated),
                       detector3d=part(self.detector3d), meta=meta)

    @classmethod
    def concatenate(cls, tracks: "Sequence[PoseTrack]") -> "PoseTrack":
        """Consecutive sections of one clip as one track (header and meta of the first;
        ``joints3d`` / ``detector3d`` and ``meta["frame_extras"]`` kept only when every
        section has them)."""
        first = tracks[0]

        def joined(name):
            parts = [getattr(t, name) for t in tracks]
            return None if any(p is None for p in parts) else np.concatenate(parts)
        meta = dict(first.meta)
        extras = [t.meta.get("frame_extras") for t in tracks]
        if any(e is None for e in extras):
            meta.pop("frame_extras", None)
        else:
            meta["frame_extras"] = [entry for e in extras for entry in e]
        return replace(first, times=joined("times"), detected=joined("detected"), keypoints2d=joined("keypoints2d"),
                       joints3d=joined("joints3d"), interpolated=joined("interpolated"),
                       detector3d=joined("detector3d"), meta=meta)

    @classmethod
    def empty(cls, fps: float, width: int, height: int, frames: int, joints: list[str] | None = None) -> "PoseTrack":
        """A track of ``frames`` undetected frames at a constant rate."""
        names = list(human.JOINTS if joints is None else joints)
        return cls(
            fps=fps, width=width, height=height, joints=names,
            times=np.arange(frames) / fps, detected=np.zeros(frames, bool),
            keypoints2d=np.full((frames, len(names), 3), np.nan),
        )
