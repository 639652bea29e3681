"""Render speed of the synthetic clips and the size of a 10 s clip.

    .venv/bin/python bench/synth_speed.py [FRAMES]

Renders the first FRAMES (default 150) output frames of CMU 131_01 at 640×480 from the
45° view: mannequin mesh building, the GL render with depth read-back (4× MSAA, and
without MSAA for comparison), and the whole ``render_clip`` with H.264 encoding. Prints
wall-clock frames per second and CPU seconds per frame (all threads of the process, so
the number that matters when the machine is shared), and the load average. Then writes a
10 s clip (300 frames) to ``bench/out/synth_speed/`` and prints its size.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy.capture.schema import schema_positions  # noqa: E402
from animacy.io.bvh import read_bvh  # noqa: E402
from animacy.render import Renderer  # noqa: E402
from animacy.synth import CameraSpec, generate_motion, render_clip  # noqa: E402
from animacy.synth.clip import make_scene  # noqa: E402
from animacy.synth.performer import Appearance, Mannequin, head_rotations, stature  # noqa: E402

MOCAP = ROOT.parent / "shared" / "data" / "mocap" / "cmu_131_01_scaled.bvh"
OUT = ROOT / "bench" / "out" / "synth_speed"


def timed(fn, frames: int) -> tuple[float, float]:
    """(frames per wall second, CPU ms per frame) of ``fn(f)`` over ``frames`` frames."""
    wall, cpu = time.perf_counter(), time.process_time()
    for f in range(frames):
        fn(f)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return frames / wall, 1000 * cpu / frames


def main() -> None:
    frames = int(sys.argv[1]) if len(sys.argv) > 1 else 150
    motion = read_bvh(MOCAP).resample(30.0)
    joints, heads = schema_positions(motion), head_rotations(motion)
    frames = min(frames, motion.num_frames)
    tall = stature(joints)
    scene = make_scene(joints, tall, 0, CameraSpec(45, 5, None, 50), (640, 480))
    man = Mannequin(tall, Appearance())
    meshes = [man.mesh(joints[f], heads[f]) for f in range(frames)]
    rows = [("mannequin mesh", *timed(lambda f: man.mesh(joints[f], heads[f]), frames))]
    for msaa in (4, 0):
        with Renderer(640, 480, msaa=msaa) as r:
            r.render([meshes[0]], scene.camera, scene.background, scene.lighting)  # compile shaders
            rows.append((f"GL render + depth, msaa {msaa}", *timed(
                lambda f: r.render([meshes[f]], scene.camera, scene.background, scene.lighting, return_depth=True),
                frames)))
    clip_motion = motion.slice(0, frames * 4)
    wall, cpu = time.perf_counter(), time.process_time()
    render_clip(clip_motion, OUT / "cmu_part", seed=0, camera=CameraSpec(45, 5, None, 50), fps=30.0)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    n = round(clip_motion.duration * 30) + 1
    rows.append(("render_clip (mesh+GL+truth+H.264)", n / wall, 1000 * cpu / n))
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n")
    print("| step (640×480) | frames/s (wall) | CPU ms/frame |")
    print("|---|---:|---:|")
    for name, fps, ms in rows:
        print(f"| {name} | {fps:.1f} | {ms:.1f} |")
    walk = generate_motion("walk", seconds=10.0, fps=30.0, seed=0)
    clip = render_clip(walk, OUT / "walk_10s", seed=0, camera=CameraSpec(45, 5, None, 50))
    video, truth = OUT / "walk_10s" / "video.mp4", OUT / "walk_10s" / "truth.json"
    print(f"\n10 s clip ({clip.truth.num_frames} frames, 640×480, generated walk, 45° view): "
          f"video.mp4 {video.stat().st_size / 1e6:.2f} MB, truth.json {truth.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
