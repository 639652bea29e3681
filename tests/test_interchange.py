"""Characters in FBX, OBJ+MTL, PLY and VRM: converted to a GLB that keeps what the file had
(animacy.io.interchange, animacy.io.vrm), and FBX written back with its textures."""
import warnings

import numpy as np
import pygltflib
import pytest
from PIL import Image

from animacy.errors import InputError
from animacy.io.interchange import UNIT_KEY, as_gltf
from animacy.io.vrm import vrm_humanoid


def glb(path):
    return pygltflib.GLTF2().load_binary(str(path))


def world_extent(path) -> np.ndarray:
    """(3,) size of the GLB's scene bounding box, node transforms applied (trimesh)."""
    import trimesh

    return np.ptp(trimesh.load(str(path), force="scene").bounds, axis=0)


def convert(path, workdir):
    """as_gltf with its warnings recorded: (GLB path, list of warning messages)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = as_gltf(path, workdir)
    return out, [str(w.message) for w in caught]


def test_ascii_fbx_keeps_its_embedded_texture_and_turns_z_up_into_y_up(data_dir, tmp_path):
    source = data_dir / "characters/fbx/box_ascii_embedded_texture.fbx"
    out, messages = convert(source, tmp_path)
    document = glb(out)
    assert (len(document.meshes), len(document.materials), len(document.textures), len(document.images)) == (1, 1, 1, 1)
    assert document.materials[0].pbrMetallicRoughness.baseColorTexture is not None
    assert document.asset.extras[UNIT_KEY] == 1.0  # UnitScaleFactor 100: one unit is a metre
    # The box is 1.2 units tall along the file's up axis Z; in the GLB that is Y.
    np.testing.assert_allclose(world_extent(out), [1.2, 1.2, 1.2], atol=1e-4)
    assert messages == []


def test_fbx_6_ascii_is_refused_with_its_version(tmp_path):
    old = tmp_path / "old.fbx"
    old.write_text("; FBX 6.1.0 project file\n; ----\n\nFBXHeaderExtension:  {\n\tFBXHeaderVersion: 1003\n"
                   "\tFBXVersion: 6100\n}\n")
    with pytest.raises(InputError, match=r"FBX 6\.1 \(ASCII\) is not supported.*7\.x") as caught:
        as_gltf(old, tmp_path / "out")
    assert caught.value.source == str(old)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_truncated_binary_fbx_is_refused_before_blender_runs(data_dir, tmp_path):
    cut = tmp_path / "cut.fbx"
    cut.write_bytes((data_dir / "characters/fbx/samba_dancing.fbx").read_bytes()[:1_500_000])
    with pytest.raises(InputError, match="truncated"):
        as_gltf(cut, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.fbx"]


def test_not_an_fbx_and_unknown_suffixes_are_refused(tmp_path):
    fake = tmp_path / "fake.fbx"
    fake.write_text("solid cube\nendsolid\n")
    with pytest.raises(InputError, match="not an FBX"):
        as_gltf(fake, tmp_path)
    with pytest.raises(InputError, match="unknown character format"):
        as_gltf(tmp_path / "x.blend", tmp_path)
    with pytest.raises(InputError, match="file not found"):
        as_gltf(tmp_path / "missing.fbx", tmp_path)


def test_gltf_inputs_are_returned_as_they_are(data_dir, tmp_path):
    source = data_dir / "characters/vrm/expressions_sample.vrm"
    assert as_gltf(source, tmp_path) == source


def write_quad_obj(folder, mtl_lines=None):
    """A textured quad OBJ (4 vertices, UVs, two groups) and, with ``mtl_lines``, its .mtl."""
    obj = folder / "quad.obj"
    obj.write_text("mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                   "g lower\nusemtl skin\nf 1/1 2/2 3/3\ng upper\nusemtl skin\nf 1/1 3/3 4/4\n")
    if mtl_lines is not None:
        (folder / "quad.mtl").write_text("newmtl skin\nKd 0.8 0.6 0.5\n" + "".join(line + "\n" for line in mtl_lines))
    return obj


def test_obj_without_its_mtl_warns_once_and_is_written_grey(tmp_path):
    obj = write_quad_obj(tmp_path)
    out, messages = convert(obj, tmp_path / "out")
    assert len(messages) == 1 and "quad.mtl not found" in messages[0] and str(obj) in messages[0]
    document = glb(out)
    assert len(document.materials) == 1
    np.testing.assert_allclose(document.materials[0].pbrMetallicRoughness.baseColorFactor, [0.5, 0.5, 0.5, 1], atol=0.01)
    assert document.asset.extras[UNIT_KEY] == 1.0


def test_ply_vertex_colours_are_kept(tmp_path):
    import trimesh

    mesh = trimesh.creation.icosahedron()
    colours = np.tile([[255, 0, 0, 255]], (len(mesh.vertices), 1)).astype(np.uint8)
    colours[::2] = [0, 0, 255, 255]
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=colours)
    source = tmp_path / "ball.ply"
    mesh.export(source)
    document = glb(as_gltf(source, tmp_path / "out"))
    assert document.meshes[0].primitives[0].attributes.COLOR_0 is not None


def test_vrm_1_humanoid_map_names_the_nodes(data_dir):
    document = pygltflib.GLTF2().load_binary(str(data_dir / "characters/vrm/expressions_sample.vrm"))
    bones = vrm_humanoid(document.extensions, len(document.nodes))
    assert len(bones) == 22
    assert [document.nodes[bones[b]].name for b in ("hips", "leftUpperLeg", "rightHand", "head")] == ["Hips", "UpperLeg.L", "Hand.R", "Head"]


def test_vrm_0_humanoid_list_and_bad_node_index():
    extensions = {"VRM": {"humanoid": {"humanBones": [
        {"bone": "hips", "node": 0, "useDefaultValues": True}, {"bone": "leftUpperLeg", "node": 1}, {"bone": "spine", "node": 2}]}}}
    assert vrm_humanoid(extensions, 3) == {"hips": 0, "leftUpperLeg": 1, "spine": 2}
    assert vrm_humanoid({}, 0) == {} and vrm_humanoid(None, 0) == {}
    extensions["VRM"]["humanoid"]["humanBones"].append({"bone": "head", "node": 7})
    with pytest.raises(InputError, match="'head' refers to node 7"):
        vrm_humanoid(extensions, 3, "avatar.vrm")


# ----------------------------------------------------------------------------- through Blender
@pytest.mark.blender
def test_rigged_binary_fbx_keeps_skin_clip_and_centimetre_unit(data_dir, tmp_path):
    out, messages = convert(data_dir / "characters/fbx/huesitos.fbx", tmp_path)
    document = glb(out)
    assert [len(s.joints) for s in document.skins] == [11]
    assert [a.name for a in document.animations] == ["Armature|Armature|Action"]
    assert document.asset.extras[UNIT_KEY] == pytest.approx(0.01)
    assert messages == []


@pytest.mark.blender
def test_fbx_parts_stay_separate_and_missing_textures_warn_once(data_dir, tmp_path):
    source = data_dir / "characters/fbx/spider.fbx"
    out, messages = convert(source, tmp_path)
    document = glb(out)
    assert len(document.meshes) == 19 and len(document.materials) == 4
    assert len({n.name for n in document.nodes if n.mesh is not None}) == 19
    assert len(messages) == 1 and "SpiderTex.jpg" in messages[0] and str(source) in messages[0]


@pytest.mark.blender
def test_obj_mtl_windows_and_absolute_texture_paths_and_normal_map(tmp_path):
    Image.new("RGB", (4, 4), (200, 120, 90)).save(tmp_path / "diffuse.png")
    Image.new("RGB", (4, 4), (128, 128, 255)).save(tmp_path / "normal.png")
    obj = write_quad_obj(tmp_path, ["map_Kd .\\diffuse.png", "map_Bump C:\\Users\\artist\\maps\\normal.png"])
    out, messages = convert(obj, tmp_path / "out")
    document = glb(out)
    material = document.materials[0]
    assert material.pbrMetallicRoughness.baseColorTexture is not None and material.normalTexture is not None
    assert len(document.images) == 2
    assert sorted(n.name for n in document.nodes if n.mesh is not None) == ["lower", "upper"]
    assert messages == []


@pytest.mark.slow
@pytest.mark.blender
def test_obj_missing_texture_warns_once_and_still_writes(tmp_path):
    obj = write_quad_obj(tmp_path, ["map_Kd .\\gone.jpg"])
    out, messages = convert(obj, tmp_path / "out")
    assert out.is_file() and len(glb(out).meshes) == 2
    assert len(messages) == 1 and "gone.jpg" in messages[0]


def joint_height(path) -> float:
    """Vertical extent (m) of a GLB's skin joints in the rest pose, node transforms applied."""
    import trimesh

    scene = trimesh.load(str(path), force="scene")
    document = glb(path)
    heights = [scene.graph.get(document.nodes[j].name)[0][1, 3] for s in document.skins for j in s.joints]
    return max(heights) - min(heights)


@pytest.mark.slow
@pytest.mark.blender
def test_mixamo_fbx_in_metres_with_its_65_bones_and_clip(data_dir, tmp_path):
    out, _ = convert(data_dir / "characters/fbx/samba_dancing.fbx", tmp_path)
    document = glb(out)
    assert len(document.meshes) == 2 and len(document.materials) == 2
    assert [len(s.joints) for s in document.skins] == [65]
    assert len(document.animations) == 1
    assert document.asset.extras[UNIT_KEY] == pytest.approx(0.01)
    assert 1.4 < joint_height(out) < 2.0  # a person (toe to head-top joint), in metres


def texture_slots(document) -> dict[str, list[str]]:
    """Material name -> the texture slots it fills (base colour, normal, metallic-roughness)."""
    return {m.name: [slot for slot, texture in (("base", m.pbrMetallicRoughness.baseColorTexture),
                                                ("normal", m.normalTexture),
                                                ("metal-rough", m.pbrMetallicRoughness.metallicRoughnessTexture))
                     if texture is not None] for m in document.materials}


@pytest.mark.slow
@pytest.mark.blender
def test_textured_rigged_glb_to_fbx_and_back_keeps_textures_and_bones(data_dir, tmp_path):
    from animacy.io.fbx import glb_to_fbx

    source = data_dir / "characters/gltf/readyplayer.me.glb"
    before = glb(source)
    report = glb_to_fbx(source, tmp_path / "avatar.fbx")
    assert (tmp_path / "avatar.fbx").read_bytes()[:18] == b"Kaydara FBX Binary"
    assert report["images"] == len(before.images) == 19
    after = glb(as_gltf(tmp_path / "avatar.fbx", tmp_path / "back"))
    # FBX has no packed metallic-roughness map: those 4 of the 19 are dropped, every
    # material keeps its own base-colour and normal maps.
    kept = {name: [s for s in slots if s != "metal-rough"] for name, slots in texture_slots(before).items()}
    assert texture_slots(after) == kept
    assert len(after.images) == 15
    assert {after.nodes[j].name for s in after.skins for j in s.joints} == \
        {before.nodes[j].name for s in before.skins for j in s.joints}


@pytest.mark.slow
@pytest.mark.blender
def test_glb_to_fbx_keeps_factored_base_colour_and_each_objects_own_clips(data_dir, tmp_path):
    """Soldier: a base colour factor of 0.8 times the diffuse map (a Multiply node in
    Blender, which the FBX exporter does not see through) and four clips that also move
    three finger-tip nodes outside the skin (empties in Blender, whose actions the exporter
    baked onto the armature too). Back from FBX: every material has its base-colour and
    normal maps, and the armature has its four clips, once each."""
    from animacy.io.fbx import glb_to_fbx

    source = data_dir / "characters/gltf/Soldier.glb"
    before = glb(source)
    glb_to_fbx(source, tmp_path / "soldier.fbx")
    after = glb(as_gltf(tmp_path / "soldier.fbx", tmp_path / "back"))
    assert texture_slots(after) == texture_slots(before) == {name: ["base", "normal"] for name in texture_slots(before)}
    armature_clips = sorted(a.name for a in after.animations if a.name.startswith("Character|"))
    assert armature_clips == [f"Character|Character|{clip.name}_Character" for clip in sorted(before.animations, key=lambda a: a.name)]


@pytest.mark.slow
@pytest.mark.blender
def test_glb_to_fbx_keeps_a_clip_of_morph_weights_alone(data_dir, tmp_path):
    """The Horse's one clip animates its 15 morph targets and nothing else (no skin, no node
    motion): Blender's FBX exporter made no stack for it. Back from FBX, the clip is there
    and the weights still run from 0 to 1."""
    from animacy.io.fbx import glb_to_fbx

    glb_to_fbx(data_dir / "characters/gltf/Horse.glb", tmp_path / "horse.fbx")
    channels = animation_channels(as_gltf(tmp_path / "horse.fbx", tmp_path / "back"))
    weights = [values for (_, _, path), (_, values, _) in channels.items() if path == "weights"]
    assert len(weights) == 1
    assert weights[0].min() < 0.01 and weights[0].max() > 0.99


@pytest.mark.slow
@pytest.mark.blender
def test_fbx_readers_bench_quick_counts_match_blender():
    import subprocess
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "bench" / "fbx_readers.py"
    done = subprocess.run([sys.executable, str(bench), "--quick"], capture_output=True, text=True, check=True)
    rows = [line.split() for line in done.stdout.splitlines() if line.startswith("fbx/")]
    ours = {row[0]: row for row in rows if row[1] == "as_gltf"}
    assert set(ours) == {"fbx/huesitos.fbx", "fbx/box_ascii_embedded_texture.fbx"}
    assert all(row[9] == "0" for row in ours.values())  # validator errors
    reference = next(row for row in rows if row[:2] == ["fbx/huesitos.fbx", "blender"])
    assert ours["fbx/huesitos.fbx"][2:7] == reference[2:7]  # meshes, materials, images, bones, clips


@pytest.mark.slow
@pytest.mark.blender
def test_fbx_readers_speed_quick_reports_every_step():
    """bench/fbx_readers.py --speed --quick: each step timed, both targets judged against
    Blender's own import (no wall-clock limit here: the bench reports it)."""
    import subprocess
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "bench" / "fbx_readers.py"
    done = subprocess.run([sys.executable, str(bench), "--speed", "--quick"], capture_output=True, text=True, check=True)
    steps = [line.split(" | ")[0].strip("| ").strip() for line in done.stdout.splitlines() if line.startswith("| ")]
    assert {"read_asset (the whole load)", "write_fbx (the whole write)", "Blender start and quit, empty scene"} <= set(steps)
    verdicts = [line for line in done.stdout.splitlines() if "× Blender's own import" in line]
    assert [v.split(":")[0] for v in verdicts] == ["read_asset", "write_fbx"]


def test_mesh_with_nan_vertices_is_refused_before_the_glb(tmp_path):
    """A PLY/OFF with NaN coordinates is one InputError naming it (NaN broke the GLB's JSON)."""
    source = tmp_path / "nan.off"
    source.write_text("OFF\n3 1 0\n0 0 0\nnan 1 0\n1 0 0\n3 0 1 2\n")
    with pytest.raises(InputError, match="NaN or infinite") as caught:
        as_gltf(source, tmp_path / "work")
    assert "nan.off" in str(caught.value)
    assert not (tmp_path / "work" / "nan.glb").exists()


def animation_channels(path) -> dict[tuple[str, str, str], tuple[np.ndarray, np.ndarray, str]]:
    """``(clip, node name, path) -> (key times (K,), values (K, 3 | 4), interpolation)`` of a GLB."""
    from animacy.io.gltf import load_gltf_file, read_accessor

    doc = load_gltf_file(path)
    document = doc.gltf
    return {(clip.name, document.nodes[channel.target.node].name, channel.target.path):
            (read_accessor(doc, clip.samplers[channel.sampler].input)[:, 0],
             read_accessor(doc, clip.samplers[channel.sampler].output), clip.samplers[channel.sampler].interpolation)
            for clip in document.animations for channel in clip.channels}


def test_bone_clips_compose_the_keyed_basis_with_the_nodes_rest(tmp_path):
    """add_bone_clips: each channel's value is that of ``N · T(l) · R(q) · S(s)`` (``N`` the
    node's rest local matrix from the GLB, rotated and translated), keyed at frame / fps;
    the GLB written back reads as glTF."""
    from animacy import rotations
    from animacy.io.gltf import trs_matrices
    from animacy.io.interchange import BoneKeys, add_bone_clips, write_glb_chunks

    rng = np.random.default_rng(3)
    rest_rotation = rotations.normalize(rng.normal(size=4))
    document = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 0}], "scenes": [{"nodes": [0]}],
                "nodes": [{"name": "Armature", "children": [1]},
                          {"name": "hips", "translation": [0.1, 1.0, -0.2], "rotation": rest_rotation.tolist(), "children": [2]},
                          {"name": "spine", "translation": [0.0, 0.3, 0.0]}]}
    blob = bytearray()
    frames = np.array([1.0, 2.0, 5.0])
    location, scale = rng.normal(size=(3, 3)), rng.uniform(0.5, 2.0, size=(3, 3))
    turn = rotations.normalize(rng.normal(size=(3, 4)))  # x, y, z, w
    keys = BoneKeys("Armature", [{"clip": "walk", "bone": "hips", "property": p, "interpolation": "LINEAR"}
                                 for p in ("location", "rotation_quaternion", "scale")]
                    + [{"clip": "wave", "bone": "spine", "property": "rotation_quaternion", "interpolation": "STEP"}],
                    [frames, frames, frames, frames[:2]], [location, turn[:, [3, 0, 1, 2]], scale, turn[:2, [3, 0, 1, 2]]],
                    1 / 30)
    add_bone_clips(document, blob, keys)
    write_glb_chunks(tmp_path / "clips.glb", document, blob)
    channels = animation_channels(tmp_path / "clips.glb")
    assert [a.name for a in glb(tmp_path / "clips.glb").animations] == ["walk", "wave"]
    times, translation, interpolation = channels[("walk", "hips", "translation")]
    np.testing.assert_allclose(times, frames / 30, rtol=1e-6)
    assert interpolation == "LINEAR" and channels[("wave", "spine", "rotation")][2] == "STEP"
    rest = trs_matrices([0.1, 1.0, -0.2], rest_rotation, [1.0, 1.0, 1.0])
    expected = rest @ trs_matrices(location, turn, scale)
    written = trs_matrices(translation, channels[("walk", "hips", "rotation")][1], channels[("walk", "hips", "scale")][1])
    np.testing.assert_allclose(written, expected, atol=1e-5)
    spine = channels[("wave", "spine", "rotation")][1]
    np.testing.assert_allclose(np.abs(np.sum(spine * turn[:2], axis=1)), 1.0, atol=1e-6)  # unrotated rest: q itself


@pytest.mark.slow
@pytest.mark.blender
def test_fbx_clips_from_bone_keys_equal_blenders_own_gltf_export(data_dir, tmp_path):
    """samba_dancing's clip taken from its F-curve keys (the conversion's fast path) against
    the clip Blender's glTF exporter writes from the same import: the same channels, key
    times and interpolation, and the same local translations, rotations and scales."""
    from animacy.eval.blender import run_blender_script
    from animacy.io.interchange import BLENDER_TO_GLB, BoneKeys, add_bone_clips, read_glb_chunks, write_glb_chunks

    source = data_dir / "characters/fbx/samba_dancing.fbx"
    exported = run_blender_script(BLENDER_TO_GLB, source, tmp_path / "exporter.glb")
    report = run_blender_script(BLENDER_TO_GLB, source, tmp_path / "keys.glb", tmp_path / "keys.npz")
    assert exported["bone_keys"] is None and len(report["bone_keys"]) == 52 * 3  # 52 keyed bones x T, R, S
    document, blob = read_glb_chunks(tmp_path / "keys.glb")
    assert not document.get("animations")
    add_bone_clips(document, blob, BoneKeys.load(report, tmp_path / "keys.npz"))
    write_glb_chunks(tmp_path / "keys.glb", document, blob)
    ours, theirs = animation_channels(tmp_path / "keys.glb"), animation_channels(tmp_path / "exporter.glb")
    assert ours.keys() == theirs.keys()
    for key, (times, values, interpolation) in theirs.items():
        assert interpolation == ours[key][2] and np.array_equal(times, ours[key][0]), key
        if key[2] == "rotation":  # either sign is the same rotation
            sign = np.sign(np.sum(values * ours[key][1], axis=1, keepdims=True))
            np.testing.assert_allclose(ours[key][1] * sign, values, atol=1e-5, err_msg=str(key))
        else:  # centimetres below the armature's 0.01 scale: 1e-4 relative
            np.testing.assert_allclose(ours[key][1], values, rtol=1e-4, atol=1e-4, err_msg=str(key))


def binary_fbx(version: int, settings: dict[str, float]) -> bytes:
    """A binary FBX of ``version`` with a ``FBXHeaderExtension`` record, then ``GlobalSettings``
    holding ``Version`` and a ``Properties70`` list of ``P`` records
    (name, type, label, flags, double value): the layout of Blender's and Autodesk's files."""
    import struct

    head = struct.Struct("<QQQB" if version >= 7500 else "<IIIB")
    null = b"\0" * head.size

    def record(offset: int, name: bytes, properties: bytes, count: int, children: list) -> bytes:
        body = offset + head.size + len(name) + len(properties)
        nested = b""
        for child in children:
            nested += child(body + len(nested))
        if children:
            nested += null
        return head.pack(body + len(nested), count, len(properties), len(name)) + name + properties + nested

    def text(value: str) -> bytes:
        return b"S" + struct.pack("<I", len(value)) + value.encode()

    def p(name: str, value: float):
        props = text(name) + text("double") + text("Number") + text("") + b"D" + struct.pack("<d", value)
        return lambda offset: record(offset, b"P", props, 5, [])

    start = b"Kaydara FBX Binary  \x00\x1a\x00" + struct.pack("<I", version)
    extension = record(len(start), b"FBXHeaderExtension", b"I" + struct.pack("<i", 1003), 1, [])
    settings_at = len(start) + len(extension)
    global_settings = record(settings_at, b"GlobalSettings", b"", 0, [
        lambda offset: record(offset, b"Version", b"I" + struct.pack("<i", 1000), 1, []),
        lambda offset: record(offset, b"Properties70", b"", 0, [p(k, v) for k, v in settings.items()])])
    return start + extension + global_settings + null


@pytest.mark.parametrize("version", [7400, 7500])
def test_binary_fbx_unit_setting_is_read_from_its_global_settings(tmp_path, version):
    from animacy.io.interchange import binary_fbx_setting, check_fbx_complete, fbx_header

    source = tmp_path / "settings.fbx"
    source.write_bytes(binary_fbx(version, {"UpAxis": 2.0, "UnitScaleFactor": 2.54}))
    assert fbx_header(source).version == version
    check_fbx_complete(source, version)  # the test file is well formed
    assert binary_fbx_setting(source, version, "UnitScaleFactor") == 2.54
    assert binary_fbx_setting(source, version, "UpAxis") == 2.0
    assert binary_fbx_setting(source, version, "FrontAxis") is None


def test_binary_fbx_setting_stops_at_a_corrupt_nested_record(tmp_path):
    """A nested record whose end offset is its own start (a corrupt file that
    check_fbx_complete's top-level walk passes) ends that list: the setting is not found,
    where the walk looped on it for ever; a property running past its record too."""
    import struct

    from animacy.io.interchange import binary_fbx_setting, check_fbx_complete

    data = bytearray(binary_fbx(7400, {"UnitScaleFactor": 2.54}))
    version = data.index(b"\x07Version") - 12  # the Version record inside GlobalSettings
    struct.pack_into("<I", data, version, version)
    source = tmp_path / "looping.fbx"
    source.write_bytes(data)
    check_fbx_complete(source, 7400)
    assert binary_fbx_setting(source, 7400, "UnitScaleFactor") is None
    data = bytearray(binary_fbx(7400, {"UnitScaleFactor": 2.54}))
    struct.pack_into("<I", data, data.index(b"UnitScaleFactor") - 4, 1 << 30)  # the name's length runs past the file
    source.write_bytes(data)
    assert binary_fbx_setting(source, 7400, "UnitScaleFactor") is None
