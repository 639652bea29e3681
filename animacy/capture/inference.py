"""Multi-frame pose inference: a factor graph over candidate joint locations, solved by
loopy max-product belief propagation in sliding windows (paper section 4.2, eq. 2–3).

Variables are the limb landmarks :data:`animacy.capture.detector.LIMB_LANDMARKS` of every
detected frame of a window; the states of a variable are its candidates (regressed point,
regressed mirror point, heatmap maxima). The energy (to minimise) is

    E = Σ Φ(unary) + Σ Ψ(kinematic, same frame) + Σ Ω(temporal, t → t+1)
        + Σ Λ(repulsive symmetric, left vs right limb, same frame)

* Φ: ``-w_heatmap · log p_heatmap`` plus a truncated pull towards the regressed point;
* Ψ: limb-length prior (per-sequence limb lengths learned from confident frames; longer
  than learned is penalised far more than shorter, which foreshortening explains) and
  a von-Mises angle prior around the sequence's mean bone direction, its concentration
  learned too;
* Ω: truncated quadratic on the displacement (scaled by the person's height and the time
  step), i.e. a robust displacement prior;
* Λ: ``ω_O`` when the two limbs' end points overlap within ``τ_O`` of the height (double
  counting), ``ω_C`` when their colours differ by ``τ_C`` or more in units of the
  left/right colour spread learned from confident frames.

After the discrete MAP (loopy max-product BP, damped), two passes follow:

* :func:`relabel_swaps` decides, per limb group (legs, arms) and frame, whether to
  exchange left and right, by an exact Viterbi pass over a *second-order* (acceleration)
  term, measured at several strides: where two limbs cross, positions cannot tell left
  from right but velocities can, which pairwise terms cannot express; and where the
  detector puts both limbs on one spot for a frame or two, only the velocities before
  and after those frames can. The group's labels are decided jointly with the
  torso: exchanging them costs more the wider the group's root pair (hips, shoulders)
  appears, since a torso seen wide leaves no doubt about which side is which;
* every landmark trajectory is smoothed by a penalised least-squares fit (second
  differences), which removes the detector's frame-to-frame jitter.

Simplification against the paper: the variables are joints, not limb segments, so the
symmetric edges Λ join the limbs' distal joints and a limb's appearance is the colour at
that joint.

:class:`SlidingWindow` runs this on a stream: windows of ``window`` frames, the first
``context`` of which are already emitted and clamped, and the last ``lookahead`` of
which are only look-ahead; so a live stream runs with bounded latency and a long video in
constant memory.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve_banded

from animacy.capture.detector import LIMB_LANDMARKS, MIRROR_LANDMARK
from animacy.capture.landmarks import MP

_LIMB_INDEX = {lm: i for i, lm in enumerate(LIMB_LANDMARKS)}


def _li(name: str) -> int:
    return _LIMB_INDEX[MP[name]]


#: Kinematic edges between limb landmarks (parent, child): limbs, feet and the torso quad.
KINEMATIC_EDGES: list[tuple[int, int]] = [(_li(a), _li(b)) for a, b in [
    ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
    ("left_hip", "left_knee"), ("left_knee", "left_ankle"), ("left_ankle", "left_foot_index"),
    ("right_hip", "right_knee"), ("right_knee", "right_ankle"), ("right_ankle", "right_foot_index"),
    ("left_shoulder", "left_hip"), ("right_shoulder", "right_hip"),
    ("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"),
]]

#: Repulsive symmetric edges (left, right), one per limb pair of
#: :data:`animacy.human.SYMMETRIC_LIMBS`, on the limb's distal end: upper arms (elbows),
#: lower arms (wrists), upper legs (knees), lower legs (ankles).
SYMMETRIC_EDGES: list[tuple[int, int]] = [(_li("left_" + n), _li("right_" + n))
                                          for n in ("elbow", "wrist", "knee", "ankle")]

_BIG = 1e6


@dataclass
class InferenceParams:
    """Weights and thresholds of the factor graph (energies are in nats-like units).

    Parameters
    ----------
    w_heatmap : float, default 1.0
        Weight of ``-log p`` of a candidate's heatmap probability (Φ).
    w_regressed : float, default 1.0
        Weight of the truncated squared distance to the regressed landmark (Φ).
    sigma_regressed : float, default 0.04
        Scale of that distance, fraction of the person's height.
    w_length : float, default 1.0
        Limb-length prior weight (Ψ).
    sigma_length_over, sigma_length_under : float, default 0.15, 0.6
        Relative tolerance of limbs longer / shorter than the learned length.
    cap_length : float, default 6.0
        Truncation of the squared length residual.
    w_angle : float, default 0.5
        Weight of the angle prior (multiplies the learned von-Mises concentration, ≤ 4).
    w_temporal : float, default 1.0
        Temporal prior weight (Ω).
    sigma_temporal : float, default 0.05
        Typical displacement per 1/30 s, fraction of the person's height.
    cap_temporal : float, default 6.0
        Truncation of the squared temporal residual (robustness to fast motion).
    omega_overlap : float, default 6.0
        Penalty ω_O when left and right limb ends lie within ``tau_overlap`` (Λ): as
        large as the temporal truncation, so that one limb is not counted twice for
        long where the other one is hidden (e.g. the far arm in profile) and a weaker
        maximum of its heatmap exists.
    tau_overlap : float, default 0.04
        Overlap distance τ_O, fraction of the person's height.
    omega_colour : float, default 1.0
        Penalty ω_C when the two limbs' colours differ by ``tau_colour`` or more (Λ).
    tau_colour : float, default 3.0
        Colour threshold τ_C in units of the learned left/right colour spread.
    confident_visibility : float, default 0.85
        A frame's limb is "confident" (used to learn lengths, angles and colours) when all
        its landmarks have at least this visibility.
    iterations : int, default 30
        Loopy BP sweeps.
    damping : float, default 0.5
        Fraction of the old message kept at each update.
    smooth : float, default 3.0
        Penalty on squared second differences (px/frame²) in the final smoothing, at
        30 fps (scaled so that the cut-off stays the same in seconds at other rates).
    sigma_acceleration : float, default 0.015
        Typical joint acceleration per (1/30 s)², fraction of the person's height, in the
        left/right relabelling pass (:func:`relabel_swaps`).
    cap_acceleration : float, default 50.0
        Truncation of each joint's squared acceleration residual there.
    acceleration_strides : tuple of int, default (1, 2, 3)
        Strides ``j`` (frames) at which that acceleration is measured there,
        ``x[t-2j] − 2 x[t-j] + x[t]`` (the energy is the mean over the strides). Stride 1
        alone cannot tell a crossing from a bounce when the detector collapses both limbs
        onto one spot for a frame or two (side-view walks); the longer strides see the
        velocities around the collapse.
    swap_cost : float, default 2.0
        Cost per frame of overriding the detector's left/right labels of a limb group.
        Over the frames a window adds (``window − context``, 20 by default) it must
        outweigh ``switch_cost`` by far: a wrong exchange is carried into the next window
        by its clamped frames, and only this cost brings the labels back to the
        detector's at the next crossing (at 0.5 a wrong exchange stayed for 60 frames on
        the demo's circle walk).
    switch_cost : float, default 10.0
        Cost of each change of that decision between consecutive frames (a run of frames
        starts from the detector's labels, so exchanging its first frames costs it too).
    profile_width : float, default 0.5
        Apparent width of a limb group's root pair (hips, shoulders), as a fraction of
        its frontal width :data:`SWAP_ROOTS`, up to which exchanging the group's labels
        costs only ``swap_cost``: the torso is turned 60° or more from frontal
        (cos 60° = 0.5; within 30° of profile), where the detector's sides are in doubt.
    sigma_width : float, default 0.2
        Beyond ``profile_width``, exchanging costs ``((width − profile_width) /
        sigma_width)²`` more per frame.
    """

    w_heatmap: float = 1.0
    w_regressed: float = 1.0
    sigma_regressed: float = 0.04
    w_length: float = 1.0
    sigma_length_over: float = 0.15
    sigma_length_under: float = 0.6
    cap_length: float = 6.0
    w_angle: float = 0.5
    w_temporal: float = 1.0
    sigma_temporal: float = 0.05
    cap_temporal: float = 6.0
    omega_overlap: float = 6.0
    tau_overlap: float = 0.04
    omega_colour: float = 1.0
    tau_colour: float = 3.0
    confident_visibility: float = 0.85
    iterations: int = 30
    damping: float = 0.5
    smooth: float = 3.0
    sigma_acceleration: float = 0.015
    cap_acceleration: float = 50.0
    acceleration_strides: tuple[int, ...] = (1, 2, 3)
    swap_cost: float = 2.0
    switch_cost: float = 10.0
    profile_width: float = 0.5
    sigma_width: float = 0.2


@dataclass
class FrameObservation:
    """One frame's detector output, as the inference needs it (image px).

    ``L = len(LIMB_LANDMARKS)``, ``K`` candidates.

    Attributes
    ----------
    time : float
    detected : bool
    landmarks : (33, 2) float   regressed (heatmap-refined) landmarks
    visibility : (33,) float
    world : (33, 3) float       world landmarks, metres
    candidates : (L, K, 2) float
    scores : (L, K) float       heatmap probabilities
    valid : (L, K) bool
    colours : (L, K, 3) float   mean RGB at each candidate
    """

    time: float
    detected: bool
    landmarks: np.ndarray | None = None
    visibility: np.ndarray | None = None
    world: np.ndarray | None = None
    candidates: np.ndarray | None = None
    scores: np.ndarray | None = None
    valid: np.ndarray | None = None
    colours: np.ndarray | None = None

    @property
    def height(self) -> float:
        """The person's height in px (extent of the landmarks, at least 1)."""
        pts = self.landmarks
        return float(max(np.ptp(pts[:, 1]), np.ptp(pts[:, 0]) * 0.5, 1.0))


@dataclass
class FrameEstimate:
    """The inferred pose of one frame.

    Attributes
    ----------
    time : float
    detected : bool
    landmarks : (33, 2) float or None   final (chosen and smoothed) landmarks, px
    visibility : (33,) float or None
    world : (33, 3) float or None        world landmarks, left/right relabelled like 2D
    choice : (L,) int or None            chosen candidate per limb landmark
    """

    time: float
    detected: bool
    landmarks: np.ndarray | None = None
    visibility: np.ndarray | None = None
    world: np.ndarray | None = None
    choice: np.ndarray | None = None


# --------------------------------------------------------------------------- max-product LBP
def max_product_bp(unary: np.ndarray, edges: np.ndarray, pairwise: np.ndarray, iterations: int = 30,
                   damping: float = 0.5, tolerance: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Loopy max-product belief propagation (in the min-sum / energy form), damped.

    Parameters
    ----------
    unary : (N, K) float
        Energy of each state of each variable (use a large value for invalid states).
    edges : (E, 2) int
        Variable pairs ``(a, b)``.
    pairwise : (E, K, K) float
        ``pairwise[e, x_a, x_b]`` energy of each edge.
    iterations : int, default 30
        Synchronous sweeps.
    damping : float, default 0.5
        Fraction of the previous message kept at each sweep (0 = none).
    tolerance : float, default 1e-4
        Stop early once no message changes by more than this.

    Returns
    -------
    labels : (N,) int
        Minimum of each variable's belief.
    beliefs : (N, K) float
        Min-marginal energies (up to a constant per variable).
    """
    n, k = unary.shape
    e = len(edges)
    a, b = (edges[:, 0], edges[:, 1]) if e else (np.zeros(0, int), np.zeros(0, int))
    # Incidence matrices sum the messages arriving at each variable.
    into_b = sp.csr_matrix((np.ones(e), (b, np.arange(e))), shape=(n, e))
    into_a = sp.csr_matrix((np.ones(e), (a, np.arange(e))), shape=(n, e))
    to_b = np.zeros((e, k))  # message a → b, a function of x_b
    to_a = np.zeros((e, k))  # message b → a, a function of x_a
    for _ in range(iterations if e else 0):
        beliefs = unary + into_b @ to_b + into_a @ to_a
        # Exclude the message coming back along the same edge.
        from_a = beliefs[a] - to_a  # (E, K) over x_a
        from_b = beliefs[b] - to_b
        new_b = (from_a[:, :, None] + pairwise).min(axis=1)
        new_a = (from_b[:, None, :] + pairwise).min(axis=2)
        new_b -= new_b.min(axis=1, keepdims=True)
        new_a -= new_a.min(axis=1, keepdims=True)
        new_b = damping * to_b + (1 - damping) * new_b
        new_a = damping * to_a + (1 - damping) * new_a
        change = max(np.abs(new_b - to_b).max(), np.abs(new_a - to_a).max())
        to_b, to_a = new_b, new_a
        if change < tolerance:
            break
    beliefs = unary + into_b @ to_b + into_a @ to_a
    return beliefs.argmin(axis=1), beliefs


# --------------------------------------------------------------------------- smoothing
def smooth_trajectories(values: np.ndarray, weights: np.ndarray, penalty: float) -> np.ndarray:
    """Penalised least squares along time: ``min Σ w_t |x_t − y_t|² + penalty Σ |Δ²x_t|²``.

    Parameters
    ----------
    values : (T, D) float
        Observations ``y`` (any number of independent columns).
    weights : (T,) float
        Positive data weights ``w`` (large = clamp).
    penalty : float
        Weight of the squared second differences.

    Returns
    -------
    (T, D) float
    """
    t = len(values)
    if t < 3 or penalty <= 0:
        return values.copy()
    # Banded normal matrix W + penalty · D2ᵀ D2 (pentadiagonal).
    d2 = np.zeros((t - 2, t))
    idx = np.arange(t - 2)
    d2[idx, idx], d2[idx, idx + 1], d2[idx, idx + 2] = 1.0, -2.0, 1.0
    m = penalty * (d2.T @ d2) + np.diag(weights)
    ab = np.zeros((5, t))
    for off in range(-2, 3):
        diag = np.diagonal(m, offset=off)
        if off >= 0:
            ab[2 - off, off:] = diag
        else:
            ab[2 - off, :t + off] = diag
    return solve_banded((2, 2), ab, weights[:, None] * values)


# --------------------------------------------------------------------------- sequence statistics
@dataclass
class SequenceModel:
    """Per-sequence statistics learned from confident frames: limb lengths (fraction of
    the person's height), mean bone directions and their concentration, and the spread of
    colour difference between left and right limbs.

    Parameters
    ----------
    memory : int, default 300
        Confident frames remembered.
    """

    memory: int = 300
    lengths: deque = field(default_factory=deque)
    directions: deque = field(default_factory=deque)
    colour_diffs: deque = field(default_factory=deque)

    def update(self, obs: FrameObservation, confident_visibility: float) -> None:
        vis = obs.visibility[LIMB_LANDMARKS]
        pts = obs.candidates[:, 0]
        h = obs.height
        e = np.array(KINEMATIC_EDGES)
        vec = pts[e[:, 1]] - pts[e[:, 0]]
        ok = (vis[e[:, 0]] >= confident_visibility) & (vis[e[:, 1]] >= confident_visibility)
        length = np.where(ok, np.hypot(vec[:, 0], vec[:, 1]) / h, np.nan)
        direction = np.where(ok[:, None], vec / np.maximum(np.hypot(vec[:, 0], vec[:, 1]), 1e-9)[:, None], np.nan)
        s = np.array(SYMMETRIC_EDGES)
        sym_ok = (vis[s[:, 0]] >= confident_visibility) & (vis[s[:, 1]] >= confident_visibility)
        cdiff = np.where(sym_ok, np.linalg.norm(obs.colours[s[:, 0], 0] - obs.colours[s[:, 1], 0], axis=1), np.nan)
        for store, item in ((self.lengths, length), (self.directions, direction), (self.colour_diffs, cdiff)):
            store.append(item)
            if len(store) > self.memory:
                store.popleft()

    def limb_lengths(self, fallback: np.ndarray) -> np.ndarray:
        """``(len(KINEMATIC_EDGES),)`` learned lengths (90th percentile, fraction of
        height); ``fallback`` where fewer than 5 confident samples exist."""
        if not self.lengths:
            return fallback
        arr = np.array(self.lengths)
        count = np.isfinite(arr).sum(0)
        learned = np.array([np.percentile(col[np.isfinite(col)], 90) if n else f
                            for col, n, f in zip(arr.T, count, fallback)])
        return np.where(count >= 5, learned, fallback)

    def mean_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean unit bone direction ``(E, 2)`` and von-Mises concentration ``(E,)`` (0 when
        unknown or spread out)."""
        e = len(KINEMATIC_EDGES)
        if not self.directions:
            return np.zeros((e, 2)), np.zeros(e)
        arr = np.array(self.directions)
        ok = np.isfinite(arr[..., 0])
        count = ok.sum(0)
        mean = np.where(ok[..., None], arr, 0.0).sum(0) / np.maximum(count, 1)[:, None]
        r = np.clip(np.hypot(mean[:, 0], mean[:, 1]), 0, 0.999)
        # Best-known approximation of the concentration from the mean resultant length.
        kappa = np.where(count >= 10, r * (2 - r ** 2) / (1 - r ** 2), 0.0)
        unit = mean / np.maximum(r, 1e-9)[:, None]
        return unit, np.minimum(kappa, 4.0)

    def colour_spread(self) -> np.ndarray:
        """``(4,)`` RMS left/right colour difference per symmetric pair (RGB units, ≥ 10)."""
        if not self.colour_diffs:
            return np.full(len(SYMMETRIC_EDGES), 40.0)
        arr = np.array(self.colour_diffs)
        ok = np.isfinite(arr)
        count = ok.sum(0)
        rms = np.sqrt((np.where(ok, arr, 0.0) ** 2).sum(0) / np.maximum(count, 1))
        return np.where(count >= 5, np.maximum(rms, 10.0), 40.0)


# --------------------------------------------------------------------------- left/right relabelling
_HANDS = {"left_pinky": 17, "right_pinky": 18, "left_index": 19, "right_index": 20, "left_thumb": 21, "right_thumb": 22}


def _side_pairs(names: list[str]) -> np.ndarray:
    index = {**MP, **_HANDS}
    return np.array([[index["left_" + n], index["right_" + n]] for n in names])


#: Limb groups whose left/right labels are decided together: (all landmark pairs swapped,
#: landmark pairs whose acceleration is scored).
SWAP_GROUPS: list[tuple[np.ndarray, np.ndarray]] = [
    (_side_pairs(["hip", "knee", "ankle", "heel", "foot_index"]), _side_pairs(["knee", "ankle", "foot_index"])),
    (_side_pairs(["shoulder", "elbow", "wrist", "pinky", "index", "thumb"]), _side_pairs(["elbow", "wrist"])),
]

#: Root pair of each of :data:`SWAP_GROUPS` (left, right landmark) and its frontal width as
#: a fraction of the person's height (anthropometric: hip joint centres ≈ 0.10 of stature
#: apart, shoulder joints ≈ 0.21).
SWAP_ROOTS: list[tuple[int, int, float]] = [(MP["left_hip"], MP["right_hip"], 0.10),
                                            (MP["left_shoulder"], MP["right_shoulder"], 0.21)]


def binary_chain_map(unary: np.ndarray, triples: list[tuple[int, np.ndarray]], switch_cost: float) -> np.ndarray:
    """Exact MAP of a binary chain ``s[0..T-1]`` with energies on strided triples.

    The energy is ``Σ_t unary[t, s[t]] + switch_cost · [s[t] ≠ s[t-1]]`` (``s[-1] = 0``)
    plus, for every ``(j, cost)`` of ``triples``, ``Σ_{t ≥ 2j} cost[t, s[t-2j], s[t-j], s[t]]``.
    Solved by Viterbi over states holding the last ``m = 2 max j`` labels (``2^m`` states).

    Parameters
    ----------
    unary : (T, 2) float
    triples : list of (int, (T, 2, 2, 2) float)
        Stride ``j ≥ 1`` and the energy of each label triple ending at frame ``t`` (rows
        ``t < 2j`` are ignored).
    switch_cost : float

    Returns
    -------
    (T,) int
    """
    t_count = len(unary)
    m = max([2 * j for j, _ in triples] + [1])
    states = np.arange(1 << m)  # bit i of a state = s[t - i]
    newest = states & 1
    preds = np.stack([(states >> 1) | (h << (m - 1)) for h in (0, 1)], axis=1)  # (S, 2)
    score = np.full(len(states), np.inf)
    score[:2] = unary[0] + switch_cost * np.arange(2)  # earlier labels are 0
    back = np.zeros((t_count, len(states)), int)
    for t in range(1, t_count):
        total = score[preds] + unary[t, newest][:, None] + switch_cost * (newest[:, None] != (preds & 1))
        for j, cost in triples:
            if t >= 2 * j:
                total += cost[t, (preds >> (2 * j - 1)) & 1, (preds >> (j - 1)) & 1, newest[:, None]]
        best = total.argmin(axis=1)
        back[t] = preds[states, best]
        score = total[states, best]
    labels = np.zeros(t_count, int)
    state = int(np.argmin(score))
    for t in range(t_count - 1, -1, -1):
        labels[t] = state & 1
        state = back[t, state]
    return labels


def relabel_swaps(landmarks: np.ndarray, fixed: np.ndarray, height: float, params: InferenceParams,
                  fps: float = 30.0) -> np.ndarray:
    """Which frames' left/right limb labels to exchange, by motion continuity.

    A label error of the detector usually starts where two limbs cross (side views,
    walking): there the positions cannot tell left from right, but the velocities can
    — the swing foot keeps moving, the stance foot keeps still. This is a second-order
    term, so it is solved exactly, per limb group, by :func:`binary_chain_map` (``s = 1``
    meaning "exchange left and right"): the energy is the robust squared acceleration of
    the group's joints under the labels, averaged over the strides ``j`` of
    ``acceleration_strides`` (``x[t-2j] − 2 x[t-j] + x[t]``, in units of its standard
    deviation ``sigma_acceleration · √((2j³ + j) / 3)`` where the acceleration is white
    noise of deviation ``sigma_acceleration``), plus ``swap_cost`` per exchanged frame and
    ``switch_cost`` per change of ``s`` (the run starts from ``s = 0``: the detector's
    labels). Strides above 1 matter where the detector collapses both legs onto one spot
    at the crossing: there the stride-1 accelerations of "the legs pass" and "the legs
    bounce" are alike, and a wrong "bounce" then stays locked in over later windows
    (clamped frames keep it, and going back costs a label jump); the velocities before
    and after the collapse still tell the swing foot from the planted one.

    Exchanging a group exchanges its root pair (hips or shoulders) too, so it is only
    cheap where the torso is seen nearly in profile: a frame whose root pair appears
    wider than ``profile_width`` of its frontal width (:data:`SWAP_ROOTS`) adds
    ``((width − profile_width) / sigma_width)²`` to the exchange. Without it a single
    frame where the detector collapses both legs onto one (a "crossing" the acceleration
    term cannot tell from a real one) can flip the labels of a frontal view for good.

    Parameters
    ----------
    landmarks : (T, 33, 2) float
        Consecutive frames (one run without gaps), px.
    fixed : (T,) bool
        Frames whose labels must stay (already emitted).
    height : float
        Person's height, px.
    params : InferenceParams
    fps : float, default 30

    Returns
    -------
    (T, len(SWAP_GROUPS)) bool
    """
    t_count = len(landmarks)
    out = np.zeros((t_count, len(SWAP_GROUPS)), bool)
    if t_count < 3:
        return out
    sigma = params.sigma_acceleration * height * (30.0 / fps) ** 2
    for g, ((_, scored), (left, right, frontal)) in enumerate(zip(SWAP_GROUPS, SWAP_ROOTS)):
        # pos[t, s] = the scored joints of frame t under label choice s: (T, 2, P, 2 sides, 2).
        keep = landmarks[:, scored]
        pos = np.stack([keep, keep[:, :, ::-1]], axis=1)
        # Robust squared acceleration at every stride j: (s[t-2j], s[t-j], s[t]) -> energy.
        triples = []
        for j in params.acceleration_strides:
            cost = np.zeros((t_count, 2, 2, 2))
            if t_count > 2 * j:
                acc = pos[:-2 * j, :, None, None] - 2 * pos[j:-j, None, :, None] + pos[2 * j:, None, None, :]
                variance = sigma ** 2 * (2 * j ** 3 + j) / 3  # of Σ triangle-weighted white accelerations
                cost[2 * j:] = np.minimum((acc ** 2).sum(-1) / variance, params.cap_acceleration).sum(axis=(-1, -2))
            triples.append((j, cost / len(params.acceleration_strides)))
        width = np.linalg.norm(landmarks[:, left] - landmarks[:, right], axis=-1) / (frontal * height)
        against_torso = (np.maximum(width - params.profile_width, 0.0) / params.sigma_width) ** 2
        unary = np.stack([np.zeros(t_count), params.swap_cost + against_torso], axis=1)  # (T, 2)
        unary[fixed] = [0.0, _BIG]
        labels = binary_chain_map(unary, triples, params.switch_cost)
        out[:, g] = labels.astype(bool)
    return out


def _exchange(values: np.ndarray, swap: np.ndarray) -> np.ndarray:
    """Exchange the left/right landmarks of the swapped groups: ``values (T, 33, D)``,
    ``swap (T, G)``."""
    out = values.copy()
    for g, (pairs, _) in enumerate(SWAP_GROUPS):
        rows = np.nonzero(swap[:, g])[0]
        if len(rows):
            out[np.ix_(rows, pairs[:, 0])] = values[np.ix_(rows, pairs[:, 1])]
            out[np.ix_(rows, pairs[:, 1])] = values[np.ix_(rows, pairs[:, 0])]
    return out


# --------------------------------------------------------------------------- one window
def infer_window(frames: list[FrameObservation], params: InferenceParams, model: SequenceModel,
                 clamped: int = 0, fps: float = 30.0) -> list[FrameEstimate]:
    """MAP candidates and smoothed landmarks for a window of frames.

    Parameters
    ----------
    frames : list of FrameObservation
        The window; for the first ``clamped`` frames (already emitted), candidate 0 holds
        the emitted position and is the only valid candidate.
    params : InferenceParams
    model : SequenceModel
        Learned limb lengths, directions, colour spread.
    clamped : int, default 0
    fps : float, default 30
        Nominal rate, scales the smoothing so its cut-off is fixed in seconds.

    Returns
    -------
    list of FrameEstimate, one per frame of ``frames``.
    """
    det = [i for i, f in enumerate(frames) if f.detected]
    out = [FrameEstimate(f.time, False) for f in frames]
    if not det:
        return out
    n_limb = len(LIMB_LANDMARKS)
    k = frames[det[0]].candidates.shape[1]
    obs = [frames[i] for i in det]
    cand = np.stack([f.candidates for f in obs])  # (T, L, K, 2)
    valid = np.stack([f.valid for f in obs])
    scores = np.stack([f.scores for f in obs])
    colours = np.stack([f.colours for f in obs])
    heights = np.array([f.height for f in obs])
    height = float(np.median(heights))
    reg = np.stack([f.landmarks[LIMB_LANDMARKS] for f in obs])  # (T, L, 2)
    t_count = len(obs)

    # ---- unary Φ
    d2 = ((cand - reg[:, :, None, :]) ** 2).sum(-1) / (params.sigma_regressed * height) ** 2
    unary = params.w_heatmap * -np.log(np.clip(scores, 1e-3, 1.0)) + params.w_regressed * np.minimum(d2, 1.0)
    unary = np.where(valid, unary, _BIG)
    is_clamped = np.array([i < clamped for i in det])
    unary[is_clamped] = np.where(np.arange(k) == 0, 0.0, _BIG)
    var = lambda t, l: t * n_limb + l  # noqa: E731

    edges: list[np.ndarray] = []
    pots: list[np.ndarray] = []

    # ---- kinematic Ψ
    kin = np.array(KINEMATIC_EDGES)
    fallback = np.median(np.hypot(*(reg[:, kin[:, 1]] - reg[:, kin[:, 0]]).transpose(2, 0, 1)), axis=0) / height
    lengths = model.limb_lengths(np.nan_to_num(fallback, nan=0.2)) * height  # (E,)
    mean_dir, kappa = model.mean_directions()
    vec = cand[:, kin[:, 1]][:, :, None, :, :] - cand[:, kin[:, 0]][:, :, :, None, :]  # (T, E, Ka, Kb, 2)
    norm = np.maximum(np.hypot(vec[..., 0], vec[..., 1]), 1e-9)
    rel = (norm - lengths[None, :, None, None]) / lengths[None, :, None, None]
    sig = np.where(rel > 0, params.sigma_length_over, params.sigma_length_under)
    psi = params.w_length * np.minimum((rel / sig) ** 2, params.cap_length)
    cos = (vec * mean_dir[None, :, None, None, :]).sum(-1) / norm
    psi += params.w_angle * kappa[None, :, None, None] * (1 - cos)
    for t in range(t_count):
        edges.append(np.stack([var(t, kin[:, 0]), var(t, kin[:, 1])], axis=1))
        pots.append(psi[t])

    # ---- repulsive symmetric Λ
    sym = np.array(SYMMETRIC_EDGES)
    spread = model.colour_spread()
    gap = np.hypot(*(cand[:, sym[:, 0]][:, :, :, None, :] - cand[:, sym[:, 1]][:, :, None, :, :]).transpose(4, 0, 1, 2, 3))
    cdiff = np.linalg.norm(colours[:, sym[:, 0]][:, :, :, None, :] - colours[:, sym[:, 1]][:, :, None, :, :], axis=-1)
    lam = params.omega_overlap * (gap < params.tau_overlap * height) \
        + params.omega_colour * (cdiff / spread[None, :, None, None] >= params.tau_colour)
    for t in range(t_count):
        edges.append(np.stack([var(t, sym[:, 0]), var(t, sym[:, 1])], axis=1))
        pots.append(lam[t].astype(float))

    # ---- temporal Ω between consecutive detected frames
    times = np.array([f.time for f in obs])
    for t in range(t_count - 1):
        dt = max((times[t + 1] - times[t]) * 30.0, 1.0)
        disp = cand[t][:, :, None, :] - cand[t + 1][:, None, :, :]  # (L, K, K, 2)
        r2 = (disp ** 2).sum(-1) / (params.sigma_temporal * height * dt) ** 2
        edges.append(np.stack([var(t, np.arange(n_limb)), var(t + 1, np.arange(n_limb))], axis=1))
        pots.append(params.w_temporal * np.minimum(r2, params.cap_temporal))

    labels, _ = max_product_bp(unary.reshape(-1, k), np.concatenate(edges), np.concatenate(pots),
                               params.iterations, params.damping)
    labels = labels.reshape(t_count, n_limb)

    # ---- assemble landmarks with the chosen candidates, relabel world landmarks on swaps
    lms = np.stack([f.landmarks for f in obs]).copy()  # (T, 33, 2)
    world = np.stack([f.world for f in obs]).copy()
    vis = np.stack([f.visibility[:33] for f in obs]).copy()
    chosen = np.take_along_axis(cand, labels[:, :, None, None], axis=2)[:, :, 0]
    lms[:, LIMB_LANDMARKS] = chosen
    mirrored = labels == 1
    lm_idx = np.array(LIMB_LANDMARKS)
    for t in range(t_count):
        if is_clamped[t] or not mirrored[t].any():
            continue
        src = MIRROR_LANDMARK[lm_idx[mirrored[t]]]
        world[t, lm_idx[mirrored[t]]] = obs[t].world[src]
        vis[t, lm_idx[mirrored[t]]] = obs[t].visibility[src]

    # ---- smoothing over runs of consecutive detected frames
    penalty = params.smooth * (fps / 30.0) ** 4 if fps > 0 else params.smooth
    weights = np.where(is_clamped, 1e4, 1.0)
    run_start = 0
    for t in range(1, t_count + 1):
        if t == t_count or det[t] != det[t - 1] + 1:
            seg = slice(run_start, t)
            n = t - run_start
            swap = relabel_swaps(lms[seg], is_clamped[seg], height, params, fps)
            lms[seg], world[seg], vis[seg] = (_exchange(v[seg], swap) for v in (lms, world, vis))
            flat = np.concatenate([lms[seg].reshape(n, -1), world[seg].reshape(n, -1)], axis=1)
            sm = smooth_trajectories(flat, weights[seg], penalty)
            lms[seg] = sm[:, :66].reshape(n, 33, 2)
            world[seg] = sm[:, 66:].reshape(n, 33, 3)
            run_start = t
    for t, i in enumerate(det):
        out[i] = FrameEstimate(obs[t].time, True, lms[t], vis[t], world[t], labels[t])
    return out


# --------------------------------------------------------------------------- streaming
class SlidingWindow:
    """Streaming multi-frame inference with bounded latency.

    Each solve covers up to ``window`` frames: ``context`` already-emitted frames (clamped
    to what was emitted, for continuity), new frames that are emitted now, and
    ``lookahead`` frames that only inform the solve and are emitted by a later one.
    A solve runs once ``window - context`` frames are pending, so a frame comes out at
    most ``window - context - 1`` frames after it arrived: exactly ``lookahead`` frames
    after when ``window = context + lookahead + 1`` (the live setting).

    Parameters
    ----------
    params : InferenceParams, optional
    window : int, default 24
    context : int, default 4
    lookahead : int, default 4
    fps : float, default 30
    """

    def __init__(self, params: InferenceParams | None = None, window: int = 24, context: int = 4,
                 lookahead: int = 4, fps: float = 30.0):
        if window < context + lookahead + 1:
            raise ValueError("window must exceed context + lookahead")
        self.params = params or InferenceParams()
        self.window, self.context, self.lookahead, self.fps = window, context, lookahead, fps
        self.model = SequenceModel()
        self._emitted: deque[tuple[FrameObservation, FrameEstimate]] = deque(maxlen=context)
        self._pending: list[FrameObservation] = []

    def push(self, obs: FrameObservation) -> list[FrameEstimate]:
        """Add a frame; returns the frames that are final now (possibly none)."""
        self._pending.append(obs)
        if obs.detected:
            self.model.update(obs, self.params.confident_visibility)
        if len(self._pending) < self.window - self.context:
            return []
        return self._solve(len(self._pending) - self.lookahead)

    def flush(self) -> list[FrameEstimate]:
        """Emit every remaining frame (end of stream)."""
        return self._solve(len(self._pending)) if self._pending else []

    def _solve(self, emit: int) -> list[FrameEstimate]:
        ctx = [_clamp(o, e) for o, e in self._emitted]
        est = infer_window(ctx + self._pending, self.params, self.model, clamped=len(ctx), fps=self.fps)
        new = est[len(ctx):len(ctx) + emit]
        for o, e in zip(self._pending[:emit], new):
            self._emitted.append((o, e))
        self._pending = self._pending[emit:]
        return new


def _clamp(obs: FrameObservation, est: FrameEstimate) -> FrameObservation:
    """An observation whose only candidate is the emitted estimate."""
    if not est.detected:
        return FrameObservation(obs.time, False)
    cand = np.repeat(est.landmarks[LIMB_LANDMARKS][:, None, :], obs.candidates.shape[1], axis=1)
    valid = np.zeros_like(obs.valid)
    valid[:, 0] = True
    colours = obs.colours.copy()
    colours[:, :] = np.take_along_axis(obs.colours, est.choice[:, None, None], axis=1)
    return FrameObservation(obs.time, True, est.landmarks, est.visibility, est.world, cand,
                            np.ones_like(obs.scores), valid, colours)
