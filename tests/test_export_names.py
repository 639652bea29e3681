"""Engine-ready human skeletons (animacy.io.bone_names): names, inserted bones, root motion, Blender import."""
from __future__ import annotations

import numpy as np
import pytest

from animacy import rotations
from animacy.capture.rotations_from_joints import human_skeleton
from animacy.errors import InputError
from animacy.eval.blender import run_blender_script
from animacy.io.bone_names import NAMINGS, ExportOptions
from animacy.io.bvh import read_bvh, write_bvh_sections
from animacy.motion import Motion

#: The tools' published humanoid bone lists (body, no fingers), independent of the module's tables.
REFERENCE = {
    # Mixamo auto-rigger skeleton (mixamorig: namespace)
    "mixamo": ["mixamorig:" + n for n in (
        "Hips Spine Spine1 Spine2 Neck Head LeftShoulder LeftArm LeftForeArm LeftHand RightShoulder RightArm "
        "RightForeArm RightHand LeftUpLeg LeftLeg LeftFoot LeftToeBase RightUpLeg RightLeg RightFoot RightToeBase").split()],
    # UE4 mannequin SK_Mannequin body bones
    "unreal": ("root pelvis spine_01 spine_02 spine_03 neck_01 head clavicle_l upperarm_l lowerarm_l hand_l clavicle_r "
               "upperarm_r lowerarm_r hand_r thigh_l calf_l foot_l ball_l thigh_r calf_r foot_r ball_r").split(),
    # Unity HumanBodyBones: the Avatar's required bones plus Chest, Neck, Toes
    "unity": ("Hips Spine Chest Neck Head LeftUpperArm LeftLowerArm LeftHand RightUpperArm RightLowerArm RightHand "
              "LeftUpperLeg LeftLowerLeg LeftFoot LeftToes RightUpperLeg RightLowerLeg RightFoot RightToes").split(),
    # VRM 0.x humanoid: its 17 required bones plus the toes
    "vrm": ("hips spine chest neck head leftUpperArm leftLowerArm leftHand rightUpperArm rightLowerArm rightHand "
            "leftUpperLeg leftLowerLeg leftFoot leftToes rightUpperLeg rightLowerLeg rightFoot rightToes").split(),
}
LENGTHS = np.array([0.52, 0.21, 0.36, 0.25, 0.29, 0.25, 0.43, 0.42, 0.19])  # BONE_NAMES order


def walking_motion(frames: int = 12) -> Motion:
    """The schema skeleton walking forward (+z) with bobbing hips and bent joints."""
    skeleton = human_skeleton(LENGTHS)
    rng = np.random.default_rng(3)
    euler = rng.uniform(-35, 35, size=(frames, skeleton.num_joints, 3))
    from scipy.spatial.transform import Rotation

    local = Rotation.from_euler("ZYX", euler.reshape(-1, 3), degrees=True).as_quat().reshape(frames, -1, 4)
    t = np.arange(frames) / 30.0
    root = skeleton.rest_positions[0] + np.stack([0.2 * np.sin(3 * t), 0.03 * np.sin(12 * t), 1.3 * t], axis=1)
    return Motion(skeleton, rotations.normalize(local), root, 30.0)


@pytest.mark.parametrize("names", list(NAMINGS))
def test_every_published_bone_is_written(names):
    written = ExportOptions(names).skeleton(human_skeleton(LENGTHS)).names
    missing = [b for b in REFERENCE[names] if b not in written]
    assert not missing, f"{names}: missing {missing}"
    assert set(NAMINGS[names].required) <= set(written)


@pytest.mark.parametrize("names", [None, *NAMINGS])
@pytest.mark.parametrize("root_motion", [None, "in-place", "root-bone", "object"])
def test_joints_keep_their_world_positions(names, root_motion):
    human = walking_motion()
    export = ExportOptions(names, root_motion)
    exported = export.apply(human)
    naming = NAMINGS[names].bones if names else {n: n for n in human.skeleton.names}
    where = [exported.skeleton.names.index(naming[n]) for n in human.skeleton.names]
    got = exported.world_positions()[:, where]
    want = human.world_positions()
    if root_motion in ("in-place", "object"):  # the horizontal travel is gone (object: moved to the armature object)
        travel = human.root_positions - human.skeleton.rest_positions[0]
        travel[:, 1] = 0.0
        want = want - travel[:, None]
        assert np.allclose(exported.world_positions()[:, where[0], [0, 2]], human.skeleton.rest_positions[0][[0, 2]])
    assert np.allclose(got, want, atol=1e-9)
    if export.root_bone is not None:
        assert exported.skeleton.names[exported.skeleton.root] == "root"
        assert np.allclose(exported.root_positions[:, 1], 0.0)  # on the ground
        moving = np.ptp(exported.root_positions[:, [0, 2]], axis=0).max() > 0.1
        assert moving == (root_motion == "root-bone")


def test_rest_is_a_t_pose_with_inserted_bones_on_their_chains():
    skeleton = ExportOptions("unreal").skeleton(human_skeleton(LENGTHS))
    rest = dict(zip(skeleton.names, skeleton.rest_positions))
    arm = np.array([rest[n] for n in ("clavicle_l", "upperarm_l", "lowerarm_l", "hand_l")])
    assert np.allclose(arm[:, 1], arm[0, 1]) and np.all(np.diff(arm[:, 0]) > 0)  # horizontal, out along +x (the left)
    leg = np.array([rest[n] for n in ("thigh_r", "calf_r", "foot_r")])
    assert np.allclose(leg[:, [0, 2]], leg[0, [0, 2]]) and np.all(np.diff(leg[:, 1]) < 0)  # straight down
    parent = {n: skeleton.names[p] for n, p in zip(skeleton.names, skeleton.parents) if p >= 0}
    assert parent["upperarm_l"] == "clavicle_l" and parent["clavicle_l"] == "spine_03" and parent["neck_01"] == "spine_03"
    assert parent["pelvis"] == "root"


def test_bvh_of_root_bone_mode_reads_back_as_blender_reads_it(tmp_path):
    human = walking_motion()
    export = ExportOptions("mixamo", "root-bone")
    path = tmp_path / "walk.bvh"
    write_bvh_sections([export.apply(human.slice(0, 5)), export.apply(human.slice(5, 12))], path,
                       moving=export.moving_joints(human.skeleton), position_channels="replace")
    back = read_bvh(path, position_channels="replace")
    want = export.apply(human)
    where = [back.skeleton.index(n) for n in want.skeleton.names]  # the file adds End Sites
    assert np.allclose(back.world_positions()[:, where], want.world_positions(), atol=1e-6)
    assert "CHANNELS 6" in path.read_text().split("mixamorig:Hips")[1].split("\n")[3]


def test_bad_options_are_one_clear_error(tmp_path):
    with pytest.raises(InputError, match="unknown naming 'blender'"):
        ExportOptions.parse("blender", None)
    with pytest.raises(InputError, match="unknown mode"):
        ExportOptions.parse(None, "hips")
    with pytest.raises(InputError, match="BVH does not have"):
        ExportOptions.parse("unreal", "object", tmp_path / "out.bvh")
    assert ExportOptions.parse("unreal", "object", tmp_path / "out.fbx").root_motion == "object"


def _blender_axes(p: np.ndarray) -> np.ndarray:
    """animacy's y-up positions in Blender's Z-up axes (the BVH/FBX importers' -Z forward, Y up)."""
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def import_checks(got: dict, export: ExportOptions, human: Motion, frame: int) -> dict[str, bool]:
    """What Blender's import of ``human`` written with ``export`` must show
    (:file:`blender_export_inspect.py`'s report ``got`` of that file, frames 0 and ``frame``):
    check → passed (None: not applicable to this file)."""
    naming = NAMINGS[export.names]
    rest = got["rest"]
    arm = np.array([rest[naming.bones[j]] for j in ("left_shoulder", "left_elbow", "left_wrist")])
    want_world = _blender_axes(human.world_positions())
    placed, grounded = True, None if export.root_bone is None else True
    for f in (0, frame):
        heads = got["poses"][str(f)]["heads"]
        want = want_world[f, [0, human.skeleton.index("left_wrist")]]
        if export.root_motion == "in-place":
            travel = _blender_axes(human.root_positions[f] - human.skeleton.rest_positions[0])
            travel[2] = 0.0
            want = want - travel
        placed &= bool(np.allclose([heads[naming.bones["pelvis"]], heads[naming.bones["left_wrist"]]], want, atol=2e-3))
        if grounded is not None:
            grounded &= abs(heads["root"][2]) < 1e-4
    obj = np.array([got["poses"][str(f)]["object"] for f in (0, frame)])
    travels = np.linalg.norm(obj[1] - obj[0]) > 0.1
    return {
        "every reference bone": set(REFERENCE[export.names]) <= set(got["bones"]),
        "arms in a T": bool(np.allclose(arm[:, 2], arm[0, 2], atol=1e-4) and np.all(np.diff(arm[:, 0]) > 0)),
        "hips and wrist placed (2 mm)": placed,
        "root bone on the ground": grounded,
        "object travels only for object": travels if export.root_motion == "object" else bool(np.allclose(obj, 0.0, atol=1e-6)),
    }


def export_files(folder, human: Motion, fbx: list[tuple[str, str | None]]) -> dict[str, ExportOptions]:
    """``human`` written as a BVH for every naming in place, with its travel on the hips and
    on a root bone, and as an FBX for each ``(naming, root motion)`` of ``fbx``: path → options."""
    from animacy.io.motion_fbx import write_motion_fbx

    files = {}
    for names in NAMINGS:
        for root_motion in (None, "in-place", "root-bone"):
            export = ExportOptions(names, root_motion)
            path = folder / f"{names}_{root_motion}.bvh"
            write_bvh_sections([export.apply(human)], path, moving=export.moving_joints(human.skeleton),
                               position_channels="replace")
            files[str(path)] = export
    for names, root_motion in fbx:
        export = ExportOptions(names, root_motion)
        path = folder / f"{names}_{root_motion}.fbx"
        write_motion_fbx([human], path, export)
        files[str(path)] = export
    return files


#: The FBX files of the Blender import test: a root bone and the armature object's travel.
TEST_FBX = [("unreal", "root-bone"), ("mixamo", "object")]


@pytest.mark.blender
def test_blender_imports_every_naming_and_root_motion(tmp_path):
    human, frame = walking_motion(), 9
    files = export_files(tmp_path, human, TEST_FBX)
    report = run_blender_script("tests/blender_export_inspect.py", frame, *files, timeout=300)
    for path, export in files.items():
        failed = [check for check, ok in import_checks(report[path], export, human, frame).items() if ok is False]
        assert not failed, f"{path}: {failed}"


@pytest.mark.blender
@pytest.mark.slow
def test_bench_quick_every_naming_and_import_passes():
    from conftest import load_bench

    result = load_bench("export_names").main(["--quick"])
    assert all(not row["missing"] for row in result["names"].values())
    assert len(result["imports"]) == 3 * len(NAMINGS) + len(TEST_FBX)
    assert all(ok is not False for checks in result["imports"].values() for ok in checks.values())
