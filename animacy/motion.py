"""Motion: a skeleton animated by per-frame local rotations and a root trajectory."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from animacy import rotations
from animacy.errors import InputError
from animacy.skeleton import Skeleton


@dataclass
class Motion:
    """Per-frame pose of a :class:`Skeleton`.

    Parameters
    ----------
    skeleton : Skeleton
        Joints and rest pose; the rotations below are relative to it.
    rotations : (F, J, 4) float
        Local joint rotations ``(x, y, z, w)`` relative to the rest frame.
    root_positions : (F, 3) float
        World position of the root joint per frame.
    fps : float
        Frames per second; frame ``f`` is at time ``f / fps``.
    offsets : (F, J, 3) float, optional
        Per-frame local offsets from the parent, for sources whose bones translate
        (some glTF and BVH files); ``None`` means the rest offsets (rigid bones).
    """

    skeleton: Skeleton
    rotations: np.ndarray
    root_positions: np.ndarray
    fps: float
    offsets: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.rotations = np.asarray(self.rotations, dtype=np.float64)
        self.root_positions = np.asarray(self.root_positions, dtype=np.float64)
        if self.offsets is not None:
            self.offsets = np.asarray(self.offsets, dtype=np.float64)
        self.fps = float(self.fps)
        self.validate()

    def validate(self) -> None:
        """Raise InputError on wrong shapes, NaN/Inf, non-unit quaternions or a bad fps."""
        count = self.skeleton.num_joints
        frames = self.rotations.shape[0] if self.rotations.ndim == 3 else -1
        if self.rotations.shape != (frames, count, 4) or frames < 1:
            raise InputError("motion", f"rotations have shape {self.rotations.shape}, expected (F, {count}, 4) with F >= 1")
        if self.root_positions.shape != (frames, 3):
            raise InputError("motion", f"root positions have shape {self.root_positions.shape}, expected ({frames}, 3)")
        if self.offsets is not None and self.offsets.shape != (frames, count, 3):
            raise InputError("motion", f"offsets have shape {self.offsets.shape}, expected ({frames}, {count}, 3)")
        for label, arr in (("rotations", self.rotations), ("root positions", self.root_positions), ("offsets", self.offsets)):
            if arr is not None and not np.all(np.isfinite(arr)):
                raise InputError("motion", f"{label} contain NaN or Inf")
        norms = np.linalg.norm(self.rotations, axis=-1)
        if np.any(np.abs(norms - 1.0) > 1e-4):
            raise InputError("motion", "rotations are not unit quaternions")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError("motion", f"fps must be positive, got {self.fps}")

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def times(self) -> np.ndarray:
        """Time of each frame in seconds, ``(F,)``."""
        return np.arange(self.num_frames) / self.fps

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps

    def world(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations ``(F, J, 4)`` and positions ``(F, J, 3)`` of every joint."""
        return self.skeleton.forward_kinematics(self.rotations, self.root_positions, self.offsets)

    def world_positions(self) -> np.ndarray:
        """World joint positions ``(F, J, 3)``."""
        return self.world()[1]

    def world_transforms(self) -> np.ndarray:
        """4×4 joint world transforms ``(F, J, 4, 4)`` (input to :func:`animacy.rig.deform`)."""
        return self.skeleton.world_transforms(*self.world())

    def slice(self, start: int, stop: int) -> "Motion":
        """Frames ``start:stop``."""
        off = None if self.offsets is None else self.offsets[start:stop]
        return Motion(self.skeleton, self.rotations[start:stop], self.root_positions[start:stop], self.fps, off)

    def resample(self, fps: float) -> "Motion":
        """The motion at another frame rate (slerp for rotations, linear for positions)."""
        new_times = np.arange(0.0, self.duration + 1e-9, 1.0 / fps)
        if self.num_frames == 1:
            return Motion(self.skeleton, self.rotations.copy(), self.root_positions.copy(), fps, self.offsets)
        rot = rotations.normalize(rotations.slerp(self.times, self.rotations, new_times))
        root = np.stack([np.interp(new_times, self.times, self.root_positions[:, k]) for k in range(3)], axis=1)
        off = None
        if self.offsets is not None:
            flat = self.offsets.reshape(self.num_frames, -1)
            off = np.stack([np.interp(new_times, self.times, flat[:, k]) for k in range(flat.shape[1])], axis=1)
            off = off.reshape(len(new_times), self.skeleton.num_joints, 3)
        return Motion(self.skeleton, rot, root, fps, off)

    def __repr__(self) -> str:
        return f"Motion({self.num_frames} frames at {self.fps:g} fps, {self.skeleton!r})"
