"""Run inside Blender: install the animacy add-on zip, animate a mesh with it, report the scene.

    blender -b --factory-startup --python tests/blender_addon_scene.py -- ADDON.zip ANIMACY VIDEO MESH.obj

Installs and enables the zip, points its preferences at the ANIMACY executable, imports
MESH.obj twice (``first`` and ``second``) with a material of its own, runs
``animacy.animate`` on ``first`` (background mode: the operator waits for the subprocess),
then ``animacy.import_result`` with that result onto ``second`` (an unrigged mesh) and onto
``first`` again (now rigged with the same bone names: the motion is baked onto its
armature). Prints ``RESULT {json}``: the operator's seconds, for each mesh its counts,
vertex groups, weights, modifiers and materials, the armatures and actions, the scene's
fps and frame range, and the evaluated vertices of both meshes on a middle frame.
"""
import json
import sys
import time

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
addon_zip, executable, video, mesh_path = args
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_install(filepath=addon_zip, overwrite=True)
bpy.ops.preferences.addon_enable(module="animacy_blender")
bpy.context.preferences.addons["animacy_blender"].preferences.executable = executable
scene = bpy.context.scene
scene.render.fps = 24  # not the video's rate: the add-on must set it


def import_mesh(name):
    before = set(bpy.data.objects)
    bpy.ops.wm.obj_import(filepath=mesh_path)
    (obj,) = set(bpy.data.objects) - before
    obj.name = name
    material = bpy.data.materials.new(f"{name} skin")
    material.diffuse_color = (0.8, 0.3, 0.2, 1.0)
    obj.data.materials.clear()
    obj.data.materials.append(material)
    return obj


def select(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def describe(obj):
    armature = next((m.object.name for m in obj.modifiers if m.type == "ARMATURE" and m.object), None)
    weighted = sum(1 for v in obj.data.vertices if any(g.weight > 0 for g in v.groups))
    return {"vertices": len(obj.data.vertices), "polygons": len(obj.data.polygons),
            "vertex_groups": len(obj.vertex_groups), "weighted_vertices": weighted,
            "modifiers": [[m.type, m.name] for m in obj.modifiers], "armature": armature,
            "parent": obj.parent.name if obj.parent else None,
            "materials": [slot.material.name for slot in obj.material_slots if slot.material]}


def evaluated(obj, frame):
    scene.frame_set(frame)
    copy = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = copy.to_mesh()
    points = [list(copy.matrix_world @ v.co) for v in mesh.vertices]
    copy.to_mesh_clear()
    return points


first, second = import_mesh("first"), import_mesh("second")
rest = {"first": describe(first), "second": describe(second)}
select(first)
scene.animacy.video = video
start = time.perf_counter()
outcome = bpy.ops.animacy.animate()
seconds = time.perf_counter() - start
output = scene.animacy.output
after_animate = {"first": describe(first), "second": describe(second),
                 "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
                 "fps": scene.render.fps / scene.render.fps_base, "frame_range": [scene.frame_start, scene.frame_end]}
rig = bpy.data.objects[after_animate["first"]["armature"]]
select(second)
imported = bpy.ops.animacy.import_result(filepath=output)
select(first)
baked = bpy.ops.animacy.import_result(filepath=output)  # same bone names: baked onto ``rig``
middle = (scene.frame_start + scene.frame_end) // 2
result = {
    "outcome": sorted(outcome), "imported": sorted(imported), "baked": sorted(baked), "seconds": seconds,
    "output": output, "rest": rest, "after_animate": after_animate,
    "first": describe(first), "second": describe(second),
    "armatures": {o.name: len(o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"},
    "rig_action": rig.animation_data.action.name if rig.animation_data and rig.animation_data.action else None,
    "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
    "materials": sorted(m.name for m in bpy.data.materials),
    "objects": sorted(o.name for o in bpy.data.objects),
    "fps": scene.render.fps / scene.render.fps_base, "frame_range": [scene.frame_start, scene.frame_end],
    "posed_first": evaluated(first, middle), "posed_second": evaluated(second, middle),
    "unposed_first": [list(first.matrix_world @ v.co) for v in first.data.vertices],
}
print("RESULT " + json.dumps(result))
