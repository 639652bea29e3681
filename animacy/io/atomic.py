"""Atomic output files: write to a temporary file beside the target, rename on success.

A command killed half-way (error, SIGINT, SIGTERM) never leaves a partial file, and a
previous file at the same path stays intact.
"""
from __future__ import annotations

import contextlib
import errno
import os
import signal
import tempfile
from pathlib import Path
from typing import Iterator

from animacy.errors import InputError

#: Errors of writing that are about the output location (full, read-only, not allowed),
#: reported as one-line InputErrors naming the output.
_PLACE_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG, errno.EISDIR}
#: The signals a user stops a command with.
_INTERRUPTS = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path to write; on clean exit it replaces ``path`` atomically.

    The temporary file lives in the same folder (so the rename cannot cross file
    systems) and keeps the target's suffix (so writers that dispatch on the suffix
    still work). On any exception, including KeyboardInterrupt and SystemExit, the
    temporary file is removed and ``path`` is left untouched. A folder that cannot be
    made or written, a full disk or a read-only file system raise InputError naming
    ``path``.
    """
    target = Path(path)
    tmp = None
    # Ctrl-C or SIGTERM between creating the temporary file and entering the clean-up
    # below would leave it behind: hold them until then (they are raised at the unblock).
    held = signal.pthread_sigmask(signal.SIG_BLOCK, _INTERRUPTS)
    try:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp_name = tempfile.mkstemp(
                prefix=f".{target.stem}.", suffix=f".partial{target.suffix}", dir=target.parent
            )
        except OSError as err:
            raise InputError(target, f"cannot write to the folder {target.parent}: {err.strerror or err}") from None
        tmp = Path(tmp_name)
        os.close(fd)
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
        yield tmp
        # mkstemp creates 0600; give the output the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException as err:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        signal.pthread_sigmask(signal.SIG_SETMASK, held)  # a no-op once the yield was reached
        if isinstance(err, OSError) and err.errno in _PLACE_ERRORS:
            raise InputError(target, f"cannot write: {err.strerror}") from None
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through :func:`atomic_output`."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_output`."""
    write_bytes_atomic(path, text.encode("utf-8"))
