"""Global transition systems and the product with a Büchi automaton (paper Defs. 2, 9, 10).

These are the *explicit* constructions, written to be read next to the paper; the fast planner
(:mod:`secmarl._fast`) never builds them, and the ``paper`` algorithm (:mod:`secmarl._paper`)
builds exactly these.

* :func:`global_wts` -- Definition 2: the synchronous product ``T_g`` of the agents' WTSs, with
  ``w_g = sum_i w_i`` and ``H_g(q) = (H_1(q^1), ..., H_M(q^M))``.
* :func:`type_b_wts` -- Definition 9: ``T_g^B``, the restriction of ``T_g`` to the global states
  in which every agent in a secret state shares its observation with some other agent.
* :func:`product` -- Definition 10 (the PBA ``A_P``) with one deliberate correction: the paper
  reads the label of the *target* state on every edge, so the label of the initial state is never
  read.  secmarl reads the trace from its first letter: the initial product states are
  ``{(x0, s') : x0 in X_0, s0 in S_0, s' in delta(s0, L(x0))}``, an edge ``(x, s) -> (x', s')``
  exists iff ``x -> x'`` and ``s' in delta(s, L(x'))``, and ``F_P = X x F``.  A plan's trace
  ``L(x0) L(x1) ...`` is then exactly the word the verifier checks.

A transition system here is anything with ``states``, ``initial``, ``edges`` (a mapping from a
state to its ``(target, weight)`` pairs) and a method ``real(state)`` giving the real global
state whose letter labels it; :class:`GlobalWTS` (this module) and
:class:`secmarl.twin.TwinWTS` both are.

Examples
--------
>>> from secmarl.wts import WTS, Transition
>>> w = WTS(agent="a", states=("A", "B"), initial=(0,),
...         transitions=(Transition(0, 1, 1.0), Transition(1, 1, 1.0)),
...         labels=(frozenset(), frozenset({"goal"})), observations=("y", "y"),
...         secret=(False, True))
>>> g = global_wts([w, w])
>>> g.edges[(0, 0)]
(((1, 1), 2.0),)
>>> type_b_wts(g).states   # (1, 1): both secret, both observe "y" -> each is covered
((0, 0), (0, 1), (1, 0), (1, 1))
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import networkx as nx

from secmarl._budget import current as current_budget
from secmarl.labels import global_letter
from secmarl.wts import WTS

__all__ = [
    "GlobalState",
    "GlobalWTS",
    "System",
    "global_wts",
    "type_b_wts",
    "is_type_b",
    "observation",
    "letter_of",
    "product",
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
    """A global WTS ``T_g`` (Def. 2) or one of its restrictions (Def. 9).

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


def is_type_b(wts: Sequence[WTS], q: GlobalState) -> bool:
    """Whether ``q in Q_g^B``: each agent in a secret state shares its observation (Def. 9)."""
    obs = observation(wts, q)
    for i, (w, qi) in enumerate(zip(wts, q, strict=True)):
        if w.secret[qi] and not any(obs[k] == obs[i] for k in range(len(q)) if k != i):
            return False
    return True


def letter_of(
    wts: Sequence[WTS], aps: frozenset[str] | None = None
) -> Callable[[GlobalState], frozenset[str]]:
    """``q -> L_g(q)`` flattened into one letter (:func:`secmarl.labels.global_letter`)."""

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


def type_b_wts(g: GlobalWTS) -> GlobalWTS:
    """The Type-B gWTS ``T_g^B`` (Definition 9): ``T_g`` restricted to ``Q_g^B``.

    "All other components are inherited": initial states and transitions are those of ``T_g``
    between kept states.
    """
    keep = {q for q in g.states if is_type_b(g.wts, q)}
    states = tuple(q for q in g.states if q in keep)
    initial = tuple(q for q in g.initial if q in keep)
    edges = {q: tuple((t, w) for t, w in g.edges[q] if t in keep) for q in states}
    return GlobalWTS(g.wts, states, initial, edges)


def product(
    system: System, automaton, letter: Callable[[GlobalState], Iterable[str]]
) -> tuple[nx.DiGraph, list[tuple[Hashable, int]], list[tuple[Hashable, int]]]:
    """The product Büchi automaton ``A_P = system x B`` (Def. 10, reading the first letter).

    Parameters
    ----------
    system
        A gWTS, Type-B gWTS or (secure) Twin-gWTS.
    automaton
        A :class:`secmarl.ltl.BuchiAutomaton` (``n_states``, ``initial``, ``accepting``,
        ``successors(state, letter)``).
    letter
        ``q -> L(q)`` for the real global state ``q`` (restricted to the automaton's APs).

    Returns
    -------
    graph : networkx.DiGraph
        Nodes ``(x, s)`` for all ``x`` in ``system.states`` and NBA states ``s``; an edge
        ``(x, s) -> (x', s')`` with attribute ``weight = w(x, x')`` iff ``x -> x'`` and
        ``s' in delta(s, L(x'))``.
    initial : list
        ``S_{P,0} = {(x0, s') : x0 in X_0, s0 in S_0, s' in delta(s0, L(x0))}``.
    accepting : list
        ``F_P = X x F`` (sorted by insertion order of ``system.states``).
    """
    graph = nx.DiGraph()
    n = automaton.n_states
    letters = {x: frozenset(letter(system.real(x))) for x in system.states}
    for x in system.states:
        for s in range(n):
            graph.add_node((x, s))
    guard = current_budget()
    if guard is not None:
        guard.check("product", len(letters) * n)
    for x in system.states:
        if guard is not None:
            guard.check("product", graph.number_of_nodes())
        for x2, w in system.edges[x]:
            lt = letters[x2]
            for s in range(n):
                for s2 in automaton.successors(s, lt):
                    graph.add_edge((x, s), (x2, s2), weight=w)
    initial = []
    for x in system.initial:
        for s0 in automaton.initial:
            for s2 in automaton.successors(s0, letters[x]):
                if (x, s2) not in initial:
                    initial.append((x, s2))
    accepting = [(x, s) for x in system.states for s in sorted(automaton.accepting)]
    return graph, initial, accepting
