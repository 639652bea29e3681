import numpy as np
import pytest
import scipy.sparse as sp

from animacy import InputError, Motion, Rig, Skeleton, deform
from animacy import rotations as R
from animacy.io.atomic import atomic_output


def chain() -> Skeleton:
    return Skeleton(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 2, 0]])


def quarter_turn_z() -> np.ndarray:
    return np.array([0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])


def test_skeleton_rejects_cycles_and_two_roots():
    with pytest.raises(InputError, match="cycle"):
        Skeleton(["a", "b", "c"], [-1, 2, 1], np.zeros((3, 3)))
    with pytest.raises(InputError, match="exactly one root"):
        Skeleton(["a", "b"], [-1, -1], np.zeros((2, 3)))
    with pytest.raises(InputError, match="not unique"):
        Skeleton(["a", "a"], [-1, 0], np.zeros((2, 3)))


def test_structure_helpers():
    s = Skeleton(["r", "x", "y", "z"], [-1, 0, 0, 2], np.arange(12.0).reshape(4, 3))
    assert s.children(0) == [1, 2]
    assert s.bones().tolist() == [[0, 1], [0, 2], [2, 3]]
    assert s.depth().tolist() == [0, 1, 1, 2]
    np.testing.assert_allclose(s.offsets()[3], [3, 3, 3])


def test_forward_kinematics_rotates_children():
    q = R.identity((1, 3))
    q[0, 1] = quarter_turn_z()
    m = Motion(chain(), q, np.zeros((1, 3)), 30)
    np.testing.assert_allclose(m.world_positions()[0], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]], atol=1e-12)


def test_local_pose_inverts_forward_kinematics():
    """World rotations and positions of a branching skeleton with stretching bones give
    back the local rotations (up to sign) and the per-frame offsets; the root's offset
    stays its rest offset."""
    skeleton = Skeleton(["r", "x", "y", "z"], [-1, 0, 0, 2], np.arange(12.0).reshape(4, 3))
    rng = np.random.default_rng(0)
    local = R.normalize(rng.normal(size=(5, 4, 4)))
    offsets = skeleton.offsets() + rng.normal(scale=0.1, size=(5, 4, 3))
    offsets[:, 0] = skeleton.offsets()[0]
    world_rot, world_pos = skeleton.forward_kinematics(local, rng.normal(size=(5, 3)), offsets)
    back, back_offsets = skeleton.local_pose(world_rot, world_pos)
    np.testing.assert_allclose(np.abs(np.sum(back * local, axis=-1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(back_offsets, offsets, atol=1e-12)
    assert skeleton.local_pose(world_rot)[1] is None


def test_motion_validate_refuses_nan():
    q = R.identity((2, 3))
    q[1, 0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        Motion(chain(), q, np.zeros((2, 3)), 30)


def test_deform_matches_rigid_transform_for_single_influence():
    s = chain()
    verts = np.array([[0.1, 0.5, 0], [0, 1.5, 0.2], [0, 2.5, 0]])
    w = sp.csr_matrix(np.eye(3))
    rig = Rig(verts, np.array([[0, 1, 2]]), s, w)
    q = R.identity((1, 3))
    q[0, 1] = quarter_turn_z()
    m = Motion(s, q, np.zeros((1, 3)), 30)
    out = deform(rig, m.world_transforms()[0])
    # vertex 1 is rigid with joint b: rotated 90° about z around (0, 1, 0)
    np.testing.assert_allclose(out[1], [-0.5, 1.0, 0.2], atol=1e-12)
    np.testing.assert_allclose(out[0], verts[0], atol=1e-12)


def test_deform_blends_many_influences_linearly():
    rng = np.random.default_rng(0)
    s = Skeleton([f"j{i}" for i in range(6)], [-1, 0, 1, 2, 3, 4], np.c_[np.zeros(6), np.arange(6.0), np.zeros(6)])
    dense = rng.random((50, 6))
    dense /= dense.sum(1, keepdims=True)
    verts = rng.random((50, 3)) * [1, 5, 1]
    rig = Rig(verts, np.zeros((0, 3), int), s, sp.csr_matrix(dense))
    q = R.normalize(rng.normal(size=(3, 6, 4)))
    t = Motion(s, q, rng.normal(size=(3, 3)), 30).world_transforms()
    out = deform(rig, t)
    skin = t @ rig.inverse_bind_matrices()[None]
    hom = np.c_[verts, np.ones(50)]
    expected = np.einsum("vj,fjab,vb->fva", dense, skin, hom)[..., :3]
    np.testing.assert_allclose(out, expected, atol=1e-10)


def test_rig_rejects_weights_not_summing_to_one():
    with pytest.raises(InputError, match="do not sum to 1"):
        Rig(np.zeros((2, 3)), np.zeros((0, 3), int), chain(), sp.csr_matrix(np.full((2, 3), 0.5)))


def test_limit_influences_keeps_largest_and_renormalises():
    from animacy.rig import limit_influences

    w = sp.csr_matrix(np.array([[0.1, 0.2, 0.3, 0.15, 0.25], [0, 0, 1, 0, 0]]))
    out = limit_influences(w, 2).toarray()
    np.testing.assert_allclose(out[0], [0, 0, 0.3 / 0.55, 0, 0.25 / 0.55])
    np.testing.assert_allclose(out[1], [0, 0, 1, 0, 0])


@pytest.mark.parametrize("long_row", [False, True])  # one long row takes the lexsort path
def test_limit_influences_matches_a_row_by_row_reference(long_row):
    from animacy.rig import limit_influences

    rng = np.random.default_rng(0)
    dense = np.where(rng.random((40, 12)) < (0.1 if long_row else 0.3), rng.choice([0.004, 0.2, 0.5, 1.0], (40, 12)), 0.0)
    if long_row:  # a full row among sparse ones: 12 × 40 slots > 4 × the entries + 40
        dense[0] = rng.random(12) + 0.01
        assert 12 * 40 > 4 * np.count_nonzero(dense) + 40
    dense[5] = 0.0  # an empty row stays empty
    dense[6] = [0.003] * 3 + [0.0] * 9  # all under min_weight: the first largest stays
    coo = sp.coo_matrix(dense)
    # duplicates are summed first
    doubled = sp.coo_matrix((np.r_[coo.data, coo.data] / 2, (np.r_[coo.row, coo.row], np.r_[coo.col, coo.col])), dense.shape)
    out = limit_influences(doubled, 3, min_weight=0.01)
    assert out.has_sorted_indices
    for row, weights in zip(out.toarray(), dense):
        order = np.argsort(-weights, kind="stable")  # ties: the lower column first
        kept = [j for rank, j in enumerate(order[:3]) if weights[j] > 0.01 or (rank == 0 and weights[j] > 0)]
        expected = np.zeros(12)
        expected[kept] = weights[kept] / weights[kept].sum() if kept else 0.0
        np.testing.assert_allclose(row, expected, atol=1e-15)


def test_atomic_output_leaves_previous_file_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]
    with atomic_output(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"


def test_rotation_between_handles_opposite_vectors():
    q = R.between(np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array([[-1.0, 0, 0], [0, 0, 1.0]]))
    np.testing.assert_allclose(R.apply(q, [[1.0, 0, 0], [0, 1.0, 0]]), [[-1, 0, 0], [0, 0, 1]], atol=1e-12)


def test_atomic_output_uses_umask_permissions(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "f.txt") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(umask)
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o644
