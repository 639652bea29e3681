"""Many clips × many characters on Ray: ``animacy batch``.

A batch is a list of :class:`Job` (a video, a character, optionally a map file, a key
frame and a transfer mode, and an output name), read from a manifest (:func:`read_manifest`) or made for
every pair of two folders (:func:`pair_jobs`). :func:`run_batch` runs it on Ray:

* each clip is tracked and lifted once (:func:`animacy.pipeline.capture_stage`) and each
  character read and, unless it has a skin already, rigged and skinned once
  (:func:`animacy.pipeline.character_rig`), as Ray tasks whose results stay in Ray's
  object store;
* every job then maps, transfers and writes its outputs (:func:`animacy.pipeline.pair_stage`)
  as a Ray task of its own, as soon as both of its inputs are ready.

These are the functions ``animacy animate`` chains, so a job's outputs are the ones
``animate`` writes for the same pair.

Every task declares one CPU and the memory it was measured to need, so Ray runs no more
of them at once than the machine holds. The outputs of job ``NAME`` are ``OUTDIR/NAME.glb``,
``.bvh``, ``.map.json``, the preview ``.mp4`` and its thumbnail ``.png``; ``OUTDIR/report.json``
and ``report.html`` list every job with its status, seconds per stage and outputs.

**Cache.** ``OUTDIR/.cache`` keeps each clip's track and motion and each character's rig
under the SHA-256 of the input file's bytes and the settings that shape them (pickles:
the cache is this program's own output, to be read back only by it), and each finished
job's record under its name with the key of everything it was made from. With
``resume=True`` a job whose key and outputs are unchanged is kept, and a clip or a
character is only recomputed when its file changed; when nothing changed Ray is not even
started. The keys include the animacy version, not its code: after changing the code in
place, run without ``resume``.

**Failures.** A bad input fails only the jobs that use it, each with the one-line reason
(``PATH: problem``) that ``animacy animate`` would print; a worker process that dies is
replaced and its task run again (Ray's task retries, :data:`MAX_RETRIES`); an interrupt
(Ctrl-C, SIGTERM) cancels what is still running, keeps what is finished (outputs are
written atomically, so none is half-written; a cancelled job may have some of its files,
and ``resume`` redoes it) and writes the report. Ray not starting, or no cluster at
``address``, is one error line.

**Cluster.** With ``address`` the same batch runs on an existing Ray cluster. Files are
passed by path, not uploaded: the inputs and ``OUTDIR`` must be reachable under the same
paths on every node (a shared file system), and animacy installed in each node's Python.
"""
from __future__ import annotations

import copy
import csv
import hashlib
import html
import json
import logging
import os
import pickle
import shutil
import signal
import socket
import tempfile
import threading
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

from animacy import __version__
from animacy.errors import AnimacyError, InputError

#: Suffixes :func:`pair_jobs` takes as videos and as character meshes.
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v")
CHARACTER_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Columns (CSV) or keys (JSON, YAML) of a manifest's jobs.
MANIFEST_FIELDS = ("video", "character", "map", "keyframe", "transfer", "name")

#: Memory each task declares to Ray, in bytes, so that Ray queues a task rather than start
#: one the machine cannot hold: a margin over the largest process bench/batch.py measured
#: (680 MB in a run tracking a 1280×720 clip, 600 MB in one only transferring and writing
#: previews), as a task's memory grows with the video's size and the mesh's.
CAPTURE_MEMORY = 1_200 * 2**20
RIG_MEMORY = 1_000 * 2**20
JOB_MEMORY = 1_000 * 2**20
#: How often Ray runs a task again whose worker process died (not for errors it raised).
MAX_RETRIES = 2
#: Width in pixels of a job's preview thumbnail.
THUMBNAIL_WIDTH = 320


@dataclass(frozen=True)
class Job:
    """One pair to animate: ``video`` onto ``character``, outputs named ``name``; the map
    file, key frame and transfer mode as ``animacy animate``'s ``--map``, ``--keyframe``,
    ``--transfer``."""

    name: str
    video: Path
    character: Path
    map_path: Path | None = None
    keyframe: int | None = None
    transfer: str | None = None


@dataclass
class StageResult:
    """What a clip's or a character's task tells the driver (its data stays in Ray's
    object store): seconds per stage, the one-line error if it failed, whether it was
    read from the cache, and the warnings it raised."""

    seconds: dict[str, float] = field(default_factory=dict)
    error: str | None = None
    cached: bool = False
    warnings: list[str] = field(default_factory=list)


@dataclass
class JobRecord:
    """One row of the report. ``status`` is ``done``, ``cached`` (kept from an earlier
    run), ``failed``, ``cancelled`` or ``pending``; ``seconds`` holds every stage that made
    the job, the clip's and the character's included (shared with the other jobs that use
    them); ``outputs`` are file names in the output folder; ``attempts`` counts the task's
    starts (more than 1 after a worker died)."""

    name: str
    video: str
    character: str
    status: str = "pending"
    error: str | None = None
    attempts: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    outputs: list[str] = field(default_factory=list)
    thumbnail: str | None = None
    warnings: list[str] = field(default_factory=list)


@dataclass
class BatchReport:
    """A finished (or interrupted) batch: its jobs, wall seconds, where it ran, and the
    clips and characters it processed (``{path: StageResult}``)."""

    jobs: list[JobRecord]
    seconds: float
    cluster: str
    clips: dict[str, StageResult] = field(default_factory=dict)
    characters: dict[str, StageResult] = field(default_factory=dict)
    interrupted: bool = False

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.jobs)


# --------------------------------------------------------------------------- jobs
def read_manifest(path: str | os.PathLike) -> list[Job]:
    """The jobs of a manifest: a ``.csv`` with a header row, or a ``.json``/``.yaml``
    list of objects (or ``{"jobs": [...]}``), with the fields of :data:`MANIFEST_FIELDS`;
    ``video`` and ``character`` are required, relative paths are relative to the
    manifest's folder, and ``name`` defaults to ``VIDEOSTEM-CHARACTERSTEM``."""
    path = Path(path)
    suffix = path.suffix.lower()
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(path, f"cannot read: {err}") from None
    if suffix == ".csv":
        rows = list(csv.DictReader(text.splitlines()))
    elif suffix in (".json", ".yaml", ".yml"):
        rows = _parse_structured(path, text, suffix)
    else:
        raise InputError(path, "expected a .csv, .json or .yaml manifest")
    jobs = [_job_from_row(path, n, row) for n, row in enumerate(rows, 1)]
    if not jobs:
        raise InputError(path, "lists no jobs")
    return _checked_names(path, jobs)


def _parse_structured(path: Path, text: str, suffix: str) -> list:
    try:
        if suffix == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except ValueError as err:  # json.JSONDecodeError and yaml.YAMLError's parse errors
        raise InputError(path, f"not valid {suffix[1:].upper()}: {err}") from None
    except Exception as err:  # yaml.YAMLError is not a ValueError
        raise InputError(path, f"not valid YAML: {err}") from None
    if isinstance(data, dict) and "jobs" in data:
        data = data["jobs"]
    if not isinstance(data, list) or not all(isinstance(row, dict) for row in data):
        raise InputError(path, "expected a list of jobs (objects with video, character, ...)")
    return data


def _job_from_row(manifest: Path, number: int, row: dict) -> Job:
    unknown = sorted(str(k) for k in row if k not in MANIFEST_FIELDS)
    if unknown:
        raise InputError(manifest, f"job {number}: unknown field {unknown[0]!r}; use {', '.join(MANIFEST_FIELDS)}")
    value = {k: (str(v).strip() if v is not None else "") for k, v in row.items()}
    for required in ("video", "character"):
        if not value.get(required):
            raise InputError(manifest, f"job {number} has no {required}")
    keyframe = None
    if value.get("keyframe"):
        try:
            keyframe = int(value["keyframe"])
        except ValueError:
            raise InputError(manifest, f"job {number}: keyframe {value['keyframe']!r} is not a frame number") from None
    video, character, map_path = (Path(os.path.normpath(manifest.parent / value[k])) if value.get(k) else None
                                  for k in ("video", "character", "map"))
    return Job(value.get("name") or f"{video.stem}-{character.stem}", video, character, map_path, keyframe,
               value.get("transfer") or None)


def pair_jobs(videos: str | os.PathLike, characters: str | os.PathLike) -> list[Job]:
    """One job for every video file in the folder ``videos`` and every mesh in the
    folder ``characters`` (by suffix, :data:`VIDEO_SUFFIXES`, :data:`CHARACTER_SUFFIXES`)."""
    found = []
    for folder, suffixes, what in ((videos, VIDEO_SUFFIXES, "videos"), (characters, CHARACTER_SUFFIXES, "meshes")):
        folder = Path(folder)
        if not folder.is_dir():
            raise InputError(folder, "is not a folder")
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes and p.is_file())
        if not files:
            raise InputError(folder, f"holds no {what} ({', '.join(suffixes)})")
        found.append(files)
    jobs = [Job(f"{v.stem}-{c.stem}", v, c) for v in found[0] for c in found[1]]
    return _checked_names(Path(videos), jobs)


def _checked_names(source: Path, jobs: list[Job]) -> list[Job]:
    seen: set[str] = set()
    for job in jobs:
        if job.name in seen:
            raise InputError(source, f"two jobs are named {job.name!r}; give them distinct names")
        if not job.name or Path(job.name).name != job.name or job.name.startswith("."):
            raise InputError(source, f"job name {job.name!r} is not a plain file name")
        seen.add(job.name)
    return jobs


# --------------------------------------------------------------------------- keys and cache
def _digest(*parts: str) -> str:
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:24]


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex); an InputError naming it when it cannot be read."""
    try:
        with open(path, "rb") as file:
            return hashlib.file_digest(file, "sha256").hexdigest()
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except OSError as err:
        raise InputError(path, f"cannot read: {err.strerror or err}") from None


def _load_cached(path: Path):
    try:
        with open(path, "rb") as file:
            return pickle.load(file)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
        return None  # absent, or written by another version: recompute


def _store_cached(path: Path, value) -> None:
    from animacy.io.atomic import atomic_output

    with atomic_output(path) as tmp, open(tmp, "wb") as file:
        pickle.dump(value, file, protocol=pickle.HIGHEST_PROTOCOL)


# --------------------------------------------------------------------------- tasks (run on Ray workers)
def _stage_task(stage, key: str, cache_dir: str, use_cache: bool):
    """Run ``stage(log)`` (returning the data) or read its data, and the seconds it took
    to make, from the cache file ``cache_dir/key.pkl``; returns ``(StageResult, data or None)``."""
    from animacy.pipeline import StageLog

    cache_file = Path(cache_dir) / f"{key}.pkl"
    if use_cache and (cached := _load_cached(cache_file)) is not None:
        seconds, data = cached
        return StageResult(seconds, cached=True), data
    log = StageLog()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        try:
            data = stage(log)
        except AnimacyError as err:
            return StageResult(_seconds(log), str(err), warnings=_messages(caught)), None
    _store_cached(cache_file, (_seconds(log), data))
    return StageResult(_seconds(log), warnings=_messages(caught)), data


def capture_clip(video: str, height: float, key: str, cache_dir: str, use_cache: bool):
    """Ray task: track and lift one clip. Returns ``(StageResult, (track, human) or None)``."""
    from animacy.pipeline import capture_stage

    return _stage_task(lambda log: capture_stage(log, None, video, height), key, cache_dir, use_cache)


def rig_character(mesh: str, key: str, cache_dir: str, use_cache: bool):
    """Ray task: read one character and rig and skin it unless it has a skin. Returns
    ``(StageResult, (CharacterAsset, Rig) or None)``."""
    from animacy.io.asset_gltf import read_asset
    from animacy.pipeline import character_rig

    def stage(log):
        asset = read_asset(mesh)
        return asset, character_rig(log, None, asset, asset.vertices, asset.faces, mesh)

    return _stage_task(stage, key, cache_dir, use_cache)


def animate_job(job: Job, capture, character, outdir: str, preview: bool) -> JobRecord:
    """Ray task: one job's map, transfer and outputs from its clip's ``(track, human)``
    and its character's ``(asset, rig)``. Appends this process's id to ``.cache/attempts/NAME`` first,
    so the attempts (and the worker running one) can be seen from outside."""
    from animacy.pipeline import StageLog, pair_stage

    out = Path(outdir)
    attempts = out / ".cache" / "attempts" / job.name
    with open(attempts, "a") as file:
        file.write(f"{os.getpid()}\n")
    # Arrays from Ray's object store are read-only views; the stages may write in place.
    (track, human), (asset, rig) = copy.deepcopy(capture), copy.deepcopy(character)
    record = JobRecord(job.name, str(job.video), str(job.character))
    files = _job_files(out, job.name, preview)
    log = StageLog()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        try:
            *_, motion = pair_stage(log, None, job.video, track, human, rig, files["glb"], asset, job.map_path,
                                    job.keyframe, files["map"], files["bvh"], files.get("preview"), job.transfer)
            if preview:
                with log.stage("thumbnail"):
                    write_thumbnail(files["preview"], files["thumbnail"], motion.num_frames // 2)
        except AnimacyError as err:
            record.status, record.error = "failed", str(err)
        else:
            record.status = "done"
            record.outputs = [p.name for k, p in files.items() if k != "thumbnail"]
            record.thumbnail = files["thumbnail"].name if preview else None
    record.seconds = _seconds(log)
    record.warnings = _messages(caught)
    return record


def _job_files(out: Path, name: str, preview: bool) -> dict[str, Path]:
    files = {"glb": out / f"{name}.glb", "bvh": out / f"{name}.bvh", "map": out / f"{name}.map.json"}
    if preview:
        files.update(preview=out / f"{name}.mp4", thumbnail=out / f"{name}.png")
    return files


def write_thumbnail(video: Path, png: Path, frame: int, width: int = THUMBNAIL_WIDTH) -> None:
    """Frame ``frame`` of ``video`` (or its last), scaled to ``width`` pixels, as a PNG."""
    from PIL import Image

    from animacy.io.atomic import atomic_output
    from animacy.io.video import read_frames

    image = None
    for n, (_, image) in enumerate(read_frames(video)):
        if n >= frame:
            break
    picture = Image.fromarray(image)
    picture = picture.resize((width, max(1, round(picture.height * width / picture.width))), Image.LANCZOS)
    with atomic_output(png) as tmp:
        picture.save(tmp, format="PNG")


def _seconds(log) -> dict[str, float]:
    return {name: round(seconds, 3) for name, seconds, _ in log.rows}


def _messages(caught) -> list[str]:
    return [str(w.message) for w in caught]


# --------------------------------------------------------------------------- driver
def run_batch(jobs: list[Job], outdir: str | os.PathLike, *, address: str | None = None, workers: int | None = None,
              resume: bool = False, preview: bool = True, height: float = 1.70, console=None) -> BatchReport:
    """Run ``jobs`` on Ray and write their outputs and ``report.json``/``report.html``
    into ``outdir``.

    Parameters
    ----------
    jobs : the batch (:func:`read_manifest`, :func:`pair_jobs`)
    outdir : output folder (made if missing); holds the outputs, the cache and the report
    address : a Ray cluster to connect to (``ray.init(address=...)``); None starts Ray on
        this machine with ``workers`` CPUs (default: all) and stops it at the end
    resume : keep the finished jobs and cached clips and characters of an earlier run
        whose inputs have not changed (see the module docstring)
    preview : also write each job's preview video and thumbnail
    height : performer height in metres (lifting)
    console : a rich Console for the progress bar, optional

    A job whose input fails is reported ``failed`` with the input's one-line reason; the
    batch goes on. KeyboardInterrupt and SystemExit cancel the running tasks, write the
    report (unfinished jobs ``cancelled``) and propagate.
    """
    out = Path(outdir)
    cache = out / ".cache"
    for sub in ("clips", "characters", "jobs", "attempts"):
        (cache / sub).mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    records = {job.name: JobRecord(job.name, str(job.video), str(job.character)) for job in jobs}
    keys = _keys(jobs, height, preview, records)
    todo = []
    for job in jobs:
        record = records[job.name]
        if record.status == "failed":
            continue
        kept = _kept_record(cache / "jobs" / f"{job.name}.json", keys[2][job.name], out) if resume else None
        if kept is not None:
            records[job.name] = kept
        else:
            todo.append(job)
            (cache / "attempts" / job.name).unlink(missing_ok=True)
    report = BatchReport(list(records.values()), 0.0, address or "local")
    interrupted, by_user = True, False
    try:
        if todo:
            _run_on_ray(todo, out, records, report, keys, address, workers, resume, preview, height, console)
        interrupted = False
    except (KeyboardInterrupt, SystemExit):
        by_user = True
        raise
    finally:
        for record in records.values():
            if record.status == "pending":
                record.status = "cancelled"
        report.jobs = [records[job.name] for job in jobs]
        report.seconds = time.perf_counter() - start
        report.interrupted = interrupted
        write_report(out, report)
        if by_user and console is not None:
            finished = len(jobs) - report.count("cancelled")
            console.print(f"interrupted: {finished} of {len(jobs)} jobs finished and kept, {report.count('cancelled')} "
                          f"cancelled (--resume finishes them); report: {out / 'report.html'}", highlight=False, soft_wrap=True)
    return report


def _keys(jobs: list[Job], height: float, preview: bool, records: dict[str, JobRecord]):
    """Content keys of clips, characters and jobs; a job whose input file cannot be read
    is marked failed here."""
    digests: dict[Path, str | InputError] = {}

    def digest(path: Path) -> str:
        if path not in digests:
            try:
                digests[path] = file_digest(path)
            except InputError as err:
                digests[path] = err
        if isinstance(digests[path], InputError):
            raise digests[path]
        return digests[path]

    clip_keys, character_keys, job_keys = {}, {}, {}
    for job in jobs:
        try:
            clip = clip_keys[job.video] = _digest(__version__, "clip", digest(job.video), repr(height))
            character = character_keys[job.character] = _digest(__version__, "character", digest(job.character))
            mapping = digest(job.map_path) if job.map_path is not None else ""
        except InputError as err:
            records[job.name].status, records[job.name].error = "failed", str(err)
            continue
        job_keys[job.name] = _digest(clip, character, mapping, repr(job.keyframe), repr(job.transfer), repr(preview))
    return clip_keys, character_keys, job_keys


def _kept_record(path: Path, key: str, out: Path) -> JobRecord | None:
    """The earlier run's record of a job if it was made from ``key``: a failure of its
    inputs, or a finished job whose outputs are all still there (then ``cached``)."""
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
        record = JobRecord(**saved["record"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if saved.get("key") != key or record.status not in ("done", "failed"):
        return None
    if record.status == "failed":
        return record
    if not all((out / name).is_file() for name in record.outputs + ([record.thumbnail] if record.thumbnail else [])):
        return None
    record.status = "cached"
    return record


def _run_on_ray(todo: list[Job], out: Path, records: dict[str, JobRecord], report: BatchReport, keys,
                address, workers, resume, preview, height, console) -> None:
    """Start or join Ray, run the clips', characters' and ``todo``'s tasks, fill
    ``records`` and ``report`` as they finish, and leave Ray (removing a local Ray's files)."""
    try:
        import ray
    except ImportError:
        raise InputError("batch", "needs Ray: pip install 'animacy[batch]'") from None

    temp_dir = None
    sigterm = signal.getsignal(signal.SIGTERM)
    try:
        if address is None:
            # A short private folder: Ray's socket paths must fit in 107 bytes, and its
            # session files are removed with it at the end.
            temp_dir = tempfile.mkdtemp(prefix="animacy-ray-")
            # A local Ray turns token authentication on and says so on every start.
            logging.getLogger("ray._private.authentication.authentication_token_setup").setLevel(logging.ERROR)
        _start_ray(ray, address, workers, temp_dir)
        # ray.init replaces the SIGTERM handler with its own (and its core worker with
        # one that aborts the process, leaving no report): put the caller's back, so that
        # SIGTERM unwinds through the cancelling below as Ctrl-C does.
        if sigterm is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, sigterm)
        run = _RayRun(ray, out, records, report, keys, resume, preview, height)
        try:
            with _job_progress(console, len(records), len(records) - len(todo)) as advance:
                run.run(todo, advance)
        except BaseException:
            run.cancel()
            raise
    finally:
        ray.shutdown()
        if temp_dir is not None:
            shutil.rmtree(temp_dir, ignore_errors=True)


def _start_ray(ray, address: str | None, workers: int | None, temp_dir: str | None) -> None:
    """``ray.init``: a local Ray with ``workers`` CPUs and its files in ``temp_dir``, or
    the cluster at ``address``; one error line when it cannot start or be reached."""
    try:
        if address is None:
            ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                     configure_logging=False, _temp_dir=temp_dir)
        else:
            _check_reachable(address)
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    except AnimacyError:
        raise
    except Exception as err:  # Ray raises plain Exception, ConnectionError, RuntimeError, ...
        reason = (str(err).strip().splitlines() or [type(err).__name__])[0]
        if address is not None:
            raise InputError("--address", f"cannot join the Ray cluster at {address}: {reason}") from None
        raise AnimacyError(f"batch: Ray did not start on this machine: {reason}") from None


def _check_reachable(address: str) -> None:
    """An InputError at once when nothing listens at a ``HOST:PORT`` address (Ray itself
    retries for minutes); other forms (``auto``) are left to Ray."""
    host, colon, port = address.removeprefix("ray://").rpartition(":")
    if not colon or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=10).close()
    except OSError as err:
        raise InputError("--address", f"no Ray cluster answers at {address}: {err.strerror or err}") from None


class _RayRun:
    """The driver's side of one batch on Ray: submits a task per clip and per character,
    then a task per job once both of its inputs are ready, and records each result."""

    def __init__(self, ray, out: Path, records: dict[str, JobRecord], report: BatchReport, keys, resume: bool,
                 preview: bool, height: float):
        self.ray, self.out, self.records, self.report = ray, out, records, report
        self.clip_keys, self.character_keys, self.job_keys = keys
        self.resume, self.preview, self.height = resume, preview, height
        retry = {"num_cpus": 1, "max_retries": MAX_RETRIES}
        self.capture = ray.remote(num_returns=2, memory=CAPTURE_MEMORY, **retry)(capture_clip)
        self.rig = ray.remote(num_returns=2, memory=RIG_MEMORY, **retry)(rig_character)
        self.animate = ray.remote(memory=JOB_MEMORY, **retry)(animate_job)
        self.stage_refs: dict = {}  # StageResult ref -> (kind, path), kind "clip" or "character"
        self.data_refs: dict = {}   # (kind, path) -> ref of the stage's data
        self.ready: dict = {}       # (kind, path) -> StageResult
        self.job_refs: dict = {}    # JobRecord ref -> Job
        self.waiting: list[Job] = []

    def run(self, todo: list[Job], advance) -> None:
        cache = self.out / ".cache"
        for video in dict.fromkeys(job.video for job in todo):
            self._submit("clip", video, self.capture.remote(str(video), self.height, self.clip_keys[video],
                                                            str(cache / "clips"), self.resume))
        for mesh in dict.fromkeys(job.character for job in todo):
            self._submit("character", mesh, self.rig.remote(str(mesh), self.character_keys[mesh],
                                                            str(cache / "characters"), self.resume))
        self.waiting = list(todo)
        while self.stage_refs or self.job_refs:
            (ref,), _ = self.ray.wait([*self.stage_refs, *self.job_refs], num_returns=1)
            if ref in self.stage_refs:
                self._stage_done(ref, advance)
            else:
                self._job_done(ref, advance)

    def cancel(self) -> None:
        for ref in [*self.job_refs, *self.stage_refs]:
            self.ray.cancel(ref)

    def _submit(self, kind: str, path: Path, refs) -> None:
        status, data = refs
        self.stage_refs[status], self.data_refs[kind, path] = (kind, path), data

    def _stage_done(self, ref, advance) -> None:
        kind, path = self.stage_refs.pop(ref)
        result, error = _fetch(self.ray, ref, f"{kind} {path}")
        self.ready[kind, path] = result = result or StageResult(error=error)
        (self.report.clips if kind == "clip" else self.report.characters)[str(path)] = result
        for job in list(self.waiting):
            inputs = [self.ready.get(("clip", job.video)), self.ready.get(("character", job.character))]
            failed = next((r for r in inputs if r is not None and r.error), None)
            if failed is not None:
                self.waiting.remove(job)
                record = self.records[job.name]
                record.status, record.error = "failed", failed.error
                self._finish(job, record, advance, remember=error is None)
            elif None not in inputs:
                self.waiting.remove(job)
                self.job_refs[self.animate.remote(job, self.data_refs["clip", job.video],
                                                  self.data_refs["character", job.character],
                                                  str(self.out), self.preview)] = job

    def _job_done(self, ref, advance) -> None:
        job = self.job_refs.pop(ref)
        record, error = _fetch(self.ray, ref, f"job {job.name}")
        record = record or JobRecord(job.name, str(job.video), str(job.character), "failed", error)
        attempts = self.out / ".cache" / "attempts" / job.name
        record.attempts = len(attempts.read_text().split()) if attempts.exists() else 0
        self._finish(job, record, advance, remember=error is None)

    def _finish(self, job: Job, record: JobRecord, advance, remember: bool) -> None:
        """Record a finished job with its clip's and character's seconds and warnings;
        ``remember`` keeps it for ``resume`` (an outcome of its inputs, not a crash)."""
        stages = [self.ready.get(("clip", job.video)), self.ready.get(("character", job.character))]
        for stage in filter(None, stages):
            record.seconds = {**stage.seconds, **record.seconds}
            record.warnings = stage.warnings + record.warnings
        self.records[job.name] = record
        if remember:
            from animacy.io.atomic import write_text_atomic

            write_text_atomic(self.out / ".cache" / "jobs" / f"{job.name}.json",
                              json.dumps({"key": self.job_keys[job.name], "record": asdict(record)}))
        advance(record)


def _fetch(ray, ref, what: str) -> tuple[object, str | None]:
    """``(ray.get(ref), None)``, or ``(None, reason)``: the one line saying why the task
    failed outside the project's own errors (a bug, or its worker died more often than
    the retries allow)."""
    try:
        return ray.get(ref), None
    except ray.exceptions.RayTaskError as err:
        cause = err.cause if isinstance(err.cause, BaseException) else err
        last = (str(cause).strip().splitlines() or [""])[-1]
        return None, f"internal error in {what}: {type(cause).__name__}: {last}"
    except ray.exceptions.RayError as err:  # the worker or its node died, or ran out of memory
        return None, f"{what}: {type(err).__name__} (after {MAX_RETRIES} retries)"


class _job_progress:
    """A rich progress bar over all jobs on ``console`` (nothing without one); ``advance(record)``
    counts a finished job."""

    def __init__(self, console, total: int, done: int):
        self.console, self.total, self.done, self.failed = console, total, done, 0
        self.bar = None
        if console is not None:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("[bold]batch[/bold] {task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), console=console, transient=True)
            self.task = self.bar.add_task(self._description(), total=total, completed=done)

    def _description(self) -> str:
        return f"({self.failed} failed)" if self.failed else ""

    def __enter__(self):
        if self.bar is not None:
            self.bar.start()
        return self.advance

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()

    def advance(self, record: JobRecord) -> None:
        self.done += 1
        self.failed += record.status == "failed"
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, description=self._description())
            self.console.print(f"{record.status} {record.name}" + (f": {record.error}" if record.error else ""),
                               highlight=False, soft_wrap=True, markup=False)


# --------------------------------------------------------------------------- report
#: The report's stage columns, in pipeline order.
STAGES = ("track", "lift", "skeleton", "skin", "map", "transfer", "write", "preview", "thumbnail")
#: The report's headings over :data:`STAGES`: (label, number of stages).
STAGE_GROUPS = (("clip (shared)", 2), ("character (shared)", 2), ("job", 5))


def write_report(outdir: Path, report: BatchReport) -> None:
    """``outdir/report.json`` (everything in :class:`BatchReport`) and ``report.html``
    (a table: job, status, attempts, seconds per stage, outputs, preview thumbnail)."""
    from animacy.io.atomic import write_text_atomic

    data = asdict(report)
    data["counts"] = {s: report.count(s) for s in ("done", "cached", "failed", "cancelled")}
    write_text_atomic(outdir / "report.json", json.dumps(data, indent=1))
    write_text_atomic(outdir / "report.html", report_html(report))


def report_html(report: BatchReport) -> str:
    """The report as a self-contained HTML page (thumbnails and outputs linked by
    relative paths in the output folder)."""
    e = html.escape
    groups = "".join(f"<th colspan={n} class=group>{label}</th>" for label, n in STAGE_GROUPS)
    head = "".join(f"<th>{s}</th>" for s in STAGES)
    rows = []
    for r in report.jobs:
        seconds = "".join(f"<td class=n>{r.seconds[s]:.2f}</td>" if s in r.seconds else "<td></td>" for s in STAGES)
        outputs = " · ".join(f'<a href="{e(name)}">{e(name.removeprefix(r.name + "."))}</a>' for name in r.outputs)
        thumb = f'<img src="{e(r.thumbnail)}" alt="{e(r.name)}">' if r.thumbnail else ""
        note = f"<div class=out>{outputs}</div>" if outputs else ""
        note += f"<div class=err>{e(r.error)}</div>" if r.error else ""
        note += "".join(f"<div class=warn>warning: {e(w)}</div>" for w in dict.fromkeys(r.warnings))
        rows.append(f"<tr class={e(r.status)}><td class=job><b>{e(r.name)}</b><div class=src>{e(Path(r.video).name)} → "
                    f"{e(Path(r.character).name)}</div>{note}</td><td>{thumb}</td><td>{e(r.status)}</td>"
                    f"<td class=n>{r.attempts}</td>{seconds}</tr>")
    counts = ", ".join(f"{report.count(s)} {s}" for s in ("done", "cached", "failed", "cancelled") if report.count(s))
    title = f"animacy batch: {len(report.jobs)} jobs"
    stopped = " · <b>interrupted</b> (cancelled jobs: run again with --resume)" if report.interrupted else ""
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>{e(title)}</title><style>
body {{ font: 13px system-ui, sans-serif; margin: 1.5em; color: #222; }}
table {{ border-collapse: collapse; }} th, td {{ border-bottom: 1px solid #ddd; padding: 4px 6px; vertical-align: top; text-align: left; }}
th {{ background: #f3f4f6; }} th.group {{ text-align: center; border-left: 2px solid #fff; }}
td.n {{ text-align: right; font-variant-numeric: tabular-nums; }}
tr.failed {{ background: #fff1f0; }} tr.cancelled {{ background: #fffbe6; }} tr.cached td {{ color: #555; }}
td.job {{ max-width: 24em; overflow-wrap: anywhere; }} .src, .out {{ font-size: 12px; }} .src {{ color: #666; }}
.err {{ color: #b00020; }} .warn {{ color: #8a6d00; }} img {{ width: 160px; display: block; }}
</style></head><body>
<h1>{e(title)}</h1>
<p>{e(counts)} · {report.seconds:.1f} s wall on {e(report.cluster)}{stopped}.
Seconds per stage: track and lift are shared by every job of a clip, skeleton and skin by every job of a character;
a cached job or stage shows what it took when it was made.</p>
<table><tr><th rowspan=2>job</th><th rowspan=2>preview</th><th rowspan=2>status</th><th rowspan=2>attempts</th>{groups}</tr>
<tr>{head}</tr>
{chr(10).join(rows)}
</table></body></html>
"""
