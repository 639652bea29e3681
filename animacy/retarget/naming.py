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


def named_joints(skeleton: Skeleton, humanoid: dict[str, str] | None = None) -> dict[str, int] | None:
    """The joints a rigged humanoid's names give (``{"left_hip": j, …, "head": j}``, as
    :func:`scheme_joints`), from the first scheme that names both arms (shoulder,
    elbow), both legs (knee) and the head; None when none does. With a VRM file's
    ``humanoid`` map (VRM bone name → joint name, :attr:`animacy.asset.CharacterAsset.humanoid`)
    its bones are known whatever they are called (:func:`humanoid_view`).

    Along each limb (shoulder → elbow → wrist, hip → knee → ankle → toe) a joint that is
    not below the one before it (a pole or IK target parented elsewhere) is dropped with
    the rest of that limb, unless the joint before it is a leaf (:func:`ik_target`:
    RobotExpressive's feet, at the end of its leaf shins); a missing wrist is the elbow's
    child that best continues the upper arm (a hand of palm bones with no hand joint).
    """
    if humanoid:
        skeleton = humanoid_view(skeleton, humanoid)  # the same joints and tree: indices hold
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


def humanoid_view(skeleton: Skeleton, humanoid: dict[str, str]) -> Skeleton:
    """``skeleton`` with the joints of a VRM humanoid map (VRM bone name → joint name)
    called by their VRM bone names, which the Unity / VRM scheme reads; another joint
    whose name is one of those gets a ``~`` appended."""
    bone_of = {joint: bone for bone, joint in humanoid.items()}
    taken = {bare_name(bone) for bone in humanoid}
    names = [bone_of.get(n) or (n + "~" if bare_name(n) in taken else n) for n in skeleton.names]
    return Skeleton(names, skeleton.parents, skeleton.rest_positions)


def name_pairs(skeleton: Skeleton, humanoid: dict[str, str] | None = None) -> list[tuple[str, str]] | None:
    """A rigged humanoid's correspondences from its joint names (:func:`named_joints`),
    or None when its names follow no scheme (or a VRM's ``humanoid`` map, as
    :func:`named_joints` reads it).

    Pairs: per side the shoulder, elbow, wrist, knee, ankle and foot (the toe's end
    site when it has one, as the schema's toe tip; the thigh is the knee chain's first
    bone, from the root); the head; the chest, taken as the joint where both shoulders'
    chains meet.

    Parameters
    ----------
    skeleton : Skeleton
    humanoid : dict of str to str, optional

    Returns
    -------
    list of (schema joint, character joint) or None
    """
    found = named_joints(skeleton, humanoid)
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


# --------------------------------------------------------------------------- --names of a character
@dataclass(frozen=True)
class AddedBone:
    """A humanoid bone the character's skeleton lacks, added at rest: an identity rotation
    and no skin weight, so every joint's world pose stays what it was.

    Attributes
    ----------
    name : str
    parent : str or None
        The (written) joint it hangs from; None: it becomes the root.
    children : tuple of str
        The (written) joints re-parented onto it.
    position : (3,) float
        Its rest position.
    """

    name: str
    parent: str | None
    children: tuple[str, ...]
    position: np.ndarray


@dataclass(frozen=True)
class CharacterNaming:
    """A character skeleton under a tool's bone names (``--names``).

    Attributes
    ----------
    names : list of str, length J
        The written name of each character joint: the tool's bone name for the humanoid
        joints, the joint's own name (made unique) for the others.
    added : tuple of AddedBone
        The tool's bones the character lacks, in the order they are added.
    root : int or None
        The joint (the hips) the skeleton is re-rooted at, when it hung from elsewhere (an
        extracted skeleton rooted in an arm); None: its root stays.
    """

    names: list[str]
    added: tuple[AddedBone, ...] = ()
    root: int | None = None

    def skeleton(self, skeleton: Skeleton) -> Skeleton:
        """``skeleton`` (re-rooted at :attr:`root`) renamed, with the added bones appended
        (indices ``J…``)."""
        if self.root is not None:
            skeleton = rerooted(skeleton, self.root)
        names = list(self.names)
        parents = [names[p] if p >= 0 else None for p in skeleton.parents]
        rest = list(skeleton.rest_positions)
        for bone in self.added:
            for child in bone.children:
                parents[names.index(child)] = bone.name
            names.append(bone.name)
            parents.append(bone.parent)
            rest.append(np.asarray(bone.position, float))
        index = {n: k for k, n in enumerate(names)}
        return Skeleton(names, np.array([-1 if p is None else index[p] for p in parents]), np.array(rest))

    def weights(self, weights):
        """Skin weights ``(V, J)`` with a zero column per added bone ``(V, J + added)``."""
        import scipy.sparse as sp

        return sp.csr_matrix(sp.hstack([weights, sp.csr_matrix((weights.shape[0], len(self.added)))]))

    def motion(self, motion):
        """``motion`` on :meth:`skeleton`: the added bones at rest, the same world pose for
        every joint (a new root stays at rest and the old root's travel becomes its offset)."""
        from animacy import rotations
        from animacy.motion import Motion

        skeleton = self.skeleton(motion.skeleton)
        if self.root is not None:
            motion = rerooted_motion(motion, rerooted(motion.skeleton, self.root))
        frames, count = motion.num_frames, motion.skeleton.num_joints
        local = rotations.identity((frames, skeleton.num_joints))
        local[:, :count] = motion.rotations
        if motion.offsets is None and not self.added:
            return Motion(skeleton, local, motion.root_positions, motion.fps)
        rest = skeleton.offsets()
        offsets = np.broadcast_to(rest, (frames, skeleton.num_joints, 3)).copy()
        if motion.offsets is not None:
            offsets[:, :count] = motion.offsets
            for bone in self.added:  # a bone added between a joint and its child takes that much of the child's offset
                for child in bone.children:
                    offsets[:, skeleton.index(child)] -= rest[skeleton.index(bone.name)]
        root = motion.root_positions
        if skeleton.root >= count:  # a new root: it stays at rest, the old root travels on it
            root = np.broadcast_to(skeleton.rest_positions[skeleton.root], (frames, 3)).copy()
            offsets[:, motion.skeleton.root] = motion.root_positions - root
        return Motion(skeleton, local, root, motion.fps, offsets)


def rerooted(skeleton: Skeleton, joint: int) -> Skeleton:
    """``skeleton`` hanging from ``joint``: the parent links between its root and ``joint``
    reversed, every other link, name and rest position as they were."""
    parents = skeleton.parents.copy()
    path = [joint]
    while parents[path[-1]] >= 0:
        path.append(int(parents[path[-1]]))
    parents[joint] = -1
    for child, parent in zip(path, path[1:]):
        parents[parent] = child
    return Skeleton(skeleton.names, parents, skeleton.rest_positions)


def rerooted_motion(motion, skeleton: Skeleton):
    """``motion`` on ``skeleton``, the same joints under other parents (:func:`rerooted`):
    every joint keeps its world rotation and position, so the skin moves as before; a
    bone whose parent changed carries per-frame offsets where the two ends turn apart."""
    from animacy.motion import Motion

    world_rot, world_pos = motion.world()
    local, offsets = skeleton.local_pose(world_rot, world_pos)
    return Motion(skeleton, local, world_pos[:, skeleton.root], motion.fps, offsets)


def _solid(skeleton: Skeleton, joint: int) -> int:
    """The joint, or the nearest ancestor that is a real bone's joint (RigNet's duplicate
    links and zero-length offsets sit where their parent is)."""
    from animacy.retarget.chains import is_link

    while is_link(skeleton, joint):
        joint = int(skeleton.parents[joint])
    return joint


def _between(skeleton: Skeleton, top: int, below: int) -> list[int]:
    """The real joints strictly between ``top`` and its descendant ``below``, top first."""
    from animacy.retarget.chains import is_link

    path = []
    joint = int(skeleton.parents[below])
    while joint != top:
        if not is_link(skeleton, joint):
            path.append(joint)
        joint = int(skeleton.parents[joint])
    return path[::-1]


def _humanoid_joints(skeleton: Skeleton, chains, names: str, humanoid: dict[str, str] | None = None) -> tuple[dict[str, int], bool]:
    """Schema-style joints of a humanoid (``left_knee``, ``pelvis``, ``chest``, ``head``…)
    and whether they came from the joints' names (or a VRM ``humanoid`` map); InputError
    when it is no biped."""
    from animacy.retarget.mapping import chain_limb_joints

    named = named_joints(skeleton, humanoid)
    if named is not None:
        joints = {k.replace("_toe", "_foot"): j for k, j in named.items()}
    elif chains.body == "biped":
        joints = chain_limb_joints(skeleton, chains)
        head = chains.of_kind("head")
        if head:
            joints["head"] = head[0].end
    else:
        raise InputError("--names", f"the character is not a humanoid biped (its body: {chains.body}), so it has no "
                                    f"human bones to name after {names}")
    limbs = [f"{s}_{p}" for s in ("left", "right") for p in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")]
    missing = [k for k in [*limbs, "head"] if k not in joints]
    if missing:
        raise InputError("--names", f"found no {', '.join(k.replace('_', ' ') for k in missing)} joint in the "
                                    f"character's skeleton (a limb of fewer than three joints has none) to name after {names}")
    joints["pelvis"] = _solid(skeleton, _common_ancestor(skeleton, joints["left_hip"], joints["right_hip"]))
    return joints, named is not None


def _chest(skeleton: Skeleton, joints: dict[str, int], names: str) -> int:
    """Where the arms meet, on the path from the pelvis to the head; InputError otherwise."""
    chest = _solid(skeleton, _common_ancestor(skeleton, joints["left_shoulder"], joints["right_shoulder"]))
    pelvis, head = joints["pelvis"], joints["head"]
    if chest in (pelvis, head) or not _is_ancestor(skeleton, pelvis, chest) or not _is_ancestor(skeleton, chest, head):
        raise InputError("--names", f"the character's arms, legs and head do not hang from a spine (hips below the "
                                    f"chest below the head) to name after {names}")
    return chest


def character_naming(skeleton: Skeleton, chains, names: str, can_add: bool = True,
                     humanoid: dict[str, str] | None = None) -> CharacterNaming:
    """The tool bone names of a humanoid character's joints (``--names mixamo|unreal|unity|vrm``).

    The limbs are the joints the names give (:func:`named_joints`, a rigged character), else
    a biped's detected arm and leg chains (:func:`~animacy.retarget.mapping.chain_limb_joints`).
    Along the centre: the pelvis is where the legs meet, the chest where the arms meet
    (the tool's last spine bone: ``Spine2``, ``spine_03``, ``Chest``), the spine bones the
    joints between them from the pelvis up, the neck the first joint above the chest,
    the head the named head (or, for an extracted skeleton, the joint below the head
    chain's tip when there are three or more, else its tip); a clavicle is the joint
    before the shoulder, above the chest. Other joints keep their names (a ``_2`` suffix
    where one is taken). A new skeleton that does not hang from its hips (an extracted one
    rooted in an arm) is re-rooted there (:func:`rerooted`), since the tools expect the
    hips at the top.

    Parameters
    ----------
    skeleton : Skeleton
    chains : CharacterChains
        :func:`animacy.retarget.chains.detect_chains` of ``skeleton`` (its ``body``).
    names : str
        A key of :data:`animacy.io.bone_names.NAMINGS`.
    can_add : bool, default True
        Add the tool's bones the skeleton lacks (:class:`AddedBone`: a spine or neck
        bone, a clavicle, a toe ahead of the ankle, Unreal's ``root`` under the pelvis).
        False for a character file's own skin, whose joint nodes are only renamed: a
        required bone it lacks is then the error.
    humanoid : dict of str to str, optional
        A VRM file's humanoid map (VRM bone name → joint name): its limbs whatever the
        joints are called (:func:`humanoid_view`).

    Raises
    ------
    InputError
        ``--names``: an unknown naming, a character that is not a humanoid biped, or (not
        ``can_add``) one that lacks a required bone, saying which.
    """
    from animacy.io.bone_names import NAMINGS, ExportOptions

    ExportOptions.parse(names, None)  # an unknown naming
    naming = NAMINGS[names]
    joints, from_names = _humanoid_joints(skeleton, chains, names, humanoid)
    pelvis = joints["pelvis"]
    root = None
    if can_add and not all(_is_ancestor(skeleton, pelvis, j) for j in joints.values()):
        root, skeleton = pelvis, rerooted(skeleton, pelvis)  # tools need the hips at the top
    chest = _chest(skeleton, joints, names)
    rest = skeleton.rest_positions
    written: dict[int, str] = {pelvis: naming.bones["pelvis"]}
    added: list[AddedBone] = []

    # Spine: the joints between the pelvis and the chest, then the chest as the last spine bone.
    spine_names = [naming.bones["spine"], naming.bones["chest"],
                   *(b.name for b in naming.inserted if b.between == ("chest", "neck"))]
    between = _between(skeleton, pelvis, chest)
    written.update(zip(between, spine_names[:-1]))
    written[chest] = spine_names[-1]
    below = rest[between[len(spine_names) - 2] if len(between) >= len(spine_names) - 1 else
                 (between[-1] if between else pelvis)]
    lacking = spine_names[len(between):-1]
    parent = skeleton.names[int(skeleton.parents[chest])]
    for k, name in enumerate(lacking, 1):
        added.append(AddedBone(name, parent, (skeleton.names[chest],),
                               below + k / (len(lacking) + 1) * (rest[chest] - below)))
        parent = name

    # Neck and head.
    head = joints["head"]
    above = _between(skeleton, chest, head)
    if not from_names and above:  # an extracted head chain: its tip is the top of the head
        neck, head = above[0], (above[-1] if len(above) >= 2 else head)
    else:
        neck = above[0] if above else None
    written[head] = naming.bones["head"]
    if neck is not None and neck != head:
        written[neck] = naming.bones["neck"]
    else:
        added.append(AddedBone(naming.bones["neck"], skeleton.names[int(skeleton.parents[head])],
                               (skeleton.names[head],), 0.5 * (rest[chest] + rest[head])))

    # Limbs, clavicles and toes.
    clavicles = {b.between[1]: b.name for b in naming.inserted if b.between[0] == "neck"}
    ground = rest[:, 1].min()
    for side in ("left", "right"):
        for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle", "foot"):
            if f"{side}_{part}" in joints:
                written[joints[f"{side}_{part}"]] = naming.bones[f"{side}_{part}"]
        shoulder = joints[f"{side}_shoulder"]
        clavicle = clavicles.get(f"{side}_shoulder")
        if clavicle is not None:
            before = _between(skeleton, chest, shoulder)
            if before:
                written[before[-1]] = clavicle
            else:
                added.append(AddedBone(clavicle, skeleton.names[int(skeleton.parents[shoulder])],
                                       (skeleton.names[shoulder],), 0.5 * (rest[chest] + rest[shoulder])))
        if f"{side}_foot" not in joints:  # a toe on the ground ahead of the ankle, a quarter shin long
            ankle, knee = joints[f"{side}_ankle"], joints[f"{side}_knee"]
            toe = rest[ankle] + 0.25 * np.linalg.norm(rest[ankle] - rest[knee]) * np.asarray(chains.forward, float)
            toe[1] = ground
            added.append(AddedBone(naming.bones[f"{side}_foot"], skeleton.names[ankle], (), toe))
    if naming.root is not None:
        if pelvis != skeleton.root:
            written[skeleton.root] = naming.root
        else:
            added.append(AddedBone(naming.root, None, (skeleton.names[pelvis],),
                                   np.array([rest[pelvis][0], ground, rest[pelvis][2]])))

    out = [written.get(j) for j in range(skeleton.num_joints)]
    taken = set(filter(None, out)) | {b.name for b in added}
    for j, name in enumerate(out):
        if name is None:
            name = skeleton.names[j]
            k = 1
            while name in taken:
                k += 1
                name = f"{skeleton.names[j]}_{k}"
            out[j] = name
            taken.add(name)
    # Added bones hang from joints by their old names: point them at the written ones.
    renamed = dict(zip(skeleton.names, out))
    added = [AddedBone(b.name, renamed.get(b.parent, b.parent), tuple(renamed[c] for c in b.children), b.position)
             for b in added]
    if not can_add:
        lacking = [b.name for b in added if b.name in naming.required]
        if lacking:
            raise InputError("--names", f"the character's skeleton has no {', '.join(lacking)} (required by {names}) "
                                        "and its own skin is kept; add --rerig to rig it anew with those bones")
        added = []
    return CharacterNaming(out, tuple(added), root)
