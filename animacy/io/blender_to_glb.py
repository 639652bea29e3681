"""Run inside Blender: import a binary FBX (7.1 or later) or an OBJ with its MTL and
export it as GLB.

    blender -b --factory-startup --python animacy/io/blender_to_glb.py -- IN.fbx OUT.glb [KEYS.npz]

Meshes, materials with their textures (embedded in the GLB), UVs, vertex colours, the
skin and every action (one glTF animation each) are exported; Blender's FBX importer
converts the file's unit and axes to metres, Y-up. Prints ``RESULT {json}`` with the
texture files Blender could not find (``missing_images``) and the import and export
seconds, or ``{"error": …}`` when the importer refuses the file.

With ``KEYS.npz``, the clips of an armature animated by its bones' F-curve keys alone
(what Blender's FBX importer makes) are not exported by the glTF exporter, which builds
Python objects for every key (samba_dancing's 596-frame clip: 2.7 of its 3.5 s, profiled): the
keys are written to ``KEYS.npz`` as they are (group after group: ``counts`` ``(G,)``
keys each, ``frames`` ``(ΣK,)``, ``values`` flattened ``(ΣK·width,)``, width 3 or 4 by
property) and ``RESULT["bone_keys"]`` lists the groups
(``{"clip", "bone", "property", "interpolation"}``), for
:func:`animacy.io.interchange.add_bone_clips`. ``bone_keys`` is None when the exporter
wrote the clips (a shape-key, object or constrained animation, Bézier keys…).
"""
import json
import os
import sys
import time

import numpy

numpy.bool = bool  # Blender 3.4's glTF add-on uses the alias removed in numpy 1.24

import bpy  # noqa: E402

source, target, *keys_path = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # an empty scene (read_factory_settings: 8x slower)
started = time.perf_counter()
is_fbx = source.lower().endswith(".fbx")
try:
    if is_fbx:
        bpy.ops.import_scene.fbx(filepath=source, use_anim=True, use_image_search=False)
    else:  # one object per OBJ group, as the file names its parts
        bpy.ops.import_scene.obj(filepath=source, use_split_objects=True, use_split_groups=True, use_image_search=False)
except RuntimeError as err:  # the importer's report ("Version 6100 unsupported", …)
    print("RESULT " + json.dumps({"error": str(err).replace("Error: ", "").strip()}))
    sys.exit(0)
imported = time.perf_counter()

# Every armature action becomes its own glTF animation: the FBX importer assigns one
# take and leaves the others unassigned, and the glTF exporter sees only NLA strips.
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
bone_actions = [a for a in bpy.data.actions if any(c.data_path.startswith("pose.bones") for c in a.fcurves)]
if len(armatures) == 1 and len(bone_actions) > 1:
    owner = armatures[0]
    for action in bone_actions:
        owner.animation_data.nla_tracks.new().strips.new(action.name, int(action.frame_range[0]), action)
    owner.animation_data.action = None

# Sampling the clip evaluates the scene at every frame; with the armature modifiers off
# the meshes are not deformed each time (samba_dancing's export: 41 s -> 11 s). The skin is still
# exported: it comes from the vertex groups and the armature parent, not the modifier.
for mesh in (o for o in bpy.data.objects if o.type == "MESH"):
    for modifier in mesh.modifiers:
        if modifier.type == "ARMATURE":
            modifier.show_viewport = False

# A channel with one key (a bone whose scale never changes) makes the exporter sample the
# whole armature frame by frame; a second, equal key at the clip's end lets it write the
# keys as they are (samba_dancing's export 35 s -> 21 s on a loaded machine, same curves
# to 2e-5).
for action in bone_actions:
    end = action.frame_range[1]
    for curve in action.fcurves:
        if len(curve.keyframe_points) == 1 and curve.keyframe_points[0].co[0] != end:
            only = curve.keyframe_points[0]
            curve.keyframe_points.insert(end, only.co[1], options={"FAST"}).interpolation = only.interpolation


#: The pose-bone properties a glTF channel animates, with their component counts, and the
#: key interpolations the exporter writes as they are (Bézier keys it writes as CUBICSPLINE
#: tangents, which these groups leave to it).
CHANNEL_WIDTHS = {"location": 3, "rotation_quaternion": 4, "scale": 3}
INTERPOLATIONS = {bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items[name].value: gltf
                  for name, gltf in (("LINEAR", "LINEAR"), ("CONSTANT", "STEP"))}


def bone_key_groups() -> list[tuple[dict, numpy.ndarray, numpy.ndarray]] | None:
    """The clips of the one armature as key groups ``({"clip", "bone", "property",
    "interpolation"}, frames (K,), values (K, 3 | 4))``: one per animated pose-bone
    property, its F-curves' keys, which are exactly what the glTF exporter writes for that
    channel when it does not sample (keys shared by the components, one interpolation,
    LINEAR or CONSTANT).

    The clips are the exporter's for a single armature: every action with a bone curve,
    the assigned one and the NLA strips' included, by name (case-insensitive). None
    where the exporter would sample or write more than bone channels: several
    armatures, another animated object or shape key, drivers, constraints, curve
    modifiers, curves on the armature object itself, a property with some components
    unkeyed, a single key, keys not shared or not LINEAR/CONSTANT, a non-quaternion
    rotation mode, an action limited to a frame range.
    """
    animated = [o for o in bpy.data.objects
                if o.animation_data is not None and (o.animation_data.action is not None or len(o.animation_data.nla_tracks))]
    if len(armatures) != 1 or animated != armatures or any(k.animation_data is not None for k in bpy.data.shape_keys):
        return None
    armature = armatures[0]
    if armature.animation_data.drivers or any(bone.constraints for bone in armature.pose.bones):
        return None
    clips = {a for a in bone_actions if a.id_root == "OBJECT"}
    clips |= {strip.action for track in armature.animation_data.nla_tracks for strip in track.strips
              if strip.action is not None and not strip.mute}
    if armature.animation_data.action is not None:
        clips.add(armature.animation_data.action)
    groups = []
    for action in sorted((a for a in clips if a.users), key=lambda a: a.name.lower()):
        if action.use_frame_range:
            return None
        curves: dict[tuple[str, str], dict[int, bpy.types.FCurve]] = {}
        for curve in action.fcurves:
            if not len(curve.keyframe_points):
                continue  # the exporter skips empty curves too
            owner, _, prop = curve.data_path.rpartition(".")
            try:
                bone = armature.path_resolve(owner) if owner else None
            except ValueError:  # a bone this armature does not have
                return None
            if not isinstance(bone, bpy.types.PoseBone) or prop not in CHANNEL_WIDTHS or len(curve.modifiers) \
                    or bone.rotation_mode != "QUATERNION":
                return None
            curves.setdefault((bone.name, prop), {})[curve.array_index] = curve
        for (bone, prop), components in curves.items():
            if sorted(components) != list(range(CHANNEL_WIDTHS[prop])):
                return None
            keys, modes = [], set()
            for index in sorted(components):
                points = components[index].keyframe_points
                co = numpy.empty(2 * len(points))
                points.foreach_get("co", co)
                interpolation = numpy.empty(len(points), numpy.int32)
                points.foreach_get("interpolation", interpolation)
                keys.append(co.reshape(-1, 2))
                modes |= set(interpolation.tolist())
            frames = keys[0][:, 0]
            if len(modes) != 1 or modes - INTERPOLATIONS.keys() or len(frames) < 2 or numpy.any(numpy.diff(frames) <= 0) \
                    or any(not numpy.array_equal(k[:, 0], frames) for k in keys):
                return None
            groups.append(({"clip": action.name, "bone": bone, "property": prop,
                            "interpolation": INTERPOLATIONS[modes.pop()]},
                           frames, numpy.stack([k[:, 1] for k in keys], axis=1)))
    return groups


groups = bone_key_groups() if keys_path else None
if groups is not None:  # three arrays, not two per group: an .npz member costs 0.2 ms to read
    numpy.savez(keys_path[0], counts=numpy.array([len(frames) for _, frames, _ in groups], numpy.int64),
                frames=numpy.concatenate([frames for _, frames, _ in groups] or [numpy.empty(0)]),
                values=numpy.concatenate([values.ravel() for _, _, values in groups] or [numpy.empty(0)]))

# An image Blender could not load has no pixels (size 0 x 0); asking for the size loads it.
missing = sorted({image.filepath.replace("\\", "/").rsplit("/", 1)[-1] for image in bpy.data.images
                  if image.source == "FILE" and image.size[0] == 0})
bpy.ops.export_scene.gltf(filepath=target, export_format="GLB", export_image_format="AUTO", export_colors=True,
                          export_skins=True, export_morph=True, export_animations=groups is None, export_nla_strips=True,
                          export_def_bones=False, export_yup=True, export_apply=False,
                          export_force_sampling=False, export_optimize_animation_size=False)
exported = time.perf_counter()
print("RESULT " + json.dumps({
    "missing_images": missing, "import_s": imported - started, "export_s": exported - imported,
    "bone_keys": None if groups is None else [group for group, _, _ in groups],
    "armature": armatures[0].name if armatures else None,
    "seconds_per_frame": 1.0 / bpy.context.scene.render.fps,  # the exporter's time base (it leaves fps_base out)
}))
sys.stdout.flush()
# The files are written and closed; Blender's own exit would first free every mesh and
# F-curve one by one (0.15-0.2 s for samba_dancing).
os._exit(0)
