"""Skin-weight accuracy metrics (RigNet / MagicArticulate protocol) and a deformation error.

* Influence precision / recall (:func:`influence_precision_recall`): the prediction is
  zeroed below ``1e-3`` and below ``0.15 ×`` each vertex's largest weight and
  renormalised; over all (vertex, joint) pairs,
  ``precision = |pred>0 ∧ gt>0| / |pred>0|`` and ``recall = |pred>0 ∧ gt>0| / |gt>0|``.
* Average L1 (:func:`average_l1`): ``Σ |w_pred − w_gt| / V``.
* Deformation error (:func:`deformation_error`): both weight sets skin the same mesh
  under the same random joint rotations (linear blend skinning); the mean and largest
  vertex distance, divided by the bounding box's longest side.

Weight matrices are ``(V, J)`` with one column per skeleton joint in the same order.
A vertex whose row is empty (a method that left it unweighted) counts as all-zero in
the first two metrics and stays at its rest position when deformed, as in Blender.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from animacy.eval.skeleton import normalization_scale
from animacy.rig import Rig, deform
from animacy.skeleton import Skeleton


def thresholded_weights(weights: sp.spmatrix, min_weight: float = 1e-3, relative: float = 0.15) -> sp.csr_matrix:
    """``weights`` ``(V, J)`` with entries below ``min_weight`` or below ``relative`` ×
    the row maximum set to zero, rows renormalised (empty rows stay empty)."""
    w = sp.csr_matrix(weights, dtype=np.float64, copy=True)
    row_max = np.asarray(w.max(axis=1).todense()).ravel()
    rows = np.repeat(np.arange(w.shape[0]), np.diff(w.indptr))
    w.data[(w.data < min_weight) | (w.data < relative * row_max[rows])] = 0.0
    w.eliminate_zeros()
    sums = np.asarray(w.sum(axis=1)).ravel()
    rows = np.repeat(np.arange(w.shape[0]), np.diff(w.indptr))
    w.data /= np.where(sums[rows] > 0, sums[rows], 1.0)
    return w


def influence_precision_recall(
    predicted: sp.spmatrix, truth: sp.spmatrix, min_weight: float = 1e-3, relative: float = 0.15
) -> tuple[float, float]:
    """Precision and recall of the influencing joints over all (vertex, joint) pairs.

    Parameters
    ----------
    predicted, truth : (V, J) sparse or dense
        The prediction is thresholded by :func:`thresholded_weights`; the truth counts
        every positive entry.

    Returns
    -------
    precision, recall : float
    """
    pred = thresholded_weights(predicted, min_weight, relative) > 0
    gt = sp.csr_matrix(truth) > 0
    hits = pred.multiply(gt).nnz
    return hits / max(pred.nnz, 1), hits / max(gt.nnz, 1)


def average_l1(predicted: sp.spmatrix, truth: sp.spmatrix) -> float:
    """``Σ_v Σ_j |pred_vj − truth_vj| / V`` for ``(V, J)`` weights."""
    diff = sp.csr_matrix(predicted, dtype=np.float64) - sp.csr_matrix(truth, dtype=np.float64)
    return float(np.abs(diff).sum() / diff.shape[0])


def random_poses(skeleton: Skeleton, num_poses: int = 20, max_angle_deg: float = 45.0, seed: int = 0) -> np.ndarray:
    """Random local rotations ``(P, J, 4)`` (xyzw): a uniformly random axis per joint and
    an angle uniform in ``[0, max_angle_deg]``; the root is rotated too."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(num_poses, skeleton.num_joints, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    half = np.radians(rng.uniform(0.0, max_angle_deg, size=(num_poses, skeleton.num_joints))) / 2
    return np.concatenate([axes * np.sin(half)[..., None], np.cos(half)[..., None]], axis=-1)


def skin_poses(vertices: np.ndarray, skeleton: Skeleton, weights: sp.spmatrix, local_rotations: np.ndarray) -> np.ndarray:
    """Linear-blend-skinned vertices ``(P, V, 3)`` for local rotations ``(P, J, 4)``.

    Rows of ``weights`` are renormalised; empty rows keep their rest position.
    """
    w = sp.csr_matrix(weights, dtype=np.float64)
    sums = np.asarray(w.sum(axis=1)).ravel()
    empty = sums <= 0
    # empty rows: bind to the root for the Rig's validation, then put back at rest
    w = sp.diags(np.where(empty, 0.0, 1.0 / np.where(empty, 1.0, sums))) @ w
    w = w + sp.csr_matrix((np.ones(empty.sum()), (np.flatnonzero(empty), np.full(empty.sum(), skeleton.root))),
                          shape=w.shape)
    rig = Rig(vertices, np.zeros((0, 3), np.int64), skeleton, w)
    world_rot, world_pos = skeleton.forward_kinematics(local_rotations)
    posed = deform(rig, skeleton.world_transforms(world_rot, world_pos))
    posed[:, empty] = rig.vertices[empty]
    return posed


def deformation_error(
    vertices: np.ndarray,
    skeleton: Skeleton,
    predicted: sp.spmatrix,
    truth: sp.spmatrix,
    num_poses: int = 20,
    max_angle_deg: float = 45.0,
    seed: int = 0,
) -> tuple[float, float]:
    """Mean and largest vertex distance between the two skinnings under the same random
    poses (:func:`random_poses`), divided by the bounding box's longest side.

    Returns
    -------
    mean, max : float
    """
    poses = random_poses(skeleton, num_poses, max_angle_deg, seed)
    a = skin_poses(vertices, skeleton, predicted, poses)
    b = skin_poses(vertices, skeleton, truth, poses)
    distance = np.linalg.norm(a - b, axis=-1) / normalization_scale(vertices)
    return float(distance.mean()), float(distance.max())
