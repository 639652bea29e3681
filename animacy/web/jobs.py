"""Jobs of the web app: one folder, one state and one lock per job, run in a thread pool.

Every call into the pipeline goes through the small adapters at the bottom of this
module (``_track``, ``_lift``, ``_bone_heat``, ...), so a change of a stage's signature is
fixed in one place. The stages are imported inside the functions that use them so the
server starts without loading MediaPipe, CHOLMOD or the renderer.
"""
from __future__ import annotations

import contextlib
import logging
import os
import queue
import secrets
import shutil
import tempfile
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from animacy.capture.ground import FACING_CAMERA
from animacy.errors import AnimacyError, InputError

log = logging.getLogger("animacy.web")

#: Longest side of the video frames kept for the browser (JPEG).
FRAME_SIZE = 480


@dataclass
class Job:
    """One browser session's work: inputs, intermediate results and task states.

    ``tasks`` maps a task name (``video``, ``character``, ``skin``, ``transfer``) to
    ``{"state": "running"|"done"|"failed", "done": int, "total": int,
    "message": str}``; ``version`` increases on every change (server-sent events).
    """

    id: str
    folder: Path
    created: float = field(default_factory=time.monotonic)
    touched: float = field(default_factory=time.monotonic)
    lock: threading.RLock = field(default_factory=threading.RLock)
    version: int = 0
    tasks: dict = field(default_factory=dict)
    video_path: Path | None = None
    mesh_path: Path | None = None
    example: str | None = None   # built-in character
    example_video: str | None = None
    # results
    track: object = None          # PoseTrack with joints3d
    human: object = None          # Motion on the schema skeleton
    frame_count: int = 0
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    skeleton: object = None       # Skeleton (possibly edited)
    rig: object = None            # Rig for the skinned skeleton (None while stale)
    asset: object = None          # CharacterAsset of an uploaded file (written back with the skin and clip)
    chains: object = None
    pairs: list = field(default_factory=list)
    proposed: list = field(default_factory=list)
    keyframe: int = 0             # the frame closest to the character's rest pose, unless the user set one
    keyframe_chosen: bool = False  # the user changed it (PUT map)
    transfer: str | None = None   # "direction" or "keyframe"; None: the body type's default
    lifter: str = "learned"       # the 3D prior of the lifting and of live mode (LiftParams.lifter)
    motion: object = None         # character Motion

    def set_task(self, name: str, **values) -> None:
        if "message" in values:  # the browser sees file names, never the server's folders
            values["message"] = str(values["message"]).replace(f"{self.folder}{os.sep}", "")
        with self.lock:
            task = self.tasks.setdefault(name, {"state": "running", "done": 0, "total": 0, "message": ""})
            task.update(values)
            self.version += 1

    def task_state(self, name: str) -> str | None:
        with self.lock:
            return self.tasks.get(name, {}).get("state")

    def summary(self) -> dict:
        """JSON-ready status."""
        with self.lock:
            return {
                "id": self.id,
                "version": self.version,
                "tasks": {k: dict(v) for k, v in self.tasks.items()},
                "has_video": self.video_path is not None,
                "has_mesh": self.mesh_path is not None or self.example is not None,
                "frames": self.frame_count,
                "rig_ready": self.rig is not None,
                "skeleton_ready": self.skeleton is not None,
                "motion_ready": self.motion is not None,
                "keyframe": self.keyframe,
                "transfer": self.transfer,
                "lifter": self.lifter,
                "fps": float(self.track.fps) if self.track is not None else None,
            }


class JobLimitReached(AnimacyError):
    """Too many jobs are alive at once."""


class JobStore:
    """Jobs by id, each in its own temporary folder, removed ``ttl`` seconds after last use.

    Parameters
    ----------
    root : path, optional
        Parent of the job folders (default: the system temporary folder).
    ttl : float, default 3600
        Seconds of inactivity after which a job and its folder are removed.
    workers : int, default 2
        Threads running pipeline tasks.
    max_jobs : int, default 64
        Most jobs alive at once; :meth:`create` raises JobLimitReached beyond it.
    """

    def __init__(self, root: Path | None = None, ttl: float = 3600.0, workers: int = 2, max_jobs: int = 64):
        self.root = Path(tempfile.mkdtemp(prefix="animacy-web-", dir=root))
        self.ttl = ttl
        self.max_jobs = max_jobs
        self.closed = False
        self.jobs: dict[str, Job] = {}
        self.lock = threading.Lock()
        self.pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="animacy-job")

    def create(self) -> Job:
        self.sweep()
        with self.lock:
            if len(self.jobs) >= self.max_jobs:
                raise JobLimitReached(f"the server already holds {self.max_jobs} jobs; try again when idle ones expire")
            job_id = secrets.token_urlsafe(16)
            job = Job(job_id, Path(tempfile.mkdtemp(prefix="job-", dir=self.root)))
            self.jobs[job_id] = job
        return job

    def get(self, job_id: str) -> Job:
        """The job, KeyError when unknown or expired."""
        with self.lock:
            job = self.jobs[job_id]
        job.touched = time.monotonic()
        return job

    def sweep(self, now: float | None = None) -> list[str]:
        """Remove jobs idle for longer than ``ttl``; returns their ids."""
        now = time.monotonic() if now is None else now
        with self.lock:
            old = [j for j in self.jobs.values() if now - j.touched > self.ttl and not self._busy(j)]
            for job in old:
                del self.jobs[job.id]
        for job in old:
            shutil.rmtree(job.folder, ignore_errors=True)
        return [j.id for j in old]

    @staticmethod
    def _busy(job: Job) -> bool:
        return any(t.get("state") == "running" for t in job.tasks.values())

    def submit(self, job: Job, name: str, work, *args) -> None:
        """Run ``work(job, *args)`` in the pool as task ``name`` with its state recorded."""
        job.set_task(name, state="running", done=0, total=0, message="queued")

        def run() -> None:
            try:
                work(job, *args)
            except AnimacyError as err:
                job.set_task(name, state="failed", message=str(err))
            except Exception as err:  # a bug: keep the server up, tell the page, log the traceback
                if self.closed:  # the server is shutting down and removed the job folders under it
                    log.debug("task %s of job %s stopped by shutdown: %s", name, job.id, err)
                    return
                log.exception("task %s of job %s failed", name, job.id)
                job.set_task(name, state="failed", message=f"internal error: {type(err).__name__}: {err}")

        self.pool.submit(run)

    def close(self) -> None:
        """Stop taking tasks and remove every job folder (running tasks end quietly)."""
        self.closed = True
        self.pool.shutdown(wait=False, cancel_futures=True)
        shutil.rmtree(self.root, ignore_errors=True)


# --------------------------------------------------------------------------- tasks
def analyse_video(job: Job) -> None:
    """Track and lift the job's video; keep downscaled JPEG frames for the page."""
    def progress(done: int, total: int) -> None:
        job.set_task("video", done=done, total=total, message="tracking")

    with job.lock:  # a new video: the previous track and animation go
        job.track = job.human = job.motion = None
        job.frame_count = 0

    track = _track(job.video_path, progress)
    if not track.detected.any():
        raise InputError("video", "no person was found in the video")
    job.set_task("video", message="lifting to 3D")
    track, human = _lift(track, job.lifter)
    job.set_task("video", message="extracting frames")
    count = _write_frames(job.video_path, job.folder / "frames")
    with job.lock:
        job.track, job.human, job.frame_count = track, human, min(count, track.num_frames)
        job.keyframe = min(job.keyframe, human.num_frames - 1)  # the transfer picks it unless chosen
    job.set_task("video", state="done", message=f"{int(track.detected.sum())}/{track.num_frames} frames with a person")
    _transfer_if_ready(job)


def analyse_character(job: Job) -> None:
    """Load (or make) the mesh, extract its skeleton, skin it and propose a map."""
    job.set_task("character", message="loading mesh")
    with job.lock:  # a new character: nothing of the previous one carries over
        job.skeleton = job.rig = job.chains = job.motion = None
        job.pairs, job.proposed = [], []
    asset = None
    if job.example is not None:
        vertices, faces = _example_mesh(job.example)
    else:
        asset = _read_asset(job.mesh_path)
        vertices, faces = asset.vertices, asset.faces
    with job.lock:
        job.asset = asset
    if asset is not None and asset.rig is not None:  # the character's own skeleton and weights
        skeleton = asset.rig.skeleton
        with job.lock:
            job.vertices, job.faces, job.skeleton = vertices, faces, skeleton
        _use_rig(job, asset.rig, "character")
    else:
        job.set_task("character", message="extracting skeleton")
        skeleton = _extract_skeleton(vertices, faces)
        with job.lock:
            job.vertices, job.faces, job.skeleton = vertices, faces, skeleton
        _skin(job, "character")
    job.set_task("character", state="done", message=f"{skeleton.num_joints} joints, {len(vertices)} vertices")
    _transfer_if_ready(job)


def reskin(job: Job) -> None:
    """Skin the mesh to the (edited) skeleton again."""
    _skin(job, "skin")
    job.set_task("skin", state="done", message="skin weights updated")
    _transfer_if_ready(job)


def _skin(job: Job, task: str) -> None:
    from animacy.rig import Rig

    job.set_task(task, message="computing skin weights")
    with job.lock:
        vertices, faces, skeleton = job.vertices, job.faces, job.skeleton
    weights = _bone_heat(vertices, faces, skeleton)
    _use_rig(job, Rig(vertices, faces, skeleton, weights), task)


def _use_rig(job: Job, rig, task: str) -> None:
    """Propose correspondences for ``rig`` (on the job's current skeleton) and make it the job's."""
    skeleton = rig.skeleton
    job.set_task(task, message="proposing correspondences")
    pairs, chains = _propose(rig, job.asset)
    _write_glb(job.folder / "character.glb", rig, None, job.asset)
    with job.lock:
        if job.skeleton is not skeleton:  # edited meanwhile: this result is stale
            return
        job.rig, job.chains, job.proposed = rig, chains, pairs
        kept = [p for p in job.pairs if p[1] in skeleton.names and skeleton.names.index(p[1]) != skeleton.root]
        job.pairs = kept or list(pairs)
        job.version += 1


def set_skeleton(job: Job, skeleton) -> None:
    """Replace the character skeleton (edited in the page); skin weights become stale."""
    with job.lock:
        job.skeleton = skeleton
        job.rig = None
        job.motion = None
        job.pairs = [p for p in job.pairs if p[1] in skeleton.names and skeleton.names.index(p[1]) != skeleton.root]
        job.version += 1


def set_map(job: Job, pairs, keyframe: int, transfer: str | None = None) -> None:
    """Validate and store the correspondences, key frame and transfer mode (None keeps it)."""
    from animacy.retarget.mapping import validate_pairs
    from animacy.retarget.transfer import TRANSFERS
    if transfer is not None and transfer not in TRANSFERS:
        raise InputError("transfer", f"must be one of {', '.join(TRANSFERS)}")
    with job.lock:
        if job.skeleton is None:
            raise InputError("map", "the character has no skeleton yet")
        checked = validate_pairs(pairs, job.skeleton, "map")
        if job.human is not None and not 0 <= keyframe < job.human.num_frames:
            raise InputError("keyframe", f"{keyframe} is outside the video's {job.human.num_frames} frames")
        if keyframe < 0:
            raise InputError("keyframe", "must not be negative")
        job.keyframe_chosen = job.keyframe_chosen or int(keyframe) != job.keyframe
        job.pairs, job.keyframe = checked, int(keyframe)
        job.transfer = job.transfer if transfer is None else transfer
        job.motion = None
        job.version += 1


def transfer(job: Job) -> None:
    """Retarget the human motion to the character and write the animated glb."""
    from animacy.pipeline import transfer_mode
    from animacy.retarget.transfer import human_inputs, rest_keyframe

    with job.lock:
        human, rig, pairs, key, chains = job.human, job.rig, list(job.pairs), job.keyframe, job.chains
        chosen, mode = job.keyframe_chosen, transfer_mode(None, job.transfer)
    if human is None or rig is None:
        raise InputError("transfer", "needs the tracked video and the skinned character first")
    job.set_task("transfer", message="transferring motion")
    if not chosen:  # as ``animacy animate``: the frame closest to the character's rest pose
        key = rest_keyframe(human_inputs(human)[0], rig.skeleton, pairs, chains)
        with job.lock:
            if not job.keyframe_chosen:
                job.keyframe = key
    motion = _retarget(human, rig.skeleton, pairs, key, chains, mode)
    job.set_task("transfer", message="writing glb")
    _write_glb(job.folder / "animated.glb", rig, motion, job.asset)
    with job.lock:
        if job.rig is rig and job.pairs == pairs and job.keyframe == key:
            job.motion = motion
    job.set_task("transfer", state="done", message=f"{motion.num_frames} frames at {motion.fps:g} fps")


def _transfer_if_ready(job: Job) -> None:
    with job.lock:
        ready = job.human is not None and job.rig is not None and job.pairs
    if ready:
        try:
            transfer(job)
        except AnimacyError as err:
            job.set_task("transfer", state="failed", message=str(err))


def export(job: Job, fmt: str) -> Path:
    """Write the character animation as ``glb``, ``bvh`` or ``fbx``; returns the file."""
    with job.lock:
        motion = job.motion
    if motion is None:
        raise InputError("export", "no animation yet: run the transfer first")
    if fmt == "glb":
        return job.folder / "animated.glb"
    if fmt == "bvh":
        from animacy.io.bvh import write_bvh

        path = job.folder / "animated.bvh"
        write_bvh(motion, path)
        return path
    if fmt == "fbx":  # the animated GLB is the user's character with the skin and clip: textures kept
        from animacy.io.fbx import glb_to_fbx

        path = job.folder / "animated.fbx"
        glb_to_fbx(job.folder / "animated.glb", path, fps=motion.fps)
        return path
    raise InputError("format", f"unknown export format {fmt!r}; use glb, bvh or fbx")


def fbx_available() -> bool:
    """FBX export needs Blender (see :mod:`animacy.io.fbx`)."""
    from animacy.io.fbx import fbx_available as blender_fbx_available

    return blender_fbx_available()


# --------------------------------------------------------------------------- live
class LiveSession:
    """Streaming tracker and motion transfer for one live (webcam) connection.

    Two threads: the tracker (:func:`animacy.capture.tracking.track_frames` with no
    look-ahead, so each frame's pose comes out as soon as it is in) and the transfer,
    which poses the character for every pose waiting with one
    :meth:`animacy.retarget.transfer.Retargeter.pose` call. A frame that arrives while the
    tracker is still busy replaces the waiting one, so the delay never builds up; the page
    is told which frames were dropped.

    The character's rest pose is matched to the performer's pose in the first frame with
    a person (or the next one after :meth:`reset_key`); the transfer is planned once for
    that key pose. Foot locking needs the whole clip, so live poses are not foot-locked.
    With :meth:`set_vmc` the tracker also streams every tracked frame's human pose over
    the VMC protocol (:class:`animacy.stream.live.VmcStreamer`, loopback receivers only).

    Parameters
    ----------
    rig : Rig
    pairs : list of (human joint, character joint)
    chains : CharacterChains
    send : callable(dict)
        Called from the worker threads with each message for the page:
        ``{"type": "pose", "id", "detected", "rotations" (J, 4) local xyzw, "root" (3,),
        "keypoints" (19, 2) px, "server_ms"}``, ``{"type": "dropped", "id"}``,
        ``{"type": "vmc", "address": None, "error"}`` (the VMC receiver went away) or
        ``{"type": "error", "message"}``.
    fps : float, default 30
    lifter : {"mediapipe", "learned"}, default "learned"
        Each frame's 3D pose: MediaPipe's world landmarks or the causal learned lifter
        (:class:`~animacy.capture.learned_lifter.LiveLifter`).
    """

    #: MediaPipe world landmarks (x right, y down, z away from the camera) to y up, z
    #: towards the camera (the lifted motion's convention: a person facing the camera faces +z).
    FLIP = np.array([1.0, -1.0, -1.0])

    def __init__(self, rig, pairs, chains, send, fps: float = 30.0, lifter: str = "learned"):
        from animacy.capture.learned_lifter import LiveLifter
        from animacy.capture.tracking import track_frames
        from animacy.retarget.transfer import Retargeter

        self._track_frames, self._retargeter = track_frames, Retargeter
        self.rig, self.pairs, self.chains, self.send, self.fps = rig, pairs, chains, send, fps
        self._prior = LiveLifter() if lifter == "learned" else None  # replaces detector3d when set
        self._frames: queue.Queue = queue.Queue(maxsize=1)
        self._poses: queue.Queue = queue.Queue()
        self._order: deque = deque()
        self._plan = None  # Retargeter for the current key pose; None until a person is seen
        self._vmc = None  # VmcStreamer while the page streams to a VMC receiver
        self._vmc_lock = threading.Lock()  # a sender is never closed while the tracker sends on it
        self._start = time.monotonic()
        self._closed = False
        self._threads = [threading.Thread(target=self._run_tracker, daemon=True, name="animacy-live-track"),
                         threading.Thread(target=self._run_transfer, daemon=True, name="animacy-live-transfer")]
        for thread in self._threads:
            thread.start()

    def push(self, frame_id: int, jpeg: bytes) -> None:
        """Queue a JPEG (or PNG) frame; a frame still waiting is dropped for it."""
        item = (frame_id, time.monotonic(), jpeg)
        while True:
            try:
                self._frames.put_nowait(item)
                return
            except queue.Full:
                try:
                    dropped = self._frames.get_nowait()
                    self.send({"type": "dropped", "id": dropped[0]})
                except queue.Empty:
                    pass

    def reset_key(self) -> None:
        """Match the rest pose to the next frame's pose."""
        self._plan = None

    def set_vmc(self, address: str | None) -> None:
        """Stream every tracked frame to the VMC receiver at ``address`` (``HOST:PORT``), or
        stop with None. The stream so far stops first; InputError for a bad, unreachable
        or non-loopback address (the server would otherwise send the performer's pose
        wherever a page asks)."""
        import ipaddress

        from animacy.io.vmc import VmcSender, parse_address
        from animacy.stream.live import VmcStreamer

        with self._vmc_lock:
            old, self._vmc = self._vmc, None
        if old is not None:
            old.sender.close()
        if address is None:
            return
        host, _ = parse_address(address, allow_remote=True)
        if not ipaddress.ip_address(host).is_loopback:
            raise InputError("VMC receiver", f"{address} is not a loopback address: the live page streams only "
                             "to a receiver on the server's machine")
        streamer = VmcStreamer(VmcSender(address), fps=self.fps)
        with self._vmc_lock:
            self._vmc = streamer

    def close(self) -> None:
        self._closed = True
        self.set_vmc(None)
        try:
            self._frames.put_nowait(None)
        except queue.Full:
            with contextlib.suppress(queue.Empty):
                self._frames.get_nowait()
            self._frames.put_nowait(None)

    def _decoded(self):
        import cv2

        while True:
            item = self._frames.get()
            if item is None or self._closed:
                return
            frame_id, arrived, data = item
            bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            if bgr is None:
                self.send({"type": "error", "message": f"frame {frame_id} is not an image"})
                continue
            self._order.append((frame_id, arrived))
            yield arrived - self._start, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def _run_tracker(self) -> None:
        try:
            for result in self._track_frames(self._decoded(), fps=self.fps, window=5, context=4, lookahead=0):
                result = result if self._prior is None else self._prior(result)
                frame_id, arrived = self._order.popleft()
                with self._vmc_lock:  # sent before the page's pose: the VMC pose waits for no transfer
                    if self._vmc is not None:
                        try:
                            self._vmc(result)
                        except AnimacyError as err:  # the receiver went away: stop streaming, keep tracking
                            self._vmc.sender.close()
                            self._vmc = None
                            self.send({"type": "vmc", "address": None, "error": err.problem})
                self._poses.put((frame_id, arrived, result))
        except Exception as err:  # report to the page, keep the server up
            log.exception("live tracker failed")
            self.send({"type": "error", "message": f"tracker failed: {type(err).__name__}: {err}"})
        finally:
            self._poses.put(None)

    def _run_transfer(self) -> None:
        skeleton = self.rig.skeleton
        while True:
            batch = [self._poses.get()]
            while not self._poses.empty():
                batch.append(self._poses.get_nowait())
            done = batch[-1] is None
            batch = [b for b in batch if b is not None]
            good = [b for b in batch if b[2].detected and np.all(np.isfinite(b[2].detector3d))]
            for frame_id, arrived, result in batch:
                if not any(frame_id == g[0] for g in good):
                    self.send({"type": "pose", "id": frame_id, "detected": False,
                               "server_ms": 1000 * (time.monotonic() - arrived)})
            if good:
                joints = np.stack([g[2].detector3d * self.FLIP for g in good])
                try:
                    plan = self._plan
                    if plan is None:
                        plan = self._plan = self._retargeter(skeleton, self.pairs, joints[0], self.chains,
                                                             reference_heading=FACING_CAMERA)
                    local, root = plan.pose(joints)
                except AnimacyError as err:
                    self.send({"type": "error", "message": str(err)})
                    local = None
                for k, (frame_id, arrived, result) in enumerate(good if local is not None else []):
                    self.send({"type": "pose", "id": frame_id, "detected": True,
                               "rotations": np.round(local[k], 5).tolist(),
                               "root": np.round(root[k], 5).tolist(),
                               "keypoints": np.round(result.keypoints2d[:, :2], 1).tolist(),
                               "server_ms": 1000 * (time.monotonic() - arrived)})
            if done:
                return


# --------------------------------------------------------------------------- examples
EXAMPLES = {
    "creature": "a four-legged creature with a tail, made in code (animacy.retarget.creature)",
}
VIDEO_EXAMPLES = {
    "walk": "a synthetic performer walking in a circle, 3 s (animacy.pipeline.demo_video)",
}


def make_example_video(job: Job, name: str) -> None:
    """Render a built-in performer clip into the job folder."""
    if name not in VIDEO_EXAMPLES:
        raise InputError("example", f"unknown video example {name!r}")
    from animacy.pipeline import demo_video
    path = job.folder / "video.mp4"
    job.set_task("video", message="rendering the example performer")
    demo_video(path, seconds=3.0)
    with job.lock:
        job.video_path = path
    analyse_video(job)


def _example_mesh(name: str):
    if name not in EXAMPLES:
        raise InputError("example", f"unknown character example {name!r}")
    from animacy.retarget.creature import make_creature
    return make_creature()


# --------------------------------------------------------------------------- adapters
def _track(path: Path, progress):
    from animacy.capture.tracking import track_video
    return track_video(path, progress=progress)


def _lift(track, lifter: str):
    from animacy.capture.lift import lift_track
    return lift_track(track, lifter=lifter)


def _write_frames(video: Path, folder: Path) -> int:
    """Downscaled JPEG frames ``folder/N.jpg`` (N from 0); returns the count."""
    import cv2

    from animacy.io.video import read_frames

    folder.mkdir(exist_ok=True)
    count = 0
    for count, (_, rgb) in enumerate(read_frames(video), start=1):
        h, w = rgb.shape[:2]
        scale = min(1.0, FRAME_SIZE / max(h, w))
        small = cv2.resize(rgb, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA) if scale < 1 else rgb
        ok, data = cv2.imencode(".jpg", cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 85])
        if ok:
            (folder / f"{count - 1}.jpg").write_bytes(data.tobytes())
    return count


def _read_asset(path: Path):
    from animacy.io.asset_gltf import read_asset
    return read_asset(path)


def _extract_skeleton(vertices, faces):
    from animacy.rigging.skeleton_extraction import extract_skeleton
    return extract_skeleton(vertices, faces)


def _bone_heat(vertices, faces, skeleton):
    from animacy.rigging.skinning import bone_heat_weights
    return bone_heat_weights(vertices, faces, skeleton)


def _propose(rig, asset=None):
    """``(pairs, chains)``: the automatic correspondence proposal (from the VRM humanoid map
    of the uploaded character ``asset`` when ``rig`` is its own)."""
    from animacy.pipeline import correspondence, own_humanoid
    pairs, _, chains = correspondence(rig, humanoid=own_humanoid(asset, rig))
    return list(pairs), chains


def _retarget(human, skeleton, pairs, keyframe, chains, transfer):
    """The tracked video's motion on the character, facing the viewer whenever the performer faces the camera."""
    from animacy.retarget.transfer import retarget
    return retarget(human, None, skeleton, pairs, keyframe, chains, transfer=transfer, reference_heading=FACING_CAMERA)


def _write_glb(path: Path, rig, motion, asset=None) -> None:
    """The rig (and motion) as GLB: the uploaded character ``asset`` with them added, else the rig alone."""
    animations = {"animate": motion} if motion is not None else None
    if asset is not None:
        from animacy.io.asset_gltf import write_asset_glb
        write_asset_glb(path, asset, rig, animations)
    else:
        from animacy.io.gltf import write_glb
        write_glb(path, rig, animations)
