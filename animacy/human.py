"""The human skeleton of the tracking schema: joint names, parents and bone groups.

"left" is the performer's left. The tree is rooted at the pelvis; the spine runs
pelvis → spine → chest → neck → head, arms hang from the chest, legs from the pelvis.
"""
from __future__ import annotations

import numpy as np

#: Joint names of the tracking output schema, in schema order.
JOINTS: list[str] = [
    "pelvis", "spine", "chest", "neck", "head",
    "left_shoulder", "left_elbow", "left_wrist",
    "right_shoulder", "right_elbow", "right_wrist",
    "left_hip", "left_knee", "left_ankle",
    "right_hip", "right_knee", "right_ankle",
    "left_foot", "right_foot",
]

#: Parent of each schema joint (None for the root).
PARENT: dict[str, str | None] = {
    "pelvis": None, "spine": "pelvis", "chest": "spine", "neck": "chest", "head": "neck",
    "left_shoulder": "chest", "left_elbow": "left_shoulder", "left_wrist": "left_elbow",
    "right_shoulder": "chest", "right_elbow": "right_shoulder", "right_wrist": "right_elbow",
    "left_hip": "pelvis", "left_knee": "left_hip", "left_ankle": "left_knee",
    "right_hip": "pelvis", "right_knee": "right_hip", "right_ankle": "right_knee",
    "left_foot": "left_ankle", "right_foot": "right_ankle",
}

#: Parent indices in schema order, ``(19,)``.
PARENTS: np.ndarray = np.array([-1 if PARENT[n] is None else JOINTS.index(PARENT[n]) for n in JOINTS])

#: The four symmetric limb pairs of the paper's repulsive edges, as (left bone, right bone),
#: each bone a (from joint, to joint) pair of schema names.
SYMMETRIC_LIMBS: list[tuple[tuple[str, str], tuple[str, str]]] = [
    (("left_shoulder", "left_elbow"), ("right_shoulder", "right_elbow")),  # upper arms
    (("left_elbow", "left_wrist"), ("right_elbow", "right_wrist")),  # lower arms
    (("left_hip", "left_knee"), ("right_hip", "right_knee")),  # upper legs
    (("left_knee", "left_ankle"), ("right_knee", "right_ankle")),  # lower legs
]


def mirror_name(name: str) -> str:
    """The left/right counterpart of a schema joint name (itself for central joints)."""
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


#: For each schema joint, the index of its mirror joint, ``(19,)``.
MIRROR: np.ndarray = np.array([JOINTS.index(mirror_name(n)) for n in JOINTS])
