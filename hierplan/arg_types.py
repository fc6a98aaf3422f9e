"""Argument types of the command lines: integers within bounds, refused with a message that
argparse prints as ``argument --x: must be >= 1, got 0`` (exit code 2)."""

from __future__ import annotations

import argparse
from collections.abc import Callable


def int_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse ``type`` accepting integers ``low <= n`` (and ``n < high`` when given).

    >>> int_in(1)("3")
    3
    >>> int_in(0, 2**32)("-1")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be an integer in [0, 2^32), got -1
    """
    span = f">= {low}" if high is None else f"in [{low}, {_power(high)})"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer {span}, got {text!r}") from None
        if value < low or (high is not None and value >= high):
            raise argparse.ArgumentTypeError(f"must be an integer {span}, got {value}")
        return value

    return parse


def _power(n: int) -> str:
    """``2^32`` for powers of two above 1024, else the number."""
    if n > 1024 and n & (n - 1) == 0:
        return f"2^{n.bit_length() - 1}"
    return str(n)
