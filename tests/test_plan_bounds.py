"""The fast planner's bounds (secmarl.plan.bounds) against independent oracles.

* no cycle through an accepting state of the explicit product ``T_g x NBA`` (built here
  directly from the WTS and the automaton, Dijkstra from every accepting product state) is
  cheaper than the per-agent accepting-cycle bound the prefix search stops on;
* the bound is not vacuous (it often beats the plain one);
* the A* bound with terminal cycle costs (the default) and the plain bound (distances to
  acceptance only) give the same optimum on random instances of every security kind and beta.
  (Both are checked against Algorithm 1 as written and brute force in ``test_plan_random``.)
"""

from __future__ import annotations

import heapq
import itertools
import math
import random

import pytest
from test_plan_conjuncts import _conjunction
from test_plan_oracle import letter, random_wts, weight
from test_plan_random import _instance

from secmarl.ltl import translate
from secmarl.plan.astar import solve_fast
from secmarl.plan.bounds import accepting_cycle_bound
from secmarl.plan.product_model import _Model
from secmarl.plan.task_automaton import task_automaton


def _cheapest_accepting_cycle(wts, aut) -> float:
    """Cheapest cycle of ``T_g x NBA`` (reading the target's letter) through an accepting state,
    by Dijkstra from every accepting product state; inf if there is none."""
    reals = list(itertools.product(*(range(w.n_states) for w in wts)))

    def succ(node):
        q, s = node
        for q2 in itertools.product(*(w.successors(r) for w, r in zip(wts, q, strict=True))):
            q2 = tuple(t for t, _ in q2)
            for s2 in aut.successors(s, letter(wts, q2)):
                yield (q2, s2), weight(wts, q, q2)

    best = math.inf
    for q in reals:
        for f in range(aut.n_states):
            if f not in aut.accepting:
                continue
            src = (q, f)
            dist = {src: 0.0}
            heap = [(0.0, 0, src)]
            tick = itertools.count(1)
            while heap:
                d, _, x = heapq.heappop(heap)
                if d >= best or d > dist[x]:
                    continue
                for y, w in succ(x):
                    if y == src:
                        best = min(best, d + w)
                    elif d + w < dist.get(y, math.inf):
                        dist[y] = d + w
                        heapq.heappush(heap, (d + w, next(tick), y))
    return best


@pytest.mark.parametrize("seed", range(40))
def test_stopping_bound_is_below_every_accepting_cycle(seed):
    rng = random.Random(5300 + seed)
    agents = rng.choice([2, 3])
    wts = random_wts(rng, agents, rng.randint(2, 4))
    if seed % 2:
        aut = task_automaton(_conjunction(rng, agents), split=True)
        explicit, parts = aut.to_buchi(), aut.parts
    else:
        explicit = aut = translate(_instance(seed)[1])
        parts = (aut,)
    succ = [[w.successors(r) for r in range(w.n_states)] for w in wts]
    bound = sum(accepting_cycle_bound(wts, parts, succ))
    assert bound <= _cheapest_accepting_cycle(wts, explicit) + 1e-9


def test_stopping_bound_is_not_vacuous():
    """On G F tasks the bound often beats the plain one (every agent's cheapest closed walk)."""
    better = 0
    for seed in range(20):
        rng = random.Random(seed)
        wts = random_wts(rng, 2, 4)
        aut = translate("G F a_1 & G F b_2")
        model = _Model(wts, aut, False, False)
        exact = _cheapest_accepting_cycle(wts, aut)
        assert model.stop_lb <= exact + 1e-9
        better += model.stop_lb > model.cycle_lb
    assert better >= 5


@pytest.mark.parametrize("seed", range(80))
def test_cycle_bound_and_plain_bound_find_the_same_optimum(seed):
    wts, formula, security, beta = _instance(20_000 + seed)
    aut = translate(formula)
    costs = []
    for bound in ("cycle", "plain"):
        res = solve_fast(wts, aut, security, beta, bound=bound)
        costs.append(res[0] if isinstance(res, tuple) else res.cost)
    if isinstance(costs[0], str):
        assert costs[0] == costs[1]
    else:
        assert math.isclose(costs[0], costs[1], rel_tol=1e-9, abs_tol=1e-9)
