"""2D → 3D lifting, rotations from joints, ground and foot contacts (issue 7)."""
from __future__ import annotations

import numpy as np
import pytest

from animacy import human, rotations
from animacy.capture import ground
from animacy.capture.lift import (
    _FREE_IDX, LiftParams, _Camera, _Problem, _torso_facing_feet, _torso_untwisted, lift_track, torso_twist,
)
from animacy.capture.rotations_from_joints import (
    bone_lengths_from_positions, human_skeleton, motion_from_positions, stature_of,
)
from animacy.errors import InputError
from animacy.eval.pose import bone_length_cv, foot_skate, mpjpe, pa_mpjpe
from animacy.io.bvh import read_bvh, write_bvh
from animacy.motion import Motion
from animacy.posetrack import PoseTrack
from animacy.synth.motions import generate_motion

J = {n: k for k, n in enumerate(human.JOINTS)}
TOES = (J["left_foot"], J["right_foot"])
LENGTHS = np.array([0.50, 0.20, 0.36, 0.20, 0.28, 0.26, 0.42, 0.41, 0.15])


def walk_positions(seconds: float = 2.0, fps: float = 30.0) -> np.ndarray:
    """Schema joints (F, 19, 3), y up, of a procedural walk on the T-pose skeleton."""
    from animacy.capture.schema import schema_positions

    return schema_positions(generate_motion("walk", seconds=seconds, fps=fps, seed=1))


def camera_view(world: np.ndarray, yaw_deg: float, distance: float = 4.5) -> np.ndarray:
    """World (y up) → camera coordinates (x right, y down, z forward) of a camera looking
    at the clip's centre from ``yaw_deg`` around the vertical axis."""
    yaw = np.radians(yaw_deg)
    rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    centre = world[:, J["pelvis"]].mean(axis=0)
    return ((world - centre) @ rot.T) * [1, -1, -1] + [0, 0.1, distance]


def ray_frame(cam: np.ndarray) -> np.ndarray:
    """Pelvis-relative joints ``(F, 19, 3)`` in the frame of the viewing ray through the
    pelvis (its depth axis along the ray), as MediaPipe's world landmarks come: the
    landmark model sees a crop centred on the person."""
    from scipy.spatial.transform import Rotation

    ray = cam[:, J["pelvis"]] / np.linalg.norm(cam[:, J["pelvis"]], axis=-1, keepdims=True)
    relative = cam - cam[:, [J["pelvis"]]]
    return np.stack([Rotation.align_vectors([[0.0, 0.0, 1.0]], [r])[0].apply(p) for r, p in zip(ray, relative)])


def projected_track(cam: np.ndarray, focal: float, fps: float, size=(640, 480), prior_noise: float = 0.0,
                    seed: int = 0) -> PoseTrack:
    """The exact projections of camera-space joints ``cam``, with a detector3d prior in
    the viewing ray's frame plus ``prior_noise`` metres of Gaussian noise."""
    uv = focal * cam[..., :2] / cam[..., 2:] + np.array(size) / 2
    rng = np.random.default_rng(seed)
    prior = ray_frame(cam) + rng.normal(scale=prior_noise, size=cam.shape)
    frames = len(cam)
    return PoseTrack(fps=fps, width=size[0], height=size[1], joints=list(human.JOINTS), times=np.arange(frames) / fps,
                     detected=np.ones(frames, bool), keypoints2d=np.concatenate([uv, np.ones((frames, 19, 1))], -1),
                     detector3d=prior)


def random_motion(frames: int = 40, seed: int = 0) -> Motion:
    """Random rotations (spine and chest twisting only, as the schema's straight spine
    requires) on the T-pose skeleton."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    rotvec = rng.normal(scale=0.5, size=(frames, 19, 3))
    rotvec[:, [J["spine"], J["chest"]]] *= [0, 1, 0]
    quats = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat().reshape(frames, 19, 4)
    return Motion(human_skeleton(LENGTHS), rotations.normalize(quats), rng.normal(size=(frames, 3)), 30.0)


# ---------------------------------------------------------------------- rotations
def test_human_skeleton_is_a_t_pose_of_the_given_lengths():
    skel = human_skeleton(LENGTHS)
    rest = skel.rest_positions
    assert skel.names == human.JOINTS
    np.testing.assert_allclose(bone_lengths_from_positions(rest[None]), LENGTHS, atol=1e-12)
    arm = rest[J["left_wrist"]] - rest[J["left_shoulder"]]
    np.testing.assert_allclose(arm / np.linalg.norm(arm), [1, 0, 0], atol=1e-12)  # left arm along +x
    assert rest[TOES, 1] == pytest.approx([0, 0])  # toes on the ground
    assert rest[TOES, 2] == pytest.approx([0.15 * np.cos(np.radians(27))] * 2)  # feet point forward (+z)
    assert stature_of(LENGTHS) == pytest.approx((0.41 + 0.42 + 0.5 + 0.2) / 0.897)


def test_rotations_round_trip_to_the_same_joints():
    motion = random_motion()
    positions = motion.world_positions()
    again = motion_from_positions(positions, motion.fps, motion.skeleton)
    np.testing.assert_allclose(again.world_positions(), positions, atol=1e-9)
    # the skeleton estimated from the positions themselves gives the same joints
    np.testing.assert_allclose(motion_from_positions(positions, 30.0).world_positions(), positions, atol=1e-9)


def test_twist_is_continuous_for_a_smooth_motion():
    positions = walk_positions(2.0)
    motion = motion_from_positions(positions, 30.0)
    step = rotations.angle(rotations.multiply(rotations.inverse(motion.rotations[:-1]), motion.rotations[1:]))
    # a walk at 30 fps turns no joint by more than ~25° between frames: no twist flips
    assert step.max() < np.radians(25)
    err = np.linalg.norm(motion.world_positions() - positions, axis=-1)
    assert err.mean() < 0.01


def test_face_direction_sets_the_neck_twist():
    motion = random_motion(5)
    positions = motion.world_positions()
    face = np.tile([1.0, 0.0, 0.0], (5, 1))
    turned = motion_from_positions(positions, 30.0, motion.skeleton, face_directions=face)
    world_rot, _ = turned.world()
    forward = rotations.apply(world_rot[:, J["neck"]], [0.0, 0.0, 1.0])  # the rest face direction
    neck_bone = positions[:, J["head"]] - positions[:, J["neck"]]
    expected = face - np.sum(face * neck_bone, -1, keepdims=True) * neck_bone / np.sum(neck_bone**2, -1, keepdims=True)
    expected /= np.linalg.norm(expected, axis=-1, keepdims=True)
    np.testing.assert_allclose(forward, expected, atol=1e-9)
    np.testing.assert_allclose(turned.world_positions(), positions, atol=1e-9)


# ---------------------------------------------------------------------- lifting
@pytest.fixture(scope="module")
def lifted_walk():
    world = walk_positions(2.0)
    cam = camera_view(world, yaw_deg=70.0)
    track = projected_track(cam, focal=600.0, fps=30.0, prior_noise=0.02)
    height = stature_of(bone_lengths_from_positions(cam))
    out, motion = lift_track(track, height=height)
    return cam, track, out, motion


def test_lifting_exact_projections_recovers_the_pose(lifted_walk):
    cam, track, out, motion = lifted_walk
    assert out.joints3d.shape == cam.shape
    assert pa_mpjpe(out.joints3d, cam) < 0.015  # metres
    assert pa_mpjpe(out.joints3d, cam) < 0.5 * pa_mpjpe(track.detector3d, cam)  # better than its noisy prior
    assert out.meta["camera"]["fx"] == pytest.approx(600.0, rel=0.05)
    # camera-space joints reproject onto the 2D input
    f, c = out.meta["camera"]["fx"], np.array([out.meta["camera"]["cx"], out.meta["camera"]["cy"]])
    reproj = f * out.joints3d[..., :2] / out.joints3d[..., 2:] + c
    assert np.median(np.linalg.norm(reproj - track.keypoints2d[..., :2], axis=-1)) < 3.0  # px


def test_lifted_bones_are_rigid_and_scaled_to_the_height(lifted_walk):
    cam, track, out, motion = lifted_walk
    bones = motion.skeleton.bones()
    assert bone_length_cv(out.joints3d, bones) < 1e-9
    assert stature_of(bone_lengths_from_positions(out.joints3d)) == pytest.approx(
        stature_of(bone_lengths_from_positions(cam)), rel=0.01)
    lengths = np.array(list(out.meta["bone_lengths"].values()))
    np.testing.assert_allclose(lengths, bone_lengths_from_positions(cam), rtol=0.1)


def test_motion_reproduces_the_lifted_joints_y_up(lifted_walk):
    cam, track, out, motion = lifted_walk
    world_from_camera = np.array(out.meta["world_from_camera"])
    np.testing.assert_allclose(ground.transform(world_from_camera, out.joints3d), motion.world_positions(), atol=1e-9)
    world = motion.world_positions()
    head_above_feet = world[:, J["head"], 1] - world[:, TOES, 1].min(axis=1)
    assert np.all(head_above_feet > 1.2)  # y is up
    # the ground: planted toes are at y ≈ 0
    contacts = np.array(out.meta["foot_contacts"])
    assert contacts.shape == (len(cam), 2) and contacts.any(axis=0).all()
    assert np.abs(world[:, TOES, 1][contacts]).mean() < 0.03
    assert out.meta["rest_pose"] == "T-pose"


def test_lifted_motion_round_trips_through_bvh(lifted_walk, tmp_path):
    _, _, _, motion = lifted_walk
    path = tmp_path / "lifted.bvh"
    write_bvh(motion, path)
    back = read_bvh(path)
    names = [n for n in back.skeleton.names if not n.endswith("_end")]
    assert sorted(names) == sorted(human.JOINTS)
    keep = [back.skeleton.names.index(n) for n in human.JOINTS]
    np.testing.assert_allclose(back.world_positions()[:, keep], motion.world_positions(), atol=1e-6)
    assert back.num_frames == motion.num_frames and back.fps == pytest.approx(motion.fps)


def test_a_prior_in_the_viewing_rays_frame_is_turned_to_the_camera():
    """MediaPipe's world landmarks come from a crop centred on the person: their depth
    axis is the ray through the person. Lifting turns them back, so a person seen 15°
    off-axis is recovered as well as one straight ahead."""
    world = walk_positions(1.0)
    cam = camera_view(world, yaw_deg=60.0) + [1.2, 0.0, 0.0]  # atan(1.2 / 4.5) = 15° to the right
    track = projected_track(cam, focal=600.0, fps=30.0)
    track.meta["camera"] = {"fx": 600.0, "cx": 320.0, "cy": 240.0}
    height = stature_of(bone_lengths_from_positions(cam))
    out, _ = lift_track(track, height=height)
    assert mpjpe(out.joints3d, cam) < 0.02  # root-aligned, so the orientation counts
    assert mpjpe(track.detector3d, cam) > 0.04  # the prior as given is 15° off


def test_toes_point_ahead_of_the_ankles_despite_a_flipped_prior():
    world = walk_positions(1.0)
    cam = camera_view(world, yaw_deg=0.0)  # facing the camera: foot direction is mostly depth
    track = projected_track(cam, focal=600.0, fps=30.0)
    prior = track.detector3d
    for side in ("left", "right"):  # toes behind the ankles in depth, as MediaPipe sometimes has them
        foot = prior[:, J[f"{side}_foot"]] - prior[:, J[f"{side}_ankle"]]
        prior[:, J[f"{side}_foot"]] = prior[:, J[f"{side}_ankle"]] + foot * [1.0, 1.0, -1.0]

    def toes_ahead(joints):  # of the shin: the foot has a positive component along hip line × shin
        lateral = joints[:, J["left_hip"]] - joints[:, J["right_hip"]]
        ahead = []
        for s in ("left", "right"):
            forward = np.cross(lateral, joints[:, J[f"{s}_knee"]] - joints[:, J[f"{s}_ankle"]])
            ahead.append(np.sum((joints[:, J[f"{s}_foot"]] - joints[:, J[f"{s}_ankle"]]) * forward, -1) > 0)
        return np.stack(ahead)

    assert toes_ahead(cam).all()
    assert toes_ahead(prior).mean() < 0.3  # the prior has them behind in most frames
    out, _ = lift_track(track, height=stature_of(bone_lengths_from_positions(cam)))
    assert toes_ahead(out.joints3d).all()


def mirror_depths(joints: np.ndarray, frames: slice, pairs) -> np.ndarray:
    """A copy of ``joints (F, 19, 3)`` with each (left, right) pair's depth offsets mirrored
    about the pair's midpoint in ``frames`` (the 2D projection barely changes)."""
    out = joints.copy()
    for a, b in pairs:
        middle = 0.5 * (joints[frames, J[a], 2] + joints[frames, J[b], 2])
        for name in (a, b):
            out[frames, J[name], 2] = 2.0 * middle - joints[frames, J[name], 2]
    return out


def facing_sign(joints: np.ndarray) -> np.ndarray:
    """Sign ``(F,)`` of the camera-x component of the torso's forward direction (which way
    a person seen from the side faces in the image)."""
    across = (joints[:, J["left_hip"]] - joints[:, J["right_hip"]]
              + joints[:, J["left_shoulder"]] - joints[:, J["right_shoulder"]])
    return np.sign(np.cross(across, [0.0, -1.0, 0.0])[:, 0])


HIPS = [("left_hip", "right_hip")]
TORSO = [("left_hip", "right_hip"), ("left_shoulder", "right_shoulder")]


def test_torso_twist_measures_shoulders_against_hips():
    world = walk_positions(1.0)
    assert np.abs(torso_twist(world)).max() < 20.0  # the procedural walk counter-rotates a little
    from scipy.spatial.transform import Rotation

    spine = world[:, J["neck"]] - world[:, J["pelvis"]]
    turn = Rotation.from_rotvec(np.radians(50.0) * spine / np.linalg.norm(spine, axis=-1, keepdims=True))
    turned = world.copy()
    for name in ("left_shoulder", "right_shoulder"):  # turn the shoulders 50° about the spine
        turned[:, J[name]] = world[:, J["neck"]] + turn.apply(world[:, J[name]] - world[:, J["neck"]])
    assert np.allclose(torso_twist(turned) - torso_twist(world), 50.0, atol=1e-6)


def test_a_hip_line_with_the_wrong_depth_order_is_mirrored_back():
    """Seen from the side, MediaPipe sometimes swaps the hips' depth order for a few frames:
    the torso twisted by well over 90°. The prior's hips are mirrored back in depth, so
    the lifted torso is not twisted and the pose is recovered."""
    world = walk_positions(1.0)
    cam = camera_view(world, yaw_deg=90.0)  # side view: the hip line runs along the viewing ray
    track = projected_track(cam, focal=600.0, fps=30.0)
    bad = slice(10, 17)
    track.detector3d = mirror_depths(track.detector3d, bad, HIPS)
    assert (np.abs(torso_twist(track.detector3d[bad])) > 90.0).all()
    repaired = _torso_untwisted(track.detector3d)
    assert np.allclose(repaired, ray_frame(cam), atol=1e-9)  # the mirror is exact; the other frames untouched
    out, _ = lift_track(track, height=stature_of(bone_lengths_from_positions(cam)))
    # (with the twisted prior kept, the solver gets half-way back: twist up to 28°, 18 mm)
    assert np.abs(torso_twist(out.joints3d)).max() < 15.0
    assert mpjpe(out.joints3d, cam) < 0.012


def test_a_torso_turned_round_from_the_side_is_mirrored_back_but_wrong_feet_leave_it():
    """Seen from the side, a torso whose hip and shoulder lines both have the wrong depth
    order faces the wrong way in the image while the feet point the right way: its depth
    is mirrored back. Feet pointing the wrong way under a torso that agrees with the frames
    around leave the torso alone."""
    world = walk_positions(1.0)
    cam = camera_view(world, yaw_deg=90.0)
    prior = ray_frame(cam)
    assert (facing_sign(prior) == facing_sign(prior)[0]).all()
    turned = mirror_depths(prior, slice(10, 15), TORSO)
    assert (facing_sign(turned[10:15]) != facing_sign(prior[10:15])).all()
    assert np.allclose(_torso_facing_feet(turned), prior, atol=1e-9)
    backwards = prior.copy()  # feet pointing backwards in frames 20-24, torso right
    for side in ("left", "right"):
        foot = prior[20:25, J[f"{side}_foot"]] - prior[20:25, J[f"{side}_ankle"]]
        backwards[20:25, J[f"{side}_foot"]] = prior[20:25, J[f"{side}_ankle"]] - foot
    assert np.array_equal(_torso_facing_feet(backwards), backwards)
    track = projected_track(cam, focal=600.0, fps=30.0)
    track.detector3d = turned
    out, _ = lift_track(track, height=stature_of(bone_lengths_from_positions(cam)))
    assert (facing_sign(out.joints3d) == facing_sign(cam)).all()


def test_lifting_without_detector3d_still_gives_a_rigid_motion():
    world = walk_positions(1.0)
    cam = camera_view(world, yaw_deg=30.0)
    track = projected_track(cam, focal=600.0, fps=30.0)
    track.detector3d = None
    out, motion = lift_track(track, height=1.7)
    assert np.isfinite(out.joints3d).all()
    assert bone_length_cv(out.joints3d, motion.skeleton.bones()) < 1e-9
    # without a 3D prior depth is ambiguous, but the 2D must still be explained
    f, c = out.meta["camera"]["fx"], np.array([320.0, 240.0])
    reproj = f * out.joints3d[..., :2] / out.joints3d[..., 2:] + c
    assert np.median(np.linalg.norm(reproj - track.keypoints2d[..., :2], axis=-1)) < 6.0


def test_known_intrinsics_are_kept():
    world = walk_positions(1.0)
    cam = camera_view(world, yaw_deg=-40.0)
    track = projected_track(cam, focal=700.0, fps=30.0)
    track.meta["camera"] = {"fx": 700.0, "cx": 320.0, "cy": 240.0}
    out, _ = lift_track(track, height=stature_of(bone_lengths_from_positions(cam)))
    assert out.meta["camera"]["fx"] == pytest.approx(700.0, rel=1e-3)
    assert np.linalg.norm(out.joints3d - cam, axis=-1).mean() < 0.05  # absolute, metres


@pytest.mark.parametrize("calibration", [True, False])
def test_normal_equations_are_those_of_a_finite_difference_jacobian(calibration):
    """The solver's JᵀJ, assembled from index maps as a band bordered by the globals
    (calibration: log focal length and bone lengths; tracking: smoothness rows, no
    globals), and its Jᵀr equal those of a central-difference Jacobian of the residuals,
    and its solve equals a dense one. The robust weights, which the analytic Jacobian
    holds fixed, are switched off."""
    cam = camera_view(walk_positions(0.4), yaw_deg=60.0)  # 12 frames
    rng = np.random.default_rng(0)
    track = projected_track(cam, focal=600.0, fps=30.0)
    lengths = bone_lengths_from_positions(cam)
    params = LiftParams(robust_2d=1e12, robust_accel=np.inf)
    prior = cam - cam[:, [J["pelvis"]]] + rng.normal(scale=0.03, size=cam.shape)
    problem = _Problem(track.keypoints2d[..., :2], track.keypoints2d[..., 2], prior, _Camera(600.0, 320.0, 240.0),
                       lengths, 3.0, params, 30.0, stature_of(lengths), free_globals=calibration,
                       smooth=not calibration, log_focal_prior=np.log(550.0))
    free = (cam[:, _FREE_IDX] + rng.normal(scale=0.02, size=(len(cam), 15, 3))).ravel()
    z = np.concatenate([[np.log(610.0)], lengths * 1.02, free]) if calibration else free
    step = 1e-6
    jac = np.stack([(problem.residuals(z + step * e) - problem.residuals(z - step * e)) / (2 * step)
                    for e in np.eye(len(z))], axis=1)
    r = problem.residuals(z)
    normal, gradient = problem.normal_equations(z, r)
    g = len(normal.corner)
    assert g == (10 if calibration else 0)
    frames_block = np.zeros((len(z) - g,) * 2)
    for offset, diagonal in enumerate(normal.band):
        frames_block += np.diag(diagonal[:len(diagonal) - offset], -offset)
    frames_block += np.tril(frames_block, -1).T
    full = np.block([[normal.corner, normal.border], [normal.border.T, frames_block]])
    expected = jac.T @ jac
    assert np.abs(full - expected).max() < 1e-5 * np.abs(expected).max()
    assert np.abs(gradient - jac.T @ r).max() < 1e-5 * np.abs(jac.T @ r).max()
    shift = 1e-3 * normal.diagonal()
    dense = np.linalg.solve(full + np.diag(shift), gradient)
    assert np.abs(normal.solve(shift, gradient) - dense).max() < 1e-8 * np.abs(dense).max()


def test_bad_inputs_raise_input_errors():
    track = PoseTrack.empty(30.0, 640, 480, 5)
    with pytest.raises(InputError, match="no frame"):
        lift_track(track)
    with pytest.raises(InputError, match="height"):
        lift_track(track, height=12.0)
    with pytest.raises(InputError, match="unknown parameter"):
        lift_track(track, sigma_bogus=1.0)


# ---------------------------------------------------------------------- ground and feet
def test_ground_plane_recovers_a_tilted_camera():
    world = walk_positions(2.0)
    tilt = np.radians(15)
    pitch = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    cam = camera_view(world, yaw_deg=20.0) @ pitch.T  # walking mostly in depth: the tilt is observable
    m = ground.world_frame(cam, 30.0)
    back = ground.transform(m, cam)
    contacts = ground.foot_contacts(world - [0, world[:, TOES, 1].min(), 0], 30.0)
    # planted toes lie on y = 0 and the body stands upright along +y
    assert np.abs(back[:, TOES, 1][contacts]).mean() < 0.02
    spine = back[:, J["neck"]] - back[:, J["pelvis"]]
    true_spine = world[:, J["neck"]] - world[:, J["pelvis"]]
    cos = lambda v: v[:, 1] / np.linalg.norm(v, axis=1)  # noqa: E731
    np.testing.assert_allclose(cos(spine), cos(true_spine), atol=0.01)


def test_foot_contacts_and_locking_stop_planted_feet_sliding():
    world = walk_positions(3.0)
    world = world - [0, world[:, TOES, 1].min(), 0]
    contacts = ground.foot_contacts(world, 30.0)
    assert 0.2 < contacts.mean() < 0.9  # a walk plants each foot part of the time
    assert foot_skate(world, contacts, TOES, fps=30.0) < 0.1  # m/s
    # a body that drifts sideways slides its planted feet; locking removes the drift
    drift = world + np.linspace(0, 0.6, len(world))[:, None, None] * [1.0, 0, 0]
    locked = ground.lock_feet(drift, contacts, 30.0, recovery_time=10.0)
    own, drifting = foot_skate(world, contacts, TOES), foot_skate(drift, contacts, TOES)
    assert foot_skate(locked, contacts, TOES) < own + 0.2 * (drifting - own)
    np.testing.assert_allclose(locked - locked[:, [0]], drift - drift[:, [0]], atol=1e-12)  # pose unchanged


def test_pose_metrics_bone_cv_and_foot_skate():
    joints = np.zeros((4, 2, 3))
    joints[:, 1, 0] = [1.0, 1.0, 1.0, 1.0]
    assert bone_length_cv(joints, np.array([[0, 1]])) == 0.0
    joints[:, 1, 0] = [1.0, 2.0, 1.0, 2.0]
    assert bone_length_cv(joints, np.array([[0, 1]])) == pytest.approx(0.5 / 1.5)
    feet = np.zeros((4, 2, 3))
    feet[:, 0, 0] = [0.0, 0.1, 0.2, 0.3]  # left foot slides 0.1 per frame, right still
    feet[:, 0, 1] = [0.0, 5.0, 0.0, 5.0]  # vertical motion does not count
    contacts = np.ones((4, 2), bool)
    assert foot_skate(feet, contacts, (0, 1)) == pytest.approx(0.05)
    assert foot_skate(feet, contacts, (0, 1), fps=10.0) == pytest.approx(0.5)
    assert np.isnan(foot_skate(feet, np.zeros((4, 2), bool), (0, 1)))
