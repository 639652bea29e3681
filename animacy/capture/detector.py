"""Per-frame person detection and landmark candidates from MediaPipe BlazePose *full*.

The two TFLite models bundled in the ``mediapipe`` 0.10.21 wheel run through
``ai_edge_litert`` (no download, no MediaPipe graph):

* ``pose_detection.tflite`` finds people (an SSD with 2254 anchors; each detection
  carries a hip-centre keypoint and a full-body scale keypoint);
* ``pose_landmark_full.tflite`` runs on a rotated square crop around one person and
  returns 39 regressed landmarks (``Identity``), a presence score (``Identity_1``),
  64×64 heatmap logits per landmark (``Identity_3``) and world landmarks (``Identity_4``).

The crop follows MediaPipe's own recipe (hip centre, twice the centre-to-scale-point
distance, ×1.25, rotated so the body's axis is upright), and the regressed landmarks are
refined from the heatmap as MediaPipe does (7×7 weighted mean). Where that
pass leaves a left/right pair in doubt (a hidden limb next to its mirror), the crop is
also seen mirrored (the *flip test*, :func:`mirrored_outputs`) and both passes are
averaged. On top of that, each limb landmark gets several *candidate* locations — the
regressed point, the regressed point of its mirror landmark, and the strongest other
local maxima of its heatmap — so that the multi-frame inference (:mod:`animacy.capture.inference`) can choose among
hypotheses instead of trusting one.

All image coordinates are pixels of the frame given (``x`` right, ``y`` down).
"""
from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from animacy.capture.landmarks import MP, NUM_LANDMARKS

#: Landmark indices that become inference variables with several candidates: the limbs.
LIMB_LANDMARKS: list[int] = [MP[n] for n in (
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_foot_index", "right_foot_index")]

#: Mirror (left↔right) landmark of each of the 33 BlazePose landmarks.
MIRROR_LANDMARK: np.ndarray = np.array([0, 4, 5, 6, 1, 2, 3, 8, 7, 10, 9, 12, 11, 14, 13, 16, 15, 18, 17,
                                        20, 19, 22, 21, 24, 23, 26, 25, 28, 27, 30, 29, 32, 31])

_LANDMARK_INPUT = 256
_DETECTOR_INPUT = 224
_HEATMAP = 64

#: Mirror of each of the 39 landmark-model outputs (the 6 auxiliary points are their own).
_MIRROR_OUTPUT: np.ndarray = np.concatenate([MIRROR_LANDMARK, np.arange(NUM_LANDMARKS, 39)])


def _model_path(name: str) -> str:
    import importlib.util

    # The package's folder without importing it: ``import mediapipe`` loads its drawing
    # utilities and matplotlib (about a second) for a file path.
    package = importlib.util.find_spec("mediapipe").submodule_search_locations[0]
    sub = {"pose_landmark_full.tflite": "pose_landmark", "pose_detection.tflite": "pose_detection"}[name]
    return os.path.join(package, "modules", sub, name)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -60, 60)))


@lru_cache(maxsize=1)
def _anchors() -> np.ndarray:
    """SSD anchor centres of the pose detector, ``(2254, 2)`` normalised (x, y).

    MediaPipe's ``SsdAnchorsCalculator`` options for the pose detector: strides
    8, 16, 32, 32, 32 over a 224² input, two anchors per cell (fixed size), with layers of
    equal stride merged.
    """
    strides = [8, 16, 32, 32, 32]
    out = []
    layer = 0
    while layer < len(strides):
        last = layer
        while last < len(strides) and strides[last] == strides[layer]:
            last += 1
        per_cell = 2 * (last - layer)
        n = int(np.ceil(_DETECTOR_INPUT / strides[layer]))
        ys, xs = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n, indexing="ij")
        cells = np.stack([xs.ravel(), ys.ravel()], axis=1)
        out.append(np.repeat(cells, per_cell, axis=0))
        layer = last
    return np.concatenate(out)


@dataclass(frozen=True)
class Roi:
    """A rotated square crop: centre ``(x, y)`` px, side ``size`` px, ``rotation`` radians
    (counter-clockwise image rotation that makes the body upright in the crop)."""

    x: float
    y: float
    size: float
    rotation: float

    def crop_to_image(self) -> np.ndarray:
        """``(2, 3)`` affine map from crop pixels (0..256) to image pixels."""
        s = self.size / _LANDMARK_INPUT
        c, n = np.cos(self.rotation), np.sin(self.rotation)
        # Crop axes in the image: rotated by ``rotation`` about the centre.
        a = np.array([[c * s, -n * s], [n * s, c * s]])
        t = np.array([self.x, self.y]) - a @ np.array([_LANDMARK_INPUT / 2, _LANDMARK_INPUT / 2])
        return np.hstack([a, t[:, None]])


def roi_from_alignment(center: np.ndarray, scale_point: np.ndarray, scale: float = 1.25) -> Roi:
    """MediaPipe's ``AlignmentPointsRectsCalculator`` + ``RectTransformationCalculator``.

    Parameters
    ----------
    center, scale_point : (2,) float
        Hip centre and full-body scale point, px.
    scale : float, default 1.25
        Enlargement of the square (MediaPipe's value for pose).
    """
    d = np.asarray(scale_point, float) - np.asarray(center, float)
    size = 2.0 * float(np.hypot(*d)) * scale
    # Target angle 90°: the vector centre → scale point should point up in the crop.
    rotation = np.pi / 2 - np.arctan2(-d[1], d[0])
    rotation = (rotation + np.pi) % (2 * np.pi) - np.pi
    return Roi(float(center[0]), float(center[1]), max(size, 1.0), float(rotation))


@dataclass
class Detection:
    """One person found by the pose detector (pixels of the frame)."""

    score: float
    box: np.ndarray  # (4,) x0, y0, x1, y1 of the face (BlazePose's detector box)
    keypoints: np.ndarray  # (4, 2) hip centre, full-body scale point, shoulder centre, upper-body scale point

    @property
    def roi(self) -> Roi:
        return roi_from_alignment(self.keypoints[0], self.keypoints[1])


@dataclass
class LandmarkResult:
    """The landmark model's output for one crop.

    Attributes
    ----------
    presence : float
        Probability that a person is in the crop.
    landmarks : (39, 2) float
        Regressed landmarks refined from the heatmap, image px (33..38 are auxiliary:
        33 hip centre, 34 scale point).
    visibility : (39,) float
        Per-landmark visibility probability.
    world : (33, 3) float
        World landmarks, metres, hip-centred, image axes turned upright (x right, y down)
        with z forward along the ray through the crop centre, not the optical axis.
    candidates : (L, K, 2) float
        Candidate image locations for each of the ``L = len(LIMB_LANDMARKS)`` limb
        landmarks; candidate 0 is the regressed point, 1 the regressed mirror point.
    candidate_scores : (L, K) float
        Heatmap probability of each candidate (0 for missing candidates).
    candidate_valid : (L, K) bool
    candidate_colours : (L, K, 3) float
        Mean RGB of a small patch (7×7 crop pixels, about 2.5 % of the crop) at each
        candidate: the appearance cue of the symmetric-limb edges.
    roi : Roi
    flipped : bool
        Whether the mirrored crop was averaged in (see ``BlazePose(flip_test=...)``).
    """

    presence: float
    landmarks: np.ndarray
    visibility: np.ndarray
    world: np.ndarray
    candidates: np.ndarray
    candidate_scores: np.ndarray
    candidate_valid: np.ndarray
    candidate_colours: np.ndarray
    roi: Roi
    flipped: bool = False

    def person_box(self) -> np.ndarray:
        """``(x0, y0, x1, y1)`` px around the 33 body landmarks."""
        pts = self.landmarks[:NUM_LANDMARKS]
        return np.concatenate([pts.min(0), pts.max(0)])


def heatmap_candidates(heatmaps: np.ndarray, k: int = 5, anchors: np.ndarray | None = None,
                       search: np.ndarray | None = None, refine_kernel: int = 7, min_separation: float = 2.0,
                       min_logit: float = -4.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Top-``k`` candidate locations per heatmap channel.

    Each location is refined to sub-cell precision by the probability-weighted mean of the
    ``refine_kernel``² window around it (MediaPipe's heatmap refinement).

    Parameters
    ----------
    heatmaps : (H, W, C) float
        Logits, one channel per landmark.
    k : int, default 5
        Candidates per channel.
    anchors : (C, A, 2) float, optional
        Locations (heatmap cells, x y) that come first, in order (e.g. the regressed point
        and its mirror), refined like the maxima.
    search : (C,) bool, optional
        Channels in which to look for local maxima after the anchors (default: all);
        the others only get their refined anchors.
    refine_kernel : int, default 7
        Side of the refinement window, cells.
    min_separation : float, default 2.0
        Local maxima closer than this (cells) to an already chosen candidate are skipped,
        so that the candidates are distinct hypotheses.
    min_logit : float, default -4.0
        Local maxima below this logit (probability ≈ 0.018) are ignored.

    Returns
    -------
    points : (C, k, 2) float
        Locations in heatmap cells (x, y; cell ``i`` is at coordinate ``i``).
    scores : (C, k) float
        Probability (sigmoid of the logit) of the cell under each location; 0 where missing.
    valid : (C, k) bool
    """
    h, w, c = heatmaps.shape
    heatmaps = np.asarray(heatmaps, np.float32)
    prob = _sigmoid(heatmaps)
    # Cell index as the coordinate (MediaPipe's convention, which the model was trained
    # with: on rendered truth it is ~20 % more accurate than cell centres).
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    # Window sums (zero outside the map) of p, p·x, p·y in one box filter.
    stacked = np.concatenate([prob, prob * xs[:, :, None], prob * ys[:, :, None]], axis=2)
    sums = cv2.boxFilter(stacked, -1, (refine_kernel, refine_kernel), normalize=False,
                         borderType=cv2.BORDER_CONSTANT).reshape(h, w, 3, c)

    def refine(pts: np.ndarray, ch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cx = np.clip(np.floor(pts[:, 0]), 0, w - 1).astype(int)
        cy = np.clip(np.floor(pts[:, 1]), 0, h - 1).astype(int)
        mass, mx, my = sums[cy, cx, 0, ch], sums[cy, cx, 1, ch], sums[cy, cx, 2, ch]
        ok = mass > 1e-9
        out = np.where(ok[:, None], np.stack([mx, my], 1) / np.where(ok, mass, 1.0)[:, None], pts)
        return out, prob[cy, cx, ch]

    points = np.zeros((c, k, 2))
    scores = np.zeros((c, k))
    valid = np.zeros((c, k), bool)
    n_anchor = 0 if anchors is None else min(anchors.shape[1], k)
    if n_anchor:
        a = np.asarray(anchors[:, :n_anchor], float).reshape(-1, 2)
        pts, sc = refine(a, np.repeat(np.arange(c), n_anchor))
        points[:, :n_anchor] = pts.reshape(c, n_anchor, 2)
        scores[:, :n_anchor] = sc.reshape(c, n_anchor)
        valid[:, :n_anchor] = True
    if n_anchor >= k:
        return points, scores, valid
    channels = np.arange(c) if search is None else np.nonzero(search)[0]
    local_max = cv2.dilate(heatmaps, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                           borderValue=-1e30).reshape(h, w, c)
    peak_y, peak_x, peak_c = np.nonzero((heatmaps == local_max) & (heatmaps >= min_logit))
    order = np.lexsort((-heatmaps[peak_y, peak_x, peak_c], peak_c))  # by channel, strongest first
    peak_y, peak_x, peak_c = peak_y[order], peak_x[order], peak_c[order]
    first = np.searchsorted(peak_c, channels)
    last = np.searchsorted(peak_c, channels, side="right")
    for ch, i0, i1 in zip(channels, first, last):
        n = n_anchor
        for i in range(i0, i1):
            if n >= k:
                break
            pt = np.array([peak_x[i], peak_y[i]], float)
            if n and np.min(np.hypot(*(points[ch, :n] - pt).T)) < min_separation:
                continue
            ref, sc = refine(pt[None], np.array([ch]))
            points[ch, n], scores[ch, n], valid[ch, n] = ref[0], sc[0], True
            n += 1
    return points, scores, valid


@contextlib.contextmanager
def _native_stderr_silenced():
    """Send file descriptor 2 to /dev/null for the block (C++ libraries bypass ``sys.stderr``)."""
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


class BlazePose:
    """The two bundled BlazePose models, run through ``ai_edge_litert``.

    Parameters
    ----------
    num_threads : int, default 2
        CPU threads of each interpreter.
    num_candidates : int, default 5
        Candidates per limb landmark (see :func:`heatmap_candidates`).
    detection_threshold : float, default 0.5
        Minimum detector score.
    nms_iou : float, default 0.3
        Boxes overlapping more than this are merged (MediaPipe's weighted NMS).
    tiled : bool, default True
        When the whole frame shows nobody, search it again in overlapping tiles one
        octave finer (see :meth:`detect`).
    flip_test : {"doubtful", "always", "never"}, default "doubtful"
        Also run the landmark model on the mirrored crop and average both passes
        (:func:`mirrored_outputs`, :func:`average_passes`): always, never, or only where
        the first pass leaves a symmetric pair in doubt (:func:`sides_in_doubt`). The
        model's left/right labels are not mirror-symmetric: where one arm or leg hides
        the other (profile, back views) the two passes disagree, and their average is
        nearer the truth. Each mirrored pass costs one more landmark-model run.
    doubt_visibility, doubt_distance : float, default 0.5, 0.1
        The thresholds of :func:`sides_in_doubt`.
    """

    def __init__(self, num_threads: int = 2, num_candidates: int = 5, detection_threshold: float = 0.5,
                 nms_iou: float = 0.3, tiled: bool = True, flip_test: str = "doubtful",
                 doubt_visibility: float = 0.5, doubt_distance: float = 0.1):
        from ai_edge_litert.interpreter import Interpreter

        self.num_candidates = num_candidates
        if flip_test not in ("doubtful", "always", "never"):
            raise ValueError(f"flip_test must be 'doubtful', 'always' or 'never', not {flip_test!r}")
        self.flip_test = flip_test
        self.doubt_visibility, self.doubt_distance = doubt_visibility, doubt_distance
        self.detection_threshold = detection_threshold
        self.nms_iou = nms_iou
        self.tiled = tiled
        with _native_stderr_silenced():  # LiteRT prints an INFO line about its XNNPACK delegate
            self._det = Interpreter(_model_path("pose_detection.tflite"), num_threads=num_threads)
            self._det.allocate_tensors()
            self._lm = Interpreter(_model_path("pose_landmark_full.tflite"), num_threads=num_threads)
            self._lm.allocate_tensors()
        self._det_in = self._det.get_input_details()[0]["index"]
        outs = {d["name"]: d["index"] for d in self._det.get_output_details()}
        self._det_boxes, self._det_scores = outs["Identity"], outs["Identity_1"]
        self._lm_in = self._lm.get_input_details()[0]["index"]
        outs = {d["name"]: d["index"] for d in self._lm.get_output_details()}
        self._lm_out = (outs["Identity"], outs["Identity_1"], outs["Identity_3"], outs["Identity_4"])

    # ------------------------------------------------------------------ detector
    def detect(self, rgb: np.ndarray) -> list[Detection]:
        """All people in ``rgb`` ``(H, W, 3) uint8``, best score first.

        The detector sees the frame letterboxed to 224², where a person far from the
        camera, or one of several side by side in a wide frame, is only a few dozen
        pixels tall and goes unseen (five people 6 m away in a 640×360 frame: none found,
        best score 0.11, while a 320×360 crop around the middle one scores 0.97). So when the
        whole frame gives nobody and ``tiled`` is set, the frame is searched again in
        overlapping square tiles of half its long side (at most its short side; half a
        tile apart), each seen at twice the scale, and the detections of all tiles go
        through one weighted NMS.
        """
        scores, boxes, kps = self._raw_detections(rgb)
        if not len(scores) and self.tiled:
            h, w = rgb.shape[:2]
            side = min(h, w, max(h, w) // 2)
            found = []
            for y0 in _tile_starts(h, side):
                for x0 in _tile_starts(w, side):
                    s, b, k = self._raw_detections(rgb[y0:y0 + side, x0:x0 + side])
                    found.append((s, b + [x0, y0, x0, y0], k + [x0, y0]))
            scores, boxes, kps = (np.concatenate(parts) for parts in zip(*found))
        return _weighted_nms(scores, boxes, kps, self.nms_iou) if len(scores) else []

    def _raw_detections(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Detector outputs above the threshold, before NMS: scores ``(N,)``, face boxes
        ``(N, 4)`` and keypoints ``(N, 4, 2)`` in pixels of ``rgb``."""
        h, w = rgb.shape[:2]
        side = max(h, w)
        # Letterbox to a square (as MediaPipe), then resize to 224².
        scale = _DETECTOR_INPUT / side
        nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
        small = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_AREA)
        canvas = np.zeros((_DETECTOR_INPUT, _DETECTOR_INPUT, 3), np.float32)
        ox, oy = (_DETECTOR_INPUT - nw) // 2, (_DETECTOR_INPUT - nh) // 2
        canvas[oy:oy + nh, ox:ox + nw] = small.astype(np.float32) / 127.5 - 1.0
        self._det.set_tensor(self._det_in, canvas[None])
        self._det.invoke()
        raw = self._det.get_tensor(self._det_boxes)[0]
        score = _sigmoid(np.clip(self._det.get_tensor(self._det_scores)[0, :, 0], -100, 100))
        keep = np.nonzero(score >= self.detection_threshold)[0]
        anchors = _anchors()[keep] * _DETECTOR_INPUT
        raw = raw[keep]
        centres = raw[:, 0:2] + anchors
        sizes = raw[:, 2:4]
        boxes = np.hstack([centres - sizes / 2, centres + sizes / 2])
        kps = raw[:, 4:12].reshape(-1, 4, 2) + anchors[:, None, :]

        def to_image(p: np.ndarray) -> np.ndarray:
            q = p.copy()
            q[..., 0] = (q[..., 0] - ox) / scale
            q[..., 1] = (q[..., 1] - oy) / scale
            return q

        boxes = to_image(boxes.reshape(-1, 2, 2)).reshape(-1, 4)
        kps = to_image(kps)
        return score[keep], boxes, kps

    # ------------------------------------------------------------------ landmarks
    def landmarks(self, rgb: np.ndarray, roi: Roi) -> LandmarkResult:
        """Run the landmark model on the crop ``roi`` of ``rgb`` and build candidates."""
        to_img = roi.crop_to_image()
        to_crop = cv2.invertAffineTransform(to_img)
        crop = cv2.warpAffine(rgb, to_crop, (_LANDMARK_INPUT, _LANDMARK_INPUT), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REPLICATE)
        # MediaPipe's heatmap refinement of the regressed landmarks (kernel 7, min conf 0.5)
        # is candidate 0; the regressed mirror landmark is candidate 1, heatmap maxima follow.
        # Only the landmarks the schema joints are made of are refined (the rest of the
        # hands and face do not reach the output), which halves the heatmap work.
        limbs = np.array(LIMB_LANDMARKS)
        used = np.concatenate([limbs, [MP["left_ear"], MP["right_ear"]]])
        reg, presence, heat, world = self._landmark_model(crop)
        heat = heat[:, :, used]
        flipped = self.flip_test == "always" or (self.flip_test == "doubtful" and sides_in_doubt(
            reg[:NUM_LANDMARKS, :2], _sigmoid(reg[:NUM_LANDMARKS, 3]), self.doubt_visibility, self.doubt_distance))
        if flipped:
            m_reg, m_presence, m_heat, m_world = mirrored_outputs(
                *self._landmark_model(np.ascontiguousarray(crop[:, ::-1])))
            reg, presence, heat, world = average_passes((reg, presence, heat, world),
                                                        (m_reg, m_presence, m_heat[:, :, used], m_world))
        if not 0.0 <= presence <= 1.0:
            presence = float(_sigmoid(presence))
        cell = _LANDMARK_INPUT / _HEATMAP
        reg_cells = reg[:, :2] / cell
        search = np.arange(len(used)) < len(limbs)
        pts, sc, ok = heatmap_candidates(heat, k=self.num_candidates, search=search,
                                         anchors=np.stack([reg_cells[used], reg_cells[MIRROR_LANDMARK[used]]], axis=1))
        refined = reg_cells.copy()
        refine = sc[:, 0] >= 0.5
        refined[used[refine]] = pts[refine, 0]
        cand, cscore, cvalid = pts[search], sc[search], ok[search]
        blurred = cv2.blur(crop, (7, 7)).astype(np.float64)
        ij = np.clip(np.floor(cand * cell).astype(int), 0, _LANDMARK_INPUT - 1)
        colours = blurred[ij[..., 1], ij[..., 0]]
        lm_img = _apply_affine(to_img, refined * cell)
        cand_img = _apply_affine(to_img, cand.reshape(-1, 2) * cell).reshape(cand.shape)
        # World landmarks live in the upright crop frame; undo the crop rotation about z.
        c, n = np.cos(roi.rotation), np.sin(roi.rotation)
        rz = np.array([[c, -n, 0], [n, c, 0], [0, 0, 1]])
        world = world @ rz.T
        return LandmarkResult(presence=presence, landmarks=lm_img, visibility=_sigmoid(reg[:, 3]), world=world,
                              candidates=cand_img, candidate_scores=cscore, candidate_valid=cvalid,
                              candidate_colours=colours, roi=roi, flipped=flipped)

    def _landmark_model(self, crop: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        """Raw outputs of the landmark model on a ``(256, 256, 3) uint8`` crop: regressed
        ``(39, 5)`` (crop px x, y, z, visibility and presence logits), presence, heatmap
        logits ``(64, 64, 39)``, world landmarks ``(33, 3)`` (upright crop axes)."""
        self._lm.set_tensor(self._lm_in, (crop.astype(np.float32) / 255.0)[None])
        self._lm.invoke()
        # get_tensor returns copies, which the next invocation does not overwrite.
        reg = self._lm.get_tensor(self._lm_out[0])[0].reshape(39, 5)
        presence = float(self._lm.get_tensor(self._lm_out[1])[0, 0])
        heat = self._lm.get_tensor(self._lm_out[2])[0]
        world = self._lm.get_tensor(self._lm_out[3])[0].reshape(39, 3)[:NUM_LANDMARKS]
        return reg, presence, heat, world


def _tile_starts(length: int, side: int) -> list[int]:
    """Starts of tiles of ``side`` px covering ``length`` px, about half a tile apart."""
    if side >= length:
        return [0]
    count = int(np.ceil((length - side) / (side / 2))) + 1
    return [int(v) for v in np.linspace(0, length - side, count).round()]


#: Symmetric limb-end pairs (left, right landmark) checked by :func:`sides_in_doubt`.
_DOUBT_PAIRS: np.ndarray = np.array([[MP["left_" + n], MP["right_" + n]] for n in ("elbow", "wrist", "knee", "ankle")])


def sides_in_doubt(landmarks: np.ndarray, visibility: np.ndarray, visibility_below: float = 0.5,
                   distance_below: float = 0.1) -> bool:
    """Whether the left/right labels of a limb are in doubt: one of a symmetric pair of
    limb ends (elbows, wrists, knees, ankles) is hidden (visibility below
    ``visibility_below``) and the two lie within ``distance_below`` of the person's height
    of each other, so the model may have put both on the visible limb.

    Parameters
    ----------
    landmarks : (33, 2) float
        Any pixel frame.
    visibility : (33,) float
    visibility_below, distance_below : float, default 0.5, 0.1
    """
    height = max(float(np.ptp(landmarks[:, 1])), 1e-9)
    hidden = visibility[_DOUBT_PAIRS].min(axis=1) < visibility_below
    near = np.linalg.norm(landmarks[_DOUBT_PAIRS[:, 0]] - landmarks[_DOUBT_PAIRS[:, 1]], axis=1) < distance_below * height
    return bool((hidden & near).any())


def mirrored_outputs(reg: np.ndarray, presence: float, heat: np.ndarray, world: np.ndarray
                     ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Landmark-model outputs on a horizontally mirrored crop, mapped back onto the crop.

    The model labels a mirrored person's left limbs as right ones, so the channels are
    exchanged left↔right; x coordinates are reflected (crop pixel edges: ``x → 256 − x``;
    world ``x → −x``), and the heatmap columns are reversed and shifted by one cell,
    because a cell's coordinate is its index (cell ``j`` of the mirrored map lies at
    crop x ``256 − 4j``, i.e. at index ``64 − j`` of the reversed map).

    Parameters
    ----------
    reg : (39, 5) float
    presence : float
    heat : (64, 64, 39) float
        All 39 channels (they are reordered left↔right).
    world : (33, 3) float

    Returns
    -------
    The same four, in the unmirrored crop's frame.
    """
    reg = reg[_MIRROR_OUTPUT].copy()
    reg[:, 0] = _LANDMARK_INPUT - reg[:, 0]
    flipped = heat[:, ::-1][:, :, _MIRROR_OUTPUT]
    shifted = np.empty_like(flipped)
    shifted[:, 1:], shifted[:, 0] = flipped[:, :-1], flipped[:, 0]
    world = world[MIRROR_LANDMARK].copy()
    world[:, 0] = -world[:, 0]
    return reg, presence, shifted, world


def _logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-7, 1 - 1e-7)
    return np.log(p) - np.log1p(-p)


def average_passes(a: tuple, b: tuple) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Average two passes ``(reg (39, 5), presence, heat (64, 64, C), world (33, 3))`` of the
    landmark model (the flip test; the same C heatmap channels in both): coordinates are averaged, and heatmaps, visibility and presence as
    probabilities (so that a maximum only one pass sees stays a candidate, at half its
    probability, rather than being washed out in logit space)."""
    reg = a[0].copy()
    reg[:, :3] = 0.5 * (a[0][:, :3] + b[0][:, :3])
    reg[:, 3:] = _logit(0.5 * (_sigmoid(a[0][:, 3:]) + _sigmoid(b[0][:, 3:])))
    # The presence output is a probability or a logit depending on the model build.
    presence = 0.5 * sum(p if 0.0 <= p <= 1.0 else float(_sigmoid(p)) for p in (a[1], b[1]))
    heat = _logit(0.5 * (_sigmoid(a[2]) + _sigmoid(b[2])))
    return reg, presence, heat, 0.5 * (a[3] + b[3])


def _apply_affine(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ m[:, :2].T + m[:, 2]


def _iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    x0 = np.maximum(box[0], boxes[:, 0])
    y0 = np.maximum(box[1], boxes[:, 1])
    x1 = np.minimum(box[2], boxes[:, 2])
    y1 = np.minimum(box[3], boxes[:, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda b: np.clip(b[..., 2] - b[..., 0], 0, None) * np.clip(b[..., 3] - b[..., 1], 0, None)  # noqa: E731
    return inter / np.maximum(area(box) + area(boxes) - inter, 1e-9)


def _weighted_nms(scores: np.ndarray, boxes: np.ndarray, kps: np.ndarray, iou: float) -> list[Detection]:
    """MediaPipe's weighted non-maximum suppression: overlapping detections are averaged,
    weighted by score."""
    order = list(np.argsort(-scores))
    out = []
    while order:
        best = order[0]
        overlaps = _iou(boxes[best], boxes[order])
        group = [order[i] for i in range(len(order)) if overlaps[i] > iou]
        wts = scores[group][:, None]
        box = (boxes[group] * wts).sum(0) / wts.sum()
        kp = (kps[group] * wts[:, :, None]).sum(0) / wts.sum()
        out.append(Detection(float(scores[best]), box, kp))
        order = [o for o in order if o not in group]
    return out
