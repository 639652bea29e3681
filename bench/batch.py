"""animacy batch against one `animacy animate` process per pair, on this machine.

    .venv/bin/python bench/batch.py            # 4 clips (one broken) × 3 characters = 12 jobs
    .venv/bin/python bench/batch.py --quick    # (the 1 s built-in performer + the broken clip) × 2 characters

Inputs: the two real clips of ../shared/data/video, a 3 s render of CMU 131_01
(``animacy synth``) and a broken clip (the first 64 KB of one of the real ones: its jobs
must fail with their one-line reason and nothing else); characters a copy of the RigNet
mesh 8184 (the one the bench changes), libigl's knight and the built-in creature. Every
run writes the same outputs: glb, bvh, map, preview video.

Prints, each run timed from the command's start to its exit (Ray's start included) and
with the peak memory of its whole process tree, as the sum of the processes' RSS and as
their PSS (pages shared between Ray's processes, its object store among them, counted once):

1. the pairs as sequential ``animacy animate`` processes, then ``animacy batch`` on them;
2. the batch's breakdown: N clips tracked and lifted, M characters rigged and skinned,
   N × M jobs (map, transfer, outputs), as the seconds the stages took in the tasks;
3. ``--resume`` with nothing changed, then after one character file changed (the jobs
   redone are those whose record in ``.cache/jobs`` was rewritten);
4. a fault run: one Ray worker killed (SIGKILL, by the pid its job logged) in the middle
   of a job; every good job must finish and the killed one be retried;
5. peak memory of 12 jobs and of 48 (each pair at 4 key frames), both with the clips and
   characters read from the cache and without previews, so that the runs differ only in
   the number of jobs.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
ANIMACY = [sys.executable, "-m", "animacy.cli"]


@dataclass
class Run:
    """One timed command: wall seconds, the peaks over its run of its process tree's
    summed RSS and PSS and of its largest process's RSS, in bytes, and its exit code."""

    wall: float
    peak_rss: int
    peak_pss: int
    peak_process: int
    code: int


def tree_memory(process: psutil.Process) -> tuple[int, int, int]:
    """``(RSS, PSS, largest RSS)`` of ``process`` and all its descendants: the first two
    summed, the last the largest one process has; in bytes."""
    rss = pss = largest = 0
    for p in [process, *process.children(recursive=True)]:
        try:
            info = p.memory_full_info()
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
        rss, pss, largest = rss + info.rss, pss + info.pss, max(largest, info.rss)
    return rss, pss, largest


def timed(command: list[str], during=None) -> Run:
    """Run ``command`` (exit code 0, or 2 when some of its jobs failed); ``during(process)``
    runs in a thread while it does."""
    start = time.perf_counter()
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    watched = psutil.Process(process.pid)
    peak = [0, 0, 0]

    def sample():
        while process.poll() is None:
            peak[:] = map(max, peak, tree_memory(watched))
            time.sleep(0.5)

    threads = [threading.Thread(target=sample, daemon=True)]
    if during is not None:
        threads.append(threading.Thread(target=during, args=(process,), daemon=True))
    for t in threads:
        t.start()
    _, err = process.communicate()
    for t in threads:
        t.join()
    wall = time.perf_counter() - start
    if process.returncode not in (0, 2):
        raise SystemExit(f"{' '.join(command)} failed ({process.returncode}):\n{err[-3000:]}")
    return Run(wall, *peak, process.returncode)


def make_inputs(folder: Path, quick: bool) -> tuple[list[Path], list[Path]]:
    from animacy.io.mesh import save_mesh
    from animacy.pipeline import demo_video
    from animacy.retarget.creature import make_creature

    folder.mkdir(parents=True, exist_ok=True)
    broken = folder / "broken.mp4"  # a download cut short: the container cannot be opened
    broken.write_bytes((DATA / "video" / "mmhuman3d_single_person_demo.mp4").read_bytes()[:65536])
    # Fresh copies each run: the resume case changes the first character.
    rignet = folder / "8184_ori.obj"
    shutil.copyfile(DATA / "rignet" / "8184_ori.obj", rignet)
    creature = folder / "creature.obj"
    save_mesh(creature, *make_creature(resolution=40 if quick else 96))
    if quick:
        demo = folder / "performer.mp4"
        if not demo.exists():
            demo_video(demo, seconds=1.0, fps=15.0, size=(320, 240))
        return [demo, broken], [rignet, creature]
    synth = folder / "cmu_131_01" / "video.mp4"
    if not synth.exists():
        subprocess.run([*ANIMACY, "synth", str(DATA / "mocap" / "cmu_131_01_scaled.bvh"), "-o", str(synth.parent),
                        "--frames", "0:360", "--size", "640x480"],  # 3 s of the 120 fps capture
                       cwd=ROOT, check=True, capture_output=True)
    clips = [DATA / "video" / "openpose_video.avi", DATA / "video" / "mmhuman3d_single_person_demo.mp4", synth, broken]
    return clips, [rignet, DATA / "meshes" / "libigl_decimated-knight.off", creature]


def write_manifest(path: Path, clips, characters, keyframes=(None,)) -> list[str]:
    rows, names = [], []
    for clip in clips:
        for character in characters:
            for key in keyframes:
                name = f"{clip.parent.name if clip.name == 'video.mp4' else clip.stem}-{character.stem}"
                name += "" if key is None else f"-k{key}"
                rows.append(f"{clip},{character},{'' if key is None else key},{name}")
                names.append(name)
    path.write_text("video,character,keyframe,name\n" + "\n".join(rows) + "\n")
    return names


def report(out: Path) -> dict:
    return json.loads((out / "report.json").read_text())


def statuses(data: dict) -> dict[str, int]:
    return {s: n for s, n in data["counts"].items() if n}


def batch_command(manifest: Path, out: Path, *extra: str) -> list[str]:
    return [*ANIMACY, "batch", str(manifest), "-o", str(out), "--workers", "2", *extra]


def kill_a_worker(out: Path, killed: dict):
    """A ``during`` hook: once three jobs have started, SIGKILL the worker (by the pid its
    job logged) of the latest one still running a second later; record which job it was."""
    def during(process):
        attempts, finished = out / ".cache" / "attempts", out / ".cache" / "jobs"
        while process.poll() is None:
            started = sorted(attempts.glob("*"), key=lambda p: p.stat().st_mtime) if attempts.is_dir() else []
            running = [p for p in started if not (finished / f"{p.name}.json").exists()]
            if len(started) >= 3 and running:
                time.sleep(1.0)
                job = running[-1]
                if (finished / f"{job.name}.json").exists():
                    continue  # finished meanwhile: take another
                pid = int(job.read_text().split()[0])
                os.kill(pid, signal.SIGKILL)
                killed.update(job=job.name, pid=pid)
                return
            time.sleep(0.2)
    return during


def breakdown(data: dict) -> dict[str, tuple[int, float]]:
    """``{part: (count, seconds)}``: the stages' own seconds, summed per part."""
    clips = [c for c in data["clips"].values() if not c["cached"] and not c["error"]]
    characters = [c for c in data["characters"].values() if not c["cached"] and not c["error"]]
    jobs = [j for j in data["jobs"] if j["status"] == "done"]
    own = ("map", "transfer", "write", "preview", "thumbnail")
    return {"tracks (track + lift)": (len(clips), sum(sum(c["seconds"].values()) for c in clips)),
            "rigs (skeleton + skin)": (len(characters), sum(sum(c["seconds"].values()) for c in characters)),
            "jobs (map, transfer, outputs)": (len(jobs), sum(sum(j["seconds"].get(s, 0) for s in own) for j in jobs))}


def record_times(out: Path) -> dict[str, int]:
    """``{job name: mtime}`` of the job records a batch into ``out`` wrote (finished or failed jobs)."""
    return {p.stem: p.stat().st_mtime_ns for p in (out / ".cache" / "jobs").glob("*.json")}


def resumed(manifest: Path, out: Path) -> tuple[float, list[str]]:
    """``--resume`` of the batch in ``out``: its wall seconds and the jobs it redid (those
    whose record in ``.cache/jobs`` it rewrote)."""
    before = record_times(out)
    wall = timed(batch_command(manifest, out, "--resume")).wall
    return wall, sorted(n for n, t in record_times(out).items() if before.get(n) != t)


def memory_fields(prefix: str, run: Run) -> dict:
    return {f"{prefix}_s": run.wall, f"{prefix}_rss": run.peak_rss, f"{prefix}_pss": run.peak_pss,
            f"{prefix}_process": run.peak_process}


def with_cached_inputs(source: Path, target: Path) -> Path:
    """``target`` holding a copy of the clips' and characters' cache of the batch in ``source``."""
    for part in ("clips", "characters"):
        shutil.copytree(source / ".cache" / part, target / ".cache" / part)
    return target


def main(quick: bool = False, out: Path | None = None) -> dict:
    out = out or ROOT / "bench" / "out" / ("batch_quick" if quick else "batch")
    shutil.rmtree(out / "runs", ignore_errors=True)
    clips, characters = make_inputs(out / "inputs", quick)
    runs = out / "runs"
    manifest = runs / "jobs.csv"
    runs.mkdir(parents=True)
    names = write_manifest(manifest, clips, characters)
    pairs = [(c, m) for c in clips for m in characters]
    results: dict = {"jobs": len(names), "clips": len(clips), "characters": len(characters)}

    # 1. sequential animate processes, then the batch
    sequential = []
    for name, (clip, mesh) in zip(names, pairs):
        target = runs / "sequential" / name
        sequential.append(timed([*ANIMACY, "animate", str(clip), str(mesh), "-o", f"{target}.glb", "--bvh", f"{target}.bvh",
                                 "--preview", f"{target}.mp4", "--write-map", f"{target}.map.json"]))
    failed = sum(run.code != 0 for run in sequential)
    total = Run(sum(run.wall for run in sequential), max(run.peak_rss for run in sequential),
                max(run.peak_pss for run in sequential), max(run.peak_process for run in sequential),
                max(run.code for run in sequential))
    results.update(memory_fields("sequential", total), sequential_failed=failed)
    first = runs / "batch"
    results.update(memory_fields("batch", timed(batch_command(manifest, first))))
    data = report(first)
    results.update(batch_status=statuses(data), breakdown=breakdown(data),
                   batch_errors=sorted({j["error"] for j in data["jobs"] if j["error"]}))

    # 3. resume: nothing changed, then one character file changed
    wall, redone = resumed(manifest, first)
    results.update(resume_s=wall, resume_status=statuses(report(first)), resume_redone=redone)
    changed = characters[0]  # the copy of the RigNet mesh
    with open(changed, "a") as file:
        file.write("# changed\n")
    wall, redone = resumed(manifest, first)
    results.update(changed_s=wall, changed_status=statuses(report(first)), changed_redone=redone,
                   changed_expected=sorted(n for n, (_, m) in zip(names, pairs) if m == changed))

    if not quick:
        # 4. fault run, clips and characters from the first run's cache
        fault = with_cached_inputs(first, runs / "fault")
        killed: dict = {}
        run = timed(batch_command(manifest, fault, "--resume"), kill_a_worker(fault, killed))
        data = report(fault)
        jobs = {j["name"]: j for j in data["jobs"]}
        good = [j for j in data["jobs"] if Path(j["video"]) != clips[-1]]  # all but the broken clip's
        results.update(memory_fields("fault", run), fault_status=statuses(data), fault_killed=killed,
                       fault_attempts=jobs[killed["job"]]["attempts"] if killed else None,
                       fault_killed_status=jobs[killed["job"]]["status"] if killed else None,
                       fault_good=len(good),
                       fault_good_complete=sum(j["status"] == "done" and all((fault / f).is_file() for f in j["outputs"])
                                               for j in good))

        # 5. memory: 12 jobs, then 48 (each pair at 4 key frames), inputs cached, no previews
        for label, keyframes in (("mem12", (None,)), ("mem48", (0, 1, 2, 3))):
            folder = with_cached_inputs(first, runs / label)
            count = len(write_manifest(runs / f"{label}.csv", clips, characters, keyframes))
            run = timed(batch_command(runs / f"{label}.csv", folder, "--resume", "--no-preview"))
            results.update(memory_fields(label, run), **{f"{label}_jobs": count, f"{label}_status": statuses(report(folder))})

    print_tables(results, quick)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    return results


def print_tables(r: dict, quick: bool) -> None:
    mb = 2**20

    def memory(prefix: str) -> str:
        return f"{r[f'{prefix}_rss'] / mb:.0f} | {r[f'{prefix}_pss'] / mb:.0f} | {r[f'{prefix}_process'] / mb:.0f}"

    print(f"\n{r['clips']} clips × {r['characters']} characters = {r['jobs']} jobs (one clip is a broken file)")
    print("\n| run | wall s | ratio | peak RSS MB (sum) | peak PSS MB | largest process MB | jobs |")
    print("|---|---|---|---|---|---|---|")
    print(f"| {r['jobs']} × `animacy animate` (one process each, in turn) | {r['sequential_s']:.1f} | 1.00 | "
          f"{memory('sequential')} | {r['jobs'] - r['sequential_failed']} ok, {r['sequential_failed']} failed |")
    ratio = r["batch_s"] / r["sequential_s"]
    print(f"| `animacy batch --workers 2` | {r['batch_s']:.1f} | **{ratio:.2f}** of sequential (target ≤ 0.5: "
          f"{'met' if ratio <= 0.5 else 'NOT met'}) | {memory('batch')} | {r['batch_status']} |")
    ratio = r["resume_s"] / r["batch_s"]
    print(f"| `--resume`, nothing changed | {r['resume_s']:.1f} | **{ratio:.3f}** of batch (target ≤ 0.05: "
          f"{'met' if ratio <= 0.05 else 'NOT met'}) | | | | {r['resume_status']}; redone: {r['resume_redone'] or 'none'} |")
    ok = r["changed_redone"] == r["changed_expected"]
    print(f"| `--resume`, one character changed | {r['changed_s']:.1f} | {r['changed_s'] / r['batch_s']:.2f} of batch | | | | "
          f"{r['changed_status']}; redone = its {len(r['changed_expected'])} jobs: {'yes' if ok else 'NO ' + str(r['changed_redone'])} |")
    if not quick:
        print(f"| fault: worker of `{r['fault_killed'].get('job')}` SIGKILLed, inputs cached | {r['fault_s']:.1f} | | "
              f"{memory('fault')} | {r['fault_status']}; killed job {r['fault_killed_status']} after {r['fault_attempts']} "
              f"attempts; {r['fault_good_complete']}/{r['fault_good']} good jobs with all outputs |")
        for label in ("mem12", "mem48"):
            print(f"| {r[f'{label}_jobs']} jobs, inputs cached, `--no-preview` | {r[f'{label}_s']:.1f} | | {memory(label)} | "
                  f"{r[f'{label}_status']} |")
    print("\n| batch breakdown (first run) | count | task seconds | per item |")
    print("|---|---|---|---|")
    for part, (count, seconds) in r["breakdown"].items():
        print(f"| {part} | {count} | {seconds:.1f} | {seconds / max(count, 1):.1f} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a 1 s clip and the broken clip × 2 characters; no fault or memory runs")
    parser.add_argument("--out", type=Path, default=None, help="folder for inputs and runs (default bench/out/batch)")
    args = parser.parse_args()
    main(args.quick, args.out)
