"""animacy for Blender: animate the selected mesh or armature from a video of a person.

A panel in the 3D view's sidebar (the "Animacy" tab) runs the installed ``animacy``
command on the selected character and a video, and puts the result on that object; see
:mod:`.scene` for how. ``animacy blender-addon -o animacy_blender.zip`` writes this folder
as an add-on zip (Edit → Preferences → Add-ons → Install). Blender's own modules are
imported in :func:`register`, so :mod:`.job` also imports outside Blender.
"""

bl_info = {
    "name": "animacy",
    "author": "animacy",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D View > Sidebar > Animacy",
    "description": "Animate a character with the motion of a person filmed by one camera (runs the animacy command)",
    "category": "Animation",
}

#: The add-on's folder name inside the zip (Blender's module name for it).
ADDON_NAME = "animacy_blender"


def register():
    from . import ui

    ui.register()


def unregister():
    from . import ui

    ui.unregister()
