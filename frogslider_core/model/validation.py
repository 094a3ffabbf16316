"""Checks for user values: each error names the variable and the value it got."""
from __future__ import annotations

import math


def check_known(what: str, given, known) -> None:
    """Every key of ``given`` is one of ``known``: else a ValueError listing both."""
    unknown = set(given) - set(known)
    if unknown:
        raise ValueError(f"unknown {what}(s) {sorted(unknown)}; known: {sorted(known)}")


def check_finite(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {name} = {x!r}")
    return x


def check_positive(name: str, value) -> float:
    x = check_finite(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {name} = {x!r}")
    return x


def check_nonnegative(name: str, value) -> float:
    x = check_finite(name, value)
    if x < 0.0:
        raise ValueError(f"{name} must be >= 0, got {name} = {x!r}")
    return x
