"""Pose metrics of animacy.eval.pose (used by the synthetic suite)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from animacy.eval.pose import (acceleration_error, joint_errors, mean_2d_error, mpjpe, pa_mpjpe, pck,
                               procrustes_align)


@pytest.fixture
def poses():
    rng = np.random.default_rng(0)
    return rng.normal(size=(6, 19, 3))


def test_mean_2d_error_ignores_nan_and_confidence():
    truth = np.zeros((2, 3, 2))
    pred = np.zeros((2, 3, 3))
    pred[..., 0] = 3.0
    pred[..., 1] = 4.0
    pred[1, 0] = np.nan
    assert mean_2d_error(pred, truth) == pytest.approx(5.0)
    mask = np.array([[True, False, False], [False, False, False]])
    assert mean_2d_error(pred, truth, mask=mask) == pytest.approx(5.0)
    assert np.isnan(mean_2d_error(np.full((1, 3, 2), np.nan), truth[:1]))


def test_pck_counts_joints_within_per_frame_thresholds():
    truth = np.zeros((2, 4, 2))
    pred = np.zeros((2, 4, 2))
    pred[:, :, 0] = [1.0, 2.0, 3.0, 4.0]
    assert pck(pred, truth, 2.5) == pytest.approx(0.5)
    assert pck(pred, truth, np.array([1.5, 10.0])) == pytest.approx((1 + 4) / 8)


def test_mpjpe_root_alignment(poses):
    shifted = poses + np.array([1.0, -2.0, 0.5])
    assert mpjpe(shifted, poses) == pytest.approx(0.0, abs=1e-12)
    assert mpjpe(shifted, poses, root=None) == pytest.approx(np.sqrt(1 + 4 + 0.25))
    pred = poses.copy()
    pred[:, 3] += [0.0, 0.0, 0.2]
    assert mpjpe(pred, poses) == pytest.approx(0.2 / 19)


def test_pa_mpjpe_is_invariant_to_similarity_but_not_to_shape(poses):
    R = Rotation.from_euler("xyz", [0.3, -1.0, 2.0]).as_matrix()
    similar = 1.7 * poses @ R.T + np.array([3.0, 1.0, -2.0])
    assert pa_mpjpe(similar, poses) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(procrustes_align(similar, poses), poses, atol=1e-9)
    mirrored = poses * np.array([-1.0, 1.0, 1.0])  # a reflection is not a rotation
    assert pa_mpjpe(mirrored, poses) > 0.1
    with_nan = similar.copy()
    with_nan[0, 2] = np.nan
    assert pa_mpjpe(with_nan, poses) == pytest.approx(0.0, abs=1e-9)


def test_acceleration_error_of_constant_velocity_is_zero():
    t = np.arange(10.0)[:, None, None]
    truth = np.broadcast_to(t * np.array([1.0, 0.5, 0.0]), (10, 4, 3)).copy()
    assert acceleration_error(truth + 0.3 * t, truth, root=None) == pytest.approx(0.0, abs=1e-12)
    jitter = truth.copy()
    jitter[5] += [0.0, 0.0, 1.0]
    # The spike appears in three second differences: |1|, |−2|, |1| over 8 × 4 values.
    assert acceleration_error(jitter, truth, root=None) == pytest.approx(4 * 4 / 32)
    assert acceleration_error(jitter, truth, fps=10, root=None) == pytest.approx(100 * 4 * 4 / 32)
    assert np.isnan(acceleration_error(truth[:2], truth[:2]))


def test_joint_errors_shape_mismatch():
    with pytest.raises(ValueError):
        joint_errors(np.zeros((2, 3, 2)), np.zeros((2, 4, 2)))
