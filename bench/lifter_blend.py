"""How much of MediaPipe's 3D joins the learned lifter's: chosen on held-out CMU takes.

    .venv/bin/python bench/lifter_blend.py [--takes N] [--fresh] [--ablation WEIGHTS.npz ...]

The learned prior (:func:`animacy.capture.lift.learned_prior`) is a weighted mean of the
learned network's pose and MediaPipe's world landmarks (each pelvis-relative, at the
same size). The weight is chosen here, never on the evaluation clips (``mocap/cmu_131_*``,
the generated motions, Human3.6M): the first ``N`` of ``bench/train_prior.py``'s
validation takes (held out of training) are turned into schema motions, rendered by
:func:`animacy.synth.clip.render_clip` at two azimuths and tracked by MediaPipe (cached
in ``bench/out/lifter_blend_cache/``); for each weight of the network the raw prior's
PA-MPJPE against the truth is printed, and the whole lifting's
(:func:`~animacy.capture.lift.lift_track`) at the shipped weight
(:data:`animacy.capture.lift.LEARNED_SHARE`) and at the best one. ``--ablation`` instead
scores the raw network of other weights (``bench/train_prior.py`` with ablation flags;
the shipped ones first) on the same held-out clips.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from pose3d import FPS, _filled, _mediapipe_track, clip_track, network_pose  # noqa: E402
from train_prior import load_takes  # noqa: E402

from animacy import human  # noqa: E402
from animacy.eval.pose import pa_mpjpe  # noqa: E402
from animacy.posetrack import PoseTrack  # noqa: E402

CACHE = ROOT / "bench" / "out" / "lifter_blend_cache"
SHARES = np.round(np.arange(0.0, 1.01, 0.1), 2)
#: Source frames (60 fps) of each take, and the camera azimuths.
FRAMES, AZIMUTHS = (1, 481), (30.0, 120.0)


def held_out_clip(k: int, take: np.ndarray, azimuth: float, fresh: bool) -> dict:
    """Validation take ``k`` (schema joints at 60 fps) rendered at ``azimuth`` and tracked:
    the truth in camera coordinates, the 2D keypoints and MediaPipe's world landmarks."""
    path = CACHE / f"take{k}_az{azimuth:g}.npz"
    if path.exists() and not fresh:
        return dict(np.load(path))
    from animacy.capture.rotations_from_joints import motion_from_positions
    from animacy.synth.clip import render_clip
    from animacy.synth.scene import CameraSpec

    motion = motion_from_positions(take[slice(*FRAMES)].astype(float), 60.0)
    clip = render_clip(motion, seed=11, camera=CameraSpec(azimuth=azimuth, elevation=8.0, fov=50.0), size=SIZE,
                       fps=FPS, keep_frames=True)
    track = _mediapipe_track(clip.frames, FPS)
    data = {"truth": clip.truth.joints3d, "kp": track.keypoints2d, "world": track.detector3d,
            "stature": clip.truth.meta["performer_height"]}
    CACHE.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--takes", type=int, default=3)
    parser.add_argument("--fresh", action="store_true", help="render and track again")
    parser.add_argument("--ablation", type=Path, nargs="+", metavar="WEIGHTS", help="score these lifter weights only")
    args = parser.parse_args()
    from animacy.capture import learned_lifter
    from animacy.capture.lift import LEARNED_SHARE, blend_priors, lift_track

    _, validation = load_takes()
    weights = learned_lifter.load_weights()
    clips = [held_out_clip(k, take, az, args.fresh) for k, take in enumerate(validation[:args.takes]) for az in AZIMUTHS]
    if args.ablation:
        print("| weights | window | raw network PA-MPJPE mm, held-out takes |\n|---|---:|---:|")
        for path in [learned_lifter.WEIGHTS, *args.ablation]:
            other = learned_lifter.load_weights(path)
            errors = [1000 * pa_mpjpe(network_pose(other, d["kp"]), d["truth"]) for d in clips]
            print(f"| {path.name} | {other.window} | {np.mean(errors):.1f} |", flush=True)
        return
    print("| network share | " + " | ".join(f"{s:g}" for s in SHARES) + " |\n|---|" + "---:|" * len(SHARES))
    raw = []
    for d in clips:
        net, world = network_pose(weights, d["kp"]), _filled(d["world"])
        raw.append([1000 * pa_mpjpe(blend_priors(net, world - world[:, :1], share), d["truth"]) for share in SHARES])
    raw = np.mean(raw, axis=0)
    print("| raw prior PA-MPJPE mm | " + " | ".join(f"{v:.1f}" for v in raw) + " |")
    best = float(SHARES[int(np.argmin(raw))])
    solved = {}
    for share in sorted({0.0, LEARNED_SHARE, best, 1.0}):
        errors = []
        for d in clips:
            lifted, _ = lift_track(clip_track(d["kp"], d["world"]), height=float(d["stature"]), lifter="learned",
                                   learned_share=share)
            errors.append(1000 * pa_mpjpe(lifted.joints3d, d["truth"]))
        solved[share] = float(np.mean(errors))
    print("\nwhole lifting (lift_track, learned prior) PA-MPJPE mm: "
          + ", ".join(f"share {s:g}: {v:.1f}" for s, v in solved.items()))
    print(f"{len(clips)} clips ({args.takes} held-out takes × azimuths {AZIMUTHS}); best raw share {best:g}, "
          f"shipped LEARNED_SHARE {LEARNED_SHARE:g}")


if __name__ == "__main__":
    main()
