"""animacy batch: manifests, and one small batch on a local Ray (2 clips × 2 characters, one
of them broken) that is then resumed unchanged and after the broken character is fixed;
a batch interrupted as Ctrl-C does, then resumed."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from animacy.batch import Job, pair_jobs, read_manifest
from animacy.errors import InputError


def test_manifests_in_csv_json_and_yaml_give_the_same_jobs(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.csv").write_text("video,character,map,keyframe,name\nv.mp4,../m.obj,map.json,3,first\nv.mp4,../m.obj,,,\n")
    rows = [{"video": "v.mp4", "character": "../m.obj", "map": "map.json", "keyframe": 3, "name": "first"},
            {"video": "v.mp4", "character": "../m.obj"}]
    (tmp_path / "sub" / "a.json").write_text(json.dumps({"jobs": rows}))
    (tmp_path / "sub" / "a.yaml").write_text("- {video: v.mp4, character: ../m.obj, map: map.json, keyframe: 3, name: first}\n"
                                             "- {video: v.mp4, character: ../m.obj}\n")
    expected = [Job("first", tmp_path / "sub" / "v.mp4", tmp_path / "m.obj", tmp_path / "sub" / "map.json", 3),
                Job("v-m", tmp_path / "sub" / "v.mp4", tmp_path / "m.obj")]
    for name in ("a.csv", "a.json", "a.yaml"):
        assert read_manifest(tmp_path / "sub" / name) == expected


@pytest.mark.parametrize("text, problem", [
    ("video,character,speed\na.mp4,b.obj,2\n", "job 1: unknown field 'speed'"),
    ("video,character\na.mp4,\n", "job 1 has no character"),
    ("video,character,keyframe\na.mp4,b.obj,first\n", "keyframe 'first' is not a frame number"),
    ("video,character\na.mp4,b.obj\na.mp4,b.obj\n", "two jobs are named 'a-b'"),
    ("video,character\n", "lists no jobs"),
])
def test_a_bad_manifest_is_one_error_naming_it(tmp_path, text, problem):
    from conftest import assert_refused

    path = tmp_path / "jobs.csv"
    path.write_text(text)
    assert_refused(read_manifest, path, problem)


def test_an_address_where_no_cluster_listens_is_one_error_line(tmp_path, capsys):
    import socket

    from animacy.cli import main

    with socket.socket() as probe:  # a loopback port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    (tmp_path / "jobs.csv").write_text("video,character\nclip.mp4,creature.obj\n")
    (tmp_path / "clip.mp4").write_bytes(b"")
    (tmp_path / "creature.obj").write_text("")
    assert main(["batch", str(tmp_path / "jobs.csv"), "-o", str(tmp_path / "out"), "--address", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --address: no Ray cluster answers at 127.0.0.1:{port}: ") and err.count("\n") == 1


def test_pair_jobs_takes_every_video_with_every_mesh(tmp_path):
    for name in ("b.mp4", "a.avi", "notes.txt", "x.obj", "y.off"):
        (tmp_path / name).write_text("")
    jobs = pair_jobs(tmp_path, tmp_path)
    assert [j.name for j in jobs] == ["a-x", "a-y", "b-x", "b-y"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="holds no videos"):
        pair_jobs(tmp_path / "empty", tmp_path)


# --------------------------------------------------------------------------- on Ray
@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    """Two 1 s performer clips × (a small creature, a broken mesh), through the CLI."""
    pytest.importorskip("ray")
    from animacy.cli import main
    from animacy.io.mesh import save_mesh
    from animacy.pipeline import demo_video
    from animacy.retarget.creature import make_creature

    folder = tmp_path_factory.mktemp("batch")
    for seed in (0, 1):
        demo_video(folder / f"clip{seed}.mp4", seconds=1.0, fps=15.0, size=(320, 240), seed=seed)
    creature = make_creature(resolution=40)
    save_mesh(folder / "creature.obj", *creature)
    (folder / "broken.obj").write_text("v 0 0 0\nnot a mesh\n")
    rows = [f"clip{s}.mp4,{c}.obj" for s in (0, 1) for c in ("creature", "broken")]
    (folder / "jobs.csv").write_text("video,character\n" + "\n".join(rows) + "\n")
    # A private temporary folder (short, for Ray's socket paths): a batch test running in
    # the other pytest worker makes its own animacy-ray-* folders meanwhile.
    private = Path(tempfile.mkdtemp(prefix="abt-"))
    default, tempfile.tempdir = tempfile.tempdir, str(private)
    try:
        code = main(["batch", str(folder / "jobs.csv"), "-o", str(folder / "out"), "--workers", "2"])
    finally:
        tempfile.tempdir = default
    return folder, code, private, creature


def _report(out: Path) -> dict[str, dict]:
    return {job["name"]: job for job in json.loads((out / "report.json").read_text())["jobs"]}


def test_batch_runs_the_good_jobs_and_fails_only_the_broken_characters(batch_run):
    folder, code, private, _ = batch_run
    out = folder / "out"
    jobs = _report(out)
    assert code == 2  # some jobs failed
    assert {n: j["status"] for n, j in jobs.items()} == {
        "clip0-creature": "done", "clip0-broken": "failed", "clip1-creature": "done", "clip1-broken": "failed"}
    for name in ("clip0-broken", "clip1-broken"):
        assert jobs[name]["error"] == f"{folder / 'broken.obj'}: has no faces (a point cloud or lines only?); a surface mesh is needed"
        assert not list(out.glob(f"{name}.*"))
    for name in ("clip0-creature", "clip1-creature"):
        job = jobs[name]
        assert job["attempts"] == 1
        assert set(job["seconds"]) >= {"track", "lift", "skeleton", "skin", "map", "transfer", "write", "preview"}
        assert sorted(job["outputs"]) == sorted(f"{name}.{s}" for s in ("glb", "bvh", "map.json", "mp4"))
        assert all((out / f).stat().st_size > 0 for f in job["outputs"] + [job["thumbnail"]])
    # Each clip was tracked once and the creature rigged once, for both of their jobs.
    assert jobs["clip0-creature"]["seconds"]["skeleton"] == jobs["clip1-creature"]["seconds"]["skeleton"]
    page = (out / "report.html").read_text()
    assert page.count("<tr class=done>") == 2 and page.count("<tr class=failed>") == 2
    assert 'src="clip0-creature.png"' in page and "has no faces" in page
    # Ray was stopped and its session files removed.
    assert not list(private.glob("animacy-ray-*"))
    shutil.rmtree(private)


@pytest.mark.slow  # one more whole animate run
def test_batch_output_is_the_animate_output(batch_run):
    """The batch runs animate's own stages: the same glTF animation for the same pair."""
    import numpy as np

    from animacy.io.gltf import read_gltf
    from animacy.pipeline import animate

    folder = batch_run[0]
    animate(folder / "clip1.mp4", folder / "creature.obj", folder / "single.glb")
    (_, single), (_, batched) = read_gltf(folder / "single.glb"), read_gltf(folder / "out" / "clip1-creature.glb")
    a, b = single["animate"], batched["animate"]
    assert a.skeleton.names == b.skeleton.names
    np.testing.assert_allclose(a.rotations, b.rotations, atol=1e-6)
    np.testing.assert_allclose(a.root_positions, b.root_positions, atol=1e-6)


def test_resume_redoes_only_what_changed(batch_run):
    from animacy.batch import run_batch
    from animacy.io.mesh import save_mesh

    folder, _, _, creature = batch_run
    out = folder / "out"
    jobs = read_manifest(folder / "jobs.csv")
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    report = run_batch(jobs, out, resume=True, workers=2)
    assert {r.name: r.status for r in report.jobs} == {
        "clip0-creature": "cached", "clip0-broken": "failed", "clip1-creature": "cached", "clip1-broken": "failed"}
    assert not report.clips and not report.characters  # nothing tracked or rigged: Ray not even started
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if not p.name.startswith("report.")} == {
        n: t for n, t in before.items() if not n.startswith("report.")}  # no output rewritten

    vertices, faces = creature
    save_mesh(folder / "broken.obj", vertices * 2, faces)  # the broken character is fixed
    report = run_batch(jobs, out, resume=True, workers=2)
    status = {r.name: r.status for r in report.jobs}
    assert status == {"clip0-creature": "cached", "clip0-broken": "done", "clip1-creature": "cached", "clip1-broken": "done"}
    assert all(r.cached for r in report.clips.values()) and len(report.clips) == 2  # tracks read back, not redone
    assert [r.cached for r in report.characters.values()] == [False]  # only the changed character rigged


@pytest.mark.slow  # two animate processes and three batch runs
def test_bench_quick_run(tmp_path):
    from conftest import load_bench

    bench = load_bench("batch")
    results = bench.main(quick=True, out=tmp_path)
    assert results["batch_status"] == {"done": 2, "failed": 2}, results["batch_errors"]
    assert results["resume_status"] == {"cached": 2, "failed": 2} and results["resume_redone"] == []
    assert results["changed_redone"] == results["changed_expected"] and len(results["changed_expected"]) == 2


@pytest.mark.slow  # two Ray runs
def test_ctrl_c_keeps_the_finished_jobs_and_resume_does_the_rest(tmp_path):
    """SIGINT to the batch's process group (what Ctrl-C in a terminal sends: Ray's own
    processes get it too) once a job has finished: exit 130, the finished jobs' outputs and
    records kept, the others ``cancelled``, no partial file, no Ray process or session
    folder left; ``--resume`` then keeps the finished jobs and runs only the others."""
    pytest.importorskip("ray")
    import psutil

    from animacy.batch import run_batch
    from animacy.io.mesh import save_mesh
    from animacy.pipeline import demo_video
    from animacy.retarget.creature import make_creature

    demo_video(tmp_path / "clip.mp4", seconds=1.0, fps=15.0, size=(320, 240))
    save_mesh(tmp_path / "creature.obj", *make_creature(resolution=40))
    # Six jobs sharing one clip and one character: with 2 workers, four are left when the first finishes.
    (tmp_path / "jobs.csv").write_text("video,character,keyframe,name\n" +
                                       "".join(f"clip.mp4,creature.obj,{k},k{k}\n" for k in range(6)))
    out = tmp_path / "out"
    private = Path(tempfile.mkdtemp(prefix="abt-"))  # its own TMPDIR, as in batch_run
    batch = subprocess.Popen([sys.executable, "-m", "animacy.cli", "batch", str(tmp_path / "jobs.csv"), "-o", str(out),
                              "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True, env={**os.environ, "TMPDIR": str(private)})
    records = out / ".cache" / "jobs"
    while not (records.is_dir() and any(records.iterdir())):
        assert batch.poll() is None, batch.communicate()[1]  # it must not end before being interrupted
        time.sleep(0.1)
    ray_processes = psutil.Process(batch.pid).children(recursive=True)
    os.killpg(batch.pid, signal.SIGINT)
    _, err = batch.communicate()

    assert batch.returncode == 130
    report = json.loads((out / "report.json").read_text())
    assert report["interrupted"]
    status = {job["name"]: job["status"] for job in report["jobs"]}
    finished = sorted(n for n, s in status.items() if s == "done")
    assert 0 < len(finished) < 6 and report["counts"]["cancelled"] == 6 - len(finished)
    assert f"interrupted: {len(finished)} of 6 jobs finished and kept, {6 - len(finished)} cancelled" in err
    for job in report["jobs"]:
        if job["status"] == "done":
            assert all((out / f).stat().st_size > 0 for f in job["outputs"] + [job["thumbnail"]])
    assert not list(out.glob(".*.partial*"))
    _, alive = psutil.wait_procs(ray_processes, timeout=60)
    assert not alive
    assert not list(private.glob("animacy-ray-*"))
    shutil.rmtree(private)

    resumed = run_batch(read_manifest(tmp_path / "jobs.csv"), out, resume=True, workers=2)
    assert sorted(r.name for r in resumed.jobs if r.status == "cached") == finished
    assert sorted(r.name for r in resumed.jobs if r.status == "done") == sorted(set(status) - set(finished))
