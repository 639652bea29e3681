"""Pose accuracy metrics: 2D keypoint error, PCK, MPJPE, PA-MPJPE, acceleration error.

Conventions shared by every function here:

* Arrays are ``(F, J, D)``: frames, joints, coordinates (D = 2 pixels or 3 metres).
  A single pose ``(J, D)`` is accepted and treated as one frame.
* NaN marks a missing value (undetected frame, unknown joint). A joint with any NaN
  coordinate in prediction *or* truth is left out of the means; a function returns NaN
  when nothing is left. Detection rate is therefore reported separately: these are
  errors *on what was predicted*.
* ``mask`` (optional, ``(F, J)`` or ``(F,)`` bool) restricts the evaluation further (e.g.
  to visible joints or to detected frames).
"""
from __future__ import annotations

import numpy as np


def _frames(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    return a[None] if a.ndim == 2 else a


def _valid(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    ok = np.isfinite(pred).all(-1) & np.isfinite(truth).all(-1)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        ok &= m[:, None] if m.ndim == 1 else m.reshape(ok.shape)
    return ok


def joint_errors(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Euclidean distance per frame and joint, ``(F, J)`` (NaN where either is missing).

    Parameters
    ----------
    pred, truth : (F, J, D) float
    """
    pred, truth = _frames(pred), _frames(truth)
    if pred.shape != truth.shape:
        raise ValueError(f"prediction {pred.shape} and truth {truth.shape} differ in shape")
    return np.linalg.norm(pred - truth, axis=-1)


def mean_2d_error(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean pixel distance between predicted and true 2D keypoints.

    Parameters
    ----------
    pred, truth : (F, J, 2) float
        Pixels (extra trailing columns, e.g. confidence, are ignored).
    mask : (F, J) or (F,) bool, optional

    Returns
    -------
    float
        Pixels; NaN when no joint is comparable.
    """
    pred, truth = _frames(pred)[..., :2], _frames(truth)[..., :2]
    err = joint_errors(pred, truth)
    ok = _valid(pred, truth, mask)
    return float(err[ok].mean()) if ok.any() else float("nan")


def pck(pred: np.ndarray, truth: np.ndarray, threshold: float | np.ndarray, mask: np.ndarray | None = None) -> float:
    """Percentage of correct keypoints: the fraction of comparable joints within
    ``threshold`` of the truth.

    Parameters
    ----------
    pred, truth : (F, J, D) float
        All D coordinates are compared (slice off a confidence column first).
    threshold : float or (F,) float
        Distance in the data's units; per frame for normalised PCK (e.g. 0.5 × head
        size for PCKh, or 0.2 × torso diameter for PCK@0.2).
    mask : (F, J) or (F,) bool, optional

    Returns
    -------
    float in [0, 1]; NaN when no joint is comparable.
    """
    pred, truth = _frames(pred), _frames(truth)
    err = joint_errors(pred, truth)
    ok = _valid(pred, truth, mask)
    thr = np.asarray(threshold, dtype=np.float64)
    thr = np.broadcast_to(thr[:, None] if thr.ndim == 1 else thr, err.shape)
    return float((err[ok] <= thr[ok]).mean()) if ok.any() else float("nan")


def _root_align(a: np.ndarray, root: int | None) -> np.ndarray:
    return a if root is None else a - a[:, root:root + 1]


def mpjpe(pred: np.ndarray, truth: np.ndarray, root: int | None = 0, mask: np.ndarray | None = None) -> float:
    """Mean per-joint position error (3D), after aligning the root joints.

    Parameters
    ----------
    pred, truth : (F, J, 3) float
        Joints in metres (same frame axes).
    root : int or None, default 0
        Joint subtracted from both poses per frame (0 = the schema's pelvis); None
        compares absolute positions.
    mask : (F, J) or (F,) bool, optional

    Returns
    -------
    float
        Metres; NaN when nothing is comparable (a frame whose root is missing counts as
        missing).
    """
    pred, truth = _root_align(_frames(pred), root), _root_align(_frames(truth), root)
    err = joint_errors(pred, truth)
    ok = _valid(pred, truth, mask)
    return float(err[ok].mean()) if ok.any() else float("nan")


def procrustes_align(pred: np.ndarray, truth: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """``pred`` aligned to ``truth`` pose by pose by the best similarity transform
    (rotation, uniform scale, translation; Umeyama), fitted on the valid joints.

    Parameters
    ----------
    pred : (..., J, 3) float
        Poses: ``(F, J, 3)`` frames, or any batch of them.
    truth : (..., J, 3) float
        Broadcast to ``pred`` (one true pose against many candidates, say).
    valid : (..., J) bool, optional
        Joints used for the fit (default: those finite in both).

    Returns
    -------
    (..., J, 3) float
        Aligned prediction; poses with fewer than 3 valid joints are NaN.
    """
    pred = _frames(pred)
    truth = np.broadcast_to(np.asarray(truth, dtype=np.float64), pred.shape)
    valid = _valid(pred, truth, None) if valid is None else np.broadcast_to(np.asarray(valid, dtype=bool), pred.shape[:-1])
    weight = valid[..., None]
    count = weight.sum(-2, keepdims=True)
    mp = np.where(weight, pred, 0.0).sum(-2, keepdims=True) / np.maximum(count, 1)
    mt = np.where(weight, truth, 0.0).sum(-2, keepdims=True) / np.maximum(count, 1)
    centred = pred - mp
    pc, tc = np.where(weight, centred, 0.0), np.where(weight, truth - mt, 0.0)
    u, s, vt = np.linalg.svd(np.swapaxes(pc, -1, -2) @ tc)
    d = np.sign(np.linalg.det(u @ vt))
    fix = np.stack([np.ones_like(d), np.ones_like(d), d], -1)
    rot = (u * fix[..., None, :]) @ vt  # applied as row vectors: p @ rot
    var = (pc ** 2).sum((-1, -2))
    scale = np.where(var > 0, (s * fix).sum(-1) / np.where(var > 0, var, 1.0), 1.0)
    out = centred @ rot * scale[..., None, None] + mt
    out[count[..., 0, 0] < 3] = np.nan
    return out


def pa_mpjpe(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None) -> float:
    """MPJPE after per-frame Procrustes alignment (rotation, scale, translation).

    Parameters
    ----------
    pred, truth : (F, J, 3) float
    mask : (F, J) or (F,) bool, optional
        Joints used both for the fit and the error.

    Returns
    -------
    float
        Metres; NaN when nothing is comparable.
    """
    pred, truth = _frames(pred), _frames(truth)
    ok = _valid(pred, truth, mask)
    aligned = procrustes_align(pred, truth, ok)
    err = joint_errors(aligned, truth)
    ok &= np.isfinite(err)
    return float(err[ok].mean()) if ok.any() else float("nan")


def acceleration_error(pred: np.ndarray, truth: np.ndarray, fps: float | None = None, root: int | None = 0) -> float:
    """Mean difference of joint accelerations (second finite differences), the standard
    jitter metric of video pose estimation.

    Parameters
    ----------
    pred, truth : (F, J, D) float
        Consecutive frames; a NaN anywhere in a triple of frames drops that joint's
        acceleration there.
    fps : float, optional
        With a frame rate the result is in units/s² (m/s² for metres); without it, units
        per frame².
    root : int or None, default 0
        Joint subtracted per frame first (None: absolute).

    Returns
    -------
    float; NaN with fewer than 3 frames or nothing comparable.
    """
    pred, truth = _root_align(_frames(pred), root), _root_align(_frames(truth), root)
    if len(pred) < 3:
        return float("nan")
    acc_p = pred[2:] - 2 * pred[1:-1] + pred[:-2]
    acc_t = truth[2:] - 2 * truth[1:-1] + truth[:-2]
    err = joint_errors(acc_p, acc_t)
    ok = np.isfinite(err)
    if not ok.any():
        return float("nan")
    scale = 1.0 if fps is None else float(fps) ** 2
    return float(err[ok].mean() * scale)


# --------------------------------------------------------------------------- 2D tracking metrics
def _limb_endpoints(joints: list[str]):
    """Index arrays ``(4, 2)`` of the left and the right limb end joints of
    :data:`animacy.human.SYMMETRIC_LIMBS`."""
    from animacy.human import SYMMETRIC_LIMBS

    left = np.array([[joints.index(a), joints.index(b)] for (a, b), _ in SYMMETRIC_LIMBS])
    right = np.array([[joints.index(a), joints.index(b)] for _, (a, b) in SYMMETRIC_LIMBS])
    return left, right


def swapped_limbs(pred: np.ndarray, truth: np.ndarray, joints: list[str], min_separation: float = 0.05
                  ) -> np.ndarray:
    """Which symmetric limbs have their left/right labels inverted against the truth.

    A limb (upper arm, lower arm, upper leg, lower leg) counts as swapped in a frame when
    its two predicted end points lie closer to the *other* side's true end points than
    to their own (summed distances). Frames where the true left and right limbs are
    closer than ``min_separation`` × the person's box height (crossing limbs, where the
    labels are ambiguous) count as not swapped.

    Parameters
    ----------
    pred, truth : (F, J, >=2) float
        Pixels; NaN where missing.
    joints : list of str
    min_separation : float, default 0.05

    Returns
    -------
    (F, 4) bool
    """
    left, right = _limb_endpoints(joints)
    p, g = pred[..., :2], truth[..., :2]
    height = np.nanmax(g[..., 1], axis=1) - np.nanmin(g[..., 1], axis=1)
    own = np.linalg.norm(p[:, left] - g[:, left], axis=-1).sum(-1) + np.linalg.norm(p[:, right] - g[:, right], axis=-1).sum(-1)
    other = np.linalg.norm(p[:, left] - g[:, right], axis=-1).sum(-1) + np.linalg.norm(p[:, right] - g[:, left], axis=-1).sum(-1)
    apart = np.linalg.norm(g[:, left] - g[:, right], axis=-1).mean(-1) >= min_separation * height[:, None]
    with np.errstate(invalid="ignore"):
        return (other < own) & apart & np.isfinite(own) & np.isfinite(other)


def swap_rate(pred: np.ndarray, truth: np.ndarray, joints: list[str], min_separation: float = 0.05) -> float:
    """Fraction of frames (with both poses present) in which any symmetric limb is swapped."""
    sw = swapped_limbs(pred, truth, joints, min_separation)
    present = np.isfinite(pred[..., :2]).all(axis=(1, 2)) & np.isfinite(truth[..., :2]).all(axis=(1, 2))
    return float(sw[present].any(axis=1).mean()) if present.any() else float("nan")


def swap_events(pred: np.ndarray, joints: list[str], min_jump: float = 0.08, ratio: float = 0.5) -> np.ndarray:
    """Symmetric-consistency check without truth: frames where a limb's labels flip.

    Between consecutive frames, a limb's left/right labels "flip" when exchanging them
    would explain the motion much better (cost with the labels exchanged below ``ratio``
    × the cost as labelled) and the as-labelled motion is a real jump (more than
    ``min_jump`` × the person's height, summed over both limbs' end points).

    Parameters
    ----------
    pred : (F, J, >=2) float
        Pixels; NaN where missing.
    joints : list of str
    min_jump : float, default 0.08
    ratio : float, default 0.5

    Returns
    -------
    (F, 4) bool
        True at frame ``t`` (≥ 1) for each limb that flips between ``t - 1`` and ``t``.
    """
    left, right = _limb_endpoints(joints)
    p = pred[..., :2]
    height = np.nanmax(p[..., 1], axis=1) - np.nanmin(p[..., 1], axis=1)
    out = np.zeros((len(p), len(left)), bool)
    if len(p) < 2:
        return out
    a, b = p[:-1], p[1:]
    same = np.linalg.norm(b[:, left] - a[:, left], axis=-1).sum(-1) + np.linalg.norm(b[:, right] - a[:, right], axis=-1).sum(-1)
    cross = np.linalg.norm(b[:, left] - a[:, right], axis=-1).sum(-1) + np.linalg.norm(b[:, right] - a[:, left], axis=-1).sum(-1)
    h = np.fmax(height[:-1], height[1:])[:, None]
    with np.errstate(invalid="ignore"):
        out[1:] = (cross < ratio * same) & (same > min_jump * h)
    return out


def acceleration_2d(pred: np.ndarray) -> np.ndarray:
    """Per-frame, per-joint 2D acceleration magnitude ``|x[t-1] - 2x[t] + x[t+1]|``
    (px/frame²), ``(F - 2, J)``; NaN where any of the three frames is missing."""
    p = pred[..., :2]
    return np.linalg.norm(p[:-2] - 2 * p[1:-1] + p[2:], axis=-1)


def jitter_2d(pred: np.ndarray) -> float:
    """Mean 2D acceleration magnitude (px/frame²) over joints and frames present."""
    acc = acceleration_2d(pred)
    return float(np.nanmean(acc)) if np.isfinite(acc).any() else float("nan")



def bone_length_cv(joints: np.ndarray, bones: np.ndarray) -> float:
    """Mean over bones of the coefficient of variation (std / mean) of the bone's length
    over time: 0 for a rigid skeleton.

    Parameters
    ----------
    joints : (F, J, 3) float
        NaN frames are skipped per bone.
    bones : (B, 2) int
        Joint index pairs (e.g. ``Skeleton.bones()`` or the schema's parent links).

    Returns
    -------
    float, a fraction (0.01 = 1 %); NaN when no bone has two frames.
    """
    joints = _frames(joints)
    bones = np.asarray(bones, dtype=int)
    length = np.linalg.norm(joints[:, bones[:, 0]] - joints[:, bones[:, 1]], axis=-1)  # (F, B)
    cvs = []
    for b in range(length.shape[1]):
        values = length[np.isfinite(length[:, b]), b]
        if len(values) >= 2 and values.mean() > 0:
            cvs.append(values.std() / values.mean())
    return float(np.mean(cvs)) if cvs else float("nan")


def foot_skate(joints: np.ndarray, contacts: np.ndarray, feet: tuple[int, int], fps: float | None = None,
               up: int = 1) -> float:
    """Mean horizontal speed of planted feet (foot sliding).

    Parameters
    ----------
    joints : (F, J, 3) float
        World positions with axis ``up`` vertical.
    contacts : (F, 2) bool
        Which foot is planted in each frame (e.g. from the truth).
    feet : (left, right) joint indices
        The joints measured (e.g. the toe tips).
    fps : float, optional
        With a frame rate the result is in units/s, else units/frame.
    up : int, default 1
        Index of the vertical axis (y up).

    Returns
    -------
    float; NaN when no foot is planted in two consecutive frames.
    """
    joints = _frames(joints)
    contacts = np.asarray(contacts, dtype=bool)
    horizontal = [k for k in range(3) if k != up]
    speeds = []
    for side, joint in enumerate(feet):
        planted = contacts[1:, side] & contacts[:-1, side]
        step = np.linalg.norm(np.diff(joints[:, joint][:, horizontal], axis=0), axis=-1)
        speeds.append(step[planted & np.isfinite(step)])
    speeds = np.concatenate(speeds)
    if not len(speeds):
        return float("nan")
    return float(speeds.mean() * (1.0 if fps is None else float(fps)))
