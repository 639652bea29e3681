"""The Blender add-on's cost over the shell (issue 21: overhead ≤ 10 %) and the scene it leaves.

    .venv/bin/python bench/blender_addon.py [--quick] [--repeats N]

For each character (RigNet meshes from ``../shared/data/rignet/``; ``--quick``: the
smallest, once) and the shared 3.3 s clip, alternately: ``animacy --progress-lines animate
VIDEO MESH -o OUT.glb`` from the shell (the command line the add-on runs), and headless
Blender 3.4 running :file:`tests/blender_addon_scene.py` (install the zip written by
``animacy blender-addon``, import the mesh, ``animacy.animate`` on it). The operator's time
covers exporting the character, the same animacy run and putting the result on the mesh.
Prints per character the median wall and CPU times (the machine may be shared: CPU time is
what the add-on adds whatever else runs), the overheads, and the scene's counts after the run.
``ANIMACY_BPY_PYTHON=/path/to/python`` (a Python with PyPI's ``bpy``) runs the Blender side
with Blender 4.x as a module instead.
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy.eval.blender import run_blender_script  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
VIDEO = DATA / "video" / "mmhuman3d_single_person_demo.mp4"
CHARACTERS = ["8184_ori", "2982_ori", "3318_ori"]  # 334, ~1k, ~2.7k vertices
ANIMACY = Path(sys.executable).with_name("animacy")
SCRIPT = ROOT / "tests" / "blender_addon_scene.py"
OUT = ROOT / "bench" / "out" / "blender_addon"


def children_cpu() -> float:
    """CPU seconds (user + system) of this process's finished children so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def shell_seconds(mesh: Path, output: Path) -> tuple[float, float]:
    """Wall and CPU seconds of the add-on's animacy command run from the shell."""
    start, cpu = time.perf_counter(), children_cpu()
    done = subprocess.run([str(ANIMACY), "--progress-lines", "animate", str(VIDEO), str(mesh), "-o", str(output)],
                          capture_output=True, text=True)
    seconds, cpu = time.perf_counter() - start, children_cpu() - cpu
    if done.returncode != 0:
        raise RuntimeError(done.stdout[-2000:])
    return seconds, cpu


def operator_report(addon: Path, mesh: Path, work: Path) -> dict:
    """:file:`tests/blender_addon_scene.py`'s report, the add-on's files kept in ``work``."""
    env = {"BLENDER_USER_SCRIPTS": str(work / "blender_scripts"), "TMPDIR": str(work)}
    saved = {key: os.environ.get(key) for key in env}
    os.environ.update(env)
    try:
        return run_blender_script(SCRIPT, addon, ANIMACY, VIDEO, mesh, timeout=600,
                                  bpy_python=os.environ.get("ANIMACY_BPY_PYTHON"))
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key)
            else:
                os.environ[key] = value


def main(argv: list[str] | None = None) -> list[dict]:
    """Print the table; per character ``{"character", "shell_s", "operator_s", "overhead",
    "shell_cpu_s", "operator_cpu_s", "cpu_overhead", "report"}`` (medians; the last run's
    scene report)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the smallest character, once")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    characters, repeats = (CHARACTERS[:1], 1) if args.quick else (CHARACTERS, args.repeats)
    OUT.mkdir(parents=True, exist_ok=True)
    addon = OUT / "animacy_blender.zip"
    subprocess.run([str(ANIMACY), "blender-addon", "-o", str(addon)], check=True, capture_output=True)
    print(f"clip {VIDEO.name}; {repeats} run(s) each, shell and Blender alternating")
    print("wall: seconds; CPU: seconds of user + system time (operator: Blender's own + its animacy subprocess's)")
    print(f"{'character':<10} {'verts':>6} {'shell s':>8} {'operator s':>10} {'overhead':>8} {'shell CPU':>9} "
          f"{'op. CPU':>15} {'CPU overh.':>10}  {'bones':>5} {'groups':>6} {'weighted':>8} {'frames':>6} {'fps':>4}  materials")
    results = []
    for name in characters:
        mesh = DATA / "rignet" / f"{name}.obj"
        shell, shell_cpu, operator, blender_cpu, animacy_cpu, report = [], [], [], [], [], {}
        for _ in range(repeats):
            with tempfile.TemporaryDirectory(dir=OUT) as work:
                wall, cpu = shell_seconds(mesh, Path(work) / "out.glb")
                shell.append(wall)
                shell_cpu.append(cpu)
                report = operator_report(addon, mesh, Path(work))
                operator.append(report["after_animate"]["seconds"])
                blender_cpu.append(report["after_animate"]["blender_cpu_seconds"])
                animacy_cpu.append(report["after_animate"]["animacy_cpu_seconds"])
        animated = report["after_animate"]["meshes"]["first"]
        (action_range,) = report["after_animate"]["actions"].values()
        median = statistics.median
        overhead = median(operator) / median(shell) - 1.0
        operator_cpu = [b + a for b, a in zip(blender_cpu, animacy_cpu)]
        cpu_overhead = median(operator_cpu) / median(shell_cpu) - 1.0
        print(f"{name:<10} {animated['vertices']:>6} {median(shell):8.2f} {median(operator):10.2f} {overhead:+8.1%} "
              f"{median(shell_cpu):9.2f} {median(blender_cpu):6.2f} + {median(animacy_cpu):6.2f} {cpu_overhead:+10.1%}  "
              f"{report['armatures'][animated['armature']]:>5} {animated['vertex_groups']:>6} "
              f"{animated['weighted_vertices']:>8} {int(action_range[1] - action_range[0]) + 1:>6} "
              f"{report['after_animate']['fps']:>4g}  {', '.join(animated['materials'])}")
        print(f"{'':<10} runs: shell {', '.join(f'{s:.2f}' for s in shell)}; operator {', '.join(f'{s:.2f}' for s in operator)}")
        results.append({"character": name, "shell_s": median(shell), "operator_s": median(operator),
                        "overhead": overhead, "shell_cpu_s": median(shell_cpu), "operator_cpu_s": median(operator_cpu),
                        "cpu_overhead": cpu_overhead, "report": report})
    print(f"Blender {'.'.join(map(str, results[-1]['report']['blender']))}; target: overhead ≤ 10 %; load average: "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores")
    return results


if __name__ == "__main__":
    main()
