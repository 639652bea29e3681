"""Run inside Blender: install the animacy add-on zip, animate a character with it, report the scene.

    blender -b --factory-startup --python tests/blender_addon_scene.py -- ADDON.zip ANIMACY VIDEO CHARACTER

Installs and enables the zip and points its preferences at the ANIMACY executable. Then,
by CHARACTER's suffix (background mode: ``animacy.animate`` waits for the subprocess):

* ``.obj`` (an unrigged mesh): imports it twice (``first`` and ``second``) with a
  material of its own, asks the operators for what they refuse (no video, no animacy
  command, a result that is not one), runs ``animacy.animate`` on ``first``, then
  ``animacy.import_result`` with that result onto ``second`` (an unrigged mesh) and onto
  ``first`` again (now rigged with the same bone names: the motion is baked onto its
  armature);
* ``.glb``/``.gltf`` (a rigged character): imports it, runs ``animacy.animate`` on its
  armature, then ``animacy.import_result`` with no object selected (the result imported
  as it is, for comparison).

Prints ``RESULT {json}``: Blender's version, the operator's wall and CPU seconds, each
mesh's counts, vertex groups, weights, modifiers and materials before and after, the
armatures and actions, the scene's fps and frame range, and evaluated vertices on a
middle frame.
"""
import json
import resource
import sys
import time

import numpy

if "bool" not in vars(numpy):
    numpy.bool = bool  # Blender 3.4's glTF importer uses the alias removed in numpy 1.24

import bpy  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:]
addon_zip, executable, video, character_path = args
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_install(filepath=addon_zip, overwrite=True)
bpy.ops.preferences.addon_enable(module="animacy_blender")
bpy.context.preferences.addons["animacy_blender"].preferences.executable = executable
scene = bpy.context.scene
scene.render.fps = 24  # not the video's rate: the add-on must set it


def import_mesh(name):
    before = set(bpy.data.objects)
    bpy.ops.wm.obj_import(filepath=character_path)
    (obj,) = set(bpy.data.objects) - before
    obj.name = name
    material = bpy.data.materials.new(f"{name} skin")
    material.diffuse_color = (0.8, 0.3, 0.2, 1.0)
    obj.data.materials.clear()
    obj.data.materials.append(material)
    return obj


def select(obj):
    """Make ``obj`` the only selected and the active object (None: nothing selected)."""
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    if obj is not None:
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


def animate(obj):
    """Run the operator on ``obj``: its outcome, wall seconds and CPU seconds (Blender's own,
    and its animacy subprocess's), and the scene right after."""
    select(obj)
    scene.animacy.video = video
    start, cpu, children = time.perf_counter(), time.process_time(), resource.getrusage(resource.RUSAGE_CHILDREN)
    outcome = bpy.ops.animacy.animate()
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"outcome": sorted(outcome), "seconds": seconds, "blender_cpu_seconds": time.process_time() - cpu,
            "animacy_cpu_seconds": after.ru_utime + after.ru_stime - children.ru_utime - children.ru_stime,
            "output": scene.animacy.output,
            "meshes": {o.name: describe(o) for o in bpy.data.objects if o.type == "MESH"},
            "armatures": {o.name: len(o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"},
            "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
            "materials": sorted(m.name for m in bpy.data.materials),
            "fps": scene.render.fps / scene.render.fps_base, "frame_range": [scene.frame_start, scene.frame_end]}


def refusals(obj):
    """The error each operator reports for bad input (Blender raises it as RuntimeError)."""
    preferences = bpy.context.preferences.addons["animacy_blender"].preferences
    cases = {"no video": ("", executable, lambda: bpy.ops.animacy.animate()),
             "no animacy": (video, "/nonexistent/animacy", lambda: bpy.ops.animacy.animate()),
             "not a result": (video, executable, lambda: bpy.ops.animacy.import_result(filepath=video))}
    said = {}
    select(obj)
    for case, (clip, command, call) in cases.items():
        scene.animacy.video, preferences.executable = clip, command
        try:
            said[case] = sorted(call())
        except RuntimeError as err:
            said[case] = str(err)
    preferences.executable = executable
    return said


def mesh_scenario():
    first, second = import_mesh("first"), import_mesh("second")
    rest = {"first": describe(first), "second": describe(second)}
    refused = refusals(first)
    rest["after_refusals"] = {"objects": sorted(o.name for o in bpy.data.objects), "first": describe(first)}
    after_animate = animate(first)
    rig = bpy.data.objects[after_animate["meshes"]["first"]["armature"]]
    select(second)
    imported = bpy.ops.animacy.import_result(filepath=after_animate["output"])
    select(first)
    baked = bpy.ops.animacy.import_result(filepath=after_animate["output"])  # same bone names: baked onto ``rig``
    middle = (scene.frame_start + scene.frame_end) // 2
    return {
        "rest": rest, "refused": refused, "after_animate": after_animate, "imported": sorted(imported),
        "baked": sorted(baked),
        "first": describe(first), "second": describe(second),
        "armatures": {o.name: len(o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"},
        "rig_action": rig.animation_data.action.name if rig.animation_data and rig.animation_data.action else None,
        "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
        "materials": sorted(m.name for m in bpy.data.materials),
        "objects": sorted(o.name for o in bpy.data.objects),
        "posed_first": evaluated(first, middle), "posed_second": evaluated(second, middle),
        "unposed_first": [list(first.matrix_world @ v.co) for v in first.data.vertices],
    }


def rigged_scenario():
    bpy.ops.import_scene.gltf(filepath=character_path)
    (armature,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    rest = {"meshes": {o.name: describe(o) for o in meshes}, "bones": sorted(armature.data.bones.keys()),
            "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
            "materials": sorted(m.name for m in bpy.data.materials)}
    after_animate = animate(armature)
    after_animate["armature_action"] = armature.animation_data.action.name
    after_animate["bones"] = sorted(armature.data.bones.keys())
    middle = (scene.frame_start + scene.frame_end) // 2
    posed = [p for o in meshes for p in evaluated(o, middle)]
    select(None)
    before = set(bpy.data.objects)
    as_is = bpy.ops.animacy.import_result(filepath=after_animate["output"])
    result_meshes = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    return {"rest": rest, "after_animate": after_animate, "as_is": sorted(as_is), "posed": posed,
            "posed_result": [p for o in result_meshes for p in evaluated(o, middle)],
            "unposed": [list(o.matrix_world @ v.co) for o in meshes for v in o.data.vertices]}


report = mesh_scenario() if character_path.lower().endswith(".obj") else rigged_scenario()
report["blender"] = list(bpy.app.version)
print("RESULT " + json.dumps(report))
