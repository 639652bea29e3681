"""The add-on's preferences, panel and operators.

``animacy.animate`` exports the character, runs ``animacy animate`` and puts the result on
the character. Invoked from the panel it runs modally: a timer polls the subprocess, so
Blender stays responsive, shows the progress and can cancel it. Executed directly (a script,
or Blender in background mode, where modal operators get no timer events) it waits for the
subprocess.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field

import bpy

from . import job as animacy_job
from . import scene as animacy_scene

@dataclass
class Run:
    """The animacy run in progress (one at a time): its job, the character object's name,
    the exported character file and the result file."""

    job: animacy_job.AnimacyJob
    object_name: str
    character: str
    output: str
    started: float = field(default_factory=time.perf_counter)


#: ``"run"``: the Run in progress, for the operator, the Cancel button and the panel.
_running: dict[str, Run] = {}


def _preferences(context):
    return context.preferences.addons[__package__].preferences


class AnimacyPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    executable: bpy.props.StringProperty(
        name="animacy command", default="animacy", subtype="FILE_PATH",
        description="The animacy executable: a command on PATH or a file (e.g. /path/to/.venv/bin/animacy)")

    def draw(self, context):
        self.layout.prop(self, "executable")


class AnimacySettings(bpy.types.PropertyGroup):
    video: bpy.props.StringProperty(name="Video", subtype="FILE_PATH", description="Video of a person")
    transfer: bpy.props.EnumProperty(
        name="Transfer", default="DEFAULT", description="How the performer's motion drives the character",
        items=[("DEFAULT", "Default", "animacy's choice for the character's body type"),
               ("direction", "Direction", "Bones point as the performer's (--transfer direction)"),
               ("keyframe", "Key frame", "The paper's change since a key frame (--transfer keyframe)")])
    rerig: bpy.props.BoolProperty(
        name="Re-rig", default=False, description="Extract a new skeleton even if the character is rigged (--rerig)")
    output: bpy.props.StringProperty(name="Result", subtype="FILE_PATH", description="The last result file")


class AnimacyRunState(bpy.types.PropertyGroup):
    # On the window manager, not the scene: changing a scene property would re-evaluate
    # the scene and redraw every viewport at each progress step.
    progress: bpy.props.FloatProperty(name="Progress", subtype="PERCENTAGE", min=0.0, max=100.0, precision=0)
    status: bpy.props.StringProperty(name="Status")


class ANIMACY_OT_animate(bpy.types.Operator):
    """Animate the selected mesh or armature with the motion of the person in the video"""

    bl_idname = "animacy.animate"
    bl_label = "Animate with animacy"
    bl_options = {"REGISTER", "UNDO"}

    _timer = None

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type in {"MESH", "ARMATURE"} and "run" not in _running

    def execute(self, context):
        started = self._start(context)
        if started is not None:
            return started
        _running["run"].job.wait()
        return self._finish(context)

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        started = self._start(context)
        if started is not None:
            return started
        self._timer = context.window_manager.event_timer_add(0.2, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        run = _running.get("run")
        if run is None:  # cancelled
            self._stop_timer(context)
            return {"CANCELLED"}
        state, progress = context.window_manager.animacy_run, run.job.progress
        if (state.progress, state.status) != (round(100.0 * progress.fraction), progress.stage):
            state.progress, state.status = round(100.0 * progress.fraction), progress.stage
            _redraw_sidebars(context)
        if run.job.poll() is None:
            return {"RUNNING_MODAL"}
        self._stop_timer(context)
        return self._finish(context)

    def _start(self, context):
        """Export the character and start animacy; None, or the operator's result on failure."""
        settings = context.scene.animacy
        video = bpy.path.abspath(settings.video)
        if not os.path.isfile(video):
            self.report({"ERROR"}, f"video not found: {video or '(none given)'}")
            return {"CANCELLED"}
        obj = context.active_object
        folder = tempfile.mkdtemp(prefix="animacy_")
        character = os.path.join(folder, "character.glb")
        output = os.path.join(folder, f"{bpy.path.clean_name(obj.name)}_animacy.glb")
        try:
            command = animacy_job.animacy_command(
                _preferences(context).executable, video, character, output,
                transfer="" if settings.transfer == "DEFAULT" else settings.transfer, rerig=settings.rerig)
            animacy_scene.export_character(obj, character)
        except (FileNotFoundError, animacy_scene.ResultError) as err:
            shutil.rmtree(folder, ignore_errors=True)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        _running["run"] = Run(animacy_job.AnimacyJob(command), obj.name, character, output)
        context.window_manager.animacy_run.progress, context.window_manager.animacy_run.status = 0.0, "starting"
        return None

    def _finish(self, context):
        run = _running.pop("run")
        seconds = time.perf_counter() - run.started
        os.remove(run.character)
        state = context.window_manager.animacy_run
        if run.job.process.returncode != 0:
            state.status = "failed"
            self.report({"ERROR"}, run.job.failure())
            return {"CANCELLED"}
        try:
            summary = animacy_scene.apply_result(bpy.data.objects.get(run.object_name), run.output)
        except animacy_scene.ResultError as err:
            state.status = "failed"
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        state.progress, state.status, context.scene.animacy.output = 100.0, "done", run.output
        self.report({"INFO"}, f"animacy: {summary['frames']} frames at {summary['fps']:g} fps on "
                              f"{summary['armature']} ({summary['bones']} bones) in {seconds:.1f} s")
        return {"FINISHED"}

    def _stop_timer(self, context):
        context.window_manager.event_timer_remove(self._timer)
        self._timer = None


class ANIMACY_OT_cancel(bpy.types.Operator):
    """Stop the running animacy command"""

    bl_idname = "animacy.cancel"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context):
        return "run" in _running

    def execute(self, context):
        run = _running.pop("run")
        run.job.cancel()
        os.remove(run.character)
        context.window_manager.animacy_run.status = "cancelled"
        return {"FINISHED"}


class ANIMACY_OT_import_result(bpy.types.Operator):
    """Put an animacy result (.glb, .gltf or .bvh) on the selected character, or import it as it is"""

    bl_idname = "animacy.import_result"
    bl_label = "Import animacy result"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(subtype="FILE_PATH")
    filter_glob: bpy.props.StringProperty(default="*.glb;*.gltf;*.bvh", options={"HIDDEN"})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        try:
            summary = animacy_scene.apply_result(context.active_object, bpy.path.abspath(self.filepath))
        except animacy_scene.ResultError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"animacy: {summary['frames']} frames at {summary['fps']:g} fps on {summary['armature']}")
        return {"FINISHED"}


class ANIMACY_PT_panel(bpy.types.Panel):
    bl_label = "Animacy"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Animacy"

    def draw(self, context):
        layout = self.layout
        settings, state = context.scene.animacy, context.window_manager.animacy_run
        obj = context.active_object
        layout.label(text=f"Character: {obj.name}" if obj is not None else "Character: select a mesh or armature")
        layout.prop(settings, "video")
        layout.prop(settings, "transfer")
        layout.prop(settings, "rerig")
        if "run" in _running:
            row = layout.row()
            row.enabled = False  # a read-only bar, in 3.4 as in 4.x
            row.prop(state, "progress", text=state.status or "running", slider=True)
            layout.operator(ANIMACY_OT_cancel.bl_idname, icon="CANCEL")
        else:
            layout.operator(ANIMACY_OT_animate.bl_idname, text="Run", icon="PLAY")
            if state.status:
                layout.label(text=f"Last run: {state.status}")
        layout.operator(ANIMACY_OT_import_result.bl_idname, icon="IMPORT")


def _redraw_sidebars(context):
    """Redraw the 3D views' sidebars (where the panel is), not their viewports."""
    for area in context.screen.areas if context.screen else ():
        if area.type == "VIEW_3D":
            for region in area.regions:
                if region.type == "UI":
                    region.tag_redraw()


CLASSES = (AnimacyPreferences, AnimacySettings, AnimacyRunState, ANIMACY_OT_animate, ANIMACY_OT_cancel, ANIMACY_OT_import_result,
           ANIMACY_PT_panel)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.animacy = bpy.props.PointerProperty(type=AnimacySettings)
    bpy.types.WindowManager.animacy_run = bpy.props.PointerProperty(type=AnimacyRunState)


def unregister():
    if "run" in _running:
        _running.pop("run").job.cancel()
    del bpy.types.Scene.animacy
    del bpy.types.WindowManager.animacy_run
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
