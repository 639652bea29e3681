"""Headless Blender opens the human BVH that lifting writes (issue 7)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from animacy import human
from animacy.capture.lift import lift_track
from animacy.eval.blender import BlenderUnavailable, run_blender_script
from animacy.io.bvh import write_bvh

from test_capture_lift import camera_view, projected_track, walk_positions

pytestmark = pytest.mark.blender

SCRIPT = Path(__file__).with_name("blender_bvh_inspect.py")


def blender_bvh(path: Path, frames: list[int]) -> dict:
    try:
        return run_blender_script(SCRIPT, path, *frames)
    except BlenderUnavailable as err:
        pytest.fail(str(err))


def test_blender_opens_the_lifted_bvh(tmp_path):
    cam = camera_view(walk_positions(1.5), yaw_deg=60.0)
    out, motion = lift_track(projected_track(cam, focal=600.0, fps=30.0, prior_noise=0.02), height=1.7)
    path = tmp_path / "lifted.bvh"
    write_bvh(motion, path)
    frames = [0, motion.num_frames // 2, motion.num_frames - 1]
    seen = blender_bvh(path, frames)

    assert sorted(seen["bones"]) == sorted(human.JOINTS)
    assert seen["fps"] == pytest.approx(30.0)
    start, end = seen["frame_range"]
    assert end - start + 1 == motion.num_frames
    # Blender's joint positions (its own axes) have our joints' pairwise distances
    ours = motion.world_positions()
    for f in frames:
        heads = np.array([seen["heads"][str(f)][name] for name in human.JOINTS])
        d_blender = np.linalg.norm(heads[:, None] - heads[None], axis=-1)
        d_ours = np.linalg.norm(ours[f][:, None] - ours[f][None], axis=-1)
        np.testing.assert_allclose(d_blender, d_ours, atol=1e-4)
