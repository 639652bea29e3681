"""animacy batch against one `animacy animate` process per pair, on this machine.

    .venv/bin/python bench/batch.py            # 4 clips × 3 characters + a broken mesh
    .venv/bin/python bench/batch.py --quick    # 2 short clips × (1 character + the broken mesh)

Inputs: the two real clips of ../shared/data/video, a 3 s render of CMU 131_01
(``animacy synth``) and the built-in performer (``pipeline.demo_video``); characters a
RigNet mesh, libigl's knight and the built-in creature, plus a mesh file that is not a
mesh (its jobs must fail with their one-line reason and nothing else). Every run writes
the same outputs: glb, bvh, map, preview video.

Prints, each run timed from the command's start to its exit (Ray's start included) and
with the peak memory (PSS, so pages shared by Ray's processes count once) of its whole
process tree:

1. the pairs as sequential ``animacy animate`` processes, then ``animacy batch`` on them;
2. the batch's breakdown: N clips tracked and lifted, M characters rigged and skinned,
   N × M jobs (map, transfer, outputs), as the CPU seconds the stages took in the tasks;
3. ``--resume`` with nothing changed, then after one character file changed;
4. a fault run: one Ray worker killed (SIGKILL, by the pid its job logged) in the middle
   of a job; every good job must finish and the killed one be retried;
5. peak memory with the jobs ×4 (each pair at 4 key frames), clips and characters read
   from the cache in both runs compared.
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
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
ANIMACY = [sys.executable, "-m", "animacy.cli"]


def tree_pss(process: psutil.Process) -> int:
    """Proportional set size of ``process`` and all its descendants, in bytes."""
    total = 0
    for p in [process, *process.children(recursive=True)]:
        try:
            total += p.memory_full_info().pss
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            pass
    return total


def timed(command: list[str], during=None) -> tuple[float, int, int]:
    """Run ``command``; returns ``(wall seconds, peak tree PSS bytes, exit code)``.
    ``during(process)`` runs in a thread while it does."""
    start = time.perf_counter()
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    watched = psutil.Process(process.pid)
    peak = [0]

    def sample():
        while process.poll() is None:
            peak[0] = max(peak[0], tree_pss(watched))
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
    return wall, peak[0], process.returncode


def make_inputs(folder: Path, quick: bool) -> tuple[list[Path], list[Path]]:
    from animacy.io.mesh import save_mesh
    from animacy.pipeline import demo_video
    from animacy.retarget.creature import make_creature

    folder.mkdir(parents=True, exist_ok=True)
    demo = folder / "performer.mp4"
    if not demo.exists():
        demo_video(demo, seconds=1.0 if quick else 3.0, fps=15.0 if quick else 30.0, size=(320, 240) if quick else (640, 480))
    synth = folder / "cmu_131_01" / "video.mp4"
    if not synth.exists():
        frames = "0:120" if quick else "0:360"  # 1 s or 3 s of the 120 fps capture
        subprocess.run([*ANIMACY, "synth", str(DATA / "mocap" / "cmu_131_01_scaled.bvh"), "-o", str(synth.parent),
                        "--frames", frames, "--size", "320x240" if quick else "640x480"],
                       cwd=ROOT, check=True, capture_output=True)
    creature = folder / "creature.obj"
    save_mesh(creature, *make_creature(resolution=40 if quick else 96))
    broken = folder / "broken.obj"
    broken.write_text("v 0 0 0\nnot a mesh\n")
    if quick:
        return [demo, synth], [creature, broken]
    clips = [DATA / "video" / "openpose_video.avi", DATA / "video" / "mmhuman3d_single_person_demo.mp4", synth, demo]
    return clips, [DATA / "rignet" / "8184_ori.obj", DATA / "meshes" / "libigl_decimated-knight.off", creature, broken]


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
    seq_wall, seq_peak, seq_failed = 0.0, 0, 0
    for name, (clip, mesh) in zip(names, pairs):
        target = runs / "sequential" / name
        wall, peak, code = timed([*ANIMACY, "animate", str(clip), str(mesh), "-o", f"{target}.glb", "--bvh", f"{target}.bvh",
                                  "--preview", f"{target}.mp4", "--write-map", f"{target}.map.json"])
        seq_wall += wall
        seq_peak = max(seq_peak, peak)
        seq_failed += code != 0
    first = runs / "batch"
    wall, peak, _ = timed(batch_command(manifest, first))
    data = report(first)
    results.update(sequential_s=seq_wall, sequential_peak=seq_peak, sequential_failed=seq_failed, batch_s=wall,
                   batch_peak=peak, batch_status=statuses(data), breakdown=breakdown(data))

    # 3. resume: nothing changed, then one character file changed
    wall, _, _ = timed(batch_command(manifest, first, "--resume"))
    results.update(resume_s=wall, resume_status=statuses(report(first)))
    changed = characters[-2]  # the creature (an input this bench made)
    with open(changed, "a") as file:
        file.write("# changed\n")
    wall, _, _ = timed(batch_command(manifest, first, "--resume"))
    data = report(first)
    redone = sorted(j["name"] for j in data["jobs"] if j["status"] == "done")
    results.update(changed_s=wall, changed_status=statuses(data), changed_redone=redone,
                   changed_expected=sorted(n for n, (_, m) in zip(names, pairs) if m == changed))

    if not quick:
        # 4. fault run, clips and characters from the first run's cache
        fault = runs / "fault"
        for part in ("clips", "characters"):
            shutil.copytree(first / ".cache" / part, fault / ".cache" / part)
        killed: dict = {}
        wall, peak, _ = timed(batch_command(manifest, fault, "--resume"), kill_a_worker(fault, killed))
        data = report(fault)
        jobs = {j["name"]: j for j in data["jobs"]}
        results.update(fault_s=wall, fault_peak=peak, fault_status=statuses(data), fault_killed=killed,
                       fault_attempts=jobs[killed["job"]]["attempts"] if killed else None,
                       fault_killed_status=jobs[killed["job"]]["status"] if killed else None)

        # 5. memory with 4× the jobs (each pair at 4 key frames), inputs from the cache
        many = runs / "many"
        for part in ("clips", "characters"):
            shutil.copytree(first / ".cache" / part, many / ".cache" / part)
        many_names = write_manifest(runs / "many.csv", clips, characters, keyframes=(0, 1, 2, 3))
        wall, peak, _ = timed(batch_command(runs / "many.csv", many, "--resume"))
        results.update(many_jobs=len(many_names), many_s=wall, many_peak=peak, many_status=statuses(report(many)))

    print_tables(results, quick)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    return results


def print_tables(r: dict, quick: bool) -> None:
    mb = 2**20
    print(f"\n{r['clips']} clips × {r['characters']} characters = {r['jobs']} jobs (one character is a broken file)")
    print("\n| run | wall s | × sequential | peak PSS MB | jobs |")
    print("|---|---|---|---|---|")
    print(f"| {r['jobs']} × `animacy animate` (one process each) | {r['sequential_s']:.1f} | 1.00 | "
          f"{r['sequential_peak'] / mb:.0f} | {r['jobs'] - r['sequential_failed']} ok, {r['sequential_failed']} failed |")
    print(f"| `animacy batch --workers 2` | {r['batch_s']:.1f} | {r['batch_s'] / r['sequential_s']:.2f} | "
          f"{r['batch_peak'] / mb:.0f} | {r['batch_status']} |")
    print(f"| `--resume`, nothing changed | {r['resume_s']:.1f} | {r['resume_s'] / r['batch_s']:.3f} of batch | | {r['resume_status']} |")
    ok = r["changed_redone"] == r["changed_expected"]
    print(f"| `--resume`, one character changed | {r['changed_s']:.1f} | {r['changed_s'] / r['batch_s']:.2f} of batch | | "
          f"{r['changed_status']}; redone = its {len(r['changed_expected'])} jobs: {'yes' if ok else 'NO ' + str(r['changed_redone'])} |")
    if not quick:
        print(f"| fault: worker of `{r['fault_killed'].get('job')}` SIGKILLed | {r['fault_s']:.1f} | | {r['fault_peak'] / mb:.0f} | "
              f"{r['fault_status']}; killed job {r['fault_killed_status']} after {r['fault_attempts']} attempts |")
        print(f"| {r['many_jobs']} jobs (4 key frames each), inputs cached | {r['many_s']:.1f} | | {r['many_peak'] / mb:.0f} | {r['many_status']} |")
    print("\n| batch breakdown (first run) | count | task seconds | per item |")
    print("|---|---|---|---|")
    for part, (count, seconds) in r["breakdown"].items():
        print(f"| {part} | {count} | {seconds:.1f} | {seconds / max(count, 1):.1f} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="2 short clips × 2 characters, no fault or memory runs")
    parser.add_argument("--out", type=Path, default=None, help="folder for inputs and runs (default bench/out/batch)")
    args = parser.parse_args()
    main(args.quick, args.out)
