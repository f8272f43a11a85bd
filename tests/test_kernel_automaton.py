"""The task automaton inside the compiled kernel (issue 25) against the Python reference kernel.

The compiled kernel evaluates guards as cubes over bit sets of propositions
(``kernel/automaton.hpp``); the Python kernel calls ``BuchiAutomaton.successors``, which
evaluates each :class:`~secmarl.ltl.Guard` on the letter as a set (the direct semantics).  A
wrong successor set changes the edge counter or the plan, so on random automata both kernels
must agree on the plan and every counter.  The automata are drawn by hand, not translated:
random cubes over more than 64 propositions (letters of two words), negated literals, bare
and agent-indexed propositions, several accepting states; per-agent products of such parts;
and the callback path (an automaton type the kernel does not compile).
"""

from __future__ import annotations

import dataclasses
import random

import pytest
from test_plan_kernel import _both, _same
from test_plan_oracle import random_wts

from secmarl.ltl import BuchiAutomaton, Cube, Edge, Guard
from secmarl.plan import kernel_compiled as _compiled
from secmarl.plan.astar import solve_fast
from secmarl.plan.product_model import _Model
from secmarl.plan.task_automaton import ProductAutomaton

pytestmark = pytest.mark.skipif(not _compiled.AVAILABLE, reason="the kernel is not built")

_LABELS = [f"l{j}" for j in range(40)]


def _labelled_wts(rng: random.Random, agents: int, regions: int):
    """Random agents whose regions carry random subsets of 40 labels."""
    labels = tuple(frozenset(x for x in _LABELS if rng.random() < 0.12) for _ in range(regions))
    return [dataclasses.replace(w, labels=labels) for w in random_wts(rng, agents, regions)]


def _random_nba(rng: random.Random, aps: list[str], n: int) -> BuchiAutomaton:
    """A random automaton over ``aps``: every state has a ``true`` move (so runs go on) and
    random guarded edges of one to three cubes of one to three literals."""
    edges = []
    for s in range(n):
        for t in range(n):
            if t == (s + 1) % n:
                edges.append(Edge(s, t, Guard.true()))
                continue
            if rng.random() < 0.5:
                continue
            cubes = []
            for _ in range(rng.randint(1, 3)):
                lits = rng.sample(aps, rng.randint(1, 3))
                pos = frozenset(a for a in lits if rng.random() < 0.6)
                cubes.append(Cube(pos, frozenset(lits) - pos))
            edges.append(Edge(s, t, Guard(tuple(cubes))))
    accepting = frozenset(s for s in range(n) if rng.random() < 0.4) or frozenset({n - 1})
    return BuchiAutomaton(
        n_states=n, initial=(0,), accepting=accepting, edges=tuple(edges), aps=frozenset(aps)
    )


def _aps(agents: int) -> list[str]:
    """Bare and indexed propositions over the 40 labels: 40 * (agents + 1) > 64."""
    return _LABELS + [f"{x}_{k}" for x in _LABELS for k in range(1, agents + 1)]


class _Wrapped(BuchiAutomaton):
    """A Büchi automaton of a type the kernel does not compile (its successors are called)."""


@pytest.mark.parametrize("seed", range(30))
def test_guards_over_two_words_of_propositions(seed):
    rng = random.Random(2500 + seed)
    agents = rng.choice([2, 3])
    wts = _labelled_wts(rng, agents, rng.randint(3, 6))
    aut = _random_nba(rng, _aps(agents), rng.randint(2, 5))
    assert len(aut.aps) > 64
    model = _Model(wts, aut, False, False)
    assert _compiled._automaton_spec(model) is not None  # the compiled path
    _same(*_both(wts, aut, ("none", "A", "B", "AB")[seed % 4], rng.choice([0.0, 0.5, 1.0])))


@pytest.mark.parametrize("seed", range(20))
def test_products_of_random_parts(seed):
    """Per-agent parts over disjoint propositions (agent 1's and agent 2's), degeneralized."""
    rng = random.Random(3500 + seed)
    wts = _labelled_wts(rng, 2, rng.randint(3, 5))
    parts = [
        _random_nba(rng, [f"{x}_{k}" for x in _LABELS[:20]], rng.randint(2, 3)) for k in (1, 2)
    ]
    aut = ProductAutomaton(parts)
    model = _Model(wts, aut, False, False)
    assert _compiled._automaton_spec(model) is not None
    _same(*_both(wts, aut, ("none", "A", "B", "AB")[seed % 4], 0.5))


def test_the_callback_path_agrees_too():
    """An automaton type the kernel does not compile: successors come from Python calls."""
    found = 0
    for seed in range(12):
        rng = random.Random(4500 + seed)
        wts = _labelled_wts(rng, 2, rng.randint(3, 5))
        a = _random_nba(rng, _aps(2), 3)
        aut = _Wrapped(a.n_states, a.initial, a.accepting, a.edges, a.aps)
        assert _compiled._automaton_spec(_Model(wts, aut, False, False)) is None
        py, cc = _both(wts, aut, "AB", 0.5)
        _same(py, cc)
        found += not isinstance(py, tuple)
    assert found >= 3  # not only failures


def test_random_automata_give_plans():
    """The instances above are not all plan-less (then only failure stages would be compared)."""
    plans = 0
    for seed in range(30):
        rng = random.Random(2500 + seed)
        agents = rng.choice([2, 3])
        wts = _labelled_wts(rng, agents, rng.randint(3, 6))
        aut = _random_nba(rng, _aps(agents), rng.randint(2, 5))
        py = solve_fast(wts, aut, ("none", "A", "B", "AB")[seed % 4], 0.5, kernel="python")
        plans += not isinstance(py, tuple)
    assert plans >= 10


@pytest.mark.parametrize("seed", range(8))
def test_the_called_back_cycle_bound_agrees(seed, monkeypatch):
    """The cycle bound of a monolithic automaton called back in Python (too large to hand
    over) instead of evaluated from its tables."""
    monkeypatch.setattr(_compiled, "_DENSE_WALKS", 0)
    rng = random.Random(2500 + seed)
    wts = _labelled_wts(rng, 2, rng.randint(3, 6))
    aut = _random_nba(rng, _aps(2), rng.randint(2, 5))
    assert callable(_compiled._cycle_lower_spec(_Model(wts, aut, False, False)))
    _same(*_both(wts, aut, ("none", "A", "B", "AB")[seed % 4], 0.5))
