"""Skin weights: bind a mesh to a skeleton by bone heat (Baran & Popović 2007).

Weight convention (checked against the 12 RigNet ground-truth files): a skin-weight
column belongs to a JOINT and moves with that joint's transform. The bone from joint
``p`` to its child ``c`` is driven by ``p``, so the vertices around that bone weigh on
column ``p``. A leaf joint drives the part of the mesh beyond it (hand, head, tail
tip): RigNet adds a virtual "leaf bone" there, and every leaf in the ground truth has
weights, so leaves get a column too. A joint with several children drives all of its
child bones, except in RigNet files, where such a joint ``X`` has children
``X_dup_0, X_dup_1, …`` (one per outgoing bone, nearly at ``X``'s position): the
links ``X → X_dup_N`` are not bones, ``X`` gets no weight, and each ``X_dup_N`` drives
its own bone, exactly as in the ground truth (where every joint with several children
has zero weight).

Bone heat treats the mesh surface as a heat-conducting body. For every bone ``b`` it
solves ``(−Δ + H) w_b = H p_b``: ``Δ`` is the cotangent Laplacian of the surface
(intrinsic-Delaunay where the mesh is non-manifold or has slivers), ``H`` is diagonal
with ``heat_scale / d²`` where ``d`` is the distance from a vertex to its nearest
*visible* bone (ray cast with embree: the ray from the bone to the vertex leaves no
surface on the way), and ``p_b = 1`` where ``b`` is that bone. One sparse Cholesky
factorisation (CHOLMOD; SuperLU without scikit-sparse) serves all bones. Robustness:
seams are welded, every connected part is its own heat body with its own visibility,
parts that see no bone and loose vertices are bound to their nearest bone, and a soft
threshold (``shrink``) then at most ``max_influences`` weights per vertex, renormalised.

The heat is solved at a fixed resolution (``solve_vertices``): a large mesh is decimated
(vertex clustering that never joins separate parts) and its vertices interpolate
the coarse weights at their closest point on their own part of the coarse surface; a
small mesh is refined by midpoint subdivision, which resolves the heat flow better.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from animacy.errors import InputError
from animacy.rig import limit_influences
from animacy.skeleton import Skeleton


@dataclass(frozen=True)
class BoneSegments:
    """The line segments that attract skin weight.

    Attributes
    ----------
    starts, ends : (B, 3) float
        Segment end points; a leaf bone may be a single point (start == end).
    columns : (B,) int
        The skeleton joint whose weight column each segment feeds.
    """

    starts: np.ndarray
    ends: np.ndarray
    columns: np.ndarray

    def __len__(self) -> int:
        return len(self.columns)


def is_duplicate_link(skeleton: Skeleton, child: int) -> bool:
    """True when ``child`` is a RigNet ``NAME_dup_N`` copy of its parent ``NAME``.

    Such a link joins two (almost) coincident joints and is not a bone.
    """
    parent = int(skeleton.parents[child])
    if parent < 0:
        return False
    pattern = re.escape(skeleton.names[parent]) + r"_dup_\d+"
    return re.fullmatch(pattern, skeleton.names[child]) is not None


def bone_segments(skeleton: Skeleton, leaf_extent: float = 0.5) -> BoneSegments:
    """The segments bone heat attaches weights to, and the joint column of each.

    Parameters
    ----------
    skeleton : Skeleton
    leaf_extent : float, default 0.5
        A leaf joint's segment continues its parent bone's direction beyond the leaf
        for ``leaf_extent`` times the parent bone's length (0: a single point, like
        RigNet's virtual leaf bones). Measured on the 12 RigNet characters, this
        ray-free rule matched the artists better than sizing leaves by casting a ray
        to the surface.

    Returns
    -------
    BoneSegments
        Bones ``p → c`` feed column ``p``; links to ``_dup_`` copies are skipped; every
        leaf joint gets its own segment feeding its own column.
    """
    rest = skeleton.rest_positions
    starts, ends, columns = [], [], []
    for parent, child in skeleton.bones():
        if is_duplicate_link(skeleton, child):
            continue
        starts.append(rest[parent])
        ends.append(rest[child])
        columns.append(parent)
    for leaf in range(skeleton.num_joints):
        if skeleton.children(leaf):
            continue
        parent = int(skeleton.parents[leaf])
        offset = rest[leaf] - rest[parent] if parent >= 0 else np.zeros(3)
        starts.append(rest[leaf])
        ends.append(rest[leaf] + leaf_extent * offset)
        columns.append(leaf)
    return BoneSegments(np.array(starts, float).reshape(-1, 3), np.array(ends, float).reshape(-1, 3),
                        np.array(columns, dtype=np.int64))


def bone_distances(points: np.ndarray, segments: BoneSegments,
                   normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distances from every point to every segment.

    Parameters
    ----------
    points : (N, 3) float
    segments : BoneSegments
    normals : (N, 3) float, optional
        Unit vertex normals, for the normal-weighted distance.

    Returns
    -------
    euclidean : (N, B) float
    weighted : (N, B) float
        ``d / (0.5 (cos θ + 1.001))`` with θ the angle between the normal and the
        direction from the bone to the point (Blender's rule: a bone the surface faces
        away from counts as farther); equal to ``euclidean`` without normals.
    """
    axis = segments.ends - segments.starts
    length2 = np.einsum("ij,ij->i", axis, axis)
    # everything through (N, B) products: |p − s − t a|² = |p − s|² − 2 t (p − s)·a + t² |a|²
    along = points @ axis.T - np.einsum("ij,ij->i", segments.starts, axis)  # (p − s)·a
    t = np.clip(along / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    from_start2 = (np.einsum("ij,ij->i", points, points)[:, None] - 2.0 * points @ segments.starts.T
                   + np.einsum("ij,ij->i", segments.starts, segments.starts))
    euclidean = np.sqrt(np.clip(from_start2 - 2.0 * t * along + t * t * length2, 0.0, None))
    if normals is None:
        return euclidean, euclidean
    # (p − s − t a)·n
    facing = (np.einsum("ij,ij->i", points, normals)[:, None] - normals @ segments.starts.T - t * (normals @ axis.T))
    cosine = facing / np.where(euclidean > 0, euclidean, 1.0)
    return euclidean, euclidean / (0.5 * (cosine + 1.001))


def _closest_on_segments(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Closest point of segment ``starts[i]``–``ends[i]`` to ``points[i]``, ``(N, 3)``."""
    axis = ends - starts
    length2 = np.einsum("ij,ij->i", axis, axis)
    t = np.clip(np.einsum("ij,ij->i", points - starts, axis) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return starts + t[:, None] * axis


def weld_vertices(vertices: np.ndarray, faces: np.ndarray, tolerance: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge vertices that round to the same point of a grid of ``tolerance`` × the
    bounding-box diagonal (exact duplicates always merge).

    Meshes split along UV or normal seams fall apart into pieces that heat cannot cross;
    welding joins them again.

    Returns
    -------
    welded_vertices : (W, 3) float
    welded_faces : (T', 3) int
        Faces that did not collapse.
    index : (V,) int
        Welded vertex of every input vertex.
    """
    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    keys = np.round(vertices / (diagonal * tolerance)).astype(np.int64)
    _, first, index = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    index = index.reshape(-1)
    welded_faces = index[faces]
    keep = ((welded_faces[:, 0] != welded_faces[:, 1]) & (welded_faces[:, 1] != welded_faces[:, 2])
            & (welded_faces[:, 0] != welded_faces[:, 2]))
    return vertices[first], welded_faces[keep], index


def nearest_visible_bone(
    vertices: np.ndarray,
    faces: np.ndarray,
    segments: BoneSegments,
    distances: tuple[np.ndarray, np.ndarray] | None = None,
    max_candidates: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """For every vertex, the nearest bone it can see through the mesh, by ray casting.

    The ray runs from the bone's closest point to the vertex. Only a surface it leaves
    (crossing a triangle along the triangle's normal) before reaching the vertex hides
    the bone; surfaces it enters do not, so a bone that pokes out of a thin limb or sits
    just outside the head still counts as seen (as in Blender's implementation). Bones
    are ranked by the normal-weighted distance of :func:`bone_distances` and tried
    nearest first; a vertex is tested against further bones only while it sees none,
    up to ``max_candidates`` bones (all if None).

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
        The occluding surface, consistently oriented (normals outwards).
    segments : BoneSegments
    distances : pair of (V, B) float, optional
        :func:`bone_distances` of ``vertices`` (with normals) when already computed.
    max_candidates : int, optional
        Most bones tried per vertex; all if None.

    Returns
    -------
    bone : (V,) int
        Index into ``segments``, ``-1`` for a vertex that sees no bone.
    distance : (V,) float
        Euclidean distance to that bone, ``inf`` where none is seen.
    """
    import igl
    import trimesh

    count = len(vertices)
    bone = np.full(count, -1, dtype=np.int64)
    distance = np.full(count, np.inf)
    if count == 0 or len(segments) == 0:
        return bone, distance
    if distances is None:
        distances = bone_distances(vertices, segments, _vertex_normals(vertices, faces))
    euclidean, weighted = distances
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    face_normals = igl.per_face_normals(vertices, faces, np.zeros(3))
    scale = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    ranking = np.argsort(weighted, axis=1)
    pending = np.arange(count)
    for rank in range(len(segments) if max_candidates is None else min(max_candidates, len(segments))):
        if len(pending) == 0:
            break
        candidate = ranking[pending, rank]
        origins = _closest_on_segments(vertices[pending], segments.starts[candidate], segments.ends[candidate])
        offsets = vertices[pending] - origins
        lengths = np.linalg.norm(offsets, axis=1)
        seen = lengths <= 1e-9 * scale  # a vertex on its bone sees it
        cast = np.flatnonzero(~seen)
        if len(cast):
            seen[cast] = ~_exits_before(mesh, face_normals, origins[cast], offsets[cast], lengths[cast], scale)
        found = pending[seen]
        bone[found] = candidate[seen]
        distance[found] = euclidean[found, candidate[seen]]
        pending = pending[~seen]
    return bone, distance


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(V, 3)``; zero for vertices in no face."""
    import igl

    normals = igl.per_vertex_normals(vertices, faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    return np.nan_to_num(normals)


def _exits_before(mesh, face_normals: np.ndarray, origins: np.ndarray, offsets: np.ndarray,
                  lengths: np.ndarray, scale: float, max_entries: int = 8) -> np.ndarray:
    """Whether each ray ``origin → origin + offset`` leaves the surface before its end. ``(R,)`` bool.

    Casts first-hit rays; a ray that first enters the surface (a bone outside the mesh)
    is continued from just past that hit, up to ``max_entries`` times.
    """
    directions = offsets / lengths[:, None]
    # embree works in float32: a hit within this slack of the end is the end vertex itself
    slack = 1e-4 * scale + 1e-3 * lengths
    blocked = np.zeros(len(origins), bool)
    start = np.zeros(len(origins))  # distance already travelled
    active = np.arange(len(origins))
    for _ in range(max_entries):
        if len(active) == 0:
            break
        begin = origins[active] + directions[active] * start[active, None]
        index_tri, index_ray, locations = mesh.ray.intersects_id(
            begin, directions[active], multiple_hits=False, return_locations=True)
        ray = active[index_ray]
        travelled = start[ray] + np.einsum("ij,ij->i", locations - begin[index_ray], directions[ray])
        early = travelled < lengths[ray] - slack[ray]
        leaving = np.einsum("ij,ij->i", face_normals[index_tri], directions[ray]) > 0
        blocked[ray[early & leaving]] = True
        entering = ray[early & ~leaving]
        start[entering] = travelled[early & ~leaving] + 1e-5 * scale
        active = entering
    return blocked


def _factorize(matrix: sp.csc_matrix):
    """A solver for the symmetric positive definite ``matrix``: CHOLMOD, else SuperLU."""
    try:
        from sksparse.cholmod import cholesky
    except ImportError:  # scikit-sparse is optional (needs SuiteSparse)
        from scipy.sparse.linalg import splu

        return splu(matrix.tocsc()).solve
    return cholesky(matrix.tocsc())


def bone_heat_weights(
    vertices: np.ndarray,
    faces: np.ndarray,
    skeleton: Skeleton,
    max_influences: int = 4,
    *,
    heat_scale: float = 2.0,
    shrink: float = 0.06,
    min_weight: float = 0.01,
    leaf_extent: float = 0.5,
    max_candidates: int = 2,
    solve_vertices: int | None = 5000,
) -> sp.csr_matrix:
    """Skin weights by bone heat, one column per skeleton joint.

    Parameters
    ----------
    vertices : (V, 3) float
        Mesh vertices, in the skeleton's space.
    faces : (T, 3) int
        Triangles. Non-manifold edges, holes, degenerate triangles, seams and separate
        parts are all allowed.
    skeleton : Skeleton
        Joints and rest positions; see the module docstring for which joint drives
        which bone.
    max_influences : int, default 4
        Most joints per vertex (4 is glTF's limit); smaller weights are dropped and the
        rest renormalised.
    heat_scale : float, default 2.0
        ``c`` in ``H = c / d²``: larger values pull each vertex's weights towards its
        nearest bone (sharper joints), smaller values blend more. 2 matches Blender's
        ``C_WEIGHT = 1`` (whose Laplacian is half the standard one).
    shrink : float, default 0.06
        Subtracted from every (normalised) weight before pruning and renormalising: a
        soft threshold that narrows the blend zones towards artists' sparser weights
        while keeping weights continuous over the surface.
    min_weight : float, default 0.01
        Weights below this are dropped before renormalising.
    max_candidates : int, default 2
        Bones tested for visibility per vertex, nearest first; a vertex that sees none
        of them gets no heat source and takes its weights from its neighbours by
        diffusion (Blender tests only the nearest).
    leaf_extent : float, default 0.5
        Length of leaf bones, see :func:`bone_segments`.
    solve_vertices : int or None, default 5000
        Resolution of the heat solve. A (welded) mesh with more vertices is decimated
        to about this many (:func:`decimate`), heat is solved on the coarse copy, and
        every vertex takes the weights interpolated at its closest point on its own
        part of the coarse surface (:func:`surface_interpolation`); the rays, distances
        and factorisation then cost the same at any mesh size. A mesh with at most a
        quarter of this many is refined by midpoint subdivision until the next step
        would pass it, solved there, and keeps the weights of its own vertices: a coarse
        mesh under-resolves the heat flow. None solves on the mesh as it is.

    Returns
    -------
    (V, J) scipy.sparse.csr_matrix
        Non-negative weights, every row summing to 1 with at most ``max_influences``
        entries. Joints with several children in RigNet ``_dup_`` rigs get none.

    Notes
    -----
    ``heat_scale``, ``shrink``, ``leaf_extent`` and ``max_candidates`` defaults were
    chosen on the 12 RigNet characters of ``bench/skin_accuracy.py`` (the same set the
    benchmark reports; there is no held-out set).

    The mesh is welded first (seams joined). Each connected part is its own heat body:
    visibility is tested against that part's own surface only, so a shirt over a body,
    an eyeball or a separate belt each see the bones inside them. A part that sees no
    bone at all (and loose vertices) is bound rigidly to the bone nearest to it.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise InputError("mesh", f"vertices have shape {vertices.shape}, expected (V, 3) with V > 0")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InputError("mesh", "a face index is out of range")
    if not np.all(np.isfinite(vertices)):
        raise InputError("mesh", "vertices contain NaN or Inf")
    if max_influences < 1:
        raise InputError("max_influences", f"must be at least 1, got {max_influences}")

    welded, welded_faces, index = weld_vertices(vertices, faces)
    segments = bone_segments(skeleton, leaf_extent=leaf_extent)
    if solve_vertices is not None and len(welded) > solve_vertices and len(welded_faces):
        coarse, coarse_faces, collapsed_into = decimate(welded, welded_faces, solve_vertices)
        _, part = _connected_parts(len(coarse), coarse_faces)
        transfer = surface_interpolation(welded, part[collapsed_into], coarse, coarse_faces, part, collapsed_into)
        bone_weights = transfer @ _heat_per_part(coarse, coarse_faces, segments, heat_scale, max_candidates)
    else:
        import trimesh

        fine, fine_faces = welded, welded_faces
        # a subdivision step makes about four times as many vertices
        while solve_vertices is not None and 4 * len(fine) <= solve_vertices and len(fine_faces):
            # midpoint subdivision keeps the input vertices first
            fine, fine_faces = trimesh.remesh.subdivide(fine, fine_faces)
        bone_weights = _heat_per_part(fine, fine_faces, segments, heat_scale, max_candidates)[:len(welded)]
    bone_weights = bone_weights[index]
    joint_weights = segment_weights_to_joints(np.clip(bone_weights, 0.0, None), segments, skeleton.num_joints)
    # soft threshold: thins the blend zones without making any weight jump
    joint_weights /= np.maximum(joint_weights.sum(axis=1, keepdims=True), 1e-300)
    largest = np.argmax(joint_weights, axis=1)
    joint_weights = np.clip(joint_weights - shrink, 0.0, None)
    flat = np.flatnonzero(joint_weights.max(axis=1) <= 0)  # weights spread too evenly to survive
    joint_weights[flat, largest[flat]] = 1.0
    return limit_influences(_largest_per_row(joint_weights, max_influences), max_influences, min_weight)


def segment_weights_to_joints(weights: np.ndarray, segments: BoneSegments, num_joints: int) -> np.ndarray:
    """Sum per-segment weights ``(V, B)`` into their joints' columns, ``(V, J)`` dense."""
    columns = np.zeros((len(segments), num_joints))
    columns[np.arange(len(segments)), segments.columns] = 1.0
    return weights @ columns


def _largest_per_row(weights: np.ndarray, count: int) -> sp.csr_matrix:
    """The ``count`` largest positive entries of every row of dense ``weights`` ``(V, J)``, as CSR."""
    count = min(count, weights.shape[1])
    columns = np.argpartition(-weights, count - 1, axis=1)[:, :count]
    values = np.take_along_axis(weights, columns, axis=1)
    rows = np.repeat(np.arange(len(weights)), count)
    keep = values.ravel() > 0
    return sp.csr_matrix((values.ravel()[keep], (rows[keep], columns.ravel()[keep])), shape=weights.shape)


def surface_laplacian(vertices: np.ndarray, faces: np.ndarray, min_angle_deg: float = 1.0) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Cotangent Laplacian and lumped mass matrix of a triangle mesh.

    libigl's plain cotangent Laplacian (fast) where the mesh is edge-manifold with no
    triangle angle below ``min_angle_deg``; otherwise the intrinsic-Delaunay Laplacian
    of ``robust_laplacian`` (Sharp & Crane 2020), which stays well-behaved on
    non-manifold edges, slivers and degenerate triangles where cotangents blow up.

    Returns
    -------
    laplacian : (V, V) sparse
        Positive semi-definite (the negative of libigl's convention).
    mass : (V, V) sparse diagonal
        Vertex areas.
    """
    import igl

    angles = igl.internal_angles(vertices, faces)
    if igl.is_edge_manifold(faces)[0] and np.all(np.isfinite(angles)) and angles.min() > np.radians(min_angle_deg):
        laplacian = -igl.cotmatrix(vertices, faces)
        mass = igl.massmatrix(vertices, faces, igl.MASSMATRIX_TYPE_VORONOI)
        return sp.csr_matrix(laplacian), sp.csr_matrix(mass)
    import robust_laplacian

    laplacian, mass = robust_laplacian.mesh_laplacian(vertices, faces)
    return sp.csr_matrix(laplacian), sp.csr_matrix(mass)


def decimate(vertices: np.ndarray, faces: np.ndarray, max_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex clustering to at most about ``max_vertices`` vertices.

    Vertices merge into their mean when they share a cell of a uniform grid, a
    connected part and the signed axis their normal points along most, so separate
    parts never merge and neither do the two sides of a part thinner than a cell. The
    cell starts at ``sqrt(area / max_vertices)`` and grows until at most
    ``1.2 × max_vertices`` clusters remain. Clustering costs a few array passes at any
    size (quadric edge collapse stalled at 111k of 250k vertices, after 14 s, on a
    500k-triangle benchmark mesh).

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
    max_vertices : int

    Returns
    -------
    coarse_vertices : (C, 3) float
    coarse_faces : (T', 3) int
        Faces joining three different clusters, each once.
    collapsed_into : (V,) int
        Coarse vertex (cluster) of every input vertex.
    """
    import igl

    _, part = _connected_parts(len(vertices), faces)
    normals = _vertex_normals(vertices, faces)
    axis = np.argmax(np.abs(normals), axis=1)
    side = 2 * axis + (normals[np.arange(len(normals)), axis] > 0)
    low = vertices.min(axis=0)
    cell = np.sqrt(float(igl.doublearea(vertices, faces).sum()) / 2 / max_vertices) or 1.0
    for _ in range(8):
        grid = np.floor((vertices - low) / cell).astype(np.int64)
        key = np.ravel_multi_index((part, side, *grid.T), (part.max() + 1, 6, *(grid.max(axis=0) + 1)))
        _, collapsed_into = np.unique(key, return_inverse=True)
        count = int(collapsed_into.max()) + 1
        if count <= 1.2 * max_vertices:
            break
        cell *= np.sqrt(count / max_vertices)
    coarse_vertices = np.stack([np.bincount(collapsed_into, vertices[:, k], count) for k in range(3)], axis=1)
    coarse_vertices /= np.bincount(collapsed_into, minlength=count)[:, None]
    mapped = collapsed_into[faces]
    mapped = mapped[(mapped[:, 0] != mapped[:, 1]) & (mapped[:, 1] != mapped[:, 2]) & (mapped[:, 0] != mapped[:, 2])]
    _, first = np.unique(np.sort(mapped, axis=1), axis=0, return_index=True)
    return coarse_vertices, mapped[np.sort(first)], collapsed_into


def surface_interpolation(points: np.ndarray, point_part: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                          vertex_part: np.ndarray, fallback: np.ndarray) -> sp.csr_matrix:
    """Barycentric interpolation from a mesh to points, within each connected part.

    Every point takes the closest point of its own part's triangles; a point whose
    part has no triangle takes vertex ``fallback``.

    Parameters
    ----------
    points : (N, 3) float
    point_part : (N,) int
        Part of every point, in the labels of ``vertex_part``.
    vertices : (C, 3) float
    faces : (T, 3) int
    vertex_part : (C,) int
        Connected part of every vertex.
    fallback : (N,) int
        Vertex for a point whose part has no triangle.

    Returns
    -------
    (N, C) scipy.sparse.csr_matrix
        Non-negative rows summing to 1 (at most three entries): ``matrix @ values``
        interpolates per-vertex values to the points.
    """
    import igl

    count = len(points)
    rows = np.repeat(np.arange(count), 3)
    columns = np.repeat(fallback, 3)
    values = np.tile([1.0, 0.0, 0.0], count)
    face_part = vertex_part[faces[:, 0]] if len(faces) else np.zeros(0, np.int64)
    on_surface = np.isin(point_part, face_part)
    if on_surface.any():
        # parts are moved apart along x, so the closest triangle is always of the same part
        spacing = 3.0 * (float(np.ptp(np.vstack([points, vertices])[:, 0])) + 1.0)
        shift = np.zeros((vertex_part.max() + 1, 3))
        shift[:, 0] = spacing * np.arange(len(shift))
        query = points[on_surface] + shift[point_part[on_surface]]
        moved = vertices + shift[vertex_part]
        _, triangle, closest = igl.point_mesh_squared_distance(query, moved, faces)
        corners = faces[triangle]
        bary = igl.barycentric_coordinates(closest, moved[corners[:, 0]], moved[corners[:, 1]], moved[corners[:, 2]])
        bary = np.clip(np.nan_to_num(bary), 0.0, None)
        total = bary.sum(axis=1, keepdims=True)
        bary = np.where(total > 0, bary / np.where(total > 0, total, 1.0), [1.0, 0.0, 0.0])  # degenerate triangle: a corner
        index = np.flatnonzero(on_surface)
        columns = columns.reshape(-1, 3)
        values = values.reshape(-1, 3)
        columns[index] = corners
        values[index] = bary
    return sp.csr_matrix((values.ravel(), (rows, columns.ravel())), shape=(count, len(vertices)))


def _connected_parts(count: int, faces: np.ndarray) -> tuple[int, np.ndarray]:
    """Number of connected parts of a mesh with ``count`` vertices and its label per vertex ``(count,)``;
    a vertex in no face is a part of its own."""
    adjacency = sp.coo_matrix((np.ones(3 * len(faces)), (faces.ravel(), np.roll(faces, 1, axis=1).ravel())),
                              shape=(count, count))
    return connected_components(adjacency, directed=False)


def _heat_per_part(vertices: np.ndarray, faces: np.ndarray, segments: BoneSegments,
                   heat_scale: float, max_candidates: int) -> np.ndarray:
    """Bone heat weights of every vertex for every segment, ``(V, B)`` dense."""
    count = len(vertices)
    euclidean, weighted = bone_distances(vertices, segments, _vertex_normals(vertices, faces) if len(faces) else None)
    nearest = np.argmin(euclidean, axis=1)
    weights = np.zeros((count, len(segments)))
    if len(faces):
        laplacian, mass = surface_laplacian(vertices, faces)
        parts, label = _connected_parts(count, faces)
        has_face = np.bincount(faces.ravel(), minlength=count) > 0
    else:
        parts, label, has_face = count, np.arange(count), np.zeros(count, bool)
    sources = np.full(count, -1, dtype=np.int64)
    source_distance = np.full(count, np.inf)
    face_part = label[faces[:, 0]] if len(faces) else np.zeros(0, np.int64)
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(parts + 1))
    face_order = np.argsort(face_part, kind="stable")
    face_bounds = np.searchsorted(face_part[face_order], np.arange(parts + 1))
    local = np.empty(count, dtype=np.int64)  # index of each vertex within its part
    local[order] = np.arange(count) - bounds[label[order]]
    for part in range(parts):
        members = order[bounds[part]:bounds[part + 1]]
        if not has_face[members[0]]:
            continue
        part_faces = faces[face_order[face_bounds[part]:face_bounds[part + 1]]]
        bone, dist = nearest_visible_bone(vertices[members], local[part_faces], segments,
                                          (euclidean[members], weighted[members]), max_candidates)
        sources[members] = bone
        source_distance[members] = dist
    heated = sources >= 0
    solvable = np.zeros(parts, bool)
    solvable[label[heated]] = True
    inside = solvable[label] & has_face
    if inside.any():
        idx = np.flatnonzero(inside)
        diag_heat = np.zeros(len(idx))
        hot = heated[idx]
        # H = c / d², guarded for vertices lying on a bone
        scale = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
        diag_heat[hot] = heat_scale / np.maximum(source_distance[idx][hot], 1e-6 * scale) ** 2
        lumped = np.asarray(mass.diagonal())[idx]
        system = laplacian[idx][:, idx] + sp.diags(lumped * diag_heat)
        # a vanishing Tikhonov term keeps CHOLMOD safe on parts whose heat is all ~0
        system = system + sp.diags(np.full(len(idx), 1e-12 * float(system.diagonal().mean())))
        rhs = np.zeros((len(idx), len(segments)))
        rhs[np.flatnonzero(hot), sources[idx][hot]] = (lumped * diag_heat)[hot]
        solve = _factorize(sp.csc_matrix(system))
        weights[idx] = solve(rhs)
    # parts that see no bone and loose vertices: rigidly bound to the bone nearest the part
    for part in np.unique(label[~inside]):
        members = order[bounds[part]:bounds[part + 1]]
        closest = np.unravel_index(np.argmin(euclidean[members]), (len(members), len(segments)))
        weights[members, closest[1]] = 1.0
    # a solved vertex whose weights all vanished numerically falls back to its nearest bone
    empty = np.flatnonzero(np.clip(weights, 0, None).sum(axis=1) <= 1e-12)
    weights[empty, nearest[empty]] = 1.0
    return weights


#: Output suffixes :func:`skin_mesh_file` writes.
SKIN_SUFFIXES = (".txt", ".glb")


def skin_mesh_file(
    mesh_path,
    skeleton_path,
    output_path,
    max_influences: int = 4,
    progress=None,
) -> sp.csr_matrix:
    """Bind a mesh file to a skeleton file and write the rig (``animacy skin``).

    Parameters
    ----------
    mesh_path : path of an obj, ply, stl, off, glb or gltf mesh
    skeleton_path : path of a RigNet ``.txt``, ``.tgf``, ``.json`` or ``.bvh`` skeleton
        In the mesh's space; weights already in a RigNet file are ignored.
    output_path : path
        ``.txt`` (RigNet: joints, hierarchy and ``skin`` lines; joint names kept) or
        ``.glb`` (the skinned mesh); written atomically.
    max_influences : int, default 4
    progress : callable taking a step name, optional

    Returns
    -------
    (V, J) csr_matrix
        The weights written.
    """
    from pathlib import Path

    from animacy.io.mesh import load_mesh
    from animacy.io.skeleton_files import read_skeleton

    step = progress or (lambda name: None)
    suffix = Path(output_path).suffix.lower()
    if suffix not in SKIN_SUFFIXES:
        raise InputError(output_path, f"cannot write skin weights as {suffix or '(no suffix)'!r}; use one of {', '.join(SKIN_SUFFIXES)}")
    step("load mesh")
    vertices, faces = load_mesh(mesh_path)
    skeleton, _ = read_skeleton(skeleton_path)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    margin = 0.1 * float(np.max(high - low))
    inside = np.all((skeleton.rest_positions >= low - margin) & (skeleton.rest_positions <= high + margin), axis=1)
    if not inside.any():
        raise InputError(skeleton_path, "no joint lies within the mesh's bounding box; the skeleton must be in the mesh's coordinates")
    step("skin weights")
    weights = bone_heat_weights(vertices, faces, skeleton, max_influences=max_influences)
    step("write")
    if suffix == ".txt":
        from animacy.io.rignet import write_rig_txt

        write_rig_txt(output_path, skeleton, weights)
    else:
        from animacy.io.gltf import write_glb
        from animacy.rig import Rig

        write_glb(output_path, Rig(vertices, faces, skeleton, weights), max_influences=max_influences)
    return weights
