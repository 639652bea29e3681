"""Small helpers shared by the text-format readers (BVH, RigNet, TGF, skeleton JSON)."""
from __future__ import annotations

import math
import os
from pathlib import Path

from animacy.errors import InputError


def read_text(path: str | os.PathLike) -> str:
    """The UTF-8 text of ``path``; InputError when it is missing, unreadable or binary."""
    source = os.fspath(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(source, "file not found") from None
    except IsADirectoryError:
        raise InputError(source, "is a folder, not a file") from None
    except OSError as err:
        raise InputError(source, f"cannot read the file ({err.strerror or err})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(source, "is not a text file (not UTF-8)") from None
    if "\x00" in text:
        raise InputError(source, "is not a text file (contains NUL bytes)")
    return text


def finite_number(source: str, line: int, text: str, what: str) -> float:
    """``float(text)``; InputError naming ``source`` and ``line`` when it is not a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise InputError(source, f"line {line}: {what} is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise InputError(source, f"line {line}: {what} is not finite: {text!r}")
    return value
