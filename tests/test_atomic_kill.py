"""Killing a command never leaves a partial output (issue 10, part 3).

Real ``animacy`` commands writing large outputs are interrupted with SIGINT or SIGTERM,
either at a random time or just after their temporary ``.<stem>.*.partial<suffix>``
file appears (i.e. while the output is being written). Afterwards there is no
temporary file left, and each output path holds either the previous file, byte for
byte, or (only when the command finished before the signal) a complete new one.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PREVIOUS = b"previous output, must survive\n"


def _partials(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if ".partial" in p.name]


#: ``python -m animacy.cli`` as a terminal runs it, Ctrl-C raising KeyboardInterrupt: a test
#: run started in the background by a non-interactive shell inherits SIGINT ignored, and
#: Python then installs no handler for it (the command would run to its end).
_CLI_WITH_CTRL_C = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
                    "sys.argv[0] = 'animacy'; runpy.run_module('animacy.cli', run_name='__main__', alter_sys=True)")


def interrupt(argv: list[str], folder: Path, outputs: list[Path], sig: int, when: str, delay: float) -> subprocess.CompletedProcess:
    """Run ``animacy argv`` and send ``sig`` after ``delay`` s (``when="random"``) or
    ``delay`` s after a temporary output appears (``when="writing"``); returns the run."""
    for path in outputs:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(PREVIOUS)
    proc = subprocess.Popen([sys.executable, "-c", _CLI_WITH_CTRL_C, *argv], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        if when == "writing":
            deadline = time.monotonic() + 300
            while not _partials(folder) and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.002)
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def check_intact(result: subprocess.CompletedProcess, folder: Path, outputs: list[Path], valid) -> str:
    """No temporary files; every output is the previous one byte for byte, or a complete
    new one (``valid(path)`` passes): after success, or when the signal came after the
    file was committed. Returns ``"kept"``, ``"finished"`` or ``"committed, then interrupted"``."""
    assert not _partials(folder), f"temporary files left: {_partials(folder)}\n{result.stderr}"
    if result.returncode == 0:
        for path in outputs:
            valid(path)
        return "finished"
    # 130 = KeyboardInterrupt handled, 128+15 = SIGTERM via SystemExit, -N = killed before the
    # handler was installed, 1 = KeyboardInterrupt while Python was still importing the CLI.
    assert result.returncode in (130, 128 + signal.SIGTERM, -signal.SIGINT, -signal.SIGTERM, 1), result
    if result.returncode == 1:
        assert result.stderr.rstrip().endswith("KeyboardInterrupt"), result.stderr
    kept = [path.read_bytes() == PREVIOUS for path in outputs]
    for path, same in zip(outputs, kept):
        if not same:
            valid(path)  # replaced: then it must be the complete new file
    return "kept" if all(kept) else "committed, then interrupted"


@pytest.fixture(scope="module")
def big_mesh(tmp_path_factory) -> Path:
    """A 327 680-face sphere as binary PLY (its OBJ is ~20 MB of text)."""
    import trimesh

    path = tmp_path_factory.mktemp("mesh") / "sphere.ply"
    trimesh.creation.icosphere(subdivisions=7).export(path)
    return path


def _valid_obj(path: Path) -> None:
    from animacy.io.mesh import load_mesh

    assert len(load_mesh(path)[1]) == 327_680


TRIALS = [  # (signal, when, delay seconds)
    (signal.SIGINT, "writing", 0.0),
    (signal.SIGTERM, "writing", 0.05),
    (signal.SIGTERM, "random", None),
    (signal.SIGINT, "random", None),
]


@pytest.mark.parametrize("sig,when,delay", TRIALS, ids=[f"{s.name}-{w}" for s, w, _ in TRIALS])
def test_interrupted_convert_keeps_the_previous_output(big_mesh, tmp_path, sig, when, delay):
    rng = np.random.default_rng([int(sig), len(when)])
    delay = float(rng.uniform(0.5, 4.0)) if delay is None else delay
    target = tmp_path / "out" / "sphere.obj"
    result = interrupt(["convert", str(big_mesh), str(target)], tmp_path / "out", [target], sig, when, delay)
    print(f"{sig.name} {when} +{delay:.2f}s: exit {result.returncode}")
    check_intact(result, tmp_path / "out", [target], _valid_obj)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_synth_keeps_the_previous_clip(tmp_path, sig):
    """``synth`` streams its video into the temporary file frame by frame."""
    out = tmp_path / "clip"
    outputs = [out / "video.mp4", out / "truth.json"]
    result = interrupt(["synth", "walk", "-o", str(out), "--size", "160x120", "--seconds", "120"],
                       tmp_path, outputs, sig, "writing", 0.5)
    assert check_intact(result, tmp_path, outputs, lambda p: None) == "kept"


@pytest.mark.slow
def test_signal_at_random_points_of_many_runs(big_mesh, tmp_path):
    """Twelve runs, each interrupted at a random moment from start-up to the end of writing."""
    rng = np.random.default_rng(7)
    outcomes = []
    for k in range(12):
        sig = [signal.SIGINT, signal.SIGTERM][k % 2]
        target = tmp_path / f"run{k}" / "sphere.obj"
        delay = float(rng.uniform(0.0, 6.0))
        result = interrupt(["convert", str(big_mesh), str(target)], target.parent, [target], sig, "random", delay)
        outcomes.append(check_intact(result, target.parent, [target], _valid_obj))
    print("outcomes:", outcomes)
