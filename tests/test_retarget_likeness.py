"""Pose likeness (issue 18): direction transfer, joint-name schemes, feet on the ground."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from animacy import human
from animacy.capture.schema import metres_per_unit, schema_matrix
from animacy.errors import InputError
from animacy.eval.likeness import LIMB_BONES, likeness_errors
from animacy.io.bvh import read_bvh
from animacy.io.gltf import read_gltf
from animacy.retarget.mapping import read_map_file, write_map
from animacy.retarget.naming import motion_joints, name_pairs, named_joints
from animacy.retarget.transfer import body_positions, human_inputs, rest_keyframe, retarget
from animacy.skeleton import Skeleton

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def avatar(data_dir):
    """Ready Player Me's avatar: Mixamo names without a prefix, arms out in its rest pose
    (and, unlike Xbot, no clips to read)."""
    rig, _ = read_gltf(data_dir / "characters" / "gltf" / "readyplayer.me.glb")
    return rig


@pytest.fixture(scope="module")
def take(data_dir):
    """A short Character Creator take (centimetres, 60 fps, 86 frames)."""
    return read_bvh(data_dir / "mocap" / "cmu_cc" / "002_03.bvh")


def test_likeness_metric_is_zero_for_the_same_pose_and_sees_a_raised_arm():
    rng = np.random.default_rng(0)
    pose = rng.normal(size=(4, len(human.JOINTS), 3))
    joints = {name: j for j, name in enumerate(human.JOINTS)}
    turned = pose @ np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]]).T * 3.0 + 5.0  # yaw, scale, shift
    np.testing.assert_allclose(likeness_errors(pose, turned, joints), 0.0, atol=1e-5)
    raised = pose.copy()
    elbow, shoulder = joints["left_elbow"], joints["left_shoulder"]
    raised[:, elbow] = raised[:, shoulder] + [0.0, 0.3, 0.0]  # the left upper arm straight up
    errors = likeness_errors(pose, raised, joints)
    upper_arm = [name for name, _, _ in LIMB_BONES].index("upper arm L")
    assert np.all(errors[:, upper_arm] > 1.0) and np.all(errors[:, [4, 5, 6, 7]] < 1e-3)  # legs untouched


def test_motion_schemes_and_units(data_dir, take):
    assert motion_joints(take.skeleton)[0].name == "Character Creator"
    assert metres_per_unit(take.skeleton) == 0.01
    cmu = read_bvh(data_dir / "mocap" / "cmu_131_01_scaled.bvh")
    assert motion_joints(cmu.skeleton)[0].name == "CMU 131" and metres_per_unit(cmu.skeleton) == 1.0
    pos = human_inputs(take)[0]
    assert 1.2 < np.ptp(pos[0, :, 1]) < 2.0  # metres
    # Unreal-mannequin names map too (the scheme tables, not special cases)
    names = ["pelvis", "thigh_l", "calf_l", "foot_l", "ball_l", "thigh_r", "calf_r", "foot_r", "ball_r", "spine_03",
             "upperarm_l", "lowerarm_l", "hand_l", "upperarm_r", "lowerarm_r", "hand_r", "head"]
    parents = [-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 9, 13, 14, 9]
    skeleton = Skeleton(names, np.array(parents), np.random.default_rng(1).normal(size=(len(names), 3)))
    assert schema_matrix(skeleton).shape == (len(human.JOINTS), len(names))


def test_unknown_names_give_one_error_listing_the_schemes():
    skeleton = Skeleton(["root", "a", "b"], np.array([-1, 0, 1]), np.zeros((3, 3)))
    with pytest.raises(InputError) as err:
        motion_joints(skeleton, "clip.bvh")
    assert err.value.source == "clip.bvh"
    for scheme in ("Mixamo", "Character Creator", "Unreal", "Unity", "Rigify", "CMU"):
        assert scheme in err.value.problem
    assert "LeftUpLeg" in err.value.problem  # the names missing from the closest scheme


def test_rigged_characters_pair_by_name(avatar):
    pairs = dict(name_pairs(avatar.skeleton))
    assert pairs["left_elbow"] == "LeftForeArm" and pairs["left_foot"] == "LeftToe_End"
    assert pairs["chest"] == "Spine2" and pairs["head"] == "Head"


@pytest.mark.slow
def test_names_of_an_ik_rig_and_of_an_unnamed_rig(data_dir):
    robot, _ = read_gltf(data_dir / "rigged" / "RobotExpressive.glb")
    robot_pairs = dict(name_pairs(robot.skeleton))
    # Foot.L is an IK target under the root, at the end of the leaf shin LowerLeg.L
    assert robot_pairs["left_knee"] == "LowerLeg.L" and robot_pairs["left_ankle"] == "Foot.L"
    assert "PoleTarget.L" not in robot_pairs.values()
    assert robot_pairs["left_wrist"] == "Palm2.L"  # no hand joint: the palm that continues the forearm
    cesium, _ = read_gltf(data_dir / "rigged" / "CesiumMan.glb")
    assert name_pairs(cesium.skeleton) is None  # no scheme: topology decides


@pytest.mark.parametrize("mode, limit", [("direction", 1.0), ("keyframe", None)])
def test_arms_out_character_shows_the_performer_pose_from_the_first_frame(avatar, take, mode, limit):
    pairs = name_pairs(avatar.skeleton)
    out = retarget(take, None, avatar.skeleton, pairs, transfer=mode)
    errors = likeness_errors(human_inputs(take)[0], out.world_positions(), named_joints(avatar.skeleton))
    if limit is not None:
        assert errors.max() < limit  # measured: 0.3° at most
    else:  # the key-frame delta keeps the rest pose's raised arms by tens of degrees
        assert errors[:, :4].mean() > 10.0


def test_ik_target_feet_stay_at_the_end_of_leaf_shins(take):
    """A rig whose knees are leaves and whose ankles are IK targets under the root (as
    RobotExpressive's): the shins point as the performer's, the ankles ride at the shins'
    ends (the rest length away) and the toes follow them."""
    parents = human.PARENTS.copy()
    names = list(human.JOINTS)
    for side in ("left", "right"):
        parents[names.index(f"{side}_ankle")] = 0
    pos = human_inputs(take)[0]
    character = Skeleton(names, parents, body_positions(pos, np.array([0.0, 0.0, 1.0]))[0] + [0.0, 1.0, 0.0])
    pairs = [(name, name) for name in names if name != "pelvis"]
    out = retarget(take, None, character, pairs, transfer="direction")
    world = out.world_positions()
    rest = character.rest_positions
    joints = {name: j for j, name in enumerate(names)}
    for side in ("left", "right"):
        knee, ankle, toe = joints[f"{side}_knee"], joints[f"{side}_ankle"], joints[f"{side}_foot"]
        np.testing.assert_allclose(np.linalg.norm(world[:, ankle] - world[:, knee], axis=1),
                                   np.linalg.norm(rest[ankle] - rest[knee]), rtol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(world[:, toe] - world[:, ankle], axis=1),
                                   np.linalg.norm(rest[toe] - rest[ankle]), rtol=1e-6)
    errors = likeness_errors(pos, world, joints)
    assert errors.max() < 1.0  # shins included (the last two bones)
    # without the IK step the ankles would stay where the root carries them
    shin = [name for name, _, _ in LIMB_BONES].index("shin L")
    still = likeness_errors(pos, out.skeleton.forward_kinematics(out.rotations, out.root_positions)[1], joints)
    assert still[:, shin].mean() > 5.0


def test_rest_keyframe_is_the_frame_posed_as_the_rest_pose(take):
    """A character whose rest pose is the performer's pose at frame 40 (turned to face
    +z) is keyed on frame 40."""
    from dataclasses import replace

    from animacy.retarget.chains import detect_chains

    pos = human_inputs(take)[0]
    forward = np.array([0.0, 0.0, 1.0])
    character = Skeleton(list(human.JOINTS), human.PARENTS.copy(), body_positions(pos, forward)[40])
    chains = replace(detect_chains(character), forward=forward)
    pairs = [(name, name) for name in human.JOINTS if name != "pelvis"]
    assert rest_keyframe(pos, character, pairs, chains) == 40
    assert rest_keyframe(pos[::-1], character, pairs, chains) == len(pos) - 41


def test_feet_stand_on_the_ground(avatar, take):
    from animacy.capture.ground import foot_contacts
    from animacy.pipeline import mapped_feet

    pairs = name_pairs(avatar.skeleton)
    pos = human_inputs(take)[0]
    contacts = foot_contacts(pos, take.fps)
    out = retarget(take, None, avatar.skeleton, pairs, foot_contacts=contacts)
    feet, columns = mapped_feet(pairs, avatar.skeleton)
    heights = out.world_positions()[:, feet, 1]
    ground = avatar.skeleton.rest_positions[feet, 1].min()
    stature = np.ptp(avatar.skeleton.rest_positions[:, 1])
    planted = contacts[:, columns]
    assert planted.any()
    lowest_planted = np.where(planted, heights, np.inf).min(axis=1)[planted.any(axis=1)]
    assert np.all(np.abs(lowest_planted - ground) < 0.01 * stature)
    assert np.all(heights.min(axis=1) > ground - 1e-9)  # never below the floor


def test_map_file_keeps_the_transfer_mode(tmp_path, avatar):
    pairs = name_pairs(avatar.skeleton)
    path = tmp_path / "map.json"
    write_map(path, pairs, 3, "keyframe")
    found = read_map_file(path, avatar.skeleton)
    assert (found.pairs, found.keyframe, found.transfer) == (pairs, 3, "keyframe")
    path.write_text(json.dumps({"pairs": [list(p) for p in pairs], "transfer": "sideways"}))
    with pytest.raises(InputError, match="transfer"):
        read_map_file(path, avatar.skeleton)


@pytest.mark.slow
def test_likeness_bench_quick(capsys):
    sys.path.insert(0, str(ROOT / "bench"))
    import likeness

    results = likeness.main(quick=True)
    assert results[("Xbot.glb", "direction")]["mean"] <= 8.0
    assert results[("rignet 17364", "direction")]["worst"] <= 15.0
    assert "keyframe" in capsys.readouterr().out
