import numpy as np
import pytest
import trimesh

from animacy import InputError
from animacy.io.mesh import load_mesh, save_mesh
from animacy.io.rignet import read_rig_txt

from conftest import assert_refused

MESHES = ["c3d_homer.obj", "libigl_arm.obj", "libigl_armadillo.obj", "libigl_elephant.obj", "libigl_horse_quad.obj"]
RIGNET = [11814, 1347, 15446, 17364, 17872, 2982, 3318, 8184, 8210, 8330, 8338, 9000]


def obj_as_written(path):
    """Vertices and triangle count straight from the 'v ' and 'f ' lines."""
    vertices, triangles = [], 0
    for line in open(path):
        if line.startswith("v "):
            vertices.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            triangles += len(line.split()) - 3
    return np.array(vertices), triangles


@pytest.mark.parametrize("path", [f"meshes/{m}" for m in MESHES] + [f"rignet/{i}_ori.obj" for i in RIGNET])
def test_obj_vertex_order_is_kept(data_dir, path):
    vertices, faces = load_mesh(data_dir / path)
    raw, triangles = obj_as_written(data_dir / path)
    assert vertices.dtype == np.float64 and faces.dtype == np.int64
    assert vertices.shape == raw.shape and len(faces) == triangles
    np.testing.assert_array_equal(vertices[[0, -1]], raw[[0, -1]])
    np.testing.assert_array_equal(vertices, raw)
    assert faces.min() >= 0 and faces.max() < len(vertices)


@pytest.mark.parametrize("rig", RIGNET)
def test_rignet_skin_indexes_the_loaded_vertices(data_dir, rig):
    vertices, faces = load_mesh(data_dir / "rignet" / f"{rig}_ori.obj")
    _, weights = read_rig_txt(data_dir / "rignet" / f"{rig}_ori_rig.txt", num_vertices=len(vertices))
    # every vertex that a face uses is skinned
    used = np.unique(faces)
    assert np.all(np.diff(weights.indptr)[used] > 0)


def test_quads_are_split_into_fans(data_dir):
    vertices, faces = load_mesh(data_dir / "meshes" / "libigl_horse_quad.obj")
    first_quad = [int(t) - 1 for t in next(l for l in open(data_dir / "meshes" / "libigl_horse_quad.obj") if l.startswith("f ")).split()[1:]]
    assert faces[:2].tolist() == [[first_quad[0], first_quad[1], first_quad[2]], [first_quad[0], first_quad[2], first_quad[3]]]


@pytest.mark.parametrize("name,header", [
    ("mixed.ply", "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 2\nproperty list uchar int vertex_indices\nend_header\n"),
    ("mixed.off", "OFF\n5 2 0\n"),
])
def test_mixed_polygons_in_ply_and_off_are_triangulated(tmp_path, name, header):
    path = tmp_path / name
    path.write_text(header + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 2 2\n4 0 1 2 3\n3 1 4 2\n")
    vertices, faces = load_mesh(path)
    np.testing.assert_array_equal(vertices[4], [2, 2, 2])
    assert len(faces) == 3 and sorted(map(sorted, faces.tolist())) == [[0, 1, 2], [0, 2, 3], [1, 2, 4]]


def test_textured_multi_object_obj_keeps_order(tmp_path):
    path = tmp_path / "cube.obj"
    path.write_text(
        "mtllib x.mtl\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt .5 .5\n"
        "usemtl m1\nf 1/1 2/2 3/3\no b\nv 0 0 1\nv 5 5 5\nf 4/5 3/4 5/1\nusemtl m2\nf -6/2/1 -2/3/1 -3/4/1\n"
    )
    vertices, faces = load_mesh(path)
    np.testing.assert_array_equal(vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [5, 5, 5]])
    assert faces.tolist() == [[0, 1, 2], [3, 2, 4], [0, 4, 3]]


def test_off_and_gltf_files(data_dir):
    vertices, faces = load_mesh(data_dir / "meshes" / "libigl_decimated-knight.off")
    assert vertices.shape == (502, 3) and faces.shape == (1000, 3)
    first = [float(v) for v in (data_dir / "meshes" / "libigl_decimated-knight.off").read_text().splitlines()[2].split()]
    np.testing.assert_allclose(vertices[0], first)
    vertices, faces = load_mesh(data_dir / "rigged" / "CesiumMan.glb")
    assert vertices.shape == (3273, 3) and len(faces) == 4672
    vertices, faces = load_mesh(data_dir / "rigged" / "SimpleSkin.gltf")
    assert faces.shape == (8, 3)
    # skinned: placed by joint world (0, 1, 0) x inverse bind (-0.5, -1, 0), not by
    # the mesh node (identity): the POSITION grid x in {0, 1}, y in {0, .5, .., 2} moves by -0.5 in x
    grid = np.array([[x, y, 0] for y in (0, 0.5, 1, 1.5, 2) for x in (0, 1)], float)
    np.testing.assert_allclose(vertices, grid - [0.5, 0, 0], atol=1e-6)


def test_glb_scene_node_transforms_are_applied(tmp_path):
    box = trimesh.creation.box()
    scene = trimesh.Scene()
    shift = np.eye(4)
    shift[:3, 3] = [10, 0, 0]
    scene.add_geometry(box, transform=shift)
    path = tmp_path / "scene.glb"
    path.write_bytes(scene.export(file_type="glb"))
    vertices, faces = load_mesh(path)
    np.testing.assert_allclose(vertices.mean(axis=0), [10, 0, 0], atol=1e-6)
    assert len(faces) == 12


@pytest.mark.parametrize("suffix,atol", [(".obj", 0), (".off", 0), (".ply", 1e-6), (".glb", 1e-6), (".stl", 1e-6)])
@pytest.mark.parametrize("source", ["meshes/c3d_homer.obj", "meshes/libigl_decimated-knight.off"])
def test_round_trip(data_dir, tmp_path, source, suffix, atol):
    vertices, faces = load_mesh(data_dir / source)
    out = tmp_path / f"mesh{suffix}"
    save_mesh(out, vertices, faces)
    again, again_faces = load_mesh(out)
    scale = np.abs(vertices).max()
    if suffix == ".stl":  # no vertex list in STL: compare the triangles corner by corner
        assert len(again) == len(np.unique(vertices, axis=0))
        np.testing.assert_allclose(again[again_faces], vertices[faces], atol=atol * scale)
    else:
        np.testing.assert_array_equal(again_faces, faces)
        np.testing.assert_allclose(again, vertices, rtol=0, atol=atol * scale)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]


BAD = {
    "empty.obj": (b"", "file is empty"),
    "noise.obj": (bytes(range(256)) * 8, "not a text file"),
    "noise.ply": (bytes(range(256)) * 8, "cannot read as PLY"),
    "noise.stl": (bytes(range(256)) * 8, "cannot read as STL"),
    "noise.off": (bytes(range(256)) * 8, "cannot read as OFF"),
    "noise.glb": (bytes(range(256)) * 8, "not a readable glTF 2.0 file"),
    "nan.obj": (b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n", "line 3: vertex 2 has NaN"),
    "inf.off": (b"OFF\n3 1 0\n0 0 0\n1 0 0\ninf 1 0\n3 0 1 2\n", "vertex 2 has NaN or infinite"),
    "range.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "out of range for 3 vertices"),
    "range.off": (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "outside the range"),
    "huge_index.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 21000000000000000003 2 3\n", "line 4: face corner '21000000000000000003' is out of range"),  # found by bench/fuzz.py
    "zero.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4: face uses vertex 0"),
    "cloud.obj": (b"v 0 0 0\nv 1 0 0\n", "has no faces"),
    "cloud.ply": (b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n", "not a triangle mesh"),
    "words.obj": (b"v 0 zero 0\nf 1 1 1\n", "line 1: vertex coordinates"),
    "short.obj": (b"v 0 0\n", "line 1: a vertex needs three"),
    "text.obj": (b"hello world\n", "no 'v' lines"),
    "mesh.fbx": (b"whatever", "unknown mesh format '.fbx'"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_meshes(tmp_path, name):
    data, expected = BAD[name]
    path = tmp_path / name
    path.write_bytes(data)
    assert_refused(load_mesh, path, expected)


def test_missing_file_and_bad_saves(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_mesh(tmp_path / "missing.obj")
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]])
    with pytest.raises(InputError, match="NaN"):
        save_mesh(tmp_path / "x.obj", vertices, [[0, 1, 2]])
    with pytest.raises(InputError, match="out of range"):
        save_mesh(tmp_path / "x.obj", np.zeros((3, 3)), [[0, 1, 3]])
    with pytest.raises(InputError, match="cannot write a mesh as '.gltf'"):
        save_mesh(tmp_path / "x.gltf", np.eye(3), [[0, 1, 2]])
    assert list(tmp_path.iterdir()) == []
