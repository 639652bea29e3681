"""The plain MediaPipe Pose loop, as a baseline to compare the tracker with.

``mediapipe.solutions.pose`` with the bundled *full* model (``model_complexity=1``), in
video mode with its own landmark smoothing (its defaults): what a user of MediaPipe gets.
"""
from __future__ import annotations

import os
from typing import Iterable, Iterator

import numpy as np

from animacy import human
from animacy.capture.landmarks import NUM_LANDMARKS, schema_from_mediapipe
from animacy.posetrack import PoseTrack


def mediapipe_frames(frames: Iterable[tuple[float, np.ndarray]], smooth: bool = True
                     ) -> Iterator[tuple[float, np.ndarray | None, np.ndarray | None, np.ndarray | None]]:
    """Run MediaPipe Pose on a stream.

    Yields
    ------
    (time, landmarks (33, 2) px or None, visibility (33,) or None, world (33, 3) or None)
    """
    import mediapipe as mp

    with mp.solutions.pose.Pose(static_image_mode=False, model_complexity=1, smooth_landmarks=smooth,
                                enable_segmentation=False) as pose:
        for t, rgb in frames:
            h, w = rgb.shape[:2]
            res = pose.process(rgb)
            if res.pose_landmarks is None:
                yield t, None, None, None
                continue
            lm = np.array([[p.x * w, p.y * h] for p in res.pose_landmarks.landmark[:NUM_LANDMARKS]])
            vis = np.array([p.visibility for p in res.pose_landmarks.landmark[:NUM_LANDMARKS]])
            world = np.array([[p.x, p.y, p.z] for p in res.pose_world_landmarks.landmark[:NUM_LANDMARKS]])
            yield t, lm, vis, world


def mediapipe_track_video(path: str | os.PathLike, smooth: bool = True) -> PoseTrack:
    """A PoseTrack of the plain MediaPipe loop over a video (no gap filling)."""
    from animacy.io.video import probe, read_frames

    info = probe(path)
    times, det, kp, d3 = [], [], [], []
    j = len(human.JOINTS)
    for t, lm, vis, world in mediapipe_frames(read_frames(path), smooth=smooth):
        times.append(t)
        det.append(lm is not None)
        if lm is None:
            kp.append(np.full((j, 3), np.nan))
            d3.append(np.full((j, 3), np.nan))
            continue
        joints, conf = schema_from_mediapipe(lm, vis)
        kp.append(np.concatenate([joints, conf[:, None]], axis=1))
        d3.append(schema_from_mediapipe(world)[0])
    return PoseTrack(fps=info.fps, width=info.width, height=info.height, joints=list(human.JOINTS),
                     times=np.maximum.accumulate(np.array(times)), detected=np.array(det, bool),
                     keypoints2d=np.array(kp).reshape(-1, j, 3), detector3d=np.array(d3).reshape(-1, j, 3),
                     meta={"source": str(path), "tracker": "mediapipe"})
