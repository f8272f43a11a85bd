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

import numpy as np

from secmarl.errors import RolloutError

from .rollout_checks import _check_arrays, _check_header, _show
from .rollout_model import Rollout

__all__ = ["read_npz"]


def read_npz(p: Path, *, max_bytes: int) -> Rollout:
    """Read and validate an npz log.

    Parameters
    ----------
    p
        The log file (it exists: :func:`secmarl.verify.rollout.read_rollout` checked).
    max_bytes
        Largest total size of the declared arrays
        (:data:`secmarl.verify.rollout.MAX_NPZ_BYTES`).

    Returns
    -------
    Rollout
        With ``lines = None``.

    Raises
    ------
    RolloutError
        Not a readable archive, an array declaring more than it stores or than ``max_bytes``,
        object arrays, a missing or invalid header or array, NaN/inf, non-increasing times, bad
        ``loop``; the message names the file and the array.
    """
    file = str(p)
    try:
        _check_npz_sizes(p, max_bytes)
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


def _check_npz_sizes(p: Path, max_bytes: int) -> None:
    """Refuse arrays whose declared size exceeds their stored data or ``max_bytes`` in total.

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
            if total > max_bytes:
                raise RolloutError(
                    f"the arrays declare {total} bytes, above the limit of {max_bytes}",
                    file=file,
                    field=name,
                )
