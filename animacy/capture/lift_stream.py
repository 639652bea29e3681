"""Lifting a clip of any length to 3D in bounded memory (issue 10, long inputs).

:func:`animacy.capture.lift.lift_track` solves a whole clip at once. :class:`LiftStream`
takes the clip as consecutive :class:`~animacy.posetrack.PoseTrack` sections (e.g. a
:class:`~animacy.capture.tracking.TrackStream`) and hands back lifted sections as it goes:

* A clip no longer than ``calibration_seconds`` is lifted whole by ``lift_track``: the
  results are exactly those of ``lift_track``.
* A longer clip is calibrated on its first ``calibration_seconds`` (the *head*, lifted
  by :func:`~animacy.capture.lift.lift_joints` as a clip of its own): the focal length
  and the bone lengths come from the calibration pass over up to
  ``LiftParams.calibration_frames`` frames spread over the head (not over the whole
  clip), and the ground plane (world frame) is fitted to the head's foot contacts. Both
  are then kept for the rest of the clip, which is lifted in blocks of ``block_seconds``
  by ``lift_joints`` with that calibration; consecutive blocks share
  ``LiftParams.overlap`` frames, cross-faded with the same linear ramps ``lift_joints``
  uses between its windows. Foot contacts are found per block (with the block's own
  statistics: lowest ankle level, person height in pixels), foot locking continues
  exactly across blocks (its shift decays geometrically, so a block starts from the
  previous block's last shift), and each block's motion is made on the one skeleton
  of the estimated bones.

Memory: the head plus one block, whatever the clip's length; only the foot contacts
(2 bytes a frame) are kept for the output's ``meta``. The head must contain a frame
in which the person is seen (at least 8 joints): until one arrives, frames are buffered.
"""
from __future__ import annotations

from typing import Iterable, Iterator

import numpy as np

from animacy import human
from animacy.capture import ground
from animacy.capture.lift import lift_joints, lift_settings, lift_track
from animacy.capture.rotations_from_joints import BONE_NAMES, human_skeleton, motion_from_positions
from animacy.motion import Motion
from animacy.posetrack import PoseTrack

_PELVIS = human.JOINTS.index("pelvis")
#: The ``meta`` keys lifting adds to a track (see :func:`~animacy.capture.lift.lift_track`).
LIFT_META = ("camera", "bone_lengths", "foot_contacts", "world_from_camera", "rest_pose")


def _liftable(track: PoseTrack) -> bool:
    """Whether some frame shows at least 8 joints (what ``lift_joints`` needs)."""
    kp = track.keypoints2d[track.detected]
    seen = np.isfinite(kp[..., :2]).all(-1) & (np.nan_to_num(kp[..., 2]) > 0)
    return bool((seen.sum(1) >= 8).any())


class LiftStream:
    """Lift consecutive sections of one track to 3D joints and motion.

    Parameters
    ----------
    sections : iterable of PoseTrack
        Consecutive sections of one clip (schema joints, ``keypoints2d`` and optionally
        ``detector3d``).
    height : float, default 1.70
        The person's height in metres.
    calibration_seconds : float, default 30
        Length of the head that calibrates a longer clip; clips up to this long are
        lifted whole. The calibration pass uses 40 frames of it (one every 0.75 s at the
        default), and the head's lifting is the largest memory use of a long clip: on the
        320×240 memory bench a 60 s head peaked 24 MiB above the blocks' steady state.
    block_seconds : float, default 10
        Length of each later block (at least ``2 × LiftParams.overlap + 1`` frames).
    **params
        Overrides of :class:`~animacy.capture.lift.LiftParams` fields, plus
        ``lock_feet`` (bool, default True), as :func:`~animacy.capture.lift.lift_track`.

    Iterating yields ``(section, motion)``: the section with ``joints3d (F, 19, 3)``
    (camera coordinates) and ``motion`` its frames of the lifted motion; when nobody is
    detected in the whole clip, the sections come back unlifted with ``motion`` None and
    :attr:`lifted` stays False. After the last section, :attr:`meta` holds the ``meta``
    entries :func:`~animacy.capture.lift.lift_track` adds (:data:`LIFT_META`; plus
    ``calibration_seconds`` when the clip was calibrated on its head).
    """

    def __init__(self, sections: Iterable[PoseTrack], height: float = 1.70, calibration_seconds: float = 30.0,
                 block_seconds: float = 10.0, **params):
        self.sections, self.height = sections, height
        self.calibration_seconds, self.block_seconds = calibration_seconds, block_seconds
        self.lock, self.settings = lift_settings(params)
        self.params = {k: v for k, v in params.items() if k != "lock_feet"}
        self.lifted = False
        self.meta: dict = {}

    def __iter__(self) -> Iterator[tuple[PoseTrack, Motion | None]]:
        stream = iter(self.sections)
        head, frames, seen, ended = [], 0, False, True
        for section in stream:
            head.append(section)
            frames += section.num_frames
            seen = seen or _liftable(section)  # once per section: the head may grow long while nobody is seen
            if frames > self.calibration_seconds * section.fps and seen:
                ended = False
                break
        if ended:
            yield from self._whole(PoseTrack.concatenate(head))
        else:
            yield from self._blocks(PoseTrack.concatenate(head), stream)

    def _whole(self, track: PoseTrack) -> Iterator[tuple[PoseTrack, Motion | None]]:
        if not track.detected.any():
            yield track, None
            return
        lifted, motion = lift_track(track, self.height, lock_feet=self.lock, **self.params)
        self.lifted = True
        self.meta = {k: lifted.meta[k] for k in LIFT_META}
        yield lifted, motion

    def _blocks(self, head: PoseTrack, stream: Iterator[PoseTrack]) -> Iterator[tuple[PoseTrack, Motion]]:
        fps, overlap = head.fps, self.settings.overlap
        block_frames = max(int(round(self.block_seconds * fps)), 2 * overlap + 1)
        fit = lift_joints(head, self.height, self.settings)
        calibration = (fit["focal"], fit["lengths"])
        world_from_camera = ground.world_frame(fit["joints"], fps, head.keypoints2d)
        camera_from_world = np.linalg.inv(world_from_camera)
        skeleton = human_skeleton(fit["lengths"])
        head_seconds = float(head.times[-1] - head.times[0])
        keep = np.exp(-1.0 / (max(self.settings.foot_lock_time, 1e-6) * fps))  # as ground.lock_feet decays
        contacts_all: list[np.ndarray] = []
        previous = None  # (world (19, 3), locked world (19, 3), contacts (2,)) of the last frame handed on
        self.lifted = True

        def hand_on(block: PoseTrack, cam: np.ndarray, count: int) -> Iterator[tuple[PoseTrack, Motion]]:
            """Lift the first ``count`` frames of ``block`` (camera joints ``cam``) to world
            joints, contacts and motion, continuing the foot locking."""
            nonlocal previous
            world = ground.transform(world_from_camera, cam)
            contacts = ground.foot_contacts(world, fps, block.keypoints2d)[:count]
            world = world[:count]
            if not self.lock:
                locked = world
            elif previous is None:
                locked = ground.lock_feet(world, contacts, fps, self.settings.foot_lock_time)
            else:  # continue the previous block's locking: its shift decays by ``keep`` a frame
                last_world, last_locked, last_contacts = previous
                joined = ground.lock_feet(np.concatenate([last_world[None], world]),
                                          np.concatenate([last_contacts[None], contacts]), fps,
                                          self.settings.foot_lock_time)[1:]
                shift = last_locked[_PELVIS] - last_world[_PELVIS]
                locked = joined + keep ** np.arange(1, count + 1)[:, None, None] * shift
            previous = (world[-1], locked[-1], contacts[-1])
            contacts_all.append(contacts)
            for start in range(0, count, block_frames):  # the head too: rotations of a block at a time
                stop = min(start + block_frames, count)
                motion = motion_from_positions(locked[start:stop], fps, skeleton)
                section = block.section(start, stop)
                section.joints3d = ground.transform(camera_from_world, motion.world_positions())
                yield section, motion

        block, cam = head, fit["joints"]
        pending: list[PoseTrack] = []
        for section in stream:
            pending.append(section)
            if sum(s.num_frames for s in pending) < block_frames - overlap:
                continue
            yield from hand_on(block, cam, block.num_frames - overlap)
            block, cam = self._next_block(block, cam, pending, calibration)
            pending = []
        if pending:
            yield from hand_on(block, cam, block.num_frames - overlap)
            block, cam = self._next_block(block, cam, pending, calibration)
        yield from hand_on(block, cam, block.num_frames)
        self.meta = {
            "camera": {"fx": fit["focal"], "fy": fit["focal"], "cx": fit["cx"], "cy": fit["cy"]},
            "bone_lengths": {n: float(v) for n, v in zip(BONE_NAMES, fit["lengths"])},
            "foot_contacts": np.concatenate(contacts_all).tolist(),
            "world_from_camera": world_from_camera.tolist(),
            "rest_pose": "T-pose",
            "calibration_seconds": head_seconds,
        }

    def _next_block(self, block: PoseTrack, cam: np.ndarray, pending: list[PoseTrack],
                    calibration: tuple[float, np.ndarray]) -> tuple[PoseTrack, np.ndarray]:
        """The next block: the last ``overlap`` frames of ``block`` and the ``pending``
        sections, lifted with ``calibration`` and cross-faded into ``cam`` over the overlap."""
        overlap = self.settings.overlap
        tail = block.section(block.num_frames - overlap, block.num_frames)
        nxt = PoseTrack.concatenate([tail] + pending)
        if _liftable(nxt):
            new = lift_joints(nxt, self.height, self.settings, calibration)["joints"]
        else:  # nobody in view for the whole block: hold the last pose
            new = np.repeat(cam[-1:], nxt.num_frames, axis=0)
        up = ((np.arange(overlap) + 1) / (overlap + 1))[:, None, None]
        new[:overlap] = (1 - up) * cam[-overlap:] + up * new[:overlap]
        return nxt, new
