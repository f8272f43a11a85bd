"""Reading JSON Lines rollout logs (``.jsonl``, and gzip-compressed ``.jsonl.gz`` / ``.gz``).

The first line is the header object, every further line one record: exactly one JSON value per
line (a record split over two lines, or two records on one line, is refused at its line).  The
file is streamed in chunks (gzip decompressed as it is read) and cut into lines against the
caller's limits, so a decompression bomb, a huge line or too many records are refused before
they are allocated; every line is parsed on its own, and a problem is reported by a
:class:`secmarl.errors.RolloutError` naming the file, the 1-based line and the field.
:func:`secmarl.verify.rollout.read_rollout` is the entry point.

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
import os
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from secmarl.errors import RolloutError

from .rollout_checks import (
    _check_arrays,
    _check_header,
    _check_matrix,
    _is_number,
    _show,
    open_regular,
)
from .rollout_model import Rollout

__all__ = ["read_jsonl"]

_CHUNK = 1 << 20  # bytes read (and decompressed) at a time


class _Truncated(Exception):
    """The gzip stream ends before its end-of-stream marker."""


def read_jsonl(
    p: Path,
    *,
    max_bytes: int,
    max_line_bytes: int | None = None,
    max_records: int | None = None,
) -> Rollout:
    """Read and validate a JSON Lines log, gzip-compressed if its name ends in ``.gz``.

    Parameters
    ----------
    p
        The log file (a regular file: :func:`~secmarl.verify.rollout_checks.open_regular`).
    max_bytes
        Largest text read, after gzip decompression
        (:data:`secmarl.verify.rollout.MAX_TEXT_BYTES`).
    max_line_bytes
        Longest line, in bytes (:data:`secmarl.verify.rollout.MAX_LINE_BYTES`); default
        ``max_bytes``.
    max_records
        Most records (:data:`secmarl.verify.rollout.MAX_RECORDS`); default no limit.

    Returns
    -------
    Rollout

    Raises
    ------
    RolloutError
        Too large, unreadable or corrupt file, truncated gzip stream or line, a line too long,
        too many records, invalid JSON or UTF-8, not one JSON value per line, or any invalid
        header field or record; the message names the file, the line and the field.
    """
    file = str(p)
    max_line = max_bytes if max_line_bytes is None else max_line_bytes
    gz = p.name.endswith(".gz")
    with open_regular(p) as fh:
        size = os.fstat(fh.fileno()).st_size
        if not gz and size > max_bytes:
            raise RolloutError(
                f"{size} bytes, above the limit of {max_bytes} bytes for JSON "
                "Lines logs (write long logs as .npz)",
                file=file,
            )
        try:
            chunks = _gunzip(fh) if gz else iter(lambda: fh.read(_CHUNK), b"")
            lines = _lines(_capped(chunks, file, max_bytes, size if gz else None), file, max_line)
            return _parse_lines(lines, p, max_records)
        except (zlib.error, OSError) as err:
            raise RolloutError(f"cannot read ({err}); corrupt file?", file=file) from err


def _gunzip(fh: BinaryIO) -> Iterator[bytes]:
    """The decompressed bytes of (possibly concatenated) gzip members, in chunks of at most
    ``_CHUNK`` bytes; raises :class:`_Truncated` if the stream ends inside a member."""
    d = zlib.decompressobj(wbits=31)
    fed = full = False
    data = b""
    while True:
        if d.eof:  # a member ended: what follows is the next member
            data = d.unused_data
            d = zlib.decompressobj(wbits=31)
            fed = full = False
        if not data:
            if full:  # the output limit was reached: zlib may still hold output
                out = d.decompress(b"", _CHUNK)
                full = len(out) == _CHUNK
                if out:
                    yield out
                continue
            data = fh.read(_CHUNK)
            if not data:
                if fed:
                    raise _Truncated
                return
        fed = True
        out = d.decompress(data, _CHUNK)
        data = d.unconsumed_tail
        full = len(out) == _CHUNK
        if out:
            yield out


def _capped(
    chunks: Iterator[bytes], file: str, max_bytes: int, compressed: int | None
) -> Iterator[bytes]:
    """``chunks``, stopped with a :class:`RolloutError` once they pass ``max_bytes``."""
    total = 0
    for chunk in chunks:
        total += len(chunk)
        if total > max_bytes:
            if compressed is not None:
                raise RolloutError(
                    f"the gzip stream expands to more than {max_bytes} bytes "
                    f"(from {compressed} compressed bytes); refused (write long logs as .npz)",
                    file=file,
                )
            raise RolloutError(
                f"more than {max_bytes} bytes, above the limit for JSON Lines logs "
                "(write long logs as .npz)",
                file=file,
            )
        yield chunk


def _lines(chunks: Iterator[bytes], file: str, max_line: int) -> Iterator[tuple[int, bytes, bool]]:
    """``(line number, line without its newline, ended by a newline)`` of the text in
    ``chunks``; a line longer than ``max_line`` bytes is refused as soon as it is seen."""

    def too_long(n: int) -> RolloutError:
        return RolloutError(
            f"line longer than {max_line} bytes; refused (one JSON record per line, "
            "secmarl.verify.rollout.MAX_LINE_BYTES)",
            file=file,
            line=n,
        )

    partial: list[bytes] = []
    size = 0
    n = 0
    try:
        for chunk in chunks:
            parts = chunk.split(b"\n")
            for piece in parts[:-1]:
                n += 1
                if partial:
                    partial.append(piece)
                    piece = b"".join(partial)
                    partial, size = [], 0
                if len(piece) > max_line:
                    raise too_long(n)
                yield n, piece, True
            if parts[-1]:
                partial.append(parts[-1])
                size += len(parts[-1])
                if size > max_line:
                    raise too_long(n + 1)
    except _Truncated:  # report the line the stream breaks off in
        if partial:
            raise RolloutError(
                "truncated record: the gzip stream ends inside a line", file=file, line=n + 1
            ) from None
        raise RolloutError(f"truncated gzip stream after line {n}", file=file, line=n + 1) from None
    if partial:
        yield n + 1, b"".join(partial), False


def _decode(raw: bytes, file: str, line: int) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise RolloutError(f"not UTF-8 text ({err})", file=file, line=line) from None


def _parse_lines(
    lines: Iterator[tuple[int, bytes, bool]], path: Path, max_records: int | None
) -> Rollout:
    """Header on line 1, one record a line after it -> Rollout."""
    file = str(path)
    first = next(lines, None)
    if first is None or not first[1].strip():
        raise RolloutError("empty file: missing header", file=file, line=1)
    _, raw, ended = first
    header = _loads_line(_decode(raw, file, 1), file, 1, last=not ended)
    header = _check_header(header, file, 1)
    records: list[Any] = []
    # JSON booleans would be silently read as 0/1 by numpy: the checked path rejects them
    typed = True
    u_count = 0
    for n, raw, ended in lines:
        if max_records is not None and len(records) >= max_records:
            raise RolloutError(
                f"more than {max_records} records; refused (secmarl.verify.rollout.MAX_RECORDS)",
                file=file,
                line=n,
            )
        if typed and (b"true" in raw or b"false" in raw):
            typed = False
        u_count += raw.count(b'"u"')
        records.append(_loads_line(_decode(raw, file, n), file, n, last=not ended))
    if not records:
        raise RolloutError("the rollout has a header but no records", file=file, line=2)
    return _build_from_records(
        header, records, path, first_line=2, u_count=u_count if typed else None
    )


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
