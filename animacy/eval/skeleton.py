"""Skeleton accuracy metrics of the auto-rigging literature (RigNet, Puppeteer, RigAnything).

Every distance is measured after scaling so that the mesh bounding box's longest side
is 1; :func:`evaluate_skeleton` reports distances multiplied by 100 (the papers' "×10⁻²").

* IoU / precision / recall: predicted and ground-truth joints are matched one-to-one
  (Hungarian assignment on Euclidean distance); a pair counts as matched when it is
  closer than the ground-truth joint's local shape diameter (:func:`shape_diameters`).
  ``IoU = 2·matched / (N_pred + N_gt)``, ``precision = matched / N_pred``,
  ``recall = matched / N_gt``.
* CD-J2J: symmetric mean distance from each joint to the nearest joint of the other
  skeleton (:func:`chamfer_joint_to_joint`).
* CD-J2B: the same from joints to the nearest bone segment of the other skeleton
  (:func:`chamfer_joint_to_bone`).
* CD-B2B: the same between points sampled along the bones every ``step``
  (:func:`chamfer_bone_to_bone`).
"""
from __future__ import annotations

import re

import numpy as np
import trimesh
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from animacy.skeleton import Skeleton

_DUPLICATE = re.compile(r"_dup_\d+$")


def normalization_scale(vertices: np.ndarray) -> float:
    """Longest side of the axis-aligned bounding box of ``vertices`` ``(V, 3)``."""
    vertices = np.asarray(vertices, dtype=np.float64)
    side = float(np.max(vertices.max(axis=0) - vertices.min(axis=0)))
    return side if side > 0 else 1.0


def drop_duplicate_joints(skeleton: Skeleton) -> Skeleton:
    """Remove RigNet's ``*_dup_N`` joints (copies of a joint with several children that
    RigNet adds so that each bone has its own skin weights); their children are
    re-attached to the nearest kept ancestor."""
    keep = [j for j in skeleton.order if not _DUPLICATE.search(skeleton.names[j])]
    return skeleton if len(keep) == skeleton.num_joints else skeleton.subset(keep)


def _bone_segments(skeleton: Skeleton) -> np.ndarray:
    """``(B, 2, 3)`` parent and child positions of each bone."""
    bones = skeleton.bones()
    return skeleton.rest_positions[bones].reshape(-1, 2, 3)


def point_segment_distances(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distances ``(P, S)`` from points ``(P, 3)`` to segments ``(S, 2, 3)``."""
    a = segments[:, 0][None]  # (1, S, 3)
    ab = (segments[:, 1] - segments[:, 0])[None]
    ap = points[:, None] - a  # (P, S, 3)
    denom = np.maximum(np.einsum("psk,psk->ps", ab, ab), 1e-30)
    t = np.clip(np.einsum("psk,psk->ps", ap, ab) / denom, 0.0, 1.0)
    return np.linalg.norm(ap - t[..., None] * ab, axis=-1)


def shape_diameters(
    vertices: np.ndarray, faces: np.ndarray, skeleton: Skeleton, n_rays: int = 14
) -> np.ndarray:
    """Local shape diameter at every joint, the tolerance of joint matching.

    From each joint, ``n_rays`` rays are cast evenly around the plane perpendicular to its
    bone (the bone to its parent, or to its first child for the root) and the mean
    first-hit distance is returned. A joint whose rays all miss (outside an open mesh)
    gets twice its distance to the nearest surface point.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
    skeleton : Skeleton with J joints
    n_rays : int, default 14

    Returns
    -------
    (J,) float, in the units of ``vertices``.
    """
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    pos = skeleton.rest_positions
    joints = skeleton.num_joints
    axis = np.zeros((joints, 3))
    for j in range(joints):
        p = skeleton.parents[j]
        kids = skeleton.children(j)
        other = pos[p] if p >= 0 else (pos[kids[0]] if kids else pos[j] + [0, 1, 0])
        d = pos[j] - other
        axis[j] = d if np.linalg.norm(d) > 1e-12 else [0, 1, 0]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    # An orthonormal pair spanning the plane perpendicular to each axis.
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(axis, u)
    angles = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    dirs = (np.cos(angles)[None, :, None] * u[:, None] + np.sin(angles)[None, :, None] * w[:, None]).reshape(-1, 3)
    origins = np.repeat(pos, n_rays, axis=0)
    locations, ray_index, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    hit = np.full(len(origins), np.nan)
    hit[ray_index] = np.linalg.norm(locations - origins[ray_index], axis=1)
    hit = hit.reshape(joints, n_rays)
    with np.errstate(invalid="ignore"):
        counts = np.sum(np.isfinite(hit), axis=1)
        mean = np.where(counts > 0, np.nansum(hit, axis=1) / np.maximum(counts, 1), np.nan)
    missing = ~np.isfinite(mean)
    if missing.any():
        _, dist, _ = trimesh.proximity.closest_point(mesh, pos[missing])
        mean[missing] = 2.0 * dist
    return mean


def match_joints(pred: np.ndarray, gt: np.ndarray, tolerance: np.ndarray) -> dict[str, float]:
    """One-to-one Hungarian matching of predicted to ground-truth joints.

    Parameters
    ----------
    pred : (P, 3) float
    gt : (G, 3) float
    tolerance : (G,) float
        A matched pair counts when its distance is below the ground-truth joint's value.

    Returns
    -------
    dict with ``matched`` (count), ``iou`` (``2·matched/(P+G)``), ``precision``, ``recall``.
    """
    dist = np.linalg.norm(pred[:, None] - gt[None], axis=-1)
    rows, cols = linear_sum_assignment(dist)
    matched = int(np.sum(dist[rows, cols] < tolerance[cols]))
    return {
        "matched": matched,
        "iou": 2.0 * matched / (len(pred) + len(gt)),
        "precision": matched / len(pred),
        "recall": matched / len(gt),
    }


def chamfer_joint_to_joint(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric mean nearest-joint distance between joint sets ``(A, 3)`` and ``(B, 3)``."""
    da = cKDTree(b).query(a)[0].mean()
    db = cKDTree(a).query(b)[0].mean()
    return 0.5 * float(da + db)


def chamfer_joint_to_bone(a: Skeleton, b: Skeleton) -> float:
    """Symmetric mean distance from the joints of each skeleton to the nearest bone
    segment of the other (a skeleton without bones counts as its joints)."""

    def one_way(src: Skeleton, dst: Skeleton) -> float:
        seg = _bone_segments(dst)
        if len(seg) == 0:
            return float(cKDTree(dst.rest_positions).query(src.rest_positions)[0].mean())
        return float(point_segment_distances(src.rest_positions, seg).min(axis=1).mean())

    return 0.5 * (one_way(a, b) + one_way(b, a))


def sample_bones(skeleton: Skeleton, step: float) -> np.ndarray:
    """Points ``(N, 3)`` along every bone, at most ``step`` apart, both ends included;
    the joints themselves when the skeleton has no bones."""
    seg = _bone_segments(skeleton)
    if len(seg) == 0:
        return skeleton.rest_positions.copy()
    samples = []
    for a, b in seg:
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        samples.append(a + t * (b - a))
    return np.concatenate(samples)


def chamfer_bone_to_bone(a: Skeleton, b: Skeleton, step: float = 0.005) -> float:
    """Symmetric mean nearest-sample distance between bone samples taken every ``step``."""
    return chamfer_joint_to_joint(sample_bones(a, step), sample_bones(b, step))


def evaluate_skeleton(
    predicted: Skeleton,
    ground_truth: Skeleton,
    vertices: np.ndarray,
    faces: np.ndarray,
    n_rays: int = 14,
    bone_step: float = 0.005,
) -> dict[str, float]:
    """All skeleton metrics for one model.

    Both skeletons and the mesh are scaled so the mesh bounding box's longest side is 1.
    RigNet ``*_dup_N`` joints are dropped from both skeletons first.

    Parameters
    ----------
    predicted, ground_truth : Skeleton
    vertices : (V, 3) float
    faces : (T, 3) int
    n_rays : int, default 14
        Rays per joint for the shape-diameter tolerance.
    bone_step : float, default 0.005
        Bone sample spacing of CD-B2B (normalised units).

    Returns
    -------
    dict: ``iou``, ``precision``, ``recall`` (fractions), ``cd_j2j``, ``cd_j2b``,
    ``cd_b2b`` (normalised distance ×100), ``n_pred``, ``n_gt`` (joint counts).
    """
    scale = 1.0 / normalization_scale(vertices)
    pred = drop_duplicate_joints(predicted).scaled(scale)
    gt = drop_duplicate_joints(ground_truth).scaled(scale)
    verts = np.asarray(vertices, dtype=np.float64) * scale
    tolerance = shape_diameters(verts, faces, gt, n_rays=n_rays)
    match = match_joints(pred.rest_positions, gt.rest_positions, tolerance)
    return {
        "iou": match["iou"],
        "precision": match["precision"],
        "recall": match["recall"],
        "cd_j2j": 100.0 * chamfer_joint_to_joint(pred.rest_positions, gt.rest_positions),
        "cd_j2b": 100.0 * chamfer_joint_to_bone(pred, gt),
        "cd_b2b": 100.0 * chamfer_bone_to_bone(pred, gt, step=bone_step),
        "n_pred": pred.num_joints,
        "n_gt": gt.num_joints,
    }
