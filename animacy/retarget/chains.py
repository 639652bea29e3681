"""Limb chains of an arbitrary character skeleton, its body type, and an automatic
correspondence map.

A character's skeleton comes with meaningless joint names (RigNet's ``joint_12``, an
extracted skeleton's numbers), so chains are found from the skeleton's topology and the
mesh's mirror symmetry alone, in a way that survives rest poses that are not symmetric
(a horse modelled mid-gallop, a bird with one wing raised), meshes of many separate
parts and low-poly meshes:

1. **Mirror plane, from the mesh.** The plane contains the up axis; its normal is the
   horizontal direction (searched every 5°, and along the mesh's principal axes, each at
   several offsets) whose reflection best maps the surface onto itself in a *trimmed*
   sense (the mean of the closest 60 % of nearest-point distances, by surface area when
   the faces are given, so posed limbs that have no mirror image do not count and a
   finely modelled head does not outweigh the body), refined by a trimmed ICP of the
   mirrored surface (:func:`mirror_plane`). Joint positions of a posed skeleton are
   never used for the plane.
2. **Pairs, from the topology.** Joints are grouped into *clusters* (RigNet's
   ``NAME_dup_N`` copies and zero-length links join their parent's cluster). Walking
   down from the root, the child subtrees of each cluster that lie on one side of the
   plane (at least 80 % of their off-plane joints on that side) are *side subtrees*;
   side subtrees of opposite sides hanging off the same cluster are paired one-to-one
   (Hungarian assignment) by similar length, joint count, lateral offset and the
   mirrored position of their proximal part (so a galloping horse's left fore leg pairs
   with its right fore leg whatever their swing). Side subtrees left over are paired
   across nearby attachments (a junction the skeleton split in two). A pair's chain is
   the subtree's longest path, from its attachment joint (or, where the two longest
   paths do not end at mirror images, the two long paths that do: an arm that runs on
   into an ear ends at the hand). Subtrees on both sides are
   the body: walked into further, and so is a one-sided subtree without a partner that
   leaves the body on the plane (a turned neck, a head with one ear rigged).
3. **Legs** are pairs whose limb reaches the ground: the lowest mesh point around the
   chain's end and its extension (the end joint sits inside the foot) is within 12 %
   of the height above the ground, and the limb descends (more down than sideways, or a
   steep last bone and an end a quarter of the height below its attachment: a spider's
   splayed legs). Central leaves give the head (the highest end) and tails.
   A one-sided subtree that forks into several long branches (a spider's legs joined on
   one side, a winged humanoid's arm and wing on one shoulder) is split into its
   branches, each paired on its own.
3b. Legs are also tubes, not sheets (:func:`limb_flatness` below 4): a flapping bird's
   lowered wing tip may be the lowest point of the mesh.
4. **Body type**: ``multiped`` (three or more leg pairs), ``quadruped`` (two), ``biped``
   (one, upright torso, or a horizontal one on legs longer than a quarter of the body),
   ``bird`` (one leg pair, a torso more horizontal than vertical and a side pair
   spanning wider than the legs: wings; or no leg pair on a body longer than it is high
   with a side pair longer than a quarter of it: a bird in flight, legs tucked in),
   ``legless`` (no leg pair, or a horizontal body on one short pair: a seal's flippers).
   Leg pairs are ordered front to back. The character faces the head end (quadrupeds,
   multipeds, birds) or its toes (bipeds); otherwise the head when it lies well along
   the body axis; +z failing all. Left is ``up × forward``.

The proposal (:func:`propose_map`) maps arms (or wings, fins) to the human wrists, legs
to the feet, the head, and the chest where the arms attach. Leg pairs alternate between
the human arms and legs, front to back: pair 1 (front legs) from the wrists, pair 2 from
the feet, pair 3 from the wrists, … on the same side. Because a walking human swings
each arm with the opposite leg, the legs L1, R2, L3, R4 (driven by the left wrist and
the right foot) move together, against R1, L2, R3, L4: the alternating tetrapod gait of
a spider and the tripod gait (L1, R2, L3) of an insect; a quadruped gets fore legs from
the arms and hind legs from the legs.

Up is +y (glTF's convention and the tracking schema's) unless the asset declares
another up axis (``up``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from animacy.rigging.skinning import is_duplicate_link
from animacy.skeleton import Skeleton

UP = np.array([0.0, 1.0, 0.0])

#: Body types :func:`detect_chains` reports.
BODY_TYPES = ("biped", "quadruped", "multiped", "bird", "legless")
#: How :func:`detect_chains`'s note on a facing it had to assume begins.
FACING_ASSUMED = "facing direction not evident from the skeleton"


@dataclass(frozen=True)
class Chain:
    """A path of joints from an attachment joint to an end joint.

    Parameters
    ----------
    kind : str
        ``arm``, ``leg`` (a biped's or bird's), ``front_leg``, ``mid_leg``, ``hind_leg``
        (quadrupeds and multipeds), ``wing`` (a bird's), ``limb`` (a side chain of a
        legless creature: wing, fin), ``lower_limb`` (a legless creature's lowest
        pair when it has several), ``extra`` (further side pairs), ``spine``,
        ``head`` or ``tail``.
    side : str
        ``left``, ``right`` or ``center``.
    joints : list of int
        Joint indices from the attachment joint (a central joint, not moved by the
        chain) to the end joint, parents first.
    index : int
        For leg pairs, the pair's place front to back (0 the front legs); 0 otherwise.
    tip : (3,) float, optional
        Where the end joint's own bone ends, for an end joint that sits on its parent
        and is known from its skin alone (:func:`trunk_map`); None: the chain's bones
        end at its joints.
    """

    kind: str
    side: str
    joints: list[int]
    index: int = 0
    tip: tuple[float, float, float] | None = None

    @property
    def end(self) -> int:
        return self.joints[-1]


@dataclass
class CharacterChains:
    """What :func:`detect_chains` found.

    Attributes
    ----------
    chains : list of Chain
        Side chains come in pairs, left then right.
    forward : (3,) float
        Unit horizontal direction the character faces.
    mirror_normal : (3,) float
        Unit normal of the mirror plane.
    center : (3,) float
        A point on the mirror plane.
    symmetry_error : float
        Trimmed mean distance of the mirrored mesh (or joints) to the original, divided
        by the bounding-box diagonal (0 for a perfectly symmetric mesh).
    body : str
        One of :data:`BODY_TYPES`.
    notes : list of str
    """

    chains: list[Chain]
    forward: np.ndarray
    mirror_normal: np.ndarray
    center: np.ndarray
    symmetry_error: float
    body: str
    notes: list[str] = field(default_factory=list)

    def of_kind(self, kind: str) -> list[Chain]:
        return [c for c in self.chains if c.kind == kind]

    @property
    def pairs(self) -> list[tuple[Chain, Chain]]:
        """Every left/right pair of side chains, as ``(left, right)``."""
        return [(a, b) for a, b in zip(self.chains, self.chains[1:]) if a.side == "left" and b.side == "right"]

    @property
    def legs(self) -> list[Chain]:
        """All leg chains (of any leg kind)."""
        return [c for c in self.chains if c.kind in LEG_KINDS]


#: Chain kinds that are legs.
LEG_KINDS = ("leg", "front_leg", "mid_leg", "hind_leg")


def is_link(skeleton: Skeleton, child: int, tolerance: float = 1e-9) -> bool:
    """True when the joint ``child`` is joined to its parent by a non-bone: a RigNet
    duplicate link or a zero-length offset (then its parent's rotation has no direction
    to follow through it)."""
    if skeleton.parents[child] < 0:
        return False
    if is_duplicate_link(skeleton, child):
        return True
    return bool(np.linalg.norm(skeleton.offsets()[child]) <= tolerance * max(1.0, _extent(skeleton.rest_positions)))


def _extent(points: np.ndarray) -> float:
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def joint_clusters(skeleton: Skeleton) -> np.ndarray:
    """Cluster id ``(J,)`` of every joint: the topmost joint reached through links
    (:func:`is_link`), so a joint and its duplicates share an id."""
    cluster = np.arange(skeleton.num_joints)
    for j in skeleton.order[1:]:
        if is_link(skeleton, j):
            cluster[j] = cluster[skeleton.parents[j]]
    return cluster


def to_y_up(up) -> np.ndarray:
    """The rotation ``(3, 3)`` that turns the direction ``up`` into +y (the identity for +y)."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    if np.allclose(up, UP):
        return np.eye(3)
    if np.allclose(up, -UP):
        return np.diag([1.0, -1.0, -1.0])
    return Rotation.align_vectors([UP], [up])[0].as_matrix()


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The surface area each vertex stands for ``(V,)``: a third of the area of every
    triangle ``faces (T, 3)`` it is a corner of (0 for loose vertices)."""
    triangles = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    corner = np.asarray(vertices, dtype=np.float64)[triangles]
    area = 0.5 * np.linalg.norm(np.cross(corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0]), axis=1)
    weights = np.zeros(len(vertices))
    np.add.at(weights, triangles.reshape(-1), np.repeat(area / 3.0, 3))
    return weights


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """The median of ``values (N,)``, each counted by its weight ``(N,)``."""
    order = np.argsort(values)
    total = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(total, 0.5 * total[-1])])


def mirror_plane(points: np.ndarray, weights: np.ndarray | None = None, trim: float = 0.6,
                 iterations: int = 6) -> tuple[np.ndarray, np.ndarray, float]:
    """The vertical mirror plane (containing +y) that best maps a point set onto itself,
    robust to parts posed without a mirror image.

    Parameters
    ----------
    points : (N, 3) float, y up
        Mesh vertices (or joints).
    weights : (N,) float, optional
        The surface area each point stands for (:func:`vertex_areas`); equal otherwise.
        A mesh's vertices crowd its detailed parts (a horse's turned head), which would
        otherwise pull the plane towards them.
    trim : float, default 0.6
        Fraction (of the weight) of the closest reflected points that scores a plane
        (the rest are posed limbs, a raised wing).
    iterations : int, default 6
        Trimmed ICP steps refining each of the best candidates: matched point pairs
        ``p, q`` give the normal (the principal direction of ``p − q``) and the offset
        (the median of their midpoints).

    Returns
    -------
    normal : (3,) unit horizontal normal
    center : (3,) a point on the plane
    error : float
        Trimmed mean nearest-point distance of the reflection, divided by the bbox diagonal.

    Candidate normals (every 5°, and the principal axes) are each tried at offsets of up
    to a tenth of the diagonal from the weighted median point, on 1000 points; the three
    best are refined on 4000 and the one with the least error is kept. A plane through
    the median point alone can miss by the offset that a turned head puts into the median
    (libigl's horse came out 20° off), and ICP from there does not recover it: its
    matched midpoints lie on the plane it starts from.
    """
    pts = np.asarray(points, dtype=np.float64)
    weight = np.ones(len(pts)) if weights is None or np.sum(weights) <= 0 else np.asarray(weights, dtype=np.float64)
    tree = cKDTree(pts)
    diag = max(_extent(pts), 1e-12)
    cap = 0.05 * diag  # a reflected point farther than this counts as this far: far queries are slow

    def scorer(count: int):
        step = max(1, len(pts) // count)
        sample, share = pts[::step], weight[::step]
        share = share / share.sum() if share.sum() > 0 else np.full(len(sample), 1.0 / len(sample))

        def matches(normal: np.ndarray, center: np.ndarray):
            reflected = sample - 2.0 * np.outer((sample - center) @ normal, normal)
            dist, idx = tree.query(reflected, distance_upper_bound=cap)
            far = ~np.isfinite(dist)
            dist[far], idx[far] = cap, 0
            order = np.argsort(dist, kind="stable")
            best = order[: int(np.searchsorted(np.cumsum(share[order]), trim)) + 1]
            return float(np.average(dist[best], weights=share[best] + 1e-300)) / diag, sample[best], pts[idx[best]]

        return sample, matches

    sample, rough = scorer(1000)
    _, matches = scorer(4000)
    start = np.array([_weighted_median(pts[:, d], weight) for d in range(3)])
    _, _, vt = np.linalg.svd(sample - start, full_matrices=False)
    angles = np.radians(np.arange(0.0, 180.0, 5.0))
    options = [np.array([np.sin(a), 0.0, np.cos(a)]) for a in angles] + [v * [1.0, 0.0, 1.0] for v in vt]
    options = [n / np.linalg.norm(n) for n in options if np.linalg.norm(n) > 0.3]
    shifts = np.linspace(-0.1, 0.1, 9) * diag
    placed = [min(((rough(n, start + s * n)[0], n, start + s * n) for s in shifts), key=lambda t: t[0]) for n in options]

    def refine(normal: np.ndarray, center: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        error = np.inf
        for _ in range(iterations):
            err, p, q = matches(normal, center)
            if err > error + 1e-12:
                break
            error = err
            diff = (p - q) * [1.0, 0.0, 1.0]
            if np.linalg.norm(diff) > 1e-12 * diag:
                direction = np.linalg.svd(diff, full_matrices=False)[2][0]
                normal = direction * (np.sign(direction @ normal) or 1.0)
            center = center + normal * float(np.median(((p + q) / 2 - center) @ normal))
        return matches(normal, center)[0], normal, center

    best = sorted(placed, key=lambda t: t[0])[:3]
    error, normal, center = min((refine(n, c) for _, n, c in best), key=lambda t: t[0])
    return normal, center, error


def _longest_path(skeleton: Skeleton, start: int, allowed: set[int]) -> list[int]:
    """Joints from ``start`` to the farthest (by bone length) leaf among ``allowed``."""
    lengths = np.linalg.norm(skeleton.offsets(), axis=1)
    best: tuple[float, list[int]] = (-1.0, [start])
    stack = [(start, 0.0, [start])]
    while stack:
        j, dist, path = stack.pop()
        kids = [c for c in skeleton.children(j) if c in allowed]
        if not kids and dist > best[0]:
            best = (dist, path)
        for c in kids:
            stack.append((c, dist + lengths[c], path + [c]))
    return best[1]


@dataclass
class _SideSubtree:
    """A subtree on one side of the mirror plane, hanging off a central joint."""

    chain: list[int]      # attachment joint, then the subtree's longest path
    members: set[int]     # the subtree's joints
    side: float           # +1 or -1: the side of the mirror plane
    lateral: float        # mean signed distance of its joints to the plane
    length: float         # chain length
    bones: int            # bones of non-zero length on the chain
    proximal: np.ndarray  # (3,) the chain's point at 30 % of its length


def _chain_point(points: np.ndarray, fraction: float) -> np.ndarray:
    """The point ``fraction`` of the way along a polyline ``(K, 3)``."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if steps.sum() <= 0:
        return points[-1]
    at = np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()
    return np.array([np.interp(fraction, at, points[:, d]) for d in range(3)])


def _pair_cost(a: _SideSubtree, b: _SideSubtree, reflect, height: float) -> float:
    """How unlike mirror partners two side subtrees are (0 for mirror images); inf when
    their lengths differ by more than a factor of two."""
    ratio = max(a.length, b.length) / max(min(a.length, b.length), 1e-12 * height)
    if ratio > 2.0:
        return np.inf
    mean_length = max(0.5 * (a.length + b.length), 1e-12 * height)
    return (np.log(ratio) + abs(a.bones - b.bones) / max(a.bones, b.bones, 1)
            + abs(a.lateral + b.lateral) / max(abs(a.lateral) + abs(b.lateral), 1e-12)
            + 2.0 * np.linalg.norm(reflect(a.proximal) - b.proximal) / mean_length)


def _match(pos_side: list[_SideSubtree], neg_side: list[_SideSubtree], cost_of, limit: float):
    """Hungarian matching of two lists; pairs costing less than ``limit``."""
    if not pos_side or not neg_side:
        return []
    cost = np.array([[cost_of(a, b) for b in neg_side] for a in pos_side])
    rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e9))
    return [(pos_side[i], neg_side[k]) for i, k in zip(rows, cols) if cost[i, k] < limit]


def _limb_reach(chain: list[int], rest: np.ndarray, shape: np.ndarray, height: float) -> float:
    """Height of the lowest mesh point around the chain's end joint and its extension
    by half the chain's length (the end joint sits inside a hand or foot)."""
    end = rest[chain[-1]]
    points = rest[chain]
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    length = float(steps.sum())
    last = next((points[-1] - points[k] for k in range(len(points) - 2, -1, -1) if steps[k] > 0), None)
    if last is None or length <= 0:
        return float(end[1])
    direction = last / np.linalg.norm(last)
    t = np.clip((shape - end) @ direction, 0.0, 0.5 * length)
    near = np.linalg.norm(shape - (end + t[:, None] * direction), axis=1) < 0.06 * height
    return float(min(end[1], shape[near, 1].min())) if near.any() else float(end[1])


def limb_flatness(chain: list[int], rest: np.ndarray, parents: np.ndarray, shape: np.ndarray) -> float:
    """How flat the mesh around a chain is, across its bones: for the vertices nearest to
    each of the chain's bones (among all bones), the ratio of the larger to the smaller
    spread perpendicular to the bone, averaged over the chain's vertices. About 1–2 for a
    leg or an arm (a tube), several times that for a wing or a fin (a sheet).

    Parameters
    ----------
    chain : list of int, rest : (J, 3) float, parents : (J,) int
    shape : (V, 3) float, the mesh (a few thousand points are enough)

    Returns
    -------
    float (1 when no vertex is near the chain)
    """
    child = np.flatnonzero(parents >= 0)
    a, b = rest[parents[child]], rest[child]
    ab = b - a
    t = np.clip(np.einsum("vbk,bk->vb", shape[:, None] - a[None], ab) / np.maximum((ab * ab).sum(1), 1e-30), 0, 1)
    near = np.argmin(np.linalg.norm(shape[:, None] - (a[None] + t[..., None] * ab[None]), axis=2), axis=1)
    ratios, counts = [], []
    for j in chain[1:]:
        hits = np.flatnonzero(child[near] == j)
        length = np.linalg.norm(ab[child == j])
        if len(hits) < 6 or length <= 0:
            continue
        direction = ab[child == j][0] / length
        offsets = shape[hits] - rest[j]
        offsets -= np.outer(offsets @ direction, direction)
        spread = np.linalg.svd(offsets - offsets.mean(axis=0), compute_uv=False)[:2]
        ratios.append(spread[0] / max(spread[1], 1e-12 * spread[0] + 1e-300))
        counts.append(len(hits))
    return float(np.average(ratios, weights=counts)) if ratios else 1.0


def _descends(chain: list[int], rest: np.ndarray, height: float) -> bool:
    """A limb that goes down to its end from its first joint off the body (the chain's
    second; a wide robot's hip sits well out from its pelvis): more down than sideways,
    or a steep (> 45°) last bone and an end a quarter of the height below that joint."""
    start, end = rest[chain[min(1, len(chain) - 2)]], rest[chain[-1]]
    drop = start[1] - end[1]
    sideways = np.linalg.norm((end - start) * [1.0, 0.0, 1.0])
    if drop > max(0.1 * height, sideways):
        return True
    last = end - rest[chain[-2]] if len(chain) >= 2 else np.zeros(3)
    steep = -last[1] > np.linalg.norm(last * [1.0, 0.0, 1.0])
    return bool(steep and drop > 0.25 * height)


def detect_chains(skeleton: Skeleton, vertices: np.ndarray | None = None, up=UP,
                  faces: np.ndarray | None = None) -> CharacterChains:
    """Find a character's limb pairs, spine, head and tail chains and its body type.

    Parameters
    ----------
    skeleton : Skeleton
        The character skeleton.
    vertices : (V, 3) float, optional
        The mesh, for the mirror plane, the ground height and where limbs end; the
        joints otherwise.
    up : (3,) float, default +y
        The up axis the asset declares; every returned direction is in the skeleton's
        own coordinates.
    faces : (T, 3) int, optional
        The mesh's triangles: the mirror plane then weighs each vertex by its surface
        area (:func:`vertex_areas`), not by how densely the mesh is modelled there.

    Returns
    -------
    CharacterChains
    """
    to_y = to_y_up(up)
    rest = skeleton.rest_positions @ to_y.T
    shape = rest if vertices is None or len(vertices) == 0 else np.asarray(vertices, float) @ to_y.T
    areas = None if shape is rest or faces is None or len(faces) == 0 else vertex_areas(shape, faces)
    normal, center, sym_err = mirror_plane(shape, areas)
    ground = float(shape[:, 1].min())
    height = max(float(shape[:, 1].max()) - ground, 1e-12)
    size = max(float(np.max(np.ptp(shape, axis=0))), 1e-12)  # a flat spider's legs lie far apart
    cluster = joint_clusters(skeleton)
    parents = skeleton.parents
    signed = (rest - center) @ normal
    bone = np.linalg.norm(skeleton.offsets(), axis=1) > 1e-9 * height
    surface = shape[:: max(1, len(shape) // 3000)]

    def reflect(p: np.ndarray) -> np.ndarray:
        return p - 2.0 * ((p - center) @ normal) * normal

    subtree: list[set[int]] = [{j} for j in range(skeleton.num_joints)]
    for j in skeleton.order[::-1]:
        if parents[j] >= 0:
            subtree[parents[j]] |= subtree[j]

    def side_subtree(top: int) -> _SideSubtree | None:
        members = subtree[top]
        s = signed[sorted(members)]
        off = s[np.abs(s) > 0.02 * height]
        if len(off) == 0 or abs(s.mean()) <= 0.02 * height:
            return None
        side = float(np.sign(off.sum()))
        if np.mean(np.sign(off) == side) < 0.8:
            return None
        return along([int(parents[top])] + _longest_path(skeleton, top, members), members, side, float(s.mean()))

    def along(chain: list[int], members: set[int], side: float, lateral: float) -> _SideSubtree:
        length = float(np.linalg.norm(np.diff(rest[chain], axis=0), axis=1).sum())
        return _SideSubtree(chain, members, side, lateral, length, int(bone[chain[1:]].sum()),
                            _chain_point(rest[chain], 0.3))

    def mirrored(pair: tuple[_SideSubtree, _SideSubtree]) -> tuple[_SideSubtree, _SideSubtree]:
        """The pair with its chains ending at the two leaves (of paths at least half the
        longest) that mirror each other best, when the longest paths' ends do not (an
        elephant's arm whose longest path runs on into its ear)."""
        reach = 0.125 * (pair[0].length + pair[1].length)
        if np.linalg.norm(reflect(rest[pair[0].chain[-1]]) - rest[pair[1].chain[-1]]) <= reach:
            return pair

        def long_paths(s: _SideSubtree) -> list[list[int]]:
            found = []
            for leaf in s.members:
                if any(k in s.members for k in skeleton.children(leaf)):
                    continue
                path = [leaf]
                while path[-1] != s.chain[1]:
                    path.append(int(parents[path[-1]]))
                chain = [s.chain[0]] + path[::-1]
                if np.linalg.norm(np.diff(rest[chain], axis=0), axis=1).sum() >= 0.5 * s.length:
                    found.append(chain)
            return found

        apart, first, second = min(((np.linalg.norm(reflect(rest[x[-1]]) - rest[y[-1]]), x, y)
                                    for x in long_paths(pair[0]) for y in long_paths(pair[1])), key=lambda t: t[0])
        if apart > reach:
            return pair
        return tuple(along(c, s.members, s.side, s.lateral) for c, s in zip((first, second), pair))

    def sibling_cost(a: _SideSubtree, b: _SideSubtree) -> float:
        return _pair_cost(a, b, reflect, height)

    def nearby_cost(a: _SideSubtree, b: _SideSubtree) -> float:
        apart = np.linalg.norm(reflect(rest[a.chain[0]]) - rest[b.chain[0]])
        return np.inf if apart > 0.2 * size else sibling_cost(a, b) + apart / (0.2 * size)

    # Longest path length from each joint down to a leaf: branches that share their
    # first bone (a robot's palms, all starting at its elbow) fork only below it.
    below = np.zeros(skeleton.num_joints)
    for j in skeleton.order[::-1]:
        if parents[j] >= 0:
            below[parents[j]] = max(below[parents[j]], below[j] + np.linalg.norm(rest[j] - rest[parents[j]]))

    def several_limbs(top: int, length: float) -> bool:
        """A one-sided subtree that forks into two or more long branches (limbs of one
        side joined on that side, not one limb with fingers)."""
        for m in subtree[top]:
            kids = skeleton.children(m)
            long = [k for k in kids if below[k] >= max(0.4 * length, 0.1 * size)]
            if len(long) >= 2:
                return True
        return False

    # Walk down from the root cluster; one-sided child subtrees are limbs. A subtree that
    # finds no partner, even across nearby attachments, and leaves the body on the
    # mirror plane is the body itself turned aside (a horse's neck turned, a head with
    # one ear rigged): it is walked into too, and inside it a one-sided subtree that is
    # its joint's only child goes on with it (the turned neck, joint after joint).
    grouped: set[int] = set()
    pairs: list[tuple[_SideSubtree, _SideSubtree]] = []
    lone: list[_SideSubtree] = []
    queue = [(int(cluster[skeleton.root]), False)]
    while queue:
        while queue:
            c, turned = queue.pop()
            members = np.flatnonzero(cluster == c)
            kids = [int(k) for m in members for k in skeleton.children(int(m)) if cluster[k] != c]
            sides = []
            for k in kids:
                found = side_subtree(k)
                if found is not None and several_limbs(k, found.length):
                    grouped |= found.members  # a side of a spider: its legs are paired one by one
                    found = None
                if found is None or (turned and len(kids) == 1):
                    queue.append((int(cluster[k]), turned))
                else:
                    sides.append(found)
            matched = _match([s for s in sides if s.side > 0], [s for s in sides if s.side < 0], sibling_cost, 2.0)
            pairs += matched
            paired = {id(s) for p in matched for s in p}
            lone += [s for s in sides if id(s) not in paired]
        across = _match([s for s in lone if s.side > 0], [s for s in lone if s.side < 0], nearby_cost, 2.5)
        pairs += across
        paired = {id(s) for p in across for s in p}
        lone = [s for s in lone if id(s) not in paired]
        queue = [(int(cluster[s.chain[1]]), True) for s in lone if abs(signed[s.chain[1]]) <= 0.02 * height]
        lone = [s for s in lone if abs(signed[s.chain[1]]) > 0.02 * height]
    pairs = [mirrored(p) for p in pairs]
    notes: list[str] = []
    if lone:
        notes.append(f"{len(lone)} side chain(s) without a mirror partner left unmapped")
    central = np.ones(skeleton.num_joints, dtype=bool)
    central[sorted(grouped)] = False
    for s in lone + [s for p in pairs for s in p]:
        central[sorted(s.members)] = False

    # Head: the highest central leaf; tails: the other central leaves.
    root = skeleton.root
    central_clusters = {int(cluster[j]) for j in np.flatnonzero(central)}
    leaf_paths = []
    for c in central_clusters:
        kids = {int(cluster[k]) for m in np.flatnonzero(cluster == c) for k in skeleton.children(int(m))} - {c}
        if c == cluster[root] or kids & central_clusters:
            continue
        path = [c]
        while path[-1] != root:
            path.append(int(parents[path[-1]]))
        leaf_paths.append(path[::-1])
    head_path = max(leaf_paths, key=lambda p: rest[p[-1], 1]) if leaf_paths else None

    axis = np.cross(normal, UP)  # the body's horizontal axis, in the mirror plane
    axis /= max(np.linalg.norm(axis), 1e-12)

    # Legs reach the ground; the rest are arms, wings, fins.
    def is_leg_pair(pair: tuple[_SideSubtree, _SideSubtree]) -> bool:
        chains = [s.chain for s in pair]
        lowest = min(_limb_reach(c, rest, shape, height) for c in chains)
        # One leg of a galloping pair may swing forward, off the ground and out.
        lowered = all(rest[c[0], 1] - rest[c[-1], 1] > 0.1 * height for c in chains)
        if not (lowest - ground < 0.12 * height and lowered and any(_descends(c, rest, height) for c in chains)):
            return False
        # A wing hanging down (a flapping bird) is a sheet, a leg a tube.
        return max(limb_flatness(c, rest, parents, surface) for c in chains) < 4.0

    leg_pairs = [p for p in pairs if is_leg_pair(p)]
    other_pairs = [p for p in pairs if not any(p is q for q in leg_pairs)]

    head_lead = 0.0 if head_path is None else float((rest[head_path[-1]] - rest[root]) @ axis)
    span = lambda p: 0.5 * (p[0].length + p[1].length)  # noqa: E731
    extent = float(np.ptp(shape @ axis))  # the body's length along the mirror plane
    if len(leg_pairs) == 1:
        legs_top = 0.5 * (rest[leg_pairs[0][0].chain[0]] + rest[leg_pairs[0][1].chain[0]])
        torso = (rest[head_path[-1]] - legs_top) if head_path is not None else UP
        upright = torso[1] > np.linalg.norm(torso * [1.0, 0.0, 1.0])
        winged = any(span(p) > span(leg_pairs[0]) for p in other_pairs)
        # A horizontal body on one short pair (a seal's flippers) does not stand on legs.
        body = "biped" if upright else "bird" if winged else "biped" if span(leg_pairs[0]) > 0.25 * extent else "legless"
        if body == "legless":
            other_pairs, leg_pairs = leg_pairs + other_pairs, []
    elif not leg_pairs and extent > height and any(span(p) > 0.25 * extent for p in other_pairs):
        body = "bird"  # wings spread from a horizontal body, its legs tucked in (a parrot in flight)
    else:
        body = {0: "legless", 2: "quadruped"}.get(len(leg_pairs), "multiped")

    forward = None
    if body in ("quadruped", "multiped", "bird") and head_path is not None:
        forward = axis * (np.sign(head_lead) or 1.0)
    elif body == "biped":
        toes = [rest[s.chain[-1]] - rest[s.chain[-2]] for s in leg_pairs[0] if len(s.chain) >= 3]
        if toes:
            lean = float(np.mean([t @ axis for t in toes]))
            if abs(lean) > 0.3 * float(np.mean([np.linalg.norm(t) for t in toes])):
                forward = axis * np.sign(lean)
    if forward is None and abs(head_lead) > 0.15 * height:
        forward = axis * np.sign(head_lead)
    if forward is None:
        forward = axis * (np.sign(axis[2]) or 1.0)
        notes.append(f"{FACING_ASSUMED}; assumed {np.round(to_y.T @ forward, 2).tolist()}")
    left = np.cross(UP, forward)

    chains: list[Chain] = []

    def from_body(chain: list[int]) -> list[int]:
        """The chain extended up to the body through a shoulder it shares with another
        limb (a winged humanoid's arm keeps its collar bone)."""
        while not central[chain[0]]:
            chain = [int(parents[chain[0]])] + chain
        return chain

    def add(kind: str, pair: tuple[_SideSubtree, _SideSubtree], index: int = 0) -> None:
        a, b = pair
        lft, rgt = (a, b) if a.side * float(normal @ left) > 0 else (b, a)
        # The one limb pair of a biped or bird driven through a shared shoulder or hip
        # owns it; a multiped's legs joined on one side stay apart.
        extend = from_body if kind in ("arm", "wing", "leg") else list
        chains.append(Chain(kind, "left", extend(lft.chain), index))
        chains.append(Chain(kind, "right", extend(rgt.chain), index))

    if len(leg_pairs) >= 2:
        leg_pairs.sort(key=lambda p: -float((p[0].proximal + p[1].proximal) @ forward))
        for i, p in enumerate(leg_pairs):
            add("front_leg" if i == 0 else "hind_leg" if i == len(leg_pairs) - 1 else "mid_leg", p, i)
        for p in other_pairs:
            add("extra", p)
    elif len(leg_pairs) == 1 or body == "bird":
        if leg_pairs:
            add("leg", leg_pairs[0])
        other_pairs.sort(key=span, reverse=True)
        for i, p in enumerate(other_pairs):
            add(("arm" if body == "biped" else "wing") if i == 0 else "extra", p)
    else:
        other_pairs.sort(key=lambda p: min(rest[p[0].chain[-1], 1], rest[p[1].chain[-1], 1]))  # lowest end first
        for i, p in enumerate(other_pairs):
            add("lower_limb" if i == 0 and len(other_pairs) >= 2 else "limb", p)

    if head_path is not None:
        attach = _arm_attachment(chains, head_path, cluster, parents)
        cut = 0 if attach is None or cluster[attach] == cluster[root] else head_path.index(attach)
        for kind, path in (("spine", head_path[: cut + 1]), ("head", head_path[cut:])):
            if any(not is_link(skeleton, j) for j in path[1:]):
                chains.append(Chain(kind, "center", path))
        for path in leaf_paths:
            if path is head_path:
                continue
            shared = 0
            while shared < min(len(path), len(head_path)) and path[shared] == head_path[shared]:
                shared += 1
            chains.append(Chain("tail", "center", path[max(shared - 1, 0):]))
    back = to_y.T
    return CharacterChains(chains, back @ forward, back @ normal, back @ center, sym_err, body, notes)


def _arm_attachment(chains: list[Chain], head_path: list[int], cluster: np.ndarray, parents: np.ndarray) -> int | None:
    """The joint on the head path where the arms (or front legs, or wings) attach: the
    first head-path joint of the cluster (joint and duplicates) the arms start from (or
    branch off from, through a shoulder they share with a wing), taking the cluster
    farthest along the path when several limbs attach."""
    path_clusters = [int(cluster[j]) for j in head_path]

    def joined_at(joint: int) -> int:
        while int(cluster[joint]) not in path_clusters and parents[joint] >= 0:
            joint = int(parents[joint])
        return int(cluster[joint])

    for kind in ("arm", "wing", "front_leg", "limb"):
        starts = {joined_at(c.joints[0]) for c in chains if c.kind == kind}
        on_path = [path_clusters.index(c) for c in starts if c in path_clusters]
        if on_path:
            return head_path[max(on_path)]
    return None


#: Which human joint each character chain kind's end is mapped to, per side
#: (``extra`` side pairs stay unmapped; leg pairs of multipeds alternate, see
#: :func:`human_end`).
HUMAN_END = {
    "arm": "wrist", "wing": "wrist", "front_leg": "wrist", "limb": "wrist",
    "leg": "foot", "hind_leg": "foot", "lower_limb": "foot",
}


def human_end(chain: Chain) -> str | None:
    """The human joint (``left_wrist``, …) that drives a side chain, None for unmapped
    chains: quadruped and multiped leg pairs alternate wrists and feet front to back
    (even ``index`` from the wrists), so diagonal legs move together (module docstring)."""
    if chain.kind in ("front_leg", "mid_leg", "hind_leg"):
        return f"{chain.side}_{'wrist' if chain.index % 2 == 0 else 'foot'}"
    if chain.kind in HUMAN_END:
        return f"{chain.side}_{HUMAN_END[chain.kind]}"
    return None


def propose_map(skeleton: Skeleton, vertices: np.ndarray | None = None,
                chains: CharacterChains | None = None, up=UP, faces: np.ndarray | None = None) -> list[tuple[str, str]]:
    """An automatic correspondence map: ``[(human joint, character joint), …]``.

    Parameters
    ----------
    skeleton : Skeleton
    vertices : (V, 3) float, optional
        The character mesh (for the mirror plane).
    chains : CharacterChains, optional
        A previous :func:`detect_chains` result.
    up : (3,) float, default +y
        The asset's up axis, when ``chains`` is not given.
    faces : (T, 3) int, optional
        The mesh's triangles, when ``chains`` is not given (:func:`detect_chains`).

    Returns
    -------
    list of (str, str)
        Arms (wings, fins) → ``left_wrist``/``right_wrist``; legs → ``left_foot``/
        ``right_foot``; quadruped and multiped legs alternate between wrists and feet
        front to back (:func:`human_end`; one human joint may drive several leg
        chains); the head chain's end → ``head``; the joint where the arms attach to the
        spine → ``chest``.
    """
    found = detect_chains(skeleton, vertices, up, faces) if chains is None else chains
    names = skeleton.names
    pairs: list[tuple[str, str]] = []
    for chain in found.chains:
        driver = human_end(chain)
        if driver is not None:
            pairs.append((driver, names[chain.end]))
        elif chain.kind == "spine":
            pairs.append(("chest", names[chain.end]))
        elif chain.kind == "head":
            pairs.append(("head", names[chain.end]))
    return pairs


def longest_chain(skeleton: Skeleton, up=UP) -> list[int]:
    """The skeleton's longest root-to-leaf path by bone length, root first; of paths
    within 0.1 % of the longest, the one whose leaf stands highest along ``up``."""
    parents = skeleton.parents
    lengths = np.linalg.norm(skeleton.offsets(), axis=1)
    reach = np.zeros(skeleton.num_joints)  # bone length from the root to each joint
    for j in skeleton.order:
        if parents[j] >= 0:
            reach[j] = reach[parents[j]] + lengths[j]
    leaves = [j for j in range(skeleton.num_joints) if not skeleton.children(j)]
    longest = max(reach[leaves])
    height = skeleton.rest_positions @ np.asarray(up, float)
    leaf = max((j for j in leaves if reach[j] >= 0.999 * longest), key=lambda j: height[j])
    path = [int(leaf)]
    while parents[path[-1]] >= 0:
        path.append(int(parents[path[-1]]))
    return path[::-1]


def trunk_map(skeleton: Skeleton, chains: CharacterChains, vertices: np.ndarray, weights,
              up=UP) -> tuple[list[tuple[str, str]], CharacterChains]:
    """Pairs for a body in which :func:`detect_chains` found no limbs, spine or head (a
    tube, a strip, a prop): its :func:`longest_chain` follows the performer's trunk, so
    it bends and leans as the performer does (the root turns and travels as for every body).

    The chain's leaf → ``head`` and its joint nearest half its length → ``chest`` (the
    chain then split into a ``spine`` and a ``head`` chain, as :func:`detect_chains`
    splits a head path at the arms); a chain of one bone → ``chest`` alone (the lean of
    the performer's pelvis → chest). Zero-length links (:func:`is_link`) are not bones;
    a chain of links alone (a strip's two joints on one point) gets its leaf's bone from
    the skin: it ends at the centre of the vertices the leaf moves (weighted), the chain's
    :attr:`Chain.tip`. With no face to go by, the body faces the way its mesh is thinnest
    across (a strip shows its broad side, not its edge, where the performer faces the
    viewer), the side of the previous ``forward``; a round body keeps that ``forward``.

    Parameters
    ----------
    skeleton : Skeleton
    chains : CharacterChains
        :func:`detect_chains` of ``skeleton``.
    vertices : (V, 3) float
    weights : (V, J) scipy.sparse matrix
        Skin weights of ``vertices`` (:class:`animacy.rig.Rig`'s).
    up : (3,) float, default +y

    Returns
    -------
    pairs : list of (str, str)
        Empty when the chain has no bone (a single joint, or joints on one point with no
        skin apart from them).
    chains : CharacterChains
        ``chains`` with the chain(s) added, its forward and a note saying so.
    """
    from dataclasses import replace

    path = longest_chain(skeleton, up)
    rest = skeleton.rest_positions
    names = skeleton.names
    bones = [i for i in range(1, len(path)) if not is_link(skeleton, path[i])]  # path indices ending a bone
    tip = None
    if not bones and len(path) > 1:
        moved = np.asarray(weights[:, path[-1]].todense(), float).ravel()
        centre = moved @ np.asarray(vertices, float) / max(moved.sum(), 1e-300)
        size = max(float(np.max(np.ptp(vertices, axis=0))), 1e-12)
        if moved.sum() > 0 and np.linalg.norm(centre - rest[path[-1]]) > 1e-6 * size:
            tip = tuple(float(x) for x in centre)
    if not bones and tip is None:
        return [], chains
    if len(bones) <= 1:
        added = [Chain("spine", "center", path, tip=tip)]
        pairs = [("chest", names[path[-1]])]
    else:
        along = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(rest[path], axis=0), axis=1))]
        # the split leaves a bone on either side: it ends one of the first bones, not the last
        cut = min(bones[:-1], key=lambda i: abs(along[i] - 0.5 * along[-1]))
        added = [Chain("spine", "center", path[: cut + 1]), Chain("head", "center", path[cut:])]
        pairs = [("chest", names[path[cut]]), ("head", names[path[-1]])]
    bent = f"{len(bones)} bones" if tip is None else "its leaf's bone from the skin"
    forward = _thinnest_across(vertices, chains.forward, up)
    notes = [n for n in chains.notes if forward is chains.forward or not n.startswith(FACING_ASSUMED)]
    notes.append(f"no limbs, spine or head found: the longest chain ({names[path[0]]} → {names[path[-1]]}, {bent}) "
                 f"follows the spine" + ("" if forward is chains.forward else
                                         f"; it faces {(np.round(forward, 2) + 0.0).tolist()}, the way it is thinnest across"))
    return pairs, replace(chains, chains=chains.chains + added, forward=forward, notes=notes)


def _thinnest_across(vertices: np.ndarray, forward: np.ndarray, up=UP) -> np.ndarray:
    """The unit horizontal direction ``(3,)`` across which the mesh ``(V, 3)`` spreads least
    (its side facing ``forward``), or ``forward`` when it spreads alike every way (within 20 %)."""
    to_y = to_y_up(up)
    flat = (np.asarray(vertices, float) @ to_y.T)[:, [0, 2]]
    spread, axes = np.linalg.eigh(np.cov(flat - flat.mean(axis=0), rowvar=False))  # ascending
    if spread[0] > 0.8 * spread[1]:
        return forward
    across = to_y.T @ np.array([axes[0, 0], 0.0, axes[1, 0]])
    return across * (np.sign(across @ forward) or 1.0)
