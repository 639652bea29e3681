"""Cameras, backgrounds and lighting for synthetic clips, drawn from a seed.

The camera is a fixed tripod aimed at the middle of the performer's path. Its
``azimuth`` is measured from the performer's mean facing direction (0 = in front,
looking at the face; 90 = at the performer's left; 180 = behind), ``elevation`` is the
angle above the horizontal at which it looks down, ``fov`` the vertical field of view.
With ``distance=None`` the camera backs off until the whole body stays in view for every
frame (:func:`fit_distance`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from animacy.errors import InputError
from animacy.human import JOINTS
from animacy.render import Camera, Lighting

_J = {name: i for i, name in enumerate(JOINTS)}

BACKGROUNDS = ("plain", "gradient", "noise")


@dataclass
class CameraSpec:
    """Where the camera stands relative to the performer (angles in degrees, metres).

    ``distance=None`` frames the whole motion automatically.
    """

    azimuth: float = 0.0
    elevation: float = 5.0
    distance: float | None = None
    fov: float = 50.0

    @classmethod
    def parse(cls, text: str) -> "CameraSpec":
        """``"azimuth,elevation,distance,fov"``; a distance of ``auto`` (or empty) frames
        automatically; trailing fields may be left out."""
        parts = [p.strip() for p in text.split(",")]
        if not 1 <= len(parts) <= 4:
            raise InputError("--camera", f"expected azimuth,elevation,distance,fov; got {text!r}")
        defaults = cls()
        values = [defaults.azimuth, defaults.elevation, defaults.distance, defaults.fov]
        for k, p in enumerate(parts):
            if k == 2 and p.lower() in ("", "auto"):
                continue
            try:
                values[k] = float(p)
            except ValueError:
                raise InputError("--camera", f"{p!r} is not a number") from None
        spec = cls(*values)
        if spec.distance is not None and spec.distance <= 0:
            raise InputError("--camera", "distance must be positive")
        if not 5.0 <= spec.fov <= 120.0:
            raise InputError("--camera", "fov must be between 5 and 120 degrees")
        if not -89.0 <= spec.elevation <= 89.0:
            raise InputError("--camera", "elevation must be between -89 and 89 degrees")
        return spec


def facing_yaw(joints: np.ndarray) -> float:
    """Mean facing direction of a performer as a yaw angle (radians about +y, 0 = +z).

    Parameters
    ----------
    joints : (F, 19, 3) float
        Schema joints, y up.
    """
    left = (joints[:, _J["left_hip"]] - joints[:, _J["right_hip"]]
            + joints[:, _J["left_shoulder"]] - joints[:, _J["right_shoulder"]])
    forward = np.cross(left, np.array([0.0, 1.0, 0.0]))  # x = left, y = up → z = left × up
    yaw = np.arctan2(forward[:, 0], forward[:, 2])
    return float(np.arctan2(np.sin(yaw).mean(), np.cos(yaw).mean()))


def body_points(joints: np.ndarray, height: float) -> np.ndarray:
    """Points that must stay in view: the joints plus the top of the head, ``(F, 20, 3)``."""
    top = joints[:, _J["head"]] + np.array([0.0, 0.09 * height, 0.0])
    return np.concatenate([joints, top[:, None]], axis=1)


def in_view(pixels: np.ndarray, width: int, height: int, margin: float = 0.0) -> np.ndarray:
    """Whether pixels ``(..., 2)`` lie inside the image shrunk by ``margin`` (a fraction
    of the size); NaN (behind the camera) counts as outside. Returns ``(...)`` bool."""
    mx, my = margin * width, margin * height
    x, y = pixels[..., 0], pixels[..., 1]
    with np.errstate(invalid="ignore"):
        return (x >= mx) & (x <= width - mx) & (y >= my) & (y <= height - my)


def place_camera(spec: CameraSpec, joints: np.ndarray, height: float, size: tuple[int, int],
                 distance: float) -> Camera:
    """The camera of ``spec`` at ``distance`` from the middle of the performer's path."""
    pelvis = joints[:, _J["pelvis"]]
    lo, hi = pelvis.min(axis=0), pelvis.max(axis=0)
    target = 0.5 * (lo + hi)
    target[1] = float(np.median(pelvis[:, 1])) + 0.05 * height
    yaw = facing_yaw(joints) + np.radians(spec.azimuth)
    el = np.radians(spec.elevation)
    direction = np.array([np.cos(el) * np.sin(yaw), np.sin(el), np.cos(el) * np.cos(yaw)])
    return Camera.look_at(target + distance * direction, target, size[0], size[1], fov_y=spec.fov)


def fit_distance(spec: CameraSpec, joints: np.ndarray, height: float, size: tuple[int, int],
                 margin: float = 0.04, nearest: float = 2.0) -> float:
    """The smallest distance (≥ ``nearest`` metres, 5 % steps) at which every body point of
    every frame projects inside the image with ``margin`` to spare."""
    points = body_points(joints, height)
    d = nearest
    for _ in range(120):
        cam = place_camera(spec, joints, height, size, d)
        if in_view(cam.project(points), size[0], size[1], margin).all():
            return d
        d *= 1.05
    return d


def background_image(kind: str | Path, size: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A background ``(H, W, 3) uint8``: ``plain`` (one light colour), ``gradient`` (sky to
    floor with a horizon), ``noise`` (smooth coloured clutter), or an image file's path
    (resized to fill the frame)."""
    w, h = size
    if str(kind) in BACKGROUNDS:
        base = rng.uniform(0.55, 0.95, 3)
        if kind == "plain":
            return np.broadcast_to((base * 255).astype(np.uint8), (h, w, 3)).copy()
        if kind == "gradient":
            floor = rng.uniform(0.3, 0.7, 3)
            horizon = rng.uniform(0.45, 0.65) * h
            y = np.arange(h, dtype=np.float32)[:, None]
            sky_t = np.clip(y / horizon, 0, 1)[..., None]
            floor_t = np.clip((y - horizon) / (h - horizon), 0, 1)[..., None]
            sky = base * (1.0 - 0.25 * sky_t) + 0.1
            ground = floor * (0.8 + 0.3 * floor_t)
            img = np.where((y >= horizon)[..., None], ground, sky)
            return (np.clip(np.broadcast_to(img, (h, w, 3)), 0, 1) * 255).astype(np.uint8)
        from scipy.ndimage import gaussian_filter, zoom

        small = rng.uniform(0, 1, (max(h // 16, 2), max(w // 16, 2), 3))
        smooth = gaussian_filter(zoom(small, (h / small.shape[0], w / small.shape[1], 1), order=1), (6, 6, 0))
        smooth = (smooth - smooth.min()) / max(np.ptp(smooth), 1e-6)
        img = 0.35 + 0.55 * smooth * base
        return (np.clip(img[:h, :w], 0, 1) * 255).astype(np.uint8)
    path = Path(kind)
    if not path.is_file():
        raise InputError(path, f"background is neither {', '.join(BACKGROUNDS)} nor an existing image file")
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            rgb = im.convert("RGB")
            scale = max(w / rgb.width, h / rgb.height)
            rgb = rgb.resize((max(w, round(rgb.width * scale)), max(h, round(rgb.height * scale))))
            left, top = (rgb.width - w) // 2, (rgb.height - h) // 2
            return np.asarray(rgb.crop((left, top, left + w, top + h)), dtype=np.uint8).copy()
    except (UnidentifiedImageError, OSError) as err:
        raise InputError(path, f"not a readable image ({err.__class__.__name__})") from None


def random_lighting(camera: Camera, rng: np.random.Generator) -> Lighting:
    """A key light above and to one side of the camera, a weaker fill from the other
    side, with mildly varied intensities."""
    right, down, forward = camera.R  # rows: camera axes in world coordinates
    side = rng.choice([-1.0, 1.0])
    key = -forward + side * rng.uniform(0.3, 0.9) * right - rng.uniform(0.6, 1.2) * down
    fill = -forward - side * rng.uniform(0.4, 1.0) * right - 0.2 * down
    return Lighting(key_direction=key, fill_direction=fill, key=rng.uniform(0.6, 0.8),
                    fill=rng.uniform(0.2, 0.35), ambient=rng.uniform(0.22, 0.32))


@dataclass
class Scene:
    """Everything but the performer's pose that a clip needs."""

    camera: Camera
    spec: CameraSpec
    background: np.ndarray
    lighting: Lighting
    background_kind: str
    meta: dict = field(default_factory=dict)
