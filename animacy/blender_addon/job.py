"""The ``animacy animate`` subprocess and its progress (no ``bpy``: Blender's Python and
the tests both import this).

animacy runs with ``--progress-lines``, so its output (stdout and stderr merged) has one
``stage: NAME`` line when a stage starts and ``progress: DONE/TOTAL WHAT`` lines inside
long stages (the track stage); a failure ends with one ``error: ...`` line.
"""
from __future__ import annotations

import collections
import os
import re
import shutil
import subprocess
import threading

#: Share of an ``animate`` run's wall time per stage (a 3.3 s clip with a 300-vertex mesh
#: and a 10 s clip with a 20k-face mesh both spend ~80 % tracking); stages not listed
#: (``preview``, stages a later animacy adds) count as :data:`OTHER_STAGE_SHARE`.
STAGE_SHARES = {"track": 0.80, "lift": 0.06, "skeleton": 0.07, "skin": 0.02, "map": 0.01, "transfer": 0.01, "write": 0.03}
OTHER_STAGE_SHARE = 0.02

_PROGRESS = re.compile(r"progress: (\d+)/(\d+) (\S+)")


class RunProgress:
    """What an animacy run has reported so far, from its output lines."""

    def __init__(self) -> None:
        self.done_stages: list[str] = []
        self.stage = ""
        self.stage_fraction = 0.0
        self.tail: collections.deque[str] = collections.deque(maxlen=40)
        self.error = ""

    def feed(self, line: str) -> None:
        """Take one output line."""
        line = line.rstrip()
        if not line:
            return
        self.tail.append(line)
        if line.startswith("stage: "):
            self._enter(line[len("stage: "):].strip(), 0.0)
        elif match := _PROGRESS.match(line):
            done, total, stage = int(match[1]), int(match[2]), match[3]
            self._enter(stage, done / total if total else 0.0)
        elif line.startswith("error:"):
            self.error = line

    def _enter(self, stage: str, fraction: float) -> None:
        if stage != self.stage:
            if self.stage:
                self.done_stages.append(self.stage)
            self.stage = stage
        self.stage_fraction = min(max(fraction, 0.0), 1.0)

    @property
    def fraction(self) -> float:
        """Estimated share of the run done, 0 to 1 (weighted by :data:`STAGE_SHARES`)."""
        share = lambda stage: STAGE_SHARES.get(stage, OTHER_STAGE_SHARE)  # noqa: E731
        done = sum(share(stage) for stage in self.done_stages)
        if self.stage:
            done += share(self.stage) * self.stage_fraction
        return min(done / sum(STAGE_SHARES.values()), 1.0)


def animacy_command(executable: str, video: str, character: str, output: str, transfer: str = "",
                    rerig: bool = False) -> list[str]:
    """The ``animacy animate`` command line: ``transfer`` ('' for animacy's default mode)
    goes to ``--transfer``, ``rerig`` to ``--rerig``.

    Raises
    ------
    FileNotFoundError
        ``executable`` is neither a file nor a command on PATH.
    """
    found = shutil.which(executable) if os.sep not in executable else (executable if os.path.isfile(executable) else None)
    if found is None:
        raise FileNotFoundError(f"animacy command not found: {executable!r} (set its path in the add-on's preferences)")
    command = [found, "--progress-lines", "animate", video, character, "-o", output]
    if transfer:
        command += ["--transfer", transfer]
    if rerig:
        command.append("--rerig")
    return command


class AnimacyJob:
    """One running animacy command; a thread reads its output into :attr:`progress`, so
    polling never blocks Blender."""

    def __init__(self, command: list[str]) -> None:
        self.command = command
        self.progress = RunProgress()
        # No colours, no terminal width: plain lines whatever the user's environment says.
        env = dict(os.environ, NO_COLOR="1", TERM="dumb", COLUMNS="200")
        self.process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True, encoding="utf-8", errors="replace",
                                        env=env)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.progress.feed(line)
        self.process.stdout.close()

    def poll(self) -> int | None:
        """The exit code, or None while it runs (and its output is still being read)."""
        if self.process.poll() is None or self._reader.is_alive():
            return None
        return self.process.returncode

    def wait(self) -> int:
        """Block until it ends; the exit code."""
        self.process.wait()
        self._reader.join()
        return self.process.returncode

    def cancel(self) -> None:
        """Stop it: SIGTERM (animacy removes its partial outputs), SIGKILL after 5 s."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
        self.wait()

    def failure(self) -> str:
        """Why it failed: its ``error:`` line, else the last lines of its output."""
        return self.progress.error or "\n".join(list(self.progress.tail)[-5:]) or f"exit code {self.process.returncode}"
