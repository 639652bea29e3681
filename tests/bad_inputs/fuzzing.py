"""Hypothesis strategies and targets for fuzzing the readers (issue 10, part 2).

Each target reads a file the way the CLI does; the contract is that only the project's
own error type (:class:`animacy.errors.AnimacyError`, i.e. ``InputError``) may escape.
Inputs are valid seed files mutated token by token (so the fuzzer gets past the first
line and into the deep checks), raw bytes, raw text and, for the JSON readers,
arbitrary JSON values shaped like the real thing.

Used by ``tests/test_fuzz.py`` (a small sample in the default run) and ``bench/fuzz.py``
(≥ 10 000 cases per reader).
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Callable

from hypothesis import strategies as st

from animacy.errors import AnimacyError

# ----------------------------------------------------------------------------- seed files
BVH_SEED = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0 0.5 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 0 0.2 0
      }
    }
  }
  JOINT Leg
  {
    OFFSET 0.2 -1 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 1 0 10 20 30 1 2 3 4 5 6 0 0 0 5 5 5
0.1 1 0 11 21 31 1 2 3 4 5 6 0 0 0 6 6 6
"""

OBJ_SEED = """# a tetrahedron with a quad-split face, normals and texture coordinates
v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
vt 0 0
vn 0 0 1
f 1/1/1 2/1/1 3/1/1
f 1 2 4
f -4 -2 -1
f 2 3 4 1
"""

RIG_SEED = """joints root 0 0.5 0
joints spine 0 1.0 0
joints head 0 1.5 0
joints arm 0.3 1.2 0
root root
hier root spine
hier spine head
hier spine arm
skin 0 root 1.0
skin 1 root 0.5 spine 0.5
skin 2 spine 0.25 head 0.75
skin 3 arm 1.0
"""

TGF_SEED = """1 0 0.5 0
2 0 1.0 0
3 0 1.5 0
4 0.3 1.2 0
#
1 2 1 0 0 0
2 3 1 0 0 0
2 4 1 0 0 0
#
1 3
"""

MAP_SEED = '{"pairs": [["left_wrist", "hand_l"], ["right_wrist", "hand_r"], ["head", "head"]], "keyframe": 3}'

SKELETON_JSON_SEED = json.dumps({"joints": [
    {"name": "root", "parent": None, "position": [0, 0.5, 0]},
    {"name": "spine", "parent": "root", "position": [0, 1.0, 0]},
    {"name": "head", "parent": "spine", "position": [0, 1.5, 0]},
]})

TRACK_SEED = json.dumps({
    "fps": 30, "width": 64, "height": 48, "joints": ["pelvis", "head"],
    "frames": [
        {"time": 0.0, "detected": True, "keypoints2d": [[1, 2, 0.9], [3, 4, 0.8]]},
        {"time": 0.033, "detected": False, "interpolated": True, "keypoints2d": [[1, 2, 0.9], [3, 4, 0.8]],
         "joints3d": [[0, 0, 1], [0, 0.5, 1]]},
    ],
})

#: Tokens that mean something to one of the formats, or are numerically nasty.
INTERESTING = [
    "", "0", "1", "-1", "2", "3", "6", "9", "-0", "1e309", "-1e309", "nan", "NaN", "inf", "-inf", "1e-320",
    "999999999999", "4294967296", "0x10", "1_000", "½", "١", "\x00", "\ufeff", "é", "{", "}", "[", "]", ",",
    ":", "\"", "null", "true", "ROOT", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "MOTION", "HIERARCHY",
    "Frames:", "Frame", "Time:", "Xposition", "Zrotation", "Wrotation", "v", "vt", "vn", "f", "o", "g",
    "1/1/1", "1//1", "/", "-5", "joints", "root", "hier", "skin", "#", "pelvis", "left_wrist", "head",
    "pairs", "keyframe", "name", "parent", "position", "frames", "keypoints2d", "detected", "time",
]


def _tokens(text: str) -> list[str]:
    """``text`` split into words and the whitespace between them (joining gives it back)."""
    import re

    return re.findall(r"\s+|[^\s]+", text)


@st.composite
def mutated(draw, seed: str, max_ops: int = 6) -> str:
    """``seed`` with 1..max_ops token edits: delete, duplicate, replace, insert, swap lines, truncate."""
    tokens = _tokens(seed)
    for _ in range(draw(st.integers(1, max_ops))):
        op = draw(st.sampled_from(["delete", "duplicate", "replace", "insert", "swap_lines", "truncate", "number"]))
        if not tokens:
            break
        i = draw(st.integers(0, len(tokens) - 1))
        if op == "delete":
            del tokens[i]
        elif op == "duplicate":
            tokens.insert(i, tokens[i])
        elif op == "replace":
            tokens[i] = draw(st.sampled_from(INTERESTING) | st.text(max_size=8))
        elif op == "insert":
            tokens.insert(i, draw(st.sampled_from([" ", "\n", "\t", "\r\n"])) + draw(st.sampled_from(INTERESTING)))
        elif op == "number":
            tokens[i] = repr(draw(st.floats(allow_nan=True, allow_infinity=True) | st.integers(-2**70, 2**70)))
        elif op == "swap_lines":
            lines = "".join(tokens).split("\n")
            a, b = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            lines[a], lines[b] = lines[b], lines[a]
            tokens = _tokens("\n".join(lines))
        else:
            tokens = tokens[:i]
    return "".join(tokens)


def json_like(seed: str) -> st.SearchStrategy:
    """Arbitrary JSON values, with the seed's keys at the top of objects now and then."""
    keys = sorted({k for k in _keys(json.loads(seed))})
    scalars = st.none() | st.booleans() | st.integers(-2**65, 2**65) | st.floats(allow_nan=False) | st.text(max_size=10) \
        | st.sampled_from(INTERESTING)
    return st.recursive(
        scalars,
        lambda inner: st.lists(inner, max_size=5)
        | st.dictionaries(st.sampled_from(keys) | st.text(max_size=6), inner, max_size=6),
        max_leaves=30,
    ).map(json.dumps)


def _keys(value) -> list[str]:
    if isinstance(value, dict):
        return list(value) + [k for v in value.values() for k in _keys(v)]
    if isinstance(value, list):
        return [k for v in value for k in _keys(v)]
    return []


def file_contents(seed: str, json_seed: bool = False) -> st.SearchStrategy:
    """Bytes to write: mostly mutated seeds, also raw text, raw bytes (and JSON values)."""
    options = [mutated(seed).map(lambda t: t.encode("utf-8", "surrogatepass")),
               st.text(max_size=200).map(lambda t: t.encode("utf-8", "surrogatepass")),
               st.binary(max_size=200)]
    if json_seed:
        options.insert(1, json_like(seed).map(str.encode))
    return st.one_of(*options)


# ----------------------------------------------------------------------------- targets
def _read_bvh(path: Path) -> None:
    from animacy.io.bvh import read_bvh

    read_bvh(path)


def _read_obj(path: Path) -> None:
    from animacy.io.mesh import load_mesh

    load_mesh(path)


def _read_rig(path: Path) -> None:
    from animacy.io.rignet import read_rig_txt

    read_rig_txt(path)


def _read_tgf(path: Path) -> None:
    from animacy.io.tgf import read_tgf

    read_tgf(path)


def _read_map(path: Path) -> None:
    from animacy.retarget.mapping import read_map
    from animacy.skeleton import Skeleton

    read_map(path)
    character = Skeleton(["root", "hand_l", "hand_r", "head"], [-1, 0, 0, 0], [[0, 1, 0], [1, 1, 0], [-1, 1, 0], [0, 2, 0]])
    read_map(path, character)


def _read_skeleton_json(path: Path) -> None:
    from animacy.io.skeleton_json import read_skeleton_json

    read_skeleton_json(path)


def _read_gltf(path: Path) -> None:
    import warnings

    from animacy.io.gltf import read_gltf
    from animacy.io.mesh import load_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # warnings about the file are allowed; exceptions are not
        load_mesh(path)
        read_gltf(path)


def _gltf_seed() -> str:
    """A skinned 2-joint tube written by our own writer, as glTF JSON with embedded buffers."""
    import tempfile as _tempfile

    from bad_inputs.corpus import _rig_gltf_json

    with _tempfile.TemporaryDirectory() as folder:
        return json.dumps(_rig_gltf_json(Path(folder)))


def _read_track(path: Path) -> None:
    from animacy.io.posetrack_json import read_posetrack

    read_posetrack(path)


#: name: (reader, file suffix, seed, seed is JSON)
TARGETS: dict[str, tuple[Callable[[Path], None], str, str, bool]] = {
    "bvh": (_read_bvh, ".bvh", BVH_SEED, False),
    "obj (load_mesh)": (_read_obj, ".obj", OBJ_SEED, False),
    "rignet txt": (_read_rig, ".txt", RIG_SEED, False),
    "tgf": (_read_tgf, ".tgf", TGF_SEED, False),
    "map json": (_read_map, ".json", MAP_SEED, True),
    "skeleton json": (_read_skeleton_json, ".json", SKELETON_JSON_SEED, True),
    "tracking json": (_read_track, ".json", TRACK_SEED, True),
    "gltf json": (_read_gltf, ".gltf", _gltf_seed(), True),
}


class Tally:
    """Counts of outcomes over a fuzzing run."""

    def __init__(self) -> None:
        self.cases = self.accepted = self.refused = 0

    def __repr__(self) -> str:
        return f"Tally(cases={self.cases}, accepted={self.accepted}, refused={self.refused})"


def check_reader(name: str, data: bytes, folder: str, tally: Tally | None = None) -> None:
    """Write ``data`` to a file and read it with target ``name``; anything but an
    AnimacyError propagates (the fuzzing failure)."""
    reader, suffix, _, _ = TARGETS[name]
    fd, tmp = tempfile.mkstemp(suffix=suffix, dir=folder)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        try:
            reader(Path(tmp))
            outcome = "accepted"
        except AnimacyError as err:
            assert str(err).strip() and "\n" not in str(err), f"error message is not one line: {err!r}"
            outcome = "refused"
        if tally is not None:
            tally.cases += 1
            setattr(tally, outcome, getattr(tally, outcome) + 1)
    finally:
        os.unlink(tmp)
