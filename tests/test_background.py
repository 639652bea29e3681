"""animacy.background: prefetch and offload keep order, bound what is in flight, pass
errors to the caller and leave no thread behind."""
import threading
import time

import pytest

from animacy.background import offload, prefetch


def _threads() -> set[str]:
    return {t.name for t in threading.enumerate() if t.name.startswith("animacy-")}


def test_prefetch_yields_every_item_in_order():
    with prefetch(iter(range(1000)), depth=3) as items:
        assert list(items) == list(range(1000))
    assert not _threads()


def test_prefetch_stays_at_most_depth_items_ahead():
    produced = []

    def source():
        for i in range(100):
            produced.append(i)
            yield i

    with prefetch(source(), depth=2) as items:
        first = next(items)
        time.sleep(0.2)  # let the worker run ahead as far as it may
        # depth items wait in the queue and one more is held by the blocked put
        assert first == 0 and len(produced) <= 1 + 2 + 1
    assert not _threads()


def test_prefetch_raises_the_sources_error_in_place():
    def source():
        yield 1
        yield 2
        raise ValueError("damaged frame")

    got = []
    with pytest.raises(ValueError, match="damaged frame"), prefetch(source()) as items:
        for item in items:
            got.append(item)
    assert got == [1, 2]
    assert not _threads()


def test_prefetch_closes_the_source_when_left_early():
    closed = threading.Event()

    def source():
        try:
            for i in range(10**6):
                yield i
        finally:
            closed.set()

    with prefetch(source(), depth=2) as items:
        assert next(items) == 0
    assert closed.is_set()
    assert not _threads()


def test_offload_consumes_every_item_in_order_before_the_block_ends():
    seen = []

    def slow_append(item):
        time.sleep(0.001)
        seen.append(item)

    with offload(slow_append, depth=2) as put:
        for i in range(50):
            put(i)
    assert seen == list(range(50))
    assert not _threads()


def test_offload_raises_the_consumers_error_and_drops_later_items():
    seen = []

    def consume(item):
        if item == 3:
            raise OSError("disk full")
        seen.append(item)

    with pytest.raises(OSError, match="disk full"), offload(consume, depth=1) as put:
        for i in range(20):
            put(i)
            time.sleep(0.005)  # give the worker time to reach item 3 before the loop ends
    assert seen == [0, 1, 2]
    assert not _threads()


def test_offload_stops_when_the_block_fails():
    seen = []
    with pytest.raises(KeyError), offload(seen.append, depth=4) as put:
        put(1)
        raise KeyError("caller failed")
    assert seen in ([], [1])  # an item already taken may finish; nothing waits after
    assert not _threads()
