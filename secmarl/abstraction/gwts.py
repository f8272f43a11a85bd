"""The global weighted transition system ``T_g`` of all agents (paper Definition 2).

:func:`global_wts` is the synchronous product of the agents' WTSs, with ``w_g = sum_i w_i`` and
``H_g(q) = (H_1(q^1), ..., H_M(q^M))`` (:func:`observation`); :func:`letter_of` labels a global
state with one letter of agent-indexed propositions.  This is the *explicit* construction,
written to be read next to the paper: the fast planner (:mod:`secmarl.plan.astar`) never
builds it, Algorithm 1 (:mod:`secmarl.plan.algorithm1`) builds exactly this.

A transition system here is anything with ``states``, ``initial``, ``edges`` (a mapping from a
state to its ``(target, weight)`` pairs) and a method ``real(state)`` giving the real global
state whose letter labels it (:class:`System`); :class:`GlobalWTS` (this module) and
:class:`secmarl.security.twin.TwinWTS` both are.

Examples
--------
>>> from secmarl.abstraction.wts import WTS, Transition
>>> w = WTS(agent="a", states=("A", "B"), initial=(0,),
...         transitions=(Transition(0, 1, 1.0), Transition(1, 1, 1.0)),
...         labels=(frozenset(), frozenset({"goal"})), observations=("y", "y"),
...         secret=(False, True))
>>> g = global_wts([w, w])
>>> g.edges[(0, 0)]
(((1, 1), 2.0),)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from secmarl.abstraction.wts import WTS
from secmarl.ltl.labels import global_letter
from secmarl.util.budget import current as current_budget

__all__ = [
    "GlobalState",
    "GlobalWTS",
    "System",
    "global_wts",
    "observation",
    "letter_of",
]

GlobalState = tuple[int, ...]
"""One region index per agent, in ``[[agents]]`` order."""


class System(Protocol):
    """What :func:`product` needs of a (secure) global transition system."""

    states: tuple[Hashable, ...]
    initial: tuple[Hashable, ...]
    edges: Mapping[Hashable, tuple[tuple[Hashable, float], ...]]

    def real(self, state: Hashable) -> GlobalState: ...


@dataclass(frozen=True)
class GlobalWTS:
    """A global WTS ``T_g`` (Def. 2) or one of its restrictions (Def. 10).

    Attributes
    ----------
    wts : tuple of WTS
        The agents' transition systems.
    states : tuple of GlobalState
        ``Q_g`` (sorted).
    initial : tuple of GlobalState
        ``Q_{g,0}`` (sorted).
    edges : mapping
        ``edges[q]`` lists the ``(q', w_g(q, q'))`` with ``(q, q') in ->_g``.
    """

    wts: tuple[WTS, ...]
    states: tuple[GlobalState, ...]
    initial: tuple[GlobalState, ...]
    edges: Mapping[GlobalState, tuple[tuple[GlobalState, float], ...]]

    def real(self, state: GlobalState) -> GlobalState:
        """The state itself (a gWTS has no copy component)."""
        return state

    @property
    def n_edges(self) -> int:
        """Number of transitions."""
        return sum(len(v) for v in self.edges.values())


def observation(wts: Sequence[WTS], q: GlobalState) -> tuple[str, ...]:
    """``H_g(q) = (H_1(q^1), ..., H_M(q^M))``."""
    return tuple(w.observations[qi] for w, qi in zip(wts, q, strict=True))


def letter_of(
    wts: Sequence[WTS], aps: frozenset[str] | None = None
) -> Callable[[GlobalState], frozenset[str]]:
    """``q -> L_g(q)`` flattened into one letter (:func:`secmarl.ltl.labels.global_letter`)."""

    def letter(q: GlobalState) -> frozenset[str]:
        return global_letter([w.labels[qi] for w, qi in zip(wts, q, strict=True)], aps)

    return letter


def global_wts(wts: Sequence[WTS]) -> GlobalWTS:
    """The synchronous product ``T_g`` of the agents' WTSs (Definition 2).

    Every agent takes one transition per step; ``w_g`` is the sum of the agents' weights.
    """
    wts = tuple(wts)
    guard = current_budget()
    if guard is not None:  # refuse up front: the state tuple below is built whole
        guard.check("global WTS", math.prod(w.n_states for w in wts))
    states = tuple(itertools.product(*(range(w.n_states) for w in wts)))
    initial = tuple(sorted(itertools.product(*(w.initial for w in wts))))
    edges: dict[GlobalState, tuple[tuple[GlobalState, float], ...]] = {}
    for q in states:
        local = [w.successors(qi) for w, qi in zip(wts, q, strict=True)]
        out = []
        for combo in itertools.product(*local):
            if guard is not None:  # counts edges: a state can have prod_i |succ_i| of them
                guard.check("global WTS", len(edges) + len(out))
            target = tuple(t for t, _ in combo)
            out.append((target, float(sum(wt for _, wt in combo))))
        edges[q] = tuple(out)
    return GlobalWTS(wts, states, initial, edges)
