"""Correspondence maps between the human schema and a character skeleton (``MAP.json``).

Format::

    {"pairs": [["left_wrist", "joint_12"], ["head", "joint_9"], ...], "keyframe": 0}

Each pair joins a human schema joint (:data:`animacy.human.JOINTS`) to a character
joint: the human chain ending at the human joint drives the character chain ending at
the character joint (each chain starting at its nearest mapped or branching ancestor).
One human joint may drive several character chains (a butterfly's two wing pairs); a
character joint takes at most one human joint. ``keyframe`` is the video frame whose
human pose corresponds to the character's rest pose.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from animacy import human
from animacy.errors import InputError
from animacy.io.atomic import write_text_atomic
from animacy.skeleton import Skeleton


def validate_pairs(pairs, skeleton: Skeleton | None = None, source: str | os.PathLike = "map") -> list[tuple[str, str]]:
    """Check a list of correspondences and return it as ``[(human, character), …]``.

    Parameters
    ----------
    pairs : iterable of 2-sequences of str
    skeleton : Skeleton, optional
        The character skeleton; when given, character joints must exist in it and
        may not be its root.
    source : str or PathLike
        Named in error messages (the map file).

    Raises
    ------
    InputError
        Malformed pairs, unknown human or character joints, the human pelvis (it always
        drives the character's root), duplicate pairs, a character joint mapped twice.
    """
    source = os.fspath(source)
    if not isinstance(pairs, (list, tuple)) or not pairs:
        raise InputError(source, "'pairs' must be a non-empty list of [human_joint, character_joint]")
    out: list[tuple[str, str]] = []
    seen: dict[str, str] = {}
    for i, pair in enumerate(pairs):
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            raise InputError(source, f"pair {i} is not a [human_joint, character_joint] pair of names: {pair!r}")
        h, c = pair
        if h not in human.JOINTS:
            raise InputError(source, f"pair {i}: unknown human joint {h!r} (expected one of {', '.join(human.JOINTS)})")
        if h == "pelvis":
            raise InputError(source, f"pair {i}: the pelvis cannot be mapped (it always drives the character's root)")
        if skeleton is not None:
            if c not in skeleton.names:
                raise InputError(source, f"pair {i}: the character has no joint {c!r}")
            if skeleton.names.index(c) == skeleton.root:
                raise InputError(source, f"pair {i}: {c!r} is the character's root, which follows the pelvis")
        if (h, c) in out:
            raise InputError(source, f"pair {i}: duplicate pair [{h!r}, {c!r}]")
        if c in seen:
            raise InputError(source, f"pair {i}: character joint {c!r} is already mapped to {seen[c]!r}")
        seen[c] = h
        out.append((h, c))
    return out


def read_map(path: str | os.PathLike, skeleton: Skeleton | None = None) -> tuple[list[tuple[str, str]], int | None]:
    """Read ``MAP.json``; returns ``(pairs, keyframe)`` (see :func:`validate_pairs`);
    ``keyframe`` is None when the file gives none (the caller's default applies)."""
    source = os.fspath(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(source, "file not found") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(source, f"not valid JSON ({err.__class__.__name__})") from None
    if not isinstance(data, dict) or "pairs" not in data:
        raise InputError(source, 'expected an object {"pairs": [[human, character], ...], "keyframe": N}')
    keyframe = data.get("keyframe")
    if keyframe is not None and (not isinstance(keyframe, int) or isinstance(keyframe, bool) or keyframe < 0):
        raise InputError(source, f"'keyframe' must be a non-negative whole number, got {keyframe!r}")
    return validate_pairs(data["pairs"], skeleton, source), keyframe


def write_map(path: str | os.PathLike, pairs, keyframe: int = 0) -> None:
    """Write ``MAP.json`` atomically, one pair a line so that a person can edit it."""
    checked = validate_pairs(pairs, None, path)
    lines = ",\n".join(f"    {json.dumps(list(p))}" for p in checked)
    write_text_atomic(path, f'{{\n  "pairs": [\n{lines}\n  ],\n  "keyframe": {int(keyframe)}\n}}\n')
