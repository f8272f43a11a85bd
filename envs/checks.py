"""Checks of what a user hands the environment: seeds, real vectors (actions, states), guesses.

Every check raises an :class:`~secmarl.errors.InputError` (a ``ValueError``) naming the
argument, instead of letting NumPy cast, warn or overflow: a string action is not parsed, a
complex one is not cut to its real part, a Python integer beyond the float range is refused, and
a boolean is not a number.  The parallel environment, its AEC form, the security game and the
RL wrappers all go through these.

Examples
--------
>>> check_seed(3), check_seed(None)
(3, None)
>>> real_vector([1, 2.5], 2, field="actions", what="action of drone_1").tolist()
[1.0, 2.5]
>>> try:
...     real_vector(["1", "2"], 2, field="actions", what="action of drone_1")
... except InputError as err:
...     print(err)
actions: action of drone_1 must be 2 numbers, got ['1', '2'] (strings)
"""

from __future__ import annotations

import numbers
import sys
from typing import Any

import numpy as np

from secmarl.errors import InputError

__all__ = ["check_seed", "real_vector", "check_guess"]

_FLOAT_MAX = sys.float_info.max


def _show(value: Any) -> str:
    """``repr`` cut short for messages (a 400-digit integer is not echoed)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_seed(seed: Any, *, field: str = "seed") -> int | None:
    """``seed`` if it is ``None`` or an integer >= 0 (``bool`` is refused), as an ``int``.

    Raises
    ------
    InputError
        Naming ``field``: a float, a string, a bool or a negative integer.
    """
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise InputError(
            f"must be an integer >= 0 or None, got {_show(seed)} ({type(seed).__name__})",
            field=field,
        )
    if seed < 0:
        raise InputError(f"must be an integer >= 0 or None, got {_show(seed)}", field=field)
    return int(seed)


def _kind(a: np.ndarray) -> str | None:
    """Why the array is not real numbers (``None``: it is)."""
    kind = a.dtype.kind
    if kind in "iuf":
        return None
    if kind == "b":
        return "booleans"
    if kind == "c":
        return "complex numbers"
    if kind in "US":
        return "strings"
    if kind == "O":
        for v in a.reshape(-1).tolist():
            if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real):
                return f"a {type(v).__name__}"
            if isinstance(v, numbers.Integral) and not -_FLOAT_MAX <= v <= _FLOAT_MAX:
                return "an integer beyond the float range"
        return None
    return f"dtype {a.dtype}"


def real_vector(value: Any, n: int, *, field: str, what: str) -> np.ndarray:
    """``value`` as ``n`` finite real numbers (float64, shape ``(n,)``), checked before casting.

    Accepts anything NumPy reads as ``n`` integers or floats (a list, an array of any real
    dtype, a shape ``(1, n)`` nesting).  Refuses strings, complex numbers, booleans, objects,
    integers beyond the float range, NaN and infinities, and any other count.

    Raises
    ------
    InputError
        Naming ``field``; the message starts with ``what`` (e.g. ``"action of drone_1"``).
    """
    try:
        a = np.asarray(value)
    except (TypeError, ValueError, OverflowError):  # ragged nesting and the like
        msg = f"{what} must be {n} numbers, got {_show(value)}"
        raise InputError(msg, field=field) from None
    why = _kind(a)
    if why is not None:
        raise InputError(f"{what} must be {n} numbers, got {_show(value)} ({why})", field=field)
    if a.size != n or a.ndim > 2 or (a.ndim == 2 and a.shape[0] != 1):
        raise InputError(
            f"{what} must be {n} numbers, got shape {a.shape}: {_show(value)}", field=field
        )
    with np.errstate(over="ignore"):
        out = a.astype(np.float64).reshape(n)
    if not np.isfinite(out).all():
        raise InputError(f"{what} must be finite numbers, got {_show(value)}", field=field)
    return out


def check_guess(action: Any, space: Any, *, field: str, what: str) -> np.ndarray:
    """An intruder's guess as an ``int64`` array in the ``MultiDiscrete`` ``space``.

    The guess must be integers (a list, or an array of an integer dtype): floats (``0.5``, even
    ``1.0``), complex numbers, strings, booleans and integers beyond ``int64`` are refused
    before any cast.

    Raises
    ------
    InputError
        Naming ``field``, the space and what was found.
    """
    try:
        a = np.asarray(action)
    except (TypeError, ValueError, OverflowError):
        a = None
    if a is None or a.dtype.kind not in "iu" or not np.can_cast(a.dtype, np.int64):
        found = "?" if a is None else (_kind(a) or f"dtype {a.dtype}")
        if a is not None and a.dtype.kind == "O" and _kind(a) is None:
            found = "integers beyond int64" if _all_integral(a) else "non-integers"
        elif a is not None and a.dtype.kind == "f":
            found = "floats"
        raise InputError(
            f"{what} must be integers in {space}, got {_show(action)} ({found})", field=field
        )
    if a.shape != space.shape or not space.contains(a):
        raise InputError(f"{what} must lie in {space}, got {_show(action)}", field=field)
    return a.astype(np.int64)


def _all_integral(a: np.ndarray) -> bool:
    return all(isinstance(v, numbers.Integral) for v in a.reshape(-1).tolist())
