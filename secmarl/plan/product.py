"""The product of a (secure) transition system with the task's Büchi automaton (Def. 11).

:func:`product` builds the PBA ``A_P`` explicitly, for Algorithm 1 (:mod:`secmarl.plan.algorithm1`)
and the diagnosis, with one deliberate correction of the paper: the paper reads the label of the
*target* state on every edge, so the label of the initial state is never read.  secmarl reads
the trace from its first letter: the initial product states are
``{(x0, s') : x0 in X_0, s0 in S_0, s' in delta(s0, L(x0))}``, an edge ``(x, s) -> (x', s')``
exists iff ``x -> x'`` and ``s' in delta(s, L(x'))``, and ``F_P = X x F``.  A plan's trace
``L(x0) L(x1) ...`` is then exactly the word the verifier checks.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable

import networkx as nx

from secmarl.abstraction.gwts import GlobalState, System
from secmarl.util.budget import current as current_budget

__all__ = ["product"]


def product(
    system: System, automaton, letter: Callable[[GlobalState], Iterable[str]]
) -> tuple[nx.DiGraph, list[tuple[Hashable, int]], list[tuple[Hashable, int]]]:
    """The product Büchi automaton ``A_P = system x B`` (Def. 11, reading the first letter).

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
