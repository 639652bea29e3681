"""Motion transfer: chain detection, map files, transfer accuracy, the demo creature."""
from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from animacy.errors import InputError
from animacy.eval.skeleton import drop_duplicate_joints
from animacy.io.bvh import read_bvh
from animacy.io.rignet import read_rig_txt
from animacy.capture.schema import schema_positions
from animacy.retarget.chains import detect_chains, propose_map
from animacy.retarget.mapping import read_map, validate_pairs, write_map
from animacy.retarget.transfer import Retargeter, bone_direction_errors, ground_feet, plan_transfer, retarget, heading
from animacy import human

JOINT = {name: k for k, name in enumerate(human.JOINTS)}


def _character(data_dir, ident):
    mesh = trimesh.load(data_dir / "rignet" / f"{ident}_ori.obj", process=False)
    skeleton, _ = read_rig_txt(data_dir / "rignet" / f"{ident}_ori_rig.txt")
    return skeleton, np.asarray(mesh.vertices)


@pytest.fixture(scope="module")
def walk(data_dir):
    """CMU 131_02 at 30 fps (every 4th frame), schema positions (F, 19, 3)."""
    return schema_positions(read_bvh(data_dir / "mocap" / "cmu_131_02_scaled.bvh"))[::4]


def _bone_lengths(motion):
    pos = motion.world_positions()
    sk = motion.skeleton
    child = np.flatnonzero(sk.parents >= 0)
    return np.linalg.norm(pos[:, child] - pos[:, sk.parents[child]], axis=-1), np.linalg.norm(sk.offsets()[child], axis=-1)


@pytest.mark.parametrize("drop_duplicates", [False, True])
def test_bvh_on_ground_truth_humanoid(data_dir, walk, drop_duplicates):
    skeleton, vertices = _character(data_dir, "17364")
    if drop_duplicates:  # branch joints then own several bones (weighted Kabsch)
        skeleton = drop_duplicate_joints(skeleton)
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    assert {h for h, _ in pairs} == {"left_wrist", "right_wrist", "left_foot", "right_foot", "head", "chest"}
    out = retarget(walk, 30.0, skeleton, pairs, keyframe=0, chains=chains)
    assert out.num_frames == len(walk) and out.fps == 30.0
    assert np.all(np.isfinite(out.rotations)) and np.all(np.isfinite(out.world_positions()))
    lengths, rest = _bone_lengths(out)
    assert np.max(np.abs(lengths - rest[None])) < 1e-6
    errors = bone_direction_errors(out, plan_transfer(skeleton, pairs, walk[0], chains), walk, chains.forward, transfer="direction")
    assert np.mean(errors) < (5.0 if drop_duplicates else 0.1)
    # The character walks forward (+z) about as far as the performer, scaled by leg length.
    travel = out.root_positions[-1] - out.root_positions[0]
    assert travel[2] > 0.5 * np.linalg.norm(travel)


def test_root_follows_heading_change(data_dir, walk):
    """A performer turned by 90° about +y turns the character by 90° too."""
    skeleton, vertices = _character(data_dir, "8210")
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    turn = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])  # +z → +x
    frames = walk[:20].copy()
    turned = frames.copy()
    turned[10:] = (frames[10:] - frames[10, 0]) @ turn.T + frames[10, 0]
    out = retarget(turned, 30.0, skeleton, pairs, keyframe=0, chains=chains)
    base = retarget(frames, 30.0, skeleton, pairs, keyframe=0, chains=chains)
    assert np.degrees(heading(turned)[10] - heading(frames)[10]) == pytest.approx(90.0, abs=1e-6)
    a = out.world_positions()[10] - out.root_positions[10]
    b = base.world_positions()[10] - base.root_positions[10]
    np.testing.assert_allclose(a, b @ turn.T, atol=1e-9)


def test_reference_heading_keeps_the_performers_facing(data_dir, walk):
    """By default the character faces forward at the key frame, whichever way the performer
    faced there; with a reference heading (a video's "facing the camera") the character
    turns with the performer's own facing, so a clip turned by 60° turns the character by 60°."""
    skeleton, vertices = _character(data_dir, "8210")
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    angle = np.radians(60.0)
    turn = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1.0, 0], [-np.sin(angle), 0, np.cos(angle)]])
    frames = walk[:20]
    turned = (frames - frames[0, 0]) @ turn.T + frames[0, 0]

    def body(motion):
        return motion.world_positions() - motion.root_positions[:, None]

    for mode in ("direction", "keyframe"):
        relative = [retarget(m, 30.0, skeleton, pairs, keyframe=3, chains=chains, transfer=mode) for m in (frames, turned)]
        np.testing.assert_allclose(body(relative[1]), body(relative[0]), atol=1e-9)
        facing = [retarget(m, 30.0, skeleton, pairs, keyframe=3, chains=chains, transfer=mode, reference_heading=0.0)
                  for m in (frames, turned)]
        np.testing.assert_allclose(body(facing[1]), body(facing[0]) @ turn.T, atol=1e-9)
        # The key frame's own heading as the reference is the default.
        keyed = retarget(frames, 30.0, skeleton, pairs, keyframe=3, chains=chains, transfer=mode,
                         reference_heading=float(heading(frames)[3]))
        np.testing.assert_allclose(body(keyed), body(relative[0]), atol=1e-9)


@pytest.mark.parametrize("ident", ["15446", "2982", "3318", "8338"])
def test_quadruped_proposal_maps_four_legs(data_dir, ident):
    skeleton, vertices = _character(data_dir, ident)
    chains = detect_chains(skeleton, vertices)
    assert chains.body == "quadruped"
    pairs = dict((c, h) for h, c in propose_map(skeleton, vertices, chains))
    legs = chains.of_kind("front_leg") + chains.of_kind("hind_leg")
    assert len(legs) == 4
    for chain in legs:
        side = chain.side
        expected = f"{side}_wrist" if chain.kind == "front_leg" else f"{side}_foot"
        assert pairs[skeleton.names[chain.end]] == expected
        # Leg ends touch the ground; front legs lie ahead of the hind legs.
    rest = skeleton.rest_positions
    front = np.mean([rest[c.end] @ chains.forward for c in chains.of_kind("front_leg")])
    hind = np.mean([rest[c.end] @ chains.forward for c in chains.of_kind("hind_leg")])
    assert front > hind
    left = np.cross([0, 1.0, 0], chains.forward)
    for c in legs:
        assert np.sign((rest[c.end] - chains.center) @ left) == (1 if c.side == "left" else -1)


def test_humanoid_and_legless_bodies(data_dir):
    assert detect_chains(*_character(data_dir, "8330")).body == "biped"
    butterfly = detect_chains(*_character(data_dir, "9000"))
    assert butterfly.body == "legless" and len(butterfly.of_kind("limb")) >= 2


def test_map_file_errors_name_the_file(tmp_path, data_dir):
    skeleton, _ = _character(data_dir, "17364")
    path = tmp_path / "map.json"
    cases = {
        '{"pairs": [["left_hand", "joint_22"]]}': "unknown human joint",
        '{"pairs": [["left_wrist", "joint_99"]]}': "no joint",
        '{"pairs": [["left_wrist", "joint_22"], ["left_wrist", "joint_22"]]}': "duplicate pair",
        '{"pairs": [["left_wrist", "joint_22"], ["right_wrist", "joint_22"]]}': "already mapped",
        '{"pairs": [["pelvis", "joint_22"]]}': "pelvis",
        '{"pairs": [["head", "root"]]}': "root",
        '{"pairs": []}': "non-empty",
        '{"pairs": [["head", "joint_10"]], "keyframe": -1}': "keyframe",
        '{"pairs": [["head"]]}': "pair 0",
        "not json": "JSON",
    }
    for text, problem in cases.items():
        path.write_text(text)
        with pytest.raises(InputError) as err:
            read_map(path, skeleton)
        assert err.value.source == str(path) and problem in err.value.problem, text


def test_map_round_trip(tmp_path, data_dir):
    skeleton, vertices = _character(data_dir, "15446")
    pairs = propose_map(skeleton, vertices)
    path = tmp_path / "out" / "map.json"
    write_map(path, pairs, keyframe=3)
    assert json.loads(path.read_text())["keyframe"] == 3
    assert read_map(path, skeleton) == (pairs, 3)
    path.write_text(json.dumps({"pairs": [list(p) for p in pairs]}))  # no key frame: the caller's default
    assert read_map(path, skeleton) == (pairs, None)
    assert validate_pairs([list(p) for p in pairs], skeleton) == pairs


def test_longer_character_chain_bends_with_the_arm(data_dir, walk):
    """A character limb with more bones than the human arm follows it by arc length:
    its end points the way the human wrist does."""
    skeleton, vertices = _character(data_dir, "17364")  # arm chains: 4 bones vs human 3
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    out = retarget(walk, 30.0, skeleton, pairs, chains=chains)
    links = [l for l in plan_transfer(skeleton, pairs, walk[0], chains) if l.pair[0] == "left_wrist"]
    assert len(links) == 4
    assert sum(l.end_weights[7] for l in links) > 0  # some stretch reaches the human wrist
    errors = bone_direction_errors(out, links, walk, chains.forward, transfer="direction")
    assert np.all(np.isfinite(errors)) and errors.mean() < 10.0


def _with_left_foot_backwards(positions, frames):
    """A copy whose left toe tip points backwards (turned 180° about the vertical at the
    ankle) in ``frames``, as a bad lifted foot does."""
    from animacy import rotations

    bad = positions.copy()
    ankle, toe = JOINT["left_ankle"], JOINT["left_foot"]
    half_turn = np.array([0.0, 1.0, 0.0, 0.0])  # 180° about +y
    bad[frames, toe] = bad[frames, ankle] + rotations.apply(half_turn, bad[frames, toe] - bad[frames, ankle])
    return bad


def test_typical_keyframe_avoids_an_outlier_key_pose(data_dir, walk):
    """A key frame whose pose is wrong biases every frame; the typical pose's key frame
    does not, and the choice ignores where the clip is and which way it faces."""
    from animacy import rotations
    from animacy.retarget.transfer import typical_keyframe, yaw_rotation

    clip = walk[:120]
    noisy = _with_left_foot_backwards(clip, slice(0, 8))  # a bad start, as lifted clips often have
    key = typical_keyframe(noisy)
    assert key >= 8
    moved = rotations.apply(yaw_rotation(np.array(1.2)), noisy) + np.array([3.0, 0.0, -2.0])
    assert typical_keyframe(moved) == key
    skeleton, vertices = _character(data_dir, "17364")
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    errors = {}
    for k in (0, key):  # against the clean clip, at the same key frame
        out = retarget(noisy, 30.0, skeleton, pairs, keyframe=k, chains=chains, transfer="keyframe")
        links = plan_transfer(skeleton, pairs, clip[k], chains)
        errors[k] = bone_direction_errors(out, links, clip, chains.forward, k)[8:].mean()
    assert errors[key] < 0.01 and errors[0] > 2.0  # measured: 3e-7° and 5.4°


@pytest.mark.parametrize("twist", [False, True])
def test_frame_by_frame_transfer_equals_retarget(data_dir, walk, twist):
    """The live-mode API (plan once, then one frame a call) gives the clip's retarget."""
    from animacy.capture.rotations_from_joints import motion_from_positions

    skeleton, vertices = _character(data_dir, "17364")
    skeleton = drop_duplicate_joints(skeleton)  # branch joints own several bones (Kabsch path)
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    clip, key = walk[:40], 5
    world_rot = motion_from_positions(clip, 30.0).world()[0] if twist else None
    expected = retarget(clip, 30.0, skeleton, pairs, keyframe=key, chains=chains, twist=twist, lock_feet=False)
    plan = Retargeter(skeleton, pairs, clip[key], chains, None if world_rot is None else world_rot[key])
    frames = [plan.pose(clip[f], None if world_rot is None else world_rot[f]) for f in range(len(clip))]
    rot = np.stack([r for r, _ in frames])
    root = np.stack([t for _, t in frames])
    assert rot.shape == expected.rotations.shape and root.shape == expected.root_positions.shape
    np.testing.assert_allclose(rot, expected.rotations, atol=1e-12)
    np.testing.assert_allclose(root, expected.root_positions, atol=1e-12)
    assert np.abs(rot - rot[key]).max() > 0.1  # the clip really moves
    if twist:
        with pytest.raises(InputError, match="world rotations"):
            plan.pose(clip[0])


def test_frame_by_frame_transfer_survives_a_hip_at_the_pelvis(data_dir, walk):
    """A live key pose (or frame) whose hip sits on the pelvis gives finite rotations, not a
    NaN root fit (which made every later pose's SVD fail)."""
    from animacy import human

    skeleton, vertices = _character(data_dir, "17364")
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    clip = walk[:10].copy()
    clip[:, human.JOINTS.index("left_hip")] = clip[:, human.JOINTS.index("pelvis")]
    plan = Retargeter(skeleton, pairs, clip[0], chains)
    rot, root = plan.pose(clip[5])
    assert np.all(np.isfinite(rot)) and np.all(np.isfinite(root))


def test_creature_mesh_is_closed(tmp_path):
    from animacy.retarget.creature import make_creature

    vertices, faces = make_creature(resolution=48)
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    assert len(faces) > 1000
    assert mesh.is_watertight and mesh.volume > 0
    assert abs(mesh.bounds[0, 1]) < 0.05  # stands on the ground
    assert np.allclose(mesh.bounds[0, 0], -mesh.bounds[1, 0], atol=0.02)  # mirror-symmetric


def test_skinner_matches_core_deform(data_dir, walk):
    from animacy.rig import Rig, Skinner, deform

    skeleton, weights = read_rig_txt(data_dir / "rignet" / "8210_ori_rig.txt")
    mesh = trimesh.load(data_dir / "rignet" / "8210_ori.obj", process=False)
    rig = Rig(mesh.vertices, mesh.faces, skeleton, weights)
    chains = detect_chains(skeleton, rig.vertices)
    motion = retarget(walk[:12], 30.0, skeleton, propose_map(skeleton, rig.vertices, chains), chains=chains)
    transforms = motion.world_transforms()
    expected = deform(rig, transforms)
    np.testing.assert_allclose(Skinner(rig, np.float64)(transforms), expected, atol=1e-12)
    for min_group in (1, rig.num_vertices + 1):  # dense group products only / sparse product only
        np.testing.assert_allclose(Skinner(rig, np.float64, min_group)(transforms), expected, atol=1e-12)
    np.testing.assert_allclose(Skinner(rig)(transforms[3]), expected[3], atol=1e-5)


def test_foot_locking_reduces_planted_foot_slide(data_dir, walk):
    from animacy.capture.ground import foot_contacts
    from animacy.pipeline import foot_skate, mapped_feet

    skeleton, vertices = _character(data_dir, "2982")
    chains = detect_chains(skeleton, vertices)
    pairs = propose_map(skeleton, vertices, chains)
    contacts = foot_contacts(walk, 30.0)
    feet, columns = mapped_feet(pairs, skeleton)
    assert len(feet) == 2
    locked = retarget(walk, 30.0, skeleton, pairs, chains=chains, foot_contacts=contacts)
    loose = retarget(walk, 30.0, skeleton, pairs, chains=chains, lock_feet=False)
    # Locking moves the root only: the rotations are the same up to rounding (two runs may
    # round a near-zero component differently: 3e-16 seen under pytest -n 2).
    np.testing.assert_allclose(locked.rotations, loose.rotations, rtol=0, atol=1e-12)
    # Heights change only by grounding the lowest planted foot (ground_feet), not by locking.
    grounded = ground_feet(loose, feet, contacts[:, columns])
    np.testing.assert_allclose(locked.root_positions[:, 1], grounded.root_positions[:, 1])
    assert foot_skate(locked, feet, contacts[:, columns]) < 0.6 * foot_skate(loose, feet, contacts[:, columns])
    # With one foot planted the locked foot does not move at all.
    single = contacts[1:, columns].sum(axis=1) == 1
    single &= (contacts[1:, columns] & contacts[:-1, columns]).sum(axis=1) == 1
    pos = locked.world_positions()[:, feet]
    step = np.linalg.norm(np.diff(pos[..., [0, 2]], axis=0), axis=-1)
    planted = (contacts[1:, columns] & contacts[:-1, columns])
    assert np.max(step[single[:, None] & planted]) < 1e-9


def test_retarget_command_writes_animated_glb_and_bvh(data_dir, tmp_path):
    from animacy.cli import main
    from animacy.io.bvh import read_bvh as read_motion
    from animacy.io.gltf import read_gltf

    rignet = data_dir / "rignet"
    out, bvh, written_map = tmp_path / "fox.glb", tmp_path / "fox.bvh", tmp_path / "map.json"
    code = main(["retarget", str(data_dir / "mocap" / "cmu_131_02_scaled.bvh"), str(rignet / "2982_ori.obj"),
                 "--rig", str(rignet / "2982_ori_rig.txt"), "-o", str(out), "--bvh", str(bvh),
                 "--write-map", str(written_map)])
    assert code == 0
    rig, clips = read_gltf(out)
    (motion,) = clips.values()
    source = read_motion(data_dir / "mocap" / "cmu_131_02_scaled.bvh")
    assert motion.num_frames == source.num_frames and motion.fps == pytest.approx(source.fps)
    assert np.all(np.isfinite(motion.world_positions()))
    assert read_motion(bvh).num_frames == source.num_frames
    pairs, _ = read_map(written_map, rig.skeleton)
    assert {h for h, _ in pairs} >= {"left_wrist", "right_wrist", "left_foot", "right_foot"}
    # A --rig file that is not there is refused in one line (exit code 2), leaving no file behind
    # (a mesh without --rig is rigged by retarget itself, as animate does).
    assert main(["retarget", str(data_dir / "mocap" / "cmu_131_02_scaled.bvh"), str(rignet / "2982_ori.obj"),
                 "--rig", str(tmp_path / "missing_rig.txt"), "-o", str(tmp_path / "no.glb")]) == 2
    assert not (tmp_path / "no.glb").exists()


def test_retarget_command_writes_a_preview_of_the_character(data_dir, tmp_path):
    """--preview on retarget: a video of the animated character alone (no performer video),
    a frame per frame of the clip, the character drawn in its colours on the background."""
    from animacy.cli import main
    from animacy.io.gltf import read_gltf
    from animacy.io.video import read_frames

    out, preview = tmp_path / "horse.glb", tmp_path / "horse.mp4"
    assert main(["retarget", str(data_dir / "mocap" / "cmu_cc" / "002_01.bvh"),
                 str(data_dir / "characters" / "gltf" / "Horse.glb"), "-o", str(out), "--preview", str(preview)]) == 0
    _, clips = read_gltf(out)
    frames = [image for _, image in read_frames(preview)]
    assert len(frames) == clips["animate"].num_frames
    background = np.array([237, 242, 247])
    covered = [np.mean(np.abs(f.astype(int) - background).max(axis=-1) > 30) for f in frames]
    assert min(covered) > 0.01
