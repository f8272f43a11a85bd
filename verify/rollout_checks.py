"""Validation shared by the rollout readers and writers: header, numbers and arrays.

Every check raises :class:`secmarl.errors.RolloutError` naming the file, the 1-based line
(``None`` for npz logs and in-memory input) and the field.  The JSON Lines reader
(:mod:`secmarl.verify.rollout_jsonl`), the npz reader (:mod:`secmarl.verify.rollout_npz`) and the
writers (:mod:`secmarl.verify.write`) all go through these, so a log the writers accept is one
the reader accepts.

Examples
--------
>>> from secmarl.errors import RolloutError
>>> try:
...     _check_header({"format": "secmarl.rollout/9", "agents": ["a"]}, "run.jsonl", 1)
... except RolloutError as err:
...     print(err.field)
format
>>> _is_number(1.5), _is_number(True), _is_number(float("nan"))
(True, False, False)
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from secmarl.errors import RolloutError

from .rollout_model import FORMAT

_FLOAT_MAX = sys.float_info.max


def _check_header(h: Any, file: str, line: int | None) -> dict[str, Any]:
    """Validate a parsed header object and return it; ``line`` is ``None`` for npz logs."""
    if not isinstance(h, dict) or "format" not in h:
        what = "a record" if isinstance(h, dict) and ("t" in h or "q" in h) else "no header"
        raise RolloutError(
            f'missing header: the first line must be {{"format": "{FORMAT}", ...}}, found {what}',
            file=file,
            line=line,
            field="format",
        )
    fmt = h["format"]
    if fmt != FORMAT:
        if isinstance(fmt, str) and fmt.startswith("secmarl.rollout/"):
            msg = f"unknown format version {fmt!r} (this secmarl reads {FORMAT!r})"
        else:
            msg = f"not a secmarl rollout (format {fmt!r}, expected {FORMAT!r})"
        raise RolloutError(msg, file=file, line=line, field="format")
    agents = h.get("agents")
    if (
        not isinstance(agents, list)
        or not agents
        or not all(isinstance(a, str) and a for a in agents)
    ):
        raise RolloutError(
            "must be a non-empty list of agent names", file=file, line=line, field="agents"
        )
    if len(set(agents)) != len(agents):
        raise RolloutError("agent names must be unique", file=file, line=line, field="agents")
    dt = h.get("dt")
    if dt is not None and (not _is_number(dt) or dt <= 0):
        raise RolloutError(
            f"must be a positive finite number of seconds or null, got {_show(dt)}",
            file=file,
            line=line,
            field="dt",
        )
    loop = h.get("loop")
    if loop is not None and (isinstance(loop, bool) or not isinstance(loop, int) or loop < 0):
        raise RolloutError(
            f"must be a record index >= 0 or null, got {_show(loop)}",
            file=file,
            line=line,
            field="loop",
        )
    sc = h.get("scenario")
    if sc is not None and (not isinstance(sc, str) or not sc):
        raise RolloutError(
            "must be a scenario path or packaged name", file=file, line=line, field="scenario"
        )
    return h


def _is_number(v: Any) -> bool:
    """A JSON number that is a finite float64 (booleans are not numbers)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    if isinstance(v, int):
        return -_FLOAT_MAX <= v <= _FLOAT_MAX  # exact: no conversion of huge integers
    return math.isfinite(v)


def _show(v: Any) -> str:
    """``repr`` for messages, cut short (a 400-digit integer is not echoed)."""
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_matrix(v: Any, M: int, n: int | None, name: str, file: str, line: int) -> int:
    """Check one record's ``x`` or ``u`` (a list of ``M`` equal-length number lists).

    Returns the vector dimension; ``n`` is the dimension of the first record (``None`` for the
    first record itself).
    """
    if not isinstance(v, list) or len(v) != M:
        got = len(v) if isinstance(v, list) else type(v).__name__
        raise RolloutError(
            f"must hold one vector per agent ({M} agents), got {got}",
            file=file,
            line=line,
            field=name,
        )
    for i, row in enumerate(v):
        if not isinstance(row, list) or not row or not all(_is_number(c) for c in row):
            raise RolloutError(
                "must be a non-empty list of finite numbers",
                file=file,
                line=line,
                field=f"{name}[{i}]",
            )
        if n is None:
            n = len(row)
        if len(row) != n:
            raise RolloutError(
                f"dimension {len(row)}, expected {n} (as in the first record)",
                file=file,
                line=line,
                field=f"{name}[{i}]",
            )
    return n


def _check_arrays(
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray | None,
    M: int,
    file: str | None,
    line_of: Callable[[int], int | None],
) -> None:
    """Shapes, finiteness and increasing times; errors name the record's line (or index)."""

    def where(k: int) -> dict[str, Any]:
        return {"file": file, "line": line_of(k)}

    if t.ndim != 1 or x.ndim != 3 or x.shape[0] != t.shape[0] or x.shape[1] != M:
        raise RolloutError(
            f"x must have shape (T, {M}, n) with T = len(t) = {t.shape[0]}, got {x.shape}",
            file=file,
            field="x",
        )
    if u is not None and (u.ndim != 3 or u.shape[:2] != x.shape[:2]):
        raise RolloutError(f"u must have shape (T, {M}, m), got {u.shape}", file=file, field="u")
    for name, a in (("t", t), ("x", x), ("u", u)):
        if a is None:
            continue
        bad = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise RolloutError(f"NaN or infinite value in record {k}", field=name, **where(k))
    if t.shape[0] > 1:
        steps = np.diff(t)
        bad = steps <= 0
        if bad.any():
            k = int(np.argmax(bad)) + 1
            raise RolloutError(
                f"times must increase: t = {float(t[k])!r} after {float(t[k - 1])!r} (record {k})",
                field="t",
                **where(k),
            )
