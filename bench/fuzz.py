"""Fuzz every reader with hypothesis: ≥ 10 000 cases each; only InputError may escape.

    .venv/bin/python bench/fuzz.py [--cases 10000] [--only bvh]

Prints one row per reader: cases run, accepted (read without error), refused (one-line
InputError), escapes (anything else; the first is shown, shrunk, with its input), time.
Exit code 1 when any reader let another exception escape. The process runs under a
3 GB address-space limit and each case under a 5 s deadline, so that a memory or time
bomb (a few bytes that make a reader allocate or loop in proportion to a number in the
file) shows up as an escape (MemoryError, DeadlineExceeded) instead of stalling.
"""
from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis.errors import HypothesisWarning  # noqa: E402

from bad_inputs.fuzzing import TARGETS, Tally, check_reader, file_contents  # noqa: E402


def fuzz(name: str, cases: int, folder: str) -> tuple[Tally, str | None, float]:
    _, _, seed, is_json = TARGETS[name]
    tally = Tally()

    @settings(max_examples=cases, deadline=5000, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(data=file_contents(seed, is_json))
    def run(data):
        check_reader(name, data, folder, tally)

    start = time.perf_counter()
    failure = None
    try:
        run()
    except Exception:  # a reader let a non-project exception escape: report it shrunk
        failure = traceback.format_exc(limit=-3)
    return tally, failure, time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000)
    parser.add_argument("--only", choices=list(TARGETS), action="append")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=HypothesisWarning)  # "overly large repr" of big inputs
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, resource.getrlimit(resource.RLIMIT_AS)[1]))
    failures = 0
    print(f"{'reader':16s} {'cases':>7s} {'accepted':>9s} {'refused':>8s} {'escapes':>8s} {'seconds':>8s}")
    with tempfile.TemporaryDirectory() as folder:
        for name in args.only or TARGETS:
            tally, failure, seconds = fuzz(name, args.cases, folder)
            print(f"{name:16s} {tally.cases:7d} {tally.accepted:9d} {tally.refused:8d} {int(failure is not None):8d} {seconds:8.1f}",
                  flush=True)
            if failure:
                failures += 1
                print(failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
