"""Reading JSON Lines rollout logs (``.jsonl``, and gzip-compressed ``.jsonl.gz`` / ``.gz``).

The first line is the header object, every further line one record.  The records are parsed in
one C call and turned into arrays directly when everything looks right (the fast path); any
doubt sends the log through the slow path, which checks record by record and names the 1-based
line and the field of the first problem in its :class:`secmarl.errors.RolloutError`.  Gzip is
decompressed in chunks against the caller's byte limit, so a decompression bomb is refused before
it is allocated.  :func:`secmarl.verify.rollout.read_rollout` is the entry point.

Examples
--------
>>> import os, tempfile
>>> p = os.path.join(tempfile.mkdtemp(), "run.jsonl")
>>> with open(p, "w") as fh:
...     _ = fh.write('{"format": "secmarl.rollout/1", "agents": ["a"]}\\n{"q": ["A"]}\\n')
>>> r = read_jsonl(Path(p), max_bytes=1 << 20)
>>> r.kind, r.q, r.line_of(0)
('discrete', (('A',),), 2)
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import RolloutError

from .rollout_checks import _check_arrays, _check_header, _check_matrix, _is_number, _show
from .rollout_model import Rollout

__all__ = ["read_jsonl"]


def read_jsonl(p: Path, *, max_bytes: int) -> Rollout:
    """Read and validate a JSON Lines log, gzip-compressed if its name ends in ``.gz``.

    Parameters
    ----------
    p
        The log file (it exists: :func:`secmarl.verify.rollout.read_rollout` checked).
    max_bytes
        Largest text read, after gzip decompression
        (:data:`secmarl.verify.rollout.MAX_TEXT_BYTES`).

    Returns
    -------
    Rollout

    Raises
    ------
    RolloutError
        Too large, unreadable or corrupt file, truncated gzip stream or line, invalid JSON or
        UTF-8, or any invalid header field or record; the message names the file, the line and
        the field.
    """
    truncated = False
    try:
        if p.stat().st_size > max_bytes:
            raise RolloutError(
                f"{p.stat().st_size} bytes, above the limit of {max_bytes} bytes for JSON "
                "Lines logs (write long logs as .npz)",
                file=str(p),
            )
        raw = p.read_bytes()
        if p.name.endswith(".gz"):
            raw, truncated = _gunzip(raw, str(p), max_bytes)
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


def _gunzip(data: bytes, file: str, max_bytes: int) -> tuple[bytes, bool]:
    """Decompress (possibly concatenated) gzip members; ``(data, truncated)``.

    Streams in chunks and stops with a :class:`RolloutError` as soon as the output would pass
    ``max_bytes`` (a decompression bomb never gets allocated).
    """
    out: list[bytes] = []
    size = 0
    while data:
        d = zlib.decompressobj(wbits=31)
        chunk = d.decompress(data, 1 << 24)
        while True:
            size += len(chunk)
            if size > max_bytes:
                raise RolloutError(
                    f"the gzip stream expands to more than {max_bytes} bytes "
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
    """The whole decoded text -> Rollout (header on line 1, one record a line after it)."""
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
    """Parse one line; ``last`` marks the final line of a file without a closing newline."""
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
    """The ``q`` of every discrete record, checked (``M`` region names each)."""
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
    """``(t, x, u)`` of the continuous records: fast path if possible, else checked one by one."""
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
    """Whole-array conversion of well-formed records; ``None`` sends them to the slow path."""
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
