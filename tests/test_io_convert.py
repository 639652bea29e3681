import numpy as np
import pytest

from animacy.cli import main
from animacy.io.bvh import read_bvh
from animacy.io.mesh import load_mesh
from animacy.io.rignet import read_rig_txt
from animacy.io.skeleton_files import read_skeleton


def test_mesh_chain_keeps_vertex_order(data_dir, tmp_path):
    source = data_dir / "rignet" / "8184_ori.obj"
    vertices, faces = load_mesh(source)
    steps = [source, tmp_path / "a.ply", tmp_path / "b.off", tmp_path / "c.glb", tmp_path / "d.obj"]
    for a, b in zip(steps, steps[1:]):
        assert main(["convert", str(a), str(b)]) == 0
    again, again_faces = load_mesh(steps[-1])
    np.testing.assert_array_equal(again_faces, faces)
    np.testing.assert_allclose(again, vertices, atol=1e-6 * np.abs(vertices).max())


def test_rig_to_json_drops_weights_with_a_note(data_dir, tmp_path, capsys):
    source = data_dir / "rignet" / "1347_ori_rig.txt"
    assert main(["convert", str(source), str(tmp_path / "s.json")]) == 0
    assert "holds no skin weights" in capsys.readouterr().err
    assert main(["convert", str(tmp_path / "s.json"), str(tmp_path / "s.tgf")]) == 0
    assert main(["convert", str(source), str(tmp_path / "copy.txt")]) == 0
    skel, weights = read_rig_txt(source)
    for path in ("s.json", "copy.txt"):
        other, other_weights = read_skeleton(tmp_path / path)
        assert other.names == skel.names
        np.testing.assert_array_equal(other.rest_positions, skel.rest_positions)
    assert abs(other_weights - weights).max() < 2e-6
    tgf, _ = read_skeleton(tmp_path / "s.tgf")
    np.testing.assert_array_equal(tgf.parents, skel.parents)


def test_bvh_to_bvh_keeps_orders_and_positions(data_dir, tmp_path):
    source = data_dir / "mocap" / "cmu_131_02_scaled.bvh"
    out = tmp_path / "copy.bvh"
    assert main(["convert", str(source), str(out)]) == 0
    (motion, orders), (again, again_orders) = read_bvh(source, True), read_bvh(out, True)
    assert again_orders == orders
    assert np.abs(again.world_positions() - motion.world_positions()).max() < 1e-6


def test_rig_and_mesh_to_skinned_glb(data_dir, tmp_path):
    from animacy.io.gltf import read_gltf

    out = tmp_path / "rig.glb"
    args = ["convert", str(data_dir / "rignet" / "8184_ori_rig.txt"), str(out), "--mesh", str(data_dir / "rignet" / "8184_ori.obj")]
    assert main(args) == 0
    rig, _ = read_gltf(out)
    skel, _ = read_rig_txt(data_dir / "rignet" / "8184_ori_rig.txt")
    assert rig.skeleton.names == skel.names and rig.num_vertices == 334


@pytest.mark.parametrize("args,expected", [
    (["meshes/c3d_homer.obj", "x.bvh"], "cannot convert .obj to .bvh"),
    (["rignet/1347_ori_rig.txt", "x.glb"], "needs the mesh"),
    (["rignet/1347_ori_rig.txt", "x.glb", "--mesh", "meshes/c3d_homer.obj"], "does not skin"),
    (["meshes/libigl_elephant.tgf", "x.glb", "--mesh", "meshes/libigl_elephant.obj"], "no skin weights"),
    (["missing.obj", "x.ply"], "not found"),
])
def test_bad_conversions_exit_2_and_write_nothing(data_dir, tmp_path, capsys, args, expected):
    argv = ["convert"] + [str(tmp_path / a) if a.startswith("x.") else a if a.startswith("--") else str(data_dir / a) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
