"""A learned 2D → 3D lifter: a temporal convolution over 2D keypoints (numpy inference).

The network is VideoPose3D's (Pavllo et al. 2019) at a smaller width: per-frame
features of the 19 schema keypoints go through a convolution of kernel 3 and two
residual blocks (kernel-3 convolution, then a 1×1 one, ReLU after each) with dilations
1, 3 and 9, so each output frame sees ``WINDOW`` = 27 input frames (0.9 s at 30 fps),
centred on it (``causal`` weights: the 27 frames ending at it, for live use). It predicts
the frame's pelvis-relative joints in the frame of the viewing ray through the pelvis
(x right, y down, z along the ray, like MediaPipe's world landmarks), at a size set by
the 2D input's scale, not in metres: :func:`animacy.capture.lift.lift_joints` uses only
the bone directions and rescales to its own bone lengths.

It is trained by ``bench/train_prior.py`` on virtual-camera projections of the CMU
takes in ``shared/data/mocap/cmu_cc`` (see ``animacy/data/LEARNED_LIFTER.md``); the
weights ship as ``animacy/data/learned_lifter.npz`` (centred, for clips) and
``learned_lifter_causal.npz`` (causal, for live streams: :class:`LiveLifter`).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from animacy import human
from animacy.background import one_blas_thread
from animacy.errors import InputError

#: Shipped weights: centred windows (whole clips) and causal ones (live streams).
WEIGHTS = Path(__file__).resolve().parents[1] / "data" / "learned_lifter.npz"
CAUSAL_WEIGHTS = WEIGHTS.with_name("learned_lifter_causal.npz")
#: Features per frame: 19 × (x, y, seen) of the centred, scale-normalised keypoints, then
#: the centre's image velocity (x, y) and the log scale change, both per frame.
FEATURES = 3 * len(human.JOINTS) + 3
_HIPS = [human.JOINTS.index("left_hip"), human.JOINTS.index("right_hip")]
#: The network's weight where MediaPipe's world landmarks join it (:func:`blend_priors`),
#: chosen on held-out CMU takes by ``bench/lifter_blend.py`` (best for both weights files).
LEARNED_SHARE = 0.8


@dataclass(frozen=True)
class LifterWeights:
    """Weights of the temporal convolution network.

    ``layers`` holds, in order, ``(weight, bias)`` of the input convolution (weight
    ``(3 · FEATURES, C)``), then per residual block the kernel-3 convolution
    ``(3 · C, C)`` and the 1×1 one ``(C, C)``, then the output layer ``(C, 57)``.
    ``dilations`` are the input convolution's and each block's; ``causal`` says whether
    the window ends at the output frame instead of being centred on it.
    """

    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    dilations: tuple[int, ...]
    causal: bool

    @property
    def window(self) -> int:
        """Input frames seen by one output frame."""
        return 1 + 2 * sum(self.dilations)


def frame_features(keypoints2d: np.ndarray) -> np.ndarray:
    """Per-frame network input from 2D keypoints.

    Each frame is centred on its pelvis (mid hips; the centroid of the seen joints when
    a hip is missing) and divided by its scale (the root mean square distance of the seen
    joints from that centre), so the features do not depend on the image size, the
    person's distance or the focal length. A joint is seen when its coordinates are
    finite and its confidence positive; unseen joints, and undetected frames, are zeros
    with ``seen`` 0 (the training drops joints and frames the same way).

    Parameters
    ----------
    keypoints2d : (F, 19, 3) float
        Pixel x, y and confidence of the schema joints; NaN where not detected.

    Returns
    -------
    (F, FEATURES) float32
    """
    xy = keypoints2d[..., :2]
    seen = np.isfinite(xy).all(-1) & (np.nan_to_num(keypoints2d[..., 2]) > 0)
    xy = np.where(seen[..., None], np.nan_to_num(xy), 0.0)
    count = seen.sum(1)
    centroid = xy.sum(1) / np.maximum(count, 1)[:, None]
    hips = seen[:, _HIPS].all(1)
    centre = np.where(hips[:, None], xy[:, _HIPS].mean(1), centroid)
    rel = np.where(seen[..., None], xy - centre[:, None], 0.0)
    scale = np.sqrt((rel ** 2).sum((1, 2)) / np.maximum(count, 1))
    present = (count >= 2) & (scale > 1e-6)
    scale = np.where(present, scale, 1.0)
    shape = rel / scale[:, None, None]
    both = present[1:] & present[:-1]
    velocity = np.zeros((len(xy), 3))
    velocity[1:, :2] = np.where(both[:, None], (centre[1:] - centre[:-1]) / scale[1:, None], 0.0)
    velocity[1:, 2] = np.where(both, np.log(scale[1:] / scale[:-1]), 0.0)
    seen = seen & present[:, None]
    per_joint = np.concatenate([np.where(seen[..., None], shape, 0.0), seen[..., None]], axis=-1)
    return np.concatenate([per_joint.reshape(len(xy), -1), velocity], axis=1).astype(np.float32)


def _dilated(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, dilation: int) -> np.ndarray:
    """Kernel-3 convolution of ``x (T, C_in)`` at ``dilation``, valid part ``(T - 2 dilation, C_out)``."""
    span = len(x) - 2 * dilation
    taps = np.concatenate([x[:span], x[dilation:dilation + span], x[2 * dilation:]], axis=1)
    return taps @ weight + bias


def network(weights: LifterWeights, features: np.ndarray) -> np.ndarray:
    """The network on ``features (T, FEATURES)``: joints ``(T - window + 1, 19, 3)`` of the
    windows that fit, pelvis-relative."""
    (w, b), *rest = weights.layers
    x = np.maximum(_dilated(features, w, b, weights.dilations[0]), 0.0)
    blocks, (w_out, b_out) = rest[:-1], rest[-1]
    for k, dilation in enumerate(weights.dilations[1:]):
        (w3, b3), (w1, b1) = blocks[2 * k], blocks[2 * k + 1]
        inner = np.maximum(_dilated(x, w3, b3, dilation), 0.0)
        x = x[dilation:len(x) - dilation] + np.maximum(inner @ w1 + b1, 0.0)
    joints = (x @ w_out + b_out).reshape(len(x), len(human.JOINTS), 3)
    return joints - joints[:, :1]


def predict(weights: LifterWeights, keypoints2d: np.ndarray) -> np.ndarray:
    """Pelvis-relative 3D joints (viewing-ray frame, normalised size) for every frame.

    Parameters
    ----------
    weights : LifterWeights
    keypoints2d : (F, 19, 3) float
        As for :func:`frame_features`.

    Returns
    -------
    (F, 19, 3) float
        The sequence ends are padded by repeating the first and last frames' features.
    """
    features = frame_features(keypoints2d)
    half = weights.window // 2
    before, after = (2 * half, 0) if weights.causal else (half, half)
    padded = np.concatenate([np.repeat(features[:1], before, 0), features, np.repeat(features[-1:], after, 0)])
    return network(weights, padded)


def blend_priors(learned: np.ndarray, world: np.ndarray | None, share: float) -> np.ndarray:
    """The weighted mean ``share · learned + (1 − share) · world`` of two pelvis-relative
    poses ``(F, 19, 3)`` in the viewing ray's frame, ``learned`` first brought to
    ``world``'s size (root mean square joint distance, per frame). Frames where ``world``
    (MediaPipe's landmarks) is missing or None keep ``learned`` at the median size."""
    if world is None or share >= 1.0:
        return learned
    size = np.sqrt(np.sum(world ** 2, axis=(1, 2)) / np.maximum(np.sum(learned ** 2, axis=(1, 2)), 1e-12))
    both = np.isfinite(size)
    if not both.any():
        return learned
    scale = np.where(both, size, np.median(size[both]))[:, None, None]
    return np.where(both[:, None, None], share * scale * learned + (1 - share) * world, scale * learned)


def predict_latest(weights: LifterWeights, keypoints2d: np.ndarray) -> np.ndarray:
    """The last frame's pelvis-relative joints ``(19, 3)`` from causal ``weights``.

    ``keypoints2d (F, 19, 3)`` are the frames up to it (as for :func:`frame_features`);
    only the last ``window + 1`` are used (one before the window gives its first frame a
    velocity), and fewer are padded by repeating the first.
    """
    features = frame_features(keypoints2d[-weights.window - 1:])
    features = features[1:] if len(features) > weights.window else features
    padded = np.concatenate([np.repeat(features[:1], weights.window - len(features), 0), features])
    return network(weights, padded)[-1]


class LiveLifter:
    """Causal lifting of a live stream's tracked frames, one at a time.

    Called with each :class:`~animacy.capture.tracking.FrameResult` in order, it returns
    the result with ``detector3d`` replaced by the causal network's pose of that frame
    (MediaPipe's axes: x right, y down, z along the ray), computed from the frames up to
    it and joined with the frame's own MediaPipe landmarks at ``share`` where it has them
    (:func:`blend_priors`; at MediaPipe's size then, normalised otherwise). Frames
    without a person come back unchanged and count as unseen frames of the window.
    """

    def __init__(self, weights: LifterWeights | None = None, share: float = LEARNED_SHARE):
        self.share = share
        self.weights = weights or load_weights(CAUSAL_WEIGHTS)
        if not self.weights.causal:
            raise ValueError("LiveLifter needs causal weights (bench/train_prior.py --causal)")
        self._recent: deque = deque(maxlen=self.weights.window + 1)

    def __call__(self, result):
        seen = result.detected and result.keypoints2d is not None
        self._recent.append(result.keypoints2d if seen else np.full((len(human.JOINTS), 3), np.nan))
        if not seen:
            return result
        # One window's products are small: OpenBLAS's other threads only spin on them
        # (bench/vmc.py --lifter learned: 66 → 37 process CPU ms a frame, same latency).
        with one_blas_thread():
            joints = predict_latest(self.weights, np.stack(self._recent))[None]
        world = None if result.detector3d is None else result.detector3d[None] - result.detector3d[None, :1]
        return replace(result, detector3d=blend_priors(joints, world, self.share)[0])


def save_weights(path: Path, weights: LifterWeights) -> None:
    """Write ``weights`` as an ``.npz`` of float32 arrays (``w0``, ``b0``, … plus ``dilations``, ``causal``)."""
    arrays = {f"{kind}{k}": a.astype(np.float32) for k, pair in enumerate(weights.layers) for kind, a in zip("wb", pair)}
    np.savez_compressed(path, dilations=np.array(weights.dilations), causal=np.array(weights.causal), **arrays)


@lru_cache(maxsize=4)
def load_weights(path: Path = WEIGHTS) -> LifterWeights:
    """The weights in ``path`` (default: the shipped ones)."""
    if not Path(path).exists():
        raise InputError(str(path), "no learned-lifter weights (rebuild them with bench/train_prior.py)")
    with np.load(path) as data:
        count = sum(1 for name in data.files if name.startswith("w"))
        layers = tuple((data[f"w{k}"], data[f"b{k}"]) for k in range(count))
        return LifterWeights(layers, tuple(int(d) for d in data["dilations"]), bool(data["causal"]))
