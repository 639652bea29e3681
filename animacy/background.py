"""Overlapping a loop's producer and consumer with its body: two small thread helpers,
and :func:`one_blas_thread` for loops of small matrix products.

Decoding (PyAV), encoding (PyAV/x264), OpenCV drawing and llvmpipe's rasteriser run
without holding the GIL, so a frame loop that decodes, renders and encodes in sequence
can keep two cores busy when its ends run in threads. Both helpers keep at most
``depth`` items in flight (memory stays flat whatever the clip's length), keep the order,
re-raise a worker's exception in the calling thread, and stop and join their thread when
the ``with`` block ends, also on an error or an early ``break``.

Examples
--------
>>> with prefetch(read_frames(path)) as frames, offload(writer.write) as write:
...     for t, rgb in frames:
...         write(process(rgb))
"""
from __future__ import annotations

import queue
import threading
from contextlib import contextmanager
from functools import cache
from typing import Callable, Iterable, Iterator

from threadpoolctl import ThreadpoolController

_END = object()


@cache
def _blas_pools() -> ThreadpoolController:
    import scipy.linalg  # noqa: F401  SciPy's own OpenBLAS comes with its linalg: seen, and limited, too

    return ThreadpoolController()


def one_blas_thread():
    """A ``with`` context in which NumPy's and SciPy's BLAS run on one thread.

    For loops of small products and factorisations (the lifter's solver, the skinning
    groups, the live lifter's window), where OpenBLAS's other threads only spin: they cost
    CPU time and the other core, and make nothing faster. The thread pools are found once
    (0.25 ms); entering the context then costs 0.02 ms, once a frame in the live lifter.
    """
    return _blas_pools().limit(limits=1, user_api="blas")


class _Failure:
    """A worker's exception, carried through the queue to the calling thread."""

    def __init__(self, error: BaseException):
        self.error = error


def _put(q: queue.Queue, item, stop: threading.Event) -> bool:
    """Put ``item`` unless ``stop`` is set first; returns whether it was put."""
    while not stop.is_set():
        try:
            q.put(item, timeout=0.05)
            return True
        except queue.Full:
            continue
    return False


@contextmanager
def prefetch(iterable: Iterable, depth: int = 4) -> Iterator[Iterator]:
    """Iterate ``iterable`` in a thread, up to ``depth`` items ahead of the consumer.

    Yields an iterator over the same items in the same order. An exception raised by
    ``iterable`` is raised by the iterator where the item would have come. Leaving the
    ``with`` block early stops the thread and closes ``iterable`` (a generator's
    ``finally`` runs, e.g. a video file is closed).
    """
    q: queue.Queue = queue.Queue(maxsize=max(int(depth), 1))
    stop = threading.Event()

    def produce() -> None:
        source = None
        try:
            source = iter(iterable)
            for item in source:
                if not _put(q, item, stop):
                    return
            _put(q, _END, stop)
        except BaseException as err:  # handed to the consumer, raised there
            _put(q, _Failure(err), stop)
        finally:
            close = getattr(source, "close", None)
            if close is not None:
                close()

    def items() -> Iterator:
        while True:
            item = q.get()
            if item is _END:
                return
            if isinstance(item, _Failure):
                raise item.error
            yield item

    worker = threading.Thread(target=produce, name="animacy-prefetch", daemon=True)
    worker.start()
    try:
        yield items()
    finally:
        stop.set()
        worker.join()


@contextmanager
def offload(consume: Callable[[object], None], depth: int = 4) -> Iterator[Callable[[object], None]]:
    """Call ``consume(item)`` in a thread, in order, for every item given to the yielded
    ``put(item)``; at most ``depth`` items wait.

    On a normal exit the block waits until every item is consumed. An exception raised
    by ``consume`` is raised by the next ``put`` (or at the end of the block); items
    after it are dropped. On an exception inside the block, waiting items are dropped.
    """
    q: queue.Queue = queue.Queue(maxsize=max(int(depth), 1))
    failed: list[BaseException] = []
    abandon = threading.Event()

    def run() -> None:
        while True:
            item = q.get()
            if item is _END:
                return
            if failed or abandon.is_set():
                continue  # drain: an earlier item failed or the caller gave up
            try:
                consume(item)
            except BaseException as err:
                failed.append(err)

    def put(item) -> None:
        if failed:
            raise failed[0]
        q.put(item)

    worker = threading.Thread(target=run, name="animacy-offload", daemon=True)
    worker.start()
    try:
        yield put
    except BaseException:
        abandon.set()
        q.put(_END)
        worker.join()
        raise
    q.put(_END)
    worker.join()
    if failed:
        raise failed[0]
