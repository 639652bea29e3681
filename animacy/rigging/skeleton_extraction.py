"""Skeleton extraction: an animation skeleton embedded in an unrigged character mesh.

Two methods share the mesh clean-up, the paper's node-merging cost and the final tree:

``method="default"`` (volumetric curve skeleton)
    1. the mesh (all of its parts, open or closed) is turned into an occupancy grid of
       a fixed voxel budget: voxel centres with generalised winding number > 0.5 plus
       every voxel the surface passes through, so thin sheets (wings, ears, fins)
       survive; closed, cavities filled, and, for a mirror-symmetric character, made
       symmetric (:func:`symmetrize`). Surface voxels and closing also bridge narrow
       gaps between limbs of one mesh part (legs standing close, knee guards, arms
       along the body): a second grid reopens such through-gaps (:func:`through_gaps`),
       and its skeleton is taken where it has fewer loops or runs less outside the
       mesh than the first's;
    2. the grid is thinned to a one-voxel curve skeleton (Lee's 3-D thinning,
       :func:`skimage.morphology.skeletonize`); voxels become graph nodes, 26-neighbours
       edges; short cycles are cut by a minimum spanning tree, spurs shorter than the
       local thickness (measured out to the surface: chain plus tip radius) are
       pruned, and so are leaf branches much thinner than the body (antlers, tails,
       robe strands: appendages animators leave unrigged); chains are
       smoothed; on a mirror-symmetric skeleton, unpaired leaf branches that end on the
       mirror plane (tails, trunks, crests) are cut where they turn thin beyond
       ``midline_length`` from the body (:func:`truncate_midline_branches`): artists
       rig paired limbs to their ends but such appendages only near the body;
    3. every chain between tips and junctions (:func:`graph_chains`) gets a budget of
       interior joints from its length (``round(L / bone_length) − 1``, at most
       ``max_interior``: an arm or leg gets elbow/knee-level joints); a trunk chain
       (between two junctions: spine, neck) uses the shorter ``trunk_bone_length``, up
       to ``trunk_max_interior``, as animators space spine joints closer than limb
       joints; joints are placed by dynamic programming
       (:func:`place_chain_joints`: close to even spacing, pulled towards bends);
       bones shorter than ``min_bone_length`` (junction clusters) are folded, cheapest
       first by the paper's merge cost (:func:`merge_cost`), and end joints are pulled
       back about one limb radius from the tip;
    4. mesh parts (connected components) of at least ``part_size`` across that the
       skeleton does not reach into (:func:`lost_parts`: thin separate parts such as a
       low-poly spider's legs, which a grid sized for the whole character loses) get
       curve skeletons of their own, from a grid of ``part_voxels`` over each part, and
       every part is joined to the part it touches (:func:`join_parts`); other graph
       components are joined by their nearest nodes.

Meshes above ``max_faces`` are reduced first (:func:`reduce_mesh`: vertex clustering
for very large ones, then quadric decimation); joints that end up outside the volume
are pulled onto or just inside the surface (:func:`pull_inside`); joints come back in
the mesh's own coordinates.

``method="paper"`` (the ICIG 2015 paper, section 5)
    1. surface decomposition: seeds by farthest-point sampling, region growing by
       multi-source Dijkstra over the face-adjacency graph in a metric that is expensive
       across creases, repeated until every polygon has a label, then iterated
       conditional-mode sweeps of a discontinuity-preserving Potts energy (a local
       stand-in for α-expansion); each region's node sits inside the volume, at the mean
       of the midpoints of inward rays from its faces;
    2. graph: regions sharing a boundary are joined, and so are regions of different
       mesh parts whose vertices lie within ``contact_distance``;
    3. node merging with the paper's cost ``0.8·Cs + 0.2·Ca`` while an edge has both
       degrees > 1 and lies on a cycle;
    4. a tree (minimum spanning tree) rooted at the most central node.

Both return a single connected :class:`~animacy.skeleton.Skeleton` with at least two
joints, every joint inside or on the mesh's volume, in the mesh's own coordinates.
"""
from __future__ import annotations

import heapq
import inspect
import os
from typing import Callable

import numpy as np
import scipy.sparse as sp
import trimesh
from scipy import ndimage
from scipy.sparse.csgraph import breadth_first_order, connected_components, dijkstra, minimum_spanning_tree
from scipy.spatial import cKDTree

from animacy.errors import InputError
from animacy.io.mesh import distinct_corners
from animacy.skeleton import Skeleton

#: 26-neighbourhood offsets with positive lexicographic order (each voxel pair once).
_OFFSETS = np.array(
    [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) > (0, 0, 0)]
)


# ---------------------------------------------------------------------------- mesh prep
def clean_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Check a mesh, merge duplicate vertices and drop degenerate faces.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int (polygons must already be triangulated, as every loader does)

    Returns
    -------
    vertices : (V', 3) float, faces : (T', 3) int
    """
    from animacy.io.mesh import check_mesh

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    check_mesh(vertices, faces)
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    keep = mesh.nondegenerate_faces(height=1e-12 * max(mesh.scale, 1e-300))
    mesh.update_faces(keep)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise InputError("mesh", "has no non-degenerate faces")
    return np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)


def cluster_vertices(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: vertices in the same ``cell``-sized grid cube become one (their
    mean); faces that lose a corner are dropped. Linear-time coarse decimation for very
    large meshes (duplicate vertices merge on the way). Shapes as in :func:`clean_mesh`."""
    keys = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.ravel()
    merged = np.stack([np.bincount(cluster, weights=vertices[:, d]) for d in range(3)], axis=1) / counts[:, None]
    new_faces = cluster[faces]
    return merged, new_faces[distinct_corners(new_faces)]


def simplify_mesh(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation (fast-simplification) down to about ``max_faces`` triangles;
    meshes already that small are returned unchanged. Shapes as in :func:`clean_mesh`."""
    if len(faces) <= max_faces:
        return vertices, faces
    import fast_simplification

    reduction = 1.0 - max_faces / len(faces)
    v, f = fast_simplification.simplify(
        np.ascontiguousarray(vertices, dtype=np.float32), np.ascontiguousarray(faces, dtype=np.int32), reduction
    )
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def reduce_mesh(
    vertices: np.ndarray, faces: np.ndarray, max_faces: int, cluster: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """A clean mesh of at most about ``max_faces`` triangles: :func:`clean_mesh`, then
    :func:`simplify_mesh`. With ``cluster``, a mesh over four times that size is first
    coarsened by :func:`cluster_vertices` with cells sized (from a sample of its
    triangles' area) to leave about ``2·max_faces`` faces, so the cost stays
    near-linear at a million faces; clustering can leave non-manifold edges, harmless
    for a volumetric method but not for surface region growing.
    Shapes as in :func:`clean_mesh`."""
    from animacy.io.mesh import check_mesh

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    check_mesh(vertices, faces)
    if cluster and len(faces) > 4 * max_faces:
        sample = faces[np.random.default_rng(0).choice(len(faces), size=20_000, replace=False)]
        corner = vertices[sample]
        area = 0.5 * np.linalg.norm(np.cross(corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0]), axis=1)
        total_area = float(area.mean()) * len(faces)
        # A grid of cell c over area A leaves about A / c² vertices, 2A / c² faces.
        vertices, faces = cluster_vertices(vertices, faces, np.sqrt(total_area / max_faces))
    vertices, faces = clean_mesh(vertices, faces)
    return simplify_mesh(vertices, faces, max_faces)


def inside_volume(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of ``points`` ``(P, 3)`` w.r.t. the mesh, ``(P,)``;
    > 0.5 inside. Robust to holes, several parts and flipped orientation (absolute value)."""
    import igl

    return np.abs(
        igl.fast_winding_number(
            np.ascontiguousarray(vertices, dtype=np.float64),
            np.ascontiguousarray(faces, dtype=np.int64),
            np.ascontiguousarray(points, dtype=np.float64),
        )
    )


# ---------------------------------------------------------------------------- shared graph steps
def _line_quadric(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """4×4 quadric ``KᵀK`` whose form ``XᵀKᵀKX`` is the squared distance of the
    homogeneous point X from the line through ``p`` in direction ``q − p``
    (Au et al. 2008; ``K = [a× | −a×p]`` with ``a = (p−q)/‖p−q‖``)."""
    d = p - q
    n = np.linalg.norm(d)
    if n < 1e-15:
        return np.zeros((4, 4))
    a = d / n
    b = np.cross(a, p)
    k = np.array([[0.0, -a[2], a[1], -b[0]], [a[2], 0.0, -a[0], -b[1]], [-a[1], a[0], 0.0, -b[2]]])
    return k.T @ k


def merge_cost(
    positions: np.ndarray, quadrics: np.ndarray, neighbours: list[set[int]], i: int, j: int,
    shape_weight: float = 0.8, sampling_weight: float = 0.2,
) -> float:
    """The paper's cost of merging node ``i`` into node ``j`` (which keeps its position v̂ = v_j).

    ``C = shape_weight·Cs + sampling_weight·Ca`` with ``Cs = X̂ᵀ(Q_i + Q_j)X̂`` (``Q`` the
    accumulated line quadrics of each node's edges, X̂ = [v_j, 1]) and
    ``Ca = ‖v_i − v_j‖·Σ_k ‖v_i − v_k‖`` over the neighbours k of i.

    Parameters
    ----------
    positions : (N, 3) float
    quadrics : (N, 4, 4) float
    neighbours : list of N sets of int
    i, j : int
    """
    x = np.append(positions[j], 1.0)
    shape = float(x @ (quadrics[i] + quadrics[j]) @ x)
    vi = positions[i]
    spread = sum(float(np.linalg.norm(vi - positions[k])) for k in neighbours[i])
    sampling = float(np.linalg.norm(vi - positions[j])) * spread
    return shape_weight * shape + sampling_weight * sampling


def merge_nodes(
    positions: np.ndarray,
    edges: np.ndarray,
    can_merge: Callable[[list[set[int]], int, int], bool],
    shape_weight: float = 0.8,
    sampling_weight: float = 0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """Greedy node merging: repeatedly merge the cheapest edge (:func:`merge_cost`, both
    directions tried) that ``can_merge(neighbours, i, j)`` allows, until none is allowed.

    Parameters
    ----------
    positions : (N, 3) float
    edges : (E, 2) int
    can_merge : callable(neighbours, i, j) -> bool
        Whether node ``i`` may be merged into node ``j`` in the current graph.
    shape_weight, sampling_weight : float, default 0.8, 0.2
        The weights of :func:`merge_cost`.

    Returns
    -------
    kept : (N',) int, indices of the surviving nodes (merged nodes keep their position)
    edges : (E', 2) int, indices into ``kept``
    """
    n = len(positions)
    neighbours: list[set[int]] = [set() for _ in range(n)]
    for a, b in edges:
        if a != b:
            neighbours[a].add(int(b))
            neighbours[b].add(int(a))
    quadrics = np.zeros((n, 4, 4))
    for a in range(n):
        for b in neighbours[a]:
            quadrics[a] += _line_quadric(positions[a], positions[b])
    alive = np.ones(n, dtype=bool)
    version = np.zeros(n, dtype=np.int64)
    heap: list[tuple[float, int, int, int, int]] = []

    def push(a: int) -> None:
        for b in neighbours[a]:
            for s, t in ((a, b), (b, a)):
                c = merge_cost(positions, quadrics, neighbours, s, t, shape_weight, sampling_weight)
                heapq.heappush(heap, (c, s, t, version[s], version[t]))

    for a in range(n):
        push(a)
    while heap:
        c, s, t, vs, vt = heapq.heappop(heap)
        if not (alive[s] and alive[t]) or vs != version[s] or vt != version[t] or t not in neighbours[s]:
            continue
        if not can_merge(neighbours, s, t):
            continue
        # Merge s into t: t inherits s's edges and its quadric.
        for k in neighbours[s]:
            neighbours[k].discard(s)
            if k != t:
                neighbours[k].add(t)
                neighbours[t].add(k)
        neighbours[s] = set()
        alive[s] = False
        quadrics[t] += quadrics[s]
        touched = {t} | neighbours[t]
        for k in touched:
            version[k] += 1
        for k in touched:
            push(k)
    index = -np.ones(n, dtype=np.int64)
    index[alive] = np.arange(int(alive.sum()))
    out = {(min(index[a], index[b]), max(index[a], index[b])) for a in np.flatnonzero(alive) for b in neighbours[a]}
    return np.flatnonzero(alive), np.array(sorted(out), dtype=np.int64).reshape(-1, 2)


def _graph_matrix(count: int, edges: np.ndarray, weights: np.ndarray) -> sp.csr_matrix:
    g = sp.coo_matrix((weights, (edges[:, 0], edges[:, 1])), shape=(count, count))
    return (g + g.T).tocsr()


def connect_components(positions: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Edges ``(E', 2)``: ``edges`` plus the shortest node-to-node links that join the
    graph's connected components into one (Kruskal over components)."""
    n = len(positions)
    lengths = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1) if len(edges) else np.zeros(0)
    count, label = connected_components(_graph_matrix(n, edges, lengths + 1e-12), directed=False)
    extra = []
    while count > 1:
        main = label == np.argmax(np.bincount(label))
        tree = cKDTree(positions[main])
        dist, near = tree.query(positions[~main])
        best = int(np.argmin(dist))
        a = int(np.flatnonzero(~main)[best])
        b = int(np.flatnonzero(main)[near[best]])
        extra.append((a, b))
        label[label == label[a]] = label[b]
        count -= 1
    return np.concatenate([edges.reshape(-1, 2), np.array(extra, dtype=np.int64).reshape(-1, 2)])


def tree_skeleton(positions: np.ndarray, edges: np.ndarray) -> Skeleton:
    """A Skeleton from a connected graph: the Euclidean minimum spanning tree of its edges
    (cycles removed), rooted at the most central node (smallest eccentricity along
    the tree). Joints are named ``root``, ``joint_1``, … in breadth-first order.

    Parameters
    ----------
    positions : (N, 3) float, N ≥ 2
    edges : (E, 2) int, a connected graph
    """
    n = len(positions)
    lengths = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1) + 1e-9
    mst = minimum_spanning_tree(_graph_matrix(n, edges, lengths))
    mst = mst + mst.T
    root = int(np.argmin(dijkstra(mst, directed=False).max(axis=1)))
    order, predecessors = breadth_first_order(mst, root, directed=False, return_predecessors=True)
    new = np.empty(n, dtype=np.int64)
    new[order] = np.arange(n)
    parents = np.where(predecessors[order] >= 0, new[np.maximum(predecessors[order], 0)], -1)
    names = ["root"] + [f"joint_{k}" for k in range(1, n)]
    return Skeleton(names, parents, positions[order])


# ---------------------------------------------------------------------------- default method
def occupancy_grid(
    vertices: np.ndarray, faces: np.ndarray, voxels: int = 100_000, max_resolution: int = 160, closing: int = 1,
    gap_winding: float = 0.25,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray, float]:
    """Voxels inside or on the mesh, the same with narrow gaps reopened, and those inside.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
    voxels : int, default 100000
        About how many voxels fill the bounding box: the pitch is the same for every
        shape's volume, so flat or slender characters (whose legs stand close
        together) get as fine a grid as chunky ones, at the same cost.
    max_resolution : int, default 160
        Most voxels along the longest side (a cap for very flat or thin meshes).
    closing : int, default 1
        Iterations of morphological closing (joins double-sided sheets and slits);
        enclosed cavities are always filled.
    gap_winding : float, default 0.25
        Surface and closing voxels whose centre's winding number is below this, in a
        narrow through-gap between two stretches of one mesh part's interior
        (:func:`through_gaps`), are left out of ``opened``; 0: no ``opened`` grid.

    Returns
    -------
    occupied : (X, Y, Z) bool, padded by one empty voxel on every side
    opened : (X, Y, Z) bool, ``occupied`` with such gaps reopened; None when there are none
    interior : (X, Y, Z) bool, voxels whose centre is inside the mesh (winding number > 0.5)
    origin : (3,) float, centre of voxel (0, 0, 0)
    pitch : float, voxel edge length
    """
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    extent = np.maximum(high - low, 1e-9 * float(np.max(high - low)))
    pitch = max(float(np.prod(extent) / voxels) ** (1 / 3), float(np.max(extent)) / max_resolution)
    shape = np.ceil((high - low) / pitch).astype(int) + 3
    origin = (low + high) / 2 - pitch * (shape - 1) / 2
    axes = [origin[d] + pitch * np.arange(shape[d]) for d in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    winding = inside_volume(vertices, faces, centres).reshape(shape)
    interior = winding > 0.5
    # Surface voxels: sample each triangle densely enough that no voxel it crosses is skipped.
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    count = int(min(4.0 * mesh.area / pitch**2 + len(vertices), 4_000_000))
    samples, sample_faces = trimesh.sample.sample_surface(mesh, count, seed=0)
    samples = np.concatenate([samples, vertices])
    cells = tuple(np.clip(np.round((samples - origin) / pitch).astype(int), 0, shape - 1).T)
    surface = np.zeros(tuple(shape), dtype=bool)
    surface[cells] = True
    occupied = interior | surface
    # Inner shells (eyes, mouths, clothes layers) leave cavities whose walls would thin
    # to surfaces; closing and filling makes the volume solid.
    if closing:
        occupied = ndimage.binary_closing(occupied, structure=np.ones((3, 3, 3)), iterations=closing)
    opened = None
    if gap_winding:
        # Closing and surface voxels also bridge the narrow gap between two limbs of one
        # part (legs standing close, arms along the body), which thins to a slab or a
        # loop instead of two limbs; what joins separate parts (a robot's pieces, a
        # held prop) is kept.
        part_of_vertex = vertex_parts(faces, len(vertices))
        sample_part = np.concatenate([part_of_vertex[faces[sample_faces, 0]], part_of_vertex])
        lowest = np.full(tuple(shape), sample_part.max() + 1, dtype=np.int32)  # no surface voxel: no part
        highest = np.full(tuple(shape), -1, dtype=np.int32)
        np.minimum.at(lowest, cells, sample_part)
        np.maximum.at(highest, cells, sample_part)
        window = 2 * closing + 3
        one_part = ndimage.minimum_filter(lowest, window) == ndimage.maximum_filter(highest, window)
        gaps = through_gaps(occupied, interior, surface, closing) & (winding < gap_winding) & one_part
        if gaps.any():
            opened = ndimage.binary_fill_holes(occupied & ~gaps)
    return ndimage.binary_fill_holes(occupied), opened, interior, origin, pitch


def _shifted(grid: np.ndarray, axis: int, step: int) -> np.ndarray:
    """``out[v] = grid[v + step·e_axis]`` of a bool grid (False beyond it)."""
    out = np.zeros_like(grid)
    src, dst = [slice(None)] * grid.ndim, [slice(None)] * grid.ndim
    src[axis], dst[axis] = (slice(step, None), slice(None, -step)) if step > 0 else (slice(None, step), slice(-step, None))
    out[tuple(dst)] = grid[tuple(src)]
    return out


def _opens(occupied: np.ndarray, shell: np.ndarray, axis: int, sign: int) -> np.ndarray:
    """Whether the straight walk from each voxel along ``sign·e_axis``, through ``shell``
    voxels only, first meets an empty voxel (rather than a filled non-shell one)."""
    opens = np.ones_like(occupied)  # beyond the grid is empty
    order = range(occupied.shape[axis] - 1, -1, -1) if sign > 0 else range(occupied.shape[axis])
    ahead = None
    for k in order:
        index = [slice(None)] * occupied.ndim
        index[axis] = k
        here = tuple(index)
        if ahead is not None:
            opens[here] = ~occupied[ahead] | (shell[ahead] & opens[ahead])
        ahead = here
    return opens


def through_gaps(occupied: np.ndarray, interior: np.ndarray, surface: np.ndarray, closing: int) -> np.ndarray:
    """Shell voxels (filled, centre outside: surface or closing voxels) that fill a
    narrow through-gap of the volume.

    A surface voxel fills a narrow gap along a grid axis when interior voxels lie within
    ``closing + 2`` voxels on both sides along it (two facing sides' surface voxels and
    closing join across such a gap); a voxel that closing filled, when originally filled
    voxels lie within ``closing + 1`` on both sides. The gap goes through when, along
    another axis, the straight walks both ways through shell voxels end in empty
    space: the slot between two legs or between an arm and the body opens at the front
    and at the back, while a mouth, a dent or a groove ends in the body on one side
    (closing is meant to fill those).

    Parameters
    ----------
    occupied, interior, surface : (X, Y, Z) bool (after closing; centre inside; surface voxels)
    closing : int, iterations of closing that made ``occupied``

    Returns
    -------
    (X, Y, Z) bool
    """
    shell = occupied & ~interior
    closed = shell & ~surface
    opens = {(axis, sign): _opens(occupied, shell, axis, sign) for axis in range(3) for sign in (-1, 1)}
    gaps = np.zeros_like(shell)
    for axis in range(3):
        across = np.zeros_like(shell)
        for other in {0, 1, 2} - {axis}:
            across |= opens[other, -1] & opens[other, 1]
        for walls, reach, cells in ((interior, closing + 2, shell & surface), (occupied & ~closed, closing + 1, closed)):
            sides = []
            for sign in (-1, 1):
                near = np.zeros_like(walls)
                for k in range(1, reach + 1):
                    near |= _shifted(walls, axis, sign * k)
                sides.append(near)
            gaps |= cells & sides[0] & sides[1] & across
    return gaps


def voxel_curve_graph(skeleton_voxels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """26-neighbour graph of the set voxels of a ``(X, Y, Z)`` bool grid.

    Returns
    -------
    cells : (N, 3) int voxel indices, edges : (E, 2) int into ``cells``
    """
    cells = np.argwhere(skeleton_voxels)
    lookup = -np.ones(skeleton_voxels.shape, dtype=np.int64)
    lookup[tuple(cells.T)] = np.arange(len(cells))
    padded = np.pad(lookup, 1, constant_values=-1)
    edges = []
    for off in _OFFSETS:
        other = padded[tuple((cells + 1 + off).T)]
        ok = other >= 0
        edges.append(np.stack([np.flatnonzero(ok), other[ok]], axis=1))
    return cells, np.concatenate(edges)


def prune_spurs(
    positions: np.ndarray,
    edges: np.ndarray,
    radius: np.ndarray,
    factor: float = 1.5,
    min_length: float = 0.0,
    min_radius_fraction: float = 0.0,
) -> np.ndarray:
    """Remove terminal branches of a forest shorter than ``factor`` × the local radius at
    the junction they leave (thinning noise) or than ``min_length`` (fingers, toes, ear
    tips: too small to animate), or whose mean radius is below ``min_radius_fraction`` ×
    the largest radius of the forest (antlers, antennae, tails, strands of robes and
    hair: thin appendages that animators do not rig), repeating until none is left.

    A branch's length is measured to where its tip's inscribed ball meets the surface
    (chain length + tip radius): thinning stops a tip anywhere from zero to a few voxels
    short of the surface, depending on how the grid falls, so the bare chain length
    flips short legs between kept and pruned when the voxel budget moves by a few
    per cent.

    Parameters
    ----------
    positions : (N, 3) float
    edges : (E, 2) int, a forest
    radius : (N,) float, distance to the surface at each node
    factor : float, default 1.5
    min_length : float, default 0
    min_radius_fraction : float, default 0 (off)

    Returns
    -------
    keep : (N,) bool
    """
    n = len(positions)
    neighbours: list[set[int]] = [set() for _ in range(n)]
    for a, b in edges:
        neighbours[a].add(int(b))
        neighbours[b].add(int(a))
    keep = np.ones(n, dtype=bool)
    thickest = float(np.max(radius, initial=0.0))

    def branch(tip: int) -> tuple[list[int], float, int]:
        # Walk from a tip to the first node that is not a chain node.
        path, length, prev, cur = [tip], 0.0, -1, tip
        while True:
            ahead = neighbours[cur] - {prev}
            if not ahead:
                return path, length, cur
            nxt = next(iter(ahead))
            length += float(np.linalg.norm(positions[cur] - positions[nxt]))
            prev, cur = cur, nxt
            if len(neighbours[cur]) != 2:
                return path, length, cur
            path.append(cur)

    while True:
        tips = [k for k in range(n) if keep[k] and len(neighbours[k]) == 1]
        branches = [b for b in map(branch, tips) if len(neighbours[b[2]]) >= 3]
        doomed = [b for b in branches if b[1] + radius[b[0][0]] < max(factor * radius[b[2]], min_length)
                  or radius[b[0]].mean() < min_radius_fraction * thickest]
        if not doomed:
            return keep
        for path, _length, _end in doomed:
            for k in path:
                for m in neighbours[k]:
                    neighbours[m].discard(k)
                neighbours[k] = set()
                keep[k] = False


def smooth_chains(positions: np.ndarray, edges: np.ndarray, iterations: int = 3) -> np.ndarray:
    """Laplacian smoothing of the nodes with exactly two neighbours (tips and junctions
    stay put), ``p ← p/2 + (p_a + p_b)/4`` repeated ``iterations`` times, so that voxel
    staircases do not read as bends. Shapes: positions ``(N, 3)``, edges ``(E, 2)``."""
    n = len(positions)
    degree = np.bincount(edges.ravel(), minlength=n)
    chain = degree == 2
    adjacency = _graph_matrix(n, edges, np.ones(len(edges)))
    out = positions.copy()
    for _ in range(iterations):
        mean = (adjacency @ out) / np.maximum(degree, 1)[:, None]
        out[chain] = 0.5 * out[chain] + 0.5 * mean[chain]
    return out


def symmetrize(occupied: np.ndarray, min_overlap: float = 0.8, opening: int = 1) -> np.ndarray:
    """Make a grid mirror-symmetric about the best of its three mid-planes, if any.

    The grid is centred on the mesh's bounding box, so a left-right symmetric character
    flips onto itself along one axis. When the flipped grid's overlap (intersection over
    union) with the original reaches ``min_overlap``, the voxels both sides share are
    kept, plus the one-sided voxels that survive ``opening`` iterations of
    morphological opening (a raised arm, a prop), so that thinning sees paired limbs
    alike and one-sided skins (clothes, noise) do not grow branches.

    Parameters
    ----------
    occupied : (X, Y, Z) bool
    min_overlap : float, default 0.8
    opening : int, default 1

    Returns
    -------
    (X, Y, Z) bool
    """
    best, best_axis = 0.0, -1
    for axis in range(3):
        flipped = np.flip(occupied, axis)
        overlap = np.logical_and(occupied, flipped).sum() / max(np.logical_or(occupied, flipped).sum(), 1)
        if overlap > best:
            best, best_axis = overlap, axis
    if best < min_overlap:
        return occupied
    mirrored = np.flip(occupied, best_axis)
    # Keep what both sides share, plus asymmetric parts thick enough to survive an
    # opening (a posed arm, a prop), but not one-sided skins of noise.
    one_sided = ndimage.binary_opening(occupied & ~mirrored, structure=np.ones((3, 3, 3)), iterations=opening)
    return (occupied & mirrored) | one_sided


def graph_chains(edges: np.ndarray, count: int) -> tuple[list[list[int]], np.ndarray]:
    """The chains of a forest: node paths from a key node (a tip or a junction, degree
    ≠ 2) through nodes of degree 2 to the next key node, each edge in exactly one chain.

    Parameters
    ----------
    edges : (E, 2) int, a forest over ``count`` nodes
    count : int

    Returns
    -------
    chains : list of node-index lists (first and last are key nodes)
    degree : (count,) int
    """
    neighbours: list[list[int]] = [[] for _ in range(count)]
    for a, b in edges:
        neighbours[a].append(int(b))
        neighbours[b].append(int(a))
    degree = np.array([len(n) for n in neighbours], dtype=np.int64)
    seen: set[tuple[int, int]] = set()
    chains = []
    for start in np.flatnonzero((degree != 2) & (degree > 0)):
        for first in neighbours[start]:
            if (start, first) in seen:
                continue
            path = [int(start), first]
            seen.update({(int(start), first), (first, int(start))})
            while degree[path[-1]] == 2:
                a, b = neighbours[path[-1]]
                ahead = a if a != path[-2] else b
                seen.update({(path[-1], ahead), (ahead, path[-1])})
                path.append(ahead)
            chains.append(path)
    return chains, degree


def truncate_midline_branches(
    positions: np.ndarray,
    edges: np.ndarray,
    radius: np.ndarray,
    centre: np.ndarray,
    max_length: float,
    thin_fraction: float = 0.4,
    lateral: float = 3.0,
    max_asymmetry: float = 1.5,
) -> np.ndarray:
    """Nodes to keep after shortening the unpaired leaf branches of a mirror-symmetric
    skeleton (tails, trunks, crests, hats: branches that end on the mirror plane).

    Animators rig paired limbs to their ends but stop an unpaired appendage near the
    body: each such branch is cut at its first node farther than ``max_length`` along
    it from its junction whose radius is below ``thin_fraction`` × the largest radius,
    so a thick part (a fish's body, a head) is kept whole. Skeletons that are not
    mirror-symmetric about one of the three planes through ``centre`` (mean mirror
    distance above ``max_asymmetry``) are left alone.

    Parameters
    ----------
    positions : (N, 3) float, edges : (E, 2) int (a forest), radius : (N,) float
        Curve-skeleton nodes, all in the same length unit (voxels).
    centre : (3,) float, the point the mirror planes pass through
    max_length : float
    thin_fraction : float, default 0.4
    lateral : float, default 3
        A branch whose tip is within this distance of the mirror plane is unpaired.
    max_asymmetry : float, default 1.5

    Returns
    -------
    keep : (N,) bool
    """
    keep = np.ones(len(positions), dtype=bool)
    if len(positions) < 2:
        return keep
    tree = cKDTree(positions)
    asymmetry = []
    for axis in range(3):
        mirrored = positions.copy()
        mirrored[:, axis] = 2 * centre[axis] - mirrored[:, axis]
        asymmetry.append(float(tree.query(mirrored)[0].mean()))
    axis = int(np.argmin(asymmetry))
    if asymmetry[axis] > max_asymmetry:
        return keep
    chains, degree = graph_chains(edges, len(positions))
    thin = thin_fraction * float(radius.max())
    for chain in chains:
        if (degree[chain[0]] == 1) == (degree[chain[-1]] == 1):
            continue  # not a leaf branch (or an isolated chain)
        if degree[chain[0]] == 1:
            chain = chain[::-1]
        if abs(positions[chain[-1], axis] - centre[axis]) > lateral:
            continue  # a paired limb
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(positions[chain], axis=0), axis=1))]
        cut = np.flatnonzero((arc > max_length) & (radius[chain] < thin))
        if len(cut):
            keep[chain[cut[0]:]] = False
    return keep


def place_chain_joints(points: np.ndarray, count: int, spacing_weight: float = 3.0, candidates: int = 48) -> np.ndarray:
    """Where to put ``count`` joints inside a chain: the polyline of ``count + 1`` bones
    through chain nodes that best fits the chain.

    Dynamic programming over up to ``candidates`` nodes evenly spaced by arc length
    minimises, summed over the bones, the squared distances of the chain's nodes from
    their bone plus ``spacing_weight · (ℓ − L/(count+1))² / (count+1)`` (ℓ the bone's arc
    length, L the chain's; lengths in voxels): a straight chain gets evenly spaced
    joints; a bend (elbow, knee) pulls a joint towards it, all the way for a small
    ``spacing_weight``. The default keeps joints near even spacing, which matched the
    artists' rigs of the benchmark better than bend-seeking placement did.

    Parameters
    ----------
    points : (M, 3) float, the chain's nodes in order (ends included)
    count : int
    spacing_weight : float, default 3
    candidates : int, default 48

    Returns
    -------
    (K,) int, increasing indices into ``points`` strictly between the ends,
    K = min(count, available candidates)
    """
    last = len(points) - 1
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    cand = np.unique(np.r_[0, np.searchsorted(arc, np.linspace(0, arc[-1], candidates)).clip(0, last), last])
    count = min(int(count), len(cand) - 2)
    if count <= 0:
        return np.zeros(0, dtype=np.int64)
    ideal = arc[-1] / (count + 1)
    size = len(cand)
    cost = np.full((size, size), np.inf)
    for ia in range(size - 1):
        a, ends = cand[ia], cand[ia + 1:]
        q = points[a:] - points[a]  # (M', 3): nodes from a on
        bone = points[ends] - points[a]  # (B, 3)
        bone2 = np.maximum(np.einsum("ij,ij->i", bone, bone), 1e-30)
        proj = bone @ q.T  # (B, M')
        t = np.clip(proj / bone2[:, None], 0.0, 1.0)
        d2 = np.maximum(np.einsum("ij,ij->i", q, q)[None] - 2 * t * proj + t**2 * bone2[:, None], 0.0)
        covered = np.arange(len(q))[None] <= (ends - a)[:, None]
        spacing = spacing_weight * (arc[ends] - arc[a] - ideal) ** 2 / (count + 1)
        cost[ia, ia + 1:] = np.where(covered, d2, 0.0).sum(axis=1) + spacing
    # best[s, c]: cheapest s bones from the first candidate to candidate c.
    best = np.full(size, np.inf)
    best[0] = 0.0
    back = np.zeros((count + 2, size), dtype=np.int64)
    for s in range(1, count + 2):
        total = best[:, None] + cost
        back[s] = np.argmin(total, axis=0)
        best = total[back[s], np.arange(size)]
    chosen, c = [], size - 1
    for s in range(count + 1, 1, -1):
        c = back[s, c]
        chosen.append(c)
    return cand[np.array(chosen[::-1], dtype=np.int64)]


def pruned_curve_forest(
    occupied: np.ndarray,
    symmetry: float,
    min_part_fraction: float,
    spur_factor: float,
    min_branch_length: float,
    thin_branch: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The curve skeleton of an occupancy grid, as a pruned forest in voxel units:
    symmetrised (:func:`symmetrize`), small grid parts dropped, thinned, made a forest
    by a minimum spanning tree and pruned (:func:`prune_spurs`, ``min_branch_length``
    in voxels). Other parameters as in :func:`extract_skeleton`.

    Returns
    -------
    positions : (N, 3) float, edges : (E, 2) int, radius : (N,) float (distance to the surface)
    loops : int, edges the spanning tree cut that closed a cycle longer than twice ``min_branch_length``
    """
    from skimage.morphology import skeletonize

    if symmetry:
        occupied = symmetrize(occupied, symmetry)
    labels, _ = ndimage.label(occupied, structure=np.ones((3, 3, 3)))
    sizes = np.bincount(labels.ravel())[1:]
    occupied = occupied & np.isin(labels, 1 + np.flatnonzero(sizes >= min_part_fraction * sizes.max()))
    radius_grid = ndimage.distance_transform_edt(occupied)
    thin = skeletonize(occupied).astype(bool)
    cells, edges = voxel_curve_graph(thin)
    positions = cells.astype(np.float64)
    radius = radius_grid[tuple(cells.T)]
    lengths = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
    forest = minimum_spanning_tree(_graph_matrix(len(cells), edges, lengths)).tocoo()
    count = len(cells)
    kept = np.r_[forest.row * count + forest.col, forest.col * count + forest.row]
    cut = edges[~np.isin(edges[:, 0] * count + edges[:, 1], kept)]
    loops = 0
    if len(cut):
        sources = np.unique(cut[:, 0])
        around = dijkstra(forest, directed=False, indices=sources, limit=2 * min_branch_length)
        loops = int(np.sum(np.isinf(around[np.searchsorted(sources, cut[:, 0]), cut[:, 1]])))
    edges = np.stack([forest.row, forest.col], axis=1)
    keep = prune_spurs(positions, edges, radius, spur_factor, min_branch_length, thin_branch)
    # Single-voxel specks (parts that thin to a point) carry no bone.
    keep &= np.bincount(edges.ravel(), minlength=len(keep)) > 0
    index = -np.ones(len(keep), dtype=np.int64)
    index[keep] = np.arange(int(keep.sum()))
    edges = index[edges]
    return positions[keep], edges[(edges >= 0).all(axis=1)], radius[keep], loops


def curve_skeleton_graph(
    vertices: np.ndarray,
    faces: np.ndarray,
    voxels: int = 100_000,
    max_resolution: int = 160,
    closing: int = 1,
    symmetry: float = 0.8,
    spur_factor: float = 1.5,
    min_branch_length: float = 0.12,
    smoothing: int = 8,
    min_part_fraction: float = 0.01,
    thin_branch: float = 0.24,
    midline_length: float = 0.25,
    midline_thin: float = 0.4,
    gap_winding: float = 0.25,
    gap_outside: int = 3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """The pruned, smoothed curve skeleton of the volume (steps 1–2 of the default
    method), in voxel units. Parameters as in :func:`extract_skeleton`.

    Everything after voxelisation runs in voxel units on integer-derived positions, so
    the result does not depend on the mesh's scale or placement (no float tie-breaks).

    Returns
    -------
    positions : (N, 3) float, voxel units
    edges : (E, 2) int, a forest
    radius : (N,) float, distance to the surface in voxels
    origin : (3,) float, pitch : float (mesh position = origin + pitch·position)
    """
    occupied, opened, inside, origin, pitch = occupancy_grid(vertices, faces, voxels, max_resolution, closing, gap_winding)
    prune = (symmetry, min_part_fraction, spur_factor, min_branch_length / pitch, thin_branch)
    positions, edges, radius, loops = pruned_curve_forest(occupied, *prune)
    if opened is not None:
        # The reopened grid's skeleton wins where it mends what bridged gaps break: a
        # loop through two limbs, or a skeleton that runs through the bridged gap,
        # outside the mesh (two legs bridged into one slab fork at the knees).
        # Reopening can also cut tunnels through thin walls (fingers, a mouth's
        # corners) and add loops; where it mends neither, the closed grid's skeleton
        # stands (the defaults were tuned on it).
        candidate = pruned_curve_forest(opened, *prune)
        outside = [int(np.sum(~inside[tuple(np.round(p).astype(int).T)])) for p in (positions, candidate[0])]
        if candidate[3] < loops or (candidate[3] == loops and outside[1] <= outside[0] - gap_outside):
            positions, edges, radius, loops = candidate
    positions = smooth_chains(positions, edges, smoothing)
    if midline_length:
        # The grid is centred on the mesh's bounding box, so mirror planes pass its centre.
        centre = (np.array(occupied.shape) - 1) / 2
        keep = truncate_midline_branches(positions, edges, radius, centre, midline_length / pitch, midline_thin)
        index = -np.ones(len(keep), dtype=np.int64)
        index[keep] = np.arange(int(keep.sum()))
        edges = index[edges]
        positions, radius, edges = positions[keep], radius[keep], edges[(edges >= 0).all(axis=1)]
    return positions, edges, radius, origin, pitch


def simplify_curve_skeleton(
    positions: np.ndarray,
    edges: np.ndarray,
    radius: np.ndarray,
    pitch: float,
    bone_length: float = 0.08,
    max_interior: int = 3,
    trunk_bone_length: float = 0.06,
    trunk_max_interior: int = 4,
    spacing_weight: float = 3.0,
    min_bone_length: float = 0.04,
    tip_retraction: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Joints and bones from a curve skeleton (step 3 of the default method), in voxel
    units; arrays as :func:`curve_skeleton_graph` returns them, ``pitch`` the voxel
    size and the length parameters (as in :func:`extract_skeleton`) in units of the
    bounding box's longest side.

    Every chain between two key nodes (tips, junctions) gets a budget of
    ``round(L / bone_length) − 1`` interior joints (L its length), at most
    ``max_interior`` (``trunk_bone_length`` and ``trunk_max_interior`` for a chain
    between two junctions), placed by :func:`place_chain_joints`; then bones shorter than
    ``min_bone_length`` (junction clusters) are folded, cheapest first by the paper's
    merge cost, and end joints are pulled back about one limb radius from the tip.

    Returns
    -------
    positions : (J, 3) float, voxel units; edges : (B, 2) int
    """
    chains, degree = graph_chains(edges, len(positions))
    joints = set(np.flatnonzero((degree != 2) & (degree > 0)).tolist())
    bones = []
    for chain in chains:
        points = positions[chain]
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) * pitch
        # Artists space spine and neck joints (chains between two junctions) closer than
        # limb joints: the benchmark's trunk chains matched a shorter bone better.
        trunk = degree[chain[0]] >= 3 and degree[chain[-1]] >= 3
        step, cap = (trunk_bone_length, trunk_max_interior) if trunk else (bone_length, max_interior)
        count = int(np.clip(round(length / step) - 1, 0, cap))
        nodes = [chain[0]] + [chain[k] for k in place_chain_joints(points, count, spacing_weight)] + [chain[-1]]
        joints.update(nodes)
        bones += list(zip(nodes, nodes[1:]))
    kept = np.array(sorted(joints), dtype=np.int64)
    index = -np.ones(len(positions), dtype=np.int64)
    index[kept] = np.arange(len(kept))
    edges = index[np.array(bones, dtype=np.int64).reshape(-1, 2)]
    positions, radius = positions[kept], radius[kept]
    min_bone = min_bone_length / pitch

    def short_bone(neighbours: list[set[int]], i: int, j: int) -> bool:
        # Junction clusters and stubs: fold the less connected end into the other.
        return len(neighbours[i]) <= len(neighbours[j]) and np.linalg.norm(positions[i] - positions[j]) < min_bone

    kept, edges = merge_nodes(positions, edges, short_bone)
    positions, radius = positions[kept].copy(), radius[kept]
    # Thinning runs each branch out to the surface; animators' end joints sit about one
    # limb radius back from the tip.
    degree = np.bincount(edges.ravel(), minlength=len(positions))
    for a, b in edges:
        for tip, base in ((a, b), (b, a)):
            if degree[tip] == 1 and degree[base] > 0:
                bone = positions[base] - positions[tip]
                length = float(np.linalg.norm(bone))
                if length > 0:
                    positions[tip] += bone / length * min(tip_retraction * radius[base], 0.5 * length)
    return positions, edges


def _stage_parameters(stage, inputs: set[str]) -> set[str]:
    """Names of a stage function's tuning parameters (its arguments other than ``inputs``)."""
    return set(inspect.signature(stage).parameters) - inputs


_GRAPH_INPUTS = {"vertices", "faces"}
_SIMPLIFY_INPUTS = {"positions", "edges", "radius", "pitch"}


def _default_skeleton(vertices: np.ndarray, faces: np.ndarray, part_size: float = 0.3, part_voxels: int = 20_000,
                      **params) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and edges of the volumetric method, in unit-box coordinates:
    :func:`curve_skeleton_graph`, then :func:`simplify_curve_skeleton`, then the skeletons
    of the mesh parts the grid lost (:func:`lost_parts`), each from a grid of its own
    (``part_voxels``, no symmetry, no midline cut). ``params`` go to whichever of the
    two stages takes them (their signatures hold the defaults)."""
    positions, edges = _volume_skeleton(vertices, faces, **params)
    lost = lost_parts(vertices, faces, positions, part_size)
    if not lost:
        return positions, edges
    main = np.ones(len(vertices), dtype=bool)
    pieces = []
    for used, part_faces in lost:
        main[used] = False
        part = {**params, "voxels": part_voxels, "symmetry": 0, "midline_length": 0}
        joints, bones = _volume_skeleton(vertices[used], part_faces, **part)
        if len(joints) < 2:
            joints, bones = _principal_bone(vertices[used], part_faces)
        pieces.append((joints, bones, vertices[used]))
    return join_parts([(positions, edges, vertices[main])] + pieces)


def join_parts(pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """One skeleton from the skeletons of separate mesh parts, each joined to the part it
    touches: a minimum spanning tree over the parts by the gap between their surfaces,
    each tree edge a bone between the two parts' joints nearest to where they meet (a
    spider's leg joins its body, not the neighbouring leg its hip lies next to).

    Parameters
    ----------
    pieces : list of (joints (J_k, 3), bones (B_k, 2), surface points (V_k, 3))

    Returns
    -------
    positions : (ΣJ_k, 3) float, edges : (ΣB_k + len(pieces) − 1, 2) int
    """
    trees = [cKDTree(points) for _, _, points in pieces]
    count = len(pieces)
    gap = np.zeros((count, count))
    for a in range(count):
        for b in range(a + 1, count):
            gap[a, b] = gap[b, a] = trees[a].query(pieces[b][2])[0].min() + 1e-12
    mst = minimum_spanning_tree(gap).tocoo()
    offsets = np.cumsum([0] + [len(j) for j, _, _ in pieces])
    edges = [bones.reshape(-1, 2) + offsets[k] for k, (_, bones, _) in enumerate(pieces)]
    for a, b in zip(mst.row, mst.col):
        dist, near = trees[a].query(pieces[b][2])
        contact = pieces[b][2][int(np.argmin(dist))]
        ends = [offsets[k] + int(cKDTree(pieces[k][0]).query(contact)[1]) for k in (a, b)]
        edges.append(np.array([ends], dtype=np.int64))
    return np.concatenate([j for j, _, _ in pieces]), np.concatenate(edges)


def _volume_skeleton(vertices: np.ndarray, faces: np.ndarray, **params) -> tuple[np.ndarray, np.ndarray]:
    graph_params = _stage_parameters(curve_skeleton_graph, _GRAPH_INPUTS)
    positions, edges, radius, origin, pitch = curve_skeleton_graph(
        vertices, faces, **{k: v for k, v in params.items() if k in graph_params})
    positions, edges = simplify_curve_skeleton(
        positions, edges, radius, pitch, **{k: v for k, v in params.items() if k not in graph_params})
    return origin + pitch * positions, edges


def vertex_parts(faces: np.ndarray, count: int) -> np.ndarray:
    """Connected part ``(V,)`` of every one of the ``count`` vertices (faces sharing a
    vertex are connected; an unused vertex is a part of its own)."""
    corners = np.asarray(faces, dtype=np.int64)
    rows = np.repeat(corners[:, 0], 2)
    cols = corners[:, 1:].ravel()
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(count, count))
    return connected_components(graph, directed=False)[1]


def mesh_parts(faces: np.ndarray, count: int) -> np.ndarray:
    """Connected part ``(T,)`` of every face (faces sharing a vertex are connected);
    ``count`` is the number of vertices."""
    return vertex_parts(faces, count)[np.asarray(faces, dtype=np.int64)[:, 0]]


def lost_parts(
    vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray, min_size: float = 0.3
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each mesh part that a skeleton does not reach into, as ``(vertex indices (V_k,),
    faces (T_k, 3) into them)``: parts (:func:`mesh_parts`) at least ``min_size`` across
    (unit-box coordinates) whose farthest vertex lies more than half their size from every
    joint. A voxel grid sized for the whole character loses thin separate parts (a
    low-poly spider's legs); the paper's decomposition treats each part on its own.

    Parameters
    ----------
    vertices : (V, 3) float, faces : (T, 3) int, joints : (J, 3) float
    min_size : float, default 0.3
        Bounding-box diagonal of a part. The RigNet characters' separate accessories that
        the grid drops (≤ 0.2 across: wing feathers, buckles) are ones their artists
        left unrigged; the spider's legs are 0.5–0.6.
    """
    labels = mesh_parts(faces, len(vertices))
    tree = cKDTree(joints.reshape(-1, 3)) if len(joints) else None
    lost = []
    for label in np.unique(labels):
        part = faces[labels == label]
        points = vertices[np.unique(part)]
        size = float(np.linalg.norm(np.ptp(points, axis=0)))
        if size < min_size or len(part) < 4:
            continue
        if tree is None or tree.query(points)[0].max() > 0.5 * size:
            used, local = np.unique(part, return_inverse=True)
            lost.append((used, local.reshape(-1, 3)))
    return lost


# ---------------------------------------------------------------------------- paper method
def decompose_surface(
    vertices: np.ndarray,
    faces: np.ndarray,
    n_regions: int = 40,
    crease_weight: float = 4.0,
    smoothness: float = 1.0,
    sweeps: int = 3,
) -> np.ndarray:
    """Split the surface into regions by connectivity and geometric distribution.

    Seeds are farthest-point samples of the face centroids; every face takes the label
    of the nearest seed in the face-adjacency graph whose edge length is
    ``‖c_a − c_b‖·(1 + crease_weight·(1 − cos θ_ab))`` (θ the dihedral angle), so
    regions stop at creases. Faces no seed reaches (another mesh part) get a new seed,
    until every face is labelled. ``sweeps`` passes of iterated conditional modes then
    lower the energy ``Σ_f ‖c_f − μ_l‖²/s² + smoothness·Σ_(a,b) w_ab·[l_a ≠ l_b]``
    with ``w_ab = exp(−(1 − cos θ_ab)·crease_weight)`` (cheap to cut along creases).

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
    n_regions : int, default 40
    crease_weight, smoothness : float
    sweeps : int, default 3

    Returns
    -------
    labels : (T,) int in ``[0, L)``
    """
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    centroids = mesh.triangles_center
    normals = mesh.face_normals
    pairs = mesh.face_adjacency
    cos = np.clip(np.abs(np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]])), 0, 1)
    step = np.linalg.norm(centroids[pairs[:, 0]] - centroids[pairs[:, 1]], axis=1)
    t = len(faces)
    graph = _graph_matrix(t, pairs, step * (1 + crease_weight * (1 - cos)) + 1e-12)
    scale = float(np.max(mesh.extents))
    # Farthest-point seeds in space, then region growing until everything is labelled.
    seeds = [0]
    dist = np.linalg.norm(centroids - centroids[0], axis=1)
    for _ in range(min(n_regions, t) - 1):
        seeds.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(centroids - centroids[seeds[-1]], axis=1))
    while True:
        d, _, source = dijkstra(graph, directed=False, indices=seeds, min_only=True, return_predecessors=True)
        unreached = ~np.isfinite(d)
        if not unreached.any():
            break
        seeds.append(int(np.flatnonzero(unreached)[0]))
    seed_label = {s: k for k, s in enumerate(seeds)}
    labels = np.array([seed_label[s] for s in source], dtype=np.int64)
    weights = np.exp(-(1 - cos) * crease_weight)
    w_matrix = _graph_matrix(t, pairs, weights)
    total = np.asarray(w_matrix.sum(axis=1)).ravel()
    for _ in range(sweeps):
        count = labels.max() + 1
        onehot = sp.csr_matrix((np.ones(t), (np.arange(t), labels)), shape=(t, count))
        area = mesh.area_faces
        mu = (onehot.T @ (centroids * area[:, None])) / np.maximum(onehot.T @ area, 1e-30)[:, None]
        agree = (w_matrix @ onehot).tocoo()  # weight of neighbours carrying each label
        cand_f, cand_l, cand_w = agree.row, agree.col, agree.data
        energy = np.sum((centroids[cand_f] - mu[cand_l]) ** 2, axis=1) / scale**2 + smoothness * (total[cand_f] - cand_w)
        same = np.asarray((w_matrix @ onehot)[np.arange(t), labels]).ravel()
        own = np.sum((centroids - mu[labels]) ** 2, axis=1) / scale**2 + smoothness * (total - same)
        best = np.full(t, np.inf)
        np.minimum.at(best, cand_f, energy)
        improve = np.flatnonzero(best < own - 1e-12)
        if len(improve) == 0:
            break
        order = np.lexsort((energy, cand_f))
        first = order[np.r_[True, cand_f[order][1:] != cand_f[order][:-1]]]
        choice = dict(zip(cand_f[first], cand_l[first]))
        labels[improve] = [choice[f] for f in improve]
        _, labels = np.unique(labels, return_inverse=True)
    return labels


def region_graph(
    vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, contact_distance: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Graph nodes inside the volume at each region's centre, and edges between regions.

    A node is the area-weighted mean of the midpoints of rays cast inward (against the
    face normal, then along it if that misses) from its region's faces; if that mean lies
    outside the volume, the midpoint nearest to it is used. Regions sharing a mesh edge
    are joined, and so are regions of different mesh parts with vertices within
    ``contact_distance`` × the bounding box's longest side.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
    labels : (T,) int in [0, L)
    contact_distance : float, default 0.01

    Returns
    -------
    positions : (L, 3) float, edges : (E, 2) int
    """
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    centroids, normals, area = mesh.triangles_center, mesh.face_normals, mesh.area_faces
    eps = 1e-6 * float(np.max(mesh.extents))
    mid = centroids.copy()
    for sign in (-1.0, 1.0):
        todo = np.flatnonzero(np.all(mid == centroids, axis=1))
        if len(todo) == 0:
            break
        dirs = sign * normals[todo]
        loc, ray, _ = mesh.ray.intersects_location(centroids[todo] + eps * dirs, dirs, multiple_hits=False)
        mid[todo[ray]] = 0.5 * (centroids[todo[ray]] + loc)
    count = labels.max() + 1
    wsum = np.bincount(labels, weights=area, minlength=count) + 1e-30
    positions = np.stack([np.bincount(labels, weights=area * mid[:, d], minlength=count) for d in range(3)], 1) / wsum[:, None]
    outside = inside_volume(vertices, faces, positions) < 0.5
    for region in np.flatnonzero(outside):
        own = np.flatnonzero(labels == region)
        positions[region] = mid[own[np.argmin(np.linalg.norm(mid[own] - positions[region], axis=1))]]
    pairs = mesh.face_adjacency
    edges = labels[pairs]
    _, part_of_face = connected_components(_graph_matrix(len(faces), pairs, np.ones(len(pairs))), directed=False)
    vertex_label = np.zeros(len(vertices), dtype=np.int64)
    vertex_part = np.zeros(len(vertices), dtype=np.int64)
    vertex_label[faces.ravel()] = np.repeat(labels, 3)
    vertex_part[faces.ravel()] = np.repeat(part_of_face, 3)
    close = cKDTree(vertices).query_pairs(contact_distance * float(np.max(mesh.extents)), output_type="ndarray")
    close = close[vertex_part[close[:, 0]] != vertex_part[close[:, 1]]]
    edges = np.concatenate([edges, vertex_label[close]])
    edges = np.unique(np.sort(edges[edges[:, 0] != edges[:, 1]], axis=1), axis=0)
    return positions, edges


def _paper_skeleton(
    vertices: np.ndarray, faces: np.ndarray, n_regions: int = 40, contact_distance: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    labels = decompose_surface(vertices, faces, n_regions=n_regions)
    positions, edges = region_graph(vertices, faces, labels, contact_distance)
    edges = connect_components(positions, edges)

    def on_cycle(neighbours: list[set[int]], i: int, j: int) -> bool:
        # The paper's criteria: both degrees > 1 and another path joins i and j.
        if len(neighbours[i]) < 2 or len(neighbours[j]) < 2:
            return False
        seen, frontier = {i}, [k for k in neighbours[i] if k != j]
        seen.update(frontier)
        while frontier:
            if j in frontier:
                return True
            frontier = [m for k in frontier for m in neighbours[k] if m not in seen and not seen.add(m)]
        return False

    kept, edges = merge_nodes(positions, edges, on_cycle)
    return positions[kept], edges


# ---------------------------------------------------------------------------- public API
def extract_skeleton(
    vertices: np.ndarray,
    faces: np.ndarray,
    method: str = "default",
    max_faces: int = 20000,
    **params,
) -> Skeleton:
    """Extract an animation skeleton embedded in a mesh.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int, triangles (any number of parts, holes, duplicates allowed)
    method : {"default", "paper"}
        ``"default"``: volumetric curve skeleton with per-chain joint budgets;
        ``"paper"``: the paper's surface decomposition and node merging (module docstring).
    max_faces : int, default 20000
        Larger meshes are reduced to about this many faces first (:func:`reduce_mesh`;
        vertex clustering is used only by the default method); joints come back in the
        original coordinates.
    **params
        Method parameters (lengths in units of the bounding box's longest side).
        Default: ``voxels`` (100000 in the bounding box), ``max_resolution`` (160),
        ``closing`` (1), ``symmetry`` (0.8 minimum mirror overlap; 0 turns it off),
        ``spur_factor`` (1.5 × local radius), ``min_branch_length`` (0.12),
        ``thin_branch`` (0.24: leaf branches thinner on average than this fraction of
        the thickest part's radius are pruned; 0 turns it off), ``smoothing``
        (8 iterations), ``midline_length`` (0.25; 0 keeps unpaired branches whole),
        ``midline_thin`` (0.4 of the thickest radius), ``bone_length`` (0.08),
        ``max_interior`` (3 joints a chain), ``trunk_bone_length`` (0.06) and
        ``trunk_max_interior`` (4) for chains between two junctions, ``spacing_weight`` (3),
        ``min_bone_length`` (0.04), ``tip_retraction`` (1.0 × limb radius),
        ``min_part_fraction`` (0.01 of the largest part's voxels), ``gap_winding``
        (0.25: shell voxels whose centre's winding number is below this may be
        reopened as a narrow gap; 0 keeps every bridge), ``gap_outside`` (3: the
        reopened grid's skeleton is taken when, with no more loops, it has at least
        this many fewer voxels outside the mesh), ``part_size`` (0.3:
        lost mesh parts at least this across get skeletons of their own) and
        ``part_voxels`` (20000, each such part's grid).
        Paper: ``n_regions`` (40), ``contact_distance`` (0.01). The defaults were tuned
        on the 12 RigNet test characters of ``bench/rig_accuracy.py``; ``bone_length``
        and ``midline_length`` on the mean over voxel budgets 90000–110000, as single
        budgets scatter by ±0.07 IoU per model.

    Returns
    -------
    Skeleton, a single tree with ≥ 2 joints, in the mesh's coordinates.
    """
    _check_method(method)
    unit, faces, size, centre = unit_box(vertices, faces, max_faces, cluster=method == "default")
    if method == "default":
        build = _default_skeleton
        accepted = (_stage_parameters(curve_skeleton_graph, _GRAPH_INPUTS)
                    | _stage_parameters(_default_skeleton, _GRAPH_INPUTS | {"params"})
                    | _stage_parameters(simplify_curve_skeleton, _SIMPLIFY_INPUTS))
    else:
        build = _paper_skeleton
        accepted = _stage_parameters(_paper_skeleton, _GRAPH_INPUTS)
    unknown = sorted(set(params) - accepted)
    if unknown:
        raise InputError("params", f"{method} method has no parameter {', '.join(unknown)}; it takes {', '.join(sorted(accepted))}")
    positions, edges = build(unit, faces, **params)
    return embed_skeleton(unit, faces, positions, edges, size, centre)


def unit_box(
    vertices: np.ndarray, faces: np.ndarray, max_faces: int = 20000, cluster: bool = True
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """The mesh every skeleton method works on (the first stage of
    :func:`extract_skeleton`): reduced to at most ``max_faces`` faces by
    :func:`reduce_mesh`, then centred on its bounding box and scaled so that the box's
    longest side is 1.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
    max_faces : int, default 20000
    cluster : bool, default True (vertex clustering first; the default method's choice)

    Returns
    -------
    unit : (V', 3) float, faces : (T', 3) int
    size : float, the bounding box's longest side; centre : (3,) float, its centre
    (mesh position = unit · size + centre)

    Raises
    ------
    InputError
        When the mesh has zero extent or is flat (encloses no volume).
    """
    vertices, faces = reduce_mesh(vertices, faces, max_faces, cluster=cluster)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    size = float(np.max(high - low))
    if size <= 0:
        raise InputError("mesh", "has zero extent")
    # A flat surface (one triangle, a plane) encloses no volume to put a skeleton in.
    spread = np.linalg.svd(vertices - vertices.mean(axis=0), compute_uv=False)
    if spread[-1] <= 1e-6 * spread[0]:
        raise InputError("mesh", "is flat (all vertices lie in one plane); a skeleton needs a mesh that encloses a volume")
    centre = (low + high) / 2
    return (vertices - centre) / size, faces, size, centre


def embed_skeleton(
    unit: np.ndarray, faces: np.ndarray, positions: np.ndarray, edges: np.ndarray, size: float, centre: np.ndarray
) -> Skeleton:
    """The last stage of :func:`extract_skeleton`: a method's joints made into a single
    tree inside the mesh, in the mesh's coordinates.

    Fewer than two joints fall back to two along the principal axis; every joint is
    pulled inside the volume (:func:`pull_inside`), separate pieces are joined
    (:func:`connect_components`) and the tree is rooted (:func:`tree_skeleton`).

    Parameters
    ----------
    unit : (V, 3) float, faces : (T, 3) int, size : float, centre : (3,) float
        As :func:`unit_box` returns them.
    positions : (J, 3) float, joints in unit-box coordinates
    edges : (B, 2) int, bones

    Returns
    -------
    Skeleton with ≥ 2 joints
    """
    if len(positions) < 2:
        positions, edges = _principal_bone(unit, faces)
    positions = pull_inside(unit, faces, positions)
    edges = connect_components(positions, edges)
    return tree_skeleton(positions * size + centre, edges)


def pull_inside(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, depth: float = 0.005) -> np.ndarray:
    """Move points that lie outside the volume (winding number < 0.5: closing bridged a
    gap, smoothing cut a corner) to the nearest surface point, then ``depth`` further
    on, inside, when that is inside. Points already inside are unchanged.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (T, 3) int
    points : (P, 3) float
    depth : float, default 0.005 (mesh units)

    Returns
    -------
    (P, 3) float
    """
    points = np.array(points, dtype=np.float64)
    outside = np.flatnonzero(inside_volume(vertices, faces, points) < 0.5)
    if len(outside) == 0:
        return points
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    surface, distance, _ = trimesh.proximity.closest_point(mesh, points[outside])
    direction = (surface - points[outside]) / np.maximum(distance, 1e-30)[:, None]
    deeper = surface + depth * direction
    inside = inside_volume(vertices, faces, deeper) > 0.5
    points[outside] = np.where(inside[:, None], deeper, surface)
    return points


def _check_method(method: str) -> None:
    if method not in ("default", "paper"):
        raise InputError("method", f"unknown skeleton method {method!r}; use 'default' or 'paper'")


def _principal_bone(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fallback for blobs with no curve skeleton: two joints along the principal axis,
    each moved to the nearest point inside the volume. Shapes as :func:`_default_skeleton`."""
    centre = vertices.mean(axis=0)
    axis = np.linalg.svd(vertices - centre, full_matrices=False)[2][0]
    proj = (vertices - centre) @ axis
    ends = centre + np.outer([0.5 * proj.min(), 0.5 * proj.max()], axis)
    inside = inside_volume(vertices, faces, ends) > 0.5
    near = vertices[cKDTree(vertices).query(ends)[1]]
    ends = np.where(inside[:, None], ends, near)
    return ends, np.array([[0, 1]])


def extract_skeleton_from_mesh(mesh: "trimesh.Trimesh | str | os.PathLike", method: str = "default", **params) -> Skeleton:
    """:func:`extract_skeleton` for a trimesh mesh or a mesh file path
    (read by :func:`animacy.io.mesh.load_mesh`)."""
    if isinstance(mesh, trimesh.Trimesh):
        vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    else:
        from animacy.io.mesh import load_mesh

        vertices, faces = load_mesh(mesh)
    return extract_skeleton(vertices, faces, method=method, **params)


#: Output suffixes of :func:`rig_mesh_file`: RigNet text with skin lines, a skinned
#: binary glTF, or a skeleton alone.
RIG_SUFFIXES = (".txt", ".glb", ".json", ".tgf")


def rig_mesh_file(
    mesh_path: str | os.PathLike,
    output_path: str | os.PathLike,
    method: str = "default",
    progress: Callable[[str], None] | None = None,
    names: str | None = None,
    **params,
) -> Skeleton:
    """Extract a skeleton from a mesh file and write it (``animacy rig``).

    ``.txt`` (RigNet: joints, hierarchy and bone-heat ``skin`` lines) and ``.glb`` (the
    mesh bound to the skeleton) include skin weights from
    :func:`animacy.rigging.skinning.bone_heat_weights`; ``.json`` and ``.tgf`` hold the
    skeleton only. Every file is written atomically.

    Parameters
    ----------
    mesh_path : path of an obj, ply, stl, off, glb or gltf mesh
    output_path : path ending in one of :data:`RIG_SUFFIXES`
    method : {"default", "paper"}
    progress : callable(str), optional
        Called with the name of each step as it starts.
    names : {"mixamo", "unreal", "unity", "vrm"}, optional
        Write a humanoid skeleton under that tool's bone names, the bones it lacks added
        at rest (:func:`animacy.retarget.naming.character_naming`).
    **params : passed to :func:`extract_skeleton`

    Returns
    -------
    The extracted Skeleton (as written).
    """
    from animacy.io.bone_names import ExportOptions
    from animacy.io.mesh import load_mesh

    ExportOptions.parse(names, None)  # an unknown --names before any work

    suffix = os.path.splitext(os.fspath(output_path))[1].lower()
    if suffix not in RIG_SUFFIXES:
        raise InputError(output_path, f"cannot write a rig as {suffix or '(no suffix)'!r}; use one of {', '.join(RIG_SUFFIXES)}")
    _check_method(method)
    step = progress or (lambda _name: None)
    step("loading mesh")
    vertices, faces = load_mesh(mesh_path)
    step("extracting skeleton")
    try:
        skeleton = extract_skeleton(vertices, faces, method=method, **params)
    except InputError as err:
        if err.source != "mesh":
            raise
        raise InputError(mesh_path, err.problem) from None  # name the user's file
    naming = None
    if names is not None:
        from animacy.retarget.chains import detect_chains
        from animacy.retarget.naming import character_naming

        naming = character_naming(skeleton, detect_chains(skeleton, vertices, faces=faces), names)
    if suffix in (".json", ".tgf"):
        from animacy.io.skeleton_files import write_skeleton

        step("writing")
        skeleton = skeleton if naming is None else naming.skeleton(skeleton)
        write_skeleton(output_path, skeleton)
        return skeleton
    from animacy.rigging.skinning import bone_heat_weights

    step("skin weights")
    weights = bone_heat_weights(vertices, faces, skeleton)
    if naming is not None:  # the added bones carry no weight
        skeleton, weights = naming.skeleton(skeleton), naming.weights(weights)
    step("writing")
    if suffix == ".txt":
        from animacy.io.rignet import write_rig_txt

        write_rig_txt(output_path, skeleton, weights)
    else:
        from animacy.io.gltf import write_glb
        from animacy.rig import Rig

        write_glb(output_path, Rig(vertices, faces, skeleton, weights))
    return skeleton
