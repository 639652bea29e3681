"""Lifting in bounded windows (issue 10): short clips exactly as ``lift_track``, long ones
calibrated on their head and lifted block by block."""
from __future__ import annotations

import numpy as np
import pytest

from animacy.capture.lift import lift_track
from animacy.capture.lift_stream import LIFT_META, LiftStream
from animacy.capture.rotations_from_joints import bone_lengths_from_positions, stature_of
from animacy.eval.pose import pa_mpjpe
from animacy.io.bvh import read_bvh, write_bvh_sections
from animacy.posetrack import PoseTrack
from test_capture_lift import camera_view, projected_track, walk_positions


def sections_of(track: PoseTrack, size: int = 25) -> list[PoseTrack]:
    return [track.section(a, min(a + size, track.num_frames)) for a in range(0, track.num_frames, size)]


@pytest.fixture(scope="module")
def walk():
    cam = camera_view(walk_positions(6.0), yaw_deg=70.0)
    track = projected_track(cam, focal=600.0, fps=30.0, prior_noise=0.02)
    height = stature_of(bone_lengths_from_positions(cam))
    whole, motion = lift_track(track, height=height)
    return cam, track, height, whole, motion


def test_a_clip_within_the_calibration_length_is_lifted_exactly_as_lift_track(walk):
    cam, track, height, whole, motion = walk
    stream = LiftStream(sections_of(track), height=height, calibration_seconds=60.0)
    out = list(stream)
    assert len(out) == 1 and stream.lifted
    lifted, streamed_motion = out[0]
    np.testing.assert_array_equal(lifted.joints3d, whole.joints3d)
    np.testing.assert_array_equal(streamed_motion.rotations, motion.rotations)
    assert stream.meta == {k: whole.meta[k] for k in LIFT_META}


def test_a_longer_clip_is_lifted_in_blocks_with_the_head_calibration(walk, tmp_path):
    cam, track, height, whole, motion = walk
    stream = LiftStream(sections_of(track), height=height, calibration_seconds=2.0, block_seconds=1.5)
    out = list(stream)
    assert len(out) > 3  # the head, then blocks
    joined = PoseTrack.concatenate([section for section, _ in out])
    np.testing.assert_array_equal(joined.times, track.times)
    np.testing.assert_array_equal(joined.keypoints2d, track.keypoints2d)
    # as accurate as the whole-clip solve (6 s of walking away: 31 mm), near it frame by
    # frame, also across the block seams
    assert pa_mpjpe(joined.joints3d, cam) < 1.05 * pa_mpjpe(whole.joints3d, cam)
    assert pa_mpjpe(joined.joints3d, whole.joints3d) < 0.02
    assert stream.meta["camera"]["fx"] == pytest.approx(whole.meta["camera"]["fx"], rel=0.15)
    assert set(LIFT_META) <= set(stream.meta) and stream.meta["calibration_seconds"] >= 2.0
    assert len(stream.meta["foot_contacts"]) == track.num_frames
    # one skeleton for all blocks, whose motion reproduces the camera-space joints
    skeletons = {id(m.skeleton) for _, m in out}
    assert len(skeletons) == 1
    world = np.concatenate([m.world_positions() for _, m in out])
    back = world @ np.linalg.inv(np.array(stream.meta["world_from_camera"]))[:3, :3].T
    back += np.linalg.inv(np.array(stream.meta["world_from_camera"]))[:3, 3]
    np.testing.assert_allclose(back, joined.joints3d, atol=1e-9)
    # the blocks written one at a time make one BVH of the whole clip (what `track -o x.bvh` writes)
    write_bvh_sections((m for _, m in out), tmp_path / "clip.bvh")
    again = read_bvh(tmp_path / "clip.bvh")
    assert again.num_frames == track.num_frames
    names = out[0][1].skeleton.names  # BVH adds an End Site to each leaf
    np.testing.assert_allclose(again.world_positions()[:, [again.skeleton.index(n) for n in names]], world, atol=1e-6)
    # no jump at the seams: the pose (pelvis-relative) and the foot-locked root move
    # there no more than between any other two frames
    seams = np.cumsum([section.num_frames for section, _ in out])[:-1] - 1
    pose = joined.joints3d - joined.joints3d[:, :1]
    for moving in (np.linalg.norm(np.diff(pose, axis=0), axis=-1).max(-1),
                   np.linalg.norm(np.diff(world[:, 0], axis=0), axis=-1)):
        assert moving[seams].max() <= 1.05 * np.delete(moving, seams).max()


def test_a_clip_without_anybody_comes_back_unlifted(walk):
    _, track, *_ = walk
    empty = track.section(0, 40)
    empty.detected[:] = False
    empty.keypoints2d[:] = np.nan
    stream = LiftStream(sections_of(empty), calibration_seconds=60.0)
    out = list(stream)
    assert not stream.lifted and stream.meta == {}
    assert all(motion is None and section.joints3d is None for section, motion in out)
