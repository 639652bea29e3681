"""The tracking output schema (``.json``) for :class:`animacy.posetrack.PoseTrack`.

::

    {"fps": F, "width": W, "height": H, "joints": [names...],
     "frames": [{"index": i, "time": s, "detected": bool, "interpolated": bool,
                 "keypoints2d": [[x_px, y_px, confidence], ...] | null,
                 "joints3d": [[x, y, z], ...] | null,
                 "detector3d": [[x, y, z], ...] | null}, ...],
     "meta": {...}}

3D values are metres in camera coordinates (x right, y down, z forward); ``detector3d``
is pelvis-centred with its z axis along the ray through the person's crop (see
:class:`~animacy.posetrack.PoseTrack`). Extra
per-frame keys (e.g. the synthetic renderer's ``occluded`` flags) are kept in
``meta["frame_extras"]`` on reading and written back.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.posetrack import PoseTrack

_KNOWN = {"index", "time", "detected", "interpolated", "keypoints2d", "joints3d", "detector3d"}


def _rows(arr: np.ndarray | None, f: int, ok: bool, digits: int) -> list | None:
    if arr is None or not ok or not np.all(np.isfinite(arr[f])):
        return None
    return np.round(arr[f], digits).tolist()


def _frame_entries(track: PoseTrack, first_index: int = 0):
    """The JSON-ready entry of each frame, one at a time (``index`` counted from
    ``first_index``: the track may be a section of a longer one)."""
    extras = track.meta.get("frame_extras")
    for f in range(track.num_frames):
        det = bool(track.detected[f])
        entry = {
            "index": first_index + f,
            "time": round(float(track.times[f]), 6),
            "detected": det,
            "interpolated": bool(track.interpolated[f]),
            "keypoints2d": _rows(track.keypoints2d, f, det or bool(track.interpolated[f]), 3),
            "joints3d": _rows(track.joints3d, f, True, 5),
            "detector3d": _rows(track.detector3d, f, det, 5),
        }
        if extras is not None:
            entry.update(extras[f])
        yield entry


def _header(track: PoseTrack) -> dict:
    return {"fps": track.fps, "width": track.width, "height": track.height, "joints": list(track.joints)}


def _meta(meta: dict) -> dict:
    """The file's ``meta``: the per-frame extras go into the frames instead."""
    return {k: v for k, v in meta.items() if k != "frame_extras"}


def posetrack_to_dict(track: PoseTrack) -> dict:
    """The JSON-ready dictionary of a track."""
    return {**_header(track), "frames": list(_frame_entries(track)), "meta": _meta(track.meta)}


def write_posetrack(track: PoseTrack, path: str | os.PathLike) -> None:
    """Write ``track`` as tracking-schema JSON (atomically).

    Frames are encoded and written one at a time, so a long track never exists twice in
    memory as text; the bytes equal ``json.dumps(posetrack_to_dict(track))`` (compact).
    """
    write_posetrack_sections([track], path)


def write_posetrack_sections(sections: Iterable[PoseTrack], path: str | os.PathLike,
                             meta: Callable[[], dict] | None = None) -> None:
    """Write consecutive sections of one track as one tracking-schema JSON (atomically),
    each section as it arrives, so a stream of any length is written in bounded memory.

    Parameters
    ----------
    sections : iterable of PoseTrack
        At least one; the header (fps, size, joints) is the first section's.
    path : str or PathLike
    meta : callable () -> dict, optional
        Called after the last section for the file's ``meta`` (a stream knows its
        warnings only at the end); default: the last section's meta. Its
        ``frame_extras`` are left out either way (each section writes its own into its frames).

    An exception raised by the stream leaves no file (and a previous one intact).
    """
    compact = {"separators": (",", ":")}
    with atomic_output(path) as tmp, open(tmp, "w", encoding="utf-8") as out:
        count, last = 0, None
        for section in sections:
            if last is None:
                out.write(json.dumps(_header(section), **compact)[:-1] + ',"frames":[')
            for entry in _frame_entries(section, count):
                out.write(("," if count else "") + json.dumps(entry, **compact))
                count += 1
            last = section
        if last is None:
            raise ValueError("write_posetrack_sections needs at least one section")
        out.write('],"meta":' + json.dumps(_meta(last.meta if meta is None else meta()), **compact) + "}")


def _array(frames: list[dict], key: str, joints: int, path) -> np.ndarray | None:
    if all(fr.get(key) is None for fr in frames):
        return None
    out = np.full((len(frames), joints, 3), np.nan)
    for i, fr in enumerate(frames):
        value = fr.get(key)
        if value is None:
            continue
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (joints, 3):
            raise InputError(path, f"frame {i}: {key} has shape {arr.shape}, expected ({joints}, 3)")
        out[i] = arr
    return out


def posetrack_from_dict(data: dict, path: str | os.PathLike = "pose track") -> PoseTrack:
    """Build a track from the JSON dictionary; InputError names ``path`` on any problem."""
    try:
        joints = [str(j) for j in data["joints"]]
        frames = list(data["frames"])
        fps, width, height = float(data["fps"]), int(data["width"]), int(data["height"])
        times = np.array([float(fr["time"]) for fr in frames])
        detected = np.array([bool(fr["detected"]) for fr in frames], dtype=bool)
        interp = np.array([bool(fr.get("interpolated", False)) for fr in frames], dtype=bool)
    except (KeyError, TypeError, ValueError, OverflowError) as err:  # OverflowError: int(1e999)
        raise InputError(path, f"not a tracking file: missing or bad field {err}") from None
    try:
        kp = _array(frames, "keypoints2d", len(joints), path)
        j3 = _array(frames, "joints3d", len(joints), path)
        d3 = _array(frames, "detector3d", len(joints), path)
    except (TypeError, ValueError) as err:
        raise InputError(path, f"non-numeric joint values: {err}") from None
    if kp is None:
        kp = np.full((len(frames), len(joints), 3), np.nan)
    meta = dict(data.get("meta") or {})
    extras = [{k: v for k, v in fr.items() if k not in _KNOWN} for fr in frames]
    if any(extras):
        meta["frame_extras"] = extras
    if not np.isfinite(fps):
        raise InputError(path, f"fps must be a finite number, got {fps}")
    try:
        track = PoseTrack(fps=fps, width=width, height=height, joints=joints, times=times, detected=detected,
                          keypoints2d=kp, joints3d=j3, interpolated=interp, detector3d=d3, meta=meta)
    except InputError as err:  # the track's own checks: name the file
        raise InputError(path, err.problem) from None
    return track


def read_posetrack(path: str | os.PathLike) -> PoseTrack:
    """Read a tracking-schema JSON file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(path, f"not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise InputError(path, "not a tracking file: the top level is not an object")
    return posetrack_from_dict(data, path)
