"""The web app of ``animacy serve``: a FastAPI server for the single-page front end.

Endpoints (all JSON unless said otherwise; ``{id}`` is a job id from ``secrets``):

========================================  ===============================================
``POST /api/jobs``                        new job → ``{"id"}``
``PUT  /api/jobs/{id}/video``             raw body: the performer video (streamed, size-limited)
``PUT  /api/jobs/{id}/mesh``              raw body: the character mesh (obj ply stl off glb gltf)
``POST /api/jobs/{id}/example``           ``{"video": "walk"?, "mesh": "creature"?}`` built-in inputs
``POST /api/jobs/{id}/start``             track the video, rig the mesh (background tasks);
                                          optional ``{"lifter": "learned"|"mediapipe"}``
``GET  /api/jobs/{id}``                   status: tasks with progress, what is ready
``GET  /api/jobs/{id}/events``            server-sent events: the status on every change
``GET  /api/jobs/{id}/rig``               skeleton JSON (``animacy.io.skeleton_json``) and facing
``GET  /api/jobs/{id}/character.glb``     the skinned character in its rest pose
``PUT  /api/jobs/{id}/skeleton``          skeleton JSON edited in the page (weights become stale)
``POST /api/jobs/{id}/reskin``            skin weights for the edited skeleton (background)
``GET  /api/jobs/{id}/map``               pairs, the automatic proposal, key frame, human joints
``PUT  /api/jobs/{id}/map``               ``{"pairs": [[human, character], ...], "keyframe": N, "transfer": MODE}``; re-transfers
``GET  /api/jobs/{id}/track``             per-frame 2D keypoints and 3D human joints for the page
``GET  /api/jobs/{id}/frames/{n}.jpg``    video frame ``n`` (downscaled JPEG)
``GET  /api/jobs/{id}/animated.glb``      the animated character (preview)
``GET  /api/jobs/{id}/export/{fmt}``      download: ``glb``, ``bvh`` or ``fbx``
``WS   /api/live?job={id}``               webcam frames in (JPEG), joint rotations out;
                                          ``{"type": "vmc", "address": "HOST:PORT"|null}``
                                          streams the pose to a loopback VMC receiver
========================================  ===============================================

Uploads are streamed to the job folder with the size limit enforced as bytes arrive;
the file type is taken from the content, and the stored name is fixed by the server
(``video.mp4``, ``mesh.obj``, ...), never the browser's file name.
"""
from __future__ import annotations

import asyncio
import json
import logging
import math
import re
import secrets
import time
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse, StreamingResponse

from animacy.eval.blender import BlenderUnavailable
from animacy.errors import AnimacyError, InputError
from animacy.web import jobs as jobs_module
from animacy.web.jobs import Job, JobLimitReached, JobStore

log = logging.getLogger("animacy.web")

STATIC_DIR = Path(__file__).resolve().parent / "static"
_JOB_ID = re.compile(r"^[A-Za-z0-9_-]{16,64}$")


@dataclass
class Settings:
    """Server settings.

    Parameters
    ----------
    max_upload_bytes : int, default 500 MB
        Largest accepted upload; larger ones are cut off while streaming (HTTP 413).
    job_ttl : float, default 3600
        Seconds a job (and its temporary folder) lives after its last request.
    workers : int, default 2
        Threads for pipeline tasks (tracking, rigging, skinning, transfer).
    cors_origins : list of str, default none
        Origins allowed by CORS; empty keeps CORS off (same-origin only).
    jobs_root : path, optional
        Where job folders are made (default: the system temporary folder).
    static_dir : path, default the built front end inside the package
    max_jobs : int, default 64
        Most jobs alive at once; a new one beyond that is refused (HTTP 503) until idle
        jobs expire, so a client cannot fill the disk with job folders.
    """

    max_upload_bytes: int = 500 * 1024 * 1024
    job_ttl: float = 3600.0
    workers: int = 2
    cors_origins: tuple[str, ...] = ()
    jobs_root: Path | None = None
    static_dir: Path = STATIC_DIR
    max_jobs: int = 64


# --------------------------------------------------------------------------- content sniffing
def sniff_video(head: bytes) -> str | None:
    """File suffix of a video container recognised from its first bytes, else None."""
    if len(head) >= 12 and head[4:8] == b"ftyp":
        return ".mp4" if head[8:10] != b"qt" else ".mov"
    if head[:4] == b"RIFF" and head[8:12] == b"AVI ":
        return ".avi"
    if head[:4] == b"\x1a\x45\xdf\xa3":
        return ".webm" if b"webm" in head[:64] else ".mkv"
    if head.startswith(b"YUV4MPEG2"):
        return ".y4m"
    return None


def sniff_mesh(head: bytes, size: int) -> str | None:
    """File suffix of a mesh recognised from its first bytes (and total size), else None."""
    if head[:4] == b"glTF":
        return ".glb"
    if re.match(rb"ply\r?\n", head):
        return ".ply"
    if len(head) >= 84 and 84 + 50 * int.from_bytes(head[80:84], "little") == size:
        return ".stl"  # binary STL: 80-byte header, triangle count, 50 bytes a triangle
    if b"\0" in head:
        return None
    text = head.decode("latin-1")
    if re.match(r"\s*\{", text) and '"asset"' in text:
        return ".gltf"
    if re.match(r"\s*[CN]?OFF\b", text):
        return ".off"
    if re.match(r"\s*solid\b", text) and "facet" in text:
        return ".stl"
    if re.search(r"(?m)^\s*v\s+[-+.\d]", text):
        return ".obj"
    return None


# --------------------------------------------------------------------------- helpers
def _finite(array) -> list:
    """Nested lists with NaN/Inf as None (JSON has no NaN)."""
    a = np.asarray(array, dtype=float)
    return [None if not math.isfinite(v) else round(float(v), 5) for v in a.ravel()] if a.ndim == 1 else [_finite(x) for x in a]


def _error(err: Exception) -> HTTPException:
    if isinstance(err, BlenderUnavailable):  # a missing optional tool, not bad input
        return HTTPException(501, str(err))
    return HTTPException(400, str(err))


def create_app(settings: Settings | None = None) -> FastAPI:
    """The FastAPI app; ``settings`` defaults to :class:`Settings`."""
    settings = settings or Settings()
    store = JobStore(settings.jobs_root, settings.job_ttl, settings.workers, settings.max_jobs)

    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        async def sweeper() -> None:  # expired jobs go even when no new job is made
            while True:
                await asyncio.sleep(min(60.0, settings.job_ttl / 2))
                await asyncio.to_thread(store.sweep)

        task = asyncio.create_task(sweeper())
        try:
            yield
        finally:
            task.cancel()
            store.close()

    app = FastAPI(title="animacy", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan)
    app.state.settings = settings
    app.state.store = store
    if settings.cors_origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(CORSMiddleware, allow_origins=list(settings.cors_origins), allow_methods=["*"], allow_headers=["*"])

    def job_of(job_id: str) -> Job:
        if not _JOB_ID.match(job_id):
            raise HTTPException(404, "no such job")
        try:
            return store.get(job_id)
        except KeyError:
            raise HTTPException(404, "no such job (it may have expired)") from None

    # ----------------------------------------------------------------- jobs and uploads
    @app.post("/api/jobs")
    def new_job() -> dict:
        try:
            job = store.create()
        except JobLimitReached as err:
            raise HTTPException(503, str(err)) from None
        return {"id": job.id, "max_upload_bytes": settings.max_upload_bytes,
                "examples": {"video": jobs_module.VIDEO_EXAMPLES, "mesh": jobs_module.EXAMPLES},
                "fbx": jobs_module.fbx_available()}

    async def receive(request: Request, job: Job, kind: str) -> Path:
        """Stream the request body to the job folder; returns the stored path."""
        limit = settings.max_upload_bytes
        declared = request.headers.get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            raise HTTPException(413, f"the file is larger than the {limit} byte limit")
        if any(job.task_state(t) == "running" for t in ("video", "character", "skin")):
            raise HTTPException(409, "this job is busy; wait for it to finish, or open a new tab")
        partial = job.folder / f"upload-{secrets.token_hex(8)}.partial"
        size = 0
        head = b""
        try:
            with open(partial, "wb") as out:
                async for chunk in request.stream():
                    size += len(chunk)
                    if size > limit:
                        raise HTTPException(413, f"the file is larger than the {limit} byte limit")
                    if len(head) < 4096:
                        head += chunk[: 4096 - len(head)]
                    out.write(chunk)
            if size == 0:
                raise HTTPException(400, "the upload is empty")
            suffix = sniff_video(head) if kind == "video" else sniff_mesh(head, size)
            if suffix is None:
                what = "a video (mp4, mov, avi, mkv, webm, y4m)" if kind == "video" else "a mesh (obj, ply, stl, off, glb, gltf)"
                raise HTTPException(415, f"the content is not {what}")
            for old in job.folder.glob(f"{kind}.*"):
                old.unlink()
            target = job.folder / f"{kind}{suffix}"
            partial.replace(target)
            return target
        finally:
            partial.unlink(missing_ok=True)

    @app.put("/api/jobs/{job_id}/video")
    async def upload_video(job_id: str, request: Request) -> dict:
        job = job_of(job_id)
        path = await receive(request, job, "video")
        try:
            from animacy.io.video import probe

            info = await asyncio.to_thread(probe, path)
        except AnimacyError as err:
            path.unlink(missing_ok=True)
            raise HTTPException(415, f"the video cannot be read: {err}") from None
        if info.width <= 0 or info.height <= 0:
            path.unlink(missing_ok=True)
            raise HTTPException(415, "the video has no picture")
        with job.lock:
            job.video_path = path
            job.version += 1
        return {"stored": path.name, "width": info.width, "height": info.height, "fps": info.fps, "frames": info.frames}

    @app.put("/api/jobs/{job_id}/mesh")
    async def upload_mesh(job_id: str, request: Request) -> dict:
        job = job_of(job_id)
        path = await receive(request, job, "mesh")
        with job.lock:
            job.mesh_path, job.example = path, None
            job.version += 1
        return {"stored": path.name}

    @app.post("/api/jobs/{job_id}/example")
    async def use_example(job_id: str, request: Request) -> dict:
        job = job_of(job_id)
        body = await _json_body(request)
        video, mesh = body.get("video"), body.get("mesh")
        if video is not None and video not in jobs_module.VIDEO_EXAMPLES:
            raise HTTPException(400, f"unknown video example {video!r}")
        if mesh is not None and mesh not in jobs_module.EXAMPLES:
            raise HTTPException(400, f"unknown character example {mesh!r}")
        with job.lock:
            if mesh is not None:
                job.example, job.mesh_path = mesh, None
            if video is not None:
                job.example_video = video
            job.version += 1
        return {"video": video, "mesh": mesh}

    @app.post("/api/jobs/{job_id}/start")
    async def start(job_id: str, request: Request) -> dict:
        from animacy.capture.lift import LIFTERS

        job = job_of(job_id)
        lifter = (await _json_body(request)).get("lifter", job.lifter)
        if lifter not in LIFTERS:
            raise HTTPException(400, f"lifter: must be one of {', '.join(LIFTERS)}")
        example_video = job.example_video
        if job.video_path is None and example_video is None:
            raise HTTPException(400, "upload a video or pick the example first")
        if job.mesh_path is None and job.example is None:
            raise HTTPException(400, "upload a mesh or pick the example first")
        if any(job.task_state(t) == "running" for t in ("video", "character")):
            raise HTTPException(409, "this job is already running")
        with job.lock:  # the live mode's prior too
            job.lifter = lifter
        if job.video_path is None:
            store.submit(job, "video", jobs_module.make_example_video, example_video)
        else:
            store.submit(job, "video", jobs_module.analyse_video)
        store.submit(job, "character", jobs_module.analyse_character)
        return job.summary()

    @app.get("/api/jobs/{job_id}")
    def status(job_id: str) -> dict:
        return job_of(job_id).summary()

    @app.get("/api/jobs/{job_id}/events")
    async def events(job_id: str, request: Request) -> StreamingResponse:
        job = job_of(job_id)

        async def stream():
            seen = -1
            while not await request.is_disconnected():
                job.touched = time.monotonic()  # an open page keeps its job alive
                if job.version != seen:
                    seen = job.version
                    yield f"data: {json.dumps(job.summary())}\n\n"
                await asyncio.sleep(0.2)

        return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})

    # ----------------------------------------------------------------- rig
    @app.get("/api/jobs/{job_id}/rig")
    def rig(job_id: str) -> dict:
        from animacy.io.skeleton_json import skeleton_to_dict

        job = job_of(job_id)
        with job.lock:
            if job.skeleton is None:
                raise HTTPException(409, "the character is not rigged yet")
            chains = job.chains
            return {"skeleton": skeleton_to_dict(job.skeleton), "root": job.skeleton.names[job.skeleton.root],
                    "skinned": job.rig is not None,
                    "body": chains.body if chains is not None else None,
                    "forward": _finite(chains.forward) if chains is not None else None,
                    "chains": [{"kind": c.kind, "side": c.side, "joints": [job.skeleton.names[j] for j in c.joints]}
                               for c in chains.chains] if chains is not None else []}

    @app.get("/api/jobs/{job_id}/character.glb")
    def character_glb(job_id: str) -> FileResponse:
        path = job_of(job_id).folder / "character.glb"
        if not path.exists():
            raise HTTPException(409, "the character is not skinned yet")
        return FileResponse(path, media_type="model/gltf-binary", headers={"Cache-Control": "no-store"})

    @app.put("/api/jobs/{job_id}/skeleton")
    async def edit_skeleton(job_id: str, request: Request) -> dict:
        from animacy.io.skeleton_json import skeleton_from_dict

        job = job_of(job_id)
        body = await _json_body(request)
        if job.vertices is None:
            raise HTTPException(409, "the character is not loaded yet")
        try:
            skeleton = skeleton_from_dict(body, "skeleton")
        except InputError as err:
            raise HTTPException(400, str(err)) from None
        if skeleton.num_joints < 2:
            raise HTTPException(400, "skeleton: needs at least two joints")
        jobs_module.set_skeleton(job, skeleton)
        return job.summary()

    @app.post("/api/jobs/{job_id}/reskin")
    def reskin(job_id: str) -> dict:
        job = job_of(job_id)
        if job.skeleton is None:
            raise HTTPException(409, "the character is not rigged yet")
        if job.task_state("skin") == "running":
            raise HTTPException(409, "already re-skinning")
        store.submit(job, "skin", jobs_module.reskin)
        return job.summary()

    # ----------------------------------------------------------------- map and motion
    @app.get("/api/jobs/{job_id}/map")
    def get_map(job_id: str) -> dict:
        from animacy import human

        job = job_of(job_id)
        with job.lock:
            return {"pairs": [list(p) for p in job.pairs], "proposed": [list(p) for p in job.proposed],
                    "keyframe": job.keyframe, "transfer": job.transfer, "human_joints": list(human.JOINTS),
                    "human_parents": [int(p) for p in human.PARENTS]}

    @app.put("/api/jobs/{job_id}/map")
    async def put_map(job_id: str, request: Request) -> dict:
        job = job_of(job_id)
        body = await _json_body(request)
        pairs = body.get("pairs")
        keyframe = body.get("keyframe", job.keyframe)
        if not isinstance(keyframe, int) or isinstance(keyframe, bool):
            raise HTTPException(400, "keyframe: must be a whole number")
        try:
            jobs_module.set_map(job, pairs, keyframe, body.get("transfer"))
        except AnimacyError as err:
            raise _error(err) from None
        if job.rig is not None and job.human is not None:
            store.submit(job, "transfer", jobs_module.transfer)
        return job.summary()

    @app.get("/api/jobs/{job_id}/track")
    def track(job_id: str) -> dict:
        from animacy import human

        job = job_of(job_id)
        with job.lock:
            tr, motion = job.track, job.human
            if tr is None or motion is None:
                raise HTTPException(409, "the video is not tracked yet")
            return {"fps": float(tr.fps), "width": int(tr.width), "height": int(tr.height),
                    "frames": job.frame_count, "joints": list(human.JOINTS), "parents": [int(p) for p in human.PARENTS],
                    "keypoints2d": _finite(tr.keypoints2d), "positions3d": _finite(motion.world_positions())}

    @app.get("/api/jobs/{job_id}/frames/{index}.jpg")
    def frame(job_id: str, index: int) -> FileResponse:
        job = job_of(job_id)
        if not 0 <= index < max(job.frame_count, 1):
            raise HTTPException(404, "no such frame")
        path = job.folder / "frames" / f"{int(index)}.jpg"
        if not path.exists():
            raise HTTPException(404, "no such frame")
        return FileResponse(path, media_type="image/jpeg", headers={"Cache-Control": "private, max-age=3600"})

    @app.get("/api/jobs/{job_id}/animated.glb")
    def animated_glb(job_id: str) -> FileResponse:
        job = job_of(job_id)
        if job.motion is None:
            raise HTTPException(409, "no animation yet")
        return FileResponse(job.folder / "animated.glb", media_type="model/gltf-binary", headers={"Cache-Control": "no-store"})

    @app.get("/api/jobs/{job_id}/export/{fmt}")
    async def export(job_id: str, fmt: str) -> FileResponse:
        job = job_of(job_id)
        if fmt not in ("glb", "bvh", "fbx"):
            raise HTTPException(404, "unknown format; use glb, bvh or fbx")
        try:
            path = await asyncio.to_thread(jobs_module.export, job, fmt)
        except AnimacyError as err:
            raise _error(err) from None
        media = {"glb": "model/gltf-binary", "bvh": "text/plain", "fbx": "application/octet-stream"}[fmt]
        return FileResponse(path, media_type=media, filename=f"animacy_character.{fmt}")

    # ----------------------------------------------------------------- live
    @app.websocket("/api/live")
    async def live(websocket: WebSocket) -> None:
        await websocket.accept()
        job_id = websocket.query_params.get("job", "")
        try:
            job = job_of(job_id)
        except HTTPException as err:
            await websocket.send_json({"type": "error", "message": err.detail})
            await websocket.close()
            return
        if job.rig is None or not job.pairs:
            await websocket.send_json({"type": "error", "message": "rig a character first"})
            await websocket.close()
            return
        loop = asyncio.get_running_loop()
        outbox: asyncio.Queue = asyncio.Queue()

        def post(msg: dict) -> None:  # called from the session's threads
            try:
                loop.call_soon_threadsafe(outbox.put_nowait, msg)
            except RuntimeError:  # the connection's loop is gone
                pass

        session = jobs_module.LiveSession(job.rig, list(job.pairs), job.chains, post, lifter=job.lifter)

        async def sender() -> None:
            while True:
                await websocket.send_json(await outbox.get())

        send_task = asyncio.create_task(sender())
        await websocket.send_json({"type": "ready", "joints": job.rig.skeleton.names})
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                if message.get("bytes"):
                    data = message["bytes"]
                    if len(data) > 8 * 1024 * 1024:
                        await websocket.send_json({"type": "error", "message": "frame too large"})
                        continue
                    session.push(int.from_bytes(data[:4], "little"), data[4:])
                elif message.get("text"):
                    try:
                        command = json.loads(message["text"])
                    except json.JSONDecodeError:
                        continue
                    if isinstance(command, dict) and command.get("type") == "keypose":
                        session.reset_key()
                    elif isinstance(command, dict) and command.get("type") == "vmc":
                        address = command.get("address") or None
                        try:
                            if not isinstance(address, (str, type(None))):
                                raise InputError("VMC receiver", f"expected HOST:PORT, got {address!r}")
                            # in a thread: the sender waits for an unreachable port's answer
                            await asyncio.to_thread(session.set_vmc, address)
                            reply = {"type": "vmc", "address": address}
                        except InputError as err:
                            reply = {"type": "vmc", "address": None, "error": err.problem}
                        await websocket.send_json(reply)
        except WebSocketDisconnect:
            pass
        finally:
            session.close()
            send_task.cancel()

    # ----------------------------------------------------------------- the page
    if (settings.static_dir / "index.html").exists():
        from fastapi.staticfiles import StaticFiles

        app.mount("/", StaticFiles(directory=settings.static_dir, html=True), name="static")
    else:
        @app.get("/", response_class=HTMLResponse)
        def not_built() -> str:
            return ("<!doctype html><title>animacy</title><h1>animacy</h1><p>The front end is not built. "
                    "Run <code>cd animacy/web/frontend &amp;&amp; npm ci &amp;&amp; npm run build</code>.</p>")

    return app


async def _json_body(request: Request, limit: int = 4 * 1024 * 1024) -> dict:
    """The request's JSON object (at most ``limit`` bytes), HTTP 400 otherwise."""
    data = b""
    async for chunk in request.stream():
        data += chunk
        if len(data) > limit:
            raise HTTPException(413, "request body too large")
    try:
        body = json.loads(data or b"{}")
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise HTTPException(400, "the body is not valid JSON") from None
    if not isinstance(body, dict):
        raise HTTPException(400, "expected a JSON object")
    return body


__all__ = ["Settings", "create_app", "sniff_mesh", "sniff_video"]
