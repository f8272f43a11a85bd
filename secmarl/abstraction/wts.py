"""Weighted transition systems of single agents (paper Definition 1, extended in Section 3.1).

A :class:`WTS` is the frozen model of one agent's abstracted motion: the regions it can be in
(states), where it may start, which region-to-region moves are dynamically feasible (with their
weights and, for geometric scenarios, the QP segment that realises them), and the security data
the intruder model needs: the observation symbol ``H_i(q)`` and whether ``q`` is in ``Q_S^i``.

States are integers ``0 .. n-1`` indexing :attr:`WTS.states` (the region names), the same order
as the scenario's ``[[regions]]``.  Every consumer (planner, verifier, environment) works on these
integer indices; names are for input and output only.

Examples
--------
>>> wts = WTS(
...     agent="a1", states=("A", "B"), initial=(0,),
...     transitions=(Transition(0, 1, 1.0), Transition(1, 0, 1.0), Transition(1, 1, 0.5)),
...     labels=(frozenset(), frozenset({"goal"})), observations=("y1", "y1"),
...     secret=(False, True),
... )
>>> wts.successors(1)
((0, 1.0), (1, 0.5))
>>> wts.weight(1, 1)
0.5
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["Segment", "Transition", "Rejected", "WTS"]


@dataclass(frozen=True, eq=False)
class Segment:
    """The sampled continuous motion realising one transition (the QP solution).

    Attributes
    ----------
    t : ndarray, shape (steps + 1,)
        Sample times from 0 to ``horizon``.
    x : ndarray, shape (steps + 1, n)
        States at the sample times; ``x[0]`` and ``x[-1]`` are the two centroids.
    u : ndarray, shape (steps, m)
        Inputs, held constant on ``[t[k], t[k+1])`` (zero-order hold).
    cost : float
        The QP objective, ``sum_k |u_k|^2 dt``.
    crossing_index : int
        Index ``k_c`` of the sample at ``t_c`` (equal to 0 for a self-loop).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float
    crossing_index: int


@dataclass(frozen=True)
class Transition:
    """A feasible transition ``source -> target`` with a positive ``weight``."""

    source: int
    target: int
    weight: float
    segment: Segment | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Rejected:
    """A candidate transition removed from the WTS, and why (e.g. ``"QP infeasible"``)."""

    source: int
    target: int
    reason: str


@dataclass(frozen=True, eq=False)
class WTS:
    """One agent's weighted transition system with security data.

    Attributes
    ----------
    agent : str
        The agent's name.
    states : tuple of str
        Region names; state ``i`` is region ``states[i]``.
    initial : tuple of int
        Initial states ``Q_0^i`` (sorted).
    transitions : tuple of Transition
        The feasible transitions ``->_i`` with weights ``w_i``.
    labels : tuple of frozenset of str
        ``L_i(q)`` per state: the region's labels (atomic propositions without agent suffix).
    observations : tuple of str
        ``H_i(q)`` per state.
    secret : tuple of bool
        ``q in Q_S^i`` per state.
    rejected : tuple of Rejected
        Candidate transitions that were removed, with the reason (for ``scenario show``).
    """

    agent: str
    states: tuple[str, ...]
    initial: tuple[int, ...]
    transitions: tuple[Transition, ...]
    labels: tuple[frozenset[str], ...]
    observations: tuple[str, ...]
    secret: tuple[bool, ...]
    rejected: tuple[Rejected, ...] = ()

    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.states)

    @cached_property
    def _index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.states)}

    def index(self, name: str) -> int:
        """Integer state of region ``name`` (``KeyError`` if unknown)."""
        return self._index[name]

    @cached_property
    def _by_pair(self) -> dict[tuple[int, int], Transition]:
        return {(tr.source, tr.target): tr for tr in self.transitions}

    @cached_property
    def _succ(self) -> tuple[tuple[tuple[int, float], ...], ...]:
        out: list[list[tuple[int, float]]] = [[] for _ in self.states]
        for tr in sorted(self.transitions, key=lambda t: (t.source, t.target)):
            out[tr.source].append((tr.target, tr.weight))
        return tuple(tuple(s) for s in out)

    def successors(self, state: int) -> tuple[tuple[int, float], ...]:
        """``(target, weight)`` pairs of the feasible transitions out of ``state``."""
        return self._succ[state]

    def has_transition(self, source: int, target: int) -> bool:
        """Whether ``source -> target`` is a feasible transition."""
        return (source, target) in self._by_pair

    def weight(self, source: int, target: int) -> float:
        """Weight of ``source -> target`` (``KeyError`` if it is not a transition)."""
        return self._by_pair[(source, target)].weight

    def segment(self, source: int, target: int) -> Segment | None:
        """The QP segment of ``source -> target``, or ``None`` for abstract scenarios."""
        return self._by_pair[(source, target)].segment

    @cached_property
    def weight_matrix(self) -> np.ndarray:
        """Dense ``(n, n)`` matrix of weights with ``inf`` where there is no transition."""
        w = np.full((self.n_states, self.n_states), np.inf)
        for tr in self.transitions:
            w[tr.source, tr.target] = tr.weight
        return w

    @cached_property
    def observation_ids(self) -> np.ndarray:
        """Observations as small integers (equal symbols get equal ids), shape ``(n,)``."""
        symbols = {s: k for k, s in enumerate(sorted(set(self.observations)))}
        return np.array([symbols[s] for s in self.observations], dtype=np.int64)

    def rejected_reason(self, source: int, target: int) -> str | None:
        """Why ``source -> target`` was removed, or ``None`` if it was never rejected."""
        for r in self.rejected:
            if (r.source, r.target) == (source, target):
                return r.reason
        return None
