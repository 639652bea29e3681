"""Joint-name schemes of human skeletons: which joint is the knee, the wrist, the head.

Motion files and rigged characters name their joints after the tool that made them.
Each :class:`Scheme` lists, for the joints the tracking schema measures directly
(:mod:`animacy.capture.schema`), the joint name in that tool's convention, with ``{S}``
standing for the scheme's side token; the thigh, for example, is

* Mixamo, Ready Player Me and CMU (cgspeed) BVH: ``LeftUpLeg`` (``mixamorig:LeftUpLeg``);
* CMU 131 BVH: ``LeftHip`` (and ``LeftShoulder`` is the upper arm);
* Character Creator: ``CC_Base_L_Thigh`` (``CC_Base_L_Calf``, ``CC_Base_L_Upperarm``…);
* Unreal mannequin: ``thigh_l`` (``calf_l``, ``ball_l``, ``upperarm_l``…);
* Unity humanoid and VRM humanoid bone names: ``LeftUpperLeg`` / ``leftUpperLeg``;
* VRoid: ``J_Bip_L_UpperLeg``; Rigify: ``DEF-thigh.L``; Blender-style: ``UpperLeg.L``.

Names are compared without a namespace prefix (``mixamorig:``, ``Armature|``) and
without regard to case, so Unity's ``LeftUpperLeg`` and VRM's ``leftUpperLeg`` are one
scheme. :func:`motion_joints` finds the joints of a human motion (all of them are
needed); :func:`name_pairs` gives a rigged character's correspondences from its names.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from animacy.errors import InputError
from animacy.skeleton import Skeleton

UP = np.array([0.0, 1.0, 0.0])

#: The schema parts a scheme names, per side (left and right) and central.
SIDE_PARTS = ("hip", "knee", "ankle", "toe", "shoulder", "elbow", "wrist")
CENTRAL_PARTS = ("head",)


@dataclass(frozen=True)
class Scheme:
    """One naming convention.

    Attributes
    ----------
    name : str
        What the user is told (``"Character Creator"``).
    sides : (str, str)
        The left and right token that replaces ``{S}`` in ``parts``.
    parts : dict of str to tuple of str
        Candidate names of each part of :data:`SIDE_PARTS` and :data:`CENTRAL_PARTS`, in
        order of preference.
    """

    name: str
    sides: tuple[str, str]
    parts: dict[str, tuple[str, ...]]

    def candidates(self, part: str, side: str | None = None) -> tuple[str, ...]:
        """The names of ``part`` on ``side`` (``"left"``/``"right"``, None for central parts)."""
        token = "" if side is None else self.sides[0 if side == "left" else 1]
        return tuple(name.replace("{S}", token) for name in self.parts[part])


SCHEMES: tuple[Scheme, ...] = (
    Scheme("Mixamo / Ready Player Me / CMU", ("Left", "Right"), {
        "hip": ("{S}UpLeg",), "knee": ("{S}Leg",), "ankle": ("{S}Foot",), "toe": ("{S}ToeBase", "{S}Toe"),
        "shoulder": ("{S}Arm",), "elbow": ("{S}ForeArm",), "wrist": ("{S}Hand",), "head": ("Head",)}),
    Scheme("CMU 131", ("Left", "Right"), {
        "hip": ("{S}Hip",), "knee": ("{S}Knee",), "ankle": ("{S}Ankle",), "toe": ("{S}Toe",),
        "shoulder": ("{S}Shoulder",), "elbow": ("{S}Elbow",), "wrist": ("{S}Wrist",), "head": ("Head",)}),
    Scheme("Character Creator", ("L", "R"), {
        "hip": ("CC_Base_{S}_Thigh",), "knee": ("CC_Base_{S}_Calf",), "ankle": ("CC_Base_{S}_Foot",),
        "toe": ("CC_Base_{S}_ToeBase",), "shoulder": ("CC_Base_{S}_Upperarm",), "elbow": ("CC_Base_{S}_Forearm",),
        "wrist": ("CC_Base_{S}_Hand",), "head": ("CC_Base_Head",)}),
    Scheme("Unreal mannequin", ("l", "r"), {
        "hip": ("thigh_{S}",), "knee": ("calf_{S}",), "ankle": ("foot_{S}",), "toe": ("ball_{S}",),
        "shoulder": ("upperarm_{S}",), "elbow": ("lowerarm_{S}",), "wrist": ("hand_{S}",), "head": ("head",)}),
    Scheme("Unity / VRM humanoid", ("Left", "Right"), {
        "hip": ("{S}UpperLeg",), "knee": ("{S}LowerLeg",), "ankle": ("{S}Foot",), "toe": ("{S}Toes",),
        "shoulder": ("{S}UpperArm",), "elbow": ("{S}LowerArm",), "wrist": ("{S}Hand",), "head": ("Head",)}),
    Scheme("VRoid", ("L", "R"), {
        "hip": ("J_Bip_{S}_UpperLeg",), "knee": ("J_Bip_{S}_LowerLeg",), "ankle": ("J_Bip_{S}_Foot",),
        "toe": ("J_Bip_{S}_ToeBase",), "shoulder": ("J_Bip_{S}_UpperArm",), "elbow": ("J_Bip_{S}_LowerArm",),
        "wrist": ("J_Bip_{S}_Hand",), "head": ("J_Bip_C_Head",)}),
    Scheme("Rigify", ("L", "R"), {
        "hip": ("DEF-thigh.{S}",), "knee": ("DEF-shin.{S}",), "ankle": ("DEF-foot.{S}",), "toe": ("DEF-toe.{S}",),
        "shoulder": ("DEF-upper_arm.{S}",), "elbow": ("DEF-forearm.{S}",), "wrist": ("DEF-hand.{S}",),
        "head": ("DEF-spine.006",)}),
    Scheme("Blender .L/.R", ("L", "R"), {
        "hip": ("UpperLeg.{S}", "Thigh.{S}"), "knee": ("LowerLeg.{S}", "Shin.{S}"), "ankle": ("Foot.{S}",),
        "toe": ("Toe.{S}", "Toes.{S}"), "shoulder": ("UpperArm.{S}",), "elbow": ("LowerArm.{S}", "Forearm.{S}"),
        "wrist": ("Hand.{S}",), "head": ("Head",)}),
)


def bare_name(name: str) -> str:
    """A joint name without a namespace prefix, lower case (``mixamorig:LeftArm`` → ``leftarm``)."""
    return name.rsplit(":", 1)[-1].rsplit("|", 1)[-1].lower()


def _lookup(skeleton: Skeleton) -> dict[str, int]:
    index: dict[str, int] = {}
    for j, name in enumerate(skeleton.names):
        index.setdefault(bare_name(name), j)
    return index


def _required_keys() -> list[tuple[str, str, str | None]]:
    """``(key, part, side)`` of every part a motion needs: ``("left_knee", "knee", "left")``."""
    keys = [(f"{side}_{part}", part, side) for side in ("left", "right") for part in SIDE_PARTS]
    return keys + [(part, part, None) for part in CENTRAL_PARTS]


def scheme_joints(skeleton: Skeleton, scheme: Scheme) -> dict[str, int]:
    """The joints of ``skeleton`` that ``scheme`` names: ``{"left_knee": j, …, "head": j}``
    (schema-style keys, parts not found left out)."""
    index = _lookup(skeleton)
    found: dict[str, int] = {}
    for key, part, side in _required_keys():
        j = next((index[n.lower()] for n in scheme.candidates(part, side) if n.lower() in index), None)
        if j is not None:
            found[key] = j
    return found


def motion_joints(skeleton: Skeleton, source: str = "motion") -> tuple[Scheme, dict[str, int]]:
    """The scheme of a human motion's skeleton and its joints for every schema part.

    Parameters
    ----------
    skeleton : Skeleton
        A mocap skeleton (BVH, or a glTF/FBX clip's).
    source : str
        Named in the error.

    Returns
    -------
    (Scheme, dict)
        The first scheme that names every part of :data:`SIDE_PARTS` on both sides and
        :data:`CENTRAL_PARTS`, and ``{"left_hip": j, …, "head": j}``.

    Raises
    ------
    InputError
        When no scheme fits: the schemes looked for and, for the closest, the names
        missing.
    """
    keys = _required_keys()
    best: tuple[Scheme, dict[str, int]] | None = None
    for scheme in SCHEMES:
        found = scheme_joints(skeleton, scheme)
        if len(found) == len(keys):
            return scheme, found
        if best is None or len(found) > len(best[1]):
            best = (scheme, found)
    closest, found = best
    missing = [closest.candidates(part, side)[0] for key, part, side in keys if key not in found]
    raise InputError(source, f"joint names follow no known human scheme (looked for {'; '.join(s.name for s in SCHEMES)}); "
                             f"the closest, {closest.name}, lacks {', '.join(missing)}")


def _is_ancestor(skeleton: Skeleton, ancestor: int, joint: int) -> bool:
    while joint >= 0:
        if joint == ancestor:
            return True
        joint = int(skeleton.parents[joint])
    return False


def ik_target(skeleton: Skeleton, leaf: int, joint: int) -> bool:
    """True when ``joint`` is an IK target at the end of the leaf bone ``leaf``: ``leaf``
    has no child to point its bone at and ``joint`` is not below it (RobotExpressive's
    feet hang off its root while its shins end nowhere; the shin's bone runs from the
    knee to the foot target, which moves with it)."""
    return not skeleton.children(leaf) and not _is_ancestor(skeleton, leaf, joint) \
        and not _is_ancestor(skeleton, joint, leaf)


def _common_ancestor(skeleton: Skeleton, a: int, b: int) -> int:
    while not _is_ancestor(skeleton, a, b):
        a = int(skeleton.parents[a])
    return a


def end_site(skeleton: Skeleton, joint: int) -> int:
    """The joint's only child when that child is a leaf (a toe's end site), else the joint."""
    children = skeleton.children(joint)
    return children[0] if len(children) == 1 and not skeleton.children(children[0]) else joint


def named_joints(skeleton: Skeleton) -> dict[str, int] | None:
    """The joints a rigged humanoid's names give (``{"left_hip": j, …, "head": j}``, as
    :func:`scheme_joints`), from the first scheme that names both arms (shoulder,
    elbow), both legs (knee) and the head; None when none does.

    Along each limb (shoulder → elbow → wrist, hip → knee → ankle → toe) a joint that is
    not below the one before it (a pole or IK target parented elsewhere) is dropped with
    the rest of that limb, unless the joint before it is a leaf (:func:`ik_target`:
    RobotExpressive's feet, at the end of its leaf shins); a missing wrist is the elbow's
    child that best continues the upper arm (a hand of palm bones with no hand joint).
    """
    needed = [f"{s}_{p}" for s in ("left", "right") for p in ("shoulder", "elbow", "knee")] + ["head"]
    found = next((f for f in (scheme_joints(skeleton, scheme) for scheme in SCHEMES) if all(k in f for k in needed)),
                 None)
    if found is None:
        return None
    rest = skeleton.rest_positions
    for side in ("left", "right"):
        elbow, shoulder = found[f"{side}_elbow"], found[f"{side}_shoulder"]
        children = skeleton.children(elbow)
        if f"{side}_wrist" not in found and children:
            upper = rest[elbow] - rest[shoulder]
            found[f"{side}_wrist"] = max(children, key=lambda c: np.dot(rest[c] - rest[elbow], upper)
                                         / max(np.linalg.norm(rest[c] - rest[elbow]), 1e-12))
        for limb in (("shoulder", "elbow", "wrist"), ("hip", "knee", "ankle", "toe")):
            keys = [f"{side}_{part}" for part in limb]
            for before, key in zip(keys, keys[1:]):
                if key in found and (before not in found or not (_is_ancestor(skeleton, found[before], found[key])
                                                                 or ik_target(skeleton, found[before], found[key]))):
                    del found[key]
    return found


def name_pairs(skeleton: Skeleton) -> list[tuple[str, str]] | None:
    """A rigged humanoid's correspondences from its joint names (:func:`named_joints`),
    or None when its names follow no scheme.

    Pairs: per side the shoulder, elbow, wrist, knee, ankle and foot (the toe's end
    site when it has one, as the schema's toe tip; the thigh is the knee chain's first
    bone, from the root); the head; the chest, taken as the joint where both shoulders'
    chains meet.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    list of (schema joint, character joint) or None
    """
    found = named_joints(skeleton)
    if found is None:
        return None
    names = skeleton.names
    pairs: list[tuple[str, str]] = []
    for side in ("left", "right"):
        for part in ("shoulder", "elbow", "wrist", "knee", "ankle", "toe"):
            j = found.get(f"{side}_{part}")
            if j is not None:
                pairs.append((f"{side}_foot", names[end_site(skeleton, j)]) if part == "toe"
                             else (f"{side}_{part}", names[j]))
    chest = _common_ancestor(skeleton, found["left_shoulder"], found["right_shoulder"])
    if chest != skeleton.root and _is_ancestor(skeleton, chest, found["head"]):
        pairs.append(("chest", names[chest]))
    pairs.append(("head", names[found["head"]]))
    return pairs


def named_forward(skeleton: Skeleton, pairs: list[tuple[str, str]]) -> np.ndarray:
    """The horizontal unit direction a named character faces: left (from its right
    shoulder and knee to its left ones, in the rest pose) is ``up × forward``."""
    rest = skeleton.rest_positions
    joint = {h: skeleton.index(c) for h, c in pairs}
    across = sum(rest[joint[f"left_{p}"]] - rest[joint[f"right_{p}"]] for p in ("shoulder", "knee"))
    forward = np.cross(across, UP)
    forward[1] = 0.0
    return forward / max(np.linalg.norm(forward), 1e-12)
