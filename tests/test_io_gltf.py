"""glTF 2.0 import/export: real rigged files, the Khronos validator, lossless round trips."""
from __future__ import annotations

import base64
import json
import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from animacy import InputError, Motion, Rig, Skeleton, deform
from animacy import rotations as R
from animacy.io.gltf import load_gltf_file, read_accessor, read_gltf, write_glb
from animacy.io.gltf_validate import ValidatorUnavailable, summary, validate_gltf
from animacy.rig import limit_influences

RIGGED = {  # file: (joints, clips)
    "CesiumMan.glb": (19, 1),
    "RobotExpressive.glb": (43, 14),
    "RiggedSimple.glb": (4, 1),
    "SimpleSkin.gltf": (2, 1),
}


def model_size(vertices: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(vertices, axis=0)))


def validate_and_print(path) -> dict:
    """Validate with the Khronos validator, print its warnings, return the report."""
    report = validate_gltf(path)
    print(f"glTF-Validator {path.name}: {summary(report)}")
    for message in report["messages"]:
        if message["severity"] in ("error", "warning"):
            print(f"  {message['severity']} {message['code']} {message['pointer']}: {message['message']}")
    return report


def read_quietly(path, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_gltf(path, **kwargs)


# --------------------------------------------------------------------------- an independent glTF evaluator
def file_node_worlds(doc, animation: int | None, key_time: float | None) -> np.ndarray:
    """World matrices (N, 4, 4) of the file's nodes: the default pose, or an animation at
    one of its key times (read straight from the sampler outputs, no interpolation)."""
    gltf = doc.gltf
    trs = []
    for node in gltf.nodes:
        trs.append([
            np.array(node.translation or [0, 0, 0], float),
            np.array(node.rotation or [0, 0, 0, 1], float),
            np.array(node.scale or [1, 1, 1], float),
        ])
    if animation is not None:
        anim = gltf.animations[animation]
        for channel in anim.channels:
            if channel.target.path == "weights":
                continue
            sampler = anim.samplers[channel.sampler]
            times = read_accessor(doc, sampler.input)[:, 0]
            values = read_accessor(doc, sampler.output)
            if sampler.interpolation == "CUBICSPLINE":
                values = values[1::3]
            k = int(np.argmin(np.abs(times - key_time)))
            assert abs(times[k] - key_time) < 1e-6, "choose times that every channel keys"
            trs[channel.target.node]["translation rotation scale".split().index(channel.target.path)] = values[k]
    local = []
    for node, (t, r, s) in zip(gltf.nodes, trs):
        if node.matrix is not None:
            local.append(np.array(node.matrix, float).reshape(4, 4).T)
        else:
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(r).as_matrix() @ np.diag(s)
            m[:3, 3] = t
            local.append(m)
    world = [None] * len(local)

    def visit(i, parent):
        world[i] = parent @ local[i]
        for c in gltf.nodes[i].children or []:
            visit(c, world[i])

    for root in gltf.scenes[gltf.scene or 0].nodes:
        visit(root, np.eye(4))
    return np.stack(world)


def file_posed_vertices(doc, world: np.ndarray) -> np.ndarray:
    """The file's vertices posed as glTF draws them, in node order as read_gltf orders them:
    skinned meshes by the skinning equation, unskinned meshes below a joint rigidly by
    their node's world matrix."""
    gltf = doc.gltf
    joints = {j for s in gltf.skins for j in s.joints}
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in n.children or []}
    out = []
    for i, node in enumerate(gltf.nodes):
        if node.mesh is None:
            continue
        if node.skin is not None:
            skin = gltf.skins[node.skin]
            ibm = read_accessor(doc, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
            skinning = world[skin.joints] @ ibm
            for prim in gltf.meshes[node.mesh].primitives:
                v = np.c_[read_accessor(doc, prim.attributes.POSITION), np.ones(gltf.accessors[prim.attributes.POSITION].count)]
                j = read_accessor(doc, prim.attributes.JOINTS_0)
                w = read_accessor(doc, prim.attributes.WEIGHTS_0)
                w = w / w.sum(axis=1, keepdims=True)
                blended = np.einsum("vk,vkab->vab", w, skinning[j])
                out.append(np.einsum("vab,vb->va", blended, v)[:, :3])
            continue
        up = i
        while up in parent and up not in joints:
            up = parent[up]
        if up not in joints:
            continue
        for prim in gltf.meshes[node.mesh].primitives:
            v = read_accessor(doc, prim.attributes.POSITION)
            out.append(v @ world[i][:3, :3].T + world[i][:3, 3])
    return np.concatenate(out)


def common_key_times(doc, animation: int) -> np.ndarray:
    anim = doc.gltf.animations[animation]
    common = None
    for channel in anim.channels:
        if channel.target.path == "weights":
            continue
        t = set(np.round(read_accessor(doc, anim.samplers[channel.sampler].input)[:, 0], 6))
        common = t if common is None else common & t
    return np.array(sorted(common))


# --------------------------------------------------------------------------- reading real files
@pytest.mark.parametrize("name", sorted(RIGGED))
def test_read_rigged_file_structure(data_dir, name):
    rig, motions = read_quietly(data_dir / "rigged" / name)
    joints, clips = RIGGED[name]
    assert rig.skeleton.num_joints == joints
    assert len(motions) == clips
    assert rig.num_vertices > 0 and len(rig.faces) > 0
    for motion in motions.values():
        assert motion.skeleton is rig.skeleton
        assert motion.num_frames >= 2


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RiggedSimple.glb", "SimpleSkin.gltf"])
def test_rest_pose_is_the_files_bind_pose(data_dir, name):
    """These files' default node pose is their bind pose (G_j · IBM_j is the same for every
    joint), so the file's own skinning at its default pose must give our rest vertices,
    and our rest joint positions must be its joint nodes' world positions."""
    doc = load_gltf_file(data_dir / "rigged" / name)
    rig, _ = read_quietly(data_dir / "rigged" / name)
    world = file_node_worlds(doc, None, None)
    skin = doc.gltf.skins[0]
    ibm = read_accessor(doc, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    placement = world[skin.joints] @ ibm
    assert np.abs(placement - placement[0]).max() < 1e-5
    size = model_size(rig.vertices)
    np.testing.assert_allclose(rig.vertices, file_posed_vertices(doc, world), atol=1e-6 * size)
    by_name = {doc.gltf.nodes[j].name or f"node_{j}": world[j][:3, 3] for j in skin.joints}
    expected = np.array([by_name[n] for n in rig.skeleton.names])
    np.testing.assert_allclose(rig.skeleton.rest_positions, expected, atol=1e-6 * size)
    # and skinning our rig at its rest pose leaves the mesh unchanged
    identity = Motion(rig.skeleton, R.identity((1, rig.skeleton.num_joints)), rig.skeleton.rest_positions[None, rig.skeleton.root], 30)
    np.testing.assert_allclose(deform(rig, identity.world_transforms()[0]), rig.vertices, atol=1e-9 * size)


def test_robot_rest_pose_places_the_bind_pose_like_the_file(data_dir):
    """RobotExpressive's default pose is not its bind pose; its armature is scaled by 100
    and turned Y-up. The rest mesh must be the bind shape (a T-pose) at the file's scale
    and place: as tall as, and standing on the same floor as, the file's own skinned mesh
    at the first key of the idle clip (arms down, so only the width differs)."""
    path = data_dir / "rigged" / "RobotExpressive.glb"
    doc = load_gltf_file(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rig, motions = read_gltf(path)
    texts = [str(w.message) for w in caught]
    assert any("morph targets" in t for t in texts)
    assert not any("disagrees" in t or "scale" in t for t in texts), texts
    idle = [a.name for a in doc.gltf.animations].index("Idle")
    posed = file_posed_vertices(doc, file_node_worlds(doc, idle, 0.0))
    height = np.ptp(posed[:, 1])
    assert height > 3.0  # Y-up and several units tall (the armature's scale 100 applied)
    assert np.ptp(rig.vertices[:, 1]) == pytest.approx(height, rel=0.02)
    assert rig.vertices[:, 1].min() == pytest.approx(posed[:, 1].min(), abs=0.01 * height)
    assert np.ptp(rig.vertices[:, 0]) > 1.5 * np.ptp(posed[:, 0])  # arms spread in the bind pose


@pytest.mark.parametrize("name", sorted(RIGGED))
def test_imported_animation_matches_the_files_node_hierarchy(data_dir, name):
    """At key times, deform(rig, motion) equals the file's skinning evaluated directly from
    its node hierarchy, inverse bind matrices and raw vertices (independent code above)."""
    path = data_dir / "rigged" / name
    doc = load_gltf_file(path)
    rig, motions = read_quietly(path)
    size = model_size(rig.vertices)
    clips = list(motions)[:3]
    for clip in clips:
        index = [a.name for a in doc.gltf.animations].index(clip) if doc.gltf.animations[0].name else int(clip.split("_")[1])
        motion = motions[clip]
        keys = common_key_times(doc, index)
        chosen = keys[np.linspace(0, len(keys) - 1, min(4, len(keys))).astype(int)]
        frames = np.round(chosen * motion.fps).astype(int)
        assert np.allclose(frames / motion.fps, chosen, atol=1e-6)
        ours = deform(rig, motion.world_transforms()[frames])
        for f, t in enumerate(chosen):
            theirs = file_posed_vertices(doc, file_node_worlds(doc, index, t))
            err = np.abs(ours[f] - theirs).max() / size
            assert err < 1e-5, f"{name} {clip} t={t:.3f}: error {err:.2e} of model size"


# --------------------------------------------------------------------------- export
@pytest.mark.parametrize("name", sorted(RIGGED))
def test_reexport_is_valid_and_lossless(data_dir, tmp_path, name):
    rig, motions = read_quietly(data_dir / "rigged" / name)
    out = tmp_path / (name.split(".")[0] + ".glb")
    write_glb(out, rig, motions, max_influences=8)
    report = validate_and_print(out)
    assert report["errors"] == 0
    rig2, motions2 = read_gltf(out)  # our own file: no warnings
    size = model_size(rig.vertices)
    assert rig2.skeleton.names == rig.skeleton.names
    np.testing.assert_array_equal(rig2.skeleton.parents, rig.skeleton.parents)
    np.testing.assert_array_equal(rig2.faces, rig.faces)
    np.testing.assert_allclose(rig2.vertices, rig.vertices, atol=1e-6 * size)
    np.testing.assert_allclose(rig2.weights.toarray(), rig.weights.toarray(), atol=1e-6)
    assert list(motions2) == list(motions)
    for clip, motion in motions.items():
        again = motions2[clip]
        assert again.num_frames == motion.num_frames and again.fps == motion.fps
        err = np.abs(deform(rig2, again.world_transforms()) - deform(rig, motion.world_transforms())).max() / size
        assert err < 1e-5, f"{clip}: re-export error {err:.2e} of model size"


def tube_rig(joint_count: int = 4, influences: int = 2) -> Rig:
    """A chain of joints along y inside a 40-vertex tube; each vertex weighted to
    ``influences`` random joints."""
    names = ["hips", "spine", "neck", "head", "crown", "tip"][:joint_count]
    skeleton = Skeleton(names, np.arange(joint_count) - 1, np.c_[np.zeros(joint_count), np.linspace(1, 3.5, joint_count), np.zeros(joint_count)])
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    rings = [np.c_[0.2 * np.cos(angles), np.full(8, y), 0.2 * np.sin(angles)] for y in np.linspace(1, 3.5, 5)]
    vertices = np.concatenate(rings)
    faces = []
    for r in range(4):
        for k in range(8):
            a, b = r * 8 + k, r * 8 + (k + 1) % 8
            faces += [[a, b, a + 8], [b, b + 8, a + 8]]
    rng = np.random.default_rng(0)
    dense = np.zeros((len(vertices), joint_count))
    for v in range(len(vertices)):
        dense[v, rng.choice(joint_count, size=influences, replace=False)] = rng.uniform(0.1, 1.0, influences)
    dense /= dense.sum(axis=1, keepdims=True)
    return Rig(vertices, np.array(faces), skeleton, sp.csr_matrix(dense))


def wave(skeleton: Skeleton, frames: int, fps: float, stretch: bool) -> Motion:
    t = np.arange(frames) / fps
    angles = np.stack([0.6 * np.sin(2 * np.pi * t + j) for j in range(skeleton.num_joints)], axis=1)
    axes = np.array([[0, 0, 1], [1, 0, 0], [0, 0, 1], [0, 1, 0]], float)
    rot = R.normalize(Rotation.from_rotvec((angles[..., None] * axes[None]).reshape(-1, 3)).as_quat().reshape(frames, -1, 4))
    root = skeleton.rest_positions[skeleton.root] + np.c_[0.5 * t, np.zeros(frames), np.zeros(frames)]
    offsets = None
    if stretch:
        offsets = np.broadcast_to(skeleton.offsets(), (frames, skeleton.num_joints, 3)) * (1 + 0.2 * np.sin(t))[:, None, None]
    return Motion(skeleton, rot, root, fps, offsets)


def test_write_glb_animations_round_trip_with_stretch(tmp_path):
    rig = tube_rig()
    clips = {"wave": wave(rig.skeleton, 31, 30.0, stretch=False), "stretch": wave(rig.skeleton, 13, 24.0, stretch=True)}
    out = tmp_path / "chain.glb"
    write_glb(out, rig, clips, vertex_colors=np.linspace(0, 1, rig.num_vertices * 3).reshape(-1, 3))
    assert validate_and_print(out)["errors"] == 0
    rig2, clips2 = read_gltf(out)
    np.testing.assert_allclose(rig2.skeleton.rest_positions, rig.skeleton.rest_positions, atol=1e-6)
    assert clips2["wave"].offsets is None and clips2["stretch"].offsets is not None
    for name, motion in clips.items():
        assert clips2[name].fps == motion.fps and clips2[name].num_frames == motion.num_frames
        np.testing.assert_allclose(clips2[name].world_positions(), motion.world_positions(), atol=1e-5)
        np.testing.assert_allclose(deform(rig2, clips2[name].world_transforms()), deform(rig, motion.world_transforms()), atol=1e-5)


def test_write_glb_prunes_to_four_influences_or_keeps_eight(tmp_path):
    rig = tube_rig(joint_count=6, influences=6)
    pruned, full = tmp_path / "four.glb", tmp_path / "eight.glb"
    write_glb(pruned, rig)
    write_glb(full, rig, max_influences=8)
    for out in (pruned, full):
        assert validate_and_print(out)["errors"] == 0
    four, _ = read_gltf(pruned)
    assert np.diff(four.weights.indptr).max() == 4
    np.testing.assert_allclose(four.weights.toarray(), limit_influences(rig.weights, 4).toarray(), atol=1e-6)
    eight, _ = read_gltf(full)
    np.testing.assert_allclose(eight.weights.toarray(), rig.weights.toarray(), atol=1e-6)
    attributes = load_gltf_file(full).gltf.meshes[0].primitives[0].attributes
    assert attributes.JOINTS_1 is not None and attributes.WEIGHTS_1 is not None


def test_write_glb_refuses_a_motion_of_another_skeleton(tmp_path):
    rig = tube_rig()
    other = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    motion = Motion(other, R.identity((2, 2)), np.zeros((2, 3)), 30)
    with pytest.raises(InputError, match="joints differ"):
        write_glb(tmp_path / "x.glb", rig, {"bad": motion})
    assert not (tmp_path / "x.glb").exists()


# --------------------------------------------------------------------------- sparse accessors and bad files
def test_sparse_accessor_positions_are_substituted(data_dir, tmp_path):
    """SimpleSkin with its POSITION moved into a sparse accessor (zero base, every vertex
    substituted except vertex 0, which really is at the origin) reads the same."""
    source = json.loads((data_dir / "rigged" / "SimpleSkin.gltf").read_text())
    doc = load_gltf_file(data_dir / "rigged" / "SimpleSkin.gltf")
    position = source["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    values = read_accessor(doc, position).astype(np.float32)
    assert np.all(values[0] == 0)
    rows = np.arange(1, len(values), dtype=np.uint32)
    blob = rows.tobytes() + values[1:].tobytes()
    source["buffers"].append({"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()})
    buffer = len(source["buffers"]) - 1
    source["bufferViews"] += [
        {"buffer": buffer, "byteOffset": 0, "byteLength": rows.nbytes},
        {"buffer": buffer, "byteOffset": rows.nbytes, "byteLength": values[1:].nbytes},
    ]
    view = len(source["bufferViews"]) - 2
    accessor = source["accessors"][position]
    accessor.pop("bufferView")
    accessor.pop("byteOffset", None)
    accessor["sparse"] = {
        "count": len(rows),
        "indices": {"bufferView": view, "componentType": 5125},
        "values": {"bufferView": view + 1},
    }
    out = tmp_path / "sparse.gltf"
    out.write_text(json.dumps(source))
    assert validate_and_print(out)["errors"] == 0
    original, _ = read_quietly(data_dir / "rigged" / "SimpleSkin.gltf")
    sparse, _ = read_quietly(out)
    np.testing.assert_array_equal(sparse.vertices, original.vertices)


def test_bad_files_raise_input_error(data_dir, tmp_path):
    garbage = tmp_path / "garbage.glb"
    garbage.write_bytes(b"hello, not a model")
    truncated = tmp_path / "truncated.glb"
    truncated.write_bytes((data_dir / "rigged" / "CesiumMan.glb").read_bytes()[:200_000])
    missing_buffer = tmp_path / "missing.gltf"
    missing_buffer.write_text(json.dumps({
        "asset": {"version": "2.0"}, "buffers": [{"uri": "nowhere.bin", "byteLength": 12}],
    }))
    for path, problem in [
        (garbage, "not a readable glTF"),
        (truncated, "buffer 0 holds"),
        (missing_buffer, "missing file"),
        (tmp_path / "absent.glb", "no such file"),
    ]:
        with pytest.raises(InputError, match=problem):
            read_gltf(path)


def test_unskinned_model_has_no_skin(tmp_path):
    import trimesh

    out = tmp_path / "box.glb"
    trimesh.creation.box().export(out)
    with pytest.raises(InputError, match="has no skin"):
        read_gltf(out)


# --------------------------------------------------------------------------- the validator itself
def test_validator_reports_errors_in_a_broken_file(data_dir):
    report = validate_and_print(data_dir / "rigged" / "RobotExpressive.glb")
    assert report["errors"] > 0
    assert any(m["code"] == "ACCESSOR_WEIGHTS_NON_NORMALIZED" for m in report["messages"])
    assert validate_gltf(data_dir / "rigged" / "CesiumMan.glb")["errors"] == 0


def test_validator_missing_node_is_a_clear_error(data_dir, monkeypatch):
    monkeypatch.setattr("animacy.io.gltf_validate.shutil.which", lambda name: None)
    with pytest.raises(ValidatorUnavailable, match="needs node"):
        validate_gltf(data_dir / "rigged" / "CesiumMan.glb")


# --------------------------------------------------------------------------- sampling and odd files
def simple_skin_with_channel(data_dir, path: str, values: np.ndarray) -> dict:
    """SimpleSkin's JSON with one more channel on joint node 2 (its existing key times)."""
    source = json.loads((data_dir / "rigged" / "SimpleSkin.gltf").read_text())
    blob = values.astype(np.float32).tobytes()
    source["buffers"].append({"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()})
    source["bufferViews"].append({"buffer": len(source["buffers"]) - 1, "byteOffset": 0, "byteLength": len(blob)})
    source["accessors"].append({"bufferView": len(source["bufferViews"]) - 1, "componentType": 5126, "count": len(values), "type": f"VEC{values.shape[1]}"})
    animation = source["animations"][0]
    animation["samplers"].append({"input": animation["samplers"][0]["input"], "output": len(source["accessors"]) - 1, "interpolation": "LINEAR"})
    animation["channels"].append({"sampler": len(animation["samplers"]) - 1, "target": {"node": 2, "path": path}})
    return source


def test_joint_scale_is_warned_and_rotation_kept(data_dir, tmp_path):
    keys = load_gltf_file(data_dir / "rigged" / "SimpleSkin.gltf").gltf.accessors[5].count
    source = simple_skin_with_channel(data_dir, "scale", np.linspace(1, 2, keys)[:, None].repeat(3, axis=1))
    out = tmp_path / "scaled.gltf"
    out.write_text(json.dumps(source))
    with pytest.warns(UserWarning, match="scales or mirrors joints"):
        rig, motions = read_gltf(out)
    original, originals = read_quietly(data_dir / "rigged" / "SimpleSkin.gltf")
    np.testing.assert_allclose(motions["animation_0"].rotations, originals["animation_0"].rotations, atol=1e-6)


def test_joint_translation_channel_becomes_offsets(data_dir, tmp_path):
    keys = load_gltf_file(data_dir / "rigged" / "SimpleSkin.gltf").gltf.accessors[5].count
    lift = np.c_[np.zeros(keys), np.linspace(0, 0.5, keys), np.zeros(keys)]
    out = tmp_path / "stretch.gltf"
    out.write_text(json.dumps(simple_skin_with_channel(data_dir, "translation", lift)))
    doc = load_gltf_file(out)
    rig, motions = read_gltf(out)
    motion = motions["animation_0"]
    assert motion.offsets is not None
    size = model_size(rig.vertices)
    times = common_key_times(doc, 0)
    frames = np.round(times * motion.fps).astype(int)
    ours = deform(rig, motion.world_transforms()[frames])
    for f, t in enumerate(times):
        np.testing.assert_allclose(ours[f], file_posed_vertices(doc, file_node_worlds(doc, 0, t)), atol=1e-6 * size)


def test_required_mesh_compression_is_refused(tmp_path):
    out = tmp_path / "draco.gltf"
    out.write_text(json.dumps({"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_draco_mesh_compression"],
                               "extensionsRequired": ["KHR_draco_mesh_compression"]}))
    with pytest.raises(InputError, match="cannot decode"):
        read_gltf(out)


def test_sample_channel_interpolations():
    from animacy.io.gltf import sample_channel

    keys = np.array([0.0, 1.0, 3.0])
    values = np.array([[0.0], [2.0], [6.0]])
    times = np.array([-1.0, 0.5, 1.0, 2.0, 4.0])
    np.testing.assert_allclose(sample_channel(keys, values, "LINEAR", times, False)[:, 0], [0, 1, 2, 4, 6])
    np.testing.assert_allclose(sample_channel(keys, values, "STEP", times, False)[:, 0], [0, 0, 2, 2, 6])
    # CUBICSPLINE with zero tangents passes through the keys with zero slope (smoothstep)
    cubic = np.concatenate([np.zeros((3, 1)), values, np.zeros((3, 1))], axis=1).reshape(9, 1)
    np.testing.assert_allclose(sample_channel(keys, cubic, "CUBICSPLINE", np.array([0.5, 1.0, 2.0]), False)[:, 0], [1.0, 2.0, 4.0])
    # LINEAR rotations are slerped the short way, whatever the stored signs
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = -Rotation.from_rotvec([0, 0, np.pi / 2]).as_quat()
    half = sample_channel(np.array([0.0, 1.0]), np.stack([q0, q1]), "LINEAR", np.array([0.5]), True)
    assert R.angle(half)[0] == pytest.approx(np.pi / 4)


@pytest.mark.parametrize("same_bind", [True, False])
def test_second_skin_is_merged_or_dropped(data_dir, tmp_path, same_bind):
    """SimpleSkin with a second mesh node and skin over the same joints: merged when its
    inverse bind matrices agree, dropped with a warning when they do not."""
    source = json.loads((data_dir / "rigged" / "SimpleSkin.gltf").read_text())
    ibm = source["skins"][0]["inverseBindMatrices"]
    if not same_bind:
        # joint 2 bound one unit above joint 1, whereas the file binds both at one place
        matrices = np.tile(np.eye(4, dtype=np.float32), (2, 1, 1))
        matrices[1, 1, 3] = -1.0
        blob = matrices.transpose(0, 2, 1).tobytes()  # column-major
        source["buffers"].append({"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()})
        source["bufferViews"].append({"buffer": len(source["buffers"]) - 1, "byteOffset": 0, "byteLength": len(blob)})
        source["accessors"].append({"bufferView": len(source["bufferViews"]) - 1, "componentType": 5126, "count": 2, "type": "MAT4"})
        ibm = len(source["accessors"]) - 1
    source["skins"].append({"inverseBindMatrices": ibm, "joints": [1, 2]})
    source["nodes"].append({"mesh": 0, "skin": 1})
    source["scenes"][0]["nodes"].append(len(source["nodes"]) - 1)
    out = tmp_path / "two_skins.gltf"
    out.write_text(json.dumps(source))
    single, _ = read_quietly(data_dir / "rigged" / "SimpleSkin.gltf")
    if same_bind:
        rig, _ = read_gltf(out)
        assert rig.num_vertices == 2 * single.num_vertices
        np.testing.assert_allclose(rig.vertices[single.num_vertices:], single.vertices)
    else:
        with pytest.warns(UserWarning, match="disagrees"):
            rig, _ = read_gltf(out)
        assert rig.num_vertices == single.num_vertices


def test_joint_order_and_a_root_that_is_not_joint_0_survive(tmp_path):
    rig = tube_rig()
    perm = [2, 0, 3, 1]  # new joint k is old joint perm[k]; the root becomes joint 1
    new_index = np.argsort(perm)
    old = rig.skeleton
    skeleton = Skeleton([old.names[p] for p in perm], [new_index[old.parents[p]] if old.parents[p] >= 0 else -1 for p in perm], old.rest_positions[perm])
    rig = Rig(rig.vertices, rig.faces, skeleton, rig.weights[:, perm])
    motion = wave(skeleton, 10, 30.0, stretch=False)
    out = tmp_path / "permuted.glb"
    write_glb(out, rig, {"wave": motion})
    assert validate_and_print(out)["errors"] == 0
    rig2, motions2 = read_gltf(out)
    assert rig2.skeleton.names == skeleton.names and rig2.skeleton.root == 1
    np.testing.assert_allclose(R.angle(R.multiply(R.inverse(motions2["wave"].rotations), motion.rotations)), 0, atol=1e-6)
    np.testing.assert_allclose(deform(rig2, motions2["wave"].world_transforms()), deform(rig, motion.world_transforms()), atol=1e-5)
