"""Engine-ready human skeletons: the tracked motion under Mixamo, Unreal, Unity or VRM bone names.

A retargeting tool maps bones by name when they follow its own convention, so a BVH/FBX
written with those names (and a T-pose rest, which the schema skeleton of
:func:`animacy.capture.rotations_from_joints.human_skeleton` already has) needs no bone map:

* **mixamo**: ``mixamorig:Hips``, ``Spine``, ``Spine1``, ``Spine2``, ``Neck``, ``Head``,
  ``LeftShoulder``, ``LeftArm``, ``LeftForeArm``, ``LeftHand``, ``LeftUpLeg``, ``LeftLeg``,
  ``LeftFoot``, ``LeftToeBase`` (the body of Mixamo's auto-rigger skeleton, fingers aside);
* **unreal**: the UE4 mannequin's ``root``, ``pelvis``, ``spine_01``-``spine_03``,
  ``neck_01``, ``head``, ``clavicle_l``, ``upperarm_l``, ``lowerarm_l``, ``hand_l``,
  ``thigh_l``, ``calf_l``, ``foot_l``, ``ball_l`` (UE5's IK Retargeter has a preset for it);
* **unity**: ``HumanBodyBones`` names (``Hips``, ``Spine``, ``Chest``, ``LeftUpperArm``…),
  which Unity's humanoid Avatar maps by name;
* **vrm**: VRM humanoid bone names (``hips``, ``leftUpperLeg``…).

The schema has two spine joints between pelvis and neck and no clavicles; where a tool's
skeleton has a bone the schema lacks (Mixamo's ``Spine2`` and ``LeftShoulder``, Unreal's
``spine_03`` and ``clavicle_l``) it is inserted with an identity rotation, which leaves
every joint's world pose unchanged.

Root motion (``--root-motion``): by default the hips carry the translation, as in any
BVH. ``in-place`` keeps only the hips' height; ``root-bone`` adds a ``root`` bone on the
ground under the hips that carries the horizontal translation (Unreal's and Unity's root
motion; the hips keep their height on it, in BVH as position channels holding their
whole local translation, as Blender and MotionBuilder read them); ``object`` puts the horizontal translation on
the armature object, which only FBX (or glTF) can hold: a BVH has no object, so it is
refused for a ``.bvh`` output.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from animacy import rotations
from animacy.errors import InputError
from animacy.motion import Motion
from animacy.skeleton import Skeleton


@dataclass(frozen=True)
class Inserted:
    """A bone of the tool's skeleton that the schema lacks, kept at rest (identity rotation).

    Attributes
    ----------
    name : str
    parent : str
        The (exported) bone it hangs from.
    children : tuple of str
        The (exported) bones re-parented onto it.
    between : (str, str)
        Schema joints; the bone sits ``at`` of the way from the first to the second.
    at : float
    """

    name: str
    parent: str
    children: tuple[str, ...]
    between: tuple[str, str]
    at: float


@dataclass(frozen=True)
class Naming:
    """One tool's human skeleton.

    Attributes
    ----------
    bones : dict of str to str
        Schema joint → the tool's bone name.
    inserted : tuple of Inserted
        Bones the tool has between schema joints, in insertion order.
    required : tuple of str
        The humanoid bones the tool needs (its published list), every one of them exported.
    root : str or None
        A ground-level root bone the tool's skeleton always has (Unreal's ``root``);
        None: one is added only for ``--root-motion root-bone``, named ``root``.
    """

    bones: dict[str, str]
    inserted: tuple[Inserted, ...] = ()
    required: tuple[str, ...] = ()
    root: str | None = None


def _sided(pattern: dict[str, str], left: str, right: str) -> dict[str, str]:
    """Schema joint → bone name for central joints and both sides: ``pattern`` maps schema
    parts (``"shoulder"``, ``"pelvis"``) to names with ``{S}`` for the side token."""
    names = {}
    for part, name in pattern.items():
        if "{S}" in name:
            names[f"left_{part}"] = name.replace("{S}", left)
            names[f"right_{part}"] = name.replace("{S}", right)
        else:
            names[part] = name
    return names


_LIMBS = ("shoulder", "elbow", "wrist", "hip", "knee", "ankle", "foot")


def _limb_names(central: list[str], limbs: list[str]) -> dict[str, str]:
    return dict(zip(["pelvis", "spine", "chest", "neck", "head", *_LIMBS], central + limbs))


#: Unity ``HumanBodyBones`` names of the schema joints.
UNITY: dict[str, str] = _sided(_limb_names(
    ["Hips", "Spine", "Chest", "Neck", "Head"],
    ["{S}UpperArm", "{S}LowerArm", "{S}Hand", "{S}UpperLeg", "{S}LowerLeg", "{S}Foot", "{S}Toes"]), "Left", "Right")


def _mixamo() -> Naming:
    m = "mixamorig:"
    bones = _sided(_limb_names(
        [f"{m}Hips", f"{m}Spine", f"{m}Spine1", f"{m}Neck", f"{m}Head"],
        [f"{m}{{S}}Arm", f"{m}{{S}}ForeArm", f"{m}{{S}}Hand", f"{m}{{S}}UpLeg", f"{m}{{S}}Leg", f"{m}{{S}}Foot",
         f"{m}{{S}}ToeBase"]), "Left", "Right")
    inserted = (Inserted(f"{m}Spine2", f"{m}Spine1", (f"{m}Neck", f"{m}LeftArm", f"{m}RightArm"), ("chest", "neck"), 0.5),
                Inserted(f"{m}LeftShoulder", f"{m}Spine2", (f"{m}LeftArm",), ("neck", "left_shoulder"), 0.25),
                Inserted(f"{m}RightShoulder", f"{m}Spine2", (f"{m}RightArm",), ("neck", "right_shoulder"), 0.25))
    required = tuple(m + n for n in (
        "Hips", "Spine", "Spine1", "Spine2", "Neck", "Head",
        *(f"{s}{b}" for s in ("Left", "Right") for b in ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase"))))
    return Naming(bones, inserted, required)


def _unreal() -> Naming:
    bones = _sided(_limb_names(
        ["pelvis", "spine_01", "spine_02", "neck_01", "head"],
        ["upperarm_{S}", "lowerarm_{S}", "hand_{S}", "thigh_{S}", "calf_{S}", "foot_{S}", "ball_{S}"]), "l", "r")
    inserted = (Inserted("spine_03", "spine_02", ("neck_01", "upperarm_l", "upperarm_r"), ("chest", "neck"), 0.5),
                Inserted("clavicle_l", "spine_03", ("upperarm_l",), ("neck", "left_shoulder"), 0.25),
                Inserted("clavicle_r", "spine_03", ("upperarm_r",), ("neck", "right_shoulder"), 0.25))
    required = ("root", "pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head",
                *(f"{b}_{s}" for s in "lr" for b in ("clavicle", "upperarm", "lowerarm", "hand", "thigh", "calf", "foot", "ball")))
    return Naming(bones, inserted, required, root="root")


def _sides_of(central: tuple[str, ...], sided: tuple[str, ...], left: str, right: str) -> tuple[str, ...]:
    return central + tuple(f"{s}{b}" for s in (left, right) for b in sided)


#: The naming schemes of ``--names``.
NAMINGS: dict[str, Naming] = {
    "mixamo": _mixamo(),
    "unreal": _unreal(),
    # Unity's humanoid Avatar: the 15 bones it cannot do without (Chest, Neck, Toes optional).
    "unity": Naming(UNITY, required=_sides_of(("Hips", "Spine", "Head"),
                                              ("UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot"), "Left", "Right")),
    # VRM 0.x humanoid: its 17 required bones (VRM 1.0 requires a subset: chest and neck optional).
    "vrm": Naming({k: v[0].lower() + v[1:] for k, v in UNITY.items()},
                  required=_sides_of(("hips", "spine", "chest", "neck", "head"),
                                     ("UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot"), "left", "right")),
}

#: The modes of ``--root-motion`` (None: the hips carry the translation).
ROOT_MOTIONS = ("in-place", "root-bone", "object")


@dataclass(frozen=True)
class ExportOptions:
    """``--names`` and ``--root-motion`` of a human BVH/FBX (None: animacy's schema names;
    the hips carry the translation)."""

    names: str | None = None
    root_motion: str | None = None

    @classmethod
    def parse(cls, names: str | None, root_motion: str | None, output: Path | None = None) -> "ExportOptions":
        """Checked options; InputError naming the option (or ``output`` for ``object`` in BVH)."""
        if names is not None and names not in NAMINGS:
            raise InputError("--names", f"unknown naming {names!r}; choose one of {', '.join(NAMINGS)}")
        if root_motion is not None and root_motion not in ROOT_MOTIONS:
            raise InputError("--root-motion", f"unknown mode {root_motion!r}; choose one of {', '.join(ROOT_MOTIONS)}")
        if root_motion == "object" and output is not None and output.suffix.lower() == ".bvh":
            raise InputError(output, "--root-motion object puts the translation on the armature object, which a BVH "
                             "does not have; write .fbx, or use root-bone (a root bone) or in-place")
        return cls(names, root_motion)

    @property
    def root_bone(self) -> str | None:
        """The name of the ground-level root bone the skeleton gets, if any."""
        naming = NAMINGS.get(self.names) if self.names else None
        if naming is not None and naming.root is not None:
            return naming.root
        return "root" if self.root_motion == "root-bone" else None

    def skeleton(self, human: Skeleton) -> Skeleton:
        """The exported skeleton of the schema skeleton ``human`` (T-pose rest)."""
        return self._build(human)[0]

    def moving_joints(self, human: Skeleton) -> list[str]:
        """The non-root joints that translate (the hips below a moving root bone)."""
        if self.root_bone is None:
            return []
        skeleton, where = self._build(human)
        return [skeleton.names[where[human.root]]]

    def _build(self, human: Skeleton) -> tuple[Skeleton, np.ndarray]:
        """The exported skeleton and, per schema joint, its index in it ``(19,)``."""
        naming = NAMINGS[self.names] if self.names else Naming({n: n for n in human.names})
        names = [naming.bones[n] for n in human.names]
        parents = [names[p] if p >= 0 else None for p in human.parents]
        rest = {names[j]: human.rest_positions[j] for j in range(human.num_joints)}
        for bone in naming.inserted:
            a, b = (human.rest_positions[human.index(j)] for j in bone.between)
            rest[bone.name] = (1 - bone.at) * a + bone.at * b
            for child in bone.children:
                parents[names.index(child)] = bone.name
            names.append(bone.name)
            parents.append(bone.parent)
        root = self.root_bone
        if root is not None:
            pelvis = human.rest_positions[human.root]
            rest[root] = np.array([pelvis[0], 0.0, pelvis[2]])  # on the ground under the hips
            parents[names.index(naming.bones[human.names[human.root]])] = root
            names.insert(0, root)
            parents.insert(0, None)
        index = {n: k for k, n in enumerate(names)}
        skeleton = Skeleton(names, np.array([-1 if p is None else index[p] for p in parents]),
                            np.array([rest[n] for n in names]))
        return skeleton, np.array([index[naming.bones[n]] for n in human.names])

    def apply(self, motion: Motion) -> Motion:
        """``motion`` (on the schema skeleton) on the exported skeleton, translation moved
        as :attr:`root_motion` says (``object``: kept on the hips here, see
        :func:`object_translation`)."""
        skeleton, where = self._build(motion.skeleton)
        frames = motion.num_frames
        local = rotations.identity((frames, skeleton.num_joints))
        local[:, where] = motion.rotations
        hips = motion.root_positions.copy()
        horizontal = [0, 2]
        if self.root_motion in ("in-place", "object"):
            hips[:, horizontal] = motion.skeleton.rest_positions[motion.skeleton.root][horizontal]
        root_bone = self.root_bone
        if root_bone is None:
            return Motion(skeleton, local, hips, motion.fps)
        root = np.zeros((frames, 3))
        if self.root_motion == "root-bone":
            root[:, horizontal] = hips[:, horizontal]
        else:
            root[:, horizontal] = skeleton.rest_positions[0][horizontal]
        offsets = np.broadcast_to(skeleton.offsets(), (frames, skeleton.num_joints, 3)).copy()
        offsets[:, where[motion.skeleton.root]] = hips - root
        return Motion(skeleton, local, root, motion.fps, offsets)


def object_translation(motion: Motion) -> np.ndarray:
    """The horizontal travel of the hips ``(F, 3)`` (y = 0) that ``--root-motion object``
    moves from the hips to the armature object (animacy's y-up axes)."""
    travel = motion.root_positions.copy()
    travel[:, [0, 2]] -= motion.skeleton.rest_positions[motion.skeleton.root][[0, 2]]
    travel[:, 1] = 0.0
    return travel
