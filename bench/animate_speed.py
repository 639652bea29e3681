"""Wall-clock and CPU time of ``animacy animate`` stage by stage (issue 8: ≤ 15 s on 2 cores).

    .venv/bin/python bench/animate_speed.py [SECONDS] [RESOLUTION]

Makes a SECONDS (default 10) 640×480 synthetic performer clip (the demo's
:func:`animacy.pipeline.demo_video`, a procedural walk) and the demo creature
(:func:`animacy.retarget.creature.make_creature` at RESOLUTION, default 104: about 20k
triangles), both cached in ``bench/out/animate_speed/``, then runs
:func:`animacy.pipeline.animate` with glTF, BVH and preview outputs. Prints the pipeline's
stage table (wall and CPU seconds; CPU counts all of the process's threads, the number
that matters on a shared machine), the totals, and the load average.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy.io.mesh import load_mesh, save_mesh  # noqa: E402
from animacy.pipeline import animate, demo_video  # noqa: E402
from animacy.retarget.creature import make_creature  # noqa: E402

OUT = ROOT / "bench" / "out" / "animate_speed"


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    resolution = int(sys.argv[2]) if len(sys.argv) > 2 else 104
    OUT.mkdir(parents=True, exist_ok=True)
    video = OUT / f"walk_{seconds:g}s.mp4"
    if not video.exists():
        demo_video(video, seconds)
    mesh = OUT / f"creature_{resolution}.obj"
    if not mesh.exists():
        save_mesh(mesh, *make_creature(resolution))
    vertices, faces = load_mesh(mesh)
    print(f"clip {video.name}; mesh {len(vertices)} vertices, {len(faces)} triangles")
    wall, cpu = time.perf_counter(), time.process_time()
    log, _ = animate(video, mesh, OUT / "creature.glb", bvh=OUT / "creature.bvh", preview=OUT / "preview.mp4",
                     mesh_arrays=(vertices, faces))
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(f"{'stage':<10} {'wall s':>7} {'CPU s':>6}  result")
    for name, sec, note in log.rows:
        print(f"{name:<10} {sec:7.2f} {log.cpu[name]:6.2f}  {note}")
    print(f"{'total':<10} {wall:7.2f} {cpu:6.2f}  wall; CPU {cpu:.2f} s ({cpu / wall:.2f} cores); target 15 s")
    print("load average: " + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
