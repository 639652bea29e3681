"""Skin-weight metrics of animacy.eval.skinning on hand-checked examples."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from animacy.eval.skinning import (
    average_l1,
    deformation_error,
    influence_precision_recall,
    random_poses,
    skin_poses,
    thresholded_weights,
)
from animacy.skeleton import Skeleton


def test_thresholding_drops_small_and_relative_weights():
    w = sp.csr_matrix(np.array([[0.9, 0.1, 0.0005], [0.5, 0.5, 0.0]]))
    t = thresholded_weights(w).toarray()  # 0.1 < 0.15 × 0.9, 0.0005 < 1e-3
    np.testing.assert_allclose(t, [[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]])


def test_precision_recall_and_l1_by_hand():
    truth = sp.csr_matrix(np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]))
    pred = sp.csr_matrix(np.array([[0.8, 0.2, 0.0], [1.0, 0.0, 0.0], [0.0, 0.3, 0.7]]))
    precision, recall = influence_precision_recall(pred, truth)
    # predicted pairs: (0,0) (0,1) (1,0) (2,1) (2,2); true pairs: (0,0) (1,0) (1,1) (2,2)
    assert precision == pytest.approx(3 / 5)
    assert recall == pytest.approx(3 / 4)
    assert average_l1(pred, truth) == pytest.approx((0.4 + 1.0 + 0.6) / 3)
    assert influence_precision_recall(truth, truth) == (1.0, 1.0)
    assert average_l1(truth, truth) == 0.0


def test_random_poses_are_unit_rotations_within_the_angle():
    skeleton = Skeleton(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 2, 0]])
    q = random_poses(skeleton, num_poses=50, max_angle_deg=45.0, seed=3)
    assert q.shape == (50, 3, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0)
    angles = 2 * np.degrees(np.arccos(np.clip(q[..., 3], -1, 1)))
    assert angles.max() <= 45.0 + 1e-9 and angles.max() > 30.0
    np.testing.assert_array_equal(q, random_poses(skeleton, num_poses=50, max_angle_deg=45.0, seed=3))


def test_deformation_error_is_zero_for_equal_weights_and_grows_with_difference():
    skeleton = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    vertices = np.array([[0.1, 0.2, 0.0], [0.1, 0.8, 0.0], [0.1, 1.5, 0.0]])
    rigid = sp.csr_matrix(np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]))
    blended = sp.csr_matrix(np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]))
    assert deformation_error(vertices, skeleton, rigid, rigid) == (0.0, 0.0)
    mean, largest = deformation_error(vertices, skeleton, blended, rigid)
    assert 0 < mean < largest
    # only vertex 1 differs, so the mean is a third of the per-pose average of its error
    poses = random_poses(skeleton)
    a, b = skin_poses(vertices, skeleton, blended, poses), skin_poses(vertices, skeleton, rigid, poses)
    per_vertex = np.linalg.norm(a - b, axis=-1) / 1.3  # bounding box's longest side
    assert per_vertex[:, [0, 2]].max() < 1e-12
    assert mean == pytest.approx(per_vertex.mean())


def test_unweighted_vertices_stay_at_rest():
    skeleton = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    vertices = np.array([[0.1, 0.2, 0.0], [0.1, 1.5, 0.0]])
    weights = sp.csr_matrix(np.array([[0.0, 0.0], [0.0, 2.0]]))  # row 0 empty, row 1 unnormalised
    posed = skin_poses(vertices, skeleton, weights, random_poses(skeleton, num_poses=4))
    np.testing.assert_allclose(posed[:, 0], np.broadcast_to(vertices[0], (4, 3)))
    assert np.linalg.norm(posed[:, 1] - vertices[1], axis=-1).max() > 1e-3
