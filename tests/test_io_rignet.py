import numpy as np
import pytest
import scipy.sparse as sp

from animacy import InputError, Skeleton
from animacy.io.rignet import read_rig_txt, write_rig_txt

from conftest import assert_refused

RIGS = [f"{i}_ori_rig.txt" for i in (11814, 1347, 15446, 17364, 17872, 2982, 3318, 8184, 8210, 8330, 8338, 9000)]

SMALL = """joints hip 0 1 0
joints knee 0 0.5 0.1
joints foot 0 0 0.2
root hip
hier hip knee
hier knee foot
skin 0 hip 0.5 knee 0.5
skin 2 foot 1.0
"""


def obj_vertex_count(path) -> int:
    with open(path) as f:
        return sum(1 for line in f if line.startswith("v "))


@pytest.mark.parametrize("name", RIGS)
def test_every_rignet_file_loads_and_round_trips(data_dir, tmp_path, name):
    path = data_dir / "rignet" / name
    vertices = obj_vertex_count(data_dir / "rignet" / name.replace("_rig.txt", ".obj"))
    skel, weights = read_rig_txt(path, num_vertices=vertices)
    text = path.read_text().splitlines()
    assert skel.num_joints == sum(line.startswith("joints ") for line in text)
    assert skel.names[skel.root] == next(line.split()[1] for line in text if line.startswith("root "))
    assert len(skel.bones()) == sum(line.startswith("hier ") for line in text)
    assert weights.shape == (vertices, skel.num_joints)
    np.testing.assert_allclose(np.asarray(weights.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    _, raw = read_rig_txt(path, normalize=False)
    assert np.abs(np.asarray(raw.sum(axis=1)).ravel() - 1).max() <= 3e-4  # four-decimal rounding
    # joints duplicated for branching bones stay joints
    assert all(skel.index(n) >= 0 for n in skel.names if "_dup_" in n)
    out = tmp_path / "rig.txt"
    write_rig_txt(out, skel, weights)
    skel2, weights2 = read_rig_txt(out, num_vertices=vertices)
    assert skel2.names == skel.names
    np.testing.assert_array_equal(skel2.parents, skel.parents)
    np.testing.assert_array_equal(skel2.rest_positions, skel.rest_positions)
    assert abs(weights2 - weights).max() <= 2e-6


def test_small_rig_values(tmp_path):
    path = tmp_path / "r.txt"
    path.write_text(SMALL)
    skel, weights = read_rig_txt(path)
    assert skel.names == ["hip", "knee", "foot"] and skel.parents.tolist() == [-1, 0, 1]
    np.testing.assert_allclose(skel.rest_positions[1], [0, 0.5, 0.1])
    assert weights.shape == (3, 3)
    np.testing.assert_allclose(weights.toarray(), [[0.5, 0.5, 0], [0, 0, 0], [0, 0, 1]])
    assert read_rig_txt(path, num_vertices=10)[1].shape == (10, 3)


def test_skeleton_only_has_no_weights(tmp_path):
    skel = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [1, 2, 3]])
    out = tmp_path / "s.txt"
    write_rig_txt(out, skel)
    again, weights = read_rig_txt(out)
    assert weights is None and again.names == ["a", "b"]


BAD = {
    "unknown_hier_joint": (SMALL.replace("hier knee foot", "hier knee toe"), "line 6: child 'toe' is not a declared joint"),
    "unknown_skin_joint": (SMALL.replace("foot 1.0", "toe 1.0"), "line 8: skin joint 'toe'"),
    "unknown_root": (SMALL.replace("root hip", "root pelvis"), "line 4: root 'pelvis'"),
    "two_root_lines": (SMALL + "root knee\n", "exactly one 'root' line, found 2"),
    "no_root_line": (SMALL.replace("root hip\n", ""), "found 0"),
    "parentless_joint": (SMALL.replace("hier hip knee\n", ""), "not the root (two roots?): knee"),
    "second_parent": (SMALL + "hier hip foot\n", "line 9: joint 'foot' has a second parent"),
    "cycle": (SMALL.replace("hier hip knee", "hier foot knee"), "cycle"),
    "root_with_parent": (SMALL + "hier knee hip\n", "cannot have a parent"),
    "duplicate_joint": (SMALL.replace("joints foot 0 0 0.2", "joints knee 0 0 0.2"), "line 3: joint 'knee' is defined twice"),
    "bad_number": (SMALL.replace("0 0.5 0.1", "0 abc 0.1"), "line 2"),
    "nan_position": (SMALL.replace("0 0.5 0.1", "0 nan 0.1"), "not finite"),
    "negative_weight": (SMALL.replace("foot 1.0", "foot -1.0"), "negative"),
    "odd_skin_fields": (SMALL.replace("foot 1.0", "foot"), "line 8"),
    "repeated_vertex": (SMALL + "skin 0 hip 1\n", "vertex 0 already has weights (line 7)"),
    "unknown_record": (SMALL + "bone a b\n", "unknown record 'bone'"),
    "empty": ("", "no 'joints' lines"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_rig_files(tmp_path, case):
    text, expected = BAD[case]
    path = tmp_path / f"{case}.txt"
    path.write_text(text)
    assert_refused(read_rig_txt, path, expected)


def test_vertex_out_of_range_missing_file_and_binary(tmp_path):
    path = tmp_path / "r.txt"
    path.write_text(SMALL)
    with pytest.raises(InputError, match="vertex 2 is out of range for a mesh of 2"):
        read_rig_txt(path, num_vertices=2)
    with pytest.raises(InputError, match="not found"):
        read_rig_txt(tmp_path / "missing.txt")
    noise = tmp_path / "noise.txt"
    noise.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InputError):
        read_rig_txt(noise)


def test_writer_refuses_names_with_spaces_and_wrong_weights(tmp_path):
    skel = Skeleton(["left hip", "b"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(InputError, match="spaces"):
        write_rig_txt(tmp_path / "x.txt", skel)
    skel = Skeleton(["a", "b"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(InputError, match="3 columns for 2 joints"):
        write_rig_txt(tmp_path / "x.txt", skel, sp.eye(3))
    assert list(tmp_path.iterdir()) == []
