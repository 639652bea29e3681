"""Skeleton extraction (animacy.rigging.skeleton_extraction) and its metrics (animacy.eval.skeleton)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from animacy.cli import main
from animacy.errors import InputError
from animacy.eval.skeleton import (
    chamfer_bone_to_bone,
    chamfer_joint_to_bone,
    chamfer_joint_to_joint,
    drop_duplicate_joints,
    evaluate_skeleton,
    match_joints,
    shape_diameters,
)
from animacy.rigging.skeleton_extraction import extract_skeleton, extract_skeleton_from_mesh, inside_volume
from animacy.skeleton import Skeleton

# Stick figure: limb (start, end) segments, unit-ish scale; every part a separate capsule.
LIMBS = {
    "torso": ((0, 0.9, 0), (0, 1.5, 0)),
    "left_arm": ((0.1, 1.45, 0), (0.8, 1.45, 0)),
    "right_arm": ((-0.1, 1.45, 0), (-0.8, 1.45, 0)),
    "left_leg": ((0.12, 0.95, 0), (0.12, 0.05, 0)),
    "right_leg": ((-0.12, 0.95, 0), (-0.12, 0.05, 0)),
}
HEAD = (0.0, 1.72, 0.0)
TIPS = np.array([LIMBS[k][1] for k in ("left_arm", "right_arm", "left_leg", "right_leg")] + [HEAD])


def _capsule(a, b, radius):
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = np.linalg.norm(b - a)
    mesh = trimesh.creation.capsule(height=length, radius=radius, count=[12, 12])
    # trimesh's capsule is centred on the origin along z, its sphere centres height apart.
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], (b - a) / length))
    mesh.apply_translation((a + b) / 2)
    return mesh


@pytest.fixture(scope="module")
def stick_figure() -> tuple[np.ndarray, np.ndarray]:
    parts = [_capsule(a, b, 0.11 if name == "torso" else 0.06) for name, (a, b) in LIMBS.items()]
    parts.append(trimesh.creation.icosphere(subdivisions=2, radius=0.14).apply_translation(HEAD))
    mesh = trimesh.util.concatenate(parts)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _check_valid(skeleton: Skeleton, vertices, faces) -> None:
    assert isinstance(skeleton, Skeleton)
    assert skeleton.num_joints >= 2
    assert len(skeleton.order) == skeleton.num_joints  # one connected tree
    winding = inside_volume(vertices, faces, skeleton.rest_positions)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    _, surface_distance, _ = trimesh.proximity.closest_point(mesh, skeleton.rest_positions)
    # Inside, or on the surface within one voxel of the default 64-voxel grid.
    on_or_in = (winding > 0.5) | (surface_distance < np.ptp(vertices, axis=0).max() / 64)
    assert on_or_in.all(), skeleton.rest_positions[~on_or_in]


@pytest.mark.parametrize("method", ["default", "paper"])
def test_stick_figure_gives_valid_tree(stick_figure, method):
    vertices, faces = stick_figure
    skeleton = extract_skeleton(vertices, faces, method=method)
    _check_valid(skeleton, vertices, faces)


def test_default_reaches_every_limb_with_elbows(stick_figure):
    vertices, faces = stick_figure
    skeleton = extract_skeleton(vertices, faces)
    pos = skeleton.rest_positions
    # A joint near each hand, foot and the head (end joints sit about a limb radius in).
    near_tip = np.linalg.norm(pos[None] - TIPS[:, None], axis=-1).min(axis=1)
    assert np.all(near_tip < 0.2), near_tip
    # Each 0.7-0.9 long limb holds at least one joint strictly between its ends (elbow/knee).
    for name in ("left_arm", "right_arm", "left_leg", "right_leg"):
        a, b = map(np.asarray, LIMBS[name])
        t = (pos - a) @ (b - a) / np.dot(b - a, b - a)
        off_axis = np.linalg.norm(pos - (a + np.clip(t, 0, 1)[:, None] * (b - a)), axis=1)
        assert np.any((t > 0.25) & (t < 0.75) & (off_axis < 0.06)), name
    # Leaves: 4 limbs + head, give or take a stub.
    degree = np.bincount(skeleton.bones().ravel(), minlength=skeleton.num_joints)
    assert 5 <= np.sum(degree == 1) <= 7


def test_posed_arm_survives_symmetry_step():
    # Left arm raised: the figure is mostly mirror-symmetric, but the raised arm is not.
    limbs = dict(LIMBS, left_arm=((0.1, 1.45, 0), (0.45, 2.05, 0)))
    parts = [_capsule(a, b, 0.11 if name == "torso" else 0.06) for name, (a, b) in limbs.items()]
    parts.append(trimesh.creation.icosphere(subdivisions=2, radius=0.14).apply_translation(HEAD))
    mesh = trimesh.util.concatenate(parts)
    skeleton = extract_skeleton(mesh.vertices, mesh.faces)
    _check_valid(skeleton, np.asarray(mesh.vertices), np.asarray(mesh.faces))
    raised_hand = np.array([0.45, 2.05, 0.0])
    assert np.linalg.norm(skeleton.rest_positions - raised_hand, axis=1).min() < 0.2
    right_hand = np.array(LIMBS["right_arm"][1])
    assert np.linalg.norm(skeleton.rest_positions - right_hand, axis=1).min() < 0.2


def test_scale_and_translation_equivariant(stick_figure):
    vertices, faces = stick_figure
    base = extract_skeleton(vertices, faces)
    moved = extract_skeleton(vertices * 250.0 + [10.0, -3.0, 7.0], faces)
    assert moved.num_joints == base.num_joints
    np.testing.assert_allclose(moved.rest_positions, base.rest_positions * 250.0 + [10.0, -3.0, 7.0], atol=1e-6)


def test_survives_duplicate_vertices_holes_and_decimation(stick_figure):
    vertices, faces = stick_figure
    # Every triangle with its own three vertices (a "triangle soup") and 3% of faces removed.
    rng = np.random.default_rng(0)
    keep = rng.random(len(faces)) > 0.03
    soup_vertices = vertices[faces[keep]].reshape(-1, 3)
    soup_faces = np.arange(len(soup_vertices)).reshape(-1, 3)
    skeleton = extract_skeleton(soup_vertices, soup_faces, max_faces=2000)  # forces decimation
    _check_valid(skeleton, vertices, faces)
    near_tip = np.linalg.norm(skeleton.rest_positions[None] - TIPS[:, None], axis=-1).min(axis=1)
    assert np.all(near_tip < 0.25), near_tip


def test_blob_still_gets_two_joints():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    skeleton = extract_skeleton(sphere.vertices, sphere.faces)
    _check_valid(skeleton, np.asarray(sphere.vertices), np.asarray(sphere.faces))


def test_bad_input_raises_input_error():
    with pytest.raises(InputError):
        extract_skeleton(np.zeros((0, 3)), np.zeros((0, 3), int))
    box = trimesh.creation.box()
    with pytest.raises(InputError):
        extract_skeleton(box.vertices, box.faces, method="nonsense")
    with pytest.raises(InputError):
        extract_skeleton(box.vertices, box.faces + 100)
    with pytest.raises(InputError, match="no parameter"):
        extract_skeleton(box.vertices, box.faces, n_regions=10)  # a paper-method parameter


# ---------------------------------------------------------------- metrics on hand-checked cases
def _chain(points) -> Skeleton:
    points = np.asarray(points, float)
    return Skeleton([f"j{i}" for i in range(len(points))], np.arange(-1, len(points) - 1), points)


def test_chamfer_joint_to_joint_by_hand():
    a = np.array([[0.0, 0, 0], [1, 0, 0]])
    b = np.array([[0.0, 0, 0], [1, 1, 0], [3, 0, 0]])
    # a→b: 0, 1 (mean 0.5); b→a: 0, 1, 2 (mean 1); symmetric mean 0.75.
    assert chamfer_joint_to_joint(a, b) == pytest.approx(0.75)


def test_chamfer_joint_to_bone_and_bone_to_bone_by_hand():
    a = _chain([[0, 0, 0], [2, 0, 0]])
    b = _chain([[0, 1, 0], [2, 1, 0]])
    # Parallel bones one apart: every joint is 1 from the other bone, every sample 1 from the other's.
    assert chamfer_joint_to_bone(a, b) == pytest.approx(1.0)
    assert chamfer_bone_to_bone(a, b, step=0.1) == pytest.approx(1.0)
    c = _chain([[1, 0.5, 0], [1, 3, 0]])
    # c's joints to a's bone: 0.5 and 3 → 1.75; a's joints to c's bone: both sqrt(1 + 0.25).
    assert chamfer_joint_to_bone(c, a) == pytest.approx(0.5 * (1.75 + np.sqrt(1.25)))


def test_match_joints_is_one_to_one():
    gt = np.array([[0.0, 0, 0], [1, 0, 0]])
    pred = np.array([[0.05, 0, 0], [0.06, 0, 0], [5, 0, 0]])
    m = match_joints(pred, gt, tolerance=np.array([0.1, 0.1]))
    # Only one predicted joint may take gt joint 0; nothing is near gt joint 1.
    assert m["matched"] == 1
    assert m["iou"] == pytest.approx(2 / 5)
    assert m["precision"] == pytest.approx(1 / 3)
    assert m["recall"] == pytest.approx(1 / 2)


def test_shape_diameter_of_a_cylinder_is_its_radius():
    cylinder = trimesh.creation.cylinder(radius=0.2, height=2.0, sections=64)
    skeleton = _chain([[0, 0, -0.5], [0, 0, 0], [0, 0, 0.5]])
    tolerance = shape_diameters(cylinder.vertices, cylinder.faces, skeleton)
    np.testing.assert_allclose(tolerance, 0.2, rtol=0.01)


def test_evaluate_identical_skeleton_is_perfect():
    cylinder = trimesh.creation.cylinder(radius=0.1, height=1.0)
    skeleton = _chain([[0, 0, -0.4], [0, 0, 0], [0, 0, 0.4]])
    result = evaluate_skeleton(skeleton, skeleton, cylinder.vertices, cylinder.faces)
    assert result["iou"] == 1.0 and result["precision"] == 1.0 and result["recall"] == 1.0
    assert result["cd_j2j"] == 0.0 and result["cd_j2b"] == pytest.approx(0.0, abs=1e-12)
    assert result["cd_b2b"] == pytest.approx(0.0, abs=1e-12)


def test_drop_duplicate_joints_reattaches_children():
    skeleton = Skeleton(
        ["root", "root_dup_0", "a", "root_dup_1", "b"],
        np.array([-1, 0, 1, 0, 3]),
        np.arange(15, dtype=float).reshape(5, 3),
    )
    clean = drop_duplicate_joints(skeleton)
    assert clean.names == ["root", "a", "b"]
    assert list(clean.parents) == [-1, 0, 0]


# ---------------------------------------------------------------- real data
def test_real_rignet_character(data_dir):
    from animacy.io.mesh import load_mesh
    from animacy.io.rignet import read_rig_txt

    vertices, faces = load_mesh(data_dir / "rignet" / "8330_ori.obj")
    gt, _ = read_rig_txt(data_dir / "rignet" / "8330_ori_rig.txt")
    skeleton = extract_skeleton_from_mesh(data_dir / "rignet" / "8330_ori.obj")
    _check_valid(skeleton, vertices, faces)
    result = evaluate_skeleton(skeleton, gt, vertices, faces)
    # Measured 3.93 / 0.72; a PCA line of 8 joints scores about 12 / 0.4 here.
    assert result["cd_j2j"] < 4.5
    assert result["iou"] > 0.65  # 0.72 with per-chain joint budgets (0.64 before them)
    assert result["recall"] > 0.85
    # 16 ground-truth joints; 23 predicted (34 before per-chain joint budgets).
    assert skeleton.num_joints <= 26


def test_rig_command_writes_skinned_txt_and_json(tmp_path, data_dir):
    mesh = data_dir / "rignet" / "8184_ori.obj"
    out = tmp_path / "rig.txt"
    assert main(["rig", str(mesh), "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    joints = [line for line in lines if line.startswith("joints ")]
    assert len(joints) >= 2
    assert sum(line.startswith("hier ") for line in lines) == len(joints) - 1
    assert sum(line.startswith("skin ") for line in lines) == 334  # every vertex of the mesh
    assert main(["rig", str(mesh), "-o", str(tmp_path / "rig.json"), "--method", "paper"]) == 0
    assert (tmp_path / "rig.json").stat().st_size > 0


def test_rig_command_writes_a_skinned_glb(tmp_path, data_dir):
    from animacy.io.gltf import read_gltf

    out = tmp_path / "rig.glb"
    assert main(["rig", str(data_dir / "rignet" / "8184_ori.obj"), "-o", str(out)]) == 0
    rig, clips = read_gltf(out)
    assert rig.skeleton.num_joints >= 2 and not clips
    np.testing.assert_allclose(np.asarray(rig.weights.sum(axis=1)).ravel(), 1.0, atol=1e-4)


def test_rig_command_rejects_bad_suffix(tmp_path, data_dir):
    assert main(["rig", str(data_dir / "rignet" / "8184_ori.obj"), "-o", str(tmp_path / "rig.abc")]) == 2
    assert not (tmp_path / "rig.abc").exists()


# ---------------------------------------------------------------- building blocks
def test_graph_chains_cover_every_edge_once():
    from animacy.rigging.skeleton_extraction import graph_chains

    # A Y: junction 0 with arms 0-1-2, 0-3-4-5 and 0-6; plus a separate segment 7-8.
    edges = np.array([(0, 1), (1, 2), (0, 3), (3, 4), (4, 5), (0, 6), (7, 8)])
    chains, degree = graph_chains(edges, 9)
    assert sorted(map(tuple, (c if c[0] < c[-1] else c[::-1] for c in chains))) == [
        (0, 1, 2), (0, 3, 4, 5), (0, 6), (7, 8)]
    assert degree.tolist() == [3, 2, 1, 2, 2, 1, 1, 1, 1]


def test_place_chain_joints_takes_the_bend_or_spaces_evenly():
    from animacy.rigging.skeleton_extraction import place_chain_joints

    # An L (an arm bent at node 12 of 0..32): with a light spacing prior the joint goes
    # to the elbow; the default prior keeps it between the elbow and the midpoint (16).
    bent = np.array([(k, 0, 0) for k in range(13)] + [(12, k, 0) for k in range(1, 21)], float)
    assert place_chain_joints(bent, 1, spacing_weight=0.1).tolist() == [12]
    assert 12 <= place_chain_joints(bent, 1)[0] < 16
    # A straight chain: joints at thirds; no room for more joints than nodes.
    straight = np.stack([np.arange(31.0), np.zeros(31), np.zeros(31)], axis=1)
    assert place_chain_joints(straight, 2).tolist() == [10, 20]
    assert place_chain_joints(straight[:3], 5).tolist() == [1]
    assert place_chain_joints(straight, 0).size == 0


def _symmetric_creature(tail_radius: float, one_sided: bool = False):
    """Voxel-unit curve skeleton: a spine and head on the x = 0 plane, paired legs and
    arms along ±x, and a 30-node tail leaving the pelvis on the plane; radius 5 on the
    body, ``tail_radius`` on the tail. ``one_sided`` drops the right arm and leg."""
    spine = [(0, y, 0) for y in range(0, 26)]
    legs = [(x, 0, 0) for x in range(1, 11)] + ([] if one_sided else [(-x, 0, 0) for x in range(1, 11)])
    arms = [(x, 20, 0) for x in range(1, 16)] + ([] if one_sided else [(-x, 20, 0) for x in range(1, 16)])
    tail = [(0, 0, -z) for z in range(1, 31)]
    positions = np.array(spine + legs + arms + tail, float)
    index = {tuple(p): k for k, p in enumerate(positions.astype(int).tolist())}
    edges = [(index[tuple(a)], index[tuple(b)]) for a in index for b in index
             if index[tuple(a)] < index[tuple(b)] and np.abs(np.subtract(a, b)).sum() == 1]
    radius = np.where(positions[:, 2] < 0, tail_radius, 5.0)
    return positions, np.array(edges), radius


def test_trunk_chains_get_denser_joints_than_limbs():
    from animacy.rigging.skeleton_extraction import simplify_curve_skeleton

    # Voxels of 0.015: the spine between the hip (y = 0) and shoulder (y = 20) junctions
    # is 0.3 long, a leg 0.15 (10 voxels).
    positions, edges, radius = _symmetric_creature(tail_radius=5.0)
    pitch = 0.015

    def interior_joints(**params):
        joints, _ = simplify_curve_skeleton(positions, edges, radius, pitch, tip_retraction=0.0, **params)
        on_spine = (joints[:, 0] == 0) & (joints[:, 2] == 0) & (joints[:, 1] > 0) & (joints[:, 1] < 20)
        on_leg = (joints[:, 1] == 0) & (joints[:, 2] == 0) & (joints[:, 0] > 0) & (joints[:, 0] < 10)
        return int(on_spine.sum()), int(on_leg.sum())

    # Trunk: round(0.3 / 0.06) − 1 = 4 interior joints; leg: round(0.15 / 0.08) − 1 = 1.
    assert interior_joints() == (4, 1)
    # With the limbs' bone length the spine gets round(0.3 / 0.09) − 1 = 2.
    assert interior_joints(trunk_bone_length=0.09) == (2, 1)
    assert interior_joints(trunk_max_interior=1) == (1, 1)


def test_truncate_midline_branches_shortens_tails_not_limbs():
    from animacy.rigging.skeleton_extraction import truncate_midline_branches

    positions, edges, radius = _symmetric_creature(tail_radius=1.0)
    keep = truncate_midline_branches(positions, edges, radius, np.zeros(3), max_length=10, thin_fraction=0.4)
    tail = positions[:, 2] < 0
    # The tail loses everything beyond 10 along it; the spine, legs, arms and head stay.
    np.testing.assert_array_equal(keep, ~tail | (positions[:, 2] >= -10))
    # A thick unpaired part (a fish's body, a head) is kept whole, and so is every branch
    # of a skeleton that is not mirror-symmetric (here: the right limbs missing).
    thick = _symmetric_creature(tail_radius=4.0)
    assert truncate_midline_branches(*thick, np.zeros(3), max_length=10, thin_fraction=0.4).all()
    one_sided = _symmetric_creature(tail_radius=1.0, one_sided=True)
    assert truncate_midline_branches(*one_sided, np.zeros(3), max_length=10, thin_fraction=0.4).all()


def test_unpaired_tail_is_rigged_near_the_body_only(data_dir):
    from animacy.io.mesh import load_mesh
    from animacy.io.rignet import read_rig_txt

    # 3318 is a quadruped whose artist rigged only the first 40 % of its long tail (the
    # ground truth ends 0.35 of the bounding box from the tail's end of the box, along z).
    vertices, faces = load_mesh(data_dir / "rignet" / "3318_ori.obj")
    gt, _ = read_rig_txt(data_dir / "rignet" / "3318_ori_rig.txt")
    low, size = vertices.min(axis=0), np.ptp(vertices, axis=0).max()
    default = extract_skeleton(vertices, faces)
    whole_tail = extract_skeleton(vertices, faces, midline_length=0)
    _check_valid(default, vertices, faces)
    assert (gt.rest_positions[:, 2].min() - low[2]) / size > 0.3
    assert (default.rest_positions[:, 2].min() - low[2]) / size > 0.3  # measured 0.41
    assert (whole_tail.rest_positions[:, 2].min() - low[2]) / size < 0.15  # measured 0.03
    assert (evaluate_skeleton(default, gt, vertices, faces)["cd_j2j"]
            < evaluate_skeleton(whole_tail, gt, vertices, faces)["cd_j2j"] - 0.5)  # 1.85 vs 3.21


def test_prune_spurs_drops_thin_leaf_branches():
    from animacy.rigging.skeleton_extraction import prune_spurs

    # A junction (node 0) with three 10-node branches along x, y and z; the z one is thin
    # (an antenna: radius 1 where the others have 5).
    steps = np.arange(1, 11, dtype=float)[:, None]
    positions = np.concatenate([np.zeros((1, 3))] + [steps * axis for axis in np.eye(3)])
    edges = np.array([(0 if k % 10 == 1 else k - 1, k) for k in range(1, 31)])
    radius = np.r_[5.0, np.full(20, 5.0), np.full(10, 1.0)]
    assert prune_spurs(positions, edges, radius).all()
    keep = prune_spurs(positions, edges, radius, min_radius_fraction=0.24)
    assert keep[:21].all() and not keep[21:].any()


def test_prune_spurs_measures_a_branch_to_the_surface():
    from animacy.rigging.skeleton_extraction import prune_spurs

    # A body chain along x (radius 8) with an 8-node leg along y from its middle: the
    # cut-off is 1.5 × 8 = 12. A stubby leg whose tip still has radius 5 reaches
    # 8 + 5 = 13 voxels from the junction and stays; a spur tapering to radius 1
    # (8 + 1 = 9) goes. Bare chain length (8) would have pruned both.
    body = np.stack([np.arange(-20.0, 21.0), np.zeros(41), np.zeros(41)], axis=1)
    leg = np.stack([np.zeros(8), np.arange(1.0, 9.0), np.zeros(8)], axis=1)
    positions = np.concatenate([body, leg])
    edges = np.array([(k, k + 1) for k in range(40)] + [(20, 41)] + [(k, k + 1) for k in range(41, 48)])
    for tip_radius, kept in ((5.0, True), (1.0, False)):
        radius = np.r_[np.full(41, 8.0), np.linspace(6.0, tip_radius, 8)]
        keep = prune_spurs(positions, edges, radius)
        assert keep[:41].all() and keep[41:].all() == kept and keep[41:].any() == kept


def test_pull_inside_moves_only_outside_points():
    from animacy.rigging.skeleton_extraction import pull_inside

    box = trimesh.creation.box(extents=(2, 2, 2))
    points = np.array([[0.0, 0, 0], [1.5, 0, 0], [0, -3, 0]])
    moved = pull_inside(box.vertices, box.faces, points, depth=0.1)
    np.testing.assert_allclose(moved[0], [0, 0, 0])
    np.testing.assert_allclose(moved[1], [0.9, 0, 0], atol=1e-9)
    np.testing.assert_allclose(moved[2], [0, -0.9, 0], atol=1e-9)


def test_very_large_mesh_is_clustered_then_decimated(stick_figure):
    from animacy.rigging.skeleton_extraction import reduce_mesh

    vertices, faces = stick_figure
    dense_v, dense_f = trimesh.remesh.subdivide(vertices, faces)
    dense_v, dense_f = trimesh.remesh.subdivide(dense_v, dense_f)
    small_v, small_f = reduce_mesh(dense_v, dense_f, max_faces=1500)  # > 4× over: clustering path
    assert 500 < len(small_f) <= 1600
    skeleton = extract_skeleton(dense_v, dense_f, max_faces=1500)
    _check_valid(skeleton, vertices, faces)
    near_tip = np.linalg.norm(skeleton.rest_positions[None] - TIPS[:, None], axis=-1).min(axis=1)
    assert np.all(near_tip < 0.25), near_tip


def _leaves_by_height(skeleton: Skeleton, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Leaf joints, their heights above the mesh's lowest point and sideways offsets from
    its middle, both as fractions of its height (y up)."""
    degree = np.bincount(np.r_[skeleton.parents[skeleton.parents >= 0], np.flatnonzero(skeleton.parents >= 0)],
                         minlength=skeleton.num_joints)
    leaves = np.flatnonzero(degree == 1)
    height = np.ptp(vertices[:, 1])
    up = (skeleton.rest_positions[leaves, 1] - vertices[:, 1].min()) / height
    side = (skeleton.rest_positions[leaves, 0] - (vertices[:, 0].min() + vertices[:, 0].max()) / 2) / height
    return leaves, up, side


def _path(skeleton: Skeleton, a: int, b: int) -> list[int]:
    """Joints on the tree path from joint ``a`` to joint ``b``."""
    def to_root(j: int) -> list[int]:
        chain = [j]
        while skeleton.parents[chain[-1]] >= 0:
            chain.append(int(skeleton.parents[chain[-1]]))
        return chain
    up_a, up_b = to_root(a), to_root(b)
    common = next(j for j in up_a if j in up_b)
    return up_a[: up_a.index(common) + 1] + up_b[: up_b.index(common)][::-1]


@pytest.fixture(scope="module")
def unrigged_humanoids(data_dir) -> dict[str, tuple[np.ndarray, np.ndarray, Skeleton]]:
    """``{name: (vertices, faces, extracted skeleton)}`` of Homer and libigl's knight."""
    from animacy.io.mesh import load_mesh

    meshes = {name: load_mesh(data_dir / "meshes" / name) for name in ("c3d_homer.obj", "libigl_decimated-knight.off")}
    return {name: (v, f, extract_skeleton(v, f)) for name, (v, f) in meshes.items()}


def test_legs_standing_close_get_a_leg_each(unrigged_humanoids):
    # Homer's legs stand 0.02 apart (1.8 voxels of the default grid): surface voxels and
    # closing bridged them into one slab that thinned to nothing below the hips (the
    # lowest joint was 0.30 of his height up, no leg bones).
    vertices, faces, skeleton = unrigged_humanoids["c3d_homer.obj"]
    _check_valid(skeleton, vertices, faces)
    _, up, side = _leaves_by_height(skeleton, vertices)
    feet, hands = (up < 0.2), (np.abs(side) > 0.15)
    assert (feet & (side < 0)).sum() == 1 and (feet & (side > 0)).sum() == 1, (up, side)  # measured 0.13–0.14 up
    assert (hands & (side < 0)).sum() == 1 and (hands & (side > 0)).sum() == 1, (up, side)


def test_decimated_knight_gets_two_separate_legs(unrigged_humanoids):
    # The knight's feet and knee guards come within 2–3 voxels of each other; bridged,
    # the legs made loops that the spanning tree cut anywhere: one leg hung from the
    # other foot and one from a hand.
    vertices, faces, skeleton = unrigged_humanoids["libigl_decimated-knight.off"]
    _check_valid(skeleton, vertices, faces)
    leaves, up, side = _leaves_by_height(skeleton, vertices)
    left, right = leaves[(up < 0.2) & (side < 0)], leaves[(up < 0.2) & (side > 0)]
    assert len(left) == 1 and len(right) == 1, (up, side)
    # From foot to foot the tree goes up through the hips (0.45 of the height), not across below them.
    path = _path(skeleton, int(left[0]), int(right[0]))
    crossing = (skeleton.rest_positions[path, 1].max() - vertices[:, 1].min()) / np.ptp(vertices[:, 1])
    assert crossing > 0.4, crossing


@pytest.mark.parametrize("name", ["c3d_homer.obj", "libigl_decimated-knight.off"])
def test_unrigged_humanoids_are_bipeds_with_every_limb(unrigged_humanoids, name):
    # bench/body_types.py's humanoid target: both were "legless" before gaps were reopened.
    from conftest import load_bench

    body_types = load_bench("body_types")
    vertices, faces, skeleton = unrigged_humanoids[name]
    row = body_types.detect(name, "extracted", skeleton, vertices, faces, 0.0)
    goal, met = body_types.target(row)
    assert met, (goal, row.chains.body, body_types.pair_summary(row))


def test_skeleton_views_bench_draws_each_mesh(stick_figure, tmp_path):
    from conftest import load_bench

    vertices, faces = stick_figure
    skeleton = extract_skeleton(vertices, faces)
    out = tmp_path / "views.png"
    load_bench("skeleton_views").draw([("stick", vertices, faces, skeleton)], out)
    assert out.stat().st_size > 10_000


def test_pruned_curve_forest_of_a_speck_and_of_a_ring():
    from animacy.rigging.skeleton_extraction import pruned_curve_forest

    speck = np.zeros((7, 7, 7), dtype=bool)
    speck[3, 3, 3] = True  # one voxel: no edges
    positions, edges, radius, loops = pruned_curve_forest(speck, 0, 0.01, 1.5, 2.0, 0)
    assert len(edges) == 0 and loops == 0
    ring = np.zeros((40, 40, 7), dtype=bool)
    x, y = np.meshgrid(np.arange(40) - 19.5, np.arange(40) - 19.5, indexing="ij")
    ring[(np.hypot(x, y) > 12) & (np.hypot(x, y) < 16), 2:5] = True  # a loop 88 voxels round
    assert pruned_curve_forest(ring, 0, 0.01, 1.5, 20.0, 0)[3] == 1
    assert pruned_curve_forest(ring, 0, 0.01, 1.5, 50.0, 0)[3] == 0  # not longer than 2 × 50
