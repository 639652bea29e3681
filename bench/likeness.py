"""Pose likeness of the transfer (issue 18).

    .venv/bin/python bench/likeness.py [--quick] [--animate [N]] [--sheet] [--only NAME]

Ground-truth human motion (``../shared/data/mocap/*.bvh`` and a few Character Creator
takes of ``mocap/cmu_cc/``) retargeted onto every humanoid with a usable rig (the
glTF characters and the Mixamo FBX with their own rigs, the 12 RigNet rigs), in both transfer modes
(``direction``, the default, and ``keyframe``, each with its default key frame). For
each character: the body-frame angle between the performer's and the character's 8 limb
bones (:mod:`animacy.eval.likeness`), per bone and mean over frames and takes, and
whether the feet stand on the ground (the lowest mapped foot's height above the rest
pose's ground, in character heights, over frames in which the performer has both feet
planted) and the planted-foot skate (heights/s).

The character's limb joints come from its names (:func:`animacy.retarget.naming.named_joints`)
or, for a rig with meaningless names, from its detected arm and leg chains
(:func:`animacy.retarget.mapping.chain_limb_joints`). Targets on humanoids, default mode:
mean ≤ 8°, no bone's mean above 15°.

``--animate [N]`` adds the likeness through ``animate``'s capture: the demo's performer
clip and the first N (default all) of ``bench/pose3d.py``'s synthetic clips, tracked
(cached by ``bench/transfer.py`` in ``bench/out/transfer/clips/``) and lifted, then
retargeted onto Xbot and RigNet 17364, measured against the *true* performer: this
mixes in the lifting error (reported, no target).

``--sheet`` writes the contact sheet ``bench/out/likeness.png``: 3 frames of
``video/openpose_video.avi``, the performer (with the tracked skeleton) beside a
humanoid (Soldier), a quadruped (Horse), the spider and a bird (Parrot), each from
``animate``'s preview video.

``--only NAME`` keeps the characters whose label contains NAME (``--only Robot``).

``--quick`` runs one take (120 frames) on Xbot and RigNet 17364 and 2982 (the test's size).
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"

from animacy.capture.ground import foot_contacts  # noqa: E402
from animacy.eval.likeness import LIMB_BONES, likeness_errors  # noqa: E402
from animacy.io.bvh import read_bvh  # noqa: E402
from animacy.pipeline import correspondence, foot_skate, load_character, mapped_feet  # noqa: E402
from animacy.retarget.mapping import chain_limb_joints  # noqa: E402
from animacy.retarget.naming import named_joints  # noqa: E402
from animacy import rotations  # noqa: E402
from animacy.retarget.transfer import (  # noqa: E402
    TRANSFERS, body_positions, bone_direction_errors, heading, human_inputs, plan_transfer, retarget, rest_keyframe,
    yaw_rotation)

RIGGED = ["characters/gltf/Soldier.glb", "characters/gltf/Xbot.glb", "characters/gltf/readyplayer.me.glb",
          "rigged/RobotExpressive.glb", "rigged/CesiumMan.glb", "characters/fbx/samba_dancing.fbx"]
RIGNET = ["17364", "8210", "8330", "15446", "2982", "3318", "8338", "1347", "17872", "8184", "9000", "11814"]
TAKES = ["cmu_131_01_scaled.bvh", "cmu_131_02_scaled.bvh", "cmu_cc/001_01.bvh", "cmu_cc/002_01.bvh",
         "cmu_cc/005_01.bvh"]
FPS = 30.0
MAX_FRAMES = 600


def load_takes(names: list[str], frames: int) -> list[tuple[str, object]]:
    """The takes resampled to 30 fps, at most ``frames`` frames each."""
    out = []
    for name in names:
        motion = read_bvh(DATA / "mocap" / name).resample(FPS)
        out.append((name, motion.slice(0, min(frames, motion.num_frames))))
    return out


def limb_joints(rig, chains) -> dict[str, int]:
    """Schema joint → character joint for the hips, knees, ankles, shoulders, elbows and
    wrists: from the names, else along the detected arm and leg chains."""
    named = named_joints(rig.skeleton)
    return chain_limb_joints(rig.skeleton, chains) if named is None else named


def ground_and_skate(out, pairs, contacts) -> tuple[float, float]:
    """Mean |lowest mapped foot − rest ground| over frames with both human feet planted, and
    the planted-foot skate, both in character heights (per second for the skate)."""
    feet, columns = mapped_feet(pairs, out.skeleton)
    if not feet:
        return float("nan"), float("nan")
    height = float(np.ptp(out.skeleton.rest_positions[:, 1]))
    ground = out.skeleton.rest_positions[feet, 1].min()
    lowest = out.world_positions()[:, feet, 1].min(axis=1)
    standing = contacts.all(axis=1)
    gap = np.abs(lowest[standing] - ground).mean() / height if standing.any() else float("nan")
    return float(gap), foot_skate(out, feet, contacts[:, columns]) / height


def rest_deviation(out, links, human: np.ndarray, keyframe: int) -> float:
    """Mean angle (degrees) of the mapped character bones from their rest directions, the
    character's heading change undone: how far the character leaves its modelled pose."""
    psi = heading(human)
    char = out.world_positions()
    rest = out.skeleton.rest_positions
    dirs = np.stack([char[:, l.child] - char[:, l.owner] for l in links], axis=1)
    dirs = rotations.apply(yaw_rotation(-(psi - psi[keyframe]))[:, None], dirs)
    rest_dirs = np.stack([rest[l.child] - rest[l.owner] for l in links])
    cos = np.sum(dirs * rest_dirs, axis=-1) / np.maximum(np.linalg.norm(dirs, axis=-1) * np.linalg.norm(rest_dirs, axis=-1), 1e-12)
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))).mean())


def non_humanoids(inputs, contacts, others) -> None:
    """Both modes on the characters that are not humanoid: the mean angle between each
    mapped bone and its performer stretch in the body frame (what the direction mode
    zeroes), the mean angle from the bone's rest direction (what the key-frame mode keeps
    small), and the ground gap."""
    print("\nNon-humanoids (mapped bones: angle to the performer's stretch / to the rest direction, degrees; ground gap):")
    print("| character | body | pairs | direction: stretch / rest | keyframe: stretch / rest | ground gap dir / key |")
    print("|---|---|---|---|---|---|")
    for label, rig, pairs, chains in others:
        cells, gaps = [], []
        for mode in TRANSFERS:
            stretch, deviation, gap = [], [], []
            for (pos, motion), planted in zip(inputs, contacts):
                key = rest_keyframe(pos, rig.skeleton, pairs, chains)
                out = retarget(motion, None, rig.skeleton, pairs, key, chains, transfer=mode)
                links = plan_transfer(rig.skeleton, pairs, body_positions(pos, chains.forward)[key], chains)
                stretch.append(bone_direction_errors(out, links, pos, chains.forward, key, transfer="direction").mean())
                deviation.append(rest_deviation(out, links, pos, key))
                gap.append(ground_and_skate(out, pairs, planted)[0])
            cells.append(f"{np.mean(stretch):.1f} / {np.mean(deviation):.1f}")
            gaps.append(f"{np.nanmean(gap):.3f}" if not np.isnan(gap).all() else "no feet")  # no foot mapped
        kinds = sorted({h.split("_")[-1] for h, _ in pairs})
        print(f"| {label} | {chains.body} | {len(pairs)} ({', '.join(kinds)}) | {cells[0]} | {cells[1]} | {' / '.join(gaps)} |",
              flush=True)


def through_animate(count: int | None) -> None:
    """Likeness of the lifted performances' transfer against the true performer."""
    import tempfile

    from pose3d import CLIPS, FPS as CLIP_FPS, SIZE
    from transfer import tracked_clip

    from animacy import human
    from animacy.capture.lift import lift_track
    from animacy.capture.tracking import track_video
    from animacy.pipeline import demo_video
    from animacy.posetrack import PoseTrack

    performances = []
    with tempfile.TemporaryDirectory() as folder:
        truth = demo_video(Path(folder) / "performer.mp4")
        _, lifted = lift_track(track_video(Path(folder) / "performer.mp4"))
        performances.append(("demo walk", truth.world_positions(), lifted))
    views = [(name, source, span, az) for name, source, span, azimuths in CLIPS for az in azimuths]
    for name, source, span, az in views[:count]:
        d = tracked_clip(name, source, span, az)
        track = PoseTrack(fps=CLIP_FPS, width=SIZE[0], height=SIZE[1], joints=list(human.JOINTS),
                          times=np.arange(len(d["truth"])) / CLIP_FPS, detected=d["detected"],
                          keypoints2d=d["keypoints2d"], detector3d=d["detector3d"])
        performances.append((f"{name} az {az:g}", d["truth"], lift_track(track, height=float(d["stature"]))[1]))
    targets = [("Xbot.glb", load_character(DATA / RIGGED[1])),
               ("rignet 17364", load_character(DATA / "rignet" / "17364_ori.obj", DATA / "rignet" / "17364_ori_rig.txt"))]
    print("\nThrough animate (lifted motion → character, against the true performer; mean over the 8 limb bones, °):")
    print("| clip | frames | " + " | ".join(f"{label} {mode}" for label, _ in targets for mode in TRANSFERS) + " |")
    print("|---|---|" + "---|" * (len(targets) * len(TRANSFERS)))
    rows = []
    for label, truth, lifted in performances:
        row = []
        for _, rig in targets:
            pairs, _, chains = correspondence(rig)
            for mode in TRANSFERS:
                out = retarget(lifted, None, rig.skeleton, pairs, chains=chains, transfer=mode)
                row.append(float(np.nanmean(likeness_errors(truth, out.world_positions(), limb_joints(rig, chains)))))
        rows.append(row)
        print(f"| {label} | {lifted.num_frames} | " + " | ".join(f"{e:.1f}" for e in row) + " |", flush=True)
    print("| **mean** | | " + " | ".join(f"{e:.1f}" for e in np.mean(rows, axis=0)) + " |")


SHEET_CHARACTERS = ["characters/gltf/Soldier.glb", "characters/gltf/Horse.glb", "characters/obj/spider/spider.obj",
                    "characters/gltf/Parrot.glb"]


def contact_sheet(frames=(40, 100, 160)) -> None:
    """``animate`` the video onto each sheet character and tile the preview frames."""
    from skimage.io import imsave

    from animacy.io.video import read_frames
    from animacy.pipeline import animate

    out = ROOT / "bench" / "out" / "likeness_sheet"
    out.mkdir(parents=True, exist_ok=True)
    video = DATA / "video" / "openpose_video.avi"
    columns = []
    for k, path in enumerate(SHEET_CHARACTERS):
        preview = out / f"{Path(path).stem}.mp4"
        _, results = animate(video, DATA / path, out / f"{Path(path).stem}.glb", preview=preview)
        print(f"{Path(path).name}: {results['chains'].body}, {len(results['pairs'])} pairs, key frame {results['keyframe']}",
              flush=True)
        images = [image for f, (_, image) in enumerate(read_frames(preview)) if f in frames]
        half = images[0].shape[0]  # each preview is [video panel | character panel], the character square
        if k == 0:
            columns.append(np.concatenate([im[:, :-half] for im in images], axis=0))
        columns.append(np.concatenate([im[:, -half:] for im in images], axis=0))
    imsave(ROOT / "bench" / "out" / "likeness.png", np.concatenate(columns, axis=1))
    print(f"wrote {ROOT / 'bench' / 'out' / 'likeness.png'} (frames {', '.join(map(str, frames))})")


def characters(quick: bool, only: str = ""):
    """``(label, rig, humanoid)`` of the characters whose label contains ``only``
    (humanoid None: decided by the detected body)."""
    if quick:
        yield "Xbot.glb", load_character(DATA / RIGGED[1]), True
        for ident in ("17364", "2982"):  # a humanoid and a quadruped
            yield f"rignet {ident}", load_character(DATA / "rignet" / f"{ident}_ori.obj",
                                                    DATA / "rignet" / f"{ident}_ori_rig.txt"), None
        return
    for path in (p for p in RIGGED if only in Path(p).name):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield Path(path).name, load_character(DATA / path), True
    for ident in (i for i in RIGNET if only in f"rignet {i}"):
        yield f"rignet {ident}", load_character(DATA / "rignet" / f"{ident}_ori.obj",
                                                DATA / "rignet" / f"{ident}_ori_rig.txt"), None


def main(quick: bool, only: str | None = None) -> dict:
    takes = load_takes(TAKES[2:3] if quick else TAKES, 120 if quick else MAX_FRAMES)
    print("takes (30 fps, first frames):", ", ".join(f"{n} ({m.num_frames})" for n, m in takes))
    inputs = [(human_inputs(m)[0], m) for _, m in takes]
    contacts = [foot_contacts(pos, FPS) for pos, _ in inputs]
    print("\n| character | body | mode | " + " | ".join(name for name, _, _ in LIMB_BONES)
          + " | mean | worst bone | ground gap | skate |")
    print("|---" * (len(LIMB_BONES) + 7) + "|")
    results = {}
    others = []
    for label, rig, humanoid in characters(quick, only or ""):
        pairs, _, chains = correspondence(rig)
        joints = limb_joints(rig, chains)
        # A biped without a hip line (RigNet 1347: two-bone legs off the body's centre)
        # has no body frame for the likeness metric: it is measured as the non-humanoids.
        if humanoid is None:
            humanoid = chains.body == "biped" and {"left_hip", "right_hip"} <= joints.keys()
        if not humanoid:
            others.append((label, rig, pairs, chains))
            continue
        for mode in TRANSFERS:
            errors, gaps, skates = [], [], []
            for (pos, motion), planted in zip(inputs, contacts):
                out = retarget(motion, None, rig.skeleton, pairs, chains=chains, transfer=mode)
                errors.append(likeness_errors(pos, out.world_positions(), joints) if "left_hip" in joints else
                              np.full((len(pos), len(LIMB_BONES)), np.nan))
                gap, skate = ground_and_skate(out, pairs, planted)
                gaps.append(gap)
                skates.append(skate)
            per_bone = np.nanmean(np.concatenate(errors), axis=0) if np.isfinite(np.concatenate(errors)).any() \
                else np.full(len(LIMB_BONES), np.nan)
            mean = float(np.nanmean(per_bone)) if np.isfinite(per_bone).any() else float("nan")
            worst = float(np.nanmax(per_bone)) if np.isfinite(per_bone).any() else float("nan")
            results[(label, mode)] = dict(per_bone=per_bone, mean=mean, worst=worst, humanoid=humanoid,
                                          gap=float(np.nanmean(gaps)), skate=float(np.nanmean(skates)))
            cells = " | ".join("n/a" if not np.isfinite(e) else f"{e:.1f}" for e in per_bone)
            print(f"| {label} | {chains.body}{' (humanoid)' if humanoid else ''} | {mode} | {cells} | {mean:.1f} | "
                  f"{worst:.1f} | {np.nanmean(gaps):.3f} | {np.nanmean(skates):.3f} |", flush=True)
    for mode in TRANSFERS:
        rows = [r for (label, m), r in results.items() if m == mode and r["humanoid"] and np.isfinite(r["mean"])]
        if rows:
            mean = np.mean([r["mean"] for r in rows])
            met = all(r["mean"] <= 8.0 and r["worst"] <= 15.0 for r in rows)
            print(f"\n{mode}: humanoids' mean {mean:.1f}°, worst bone {max(r['worst'] for r in rows):.1f}°; "
                  f"target (each mean ≤ 8°, no bone > 15°) {'met' if met else 'NOT met'}"
                  + (" (default mode)" if mode == "direction" else ""))
    if others:
        non_humanoids(inputs, contacts, others)
    return results


if __name__ == "__main__":
    args = sys.argv[1:]
    if "--sheet" in args:
        contact_sheet()
    elif "--animate" in args:
        sys.path.insert(0, str(ROOT / "bench"))
        after = args[args.index("--animate") + 1:]
        through_animate(int(after[0]) if after and after[0].isdigit() else None)
    else:
        main("--quick" in args, args[args.index("--only") + 1] if "--only" in args else None)
