"""A human motion as FBX, through a BVH and headless Blender (see :mod:`animacy.io.fbx`).

The skeleton and its T-pose rest are the BVH's (:mod:`animacy.io.bone_names` names and
root motion); for ``--root-motion object`` the hips' horizontal travel is keyed on the
armature object instead.
"""
from __future__ import annotations

import itertools
import json
import os
import tempfile
from pathlib import Path
from typing import Iterable

from animacy.eval.blender import blender_executable, run_blender_script
from animacy.io.atomic import atomic_output
from animacy.io.bone_names import ExportOptions, object_translation
from animacy.io.bvh import write_bvh_sections
from animacy.motion import Motion

_SCRIPT = Path(__file__).with_name("blender_bvh_fbx.py")


def write_motion_fbx(sections: Iterable[Motion], path: str | os.PathLike, export: ExportOptions = ExportOptions(),
                     timeout: float = 600.0) -> dict:
    """Write consecutive Motions of the schema skeleton as one FBX (atomically).

    Returns Blender's report ``{"bones": [names], "frame_range": [start, end]}``. Raises
    :class:`animacy.eval.blender.BlenderUnavailable` when Blender is missing.
    """
    blender_executable()
    stream = iter(sections)
    first = next(stream)
    travel: list[list[float]] = []

    def exported():
        for motion in itertools.chain([first], stream):
            if export.root_motion == "object":
                travel.extend(object_translation(motion).tolist())
            yield export.apply(motion)

    with tempfile.TemporaryDirectory(prefix="animacy-fbx-") as folder:
        bvh = Path(folder) / "motion.bvh"
        write_bvh_sections(exported(), bvh, moving=export.moving_joints(first.skeleton), position_channels="replace")
        extra = []
        if travel:
            extra = [Path(folder) / "travel.json"]
            extra[0].write_text(json.dumps(travel))
        with atomic_output(path) as tmp:
            return run_blender_script(_SCRIPT, bvh, tmp, *extra, timeout=timeout)
