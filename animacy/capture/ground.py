"""Global motion: the ground plane, foot contacts and foot locking.

Camera coordinates are x right, y down, z forward (metres). The world frame built here
is y-up with its origin on the ground below the first frame's pelvis; its z axis is the
camera's backward direction projected onto the ground, so a person facing the camera
faces +z (the rest pose's facing direction).
"""
from __future__ import annotations

import numpy as np

from animacy.human import JOINTS

#: The heading (radians about +y from +z, :func:`animacy.retarget.transfer.heading`) of a
#: performer facing the camera in the world frame built here.
FACING_CAMERA = 0.0

_J = {name: k for k, name in enumerate(JOINTS)}
_TOES = [_J["left_foot"], _J["right_foot"]]
_ANKLES = [_J["left_ankle"], _J["right_ankle"]]


def transform(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4×4 rigid transform to points ``(..., 3)``."""
    return np.asarray(points) @ matrix[:3, :3].T + matrix[:3, 3]


def fit_ground_plane(points: np.ndarray, up_hint: np.ndarray, regularisation: float = 0.15) -> tuple[np.ndarray, float]:
    """Plane ``n · p = d`` through foot points on the ground.

    Parameters
    ----------
    points : (N, 3) float
        Foot positions at contact.
    up_hint : (3,) float
        Expected up direction; the normal leans towards it when the points do not span
        a plane (e.g. a walk along a straight line).
    regularisation : float, default 0.15
        Metres; how strongly the normal is kept near ``up_hint``: the points must rise
        consistently by more than this across their spread to tilt the plane (monocular
        depth errors of feet are of the order of 0.1 m).

    Returns
    -------
    normal : (3,) unit vector with ``normal · up_hint > 0``
    offset : float ``d``
    """
    up = up_hint / np.linalg.norm(up_hint)
    centre = points.mean(axis=0)
    rel = points - centre
    cov = rel.T @ rel / max(len(points), 1) + regularisation**2 * (np.eye(3) - np.outer(up, up))
    normal = np.linalg.eigh(cov)[1][:, 0]
    if normal @ up < 0:
        normal = -normal
    return normal, float(normal @ centre)


def _speed(points: np.ndarray, fps: float, reach: int = 2) -> np.ndarray:
    """Speed ``(F,)`` of a trajectory ``(F, D)`` by central differences over ``±reach``
    frames (so per-frame jitter averages out)."""
    frames = len(points)
    if frames < 2:
        return np.zeros(frames)
    idx = np.arange(frames)
    ahead, behind = np.minimum(idx + reach, frames - 1), np.maximum(idx - reach, 0)
    return np.linalg.norm(points[ahead] - points[behind], axis=-1) / (ahead - behind) * fps


def foot_contacts(world: np.ndarray, fps: float, keypoints2d: np.ndarray | None = None,
                  height_tolerance: float = 0.06, speed_tolerance: float = 0.5,
                  image_height_tolerance: float = 0.25, image_speed_tolerance: float = 0.3,
                  min_duration: float = 0.06) -> np.ndarray:
    """Which feet are planted in each frame.

    Parameters
    ----------
    world : (F, 19, 3) float
        Schema joints, y-up, ground at y = 0, metres.
    fps : float
    keypoints2d : (F, 19, 2+) float, optional
        The image keypoints (a static camera). When given, a foot is planted when it is
        still *in the image* (far more reliable than monocular 3D, whose depth jitters)
        and roughly low; otherwise when it is low and still in 3D.
    height_tolerance : float, default 0.06
        3D test: a foot is low when its toe tip or ankle is within this (metres) of its
        lowest level (the ankle's lowest level, not zero, so ankle height is allowed for).
    speed_tolerance : float, default 0.5
        3D test: horizontal speed (m/s) of the foot (mean of ankle and toe tip) below
        which a low foot is planted.
    image_height_tolerance : float, default 0.25
        Image test: the looser lowness bound (metres) used with the image speed.
    image_speed_tolerance : float, default 0.3
        Image test: speed of the foot in the image, in person-heights per second.
    min_duration : float, default 0.06
        Contacts and gaps shorter than this (seconds) are removed / filled.

    Returns
    -------
    contacts : (F, 2) bool
        Left foot, right foot.
    """
    frames = len(world)
    out = np.zeros((frames, 2), bool)
    if keypoints2d is not None:
        kp = np.asarray(keypoints2d, dtype=float)[..., :2]
        span = np.nanmax(kp[..., 1], axis=1) - np.nanmin(kp[..., 1], axis=1)
        person_px = float(np.nanmedian(span)) if np.isfinite(span).any() else 1.0
    for side in range(2):
        toe, ankle = world[:, _TOES[side]], world[:, _ANKLES[side]]
        above = np.minimum(toe[:, 1], ankle[:, 1] - np.percentile(ankle[:, 1], 5))
        if keypoints2d is None:
            still = _speed(0.5 * (toe + ankle)[:, [0, 2]], fps) < speed_tolerance
            low = above < height_tolerance
        else:
            foot_px = 0.5 * (kp[:, _TOES[side]] + kp[:, _ANKLES[side]])
            with np.errstate(invalid="ignore"):
                still = _speed(foot_px, fps) / max(person_px, 1.0) < image_speed_tolerance
            low = above < image_height_tolerance
        out[:, side] = _clean(low & still, max(int(round(min_duration * fps)), 1))
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _clean(mask: np.ndarray, shortest: int) -> np.ndarray:
    out = mask.copy()
    for start, stop in _runs(~out):  # fill short gaps inside contacts
        if start > 0 and stop < len(out) and stop - start < shortest:
            out[start:stop] = True
    for start, stop in _runs(out):
        if stop - start < shortest:
            out[start:stop] = False
    return out


def world_frame(camera_joints: np.ndarray, fps: float, keypoints2d: np.ndarray | None = None) -> np.ndarray:
    """4×4 transform from camera coordinates to the y-up world on the ground plane.

    Parameters
    ----------
    camera_joints : (F, 19, 3) float
        Schema joints in camera coordinates.
    fps : float
    keypoints2d : (F, 19, 2+) float, optional
        Image keypoints, for :func:`foot_contacts`.

    Returns
    -------
    world_from_camera : (4, 4) float
        The ground plane is fitted to the toe tips of planted feet (found on a first
        guess of the ground: the lowest toe tips with the camera held level).
    """
    up_hint = np.array([0.0, -1.0, 0.0])  # camera coordinates: y points down
    normal = up_hint
    toes = camera_joints[:, _TOES].reshape(-1, 3)
    heights = toes @ normal
    offset = float(np.percentile(heights, 5))
    for _ in range(2):
        world = transform(_frame_matrix(normal, offset, camera_joints), camera_joints)
        pts = camera_joints[:, _TOES][foot_contacts(world, fps, keypoints2d)]
        if len(pts) < 3:
            pts = toes[heights <= np.percentile(heights, 20)]
        normal, offset = fit_ground_plane(pts, up_hint)
        heights = toes @ normal
    return _frame_matrix(normal, offset, camera_joints)


def _frame_matrix(normal: np.ndarray, offset: float, camera_joints: np.ndarray) -> np.ndarray:
    """World (y = ``normal``, z = camera backwards on the ground) from camera coords."""
    y = normal / np.linalg.norm(normal)
    back = np.array([0.0, 0.0, -1.0])
    z = back - (back @ y) * y
    z /= np.linalg.norm(z)
    x = np.cross(y, z)
    rot = np.stack([x, y, z])
    pelvis = camera_joints[0, _J["pelvis"]]
    origin = pelvis - (pelvis @ y - offset) * y
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ origin
    return m


def lock_feet(world: np.ndarray, contacts: np.ndarray, fps: float, recovery_time: float = 1.0) -> np.ndarray:
    """Translate the whole body so planted feet do not slide.

    Each frame the body is moved horizontally against the mean horizontal motion of the
    toe tips planted in both this frame and the previous one; the accumulated shift
    decays with time constant ``recovery_time`` so the body cannot wander far from
    where the images put it (the pose itself is unchanged).

    Parameters
    ----------
    world : (F, 19, 3) float
        y-up joints.
    contacts : (F, 2) bool
    fps : float
    recovery_time : float, default 1.0
        Seconds; larger locks harder, smaller stays nearer the unlocked trajectory.

    Returns
    -------
    (F, 19, 3) float
    """
    frames = len(world)
    toes = world[:, _TOES][..., [0, 2]]  # (F, 2, 2) horizontal
    keep = np.exp(-1.0 / (max(recovery_time, 1e-6) * fps))
    shift = np.zeros((frames, 3))
    for t in range(1, frames):
        planted = contacts[t] & contacts[t - 1]
        shift[t] = keep * shift[t - 1]
        if planted.any():
            slide = (toes[t, planted] - toes[t - 1, planted]).mean(axis=0)
            shift[t, [0, 2]] -= slide
    return world + shift[:, None]
