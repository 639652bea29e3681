"""FBX export through headless Blender: the file exists, and Blender reads back what we wrote."""
import numpy as np
import pytest
import scipy.sparse as sp

from animacy import Motion, Rig, Skeleton
from animacy import rotations as R
from animacy.eval.blender import BlenderUnavailable
from animacy.io.fbx import write_fbx

pytestmark = pytest.mark.blender


def test_fbx_export_keeps_bones_vertices_and_animation(tmp_path):
    import trimesh

    bar = trimesh.creation.box(extents=(0.2, 2.0, 0.2))
    bar.apply_translation([0, 1.0, 0])
    skeleton = Skeleton(["root", "mid", "tip"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 2, 0]])
    nearest = np.clip(np.round(bar.vertices[:, 1]).astype(int), 0, 1)
    weights = sp.csr_matrix((np.ones(len(nearest)), (np.arange(len(nearest)), nearest)), shape=(len(nearest), 3))
    rig = Rig(bar.vertices, bar.faces, skeleton, weights)
    q = R.identity((10, 3))
    q[:, 1] = R.normalize(np.c_[np.zeros((10, 2)), np.sin(np.linspace(0, 0.5, 10)), np.cos(np.linspace(0, 0.5, 10))])
    motion = Motion(skeleton, q, np.zeros((10, 3)), 30)
    out = tmp_path / "bar.fbx"
    try:
        report = write_fbx(out, rig, {"bend": motion})
    except BlenderUnavailable as err:
        pytest.fail(str(err))
    assert out.stat().st_size > 1000
    assert out.read_bytes()[:18] == b"Kaydara FBX Binary"
    assert report["bones"] == 3 and report["vertices"] == len(bar.vertices) and report["actions"] >= 1
    assert [p.name for p in tmp_path.iterdir()] == ["bar.fbx"]


@pytest.mark.slow
def test_fbx_output_of_a_textured_character_keeps_its_look_and_clips(data_dir, tmp_path):
    """``-o x.fbx`` of a user's character (Soldier: 49 Mixamo bones, 2 textures, 4 clips)
    is that file with the new clip: Blender exports its images, materials and bones."""
    from animacy.io.asset_gltf import read_asset
    from animacy.pipeline import write_outputs

    asset = read_asset(data_dir / "characters" / "gltf" / "Soldier.glb")
    out = tmp_path / "soldier.fbx"
    report = write_fbx(out, asset.rig, {"animate": asset.clips["Walk"]}, asset=asset)
    assert report["bones"] == 49 and report["images"] == 2 and report["materials"] == len(asset.document.gltf.materials)
    assert report["actions"] >= len(asset.clips) + 1  # Blender's glTF importer makes an action per clip and object
    write_outputs(asset.rig, asset.clips["Run"], tmp_path / "via_outputs.fbx", asset=asset, replace_animations=True)
    assert (tmp_path / "via_outputs.fbx").read_bytes()[:18] == b"Kaydara FBX Binary"
