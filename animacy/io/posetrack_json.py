"""The tracking output schema (``.json``) for :class:`animacy.posetrack.PoseTrack`.

::

    {"fps": F, "width": W, "height": H, "joints": [names...],
     "frames": [{"index": i, "time": s, "detected": bool, "interpolated": bool,
                 "keypoints2d": [[x_px, y_px, confidence], ...] | null,
                 "joints3d": [[x, y, z], ...] | null,
                 "detector3d": [[x, y, z], ...] | null}, ...],
     "meta": {...}}

3D values are metres in camera coordinates (x right, y down, z forward). Extra
per-frame keys (e.g. the synthetic renderer's ``occluded`` flags) are kept in
``meta["frame_extras"]`` on reading and written back.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.posetrack import PoseTrack

_KNOWN = {"index", "time", "detected", "interpolated", "keypoints2d", "joints3d", "detector3d"}


def _rows(arr: np.ndarray | None, f: int, ok: bool, digits: int) -> list | None:
    if arr is None or not ok or not np.all(np.isfinite(arr[f])):
        return None
    return np.round(arr[f], digits).tolist()


def _frame_entries(track: PoseTrack):
    """The JSON-ready entry of each frame, one at a time."""
    extras = track.meta.get("frame_extras")
    for f in range(track.num_frames):
        det = bool(track.detected[f])
        entry = {
            "index": f,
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


def _meta(track: PoseTrack) -> dict:
    return {k: v for k, v in track.meta.items() if k != "frame_extras"}


def posetrack_to_dict(track: PoseTrack) -> dict:
    """The JSON-ready dictionary of a track."""
    return {**_header(track), "frames": list(_frame_entries(track)), "meta": _meta(track)}


def write_posetrack(track: PoseTrack, path: str | os.PathLike) -> None:
    """Write ``track`` as tracking-schema JSON (atomically).

    Frames are encoded and written one at a time, so a long track never exists twice in
    memory as text; the bytes equal ``json.dumps(posetrack_to_dict(track))`` (compact).
    """
    compact = {"separators": (",", ":")}
    with atomic_output(path) as tmp, open(tmp, "w", encoding="utf-8") as out:
        out.write(json.dumps(_header(track), **compact)[:-1] + ',"frames":[')
        for f, entry in enumerate(_frame_entries(track)):
            out.write(("," if f else "") + json.dumps(entry, **compact))
        out.write('],"meta":' + json.dumps(_meta(track), **compact) + "}")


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
