"""The 19 tracking-schema joints from a motion-capture skeleton.

Truth for the tracker has to be defined the way the detector's output is mapped
(:mod:`animacy.capture.landmarks`), or every comparison carries a definition bias.
The skeleton's joints are found by their names in any common scheme (CMU, Mixamo,
Character Creator, Unreal, Unity/VRM, VRoid, Rigify: :mod:`animacy.retarget.naming`);
the schema joints are then:

=================  ===========================================================
schema joint       mocap joints (Mixamo / CMU 131 names)
=================  ===========================================================
``left_hip``       ``LeftUpLeg`` / ``LeftHip`` — the hip joint centre (femoral
                   head), *not* CMU's zero-offset ``LHipJoint`` at the root
``left_knee``      ``LeftLeg`` / ``LeftKnee``
``left_ankle``     ``LeftFoot`` / ``LeftAnkle``
``left_foot``      the toe tip: the end site below ``LeftToeBase`` / ``LeftToe``
                   (the toe joint itself when it has no single end site) — as
                   MediaPipe's ``foot_index`` landmark
``left_shoulder``  ``LeftArm`` / ``LeftShoulder`` — the shoulder joint centre
                   (in CMU 131 files ``LeftShoulder`` is the humerus head and
                   ``LeftCollar`` the clavicle; in Mixamo files ``LeftArm`` is)
``left_elbow``     ``LeftForeArm`` / ``LeftElbow``
``left_wrist``     ``LeftHand`` / ``LeftWrist``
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

from animacy.human import JOINTS
from animacy.motion import Motion
from animacy.retarget.naming import end_site, motion_joints
from animacy.skeleton import Skeleton

#: Default fraction from the ``Head`` joint to its end site at which the ears lie.
HEAD_FRACTION = 0.75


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
        A mocap skeleton with joint names in a scheme of :mod:`animacy.retarget.naming`,
        or the schema's.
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
        When the names follow no known scheme (the schemes looked for and the names
        missing).
    """
    count = skeleton.num_joints
    m = np.zeros((len(JOINTS), count))
    if all(name in skeleton.names for name in JOINTS):
        for s, name in enumerate(JOINTS):
            m[s, skeleton.names.index(name)] = 1.0
        return m

    _, joint = motion_joints(skeleton)
    row = {name: np.zeros(count) for name in JOINTS}
    for side in ("left", "right"):
        for part in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist"):
            row[f"{side}_{part}"][joint[f"{side}_{part}"]] = 1.0
        row[f"{side}_foot"][end_site(skeleton, joint[f"{side}_toe"])] = 1.0
    row["pelvis"] = 0.5 * (row["left_hip"] + row["right_hip"])
    row["neck"] = 0.5 * (row["left_shoulder"] + row["right_shoulder"])
    row["spine"] = row["pelvis"] + (row["neck"] - row["pelvis"]) / 3.0
    row["chest"] = row["pelvis"] + 2.0 * (row["neck"] - row["pelvis"]) / 3.0
    head = joint["head"]
    top = _leaf_child(skeleton, head)
    row["head"][head] += 1.0 if top is None else 1.0 - head_fraction
    if top is not None:
        row["head"][top] += head_fraction
    for s, name in enumerate(JOINTS):
        m[s] = row[name]
    return m


def metres_per_unit(skeleton: Skeleton) -> float:
    """The length unit of a human mocap skeleton, from its stature: 1 (metres), 0.01
    (centimetres, as Character Creator's BVH) or 0.001 (millimetres), whichever brings the
    rest pose's height (head to lowest toe, :func:`schema_matrix`) nearest 1.7 m."""
    rest = schema_matrix(skeleton) @ skeleton.rest_positions
    height = max(float(np.ptp(rest[:, 1])), 1e-9)
    exponent = min((0, 2, 3), key=lambda e: abs(np.log10(height / 1.7) - e))
    return 10.0 ** -exponent


def schema_positions(motion: Motion, head_fraction: float = HEAD_FRACTION) -> np.ndarray:
    """World positions of the 19 schema joints (:data:`animacy.human.JOINTS`).

    Parameters
    ----------
    motion : Motion
        A mocap motion (e.g. from :func:`animacy.io.bvh.read_bvh`) whose skeleton has
        joint names in a known scheme (:func:`schema_matrix`).
    head_fraction : float, default 0.75
        See :func:`schema_matrix`.

    Returns
    -------
    (F, 19, 3) float
        Schema joint positions in the motion's world frame and units.
    """
    m = schema_matrix(motion.skeleton, head_fraction)
    return np.einsum("sj,fjd->fsd", m, motion.world_positions())
