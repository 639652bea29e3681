"""Limb chains of an arbitrary character skeleton, and an automatic correspondence map.

A character's skeleton comes with meaningless joint names (RigNet's ``joint_12``, an
extracted skeleton's numbers), so chains are found from the skeleton's topology and the
mesh's mirror symmetry alone:

1. The mirror plane is the candidate plane (world x or z axis, or a principal axis of the
   mesh, never the up axis) through the centroid that best maps the mesh onto itself.
2. Joints are grouped into *clusters*: RigNet's ``NAME_dup_N`` copies and zero-length
   links join their parent's cluster. A cluster is *central* when its mirror image is
   closer to itself than to any other cluster; so is a joint whose subtree reaches far
   into both sides (and its ancestors), for poses that are not quite symmetric.
3. Every subtree hanging off a central cluster into one side is a *side chain* (its
   longest root-to-leaf path); side chains are paired left/right one-to-one by their
   mirrored ends and attachments (Hungarian assignment, at most a quarter of the height
   apart).
   Central leaves give the head (the highest end) and tails.
4. Pairs that reach down to the ground (more down than sideways) are legs, the others arms (or wings/fins). With two leg
   pairs, the one nearer the head is the front legs. The character faces the head end
   (quadrupeds) or the toes (bipeds); +z otherwise. Left is ``up × forward``.

The proposal maps arms (or front legs, wings, fins) to the human wrists, legs (hind legs,
a legless creature's lowest side pair) to the feet, the head, and the chest where the arms attach.

Up is +y (glTF's convention and the tracking schema's).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from animacy.rigging.skinning import is_duplicate_link
from animacy.skeleton import Skeleton

UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class Chain:
    """A path of joints from an attachment joint to an end joint.

    Parameters
    ----------
    kind : str
        ``arm``, ``leg``, ``front_leg``, ``hind_leg``, ``limb`` (a side chain of a
        legless creature: wing, fin), ``lower_limb`` (a legless creature's lowest
        pair when it has several), ``extra`` (further side pairs), ``spine``,
        ``head`` or ``tail``.
    side : str
        ``left``, ``right`` or ``center``.
    joints : list of int
        Joint indices from the attachment joint (a central joint, not moved by the
        chain) to the end joint, parents first.
    """

    kind: str
    side: str
    joints: list[int]

    @property
    def end(self) -> int:
        return self.joints[-1]


@dataclass
class CharacterChains:
    """What :func:`detect_chains` found.

    Attributes
    ----------
    chains : list of Chain
    forward : (3,) float
        Unit horizontal direction the character faces.
    mirror_normal : (3,) float
        Unit normal of the mirror plane.
    center : (3,) float
        A point on the mirror plane.
    symmetry_error : float
        Mean distance of the mirrored mesh (or joints) to the original, divided by the
        bounding-box diagonal (0 for a perfectly symmetric mesh).
    body : str
        ``biped``, ``quadruped``, ``multiped`` (more leg pairs), ``legless``.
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


def mirror_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The mirror plane that best maps a point set onto itself.

    Parameters
    ----------
    points : (N, 3) float
        Mesh vertices (or joints). Candidates: world x, world z, the principal axes.

    Returns
    -------
    normal : (3,) unit normal (never within 25° of up)
    center : (3,) centroid the plane passes through
    error : float
        Mean nearest-point distance of the reflection, divided by the bbox diagonal.
    """
    pts = np.asarray(points, dtype=np.float64)
    center = pts.mean(axis=0)
    rel = pts - center
    _, _, vt = np.linalg.svd(rel[:: max(1, len(rel) // 5000)], full_matrices=False)
    options = [np.array([1.0, 0, 0]), np.array([0, 0, 1.0])] + [v for v in vt]
    tree = cKDTree(rel)
    sample = rel[:: max(1, len(rel) // 4000)]
    diag = max(_extent(pts), 1e-12)
    best = (np.inf, options[0])
    for n in options:
        n = n / np.linalg.norm(n)
        if abs(n @ UP) > np.cos(np.radians(25.0)):
            continue
        reflected = sample - 2.0 * np.outer(sample @ n, n)
        err = float(tree.query(reflected)[0].mean()) / diag
        if err < best[0] - 1e-9:
            best = (err, n)
    return best[1], center, best[0]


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


def detect_chains(skeleton: Skeleton, vertices: np.ndarray | None = None) -> CharacterChains:
    """Find a character's limb, spine, head and tail chains.

    Parameters
    ----------
    skeleton : Skeleton
        The character skeleton (y up).
    vertices : (V, 3) float, optional
        The mesh, for the mirror plane and the ground height; the joints otherwise.

    Returns
    -------
    CharacterChains
    """
    rest = skeleton.rest_positions
    shape = rest if vertices is None or len(vertices) == 0 else np.asarray(vertices, float)
    normal, center, sym_err = mirror_plane(shape)
    ground = float(shape[:, 1].min())
    height = max(float(shape[:, 1].max()) - ground, 1e-12)
    cluster = joint_clusters(skeleton)
    ids = np.unique(cluster)
    reflected = rest - 2.0 * np.outer((rest - center) @ normal, normal)
    tree = cKDTree(rest[ids])
    nearest = ids[tree.query(reflected[ids])[1]]
    signed = (rest - center) @ normal
    central_cluster = {int(c) for c, m in zip(ids, nearest) if m == c or abs(signed[c]) < 1e-3 * height}
    central = np.array([cluster[j] in central_cluster for j in range(skeleton.num_joints)])
    central[skeleton.root] = True
    parents = skeleton.parents
    # A joint whose subtree reaches well into both sides is on the body's midline even
    # when the mirror test misses it (an asymmetric pose tilts the plane).
    reach = 0.1 * height
    far_pos = signed > reach
    far_neg = signed < -reach
    for j in skeleton.order[::-1]:
        p = parents[j]
        if p >= 0:
            far_pos[p] |= far_pos[j]
            far_neg[p] |= far_neg[j]
    spans_both = far_pos & far_neg
    for j in np.flatnonzero(spans_both):  # and so are its ancestors
        while j >= 0 and not central[j]:
            central[j] = True
            j = parents[j]
    central_cluster |= {int(cluster[j]) for j in np.flatnonzero(central)}

    # Side chains: subtrees whose top joint is off-plane and whose parent is central.
    side_chains: list[list[int]] = []
    for j in skeleton.order[1:]:
        if not central[j] and central[parents[j]]:
            members = set()
            stack = [int(j)]
            while stack:
                k = stack.pop()
                members.add(k)
                stack.extend(skeleton.children(k))
            side_chains.append([int(parents[j])] + _longest_path(skeleton, int(j), members))
    # Central chains: paths from the root to central leaves.
    central_leaves = []
    for c in central_cluster:
        members = np.flatnonzero(cluster == c)
        kids = {int(cluster[k]) for m in members for k in skeleton.children(int(m))} - {c}
        if not kids & central_cluster:
            central_leaves.append(int(c))
    notes: list[str] = []

    # Pair side chains by mirroring their end joints.
    def end_sign(chain: list[int]) -> float:
        return float(np.sign(signed[chain[-1]]) or 1.0)

    pos_side = [c for c in side_chains if end_sign(c) > 0]
    neg_side = [c for c in side_chains if end_sign(c) < 0]
    pairs: list[tuple[list[int], list[int]]] = []
    if pos_side and neg_side:
        # One-to-one pairing by mirrored end and attachment positions; pairs farther
        # apart than a quarter of the height are not mirror images.
        cost = np.array([[np.linalg.norm(reflected[a[-1]] - rest[b[-1]]) + np.linalg.norm(reflected[a[0]] - rest[b[0]])
                          for b in neg_side] for a in pos_side])
        for i, k in zip(*linear_sum_assignment(cost)):
            if cost[i, k] < 0.25 * height:
                pairs.append((pos_side[i], neg_side[k]))
    paired = [id(c) for p in pairs for c in p]
    unpaired = [c for c in pos_side + neg_side if id(c) not in paired]
    if unpaired:
        notes.append(f"{len(unpaired)} side chain(s) without a mirror partner left unmapped")

    # Head: the highest central leaf; tails: the other central leaves.
    root = skeleton.root
    leaf_paths = []
    for leaf in central_leaves:
        if leaf == root:
            continue
        path = [leaf]
        while path[-1] != root:
            path.append(int(parents[path[-1]]))
        leaf_paths.append(path[::-1])
    head_path = max(leaf_paths, key=lambda p: rest[p[-1], 1]) if leaf_paths else None

    # Forward axis: horizontal, perpendicular to the mirror normal.
    axis = np.cross(normal, UP)
    axis /= max(np.linalg.norm(axis), 1e-12)

    def reaches_ground(chain: list[int]) -> bool:
        start, end = rest[chain[0]], rest[chain[-1]]
        drop = start[1] - end[1]
        sideways = np.linalg.norm((end - start) - drop * -UP)
        return end[1] - ground < 0.2 * height and drop > max(0.1 * height, sideways) and end[1] < rest[root, 1]

    leg_pairs = [p for p in pairs if reaches_ground(p[0]) and reaches_ground(p[1])]
    other_pairs = [p for p in pairs if p not in leg_pairs]
    along = lambda chain: float(rest[chain[0]] @ axis)  # noqa: E731
    if len(leg_pairs) >= 2 and head_path is not None:
        sign = np.sign((rest[head_path[-1]] - rest[root]) @ axis) or 1.0
        forward = axis * sign
    else:
        forward = None
        toes = [rest[c[-1]] - rest[c[-2]] for p in leg_pairs for c in p if len(c) >= 3]
        if toes:
            lean = float(np.mean([t @ axis for t in toes]))
            lengths = float(np.mean([np.linalg.norm(t) for t in toes]))
            if abs(lean) > 0.3 * lengths:
                forward = axis * np.sign(lean)
        if forward is None:
            forward = axis * (np.sign(axis[2]) or 1.0)
            notes.append("facing direction not evident from the skeleton; assumed +z")
    left = np.cross(UP, forward)

    def sided(pair: tuple[list[int], list[int]]) -> tuple[list[int], list[int]]:
        a, b = pair
        return (a, b) if (rest[a[-1]] - center) @ left >= 0 else (b, a)

    chains: list[Chain] = []

    def add(kind: str, pair: tuple[list[int], list[int]]) -> None:
        lft, rgt = sided(pair)
        chains.append(Chain(kind, "left", lft))
        chains.append(Chain(kind, "right", rgt))

    span = lambda p: float(np.sum(np.linalg.norm(np.diff(rest[p[0]], axis=0), axis=1)))  # noqa: E731
    if len(leg_pairs) >= 2:
        body = "quadruped" if len(leg_pairs) == 2 else "multiped"
        leg_pairs.sort(key=lambda p: -along(p[0]) * float(forward @ axis))
        add("front_leg", leg_pairs[0])
        for p in leg_pairs[1:]:
            add("hind_leg", p)
        for p in other_pairs:
            add("extra", p)
    elif len(leg_pairs) == 1:
        body = "biped"
        add("leg", leg_pairs[0])
        other_pairs.sort(key=span, reverse=True)
        for i, p in enumerate(other_pairs):
            add("arm" if i == 0 else "extra", p)
    else:
        body = "legless"
        other_pairs.sort(key=lambda p: rest[p[0][-1], 1])  # lowest end first
        for i, p in enumerate(other_pairs):
            add("lower_limb" if i == 0 and len(other_pairs) >= 2 else "limb", p)

    if head_path is not None:
        attach = _arm_attachment(chains, head_path, cluster)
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
    return CharacterChains(chains, forward, normal, center, sym_err, body, notes)


def _arm_attachment(chains: list[Chain], head_path: list[int], cluster: np.ndarray) -> int | None:
    """The joint on the head path where the arms (or front legs, or wings) attach: the
    first head-path joint of the cluster (joint and duplicates) the arms start from,
    taking the cluster farthest along the path when several limbs attach."""
    path_clusters = [int(cluster[j]) for j in head_path]
    for kind in ("arm", "front_leg", "limb"):
        starts = {int(cluster[c.joints[0]]) for c in chains if c.kind == kind}
        on_path = [path_clusters.index(c) for c in starts if c in path_clusters]
        if on_path:
            return head_path[max(on_path)]
    return None


#: Which human joint each character chain kind's end is mapped to, per side
#: (``extra`` side pairs of bipeds and quadrupeds stay unmapped).
HUMAN_END = {
    "arm": "wrist", "front_leg": "wrist", "limb": "wrist",
    "leg": "foot", "hind_leg": "foot", "lower_limb": "foot",
}


def propose_map(skeleton: Skeleton, vertices: np.ndarray | None = None,
                chains: CharacterChains | None = None) -> list[tuple[str, str]]:
    """An automatic correspondence map: ``[(human joint, character joint), …]``.

    Parameters
    ----------
    skeleton : Skeleton
    vertices : (V, 3) float, optional
        The character mesh (for the mirror plane).
    chains : CharacterChains, optional
        A previous :func:`detect_chains` result.

    Returns
    -------
    list of (str, str)
        Arms (front legs, wings, fins) → ``left_wrist``/``right_wrist``; legs (hind legs)
        → ``left_foot``/``right_foot``; the head chain's end → ``head``; the joint where
        the arms attach to the spine → ``chest``.
    """
    found = detect_chains(skeleton, vertices) if chains is None else chains
    names = skeleton.names
    pairs: list[tuple[str, str]] = []
    for chain in found.chains:
        if chain.kind in HUMAN_END:
            pairs.append((f"{chain.side}_{HUMAN_END[chain.kind]}", names[chain.end]))
        elif chain.kind == "spine":
            pairs.append(("chest", names[chain.end]))
        elif chain.kind == "head":
            pairs.append(("head", names[chain.end]))
    return pairs
