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
import os
import stat
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from secmarl.errors import RolloutError

from .rollout_model import FORMAT

_FLOAT_MAX = sys.float_info.max


def regular_file(path: Path, file: str | None = None) -> None:
    """Refuse, before anything opens it, a path that is missing or not a regular file.

    A FIFO would block a reader forever and a device (``/dev/zero``) never ends, so both are
    refused by their type, as are folders and sockets.

    Raises
    ------
    RolloutError
        Naming the file: missing, unreadable, a folder, or not a regular file.
    """
    file = str(path) if file is None else file
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise RolloutError("no such rollout file", file=file) from None
    except OSError as err:
        raise RolloutError(f"cannot read ({err.strerror})", file=file) from None
    _check_mode(st.st_mode, file)


def _check_mode(mode: int, file: str) -> None:
    if stat.S_ISDIR(mode):
        raise RolloutError("is a folder, not a rollout file", file=file)
    if not stat.S_ISREG(mode):
        if stat.S_ISFIFO(mode):
            kind = "a FIFO"
        elif stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
            kind = "a device"
        else:
            kind = "a socket" if stat.S_ISSOCK(mode) else "not a file"
        raise RolloutError(
            f"is not a regular file ({kind}): refused before reading (give a rollout file)",
            file=file,
        )


def open_regular(path: Path) -> BinaryIO:
    """``path`` opened for binary reading, if it is a regular file (checked by type first, then
    on the opened descriptor, so a file swapped for a FIFO in between cannot block).

    Raises
    ------
    RolloutError
        As :func:`regular_file`, or the file cannot be opened.
    """
    file = str(path)
    regular_file(path, file)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise RolloutError("no such rollout file", file=file) from None
    except OSError as err:
        raise RolloutError(f"cannot read ({err.strerror})", file=file) from None
    try:
        _check_mode(os.fstat(fd).st_mode, file)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb")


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


def check_rollout(ro: Any) -> Any:
    """An in-memory :class:`~secmarl.verify.rollout_model.Rollout`, checked like a file.

    The readers check what they build; a ``Rollout`` made in Python is checked here with the
    same rules (``docs/formats.md``): ``kind`` is ``"continuous"`` or ``"discrete"``; ``agents``
    unique non-empty names; ``dt`` ``None`` or a finite number > 0 (required for continuous
    records); ``loop`` ``None`` or a record index ``0 <= loop < T``; a continuous log has ``t``
    ``(T,)`` strictly increasing, ``x`` ``(T, M, n)`` and optionally ``u`` ``(T, M, m)``, all
    finite real numbers, and no ``q``; a discrete log has ``q``, ``T >= 1`` rows of ``M`` region
    names, and no ``t``/``x``/``u``; ``header`` is a dict whose ``scenario``, if given, is a
    non-empty string; ``lines``, if given, one line number per record.

    Returns
    -------
    Rollout
        The same log with arrays as float64 ``numpy`` arrays and ``q`` as tuples.

    Raises
    ------
    RolloutError
        Naming the field (and the file, if the object says where it was read from).
    """
    import dataclasses

    path = ro.path
    if path is not None and not (
        isinstance(path, str | os.PathLike) and isinstance(os.fspath(path), str) and str(path)
    ):
        raise RolloutError(
            f"must be None or the path the log was read from, got {type(path).__name__}",
            field="path",
        )
    path = None if path is None else Path(path)
    file = None if path is None else str(path)

    def bad(msg: str, field: str) -> RolloutError:
        return RolloutError(msg, file=file, field=field)

    if not isinstance(ro.header, dict):
        raise bad(f"must be a dict, got {type(ro.header).__name__}", "header")
    sc = ro.header.get("scenario")
    if sc is not None and (not isinstance(sc, str) or not sc):
        raise bad("must be a scenario path or packaged name", "scenario")
    if ro.kind not in ("continuous", "discrete"):
        raise bad(f"must be 'continuous' or 'discrete', got {_show(ro.kind)}", "kind")
    agents = ro.agents
    if (
        isinstance(agents, str)
        or not isinstance(agents, tuple | list)
        or not agents
        or not all(isinstance(a, str) and a for a in agents)
    ):
        raise bad("must be a non-empty sequence of agent names", "agents")
    if len(set(agents)) != len(agents):
        raise bad("agent names must be unique", "agents")
    M = len(agents)
    dt = ro.dt
    if dt is not None and (not _is_number(dt) or dt <= 0):
        raise bad(f"must be a positive finite number of seconds or None, got {_show(dt)}", "dt")
    if ro.kind == "discrete":
        for name in ("t", "x", "u"):
            if getattr(ro, name) is not None:
                raise bad("a discrete rollout holds q only (t, x and u belong to continuous)", name)
        q = _check_q(ro.q, M, bad)
        T = len(q)
        arrays: dict[str, Any] = {"q": q}
    else:
        if ro.q is not None:
            raise bad("a continuous rollout holds t, x (and u), not q", "q")
        if dt is None:
            raise bad("continuous rollouts need the sampling period dt", "dt")
        t = _real_array(ro.t, "t", 1, bad)
        x = _real_array(ro.x, "x", 3, bad)
        u = None if ro.u is None else _real_array(ro.u, "u", 3, bad)
        T = t.shape[0]
        if T == 0:
            raise bad("must hold at least one sample", "t")
        if x.shape[0] != T:
            raise bad(f"has {T} samples but x has {x.shape[0]}", "t")
        if x.shape[1] != M or x.shape[2] == 0:
            raise bad(f"must have shape (T, {M}, n) for {M} agents, got {x.shape}", "x")
        if u is not None and (u.shape[:2] != x.shape[:2] or u.shape[2] == 0):
            raise bad(f"must have shape ({T}, {M}, m), got {u.shape}", "u")
        _check_arrays(t, x, u, M, file, lambda k: None)
        arrays = {"t": t, "x": x, "u": u}
    loop = ro.loop
    if loop is not None:
        if isinstance(loop, bool) or not isinstance(loop, int | np.integer) or loop < 0:
            raise bad(f"must be a record index >= 0 or None, got {_show(loop)}", "loop")
        if loop >= T:
            raise bad(f"loop = {_show(loop)} but the rollout has only {T} records", "loop")
        loop = int(loop)
    lines = ro.lines
    if lines is not None:
        try:
            lines = np.asarray(lines)
        except (TypeError, ValueError, OverflowError):
            lines = np.zeros(0, dtype=object)
        if lines.dtype.kind not in "iu" or lines.shape != (T,) or (lines < 1).any():
            raise bad(f"must be one line number >= 1 per record ({T}), or None", "lines")
    return dataclasses.replace(
        ro,
        path=path,
        agents=tuple(agents),
        dt=None if dt is None else float(dt),
        loop=loop,
        lines=lines,
        **arrays,
    )


def _check_q(q: Any, M: int, bad: Callable[[str, str], RolloutError]) -> tuple:
    if isinstance(q, str | bytes) or not isinstance(q, tuple | list | np.ndarray):
        raise bad(f"must be a sequence of records of {M} region names", "q")
    rows = []
    for k, row in enumerate(q.tolist() if isinstance(q, np.ndarray) else q):
        if isinstance(row, str) or not isinstance(row, tuple | list):
            raise bad(f"record {k}: must be a list of {M} region names", "q")
        if len(row) != M:
            raise bad(f"record {k}: {len(row)} regions for {M} agents", "q")
        if not all(isinstance(s, str) for s in row):
            raise bad(f"record {k}: must be region names (strings)", "q")
        rows.append(tuple(row))
    if not rows:
        raise bad("must hold at least one record", "q")
    return tuple(rows)


def _real_array(
    v: Any, name: str, ndim: int, bad: Callable[[str, str], RolloutError]
) -> np.ndarray:
    if v is None:
        raise bad("missing", name)
    try:
        a = np.asarray(v)
    except (TypeError, ValueError, OverflowError):
        raise bad("must be an array of numbers (ragged?)", name) from None
    if a.dtype.kind not in "iuf":
        raise bad(f"must be real numbers, got dtype {a.dtype}", name)
    if a.ndim != ndim:
        raise bad(f"must have {ndim} dimension(s), got shape {a.shape}", name)
    return a.astype(np.float64, copy=False)
