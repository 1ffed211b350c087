"""Checks of user input: each returns the value as the core needs it, or raises a ``ValueError`` that
names the field and the rule it broke."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def real_number(name: str, value: Any, *, minimum: float | None = None, above: float | None = None) -> float:
    """``value`` as a finite float, or a ``ValueError`` naming ``name`` and the rule."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    try:
        number = float(value)
    except OverflowError:  # an int too large for a float
        number = math.inf
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and number < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    if above is not None and number <= above:
        raise ValueError(f"{name} must be > {above}, got {value!r}")
    return number


def whole_number(name: str, value: Any, *, minimum: int) -> int:
    """``value`` as an int (``bool`` and fractional numbers refused) that is at least ``minimum``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an int, got {value!r} ({type(value).__name__})")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


def boolean(name: str, value: Any) -> bool:
    """``value`` if it is a bool (strings such as ``"False"`` are refused, not read as true)."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")
    return bool(value)


def real_array(value: Any, name: str) -> Array:
    """``value`` as a float64 array, or a ``ValueError`` naming ``name`` unless it holds real numbers only
    (complex numbers, strings, dicts, ragged or object arrays are refused, not cast or half-read)."""
    if type(value) is np.ndarray and value.dtype.kind in "iuf":  # the step's common case, kept cheap
        return np.ascontiguousarray(value, dtype=np.float64)
    try:
        array = np.asarray(value)
    except (ValueError, TypeError):  # ragged nesting
        array = None
    if array is None or array.dtype.kind not in "iuf" or isinstance(value, dict):
        kind = type(value).__name__ if array is None else f"{type(value).__name__} of {array.dtype}"
        raise ValueError(f"{name} must be real numbers, got {kind}")
    return np.ascontiguousarray(array, dtype=np.float64)


def checked_actions(action: Any, num_envs: int, name: str) -> Array:
    """``action`` as a float64 ``(num_envs, 2)`` array, or a ``ValueError`` naming ``name``."""
    actions = real_array(action, name)
    if actions.shape != (num_envs, 2):
        raise ValueError(f"{name} must have shape ({num_envs}, 2), got {actions.shape}")
    return actions


def refuse_non_finite(actions: Array, name: str) -> None:
    """Raise ``ValueError`` naming the rows of ``actions`` with a non-finite entry (at most five shown)."""
    bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
    shown = ", ".join(f"{name}[{row}] = {actions[row].tolist()}" for row in bad[:5])
    more = f" and {len(bad) - 5} more rows" if len(bad) > 5 else ""
    raise ValueError(f"{name} must be finite: {shown}{more}")


RESET_OPTIONS = ("scenario",)
"""The keys ``reset(options=...)`` takes, in every shell."""


def reset_options(options: Any) -> dict[str, Any]:
    """``options`` of a ``reset`` as a dict (``None``: empty), or a ``ValueError`` if it is not a dict or has a
    key other than :data:`RESET_OPTIONS`."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(
            f"reset options must be a dict such as {{'scenario': ...}} or None, got {type(options).__name__}"
        )
    unknown = sorted(set(options) - set(RESET_OPTIONS), key=str)
    if unknown:
        raise ValueError(
            f"reset options has unknown keys {unknown}; only {', '.join(map(repr, RESET_OPTIONS))} is accepted"
        )
    return dict(options)
