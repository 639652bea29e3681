"""The learned 2D → 3D lifter (issue 19): shipped weights, inference, use in lifting, training."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_capture_lift import camera_view, projected_track, ray_frame, walk_positions

from animacy.capture import learned_lifter
from animacy.capture.lift import blend_priors, lift_track
from animacy.errors import InputError
from animacy.eval.pose import pa_mpjpe

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def weights() -> learned_lifter.LifterWeights:
    return learned_lifter.load_weights()


def test_shipped_weights_load_small_with_their_licence(weights):
    assert weights.window == 27 and not weights.causal
    assert learned_lifter.load_weights(learned_lifter.CAUSAL_WEIGHTS).causal
    assert learned_lifter.WEIGHTS.stat().st_size + learned_lifter.CAUSAL_WEIGHTS.stat().st_size < 20e6
    assert weights.layers[0][0].shape[0] == 3 * learned_lifter.FEATURES
    assert weights.layers[-1][0].shape[1] == 19 * 3
    assert "CMU" in (learned_lifter.WEIGHTS.parent / "LEARNED_LIFTER.md").read_text()


def test_prediction_has_one_pelvis_relative_pose_per_frame_despite_gaps(weights):
    cam = camera_view(walk_positions(1.0), yaw_deg=30.0)
    kp = projected_track(cam, focal=600.0, fps=30.0).keypoints2d
    kp[5] = np.nan  # an undetected frame
    kp[8, 3] = np.nan  # a missing joint
    out = learned_lifter.predict(weights, kp)
    assert out.shape == (len(cam), 19, 3) and np.isfinite(out).all()
    assert np.abs(out[:, 0]).max() == 0.0
    # a single frame (shorter than the window) is padded, not refused
    assert learned_lifter.predict(weights, kp[:1]).shape == (1, 19, 3)


def test_features_do_not_depend_on_image_position_or_scale():
    cam = camera_view(walk_positions(0.5), yaw_deg=-20.0)
    kp = projected_track(cam, focal=600.0, fps=30.0).keypoints2d
    moved = kp.copy()
    moved[..., :2] = 2.5 * kp[..., :2] + [40.0, -75.0]
    np.testing.assert_allclose(learned_lifter.frame_features(moved), learned_lifter.frame_features(kp), atol=1e-5)


@pytest.mark.parametrize("yaw, ratio", [(0.0, 0.9), (60.0, 0.5), (110.0, 0.5)])
def test_a_lifted_procedural_walk_beats_a_flat_pose(weights, yaw, ratio):
    """A generated walk (not trained on) seen from the front, obliquely and from the side:
    the network's pose is nearer the truth (PA-MPJPE) than the 2D keypoints at one depth,
    by ``ratio``; least from the front, where the swinging legs' depth is ambiguous in 2D
    (shipped weights: 81 / 42 / 43 mm against 96 / 99 / 99 mm flat)."""
    cam = camera_view(walk_positions(1.0), yaw_deg=yaw)
    kp = projected_track(cam, focal=600.0, fps=30.0).keypoints2d
    truth = ray_frame(cam)
    flat = np.concatenate([kp[..., :2] - kp[:, :1, :2], np.zeros((len(kp), 19, 1))], -1)
    learned, flat_error = pa_mpjpe(learned_lifter.predict(weights, kp), truth), pa_mpjpe(flat, truth)
    assert learned < ratio * flat_error


def test_live_lifting_frame_by_frame_is_the_causal_network_on_the_whole_clip():
    """Each frame's live pose, from the frames up to it only, is what the causal network
    gives that frame on the whole clip (gaps included)."""
    from animacy.capture.tracking import FrameResult

    causal = learned_lifter.load_weights(learned_lifter.CAUSAL_WEIGHTS)
    cam = camera_view(walk_positions(1.5), yaw_deg=40.0)
    kp = projected_track(cam, focal=600.0, fps=30.0).keypoints2d
    kp[10] = np.nan
    kp[40, 5] = np.nan
    whole = learned_lifter.predict(causal, kp)
    live = learned_lifter.LiveLifter(causal)
    for k in range(len(kp)):
        detected = bool(np.isfinite(kp[k, :, 0]).any())
        result = live(FrameResult(index=k, time=k / 30.0, detected=detected, keypoints2d=kp[k] if detected else None))
        if detected:
            np.testing.assert_allclose(result.detector3d, whole[k], atol=1e-5)
        else:
            assert result.detector3d is None
    with pytest.raises(ValueError, match="causal"):
        learned_lifter.LiveLifter(learned_lifter.load_weights())


def test_blending_brings_the_network_to_mediapipe_size_also_where_mediapipe_is_missing():
    rng = np.random.default_rng(0)
    learned = rng.normal(size=(6, 19, 3))
    world = 2.0 * learned
    world[3] = np.nan
    np.testing.assert_allclose(blend_priors(learned, world, 0.5), 2.0 * learned)
    world[0, 1] += 1.0  # the shares weigh the two poses
    np.testing.assert_allclose(blend_priors(learned, world, 0.25)[0, 1], 2.0 * learned[0, 1] + 0.75, rtol=1e-2)
    assert blend_priors(learned, None, 0.5) is learned


def test_lifting_with_the_learned_prior_needs_no_detector3d():
    cam = camera_view(walk_positions(1.0), yaw_deg=45.0)
    track = projected_track(cam, focal=600.0, fps=30.0)
    track.detector3d = None
    learned, _ = lift_track(track, height=1.7, lifter="learned")
    flat, _ = lift_track(track, height=1.7)  # no prior at all
    assert pa_mpjpe(learned.joints3d, cam) < 0.7 * pa_mpjpe(flat.joints3d, cam)
    with pytest.raises(InputError, match="lifter"):
        lift_track(track, lifter="bogus")


def test_training_quick_run_writes_loadable_weights(tmp_path):
    out = tmp_path / "lifter.npz"
    run = subprocess.run([sys.executable, str(ROOT / "bench" / "train_prior.py"), "--quick", "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert "validation MPJPE" in run.stdout and "shipped vs trained" in run.stdout
    trained = learned_lifter.load_weights(out)
    assert trained.window == 27 and len(trained.layers) == len(learned_lifter.load_weights().layers)


def test_ceiling_quick_run_measures_distances_to_the_training_poses():
    from conftest import load_bench

    bench = load_bench("lifter_ceiling")
    rng = np.random.default_rng(0)
    poses, truth = rng.normal(size=(6, 19, 3)), rng.normal(size=(19, 3))
    assert bench.pa_errors(poses, truth) == pytest.approx([pa_mpjpe(p, truth) for p in poses], rel=1e-9)
    result = bench.main(["--quick", "--check", "10"])
    assert result["self"].max() < 1e-9  # a training frame is its own nearest pose
    assert result["check"]["agree"] == result["check"]["frames"] == 10
    row = result["rows"][0]
    assert len(row["nearest"]) == 60 and (row["nearest"] > 0).all()
    # the clip has the training takes' own proportions (one character, 1 % off): resizing to them moves little
    assert np.mean(row["resized"]) < np.mean(row["nearest"]) + 1.0
    assert np.isfinite(row["net MP 2D"]).all() and np.isfinite(row["net true 2D"]).all()
