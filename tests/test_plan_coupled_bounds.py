"""The pair relaxations of coupled tasks (issue 25 item 3) against brute force.

On small random instances with a swap task ``G F (a_1 & b_2) & G F (b_1 & a_2)`` (agents 1
and 2 tied in one guard cube) the fast planner's bound uses a pair term
(:class:`secmarl.plan.bounds.GroupRelaxation`).  Checked against oracles written from the
definitions (the explicit product ``T_g x NBA`` by Dijkstra, the brute-force lasso optimum of
``test_plan_oracle``): at every node ``(level, s, real)`` the bound is at most the true cost
to go (cheapest path to an accepting product state plus ``(1 - beta) / beta`` times its
cheapest cycle), at least the per-agent bound, the cycle bound at most the true cheapest
cycle, and the planner's optimum is the brute-force one (both kernels, node for node).
"""

from __future__ import annotations

import heapq
import itertools
import math
import random

import pytest
from test_plan_oracle import brute_force_optimum, letter, random_wts, weight

from secmarl.errors import NoPlanError
from secmarl.ltl import translate
from secmarl.plan import kernel_compiled, plan
from secmarl.plan.astar import solve_fast
from secmarl.plan.product_model import _Model

SWAP = "G F (a_1 & b_2) & G F (b_1 & a_2)"
SWAP3 = "G F (a_1 & b_2) & G F (b_1 & a_2) & G F b_3"


def _instance(seed: int):
    rng = random.Random(seed)
    agents = 2 if seed % 3 else 3
    wts = random_wts(rng, agents, rng.randint(3, 4) if agents == 3 else rng.randint(3, 5))
    beta = rng.choice([0.25, 0.5, 0.75, 1.0])
    return wts, SWAP if agents == 2 else SWAP3, beta


def _dijkstra(sources: dict, edges) -> dict:
    dist = dict(sources)
    heap = [(d, x) for x, d in sources.items()]
    heapq.heapify(heap)
    while heap:
        d, x = heapq.heappop(heap)
        if d > dist[x]:
            continue
        for y, w in edges(x):
            if d + w < dist.get(y, math.inf):
                dist[y] = d + w
                heapq.heappush(heap, (d + w, y))
    return dist


def _explicit(wts, aut):
    """The level-0 product ``T_g x NBA`` from the definitions: states ``(q, s)``, edges and
    their reversal (``s' in delta(s, L(q'))``, weight ``sum_i w_i``)."""
    states = list(itertools.product(*(range(w.n_states) for w in wts)))
    fwd: dict = {}
    rev: dict = {}
    for q in states:
        for q2 in states:
            if not all(w.has_transition(a, b) for w, a, b in zip(wts, q, q2, strict=True)):
                continue
            wt = weight(wts, q, q2)
            lt = letter(wts, q2) & aut.aps
            for s in range(aut.n_states):
                for s2 in aut.successors(s, lt):
                    fwd.setdefault((q, s), []).append(((q2, s2), wt))
                    rev.setdefault((q2, s2), []).append(((q, s), wt))
    return states, fwd, rev


def _true_costs(wts, aut, beta):
    """``T[(q, s)]``: min over accepting ``a`` of ``d((q, s), a) + k cyc(a)``, ``cyc`` the true
    cheapest cycle (``k = (1 - beta) / beta``, 0 for ``beta = 1``), and ``cyc`` itself."""
    states, fwd, rev = _explicit(wts, aut)
    k = (1.0 - beta) / beta
    cyc = {}
    for q in states:
        for f in aut.accepting:
            a = (q, f)
            d = _dijkstra({y: w for y, w in fwd.get(a, [])}, lambda x: fwd.get(x, []))
            cyc[a] = d.get(a, math.inf)
    src = {a: k * c for a, c in cyc.items() if c < math.inf}
    return _dijkstra(src, lambda x: rev.get(x, [])), cyc


def _explicit_optimum(wts, aut, beta) -> float:
    """Algorithm 1 from the definitions (security none): the cheapest ``beta d(a) + (1 - beta)
    cyc(a)`` over accepting ``a``, ``d`` from the initial states (first letter read)."""
    _, fwd, _ = _explicit(wts, aut)
    init = {}
    for q in itertools.product(*(w.initial for w in wts)):
        lt = letter(wts, q) & aut.aps
        for s0 in aut.initial:
            for s in aut.successors(s0, lt):
                init[(q, s)] = 0.0
    d = _dijkstra(init, lambda x: fwd.get(x, []))
    _, cyc = _true_costs(wts, aut, beta) if beta > 0 else _true_costs(wts, aut, 1.0)
    return min(
        (beta * d[a] + (1 - beta) * cyc[a] for a in cyc if a in d and cyc[a] < math.inf),
        default=math.inf,
    )


def _per_agent(model, lvl, s, real):
    return sum((model.U if i < lvl else model.V)[i][s][r] for i, r in enumerate(real))


@pytest.mark.parametrize("seed", range(24))
def test_pair_bound_between_per_agent_bound_and_true_cost(seed):
    wts, formula, beta = _instance(seed)
    aut = translate(formula)
    model = _Model(wts, aut, type_a=False, type_b=False, beta=beta)
    assert model.pairs == [(0, 1)]
    true, cyc = _true_costs(wts, aut, beta)
    M, p = model.M, model.p
    strict = 0
    for real in itertools.product(range(p), repeat=M):
        code = sum(r * st for r, st in zip(real, model.stride, strict=True))
        for s in range(aut.n_states):
            for lvl in range(M):
                h = model.to_accepting((lvl, s, code))
                assert h >= _per_agent(model, lvl, s, real) - 1e-9
                if lvl == 0:
                    assert h <= true.get((tuple(real), s), math.inf) + 1e-9
                else:  # the rest of the step: agents lvl.. move, then the letter is read
                    moves = [wts[i].successors(real[i]) for i in range(lvl, M)]
                    best = math.inf
                    for combo in itertools.product(*moves):
                        q2 = tuple(real[:lvl]) + tuple(r for r, _ in combo)
                        w = sum(x for _, x in combo)
                        lt = letter(wts, q2) & aut.aps
                        for s2 in aut.successors(s, lt):
                            best = min(best, w + true.get((q2, s2), math.inf))
                    assert h <= best + 1e-9
                strict += h > _per_agent(model, lvl, s, real) + 1e-9
            if s in aut.accepting and cyc[(tuple(real), s)] < math.inf:
                assert model.cycle_lower(s, list(real)) <= cyc[(tuple(real), s)] + 1e-9
    if seed == 0:
        assert strict > 0  # the pair term is stronger somewhere (else nothing is tested)


def test_pair_bound_is_stronger_on_some_instances():
    stronger = pruned = 0
    for seed in range(24):
        wts, formula, beta = _instance(seed)
        model = _Model(wts, translate(formula), type_a=False, type_b=False, beta=beta)
        pruned += any(not all(c) for row in model._cube_sat for c in row)
        for s, x in itertools.product(range(model.aut.n_states), range(model.p**model.M)):
            real = model.real_of(x)
            stronger += model.to_accepting((0, s, x)) > _per_agent(model, 0, s, real) + 1e-9
    assert stronger > 0
    assert pruned > 0  # the instances exercise bounds.satisfiable_cubes as well


@pytest.mark.parametrize("seed", range(24))
def test_planner_optimum_with_pair_bound_is_brute_force(seed):
    wts, formula, beta = _instance(seed)
    aut = translate(formula)
    security = ("none", "A", "B", "AB")[seed % 4]
    best = brute_force_optimum(wts, aut, security, beta, 5 if len(wts) == 2 else 4)
    kernels = ["python"] + (["compiled"] if kernel_compiled.AVAILABLE else [])
    results = [solve_fast(wts, aut, security, beta, kernel=k) for k in kernels]
    for res in results:
        if isinstance(res, tuple):  # no lasso: brute force (bounded length) finds none either
            assert best is None
            if security == "none":
                assert _explicit_optimum(wts, aut, beta) == math.inf
            else:
                with pytest.raises(NoPlanError):
                    plan(
                        None,
                        algorithm="paper",
                        security=security,
                        wts=wts,
                        automaton=aut,
                        beta=beta,
                    )
            continue
        if best is not None:
            assert res.cost <= best[0] + 1e-9  # brute force is length-bounded: an upper bound
        if security == "none":
            assert math.isclose(res.cost, _explicit_optimum(wts, aut, beta))
        else:  # Algorithm 1 as written (explicit secure product, Dijkstra per accepting state)
            paper = plan(
                None, algorithm="paper", security=security, wts=wts, automaton=aut, beta=beta
            )
            assert math.isclose(res.cost, paper.cost)
        # the plan itself is a lasso, so no plan is cheaper than the optimum: re-derive J
        seq = [q for q, _ in res.prefix] + [q for q, _ in res.suffix]
        loop = len(res.prefix)
        closed = seq + [seq[loop]]
        pc = sum(
            weight(wts, a, b)
            for a, b in zip(closed[: loop + 1], closed[1 : loop + 1], strict=False)
        )
        sc = sum(weight(wts, a, b) for a, b in zip(closed[loop:], closed[loop + 1 :], strict=False))
        assert math.isclose(res.cost, beta * pc + (1 - beta) * sc)
    plain = solve_fast(wts, aut, security, beta, kernel="python", bound="plain")
    if not isinstance(plain, tuple):  # the per-agent plain bound: the same optimum
        assert math.isclose(results[0].cost, plain.cost)
    if len(results) == 2 and not isinstance(results[0], tuple):
        py, cc = results
        for field in ("prefix", "suffix", "cost", "nodes", "states", "edges", "cycle_searches"):
            assert getattr(py, field) == getattr(cc, field), field
