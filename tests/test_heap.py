"""The stages' frozen heap: frozen on the first entry, back on the last exit, whatever happens."""

from __future__ import annotations

import gc
import threading

import pytest

from hierplan.heap import frozen_heap, with_frozen_heap


@pytest.fixture(autouse=True)
def _unfrozen():
    gc.unfreeze()
    yield
    gc.unfreeze()


def test_nested_uses_share_one_freeze():
    with frozen_heap():
        frozen = gc.get_freeze_count()
        assert frozen > 0
        with frozen_heap():
            assert gc.get_freeze_count() == frozen  # the inner entry froze nothing more
        assert gc.get_freeze_count() == frozen  # nor did its exit unfreeze
    assert gc.get_freeze_count() == 0


def test_an_error_inside_unfreezes():
    @with_frozen_heap
    def fails() -> None:
        assert gc.get_freeze_count() > 0
        raise RuntimeError("inside")

    with pytest.raises(RuntimeError, match="inside"):
        fails()
    assert gc.get_freeze_count() == 0


def test_a_heap_frozen_before_is_left_as_it_is():
    gc.freeze()
    before = gc.get_freeze_count()
    junk = [[] for _ in range(100)]  # alive at entry: not frozen by the stage
    with frozen_heap():
        assert gc.get_freeze_count() == before
    assert gc.get_freeze_count() == before > 0
    del junk


def test_objects_made_inside_are_collected():
    class Node:
        pass

    with frozen_heap():
        a, b = Node(), Node()
        a.other, b.other = b, a  # a cycle: only the collector frees it
        alive = len([o for o in gc.get_objects() if isinstance(o, Node)])
        del a, b
        gc.collect()
        assert not [o for o in gc.get_objects() if isinstance(o, Node)] and alive == 2


def test_threads_share_the_freeze_until_the_last_leaves():
    inside, release = threading.Barrier(3), threading.Event()

    def work() -> None:
        with frozen_heap():
            inside.wait()
            release.wait()

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    inside.wait()
    assert gc.get_freeze_count() > 0
    release.set()
    for t in threads:
        t.join()
    assert gc.get_freeze_count() == 0
