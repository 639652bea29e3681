"""Schema joint positions → local joint rotations on the human skeleton (swing-twist).

The human skeleton is the 19-joint tracking schema (:data:`animacy.human.JOINTS`,
:data:`animacy.human.PARENTS`) with a **T-pose** rest pose built from nine bone lengths,
in a y-up world frame (metres): the performer faces +z, their left is +x, arms are
horizontal along ±x, legs straight down, the spine straight up, each foot points forward
and :data:`FOOT_PITCH` down. Pelvis, spine, chest and neck lie on one line (as in the
schema, where spine and chest are 1/3 and 2/3 of the way from pelvis to neck), the hip
and shoulder lines are perpendicular to it.

World frames, parents first (bones are aimed from the parent's forward-kinematics
position, so an error the rigid skeleton cannot avoid does not run down the limb):

* pelvis and chest: the rotation that best maps their three children (spine and both
  hips; neck and both shoulders) onto the input (Kabsch), so their twist follows the
  hip and shoulder lines;
* every other joint with a child: its bone (towards the child) matched exactly, the
  twist about it from a *secondary* direction: the sum of the hip and shoulder lines for
  the spine, the elbow's / knee's bend direction for the upper arms and thighs (blended,
  as the limb straightens, into the foot direction for thighs and into the parent's
  frame otherwise), the face direction for the neck when one is given; elbows, knees,
  ankles (and the neck without a face direction) take the parent's frame swung onto the
  bone — no twist relative to the parent, so the twist is consistent frame to frame;
* leaves (head, wrists, feet): identity local rotations.
"""
from __future__ import annotations

import numpy as np

from animacy import human, rotations
from animacy.motion import Motion
from animacy.skeleton import Skeleton

#: Downward pitch of the foot (ankle → toe tip) in the rest pose, radians.
FOOT_PITCH: float = np.radians(27.0)

#: Names of the nine bone lengths that define the skeleton, and the joint pairs that
#: measure each (left and right share a length; ``torso`` is pelvis → neck).
BONE_GROUPS: dict[str, list[tuple[str, str]]] = {
    "torso": [("pelvis", "neck")],
    "neck": [("neck", "head")],
    "shoulder_width": [("left_shoulder", "right_shoulder")],
    "hip_width": [("left_hip", "right_hip")],
    "upper_arm": [("left_shoulder", "left_elbow"), ("right_shoulder", "right_elbow")],
    "forearm": [("left_elbow", "left_wrist"), ("right_elbow", "right_wrist")],
    "thigh": [("left_hip", "left_knee"), ("right_hip", "right_knee")],
    "shin": [("left_knee", "left_ankle"), ("right_knee", "right_ankle")],
    "foot": [("left_ankle", "left_foot"), ("right_ankle", "right_foot")],
}
BONE_NAMES: list[str] = list(BONE_GROUPS)

#: Fraction of a person's stature spanned by ankle joint → ear level (standing):
#: ankle 0.039 H, eye/ear 0.936 H (Drillis & Contini anthropometric proportions).
ANKLE_TO_EAR_OF_STATURE: float = 0.897

_J = {name: k for k, name in enumerate(human.JOINTS)}
_X, _Y, _Z = np.eye(3)


def bone_pairs() -> tuple[np.ndarray, np.ndarray]:
    """Joint index pairs measuring the bone lengths.

    Returns
    -------
    pairs : (P, 2) int
        Schema joint indices (a, b) of each measured pair.
    group : (P,) int
        Index into :data:`BONE_NAMES` of each pair.
    """
    pairs, group = [], []
    for g, name in enumerate(BONE_NAMES):
        for a, b in BONE_GROUPS[name]:
            pairs.append((_J[a], _J[b]))
            group.append(g)
    return np.asarray(pairs), np.asarray(group)


def bone_lengths_from_positions(positions: np.ndarray) -> np.ndarray:
    """Median length of each bone group over frames (left and right pooled).

    Parameters
    ----------
    positions : (F, 19, 3) float
        Schema joints; NaN frames are ignored.

    Returns
    -------
    lengths : (9,) float, in :data:`BONE_NAMES` order.
    """
    pairs, group = bone_pairs()
    d = np.linalg.norm(positions[:, pairs[:, 0]] - positions[:, pairs[:, 1]], axis=-1)  # (F, P)
    return np.array([np.nanmedian(d[:, group == g]) for g in range(len(BONE_NAMES))])


def stature_of(lengths: np.ndarray) -> float:
    """Standing height (metres) of a person with these bone lengths (see
    :data:`ANKLE_TO_EAR_OF_STATURE`)."""
    b = dict(zip(BONE_NAMES, lengths))
    return float((b["shin"] + b["thigh"] + b["torso"] + b["neck"]) / ANKLE_TO_EAR_OF_STATURE)


def human_skeleton(lengths: np.ndarray) -> Skeleton:
    """The schema skeleton in its T-pose rest pose for given bone lengths.

    Parameters
    ----------
    lengths : (9,) float
        Bone lengths in :data:`BONE_NAMES` order (metres).

    Returns
    -------
    Skeleton
        19 joints, :data:`animacy.human.JOINTS` order; the toe tips touch y = 0.
    """
    b = dict(zip(BONE_NAMES, np.asarray(lengths, dtype=float)))
    foot = b["foot"] * np.array([0.0, -np.sin(FOOT_PITCH), np.cos(FOOT_PITCH)])
    pelvis = np.array([0.0, b["thigh"] + b["shin"] - foot[1], 0.0])
    rest = {
        "pelvis": pelvis,
        "spine": pelvis + _Y * b["torso"] / 3,
        "chest": pelvis + _Y * b["torso"] * 2 / 3,
        "neck": pelvis + _Y * b["torso"],
    }
    rest["head"] = rest["neck"] + _Y * b["neck"]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        shoulder = rest["neck"] + sign * _X * b["shoulder_width"] / 2
        rest[f"{side}_shoulder"] = shoulder
        rest[f"{side}_elbow"] = shoulder + sign * _X * b["upper_arm"]
        rest[f"{side}_wrist"] = rest[f"{side}_elbow"] + sign * _X * b["forearm"]
        hip = pelvis + sign * _X * b["hip_width"] / 2
        rest[f"{side}_hip"] = hip
        rest[f"{side}_knee"] = hip - _Y * b["thigh"]
        rest[f"{side}_ankle"] = rest[f"{side}_knee"] - _Y * b["shin"]
        rest[f"{side}_foot"] = rest[f"{side}_ankle"] + foot
    return Skeleton(list(human.JOINTS), human.PARENTS.copy(), np.array([rest[n] for n in human.JOINTS]))


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12), n[..., 0]


def _frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` whose columns are the primary direction, the
    secondary made perpendicular to it, and their cross product."""
    a, _ = _unit(primary)
    b, _ = _unit(secondary - np.sum(secondary * a, axis=-1, keepdims=True) * a)
    return np.stack([a, b, np.cross(a, b)], axis=-1)


def _perpendicular(v: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit component of ``v`` perpendicular to unit ``axis`` and its length / |v|."""
    vu, _ = _unit(v)
    perp = vu - np.sum(vu * axis, axis=-1, keepdims=True) * axis
    return _unit(perp)


def _best_rotation(rest_offsets: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Rotations ``(F, 3, 3)`` taking ``rest_offsets (K, 3)`` closest to ``offsets
    (F, K, 3)`` in least squares (Kabsch)."""
    cov = np.einsum("ki,fkj->fij", rest_offsets, offsets)
    u, _, vt = np.linalg.svd(cov)
    flip = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", u, vt)))
    u[:, :, 2] *= flip[:, None]
    return np.einsum("fij,fjk->fik", u, vt).transpose(0, 2, 1)


def _blend(strong: np.ndarray, weight: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    return weight[..., None] * strong + (1.0 - weight[..., None]) * fallback


#: (joint, rest secondary direction) for joints whose twist comes from the limb's bend;
#: the bend is the component of (grandchild − child) perpendicular to the bone.
_BEND = {
    "left_shoulder": ("left_elbow", "left_wrist", _Z),   # elbow flexion brings the forearm forward
    "right_shoulder": ("right_elbow", "right_wrist", _Z),
    "left_hip": ("left_knee", "left_ankle", -_Z),        # knee flexion swings the shin back
    "right_hip": ("right_knee", "right_ankle", -_Z),
}


def motion_from_positions(
    positions: np.ndarray,
    fps: float,
    skeleton: Skeleton | None = None,
    face_directions: np.ndarray | None = None,
    bend_threshold: float = np.radians(25.0),
) -> Motion:
    """Local rotations that make the schema skeleton follow given joint positions.

    Parameters
    ----------
    positions : (F, 19, 3) float
        Schema joints, y-up world frame, metres, finite.
    fps : float
        Frame rate of the result.
    skeleton : Skeleton, optional
        The rest skeleton (e.g. from :func:`human_skeleton`); by default a T-pose from
        :func:`bone_lengths_from_positions`.
    face_directions : (F, 3) float, optional
        Direction the face points (e.g. ears' midpoint → nose); sets the neck's twist.
        Without it the head keeps the chest's twist.
    bend_threshold : float, default 25°
        Bend angle (radians) of elbow / knee above which the bend fully sets the upper
        limb's twist; below it the twist blends towards the foot direction (thighs)
        or the parent's frame (upper arms), so straight limbs do not spin.

    Returns
    -------
    Motion
        On ``skeleton``; ``world_positions()`` equals ``positions`` for every joint
        whose bone lengths match the skeleton, up to the hip and shoulder lines'
        deviation from perpendicular to the spine (which a rigid T-pose cannot express).
    """
    pos = np.asarray(positions, dtype=np.float64)
    frames = pos.shape[0]
    if skeleton is None:
        skeleton = human_skeleton(bone_lengths_from_positions(pos))
    rest = skeleton.rest_positions
    parents = skeleton.parents
    world = np.tile(np.eye(3), (frames, len(human.JOINTS), 1, 1))

    def rest_to(matrix_cur: np.ndarray, rest_primary: np.ndarray, rest_secondary: np.ndarray) -> np.ndarray:
        return matrix_cur @ _frame(rest_primary, rest_secondary).T

    # Bones are aimed from the joint's forward-kinematics position, not its input
    # position, so an error the rigid skeleton cannot avoid (a hip line not
    # perpendicular to the spine) does not carry down the limb.
    fk = np.empty_like(pos)
    fk[:, skeleton.root] = pos[:, skeleton.root]

    def swung_from_parent(j: int, child: int) -> np.ndarray:
        r_parent = rotations.from_matrix(world[:, parents[j]])
        rest_dir = rest[child] - rest[j]
        swing = rotations.between(rotations.apply(r_parent, rest_dir), pos[:, child] - fk[:, j])
        return rotations.to_matrix(rotations.multiply(swing, r_parent))

    def _place_children(j: int) -> None:
        for c in skeleton.children(j):
            fk[:, c] = fk[:, j] + world[:, j] @ (rest[c] - rest[j])

    hip_line = pos[:, _J["left_hip"]] - pos[:, _J["right_hip"]]
    shoulder_line = pos[:, _J["left_shoulder"]] - pos[:, _J["right_shoulder"]]
    sin_threshold = np.sin(bend_threshold)
    for j in skeleton.order:
        name = skeleton.names[j]
        kids = skeleton.children(j)
        if not kids:
            world[:, j] = world[:, parents[j]]
            continue
        child = kids[0]
        bone = pos[:, child] - fk[:, j]
        if name in ("pelvis", "chest"):
            world[:, j] = _best_rotation(rest[kids] - rest[j], pos[:, kids] - fk[:, j, None])
            _place_children(j)
            continue
        if name == "spine":
            secondary = _unit(hip_line)[0] + _unit(shoulder_line)[0]
            world[:, j] = rest_to(_frame(bone, secondary), _Y, _X)
            _place_children(j)
            continue
        swung = swung_from_parent(j, child)
        rest_bone = rest[child] - rest[j]
        if name == "neck" and face_directions is not None:
            world[:, j] = rest_to(_frame(bone, np.asarray(face_directions, float)), rest_bone, _Z)
        elif name in _BEND:
            mid, tip, rest_bend = _BEND[name]
            axis, _ = _unit(bone)
            bend, amount = _perpendicular(pos[:, _J[tip]] - pos[:, _J[mid]], axis)
            weight = np.clip(amount / sin_threshold, 0.0, 1.0)
            fallback = swung @ rest_bend  # the parent-swung frame's secondary axis
            if name.endswith("_hip"):
                side = name.split("_")[0]
                toe = pos[:, _J[f"{side}_foot"]] - pos[:, _J[f"{side}_ankle"]]
                toe_dir, toe_amount = _perpendicular(toe, axis)
                toe_weight = np.clip(toe_amount / sin_threshold, 0.0, 1.0)
                fallback = _blend(-toe_dir, toe_weight, fallback)  # toes point opposite the knee bend
            world[:, j] = rest_to(_frame(bone, _blend(bend, weight, fallback)), rest_bone, rest_bend)
        else:
            world[:, j] = swung
        _place_children(j)
    local, _ = skeleton.local_pose(rotations.from_matrix(world))
    return Motion(skeleton, local, pos[:, skeleton.root].copy(), fps)
