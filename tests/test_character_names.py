"""``--names`` on the characters animacy writes (``retarget``, ``animate``, ``rig``): a humanoid's
skeleton under Mixamo, Unreal, Unity or VRM bone names, against the tools' published lists."""
from __future__ import annotations

import numpy as np
import pygltflib
import pytest
from test_export_names import REFERENCE

from animacy import rotations
from animacy.cli import main
from animacy.errors import InputError
from animacy.io.bvh import read_bvh
from animacy.io.gltf import read_gltf
from animacy.motion import Motion
from animacy.pipeline import load_character
from animacy.retarget.chains import detect_chains
from animacy.retarget.naming import character_naming

#: Per naming: hips, neck, head, left upper leg, lower leg, foot, upper arm, hand.
BODY = {
    "mixamo": ["mixamorig:" + n for n in "Hips Neck Head LeftUpLeg LeftLeg LeftFoot LeftArm LeftHand".split()],
    "unreal": "pelvis neck_01 head thigh_l calf_l foot_l upperarm_l hand_l".split(),
    "unity": "Hips Neck Head LeftUpperLeg LeftLowerLeg LeftFoot LeftUpperArm LeftHand".split(),
    "vrm": "hips neck head leftUpperLeg leftLowerLeg leftFoot leftUpperArm leftHand".split(),
}
NAMINGS = list(REFERENCE)


def _retarget(data_dir, out, names: str, character: str = "17364", bvh=None) -> int:
    rignet = data_dir / "rignet"
    extra = [] if bvh is None else ["--bvh", str(bvh)]
    return main(["retarget", str(data_dir / "mocap" / "cmu_131_02_scaled.bvh"), str(rignet / f"{character}_ori.obj"),
                 "--rig", str(rignet / f"{character}_ori_rig.txt"), "-o", str(out), "--names", names, *extra])


def _is_below(skeleton, ancestor: str, joint: str) -> bool:
    j, a = skeleton.index(joint), skeleton.index(ancestor)
    while j >= 0 and j != a:
        j = int(skeleton.parents[j])
    return j == a


@pytest.mark.parametrize("names", NAMINGS)
def test_extracted_humanoid_gets_every_published_bone(data_dir, tmp_path, names):
    out, bvh = tmp_path / "human.glb", tmp_path / "human.bvh"
    assert _retarget(data_dir, out, names, bvh=bvh) == 0
    rig, clips = read_gltf(out)
    skeleton = rig.skeleton
    assert set(REFERENCE[names]) <= set(skeleton.names)
    assert set(REFERENCE[names]) <= set(read_bvh(bvh).skeleton.names)
    hips, neck, head, upper_leg, lower_leg, foot, upper_arm, hand = BODY[names]
    for top, down in ((hips, neck), (neck, head), (hips, upper_leg), (upper_leg, lower_leg), (lower_leg, foot),
                      (hips, upper_arm), (upper_arm, hand)):
        assert _is_below(skeleton, top, down), (top, down)
    assert not _is_below(skeleton, neck, upper_arm)  # the arms hang from the chest, not the neck
    height = {n: skeleton.rest_positions[skeleton.index(n), 1] for n in BODY[names]}
    assert height[hips] < height[neck] < height[head]
    assert height[upper_leg] > height[lower_leg] > height[foot]
    (motion,) = clips.values()
    # Read as Blender reads position channels (the whole local translation): the same pose.
    back = read_bvh(bvh, position_channels="replace")
    columns = [back.skeleton.index(n) for n in skeleton.names]
    size = np.ptp(skeleton.rest_positions, axis=0).max()
    np.testing.assert_allclose(back.world_positions()[:, columns], motion.world_positions(), atol=1e-6 * size)


def _character(data_dir, name: str = "17364"):
    rig = load_character(data_dir / "rignet" / f"{name}_ori.obj", data_dir / "rignet" / f"{name}_ori_rig.txt")
    return rig, detect_chains(rig.skeleton, rig.vertices)


@pytest.mark.parametrize("names", NAMINGS)
@pytest.mark.parametrize("stretch, extracted", [(False, False), (True, False), (False, True)])
def test_joints_keep_their_world_pose(data_dir, names, stretch, extracted):
    rig, chains = _character(data_dir)
    skeleton = rig.skeleton
    if extracted:  # the skeleton animacy extracts from this mesh hangs from its right arm: re-rooted at its hips
        from animacy.rigging.skeleton_extraction import extract_skeleton

        skeleton = extract_skeleton(rig.vertices, rig.faces)
        chains = detect_chains(skeleton, rig.vertices)
    rng = np.random.default_rng(0)
    frames = 5
    local = rotations.normalize(rng.normal(size=(frames, skeleton.num_joints, 4)))
    offsets = None
    if stretch:  # bones that change length per frame
        offsets = skeleton.offsets()[None] * rng.uniform(0.8, 1.2, size=(frames, skeleton.num_joints, 1))
    motion = Motion(skeleton, local, rng.normal(size=(frames, 3)), 30.0, offsets)
    naming = character_naming(skeleton, chains, names)
    assert (naming.root is None) == (not extracted)
    named = naming.motion(motion)
    assert named.skeleton.names[: skeleton.num_joints] == naming.names
    (rot, pos), (want_rot, want_pos) = named.world(), motion.world()
    np.testing.assert_allclose(pos[:, : skeleton.num_joints], want_pos, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(rot[:, : skeleton.num_joints] * want_rot, axis=-1)), 1.0, atol=1e-9)
    if not extracted:
        weights = naming.weights(rig.weights)
        assert weights.shape == (rig.num_vertices, named.skeleton.num_joints)
        assert weights[:, skeleton.num_joints:].nnz == 0  # the added bones move no vertex


@pytest.mark.parametrize("character", ["15446", "2982"])  # RigNet quadrupeds
def test_a_quadruped_is_one_error_and_no_file(data_dir, tmp_path, capsys, character):
    out = tmp_path / "q.glb"
    assert _retarget(data_dir, out, "unreal", character) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert lines == ["error: --names: the character is not a humanoid biped (its body: quadruped), so it has no "
                     "human bones to name after unreal"]
    assert not out.exists()


def test_an_unknown_naming_is_refused_before_any_work(data_dir, tmp_path, capsys):
    assert _retarget(data_dir, tmp_path / "x.glb", "blender") == 2
    assert "error: --names: unknown naming 'blender'" in capsys.readouterr().err
    rig, chains = _character(data_dir)
    with pytest.raises(InputError, match="unknown naming"):
        character_naming(rig.skeleton, chains, "blender")


@pytest.mark.parametrize("names", ["mixamo", "unity", "vrm"])
def test_a_rigged_character_has_its_own_joints_renamed_and_nothing_else(data_dir, tmp_path, names):
    source = data_dir / "characters" / "gltf" / "Soldier.glb"
    out = tmp_path / "soldier.glb"
    assert main(["retarget", str(data_dir / "mocap" / "cmu_131_02_scaled.bvh"), str(source), "-o", str(out),
                 "--names", names]) == 0
    before, after = pygltflib.GLTF2().load(str(source)), pygltflib.GLTF2().load(str(out))
    joints = set(after.skins[0].joints)
    assert after.skins[0].joints == before.skins[0].joints  # the same joints, no bone added
    assert set(REFERENCE[names]) <= {after.nodes[j].name for j in joints}
    assert len(after.nodes) == len(before.nodes)
    assert [n.name for i, n in enumerate(after.nodes) if i not in joints] == \
           [n.name for i, n in enumerate(before.nodes) if i not in joints]
    assert [m.name for m in after.meshes] == [m.name for m in before.meshes]
    assert [m.name for m in after.materials] == [m.name for m in before.materials]


def test_a_rigged_character_lacking_a_required_bone_says_which(data_dir, tmp_path, capsys):
    out = tmp_path / "soldier.glb"
    assert main(["retarget", str(data_dir / "mocap" / "cmu_131_02_scaled.bvh"),
                 str(data_dir / "characters" / "gltf" / "Soldier.glb"), "-o", str(out), "--names", "unreal"]) == 2
    assert "error: --names: the character's skeleton has no root (required by unreal)" in capsys.readouterr().err
    assert not out.exists()


def test_rerooting_keeps_every_joints_world_rotation_and_position(data_dir):
    from animacy.retarget.naming import rerooted, rerooted_motion

    rig, _ = _character(data_dir)
    skeleton = rig.skeleton
    rng = np.random.default_rng(1)
    motion = Motion(skeleton, rotations.normalize(rng.normal(size=(4, skeleton.num_joints, 4))),
                    rng.normal(size=(4, 3)), 30.0)
    wrist = skeleton.index("joint_22")  # a hand: the arm's links reverse
    moved = rerooted_motion(motion, rerooted(skeleton, wrist))
    assert moved.skeleton.root == wrist and moved.skeleton.names == skeleton.names
    (rot, pos), (want_rot, want_pos) = moved.world(), motion.world()
    np.testing.assert_allclose(pos, want_pos, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(rot * want_rot, axis=-1)), 1.0, atol=1e-9)


@pytest.mark.parametrize("names", NAMINGS)
def test_rig_command_names_an_extracted_skeleton_rooted_at_its_hips(data_dir, tmp_path, names):
    # The extracted skeleton of this mesh hangs from its right arm; the written one from its hips.
    out = tmp_path / "rig.glb"
    assert main(["rig", str(data_dir / "rignet" / "17364_ori.obj"), "-o", str(out), "--names", names]) == 0
    rig, _ = read_gltf(out)
    assert set(REFERENCE[names]) <= set(rig.skeleton.names)
    assert rig.skeleton.names[rig.skeleton.root] == REFERENCE[names][0]  # Hips, or Unreal's root
    assert np.allclose(rig.weights.sum(axis=1), 1.0)


def test_rig_command_refuses_a_legless_mesh(data_dir, tmp_path, capsys):
    out = tmp_path / "rig.glb"
    assert main(["rig", str(data_dir / "meshes" / "libigl_arm.obj"), "-o", str(out), "--names", "vrm"]) == 2
    assert "error: --names: the character is not a humanoid biped (its body: legless)" in capsys.readouterr().err
    assert not out.exists()


def test_rig_command_names_homer_whose_legs_stand_close(data_dir, tmp_path):
    # Homer's extracted skeleton had no legs (bridged into one slab) until narrow gaps
    # were reopened; he is now a biped with every VRM limb bone.
    from animacy.io.skeleton_files import read_skeleton

    out = tmp_path / "homer.json"
    assert main(["rig", str(data_dir / "meshes" / "c3d_homer.obj"), "-o", str(out), "--names", "vrm"]) == 0
    names = set(read_skeleton(out)[0].names)
    assert {"hips", "leftUpperLeg", "rightUpperLeg", "leftFoot", "rightFoot", "leftHand", "rightHand", "head"} <= names


@pytest.mark.blender
@pytest.mark.slow
def test_blender_imports_a_named_character_bvh_and_fbx(data_dir, tmp_path):
    from test_export_names import _blender_axes

    from animacy.eval.blender import run_blender_script

    frame, files = 9, {}
    for names, suffix in (("unreal", ".fbx"), ("mixamo", ".bvh"), ("unity", ".bvh")):
        glb = tmp_path / f"{names}.glb"
        out = tmp_path / f"{names}{suffix}"
        if suffix == ".fbx":
            assert _retarget(data_dir, out, names) == 0
            assert _retarget(data_dir, glb, names) == 0
        else:
            assert _retarget(data_dir, glb, names, bvh=out) == 0
        files[str(out)] = (names, glb)
    report = run_blender_script("tests/blender_export_inspect.py", frame, *files, timeout=300)
    for path, (names, glb) in files.items():
        got = report[path]
        assert set(REFERENCE[names]) <= set(got["bones"]), path
        rig, clips = read_gltf(glb)
        (motion,) = clips.values()
        want = _blender_axes(motion.world_positions())
        hips, *_, hand = BODY[names]
        size = np.ptp(rig.skeleton.rest_positions, axis=0).max()
        for f in (0, frame):  # the FBX is keyed at the clip's own rate, as the BVH
            heads = got["poses"][str(f)]["heads"]
            for bone in (hips, hand):
                np.testing.assert_allclose(heads[bone], want[f, rig.skeleton.index(bone)],
                                           atol=2e-3 * size, err_msg=f"{path} {bone} frame {f}")


def test_a_biped_with_two_joint_legs_says_which_bones_it_lacks(data_dir, tmp_path, capsys):
    out = tmp_path / "b.glb"
    assert _retarget(data_dir, out, "vrm", "1347") == 2  # its legs are a hip and a foot tip
    assert "error: --names: found no left hip, left knee, left ankle, right hip" in capsys.readouterr().err
    assert not out.exists()
