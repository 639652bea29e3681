"""Motion transfer from the human schema skeleton to an arbitrary character skeleton.

The paper's "pose skeleton mapping" (section 3). Given a few (human joint, character
joint) pairs, each pair links a human chain to a character chain (each from its nearest
mapped or branching ancestor to the paired joint). Then, for every frame:

1. The performer's heading (yaw of the hip and shoulder lines) is split off, and the
   pose is expressed in a body frame that faces the character's forward direction.
2. Each character bone is linked to a stretch of its human chain: bone ``i`` to human
   bone ``i`` when the chains have as many bones, otherwise by arc length (the character
   joint at a fraction ``u`` of its chain follows the human chain's point at ``u``), so
   a long tentacle bends with a two-bone arm.
3. ``Q`` is the shortest rotation from the key frame's human direction of that stretch
   to the character bone's rest direction, and ``D`` the stretch's rotation change
   since the key frame (the human joint's rotation change, twist included, corrected
   to follow the stretch exactly). Two transfers (``transfer=``):

   * ``"direction"`` (the default for bipeds, :func:`default_transfer`): the bone's world rotation is ``D Q⁻¹``, so it points
     along the performer's stretch in every frame, whatever the rest pose (a T-posed
     character shows arms hanging down from the first frame). ``Q⁻¹`` is the
     reference where both directions agree: the rest bone turned the shortest way onto
     the key frame's stretch; twist about the bone is then the performer joint's twist
     since the key frame. The key frame therefore only fixes the twist reference (and
     the translation origin, and the heading origin unless one is given:
     ``reference_heading``); :func:`rest_keyframe`, the frame whose pose
     is closest to the rest pose, keeps ``Q`` small so the reference is well defined.
   * ``"keyframe"`` (the paper's; the default for other bodies): ``Q D Q⁻¹``, the change since the key frame
     expressed in the character bone's frame: the character is in its rest pose at the
     key frame and moves as the performer moves from there. Its likeness depends on
     how well the key frame's pose resembles the rest pose (:func:`rest_keyframe`).

   The rotation becomes the world rotation of the joint that owns the character bone.
   A joint owning several mapped bones takes the best rotation for all (weighted Kabsch).
4. Unmapped joints keep their rest pose relative to their parent; the root turns with the
   performer's heading and tilts with the pelvis; the root moves with the pelvis, scaled
   by the ratio of leg heights (or body heights for legless characters), and while the
   performer's feet are planted it is shifted so the character's feet do not slide
   (:func:`lock_feet_root`) and its lowest planted foot stands on the rest pose's
   ground (:func:`ground_feet`).

Only rotations change, so the character's bone lengths are exactly its rest lengths; an
IK target at the end of a leaf bone (a foot parented to the root) is carried where that
bone ends (:func:`place_ik_targets`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from animacy import human, rotations
from animacy.errors import InputError
from animacy.motion import Motion
from animacy.retarget.chains import UP, CharacterChains, detect_chains, is_link, joint_clusters
from animacy.retarget.naming import ik_target
from animacy.skeleton import Skeleton

_J = {name: i for i, name in enumerate(human.JOINTS)}
#: The transfer modes of :class:`Retargeter` (see the module docstring, step 3).
TRANSFERS = ("direction", "keyframe")


def default_transfer(chains: CharacterChains) -> str:
    """The default transfer for a body type: ``"direction"`` for bipeds, ``"keyframe"``
    for every other body.

    A biped's rest pose (T, A or any other) differs from the performer's poses mostly in
    its arms, and matching directions makes it look like the performer. A quadruped's
    spine, neck and head are horizontal where the performer's are upright, and wings or
    tentacles are spread where human arms hang: matching directions would rear the
    quadruped up and fold the wings down (``bench/likeness.py``: 45° from the rest pose
    on average against 19° for the key-frame delta on a RigNet quadruped), so those
    bodies move by their change since the key frame instead.
    """
    return "direction" if chains.body == "biped" else "keyframe"
_HUMAN_CHILDREN = [[int(c) for c in np.flatnonzero(human.PARENTS == j)] for j in range(len(human.JOINTS))]


@dataclass(frozen=True)
class BoneLink:
    """One character bone driven by a stretch of a human chain.

    Attributes
    ----------
    owner, child : int
        Character joints at the bone's start (whose rotation moves it) and end.
    start_weights, end_weights : (19,) float
        The stretch's end points as weighted sums of human joints.
    source : int
        Human joint whose rotation change (twist) the bone follows.
    pair : tuple of str
        The (human joint, character joint) pair of the chain.
    tip : (3,) float, optional
        The bone's rest end when it is not a joint: a leaf's bone known from its skin
        (:attr:`~animacy.retarget.chains.Chain.tip`); ``owner == child`` then.
    """

    owner: int
    child: int
    start_weights: np.ndarray
    end_weights: np.ndarray
    source: int
    pair: tuple[str, str]
    tip: tuple[float, float, float] | None = None


def rest_bones(skeleton: Skeleton, links: list[BoneLink]) -> np.ndarray:
    """``(L, 3)``: each link's bone in the rest pose, from its owner to its child (or tip)."""
    rest = skeleton.rest_positions
    return np.stack([(rest[l.child] if l.tip is None else np.asarray(l.tip)) - rest[l.owner] for l in links])


def _pelvis_directions(body: np.ndarray) -> np.ndarray:
    """Unit directions ``(..., K, 3)`` from the pelvis to its K children in schema
    positions relative to the pelvis ``(..., 19, 3)``. A child at the pelvis (a live pose
    with a hip not yet seen) has no direction: zero, so it takes no part in the root's fit
    instead of making it NaN."""
    dirs = body[..., _HUMAN_CHILDREN[_J["pelvis"]], :]
    return dirs / np.maximum(np.linalg.norm(dirs, axis=-1, keepdims=True), 1e-12)


def _human_chain(end: int, stop: set[int]) -> list[int]:
    """Human joints from the nearest ancestor in ``stop`` (or a branching joint) to ``end``."""
    path = [end]
    while human.PARENTS[path[-1]] >= 0:
        p = int(human.PARENTS[path[-1]])
        path.append(p)
        if p in stop or len(_HUMAN_CHILDREN[p]) > 1:
            break
    return path[::-1]


def _character_chain(skeleton: Skeleton, end: int, stop: set[int], chains: CharacterChains) -> list[int]:
    """Character joints from the chain's attachment (a detected chain's start, the nearest
    mapped ancestor, or the nearest branching joint) to ``end``."""
    detected = next((c.joints for c in chains.chains if c.end == end), None)
    cluster = joint_clusters(skeleton)
    branches: dict[int, set[int]] = {}
    for j in range(skeleton.num_joints):
        p = skeleton.parents[j]
        if p >= 0 and cluster[j] != cluster[p]:
            branches.setdefault(int(cluster[p]), set()).add(int(cluster[j]))
        branches.setdefault(int(cluster[j]), set())
    path = [end]
    while skeleton.parents[path[-1]] >= 0:
        p = int(skeleton.parents[path[-1]])
        path.append(p)
        if p in stop:
            break
        if detected is not None:
            if p == detected[0]:
                break
        elif len(branches[cluster[p]]) > 1:
            break
    return path[::-1]


def plan_transfer(skeleton: Skeleton, pairs: list[tuple[str, str]], human_key: np.ndarray,
                  chains: CharacterChains) -> list[BoneLink]:
    """Link every mapped character bone to a stretch of its human chain.

    Parameters
    ----------
    skeleton : Skeleton
        The character.
    pairs : list of (human joint, character joint)
        Validated pairs (:func:`animacy.retarget.mapping.validate_pairs`).
    human_key : (19, 3) float
        The human pose at the key frame (for the arc lengths of the human chains).
    chains : CharacterChains
        The character's detected chains (:func:`detect_chains`).

    Returns
    -------
    list of BoneLink
    """
    human_stop = {_J[h] for h, _ in pairs} | {_J["pelvis"]}
    char_stop = {skeleton.index(c) for _, c in pairs} | {skeleton.root}
    mapped = {_J[h]: skeleton.index(c) for h, c in pairs}
    rest = skeleton.rest_positions
    links: list[BoneLink] = []
    eye = np.eye(len(human.JOINTS))
    for h, c in pairs:
        hchain = _human_chain(_J[h], human_stop - {_J[h]})
        leaf, end = mapped.get(hchain[0]), skeleton.index(c)
        tip = next((d.tip for d in chains.chains if d.end == end), None)
        if leaf is not None and ik_target(skeleton, leaf, end):
            bones = [(leaf, end)]  # the leaf's bone ends at its IK target (place_ik_targets)
        else:
            cchain = _character_chain(skeleton, end, char_stop - {end}, chains)
            bones = [(cchain[i - 1], cchain[i]) for i in range(1, len(cchain)) if not is_link(skeleton, cchain[i])]
        if tip is not None:  # the end joint's own bone, to its tip
            bones.append((end, end))
        if not bones:
            raise InputError("map", f"character joint {c!r} ends a chain with no bones (it sits on its parent)")
        n, m = len(hchain) - 1, len(bones)
        if n == m:
            spans = [(float(i), float(i + 1)) for i in range(m)]  # in human bone units
        else:
            ends = [rest[b] if a != b else np.asarray(tip) for a, b in bones]
            clen = np.array([np.linalg.norm(e - rest[a]) for (a, _), e in zip(bones, ends)])
            hlen = np.linalg.norm(np.diff(human_key[hchain], axis=0), axis=1)
            u = np.r_[0.0, np.cumsum(clen)] / max(clen.sum(), 1e-12)
            s = np.r_[0.0, np.cumsum(hlen)] / max(hlen.sum(), 1e-12)
            # arc fraction → position in human bone units (k + alpha along bone k)
            units = np.interp(u, s, np.arange(n + 1, dtype=float))
            spans = [(units[i], units[i + 1]) for i in range(m)]

        def point(x: float) -> np.ndarray:
            k = min(int(np.floor(x)), n - 1)
            a = x - k
            return (1 - a) * eye[hchain[k]] + a * eye[hchain[k + 1]]

        for (a, b), (x0, x1) in zip(bones, spans):
            mid = min(int(np.floor(0.5 * (x0 + x1))), n - 1)
            links.append(BoneLink(a, b, point(x0), point(x1), hchain[mid], (h, c), tip if a == b else None))
    return links


def yaw_rotation(angle: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` turning by ``angle`` (radians) about +y."""
    angle = np.asarray(angle, float)
    q = np.zeros(angle.shape + (4,))
    q[..., 1] = np.sin(angle / 2)
    q[..., 3] = np.cos(angle / 2)
    return q


def heading(positions: np.ndarray) -> np.ndarray:
    """The performer's facing yaw per frame ``(F,)`` (radians about +y from +z), from the
    hip and shoulder lines (left is ``up × forward``)."""
    p = np.asarray(positions, float)
    across = (p[:, _J["left_hip"]] - p[:, _J["right_hip"]]) + (p[:, _J["left_shoulder"]] - p[:, _J["right_shoulder"]])
    forward = np.cross(across, UP)
    return np.arctan2(forward[:, 0], forward[:, 2])


def typical_keyframe(positions: np.ndarray) -> int:
    """The frame whose pose is closest to the clip's median pose: the default key frame
    for lifted (video) motion.

    Every frame's schema bones are taken in the performer's own heading frame; the
    frame whose unit bone directions are, on average over bones, closest in angle to
    each bone's median direction over the clip is returned. The key frame's pose sets
    every bone's rest offset, so an error in it (a lifted foot pointing backwards, a
    noisy first frame with little temporal context) biases every frame; a typical
    pose is rarely such an outlier. Over ``bench/transfer.py``'s 12 tracked clips this
    lowers the mean whole-pipeline error against frame 0 (13.1° → 11.3° on a humanoid).

    Parameters
    ----------
    positions : (F, 19, 3) float
        Schema joint positions, y up.

    Returns
    -------
    int
    """
    pos = np.asarray(positions, dtype=np.float64)
    child = np.flatnonzero(human.PARENTS >= 0)
    facing = rotations.apply(yaw_rotation(-heading(pos))[:, None], pos)
    bones = facing[:, child] - facing[:, human.PARENTS[child]]
    bones /= np.maximum(np.linalg.norm(bones, axis=-1, keepdims=True), 1e-12)
    median = np.median(bones, axis=0)
    median /= np.maximum(np.linalg.norm(median, axis=-1, keepdims=True), 1e-12)
    distance = np.arccos(np.clip(np.sum(bones * median, axis=-1), -1.0, 1.0)).mean(axis=1)
    return int(np.argmin(distance))


def body_positions(positions: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Schema positions ``(F, 19, 3)`` in the body frame: pelvis at the origin, the
    performer turned to face ``forward`` (the character's facing direction)."""
    pos = np.asarray(positions, dtype=np.float64)
    phi = np.arctan2(forward[0], forward[2])
    return rotations.apply(yaw_rotation(phi - heading(pos))[:, None], pos - pos[:, _J["pelvis"], None])


def rest_keyframe(positions: np.ndarray, character: Skeleton, pairs: list[tuple[str, str]],
                  chains: CharacterChains | None = None) -> int:
    """The frame whose human pose is closest to the character's rest pose: the default
    key frame of both transfers.

    Each mapped character bone's rest direction is compared with its human stretch's
    direction in the body frame (:func:`plan_transfer`'s links); the frame with the
    smallest mean angle, weighted by the character bones' rest lengths, is returned.

    Parameters
    ----------
    positions : (F, 19, 3) float
        Schema joint positions, y up.
    character : Skeleton
    pairs : list of (human joint, character joint)
    chains : CharacterChains, optional
        :func:`detect_chains` result; detected from the skeleton alone if omitted.

    Returns
    -------
    int
    """
    from animacy.retarget.mapping import validate_pairs

    chains = detect_chains(character) if chains is None else chains
    body = body_positions(positions, chains.forward)
    links = plan_transfer(character, validate_pairs(pairs, character, "map"), body[0], chains)
    chords = np.einsum("fjd,lj->fld", body, np.stack([l.end_weights - l.start_weights for l in links]))
    rest_dirs = rest_bones(character, links)
    lengths = np.linalg.norm(rest_dirs, axis=1)
    cos = np.einsum("fld,ld->fl", chords, rest_dirs) / np.maximum(
        np.linalg.norm(chords, axis=-1) * lengths, 1e-12)
    distance = np.arccos(np.clip(cos, -1.0, 1.0)) @ (lengths / max(lengths.sum(), 1e-12))
    return int(np.argmin(distance))


def _kabsch(rest_dirs: np.ndarray, target_dirs: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Rotations ``(F, 4)`` best taking ``rest_dirs (K, 3)`` to ``target_dirs (F, K, 3)``."""
    m = np.einsum("k,fki,kj->fij", weights, target_dirs, rest_dirs)
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u[:, :, 2] *= d[:, None]
    return rotations.from_matrix(u @ vt)


def human_inputs(human_motion) -> tuple[np.ndarray, np.ndarray | None, float | None]:
    """Schema positions ``(F, 19, 3)``, world rotations ``(F, 19, 4)`` or None, and fps
    (None for plain arrays) from a schema-position array or a :class:`Motion`; a mocap
    Motion's positions are in metres (:func:`~animacy.capture.schema.metres_per_unit`)."""
    if isinstance(human_motion, Motion):
        if human_motion.skeleton.names == human.JOINTS:
            rot, pos = human_motion.world()
            return pos, rot, human_motion.fps
        from animacy.capture.schema import metres_per_unit, schema_positions

        metres = metres_per_unit(human_motion.skeleton)
        return metres * schema_positions(human_motion), None, human_motion.fps
    pos = np.asarray(human_motion, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[1:] != (len(human.JOINTS), 3):
        raise InputError("motion", f"human positions have shape {pos.shape}, expected (F, {len(human.JOINTS)}, 3)")
    return pos, None, None


class Retargeter:
    """Motion transfer planned once, applied frame by frame (live mode) or to a clip.

    Everything that depends on the key frame alone (the bone links of
    :func:`plan_transfer`, each link's key-frame direction and rest offset ``Q``, the
    root scale) is computed here once; :meth:`pose` then only does the per-frame steps
    1-4 of the module docstring (except foot locking, which needs the whole clip: see
    :func:`lock_feet_root`). :func:`retarget` is this object applied to every frame.

    Parameters
    ----------
    character : Skeleton
        Target skeleton (y up, any units).
    pairs : list of (human joint, character joint)
        Correspondences; validated here (:func:`animacy.retarget.mapping.validate_pairs`).
    human_key : (19, 3) float
        Schema joint positions at the key frame (its pose matches the character's rest pose).
    chains : CharacterChains, optional
        :func:`detect_chains` result; detected from the skeleton alone if omitted.
    key_rotations : (19, 4) float, optional
        World rotations of the schema joints at the key frame. When given, every
        :meth:`pose` call needs the frame's world rotations too and the bones follow
        the performer's twist; when omitted, each bone takes the shortest rotation.
    scale : float, optional
        Root translation scale; default :func:`root_scale` of ``human_key``.
    transfer : {"direction", "keyframe"}, optional
        Each bone takes the performer's stretch direction, or its change since the key
        frame (module docstring, step 3); default :func:`default_transfer` of the chains.
    reference_heading : float, optional
        The performer's heading (radians about +y from +z, :func:`heading`) at which the
        character faces its own forward direction; default the key frame's, so the
        character faces forward at the key frame and turns as the performer turns from
        there. Motion lifted from a video passes
        :data:`animacy.capture.ground.FACING_CAMERA`: the character then faces the viewer
        whenever the performer faces the camera, as in the video.

    Attributes
    ----------
    links : list of BoneLink
    pairs : list of (str, str)
        The validated pairs.
    """

    def __init__(self, character: Skeleton, pairs: list[tuple[str, str]], human_key: np.ndarray,
                 chains: CharacterChains | None = None, key_rotations: np.ndarray | None = None,
                 scale: float | None = None, transfer: str | None = None, reference_heading: float | None = None):
        from animacy.retarget.mapping import validate_pairs

        if transfer is not None and transfer not in TRANSFERS:
            raise InputError("transfer", f"unknown transfer {transfer!r} (expected one of {', '.join(TRANSFERS)})")

        key = np.asarray(human_key, dtype=np.float64)
        if key.shape != (len(human.JOINTS), 3) or not np.all(np.isfinite(key)):
            raise InputError("keyframe", f"the key pose must be finite with shape ({len(human.JOINTS)}, 3), got {key.shape}")
        self.pairs = validate_pairs(pairs, character, "map")
        self.character = character
        self.chains = detect_chains(character) if chains is None else chains
        self.transfer = default_transfer(self.chains) if transfer is None else transfer
        self.twist = key_rotations is not None
        # Body frame: the performer turned to face the character's forward direction.
        self._phi = float(np.arctan2(self.chains.forward[0], self.chains.forward[2]))
        self._psi_key = float(heading(key[None])[0])
        self._psi_reference = self._psi_key if reference_heading is None else float(reference_heading)
        self._pelvis_key = key[_J["pelvis"]]
        to_body = yaw_rotation(self._phi - self._psi_key)
        body_key = rotations.apply(to_body, key - self._pelvis_key)  # (19, 3)

        self.links = plan_transfer(character, self.pairs, body_key, self.chains)
        self._chord_weights = np.stack([l.end_weights - l.start_weights for l in self.links])  # (L, 19)
        self._chord_key = self._chord_weights @ body_key  # (L, 3)
        rest_dirs = rest_bones(character, self.links)  # (L, 3)
        self._q = rotations.between(self._chord_key, rest_dirs)  # key-frame stretch → rest bone
        lengths = np.linalg.norm(rest_dirs, axis=1)
        unit_rest = rest_dirs / np.maximum(lengths, 1e-12)[:, None]
        if self.twist:
            body_rot_key = rotations.multiply(to_body, np.asarray(key_rotations, dtype=np.float64))
            self._sources = np.array([l.source for l in self.links])
            self._source_key_inverse = rotations.inverse(body_rot_key[self._sources])  # (L, 4)
            self._pelvis_key_inverse = rotations.inverse(body_rot_key[_J["pelvis"]])
        else:
            self._pelvis_dirs_key = _pelvis_directions(body_key)

        # Each joint's world rotation is one column of the candidates [link rotations (L),
        # Kabsch fits of joints owning several links (K), root rotation]: its own, or its
        # parent's when it owns no link (rest pose relative to the parent).
        owned: dict[int, list[int]] = {}
        for k, link in enumerate(self.links):
            owned.setdefault(link.owner, []).append(k)
        self._fits = [(np.array(ks), unit_rest[ks], lengths[ks]) for ks in owned.values() if len(ks) > 1]
        fit_column = {j: len(self.links) + i for i, j in enumerate(j for j, ks in owned.items() if len(ks) > 1)}
        root_column = len(self.links) + len(self._fits)
        self._column = np.empty(character.num_joints, dtype=np.int64)
        for j in character.order:
            if j in owned:
                self._column[j] = owned[j][0] if len(owned[j]) == 1 else fit_column[j]
            elif j == character.root:
                self._column[j] = root_column
            else:
                self._column[j] = self._column[character.parents[j]]
        self.scale = root_scale(character, self.chains, key) if scale is None else float(scale)

    def pose(self, positions: np.ndarray, world_rotations: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The character's pose for one frame or a batch of frames.

        Parameters
        ----------
        positions : (19, 3) or (F, 19, 3) float
            Schema joint positions (y up, metres).
        world_rotations : (19, 4) or (F, 19, 4) float, optional
            World rotations of the schema joints; required when the plan was made with
            ``key_rotations``, ignored otherwise.

        Returns
        -------
        rotations : (J, 4) or (F, J, 4) float
            Local joint rotations (xyzw, relative to rest) of the character.
        root : (3,) or (F, 3) float
            Root joint position.
        """
        pos = np.asarray(positions, dtype=np.float64)
        single = pos.ndim == 2
        pos = pos[None] if single else pos
        if pos.ndim != 3 or pos.shape[1:] != (len(human.JOINTS), 3):
            raise InputError("motion", f"human positions have shape {pos.shape}, expected (F, {len(human.JOINTS)}, 3)")
        if not np.all(np.isfinite(pos)):
            raise InputError("motion", "human positions contain NaN or Inf (fill gaps before retargeting)")
        if self.twist:
            if world_rotations is None:
                raise InputError("motion", "this transfer follows twist: world rotations are needed with every pose")
            world_rot = np.asarray(world_rotations, dtype=np.float64).reshape(len(pos), len(human.JOINTS), 4)

        psi = heading(pos)
        to_body = yaw_rotation(self._phi - psi)  # (F, 4)
        pelvis = pos[:, _J["pelvis"]]
        body = rotations.apply(to_body[:, None], pos - pelvis[:, None])  # (F, 19, 3)
        chord = np.einsum("fjd,lj->fld", body, self._chord_weights)  # (F, L, 3)
        if self.twist:
            body_rot = rotations.multiply(to_body[:, None], world_rot)
            change = rotations.multiply(body_rot[:, self._sources], self._source_key_inverse)
            follow = rotations.between(rotations.apply(change, self._chord_key), chord)
            change = rotations.multiply(follow, change)
            root_world = rotations.multiply(body_rot[:, _J["pelvis"]], self._pelvis_key_inverse)
        else:
            change = rotations.between(self._chord_key, chord)
            root_world = _kabsch(self._pelvis_dirs_key, _pelvis_directions(body), np.ones(len(self._pelvis_dirs_key)))
        link_world = rotations.multiply(change, rotations.inverse(self._q))  # (F, L, 4): D Q⁻¹
        if self.transfer == "keyframe":
            link_world = rotations.multiply(self._q, link_world)  # Q D Q⁻¹
        fits = [_kabsch(rest_dirs, rotations.apply(link_world[:, ks], rest_dirs), weights)
                for ks, rest_dirs, weights in self._fits]
        candidates = np.concatenate([link_world, *[f[:, None] for f in fits], root_world[:, None]], axis=1)
        turn = yaw_rotation(psi - self._psi_reference)[:, None]  # the performer's heading from the reference
        world = rotations.multiply(turn, candidates[:, self._column])
        local, _ = self.character.local_pose(world)

        travel = rotations.apply(yaw_rotation(self._phi - self._psi_reference), pelvis - self._pelvis_key)
        root = self.character.rest_positions[self.character.root] + self.scale * travel
        return (local[0], root[0]) if single else (local, root)


def retarget(
    human_motion,
    fps: float | None,
    character: Skeleton,
    pairs: list[tuple[str, str]],
    keyframe: int | None = None,
    chains: CharacterChains | None = None,
    scale: float | None = None,
    twist: bool = True,
    lock_feet: bool = True,
    foot_contacts: np.ndarray | None = None,
    transfer: str | None = None,
    reference_heading: float | None = None,
) -> Motion:
    """Transfer a human motion to a character skeleton.

    Parameters
    ----------
    human_motion : (F, 19, 3) float or Motion
        Schema joint positions (y up, metres), a :class:`Motion` on the schema skeleton
        (its rotations give the twist) or a mocap Motion (mapped with
        :func:`animacy.capture.schema.schema_positions`).
    fps : float or None
        Frame rate; None takes the Motion's.
    character : Skeleton
        Target skeleton (y up, any units).
    pairs : list of (human joint, character joint)
        Correspondences (see :mod:`animacy.retarget.mapping`).
    keyframe : int, optional
        Frame whose human pose corresponds to the character's rest pose (the twist,
        heading and translation reference; in ``"keyframe"`` transfer, the frame at
        which the character is in its rest pose); default :func:`rest_keyframe`.
    chains : CharacterChains, optional
        :func:`detect_chains` result (facing direction, chains); detected from the
        skeleton alone if omitted.
    scale : float, optional
        Root translation scale; default the ratio of leg heights (body heights when
        either side has no legs).
    twist : bool, default True
        Follow the performer's bone twist: from the Motion's rotations, or for positions
        from :func:`animacy.capture.rotations_from_joints.motion_from_positions`. False
        uses the shortest rotation for each bone (no twist).
    lock_feet : bool, default True
        Shift the root so that the character's feet (the ends of chains mapped to the
        human feet) do not slide while the performer's feet are planted
        (:func:`lock_feet_root`) and the lowest planted one stands on the ground
        (:func:`ground_feet`).
    foot_contacts : (F, 2) bool, optional
        The performer's planted feet (left, right), e.g. the lifting stage's
        ``track.meta["foot_contacts"]``; found with
        :func:`animacy.capture.ground.foot_contacts` (ground at y = 0) if omitted.
    transfer : {"direction", "keyframe"}, optional
        See :class:`Retargeter` (default :func:`default_transfer`).
    reference_heading : float, optional
        The performer's heading at which the character faces forward (see
        :class:`Retargeter`); default the key frame's.

    Returns
    -------
    Motion
        On ``character``, ``F`` frames at ``fps``.
    """
    pos, world_rot, motion_fps = human_inputs(human_motion)
    fps = motion_fps if fps is None else fps
    if fps is None:
        raise InputError("fps", "needed for a plain position array")
    frames = len(pos)
    if not np.all(np.isfinite(pos)):
        raise InputError("motion", "human positions contain NaN or Inf (fill gaps before retargeting)")
    if keyframe is None:
        chains = detect_chains(character) if chains is None else chains
        keyframe = rest_keyframe(pos, character, pairs, chains)
    if not 0 <= keyframe < frames:
        raise InputError("keyframe", f"{keyframe} is outside the motion's {frames} frames")
    if twist and world_rot is None:
        from animacy.capture.rotations_from_joints import motion_from_positions

        world_rot = motion_from_positions(pos, fps).world()[0]
    plan = Retargeter(character, pairs, pos[keyframe], chains,
                      None if world_rot is None else world_rot[keyframe], scale, transfer, reference_heading)
    local, root = plan.pose(pos, world_rot)
    motion = place_ik_targets(Motion(character, local, root, fps), plan.links)
    feet, columns = foot_joints(plan.pairs, character)
    if lock_feet and feet:
        if foot_contacts is None:
            from animacy.capture.ground import foot_contacts as find_contacts

            foot_contacts = find_contacts(pos, fps)
        contacts = np.asarray(foot_contacts, bool)
        if contacts.shape != (frames, 2):
            raise InputError("foot contacts", f"have shape {contacts.shape}, expected ({frames}, 2)")
        planted = contacts[:, columns]
        motion = ground_feet(lock_feet_root(motion, feet, planted), feet, planted)
    return motion


def place_ik_targets(motion: Motion, links: list[BoneLink]) -> Motion:
    """IK targets carried at the end of their leaf bones.

    A link from a leaf joint to an IK target elsewhere in the hierarchy
    (:func:`animacy.retarget.naming.ik_target`: RobotExpressive's feet, children of its
    root) turns the leaf; the target, which the leaf's rotation does not move, is put
    where the leaf's bone ends (per-frame offsets from its parent) and turns with the
    leaf, so the foot it skins stays on the shin.

    Parameters
    ----------
    motion : Motion
        The transfer's motion (the targets at their rest offsets).
    links : list of BoneLink
        :attr:`Retargeter.links`.

    Returns
    -------
    Motion
        ``motion`` itself when no link ends at an IK target.
    """
    skeleton = motion.skeleton
    targets = [(l.owner, l.child) for l in links if ik_target(skeleton, l.owner, l.child)]
    if not targets:
        return motion
    world_rot, world_pos = motion.world()
    rest = skeleton.rest_positions
    offsets = (np.broadcast_to(skeleton.offsets(), world_pos.shape) if motion.offsets is None else motion.offsets).copy()
    local = motion.rotations.copy()
    for leaf, target in targets:
        parent = int(skeleton.parents[target])
        to_parent = rotations.inverse(world_rot[:, parent])  # (F, 4)
        end = world_pos[:, leaf] + rotations.apply(world_rot[:, leaf], rest[target] - rest[leaf])
        offsets[:, target] = rotations.apply(to_parent, end - world_pos[:, parent])
        local[:, target] = rotations.multiply(to_parent, world_rot[:, leaf])
    return Motion(skeleton, rotations.normalize(local), motion.root_positions, motion.fps, offsets)


def foot_joints(pairs: list[tuple[str, str]], character: Skeleton) -> tuple[list[int], list[int]]:
    """Character joints mapped to the human feet (toe tips), or to the ankles on a side
    with no foot pair (a leg ending at its ankle), and the matching contact columns (0
    left, 1 right)."""
    feet, columns = [], []
    for column, side in enumerate(("left", "right")):
        ends = [c for h, c in pairs if h == f"{side}_foot"] or [c for h, c in pairs if h == f"{side}_ankle"]
        feet += [character.index(c) for c in ends]
        columns += [column] * len(ends)
    return feet, columns


def lock_feet_root(motion: Motion, feet: list[int], contacts: np.ndarray) -> Motion:
    """Root-level foot locking: no planted foot slides.

    Between two frames in which a foot is planted, the root moves horizontally by minus
    that foot's slide (the mean slide when several feet are planted), so planted feet
    stay put and the character travels by its own strides. Rotations, heights and bone
    lengths are untouched.

    Parameters
    ----------
    motion : Motion
    feet : list of int
        Foot joints of ``motion.skeleton``.
    contacts : (F, len(feet)) bool
        Planted flags per frame and foot.

    Returns
    -------
    Motion
    """
    pos = motion.world_positions()[:, feet]  # (F, K, 3)
    planted = contacts[1:] & contacts[:-1]  # (F-1, K)
    slide = np.diff(pos, axis=0)
    slide[..., 1] = 0.0
    count = planted.sum(axis=1)
    mean_slide = np.einsum("fk,fkd->fd", planted, slide) / np.maximum(count, 1)[:, None]
    shift = np.vstack([np.zeros((1, 3)), -np.cumsum(mean_slide, axis=0)])
    return Motion(motion.skeleton, motion.rotations, motion.root_positions + shift, motion.fps, motion.offsets)


def ground_feet(motion: Motion, feet: list[int], contacts: np.ndarray) -> Motion:
    """Vertical root correction: the lowest planted foot stands on the ground.

    The ground is the height of the lowest of ``feet`` in the rest pose. In every frame
    in which a foot is planted the root moves vertically so that the lowest planted
    foot is at that height; between such frames (a jump, a stride with no contact
    found) the correction is interpolated linearly, and held before the first and after
    the last. No foot is left below the ground. Rotations and horizontal positions are
    untouched.

    Parameters
    ----------
    motion : Motion
    feet : list of int
        Foot joints of ``motion.skeleton``.
    contacts : (F, len(feet)) bool
        Planted flags per frame and foot.

    Returns
    -------
    Motion
    """
    ground = float(motion.skeleton.rest_positions[feet, 1].min())
    heights = motion.world_positions()[:, feet, 1]  # (F, K)
    planted = np.asarray(contacts, bool)
    lowest = np.where(planted, heights, np.inf).min(axis=1)
    some = np.isfinite(lowest)
    frames = np.arange(motion.num_frames)
    lift = np.interp(frames, frames[some], ground - lowest[some]) if some.any() else np.zeros(motion.num_frames)
    lift = np.maximum(lift, ground - heights.min(axis=1))  # never below the ground
    root = motion.root_positions.copy()
    root[:, 1] += lift
    return Motion(motion.skeleton, motion.rotations, root, motion.fps, motion.offsets)


def root_scale(character: Skeleton, chains: CharacterChains, human_key: np.ndarray) -> float:
    """Character-to-performer scale for root translation: the ratio of leg heights (hip to
    sole, hind legs for quadrupeds), or of body heights when the character has no legs."""
    rest = character.rest_positions
    legs = [c for c in chains.chains if c.kind in ("leg", "hind_leg", "lower_limb")]
    human_leg = human_key[_J["pelvis"], 1] - 0.5 * (human_key[_J["left_foot"], 1] + human_key[_J["right_foot"], 1])
    if legs and human_leg > 1e-6:
        char_leg = float(np.mean([rest[c.joints[0], 1] - rest[c.end, 1] for c in legs]))
        if char_leg > 1e-9:
            return char_leg / human_leg
    human_height = float(np.ptp(human_key[:, 1]))
    return float(np.ptp(rest[:, 1])) / max(human_height, 1e-6)


def bone_direction_errors(result: Motion, links: list[BoneLink], human_positions: np.ndarray,
                          forward: np.ndarray, keyframe: int = 0, transfer: str = "keyframe") -> np.ndarray:
    """Angle (degrees) between each mapped character bone and its human stretch, per frame.

    Both directions are taken in their own body's heading frame (the character's turned
    back by the performer's heading change, the performer's turned to face the
    character's ``forward``); for the ``"keyframe"`` transfer the human stretch is then
    carried by its key-frame rest offset (shortest rotation from the key-frame human
    direction to the character's rest direction). It reads the result's forward kinematics and the raw human positions
    only, so it checks the transfer (hierarchy, branch joints, twist handling) from
    outside.

    Returns
    -------
    (F, L) float
        One column per BoneLink.
    """
    pos = np.asarray(human_positions, float)
    world_rotations, char = result.world()
    psi = heading(pos)
    human_dirs = np.stack([np.einsum("fjd,j->fd", pos, l.end_weights - l.start_weights) for l in links], axis=1)  # (F, L, 3)
    rest_dirs = rest_bones(result.skeleton, links)
    char_dirs = np.stack([char[:, l.child] - char[:, l.owner] if l.tip is None else  # a tip turns with its owner
                          rotations.apply(world_rotations[:, l.owner], rest_dirs[k]) for k, l in enumerate(links)], axis=1)
    # Undo the heading change on both, then bring the key-frame human direction to rest.
    phi = np.arctan2(forward[0], forward[2])
    h = rotations.apply(yaw_rotation(phi - psi)[:, None], human_dirs)
    c = rotations.apply(yaw_rotation(-(psi - psi[keyframe]))[:, None], char_dirs)
    expected = h
    if transfer == "keyframe":
        expected = rotations.apply(rotations.between(h[keyframe][None], rest_dirs[None]), h)
    cos = np.sum(expected * c, axis=-1) / np.maximum(np.linalg.norm(expected, axis=-1) * np.linalg.norm(c, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
