"""The garbage collector kept off the objects that exist before a plan starts.

Python's cyclic collector walks every object of the oldest generation at each full
collection. After the imports of a plan (pydrake, scipy, networkx, pymunk) there are over
100,000 of them: modules, functions, classes, constants. A planner that builds graphs of
small objects makes the collector run a full collection every few tenths of a second, and
each walks all of them again, although none can become garbage while the plan runs: on the
shelf's robot-contact stage that is a tenth of its time.

:func:`frozen_heap` moves the objects that exist when it is entered to the permanent
generation (:func:`gc.freeze`) and back into the oldest one when it is left
(:func:`gc.unfreeze`). The objects made inside are collected as always, so a plan's own cycles
are freed as they are made. Nested and concurrent uses (threads) share one freeze: the first to
enter freezes, the last to leave unfreezes. When objects were already frozen at the first
entry (an application that freezes its heap itself, for example before forking), it does
nothing: freezing again would keep whatever garbage is alive at each entry forever.

The stages' entry points run in it (:func:`with_frozen_heap`); a caller can wrap more.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import threading
from collections.abc import Callable, Iterator
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")

_lock = threading.Lock()
_depth = 0
_unfreeze = False


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """The objects alive on entry are not walked by the collector until the outermost exit.

    >>> import gc
    >>> before = gc.get_freeze_count()
    >>> with frozen_heap():
    ...     gc.get_freeze_count() > before
    True
    >>> gc.get_freeze_count() == before
    True
    """
    global _depth, _unfreeze
    with _lock:
        if _depth == 0:
            _unfreeze = gc.get_freeze_count() == 0
            if _unfreeze:
                gc.freeze()
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _unfreeze:
                gc.unfreeze()


def with_frozen_heap(fn: Callable[P, R]) -> Callable[P, R]:
    """``fn`` run inside :func:`frozen_heap`."""

    @functools.wraps(fn)
    def wrapped(*args: P.args, **kwargs: P.kwargs) -> R:
        with frozen_heap():
            return fn(*args, **kwargs)

    return wrapped
