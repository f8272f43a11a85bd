"""Reading npz rollout logs: a JSON ``header`` string array and ``t``/``x``/``u`` or ``q`` arrays.

Every member's declared size is checked against its stored data and the caller's total byte
limit from the ``.npy`` headers alone, before numpy allocates anything; then the arrays are
checked like the records of a JSON Lines log.  Errors are :class:`secmarl.errors.RolloutError`
naming the file and the array (npz logs have no lines).
:func:`secmarl.verify.rollout.read_rollout` is the entry point.

Examples
--------
>>> import json, os, tempfile
>>> import numpy as np
>>> p = os.path.join(tempfile.mkdtemp(), "run.npz")
>>> header = json.dumps({"format": "secmarl.rollout/1", "agents": ["a"]})
>>> np.savez(p, header=np.array(header), q=np.array([["A"], ["B"]]))
>>> r = read_npz(Path(p), max_bytes=1 << 20)
>>> r.kind, r.q, r.line_of(0)
('discrete', (('A',), ('B',)), None)
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import BinaryIO

import numpy as np

from secmarl.errors import RolloutError

from .rollout_checks import _check_arrays, _check_header, _show, open_regular
from .rollout_model import Rollout

__all__ = ["read_npz"]


def read_npz(p: Path, *, max_bytes: int, max_records: int | None = None) -> Rollout:
    """Read and validate an npz log.

    Parameters
    ----------
    p
        The log file (it exists: :func:`secmarl.verify.rollout.read_rollout` checked).
    max_bytes
        Largest total size of the declared arrays
        (:data:`secmarl.verify.rollout.MAX_NPZ_BYTES`).
    max_records
        Most records (the first dimension of ``t``, ``x``, ``u`` and ``q``;
        :data:`secmarl.verify.rollout.MAX_RECORDS`); default no limit.

    Returns
    -------
    Rollout
        With ``lines = None``.

    Raises
    ------
    RolloutError
        Not a readable archive, an encrypted member or one compressed by a method other than
        stored, deflate, bzip2 or lzma, an array declaring more than it stores, than
        ``max_bytes`` or than ``max_records`` records, object arrays, a missing or invalid
        header or array, NaN/inf, non-increasing times, bad ``loop``; the message names the
        file and the array.
    """
    file = str(p)
    with open_regular(p) as fh:
        try:
            _check_npz_sizes(fh, file, max_bytes, max_records)
            fh.seek(0)
            with np.load(fh, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except RolloutError:
            raise
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
            raise RolloutError(
                f"not a readable npz archive ({err}); truncated?", file=file
            ) from err
        except (NotImplementedError, RuntimeError) as err:  # what zipfile cannot decompress
            raise RolloutError(f"cannot read the npz archive ({err})", file=file) from err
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


#: The zip compression methods ``zipfile`` reads (stored, deflate, bzip2, lzma).
_METHODS = {
    zipfile.ZIP_STORED: "stored",
    zipfile.ZIP_DEFLATED: "deflate",
    zipfile.ZIP_BZIP2: "bzip2",
    zipfile.ZIP_LZMA: "lzma",
}
_RECORD_ARRAYS = ("t", "x", "u", "q")


def _check_npz_sizes(fh: BinaryIO, file: str, max_bytes: int, max_records: int | None) -> None:
    """Refuse members that cannot be read or whose declared size is too large, before numpy
    allocates anything.

    Reads the zip directory and each member's ``.npy`` header only: an encrypted member or an
    unknown compression method is refused by its flags, and a member declaring more bytes than
    it stores, more than ``max_bytes`` in total, or a record array (``t``, ``x``, ``u``,
    ``q``) with more than ``max_records`` records is refused by its declared shape (a
    compressed npz of zeros declaring ``(10**8, ...)`` would otherwise be inflated in memory).
    """
    total = 0
    with zipfile.ZipFile(fh) as zf:
        for info in zf.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            if info.flag_bits & 0x1:
                raise RolloutError(
                    "the member is encrypted; npz logs are plain zip archives",
                    file=file,
                    field=name,
                )
            if info.compress_type not in _METHODS:
                raise RolloutError(
                    f"unknown zip compression method {info.compress_type}; npz logs use "
                    f"{', '.join(_METHODS.values())}",
                    file=file,
                    field=name,
                )
            with zf.open(info) as member:
                try:
                    version = np.lib.format.read_magic(member)
                    read = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read(member)
                except (ValueError, EOFError, SyntaxError, TypeError) as err:
                    raise RolloutError(
                        f"not a valid .npy array header ({err})", file=file, field=name
                    ) from None
                header_len = member.tell()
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
            if max_records is not None and name in _RECORD_ARRAYS and shape[:1] > (max_records,):
                raise RolloutError(
                    f"declares {shape[0]} records (shape {shape}), above the limit of "
                    f"{max_records} (secmarl.verify.rollout.MAX_RECORDS)",
                    file=file,
                    field=name,
                )
            total += need
            if total > max_bytes:
                raise RolloutError(
                    f"the arrays declare {total} bytes, above the limit of {max_bytes}",
                    file=file,
                    field=name,
                )
