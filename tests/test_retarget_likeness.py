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
from animacy.retarget.transfer import human_inputs, rest_keyframe, retarget
from animacy.skeleton import Skeleton

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def xbot(data_dir):
    rig, _ = read_gltf(data_dir / "characters" / "gltf" / "Xbot.glb")
    return rig


@pytest.fixture(scope="module")
def take(data_dir):
    """A Character Creator take (centimetres, 60 fps), 90 frames at 30 fps."""
    return read_bvh(data_dir / "mocap" / "cmu_cc" / "001_01.bvh").resample(30.0).slice(0, 90)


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


def test_rigged_characters_pair_by_name(data_dir, xbot):
    pairs = dict(name_pairs(xbot.skeleton))
    assert pairs["left_elbow"] == "mixamorig:LeftForeArm" and pairs["left_foot"] == "mixamorig:LeftToe_End"
    assert pairs["chest"] == "mixamorig:Spine2" and pairs["head"] == "mixamorig:Head"
    robot, _ = read_gltf(data_dir / "rigged" / "RobotExpressive.glb")
    robot_pairs = dict(name_pairs(robot.skeleton))
    assert robot_pairs["left_knee"] == "LowerLeg.L" and "left_ankle" not in robot_pairs  # Foot.L is an IK target
    cesium, _ = read_gltf(data_dir / "rigged" / "CesiumMan.glb")
    assert name_pairs(cesium.skeleton) is None  # no scheme: topology decides


@pytest.mark.parametrize("mode, limit", [("direction", 1.0), ("keyframe", None)])
def test_t_posed_character_shows_the_performer_pose_from_the_first_frame(xbot, take, mode, limit):
    pairs = name_pairs(xbot.skeleton)
    out = retarget(take, None, xbot.skeleton, pairs, transfer=mode)
    errors = likeness_errors(human_inputs(take)[0], out.world_positions(), named_joints(xbot.skeleton))
    if limit is not None:
        assert errors.max() < limit  # measured: 0.3° at most
    else:  # the key-frame delta keeps the T-pose's arms out by tens of degrees
        assert errors[:, :4].mean() > 20.0


def test_rest_keyframe_finds_the_pose_nearest_the_rest_pose(xbot, take):
    pos = human_inputs(take)[0]
    pairs = name_pairs(xbot.skeleton)
    key = rest_keyframe(pos, xbot.skeleton, pairs)
    t_posed = pos.copy()
    arms = [human.JOINTS.index(f"{s}_{p}") for s in ("left", "right") for p in ("elbow", "wrist")]
    for j in arms:  # frame 40: arms straight out sideways, as the T-posed Xbot's
        side = 1.0 if human.JOINTS[j].startswith("left") else -1.0
        shoulder = pos[40, human.JOINTS.index(human.JOINTS[j].split("_")[0] + "_shoulder")]
        t_posed[40, j] = shoulder + side * (0.28 if j % 3 == 0 else 0.52) * np.array([1.0, 0, 0])
    assert rest_keyframe(t_posed, xbot.skeleton, pairs) == 40 != key


def test_feet_stand_on_the_ground(xbot, take):
    from animacy.capture.ground import foot_contacts
    from animacy.pipeline import mapped_feet

    pairs = name_pairs(xbot.skeleton)
    pos = human_inputs(take)[0]
    contacts = foot_contacts(pos, take.fps)
    out = retarget(take, None, xbot.skeleton, pairs, foot_contacts=contacts)
    feet, columns = mapped_feet(pairs, xbot.skeleton)
    heights = out.world_positions()[:, feet, 1]
    ground = xbot.skeleton.rest_positions[feet, 1].min()
    stature = np.ptp(xbot.skeleton.rest_positions[:, 1])
    standing = contacts[:, columns].all(axis=1)
    assert standing.any()
    assert np.all(np.abs(heights[standing].min(axis=1) - ground) < 0.01 * stature)
    assert np.all(heights.min(axis=1) > ground - 1e-9)  # never below the floor


def test_map_file_keeps_the_transfer_mode(tmp_path, xbot):
    pairs = name_pairs(xbot.skeleton)
    path = tmp_path / "map.json"
    write_map(path, pairs, 3, "keyframe")
    found = read_map_file(path, xbot.skeleton)
    assert (found.pairs, found.keyframe, found.transfer) == (pairs, 3, "keyframe")
    path.write_text(json.dumps({"pairs": [list(p) for p in pairs], "transfer": "sideways"}))
    with pytest.raises(InputError, match="transfer"):
        read_map_file(path, xbot.skeleton)


@pytest.mark.slow
def test_likeness_bench_quick(capsys):
    sys.path.insert(0, str(ROOT / "bench"))
    import likeness

    results = likeness.main(quick=True)
    assert results[("Xbot.glb", "direction")]["mean"] <= 8.0
    assert results[("rignet 17364", "direction")]["worst"] <= 15.0
    assert "keyframe" in capsys.readouterr().out
