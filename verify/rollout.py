"""Rollout logs: the ``secmarl.rollout/1`` format (JSON Lines, gzip, npz) and its reader.

A rollout is a header (scenario, agent names, sampling period ``dt``, ``loop``) and a sequence of
records, either *continuous* samples (time ``t``, one state per agent ``x``, optional inputs
``u``) or *discrete* records (one region name per agent ``q``, exactly one gWTS step each).
``loop = k`` makes the rollout a lasso: after the last record, execution continues at record
``k`` forever.  The format is documented in ``docs/formats.md``.

The reader validates everything a verdict depends on and raises
:class:`secmarl.errors.RolloutError` naming the file, the 1-based line (JSONL; ``None`` for npz)
and the field.  This module is the entry point (:func:`read_rollout`, the reading limits); the
parsed log is :class:`~secmarl.verify.rollout_model.Rollout`, the readers of the two variants
are :mod:`secmarl.verify.rollout_jsonl` and :mod:`secmarl.verify.rollout_npz`, the checks they
share with the writers are in :mod:`secmarl.verify.rollout_checks`.  The writers are in
:mod:`secmarl.verify.write`.

Examples
--------
>>> import tempfile, os, numpy as np
>>> from secmarl.verify import write_rollout
>>> d = tempfile.mkdtemp()
>>> p = os.path.join(d, "run.jsonl")
>>> write_rollout(p, scenario="two_drones", agents=["drone_1"], dt=0.5,
...               t=np.array([0.0, 0.5]), x=np.zeros((2, 1, 2)), u=None, loop=None)
>>> r = read_rollout(p)
>>> r.kind, r.x.shape, r.loop
('continuous', (2, 1, 2), None)
"""

from __future__ import annotations

import os
from pathlib import Path

from secmarl.errors import ArgumentTypeError, RolloutError

from .rollout_checks import regular_file
from .rollout_jsonl import read_jsonl
from .rollout_model import FORMAT, Rollout
from .rollout_npz import read_npz

__all__ = ["FORMAT", "Rollout", "read_rollout"]

#: Largest JSON Lines text read (after gzip decompression), in bytes: 1 GiB.  A bigger
#: (or a bomb-like) log is refused with the numbers; long logs belong in the npz variant.
MAX_TEXT_BYTES = 1024**3
#: Longest line of a JSON Lines log, in bytes: 16 MiB (a record of the case study is ~100
#: bytes).  Checked as the text streams in, so a gzip of one endless line is never held.
MAX_LINE_BYTES = 16 * 1024**2
#: Most records (samples or discrete steps) of a log, JSON Lines or npz: 10^7.  An npz member's
#: declared shape is checked against it before anything is allocated.
MAX_RECORDS = 10_000_000
#: Largest total size of the arrays an npz log declares, in bytes: 4 GiB.
MAX_NPZ_BYTES = 4 * 1024**3


def read_rollout(path: str | os.PathLike) -> Rollout:
    """Read and validate a rollout log (``.jsonl``, ``.jsonl.gz`` / ``.gz``, or ``.npz``).

    Parameters
    ----------
    path
        The log file (a ``str`` or ``os.PathLike``; a regular file, never a FIFO or a device).
        The format is chosen by the name: ``.npz`` is the binary variant, a name ending in
        ``.gz`` is gzip-compressed JSON Lines, anything else is JSON Lines.

    Returns
    -------
    Rollout

    Raises
    ------
    RolloutError
        Missing or non-regular file, unreadable file, truncated line, invalid JSON, not one
        record per line, missing header, unknown format version, wrong agent count or
        dimension, NaN/inf, non-increasing times, bad ``loop``, a reading limit passed; the
        message names the file, the line and the field.
    ArgumentTypeError
        ``path`` is not a ``str`` or ``os.PathLike`` (``bytes`` included).

    Notes
    -----
    The limits :data:`MAX_TEXT_BYTES`, :data:`MAX_LINE_BYTES`, :data:`MAX_RECORDS` and
    :data:`MAX_NPZ_BYTES` are read from this module at every call (so setting them here takes
    effect, in forked workers too).
    """
    p = Path(rollout_path(path, "path"))
    regular_file(p)
    try:
        if p.name.endswith(".npz"):
            return read_npz(p, max_bytes=MAX_NPZ_BYTES, max_records=MAX_RECORDS)
        return read_jsonl(
            p, max_bytes=MAX_TEXT_BYTES, max_line_bytes=MAX_LINE_BYTES, max_records=MAX_RECORDS
        )
    except MemoryError:
        size = os.stat(p).st_size
        raise RolloutError(
            f"does not fit in memory ({size} bytes on disk); split the log or verify it on a "
            "machine with more memory",
            file=str(p),
        ) from None


def rollout_path(
    path: object, field: str, what: str = "a rollout file path (str or os.PathLike)"
) -> str:
    """``path`` as a ``str`` if it is a non-empty ``str`` or ``os.PathLike`` naming one.

    Raises
    ------
    ArgumentTypeError
        Naming ``field``: another type, ``bytes`` (decode it with ``os.fsdecode`` first), or an
        empty path.
    """
    if isinstance(path, bytes | bytearray):
        raise ArgumentTypeError(
            f"a bytes path is not accepted ({_short(path)}): pass a str or pathlib.Path "
            "(os.fsdecode(path))",
            field=field,
        )
    if not isinstance(path, str | os.PathLike):
        raise ArgumentTypeError(
            f"must be {what}, got {type(path).__name__}",
            field=field,
        )
    text = os.fspath(path)
    if not isinstance(text, str):
        raise ArgumentTypeError(
            f"os.fspath gives {type(text).__name__}, not str: pass a str path", field=field
        )
    if not text:
        raise ArgumentTypeError("is an empty path", field=field)
    return text


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
