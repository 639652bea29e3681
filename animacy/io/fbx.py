"""FBX export through headless Blender (optional: needs Debian's ``blender``).

FBX is a closed format with no well-kept Python writer; Blender's exporter is the
reference open implementation, so animacy writes glTF and lets Blender convert it.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from animacy.asset import CharacterAsset
from animacy.eval.blender import BlenderUnavailable, blender_executable, run_blender_script
from animacy.io.atomic import atomic_output
from animacy.io.gltf import write_glb
from animacy.motion import Motion
from animacy.rig import Rig

_SCRIPT = Path(__file__).with_name("blender_fbx.py")


def fbx_available() -> bool:
    """Whether FBX export can run here (Blender is installed)."""
    try:
        blender_executable()
    except BlenderUnavailable:
        return False
    return True


def write_fbx(path: str | os.PathLike, rig: Rig, animations: dict[str, Motion] | None = None,
              timeout: float = 600.0, asset: CharacterAsset | None = None, replace_animations: bool = False) -> dict:
    """Write ``rig`` and its ``animations`` as FBX (via glTF and Blender), atomically.

    With ``asset`` (the user's character file, :func:`animacy.io.asset_gltf.read_asset`)
    the FBX is that file with the skin and clips added, its materials and textures kept
    (:func:`~animacy.io.asset_gltf.write_asset_glb`, ``replace_animations`` dropping its
    own clips); without, the rig alone.

    Returns Blender's report (see :func:`glb_to_fbx`).
    Raises :class:`animacy.eval.blender.BlenderUnavailable` when Blender is missing.
    """
    blender_executable()
    with tempfile.TemporaryDirectory(prefix="animacy-fbx-") as folder:
        glb = Path(folder) / "scene.glb"
        if asset is None:
            write_glb(glb, rig, animations)
        else:
            from animacy.io.asset_gltf import write_asset_glb

            write_asset_glb(glb, asset, rig, animations, replace_animations)
        fps = max((motion.fps for motion in (animations or {}).values()), default=None)
        return glb_to_fbx(glb, path, fps=fps, timeout=timeout)


def glb_to_fbx(glb: str | os.PathLike, path: str | os.PathLike, fps: float | None = None,
               timeout: float = 600.0) -> dict:
    """Convert a GLB (an animacy output with its materials and textures) to FBX, atomically.

    Blender imports the GLB and exports binary FBX 7.4 with the textures embedded
    (``path_mode="COPY"``, ``embed_textures=True``), the same bones (no added leaf
    bones) and every animation baked as its own take, at ``fps`` frames per second (the
    new clip's rate; Blender's default of 24 when None).

    Returns Blender's report: ``{"bones", "vertices", "actions", "images", "materials"}``
    (ints, as exported) and ``{"import_s", "export_s"}`` (its glTF import and FBX export
    seconds). Raises :class:`animacy.eval.blender.BlenderUnavailable` when
    Blender is missing.
    """
    with atomic_output(path) as tmp:
        rate = () if fps is None else (fps,)
        return run_blender_script(_SCRIPT, Path(glb).resolve(), tmp, *rate, timeout=timeout)
