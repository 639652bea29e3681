"""The Blender add-on (issue 21): ``animacy blender-addon`` writes a zip that Blender 3.4
installs and enables, and its operator animates a mesh in headless Blender.

The Blender run (:file:`blender_addon_scene.py`) installs the zip, runs ``animacy.animate``
on a RigNet mesh and the shared 3.3 s clip through the installed ``animacy`` command, then
``animacy.import_result`` with that result onto a second, unrigged copy and onto the now
rigged first mesh (the baking route). Without Blender these tests fail; they do not skip.

``ANIMACY_BPY_PYTHON=/path/to/python`` runs the Blender scripts with a Python that has
PyPI's ``bpy`` (Blender 4.5 as a module) instead of Debian's ``blender`` 3.4. The modal
path (Run button, progress, Cancel) runs Blender's user interface under Xvfb (``xvfb-run``).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from animacy.blender_addon.job import STAGE_SHARES, RunProgress
from animacy.eval.blender import RESULT_PREFIX, BlenderUnavailable, blender_executable, run_blender_script
from animacy.io.video import probe

SCRIPT = Path(__file__).with_name("blender_addon_scene.py")
UI_SCRIPT = Path(__file__).with_name("blender_addon_ui.py")
ANIMACY = Path(sys.executable).with_name("animacy")
VIDEO = "video/mmhuman3d_single_person_demo.mp4"
MESH = "rignet/8184_ori.obj"


def write_addon(folder: Path) -> Path:
    """``animacy blender-addon -o folder/animacy_blender.zip``; the zip's path."""
    path = folder / "animacy_blender.zip"
    done = subprocess.run([str(ANIMACY), "blender-addon", "-o", str(path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return path


def script_result(command: list, timeout: float) -> dict:
    """Run a Blender script's ``command``; its ``RESULT`` JSON (see :mod:`animacy.eval.blender`)."""
    done = subprocess.run([str(part) for part in command], capture_output=True, text=True, timeout=timeout)
    lines = [line for line in done.stdout.splitlines() if line.startswith(RESULT_PREFIX)]
    assert done.returncode == 0 and lines, f"exit {done.returncode}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return json.loads(lines[-1][len(RESULT_PREFIX):])


def run_addon(data_dir: Path, tmp_path: Path, monkeypatch, character: str, script: Path = SCRIPT) -> dict:
    """The report of ``script`` (:file:`blender_addon_scene.py`, or :file:`blender_addon_ui.py`
    under Xvfb) on ``character`` (their module docstrings)."""
    addon = write_addon(tmp_path)
    # The add-on installs into Blender's user scripts folder and writes results to the
    # temporary folder: both inside tmp_path, not the user's.
    monkeypatch.setenv("BLENDER_USER_SCRIPTS", str(tmp_path / "blender_scripts"))
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    args = [addon, ANIMACY, data_dir / VIDEO, data_dir / character]
    try:
        if script == UI_SCRIPT:
            xvfb = shutil.which("xvfb-run")
            assert xvfb is not None, "xvfb-run is not installed (Debian package xvfb; setup.sh installs it)"
            return script_result([xvfb, "-a", blender_executable(), "--factory-startup", "--python-exit-code", "1",
                                  "--python", script, "--", *args], timeout=600)
        bpy_python = os.environ.get("ANIMACY_BPY_PYTHON")
        report = run_blender_script(script, *args, timeout=300, bpy_python=bpy_python)
    except BlenderUnavailable as err:
        pytest.fail(str(err))
    # the Blender asked for ran: PyPI's bpy is 4.x, Debian's blender 3.4
    assert report["blender"][0] >= 4 if bpy_python else report["blender"][:2] == [3, 4], report["blender"]
    return report


def test_addon_zip_holds_the_package(tmp_path):
    with zipfile.ZipFile(write_addon(tmp_path)) as archive:
        names = set(archive.namelist())
        init = archive.read("animacy_blender/__init__.py").decode()
    assert {"animacy_blender/__init__.py", "animacy_blender/job.py", "animacy_blender/scene.py",
            "animacy_blender/ui.py"} <= names
    assert '"blender": (3, 4, 0)' in init


def test_progress_follows_the_stage_and_progress_lines():
    progress = RunProgress()
    total = sum(STAGE_SHARES.values())
    assert progress.fraction == 0.0
    progress.feed("progress: 20/40 track 2D\n")
    assert progress.stage == "track" and progress.fraction == pytest.approx(0.5 * STAGE_SHARES["track"] / total)
    progress.feed("character: biped, facing [0, 0, 1]")  # other output is kept, not parsed
    progress.feed("stage: lift")
    assert progress.done_stages == ["track"] and progress.fraction == pytest.approx(STAGE_SHARES["track"] / total)
    progress.feed("error: clip.mp4: no person was found in the video")
    assert progress.error == "error: clip.mp4: no person was found in the video"
    assert list(progress.tail)[-1] == progress.error


@pytest.mark.blender
def test_operator_animates_a_mesh_and_imports_results(data_dir, tmp_path, monkeypatch):
    report = run_addon(data_dir, tmp_path, monkeypatch, MESH)
    video = probe(data_dir / VIDEO)
    assert report["after_animate"]["outcome"] == report["imported"] == report["baked"] == ["FINISHED"]
    # bad input: one error line each, the scene unchanged
    refused = report["refused"]
    assert "video not found: (none given)" in refused["no video"]
    assert "animacy command not found: '/nonexistent/animacy'" in refused["no animacy"]
    assert f"{data_dir / VIDEO}: not a readable glTF file" in refused["not a result"]
    assert report["rest"]["after_refusals"] == {"objects": ["first", "second"], "first": report["rest"]["first"]}

    # animate: the mesh (its data, its material) is skinned to a new armature
    rest, animated = report["rest"]["first"], report["after_animate"]["meshes"]["first"]
    assert animated["materials"] == rest["materials"] == ["first skin"]
    assert (animated["vertices"], animated["polygons"]) == (rest["vertices"], rest["polygons"])
    bones = report["armatures"][animated["armature"]]
    assert bones >= 5 and animated["vertex_groups"] == bones
    assert animated["weighted_vertices"] == animated["vertices"]
    assert animated["modifiers"] == [["ARMATURE", "animacy"]] and animated["parent"] == animated["armature"]
    assert report["after_animate"]["meshes"]["second"] == report["rest"]["second"]  # only the selected object
    # one action, a key per video frame, at the video's rate (the scene started at 24 fps)
    assert report["after_animate"]["actions"] == {"first animacy": [0.0, video.frames - 1.0]}
    assert report["after_animate"]["fps"] == pytest.approx(video.fps)
    assert report["after_animate"]["frame_range"] == [0, video.frames - 1]

    # import onto the unrigged copy, and onto the rigged mesh (baked onto its armature)
    assert report["second"]["armature"] != animated["armature"]
    assert report["second"]["weighted_vertices"] == report["second"]["vertices"]
    assert report["first"]["armature"] == animated["armature"] and report["rig_action"] == "first animacy.001"
    assert report["materials"] == ["first skin", "second skin"]  # the result's own material is not kept
    assert sorted(report["armatures"]) == ["first animacy rig", "second animacy rig"]
    assert report["objects"] == ["first", "first animacy rig", "second", "second animacy rig"]
    assert all(span == [0.0, video.frames - 1.0] for span in report["actions"].values())

    # the baked motion deforms the first mesh exactly as the imported one deforms the second
    posed, other, unposed = (np.array(report[key]) for key in ("posed_first", "posed_second", "unposed_first"))
    size = np.ptp(unposed, axis=0).max()
    assert np.abs(posed - other).max() < 1e-4 * size
    assert np.abs(posed - unposed).max() > 0.05 * size  # and it does move the character


def test_job_reports_progress_while_running_and_cancels(data_dir, tmp_path):
    """What the modal operator relies on: polling does not block, progress arrives while
    animacy runs, and Cancel stops it without leaving an output file."""
    from animacy.blender_addon.job import AnimacyJob, animacy_command

    output = tmp_path / "out.glb"
    job = AnimacyJob(animacy_command(str(ANIMACY), str(data_dir / VIDEO), str(data_dir / MESH), str(output)))
    try:
        while job.poll() is None and job.progress.fraction == 0.0:
            time.sleep(0.05)
        running = job.poll()
    finally:
        job.cancel()
    assert running is None and job.progress.stage == "track"
    assert 0.0 < job.progress.fraction < STAGE_SHARES["track"]
    assert job.process.returncode == 128 + signal.SIGTERM  # animacy's own exit on SIGTERM
    assert not list(tmp_path.iterdir())  # no output, no partial file


@pytest.mark.blender
@pytest.mark.slow
def test_operator_bakes_the_motion_onto_a_rigged_character(data_dir, tmp_path, monkeypatch):
    """A rigged character keeps its armature, bones, weights, materials and clips; the new
    action on its armature deforms it as the result file itself does."""
    report = run_addon(data_dir, tmp_path, monkeypatch, "rigged/CesiumMan.glb")
    video = probe(data_dir / VIDEO)
    rest, animated = report["rest"], report["after_animate"]
    assert animated["outcome"] == report["as_is"] == ["FINISHED"]
    assert animated["bones"] == rest["bones"] and animated["meshes"] == rest["meshes"]
    assert animated["materials"] == rest["materials"]
    assert animated["actions"] == {**rest["actions"], animated["armature_action"]: [0.0, video.frames - 1.0]}
    assert animated["fps"] == pytest.approx(video.fps)
    posed, result, unposed = (np.array(report[key]) for key in ("posed", "posed_result", "unposed"))
    size = np.ptp(unposed, axis=0).max()
    # the result file may split vertices differently: compare the posed surfaces both ways
    assert cKDTree(result).query(posed)[0].max() < 1e-3 * size
    assert cKDTree(posed).query(result)[0].max() < 1e-3 * size
    assert np.abs(posed - unposed).max() > 0.05 * size


@pytest.mark.blender
@pytest.mark.slow
def test_run_button_shows_progress_and_cancel_stops_it(data_dir, tmp_path, monkeypatch):
    """The modal path, in Blender's user interface: Run returns at once and the event loop
    goes on while animacy runs, the panel's progress climbs through the stages to "done";
    Cancel ends the second run, its process and its modal operator, leaving no rig."""
    finished, cancelled = run_addon(data_dir, tmp_path, monkeypatch, MESH, UI_SCRIPT)["runs"]
    assert finished["invoked"] == cancelled["invoked"] == ["RUNNING_MODAL"]
    progress = [sample[1] for sample in finished["samples"]]
    stages = {sample[2] for sample in finished["samples"]}
    assert progress == sorted(progress) and progress[-1] == 100.0
    assert any(0.0 < value < 100.0 for value in progress)  # seen while animacy ran
    assert {"track", "done"} <= stages and len(stages - {""}) >= 4
    assert finished["status"] == "done" and finished["armature"] and finished["vertex_groups"] > 0
    assert cancelled["cancelled"] == ["FINISHED"] and not cancelled["process_alive"]
    assert cancelled["status"] == "cancelled" and cancelled["armature"] is None and cancelled["vertex_groups"] == 0
    assert not cancelled["modal_handlers_left"]


@pytest.mark.blender
@pytest.mark.slow
def test_bench_quick_times_the_operator_and_the_shell(monkeypatch, tmp_path):
    """bench/blender_addon.py --quick: one shell run and one operator run of the same
    animate on the smallest character, and the scene's counts after it."""
    from conftest import load_bench

    bench = load_bench("blender_addon")
    monkeypatch.setattr(bench, "OUT", tmp_path)
    (row,) = bench.main(["--quick"])
    assert row["shell_s"] > 0 and row["operator_s"] > 0
    assert row["overhead"] == pytest.approx(row["operator_s"] / row["shell_s"] - 1.0)
    assert row["shell_cpu_s"] > 0 and row["operator_cpu_s"] > row["report"]["after_animate"]["animacy_cpu_seconds"] > 0
    animated = row["report"]["after_animate"]["meshes"]["first"]
    assert animated["weighted_vertices"] == animated["vertices"] and animated["vertex_groups"] >= 5
