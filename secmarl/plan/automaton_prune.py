"""Simulation pruning of a task automaton's successor sets (:func:`prune`).

Used by :func:`secmarl.plan.task_automaton.task_automaton` on the parts of a per-agent product
(and importable from there as before).
"""

from __future__ import annotations

import itertools

from secmarl.ltl import BuchiAutomaton, Cube, Edge, Guard
from secmarl.util.budget import check_time

__all__ = ["prune"]

_PRUNE_APS = 8  # letters are enumerated: parts over more propositions are left as they are


def prune(aut: BuchiAutomaton) -> BuchiAutomaton:
    """``aut`` without the successors that another successor directly simulates.

    Direct simulation with acceptance: ``t <= t'`` if ``t' in F`` whenever ``t in F`` and every
    move of ``t`` on a letter is matched by a move of ``t'`` on the same letter into a state that
    simulates the target.  Dropping ``t`` from a successor set that contains such a ``t'`` keeps
    the language (a standard result); the translations of ``G F a`` and ``F a`` become
    deterministic this way, which keeps their product small.  Letters over the automaton's
    propositions are enumerated, so only automata over at most 8 propositions are pruned; guards
    of the result are unions of full minterms.
    """
    aps = sorted(aut.aps)
    if len(aps) > _PRUNE_APS:
        return aut
    letters = [frozenset(c) for n in range(len(aps) + 1) for c in itertools.combinations(aps, n)]
    states = range(aut.n_states)
    succ = [[set(aut.successors(q, x)) for x in letters] for q in states]
    acc = aut.accepting
    sim = {(t, u) for t in states for u in states if t not in acc or u in acc}
    changed = True
    steps = 0
    while changed:
        changed = False
        for t, u in sorted(sim):
            if t == u:
                continue
            steps += 1
            if steps & 1023 == 0:
                check_time("task automaton (simulation pruning)", aut.n_states)
            for k in range(len(letters)):
                if any(all((v, w) not in sim for w in succ[u][k]) for v in succ[t][k]):
                    sim.discard((t, u))
                    changed = True
                    break

    def dominated(t: int, targets: set[int]) -> bool:
        return any(u != t and (t, u) in sim and ((u, t) not in sim or u < t) for u in targets)

    edges: dict[tuple[int, int], list[Cube]] = {}
    for q in states:
        for k, x in enumerate(letters):
            keep = [t for t in succ[q][k] if not dominated(t, succ[q][k])]
            cube = Cube(x, frozenset(aps) - x)
            for t in keep:
                edges.setdefault((q, t), []).append(cube)
    return BuchiAutomaton(
        n_states=aut.n_states,
        initial=aut.initial,
        accepting=acc,
        edges=tuple(Edge(q, t, Guard(tuple(cs))) for (q, t), cs in sorted(edges.items())),
        aps=aut.aps,
    )
