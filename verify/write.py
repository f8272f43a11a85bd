"""Writing rollout logs (``secmarl.rollout/1``): continuous and discrete, JSONL / gzip / npz.

Writers validate their input and write to a temporary file in the target folder that is renamed
over the target at the end (``os.replace``), so a failed write never leaves a half-written log.
The format is documented in ``docs/formats.md``.

Examples
--------
>>> import os, tempfile
>>> p = os.path.join(tempfile.mkdtemp(), "d.jsonl")
>>> write_discrete_rollout(p, scenario="example1", agents=["agent1", "agent2"],
...                        states=[["D", "E"], ["E", "B"]], loop=None)
>>> open(p).read().splitlines()[1]
'{"q": ["D", "E"]}'
"""

from __future__ import annotations

import gzip
import io
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import RolloutError
from secmarl.util.atomic import atomic_path

from .rollout_checks import _check_arrays, _check_header
from .rollout_model import FORMAT

__all__ = ["write_rollout", "write_discrete_rollout"]

_RESERVED = ("format", "scenario", "agents", "dt", "loop")


def _header(
    scenario: str,
    agents: Sequence[str],
    dt: float | None,
    loop: int | None,
    metadata: Mapping | None,
) -> dict[str, Any]:
    header: dict[str, Any] = {
        "format": FORMAT,
        "scenario": str(scenario),
        "agents": [str(a) for a in agents],
        "dt": None if dt is None else float(dt),
        "loop": None if loop is None else int(loop),
    }
    for key, value in (metadata or {}).items():
        if key in _RESERVED:
            raise ValueError(f"metadata may not set the reserved header key {key!r}")
        header[str(key)] = value
    _check_header(json.loads(json.dumps(header)), "<header>", None)
    return header


def _atomic_write(path: Path, write: Callable[[io.BufferedWriter], None]) -> None:
    with atomic_path(path, suffix=".tmp") as tmp, open(tmp, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())


def _write_jsonl(path: Path, header: dict[str, Any], lines: Callable[[], Any]) -> None:
    def write(fh: io.BufferedWriter) -> None:
        out: Any = fh
        gz = None
        if path.name.endswith(".gz"):
            gz = out = gzip.GzipFile(fileobj=fh, mode="wb", mtime=0)
        out.write((json.dumps(header) + "\n").encode())
        buf: list[str] = []
        for s in lines():
            buf.append(s)
            if len(buf) >= 4096:
                out.write(("\n".join(buf) + "\n").encode())
                buf.clear()
        if buf:
            out.write(("\n".join(buf) + "\n").encode())
        if gz is not None:
            gz.close()

    _atomic_write(path, write)


def write_rollout(
    path: str | os.PathLike,
    *,
    scenario: str,
    agents: Sequence[str],
    dt: float,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray | None,
    loop: int | None,
    metadata: dict | None = None,
) -> None:
    """Write a continuous rollout (``.jsonl``, ``.jsonl.gz`` / ``.gz``, or ``.npz`` by name).

    Parameters
    ----------
    path
        Output file; written atomically (temporary file + rename).
    scenario
        Scenario reference stored in the header: an absolute path, a path relative to the log's
        folder, or a packaged scenario name.
    agents
        Agent names, one per column of ``x``.
    dt
        Sampling period in seconds.
    t, x, u
        Times ``(T,)`` (strictly increasing), states ``(T, M, n)``, inputs ``(T, M, m)`` or
        ``None``.  ``u[k]`` is the input held on ``[t[k], t[k+1])``.
    loop
        Sample index where execution continues after the last sample (lasso), or ``None``.
    metadata
        Free header keys (may not override ``format``, ``scenario``, ``agents``, ``dt``,
        ``loop``); must be JSON-serialisable.

    Raises
    ------
    RolloutError
        Inconsistent shapes, NaN/inf, non-increasing times, bad ``loop``.
    """
    p = Path(path)
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    u = None if u is None else np.asarray(u, dtype=np.float64)
    M = len(agents)
    if t.ndim != 1 or t.shape[0] == 0:
        raise RolloutError("t must be a non-empty 1-D array", field="t")
    _check_arrays(t, x, u, M, None, lambda k: None)
    if loop is not None and not 0 <= int(loop) < t.shape[0]:
        raise RolloutError(f"loop = {loop} is not a sample index", field="loop")
    header = _header(scenario, agents, dt, loop, metadata)
    if header["dt"] is None:
        raise RolloutError("continuous rollouts need dt", field="dt")
    if p.name.endswith(".npz"):

        def write(fh: io.BufferedWriter) -> None:
            arrays = {"header": np.array(json.dumps(header)), "t": t, "x": x}
            if u is not None:
                arrays["u"] = u
            np.savez(fh, **arrays)

        _atomic_write(p, write)
        return

    def lines():
        # one %-template per record; %r of a Python float is its shortest round-trip repr,
        # which is valid JSON for finite values (checked above)
        def block(dim: int) -> str:
            return "[" + ",".join(["[" + ",".join(["%r"] * dim) + "]"] * M) + "]"

        template = '{"t":%r,"x":' + block(x.shape[2])
        cols = [t[:, None], x.reshape(len(t), -1)]
        if u is not None:
            template += ',"u":' + block(u.shape[2])
            cols.append(u.reshape(len(t), -1))
        template += "}"
        flat = np.concatenate(cols, axis=1)
        for s in range(0, len(t), 65536):
            for row in flat[s : s + 65536].tolist():
                yield template % tuple(row)

    _write_jsonl(p, header, lines)


def write_discrete_rollout(
    path: str | os.PathLike,
    *,
    scenario: str,
    agents: Sequence[str],
    states: Sequence[Sequence[str]],
    loop: int | None,
    metadata: dict | None = None,
) -> None:
    """Write a discrete rollout: one record (one gWTS step) per global state.

    Parameters
    ----------
    path
        Output file (``.jsonl``, ``.gz`` or ``.npz``); written atomically.
    scenario, agents
        As in :func:`write_rollout`.
    states
        ``states[k][i]`` is the region name of agent ``i`` at step ``k``.  Repeated global
        states are self-loop steps; they are never merged.
    loop
        Step index where execution continues after the last step (lasso), or ``None``.
    metadata
        Free header keys; ``dt`` may be given here (seconds per step, default ``null``).
    """
    p = Path(path)
    meta = dict(metadata or {})
    dt = meta.pop("dt", None)
    rows = [tuple(str(s) for s in row) for row in states]
    M = len(agents)
    if not rows:
        raise RolloutError("a rollout needs at least one step", field="states")
    for k, row in enumerate(rows):
        if len(row) != M:
            raise RolloutError(f"{len(row)} regions for {M} agents", field=f"states[{k}]")
    if loop is not None and not 0 <= int(loop) < len(rows):
        raise RolloutError(f"loop = {loop} is not a step index", field="loop")
    header = _header(scenario, agents, dt, loop, meta)
    if p.name.endswith(".npz"):

        def write(fh: io.BufferedWriter) -> None:
            np.savez(fh, header=np.array(json.dumps(header)), q=np.array(rows, dtype=str))

        _atomic_write(p, write)
        return
    _write_jsonl(p, header, lambda: (json.dumps({"q": list(row)}) for row in rows))
