"""The project's number validators: each refusal is a ConfigError naming the parameter, its
value and the rule."""
from __future__ import annotations

import math
from typing import Any

from tether_rig.errors import ConfigError, quote


def _finite(value: Any) -> bool:
    """A finite int or float (not a bool; an int beyond float range is not)."""
    try:
        return math.isfinite(value) and not isinstance(value, bool)
    except (TypeError, OverflowError):  # not a number, or an int beyond float range
        return False


def require_finite(name: str, value: Any) -> float:
    """``value`` as a float; ConfigError unless it is a finite number."""
    if not _finite(value):
        raise ConfigError(f'{name} = {quote(value)}: must be a finite number')
    return float(value)


def require_positive(name: str, value: Any) -> float:
    """``value`` as a float; ConfigError unless it is a finite number > 0."""
    number = require_finite(name, value)
    if number <= 0.0:
        raise ConfigError(f'{name} = {value!r}: must be > 0')
    return number


def require_in(name: str, value: Any, low: float, high: float = math.inf) -> float:
    """``value`` as a float; ConfigError unless it is a finite number in (low, high]."""
    if not (_finite(value) and low < value <= high):
        rule = f'> {low:g}' if high == math.inf else f'in ({low:g}, {high:g}]'
        raise ConfigError(f'{name} = {quote(value)}: must be a finite number {rule}')
    return float(value)


def require_number(name: str, value: Any, integer: bool = False) -> Any:
    """``value`` unchanged; ConfigError unless it is a finite int or float (an int when
    ``integer``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or (integer and not isinstance(value, int)):
        raise ConfigError(f'{name} = {quote(value)}: must be '
                          + ('an integer' if integer else 'a number'))
    if not _finite(value):
        raise ConfigError(f'{name} = {quote(value)}: must be finite')
    return value


__all__ = ['require_finite', 'require_positive', 'require_in', 'require_number']
