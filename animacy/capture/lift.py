"""2D keypoints → 3D human motion (pipeline stage 1b, paper section 4.3).

:func:`lift_track` estimates, for one tracked person,

* the camera focal length (principal point at the image centre unless the track's
  ``meta["camera"]`` gives ``fx``/``cx``/``cy``, in which case they are kept),
* nine bone lengths shared by all frames (:data:`~animacy.capture.rotations_from_joints.BONE_NAMES`),
  scaled so the person is ``height`` metres tall,
* the 19 schema joints of every frame in camera coordinates,

by sparse nonlinear least squares with an analytic Jacobian (its sparsity pattern:
each frame's residuals touch only that frame's joints, the acceleration term three
consecutive frames, and only in the calibration pass the focal length and bone lengths,
so the normal matrix is a band of frames bordered by those globals). Residuals, each
divided by its standard deviation (the ``sigma_*`` fields of :class:`LiftParams`):

* reprojection of every joint, weighted by the square root of its 2D confidence, with a
  Huber-like robust weight;
* bone lengths (left and right share one length);
* the hip and shoulder lines perpendicular to the spine (the rigid T-pose skeleton the
  motion is expressed on cannot represent anything else);
* joint limits: knees bend backwards only, elbows do not bend the wrong way, elbows,
  wrists and knees stay out of the torso (a capsule around pelvis → neck), toes point
  ahead of the shin (the ankle hinge);
* temporal smoothness: the acceleration ``X[t-1] - 2 X[t] + X[t+1]`` of the
  pelvis-relative joints and, separately, of the pelvis, Huber-like per joint;
* MediaPipe's world landmarks (``track.detector3d``) as the initialisation (rescaled to
  the person's height) and a weak prior: each bone along MediaPipe's direction for it.
  MediaPipe predicts them in a crop centred on the person, so they are first turned
  from the frame of the viewing ray through the pelvis to the camera's axes, and three
  depth-order errors a local solver cannot leave are repaired by mirroring depths
  (2D kept): toes behind the shin, a hip or shoulder line twisted against the other
  by more than 60°, a torso seen from the side turned round against its feet and the
  frames around.

It runs in two passes: a *calibration* pass over up to ``calibration_frames`` frames
spread over the clip (focal length, bone lengths and those frames' poses, no smoothness)
and a *tracking* pass over overlapping windows of ``window`` frames with the focal
length and bones fixed (poses only, smoothness on; overlaps cross-faded). Both are
solved by :func:`levenberg_marquardt` (banded Cholesky steps): on a 120-frame CMU walk
``scipy.optimize.least_squares(method="trf", tr_solver="lsmr")`` with the same
residuals and sparse Jacobian took 26-60 ms per frame against 5-8 ms for this solver
with CHOLMOD's sparse steps (same machine and load), for the same MPJPE within 0.1 mm;
the banded steps take it to 2-3 ms (``bench/pose3d.py``, process CPU).

The joints are then expressed y-up on the ground plane found from foot contacts
(:mod:`animacy.capture.ground`; contacts are detected from the feet being still in the
image, so a static camera is assumed), planted feet are locked, and
:func:`~animacy.capture.rotations_from_joints.motion_from_positions` turns them into
rotations on the T-pose skeleton of the estimated bones. ``joints3d`` is the forward
kinematics of that motion mapped back to camera coordinates, so the two agree exactly.
Frames without a detection are filled by the smoothness term (interpolated).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.ndimage import median_filter

from animacy import human, rotations
from animacy.background import one_blas_thread
from animacy.capture import ground
from animacy.capture.learned_lifter import LEARNED_SHARE, blend_priors, load_weights, predict
from animacy.capture.rotations_from_joints import (
    BONE_NAMES, bone_lengths_from_positions, bone_pairs, human_skeleton, motion_from_positions, stature_of,
)
from animacy.errors import InputError
from animacy.motion import Motion
from animacy.posetrack import PoseTrack

_J = {name: k for k, name in enumerate(human.JOINTS)}
#: Joints that are free variables; pelvis, neck, spine and chest are derived from them.
FREE: list[str] = [
    "head", "left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist",
    "left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle", "left_foot", "right_foot",
]


def _schema_from_free() -> np.ndarray:
    """``(19, 15)`` linear map from the free joints to all schema joints."""
    a = np.zeros((len(human.JOINTS), len(FREE)))
    for k, name in enumerate(FREE):
        a[_J[name], k] = 1.0
    lh, rh, ls, rs = (FREE.index(n) for n in ("left_hip", "right_hip", "left_shoulder", "right_shoulder"))
    pelvis = np.zeros(len(FREE))
    pelvis[[lh, rh]] = 0.5
    neck = np.zeros(len(FREE))
    neck[[ls, rs]] = 0.5
    a[_J["pelvis"]] = pelvis
    a[_J["neck"]] = neck
    a[_J["spine"]] = pelvis + (neck - pelvis) / 3
    a[_J["chest"]] = pelvis + (neck - pelvis) * 2 / 3
    return a


A_FREE = _schema_from_free()
_FREE_IDX = np.array([_J[n] for n in FREE])


@dataclass(frozen=True)
class LiftParams:
    """Weights and sizes of the lifting problem (defaults tuned on synthetic CMU clips).

    Parameters
    ----------
    sigma_px : float, default 0.012
        2D keypoint noise as a fraction of the person's height in pixels.
    robust_2d : float, default 3.0
        Keypoints further than this many ``sigma_px`` from their projection are
        down-weighted (Huber-like).
    sigma_bone : float, default 0.01
        Bone length tolerance, metres.
    sigma_perpendicular : float, default 0.05
        Tolerance of cos(angle) between the hip / shoulder line and the spine.
    sigma_limit : float, default 0.02
        Tolerance of the joint-limit penalties (metres for the torso capsule, normalised
        triple product for the hinges).
    torso_radius : float, default 0.08
        Radius (metres, for a 1.70 m person) of the capsule limbs must stay out of.
    foot_forward : float, default 0.5
        Smallest cosine between a foot (ankle → toe tip) and the leg's forward
        direction (hip line × shin) before a penalty: the ankle hinge keeps the toes
        ahead of the shin (the cosine is ≥ 0.64 in 99 % of the bench's mocap frames;
        MediaPipe's world landmarks put it below 0.3 in 9.5 %).
    sigma_accel : float, default 10.0
        Acceleration prior of the pelvis-relative joints, m/s² (converted to m/frame²
        with the track's fps).
    robust_accel : float, default 2.0
        A joint's acceleration beyond this many ``sigma_accel`` is penalised linearly,
        not quadratically (Huber-like), so jitter is smoothed away while the large,
        brief accelerations of foot strikes, jumps and arm swings survive; ``inf``
        makes the smoothness purely quadratic (bench clips: acceleration error 5.14 →
        5.07 mm/frame², PA-MPJPE 59.8 → 59.5 mm). Stronger smoothing (``sigma_accel``
        3, ``robust_accel`` 0.5) reaches ≈ 4.9 mm/frame² but moves the reprojection of
        exact 2D input from 1.5 to 3.3 px (median).
    sigma_root_accel : float, default 2.0
        Acceleration prior of the pelvis (the body's trajectory), m/s².
    sigma_prior : float, default 0.05
        Weak prior tying each bone to MediaPipe's world-landmark direction for it:
        metres of offset of the bone's end (at the estimated bone length).
    prior_image_factor : float, default 3.0
        ``sigma_prior`` multiplier for the image-plane (x, y) components of the
        prior, which the 2D keypoints already constrain; depth (z) uses ``sigma_prior``.
    focal_prior : float, default 0.9
        Centre of the focal length prior as a multiple of ``max(width, height)``
        (0.9: a 58° field of view across the long side; phones are about 0.75, webcams
        0.8-1.0, Human3.6M 1.15).
    sigma_log_focal : float, default 0.3
        Standard deviation of the prior on log focal length.
    window : int, default 64
        Frames per tracking window.
    overlap : int, default 16
        Frames shared by consecutive windows (cross-faded).
    calibration_frames : int, default 40
        Frames used to estimate the focal length and bone lengths.
    max_nfev : int, default 30
        Iteration cap of each least-squares solve.
    tolerance : float, default 0.01
        A tracking-window solve stops when an accepted step lowers its cost by less
        than this fraction (bench clips: 0.001 gives the same MPJPE / PA-MPJPE /
        acceleration error within 0.05 mm and 0.03 mm/frame² for 1.5× the time). The
        calibration pass, whose focal length converges slowly, always uses 0.001.
    foot_lock_time : float, default 3.0
        Recovery time (s) of foot locking (:func:`animacy.capture.ground.lock_feet`).
    lifter : {"mediapipe", "learned"}, default "mediapipe"
        Where the 3D prior comes from: MediaPipe's world landmarks (``track.detector3d``)
        or the temporal network of :mod:`animacy.capture.learned_lifter` run on the 2D
        keypoints (trained on CMU mocap), joined with MediaPipe's landmarks where the
        track has them (:func:`learned_prior`; the track needs no ``detector3d``).
    learned_share : float, default LEARNED_SHARE
        The network's weight in the learned prior where MediaPipe's landmarks join it.
    """

    sigma_px: float = 0.012
    robust_2d: float = 3.0
    sigma_bone: float = 0.01
    sigma_perpendicular: float = 0.05
    sigma_limit: float = 0.02
    torso_radius: float = 0.08
    foot_forward: float = 0.5
    sigma_accel: float = 10.0
    robust_accel: float = 2.0
    sigma_root_accel: float = 2.0
    sigma_prior: float = 0.05
    prior_image_factor: float = 3.0
    focal_prior: float = 0.9
    sigma_log_focal: float = 0.3
    window: int = 64
    overlap: int = 16
    calibration_frames: int = 40
    max_nfev: int = 30
    tolerance: float = 0.01
    foot_lock_time: float = 3.0
    lifter: str = "mediapipe"
    learned_share: float = LEARNED_SHARE


#: Sources of the solver's 3D prior (:attr:`LiftParams.lifter`).
LIFTERS = ("mediapipe", "learned")


@dataclass
class _Camera:
    focal: float
    cx: float
    cy: float


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of ``(..., 3)`` arrays without its axis handling (the residuals take
    eleven a call; numpy's costs more in bookkeeping than in arithmetic on these sizes)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _row_pairs(indptr: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(i, j)`` of every pair of entries of a CSR pattern that share a row,
    with ``indices[i] >= indices[j]`` (the lower triangle of its ``AᵀA``)."""
    counts = np.diff(indptr)
    row = np.repeat(np.arange(len(counts)), counts * counts)
    within = np.arange(len(row)) - np.repeat(np.cumsum(counts * counts) - counts * counts, counts * counts)
    i = indptr[row] + within // counts[row]
    j = indptr[row] + within % counts[row]
    lower = indices[i] >= indices[j]
    return i[lower], j[lower]


@dataclass
class NormalMatrix:
    """``JᵀJ`` of a least-squares problem whose ``N`` variables are ``G`` globals followed
    by frame variables whose own block is banded: ``[[corner, border], [borderᵀ, B]]``,
    with ``B`` in LAPACK's lower band storage (``band[i - j, j] = B[i, j]``).

    Attributes
    ----------
    corner : (G, G) float
    border : (G, N - G) float
    band : (bandwidth + 1, N - G) float
    """

    corner: np.ndarray
    border: np.ndarray
    band: np.ndarray

    def diagonal(self) -> np.ndarray:
        """``(N,)`` the diagonal of ``JᵀJ``."""
        return np.concatenate([np.diag(self.corner), self.band[0]])

    def solve(self, shift: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """``(JᵀJ + diag(shift))⁻¹ rhs`` for ``shift, rhs (N,)``: a banded Cholesky of the
        frame block, then the globals' Schur complement (``G × G``)."""
        g = len(self.corner)
        band = self.band.copy()
        band[0] += shift[g:]
        factor = (la.cholesky_banded(band, overwrite_ab=True, lower=True), True)
        solved = la.cho_solve_banded(factor, np.column_stack([rhs[g:], self.border.T]))
        if not g:
            return solved[:, 0]
        schur = self.corner + np.diag(shift[:g]) - self.border @ solved[:, 1:]
        head = np.linalg.solve(schur, rhs[:g] - self.border @ solved[:, 0])
        return np.concatenate([head, solved[:, 0] - solved[:, 1:] @ head])


@dataclass(frozen=True)
class _FrameBand:
    """One frame's block of the frame rows' Jacobian, ``(R, 45)``, the same pattern in
    every frame, and its map to that frame's block of ``JᵀJ``: entries (row, column
    ``3 k + axis``, sorted by row then column) at ``rows`` and ``joints`` (free joint,
    axis); ``columns`` ``(E, 45)`` sums entries into their columns; each pair of
    entries ``pairs`` in one row adds its product to one of the ``(high, low)`` entries
    of the block's lower triangle (summed by ``pair_sum (U, P)``)."""

    rows: np.ndarray
    joints: tuple[np.ndarray, np.ndarray]
    columns: sp.csr_matrix
    pairs: tuple[np.ndarray, np.ndarray]
    pair_sum: sp.csr_matrix
    high: np.ndarray
    low: np.ndarray


@lru_cache(maxsize=8)
def _frame_band(rows: int, row_index: tuple[int, ...], free_index: tuple[int, ...]) -> _FrameBand:
    """:class:`_FrameBand` of the frame rows whose nonzero (row, free joint) pairs are
    ``row_index``, ``free_index`` (cached: the pattern is one of two, with or without
    the 3D prior)."""
    entry_rows = np.repeat(row_index, 3)
    entry_cols = (3 * np.array(free_index)[:, None] + np.arange(3)).ravel()
    columns = sp.csr_matrix((np.ones(len(entry_cols)), (np.arange(len(entry_cols)), entry_cols)),
                            shape=(len(entry_cols), 45))
    i, j = _row_pairs(np.searchsorted(entry_rows, np.arange(rows + 1)), entry_cols)
    key, target = np.unique(entry_cols[i] * 45 + entry_cols[j], return_inverse=True)
    pair_sum = sp.csr_matrix((np.ones(len(i)), (target, np.arange(len(i)))), shape=(len(key), len(i)))
    return _FrameBand(entry_rows, np.divmod(entry_cols, 3), columns, (i, j), pair_sum, key // 45, key % 45)


@dataclass(frozen=True)
class _AccelerationRows:
    """The acceleration rows' constant Jacobian ``matrix (A, 45 T)`` (before the robust
    weights) and their part of ``JᵀJ``'s lower band: ``band @ w²`` at the flattened
    positions ``flat`` (``(i - j) · 45 T + j``), for row weights ``w (A,)``."""

    matrix: sp.csr_matrix
    band: sp.csr_matrix
    flat: np.ndarray
    bandwidth: int


@lru_cache(maxsize=8)
def _acceleration_rows(frames: int, sigma_relative: float, sigma_root: float) -> _AccelerationRows:
    """:class:`_AccelerationRows` of ``frames`` frames: the second differences of the
    pelvis-relative joints and of the pelvis, over ``sigma_relative`` and ``sigma_root``
    (metres a frame²). Cached: every full tracking window has the same."""
    second = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(frames - 2, frames))
    pelvis = A_FREE[_J["pelvis"]]
    relative = np.delete(A_FREE - pelvis, _J["pelvis"], axis=0) / sigma_relative
    root = pelvis[None] / sigma_root
    per_frame = sp.kron(sp.csr_matrix(np.vstack([relative, root])), sp.identity(3))
    matrix = sp.kron(second, per_frame).tocsr()
    matrix.sort_indices()
    n = matrix.shape[1]
    i, j = _row_pairs(matrix.indptr, matrix.indices)
    key, target = np.unique(matrix.indices[i] * n + matrix.indices[j], return_inverse=True)
    row = np.repeat(np.arange(matrix.shape[0]), np.diff(matrix.indptr))[i]
    band = sp.csr_matrix((matrix.data[i] * matrix.data[j], (target, row)), shape=(len(key), matrix.shape[0]))
    offset = key // n - key % n
    return _AccelerationRows(matrix, band, offset * n + key % n, int(offset.max()))


class _Problem:
    """Residuals and analytic Jacobian over T frames of free joints.

    Variables: ``[log f, bone lengths (9)]`` when ``free_globals`` else none, followed by
    the free joints ``(T, 15, 3)`` row-major. The frame variables are frame-major and a
    frame couples only to the two after it (the acceleration rows), so their block of
    ``JᵀJ`` is banded: :meth:`normal_equations` assembles it (a :class:`NormalMatrix`)
    from index maps that depend only on the problem's layout (:func:`_frame_band`,
    :func:`_acceleration_rows`, cached).
    """

    def __init__(self, obs: np.ndarray, conf: np.ndarray, prior: np.ndarray | None, camera: _Camera,
                 lengths: np.ndarray, sigma_px: float, params: LiftParams, fps: float, height: float,
                 free_globals: bool, smooth: bool, log_focal_prior: float):
        self.obs, self.prior, self.camera = obs, prior, camera
        self.weight2d = np.sqrt(np.nan_to_num(conf, nan=0.0).clip(0, 1)) / sigma_px
        self.weight2d[~np.isfinite(obs).all(-1)] = 0.0
        self.obs = np.nan_to_num(obs)
        self.lengths = np.asarray(lengths, float)
        self.p, self.fps, self.height = params, fps, height
        self.free_globals, self.smooth = free_globals, smooth
        self.log_focal_prior = log_focal_prior
        self.frames = obs.shape[0]
        self.n_glob = 1 + len(BONE_NAMES) if free_globals else 0
        self.pairs, self.group = bone_pairs()
        self.scale = height / 1.70
        self._build_structure()

    # ------------------------------------------------------------------ layout
    def _build_structure(self) -> None:
        j = _J
        dep = []  # per-frame residual → the schema joints it depends on
        for k in range(19):
            dep += [[k], [k]]
        for a, b in self.pairs:
            dep.append([a, b])
        for a, b in (("left_hip", "right_hip"), ("left_shoulder", "right_shoulder")):
            dep.append([j[a], j[b], j["pelvis"], j["neck"]])
        for side in ("left", "right"):
            dep.append([j[f"{side}_hip"], j[f"{side}_knee"], j[f"{side}_ankle"], j["left_hip"], j["right_hip"]])
            dep.append([j[f"{side}_shoulder"], j[f"{side}_elbow"], j[f"{side}_wrist"], j["left_hip"], j["right_hip"]])
        self.capsule_points = [j[f"{s}_{p}"] for s in ("left", "right") for p in ("elbow", "wrist", "knee")]
        for q in self.capsule_points:
            dep.append([q, j["pelvis"], j["neck"]])
        for side in ("left", "right"):
            dep.append([j[f"{side}_knee"], j[f"{side}_ankle"], j[f"{side}_foot"], j["left_hip"], j["right_hip"]])
        self.prior_links = np.array([(p, c) for c, p in enumerate(human.PARENTS) if p >= 0])
        if self.prior is not None:
            for p_, c_ in self.prior_links:
                for _ in range(3):
                    dep.append([p_, c_])
            # MediaPipe's bone directions at this skeleton's bone lengths
            links = np.linalg.norm(human_skeleton(self.lengths).offsets(), axis=1)
            direction = self.prior[:, self.prior_links[:, 1]] - self.prior[:, self.prior_links[:, 0]]
            norm = np.linalg.norm(direction, axis=-1, keepdims=True)
            self.prior_valid = np.isfinite(norm[..., 0]) & (norm[..., 0] > 1e-6)
            self.prior_target = np.nan_to_num(direction / np.maximum(norm, 1e-6)) * links[self.prior_links[:, 1], None]
        rows = len(dep)
        dep_mask = np.zeros((rows, 19), bool)
        for r, joints in enumerate(dep):
            dep_mask[r, joints] = True
        self.rows_per_frame = rows
        free_mask = (dep_mask.astype(float) @ (A_FREE != 0).astype(float)) > 0  # (R, 15)
        r_idx, k_idx = np.nonzero(free_mask)
        self.n_frame_rows = self.frames * rows
        # acceleration of the pelvis-relative joints and of the pelvis itself (linear)
        self.acc = (_acceleration_rows(self.frames, self.p.sigma_accel / self.fps**2,
                                       self.p.sigma_root_accel / self.fps**2)
                    if self.smooth and self.frames > 2 else None)
        self.acc_rows = 0 if self.acc is None else self.acc.matrix.shape[0]
        self.n_glob_rows = 2 if self.free_globals else 0
        self.band = _frame_band(rows, tuple(r_idx.tolist()), tuple(k_idx.tolist()))
        self.band_frame_flat = (((self.band.high - self.band.low) * self.frames * 45 + self.band.low)[:, None]
                                + 45 * np.arange(self.frames)[None])  # (U, T)
        self.bandwidth = int(max((self.band.high - self.band.low).max(), 0 if self.acc is None else self.acc.bandwidth))
        self.glob_jac = self._global_jacobian()  # constant: the same at every iteration

    @property
    def n_vars(self) -> int:
        return self.n_glob + self.frames * 45

    def unpack(self, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        if self.free_globals:
            return float(np.exp(z[0])), z[1:self.n_glob], z[self.n_glob:].reshape(self.frames, 15, 3)
        return self.camera.focal, self.lengths, z.reshape(self.frames, 15, 3)

    # ------------------------------------------------------------------ residuals
    def _frame_terms(self, z: np.ndarray, want_jac: bool):
        focal, lengths, free = self.unpack(z)
        x = np.einsum("jk,tkc->tjc", A_FREE, free)  # (T, 19, 3)
        T = self.frames
        res = np.zeros((T, self.rows_per_frame))
        dx = np.zeros((T, self.rows_per_frame, 19, 3)) if want_jac else None
        d_logf = np.zeros((T, self.rows_per_frame))
        d_len = np.zeros((T, self.rows_per_frame, len(BONE_NAMES)))
        row = 0
        # reprojection
        zc = np.maximum(x[..., 2], 1e-3)
        proj = focal * x[..., :2] / zc[..., None] + np.array([self.camera.cx, self.camera.cy])
        w = self.weight2d
        # Huber-like robust weight: a keypoint more than ``robust_2d`` sigmas off counts
        # linearly, not quadratically (MediaPipe's guesses for hidden joints)
        miss = np.linalg.norm(proj - self.obs, axis=-1) * w
        w = w * np.sqrt(self.p.robust_2d / np.maximum(miss, self.p.robust_2d))
        err = (proj - self.obs) * w[..., None]  # (T, 19, 2)
        res[:, 0:38] = err.reshape(T, 38)
        d_logf[:, 0:38] = ((proj - [self.camera.cx, self.camera.cy]) * w[..., None]).reshape(T, 38)
        if want_jac:
            g = (w * focal / zc)  # (T, 19)
            k = np.arange(19)
            dx[:, 2 * k, k, 0] = g
            dx[:, 2 * k, k, 2] = -g * x[..., 0] / zc
            dx[:, 2 * k + 1, k, 1] = g
            dx[:, 2 * k + 1, k, 2] = -g * x[..., 1] / zc
        row = 38
        # bones
        sb = self.p.sigma_bone * self.scale
        diff = x[:, self.pairs[:, 0]] - x[:, self.pairs[:, 1]]
        dist = np.linalg.norm(diff, axis=-1)
        npairs = len(self.pairs)
        res[:, row:row + npairs] = (dist - lengths[self.group]) / sb
        d_len[:, np.arange(row, row + npairs), self.group] = -1.0 / sb
        if want_jac:
            u = diff / np.maximum(dist, 1e-9)[..., None] / sb
            dx[:, row + np.arange(npairs), self.pairs[:, 0]] = u
            dx[:, row + np.arange(npairs), self.pairs[:, 1]] = -u
        row += npairs
        # hip / shoulder lines perpendicular to the spine
        spine = x[:, _J["neck"]] - x[:, _J["pelvis"]]
        lb = dict(zip(BONE_NAMES, self.lengths))
        for (a, b), width in ((("left_hip", "right_hip"), lb["hip_width"]),
                              (("left_shoulder", "right_shoulder"), lb["shoulder_width"])):
            line = x[:, _J[a]] - x[:, _J[b]]
            denom = width * lb["torso"] * self.p.sigma_perpendicular
            res[:, row] = np.sum(line * spine, -1) / denom
            if want_jac:
                dx[:, row, _J[a]] += spine / denom
                dx[:, row, _J[b]] -= spine / denom
                dx[:, row, _J["neck"]] += line / denom
                dx[:, row, _J["pelvis"]] -= line / denom
            row += 1
        # hinge limits: knees (d1 × d2)·lateral ≥ -slack, elbows (e1 × e2)·lateral ≤ slack
        lateral = x[:, _J["left_hip"]] - x[:, _J["right_hip"]]
        for side in ("left", "right"):
            for limb, (p0, p1, p2), length1, length2, sign, slack in (
                ("knee", ("hip", "knee", "ankle"), lb["thigh"], lb["shin"], -1.0, 0.05),
                ("elbow", ("shoulder", "elbow", "wrist"), lb["upper_arm"], lb["forearm"], 1.0, 0.3),
            ):
                i0, i1, i2 = (_J[f"{side}_{n}"] for n in (p0, p1, p2))
                d1 = x[:, i1] - x[:, i0]
                d2 = x[:, i2] - x[:, i1]
                denom = length1 * length2 * lb["hip_width"]
                triple = np.sum(_cross(d1, d2) * lateral, -1) / denom
                excess = sign * triple - slack
                active = excess > 0
                res[:, row] = np.where(active, excess, 0.0) / self.p.sigma_limit
                if want_jac:
                    coef = (sign * active / (denom * self.p.sigma_limit))[:, None]
                    g1 = _cross(d2, lateral) * coef
                    g2 = _cross(lateral, d1) * coef
                    gl = _cross(d1, d2) * coef
                    dx[:, row, i0] -= g1
                    dx[:, row, i1] += g1 - g2
                    dx[:, row, i2] += g2
                    dx[:, row, _J["left_hip"]] += gl
                    dx[:, row, _J["right_hip"]] -= gl
                row += 1
        # limbs out of the torso capsule
        radius = self.p.torso_radius * self.scale
        base = x[:, _J["pelvis"]]
        for q in self.capsule_points:
            rel = x[:, q] - base
            s = np.clip(np.sum(rel * spine, -1) / np.maximum(np.sum(spine * spine, -1), 1e-9), 0.0, 1.0)
            near = rel - s[:, None] * spine
            d = np.linalg.norm(near, axis=-1)
            active = d < radius
            res[:, row] = np.where(active, radius - d, 0.0) / self.p.sigma_limit
            if want_jac:
                un = near / np.maximum(d, 1e-9)[:, None] * (active / self.p.sigma_limit)[:, None]
                dx[:, row, q] -= un
                dx[:, row, _J["pelvis"]] += (1 - s)[:, None] * un
                dx[:, row, _J["neck"]] += s[:, None] * un
            row += 1
        # ankle hinge, toes ahead of the shin: foot · (hip line × shin) ≥ foot_forward · |foot| |hip line| |shin|
        # (the leg's own forward direction: its rows couple leg joints only, which keeps the
        # normal matrix as sparse as the knee hinge leaves it)
        for side in ("left", "right"):
            ik, ia, it = (_J[f"{side}_{n}"] for n in ("knee", "ankle", "foot"))
            foot = x[:, it] - x[:, ia]
            shin = x[:, ik] - x[:, ia]
            denom = lb["foot"] * lb["hip_width"] * lb["shin"]
            forward = _cross(lateral, shin)
            excess = self.p.foot_forward - np.sum(foot * forward, -1) / denom
            active = excess > 0
            res[:, row] = np.where(active, excess, 0.0) / self.p.sigma_limit
            if want_jac:
                coef = (-1.0 * active / (denom * self.p.sigma_limit))[:, None]
                g_foot = forward * coef
                g_lat = _cross(shin, foot) * coef
                g_shin = _cross(foot, lateral) * coef
                dx[:, row, it] += g_foot
                dx[:, row, ik] += g_shin
                dx[:, row, ia] -= g_foot + g_shin
                dx[:, row, _J["left_hip"]] += g_lat
                dx[:, row, _J["right_hip"]] -= g_lat
            row += 1
        # weak prior: each bone along MediaPipe's direction for it
        if self.prior is not None:
            parent, child = self.prior_links[:, 0], self.prior_links[:, 1]
            axis_factor = np.array([self.p.prior_image_factor, self.p.prior_image_factor, 1.0])
            wk = self.prior_valid[..., None] / (self.p.sigma_prior * self.scale * axis_factor)  # (T, 18, 3)
            bone = x[:, child] - x[:, parent]
            block = ((bone - self.prior_target) * wk).reshape(len(x), -1)
            res[:, row:row + block.shape[1]] = block
            if want_jac:
                rows = row + np.arange(len(child) * 3).reshape(len(child), 3)
                for c in range(3):
                    dx[:, rows[:, c], child, c] = wk[..., c]
                    dx[:, rows[:, c], parent, c] = -wk[..., c]
            row += block.shape[1]
        return res, dx, d_logf, d_len, focal, lengths

    def _global_terms(self, focal: float, lengths: np.ndarray) -> np.ndarray:
        if not self.free_globals:
            return np.zeros(0)
        return np.array([
            (np.log(focal) - self.log_focal_prior) / self.p.sigma_log_focal,
            (stature_of(lengths) - self.height) / 0.001,
        ])

    def _global_jacobian(self) -> np.ndarray:
        """``(2, G)`` the global rows' (constant) Jacobian: log focal prior, stature."""
        jac = np.zeros((self.n_glob_rows, self.n_glob))
        if self.free_globals:
            jac[0, 0] = 1.0 / self.p.sigma_log_focal
            for name in ("shin", "thigh", "torso", "neck"):
                k = BONE_NAMES.index(name)
                jac[1, 1 + k] = stature_of(np.eye(len(BONE_NAMES))[k]) / 0.001
        return jac

    def _accel_weight(self, acc: np.ndarray) -> np.ndarray:
        """Huber-like weights ``(n_acc,)`` of the acceleration rows ``acc`` (in sigmas),
        one per joint: its three components share the weight of their norm."""
        if not np.isfinite(self.p.robust_accel):
            return np.ones_like(acc)
        norm = np.repeat(np.linalg.norm(acc.reshape(-1, 3), axis=1), 3)
        return np.sqrt(self.p.robust_accel / np.maximum(norm, self.p.robust_accel))

    def residuals(self, z: np.ndarray) -> np.ndarray:
        res, _, _, _, focal, lengths = self._frame_terms(z, False)
        parts = [res.ravel()]
        if self.acc_rows:
            acc = self.acc.matrix @ z[self.n_glob:]
            parts.append(acc * self._accel_weight(acc))
        parts.append(self._global_terms(focal, lengths))
        return np.concatenate(parts)

    def normal_equations(self, z: np.ndarray, r: np.ndarray) -> tuple[NormalMatrix, np.ndarray]:
        """``(JᵀJ, Jᵀr)`` at ``z``, ``r = residuals(z)``: the frame rows' products summed into
        each frame's block (:class:`_FrameBand`), the acceleration rows' added
        (:class:`_AccelerationRows`), the globals' border and corner from their columns."""
        # the frame rows' derivatives: by the free joints (T, R, 15, 3), log focal (T, R), bone lengths (T, R, 9)
        _, dx, d_logf, d_len, _, _ = self._frame_terms(z, True)
        dfree = np.einsum("jk,trjc->trkc", A_FREE, dx, optimize=True)
        values = dfree[:, self.band.rows, *self.band.joints]  # (T, E)
        by_entry = np.ascontiguousarray(values.T)  # (E, T): gathering rows is much faster than columns
        band = np.zeros((self.bandwidth + 1, self.n_vars - self.n_glob))
        i, j = self.band.pairs
        band.flat[self.band_frame_flat] = self.band.pair_sum @ (by_entry[i] * by_entry[j])
        frame_res = r[:self.n_frame_rows].reshape(self.frames, self.rows_per_frame)
        gradient = ((values * frame_res[:, self.band.rows]) @ self.band.columns).ravel()
        if self.acc is not None:
            w = self._accel_weight(self.acc.matrix @ z[self.n_glob:])
            band.flat[self.acc.flat] += self.acc.band @ (w * w)
            gradient += self.acc.matrix.T @ (w * r[self.n_frame_rows:self.n_frame_rows + self.acc_rows])
        if not self.free_globals:
            return NormalMatrix(np.zeros((0, 0)), np.zeros((0, len(gradient))), band), gradient
        by_globals = np.concatenate([d_logf[..., None], d_len], axis=-1)  # (T, R, G)
        frames = dfree.reshape(self.frames, self.rows_per_frame, 45)
        border = (by_globals.transpose(0, 2, 1) @ frames).transpose(1, 0, 2).reshape(self.n_glob, -1)
        corner = np.einsum("trg,trh->gh", by_globals, by_globals) + self.glob_jac.T @ self.glob_jac
        head = np.einsum("trg,tr->g", by_globals, frame_res) + self.glob_jac.T @ r[len(r) - self.n_glob_rows:]
        return NormalMatrix(corner, border, band), np.concatenate([head, gradient])

    def solve(self, z0: np.ndarray) -> np.ndarray:
        tolerance = 1e-3 if self.free_globals else self.p.tolerance
        # the products and factorisations are small: a second OpenBLAS thread only spins
        # on them (bench/pose3d.py: lifting CPU time a frame ≈ 1.5× with two)
        with one_blas_thread():
            return levenberg_marquardt(self.residuals, self.normal_equations, z0, self.p.max_nfev, tolerance)


def levenberg_marquardt(fun, normal_equations, z0: np.ndarray, max_iterations: int = 30,
                        tolerance: float = 1e-3) -> np.ndarray:
    """Minimise ``|fun(z)|²`` by Levenberg–Marquardt with banded Cholesky steps.

    Parameters
    ----------
    fun : callable, z (N,) -> residuals (M,)
    normal_equations : callable, (z (N,), fun(z) (M,)) -> (NormalMatrix, Jᵀr (N,))
    z0 : (N,) float
    max_iterations : int, default 30
        Jacobian evaluations.
    tolerance : float, default 1e-3
        Stop when an accepted step lowers the cost by less than this fraction.

    Returns
    -------
    z : (N,) float

    Notes
    -----
    Each step solves ``(JᵀJ + λ diag(JᵀJ)) δ = -Jᵀr`` (:meth:`NormalMatrix.solve`).
    The normal matrix of these problems is block-banded (frames couple only through the
    acceleration term), which a direct factorisation handles in milliseconds where
    ``scipy.optimize.least_squares(tr_solver="lsmr")`` needs hundreds of matrix products
    per step (measured 5-10× slower here). Its band fills in densely (a frame's hips enter
    every acceleration row of the next two frames), so LAPACK's dense banded Cholesky
    beats CHOLMOD's sparse one (scikit-sparse, simplicial, as before) on a 64-frame
    window: 3.7 against 13-20 ms a factorisation (one BLAS thread).
    """
    z = np.asarray(z0, dtype=float).copy()
    r = fun(z)
    cost = float(r @ r)
    damping = 1e-3
    for _ in range(max_iterations):
        normal, gradient = normal_equations(z, r)
        diagonal = normal.diagonal()
        scale = np.maximum(diagonal, 1e-6 * diagonal.max() + 1e-12)
        while True:
            step = normal.solve(damping * scale, -gradient)
            trial = z + step
            r_trial = fun(trial)
            cost_trial = float(r_trial @ r_trial)
            if np.isfinite(cost_trial) and cost_trial < cost:
                break
            damping *= 4.0
            if damping > 1e8:
                return z
        improvement = (cost - cost_trial) / max(cost, 1e-300)
        z, r, cost = trial, r_trial, cost_trial
        damping = max(damping / 3.0, 1e-9)
        if improvement < tolerance:
            break
    return z


# ---------------------------------------------------------------------- initialisation
def _fill_gaps(values: np.ndarray) -> np.ndarray:
    """Linear interpolation over time of NaN entries ``(F, ...)`` (edges held)."""
    flat = values.reshape(len(values), -1).copy()
    t = np.arange(len(values))
    for c in range(flat.shape[1]):
        ok = np.isfinite(flat[:, c])
        if ok.any() and not ok.all():
            flat[:, c] = np.interp(t, t[ok], flat[ok, c])
    return flat.reshape(values.shape)


def _flat_prior(kp: np.ndarray) -> np.ndarray:
    """A pelvis-centred 3D pose guess from 2D keypoints alone (no depth), metres."""
    pix = kp[..., :2] - kp[:, [_J["pelvis"]], :2]
    span = np.nanmax(kp[..., 1], axis=1) - np.nanmin(kp[..., 1], axis=1)
    out = np.zeros(kp.shape[:2] + (3,))
    out[..., :2] = pix / np.maximum(span, 1.0)[:, None, None] * 1.5
    return out


def _translations(shape: np.ndarray, obs: np.ndarray, conf: np.ndarray, camera: _Camera) -> np.ndarray:
    """Per-frame root translation placing pelvis-relative shapes ``(F, 19, 3)`` on their
    2D observations ``(F, 19, 2)`` (linear least squares, confidence-weighted)."""
    out = np.zeros((len(shape), 3))
    for t in range(len(shape)):
        ok = np.isfinite(obs[t]).all(-1) & np.isfinite(shape[t]).all(-1) & (conf[t] > 0)
        if ok.sum() < 2:
            out[t] = np.nan
            continue
        u = obs[t, ok, 0] - camera.cx
        v = obs[t, ok, 1] - camera.cy
        d = shape[t, ok]
        w = np.sqrt(conf[t, ok])
        f = camera.focal
        # f (d_x + T_x) = u (d_z + T_z)  and likewise for y
        a = np.zeros((2 * ok.sum(), 3))
        b = np.zeros(2 * ok.sum())
        a[0::2, 0], a[0::2, 2], b[0::2] = f, -u, u * d[:, 2] - f * d[:, 0]
        a[1::2, 1], a[1::2, 2], b[1::2] = f, -v, v * d[:, 2] - f * d[:, 1]
        ww = np.repeat(w, 2)
        out[t] = np.linalg.lstsq(a * ww[:, None], b * ww, rcond=None)[0]
    return out


def _initial_focal(shape: np.ndarray, obs: np.ndarray, conf: np.ndarray, cx: float, cy: float) -> float:
    """Focal length from shapes and 2D points of several frames (linear, DLT-like):
    ``u (d_z + T_z) = f d_x + f T_x`` is linear in f and per-frame (f T_x, f T_y, T_z)."""
    eqs, rhs, frames = [], [], len(shape)
    n = 1 + 3 * frames
    for t in range(frames):
        ok = np.isfinite(obs[t]).all(-1) & np.isfinite(shape[t]).all(-1) & (conf[t] > 0.3)
        for k in np.flatnonzero(ok):
            w = np.sqrt(conf[t, k])
            for axis, centre in ((0, cx), (1, cy)):
                row = np.zeros(n)
                q = obs[t, k, axis] - centre
                row[0] = -shape[t, k, axis]
                row[1 + 3 * t + axis] = -1.0
                row[1 + 3 * t + 2] = q
                eqs.append(row * w)
                rhs.append(-q * shape[t, k, 2] * w)
    if len(eqs) < n:
        return np.nan
    sol = np.linalg.lstsq(np.array(eqs), np.array(rhs), rcond=None)[0]
    return float(sol[0])


def _ray_aligned(shape: np.ndarray, obs: np.ndarray, camera: _Camera) -> np.ndarray:
    """Pelvis-relative shapes ``(F, 19, 3)`` turned from the viewing ray's frame to the camera's.

    MediaPipe predicts its world landmarks in a crop centred on the person, so their
    depth axis is the ray through the person rather than the optical axis; a person
    seen 10° off-axis has every bone direction off by 10° in camera coordinates
    (measured on the bench clips: raw MPJPE 104.3 → 99.8 mm once turned). The ray is
    that of the pelvis pixel (``obs (F, 19, 2)``, gaps interpolated).
    """
    pelvis = _fill_gaps(obs[:, _J["pelvis"]])
    ray = np.concatenate([(pelvis - [camera.cx, camera.cy]) / camera.focal, np.ones((len(obs), 1))], axis=1)
    turn = rotations.between(np.array([0.0, 0.0, 1.0]), np.nan_to_num(ray, nan=0.0) + [0.0, 0.0, 1e-9])
    return rotations.apply(turn[:, None], shape)


def _toes_forward(shape: np.ndarray) -> np.ndarray:
    """Shapes ``(F, 19, 3)`` (camera axes) with each foot whose toes point behind the
    shin (``foot · (hip line × shin) < 0``, an ankle bent past its limit) given the
    mirrored depth offset from its ankle when that puts the toes ahead.

    MediaPipe's world landmarks put the toes behind the shin in 5.7 % of the bench's
    frames; the image-plane offset, which the 2D keypoints confirm, is kept. Starting
    from this prior the ankle-hinge residuals are active less often, so the solver
    spends fewer iterations on them (bench: about 10 % less lifting time).
    """
    out = shape.copy()
    lateral = shape[:, _J["left_hip"]] - shape[:, _J["right_hip"]]
    for side in ("left", "right"):
        ik, ia, it = (_J[f"{side}_{n}"] for n in ("knee", "ankle", "foot"))
        forward = np.cross(lateral, shape[:, ik] - shape[:, ia])
        foot = shape[:, it] - shape[:, ia]
        mirrored = foot * [1.0, 1.0, -1.0]
        flip = (np.sum(foot * forward, -1) < 0) & (np.sum(mirrored * forward, -1) > 0)
        out[flip, it] = shape[flip, ia] + mirrored[flip]
    return out


def torso_twist(shape: np.ndarray) -> np.ndarray:
    """Twist angle (degrees) ``(F,)`` of the shoulder line against the hip line, about the
    spine, of schema joints ``(F, 19, 3)``: both lines projected onto the plane
    perpendicular to pelvis → neck, signed by the spine."""
    spine = shape[:, _J["neck"]] - shape[:, _J["pelvis"]]
    spine = spine / np.maximum(np.linalg.norm(spine, axis=-1, keepdims=True), 1e-12)

    def across(a: str, b: str) -> np.ndarray:
        line = shape[:, _J[a]] - shape[:, _J[b]]
        return line - np.sum(line * spine, -1, keepdims=True) * spine

    hips, shoulders = across("left_hip", "right_hip"), across("left_shoulder", "right_shoulder")
    return np.degrees(np.arctan2(np.sum(np.cross(hips, shoulders) * spine, -1), np.sum(hips * shoulders, -1)))


def _mirror_line_depths(shape: np.ndarray, frames: np.ndarray, pairs: list[tuple[str, str]]) -> np.ndarray:
    """A copy of ``shape (F, 19, 3)`` where, in ``frames (F,) bool``, each (left, right)
    joint pair's depth offsets are mirrored about the pair's midpoint (2D kept)."""
    out = shape.copy()
    for a, b in pairs:
        ia, ib = _J[a], _J[b]
        middle = 0.5 * (shape[frames, ia, 2] + shape[frames, ib, 2])
        out[frames, ia, 2] = 2.0 * middle - shape[frames, ia, 2]
        out[frames, ib, 2] = 2.0 * middle - shape[frames, ib, 2]
    return out


def _torso_untwisted(shape: np.ndarray, max_twist: float = 60.0) -> np.ndarray:
    """Shapes ``(F, 19, 3)`` (camera axes) with the depth of the hip or the shoulder line
    mirrored where the two lines are twisted against each other by more than
    ``max_twist`` degrees about the spine.

    Seen from the side, a hip or shoulder line points almost along the viewing ray and
    MediaPipe's world landmarks sometimes give it the wrong depth order (left and right
    swapped in depth, their image offsets right): a torso twisted by 100–180°, where the
    bench's mocap twists by at most 32° (60° is about twice that; 45° and 90° were
    tried: 10.64° against 10.56° mean whole-pipeline error on ``bench/transfer.py``'s
    12 clips). Mirroring that line's depth offsets about its midpoint keeps the 2D
    projection and undoes the twist. Which line is mirrored is decided by time: the one
    whose mirrored direction is nearer that line's direction interpolated from the
    untwisted frames around. Frames where that mirror does not bring the twist under
    ``max_twist`` are left as they are.
    """
    twisted = np.abs(torso_twist(shape)) > max_twist
    if not twisted.any():
        return shape
    lines = {"hips": ("left_hip", "right_hip"), "shoulders": ("left_shoulder", "right_shoulder")}
    gain = {}
    for name, (a, b) in lines.items():
        unit = shape[:, _J[a]] - shape[:, _J[b]]
        unit = unit / np.maximum(np.linalg.norm(unit, axis=-1, keepdims=True), 1e-12)
        reference = _fill_gaps(np.where(twisted[:, None], np.nan, unit)) if (~twisted).any() else unit
        # cosine to the reference after the depth mirror minus before it
        gain[name] = np.sum(unit * [1.0, 1.0, -1.0] * reference, -1) - np.sum(unit * reference, -1)
    hips_first = gain["hips"] >= gain["shoulders"]
    out = shape
    for name, chosen in (("hips", hips_first), ("shoulders", ~hips_first)):
        frames = twisted & chosen
        frames &= np.abs(torso_twist(_mirror_line_depths(shape, frames, [lines[name]]))) <= max_twist
        out = _mirror_line_depths(out, frames, [lines[name]])
    return out


def _torso_facing_feet(shape: np.ndarray, window: int = 31) -> np.ndarray:
    """Shapes ``(F, 19, 3)`` (camera axes) with the depth of both the hip and the shoulder
    line mirrored where the torso faces away from where the feet point and the view is
    from the side.

    Seen from the side, the hip and shoulder lines run along the viewing ray, so their
    depth order — which way the torso faces, left or right in the image — is what
    monocular depth gets wrong; MediaPipe's world landmarks occasionally turn the whole
    torso round for a few frames. The feet then point across the image, which the 2D
    keypoints show directly. Where the torso's forward direction (hip and shoulder lines
    × up) and the feet's mean direction (ankle → toe tip) are more than 90° apart in the
    ground plane, the torso's lines point more along the depth axis than across it, the
    feet more across than along it, and the mirror brings the torso's direction nearer its
    median direction over the ``window`` frames around (default 31, 1 s at 30 fps), both
    lines' depths are mirrored. The last test is needed: in the frames of
    ``bench/pose3d.py``'s clips that pass the first two, the feet are wrong, not the torso.
    """
    across = (shape[:, _J["left_hip"]] - shape[:, _J["right_hip"]]
              + shape[:, _J["left_shoulder"]] - shape[:, _J["right_shoulder"]])
    forward = np.cross(across, [0.0, -1.0, 0.0])  # camera y points down
    feet = (shape[:, _J["left_foot"]] - shape[:, _J["left_ankle"]]
            + shape[:, _J["right_foot"]] - shape[:, _J["right_ankle"]])
    side_view = (np.abs(across[:, 2]) > np.abs(across[:, 0])) & (np.abs(feet[:, 0]) > np.abs(feet[:, 2]))
    suspect = side_view & ((forward[:, 0] * feet[:, 0] + forward[:, 2] * feet[:, 2]) < 0)
    if not suspect.any() or suspect.all():
        return shape
    # a torso turned round for a few frames is, mirrored (forward's x flips), nearer its
    # median direction over the frames around; one that only disagrees with wrong feet is not
    ground = forward[:, [0, 2]] / np.maximum(np.linalg.norm(forward[:, [0, 2]], axis=-1, keepdims=True), 1e-12)
    reference = median_filter(ground, size=(window, 1), mode="nearest")
    turned = suspect & (ground[:, 0] * reference[:, 0] < 0)
    return _mirror_line_depths(shape, turned, [("left_hip", "right_hip"), ("left_shoulder", "right_shoulder")])


def _detector_prior(shape: np.ndarray, obs: np.ndarray, camera: _Camera) -> np.ndarray:
    """MediaPipe's shapes ``(F, 19, 3)`` as the solver's prior: turned to the camera's axes
    (:func:`_ray_aligned`), then the depth-order errors a local solver cannot leave
    mirrored back — a torso turned round against its feet, toes behind the shin, a hip
    or shoulder line twisted against the other."""
    return _torso_untwisted(_toes_forward(_torso_facing_feet(_ray_aligned(shape, obs, camera))))


def _person_height_px(kp: np.ndarray) -> float:
    span = np.nanmax(kp[..., 1], axis=1) - np.nanmin(kp[..., 1], axis=1)
    span = span[np.isfinite(span)]
    return float(np.median(span)) if len(span) else 100.0


def learned_prior(kp: np.ndarray, good: np.ndarray, world: np.ndarray | None, share: float = LEARNED_SHARE
                  ) -> np.ndarray:
    """The learned 3D prior ``(F, 19, 3)`` (pelvis-relative, viewing-ray frame as
    MediaPipe's world landmarks): the network of :mod:`animacy.capture.learned_lifter` on
    the keypoints ``kp (F, 19, 3)``, joined with MediaPipe's landmarks ``world`` where
    present (:func:`blend_priors`; the two err differently, and their mean beats either on
    held-out takes, ``bench/lifter_blend.py``); NaN in the frames that are not ``good
    (F,)``, which the caller interpolates."""
    joints = predict(load_weights(), kp)
    joints = blend_priors(joints, None if world is None else world - world[:, :1], share)
    joints[~good] = np.nan
    return joints


# ---------------------------------------------------------------------- driver
def lift_joints(track: PoseTrack, height: float = 1.70, params: LiftParams = LiftParams(),
                calibration: tuple[float, np.ndarray] | None = None) -> dict:
    """Solve for focal length, bone lengths and camera-space joints.

    Parameters
    ----------
    track : PoseTrack
        Schema joints; ``keypoints2d (F, 19, 3)``; ``detector3d (F, 19, 3)`` or None.
    height : float, default 1.70
        The person's height in metres (sets the scale, hence the depth).
    params : LiftParams
    calibration : (focal px, lengths (9,)), optional
        Keep this focal length and these bone lengths instead of estimating them (no
        calibration pass): a later section of a long clip lifted in bounded windows
        (:mod:`animacy.capture.lift_stream`).

    Returns
    -------
    dict with ``joints (F, 19, 3)`` camera coordinates (metres), ``focal`` (px),
    ``cx``, ``cy``, ``lengths (9,)`` (:data:`BONE_NAMES` order).
    """
    if list(track.joints) != list(human.JOINTS):
        raise InputError("pose track", "lifting needs the 19 tracking-schema joints")
    if not (np.isfinite(height) and 0.5 < height < 2.7):
        raise InputError("--height", f"{height} m is not a plausible human height")
    kp = track.keypoints2d.copy()
    kp[~track.detected] = np.nan
    frames = track.num_frames
    seen = np.isfinite(kp[..., :2]).all(-1) & (np.nan_to_num(kp[..., 2]) > 0)
    good = seen.sum(1) >= 8
    if not good.any():
        raise InputError("pose track", "no frame has enough detected keypoints to lift")
    obs, conf = kp[..., :2], np.where(seen, kp[..., 2], 0.0)
    cam_meta = track.meta.get("camera", {}) if isinstance(track.meta.get("camera"), dict) else {}
    cx = float(cam_meta.get("cx", track.width / 2))
    cy = float(cam_meta.get("cy", track.height / 2))
    known_focal = cam_meta.get("fx") if calibration is None else calibration[0]
    prior3d = (learned_prior(kp, good, track.detector3d, params.learned_share) if params.lifter == "learned"
               else track.detector3d)
    if prior3d is not None and np.isfinite(prior3d).all(-1).any():
        shape = _fill_gaps(prior3d - prior3d[:, [_J["pelvis"]]])
        has_prior = True
    else:
        shape = _fill_gaps(_flat_prior(kp))
        has_prior = False
    # scale the detector's shape to a person of ``height``
    lengths = bone_lengths_from_positions(shape[good])
    lengths = lengths * height / stature_of(lengths) if calibration is None else np.asarray(calibration[1], float)
    shape = shape * (height / stature_of(bone_lengths_from_positions(shape[good])))
    long_side = float(max(track.width, track.height))
    sigma_px = params.sigma_px * _person_height_px(kp)

    # ---- calibration pass: focal length, bones, a subset of frames
    calib = np.flatnonzero(good)
    if len(calib) > params.calibration_frames:
        calib = calib[np.linspace(0, len(calib) - 1, params.calibration_frames).round().astype(int)]
    if known_focal is not None:
        focal = float(known_focal)
    else:
        focal = _initial_focal(shape[calib], obs[calib], conf[calib], cx, cy)
        if not np.isfinite(focal) or not (0.3 * long_side < focal < 5 * long_side):
            focal = params.focal_prior * long_side
    camera = _Camera(focal, cx, cy)
    detector_shape = shape
    if has_prior:
        shape = _detector_prior(detector_shape, obs, camera)
    trans = _fill_gaps(_translations(shape, obs, conf, camera))
    init = shape + trans[:, None]
    # a known focal length is held by a prior 10⁻⁴ wide around it
    prob = _Problem(obs[calib], conf[calib], shape[calib] if has_prior else None, camera, lengths, sigma_px,
                    params if known_focal is None else replace(params, sigma_log_focal=1e-4), track.fps, height,
                    free_globals=True, smooth=False,
                    log_focal_prior=np.log(params.focal_prior * long_side if known_focal is None else focal))
    z0 = np.concatenate([[np.log(focal)], lengths, init[calib][:, _FREE_IDX].ravel()])
    z = prob.solve(z0) if calibration is None else z0
    focal, lengths = float(np.exp(z[0])), z[1:1 + len(BONE_NAMES)].copy()
    camera = _Camera(focal, cx, cy)
    if has_prior:  # rescale the prior to the estimated bones, turn it with the estimated focal length
        shape = _detector_prior(detector_shape, obs, camera)
        shape = shape * (stature_of(lengths) / stature_of(bone_lengths_from_positions(shape[good])))

    # ---- tracking pass: overlapping windows, focal and bones fixed
    trans = _fill_gaps(_translations(shape, obs, conf, camera))
    init = (shape + trans[:, None])[:, _FREE_IDX]
    result = np.zeros((frames, 15, 3))
    weight = np.zeros(frames)
    step = max(params.window - params.overlap, 1)
    starts = list(range(0, max(frames - params.overlap, 1), step))
    for start in starts:
        stop = min(start + params.window, frames)
        prob = _Problem(obs[start:stop], conf[start:stop], shape[start:stop] if has_prior else None, camera,
                        lengths, sigma_px, params, track.fps, height, free_globals=False, smooth=True,
                        log_focal_prior=np.log(focal))
        guess = init[start:stop].copy()
        if start > 0:  # continue from the previous window where they overlap
            done = weight[start:stop] > 0
            guess[done] = result[start:stop][done] / weight[start:stop][done][:, None, None]
        sol = prob.solve(guess.ravel()).reshape(-1, 15, 3)
        ramp = np.ones(stop - start)
        if start > 0:
            n = min(params.overlap, stop - start)
            ramp[:n] = (np.arange(n) + 1) / (n + 1)
        if stop < frames:
            n = min(params.overlap, stop - start)
            ramp[-n:] = np.minimum(ramp[-n:], (n - np.arange(n)) / (n + 1))
        result[start:stop] += sol * ramp[:, None, None]
        weight[start:stop] += ramp
        if stop == frames:
            break
    free = result / weight[:, None, None]
    joints = np.einsum("jk,tkc->tjc", A_FREE, free)
    return {"joints": joints, "focal": focal, "cx": cx, "cy": cy, "lengths": lengths}


def check_lifter(lifter: str) -> None:
    """An :class:`~animacy.errors.InputError` (``--lifter``) unless ``lifter`` is one of :data:`LIFTERS`."""
    if lifter not in LIFTERS:
        raise InputError("--lifter", f"{lifter!r} is not one of {', '.join(LIFTERS)}")


def lift_settings(params: dict) -> tuple[bool, LiftParams]:
    """``(lock_feet, LiftParams)`` from :func:`lift_track`'s keyword arguments: ``lock_feet``
    (default True) and overrides of :class:`LiftParams` fields; any other name is an
    :class:`~animacy.errors.InputError`."""
    fields = dict(params)
    lock = bool(fields.pop("lock_feet", True))
    unknown = set(fields) - set(LiftParams.__dataclass_fields__)
    if unknown:
        raise InputError("lift_track", f"unknown parameter(s): {', '.join(sorted(unknown))}")
    check_lifter(fields.get("lifter", LIFTERS[0]))
    return lock, LiftParams(**fields)


def lift_track(track: PoseTrack, height: float = 1.70, **params) -> tuple[PoseTrack, Motion]:
    """Lift a 2D pose track to 3D joints and a motion on the human skeleton.

    Parameters
    ----------
    track : PoseTrack
        Schema joints with ``keypoints2d (F, 19, 3)`` and optionally ``detector3d``.
    height : float, default 1.70
        The person's height in metres.
    **params
        Overrides of :class:`LiftParams` fields, plus ``lock_feet`` (bool, default True).

    Returns
    -------
    track : PoseTrack
        A copy with ``joints3d (F, 19, 3)`` (camera coordinates: x right, y down,
        z forward, metres) and ``meta`` extended by ``camera`` (``fx``, ``fy``, ``cx``,
        ``cy``, estimated unless given), ``bone_lengths`` (name → metres),
        ``foot_contacts`` ((F, 2) list of bools, left then right),
        ``world_from_camera`` (4×4 nested list) and ``rest_pose`` ("T-pose").
    motion : Motion
        On :func:`~animacy.capture.rotations_from_joints.human_skeleton` of the bone
        lengths (T-pose rest, y-up world frame on the ground plane, metres, facing +z
        when the person faces the camera); ``world_positions()`` are the lifted joints.
    """
    lock, settings = lift_settings(params)
    fit = lift_joints(track, height, settings)
    cam = fit["joints"]
    world_from_camera = ground.world_frame(cam, track.fps, track.keypoints2d)
    world = ground.transform(world_from_camera, cam)
    contacts = ground.foot_contacts(world, track.fps, track.keypoints2d)
    if lock:
        world = ground.lock_feet(world, contacts, track.fps, settings.foot_lock_time)
    skeleton = human_skeleton(fit["lengths"])
    motion = motion_from_positions(world, track.fps, skeleton)
    world_fk = motion.world_positions()
    joints3d = ground.transform(np.linalg.inv(world_from_camera), world_fk)
    meta = dict(track.meta)
    meta.update({
        "camera": {"fx": fit["focal"], "fy": fit["focal"], "cx": fit["cx"], "cy": fit["cy"]},
        "bone_lengths": {n: float(v) for n, v in zip(BONE_NAMES, fit["lengths"])},
        "foot_contacts": contacts.tolist(),
        "world_from_camera": world_from_camera.tolist(),
        "rest_pose": "T-pose",
    })
    out = replace(track, joints3d=joints3d, meta=meta)
    return out, motion
