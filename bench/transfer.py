"""Motion transfer benchmark (issue 8).

    .venv/bin/python bench/transfer.py [accuracy] [speed] [pipeline] [outputs]

* ``accuracy`` — CMU mocap (``../shared/data/mocap``) on the 12 RigNet ground-truth rigs
  with the automatic map: mean/max angle between each mapped character bone and its
  performer stretch after the key frame's rest offset (:func:`bone_direction_errors`),
  the same for whole chains (attachment → end), bone-length drift, NaN frames, foot skate.
  Also on the rigs with RigNet's duplicate joints removed, where branch joints own
  several bones (weighted Kabsch).
* ``speed`` — retargeting plus linear blend skinning (:class:`animacy.rig.Skinner`) of a
  ≥100k-vertex character (a RigNet humanoid subdivided, weights interpolated), frames/s,
  against the core per-frame :func:`animacy.rig.deform` as the baseline, same process.
* ``pipeline`` — ``animate`` on a 10 s 640×480 synthetic clip with the 17k-face demo
  creature, stage by stage; and the whole pipeline's accuracy: the lifted motion and the
  synthetic ground-truth motion retargeted onto a RigNet humanoid, mean angle between
  the two results' mapped bones; preview videos and frames of a humanoid, a quadruped
  and a butterfly driven by the lifted motion (and by the truth, ``*_truth``) to
  ``bench/out/transfer/``.
* ``outputs`` — the demo's glb through the Khronos validator and Blender's importer.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
OUT = ROOT / "bench" / "out" / "transfer"

from animacy.eval.blender import BlenderUnavailable, run_blender_script  # noqa: E402
from animacy.capture.schema import schema_positions  # noqa: E402
from animacy.eval.skeleton import drop_duplicate_joints  # noqa: E402
from animacy.io.bvh import read_bvh  # noqa: E402
from animacy.io.rignet import read_rig_txt  # noqa: E402
from animacy.retarget.chains import detect_chains, propose_map  # noqa: E402
from animacy import rotations  # noqa: E402
from animacy.retarget.transfer import yaw_rotation, bone_direction_errors, heading, plan_transfer, retarget  # noqa: E402
from animacy.rig import Rig, Skinner, deform  # noqa: E402

IDS = ["17364", "8210", "8330", "15446", "2982", "3318", "8338", "1347", "17872", "8184", "9000", "11814"]


def character(ident: str, drop: bool = False):
    mesh = trimesh.load(DATA / "rignet" / f"{ident}_ori.obj", process=False)
    skeleton, weights = read_rig_txt(DATA / "rignet" / f"{ident}_ori_rig.txt", num_vertices=len(mesh.vertices))
    if drop:
        skeleton = drop_duplicate_joints(skeleton)
    return skeleton, weights, np.asarray(mesh.vertices), np.asarray(mesh.faces)


def chain_errors(out, links, human, forward) -> np.ndarray:
    """Angles (F, pairs) between whole character chains (first owner → end) and whole human
    chains, after the key frame's rest offset (same frames as bone_direction_errors)."""
    from animacy.retarget.transfer import BoneLink

    by_pair: dict = {}
    for link in links:
        by_pair.setdefault(link.pair, []).append(link)
    merged = [BoneLink(ls[0].owner, ls[-1].child, ls[0].start_weights, ls[-1].end_weights, ls[0].source, p)
              for p, ls in by_pair.items()]
    return bone_direction_errors(out, merged, human, forward)


def foot_skate_ratio(out, pairs, contacts) -> float:
    """Planted-foot skate of the feet mapped to the human feet, in character heights/s."""
    from animacy.pipeline import foot_skate, mapped_feet

    feet, columns = mapped_feet(pairs, out.skeleton)
    return foot_skate(out, feet, contacts[:, columns]) / float(np.ptp(out.skeleton.rest_positions[:, 1]))


def human_skate(human: np.ndarray, contacts: np.ndarray, fps: float) -> float:
    """The performer's own planted-foot skate (toe tips), in performer heights/s."""
    feet = human[:, [17, 18]]  # left_foot, right_foot
    speed = np.linalg.norm(np.diff(feet[..., [0, 2]], axis=0), axis=-1) * fps
    planted = contacts[1:] & contacts[:-1]
    return float(speed[planted].mean()) / float(np.ptp(human[0, :, 1]))


def accuracy() -> None:
    print("\n## Transfer accuracy: CMU 131 BVH → RigNet ground-truth rigs (automatic map)")
    print("| rig | body | dups | pairs | bones | bone err mean / max (°) | chain err mean / max (°) | len drift | NaN "
          "| skate unlocked / locked (heights/s) | fps |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    from animacy.capture.ground import foot_contacts

    motions = {name: schema_positions(read_bvh(DATA / "mocap" / f"{name}.bvh"))[::4]
               for name in ("cmu_131_01_scaled", "cmu_131_02_scaled")}
    contacts = {name: foot_contacts(m, 30.0) for name, m in motions.items()}
    print("performer's own planted-foot skate: " + ", ".join(
        f"{name} {human_skate(m, contacts[name], 30.0):.3f} heights/s" for name, m in motions.items()))
    totals = {False: [], True: []}
    for drop in (False, True):
        for ident in IDS:
            skeleton, _, vertices, _ = character(ident, drop)
            chains = detect_chains(skeleton, vertices)
            pairs = propose_map(skeleton, vertices, chains)
            errs, cerrs, drift, nan, skate, loose, speed = [], [], 0.0, 0, [], [], []
            for name, human in motions.items():
                t0 = time.perf_counter()
                out = retarget(human, 30.0, skeleton, pairs, 0, chains, foot_contacts=contacts[name])
                speed.append(out.num_frames / (time.perf_counter() - t0))
                links = plan_transfer(skeleton, pairs, human[0], chains)
                errs.append(bone_direction_errors(out, links, human, chains.forward))
                cerrs.append(chain_errors(out, links, human, chains.forward))
                pos = out.world_positions()
                nan += int(np.sum(~np.isfinite(pos).all(axis=(1, 2))))
                child = np.flatnonzero(skeleton.parents >= 0)
                lengths = np.linalg.norm(pos[:, child] - pos[:, skeleton.parents[child]], axis=-1)
                drift = max(drift, float(np.abs(lengths - np.linalg.norm(skeleton.offsets()[child], axis=-1)).max()))
                skate.append(foot_skate_ratio(out, pairs, contacts[name]))
                unlocked = retarget(human, 30.0, skeleton, pairs, 0, chains, lock_feet=False)
                loose.append(foot_skate_ratio(unlocked, pairs, contacts[name]))
            e, c = np.concatenate(errs, axis=0), np.concatenate(cerrs, axis=0)
            totals[drop].append(e.mean())
            print(f"| {ident} | {chains.body} | {'dropped' if drop else 'kept'} | {len(pairs)} | {e.shape[1]} | "
                  f"{e.mean():.3f} / {e.max():.2f} | {c.mean():.2f} / {c.max():.2f} | {drift:.1e} | {nan} | "
                  f"{np.nanmean(loose):.3f} / {np.nanmean(skate):.3f} | {np.mean(speed):.0f} |")
    print(f"\nmean bone error over rigs: {np.mean(totals[False]):.3f}° (RigNet joints), "
          f"{np.mean(totals[True]):.3f}° (duplicates dropped); target ≤ 5°")


def subdivided_rig(ident: str, min_vertices: int = 100_000) -> Rig:
    """A RigNet character subdivided (weights interpolated) until it has ≥ min_vertices."""
    skeleton, weights, vertices, faces = character(ident)
    dense = weights.toarray()
    while len(vertices) < min_vertices:
        vertices, faces, attrs = trimesh.remesh.subdivide(vertices, faces, vertex_attributes={"w": dense})
        dense = attrs["w"]
    from animacy.rig import limit_influences

    return Rig(vertices, faces, skeleton, limit_influences(dense, 4))


def speed() -> None:
    print("\n## Speed: retargeting + skinning (LBS) of a ≥100k-vertex character")
    rig = subdivided_rig("17364")
    human = schema_positions(read_bvh(DATA / "mocap" / "cmu_131_02_scaled.bvh"))[:600]
    chains = detect_chains(rig.skeleton, rig.vertices)
    pairs = propose_map(rig.skeleton, rig.vertices, chains)
    frames = len(human)
    t0 = time.perf_counter()
    motion = retarget(human, 120.0, rig.skeleton, pairs, 0, chains)
    t_retarget = time.perf_counter() - t0
    transforms = motion.world_transforms()
    skinner = Skinner(rig)
    t0 = time.perf_counter()
    for start in range(0, frames, 100):
        skinner(transforms[start:start + 100])
    t_batched = time.perf_counter() - t0
    t0 = time.perf_counter()
    baseline_frames = 50
    for f in range(baseline_frames):
        deform(rig, transforms[f])
    t_single = (time.perf_counter() - t0) / baseline_frames * frames
    import os

    print(f"{rig.num_vertices} vertices, {rig.skeleton.num_joints} joints, {frames} frames; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print("| step | seconds | frames/s | frames/s scaled to 100k vertices |")
    print("|---|---|---|---|")
    per100k = rig.num_vertices / 100_000
    print(f"| retarget | {t_retarget:.3f} | {frames / t_retarget:.0f} | |")
    print(f"| skinning: Skinner, float32, 100-frame batches | {t_batched:.3f} | {frames / t_batched:.0f} | {frames / t_batched * per100k:.0f} |")
    print(f"| skinning: core deform, one frame a call (baseline) | {t_single:.3f} | {frames / t_single:.0f} | {frames / t_single * per100k:.0f} |")
    both = t_retarget + t_batched * 100_000 / rig.num_vertices
    print(f"| retarget + Skinner at 100k vertices | {both:.3f} | {frames / both:.0f} | (target ≥ 500) |")
    print(f"Skinner / deform speed ratio: {t_single / t_batched:.2f}")


def pipeline() -> None:
    from animacy.pipeline import animate, demo_video, write_preview
    from animacy.retarget.creature import make_creature

    OUT.mkdir(parents=True, exist_ok=True)
    print("\n## animate: 10 s 640×480 synthetic clip, demo creature")
    video = OUT / "performer_10s.mp4"
    t0 = time.perf_counter()
    truth = demo_video(video, seconds=10.0)
    print(f"(rendering the clip: {time.perf_counter() - t0:.1f} s, not part of animate)")
    vertices, faces = make_creature()
    t0 = time.perf_counter()
    log, res = animate(video, None, OUT / "creature_10s.glb", bvh=OUT / "creature_10s.bvh",
                       mesh_arrays=(vertices, faces))
    wall = time.perf_counter() - t0
    print(f"{len(faces)} faces, {res['motion'].num_frames} frames")
    print("| stage | seconds | result |")
    print("|---|---|---|")
    for name, seconds, note in log.rows:
        print(f"| {name} | {seconds:.2f} | {note} |")
    print(f"| **animate wall-clock** | {wall:.2f} | target ≤ 15 s on 2 cores |")

    print("\n## Whole pipeline vs ground truth (synthetic clip → track → lift → retarget)")
    print("| rig | body | bone err mean / median / p90 (°), world | same, heading change removed |")
    print("|---|---|---|---|")
    lifted = res["human"]
    gt_pos = truth.world_positions()
    human_err, heading_err = human_errors(gt_pos, lifted.world_positions())
    print(f"| (performer itself: lifted vs truth, each in its heading frame) | human | | "
          f"{human_err.mean():.1f} / {np.median(human_err):.1f} / {np.percentile(human_err, 90):.1f} |")
    print(f"| (performer heading change: lifted vs truth) | human | {np.abs(heading_err).mean():.1f} / "
          f"{np.median(np.abs(heading_err)):.1f} / {np.percentile(np.abs(heading_err), 90):.1f} | |")
    previews = {"17364": "humanoid", "15446": "quadruped", "9000": "butterfly"}
    for ident in IDS:
        skeleton, weights, verts, tris = character(ident)
        chains = detect_chains(skeleton, verts)
        pairs = propose_map(skeleton, verts, chains)
        a = retarget(gt_pos, truth.fps, skeleton, pairs, 0, chains)
        b = retarget(lifted, None, skeleton, pairs, 0, chains)
        links = plan_transfer(skeleton, pairs, gt_pos[0], chains)
        pa, pb = a.world_positions(), b.world_positions()
        da = np.stack([pa[:, l.child] - pa[:, l.owner] for l in links], axis=1)
        db = np.stack([pb[:, l.child] - pb[:, l.owner] for l in links], axis=1)
        n = min(len(da), len(db))
        ang = angles(da[:n], db[:n])
        # The same with each result turned back by its performer's heading change.
        ha, hb = heading(gt_pos)[:n], heading(lifted.world_positions())[:n]
        turned = angles(rotations.apply(yaw_rotation(-(ha - ha[0]))[:, None], da[:n]),
                        rotations.apply(yaw_rotation(-(hb - hb[0]))[:, None], db[:n]))
        print(f"| {ident} | {chains.body} | {ang.mean():.1f} / {np.median(ang):.1f} / {np.percentile(ang, 90):.1f} "
              f"| {turned.mean():.1f} / {np.median(turned):.1f} / {np.percentile(turned, 90):.1f} |")
        if ident in previews:  # from the lifted motion, and from the truth for comparison
            rig = Rig(verts, tris, skeleton, weights)
            for motion, suffix in ((b, ""), (a, "_truth")):
                path = OUT / f"preview_{previews[ident]}{suffix}.mp4"
                write_preview(path, rig, motion, video, res["track"], forward=chains.forward)
                save_frames(path, OUT / f"preview_{previews[ident]}{suffix}", [60, 150, 240])
    print(f"previews and frames in {OUT}")


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (°) between direction arrays ``(..., 3)``."""
    cos = np.sum(a * b, -1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def human_errors(truth: np.ndarray, lifted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame, per-bone angle (°) between truth and lifted schema bones, each pose turned
    to face +z by its own heading; and the difference of heading changes since frame 0 (°)."""
    from animacy import human

    def facing(p):
        return rotations.apply(yaw_rotation(-heading(p))[:, None], p - p[:, :1])

    child = np.flatnonzero(human.PARENTS >= 0)
    a, b = facing(truth), facing(lifted)
    n = min(len(a), len(b))
    da = a[:n, child] - a[:n, human.PARENTS[child]]
    db = b[:n, child] - b[:n, human.PARENTS[child]]
    pa, pb = heading(truth)[:n], heading(lifted)[:n]
    turn = np.degrees(np.angle(np.exp(1j * ((pb - pb[0]) - (pa - pa[0])))))
    return angles(da, db), turn


def save_frames(video: Path, stem: Path, indices: list[int]) -> None:
    from skimage.io import imsave

    from animacy.io.video import read_frames

    for i, (_, frame) in enumerate(read_frames(video)):
        if i in indices:
            imsave(f"{stem}_f{i:03d}.png", frame, check_contrast=False)


def outputs() -> None:
    from animacy.io.gltf_validate import summary, validate_gltf
    from animacy.pipeline import demo

    print("\n## Demo outputs: validator and Blender")
    folder = OUT / "demo"
    t0 = time.perf_counter()
    log, res = demo(folder)
    print(f"animacy demo: {time.perf_counter() - t0:.1f} s, {res['motion'].num_frames} frames at {res['motion'].fps:g} fps")
    report = validate_gltf(folder / "creature.glb")
    print("validator:", summary(report))
    # glTF stores seconds; Blender turns them into frames at the scene's rate.
    try:
        seen = run_blender_script(ROOT / "bench" / "blender_frames.py", folder / "creature.glb", res["motion"].fps, timeout=300)
    except (BlenderUnavailable, RuntimeError) as err:
        print("blender import failed:", str(err)[-500:])
    else:
        frames = {name: int(round(r[1] - r[0])) + 1 for name, r in seen["actions"].items()}
        print(f"blender (scene at {seen['fps']} fps): frames per action {frames} (expected "
              f"{res['motion'].num_frames}), bones {seen['bones']}, meshes {seen['meshes']}")


if __name__ == "__main__":
    wanted = sys.argv[1:] or ["accuracy", "speed", "pipeline", "outputs"]
    for name in wanted:
        globals()[name]()
