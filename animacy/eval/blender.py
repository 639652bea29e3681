"""Headless Blender as an independent reference client.

Blender 3.4 (Debian's ``blender``) imports our glTF/BVH files and computes its own
skinning and automatic weights; tests and benchmarks compare against it. A Blender
script reports back by printing one line ``RESULT {json}`` on stdout.
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from animacy.errors import AnimacyError

RESULT_PREFIX = "RESULT "


class BlenderUnavailable(AnimacyError):
    """Blender is not installed (Debian package ``blender``, 3.4)."""


def blender_executable() -> str:
    """Path of the ``blender`` executable; BlenderUnavailable if it is not on PATH."""
    found = shutil.which("blender")
    if found is None:
        raise BlenderUnavailable("blender is not installed (Debian package `blender`, 3.4); setup.sh installs it")
    return found


def run_blender_script(script: str | Path, *args: object, timeout: float = 600.0, bpy_python: str | None = None) -> dict:
    """Run ``script`` in a fresh background Blender and return its ``RESULT`` JSON.

    Parameters
    ----------
    script : path
        A Python file for Blender's interpreter; it reads its arguments after ``--`` in
        ``sys.argv`` and prints ``RESULT {json}``.
    *args
        Arguments passed after ``--`` (converted with ``str``).
    timeout : float
        Seconds before Blender is killed.
    bpy_python : path, optional
        A Python with PyPI's ``bpy`` module (Blender 4.x as a module) that runs the script
        instead of the ``blender`` executable.

    Raises
    ------
    BlenderUnavailable
        Blender is not installed.
    RuntimeError
        The script failed or printed no RESULT line (the output's tail is in the message).
    """
    command = ([bpy_python, str(script)] if bpy_python else
               [blender_executable(), "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script)])
    done = subprocess.run([*command, "--", *map(str, args)], capture_output=True, text=True, check=False, timeout=timeout)
    lines = [line for line in done.stdout.splitlines() if line.startswith(RESULT_PREFIX)]
    if done.returncode != 0 or not lines:
        raise RuntimeError(f"Blender script {Path(script).name} failed (exit {done.returncode}):\n"
                           f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    return json.loads(lines[-1][len(RESULT_PREFIX):])
