"""Argparse type helpers shared by the ``proxreg`` and ``proxreg-rl`` command lines.

Each helper turns a bad value into an :class:`argparse.ArgumentTypeError`, which argparse reports
as ``argument --name: expected ..., got '...'``; each CLI's parser then prints that as its one
line error with exit status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import TypeVar

__all__ = ["checked", "positive_int", "nonneg_int", "positive_number", "nonneg_float",
           "positive_float"]

T = TypeVar("T")


def checked(convert: Callable[[str], T], accept: Callable[[T], bool], expected: str,
            rejected: str | None = None, name: str | None = None) -> Callable[[str], T]:
    """Return an argparse ``type=`` callable that converts and then validates its text.

    Parameters
    ----------
    convert : callable
        ``convert(text)``; a ``ValueError`` is reported as ``expected <expected>, got 'text'``
        (an ``ArgumentTypeError`` passes through unchanged, so helpers can be chained).
    accept : callable
        ``accept(value)`` is false for a converted value that must be refused.
    expected : str
        What a valid value is, e.g. ``"a positive integer"``.
    rejected : str, optional
        The wording for a converted but refused value (default: ``expected``).
    name : str, optional
        ``__name__`` of the returned callable.

    Returns
    -------
    callable
        ``parse(text) -> value``.

    """
    def parse(text: str) -> T:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f"expected {rejected or expected}, got {text!r}")
        return value

    if name:
        parse.__name__ = parse.__qualname__ = name
    return parse


positive_int = checked(int, lambda v: v >= 1, "a positive integer", name="positive_int")
nonneg_int = checked(int, lambda v: v >= 0, "a non-negative integer", name="nonneg_int")
#: A finite number > 0 (NaN and inf refused), worded "a positive number" (``proxreg-rl``).
positive_number = checked(float, lambda v: v > 0 and v != math.inf, "a positive number",
                          name="positive_number")
#: A finite number >= 0 (``proxreg``'s gaps).
nonneg_float = checked(float, lambda v: math.isfinite(v) and v >= 0, "a number >= 0",
                       rejected="a finite number >= 0", name="nonneg_float")
#: A finite number > 0 (``proxreg``'s time limit): the checks of :data:`nonneg_float`, then 0 out.
positive_float = checked(nonneg_float, lambda v: v != 0, "a number > 0", name="positive_float")
