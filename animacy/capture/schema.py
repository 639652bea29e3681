"""The 19 tracking-schema joints from a motion-capture skeleton.

Truth for the tracker has to be defined the way the detector's output is mapped
(:mod:`animacy.capture.landmarks`), or every comparison carries a definition bias.
For a BVH skeleton the schema joints are:

=================  ===========================================================
schema joint       mocap joints (first name found wins; CMU 131 names first)
=================  ===========================================================
``left_hip``       ``LeftHip`` / ``LeftUpLeg`` — the hip joint centre (femoral
                   head), *not* CMU's zero-offset ``LHipJoint`` at the root
``left_knee``      ``LeftKnee`` / ``LeftLeg``
``left_ankle``     ``LeftAnkle`` / ``LeftFoot``
``left_foot``      the toe tip: the end site below ``LeftToe`` / ``LeftToeBase``
                   (the toe joint itself when the file has no end site) — as
                   MediaPipe's ``foot_index`` landmark
``left_shoulder``  ``LeftArm`` / ``LeftShoulder`` — the shoulder joint centre
                   (in CMU files ``LeftShoulder`` is the humerus head and
                   ``LeftCollar`` the clavicle; in Mixamo files ``LeftArm`` is)
``left_elbow``     ``LeftElbow`` / ``LeftForeArm``
``left_wrist``     ``LeftWrist`` / ``LeftHand``
``pelvis``         midpoint of the two hip joints (CMU's ``Hips`` root sits
                   about 10 cm higher and is not used)
``neck``           midpoint of the two shoulder joints
``spine``          1/3 of the way from ``pelvis`` to ``neck``
``chest``          2/3 of the way from ``pelvis`` to ``neck``
``head``           the midpoint of the ears: ``Head + head_fraction ·
                   (head end − Head)``; in CMU files ``Head`` is the base of the
                   skull and its end site lies at eye level (0.93 of the
                   subject's 1.55 m stature), so 0.75 of the way is ear level
=================  ===========================================================

Right joints mirror the left ones. "left" is the performer's left. A skeleton that
already uses the schema names maps to itself.
"""
from __future__ import annotations

import numpy as np

from animacy.errors import InputError
from animacy.human import JOINTS
from animacy.motion import Motion
from animacy.skeleton import Skeleton

#: Candidate mocap names of the directly measured schema joints (left side; the right
#: side replaces "Left" by "Right"), in order of preference.
LEFT_CANDIDATES: dict[str, list[str]] = {
    "hip": ["LeftHip", "LeftUpLeg"],
    "knee": ["LeftKnee", "LeftLeg"],
    "ankle": ["LeftAnkle", "LeftFoot"],
    "toe": ["LeftToe", "LeftToeBase"],
    "shoulder": ["LeftArm", "LeftShoulder"],
    "elbow": ["LeftElbow", "LeftForeArm"],
    "wrist": ["LeftWrist", "LeftHand"],
}
HEAD_CANDIDATES = ["Head"]

#: Default fraction from the ``Head`` joint to its end site at which the ears lie.
HEAD_FRACTION = 0.75


def _bare(name: str) -> str:
    """A joint name without a namespace prefix (``mixamorig:LeftArm`` → ``LeftArm``)."""
    return name.rsplit(":", 1)[-1].rsplit("|", 1)[-1]


def _find(skeleton: Skeleton, candidates: list[str]) -> int | None:
    bare = [_bare(n) for n in skeleton.names]
    for name in candidates:
        if name in bare:
            return bare.index(name)
    return None


def _leaf_child(skeleton: Skeleton, joint: int) -> int | None:
    """The first child of ``joint`` that has no children (a BVH end site), if any."""
    for child in skeleton.children(joint):
        if not skeleton.children(child):
            return child
    return None


def schema_matrix(skeleton: Skeleton, head_fraction: float = HEAD_FRACTION) -> np.ndarray:
    """The linear map from a skeleton's joints to the schema joints.

    Parameters
    ----------
    skeleton : Skeleton
        A mocap skeleton with CMU, Mixamo-style or schema joint names.
    head_fraction : float, default 0.75
        Where the ears lie from the ``Head`` joint (0) to its end site (1).

    Returns
    -------
    (19, J) float
        Row ``s`` holds the weights of the skeleton's joints whose weighted sum is
        schema joint ``s`` (rows sum to 1).

    Raises
    ------
    InputError
        When a schema joint has no counterpart in the skeleton.
    """
    count = skeleton.num_joints
    m = np.zeros((len(JOINTS), count))
    if all(name in skeleton.names for name in JOINTS):
        for s, name in enumerate(JOINTS):
            m[s, skeleton.names.index(name)] = 1.0
        return m

    def need(candidates: list[str], what: str) -> int:
        j = _find(skeleton, candidates)
        if j is None:
            raise InputError("motion", f"no joint for the schema's {what} (looked for {', '.join(candidates)})")
        return j

    row = {name: np.zeros(count) for name in JOINTS}
    for side, word in (("left", "Left"), ("right", "Right")):
        names = {part: [c.replace("Left", word) for c in cands] for part, cands in LEFT_CANDIDATES.items()}
        for part in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist"):
            row[f"{side}_{part}"][need(names[part], f"{side} {part}")] = 1.0
        toe = need(names["toe"], f"{side} toe")
        tip = _leaf_child(skeleton, toe)
        row[f"{side}_foot"][toe if tip is None else tip] = 1.0
    row["pelvis"] = 0.5 * (row["left_hip"] + row["right_hip"])
    row["neck"] = 0.5 * (row["left_shoulder"] + row["right_shoulder"])
    row["spine"] = row["pelvis"] + (row["neck"] - row["pelvis"]) / 3.0
    row["chest"] = row["pelvis"] + 2.0 * (row["neck"] - row["pelvis"]) / 3.0
    head = need(HEAD_CANDIDATES, "head")
    top = _leaf_child(skeleton, head)
    row["head"][head] += 1.0 if top is None else 1.0 - head_fraction
    if top is not None:
        row["head"][top] += head_fraction
    for s, name in enumerate(JOINTS):
        m[s] = row[name]
    return m


def schema_positions(motion: Motion, head_fraction: float = HEAD_FRACTION) -> np.ndarray:
    """World positions of the 19 schema joints (:data:`animacy.human.JOINTS`).

    Parameters
    ----------
    motion : Motion
        A mocap motion (e.g. from :func:`animacy.io.bvh.read_bvh`) whose skeleton has
        CMU, Mixamo-style or schema joint names.
    head_fraction : float, default 0.75
        See :func:`schema_matrix`.

    Returns
    -------
    (F, 19, 3) float
        Schema joint positions in the motion's world frame and units.
    """
    m = schema_matrix(motion.skeleton, head_fraction)
    return np.einsum("sj,fjd->fsd", m, motion.world_positions())
