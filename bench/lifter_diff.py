"""The frames where the two lifters differ most, drawn side by side (issue 19).

    .venv/bin/python bench/lifter_diff.py [--seconds S] [--count N]

The demo's performer (:func:`animacy.pipeline.demo_video`, 10 s) is tracked once and
lifted with both priors (``--lifter mediapipe`` and ``learned``). The ``N`` frames (at
least 1 s apart) where the two lifted performers' bones differ most in angle (each pose
in its own heading frame, as ``bench/transfer.py`` measures) are drawn to
``bench/out/lifter_diff_K.png``: the video frame (around the person) with the tracked
2D skeleton, then the truth (grey), MediaPipe's lifting (red) and the learned one
(blue) from the front, the side and above, each pelvis-centred and turned to face the
viewer by its own heading.
Each frame's bone error against the truth is printed for both.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from transfer import angles, schema_bones_facing  # noqa: E402

from animacy import human, rotations  # noqa: E402
from animacy.retarget.transfer import heading, yaw_rotation  # noqa: E402

OUT = ROOT / "bench" / "out"
PANEL = 360
COLOURS = {"truth": (150, 150, 150), "mediapipe": (220, 50, 40), "learned": (40, 90, 230)}
#: Views: (horizontal, vertical) world axes of each orthographic panel, and its title.
VIEWS = [((0, 1), "front"), ((2, 1), "side"), ((0, 2), "top")]


def facing(positions: np.ndarray) -> np.ndarray:
    """``positions (F, 19, 3)`` pelvis-centred and turned to face +z by their own heading."""
    return rotations.apply(yaw_rotation(-heading(positions))[:, None], positions - positions[:, :1])


def bone_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean angle (°) per frame between the schema bones of ``a`` and ``b`` ``(F, 19, 3)``."""
    return angles(schema_bones_facing(a), schema_bones_facing(b)).mean(1)


def crop_to_person(image: np.ndarray, keypoints: np.ndarray) -> np.ndarray:
    """The square of ``image`` around the 2D ``keypoints (19, 3)``, 1.3 × their height."""
    xy = keypoints[np.isfinite(keypoints[:, :2]).all(1), :2]
    centre = 0.5 * (xy.min(0) + xy.max(0))
    half = int(0.65 * max(np.ptp(xy[:, 1]), np.ptp(xy[:, 0]), 40.0))
    padded = np.pad(image, ((half, half), (half, half), (0, 0)), constant_values=255)
    x, y = (centre + half).astype(int)
    return padded[y - half:y + half, x - half:x + half]


def draw_view(poses: dict[str, np.ndarray], axes: tuple[int, int], title: str) -> np.ndarray:
    """One orthographic panel ``(PANEL, PANEL, 3) uint8`` of pelvis-centred ``poses``
    (name → (19, 3) metres), 2.2 m across."""
    import cv2

    image = np.full((PANEL, PANEL, 3), 250, np.uint8)
    scale = PANEL / 2.2
    h, v = axes
    for name, pose in poses.items():
        # image rows grow downwards: up (y) and towards the viewer (z, in the top view) go up
        points = np.stack([PANEL / 2 + scale * pose[:, h], PANEL / 2 - scale * pose[:, v]], axis=1)
        for j, p in enumerate(human.PARENTS):
            if p >= 0:
                cv2.line(image, tuple(int(c) for c in points[p]), tuple(int(c) for c in points[j]),
                         COLOURS[name], 3 if name == "truth" else 2, cv2.LINE_AA)
    cv2.putText(image, title, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    return image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--count", type=int, default=3)
    args = parser.parse_args()
    import cv2

    from animacy.capture.lift import lift_track
    from animacy.capture.tracking import track_video
    from animacy.io.video import read_frames
    from animacy.pipeline import demo_video, draw_skeleton_2d

    OUT.mkdir(parents=True, exist_ok=True)
    video = OUT / "lifter_diff_performer.mp4"
    truth = facing(demo_video(video, seconds=args.seconds).world_positions())
    track = track_video(video)
    lifted = {lifter: facing(lift_track(track, lifter=lifter)[1].world_positions()) for lifter in ("mediapipe", "learned")}
    count = min(len(truth), *(len(p) for p in lifted.values()))
    difference = bone_angles(lifted["mediapipe"][:count], lifted["learned"][:count])
    errors = {name: bone_angles(truth[:count], p[:count]) for name, p in lifted.items()}
    print(f"mean bone angle to the truth over {count} frames: " +
          ", ".join(f"{name} {e.mean():.1f}°" for name, e in errors.items()) +
          f"; between the two {difference.mean():.1f}°")
    chosen: list[int] = []
    for f in np.argsort(-difference):
        if all(abs(f - c) >= track.fps for c in chosen):
            chosen.append(int(f))
        if len(chosen) == args.count:
            break
    frames = {f: rgb for f, (_, rgb) in enumerate(read_frames(video)) if f in chosen}
    for k, f in enumerate(sorted(chosen)):
        picture = crop_to_person(draw_skeleton_2d(frames[f], track.keypoints2d[f]), track.keypoints2d[f])
        picture = cv2.resize(picture, (PANEL, PANEL))
        poses = {"truth": truth[f], "mediapipe": lifted["mediapipe"][f], "learned": lifted["learned"][f]}
        panels = [picture] + [draw_view(poses, axes, title) for axes, title in VIEWS]
        sheet = np.concatenate(panels, axis=1)
        caption = (f"frame {f}: bones vs truth mediapipe {errors['mediapipe'][f]:.1f} deg (red), "
                   f"learned {errors['learned'][f]:.1f} deg (blue), truth grey")
        cv2.putText(sheet, caption, (8, PANEL - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
        path = OUT / f"lifter_diff_{k + 1}.png"
        cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
        print(f"{path.name}: frame {f} ({f / track.fps:.1f} s), the lifters {difference[f]:.1f}° apart; bone error "
              f"vs truth: mediapipe {errors['mediapipe'][f]:.1f}°, learned {errors['learned'][f]:.1f}°")


if __name__ == "__main__":
    main()
