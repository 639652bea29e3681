"""CharacterAsset: the user's character read whole and written back with a skin and a clip."""
import numpy as np
import pytest
import scipy.sparse as sp

from animacy import rotations
from animacy.cli import main
from animacy.io.asset_gltf import affine_inverse, read_asset, write_asset_glb
from animacy.io.gltf import GltfImportWarning, load_gltf_file, read_gltf
from animacy.io.gltf_validate import ValidatorUnavailable, validate_gltf
from animacy.motion import Motion
from animacy.pipeline import correspondence, follow_cameras, load_character, load_human_motion
from animacy.rig import Rig
from animacy.skeleton import Skeleton

VRM_SAMPLE = ("characters", "vrm", "expressions_sample.vrm")


def _validator_errors(path) -> int | None:
    """The Khronos validator's error count, None where it is not installed."""
    try:
        return validate_gltf(path)["errors"]
    except ValidatorUnavailable:
        return None


def _counts(path) -> dict:
    gltf = load_gltf_file(path).gltf
    primitives = [p for m in gltf.meshes for p in m.primitives]
    return {
        "meshes": len(gltf.meshes), "primitives": len(primitives), "materials": len(gltf.materials),
        "textures": len(gltf.textures), "images": len(gltf.images), "samplers": len(gltf.samplers),
        "morph targets": sum(len(p.targets or []) for p in primitives),
        "uv sets": sum(p.attributes.TEXCOORD_0 is not None for p in primitives),
        "colours": sum(p.attributes.COLOR_0 is not None for p in primitives),
        "node names": [n.name for n in gltf.nodes],
    }


def test_skinned_asset_keeps_its_rig_and_vertices(data_dir):
    path = data_dir / "rigged" / "CesiumMan.glb"
    asset = read_asset(path)
    rig, clips = read_gltf(path)
    assert asset.rig.skeleton.names == rig.skeleton.names
    assert list(asset.clips) == list(clips)
    # one skinned primitive: the flattened vertices are the rig's bind-pose mesh
    assert len(asset.spans) == 1 and asset.spans[0].count == rig.num_vertices
    np.testing.assert_allclose(asset.vertices, rig.vertices, atol=1e-9)
    nodes = asset.document.gltf.nodes
    assert [nodes[n].name for n in asset.joint_nodes] == rig.skeleton.names


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RiggedSimple.glb"])
def test_clip_on_existing_joints_round_trips(data_dir, tmp_path, name):
    """A file's own clip written back as a new clip on its joint nodes poses the joints
    as the original clip does; everything else of the file is kept."""
    path = data_dir / "rigged" / name
    asset = read_asset(path)
    clip_name, clip = next(iter(asset.clips.items()))
    out = tmp_path / "out.glb"
    write_asset_glb(out, asset, asset.rig, {"copy": clip})
    rig2, clips2 = read_gltf(out)
    assert rig2.skeleton.names == asset.rig.skeleton.names
    assert set(clips2) == {clip_name, "copy"}
    error = np.abs(clips2["copy"].world_positions() - clip.world_positions()).max()
    assert error < 1e-5 * asset.size
    assert _counts(out) == _counts(path)
    assert _validator_errors(out) in (0, None)


def _two_joint_rig(asset) -> Rig:
    """A two-joint rig of the asset's vertices (weights blending along the longest axis)."""
    lo, hi = asset.vertices.min(axis=0), asset.vertices.max(axis=0)
    axis = int(np.argmax(hi - lo))
    a, b = (lo + hi) / 2, (lo + hi) / 2
    a[axis], b[axis] = lo[axis], hi[axis]
    t = np.clip((asset.vertices[:, axis] - lo[axis]) / (hi[axis] - lo[axis]), 0, 1)
    skeleton = Skeleton(["base", "tip"], np.array([-1, 0]), np.stack([a, b]))
    return Rig(asset.vertices, asset.faces, skeleton, sp.csr_matrix(np.c_[1 - t, t]))


@pytest.mark.filterwarnings("ignore:.*morph:UserWarning")
def test_unskinned_asset_gets_a_skin_and_keeps_its_look(data_dir, tmp_path):
    """Horse: vertex colours, a morph-target clip, centimetre scale. The new skin leaves
    the bind pose where the file showed it, and keeps morph targets and the morph clip."""
    path = data_dir / "characters" / "gltf" / "Horse.glb"
    asset = read_asset(path)
    assert asset.rig is None and asset.size > 100
    rig = _two_joint_rig(asset)
    frames = 5
    bend = np.zeros((frames, 2, 4))
    bend[..., 3] = 1.0
    bend[:, 1] = [0.0, np.sin(0.2), 0.0, np.cos(0.2)]
    motion = Motion(rig.skeleton, bend, np.repeat(rig.skeleton.rest_positions[:1], frames, axis=0), 30.0)
    out = tmp_path / "horse.glb"
    write_asset_glb(out, asset, rig, {"animate": motion})
    again, clips = read_gltf(out)  # the morph targets are there: the reader says it ignores them
    np.testing.assert_allclose(again.vertices, asset.vertices, atol=1e-5 * asset.size)
    assert list(clips) == ["animate"]
    np.testing.assert_allclose(clips["animate"].world_positions(), motion.world_positions(), atol=1e-5 * asset.size)
    before, after = _counts(path), _counts(out)
    assert after["node names"][:len(before["node names"])] == before["node names"]
    assert after["node names"][len(before["node names"]):] == ["base", "tip"]
    assert {k: v for k, v in after.items() if k != "node names"} == {k: v for k, v in before.items() if k != "node names"}
    gltf = load_gltf_file(out).gltf
    assert [a.name for a in gltf.animations] == [a.name for a in load_gltf_file(path).gltf.animations] + ["animate"]
    assert len(gltf.skins) == 1
    assert _validator_errors(out) in (0, None)
    write_asset_glb(out, asset, rig, {"animate": motion}, replace_animations=True)
    assert [a.name for a in load_gltf_file(out).gltf.animations] == ["animate"]


def test_external_buffers_merge_and_missing_images_become_placeholders(data_dir, tmp_path):
    asset = read_asset(data_dir / "rigged" / "SimpleSkin.gltf")  # data-URI buffers
    out = tmp_path / "simple.glb"
    write_asset_glb(out, asset, asset.rig)
    written = load_gltf_file(out).gltf
    assert len(written.buffers) == 1 and written.buffers[0].uri is None
    assert _validator_errors(out) in (0, None)

    textured = read_asset(data_dir / "rigged" / "CesiumMan.glb")
    image = textured.document.gltf.images[0]
    image.uri, image.bufferView, image.mimeType = "gone.png", None, None
    with pytest.warns(GltfImportWarning, match="image 0 refers to a missing file 'gone.png'; written as a grey placeholder"):
        write_asset_glb(out, textured, textured.rig)
    kept = load_gltf_file(out).gltf
    assert kept.images[0].uri is None and kept.images[0].mimeType == "image/png"
    assert len(kept.images) == len(textured.document.gltf.images)


def test_cli_convert_keeps_the_character(data_dir, tmp_path, capsys):
    source = data_dir / "characters" / "gltf" / "Horse.glb"
    out = tmp_path / "horse.glb"
    assert main(["convert", str(source), str(out)]) == 0
    assert "1 meshes, 1 materials" in capsys.readouterr().err
    assert _counts(out) == _counts(source)


def test_affine_inverse_matches_lapack():
    """The kept-rig clip writer's inverse of (frames, 4, 4) node matrices with scale and shear."""
    rng = np.random.default_rng(0)
    matrices = np.zeros((30, 2, 4, 4))
    matrices[..., :3, :] = rng.normal(size=(30, 2, 3, 4))
    matrices[..., :3, :3] += 3.0 * np.eye(3)
    matrices[..., 3, 3] = 1.0
    np.testing.assert_allclose(affine_inverse(matrices), np.linalg.inv(matrices), atol=1e-12)
    np.testing.assert_allclose(affine_inverse(matrices) @ matrices, np.broadcast_to(np.eye(4), matrices.shape), atol=1e-12)


def test_load_character_refuses_an_unrigged_file(data_dir):
    from animacy.errors import InputError

    with pytest.raises(InputError, match="has no skin"):
        load_character(data_dir / "characters" / "gltf" / "Horse.glb")


def test_retargeting_is_independent_of_the_character_unit(data_dir):
    """A RigNet humanoid with its own rig scaled ×0.01, ×1, ×100 gets the same joint
    rotations (and proportionally scaled root motion) from the same BVH."""
    from animacy.retarget.transfer import retarget

    rig = load_character(data_dir / "rignet" / "1347_ori.obj", data_dir / "rignet" / "1347_ori_rig.txt")
    human = load_human_motion(data_dir / "mocap" / "cmu_131_01_scaled.bvh").slice(0, 40)
    motions = {}
    for factor in (0.01, 1.0, 100.0):
        scaled = Rig(rig.vertices * factor, rig.faces, rig.skeleton.scaled(factor), rig.weights)
        pairs, key, chains = correspondence(scaled)
        motions[factor] = retarget(human, None, scaled.skeleton, pairs, key, chains)
    for factor in (0.01, 100.0):
        assert np.abs(motions[factor].rotations - motions[1.0].rotations).max() < 1e-6
        np.testing.assert_allclose(motions[factor].root_positions / factor, motions[1.0].root_positions, atol=1e-6)


def test_preview_of_a_centimetre_character_is_not_blank(data_dir):
    """Horse stands ~300 units tall: the preview camera's clipping planes follow its size."""
    from animacy.render import Renderer

    asset = read_asset(data_dir / "characters" / "gltf" / "Horse.glb")
    camera = follow_cameras(asset.vertices[None], 96, 96)[0]
    background = (1.0, 1.0, 1.0)
    with Renderer(96, 96) as renderer:
        image = renderer.render([(asset.vertices.astype(np.float32), asset.faces, (0.5, 0.4, 0.3))], camera, background=background)
    covered = np.any(np.abs(image.astype(int) - 255) > 10, axis=-1).mean()
    assert covered > 0.05


def test_preview_surface_maps_the_textures_and_keeps_the_factors(data_dir):
    """CesiumMan's one material is a base-colour texture: the preview maps it (an atlas of
    its one image, every vertex's UV in its rectangle) and draws it, varied over the body
    as the texture is; a material without a texture gives its base colour factor."""
    from animacy.io.asset_gltf import preview_surface
    from animacy.render import Renderer

    asset = read_asset(data_dir / "rigged" / "CesiumMan.glb")
    colours, texturing = preview_surface(asset)
    np.testing.assert_allclose(colours, 1.0)  # factor white, no COLOR_0: the texture alone colours it
    assert texturing.atlas.dtype == np.uint8 and texturing.atlas.ndim == 3
    assert np.all(texturing.rect[:, 2] > 0) and len(np.unique(texturing.rect, axis=0)) == 1
    camera = follow_cameras(asset.vertices[None], 96, 96)[0]
    with Renderer(96, 96) as renderer:
        textured = renderer.render([(asset.vertices, asset.faces, colours, None, texturing)], camera)
        plain = renderer.render([(asset.vertices, asset.faces, colours)], camera)
    body = np.any(plain != 255, axis=-1)
    chroma = lambda image: np.ptp(image[body].astype(int), axis=-1)  # noqa: E731  0 for greys
    assert chroma(plain).max() == 0 and chroma(textured).mean() > 10  # the texture's blues and greens show
    pbr = asset.document.gltf.materials[0].pbrMetallicRoughness
    pbr.baseColorTexture, pbr.baseColorFactor = None, [0.2, 0.4, 0.6, 1.0]
    colours, texturing = preview_surface(asset)
    assert texturing is None
    np.testing.assert_allclose(colours, np.tile([0.2, 0.4, 0.6], (len(asset.vertices), 1)))


def test_preview_surface_follows_the_texture_transform(data_dir):
    """The VRM sample's validation window samples one cell of its texture sheet through
    KHR_texture_transform (scale 1/8): its UVs, scaled, span one eighth."""
    from animacy.io.asset_gltf import preview_surface

    asset = read_asset(data_dir.joinpath(*VRM_SAMPLE))
    _, texturing = preview_surface(asset)
    window = next(span for span in asset.spans if asset.document.gltf.nodes[span.node].name == "Validation Window")
    uv = texturing.uv[window.start:window.start + window.count]
    np.testing.assert_allclose(np.ptp(uv, axis=0), [0.125, 0.125], atol=1e-6)


def test_rig_rows_follow_the_asset_rows(data_dir):
    """RobotExpressive skins its hands and hangs its other parts below joints: the rig lists
    its vertices in the asset's row order (node order), so per-vertex colours and the
    preview's skinning agree. The skinned hands came first, and the preview put the hands'
    colours on the feet and torso."""
    asset = read_asset(data_dir / "rigged" / "RobotExpressive.glb")
    gltf = asset.document.gltf
    assert asset.rig.num_vertices == len(asset.vertices)
    skinned = [span for span in asset.spans if gltf.nodes[span.node].skin is not None]
    rigid = [span for span in asset.spans if gltf.nodes[span.node].skin is None]
    assert skinned and rigid and skinned[0].start > rigid[0].start
    for span in skinned:  # bind space = the file's placement for skinned meshes: the same rows
        rows = slice(span.start, span.start + span.count)
        np.testing.assert_allclose(asset.rig.vertices[rows], asset.vertices[rows], atol=1e-9 * asset.size)
    np.testing.assert_array_equal(asset.rig.faces, asset.faces)


def test_preview_surface_reads_a_texture_in_a_data_uri(data_dir):
    """A texture given as a data URI (an embedded .gltf) is the same atlas as the same
    texture in the GLB's buffer (it was read as a file name, so the base colour alone)."""
    import base64

    from animacy.io.asset_gltf import preview_surface

    asset = read_asset(data_dir / "rigged" / "CesiumMan.glb")
    expected = preview_surface(asset)[1]
    gltf = asset.document.gltf
    image = gltf.images[gltf.textures[0].source]
    view = gltf.bufferViews[image.bufferView]
    raw = asset.document.buffers[view.buffer][(view.byteOffset or 0):(view.byteOffset or 0) + view.byteLength]
    image.bufferView, image.uri = None, f"data:{image.mimeType};base64," + base64.b64encode(raw).decode()
    np.testing.assert_array_equal(preview_surface(asset)[1].atlas, expected.atlas)


@pytest.mark.slow
def test_asset_fidelity_bench_quick():
    """bench/asset_fidelity.py --quick: counts kept (plus a skin and a clip), 0 validator
    errors, the preview never blank."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("asset_fidelity", Path(__file__).parents[1] / "bench" / "asset_fidelity.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rows = bench.main(["--quick"])
    assert len(rows) == 4 and not any("error" in row for row in rows)
    for row in rows:
        before, after = row["before"], row["after"]
        added_clip = row["path"] == "animate"
        assert after["clips"] == before["clips"] + added_clip
        assert {k: v for k, v in after.items() if k not in ("bones", "clips")} == {k: v for k, v in before.items() if k not in ("bones", "clips")}
        assert after["bones"] == before["bones"] or (before["bones"] == 0 and added_clip)
        assert row["errors"] in ("0", "-")
        if added_clip:
            assert row["coverage"] >= 0.01


@pytest.mark.slow
def test_motion_sources_bench_quick():
    """bench/motion_sources.py --quick: a Character Creator take, a CMU take and a glTF
    clip retarget onto a RigNet character with their frame count and duration."""
    from conftest import load_bench

    rows = load_bench("motion_sources").main(["--quick"])
    assert len(rows) == 3 and not any("refused" in row for row in rows)
    for row in rows:
        (result,) = row["results"].values()
        assert "error" not in result, result
        assert result["frames"] == row["frames"] and result["kept"]
        assert abs(result["duration"] - row["duration"]) < 1e-3


def _bend_degrees(motion: Motion, joints: list[int]) -> float:
    """The largest turn (degrees) of any of ``joints`` relative to its parent, over the frames."""
    return float(np.degrees(rotations.angle(motion.rotations[:, joints])).max())


@pytest.mark.parametrize("path, pairs, bending", [
    # two joints on one point: the leaf's bone is where its skin lies (up the strip)
    ("rigged/SimpleSkin.gltf", [("chest", "node_2")], ["node_2"]),
    # a post forking into a horizontal branch (the longest path) and a shorter upright one
    pytest.param("characters/fbx/huesitos.fbx", [("chest", "Bone.004"), ("head", "Bone.006_end")],
                 ["Bone.001", "Bone.002", "Bone.004", "Bone.005", "Bone.006"], marks=pytest.mark.blender),
])
def test_a_body_with_nothing_found_moves_its_longest_chain_as_the_trunk(data_dir, path, pairs, bending):
    """Before, both were refused ("no limbs, spine or head found ... give the pairs with
    --map"); now the longest chain from the root follows the performer's spine and bends."""
    from animacy.pipeline import describe_map
    from animacy.retarget.transfer import retarget

    rig = load_character(data_dir / path)
    found, key, chains = correspondence(rig)
    assert found == pairs
    assert "the longest chain" in describe_map(found, chains, rig.skeleton)
    side = np.cross([0, 1.0, 0], chains.forward)
    assert np.std(rig.vertices @ chains.forward) < np.std(rig.vertices @ side)  # it shows its broad side
    human = load_human_motion(data_dir / "mocap" / "cmu_131_01_scaled.bvh").slice(0, 120)
    out = retarget(human, None, rig.skeleton, found, key, chains)
    # the chain's joints that own a bone turn against their parents, not the root alone
    assert _bend_degrees(out, [rig.skeleton.index(c) for c in bending]) > 5.0


def test_a_body_with_no_bone_to_bend_is_one_clear_error(data_dir):
    """SimpleSkin's strip with its skin taken away from the leaf: two joints on one point
    and nothing that says which way the leaf's bone runs."""
    from animacy.errors import InputError

    rig = read_asset(data_dir / "rigged" / "SimpleSkin.gltf").rig
    on_root = sp.csr_matrix(np.c_[np.ones(rig.num_vertices), np.zeros(rig.num_vertices)])
    rootbound = Rig(rig.vertices, rig.faces, rig.skeleton, on_root)
    with pytest.raises(InputError, match=r"no limbs, spine or head found among its 2 joints, and no bone to bend"):
        correspondence(rootbound)



def test_vrm_without_a_skin_is_rigged_by_its_humanoid_nodes(data_dir, tmp_path):
    """The VRM sample has no skin: its 22 humanoid bone nodes are its rig and the panels
    below its head node move with it. A retargeted clip drives those nodes (no skin is
    added) and reads back as the same motion; everything else of the file is kept."""
    from animacy.retarget.transfer import retarget

    path = data_dir.joinpath(*VRM_SAMPLE)
    asset = read_asset(path)
    assert asset.rig.skeleton.num_joints == 22 and len(asset.humanoid) == 22
    head = asset.rig.skeleton.index(asset.humanoid["head"])
    assert np.all(asset.rig.weights.toarray().argmax(axis=1) == head)
    np.testing.assert_allclose(asset.rig.vertices, asset.vertices, atol=1e-9)
    human = load_human_motion(data_dir / "mocap" / "cmu_131_01_scaled.bvh").slice(0, 40)
    pairs, key, chains = correspondence(asset.rig, humanoid=asset.humanoid)
    motion = retarget(human, None, asset.rig.skeleton, pairs, key, chains)
    out = tmp_path / "animated.vrm.glb"
    write_asset_glb(out, asset, asset.rig, {"animate": motion})
    back = read_asset(out)
    assert not back.document.gltf.skins and back.rig.skeleton.names == asset.rig.skeleton.names
    (read_rotations, read_positions), (rotations_, positions) = back.clips["animate"].world(), motion.world()
    assert np.abs(read_positions - positions).max() < 1e-5 * asset.size
    assert rotations.angle(rotations.multiply(rotations.inverse(rotations_), read_rotations)).max() < 1e-4
    assert np.ptp(rotations.angle(read_rotations[:, head])) > 0.05  # the head, and the panels with it, moves
    assert _counts(out) == _counts(path)
    assert _validator_errors(out) in (0, None)


def test_vrm_correspondences_follow_its_humanoid_map_whatever_the_names(data_dir):
    """With every node renamed to something no naming scheme knows, the humanoid map still
    gives the same correspondences and the tool names of ``--names``; without the map the
    names give none."""
    from animacy.io.asset_gltf import asset_from_document
    from animacy.pipeline import named_outputs
    from animacy.retarget.chains import FACING_ASSUMED
    from animacy.retarget.naming import name_pairs
    from animacy.retarget.transfer import retarget

    path = data_dir.joinpath(*VRM_SAMPLE)
    asset = read_asset(path)
    expected = correspondence(asset.rig, humanoid=asset.humanoid)[0]
    document = load_gltf_file(path)
    for index, node in enumerate(document.gltf.nodes):
        node.name = f"node{index:02d}"
    renamed = asset_from_document(path, document)
    assert name_pairs(renamed.rig.skeleton) is None
    pairs = correspondence(renamed.rig, humanoid=renamed.humanoid)[0]
    index_of = {name: j for j, name in enumerate(asset.rig.skeleton.names)}
    assert [(h, renamed.rig.skeleton.names[index_of[c]]) for h, c in expected] == list(pairs)
    assert len(pairs) == 14
    pairs, key, chains = correspondence(renamed.rig, humanoid=renamed.humanoid)
    assert chains.body == "biped" and not any(n.startswith(FACING_ASSUMED) for n in chains.notes)  # facing from the map
    human = load_human_motion(data_dir / "mocap" / "cmu_131_01_scaled.bvh").slice(0, 5)
    motion = retarget(human, None, renamed.rig.skeleton, pairs, key, chains)
    named_rig, _, named_asset = named_outputs(renamed.rig, motion, renamed, "vrm", chains)
    bones = {bone: named_rig.skeleton.names[index_of[joint]] for bone, joint in asset.humanoid.items()}
    assert all(bones[b] == b for b in ("hips", "leftUpperLeg", "rightLowerArm", "leftHand", "head"))
    assert [named_asset.document.gltf.nodes[n].name for n in named_asset.joint_nodes] == named_rig.skeleton.names
