"""Pose likeness: does the character hold its limbs as the performer does?

Each body's eight limb bones (upper arm, forearm, thigh, shin; left and right) are taken
in that body's own frame: x along its hip line made horizontal (towards its left), y
up, z forward (``x × y``). The likeness error of a bone is the angle between the
performer's and the character's unit directions in their frames, so it does not depend
on where either body stands or which way it faces, nor on bone lengths or rest poses.
"""
from __future__ import annotations

import numpy as np

#: The eight limb bones as (name, from schema joint, to schema joint).
LIMB_BONES: list[tuple[str, str, str]] = [
    (f"{name} {side[0].upper()}", f"{side}_{a}", f"{side}_{b}")
    for name, a, b in (("upper arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"),
                       ("thigh", "hip", "knee"), ("shin", "knee", "ankle"))
    for side in ("left", "right")
]

_UP = np.array([0.0, 1.0, 0.0])


def body_frames(left_hip: np.ndarray, right_hip: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(F, 3, 3)`` whose rows are each frame's body axes x (the hip
    line made horizontal), y (up) and z (forward), from hip positions ``(F, 3)``."""
    x = np.asarray(left_hip, float) - np.asarray(right_hip, float)
    x[:, 1] = 0.0
    x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    y = np.broadcast_to(_UP, x.shape)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def limb_directions(positions: np.ndarray, joints: dict[str, int]) -> np.ndarray:
    """Unit directions ``(F, 8, 3)`` of the :data:`LIMB_BONES` in the body frame.

    Parameters
    ----------
    positions : (F, J, 3) float
        World joint positions, y up.
    joints : dict of str to int
        Schema joint name (``left_hip``, ``left_knee``…) → joint index in ``positions``;
        both hips are required. A bone whose end joints are missing is NaN.
    """
    pos = np.asarray(positions, float)
    frames = body_frames(pos[:, joints["left_hip"]], pos[:, joints["right_hip"]])
    out = np.full((len(pos), len(LIMB_BONES), 3), np.nan)
    for k, (_, a, b) in enumerate(LIMB_BONES):
        if a in joints and b in joints:
            bone = pos[:, joints[b]] - pos[:, joints[a]]
            out[:, k] = np.einsum("fij,fj->fi", frames, bone)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def likeness_errors(human: np.ndarray, character: np.ndarray, character_joints: dict[str, int]) -> np.ndarray:
    """Angle (degrees) between the performer's and the character's limb bones, ``(F, 8)``.

    Parameters
    ----------
    human : (F, 19, 3) float
        Schema joint positions of the performer (:data:`animacy.human.JOINTS`).
    character : (F, J, 3) float
        The character's world joint positions in the same frames.
    character_joints : dict of str to int
        Schema joint → character joint for the hips, knees, ankles, shoulders, elbows
        and wrists; bones without both ends are NaN.
    """
    from animacy.human import JOINTS

    performer = limb_directions(human, {name: j for j, name in enumerate(JOINTS)})
    own = limb_directions(character, character_joints)
    cos = np.clip(np.sum(performer * own, axis=-1), -1.0, 1.0)
    return np.degrees(np.arccos(cos))
