"""2D pose tracking: heatmap candidates, loopy BP, sliding windows, gaps, real images."""
from __future__ import annotations

import numpy as np
import pytest

from animacy import human
from animacy.capture.detector import LIMB_LANDMARKS, heatmap_candidates
from animacy.capture.inference import (
    SYMMETRIC_EDGES, FrameObservation, InferenceParams, SlidingWindow, SequenceModel, infer_window,
    max_product_bp, relabel_swaps, smooth_trajectories)
from animacy.capture.landmarks import MP
from animacy.capture.tracking import fill_gaps, track_frames, track_image
from animacy.posetrack import PoseTrack


def _blob(h, w, x, y, peak, sigma=1.5):
    ys, xs = np.mgrid[0:h, 0:w]
    return peak * np.exp(-((xs - x) ** 2 + (ys - y) ** 2) / (2 * sigma ** 2))


def test_candidates_from_synthetic_heatmap():
    # Two blobs as logits: the stronger one first, both refined to sub-cell accuracy.
    logits = -8 + _blob(64, 64, 20.3, 30.7, 12.0) + _blob(64, 64, 45.6, 10.2, 9.0)
    pts, scores, valid = heatmap_candidates(logits[:, :, None], k=3)
    assert valid[0].tolist() == [True, True, False]
    assert np.allclose(pts[0, 0], [20.3, 30.7], atol=0.25)
    assert np.allclose(pts[0, 1], [45.6, 10.2], atol=0.25)
    assert scores[0, 0] > scores[0, 1] > 0.5
    # Anchors come first, in order, even where the heatmap is weak.
    pts, scores, valid = heatmap_candidates(logits[:, :, None], k=3, anchors=np.array([[[45.6, 10.2], [5.0, 5.0]]]))
    assert np.allclose(pts[0, 0], [45.6, 10.2], atol=0.25)
    assert scores[0, 1] < 0.01
    assert np.allclose(pts[0, 2], [20.3, 30.7], atol=0.25)


def _brute_force(unary, edges, pairwise):
    n, k = unary.shape
    best, best_e = None, np.inf
    for code in range(k ** n):
        x = np.array([(code // k ** i) % k for i in range(n)])
        e = unary[np.arange(n), x].sum() + sum(pairwise[m, x[a], x[b]] for m, (a, b) in enumerate(edges))
        if e < best_e:
            best, best_e = x, e
    return best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bp_finds_map_on_chain_and_loop(seed):
    rng = np.random.default_rng(seed)
    unary = rng.normal(size=(5, 3))
    chain = np.array([[0, 1], [1, 2], [2, 3], [3, 4]])
    pair = rng.normal(size=(4, 3, 3))
    labels, _ = max_product_bp(unary, chain, pair, iterations=20, damping=0.0)
    assert labels.tolist() == _brute_force(unary, chain, pair).tolist()  # exact on a tree
    # A 4-cycle with attractive (Potts) edges: LBP with damping reaches the MAP.
    loop = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    potts = np.repeat((1.0 - np.eye(3))[None] * 2.0, 4, axis=0)
    labels, _ = max_product_bp(unary[:4], loop, potts, iterations=50, damping=0.5)
    assert labels.tolist() == _brute_force(unary[:4], loop, potts).tolist()


def _person(t, swap=False, k=4):
    """A synthetic standing person (height ≈ 400 px) moving right slowly; candidates are
    the regressed point (0), the mirror point (1) and two far-off distractors."""
    lm = np.zeros((33, 2))
    layout = {"left_shoulder": (230, 150), "right_shoulder": (170, 150), "left_elbow": (250, 230),
              "right_elbow": (150, 230), "left_wrist": (260, 300), "right_wrist": (140, 300),
              "left_hip": (220, 300), "right_hip": (180, 300), "left_knee": (225, 400),
              "right_knee": (175, 400), "left_ankle": (228, 490), "right_ankle": (172, 490),
              "left_foot_index": (240, 505), "right_foot_index": (160, 505), "left_ear": (210, 100),
              "right_ear": (190, 100), "nose": (200, 105)}
    for name, xy in layout.items():
        lm[MP[name]] = xy
    lm[:, 0] += 2.0 * t
    truth = lm.copy()
    from animacy.capture.detector import MIRROR_LANDMARK
    if swap:  # the detector inverts the left/right labels of the legs
        legs = [MP[n] for n in ("left_knee", "right_knee", "left_ankle", "right_ankle",
                                "left_foot_index", "right_foot_index")]
        lm[legs] = truth[MIRROR_LANDMARK[legs]]
    n = len(LIMB_LANDMARKS)
    cand = np.zeros((n, k, 2))
    for i, m in enumerate(LIMB_LANDMARKS):
        cand[i, 0] = lm[m]
        cand[i, 1] = lm[MIRROR_LANDMARK[m]]
        cand[i, 2:] = lm[m] + np.array([[300.0, 0.0], [0.0, -300.0]])[: k - 2]
    scores = np.tile([0.8, 0.6, 0.3, 0.3][:k], (n, 1))
    obs = FrameObservation(time=t / 30.0, detected=True, landmarks=lm, visibility=np.full(33, 0.95),
                           world=np.zeros((33, 3)), candidates=cand, scores=scores,
                           valid=np.ones((n, k), bool), colours=np.full((n, k, 3), 120.0))
    return obs, truth


def test_inference_fixes_planted_left_right_swap():
    frames, truth = zip(*[_person(t, swap=t in (6, 7)) for t in range(14)])
    # Without the temporal prior nothing can tell a swapped frame from a true one.
    est = infer_window(list(frames), InferenceParams(smooth=0.0), SequenceModel())
    legs = [MP[n] for n in ("left_knee", "left_ankle", "right_knee", "right_ankle")]
    for t in range(14):
        assert np.allclose(est[t].landmarks[legs], truth[t][legs], atol=1e-6), t
    chosen = np.array([e.choice for e in est])
    assert (chosen[[6, 7]][:, [LIMB_LANDMARKS.index(m) for m in legs]] == 1).all()
    off = InferenceParams(smooth=0.0, w_temporal=0.0, swap_cost=1e9)  # no temporal terms at all
    est_off = infer_window(list(frames), off, SequenceModel())
    assert not np.allclose(est_off[6].landmarks[legs], truth[6][legs])


def test_relabel_fixes_swap_after_legs_cross():
    # Side view: the left foot swings past the planted right foot; after the crossing the
    # detector keeps "left" on the planted foot. Positions alone cannot tell, velocity can.
    t = np.arange(24)
    lms = np.zeros((24, 33, 2))
    lms[:, :, 1] = 300.0
    left_x, right_x = -200.0 + 30.0 * t, np.full(24, 190.0)  # swing at 7.5 % of the height per frame
    for name, dy in (("knee", -90), ("ankle", 0), ("foot_index", 15)):
        lms[:, MP["left_" + name]] = np.stack([left_x, 300.0 + dy + 0 * t], 1)
        lms[:, MP["right_" + name]] = np.stack([right_x, 300.0 + dy + 0 * t], 1)
    truth = lms.copy()
    after = t > 13
    for name in ("knee", "ankle", "foot_index"):
        a, b = MP["left_" + name], MP["right_" + name]
        lms[after, a], lms[after, b] = truth[after, b], truth[after, a]
    swap = relabel_swaps(lms, np.zeros(24, bool), height=400.0, params=InferenceParams())
    assert swap[:, 0].tolist() == after.tolist()  # legs relabelled exactly after the crossing
    assert not swap[:, 1].any()  # arms untouched
    fixed = after.copy()  # frames already emitted cannot change
    assert not relabel_swaps(lms, fixed, height=400.0, params=InferenceParams())[fixed, 0].any()


def test_overlap_edge_removes_double_counting():
    obs, truth = _person(0)
    # Both knees regressed onto the left knee; the right knee is a weaker heatmap maximum.
    lk, rk = LIMB_LANDMARKS.index(MP["left_knee"]), LIMB_LANDMARKS.index(MP["right_knee"])
    obs.landmarks[MP["right_knee"]] = truth[MP["left_knee"]]
    obs.candidates[rk, 0] = truth[MP["left_knee"]]
    obs.candidates[rk, 1] = truth[MP["left_knee"]]
    obs.candidates[rk, 2] = truth[MP["right_knee"]]
    obs.scores[rk] = [0.8, 0.8, 0.5, 0.3]
    assert (lk, rk) in SYMMETRIC_EDGES
    est = infer_window([obs], InferenceParams(smooth=0.0), SequenceModel())[0]
    assert np.allclose(est.landmarks[MP["right_knee"]], truth[MP["right_knee"]])
    est = infer_window([obs], InferenceParams(smooth=0.0, omega_overlap=0.0), SequenceModel())[0]
    assert np.allclose(est.landmarks[MP["right_knee"]], truth[MP["left_knee"]])


def test_sliding_window_matches_stream_and_bounds_latency():
    frames = [_person(t)[0] for t in range(30)]
    for f in frames:  # jitter so smoothing has work to do
        f.candidates[:, 0] += np.random.default_rng(int(f.time * 30)).normal(0, 2.0, (len(LIMB_LANDMARKS), 2))
    win = SlidingWindow(InferenceParams(), window=6, context=4, lookahead=1)
    out = []
    for i, f in enumerate(frames):
        out += win.push(f)
        assert len(out) == max(i, 0)  # each frame comes out exactly one frame later
    out += win.flush()
    assert [e.time for e in out] == [f.time for f in frames]
    truth = np.array([_person(t)[1] for t in range(30)])[:, LIMB_LANDMARKS]
    raw = np.array([f.candidates[:, 0] for f in frames])
    est = np.array([e.landmarks[LIMB_LANDMARKS] for e in out])
    acc = lambda x: np.abs(np.diff(x, 2, axis=0)).mean()  # noqa: E731
    assert acc(est) < 0.5 * acc(raw)
    assert np.abs(est - truth).mean() < np.abs(raw - truth).mean()


def test_smoothing_keeps_lines_and_clamps():
    y = np.stack([np.arange(10.0), 3 * np.arange(10.0)], axis=1)
    assert np.allclose(smooth_trajectories(y, np.ones(10), 50.0), y)
    noisy = y + np.array([0, 5] * 5)[:, None]
    w = np.ones(10)
    w[0] = 1e6
    out = smooth_trajectories(noisy, w, 50.0)
    assert abs(out[0, 0] - noisy[0, 0]) < 1e-3
    assert np.abs(np.diff(out, 2, axis=0)).max() < np.abs(np.diff(noisy, 2, axis=0)).max() / 5


def test_gap_interpolation_flags():
    f = 40
    track = PoseTrack.empty(fps=20.0, width=100, height=100, frames=f)
    track.detected[:] = True
    track.detected[10:14] = False  # 0.2 s: filled
    track.detected[20:35] = False  # 0.75 s: left empty
    base = np.tile(np.arange(len(human.JOINTS), dtype=float)[:, None], (1, 3))
    track.keypoints2d[:] = base + np.arange(f)[:, None, None]
    track.keypoints2d[~track.detected] = np.nan
    warnings = fill_gaps(track, max_gap=0.5)
    assert track.interpolated[10:14].all() and not track.interpolated[20:35].any()
    assert track.interpolated.sum() == 4
    assert np.allclose(track.keypoints2d[12, :, 0], base[:, 0] + 12)
    assert np.isnan(track.keypoints2d[25]).all()
    assert len(warnings) == 1 and "0.75 s" in warnings[0]


@pytest.fixture(scope="module")
def detector():
    from animacy.capture.detector import BlazePose

    return BlazePose()


def test_track_image_joints_inside_person(data_dir):
    track = track_image(data_dir / "images" / "COCO_val2014_000000000474.jpg")
    assert track.num_frames == 1 and track.detected[0]
    kp = track.keypoints2d[0]
    assert kp.shape == (19, 3) and np.isfinite(kp).all()
    # The boy fills most of the image height; the joints span a person-sized box.
    x0, y0 = kp[:, :2].min(0)
    x1, y1 = kp[:, :2].max(0)
    assert 0 <= x0 < x1 <= track.width and 0 <= y0 < y1 <= track.height
    assert (y1 - y0) > 0.4 * track.height
    # Head above the pelvis above the ankles (an upright person).
    j = human.JOINTS.index
    assert kp[j("head"), 1] < kp[j("pelvis"), 1] < kp[j("left_ankle"), 1]
    assert track.detector3d is not None and np.isfinite(track.detector3d[0]).all()


def test_noise_frames_are_undetected(detector):
    rng = np.random.default_rng(0)
    frames = [(i / 30.0, rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)) for i in range(3)]
    results = list(track_frames(frames, detector=detector))
    assert [r.detected for r in results] == [False, False, False]
    assert all(r.keypoints2d is None for r in results)


def _results(detected, fps=20.0, seed=0):
    from animacy.capture.tracking import FrameResult

    rng = np.random.default_rng(seed)
    j = len(human.JOINTS)
    return [FrameResult(i, i / fps, bool(d), rng.normal(size=(j, 3)) if d else None,
                        rng.normal(size=(j, 3)) if d else None) for i, d in enumerate(detected)]


def test_track_stream_sections_join_to_the_whole_track():
    from animacy.capture.tracking import TrackStream, track_from_results

    detected = np.ones(90, bool)
    detected[:3] = False  # first frames: left empty
    detected[10:14] = False  # 0.2 s: filled
    detected[20:40] = False  # 1.0 s: left empty
    detected[85:] = False  # last frames: left empty
    results = _results(detected)
    whole = track_from_results(results, 20.0, 64, 48)
    assert whole.interpolated.sum() == 4 and len(whole.meta["warnings"]) == 3
    for size in (1, 7, 256):
        stream = TrackStream(results, 20.0, 64, 48, section_frames=size)
        sections = list(stream)
        assert [s.num_frames for s in sections[:-1]] == [size] * (len(sections) - 1)
        joined = PoseTrack.concatenate(sections)
        for name in ("times", "detected", "interpolated", "keypoints2d", "detector3d"):
            np.testing.assert_array_equal(getattr(joined, name), getattr(whole, name))
        assert stream.warnings == whole.meta["warnings"]
        assert (stream.frames, stream.detected) == (90, int(detected.sum()))


def test_gap_filler_holds_frames_no_longer_than_the_longest_gap():
    from animacy.capture.tracking import GapFiller

    fps, max_gap = 20.0, 0.5
    filler = GapFiller(max_gap)
    kp = np.zeros((len(human.JOINTS), 3))
    empty = np.full_like(kp, np.nan)
    out = []
    held_most = 0
    for i in range(200):
        detected = i % 100 == 0  # one detection, then 99 frames (5 s) without
        out += filler.push(i / fps, detected, kp if detected else empty)
        held_most = max(held_most, i + 1 - len(out))
    out += filler.flush()
    assert len(out) == 200 and held_most == int(max_gap * fps) + 1
    assert [f[0] for f in out] == [i / fps for i in range(200)]
    assert len(filler.warnings) == 2  # the long gap, and the last frames


def test_detector_tiles_cover_the_frame_half_a_tile_apart():
    from animacy.capture.detector import _tile_starts

    assert _tile_starts(640, 320) == [0, 160, 320]
    assert _tile_starts(360, 320) == [0, 40]
    assert _tile_starts(240, 320) == [0]
    for length, side in ((3840, 1920), (1000, 333), (641, 320)):
        starts = _tile_starts(length, side)
        assert starts[0] == 0 and starts[-1] == length - side
        assert max(np.diff(starts)) <= side / 2 + 0.5
