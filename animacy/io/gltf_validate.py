"""Run the Khronos glTF-Validator on a file.

The validator is the official one (npm package ``gltf-validator``, Dart compiled to JS),
driven by the small node script ``tools/gltf_validate.mjs``. Install it once with::

    cd tools && npm ci
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

from animacy.errors import AnimacyError, InputError

#: ``tools/`` of the repository (the validator is a development tool, not package data).
TOOLS_DIR = Path(__file__).resolve().parents[2] / "tools"
SCRIPT = TOOLS_DIR / "gltf_validate.mjs"

SEVERITY_NAMES = {0: "error", 1: "warning", 2: "info", 3: "hint"}


class ValidatorUnavailable(AnimacyError):
    """node, the validator script or the npm package is missing."""


def validate_gltf(path: str | os.PathLike, timeout: float = 120.0) -> dict:
    """Validate a ``.glb`` or ``.gltf`` file with the Khronos glTF-Validator.

    Parameters
    ----------
    path : str or PathLike
        The file; a ``.gltf`` may reference external buffers beside it.
    timeout : float, default 120
        Seconds before the validator run is abandoned.

    Returns
    -------
    dict
        ``errors``, ``warnings``, ``infos``, ``hints`` (int counts), ``messages`` (list of
        dicts with ``code``, ``severity`` ("error", "warning", "info", "hint"),
        ``message`` and ``pointer``), ``validator_version`` and ``truncated``.

    Raises
    ------
    InputError
        When the file is missing or the validator cannot parse it at all.
    ValidatorUnavailable
        When node or the ``gltf-validator`` package is not installed.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    node = shutil.which("node")
    if node is None:
        raise ValidatorUnavailable("glTF-Validator needs node (Node.js 18+), which is not on PATH")
    if not SCRIPT.is_file():
        raise ValidatorUnavailable(f"glTF-Validator script not found at {SCRIPT}")
    if not (TOOLS_DIR / "node_modules" / "gltf-validator").is_dir():
        raise ValidatorUnavailable(f"the npm package gltf-validator is not installed: run `cd {TOOLS_DIR} && npm ci`")
    try:
        done = subprocess.run(
            [node, str(SCRIPT), str(path)], capture_output=True, text=True, timeout=timeout, check=False
        )
    except subprocess.TimeoutExpired:
        raise InputError(path, f"glTF-Validator did not finish within {timeout:g} s") from None
    if done.returncode != 0:
        raise InputError(path, (done.stderr.strip() or "glTF-Validator failed").splitlines()[-1])
    report = json.loads(done.stdout)
    return {
        "errors": int(report["numErrors"]),
        "warnings": int(report["numWarnings"]),
        "infos": int(report["numInfos"]),
        "hints": int(report["numHints"]),
        "truncated": bool(report["truncated"]),
        "validator_version": report["validatorVersion"],
        "messages": [
            {
                "code": m["code"],
                "severity": SEVERITY_NAMES.get(m["severity"], str(m["severity"])),
                "message": m["message"],
                "pointer": m["pointer"],
            }
            for m in report["messages"]
        ],
    }


def summary(report: dict) -> str:
    """One line: ``0 errors, 1 warnings, 0 infos (CODE, CODE)`` for a :func:`validate_gltf` report."""
    codes = sorted({m["code"] for m in report["messages"] if m["severity"] in ("error", "warning")})
    tail = f" ({', '.join(codes)})" if codes else ""
    return f"{report['errors']} errors, {report['warnings']} warnings, {report['infos']} infos{tail}"
