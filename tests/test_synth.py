"""The synthetic ground-truth renderer: cameras, renderer, mannequin, motions, clips, CLI."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from animacy.capture.schema import schema_positions
from animacy.cli import main
from animacy.human import JOINTS
from animacy.io.posetrack_json import read_posetrack
from animacy.io.video import probe
from animacy.render import Camera, Renderer
from animacy.synth import CameraSpec, generate_motion, render_clip
from animacy.synth.motions import KINDS, schema_skeleton
from animacy.synth.performer import Mannequin, head_rotations, stature

J = {n: i for i, n in enumerate(JOINTS)}


def _sphere(centre, radius=0.03):
    import trimesh

    s = trimesh.creation.icosphere(2, radius=radius)
    return (s.vertices + centre, s.faces, (0.9, 0.1, 0.1))


# ---------------------------------------------------------------------------- camera
def test_look_at_centres_target_and_keeps_up_up():
    cam = Camera.look_at([2.0, 1.5, 3.0], [0.0, 1.0, 0.0], 200, 100, fov_y=40)
    np.testing.assert_allclose(cam.project([0.0, 1.0, 0.0]), [100.0, 50.0], atol=1e-9)
    above, below = cam.project([[0.0, 1.3, 0.0], [0.0, 0.7, 0.0]])
    assert above[1] < 50.0 < below[1]
    np.testing.assert_allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(cam.position, [2.0, 1.5, 3.0], atol=1e-12)
    assert cam.fov_y == pytest.approx(40.0)
    again = Camera.from_dict(cam.to_dict())
    np.testing.assert_allclose(again.project([0.3, 0.2, 0.1]), cam.project([0.3, 0.2, 0.1]), atol=1e-6)


def test_rendered_spheres_land_where_the_camera_projects_them():
    cam = Camera.look_at([0.5, 1.2, 4.0], [0.0, 1.0, 0.0], 160, 120, fov_y=45)
    centres = np.array([[0.0, 1.0, 0.0], [0.6, 1.4, 0.2], [-0.7, 0.6, -0.3]])
    black = [(v, f, (0.0, 0.0, 0.0)) for v, f, _ in (_sphere(c, 0.08) for c in centres)]
    with Renderer(160, 120) as r:
        rgb, depth = r.render(black, cam, background=(1, 1, 1), return_depth=True)
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    coverage = 1.0 - rgb[..., 0] / 255.0  # black on white: antialiased coverage
    labels, count = ndimage.label(coverage > 0)
    assert count == 3
    ys, xs = np.mgrid[0:120, 0:160] + 0.5
    blobs = np.array([[np.average(xs[labels == k], weights=coverage[labels == k]),
                       np.average(ys[labels == k], weights=coverage[labels == k])] for k in range(1, count + 1)])
    expected = cam.project(centres)
    for p in expected:  # top-down, pixel origin at the top-left corner
        assert np.min(np.linalg.norm(blobs - p, axis=1)) < 0.15
    z = cam.to_camera(centres)[:, 2]
    for p, zz in zip(expected, z):
        assert depth[int(p[1]), int(p[0])] == pytest.approx(zz - 0.08, abs=0.01)  # facets, pixel offset


def test_background_image_is_drawn_upright():
    bg = np.zeros((40, 60, 3), np.uint8)
    bg[:10] = (255, 0, 0)  # red band at the top
    cam = Camera.look_at([0, 0, 5], [0, 0, 0], 60, 40)
    with Renderer(60, 40, msaa=0) as r:
        rgb = r.render([], cam, background=bg)
    assert (rgb[2, 30] == (255, 0, 0)).all() and (rgb[35, 30] == 0).all()


def test_textures_are_drawn_upright_and_repeat_within_their_atlas_rectangle():
    """A quad textured with a 2×2 checker (glTF UVs: v down), its UVs spanning [0, 2]: the
    checker appears upright and twice across, and the atlas' other image never shows."""
    from animacy.render import Texturing, pack_atlas

    checker = np.zeros((32, 32, 3), np.uint8)
    checker[:16, :16], checker[:16, 16:], checker[16:, :16], checker[16:, 16:] = (255, 0, 0), (255, 255, 255), (0, 255, 0), (0, 0, 255)
    atlas, rects = pack_atlas([np.full((8, 40, 3), (255, 255, 0), np.uint8), checker])
    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = np.array([[0, 2], [2, 2], [2, 0], [0, 0]], float)  # the quad's top-left corner at uv (0, 0)
    texturing = Texturing(atlas, uv, np.tile(rects[1], (4, 1)))
    cam = Camera.look_at([0, 0, 2.5], [0, 0, 0], 80, 80, fov_y=50)
    with Renderer(80, 80, msaa=0) as r:
        rgb = r.render([(quad, np.array([[0, 1, 2], [0, 2, 3]]), (1.0, 1.0, 1.0), None, texturing)], cam,
                       background=(0, 0, 0))
    quad_px = cam.project(quad)
    x0, y0 = quad_px.min(axis=0)
    step = (quad_px.max(axis=0) - quad_px.min(axis=0)) / 8  # an eighth of the quad: the middle of each checker cell
    colour = lambda i, j: np.sign(rgb[int(y0 + (2 * j + 1) * step[1]), int(x0 + (2 * i + 1) * step[0])].astype(int))  # noqa: E731
    for i, j in ((0, 0), (2, 0), (0, 2), (2, 2)):  # each repeat's top-left cell is red, top-right white, bottom-left green
        assert (colour(i, j) == (1, 0, 0)).all() and (colour(i + 1, j) == (1, 1, 1)).all() and (colour(i, j + 1) == (0, 1, 0)).all()
    inside = rgb[int(y0) + 2:int(quad_px[:, 1].max()) - 2, int(x0) + 2:int(quad_px[:, 0].max()) - 2].astype(int)
    assert not np.any((inside[..., 0] > 60) & (inside[..., 1] > 60) & (inside[..., 2] < 20))  # no yellow from the other image


# ---------------------------------------------------------------------------- motions
@pytest.mark.parametrize("kind", KINDS)
def test_generated_motions_are_finite_rigid_and_grounded(kind):
    m = generate_motion(kind, seconds=2.0, fps=30, seed=3)
    assert m.num_frames == 60 and m.fps == 30
    p = schema_positions(m)
    assert p.shape == (60, 19, 3) and np.isfinite(p).all()
    np.testing.assert_allclose(p, m.world_positions())  # schema names: identity
    bones = m.skeleton.bones()
    lengths = np.linalg.norm(p[:, bones[:, 1]] - p[:, bones[:, 0]], axis=-1)
    np.testing.assert_allclose(lengths, lengths[:1].repeat(60, 0), atol=1e-9)
    assert stature(p) == pytest.approx(1.7, rel=0.03)
    ankles = p[:, [J["left_ankle"], J["right_ankle"]], 1]
    toes = p[:, [J["left_foot"], J["right_foot"]], 1]
    assert toes.min() > -0.02  # nothing sinks into the floor
    if kind != "jump":
        assert ankles.min(axis=1).max() < 0.12  # always one foot down


def test_walk_moves_forward_with_planted_feet():
    m = generate_motion("walk", seconds=4.0, fps=60, seed=0, speed=1.2)
    p = m.world_positions()
    pelvis = p[:, J["pelvis"]]
    assert (pelvis[-1, 2] - pelvis[0, 2]) == pytest.approx(1.2 * m.duration, rel=0.02)
    assert abs(pelvis[-1, 0] - pelvis[0, 0]) < 0.1
    # A foot flat on the floor does not slide.
    for side in ("left", "right"):
        ankle = p[:, J[f"{side}_ankle"]]
        flat = ankle[:, 1] < 0.067
        speed = np.linalg.norm(np.diff(ankle[:, [0, 2]], axis=0), axis=1) * m.fps
        assert np.median(speed[flat[1:] & flat[:-1]]) < 0.05
    # Arms swing opposite to the legs: left wrist forward while the right ankle is.
    rel = p[:, :, 2] - pelvis[:, None, 2]
    assert np.corrcoef(rel[:, J["left_wrist"]], rel[:, J["right_ankle"]])[0, 1] > 0.5


def test_generate_motion_rejects_unknown_kind():
    from animacy.errors import InputError

    with pytest.raises(InputError, match="unknown motion"):
        generate_motion("moonwalk")


# ---------------------------------------------------------------------------- schema joints
def test_schema_positions_of_cmu_follow_the_documented_definitions(data_dir):
    from animacy.io.bvh import read_bvh

    m = read_bvh(data_dir / "mocap" / "cmu_131_01_scaled.bvh").slice(0, 20)
    w = m.world_positions()
    idx = {n: i for i, n in enumerate(m.skeleton.names)}
    s = schema_positions(m)
    np.testing.assert_allclose(s[:, J["pelvis"]], 0.5 * (w[:, idx["LeftHip"]] + w[:, idx["RightHip"]]))
    np.testing.assert_allclose(s[:, J["neck"]], 0.5 * (w[:, idx["LeftShoulder"]] + w[:, idx["RightShoulder"]]))
    np.testing.assert_allclose(s[:, J["spine"]], s[:, J["pelvis"]] + (s[:, J["neck"]] - s[:, J["pelvis"]]) / 3)
    np.testing.assert_allclose(s[:, J["head"]], w[:, idx["Head"]] + 0.75 * (w[:, idx["Head_end"]] - w[:, idx["Head"]]))
    np.testing.assert_allclose(s[:, J["left_foot"]], w[:, idx["LeftToe_end"]])
    np.testing.assert_allclose(s[:, J["right_wrist"]], w[:, idx["RightWrist"]])
    rest = schema_positions(type(m)(m.skeleton, np.tile([0, 0, 0, 1.0], (1, m.skeleton.num_joints, 1)),
                                    m.skeleton.rest_positions[None, 0], 120))
    assert rest[0, J["left_hip"], 0] > rest[0, J["right_hip"], 0]  # performer's left is +x facing +z
    assert 1.45 < stature(s) < 1.65


def test_schema_positions_names_the_missing_joint():
    from animacy.errors import InputError
    from animacy.motion import Motion
    from animacy.skeleton import Skeleton

    sk = Skeleton(["Hips", "Spine"], np.array([-1, 0]), np.array([[0, 1, 0], [0, 1.2, 0.0]]))
    # the error names the closest naming scheme and the joints it lacks
    with pytest.raises(InputError, match="no known human scheme.*lacks LeftUpLeg"):
        schema_positions(Motion(sk, np.tile([0, 0, 0, 1.0], (1, 2, 1)), np.zeros((1, 3)), 30))


# ---------------------------------------------------------------------------- clips
@pytest.fixture(scope="module")
def tiny_clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("clip")
    motion = generate_motion("walk", seconds=0.5, fps=30, seed=1)
    clip = render_clip(motion, out, seed=2, camera=CameraSpec(30, 10, None, 50), size=(96, 72), keep_frames=True)
    return out, motion, clip


def test_tiny_clip_writes_video_and_truth(tiny_clip):
    out, motion, clip = tiny_clip
    info = probe(out / "video.mp4")
    assert (info.width, info.height) == (96, 72) and info.fps == pytest.approx(30)
    truth = read_posetrack(out / "truth.json")
    assert truth.num_frames == motion.num_frames == 15
    assert truth.joints == JOINTS and truth.detected.all()
    np.testing.assert_allclose(truth.keypoints2d[..., :2], clip.truth.keypoints2d[..., :2], atol=1e-3)
    extras = truth.meta["frame_extras"]
    assert len(extras[0]["occluded"]) == 19 and all(extras[0]["in_view"])
    assert clip.frames_out_of_view == 0


def test_truth_2d_is_the_projection_of_truth_3d(tiny_clip):
    out, motion, clip = tiny_clip
    truth = read_posetrack(out / "truth.json")
    cam = Camera.from_dict(truth.meta["camera"])
    np.testing.assert_allclose(truth.keypoints2d[..., :2], cam.project_camera(truth.joints3d), atol=0.01)
    np.testing.assert_allclose(truth.joints3d, cam.to_camera(schema_positions(motion)), atol=1e-4)
    assert (truth.joints3d[..., 2] > 0).all()


def test_rendered_performer_covers_its_projected_joints(tiny_clip):
    _, _, clip = tiny_clip
    frames, kp = clip.frames, clip.truth.keypoints2d
    background = clip.scene.background
    covered = []
    for f in range(len(frames)):
        diff = np.abs(frames[f].astype(int) - background.astype(int)).sum(-1) > 30
        diff = ndimage.binary_dilation(diff, iterations=1)
        cols, rows = kp[f, :, 0].astype(int), kp[f, :, 1].astype(int)
        covered.append(diff[rows, cols])
    assert np.mean(covered) > 0.97


def test_occlusion_flags_follow_the_view():
    motion = generate_motion("wave", seconds=0.2, fps=30, seed=0).slice(0, 1)
    front = render_clip(motion, seed=0, camera=CameraSpec(0, 5, None, 50), size=(160, 120)).truth
    side = render_clip(motion, seed=0, camera=CameraSpec(90, 0, None, 50), size=(160, 120)).truth
    occ_front = np.array(front.meta["frame_extras"][0]["occluded"])
    occ_side = np.array(side.meta["frame_extras"][0]["occluded"])
    assert not occ_front.any()
    # Seen from the performer's left, the right hip and shoulder are behind the body.
    assert occ_side[J["right_hip"]] and occ_side[J["right_shoulder"]]
    assert not occ_side[J["left_hip"]] and not occ_side[J["left_shoulder"]]
    # Front view: the performer's left appears on the image's right.
    kp = front.keypoints2d[0]
    assert kp[J["left_shoulder"], 0] > kp[J["right_shoulder"], 0]


def test_mannequin_head_follows_the_head_joint():
    motion = generate_motion("walk", seconds=0.2, fps=30)
    p = schema_positions(motion)
    heads = head_rotations(motion)
    man = Mannequin(stature(p))
    v, f, c, n = man.mesh(p[0], heads[0])
    assert len(v) == len(c) == len(n) and f.max() < len(v)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    # The head reaches about 0.08 × stature above the ears.
    top = v[:, 1].max()
    assert top - p[0, J["head"], 1] == pytest.approx(0.08 * 1.7, abs=0.02)


def test_schema_skeleton_is_a_standing_human():
    sk = schema_skeleton(1.7)
    r = sk.rest_positions
    assert r[J["head"], 1] / 0.92 == pytest.approx(1.7)
    assert r[J["left_hip"], 0] > 0 > r[J["right_hip"], 0]
    assert r[J["left_foot"], 2] > r[J["left_ankle"], 2]


# ---------------------------------------------------------------------------- CLI
def test_cli_synth_generated_motion(tmp_path, capsys):
    out = tmp_path / "walk"
    code = main(["synth", "walk", "-o", str(out), "--seconds", "0.3", "--size", "64x48",
                 "--camera", "45,5,auto,50", "--background", "plain", "--seed", "4"])
    assert code == 0
    truth = read_posetrack(out / "truth.json")
    assert truth.num_frames == 9 and truth.width == 64
    assert truth.meta["scene"]["azimuth"] == 45


@pytest.mark.parametrize("args, problem", [
    (["--camera", "a,b"], "--camera"),
    (["--size", "65x48"], "--size"),
    (["--frames", "5"], "--frames"),
    (["--background", "nowhere.png"], "nowhere.png"),
])
def test_cli_synth_bad_arguments_exit_2(tmp_path, capsys, args, problem):
    code = main(["synth", "walk", "-o", str(tmp_path / "x"), "--seconds", "0.2"] + args)
    assert code == 2
    assert problem in capsys.readouterr().err
    assert not (tmp_path / "x" / "video.mp4").exists()


def test_cli_synth_missing_bvh(tmp_path, capsys):
    assert main(["synth", str(tmp_path / "none.bvh"), "-o", str(tmp_path / "x")]) == 2
    assert "file not found" in capsys.readouterr().err
