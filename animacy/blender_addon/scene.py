"""Moving a character out to animacy and its result back onto the same object (``bpy``).

The result is put on the user's own objects, so their materials, modifiers and names are
never touched:

* an **unrigged mesh** keeps its data: it gets the imported armature (parent and an
  Armature modifier) and the imported skin weights as vertex groups, each vertex taking the
  weights of the result's vertex at the same place (animacy keeps the bind pose, so the
  match is exact); the imported mesh and its materials are then deleted;
* a **rigged character** (an armature, or a mesh deformed by one) whose bones the result
  still has (animacy kept the rig) gets the motion baked onto its own armature as a new
  action, bone by bone in world space, whatever rest orientations the importer gave the
  imported bones; with other bones (``--rerig``) its meshes are rebound as unrigged ones.

The scene's frame rate is set to the result's (the video's) and its frame range to the
action's. Works in Blender 3.4 and 4.x (operators and properties present in both).
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

import bpy
import numpy
from mathutils import Matrix, kdtree


class ResultError(Exception):
    """The file cannot be put on the character (reported to the user as one line)."""


# --------------------------------------------------------------------------- the character
def character_armature(obj):
    """The armature that deforms ``obj`` (itself, its Armature modifier's, or None)."""
    if obj.type == "ARMATURE":
        return obj
    for modifier in obj.modifiers:
        if modifier.type == "ARMATURE" and modifier.object is not None:
            return modifier.object
    return None


def character_meshes(obj) -> list:
    """The meshes that make up the character ``obj`` (a mesh, or an armature's meshes)."""
    if obj.type == "MESH":
        return [obj]
    return [child for child in bpy.data.objects if child.type == "MESH" and character_armature(child) == obj]


def export_character(obj, path: str) -> None:
    """Write the character ``obj`` (its meshes and armature) to the ``.glb`` ``path``.

    Raises ResultError when ``obj`` is neither a mesh nor an armature with meshes."""
    meshes = character_meshes(obj)
    if not meshes:
        raise ResultError(f"{obj.name} is not a mesh or an armature with meshes")
    armature = character_armature(obj)
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    for part in meshes + ([armature] if armature is not None else []):
        part.select_set(True)
    _allow_numpy_bool()
    # Modifiers are not applied: the exported vertices are the mesh's own, which is what
    # the weights are matched against on the way back. Only positions (and a rig's skin)
    # go out: normals, UVs and materials would split a vertex per face corner where they
    # differ (a flat-shaded RigNet mesh: 1944 vertices for its 334), which animacy would
    # rig and skin, and the result's mesh and materials are not kept anyway.
    bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True, export_apply=False,
                              export_animations=False, export_skins=armature is not None, export_normals=False,
                              export_texcoords=False, export_materials="NONE")


# --------------------------------------------------------------------------- the result
def apply_result(obj, path: str) -> dict:
    """Put the animacy result ``path`` (``.glb``/``.gltf``, or ``.bvh``) on the character ``obj``.

    Returns a summary: ``armature`` (name), ``bones``, ``action``, ``frames``, ``fps``.
    Raises ResultError when the file cannot be read or has no animated armature."""
    if Path(path).suffix.lower() == ".bvh":
        imported = _import_bvh(path)
    else:
        imported = _import_gltf(path)
    arm = next((o for o in imported if o.type == "ARMATURE"), None)
    action = arm.animation_data.action if arm is not None and arm.animation_data else None
    if action is None:
        _delete(imported)
        raise ResultError(f"{path}: no animated armature in the file")
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    target = character_armature(obj) if obj is not None else None
    name = obj.name if obj is not None else Path(path).stem
    if target is not None and set(arm.data.bones.keys()) <= set(target.data.bones.keys()):
        baked = bake_motion(arm, target, f"{name} animacy")
        _delete(imported)
        arm, action = target, baked
    elif obj is not None and character_meshes(obj):
        sources = [o for o in imported if o.type == "MESH" and o.vertex_groups]
        if not sources:
            _delete(imported)
            raise ResultError(f"{path}: the file has no skinned mesh to take weights from")
        for mesh in character_meshes(obj):
            bind_mesh(mesh, arm, sources)
        _delete([o for o in imported if o is not arm])
        arm.name = f"{name} animacy rig"
        action.name = f"{name} animacy"
    start, end = action.frame_range
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = int(round(start)), int(round(end))
    return {"armature": arm.name, "bones": len(arm.data.bones), "action": action.name,
            "frames": int(round(end - start)) + 1, "fps": fps}


def _import_gltf(path: str) -> list:
    """Import a glTF file at its animation's frame rate; the new objects."""
    try:
        rate = gltf_frame_rate(path)
    except (OSError, ValueError, LookupError, struct.error) as err:
        raise ResultError(f"{path}: not a readable glTF file ({err})") from None
    if rate is not None:
        set_scene_rate(rate)
    _allow_numpy_bool()
    before = set(bpy.data.objects)
    try:
        bpy.ops.import_scene.gltf(filepath=path)
    except RuntimeError as err:
        _delete([o for o in bpy.data.objects if o not in before])
        raise ResultError(f"{path}: {err}") from None
    imported = [o for o in bpy.data.objects if o not in before]
    scene = bpy.context.scene
    if rate is not None and abs(scene.render.fps - rate) > 1e-6:
        # Blender's importer puts time t at frame t × render.fps, ignoring fps_base.
        for o in imported:
            if o.animation_data and o.animation_data.action:
                _scale_keys(o.animation_data.action, rate / scene.render.fps)
    return imported


def _import_bvh(path: str) -> list:
    before = set(bpy.data.objects)
    try:
        bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
    except (RuntimeError, OSError, ValueError) as err:  # the importer's own parse errors are plain exceptions
        _delete([o for o in bpy.data.objects if o not in before])
        raise ResultError(f"{path}: not a readable BVH file ({err})") from None
    return [o for o in bpy.data.objects if o not in before]


def gltf_frame_rate(path: str) -> float | None:
    """Frames per second of the first animation in a ``.glb``/``.gltf`` (its first
    sampler's key times are evenly spaced), or None without animations."""
    data = Path(path).read_bytes()
    if data[:4] == b"glTF":
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            raise ResultError(f"{path}: not a glTF binary (no JSON chunk)")
        gltf = json.loads(data[20:20 + length])
    else:
        gltf = json.loads(data)
    animations = gltf.get("animations") or []
    if not animations or not animations[0].get("samplers"):
        return None
    times = gltf["accessors"][animations[0]["samplers"][0]["input"]]
    span = times["max"][0] - times["min"][0]
    return (times["count"] - 1) / span if times["count"] > 1 and span > 0 else None


def set_scene_rate(rate: float) -> None:
    """Scene frame rate = ``rate`` frames/s (an integer fps and, for rates like 29.97, fps_base)."""
    render = bpy.context.scene.render
    render.fps = max(int(round(rate)), 1)
    render.fps_base = render.fps / rate


def _scale_keys(action, factor: float) -> None:
    for curve in action.fcurves:
        for key in curve.keyframe_points:
            key.co.x *= factor
            key.handle_left.x *= factor
            key.handle_right.x *= factor


# --------------------------------------------------------------------------- skin and motion
def bind_mesh(mesh, arm, sources: list) -> float:
    """Skin ``mesh`` to the armature ``arm`` with the weights of ``sources`` (skinned meshes):
    each vertex takes the vertex groups of the nearest source vertex (world space). Vertex
    groups of bones ``mesh`` was bound to before are replaced. Returns the largest distance
    between a vertex and its source vertex."""
    points, weights = [], []
    for source in sources:
        names = [group.name for group in source.vertex_groups]
        for vertex in source.data.vertices:
            points.append(source.matrix_world @ vertex.co)
            weights.append([(names[g.group], g.weight) for g in vertex.groups])
    tree = kdtree.KDTree(len(points))
    for index, point in enumerate(points):
        tree.insert(point, index)
    tree.balance()
    old = character_armature(mesh)
    for modifier in [m for m in mesh.modifiers if m.type == "ARMATURE"]:
        mesh.modifiers.remove(modifier)
    if old is not None:
        for group in [g for g in mesh.vertex_groups if g.name in old.data.bones]:
            mesh.vertex_groups.remove(group)
    groups = {name: mesh.vertex_groups.get(name) or mesh.vertex_groups.new(name=name) for name in arm.data.bones.keys()}
    farthest = 0.0
    for vertex in mesh.data.vertices:
        _, nearest, distance = tree.find(mesh.matrix_world @ vertex.co)
        farthest = max(farthest, distance)
        for name, weight in weights[nearest]:
            groups[name].add([vertex.index], weight, "REPLACE")
    modifier = mesh.modifiers.new(name="animacy", type="ARMATURE")
    modifier.object = arm
    while mesh.modifiers[0] != modifier:  # deform first, before the mesh's own modifiers
        with bpy.context.temp_override(object=mesh):
            bpy.ops.object.modifier_move_up(modifier=modifier.name)
    world = mesh.matrix_world.copy()
    mesh.parent = arm
    mesh.matrix_world = world
    return farthest


def bake_motion(source, target, name: str):
    """Key ``target``'s bones, over ``source``'s action, to move as ``source``'s bones of the
    same names do in world space (each bone's world motion relative to its rest applied to
    the target bone's rest); bones without a counterpart follow their parent. Returns the
    new action ``name`` on ``target``."""
    scene = bpy.context.scene
    start, end = (int(round(f)) for f in source.animation_data.action.frame_range)
    action = bpy.data.actions.new(name)
    target.animation_data_create().action = action
    to_target = target.matrix_world.inverted() @ source.matrix_world
    rest = {bone.name: bone.matrix_local for bone in target.data.bones}
    for frame in range(start, end + 1):
        scene.frame_set(frame)
        posed: dict[str, Matrix] = {}
        for bone in _parents_first(target.data.bones):
            match = source.pose.bones.get(bone.name)
            parent = bone.parent
            if match is not None:
                motion = to_target @ match.matrix @ match.bone.matrix_local.inverted() @ to_target.inverted()
                posed[bone.name] = motion @ rest[bone.name]
            elif parent is not None:
                posed[bone.name] = posed[parent.name] @ rest[parent.name].inverted() @ rest[bone.name]
            else:
                posed[bone.name] = rest[bone.name]
            relative_rest = rest[parent.name].inverted() @ rest[bone.name] if parent else rest[bone.name]
            relative_pose = posed[parent.name].inverted() @ posed[bone.name] if parent else posed[bone.name]
            pose_bone = target.pose.bones[bone.name]
            pose_bone.matrix_basis = relative_rest.inverted() @ relative_pose
            _key(pose_bone, frame)
    return action


def _parents_first(bones) -> list:
    ordered, pending = [], [b for b in bones if b.parent is None]
    while pending:
        bone = pending.pop()
        ordered.append(bone)
        pending.extend(bone.children)
    return ordered


def _key(pose_bone, frame: int) -> None:
    rotation = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(
        pose_bone.rotation_mode, "rotation_euler")
    group = pose_bone.name
    for path in ("location", rotation, "scale"):
        pose_bone.keyframe_insert(path, frame=frame, group=group)


# --------------------------------------------------------------------------- housekeeping
def _delete(objects: list) -> None:
    """Remove objects with their mesh/armature data and the materials and actions only they used."""
    materials = {slot.material for o in objects for slot in o.material_slots if slot.material is not None}
    actions = {o.animation_data.action for o in objects if o.animation_data and o.animation_data.action}
    for obj in objects:
        data = obj.data
        bpy.data.objects.remove(obj, do_unlink=True)
        if data is not None and data.users == 0:
            if isinstance(data, bpy.types.Mesh):
                bpy.data.meshes.remove(data)
            elif isinstance(data, bpy.types.Armature):
                bpy.data.armatures.remove(data)
    for material in materials:
        if material.users == 0:
            bpy.data.materials.remove(material)
    for action in actions:
        if action.users == 0:
            bpy.data.actions.remove(action)


def _allow_numpy_bool() -> None:
    # Blender 3.4's glTF add-on uses numpy.bool, which numpy 1.24 removed (Debian's
    # Blender runs with the system's newer numpy).
    if "bool" not in vars(numpy):  # not hasattr: numpy 1.24-1.26 warn on the lookup
        numpy.bool = bool
