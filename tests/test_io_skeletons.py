import json

import numpy as np
import pytest

from animacy import InputError, Skeleton
from animacy.io.skeleton_files import read_skeleton, write_skeleton
from animacy.io.skeleton_json import read_skeleton_json, write_skeleton_json
from animacy.io.tgf import read_tgf, write_tgf

from conftest import assert_refused

TGF = "1 0 0 0\n2 0 1 0\n3 1 1 0\n4 -1 1 0\n#\n1 2\n2 3\n2 4\n#\n"


def same(a: Skeleton, b: Skeleton, atol: float = 1e-9) -> None:
    assert a.names == b.names
    np.testing.assert_array_equal(a.parents, b.parents)
    np.testing.assert_allclose(a.rest_positions, b.rest_positions, atol=atol)


@pytest.mark.parametrize("name,joints", [("libigl_arm.tgf", 5), ("libigl_elephant.tgf", 25)])
def test_libigl_tgf_files(data_dir, tmp_path, name, joints):
    path = data_dir / "meshes" / name
    skel = read_tgf(path)
    assert skel.num_joints == joints and skel.names[skel.root] == "joint_0"
    first = path.read_text().splitlines()[0].split()
    np.testing.assert_allclose(skel.rest_positions[0], [float(v) for v in first[1:4]])
    for suffix in (".tgf", ".json", ".txt"):
        out = tmp_path / f"s{suffix}"
        write_skeleton(out, skel)
        again, weights = read_skeleton(out)
        assert weights is None
        same(again, skel)


def test_elephant_tree_shape(data_dir):
    skel = read_tgf(data_dir / "meshes" / "libigl_elephant.tgf")
    # bones "4 8" and "4 12" (1-based) branch the legs/trunk from joint 4
    assert sorted(skel.children(3)) == [4, 7, 11]
    assert skel.parents[15] == 0 and skel.parents[20] == 0


TGF_BAD = {
    "two_roots": ("1 0 0 0\n2 0 1 0\n3 1 1 0\n#\n1 2\n#\n", "2 joints have no parent (1, 3)"),
    "second_parent": ("1 0 0 0\n2 0 1 0\n3 1 1 0\n#\n1 2\n1 3\n2 3\n#\n", "line 7: joint 3 has a second parent"),
    "cycle": ("1 0 0 0\n2 0 1 0\n3 1 1 0\n4 0 0 1\n#\n1 4\n2 3\n3 2\n#\n", "not a tree"),
    "out_of_range": ("1 0 0 0\n2 0 1 0\n#\n1 5\n#\n", "line 4: joint number 5 is out of range"),
    "zero_based": ("1 0 0 0\n2 0 1 0\n#\n0 1\n#\n", "joint number 0 is out of range"),
    "bad_coordinate": ("1 0 zero 0\n#\n#\n", "line 1: joint coordinate is not a number"),
    "short_joint": ("1 0 0\n#\n#\n", "line 1"),
    "bad_bone": ("1 0 0 0\n2 0 1 0\n#\n1 b\n#\n", "line 4"),
    "no_separator": ("1 0 0 0\n2 0 1 0\n", "no '#' line"),
    "empty": ("", "no joint lines"),
}


@pytest.mark.parametrize("case", sorted(TGF_BAD))
def test_bad_tgf(tmp_path, case):
    text, expected = TGF_BAD[case]
    path = tmp_path / f"{case}.tgf"
    path.write_text(text)
    assert_refused(read_tgf, path, expected)


def test_tgf_extra_columns_and_trailing_sections(tmp_path):
    path = tmp_path / "x.tgf"
    path.write_text("1 0 0 0 9 9 9\n2 0 2 0 9 9 9\n#\n1 2 1 0 0\n#\n1 2\n")
    skel = read_tgf(path)
    assert skel.parents.tolist() == [-1, 0]
    np.testing.assert_allclose(skel.rest_positions[1], [0, 2, 0])


def test_skeleton_json_round_trip_any_order(tmp_path):
    data = {"joints": [
        {"name": "hand", "parent": "arm", "position": [2, 0, 0]},
        {"name": "root", "parent": None, "position": [0, 0, 0]},
        {"name": "arm", "parent": "root", "position": [1, 0, 0.5]},
    ]}
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    skel = read_skeleton_json(path)
    assert skel.names == ["hand", "root", "arm"] and skel.parents.tolist() == [2, -1, 1]
    out = tmp_path / "t.json"
    write_skeleton_json(out, skel)
    same(read_skeleton_json(out), skel, atol=0)
    assert json.loads(out.read_text())["joints"][0] == data["joints"][0]


JSON_BAD = {
    "not_json": ("{joints: ", "line 1: not valid JSON"),
    "no_joints": ('{"bones": []}', '"joints" list'),
    "empty_joints": ('{"joints": []}', '"joints" list'),
    "bad_position": ('{"joints": [{"name": "a", "parent": null, "position": [0, 0]}]}', "three finite numbers"),
    "nan_position": ('{"joints": [{"name": "a", "parent": null, "position": [0, NaN, 0]}]}', "three finite numbers"),
    "unknown_parent": ('{"joints": [{"name": "a", "parent": "z", "position": [0, 0, 0]}]}', "unknown parent 'z'"),
    "duplicate": ('{"joints": [{"name": "a", "parent": null, "position": [0, 0, 0]}, {"name": "a", "parent": "a", "position": [0, 0, 0]}]}', "used twice"),
    "two_roots": ('{"joints": [{"name": "a", "parent": null, "position": [0, 0, 0]}, {"name": "b", "parent": null, "position": [0, 0, 0]}]}', "exactly one root"),
    "cycle": ('{"joints": [{"name": "r", "parent": null, "position": [0, 0, 0]}, {"name": "a", "parent": "b", "position": [0, 0, 0]}, {"name": "b", "parent": "a", "position": [0, 0, 0]}]}', "cycle"),
    "no_name": ('{"joints": [{"parent": null, "position": [0, 0, 0]}]}', '"name"'),
}


@pytest.mark.parametrize("case", sorted(JSON_BAD))
def test_bad_skeleton_json(tmp_path, case):
    text, expected = JSON_BAD[case]
    path = tmp_path / f"{case}.json"
    path.write_text(text)
    assert_refused(read_skeleton_json, path, expected)


def test_dispatcher(data_dir, tmp_path):
    skel, weights = read_skeleton(data_dir / "rignet" / "8184_ori_rig.txt")
    assert weights is not None and weights.shape[1] == skel.num_joints
    bvh_skel, none = read_skeleton(data_dir / "mocap" / "cmu_131_01_scaled.bvh")
    assert none is None and bvh_skel.num_joints == 38
    with pytest.raises(InputError, match="cannot hold skin weights"):
        write_skeleton(tmp_path / "a.json", skel, weights)
    with pytest.raises(InputError, match="unknown skeleton format '.fbx'"):
        read_skeleton(tmp_path / "a.fbx")
    with pytest.raises(InputError, match="cannot write a skeleton as '.bvh'"):
        write_skeleton(tmp_path / "a.bvh", skel)
    write_tgf(tmp_path / "t.tgf", skel)
    tgf = read_tgf(tmp_path / "t.tgf")
    np.testing.assert_array_equal(tgf.parents, skel.parents)
    assert list(p.name for p in tmp_path.iterdir()) == ["t.tgf"]
