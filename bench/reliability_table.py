"""The bad-input table of issue 10: every row of ``tests/test_reliability.py``, slow rows
included, with what the user saw.

    .venv/bin/python bench/reliability_table.py [--fast] [--markdown]

Columns: kind, command, expected outcome, observed (PASS / FAIL / XFAIL with the
reason), exit code, seconds, and the first error or warning line on stderr.
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import test_reliability as rel  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fast", action="store_true", help="skip the rows marked slow")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    cases = [c for c in rel.CASES if not (args.fast and c.slow)]
    failures = 0
    with tempfile.TemporaryDirectory() as folder:
        runner = rel.Runner(Path(folder))
        runner.submit(cases)
        rows = []
        for case in cases:
            result = runner.result(case)
            seconds = runner.seconds[case]
            try:
                rel.assert_outcome(case, runner.make(case.kind), runner.out_dir(case), result)
                observed = "PASS"
            except AssertionError as err:
                observed = "FAIL"
                failures += 1
                print(f"FAIL {case.id}: {str(err).splitlines()[0]}", file=sys.stderr)
            said = [line for line in result.stderr.splitlines() if line.startswith(("error:", "warning:"))]
            line = re.sub(re.escape(folder) + r"/\S*/", "", said[0] if said else "")[:110]
            command = " ".join(a.split("/")[-1] if "{" in a else a for a in case.argv)
            rows.append((case.kind, command, case.expect, observed, result.returncode, seconds, line))
        runner.close()
    if args.markdown:
        print("| kind | command | expected | observed | exit | s | stderr |\n|---|---|---|---|---|---|---|")
        for kind, command, expect, observed, code, seconds, line in rows:
            print(f"| {kind} | `{command}` | {expect} | {observed} | {code} | {seconds:.1f} | {line} |")
    else:
        for kind, command, expect, observed, code, seconds, line in rows:
            print(f"{kind[:38]:38s} {command[:44]:44s} {expect:5s} {observed:5s} {code:3d} {seconds:6.1f}  {line}")
    print(f"{len(rows)} rows over {len({r[0] for r in rows})} kinds; {failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
