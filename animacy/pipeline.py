"""End to end: video + mesh → animated character (``animacy animate``), ``retarget`` from
a motion file, and the built-in ``demo``.

Stages, each a plain function chained by :func:`animate`: track (2D) → lift (3D) →
skeleton extraction → skinning → correspondence map → transfer → outputs (glTF, BVH,
preview video). A rich progress bar is shown per stage and a table of stage timings at
the end.
"""
from __future__ import annotations

import os
import time
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from animacy.errors import InputError
from animacy.motion import Motion
from animacy.rig import Rig

#: Set by ``animacy --progress-lines``: stages and progress bars print plain lines on the
#: console, ``stage: NAME`` and ``progress: DONE/TOTAL DESCRIPTION``, instead of rich's live
#: displays, for a program that runs animacy and shows its own progress (the Blender add-on).
PROGRESS_LINES = False


@dataclass
class StageLog:
    """Wall-clock seconds and a one-line result per stage, in run order; ``cpu`` holds
    each stage's CPU seconds (the process's, all threads)."""

    rows: list[tuple[str, float, str]] = field(default_factory=list)
    cpu: dict[str, float] = field(default_factory=dict)

    @contextmanager
    def stage(self, name: str, console=None):
        """Time a stage; the body may set ``note[0]`` to a result line."""
        note = [""]
        start, cpu = time.perf_counter(), time.process_time()
        if console is None:
            yield note
        elif PROGRESS_LINES:
            console.print(f"stage: {name}", markup=False, highlight=False, soft_wrap=True)
            yield note
        else:
            with console.status(f"[bold]{name}[/bold] …"):
                yield note
        self.rows.append((name, time.perf_counter() - start, note[0]))
        self.cpu[name] = time.process_time() - cpu

    def table(self):
        from rich.table import Table

        table = Table(title="animacy summary")
        table.add_column("stage")
        table.add_column("seconds", justify="right")
        table.add_column("result")
        for name, seconds, note in self.rows:
            table.add_row(name, f"{seconds:.2f}", note)
        table.add_row("total", f"{sum(r[1] for r in self.rows):.2f}", "")
        return table


def _progress(console, description: str):
    """A rich progress bar and a ``callback(done, total)`` that advances it (with
    :data:`PROGRESS_LINES`, no bar and a callback that prints a line per percent)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    if PROGRESS_LINES:
        shown = [-1]

        def print_line(done: int, total: int) -> None:
            percent = 100 * done // total if total else -1
            if percent != shown[0]:
                shown[0] = percent
                console.print(f"progress: {done}/{total} {description}", markup=False, highlight=False, soft_wrap=True)

        return nullcontext(), print_line

    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   console=console, transient=True)
    task = bar.add_task(description, total=None)

    def callback(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total or None)

    return bar, callback


# --------------------------------------------------------------------------- inputs
def load_character(path: str | os.PathLike, rig_path: str | os.PathLike | None = None) -> Rig:
    """A rigged character: the skin of a character file (:func:`animacy.io.asset_gltf.read_asset`),
    or a mesh plus a RigNet rig file."""
    path = Path(path)
    if rig_path is None:
        from animacy.io.asset_gltf import read_asset

        rig = read_asset(path).rig
        if rig is None:
            raise InputError(path, "has no skin (not a rigged model); give its rig with --rig RIG.txt")
        return rig
    from animacy.io.mesh import load_mesh
    from animacy.io.rignet import read_rig_txt

    vertices, faces = load_mesh(path)
    skeleton, weights = read_rig_txt(rig_path, num_vertices=len(vertices))
    if weights is None:
        from animacy.rigging.skinning import bone_heat_weights

        weights = bone_heat_weights(vertices, faces, skeleton)
    empty = np.flatnonzero(np.diff(weights.indptr) == 0)
    if len(empty):
        raise InputError(rig_path, f"{len(empty)} mesh vertices have no skin weights")
    return Rig(vertices, faces, skeleton, weights)


def _animation_clip(path: Path, clip: str | None) -> Motion:
    """The clip ``clip`` (default: the first) of an animated glTF/GLB/VRM or FBX file."""
    import tempfile

    from animacy.io.gltf import read_gltf

    if path.suffix.lower() == ".fbx":
        try:
            from animacy.io.interchange import as_gltf
        except ImportError:
            raise InputError(path, "FBX motion needs animacy.io.interchange, which this install lacks") from None
        with tempfile.TemporaryDirectory() as work:
            _, clips = read_gltf(as_gltf(path, work))
    else:
        _, clips = read_gltf(path)
    if not clips:
        raise InputError(path, "has no animation clip to use as the human motion")
    if clip is None:
        return next(iter(clips.values()))
    if clip not in clips:
        raise InputError(path, f"has no clip {clip!r} (its clips: {', '.join(clips)})")
    return clips[clip]


def load_human_motion(path: str | os.PathLike, height: float = 1.70, clip: str | None = None):
    """Human motion from a mocap ``.bvh`` or an animated humanoid ``.glb``/``.gltf``/``.vrm``/
    ``.fbx`` (its clip ``clip``, default the first) whose joint names follow a known scheme
    (:mod:`animacy.retarget.naming`), as a Motion; or a tracking ``.json`` (lifted to a
    Motion on the schema skeleton with :func:`animacy.capture.lift.lift_track`)."""
    path = Path(path)
    suffix = path.suffix.lower()
    # Problems found past the reader (not a human skeleton, nothing to lift) name the file.
    if suffix in (".bvh", ".glb", ".gltf", ".vrm", ".fbx"):
        from animacy.capture.schema import schema_matrix
        from animacy.io.bvh import read_bvh

        motion = read_bvh(path) if suffix == ".bvh" else _animation_clip(path, clip)
        try:
            schema_matrix(motion.skeleton)  # the human joints the transfer needs
        except InputError as err:
            raise InputError(path, f"not a human motion: {err.problem}") from None
        return motion
    if suffix == ".json":
        from animacy.capture.lift import lift_track
        from animacy.io.posetrack_json import read_posetrack

        track = read_posetrack(path)
        try:
            _, motion = lift_track(track, height)
        except InputError as err:
            if err.source != "pose track":
                raise
            raise InputError(path, err.problem) from None
        return motion
    raise InputError(path, "expected a motion .bvh, an animated .glb/.gltf/.vrm/.fbx or a tracking .json")


def correspondence(rig: Rig, map_path=None, keyframe: int | None = None, default_keyframe: int | None = None,
                   humanoid: dict[str, str] | None = None):
    """``(pairs, keyframe, chains)``: the map file's pairs, else the pairs the joint names
    or a VRM's ``humanoid`` map give (:func:`~animacy.retarget.naming.name_pairs`, the
    character then a biped facing the way its names say), else the automatic proposal, else (nothing proposed) the longest
    chain as the trunk (:func:`~animacy.retarget.chains.trunk_map`); the key frame is ``keyframe``, else the
    map file's, else ``default_keyframe`` (None: the caller picks one)."""
    from dataclasses import replace

    from animacy.retarget.chains import FACING_ASSUMED, detect_chains, propose_map, trunk_map
    from animacy.retarget.mapping import limb_pairs, read_map, validate_pairs
    from animacy.retarget.naming import name_pairs, named_forward

    chains = detect_chains(rig.skeleton, rig.vertices, faces=rig.faces)
    named = name_pairs(rig.skeleton, humanoid)
    if map_path is not None:
        pairs, file_key = read_map(map_path, rig.skeleton)
        keyframe = file_key if keyframe is None else keyframe
    elif named is not None:
        pairs = validate_pairs(named, rig.skeleton, "named map")
    else:
        proposed = limb_pairs(rig.skeleton, propose_map(rig.skeleton, rig.vertices, chains), chains)
        if not proposed:  # a tube, a strip, a prop: its longest chain follows the performer's trunk
            proposed, chains = trunk_map(rig.skeleton, chains, rig.vertices, rig.weights)
        if not proposed:  # a map could not help: no joint but the root has a bone to turn
            raise InputError("character", f"no limbs, spine or head found among its {rig.skeleton.num_joints} joints, "
                                          "and no bone to bend (a single joint, or joints on one point with no skin apart)")
        pairs = validate_pairs(proposed, rig.skeleton, "proposed map")
    if named is not None and set(named) <= set(pairs):  # a humanoid naming scheme: a biped, facing as its names say
        notes = [n for n in chains.notes if not n.startswith(FACING_ASSUMED)]
        chains = replace(chains, forward=named_forward(rig.skeleton, named), body="biped", notes=notes)
    return pairs, default_keyframe if keyframe is None else keyframe, chains


def own_humanoid(asset, rig: Rig) -> dict[str, str] | None:
    """The VRM humanoid map of the character file ``asset`` when ``rig`` is the file's own
    (the map names its joints), else None."""
    return asset.humanoid if asset is not None and rig is asset.rig else None


def describe_map(pairs, chains, skeleton) -> str:
    """The map as printable lines: one pair a line with the chain kind."""
    kind = {skeleton.names[c.end]: f"{c.kind} ({c.side})" for c in chains.chains}
    lines = [f"character: {chains.body}, facing {np.round(chains.forward, 2).tolist()}"]
    lines += ["  pairs (left/right): " + (", ".join(f"{left.kind} {skeleton.names[left.end]}/{skeleton.names[right.end]}"
                                                    for left, right in chains.pairs) or "none")]
    lines += [f"  {h:>14} → {c:<16} {kind.get(c, '')}" for h, c in pairs]
    lines += [f"  note: {n}" for n in chains.notes]
    return "\n".join(lines)


# --------------------------------------------------------------------------- outputs
def draw_skeleton_2d(frame: np.ndarray, keypoints: np.ndarray, color=(255, 60, 40), width: float | None = None) -> np.ndarray:
    """The tracked 2D skeleton drawn over an RGB frame ``(H, W, 3) uint8``.

    ``keypoints`` is ``(19, 3)`` ``(x, y, confidence)`` in pixels (NaN where missing);
    bones are filled quadrilaterals ``width`` pixels wide (default ``min(H, W) / 120``),
    joints yellow dots.
    """
    import cv2

    from animacy import human

    out = np.ascontiguousarray(frame).copy()
    h, w = out.shape[:2]
    half = 0.5 * (min(h, w) / 120 if width is None else width)
    sub = 16  # OpenCV's fixed-point coordinates (shift=4): sixteenths of a pixel
    for j, p in enumerate(human.PARENTS):
        if p < 0 or not np.all(np.isfinite(keypoints[[j, p], :2])):
            continue
        a, b = keypoints[p, :2], keypoints[j, :2]
        along = b - a
        normal = np.array([-along[1], along[0]]) / max(np.linalg.norm(along), 1e-9) * half
        quad = np.array([a + normal, b + normal, b - normal, a - normal])
        cv2.fillConvexPoly(out, np.round(quad * sub).astype(np.int32), tuple(int(c) for c in color), cv2.LINE_8, 4)
    radius = int(round((1.6 * half + 1) * sub))
    for x, y in keypoints[:, :2]:
        if np.isfinite(x) and np.isfinite(y):
            cv2.circle(out, (int(round(x * sub)), int(round(y * sub))), radius, (255, 230, 0), -1, cv2.LINE_8, 4)
    return out


def follow_cameras(vertices_over_time: np.ndarray, width: int, height: int, forward=(0, 0, 1.0),
                   smoothing: float = 5.0, zoom_window: int = 31, fill: float = 0.9) -> list:
    """One camera per frame that follows the character: it looks at the centre of each
    frame's deformed vertices ``(F, V, 3)`` from the front and a little to the side.

    Parameters
    ----------
    smoothing : float, default 5
        Gaussian sigma, in frames, of the followed centre: a steady view, without the
        lag of a running average (the whole clip is known), which the framing would
        otherwise have to leave room for.
    zoom_window : int, default 31
        Frames over which the distance keeps the largest pose's (a second at 30 fps): the
        camera moves in and out slowly, so a thin character seen end-on for a moment (an
        80:1 tube) still fills the panel in the frames around it.
    fill : float, default 0.9
        How much of the half-width and half-height from the image centre the character
        may reach (0.9: a margin of 5 % of the panel on each side). Every vertex of every
        frame lies within it: a frame's distance is the least that fits that frame, and
        the window's running largest is smoothed, never below it.
    """
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    from animacy.render import Camera

    vertices_over_time = np.asarray(vertices_over_time)  # float32 from the skinner: not copied
    lo = vertices_over_time.min(axis=1).astype(float)
    hi = vertices_over_time.max(axis=1).astype(float)
    centers = gaussian_filter1d(0.5 * (lo + hi), smoothing, axis=0, mode="nearest")
    radius = 0.5 * float(np.max(np.linalg.norm(hi - lo, axis=1)))
    f = np.asarray(forward, float)
    side = np.cross([0, 1.0, 0], f)
    view = f * 0.85 + side * 0.55 + np.array([0, 0.3, 0])
    view /= np.linalg.norm(view)
    fov = 40.0
    # The image plane's axes as Camera.look_at sets them (world Y up).
    right = np.cross([0, 1.0, 0], view)
    right /= np.linalg.norm(right)
    basis = np.stack([right, np.cross(view, right), view])  # image x, image y, towards the camera
    # A vertex at (x, y, z) from the centre in that basis lies in the frame seen from a
    # distance d when max(|x| / tan_x, |y| / tan_y) <= d - z.
    tan_y = np.tan(np.radians(fov / 2)) * fill
    tan_x = tan_y * width / height
    scaled = (basis.T / [tan_x, tan_y, 1.0]).astype(vertices_over_time.dtype)  # x / tan_x, y / tan_y, z
    fits = np.empty(len(centers))
    for frame, (vertices, center) in enumerate(zip(vertices_over_time, centers)):  # a frame at a time: no (F, V, 3) copy
        x, y, z = (vertices @ scaled).T
        cx, cy, cz = center @ scaled
        fits[frame] = np.max(z + np.maximum(np.abs(x - cx), np.abs(y - cy))) - cz
    largest = maximum_filter1d(fits, zoom_window, mode="nearest")
    distances = np.maximum(gaussian_filter1d(largest, zoom_window / 4, mode="nearest"), fits).clip(1e-9)
    # Clipping planes in the character's units (centimetre characters stand hundreds of
    # units away): everything lies within a radius or so of the centre.
    return [Camera.look_at(c + view * d, c, width, height, fov_y=fov, near=d / 100.0, far=d + 20.0 * radius)
            for c, d in zip(centers, distances)]


def input_panels(video_path, track=None, size: int = 480):
    """The preview's left panels: each frame of the video ``video_path`` downscaled
    (nearest pixel) to ``size`` rows, even width, with the tracked 2D skeleton of
    ``track`` (a PoseTrack, optional) drawn over it. Yields ``(size, W, 3) uint8``."""
    from animacy.io.video import read_frames

    for f, (_, image) in enumerate(read_frames(video_path)):
        scale = size / image.shape[0]
        rows = (np.arange(size) / scale).astype(int).clip(0, image.shape[0] - 1)
        cols = (np.arange(int(image.shape[1] * scale) // 2 * 2) / scale).astype(int).clip(0, image.shape[1] - 1)
        if len(rows) != image.shape[0] or len(cols) != image.shape[1]:  # a copy only when resizing
            image = image[rows][:, cols]
        if track is not None and f < track.num_frames:
            keypoints = track.keypoints2d[f].copy()
            keypoints[:, :2] *= scale
            image = draw_skeleton_2d(image, keypoints)
        yield image


#: The preview's colour of a character without materials (clay).
CLAY = (0.75, 0.62, 0.45)


def write_preview(path, rig: Rig, motion: Motion, video_path=None, track=None, size: int = 480,
                  forward=(0, 0, 1.0), progress=None, msaa: int = 0, depth: int = 4, colors=CLAY,
                  texturing=None) -> int:
    """Preview video: the input video with the tracked 2D skeleton, beside the animated
    character rendered offscreen, frame for frame at the motion's rate.

    ``colors`` is one RGB colour or ``(V, 3)`` per-vertex colours in [0, 1], and
    ``texturing`` (:class:`animacy.render.Texturing`, optional) the textures they are
    multiplied by: the character's materials (:func:`animacy.io.asset_gltf.preview_surface`).

    ``msaa`` is the renderer's multisample count: 0 by default, since on a software
    OpenGL driver resolving 4× multisampling costs several times the rendering itself.

    Decoding with skeleton drawing (:func:`input_panels`), the character's vertex
    normals and encoding run in threads beside the rendering (:mod:`animacy.background`),
    at most ``depth`` frames ahead or behind, so they share the cores; x264 gets one
    thread, as the loop already keeps the cores busy and its frame threads only add work.

    Returns the number of frames written.
    """
    from contextlib import nullcontext

    from animacy.background import offload, prefetch
    from animacy.io.mesh import vertex_normals
    from animacy.io.video import VideoWriter
    from animacy.render import Renderer
    from animacy.rig import Skinner

    transforms = motion.world_transforms()
    posed = Skinner(rig)(transforms)
    cameras = follow_cameras(posed, size, size, forward, zoom_window=int(motion.fps) | 1)  # a second

    def meshes():  # what the renderer would compute itself: float32 vertices and their normals
        for vertices in posed:
            vertices = vertices.astype(np.float32)
            yield vertices, rig.faces, colors, vertex_normals(vertices, rig.faces), texturing

    panels = prefetch(input_panels(video_path, track, size), depth) if video_path is not None else nullcontext(None)
    written = 0
    with Renderer(size, size, msaa=msaa) as renderer, VideoWriter(path, motion.fps, threads=1) as out, \
            prefetch(meshes(), depth) as character, panels as left, offload(out.write, depth) as write:
        for f, mesh in enumerate(character):
            right = renderer.render([mesh], cameras[f], background=(0.93, 0.95, 0.97))
            image = next(left, None) if left is not None else None
            write(right if image is None else np.concatenate([image, right], axis=1))
            written += 1
            if progress is not None:
                progress(f + 1, motion.num_frames)
    return written


def foot_skate(motion: Motion, feet: list[int], contacts: np.ndarray) -> float:
    """Mean horizontal speed (character units per second) of the foot joints ``feet``
    between consecutive frames in which they are planted (``contacts (F, len(feet))``
    bool); 0 means planted feet never slide. NaN when nothing is planted."""
    if not feet or motion.num_frames < 2:
        return float("nan")
    pos = motion.world_positions()[:, feet]
    speed = np.linalg.norm(np.diff(pos[..., [0, 2]], axis=0), axis=-1) * motion.fps
    planted = np.asarray(contacts, bool)
    planted = planted[1:] & planted[:-1]
    return float(speed[planted].mean()) if planted.any() else float("nan")


def mapped_feet(pairs, skeleton) -> tuple[list[int], list[int]]:
    """Character joints mapped to the human feet (or ankles), and the matching contact
    columns (0 left, 1 right): :func:`~animacy.retarget.transfer.foot_joints`."""
    from animacy.retarget.transfer import foot_joints

    return foot_joints(pairs, skeleton)


def named_outputs(rig: Rig, motion: Motion, asset, names: str, chains) -> tuple:
    """``(rig, motion, asset)`` under the tool bone names ``names`` (``--names``,
    :func:`~animacy.retarget.naming.character_naming` of the character's ``chains``): the
    humanoid joints renamed and, for a new skeleton, the tool's bones it lacks added at
    rest; a character file's own skin has its joint nodes renamed, nothing else."""
    from animacy.retarget.naming import character_naming

    own = asset is not None and rig is asset.rig
    naming = character_naming(rig.skeleton, chains, names, can_add=not own, humanoid=own_humanoid(asset, rig))
    named = Rig(rig.vertices, rig.faces, naming.skeleton(rig.skeleton), naming.weights(rig.weights))
    if own:
        from animacy.io.asset_gltf import with_joint_names

        asset = with_joint_names(asset, named)
    return named, naming.motion(motion), asset


def write_outputs(rig: Rig, motion: Motion, output, bvh=None, asset=None, replace_animations: bool = False,
                  names: str | None = None, chains=None) -> None:
    """The animated character as ``output`` (``.glb``, or ``.fbx`` through Blender) and,
    with ``bvh``, the motion as BVH. With the :class:`~animacy.asset.CharacterAsset`
    ``asset`` the GLB (or FBX) is the user's file with the skin and the clip added
    (:func:`~animacy.io.asset_gltf.write_asset_glb`, ``replace_animations`` dropping the
    file's own clips); without, the rig alone (:func:`~animacy.io.gltf.write_glb`).
    ``names`` (with the character's ``chains``): the skeleton under a tool's bone names
    (:func:`named_outputs`)."""
    if names is not None:
        rig, motion, asset = named_outputs(rig, motion, asset, names, chains)
    if Path(output).suffix.lower() == ".fbx":
        from animacy.io.fbx import write_fbx

        write_fbx(output, rig, {"animate": motion}, asset=asset, replace_animations=replace_animations)
    elif asset is not None:
        from animacy.io.asset_gltf import write_asset_glb

        write_asset_glb(output, asset, rig, {"animate": motion}, replace_animations)
    else:
        from animacy.io.gltf import write_glb

        write_glb(output, rig, {"animate": motion})
    if bvh is not None:
        from animacy.io.bvh import write_bvh

        # Engine-ready names: a moving joint's position channels hold its whole local
        # translation, as Blender and MotionBuilder read them (the named track BVH's way).
        write_bvh(motion, bvh, position_channels="add" if names is None else "replace")


# --------------------------------------------------------------------------- commands
def map_stage(log: StageLog, console, rig: Rig, num_frames: int, map_path=None, keyframe: int | None = None,
              write_map_path=None, default_keyframe: int | None = None, human: Motion | None = None, asset=None):
    """The "map" stage of ``retarget`` and ``animate``: the correspondences (from the file,
    the names, the VRM humanoid map of ``asset`` when ``rig`` is its own, or proposed) and the key frame (see :func:`correspondence`; without one, the
    frame of the ``human`` motion closest to the character's rest pose,
    :func:`~animacy.retarget.transfer.rest_keyframe`, or 0), checked against the
    motion's ``num_frames``, printed and optionally written. Returns ``(pairs, keyframe, chains)``."""
    from animacy.retarget.mapping import write_map
    from animacy.retarget.transfer import human_inputs, rest_keyframe

    with log.stage("map", console) as note:
        pairs, key, chains = correspondence(rig, map_path, keyframe, default_keyframe, own_humanoid(asset, rig))
        if key is None:
            key = 0 if human is None else rest_keyframe(human_inputs(human)[0], rig.skeleton, pairs, chains)
        if not 0 <= key < num_frames:
            raise InputError("keyframe", f"{key} is outside the motion's {num_frames} frames")
        if console is not None:
            console.print(describe_map(pairs, chains, rig.skeleton), highlight=False)
        if write_map_path is not None:
            write_map(write_map_path, pairs, key)
        note[0] = f"{len(pairs)} pairs ({'file' if map_path else 'named or proposed'}), {chains.body}, key frame {key}"
    return pairs, key, chains


def retarget_file(motion_path, character_path, output, rig_path=None, map_path=None, write_map_path=None,
                  keyframe: int | None = None, bvh=None, console=None, rerig: bool = False,
                  replace_animations: bool = False, transfer: str | None = None, clip: str | None = None,
                  names: str | None = None, preview=None) -> StageLog:
    """``animacy retarget``: a motion file onto a character, written as glTF (and, with
    a ``preview`` path, a video of the animated character in its colours).

    The character keeps its own skin unless ``rerig`` (or it has none): then a skeleton
    is extracted and skinned (:func:`rig_stage`). A mesh with ``rig_path`` (a RigNet rig)
    is written as the rig alone. Without a key frame from ``keyframe`` or the map file,
    the motion is keyed on its frame closest to the character's rest pose
    (:func:`~animacy.retarget.transfer.rest_keyframe`). ``transfer`` is the mode
    (:func:`transfer_mode`); ``clip`` picks a glTF/FBX motion's clip (:func:`load_human_motion`);
    ``names`` writes the skeleton under a tool's bone names (:func:`named_outputs`)."""
    from animacy.io.bone_names import ExportOptions
    from animacy.retarget.transfer import retarget

    ExportOptions.parse(names, None)  # an unknown --names before any work
    log = StageLog()
    asset = None
    with log.stage("load", console) as note:
        if rig_path is None:
            from animacy.io.asset_gltf import read_asset

            asset = read_asset(character_path)
            rig = None if rerig else asset.rig
        else:
            rig = load_character(character_path, rig_path)
        human = load_human_motion(motion_path, clip=clip)
        note[0] = f"{len(asset.vertices) if rig is None else rig.num_vertices} vertices; {human.num_frames} frames at {human.fps:g} fps"
    if rig is None:
        rig = rig_stage(log, console, asset.vertices, asset.faces, character_path)
    mode = transfer_mode(map_path, transfer)
    pairs, key, chains = map_stage(log, console, rig, human.num_frames, map_path, keyframe, write_map_path, human=human,
                                   asset=asset)
    with log.stage("transfer", console) as note:
        motion = retarget(human, None, rig.skeleton, pairs, key, chains, transfer=mode)
        note[0] = f"{motion.num_frames} frames"
    output_stage(log, console, rig, motion, output, bvh, preview, forward=chains.forward, asset=asset,
                 replace_animations=replace_animations, names=names, chains=chains)
    return log


def record_camera(index: int, path, seconds: float = 10.0, fps: float = 30.0, console=None) -> Path:
    """Record ``seconds`` of webcam ``index`` to the video ``path`` (for ``--camera``)."""
    from animacy.capture.tracking import camera_frames
    from animacy.io.video import VideoWriter

    total = int(round(seconds * fps))
    bar, callback = _progress(console, f"recording camera {index}")
    with VideoWriter(path, fps) as out:
        if console is not None:
            bar.start()
        try:
            for n, (_, rgb) in enumerate(camera_frames(index, total)):
                out.write(rgb)
                callback(n + 1, total)
        finally:
            if console is not None:
                bar.stop()
    return Path(path)


def capture_stage(log: StageLog, console, video, height: float = 1.70, lifter: str = "learned"):
    """The "track" and "lift" stages of ``animate``: the performer's 2D track of the video
    ``video`` (a rich progress bar on ``console``), then lifted to 3D for a performer
    ``height`` metres tall with the ``lifter``'s 3D prior (:attr:`~animacy.capture.lift.LiftParams.lifter`).
    Returns ``(track, human)``: the PoseTrack with its lifting
    extras and the human Motion. A video without a person is an InputError naming it."""
    from animacy.capture.lift import lift_track
    from animacy.capture.tracking import track_video

    bar, callback = _progress(console, "track 2D")
    with log.stage("track", None) as note:
        if console is not None:
            with bar:
                track = track_video(video, progress=callback)
        else:
            track = track_video(video)
        note[0] = f"{int(track.detected.sum())}/{track.num_frames} frames with a person"
    if not track.detected.any():
        raise InputError(video, "no person was found in the video")
    with log.stage("lift", console) as note:
        track, human = lift_track(track, height, lifter=lifter)
        note[0] = f"{human.num_frames} frames, 3D"
    return track, human


def rig_stage(log: StageLog, console, vertices: np.ndarray, faces: np.ndarray, mesh=None) -> Rig:
    """The "skeleton" and "skin" stages of ``animate``: a skeleton extracted from the mesh
    ``vertices (V, 3)``, ``faces (F, 3)`` and its bone-heat skin weights. ``mesh`` is the
    mesh's file, named in a mesh error (None for a mesh made in memory)."""
    from animacy.rigging.skeleton_extraction import extract_skeleton
    from animacy.rigging.skinning import bone_heat_weights

    with log.stage("skeleton", console) as note:
        try:
            skeleton = extract_skeleton(vertices, faces)
        except InputError as err:
            if err.source != "mesh" or mesh is None:
                raise
            raise InputError(mesh, err.problem) from None  # name the user's file
        note[0] = f"{skeleton.num_joints} joints"
    with log.stage("skin", console) as note:
        weights = bone_heat_weights(vertices, faces, skeleton)
        rig = Rig(vertices, faces, skeleton, weights)
        note[0] = f"{rig.num_vertices} vertices, ≤4 influences"
    return rig


def character_rig(log: StageLog, console, asset, vertices: np.ndarray, faces: np.ndarray, mesh=None,
                  rerig: bool = False) -> Rig:
    """The character's rig: the :class:`~animacy.asset.CharacterAsset` ``asset``'s own
    skeleton and weights when it has a skin (and not ``rerig``), else :func:`rig_stage` on
    ``vertices``, ``faces`` (``asset`` None: a mesh made in memory)."""
    if asset is not None and asset.rig is not None and not rerig:
        return asset.rig  # the character's own skeleton and weights
    return rig_stage(log, console, vertices, faces, mesh)


def transfer_mode(map_path=None, transfer: str | None = None) -> str | None:
    """The transfer mode: ``transfer`` (``--transfer``), else the map file's, else None
    (the body type's, :func:`~animacy.retarget.transfer.default_transfer`)."""
    from animacy.retarget.mapping import read_map_file
    from animacy.retarget.transfer import TRANSFERS

    if transfer is None and map_path is not None:
        transfer = read_map_file(map_path).transfer
    if transfer is not None and transfer not in TRANSFERS:
        raise InputError("--transfer", f"unknown transfer {transfer!r} (expected one of {', '.join(TRANSFERS)})")
    return transfer


def transfer_stage(log: StageLog, console, track, human: Motion, rig: Rig, pairs, key: int, chains,
                   transfer: str | None = None) -> Motion:
    """The "transfer" stage of ``animate``: the human motion on the character (``transfer``
    mode, default the body type's), feet planted where the track's foot contacts say so, and
    facing the viewer whenever the performer faces the camera; the note gives the
    planted-foot skate."""
    from animacy.capture.ground import FACING_CAMERA
    from animacy.retarget.transfer import retarget

    with log.stage("transfer", console) as note:
        contacts = track.meta.get("foot_contacts")
        contacts = None if contacts is None else np.asarray(contacts, bool)
        motion = retarget(human, None, rig.skeleton, pairs, key, chains, foot_contacts=contacts, transfer=transfer,
                          reference_heading=FACING_CAMERA)
        feet, columns = mapped_feet(pairs, rig.skeleton)
        note[0] = f"{motion.num_frames} frames at {motion.fps:g} fps"
        if feet and contacts is not None:
            skate = foot_skate(motion, feet, contacts[:, columns])
            note[0] += f", planted-foot skate {skate / np.ptp(rig.skeleton.rest_positions[:, 1]):.3f} heights/s"
    return motion


def output_stage(log: StageLog, console, rig: Rig, motion: Motion, output, bvh=None, preview=None, video=None,
                 track=None, forward=(0, 0, 1.0), asset=None, replace_animations: bool = False,
                 names: str | None = None, chains=None) -> None:
    """The "write" and (with a ``preview`` path) "preview" stages of ``animate`` and
    ``retarget``: the glTF (and BVH; the user's character ``asset`` with the clip added,
    under the bone names ``names``, see :func:`write_outputs`), and the preview video:
    ``video`` with ``track`` beside the character, or the character alone without a video."""
    with log.stage("write", console) as note:
        write_outputs(rig, motion, output, bvh, asset, replace_animations, names, chains)
        note[0] = ", ".join(str(p) for p in (output, bvh) if p is not None)
    if preview is not None:
        from animacy.io.asset_gltf import preview_surface

        # The user's character as its materials colour and texture it, where its vertices
        # are the rig's (an existing skin over part of the scene has fewer: clay then).
        own_rows = asset is not None and len(asset.vertices) == rig.num_vertices
        colors, texturing = preview_surface(asset) if own_rows else (CLAY, None)
        bar, callback = _progress(console, "preview")
        with log.stage("preview", None) as note:
            if console is not None:
                with bar:
                    n = write_preview(preview, rig, motion, video, track, forward=forward, progress=callback,
                                      colors=colors, texturing=texturing)
            else:
                n = write_preview(preview, rig, motion, video, track, forward=forward, colors=colors,
                                  texturing=texturing)
            note[0] = f"{preview} ({n} frames)"


def pair_stage(log: StageLog, console, video, track, human: Motion, rig: Rig, output, asset=None, map_path=None,
               keyframe: int | None = None, write_map_path=None, bvh=None, preview=None, transfer: str | None = None,
               replace_animations: bool = False, names: str | None = None):
    """What ``animate`` does for one clip and one character once both are ready: the map,
    the transfer and the outputs (parameters as :func:`animate`'s). Returns ``(pairs,
    keyframe, chains, motion)``."""
    mode = transfer_mode(map_path, transfer)
    pairs, key, chains = map_stage(log, console, rig, human.num_frames, map_path, keyframe, write_map_path, human=human,
                                   asset=asset)
    motion = transfer_stage(log, console, track, human, rig, pairs, key, chains, mode)
    output_stage(log, console, rig, motion, output, bvh, preview, video, track, chains.forward, asset, replace_animations,
                 names, chains)
    return pairs, key, chains, motion


def animate(video, mesh, output, map_path=None, bvh=None, preview=None, keyframe: int | None = None,
            write_map_path=None, height: float = 1.70, console=None, mesh_arrays=None, rerig: bool = False,
            replace_animations: bool = False, transfer: str | None = None,
            lifter: str = "learned", names: str | None = None) -> tuple[StageLog, dict]:
    """``animacy animate``: video + character → animated glTF (and BVH, preview).

    Parameters
    ----------
    video : path of the performer video
    mesh : path of the character mesh (ignored when ``mesh_arrays`` is given)
    output : path of the ``.glb`` to write
    map_path : MAP.json, optional (proposed automatically otherwise)
    bvh, preview : optional output paths
    keyframe : int, optional
        Overrides the map's key frame; without either, the lifted motion's frame closest
        to the character's rest pose (:func:`~animacy.retarget.transfer.rest_keyframe`).
    write_map_path : path to write the (proposed) map to, optional
    height : float, default 1.70
        Performer height in metres (lifting).
    mesh_arrays : (vertices, faces), optional
        The mesh already in memory (the demo).
    rerig : bool, default False
        Extract a new skeleton even when the character file has a skin (which it keeps
        otherwise, skeleton and weights).
    replace_animations : bool, default False
        Drop the clips the character file had (the new clip is added beside them otherwise).
    transfer : {"direction", "keyframe"}, optional
        The transfer mode (:func:`transfer_mode`).
    lifter : {"mediapipe", "learned"}, default "learned"
        The 3D prior of the lifting (:attr:`~animacy.capture.lift.LiftParams.lifter`).
    names : {"mixamo", "unreal", "unity", "vrm"}, optional
        Write the character's skeleton under that tool's bone names (:func:`named_outputs`).

    Returns
    -------
    (StageLog, dict) : timings, and the intermediate results (track, motion, rig, ...).

    The stages are :func:`capture_stage`, :func:`character_rig` and :func:`pair_stage`,
    which ``animacy batch`` (:mod:`animacy.batch`) runs apart so that a clip or a
    character is processed once for all its pairs.
    """
    from animacy.io.bone_names import ExportOptions

    ExportOptions.parse(names, None)  # an unknown --names before any work
    log = StageLog()
    results: dict = {}
    asset = None
    if mesh_arrays is None:
        from animacy.io.asset_gltf import read_asset

        with log.stage("load", console) as note:  # an FBX takes seconds (Blender converts it)
            asset = read_asset(mesh)
            own = "its skin" if asset.document.gltf.skins else "its humanoid nodes (VRM, meshes as rigid parts)"
            skin = f"; {own}: {asset.rig.skeleton.num_joints} bones" if asset.rig is not None else ""
            note[0] = f"{len(asset.vertices)} vertices{skin}"
        vertices, faces = asset.vertices, asset.faces
    else:
        vertices, faces = mesh_arrays
    track, human = capture_stage(log, console, video, height, lifter)
    rig = character_rig(log, console, asset, vertices, faces, mesh if mesh_arrays is None else None, rerig)
    pairs, key, chains, motion = pair_stage(log, console, video, track, human, rig, output, asset, map_path, keyframe,
                                            write_map_path, bvh, preview, transfer, replace_animations, names)
    results.update(track=track, human=human, rig=rig, pairs=pairs, chains=chains, motion=motion, keyframe=key, asset=asset)
    return log, results


def demo_video(path, seconds: float = 4.0, fps: float = 30.0, size: tuple[int, int] = (640, 480), seed: int = 0):
    """Render the built-in performer to the video ``path``: a procedural walk on a circle
    (:func:`animacy.synth.motions.generate_motion`) rendered by
    :func:`animacy.synth.clip.render_clip` from a fixed three-quarter camera that frames
    the whole walk. Returns the human Motion it shows."""
    import shutil
    import tempfile

    from animacy.io.atomic import atomic_output
    from animacy.synth.clip import render_clip
    from animacy.synth.motions import generate_motion
    from animacy.synth.scene import CameraSpec

    motion = generate_motion("walk", seconds, fps, seed, turn_rate=0.6)  # a circle of ~2 m radius
    with tempfile.TemporaryDirectory(dir=Path(path).parent) as folder:
        render_clip(motion, folder, seed=seed, camera=CameraSpec(azimuth=30.0, elevation=10.0, fov=45.0),
                    size=size, fps=fps, msaa=2)
        with atomic_output(path) as tmp:
            shutil.move(Path(folder) / "video.mp4", tmp)
    return motion


def demo(output_dir, console=None, seconds: float = 4.0) -> tuple[StageLog, dict]:
    """``animacy demo``: performer video and creature made in code, then :func:`animate`."""
    from animacy.io.mesh import save_mesh
    from animacy.retarget.creature import make_creature

    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = StageLog()
    with log.stage("make video", console) as note:
        video = out / "performer.mp4"
        demo_video(video, seconds)
        note[0] = str(video)
    with log.stage("make creature", console) as note:
        vertices, faces = make_creature()
        save_mesh(out / "creature.obj", vertices, faces)
        note[0] = f"{len(faces)} triangles → {out / 'creature.obj'}"
    stages, results = animate(video, out / "creature.obj", out / "creature.glb", bvh=out / "creature.bvh",
                              preview=out / "preview.mp4", write_map_path=out / "map.json", console=console,
                              mesh_arrays=(vertices, faces))
    log.rows.extend(stages.rows)
    return log, results
