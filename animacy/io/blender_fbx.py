"""Run inside Blender: import a glTF file and export it as FBX (armature, skin, animation,
materials with their textures embedded in the FBX).

    blender -b --factory-startup --python animacy/io/blender_fbx.py -- IN.glb OUT.fbx [FPS]

With ``FPS`` the scene runs at that rate, so the clips are keyed and baked at it (the glTF
importer places keys at the scene's rate, 24 frames/s after a factory reset).

Prints ``RESULT {json}`` with the bone, mesh-vertex, action, image and material counts it
exported and the glTF import and FBX export seconds.
"""
import json
import os
import sys
import time

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses the alias removed in numpy 1.24

import bpy  # noqa: E402

source, target, *rate = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # an empty scene (read_factory_settings: 8x slower)
if rate:
    fps = float(rate[0])
    bpy.context.scene.render.fps = max(1, round(fps))
    bpy.context.scene.render.fps_base = bpy.context.scene.render.fps / fps  # 29.97 = 30 / 1.001
started = time.perf_counter()
bpy.ops.import_scene.gltf(filepath=source, merge_vertices=False)
imported = time.perf_counter()
# The glTF importer packs every image with an empty file path, and the FBX exporter embeds
# one image per path: give each its own name, or all materials share the first texture.
for number, image in enumerate(bpy.data.images):
    if image.packed_file is not None:
        extension = {"JPEG": "jpg", "PNG": "png"}.get(image.file_format, image.file_format.lower())
        image.filepath = f"//textures/{number:03d}_{bpy.path.clean_name(image.name)}.{extension}"
# A base colour factor other than white comes in as a Multiply node between the texture and
# the shader, which the FBX exporter cannot see through: it wrote Soldier's materials with
# their normal maps alone. The texture goes straight to the shader, the factor to the
# shader's colour (FBX's DiffuseColor).
for material in (m for m in bpy.data.materials if m.use_nodes):
    for shader in (n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED"):
        links = shader.inputs["Base Color"].links
        mix = links[0].from_node if links else None
        if mix is None or mix.type not in ("MIX", "MIX_RGB") or getattr(mix, "blend_type", "") != "MULTIPLY":
            continue
        colours = [socket for socket in mix.inputs if socket.type == "RGBA"]
        textures = [socket.links[0].from_socket for socket in colours
                    if socket.links and socket.links[0].from_node.type == "TEX_IMAGE"]
        factors = [socket.default_value for socket in colours if not socket.links]
        if len(textures) == 1 and len(factors) == 1:
            material.node_tree.links.new(textures[0], shader.inputs["Base Color"])
            shader.inputs["Base Color"].default_value = factors[0]
# Baking evaluates the scene at every frame of every action; with the armature modifiers
# off the meshes are not deformed each time (samba_dancing with two clips: 81 s -> 9.5 s on
# a loaded machine). The skin is still exported: the exporter takes it from the modifier's
# armature and the vertex groups, not from the evaluated mesh.
for mesh in (o for o in bpy.data.objects if o.type == "MESH"):
    for modifier in mesh.modifiers:
        if modifier.type == "ARMATURE":
            modifier.show_viewport = False
# The exporter makes stacks from object actions only, and bakes every mesh's shape keys
# into each of them as they play. A clip that animates morph weights alone (the glTF
# importer keys them on the mesh's shape keys, no object carrying a clip of its name) was
# dropped: Horse's gallop. Such clips become actions of the mesh object itself, keyed
# through its data's shape keys, in NLA tracks of the clips' names as the importer makes them.
carried = {track.name for o in bpy.data.objects if o.animation_data for track in o.animation_data.nla_tracks}
for mesh in [o for o in bpy.data.objects if o.type == "MESH" and o.data.shape_keys and o.data.shape_keys.animation_data]:
    shape_keys = mesh.data.shape_keys
    tracks = list(shape_keys.animation_data.nla_tracks)
    if not tracks or any(track.name in carried for track in tracks):
        continue  # its clips ride in the stacks of those names (RobotExpressive's face)
    if mesh.animation_data is None:
        mesh.animation_data_create()
    for track in tracks:
        for strip in track.strips:
            clip = bpy.data.actions.new(strip.action.name)
            for curve in strip.action.fcurves:
                copy = clip.fcurves.new(data_path="data.shape_keys." + curve.data_path, index=curve.array_index)
                copy.keyframe_points.add(len(curve.keyframe_points))
                for point, source in zip(copy.keyframe_points, curve.keyframe_points):
                    point.co, point.interpolation = source.co, source.interpolation
            mesh.animation_data.nla_tracks.new().strips.new(track.name, int(strip.frame_start), clip)
            if mesh.animation_data.action is None:
                mesh.animation_data.action = clip
    shape_keys.animation_data_clear()
# The exporter bakes every action onto every object on which all of the action's channels
# resolve: an empty's location/rotation keys resolve on the armature and on every other
# empty, so a character with animated nodes outside its skin (Soldier's three finger tips,
# 4 clips + the new one) came out with 53 stacks, most of them the armature moved by a
# finger's keys. The glTF importer gives each object its own clips as NLA tracks; a
# channel that only that object resolves (a custom property of its own) keeps each of its
# actions to it: 5 stacks for the armature and 4 for each tip.
for number, owner in enumerate(o for o in bpy.data.objects if o.animation_data):
    own = {strip.action for track in owner.animation_data.nla_tracks for strip in track.strips} | {owner.animation_data.action}
    key = f"animacy_clip_owner_{number}"
    owner[key] = 0.0
    for action in own - {None}:
        action.fcurves.new(data_path=f'["{key}"]').keyframe_points.insert(action.frame_range[0], 0.0)
# Two costs of the bake that change nothing written (the clips read back identical):
# every bone asks for its parent at every frame, and the exporter's wrapper looks it up
# again each time by joining names into a key (0.2 s of samba_dancing's 2 s export); and
# each frame re-evaluates the meshes parented to the armature, though their deformation
# is off (0.15 s). Parents are looked up once, and meshes without shape keys (whose
# weights the bake reads) are hidden from the scene while it runs.
try:
    from io_scene_fbx import export_fbx_bin
    from io_scene_fbx.fbx_utils import ObjectWrapper
except ImportError:  # another exporter layout: leave it as it is
    export_fbx_bin = ObjectWrapper = None
if ObjectWrapper is not None and isinstance(getattr(ObjectWrapper, "parent", None), property):
    looked_up = ObjectWrapper.get_parent
    parents = {}

    def cached_parent(wrapper):
        if wrapper not in parents:
            parents[wrapper] = looked_up(wrapper)
        return parents[wrapper]

    ObjectWrapper.get_parent, ObjectWrapper.parent = cached_parent, property(cached_parent)
if export_fbx_bin is not None and hasattr(export_fbx_bin, "fbx_animations"):
    bake = export_fbx_bin.fbx_animations

    def bake_with_meshes_hidden(scene_data):
        hidden = [o for o in bpy.data.objects if o.type == "MESH" and not o.data.shape_keys and not o.hide_viewport]
        for mesh in hidden:
            mesh.hide_viewport = True
        try:
            return bake(scene_data)
        finally:  # shown again before the objects (and their visibility) are written
            for mesh in hidden:
                mesh.hide_viewport = False

    export_fbx_bin.fbx_animations = bake_with_meshes_hidden
bpy.ops.export_scene.fbx(filepath=target, add_leaf_bones=False, bake_anim=True, bake_anim_use_all_actions=True,
                         bake_anim_use_nla_strips=False, path_mode="COPY", embed_textures=True)
exported = time.perf_counter()
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
print("RESULT " + json.dumps({
    "bones": sum(len(a.data.bones) for a in armatures),
    "vertices": sum(len(m.data.vertices) for m in meshes),
    "actions": len(bpy.data.actions),
    "images": len([i for i in bpy.data.images if i.users and i.type == "IMAGE"]),
    "materials": len([m for m in bpy.data.materials if m.users]),
    "import_s": imported - started,
    "export_s": exported - imported,
}))
sys.stdout.flush()
# The files are written and closed; Blender's own exit would first free every mesh and
# F-curve one by one (0.15-0.2 s for samba_dancing).
os._exit(0)
