"""The project's own error types.

Every reader and every stage raises :class:`InputError` for bad input, naming the file
(or the argument) and the problem; the CLI prints it as one line and exits with code 2.
Anything else escaping is a bug.
"""
from __future__ import annotations

import os


class AnimacyError(Exception):
    """Base class of every error animacy raises on purpose."""


class InputError(AnimacyError):
    """Bad input: a file or argument that cannot be used.

    Parameters
    ----------
    source : str or os.PathLike or None
        The file (or argument name) at fault; shown first in the message.
    problem : str
        What is wrong, in words a user can act on.
    """

    def __init__(self, source: str | os.PathLike | None, problem: str):
        self.source = None if source is None else os.fspath(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}" if self.source else problem)
