"""Render a motion to a video with exact truth in the tracking schema.

:func:`render_clip` poses the mannequin (:mod:`animacy.synth.performer`) by the schema
joints of a motion (:func:`animacy.capture.schema.schema_positions`), renders each
frame from a seeded scene (:mod:`animacy.synth.scene`) and returns (and optionally
writes) the truth:

* ``keypoints2d`` — the exact projections of the 3D joints (confidence 1), in pixels
  with the origin at the image's top-left corner;
* ``joints3d`` — the joints in camera coordinates (metres; x right, y down, z forward);
* per frame, in the JSON's frame entries: ``occluded`` (19 flags: another body part
  lies in front of the joint, i.e. the rendered surface at the joint's pixel is more
  than the body's half-thickness there plus 3 cm nearer than the joint) and
  ``in_view`` (19 flags: the joint projects inside the image);
* ``meta``: the camera's intrinsics and extrinsics, the scene and its seed, the
  joint definitions, and ``frames_out_of_view`` (frames with a joint outside the image).

``detected`` is true when at least one joint is in view.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from animacy.capture.schema import schema_positions
from animacy.errors import InputError
from animacy.human import JOINTS
from animacy.motion import Motion
from animacy.posetrack import PoseTrack
from animacy.render import Camera, Renderer
from animacy.synth.performer import Appearance, Mannequin, head_rotations, stature
from animacy.synth.scene import (CameraSpec, Scene, background_image, fit_distance, in_view, place_camera,
                                 random_lighting)

#: Extra depth (m) beyond the body's half-thickness before a joint counts as occluded.
OCCLUSION_MARGIN = 0.03


@dataclass
class SynthClip:
    """A rendered clip.

    Attributes
    ----------
    truth : PoseTrack
        Exact 2D/3D joints (see the module docstring).
    frames : (F, H, W, 3) uint8 or None
        The images, when ``keep_frames`` was asked for.
    scene : Scene
    frames_out_of_view : int
        Frames in which some joint projects outside the image.
    """

    truth: PoseTrack
    frames: np.ndarray | None
    scene: Scene
    frames_out_of_view: int


def make_scene(joints: np.ndarray, height: float, seed: int = 0, camera: CameraSpec | None = None,
               size: tuple[int, int] = (640, 480), background: str | os.PathLike = "gradient") -> Scene:
    """A seeded scene for a performance.

    Parameters
    ----------
    joints : (F, 19, 3) float
        World schema joints (y up) of the whole clip.
    height : float
        Performer's stature (m).
    seed : int
        Draws the camera (when ``camera`` is None: azimuth all round, elevation 0–20°,
        fov 40–60°), background colours and lighting.
    camera : CameraSpec, optional
        Fixed camera placement; its ``distance=None`` frames automatically.
    size : (width, height)
    background : {"plain", "gradient", "noise"} or path of an image
    """
    rng = np.random.default_rng(seed)
    if camera is None:
        camera = CameraSpec(azimuth=float(rng.uniform(-180, 180)), elevation=float(rng.uniform(0, 20)),
                            distance=None, fov=float(rng.uniform(40, 60)))
    distance = camera.distance or fit_distance(camera, joints, height, size)
    cam = place_camera(camera, joints, height, size, distance)
    return Scene(camera=cam, spec=CameraSpec(camera.azimuth, camera.elevation, distance, camera.fov),
                 background=background_image(background, size, rng), lighting=random_lighting(cam, rng),
                 background_kind=str(background), meta={"seed": int(seed)})


def occlusion_flags(depth: np.ndarray, joints_camera: np.ndarray, pixels: np.ndarray,
                    radii: np.ndarray, margin: float = OCCLUSION_MARGIN) -> np.ndarray:
    """Which joints are hidden behind another body part.

    Parameters
    ----------
    depth : (H, W) float
        Rendered camera-space depth (``inf`` where empty).
    joints_camera : (19, 3) float
        Joints in camera coordinates.
    pixels : (19, 2) float
        Their projections.
    radii : (19,) float
        Body half-thickness at each joint (the surface in front of an unoccluded joint).

    Returns
    -------
    (19,) bool
        True where the surface at the joint's pixel is nearer than
        ``z - radius - margin``; False for joints outside the image.
    """
    h, w = depth.shape
    inside = in_view(pixels, w, h)
    out = np.zeros(len(pixels), dtype=bool)
    idx = np.flatnonzero(inside)
    cols = np.clip(pixels[idx, 0].astype(int), 0, w - 1)
    rows = np.clip(pixels[idx, 1].astype(int), 0, h - 1)
    out[idx] = depth[rows, cols] < joints_camera[idx, 2] - radii[idx] - margin
    return out


def _frames_of(motion: Motion, fps: float, frames: tuple[int, int] | None) -> Motion:
    if frames is not None:
        start, stop = frames
        stop = motion.num_frames if stop is None else stop
        if not (0 <= start < stop <= motion.num_frames):
            raise InputError("--frames", f"{start}:{stop} is outside the motion's {motion.num_frames} frames")
        motion = motion.slice(start, stop)
    return motion if abs(motion.fps - fps) < 1e-9 else motion.resample(fps)


def render_clip(
    motion: Motion,
    out_dir: str | os.PathLike | None = None,
    seed: int = 0,
    camera: CameraSpec | None = None,
    size: tuple[int, int] = (640, 480),
    fps: float = 30.0,
    frames: tuple[int, int] | None = None,
    background: str | os.PathLike = "gradient",
    appearance: Appearance | None = None,
    keep_frames: bool = False,
    msaa: int = 4,
    progress: Callable[[int, int], None] | None = None,
) -> SynthClip:
    """Render ``motion`` with the mannequin and build its truth.

    Parameters
    ----------
    motion : Motion
        Mocap (CMU or schema joint names), y up, metres.
    out_dir : path, optional
        Where to write ``video.mp4`` (H.264) and ``truth.json``; nothing is written if None.
    seed : int, default 0
        Scene (and, without ``camera``, camera) and outfit.
    camera : CameraSpec, optional
        See :func:`make_scene`.
    size : (width, height), default (640, 480)
        Both even for H.264.
    fps : float, default 30
        Output rate; the motion is resampled (slerp) from its own rate.
    frames : (start, stop), optional
        Source frames to use (before resampling).
    background : {"plain", "gradient", "noise"} or image path, default "gradient"
    appearance : Appearance, optional
        Outfit; drawn from ``seed`` by default.
    keep_frames : bool, default False
        Keep the images in memory (``SynthClip.frames``).
    msaa : int, default 4
    progress : callable(done, total), optional

    Returns
    -------
    SynthClip
    """
    width, height = int(size[0]), int(size[1])
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise InputError("--size", f"{width}x{height}: width and height must be even and at least 16")
    motion = _frames_of(motion, fps, frames)
    joints = schema_positions(motion)
    heads = head_rotations(motion)
    tall = stature(joints)
    scene = make_scene(joints, tall, seed, camera, (width, height), background)
    rng = np.random.default_rng([seed, 1])
    mannequin = Mannequin(tall, appearance or Appearance.random(rng), build=float(rng.uniform(0.9, 1.1)))
    radii = mannequin.joint_radii()
    cam = scene.camera
    joints_cam = cam.to_camera(joints)
    pixels = cam.project_camera(joints_cam)
    visible = in_view(pixels, width, height)
    occluded = np.zeros(visible.shape, dtype=bool)
    kept = np.empty((motion.num_frames, height, width, 3), np.uint8) if keep_frames else None

    def images() -> Iterator[np.ndarray]:
        with Renderer(width, height, msaa=msaa) as renderer:
            for f in range(motion.num_frames):
                image, depth = renderer.render([mannequin.mesh(joints[f], heads[f])], cam, scene.background,
                                               scene.lighting, return_depth=True)
                occluded[f] = occlusion_flags(depth, joints_cam[f], pixels[f], radii)
                if kept is not None:
                    kept[f] = image
                if progress is not None:
                    progress(f + 1, motion.num_frames)
                yield image

    if out_dir is not None:
        from animacy.io.video import VideoWriter

        out = Path(out_dir)
        with VideoWriter(out / "video.mp4", fps=fps) as writer:
            for image in images():
                writer.write(image)
    else:
        for _ in images():
            pass
    truth = build_truth(joints_cam, pixels, visible, occluded, cam, fps, scene, mannequin)
    truth.meta["frames_out_of_view"] = int((~visible).any(axis=1).sum())
    if out_dir is not None:
        from animacy.io.posetrack_json import write_posetrack

        write_posetrack(truth, Path(out_dir) / "truth.json")
    return SynthClip(truth, kept, scene, truth.meta["frames_out_of_view"])


def build_truth(joints_camera: np.ndarray, pixels: np.ndarray, visible: np.ndarray, occluded: np.ndarray,
                camera: Camera, fps: float, scene: Scene, mannequin: Mannequin) -> PoseTrack:
    """The truth :class:`PoseTrack` of a clip (shapes ``(F, 19, 3)``, ``(F, 19, 2)``,
    ``(F, 19)``, ``(F, 19)``)."""
    frames = len(joints_camera)
    keypoints = np.concatenate([pixels, np.ones((frames, len(JOINTS), 1))], axis=-1)
    extras = [{"occluded": occluded[f].tolist(), "in_view": visible[f].tolist()} for f in range(frames)]
    meta = {
        "source": "animacy synth",
        "camera": camera.to_dict(),
        "scene": {"azimuth": scene.spec.azimuth, "elevation": scene.spec.elevation, "distance": scene.spec.distance,
                  "fov": scene.spec.fov, "background": scene.background_kind, **scene.meta},
        "performer_height": mannequin.height,
        "joint_definitions": "see animacy.capture.schema (pelvis = mid hips, neck = mid shoulders, "
                             "spine/chest at 1/3 and 2/3, head = mid ears, foot = toe tip)",
        "frame_extras": extras,
    }
    return PoseTrack(fps=fps, width=camera.width, height=camera.height, joints=list(JOINTS),
                     times=np.arange(frames) / fps, detected=visible.any(axis=1), keypoints2d=keypoints,
                     joints3d=joints_camera, meta=meta)


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` → ``(640, 480)``."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError("--size", f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    return w, h


def parse_frames(text: str | None) -> tuple[int, int | None] | None:
    """``"a:b"`` (either side may be empty) → ``(a, b)``; None passes through."""
    if text is None:
        return None
    try:
        a, b = text.split(":")
        return (int(a) if a.strip() else 0, int(b) if b.strip() else None)
    except ValueError:
        raise InputError("--frames", f"expected START:STOP source frame numbers, got {text!r}") from None


def synthesize(
    motion: str | os.PathLike,
    out_dir: str | os.PathLike,
    seed: int = 0,
    camera: str | None = None,
    size: str = "640x480",
    fps: float = 30.0,
    frames: str | None = None,
    background: str = "gradient",
    seconds: float = 6.0,
    progress: Callable[[int, int], None] | None = None,
) -> SynthClip:
    """The ``animacy synth`` command: a ``.bvh`` file or a generated motion's name
    (:data:`animacy.synth.motions.KINDS`, ``seconds`` long) → ``out_dir/video.mp4`` and
    ``out_dir/truth.json``. String arguments are parsed as on the command line; see
    :func:`render_clip` for the rest."""
    from animacy.synth.motions import KINDS, generate_motion

    path = Path(motion)
    if str(motion) in KINDS and not path.exists():
        source = generate_motion(str(motion), seconds=seconds, fps=fps, seed=seed)
    else:
        from animacy.io.bvh import read_bvh

        source = read_bvh(path)
    if fps <= 0:
        raise InputError("--fps", f"must be positive, got {fps}")
    spec = CameraSpec.parse(camera) if camera else None
    return render_clip(source, out_dir, seed=seed, camera=spec, size=parse_size(size), fps=fps,
                       frames=parse_frames(frames), background=background, progress=progress)
