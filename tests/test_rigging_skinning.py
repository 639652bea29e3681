"""Bone-heat skin weights: toy shapes with known answers and a real RigNet character."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh

from animacy.errors import InputError
from animacy.eval.skinning import average_l1, influence_precision_recall
from animacy.io.mesh import load_mesh
from animacy.io.rignet import read_rig_txt
from animacy.rig import Rig
from animacy.rigging.skinning import bone_heat_weights, bone_segments, is_duplicate_link, weld_vertices
from animacy.skeleton import Skeleton


def cylinder(sections: int = 24, rings: int = 41, radius: float = 0.1, height: float = 1.0):
    """A closed cylinder along z from -height/2 to height/2 with many rings (so heat has room)."""
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    mesh = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, height / rings))
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def chain(z: list[float]) -> Skeleton:
    names = [f"j{i}" for i in range(len(z))]
    return Skeleton(names, np.arange(len(z)) - 1, [[0.0, 0.0, v] for v in z])


def check_valid(weights: sp.csr_matrix, vertices: np.ndarray, num_joints: int, max_influences: int = 4) -> None:
    assert weights.shape == (len(vertices), num_joints)
    assert weights.data.min() >= 0
    np.testing.assert_allclose(np.asarray(weights.sum(axis=1)).ravel(), 1.0, atol=1e-9)
    assert np.diff(weights.indptr).max() <= max_influences
    assert np.diff(weights.indptr).min() >= 1  # no vertex left without weights


def ring_means(weights: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Mean weight of the side-wall vertices per height ring, sorted by height."""
    heights = np.unique(np.round(z, 6))
    return np.array([weights[np.isclose(z, h, atol=1e-6)].mean() for h in heights])


def test_cylinder_weights_follow_the_bones():
    vertices, faces = cylinder()
    skeleton = chain([-0.45, 0.0, 0.45])  # bones j0→j1, j1→j2, and the leaf j2
    weights = bone_heat_weights(vertices, faces, skeleton)
    check_valid(weights, vertices, 3)
    dense = weights.toarray()
    side = np.abs(np.linalg.norm(vertices[:, :2], axis=1) - 0.1) < 1e-6
    z = vertices[side, 2]
    heights = np.unique(np.round(z, 6))
    lower, upper, leaf = (ring_means(dense[side, j], z) for j in range(3))
    # j0 (bone j0→j1) fades out going up; j1 (bone j1→j2) fades in up to its peak, where
    # the leaf j2 (the part beyond the last joint) takes over; the leaf only grows
    assert np.all(np.diff(lower) <= 1e-6)
    peak = int(np.argmax(upper))
    assert 0.05 < heights[peak] < 0.45  # measured 0.09
    assert np.all(np.diff(upper[:peak + 1]) >= -1e-6)
    # the leaf shares the end with its parent bone (leaf_heat): measured 0.30 at the top ring
    assert np.all(np.diff(leaf[:-1]) >= -1e-6) and leaf[-1] > 0.25
    assert lower[0] > 0.95 and lower[-1] < 0.05
    # the transition is at the middle joint: both bones share the ring at z = 0
    at_joint = dense[side][np.isclose(z, 0.0, atol=1e-6)]
    assert np.all(at_joint[:, 0] > 0.25) and np.all(at_joint[:, 1] > 0.25)


def test_joint_offset_moves_the_boundary_and_leaf_heat_shares_the_end():
    vertices, faces = cylinder()
    skeleton = chain([-0.45, 0.0, 0.45])
    side = np.abs(np.linalg.norm(vertices[:, :2], axis=1) - 0.1) < 1e-6
    z = vertices[side, 2]
    heights = np.unique(np.round(z, 6))

    def profile(**options):
        dense = bone_heat_weights(vertices, faces, skeleton, **options).toarray()
        lower, upper, leaf = (ring_means(dense[side, j], z) for j in range(3))
        return heights[np.argmax(upper > lower)], leaf[-1]

    # with the segments of the skeleton itself the two bones cross at the joint (z = 0);
    # joint_offset = 0.1 starts the upper bone 0.045 above it and the crossing follows
    at_joint, leaf_shared = profile(joint_offset=0.0)
    past_joint, _ = profile(joint_offset=0.1)
    assert at_joint == pytest.approx(0.0, abs=0.02)
    assert 0.02 < past_joint < 0.07
    # a weaker leaf heat leaves more of the end to the parent bone (measured 0.30 vs 0.44)
    _, leaf_full = profile(joint_offset=0.0, leaf_heat=1.0)
    assert leaf_full > leaf_shared + 0.1


def test_smooth_over_edges_spreads_to_neighbours_and_keeps_row_sums():
    from animacy.rigging.skinning import smooth_over_edges

    # a strip of two triangles 0-1-2, 1-3-2 and a loose vertex 4
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    values = np.zeros((5, 2))
    values[:, 1] = 1.0
    values[0] = [1.0, 0.0]
    values[4] = [1.0, 0.0]
    once = smooth_over_edges(values, faces, iterations=1, amount=0.5)
    np.testing.assert_allclose(once.sum(axis=1), 1.0)
    np.testing.assert_allclose(once[0], [0.5, 0.5])  # half its own, half its neighbours' mean (1 and 2)
    np.testing.assert_allclose(once[1], [0.5 / 3, 1 - 0.5 / 3])  # neighbours 0, 2, 3
    np.testing.assert_allclose(once[3], [0.0, 1.0])  # 0 is not its neighbour
    np.testing.assert_allclose(once[4], [1.0, 0.0])  # in no face: unchanged
    twice = smooth_over_edges(values, faces, iterations=2, amount=0.5)
    assert twice[3, 0] > 0  # two iterations reach two edges away
    np.testing.assert_array_equal(smooth_over_edges(values, faces, iterations=0), values)


def test_max_influences_and_min_weight():
    vertices, faces = cylinder()
    skeleton = chain(list(np.linspace(-0.45, 0.45, 7)))
    weights = bone_heat_weights(vertices, faces, skeleton, max_influences=2, min_weight=0.05)
    check_valid(weights, vertices, 7, max_influences=2)


def test_disconnected_part_and_loose_vertex_get_the_nearest_bone():
    vertices, faces = cylinder()
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    ball_vertices = np.asarray(ball.vertices) + [0.3, 0.0, -0.25]  # beside the lower bone, outside the body
    loose = np.array([[0.0, 0.4, 0.3]])  # a vertex in no face, beside the upper bone
    all_vertices = np.vstack([vertices, ball_vertices, loose])
    all_faces = np.vstack([faces, np.asarray(ball.faces) + len(vertices)])
    skeleton = chain([-0.45, 0.0, 0.45])
    weights = bone_heat_weights(all_vertices, all_faces, skeleton)
    check_valid(weights, all_vertices, 3)
    dense = weights.toarray()
    ball_rows = dense[len(vertices):len(vertices) + len(ball_vertices)]
    assert np.all(ball_rows.argmax(axis=1) == 0)
    assert ball_rows[:, 0].min() > 0.75  # measured 0.81: heat within the ball, led by the nearest bone
    np.testing.assert_allclose(dense[-1], [0.0, 1.0, 0.0])


def test_broken_geometry_still_gives_valid_weights():
    vertices, faces = cylinder()
    # a degenerate triangle, a non-manifold fin on an existing edge, and a hole
    extra_vertex = len(vertices)
    vertices = np.vstack([vertices, vertices[faces[0, 0]] + [0.05, 0.0, 0.0]])
    broken = np.vstack([faces[10:], [[faces[0, 0], faces[0, 0], faces[0, 1]]],
                        [[faces[5, 0], faces[5, 1], extra_vertex]]])
    weights = bone_heat_weights(vertices, broken, chain([-0.45, 0.0, 0.45]))
    check_valid(weights, vertices, 3)


def test_uv_seams_are_welded():
    vertices, faces = cylinder()
    # split the mesh along every face (a "triangle soup", as some exporters write it)
    soup_vertices = vertices[faces.ravel()]
    soup_faces = np.arange(len(soup_vertices)).reshape(-1, 3)
    welded, welded_faces, index = weld_vertices(soup_vertices, soup_faces)
    assert len(welded) == len(vertices)
    # a mesh with nothing to weld comes back as it is, less faces with a repeated corner
    again, again_faces, again_index = weld_vertices(welded, np.vstack([welded_faces, [[0, 0, 1]]]))
    np.testing.assert_array_equal(again, welded)
    np.testing.assert_array_equal(again_faces, welded_faces)
    np.testing.assert_array_equal(again_index, np.arange(len(welded)))
    skeleton = chain([-0.45, 0.0, 0.45])
    soup = bone_heat_weights(soup_vertices, soup_faces, skeleton).toarray()
    joined = bone_heat_weights(vertices, faces, skeleton).toarray()
    np.testing.assert_allclose(soup, joined[faces.ravel()], atol=1e-6)


def test_welding_survives_colliding_vertex_keys():
    # with unit grid cells the keys are the coordinates, and (0, 1, 0) and (0, 0, 2**21)
    # pack to the same integer: they must stay apart, the true duplicate must merge
    vertices = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0**21], [0.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    welded, welded_faces, index = weld_vertices(vertices, faces, tolerance=1.0 / np.sqrt(1.0 + 2.0**42))
    np.testing.assert_array_equal(index, [0, 1, 2, 1])
    np.testing.assert_array_equal(welded, vertices[:3])
    np.testing.assert_array_equal(welded_faces, [[0, 1, 2], [0, 2, 1]])


def test_duplicate_joints_follow_rignet():
    # a hip with two legs, written the RigNet way: hip_dup_0/1 beside hip, one per bone
    names = ["hip", "hip_dup_0", "hip_dup_1", "knee_l", "knee_r"]
    parents = [-1, 0, 0, 1, 2]
    rest = [[0, 0, 0], [0.001, 0, 0], [-0.001, 0, 0], [0.2, 0, -0.5], [-0.2, 0, -0.5]]
    skeleton = Skeleton(names, parents, rest)
    assert [is_duplicate_link(skeleton, j) for j in range(5)] == [False, True, True, False, False]
    segments = bone_segments(skeleton)
    assert sorted(segments.columns.tolist()) == [1, 2, 3, 4]  # hip itself drives no bone
    left = trimesh.creation.cylinder(radius=0.05, segment=[[0.0, 0, 0.0], [0.25, 0, -0.6]])
    right = trimesh.creation.cylinder(radius=0.05, segment=[[0.0, 0, 0.0], [-0.25, 0, -0.6]])
    legs = trimesh.util.concatenate([left, right])
    weights = bone_heat_weights(legs.vertices, legs.faces, skeleton).toarray()
    assert np.all(weights[:, 0] == 0)
    upper_left = (legs.vertices[:, 0] > 0.05) & (legs.vertices[:, 2] > -0.4)
    assert np.all(weights[upper_left].argmax(axis=1) == 1)


def test_bad_input_is_an_input_error():
    vertices, faces = cylinder()
    with pytest.raises(InputError):
        bone_heat_weights(vertices, faces + len(vertices), chain([0.0, 0.5]))
    with pytest.raises(InputError):
        bone_heat_weights(vertices, faces, chain([0.0, 0.5]), max_influences=0)


def test_rignet_character_with_ground_truth_skeleton(data_dir):
    mesh = data_dir / "rignet" / "17364_ori.obj"
    vertices, faces = load_mesh(mesh)
    skeleton, truth = read_rig_txt(mesh.with_name("17364_ori_rig.txt"), num_vertices=len(vertices))
    weights = bone_heat_weights(vertices, faces, skeleton)
    check_valid(weights, vertices, skeleton.num_joints)
    Rig(vertices, faces, skeleton, weights)  # the core's validation accepts it
    precision, recall = influence_precision_recall(weights, truth)
    # measured 0.85 / 0.86 / 0.38 (bench/skin_accuracy.py); bounds leave room for tuning
    assert precision > 0.7 and recall > 0.75
    assert average_l1(weights, truth) < 0.6
    # joints with several children carry no weight, as in the artist's file
    multi = [j for j in range(skeleton.num_joints) if len(skeleton.children(j)) > 1]
    assert multi and weights[:, multi].nnz == 0


def test_skin_command_writes_txt_and_glb(data_dir, tmp_path):
    mesh = data_dir / "rignet" / "8184_ori.obj"
    rig_file = mesh.with_name("8184_ori_rig.txt")
    for name in ("out.txt", "out.glb"):
        out = subprocess.run([sys.executable, "-m", "animacy.cli", "skin", str(mesh), "--skeleton", str(rig_file),
                              "-o", str(tmp_path / name)], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
    skeleton, weights = read_rig_txt(tmp_path / "out.txt", num_vertices=334)
    truth_skeleton, _ = read_rig_txt(rig_file)
    assert skeleton.names == truth_skeleton.names
    assert weights.shape == (334, skeleton.num_joints) and np.diff(weights.indptr).min() >= 1
    assert (tmp_path / "out.glb").stat().st_size > 0
    bad = subprocess.run([sys.executable, "-m", "animacy.cli", "skin", str(mesh), "--skeleton", str(rig_file),
                          "-o", str(tmp_path / "out.fbx")], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert not (tmp_path / "out.fbx").exists()


def test_skeleton_outside_the_mesh_is_an_input_error(data_dir, tmp_path):
    from animacy.io.rignet import write_rig_txt
    from animacy.rigging.skinning import skin_mesh_file

    mesh = data_dir / "rignet" / "8184_ori.obj"
    skeleton, _ = read_rig_txt(mesh.with_name("8184_ori_rig.txt"))
    far = Skeleton(skeleton.names, skeleton.parents, skeleton.rest_positions + 100.0)
    write_rig_txt(tmp_path / "far.txt", far)
    with pytest.raises(InputError, match="bounding box"):
        skin_mesh_file(mesh, tmp_path / "far.txt", tmp_path / "out.txt")
    assert not (tmp_path / "out.txt").exists()


def two_spheres_and_a_loose_vertex(gap: float):
    """A sphere of radius 0.5, one of 0.2 centred ``gap`` along x, and a vertex at (0, 2, 0)."""
    first = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    second = trimesh.creation.icosphere(subdivisions=3, radius=0.2)
    vertices = np.vstack([first.vertices, np.asarray(second.vertices) + [gap, 0.0, 0.0], [[0.0, 2.0, 0.0]]])
    return vertices, np.vstack([first.faces, np.asarray(second.faces) + len(first.vertices)])


def test_decimate_maps_every_vertex_into_its_own_part():
    from animacy.rigging.skinning import _connected_parts, decimate

    vertices, faces = two_spheres_and_a_loose_vertex(1.0)
    coarse, coarse_faces, collapsed_into = decimate(vertices, faces, 400)
    assert len(coarse) <= 1.2 * 400 and len(collapsed_into) == len(vertices)
    _, fine_part = _connected_parts(len(vertices), faces)
    _, coarse_part = _connected_parts(len(coarse), coarse_faces)
    # no coarse part holds the images of two input parts
    pairs = np.unique(np.stack([fine_part, coarse_part[collapsed_into]], axis=1), axis=0)
    assert len(pairs) == len(np.unique(pairs[:, 1]))
    assert len(np.unique(pairs[:, 0])) == 3  # both spheres and the loose vertex
    np.testing.assert_array_equal(coarse[collapsed_into[-1]], [0.0, 2.0, 0.0])  # the loose vertex is kept
    assert np.linalg.norm(vertices - coarse[collapsed_into], axis=1).max() < 0.2


def test_cluster_projection_is_barycentric_and_stays_in_the_part():
    from animacy.rigging.skinning import _connected_parts, cluster_projection, decimate

    vertices, faces = two_spheres_and_a_loose_vertex(0.8)
    coarse, coarse_faces, collapsed_into = decimate(vertices, faces, 400)
    matrix = cluster_projection(vertices, coarse, coarse_faces, collapsed_into)
    np.testing.assert_allclose(np.asarray(matrix.sum(axis=1)).ravel(), 1.0)
    assert matrix.min() >= 0 and np.diff(matrix.indptr).max() <= 3
    # every weight comes from the vertex's own part
    _, coarse_part = _connected_parts(len(coarse), coarse_faces)
    rows = np.repeat(np.arange(len(vertices)), np.diff(matrix.indptr))
    np.testing.assert_array_equal(coarse_part[matrix.indices], coarse_part[collapsed_into[rows]])
    # the interpolated positions lie on the coarse surface, near the vertices themselves
    assert np.linalg.norm(matrix @ coarse - vertices, axis=1).max() < 0.05
    # the loose vertex is in no triangle: it keeps its own coarse vertex
    np.testing.assert_array_equal(matrix[-1].toarray().ravel(), np.eye(len(coarse))[collapsed_into[-1]])
    # points inside a coarse triangle, in the cluster of one of its corners: exactly that
    # triangle's barycentric blend, so a linear function of the position is reproduced
    rng = np.random.default_rng(0)
    chosen = rng.choice(len(coarse_faces), 50, replace=False)
    blend = rng.dirichlet([4.0, 4.0, 4.0], 50)
    points = np.einsum("ij,ijk->ik", blend, coarse[coarse_faces[chosen]])
    matrix = cluster_projection(points, coarse, coarse_faces, coarse_faces[chosen, 0])
    np.testing.assert_allclose(matrix @ coarse, points, atol=1e-6)


def test_each_part_is_its_own_occluder():
    from animacy.rigging.skinning import BoneSegments, nearest_visible_bone

    inner = trimesh.creation.icosphere(subdivisions=2, radius=0.2)
    outer = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    vertices = np.vstack([inner.vertices, outer.vertices])
    faces = np.vstack([inner.faces, np.asarray(outer.faces) + len(inner.vertices)])
    part = np.repeat([0, 1], [len(inner.vertices), len(outer.vertices)])
    bone = BoneSegments(np.zeros((1, 3)), np.array([[0.0, 0.0, 0.1]]), np.array([0]))
    # as one occluder, the inner sphere hides the bone from the outer one
    seen, _ = nearest_visible_bone(vertices, faces, bone)
    assert np.all(seen[part == 0] == 0) and np.all(seen[part == 1] == -1)
    # as separate parts (laid apart in one ray scene), both see it
    seen, distance = nearest_visible_bone(vertices, faces, bone, part=part)
    np.testing.assert_array_equal(seen, 0)
    assert distance[part == 1].min() > 0.39 and distance[part == 0].max() < 0.21


def test_surface_laplacian_on_broken_geometry():
    import igl

    from animacy.rigging.skinning import surface_laplacian

    # a clean mesh gets libigl's cotangent Laplacian
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    laplacian, _ = surface_laplacian(vertices, faces)
    np.testing.assert_allclose(laplacian.toarray(), -igl.cotmatrix(vertices, faces).toarray(), atol=1e-9)
    # a degenerate triangle and a fin on a non-manifold edge: finite, symmetric, positive
    # semi-definite, rows summing to zero, the sphere's area kept
    corner = vertices[faces[0, 0]]
    count = len(vertices)
    vertices = np.vstack([vertices, corner + [0.05, 0.0, 0.0], corner + [0.1, 0.0, 0.0], corner + [0.0, 0.0, 0.3]])
    broken = np.vstack([faces, [[faces[0, 0], count, count + 1]], [[faces[5, 0], faces[5, 1], count + 2]]])
    laplacian, mass = surface_laplacian(vertices, broken)
    dense = laplacian.toarray()
    assert np.all(np.isfinite(dense)) and np.all(mass.diagonal() >= 0)
    np.testing.assert_allclose(dense, dense.T, atol=1e-12)
    assert np.linalg.eigvalsh(dense).min() > -1e-9 * np.abs(dense).max()
    np.testing.assert_allclose(dense.sum(axis=1), 0.0, atol=1e-9 * np.abs(dense).max())
    fin_area = 0.5 * igl.doublearea(vertices, broken[-1:])[0]
    np.testing.assert_allclose(mass.diagonal().sum(), sphere.area + fin_area, rtol=1e-4)  # (mollified: 3e-6)


def test_flippable_faces_leave_out_folds():
    from animacy.rigging.skinning import flippable_faces

    faces = np.array([
        [0, 1, 2], [1, 3, 2],  # oppositely oriented across edge 1-2: flippable
        [0, 1, 4],  # runs 0 → 1 like face 0 ...
        [5, 1, 0],  # ... and this one 1 → 0: edge 0-1 is non-manifold, libigl leaves it
        [2, 3, 6], [2, 3, 7],  # with face 1, edge 2-3 has three faces: kept
        [8, 9, 10], [8, 9, 11],  # a fold over edge 8-9
        [12, 12, 13],  # a repeated corner
    ])
    np.testing.assert_array_equal(flippable_faces(faces), [True] * 6 + [False] * 3)
    # without face 3, edge 0-1 is a fold of faces 0 and 2; then edge 1-2 has face 1 only
    np.testing.assert_array_equal(flippable_faces(np.delete(faces, 3, axis=0)),
                                  [False, True, False, True, True, False, False, False])
    # edge 0-1 has three faces, but face 2 folds with face 3 over edge 0-4; once they are
    # out, faces 0 and 1 fold over edge 0-1 (a second round)
    chained = np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4], [0, 4, 5]])
    np.testing.assert_array_equal(flippable_faces(chained), [False] * 4)


def test_intrinsic_delaunay_laplacian_matches_robust_laplacian_where_both_apply():
    import robust_laplacian

    from animacy.rigging.skinning import intrinsic_delaunay_laplacian

    # a closed manifold mesh with slivers: libigl alone does it, as robust_laplacian does
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    vertices = np.asarray(sphere.vertices) * (1 + 0.3 * np.random.default_rng(0).random((len(sphere.vertices), 1)))
    faces = np.asarray(sphere.faces)
    vertices[faces[0, 0]] = 0.5 * (vertices[faces[0, 1]] + vertices[faces[0, 2]]) + 1e-4  # nearly flat
    laplacian, mass = intrinsic_delaunay_laplacian(vertices, faces)
    expected_laplacian, expected_mass = robust_laplacian.mesh_laplacian(vertices, faces)
    np.testing.assert_allclose(laplacian.toarray(), expected_laplacian.toarray(), atol=1e-6)
    np.testing.assert_allclose(mass.diagonal(), expected_mass.diagonal(), rtol=1e-6)
    # intrinsic Delaunay: no negative cotangent weight on a closed manifold
    off_diagonal = sp.triu(laplacian, 1).toarray()
    assert off_diagonal.max() <= 1e-12


def test_large_mesh_solved_on_a_decimated_copy_is_close_to_the_full_solve():
    vertices, faces = cylinder()  # 24k vertices
    skeleton = chain([-0.45, 0.0, 0.45])
    full = bone_heat_weights(vertices, faces, skeleton, solve_vertices=None)
    coarse = bone_heat_weights(vertices, faces, skeleton, solve_vertices=3000)
    check_valid(coarse, vertices, 3)
    assert average_l1(coarse, full) < 0.05  # measured 0.02


def test_small_mesh_is_solved_on_a_refined_copy():
    vertices, faces = cylinder(sections=12, rings=11)  # 1k vertices
    skeleton = chain([-0.45, 0.0, 0.45])
    # edge smoothing depends on the mesh's resolution, so it is off: this compares solves
    as_is = bone_heat_weights(vertices, faces, skeleton, solve_vertices=None, smooth_iterations=0)
    refined = bone_heat_weights(vertices, faces, skeleton, solve_vertices=4 * len(vertices), smooth_iterations=0)
    check_valid(refined, vertices, 3)
    # a much finer solve, kept at the input vertices (midpoint subdivision keeps them first)
    fine, fine_faces = trimesh.remesh.subdivide(*trimesh.remesh.subdivide(vertices, faces))
    reference = bone_heat_weights(fine, fine_faces, skeleton, solve_vertices=None, smooth_iterations=0)[:len(vertices)]
    assert average_l1(refined, reference) < 0.7 * average_l1(as_is, reference)  # measured 0.018 vs 0.031
