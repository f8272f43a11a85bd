"""The parsed rollout log: the format identifier ``secmarl.rollout/1`` and :class:`Rollout`.

A rollout is a header (scenario, agent names, sampling period ``dt``, ``loop``) and a sequence of
records, either *continuous* samples (time ``t``, one state per agent ``x``, optional inputs
``u``) or *discrete* records (one region name per agent ``q``, exactly one gWTS step each).
``loop = k`` makes the rollout a lasso: after the last record, execution continues at record
``k`` forever.  The format is documented in ``docs/formats.md``; logs are read by
:func:`secmarl.verify.rollout.read_rollout` and written by :mod:`secmarl.verify.write`.

Examples
--------
>>> r = Rollout(None, {"format": FORMAT, "agents": ["a"]}, "discrete", ("a",), None, None,
...             q=(("A",), ("B",)))
>>> r.n_records, r.line_of(0), r.file
(2, None, None)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

__all__ = ["FORMAT", "Rollout"]

FORMAT = "secmarl.rollout/1"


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
