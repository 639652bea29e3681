"""BVH (Biovision hierarchy) motion files: read and write.

Conventions (those of common BVH players and of the CMU files in ``shared/data``):

* Joints are kept in file order (depth-first). Every ``End Site`` becomes a leaf
  joint named ``<Parent>_end`` (head top, toe and finger tips), with identity rotation.
  Zero-offset helper joints (CMU's ``LHipJoint``, ``lowerneck``) are kept.
* The rest pose is the pose with all channels zero: ``Skeleton.rest_positions`` are the
  summed ``OFFSET`` s, and every joint frame is world-aligned, which is what
  :class:`animacy.skeleton.Skeleton` assumes.
* Rotation channels are Euler angles in degrees, intrinsic in channel order: channels
  ``Zrotation Xrotation Yrotation`` give ``R = Rz · Rx · Ry``. Each joint may use its own
  order (CMU: ZYX for legs and spine, ZXY for arms).
* Position channels translate a joint from its ``OFFSET`` by default: the local
  translation is ``OFFSET + (Xposition, Yposition, Zposition)`` (three.js, bvh11). For
  the root this makes ``Motion.root_positions = root OFFSET + position channels``;
  non-root joints with position channels end up in ``Motion.offsets``. Some tools
  (Blender, MotionBuilder exports, LAFAN1) instead read the channels as the whole local
  translation, ignoring ``OFFSET``: ``read_bvh(..., position_channels="replace")``. The
  two agree when the OFFSET of every joint with position channels is zero, which is
  what :func:`write_bvh` writes for the root, so its files read the same either way.
* Units are whatever the file uses (the CMU files here are metres).
"""
from __future__ import annotations

import itertools
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from animacy import rotations
from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.io.textfile import read_text
from animacy.motion import Motion
from animacy.skeleton import Skeleton

#: Rotation order written when none is given for a joint.
DEFAULT_ORDER = "ZYX"

_AXES = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POSITIONS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


@dataclass
class _Joint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    is_end: bool = False


class _Tokens:
    """Whitespace tokens of the HIERARCHY section with their 1-based line numbers."""

    def __init__(self, path: str, lines: list[str]):
        self.path = path
        self.items: list[tuple[str, int]] = []
        for number, line in enumerate(lines, start=1):
            # Braces glued to names ("Hips{") are split off.
            for token in re.sub(r"([{}])", r" \1 ", line).split():
                self.items.append((token, number))
        self.pos = 0

    @property
    def line(self) -> int:
        if self.pos < len(self.items):
            return self.items[self.pos][1]
        return self.items[-1][1] if self.items else 1

    def error(self, problem: str) -> InputError:
        return InputError(self.path, f"line {self.line}: {problem}")

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def take(self, what: str) -> str:
        if self.pos >= len(self.items):
            raise self.error(f"file ends early: expected {what}")
        token = self.items[self.pos][0]
        self.pos += 1
        return token

    def expect(self, word: str) -> None:
        token = self.take(repr(word))
        if token != word:
            self.pos -= 1
            raise self.error(f"expected {word!r}, found {token!r}")

    def number(self, what: str) -> float:
        token = self.take(what)
        try:
            value = float(token)
        except ValueError:
            self.pos -= 1
            raise self.error(f"{what} is not a number: {token!r}") from None
        if not np.isfinite(value):
            self.pos -= 1
            raise self.error(f"{what} is not finite: {token!r}")
        return value

    def name_until_brace(self, what: str) -> str:
        words = []
        while self.peek() not in (None, "{"):
            words.append(self.take(what))
        if not words:
            raise self.error(f"{what} has no name")
        return " ".join(words)


#: Deepest joint nesting read (real skeletons have tens of levels; the parser recurses).
MAX_DEPTH = 256


def _parse_joint(tokens: _Tokens, joints: list[_Joint], name: str, parent: int, depth: int = 0) -> None:
    """Parse ``{ OFFSET .. CHANNELS .. children }`` of one JOINT/ROOT into ``joints``."""
    if depth > MAX_DEPTH:
        raise tokens.error(f"joints are nested more than {MAX_DEPTH} levels deep")
    tokens.expect("{")
    tokens.expect("OFFSET")
    offset = np.array([tokens.number("OFFSET value") for _ in range(3)])
    index = len(joints)
    joints.append(_Joint(name, parent, offset))
    tokens.expect("CHANNELS")
    count_token = tokens.take("channel count")
    if not count_token.isdigit():
        tokens.pos -= 1
        raise tokens.error(f"channel count is not a whole number: {count_token!r}")
    channels = []
    for _ in range(int(count_token)):
        channel = tokens.take(f"{count_token} channel names for joint {name!r}")
        if channel not in _AXES and channel not in _POSITIONS:
            tokens.pos -= 1
            raise tokens.error(f"joint {name!r} declares {count_token} channels but {channel!r} is not a channel name")
        channels.append(channel)
    if len(set(channels)) != len(channels):
        raise tokens.error(f"joint {name!r} repeats a channel: {' '.join(channels)}")
    joints[index].channels = channels
    ends = 0
    while True:
        token = tokens.take(f"'}}' closing joint {name!r}")
        if token == "}":
            return
        if token == "JOINT":
            _parse_joint(tokens, joints, tokens.name_until_brace("JOINT"), index, depth + 1)
        elif token == "End":
            tokens.expect("Site")
            tokens.expect("{")
            tokens.expect("OFFSET")
            end_offset = np.array([tokens.number("End Site OFFSET value") for _ in range(3)])
            tokens.expect("}")
            end_name = f"{name}_end" if ends == 0 else f"{name}_end{ends + 1}"
            ends += 1
            joints.append(_Joint(end_name, index, end_offset, is_end=True))
        else:
            tokens.pos -= 1
            raise tokens.error(f"expected JOINT, End Site or '}}' inside joint {name!r}, found {token!r}")


def _parse_hierarchy(path: str, lines: list[str]) -> list[_Joint]:
    tokens = _Tokens(path, lines)
    if tokens.peek() is None:
        raise InputError(path, "file is empty (expected HIERARCHY)")
    tokens.expect("HIERARCHY")
    tokens.expect("ROOT")
    joints: list[_Joint] = []
    _parse_joint(tokens, joints, tokens.name_until_brace("ROOT"), -1)
    if tokens.peek() == "ROOT":
        raise tokens.error("a second ROOT: only one skeleton per file is supported")
    if tokens.peek() is not None:
        raise tokens.error(f"unexpected {tokens.peek()!r} after the hierarchy (expected MOTION)")
    seen: set[str] = set()
    for j in joints:
        if not j.is_end:
            if j.name in seen:
                raise InputError(path, f"joint name {j.name!r} is used twice")
            seen.add(j.name)
    for j in joints:  # an End Site name may clash with a real joint: number it
        if j.is_end:
            base, k = j.name, 2
            while j.name in seen:
                j.name, k = f"{base}{k}", k + 1
            seen.add(j.name)
    return joints


def _parse_motion(path: str, lines: list[str], first_line: int, width: int) -> tuple[np.ndarray, float]:
    """Frame values ``(F, width)`` and the frame time from the lines after ``MOTION``."""

    def header(k: int, key: str) -> str:
        number = first_line + k
        if k >= len(lines):
            raise InputError(path, f"line {number}: file ends early: expected '{key}'")
        text = lines[k].strip()
        if not text.lower().startswith(key.lower()):
            raise InputError(path, f"line {number}: expected '{key}', found {text[:40]!r}")
        return text[len(key):].strip()

    frames_text = header(0, "Frames:")
    try:
        frames = int(frames_text)
    except ValueError:
        raise InputError(path, f"line {first_line}: frame count is not a whole number: {frames_text!r}") from None
    if frames < 1:
        raise InputError(path, f"line {first_line}: the file has {frames} frames; at least one is needed")
    time_text = header(1, "Frame Time:")
    try:
        frame_time = float(time_text)
    except ValueError:
        raise InputError(path, f"line {first_line + 1}: frame time is not a number: {time_text!r}") from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise InputError(path, f"line {first_line + 1}: frame time must be positive, got {time_text!r}")
    if frames > len(lines) - 2:  # checked before allocating: a corrupt count can be huge
        raise InputError(path, f"line {first_line}: 'Frames:' declares {frames} frames but only {len(lines) - 2} lines follow (truncated?)")
    values = np.empty((frames, width))
    row = 0
    for k in range(2, len(lines)):
        parts = lines[k].split()
        if not parts:
            continue
        number = first_line + k
        if row >= frames:
            raise InputError(path, f"line {number}: more frame lines than the {frames} declared in 'Frames:'")
        if len(parts) != width:
            raise InputError(path, f"line {number}: frame {row} has {len(parts)} values, the hierarchy declares {width} channels")
        try:
            values[row] = np.array(parts, dtype=np.float64)
        except ValueError:
            bad = next(p for p in parts if not _is_float(p))
            raise InputError(path, f"line {number}: frame {row} has a non-numeric value {bad!r}") from None
        if not np.all(np.isfinite(values[row])):
            raise InputError(path, f"line {number}: frame {row} has a NaN or infinite value")
        row += 1
    if row != frames:
        raise InputError(path, f"line {first_line + len(lines) - 1}: file ends after {row} frames, 'Frames:' declares {frames} (truncated?)")
    return values, _frame_rate(frame_time, time_text)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _frame_rate(frame_time: float, text: str) -> float:
    """``1 / frame_time``, snapped to a whole rate when the printed digits allow it:
    ``0.008333`` is 120 fps written with six decimals, ``0.041666`` is 24 fps truncated
    (within one unit of the last printed digit, and 0.1 % of the rate)."""
    decimals = len(text.split(".")[1]) if "." in text and "e" not in text.lower() else 12
    whole = round(1.0 / frame_time)
    if (
        whole > 0
        and abs(1.0 / whole - frame_time) <= 10.0 ** (-decimals) + 1e-15
        and abs(whole * frame_time - 1.0) < 1e-3
    ):
        return float(whole)
    return 1.0 / frame_time


def read_bvh(path: str | os.PathLike, return_rotation_orders: bool = False, position_channels: str = "add"):
    """Read a BVH file.

    Parameters
    ----------
    path : str or PathLike
    return_rotation_orders : bool, default False
        Also return each joint's Euler order as written in the file, to write the
        file back with the same channels (:func:`write_bvh`'s ``rotation_order``).

    Returns
    -------
    motion : Motion
        J joints (End Sites included), F frames; ``offsets`` is set only when a
        non-root joint has position channels.
    rotation_orders : dict of str to str
        Only with ``return_rotation_orders``: joint name -> order such as ``"ZXY"``
        for each joint with rotation channels.
    position_channels : {"add", "replace"}, default "add"
        How position channels combine with the joint's ``OFFSET``: ``"add"``, local
        translation = OFFSET + channels; ``"replace"``, local translation = channels
        (Blender's reading; right for files whose position channels repeat the
        OFFSET, e.g. a root OFFSET at hip height with absolute root positions).

    Raises
    ------
    InputError
        Missing file or section, wrong channel counts, non-numeric values, a frame
        count that disagrees with ``Frames:``; the message names the line.
    """
    source = os.fspath(path)
    if position_channels not in ("add", "replace"):
        raise InputError("position_channels", f"must be 'add' or 'replace', got {position_channels!r}")
    text = read_text(path)
    lines = text.splitlines()
    motion_at = next((k for k, line in enumerate(lines) if line.strip().upper() == "MOTION"), None)
    if not lines or not text.strip():
        raise InputError(source, "file is empty (expected HIERARCHY)")
    if motion_at is None:
        if not any(line.strip() == "HIERARCHY" for line in lines):
            raise InputError(source, "line 1: no HIERARCHY section: not a BVH file")
        raise InputError(source, f"line {len(lines)}: no MOTION section (truncated file?)")
    joints = _parse_hierarchy(source, lines[:motion_at])
    width = sum(len(j.channels) for j in joints)
    values, fps = _parse_motion(source, lines[motion_at + 1:], motion_at + 2, width)
    motion, orders = _motion_from_channels(joints, values, fps, position_channels == "replace")
    return (motion, orders) if return_rotation_orders else motion


def _motion_from_channels(
    joints: list[_Joint], values: np.ndarray, fps: float, replace_offsets: bool
) -> tuple[Motion, dict[str, str]]:
    count, frames = len(joints), len(values)
    parents = np.array([j.parent for j in joints])
    offsets = np.array([j.offset for j in joints])
    rest = offsets.copy()
    for k in range(1, count):  # file order is parents-first
        rest[k] += rest[parents[k]]
    skeleton = Skeleton([j.name for j in joints], parents, rest)
    local = rotations.identity((frames, count))
    translation = np.zeros((frames, count, 3))
    orders: dict[str, str] = {}
    column = 0
    for k, joint in enumerate(joints):
        order = "".join(_AXES[c] for c in joint.channels if c in _AXES)
        angle_columns = [column + i for i, c in enumerate(joint.channels) if c in _AXES]
        for i, c in enumerate(joint.channels):
            if c in _POSITIONS:
                axis = _POSITIONS[c]
                # ``translation`` is relative to OFFSET; "replace" makes the channel absolute.
                translation[:, k, axis] = values[:, column + i] - (joint.offset[axis] if replace_offsets else 0.0)
        if order:
            orders[joint.name] = order
            # Upper-case axes are intrinsic in scipy: R = R_axis1 · R_axis2 · R_axis3.
            local[:, k] = Rotation.from_euler(order, values[:, angle_columns], degrees=True).as_quat()
        column += len(joint.channels)
    root_positions = offsets[0] + translation[:, 0]
    motion_offsets = None
    if np.any(translation[:, 1:]):
        motion_offsets = np.broadcast_to(skeleton.offsets(), (frames, count, 3)).copy()
        motion_offsets[:, 1:] += translation[:, 1:]
    return Motion(skeleton, rotations.normalize(local), root_positions, fps, motion_offsets), orders


def _is_end_site(skeleton: Skeleton, joint: int, translated: np.ndarray) -> bool:
    parent = int(skeleton.parents[joint])
    return (
        parent >= 0
        and not skeleton.children(joint)
        and not translated[joint]
        and skeleton.names[joint].startswith(f"{skeleton.names[parent]}_end")
    )


def write_bvh(
    motion: Motion,
    path: str | os.PathLike,
    rotation_order: str | Mapping[str, str] = DEFAULT_ORDER,
    precision: int = 10,
    position_channels: str = "add",
) -> None:
    """Write ``motion`` as a BVH file (atomically).

    Parameters
    ----------
    motion : Motion
    path : str or PathLike
    rotation_order : str or mapping of joint name to str, default ``"ZYX"``
        Euler order of the rotation channels (any permutation of ``"XYZ"``); a mapping
        (e.g. from :func:`read_bvh` with ``return_rotation_orders=True``) gives each
        joint its own order, joints missing from it get :data:`DEFAULT_ORDER`.
    precision : int, default 10
        Significant digits of every number written.
    position_channels : {"add", "replace"}, default "add"
        As :func:`write_bvh_sections`'s (``"replace"``: as Blender and MotionBuilder read them).

    Notes
    -----
    The root gets six channels and a zero OFFSET, so its position channels are the
    absolute root position under either reading of position channels (the rest-pose
    root position is therefore not kept). A non-root joint gets position channels only when
    ``motion.offsets`` moves it away from its rest offset. A leaf called
    ``<Parent>_end`` (as :func:`read_bvh` names End Sites) is written as an End Site;
    any other leaf is a JOINT followed by a zero-length End Site. Joints are written
    depth-first (BVH nests children inside their parent), so a skeleton listed in
    another order reads back re-ordered.
    """
    if position_channels not in ("add", "replace"):
        raise InputError("position_channels", f"must be 'add' or 'replace', got {position_channels!r}")
    translated = np.any(np.abs(_translations(motion)) > 1e-12, axis=0).any(axis=1)
    _write_sections(motion.skeleton, [motion], path, rotation_order, precision, translated,
                    position_channels == "replace")


def write_bvh_sections(
    sections: Iterable[Motion],
    path: str | os.PathLike,
    rotation_order: str | Mapping[str, str] = DEFAULT_ORDER,
    precision: int = 10,
    moving: Iterable[str] = (),
    position_channels: str = "add",
) -> None:
    """Write consecutive Motions of one skeleton as one BVH file, a section at a time.

    The file is what :func:`write_bvh` writes for the sections joined end to end, but
    only one section's frames are held in memory: the rows go to an anonymous temporary
    file and follow the header (whose ``Frames:`` count is known only at the end) into
    the atomically written output. Only the root and the joints named in ``moving``
    have position channels, so every section's ``offsets`` must be None or move only
    those joints from their rest offsets. An exception raised while
    the sections are produced leaves no output (and a previous file intact).

    Parameters
    ----------
    sections : iterable of Motion
        At least one; all with the first one's skeleton (same names, parents and rest
        positions) and frame rate.
    path, rotation_order, precision
        As :func:`write_bvh`.
    moving : iterable of str, default ()
        Names of the non-root joints written with position channels (e.g. the hips
        below a root bone that carries the root motion).
    position_channels : {"add", "replace"}, default "add"
        How the position channels of the ``moving`` joints are written (see the module
        notes; the root's read the same either way): ``"replace"`` writes their whole
        local translation, which is how Blender and MotionBuilder read them.
    """
    if position_channels not in ("add", "replace"):
        raise InputError("position_channels", f"must be 'add' or 'replace', got {position_channels!r}")
    stream = iter(sections)
    first = next(stream, None)
    if first is None:
        raise ValueError("write_bvh_sections needs at least one section")
    translated = np.zeros(first.skeleton.num_joints, dtype=bool)
    translated[[first.skeleton.index(name) for name in moving]] = True
    _write_sections(first.skeleton, itertools.chain([first], stream), path, rotation_order, precision, translated,
                    position_channels == "replace")


def _translations(motion: Motion) -> np.ndarray:
    """Each joint's translation channels ``(F, J, 3)``: its offset from the rest offset,
    and the root's absolute position (the root is written with a zero OFFSET)."""
    if motion.offsets is None:
        translation = np.zeros((motion.num_frames, motion.skeleton.num_joints, 3))
    else:
        translation = motion.offsets - motion.skeleton.offsets()[None]
    translation[:, motion.skeleton.root] = motion.root_positions
    return translation


def _write_sections(skeleton: Skeleton, sections: Iterable[Motion], path: str | os.PathLike,
                    rotation_order: str | Mapping[str, str], precision: int, translated: np.ndarray,
                    replace_offsets: bool = False) -> None:
    """Write the BVH of ``sections`` (Motions of ``skeleton``) with position channels on
    the root and on the joints where ``translated (J,)`` is True (their whole local
    translation with ``replace_offsets``, else relative to the OFFSET)."""
    translated = translated.copy()
    translated[skeleton.root] = True  # (a root that stays at the origin keeps its channels)
    bad = [n for n in skeleton.names if not n.strip() or n != n.strip() or any(c in n for c in "{}\n\r")]
    if bad:
        raise InputError(os.fspath(path), f"BVH cannot hold the joint name {bad[0]!r} (empty, padded, or with braces/newlines)")
    rest_offsets = skeleton.offsets()

    def order_of(name: str) -> str:
        order = rotation_order if isinstance(rotation_order, str) else rotation_order.get(name, DEFAULT_ORDER)
        if sorted(order) != ["X", "Y", "Z"]:
            raise InputError("rotation_order", f"{order!r} for joint {name!r} is not a permutation of XYZ")
        return order

    number = f"%.{precision}g"
    lines = ["HIERARCHY"]
    channels_of: list[tuple[int, str | None]] = []  # (joint, None: position | Euler order), in file order

    def emit(joint: int, depth: int) -> None:
        pad = "\t" * depth
        name = skeleton.names[joint]
        keyword = "ROOT" if joint == skeleton.root else "JOINT"
        lines.extend([f"{pad}{keyword} {name}", f"{pad}{{"])
        offset = np.zeros(3) if joint == skeleton.root else rest_offsets[joint]
        lines.append(f"{pad}\tOFFSET " + " ".join(number % v for v in offset))
        order = order_of(name)
        channels = [f"{a}position" for a in "XYZ"] if translated[joint] else []
        channels += [f"{a}rotation" for a in order]
        lines.append(f"{pad}\tCHANNELS {len(channels)} " + " ".join(channels))
        if translated[joint]:
            channels_of.append((joint, None))
        channels_of.append((joint, order))
        children = skeleton.children(joint)
        for child in children:
            if _is_end_site(skeleton, child, translated):
                inner = pad + "\t"
                lines.extend([f"{inner}End Site", f"{inner}{{",
                              f"{inner}\tOFFSET " + " ".join(number % v for v in rest_offsets[child]),
                              f"{inner}}}"])
            else:
                emit(child, depth + 1)
        if not children:
            inner = pad + "\t"
            lines.extend([f"{inner}End Site", f"{inner}{{", f"{inner}\tOFFSET 0 0 0", f"{inner}}}"])
        lines.append(f"{pad}}}")

    emit(skeleton.root, 0)
    row_format = " ".join([number] * (3 * len(channels_of)))
    frames, fps = 0, None
    with atomic_output(path) as tmp, tempfile.TemporaryFile("w+", encoding="utf-8") as rows:
        for motion in sections:
            same = (motion.skeleton is skeleton or (motion.skeleton.names == skeleton.names
                    and np.array_equal(motion.skeleton.parents, skeleton.parents)
                    and np.allclose(motion.skeleton.rest_positions, skeleton.rest_positions)))
            if not same or (fps is not None and motion.fps != fps):
                raise ValueError("BVH sections must share one skeleton and one frame rate")
            translation = _translations(motion)
            if np.any(np.abs(translation[:, ~translated]) > 1e-12):
                raise ValueError("a BVH section moves a joint written without position channels")
            if replace_offsets:
                translation[:, skeleton.parents >= 0] += rest_offsets[skeleton.parents >= 0]
            fps = motion.fps
            columns = []
            with warnings.catch_warnings():
                # Gimbal lock only makes the angle split ambiguous; the rotation is exact.
                warnings.simplefilter("ignore", UserWarning)
                for joint, order in channels_of:
                    columns.append(translation[:, joint] if order is None else
                                   Rotation.from_quat(motion.rotations[:, joint]).as_euler(order, degrees=True))
            table = np.concatenate(columns, axis=1)
            rows.writelines(row_format % tuple(row) + "\n" for row in table)
            frames += motion.num_frames
        lines.extend(["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / fps:.10g}"])
        rows.seek(0)
        with open(tmp, "w", encoding="utf-8") as out:
            out.write("\n".join(lines) + "\n")
            shutil.copyfileobj(rows, out)
