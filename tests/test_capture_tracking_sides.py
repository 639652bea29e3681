"""Left/right labels: the flip test of the landmark model, the torso term of the relabelling,
and a rendered view from behind tracked without swaps."""
from __future__ import annotations

import numpy as np
import pytest

from animacy import human
from animacy.capture.detector import BlazePose, average_passes, mirrored_outputs, sides_in_doubt
from animacy.capture.inference import InferenceParams, binary_chain_map, relabel_swaps
from animacy.capture.landmarks import MP
from animacy.eval.pose import swap_rate


def test_mirrored_outputs_undo_the_mirror():
    # What the model would output on the mirrored crop of a person whose left wrist is at
    # crop (100, 50) px = heatmap cell (25, 12.5): there it is a *right* wrist at x = 156.
    lw, rw = MP["left_wrist"], MP["right_wrist"]
    reg = np.zeros((39, 5))
    reg[rw, :3] = [156.0, 50.0, -0.2]
    reg[rw, 3] = 2.0
    heat = np.full((64, 64, 39), -8.0)
    heat[12, 64 - 25, rw] = 5.0  # cell j of the mirrored map lies at crop x = 256 − 4j
    world = np.zeros((33, 3))
    world[rw] = [0.3, -0.1, 0.05]
    reg_m, _, heat_m, world_m = mirrored_outputs(reg, 0.9, heat, world)
    assert np.allclose(reg_m[lw, :3], [100.0, 50.0, -0.2]) and reg_m[lw, 3] == 2.0
    assert np.unravel_index(np.argmax(heat_m[:, :, lw]), (64, 64)) == (12, 25)
    assert heat_m[:, :, rw].max() == -8.0
    assert np.allclose(world_m[lw], [-0.3, -0.1, 0.05])
    # Averaging keeps a maximum only one pass has (at half its probability).
    reg_a, presence, heat_a, _ = average_passes((reg, 0.9, heat, world), (reg_m, 0.7, heat_m, world_m))
    assert presence == pytest.approx(0.8)
    sigmoid = lambda x: 1 / (1 + np.exp(-x))  # noqa: E731
    assert sigmoid(heat_a[12, 25, lw]) == pytest.approx(0.5 * (sigmoid(5.0) + sigmoid(-8.0)), rel=1e-6)
    assert np.allclose(reg_a[lw, :2], [50.0, 25.0])


def test_sides_in_doubt_needs_a_hidden_limb_near_its_mirror():
    lm = np.zeros((33, 2))
    lm[:, 1] = np.linspace(0, 400, 33)  # 400 px tall
    vis = np.ones(33)
    lm[MP["left_wrist"]], lm[MP["right_wrist"]] = (100, 200), (180, 200)
    assert not sides_in_doubt(lm, vis)
    vis[MP["left_wrist"]] = 0.1  # hidden, but 80 px (0.2 of the height) from the other
    assert not sides_in_doubt(lm, vis)
    lm[MP["left_wrist"]] = (170, 205)  # hidden and on top of the right wrist
    assert sides_in_doubt(lm, vis)


def _front_view_collapse(t_count=16, glitch=8):
    """A person seen from the front (hips 40 px apart on a 400 px person) whose knees,
    ankles and feet move towards each other until the detector collapses both legs onto
    one in frame ``glitch``, and apart again afterwards, as labelled."""
    t = np.arange(t_count, dtype=float)
    lms = np.zeros((t_count, 33, 2))
    lms[:, :, 1] = 300.0
    lms[:, MP["left_hip"], 0], lms[:, MP["right_hip"], 0] = 220.0, 180.0
    offset = 6.0 * np.abs(t - glitch)  # px from the midline: 1.5 % of the height a frame
    for name, dy in (("knee", 100), ("ankle", 190), ("foot_index", 205)):
        lms[:, MP["left_" + name]] = np.stack([200.0 + offset, 300.0 + dy + 0 * t], 1)
        lms[:, MP["right_" + name]] = np.stack([200.0 - offset, 300.0 + dy + 0 * t], 1)
    return lms


def test_relabel_keeps_legs_with_a_wide_torso():
    lms = _front_view_collapse()
    # Seen as a side view (no torso term), the legs would "pass through" each other and
    # their labels be exchanged for the rest of the run ...
    side = relabel_swaps(lms, np.zeros(len(lms), bool), 400.0, InferenceParams(profile_width=1e9))
    assert side[9:, 0].all()
    # ... but the hips are seen at their full width: the legs keep their sides.
    front = relabel_swaps(lms, np.zeros(len(lms), bool), 400.0, InferenceParams())
    assert not front.any()
    # In profile (hips on top of each other) the exchange is allowed again.
    lms[:, MP["left_hip"], 0] = lms[:, MP["right_hip"], 0] = 200.0
    assert relabel_swaps(lms, np.zeros(len(lms), bool), 400.0, InferenceParams())[9:, 0].all()


def test_binary_chain_map_is_exact():
    rng = np.random.default_rng(0)
    t_count = 7
    unary = rng.uniform(0, 3, (t_count, 2))
    triples = [(j, rng.uniform(0, 5, (t_count, 2, 2, 2))) for j in (1, 2)]

    def energy(s):
        e = unary[np.arange(t_count), s].sum() + 2.5 * np.abs(np.diff(np.concatenate([[0], s]))).sum()
        return e + sum(c[t, s[t - 2 * j], s[t - j], s[t]] for j, c in triples for t in range(2 * j, t_count))

    every = [np.array([(k >> i) & 1 for i in range(t_count)]) for k in range(1 << t_count)]
    best = min(every, key=energy)
    assert binary_chain_map(unary, triples, 2.5).tolist() == best.tolist()


def _collapsed_crossing(collapse: int, speed: float = 20.0):
    """Side view: the left foot swings (``speed`` px/frame) past the planted right foot of a
    400 px person; at the crossing the detector puts both feet on the planted one for
    ``collapse`` frames, then keeps "left" on the planted foot. Returns the landmarks and
    the frames whose labels are wrong."""
    t = np.arange(24)
    lms = np.zeros((24, 33, 2))
    lms[:, :, 1] = 300.0
    left_x, right_x = 190.0 + speed * (t - 13), np.full(24, 190.0)
    for name, dy in (("knee", -90), ("ankle", 0), ("foot_index", 15)):
        lms[:, MP["left_" + name]] = np.stack([left_x, 300.0 + dy + 0 * t], 1)
        lms[:, MP["right_" + name]] = np.stack([right_x, 300.0 + dy + 0 * t], 1)
    truth = lms.copy()
    wrong = t >= 13 + collapse
    for name in ("knee", "ankle", "foot_index"):
        a, b = MP["left_" + name], MP["right_" + name]
        lms[13:13 + collapse, a] = truth[13:13 + collapse, b]
        lms[wrong, a], lms[wrong, b] = truth[wrong, b], truth[wrong, a]
    return lms, wrong


def test_relabel_sees_through_a_collapsed_crossing():
    # Where both feet sit on one spot for two frames, "the feet pass" and "the feet bounce"
    # have alike accelerations frame to frame: stride 1 alone keeps the detector's wrong
    # labels, the longer strides see the swing foot's velocity across the collapse.
    lms, wrong = _collapsed_crossing(2)
    only_stride_1 = relabel_swaps(lms, np.zeros(24, bool), 400.0, InferenceParams(acceleration_strides=(1,)))
    assert not only_stride_1[:, 0].any()
    assert relabel_swaps(lms, np.zeros(24, bool), 400.0, InferenceParams())[:, 0].tolist() == wrong.tolist()
    # A three-frame collapse needs stride 3.
    lms, wrong = _collapsed_crossing(3)
    assert not relabel_swaps(lms, np.zeros(24, bool), 400.0, InferenceParams(acceleration_strides=(1, 2)))[:, 0].any()
    swap = relabel_swaps(lms, np.zeros(24, bool), 400.0, InferenceParams())
    assert swap[:, 0].tolist() == wrong.tolist() and not swap[:, 1].any()


@pytest.fixture(scope="module")
def turning_from_behind():
    """A person filmed from behind turning round on the spot (3 s, 640×480): in the
    middle of the turn the far arm is hidden behind the body."""
    from animacy.synth.clip import render_clip
    from animacy.synth.motions import generate_motion
    from animacy.synth.scene import CameraSpec

    motion = generate_motion("turn", seconds=3.0, fps=30.0, seed=1)
    clip = render_clip(motion, None, seed=1, camera=CameraSpec(azimuth=180.0, elevation=5.0), keep_frames=True)
    return clip


def _track(clip):
    from animacy.capture.tracking import track_frames, track_from_results

    frames = [(i / 30.0, rgb) for i, rgb in enumerate(clip.frames)]
    results = track_frames(frames, fps=30.0, detector=BlazePose())
    track = track_from_results(results, 30.0, 640, 480)
    return np.where(track.detected[:, None, None], track.keypoints2d, np.nan)


def test_back_view_turn_tracked_without_swaps(turning_from_behind):
    truth = turning_from_behind.truth.keypoints2d
    kp = _track(turning_from_behind)
    assert np.isfinite(kp).all()
    assert swap_rate(kp, truth, human.JOINTS) == 0.0
    err = np.linalg.norm(kp[..., :2] - truth[..., :2], axis=-1)
    assert err.mean() < 7.0  # px on a ~330 px person


def test_flip_test_passes_agree_on_a_rendered_frame():
    from animacy.capture.landmarks import schema_from_mediapipe
    from animacy.synth.clip import render_clip
    from animacy.synth.motions import generate_motion
    from animacy.synth.scene import CameraSpec

    clip = render_clip(generate_motion("wave", seconds=1.0, fps=30.0, seed=2), None, seed=2,
                       camera=CameraSpec(azimuth=0.0, elevation=5.0), keep_frames=True, frames=(20, 21))
    rgb, truth = clip.frames[0], clip.truth.keypoints2d[0, :, :2]
    roi = BlazePose(flip_test="never").detect(rgb)[0].roi
    single = BlazePose(flip_test="never").landmarks(rgb, roi)
    both = BlazePose(flip_test="always").landmarks(rgb, roi)
    assert both.flipped and not single.flipped

    def error(res):
        joints, _ = schema_from_mediapipe(res.landmarks[:33], res.visibility[:33])
        return np.linalg.norm(joints - truth, axis=1).mean()

    # Mapped back with the sides exchanged, the mirrored pass lands on the same person:
    # averaging it in does not move the joints away from the truth (with the sides left
    # unexchanged the error here would be 3× as large).
    assert error(both) < 1.1 * error(single)
    with pytest.raises(ValueError):
        BlazePose(flip_test="sometimes")


def test_circle_walk_of_the_demo_tracked_without_swaps(tmp_path):
    # The demo's performer (animacy.pipeline.demo_video: walk on a circle, three-quarter
    # camera, ~120 px tall), 6 s, through the H.264 video as the pipeline sees it. In the
    # side/back part the detector collapses both feet onto one at crossings; with only
    # stride-1 accelerations and swap_cost 0.5 the lower legs came out swapped in 64 of
    # the 180 frames.
    from animacy.capture.tracking import track_video
    from animacy.io.posetrack_json import read_posetrack
    from animacy.synth.clip import render_clip
    from animacy.synth.motions import generate_motion
    from animacy.synth.scene import CameraSpec

    motion = generate_motion("walk", 6.0, 30.0, 0, turn_rate=0.6)
    render_clip(motion, tmp_path, seed=0, camera=CameraSpec(azimuth=30.0, elevation=10.0, fov=45.0), msaa=2)
    truth = read_posetrack(tmp_path / "truth.json").keypoints2d
    track = track_video(tmp_path / "video.mp4")
    kp = np.where(track.detected[:, None, None], track.keypoints2d, np.nan)
    assert np.isfinite(kp).all()
    assert swap_rate(kp, truth, human.JOINTS) == 0.0
    assert np.linalg.norm(kp[..., :2] - truth[..., :2], axis=-1).mean() < 4.0  # px
