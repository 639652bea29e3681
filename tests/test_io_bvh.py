import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from animacy import InputError, Motion, Skeleton
from animacy import rotations as R
from animacy.eval.blender import BlenderUnavailable, run_blender_script
from animacy.io.bvh import read_bvh, write_bvh, write_bvh_sections

from conftest import assert_refused

TINY = """HIERARCHY
ROOT root
{
\tOFFSET 1 2 3
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT arm
\t{
\t\tOFFSET 0 1 0
\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 1 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.04
0 0 0 0 0 0 0 0 0 0 0 0
10 20 30 90 90 0 0.5 0 0 0 0 90
"""


def write(tmp_path, text, name="m.bvh"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_tiny_file_intrinsic_order_and_translations(tmp_path):
    motion, orders = read_bvh(write(tmp_path, TINY), return_rotation_orders=True)
    assert motion.skeleton.names == ["root", "arm", "arm_end"]
    assert orders == {"root": "ZXY", "arm": "ZYX"}
    assert motion.fps == 25.0
    np.testing.assert_allclose(motion.skeleton.rest_positions, [[1, 2, 3], [1, 3, 3], [1, 4, 3]])
    pos = motion.world_positions()
    np.testing.assert_allclose(pos[0], motion.skeleton.rest_positions, atol=1e-12)
    # Frame 1: root at offset + channels; R_root = Rz(90)·Rx(90) (intrinsic, channel
    # order) maps +y to +z; the arm is moved by its own position channel along x first.
    np.testing.assert_allclose(pos[1, 0], [11, 22, 33], atol=1e-9)
    arm = np.array([11, 22, 33]) + R.to_matrix(motion.rotations[1, 0]) @ np.array([0.5, 1, 0])
    np.testing.assert_allclose(pos[1, 1], arm, atol=1e-9)
    np.testing.assert_allclose(R.to_matrix(motion.rotations[1, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    # Arm: Rx(90) about its own frame; the end site (0,1,0) goes to root-frame (0,0,1) -> world
    np.testing.assert_allclose(pos[1, 2] - pos[1, 1], R.to_matrix(motion.rotations[1, 0]) @ [0, 0, 1], atol=1e-9)
    assert motion.offsets is not None
    np.testing.assert_allclose(motion.offsets[1, 1], [0.5, 1, 0])


def test_tiny_file_round_trip_keeps_translations(tmp_path):
    motion, orders = read_bvh(write(tmp_path, TINY), return_rotation_orders=True)
    out = tmp_path / "out.bvh"
    write_bvh(motion, out, orders)
    again, again_orders = read_bvh(out, return_rotation_orders=True)
    assert again_orders == orders
    assert again.skeleton.names == motion.skeleton.names
    np.testing.assert_allclose(again.world_positions(), motion.world_positions(), atol=1e-9)
    # the root is written with a zero OFFSET: the rest pose moves, the motion does not
    np.testing.assert_allclose(again.skeleton.rest_positions, motion.skeleton.rest_positions - [1, 2, 3])


def test_position_channels_replacing_offsets(tmp_path):
    motion = read_bvh(write(tmp_path, TINY), position_channels="replace")
    pos = motion.world_positions()
    # Blender's reading: channels are the whole local translation
    np.testing.assert_allclose(pos[0, 0], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pos[1, 0], [10, 20, 30], atol=1e-9)
    np.testing.assert_allclose(pos[1, 1], [10, 20, 30] + R.to_matrix(motion.rotations[1, 0]) @ [0.5, 0, 0], atol=1e-9)
    with pytest.raises(InputError, match="'add' or 'replace'"):
        read_bvh(write(tmp_path, TINY), position_channels="absolute")


@pytest.mark.parametrize("name,frames", [("cmu_131_01_scaled.bvh", 995), ("cmu_131_02_scaled.bvh", 1248)])
def test_cmu_files_read_and_round_trip(data_dir, tmp_path, name, frames):
    motion, orders = read_bvh(data_dir / "mocap" / name, return_rotation_orders=True)
    skel = motion.skeleton
    assert motion.num_frames == frames and motion.fps == 120.0
    assert skel.num_joints == 38 and skel.names[skel.root] == "Hips"
    assert {"Head_end", "LeftToe_end", "RightToe_end", "LFingers_end", "LHipJoint"} <= set(skel.names)
    assert orders["LeftHip"] == "ZYX" and orders["LeftShoulder"] == "ZXY" and orders["Hips"] == "ZYX"
    assert motion.offsets is None
    np.testing.assert_allclose(skel.offsets()[skel.index("LeftKnee")], [0.140731, -0.386656, 0.0])
    pos = motion.world_positions()
    # an upright walk in metres: the head top stays about a rest-pose height (1.37 m)
    # above the lower toe tip, which stays near the floor
    toes = pos[:, [skel.index("LeftToe_end"), skel.index("RightToe_end")], 1].min(axis=1)
    height = pos[:, skel.index("Head_end"), 1] - toes
    rest_height = skel.rest_positions[skel.index("Head_end"), 1] - skel.rest_positions[skel.index("LeftToe_end"), 1]
    assert 0.95 < np.median(height) / rest_height < 1.1
    assert np.ptp(np.percentile(toes, [5, 95])) < 0.15
    first = [float(v) for v in (data_dir / "mocap" / name).read_text().split("Frame Time:")[1].split("\n")[1].split()[:3]]
    np.testing.assert_allclose(motion.root_positions[0], first)
    for order in (orders, "ZYX", "XYZ"):
        out = tmp_path / "out.bvh"
        write_bvh(motion, out, order)
        for reading in ("add", "replace"):  # written files read the same either way
            again = read_bvh(out, position_channels=reading)
            assert again.skeleton.names == skel.names
            assert np.abs(again.world_positions() - pos).max() < 1e-6


def test_leaf_joints_of_other_sources_survive(tmp_path):
    skel = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], [[0, 1, 0], [0, 0.5, 0], [0, 0, 0.2]])
    rot = R.normalize(np.random.default_rng(0).normal(size=(4, 3, 4)))
    motion = Motion(skel, rot, np.random.default_rng(1).normal(size=(4, 3)), 30)
    out = tmp_path / "leaf.bvh"
    write_bvh(motion, out)
    again = read_bvh(out)
    assert again.skeleton.names == ["hip", "knee", "foot", "foot_end"]
    np.testing.assert_allclose(again.world_positions()[:, :3], motion.world_positions(), atol=1e-7)
    # the leaf's own rotation is kept (it matters for skinning)
    assert np.all(R.angle(R.multiply(R.inverse(again.rotations[:, 2]), rot[:, 2])) < 1e-7)


BAD = {
    "empty": ("", "empty"),
    "no_hierarchy": ("ROOT a\n{\n}\nMOTION\n", "HIERARCHY"),
    "no_motion": (TINY.split("MOTION")[0], "no MOTION"),
    "truncated_hierarchy": ("HIERARCHY\nROOT a\n{\n\tOFFSET 0 0\n", "line 4"),
    "bad_offset": (TINY.replace("OFFSET 0 1 0\n\t\tCHANNELS", "OFFSET 0 x 0\n\t\tCHANNELS"), "line 8: OFFSET value is not a number"),
    "bad_channel_name": (TINY.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation"), "line 5"),
    "short_row": (TINY.replace("10 20 30 90 90 0 0.5 0 0 0 0 90", "10 20 30 90 90 0 0.5 0 0 0 0"), "line 20: frame 1 has 11 values"),
    "non_numeric": (TINY.replace("10 20 30 90", "10 abc 30 90"), "line 20: frame 1 has a non-numeric value 'abc'"),
    "nan": (TINY.replace("10 20 30 90", "10 nan 30 90"), "line 20"),
    "too_few_frames": (TINY.replace("Frames: 2", "Frames: 3"), "declares 3"),
    "huge_frame_count": (TINY.replace("Frames: 2", "Frames: 99999999999999"), "line 17: 'Frames:' declares 99999999999999 frames but only 2 lines follow"),
    "blank_frame_line": (TINY.replace("0 0 0 0 0 0 0 0 0 0 0 0\n", "\n"), "file ends after 1 frames"),
    "too_many_frames": (TINY.replace("Frames: 2", "Frames: 1"), "line 20: more frame lines"),
    "bad_frame_time": (TINY.replace("Frame Time: 0.04", "Frame Time: 0"), "line 18"),
    "no_frames_header": (TINY.replace("Frames: 2", "Framez 2"), "line 17"),
    "duplicate_names": (TINY.replace("JOINT arm", "JOINT root"), "used twice"),
    "two_roots": (TINY.split("MOTION")[0] + "ROOT b\n{\n}\nMOTION\nFrames: 1\nFrame Time: 1\n0\n", "second ROOT"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_name_file_and_line(tmp_path, case):
    text, expected = BAD[case]
    path = write(tmp_path, text, f"{case}.bvh")
    assert_refused(read_bvh, path, expected)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_bvh(tmp_path / "nope.bvh")
    path = tmp_path / "noise.bvh"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 2000, dtype=np.uint8).tobytes())
    with pytest.raises(InputError):
        read_bvh(path)


def test_end_site_names_never_clash(tmp_path):
    text = TINY.replace("End Site", "JOINT arm_end\n\t\t{\n\t\tOFFSET 0 0 1\n\t\tCHANNELS 0\n\t\tEnd Site\n\t\t{\n\t\tOFFSET 0 0 2\n\t\t}\n\t\t}\n\t\tEnd Site")
    names = read_bvh(write(tmp_path, text)).skeleton.names
    assert names == ["root", "arm", "arm_end", "arm_end_end", "arm_end2"]


def test_write_rejects_unwritable_names(tmp_path):
    skel = Skeleton(["a", "b{"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(InputError, match="cannot hold the joint name 'b{'"):
        write_bvh(Motion(skel, R.identity((1, 2)), np.zeros((1, 3)), 30), tmp_path / "x.bvh")


def test_write_rejects_bad_order_and_leaves_no_file(tmp_path, data_dir):
    motion = read_bvh(data_dir / "mocap" / "cmu_131_01_scaled.bvh").slice(0, 3)
    out = tmp_path / "x.bvh"
    with pytest.raises(InputError, match="permutation"):
        write_bvh(motion, out, "XXY")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_sections_write_the_same_file_as_the_whole_motion(tmp_path, data_dir):
    motion, orders = read_bvh(data_dir / "mocap" / "cmu_131_01_scaled.bvh", return_rotation_orders=True)
    whole, parts = tmp_path / "whole.bvh", tmp_path / "parts.bvh"
    write_bvh(motion, whole, orders)
    write_bvh_sections((motion.slice(s, min(s + 100, motion.num_frames)) for s in range(0, motion.num_frames, 100)),
                       parts, orders)
    assert parts.read_bytes() == whole.read_bytes()
    assert read_bvh(parts).num_frames == motion.num_frames == 995


def test_sections_refuse_mixed_input_and_a_failing_source_leaves_the_old_file(tmp_path, data_dir):
    motion = read_bvh(data_dir / "mocap" / "cmu_131_01_scaled.bvh").slice(0, 20)
    out = tmp_path / "x.bvh"
    out.write_text("previous")
    other_rate = Motion(motion.skeleton, motion.rotations, motion.root_positions, 60.0)
    moved = Motion(motion.skeleton, motion.rotations, motion.root_positions, motion.fps,
                   offsets=motion.skeleton.offsets()[None].repeat(20, 0) + 0.1)
    for second, problem in ((other_rate, "frame rate"), (moved, "position channels")):
        with pytest.raises(ValueError, match=problem):
            write_bvh_sections([motion, second], out)

    def failing():
        yield motion
        raise InputError("clip.mp4", "no person was detected")

    with pytest.raises(InputError, match="no person"):
        write_bvh_sections(failing(), out)
    with pytest.raises(ValueError, match="at least one"):
        write_bvh_sections([], out)
    assert out.read_text() == "previous" and [p.name for p in tmp_path.iterdir()] == ["x.bvh"]


BLENDER_SCRIPT = """
import builtins, json, sys
import bpy
_open = builtins.open  # Blender 3.4's BVH importer opens with mode 'rU' (gone in Python 3.11)
builtins.open = lambda f, mode="r", *a, **k: _open(f, mode.replace("U", ""), *a, **k)
bvh, frames = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=bvh, frame_start=1, use_fps_scale=False, rotate_mode="NATIVE")
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
result = {}
for f in json.loads(frames):
    bpy.context.scene.frame_set(f + 1)
    result[f] = {b.name: [list(arm.matrix_world @ b.head), list(arm.matrix_world @ b.tail)] for b in arm.pose.bones}
print("RESULT " + json.dumps(result))
"""


def to_y_up(v: list[float]) -> np.ndarray:
    """Blender's Z-up import of a Y-up file maps (x, y, z) to (x, -z, y); undo it."""
    return np.array([v[0], v[2], -v[1]])


@pytest.mark.blender
def test_positions_match_blender_importer(data_dir, tmp_path):
    """Blender's own BVH importer (Z-up) poses the file, and our ZYX re-export, the same way."""
    source = data_dir / "mocap" / "cmu_131_01_scaled.bvh"
    motion = read_bvh(source)
    written = tmp_path / "zyx.bvh"
    write_bvh(motion, written, "ZYX")
    script = tmp_path / "pose.py"
    script.write_text(BLENDER_SCRIPT)
    frames = [0, 321, 994]
    truth = motion.world_positions()
    skel = motion.skeleton
    for bvh in (source, written):
        try:
            posed = run_blender_script(script, bvh, json.dumps(frames), timeout=300)
        except BlenderUnavailable as err:
            pytest.fail(str(err))
        for f in frames:
            # every joint but the 7 End Sites is a bone
            assert sorted(posed[str(f)]) == sorted(n for n in skel.names if not n.endswith("_end"))
            for name, (head, tail) in posed[str(f)].items():
                np.testing.assert_allclose(to_y_up(head), truth[f, skel.index(name)], atol=2e-6)
                ends = [c for c in skel.children(skel.index(name)) if skel.names[c].endswith("_end")]
                if ends:  # an End Site is the tail of its parent's bone
                    np.testing.assert_allclose(to_y_up(tail), truth[f, ends[0]], atol=2e-6)


@pytest.mark.parametrize("frame_time,fps", [("0.008333", 120.0), ("0.0333333", 30.0), ("0.041666", 24.0), ("0.04", 25.0), ("0.03", 1 / 0.03), ("1", 1.0)])
def test_frame_rate_from_printed_frame_time(tmp_path, frame_time, fps):
    motion = read_bvh(write(tmp_path, TINY.replace("Frame Time: 0.04", f"Frame Time: {frame_time}")))
    assert motion.fps == pytest.approx(fps, rel=1e-12)


def test_windows_line_endings_and_glued_braces(tmp_path):
    text = TINY.replace("ROOT root\n{", "ROOT root {").replace("\n", "\r\n")
    motion = read_bvh(write(tmp_path, text))
    reference = read_bvh(write(tmp_path, TINY, "ref.bvh"))
    np.testing.assert_array_equal(motion.world_positions(), reference.world_positions())


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), joints=st.integers(1, 12), frames=st.integers(1, 5),
       order=st.sampled_from(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]), translate=st.booleans())
def test_random_motions_round_trip(tmp_path_factory, seed, joints, frames, order, translate):
    rng = np.random.default_rng(seed)
    parents = np.array([-1] + [int(rng.integers(0, j)) for j in range(1, joints)])
    skel = Skeleton([f"j{k}" for k in range(joints)], parents, rng.normal(size=(joints, 3)))
    offsets = None
    if translate and joints > 1:
        offsets = np.broadcast_to(skel.offsets(), (frames, joints, 3)) + rng.normal(size=(frames, joints, 3))
    motion = Motion(skel, R.normalize(rng.normal(size=(frames, joints, 4))), rng.normal(size=(frames, 3)), 30, offsets)
    out = tmp_path_factory.mktemp("bvh") / "r.bvh"
    write_bvh(motion, out, order)
    again = read_bvh(out)
    names = again.skeleton.names
    # joints come back depth-first, leaves with an added zero-length End Site
    assert sorted(n for n in names if not (n.endswith("_end") and n[:-4] in skel.names)) == sorted(skel.names)
    keep = [names.index(n) for n in skel.names]
    np.testing.assert_allclose(again.world_positions()[:, keep], motion.world_positions(), atol=1e-7)


def test_a_root_that_never_moves_keeps_its_position_channels(tmp_path):
    skeleton = Skeleton(names=["hips", "spine"], parents=[-1, 0], rest_positions=np.array([[0.0, 0, 0], [0, 1, 0]]))
    rotations = np.tile([0.0, 0, 0, 1], (3, 2, 1))
    motion = Motion(skeleton, rotations, np.zeros((3, 3)), 30.0)
    for writer in (lambda p: write_bvh(motion, p), lambda p: write_bvh_sections([motion], p)):
        path = tmp_path / "still.bvh"
        writer(path)
        assert "CHANNELS 6 Xposition Yposition Zposition" in path.read_text().split("JOINT")[0]
        again = read_bvh(path)  # (with the leaf's zero-length end site, "spine_end", after the two joints)
        np.testing.assert_allclose(again.world_positions()[:, :2], motion.world_positions(), atol=1e-12)
