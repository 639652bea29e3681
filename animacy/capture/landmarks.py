"""MediaPipe BlazePose's 33 landmarks → the 19 joints of the tracking schema.

Every schema joint is a fixed linear combination of landmarks, so one ``(19, 33)`` matrix
maps 2D pixels, normalised coordinates and world landmarks alike. The same definitions
are used to derive schema joints from mocap (``animacy.capture.schema``), so detector
output and truth are compared like for like:

* ``pelvis`` = midpoint of the hips; ``neck`` = midpoint of the shoulders;
* ``spine``, ``chest`` = 1/3 and 2/3 of the way from pelvis to neck;
* ``head`` = midpoint of the ears;
* ``left_foot`` = the left foot index (toe tip); ankles, knees, hips, shoulders,
  elbows and wrists are the landmarks of the same name.
"""
from __future__ import annotations

import numpy as np

from animacy.human import JOINTS

#: MediaPipe Pose landmark indices by name.
MP = {
    "nose": 0, "left_ear": 7, "right_ear": 8,
    "left_shoulder": 11, "right_shoulder": 12, "left_elbow": 13, "right_elbow": 14,
    "left_wrist": 15, "right_wrist": 16, "left_hip": 23, "right_hip": 24,
    "left_knee": 25, "right_knee": 26, "left_ankle": 27, "right_ankle": 28,
    "left_heel": 29, "right_heel": 30, "left_foot_index": 31, "right_foot_index": 32,
}
NUM_LANDMARKS = 33


def _schema_matrix() -> np.ndarray:
    m = np.zeros((len(JOINTS), NUM_LANDMARKS))
    hips = {MP["left_hip"]: 0.5, MP["right_hip"]: 0.5}
    shoulders = {MP["left_shoulder"]: 0.5, MP["right_shoulder"]: 0.5}

    def mix(a: dict, b: dict, t: float) -> dict:
        out = {k: (1 - t) * v for k, v in a.items()}
        for k, v in b.items():
            out[k] = out.get(k, 0.0) + t * v
        return out

    recipe = {
        "pelvis": hips,
        "spine": mix(hips, shoulders, 1 / 3),
        "chest": mix(hips, shoulders, 2 / 3),
        "neck": shoulders,
        "head": {MP["left_ear"]: 0.5, MP["right_ear"]: 0.5},
        "left_foot": {MP["left_foot_index"]: 1.0},
        "right_foot": {MP["right_foot_index"]: 1.0},
    }
    for j, name in enumerate(JOINTS):
        for k, v in (recipe[name] if name in recipe else {MP[name]: 1.0}).items():
            m[j, k] = v
    return m


#: ``(19, 33)`` linear map from landmarks to schema joints.
SCHEMA_FROM_MEDIAPIPE: np.ndarray = _schema_matrix()


def schema_from_mediapipe(landmarks: np.ndarray, confidence: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Map landmarks to schema joints.

    Parameters
    ----------
    landmarks : (..., 33, D) float
        Landmark coordinates (any D: 2D pixels, 3D world metres, ...).
    confidence : (..., 33) float, optional
        Per-landmark visibility/confidence in [0, 1].

    Returns
    -------
    joints : (..., 19, D) float
    joint_confidence : (..., 19) float or None
        The smallest confidence among the landmarks each joint is made of.
    """
    landmarks = np.asarray(landmarks, dtype=np.float64)
    joints = np.einsum("jk,...kd->...jd", SCHEMA_FROM_MEDIAPIPE, landmarks)
    if confidence is None:
        return joints, None
    conf = np.asarray(confidence, dtype=np.float64)
    used = SCHEMA_FROM_MEDIAPIPE > 0
    masked = np.where(used, conf[..., None, :], np.inf)
    return joints, masked.min(axis=-1)
