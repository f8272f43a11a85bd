"""Where the drones are and which region switches the abstraction allows (private helpers).

:class:`_Locator` locates all drones in the partition at once with the partition's facet rule;
:func:`allowed_moves` is the table of moves of Definition 7 that the environment
(:mod:`secmarl.envs.secure_drones`) checks every region switch against: a transition of the
agent's WTS between regions that are equal or share a facet, the verifier's two checks
(``secmarl.verify``); :func:`checked_wts` checks WTSs given to the environment.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from secmarl.errors import InputError
from secmarl.geometry import FACET_TOL

__all__ = ["allowed_moves", "checked_wts"]


class _Locator:
    """Vectorised point location with the partition's facet rule (``Partition.locate``).

    All regions' half-spaces are stacked into one matrix, so one product locates every drone.
    """

    def __init__(self, partition: Any, tol: float = FACET_TOL) -> None:
        regions = partition.regions
        k = max(len(r.b) for r in regions)
        n = np.asarray(regions[0].A).shape[1]
        H = np.zeros((len(regions), k, n))
        h = np.ones((len(regions), k))  # padding rows 0 x <= 1 always hold
        for i, r in enumerate(regions):
            H[i, : len(r.b)] = r.A
            h[i, : len(r.b)] = r.b
        self._Ht = np.ascontiguousarray(H.reshape(-1, n).T)
        self._h = (h + tol).reshape(-1)
        self._shape = (len(regions), k)

    def __call__(self, x: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        member = ~(x @ self._Ht > self._h).reshape(len(x), *self._shape).any(axis=2)
        if previous is not None and previous.min() >= 0:
            keep = member[np.arange(len(x)), previous]
            if keep.all():  # the common case: every drone still in its previous region
                return previous
        out = np.where(member.any(axis=1), member.argmax(axis=1), -1)
        if previous is not None:
            ok = previous >= 0
            keep = ok & member[np.arange(len(x)), np.where(ok, previous, 0)]
            out = np.where(keep, previous, out)
        return out


def allowed_moves(partition: Any, wts: Sequence[Any]) -> np.ndarray:
    """``allowed[i, a, b]``: agent ``i`` may go ``a -> b`` in one step of Definition 7.

    Parameters
    ----------
    partition : Partition
        The workspace partition (``secmarl.geometry.partition.partition_of``), for ``adjacency``.
    wts : sequence of WTS
        One WTS per agent over the partition's ``p`` regions.

    Returns
    -------
    numpy.ndarray
        Boolean, shape ``(M, p, p)``: True iff ``a -> b`` is a transition of agent ``i``'s WTS
        and the regions are equal or share a facet (``partition.adjacency``).
    """
    p = len(partition.regions)
    adjacent = np.eye(p, dtype=bool)
    for a, b in partition.adjacency:
        adjacent[a, b] = adjacent[b, a] = True
    allowed = np.zeros((len(wts), p, p), dtype=bool)
    for i, w in enumerate(wts):
        for tr in w.transitions:
            allowed[i, int(tr.source), int(tr.target)] = True
    return allowed & adjacent


def checked_wts(wts: Sequence[Any] | None, n_agents: int, p: int) -> tuple[Any, ...] | None:
    """The agents' WTSs given to the environment, as a tuple, checked (``None`` stays ``None``).

    Parameters
    ----------
    wts : sequence of WTS or None
        One WTS per agent, or ``None`` (the environment builds them when needed).
    n_agents : int
        ``M``, the scenario's number of agents.
    p : int
        The scenario's number of regions.

    Returns
    -------
    tuple of WTS or None

    Raises
    ------
    InputError
        If there are not ``M`` WTSs, each over the ``p`` regions.
    """
    if wts is None:
        return None
    wts = tuple(wts)
    if len(wts) != n_agents or any(int(w.n_states) != p for w in wts):
        raise InputError(
            f"wts must be {n_agents} WTSs over the scenario's {p} regions", field="wts"
        )
    return wts
