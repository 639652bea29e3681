"""Run inside Blender with its user interface (under Xvfb): the add-on's modal path.

    xvfb-run -a blender --factory-startup --python tests/blender_addon_ui.py -- ADDON.zip ANIMACY VIDEO MESH.obj

Installs the zip, imports MESH.obj twice, shows the 3D view's sidebar and, from a
``bpy.app.timers`` callback (Blender's event loop keeps running), invokes
``animacy.animate`` as the Run button does on ``first`` and lets it finish, then on
``second`` and presses Cancel once animacy reports progress. Every 0.1 s it samples the
panel's progress and status, and how long the event loop went without calling it back
(Blender staying responsive). Prints ``RESULT {json}`` and quits.
"""
import json
import os
import sys
import time

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
addon_zip, executable, video, mesh_path = args


def import_mesh(name):
    before = set(bpy.data.objects)
    bpy.ops.wm.obj_import(filepath=mesh_path)
    (obj,) = set(bpy.data.objects) - before
    obj.name = name
    return obj


def view3d():
    """A context override for the first 3D view (its sidebar shown)."""
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    area.spaces[0].show_region_ui = True
    region = next(r for r in area.regions if r.type == "WINDOW")
    return {"window": window, "area": area, "region": region, "screen": window.screen}


def addon_ui():
    return sys.modules["animacy_blender.ui"]


def select(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


runs, meshes = [], []
state = {"last": None}


def set_up():
    """Once the window is up: the add-on and the two meshes (operators need the window)."""
    with bpy.context.temp_override(**view3d()):
        bpy.ops.preferences.addon_install(filepath=addon_zip, overwrite=True)
        bpy.ops.preferences.addon_enable(module="animacy_blender")
        bpy.context.preferences.addons["animacy_blender"].preferences.executable = executable
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        meshes.extend([import_mesh("first"), import_mesh("second")])
    bpy.context.scene.animacy.video = video


def start(obj, cancel):
    select(obj)
    with bpy.context.temp_override(**view3d()):
        outcome = bpy.ops.animacy.animate("INVOKE_DEFAULT")
    runs.append({"object": obj.name, "cancel": cancel, "invoked": sorted(outcome), "started": time.perf_counter(),
                 "samples": [], "max_gap": 0.0, "pid": addon_ui()._running["run"].job.process.pid})


def step():
    now = time.perf_counter()
    if state["last"] is not None and runs:
        runs[-1]["max_gap"] = max(runs[-1]["max_gap"], now - state["last"])
    state["last"] = now
    if not runs:
        set_up()
        start(meshes[0], cancel=False)
        return 0.1
    run = runs[-1]
    settings = bpy.context.window_manager.animacy_run
    running = "run" in addon_ui()._running
    run["samples"].append([round(now - run["started"], 2), settings.progress, settings.status])
    if run["cancel"] and running and settings.progress > 0.0:
        with bpy.context.temp_override(**view3d()):
            run["cancelled"] = sorted(bpy.ops.animacy.cancel())
        run["cancel_seconds"] = time.perf_counter() - now
        try:
            os.kill(run["pid"], 0)
            run["process_alive"] = True
        except ProcessLookupError:
            run["process_alive"] = False
        return 0.5  # let the modal operator see it and end
    if running:
        return 0.1
    run["seconds"] = now - run["started"]
    run["status"] = settings.status
    obj = bpy.data.objects[run["object"]]
    run["armature"] = next((m.object.name for m in obj.modifiers if m.type == "ARMATURE" and m.object), None)
    run["vertex_groups"] = len(obj.vertex_groups)
    if len(runs) == 1:
        start(meshes[1], cancel=True)
        return 0.1
    run["modal_handlers_left"] = "run" in addon_ui()._running
    print("RESULT " + json.dumps({"runs": runs, "actions": sorted(a.name for a in bpy.data.actions)}))
    sys.stdout.flush()
    with bpy.context.temp_override(**view3d()):
        bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(step, first_interval=1.0)
