"""Numbers and ranges as the command line, sweep files and axes write them: one parser, one wording.

``number("0.5", "--set k2")`` -> 0.5; ``span("0:0.2:11", "axis 'k2=0:0.2:11'", "lo:hi:n", counts=(2, 3))``
-> ``(0.0, 0.2, 11)``. A bad text raises ``error`` (a :class:`~quadgait.errors.QuadgaitError` by
default) with one line naming ``what`` and the text, which the CLI prints with exit code 2.
"""

from __future__ import annotations

import math
from typing import Any

from quadgait.errors import QuadgaitError

__all__ = ["number", "span"]


def number(text: Any, what: str, error: type[Exception] = QuadgaitError) -> float:
    """A finite float from ``text``: "<what>: 'x' is not a number" or "<what> must be finite, got 'inf'"."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise error(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise error(f"{what} must be finite, got {text!r}")
    return value


def span(text: str, what: str, form: str, error: type[Exception] = QuadgaitError, *,
         counts: tuple[int, ...] = (2,), ordered: bool = True, min_count: int = 2) -> tuple[Any, ...]:
    """``lo:hi`` (and ``lo:hi:n`` where 3 is in ``counts``) as ``(lo, hi[, n])``: finite numbers, with
    lo < hi when ``ordered`` (a pair such as ``time:value`` is not), and an integer count n >= ``min_count``; the
    message names ``what`` and the expected ``form``."""
    parts = str(text).strip().split(":")
    if len(parts) not in counts:
        raise error(f"{what}: expected {form}")
    low, high = (number(p, what, error) for p in parts[:2])
    if ordered and not low < high:
        raise error(f"{what}: lo must be below hi")
    if len(parts) == 2:
        return low, high
    try:
        n = int(parts[2])
    except ValueError:
        raise error(f"{what}: the count {parts[2]!r} is not an integer") from None
    if n < min_count:
        raise error(f"{what}: a range needs a count of at least {min_count}")
    return low, high, n
