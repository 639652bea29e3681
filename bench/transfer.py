"""Motion transfer benchmark (issue 8).

    .venv/bin/python bench/transfer.py [accuracy] [speed] [pipeline] [clips] [outputs]
        [--lifter mediapipe|learned|both]

The accuracy sections measure the key-frame transfer (``transfer="keyframe"``, the
paper's), whose error is defined after the key frame's rest offset; the likeness of the
default direction transfer is ``bench/likeness.py``'s.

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
  creature, stage by stage; and the whole pipeline's accuracy as the issue defines it:
  each mapped bone of a character driven by the lifted motion against the *true*
  performer's corresponding stretch after the key frame's rest offset, on the 12 RigNet
  rigs and on skeletons extracted from their meshes, with a breakdown: (a) the lifted
  performer against the truth per schema bone, (b) the joints → rotations → FK round
  trip, (c) the transfer alone (truth → character against the truth, lifted → character
  against the lifted performer); preview videos and frames of a humanoid, a quadruped
  and a butterfly driven by the lifted motion (and by the truth, ``*_truth``) to
  ``bench/out/transfer/``.
* ``clips`` — the same breakdown per clip and camera view on ``bench/pose3d.py``'s clips,
  tracked by animacy (cached in ``bench/out/transfer/clips/``).
* ``outputs`` — the demo's glb through the Khronos validator and Blender's importer.

``--lifter`` (default ``mediapipe``) is the lifting's 3D prior in ``pipeline`` and
``clips`` (:attr:`animacy.capture.lift.LiftParams.lifter`); ``both`` runs each section
once per lifter in the same process, on the same video and tracks.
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
from animacy.retarget.transfer import (  # noqa: E402
    bone_direction_errors, heading, plan_transfer, retarget, typical_keyframe, yaw_rotation)
from animacy.rig import Rig, Skinner, deform  # noqa: E402
from animacy.rigging.skeleton_extraction import extract_skeleton  # noqa: E402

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
                out = retarget(human, 30.0, skeleton, pairs, 0, chains, foot_contacts=contacts[name], transfer="keyframe")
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
                unlocked = retarget(human, 30.0, skeleton, pairs, 0, chains, lock_feet=False, transfer="keyframe")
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
    from animacy.pipeline import demo_video

    OUT.mkdir(parents=True, exist_ok=True)
    video = OUT / "performer_10s.mp4"
    t0 = time.perf_counter()
    truth = demo_video(video, seconds=10.0)
    print(f"(rendering the clip: {time.perf_counter() - t0:.1f} s, not part of animate)")
    for lifter in LIFTERS:
        pipeline_lifted(video, truth, lifter)


def pipeline_lifted(video: Path, truth, lifter: str) -> None:
    """The ``pipeline`` section on the rendered ``video`` of the ``truth`` Motion, lifted
    with ``lifter``'s prior (outputs of a non-default lifter get its name as a suffix)."""
    from animacy.pipeline import animate, write_preview
    from animacy.retarget.creature import make_creature

    tag = "" if lifter == "mediapipe" else f"_{lifter}"
    print(f"\n## animate: 10 s 640×480 synthetic clip, demo creature, --lifter {lifter}")
    vertices, faces = make_creature()
    t0 = time.perf_counter()
    log, res = animate(video, None, OUT / f"creature_10s{tag}.glb", bvh=OUT / f"creature_10s{tag}.bvh",
                       mesh_arrays=(vertices, faces), lifter=lifter)
    wall = time.perf_counter() - t0
    print(f"{len(faces)} faces, {res['motion'].num_frames} frames")
    print("| stage | seconds | result |")
    print("|---|---|---|")
    for name, seconds, note in log.rows:
        print(f"| {name} | {seconds:.2f} | {note} |")
    print(f"| **animate wall-clock** | {wall:.2f} | target ≤ 15 s on 2 cores |")

    gt_pos, lifted = truth.world_positions(), res["human"]
    print(f"\n## Whole pipeline vs ground truth (synthetic clip → track → lift ({lifter}) → retarget)")
    print("The issue's measure: each mapped character bone vs the TRUE performer's corresponding stretch after the "
          "key frame's rest offset (bone_direction_errors with the truth as the performer; heading changes are "
          "the truth's). Breakdown: (a) the lifted performer itself, (b) joints → rotations → FK, (c) the transfer "
          "alone (GT motion → character vs GT; lifted motion → character vs the lifted performer), on the RigNet "
          "rig and on the skeleton extracted from its mesh (what `animate` uses).")
    key = res["keyframe"]
    human_breakdown(gt_pos, lifted, truth.fps, key)
    print(f"\n(c) per character at animate's key frame {key} (typical_keyframe; the truth is measured at the same "
          "frame) and at frame 0 (the previous default, baseline); whole = the issue's measure (mean / median / p90 °); "
          "alone = transfer loss with perfect input (mean °); old = the previous bench measure, the lifted-driven vs "
          "the truth-driven character in world axes, key 0 (mean °)")
    print(f"| rig | body | whole, RigNet rig, key {key} | whole, key 0 (baseline) | alone: truth → rig | alone: lifted → rig "
          f"| whole, extracted skeleton, key {key} / key 0 | alone: truth → extracted | old (world) |")
    print("|---|---|---|---|---|---|---|---|---|")
    previews = {"17364": "humanoid", "15446": "quadruped", "9000": "butterfly"}
    wholes, baselines, extracted = [], [], []
    for ident in IDS:
        skeleton, weights, verts, tris = character(ident)
        chains = detect_chains(skeleton, verts)
        pairs = propose_map(skeleton, verts, chains)
        whole, alone_truth, alone_lifted, a, b = transfer_breakdown(gt_pos, lifted, truth.fps, skeleton, pairs, chains, key)
        base, _, _, a0, b0 = transfer_breakdown(gt_pos, lifted, truth.fps, skeleton, pairs, chains, 0)
        ex_skeleton = extract_skeleton(verts, tris)
        ex_chains = detect_chains(ex_skeleton, verts)
        ex_pairs = propose_map(ex_skeleton, verts, ex_chains)
        ex_whole, ex_truth, _, _, _ = transfer_breakdown(gt_pos, lifted, truth.fps, ex_skeleton, ex_pairs, ex_chains, key)
        ex_base = transfer_breakdown(gt_pos, lifted, truth.fps, ex_skeleton, ex_pairs, ex_chains, 0)[0]
        links = plan_transfer(skeleton, pairs, gt_pos[0], chains)
        pa, pb = a0.world_positions(), b0.world_positions()
        old = angles(np.stack([pa[:, l.child] - pa[:, l.owner] for l in links], axis=1),
                     np.stack([pb[:, l.child] - pb[:, l.owner] for l in links], axis=1))
        wholes.append(whole.mean())
        baselines.append(base.mean())
        extracted.append((ex_whole.mean(), ex_base.mean()))
        print(f"| {ident} | {chains.body} | {whole.mean():.1f} / {np.median(whole):.1f} / {np.percentile(whole, 90):.1f} "
              f"| {base.mean():.1f} / {np.median(base):.1f} / {np.percentile(base, 90):.1f} "
              f"| {alone_truth.mean():.2f} | {alone_lifted.mean():.2f} | {ex_whole.mean():.1f} / {ex_base.mean():.1f} "
              f"| {ex_truth.mean():.2f} | {old.mean():.1f} |")
        if ident == "17364":
            humanoid_links = (links, whole)
        if ident in previews:  # from the lifted motion, and from the truth for comparison
            rig = Rig(verts, tris, skeleton, weights)
            for motion, suffix in ((b, ""), (a, "_truth")):
                path = OUT / f"preview_{previews[ident]}{suffix or tag}.mp4"
                write_preview(path, rig, motion, video, res["track"], forward=chains.forward)
                save_frames(path, OUT / f"preview_{previews[ident]}{suffix}", [60, 150, 240])
    ex = np.mean(extracted, axis=0)
    print(f"\nwhole pipeline, mean over the 12 rigs: {np.mean(wholes):.1f}° at key {key} (baseline key 0: "
          f"{np.mean(baselines):.1f}°) on the RigNet rigs, {ex[0]:.1f}° (key 0: {ex[1]:.1f}°) on extracted "
          f"skeletons; target ≤ 15° (--lifter {lifter})")
    links, whole = humanoid_links
    print("\nhumanoid 17364, whole-pipeline error per mapped human stretch (°):",
          ", ".join(f"{h}: {whole[:, [k for k, l in enumerate(links) if l.pair[0] == h]].mean():.1f}"
                    for h in dict.fromkeys(l.pair[0] for l in links)))
    print(f"previews and frames in {OUT}")


def transfer_breakdown(truth: np.ndarray, lifted, fps: float, skeleton, pairs, chains, keyframe: int):
    """The three comparisons of the pipeline's breakdown on one character, each ``(F, L)`` °.

    ``whole``: the character driven by the lifted Motion vs the true performer (schema
    positions ``truth (F, 19, 3)``), the issue's measure; ``truth_alone``: driven by the
    truth vs the truth; ``lifted_alone``: driven by the lifted motion vs the lifted
    performer. Also returns the truth-driven and the lifted-driven character Motions.
    """
    lifted_pos = lifted.world_positions()
    a = retarget(truth, fps, skeleton, pairs, keyframe, chains, transfer="keyframe")
    b = retarget(lifted, None, skeleton, pairs, keyframe, chains, transfer="keyframe")
    used = plan_transfer(skeleton, pairs, lifted_pos[keyframe], chains)  # the lifted transfer's own links
    whole = bone_direction_errors(b, used, truth, chains.forward, keyframe)
    truth_alone = bone_direction_errors(a, plan_transfer(skeleton, pairs, truth[keyframe], chains), truth,
                                        chains.forward, keyframe)
    lifted_alone = bone_direction_errors(b, used, lifted_pos, chains.forward, keyframe)
    return whole, truth_alone, lifted_alone, a, b


def human_breakdown(truth: np.ndarray, lifted, fps: float, keyframe: int) -> None:
    """Print (a) the lifted performer vs the truth per schema bone and (b) the rotation
    round trip of the truth's joints."""
    from animacy import human
    from animacy.capture.rotations_from_joints import motion_from_positions

    lifted_pos = lifted.world_positions()
    absolute, turn = human_errors(truth, lifted_pos)
    relative = human_key_errors(truth, lifted_pos, keyframe)
    relative0 = human_key_errors(truth, lifted_pos, 0)
    child = np.flatnonzero(human.PARENTS >= 0)
    print("\n(a) the lifted performer vs the truth, per schema bone (°): absolute = each pose in its own heading "
          "frame; after key N = the bone's change since key frame N (what a character sees, heading change excluded)")
    print(f"| bone | absolute mean / p90 | after key {keyframe} mean / p90 | after key 0 mean / p90 |")
    print("|---|---|---|---|")
    for k, c in enumerate(child):
        print(f"| {human.JOINTS[human.PARENTS[c]]} → {human.JOINTS[c]} | {absolute[:, k].mean():.1f} / "
              f"{np.percentile(absolute[:, k], 90):.1f} | {relative[:, k].mean():.1f} / {np.percentile(relative[:, k], 90):.1f} "
              f"| {relative0[:, k].mean():.1f} / {np.percentile(relative0[:, k], 90):.1f} |")
    print(f"| **all bones** | {absolute.mean():.1f} / {np.percentile(absolute, 90):.1f} | {relative.mean():.1f} / "
          f"{np.percentile(relative, 90):.1f} | {relative0.mean():.1f} / {np.percentile(relative0, 90):.1f} |")
    print(f"| heading change since frame 0 (lifted − truth) | {np.abs(turn).mean():.1f} / {np.percentile(np.abs(turn), 90):.1f} | | |")
    yaw = foot_yaw_errors(truth, lifted_pos)
    print(f"| foot yaw (ankle → toe about the vertical, both feet) | {yaw.mean():.1f} / {np.percentile(yaw, 90):.1f} | | |")
    seconds = 30
    print(f"per second (frames 30s … 30s+29): after-key-{keyframe} bone error "
          + ", ".join(f"{relative[s:s + seconds].mean():.0f}" for s in range(0, len(relative), seconds))
          + "; |heading change error| " + ", ".join(f"{np.abs(turn[s:s + seconds]).mean():.0f}" for s in range(0, len(turn), seconds)))
    for name, positions in (("truth", truth), ("lifted", lifted_pos)):
        fk = motion_from_positions(positions, fps).world_positions()
        print(f"(b) joints → rotations → FK round trip, {name} joints: {human_errors(positions, fk)[0].mean():.3f}° "
              f"mean bone direction change")


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (°) between direction arrays ``(..., 3)``."""
    cos = np.sum(a * b, -1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def foot_yaw_errors(truth: np.ndarray, lifted: np.ndarray) -> np.ndarray:
    """Per-frame, per-foot angle (°) between the true and lifted feet (ankle → toe) about
    the vertical, each pose in its own heading frame: a foot turned sideways ``(F, 2)``."""
    from animacy import human

    feet = [(human.JOINTS.index(f"{side}_ankle"), human.JOINTS.index(f"{side}_foot")) for side in ("left", "right")]
    n = min(len(truth), len(lifted))
    yaw = []
    for positions in (truth[:n], lifted[:n]):
        p = rotations.apply(yaw_rotation(-heading(positions))[:, None], positions)
        toe = np.stack([p[:, toe] - p[:, ankle] for ankle, toe in feet], axis=1)
        yaw.append(np.arctan2(toe[..., 0], toe[..., 2]))
    return np.degrees(np.abs(np.angle(np.exp(1j * (yaw[1] - yaw[0])))))


def schema_bones_facing(positions: np.ndarray) -> np.ndarray:
    """Schema bones ``(F, 18, 3)`` of each pose turned to face +z by its own heading."""
    from animacy import human

    p = rotations.apply(yaw_rotation(-heading(positions))[:, None], positions - positions[:, :1])
    child = np.flatnonzero(human.PARENTS >= 0)
    return p[:, child] - p[:, human.PARENTS[child]]


def human_errors(truth: np.ndarray, lifted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame, per-bone angle (°) between truth and lifted schema bones, each pose turned
    to face +z by its own heading; and the difference of heading changes since frame 0 (°)."""
    n = min(len(truth), len(lifted))
    pa, pb = heading(truth)[:n], heading(lifted)[:n]
    turn = np.degrees(np.angle(np.exp(1j * ((pb - pb[0]) - (pa - pa[0])))))
    return angles(schema_bones_facing(truth[:n]), schema_bones_facing(lifted[:n])), turn


def human_key_errors(truth: np.ndarray, lifted: np.ndarray, keyframe: int) -> np.ndarray:
    """Per-frame, per-bone angle (°) between the lifted and the true bones' changes since
    the key frame: each pose in its own heading frame, the true bones carried by the
    key frame's offset (shortest rotation from the true to the lifted key-frame bone)."""
    a, b = schema_bones_facing(truth), schema_bones_facing(lifted)
    align = rotations.between(a[keyframe][None], b[keyframe][None])
    return angles(rotations.apply(align, a), b)


def tracked_clip(name: str, source: str, span, azimuth: float) -> dict:
    """One of ``bench/pose3d.py``'s clips rendered (its seed and camera) and tracked by
    animacy's tracker, cached in ``bench/out/transfer/clips/``: the true schema joints
    in the world frame ``(F, 19, 3)`` and the track's 2D keypoints, detections and
    MediaPipe world landmarks (``detector3d``, NaN where missing), all the lifting uses.
    The cache is keyed by the tracker's source files, so a changed tracker tracks again."""
    import hashlib

    from pose3d import FPS, SIZE, _motion, _to_world

    tracker = hashlib.sha1(b"".join((ROOT / "animacy" / "capture" / f).read_bytes()
                                    for f in ("detector.py", "inference.py", "tracking.py"))).hexdigest()[:10]
    path = OUT / "clips" / f"{name}_az{azimuth:g}_{tracker}.npz"
    if path.exists():
        return dict(np.load(path))
    from animacy.capture.tracking import track_frames, track_from_results
    from animacy.synth.clip import render_clip
    from animacy.synth.scene import CameraSpec

    clip = render_clip(_motion(source, span), seed=7, camera=CameraSpec(azimuth=azimuth, elevation=8.0, fov=50.0),
                       size=SIZE, fps=FPS, keep_frames=True)
    track = track_from_results(track_frames(((f / FPS, rgb) for f, rgb in enumerate(clip.frames)), fps=FPS),
                               FPS, *SIZE)
    cam = clip.truth.meta["camera"]
    data = {"truth": _to_world(clip.truth.joints3d, np.array(cam["R"]), np.array(cam["t"])),
            "keypoints2d": track.keypoints2d, "detected": track.detected,
            "detector3d": np.full(track.keypoints2d.shape, np.nan) if track.detector3d is None else track.detector3d,
            "stature": clip.truth.meta["performer_height"]}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    return data


def clips() -> None:
    """The pipeline breakdown per clip and camera view: bench/pose3d.py's clips tracked by
    animacy, lifted, and transferred to a humanoid, a quadruped and a butterfly."""
    print("\n## Whole pipeline per clip and view (bench/pose3d.py's clips, 640×480, tracked by animacy, "
          "cached in bench/out/transfer/clips/)")
    print("Each cell key 0 (baseline) / typical key frame (typical_keyframe, the truth measured at the same frame). "
          "(a) performer = lifted vs truth, bone change since the key (°), |heading change error| (°) and foot yaw "
          "error (°, not key-relative); "
          "(c) whole = the issue's measure on the character (°); alone = lifted → character vs the lifted "
          "performer, worst of all (°)")
    rigs = {"17364": "humanoid", "15446": "quadruped", "9000": "butterfly"}
    chars = {}
    for ident in rigs:
        skeleton, _, verts, _ = character(ident)
        chains = detect_chains(skeleton, verts)
        chars[ident] = (skeleton, chains, propose_map(skeleton, verts, chains))
    for lifter in LIFTERS:
        clips_lifted(chars, rigs, lifter)


def clips_lifted(chars: dict, rigs: dict, lifter: str) -> None:
    """The ``clips`` table with ``lifter``'s prior: ``chars`` maps each of ``rigs``' ids to
    its (skeleton, chains, map)."""
    from pose3d import CLIPS, FPS, SIZE

    from animacy import human
    from animacy.capture.lift import lift_track
    from animacy.posetrack import PoseTrack

    print(f"\n--lifter {lifter}\n")
    print("| clip | azimuth | frames | typical key | (a) performer bones | (a) heading | (a) foot yaw | " + " | ".join(
        f"(c) {n} whole" for n in rigs.values()) + " | (c) alone, max |")
    print("|---|---|---|---|---|---|---|" + "---|" * (len(rigs) + 1))
    means = []
    for name, source, span, azimuths in CLIPS:
        for az in azimuths:
            d = tracked_clip(name, source, span, az)
            count = len(d["truth"])
            track = PoseTrack(fps=FPS, width=SIZE[0], height=SIZE[1], joints=list(human.JOINTS),
                              times=np.arange(count) / FPS, detected=d["detected"], keypoints2d=d["keypoints2d"],
                              detector3d=d["detector3d"])
            _, lifted = lift_track(track, height=float(d["stature"]), lifter=lifter)
            truth = d["truth"]
            key = typical_keyframe(lifted.world_positions())
            relative = [human_key_errors(truth, lifted.world_positions(), k).mean() for k in (0, key)]
            _, turn = human_errors(truth, lifted.world_positions())
            row, alone = [], 0.0
            for skeleton, chains, pairs in chars.values():
                for k in (0, key):
                    whole, _, lifted_alone, _, _ = transfer_breakdown(truth, lifted, FPS, skeleton, pairs, chains, k)
                    row.append(whole.mean())
                    alone = max(alone, lifted_alone.mean())
            yaw = foot_yaw_errors(truth, lifted.world_positions()).mean()
            means.append([*relative, np.abs(turn).mean(), yaw, *row])
            print(f"| {name} | {az:g} | {count} | {key} | {relative[0]:.1f} / {relative[1]:.1f} | {np.abs(turn).mean():.1f} "
                  f"| {yaw:.1f} | "
                  + " | ".join(f"{row[i]:.1f} / {row[i + 1]:.1f}" for i in range(0, len(row), 2)) + f" | {alone:.2f} |",
                  flush=True)
    m = np.mean(means, axis=0)
    print(f"| **mean** | | | | {m[0]:.1f} / {m[1]:.1f} | {m[2]:.1f} | {m[3]:.1f} | "
          + " | ".join(f"{m[i]:.1f} / {m[i + 1]:.1f}" for i in range(4, len(m), 2)) + " | |")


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
    args = sys.argv[1:]
    LIFTERS = ["mediapipe"]
    if "--lifter" in args:
        at = args.index("--lifter")
        choice = args[at + 1] if at + 1 < len(args) else ""
        if choice not in ("mediapipe", "learned", "both"):
            sys.exit(f"error: --lifter: {choice!r} is not one of mediapipe, learned, both")
        LIFTERS = ["mediapipe", "learned"] if choice == "both" else [choice]
        del args[at:at + 2]
    wanted = args or ["accuracy", "speed", "pipeline", "clips", "outputs"]
    for name in wanted:
        globals()[name]()
