"""Rollout logs: the ``secmarl.rollout/1`` format (JSON Lines, gzip, npz) and its reader.

A rollout is a header (scenario, agent names, sampling period ``dt``, ``loop``) and a sequence of
records, either *continuous* samples (time ``t``, one state per agent ``x``, optional inputs
``u``) or *discrete* records (one region name per agent ``q``, exactly one gWTS step each).
``loop = k`` makes the rollout a lasso: after the last record, execution continues at record
``k`` forever.  The format is documented in ``docs/formats.md``.

The reader validates everything a verdict depends on and raises
:class:`secmarl.errors.RolloutError` naming the file, the 1-based line (JSONL; ``None`` for npz)
and the field.  The writers are in :mod:`secmarl.verify.write`.

Examples
--------
>>> import tempfile, os, numpy as np
>>> from secmarl.verify import write_rollout
>>> d = tempfile.mkdtemp()
>>> p = os.path.join(d, "run.jsonl")
>>> write_rollout(p, scenario="two_drones", agents=["drone1"], dt=0.5,
...               t=np.array([0.0, 0.5]), x=np.zeros((2, 1, 2)), u=None, loop=None)
>>> r = read_rollout(p)
>>> r.kind, r.x.shape, r.loop
('continuous', (2, 1, 2), None)
"""

from __future__ import annotations

import json
import math
import os
import sys
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from secmarl.errors import RolloutError

__all__ = ["FORMAT", "Rollout", "read_rollout"]

FORMAT = "secmarl.rollout/1"

#: Largest JSON Lines text read (after gzip decompression), in bytes: 1 GiB.  A bigger
#: (or a bomb-like) log is refused with the numbers; long logs belong in the npz variant.
MAX_TEXT_BYTES = 1024**3
#: Largest total size of the arrays an npz log declares, in bytes: 4 GiB.
MAX_NPZ_BYTES = 4 * 1024**3


@dataclass(frozen=True, eq=False)
class Rollout:
    """A parsed rollout log.

    Attributes
    ----------
    path : Path or None
        Where it was read from (``None`` when built in memory).
    header : dict
        The whole header object, free metadata included.
    kind : {"continuous", "discrete"}
        Which records the log holds.
    agents : tuple of str
        Agent names, in the order of the ``x`` / ``q`` columns.
    dt : float or None
        Sampling period in seconds (required for continuous logs).
    loop : int or None
        Record index where execution continues after the last record (lasso), or ``None``.
    t : ndarray, shape (T,) or None
        Sample times (continuous).
    x : ndarray, shape (T, M, n) or None
        States per sample and agent (continuous).
    u : ndarray, shape (T, M, m) or None
        Inputs, if logged (continuous).
    q : tuple of tuple of str or None
        Region names per record and agent (discrete).
    lines : ndarray of int, shape (T,) or None
        The 1-based line of every record (JSON Lines; ``None`` for npz).
    """

    path: Path | None
    header: dict[str, Any]
    kind: Literal["continuous", "discrete"]
    agents: tuple[str, ...]
    dt: float | None
    loop: int | None
    t: np.ndarray | None = None
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    q: tuple[tuple[str, ...], ...] | None = None
    lines: np.ndarray | None = field(default=None, repr=False)

    @property
    def n_records(self) -> int:
        """Number of records ``T``."""
        return len(self.q) if self.kind == "discrete" else int(self.t.shape[0])

    @property
    def scenario(self) -> str | None:
        """The header's scenario reference (path or packaged name), if any."""
        s = self.header.get("scenario")
        return s if isinstance(s, str) else None

    def line_of(self, record: int) -> int | None:
        """1-based line of record ``record`` (``None`` for npz logs)."""
        return None if self.lines is None else int(self.lines[record])

    @property
    def file(self) -> str | None:
        """The file name for error messages."""
        return None if self.path is None else str(self.path)


# ----------------------------------------------------------------------------------------------
# reading


def read_rollout(path: str | os.PathLike) -> Rollout:
    """Read and validate a rollout log (``.jsonl``, ``.jsonl.gz`` / ``.gz``, or ``.npz``).

    Parameters
    ----------
    path
        The log file.  The format is chosen by the name: ``.npz`` is the binary variant, a name
        ending in ``.gz`` is gzip-compressed JSON Lines, anything else is JSON Lines.

    Returns
    -------
    Rollout

    Raises
    ------
    RolloutError
        Unreadable file, truncated line, invalid JSON, missing header, unknown format version,
        wrong agent count or dimension, NaN/inf, non-increasing times, bad ``loop``; the message
        names the file, the line and the field.
    """
    p = Path(path)
    if not p.is_file():
        raise RolloutError("no such rollout file", file=str(p))
    if p.name.endswith(".npz"):
        return _read_npz(p)
    truncated = False
    try:
        if p.stat().st_size > MAX_TEXT_BYTES:
            raise RolloutError(
                f"{p.stat().st_size} bytes, above the limit of {MAX_TEXT_BYTES} bytes for JSON "
                "Lines logs (write long logs as .npz)",
                file=str(p),
            )
        raw = p.read_bytes()
        if p.name.endswith(".gz"):
            raw, truncated = _gunzip(raw, str(p))
    except (zlib.error, OSError) as err:
        raise RolloutError(f"cannot read ({err}); corrupt file?", file=str(p)) from err
    try:
        text = raw.decode("utf-8", errors="replace" if truncated else "strict")
    except UnicodeDecodeError as err:
        raise RolloutError(f"not UTF-8 text ({err})", file=str(p)) from err
    if truncated:  # report the line the stream breaks off in
        n = text.count("\n")
        if text and not text.endswith("\n"):
            raise RolloutError(
                "truncated record: the gzip stream ends inside a line", file=str(p), line=n + 1
            )
        raise RolloutError(f"truncated gzip stream after line {n}", file=str(p), line=n + 1)
    return _parse_jsonl(text, p)


def _gunzip(data: bytes, file: str) -> tuple[bytes, bool]:
    """Decompress (possibly concatenated) gzip members; ``(data, truncated)``.

    Streams in chunks and stops with a :class:`RolloutError` as soon as the output would pass
    :data:`MAX_TEXT_BYTES` (a decompression bomb never gets allocated).
    """
    out: list[bytes] = []
    size = 0
    while data:
        d = zlib.decompressobj(wbits=31)
        chunk = d.decompress(data, 1 << 24)
        while True:
            size += len(chunk)
            if size > MAX_TEXT_BYTES:
                raise RolloutError(
                    f"the gzip stream expands to more than {MAX_TEXT_BYTES} bytes "
                    f"(from {len(data)} compressed bytes); refused (write long logs as .npz)",
                    file=file,
                )
            out.append(chunk)
            if d.eof or not d.unconsumed_tail:
                break
            chunk = d.decompress(d.unconsumed_tail, 1 << 24)
        if not d.eof:
            return b"".join(out), True
        data = d.unused_data
    return b"".join(out), False


def _parse_jsonl(text: str, path: Path) -> Rollout:
    file = str(path)
    lines = text.split("\n")
    ends_with_newline = text.endswith("\n")
    if ends_with_newline:
        lines.pop()
    if not lines or not lines[0].strip():
        raise RolloutError("empty file: missing header", file=file, line=1)
    header = _loads_line(lines[0], file, 1, last=len(lines) == 1 and not ends_with_newline)
    header = _check_header(header, file, 1)
    body = lines[1:]
    if not body:
        raise RolloutError("the rollout has a header but no records", file=file, line=2)
    joined = ",".join(body)
    records = _fast_records(joined, len(body))
    # JSON booleans would be silently read as 0/1 by numpy: let the slow path reject them
    typed = records is not None and "true" not in joined and "false" not in joined
    u_count = joined.count('"u"') if typed else None
    if records is None:
        records = [
            _loads_line(s, file, k + 2, last=(k == len(body) - 1 and not ends_with_newline))
            for k, s in enumerate(body)
        ]
    return _build_from_records(header, records, path, first_line=2, u_count=u_count)


def _loads_line(s: str, file: str, line: int, *, last: bool) -> Any:
    if not s.strip():
        raise RolloutError("empty line", file=file, line=line)
    try:
        return json.loads(s)
    except json.JSONDecodeError as err:
        if last:
            raise RolloutError(
                f"truncated record: the file ends inside a line ({err.msg})", file=file, line=line
            ) from err
        raise RolloutError(
            f"invalid JSON: {err.msg} at column {err.colno}", file=file, line=line
        ) from err
    except RecursionError:
        raise RolloutError("invalid JSON: nested too deeply", file=file, line=line) from None
    except ValueError as err:  # an integer of more than 4300 digits
        raise RolloutError(
            f"invalid JSON: {str(err).split(';')[0]}", file=file, line=line
        ) from None


def _fast_records(joined: str, n_lines: int) -> list[Any] | None:
    """Parse all record lines in one C call; ``None`` if anything looks off (slow path)."""
    try:
        records = json.loads("[" + joined + "]")
    except (ValueError, RecursionError):  # JSONDecodeError, a 4300+ digit integer, deep nesting
        return None
    if len(records) != n_lines:
        return None
    return records


def _check_header(h: Any, file: str, line: int) -> dict[str, Any]:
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


def _build_from_records(
    header: dict[str, Any],
    records: list[Any],
    path: Path,
    *,
    first_line: int,
    u_count: int | None,
) -> Rollout:
    """Records -> Rollout; ``u_count`` (occurrences of ``"u"``) enables the fast path."""
    file = str(path)
    T = len(records)
    line_nos = np.arange(first_line, first_line + T)
    first = records[0]
    if isinstance(first, dict) and "q" in first:
        kind = "discrete"
    elif isinstance(first, dict) and "x" in first:
        kind = "continuous"
    else:
        raise RolloutError(
            'a record must be {"t": ..., "x": [...]} (continuous) or {"q": [...]} (discrete)',
            file=file,
            line=first_line,
        )
    agents = tuple(header["agents"])
    loop = header.get("loop")
    if loop is not None and loop >= T:
        raise RolloutError(
            f"loop = {_show(loop)} but the rollout has only {T} records",
            file=file,
            line=1,
            field="loop",
        )
    if kind == "discrete":
        q = _discrete_records(records, len(agents), file, line_nos)
        dt = header.get("dt")
        return Rollout(path, header, "discrete", agents, dt, loop, q=q, lines=line_nos)
    if header.get("dt") is None:
        raise RolloutError(
            "continuous rollouts need the sampling period dt", file=file, line=1, field="dt"
        )
    t, x, u = _continuous_records(records, len(agents), file, line_nos, u_count=u_count)
    _check_arrays(t, x, u, len(agents), file, lambda k: int(line_nos[k]))
    return Rollout(
        path, header, "continuous", agents, float(header["dt"]), loop, t=t, x=x, u=u, lines=line_nos
    )


def _discrete_records(
    records: list[Any], M: int, file: str, line_nos: np.ndarray
) -> tuple[tuple[str, ...], ...]:
    out = []
    for k, r in enumerate(records):
        line = int(line_nos[k])
        if not isinstance(r, dict) or "q" not in r:
            raise RolloutError('a discrete record must be {"q": [...]}', file=file, line=line)
        q = r["q"]
        if not isinstance(q, list) or not all(isinstance(s, str) for s in q):
            raise RolloutError("must be a list of region names", file=file, line=line, field="q")
        if len(q) != M:
            raise RolloutError(f"{len(q)} regions for {M} agents", file=file, line=line, field="q")
        out.append(tuple(q))
    return tuple(out)


def _continuous_records(
    records: list[Any], M: int, file: str, line_nos: np.ndarray, *, u_count: int | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    arrays = _fast_continuous(records, M, u_count) if u_count is not None else None
    if arrays is not None:
        return arrays
    # slow path: find the first offending record and say exactly what is wrong
    n = m = None
    has_u = isinstance(records[0], dict) and "u" in records[0]
    for k, r in enumerate(records):
        line = int(line_nos[k])
        if not isinstance(r, dict) or "x" not in r or "t" not in r:
            raise RolloutError(
                'a continuous record must be {"t": ..., "x": [...], "u": [...]}',
                file=file,
                line=line,
            )
        if not _is_number(r["t"]):
            raise RolloutError(
                f"must be a finite number, got {_show(r['t'])}", file=file, line=line, field="t"
            )
        n = _check_matrix(r["x"], M, n, "x", file, line)
        if ("u" in r) != has_u:
            raise RolloutError(
                "u must be given in every record or in none", file=file, line=line, field="u"
            )
        if has_u:
            m = _check_matrix(r["u"], M, m, "u", file, line)
    t = np.array([r["t"] for r in records], dtype=np.float64)
    x = np.array([r["x"] for r in records], dtype=np.float64)
    u = np.array([r["u"] for r in records], dtype=np.float64) if has_u else None
    return t, x, u


def _fast_continuous(
    records: list[Any], M: int, u_count: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    try:
        has_u = "u" in records[0]
        if u_count != (len(records) if has_u else 0):  # u in some records only: slow path
            return None
        t = np.array([r["t"] for r in records])
        x = np.array([r["x"] for r in records])
        u = np.array([r["u"] for r in records]) if has_u else None
    except (ValueError, TypeError, KeyError):  # a non-object record, a missing key, ragged
        return None
    if t.dtype.kind not in "fi" or t.ndim != 1:
        return None
    t = t.astype(np.float64, copy=False)
    for a in (x, u):
        if a is None:
            continue
        if a.dtype.kind not in "fi" or a.ndim != 3 or a.shape[1] != M or a.shape[2] == 0:
            return None
    return t, x.astype(np.float64, copy=False), None if u is None else u.astype(np.float64)


def _is_number(v: Any) -> bool:
    """A JSON number that is a finite float64 (booleans are not numbers)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    if isinstance(v, int):
        return -_FLOAT_MAX <= v <= _FLOAT_MAX  # exact: no conversion of huge integers
    return math.isfinite(v)


_FLOAT_MAX = sys.float_info.max


def _show(v: Any) -> str:
    """``repr`` for messages, cut short (a 400-digit integer is not echoed)."""
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_matrix(v: Any, M: int, n: int | None, name: str, file: str, line: int) -> int:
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


# ----------------------------------------------------------------------------------------------
# npz


def _read_npz(p: Path) -> Rollout:
    file = str(p)
    try:
        _check_npz_sizes(p)
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
        raise RolloutError(f"not a readable npz archive ({err}); truncated?", file=file) from err
    if "header" not in arrays:
        raise RolloutError("missing header array", file=file, field="header")
    h = arrays["header"]
    if h.dtype.kind != "U" or h.size != 1:
        raise RolloutError("must be a JSON string", file=file, field="header")
    try:
        header = json.loads(str(h.reshape(())))
    except json.JSONDecodeError as err:
        raise RolloutError(f"invalid JSON: {err.msg}", file=file, field="header") from err
    except RecursionError:
        raise RolloutError("invalid JSON: nested too deeply", file=file, field="header") from None
    except ValueError as err:  # an integer of more than 4300 digits
        msg = f"invalid JSON: {str(err).split(';')[0]}"
        raise RolloutError(msg, file=file, field="header") from None
    header = _check_header(header, file, None)
    agents = tuple(header["agents"])
    M = len(agents)
    loop = header.get("loop")
    if "q" in arrays:
        qa = arrays["q"]
        if qa.dtype.kind != "U" or qa.ndim != 2 or qa.shape[1] != M or qa.shape[0] == 0:
            raise RolloutError(f"must be a (T, {M}) array of region names", file=file, field="q")
        if loop is not None and loop >= qa.shape[0]:
            raise RolloutError(
                f"loop = {_show(loop)} but only {qa.shape[0]} records", file=file, field="loop"
            )
        q = tuple(tuple(str(s) for s in row) for row in qa.tolist())
        return Rollout(p, header, "discrete", agents, header.get("dt"), loop, q=q)
    for name in ("t", "x"):
        if name not in arrays:
            raise RolloutError("missing array", file=file, field=name)
    t, x, u = arrays["t"], arrays["x"], arrays.get("u")
    for name, a in (("t", t), ("x", x), ("u", u)):
        if a is not None and a.dtype.kind not in "fi":
            raise RolloutError(f"must be numeric, got dtype {a.dtype}", file=file, field=name)
    t = t.astype(np.float64, copy=False)
    x = x.astype(np.float64, copy=False)
    u = None if u is None else u.astype(np.float64, copy=False)
    if header.get("dt") is None:
        raise RolloutError("continuous rollouts need the sampling period dt", file=file, field="dt")
    if t.ndim != 1 or t.shape[0] == 0:
        raise RolloutError("must be a non-empty 1-D array", file=file, field="t")
    if x.ndim != 3 or x.shape[1] != M:
        raise RolloutError(
            f"must have shape (T, {M}, n) for {M} agents, got {x.shape}", file=file, field="x"
        )
    _check_arrays(t, x, u, M, file, lambda k: None)
    if loop is not None and loop >= t.shape[0]:
        raise RolloutError(
            f"loop = {_show(loop)} but only {t.shape[0]} records", file=file, field="loop"
        )
    return Rollout(p, header, "continuous", agents, float(header["dt"]), loop, t=t, x=x, u=u)


def _check_npz_sizes(p: Path) -> None:
    """Refuse arrays whose declared size exceeds their stored data or :data:`MAX_NPZ_BYTES`.

    Reads only each member's ``.npy`` header, before numpy allocates anything: an npz whose
    header declares shape ``(10**12,)`` would otherwise ask for terabytes.
    """
    file = str(p)
    total = 0
    with zipfile.ZipFile(p) as zf:
        for info in zf.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            with zf.open(info) as fh:
                try:
                    version = np.lib.format.read_magic(fh)
                    read = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read(fh)
                except (ValueError, EOFError, SyntaxError, TypeError) as err:
                    raise RolloutError(
                        f"not a valid .npy array header ({err})", file=file, field=name
                    ) from None
                header_len = fh.tell()
            count = math.prod(shape)
            need = count * dtype.itemsize
            stored = info.file_size - header_len
            if dtype.hasobject:
                raise RolloutError("object arrays are not allowed", file=file, field=name)
            if need > stored:
                raise RolloutError(
                    f"declares shape {shape} ({need} bytes) but stores only {stored} bytes",
                    file=file,
                    field=name,
                )
            total += need
            if total > MAX_NPZ_BYTES:
                raise RolloutError(
                    f"the arrays declare {total} bytes, above the limit of {MAX_NPZ_BYTES}",
                    file=file,
                    field=name,
                )
