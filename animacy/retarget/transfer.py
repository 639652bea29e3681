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
3. The key frame's human pose matches the character's rest pose: ``Q`` is the rotation
   from the key frame's human direction of that stretch to the character bone's rest
   direction. The stretch's rotation change since the key frame ``D`` (the human
   joint's rotation change, twist included, corrected to follow the stretch exactly)
   is expressed in the character bone's frame, ``Q D Q⁻¹``, and becomes the world
   rotation of the joint that owns the character bone. A joint owning several mapped
   bones takes the best rotation for all (weighted Kabsch).
4. Unmapped joints keep their rest pose relative to their parent; the root turns with the
   performer's heading and tilts with the pelvis; the root moves with the pelvis, scaled
   by the ratio of leg heights (or body heights for legless characters), and while the
   performer's feet are planted it is shifted so the character's feet do not slide.

Only rotations change, so the character's bone lengths are exactly its rest lengths.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from animacy import human, rotations
from animacy.errors import InputError
from animacy.motion import Motion
from animacy.retarget.chains import UP, CharacterChains, detect_chains, is_link, joint_clusters
from animacy.skeleton import Skeleton

_J = {name: i for i, name in enumerate(human.JOINTS)}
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
    """

    owner: int
    child: int
    start_weights: np.ndarray
    end_weights: np.ndarray
    source: int
    pair: tuple[str, str]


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
    rest = skeleton.rest_positions
    links: list[BoneLink] = []
    eye = np.eye(len(human.JOINTS))
    for h, c in pairs:
        hchain = _human_chain(_J[h], human_stop - {_J[h]})
        cchain = _character_chain(skeleton, skeleton.index(c), char_stop - {skeleton.index(c)}, chains)
        bones = [(cchain[i - 1], cchain[i]) for i in range(1, len(cchain)) if not is_link(skeleton, cchain[i])]
        if not bones:
            raise InputError("map", f"character joint {c!r} ends a chain with no bones (it sits on its parent)")
        n, m = len(hchain) - 1, len(bones)
        if n == m:
            spans = [(float(i), float(i + 1)) for i in range(m)]  # in human bone units
        else:
            clen = np.array([np.linalg.norm(rest[b] - rest[a]) for a, b in bones])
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
            links.append(BoneLink(a, b, point(x0), point(x1), hchain[mid], (h, c)))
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


def _kabsch(rest_dirs: np.ndarray, target_dirs: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Rotations ``(F, 4)`` best taking ``rest_dirs (K, 3)`` to ``target_dirs (F, K, 3)``."""
    m = np.einsum("k,fki,kj->fij", weights, target_dirs, rest_dirs)
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u[:, :, 2] *= d[:, None]
    return rotations.from_matrix(u @ vt)


def human_inputs(human_motion) -> tuple[np.ndarray, np.ndarray | None, float | None]:
    """Schema positions ``(F, 19, 3)``, world rotations ``(F, 19, 4)`` or None, and fps
    (None for plain arrays) from a schema-position array or a :class:`Motion`."""
    if isinstance(human_motion, Motion):
        if human_motion.skeleton.names == human.JOINTS:
            rot, pos = human_motion.world()
            return pos, rot, human_motion.fps
        from animacy.capture.schema import schema_positions

        return schema_positions(human_motion), None, human_motion.fps
    pos = np.asarray(human_motion, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[1:] != (len(human.JOINTS), 3):
        raise InputError("motion", f"human positions have shape {pos.shape}, expected (F, {len(human.JOINTS)}, 3)")
    return pos, None, None


def retarget(
    human_motion,
    fps: float | None,
    character: Skeleton,
    pairs: list[tuple[str, str]],
    keyframe: int = 0,
    chains: CharacterChains | None = None,
    scale: float | None = None,
    twist: bool = True,
    lock_feet: bool = True,
    foot_contacts: np.ndarray | None = None,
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
    keyframe : int, default 0
        Frame whose human pose corresponds to the character's rest pose.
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
        (:func:`lock_feet_root`).
    foot_contacts : (F, 2) bool, optional
        The performer's planted feet (left, right), e.g. the lifting stage's
        ``track.meta["foot_contacts"]``; found with
        :func:`animacy.capture.ground.foot_contacts` (ground at y = 0) if omitted.

    Returns
    -------
    Motion
        On ``character``, ``F`` frames at ``fps``.
    """
    from animacy.retarget.mapping import validate_pairs

    pos, world_rot, motion_fps = human_inputs(human_motion)
    fps = motion_fps if fps is None else fps
    if fps is None:
        raise InputError("fps", "needed for a plain position array")
    frames = len(pos)
    if not np.all(np.isfinite(pos)):
        raise InputError("motion", "human positions contain NaN or Inf (fill gaps before retargeting)")
    if not 0 <= keyframe < frames:
        raise InputError("keyframe", f"{keyframe} is outside the motion's {frames} frames")
    pairs = validate_pairs(pairs, character, "map")
    if chains is None:
        chains = detect_chains(character)
    if twist and world_rot is None:
        from animacy.capture.rotations_from_joints import motion_from_positions

        world_rot = motion_from_positions(pos, fps).world()[0]

    # Body frame: the performer turned to face the character's forward direction.
    psi = heading(pos)
    phi = np.arctan2(chains.forward[0], chains.forward[2])
    to_body = yaw_rotation(phi - psi)  # (F, 4)
    pelvis = pos[:, _J["pelvis"]]
    body = rotations.apply(to_body[:, None], pos - pelvis[:, None])  # (F, 19, 3)
    body_rot = rotations.multiply(to_body[:, None], world_rot) if world_rot is not None else None

    links = plan_transfer(character, pairs, body[keyframe], chains)
    rest = character.rest_positions
    count = character.num_joints
    owner_targets: dict[int, list[tuple[np.ndarray, np.ndarray, float]]] = {}
    owner_single: dict[int, np.ndarray] = {}
    for link in links:
        chord = np.einsum("fjd,j->fd", body, link.end_weights - link.start_weights)
        rest_dir = rest[link.child] - rest[link.owner]
        q = rotations.between(chord[keyframe], rest_dir)
        if body_rot is not None:
            change = rotations.multiply(body_rot[:, link.source], rotations.inverse(body_rot[keyframe, link.source]))
            follow = rotations.between(rotations.apply(change, chord[keyframe]), chord)
            change = rotations.multiply(follow, change)
        else:
            change = rotations.between(chord[keyframe], chord)
        world = rotations.multiply(rotations.multiply(q, change), rotations.inverse(q))
        length = float(np.linalg.norm(rest_dir))
        owner_targets.setdefault(link.owner, []).append((rest_dir / max(length, 1e-12), rotations.apply(world, rest_dir / max(length, 1e-12)), length))
        owner_single[link.owner] = world

    if body_rot is not None:
        root_world = rotations.multiply(body_rot[:, _J["pelvis"]], rotations.inverse(body_rot[keyframe, _J["pelvis"]]))
    else:
        kids = _HUMAN_CHILDREN[_J["pelvis"]]
        dirs = body[:, kids]
        root_world = _kabsch(dirs[keyframe] / np.linalg.norm(dirs[keyframe], axis=-1, keepdims=True),
                             dirs / np.linalg.norm(dirs, axis=-1, keepdims=True), np.ones(len(kids)))

    world = np.empty((frames, count, 4))
    for j in character.order:
        if j in owner_targets:
            targets = owner_targets[j]
            if len(targets) == 1:
                world[:, j] = owner_single[j]
            else:
                r = np.stack([t[0] for t in targets])
                t = np.stack([t[1] for t in targets], axis=1)
                world[:, j] = _kabsch(r, t, np.array([t_[2] for t_ in targets]))
        elif j == character.root:
            world[:, j] = root_world
        else:
            world[:, j] = world[:, character.parents[j]]
    turn = yaw_rotation(psi - psi[keyframe])[:, None]  # the performer's heading change
    world = rotations.multiply(turn, world)
    local = world.copy()
    nonroot = character.parents >= 0
    local[:, nonroot] = rotations.multiply(rotations.inverse(world[:, character.parents[nonroot]]), world[:, nonroot])
    local = rotations.normalize(local)

    if scale is None:
        scale = root_scale(character, chains, pos[keyframe])
    travel = rotations.apply(yaw_rotation(phi - psi[keyframe]), pelvis - pelvis[keyframe])
    root = rest[character.root] + scale * travel
    motion = Motion(character, local, root, fps)
    feet = {p[0].split("_")[0]: character.index(p[1]) for p in pairs if p[0] in ("left_foot", "right_foot")}
    if lock_feet and feet:
        if foot_contacts is None:
            from animacy.capture.ground import foot_contacts as find_contacts

            foot_contacts = find_contacts(pos, fps)
        contacts = np.asarray(foot_contacts, bool)
        if contacts.shape != (frames, 2):
            raise InputError("foot contacts", f"have shape {contacts.shape}, expected ({frames}, 2)")
        columns = {"left": 0, "right": 1}
        motion = lock_feet_root(motion, list(feet.values()), contacts[:, [columns[side] for side in feet]])
    return motion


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
                          forward: np.ndarray, keyframe: int = 0) -> np.ndarray:
    """Angle (degrees) between each mapped character bone and its human stretch, per frame.

    Both directions are taken in their own body's heading frame (the character's turned
    back by the performer's heading change, the performer's turned to face the
    character's ``forward``); the human stretch is then carried by its key-frame rest
    offset (shortest rotation from the key-frame human direction to the character's rest
    direction). It reads the result's forward kinematics and the raw human positions
    only, so it checks the transfer (hierarchy, branch joints, twist handling) from
    outside.

    Returns
    -------
    (F, L) float
        One column per BoneLink.
    """
    pos = np.asarray(human_positions, float)
    char = result.world_positions()
    rest = result.skeleton.rest_positions
    psi = heading(pos)
    human_dirs = np.stack([np.einsum("fjd,j->fd", pos, l.end_weights - l.start_weights) for l in links], axis=1)  # (F, L, 3)
    char_dirs = np.stack([char[:, l.child] - char[:, l.owner] for l in links], axis=1)
    rest_dirs = np.stack([rest[l.child] - rest[l.owner] for l in links])
    # Undo the heading change on both, then bring the key-frame human direction to rest.
    phi = np.arctan2(forward[0], forward[2])
    h = rotations.apply(yaw_rotation(phi - psi)[:, None], human_dirs)
    c = rotations.apply(yaw_rotation(-(psi - psi[keyframe]))[:, None], char_dirs)
    align = rotations.between(h[keyframe][None], rest_dirs[None])
    expected = rotations.apply(align, h)
    cos = np.sum(expected * c, axis=-1) / np.maximum(np.linalg.norm(expected, axis=-1) * np.linalg.norm(c, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
