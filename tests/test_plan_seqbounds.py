"""The cycle searches' bound on per-agent product automata against independent oracles.

:meth:`~secmarl.plan.task_automaton.ProductAutomaton.cycle_tables` and
:meth:`~secmarl.plan.task_automaton.ProductAutomaton.cycle_layers` give the cycle search of
a per-agent product automaton its A* bound: per agent the largest class value, summed.  Here,
on random small instances (no copies: the bound only reads the real part of a node):

* the micro-move graph of ``T_g x product`` is built directly (agent ``l`` moves at level
  ``l``, the letter is read when the last agent has moved), and for every reachable accepting
  level-0 node the exact cost back to it from every node (Dijkstra on the reversed graph) is
  never below the bound; the bound is 0 at the target and consistent on every micro-edge;
* the bound is not vacuous: it beats the plain one (every agent's shortest distance back)
  somewhere;
* on sequencing conjunctions (``G F (a_k & F b_k)`` and friends) the fast planner on the
  on-the-fly product finds the same plan in both kernels (node for node: equal counters) and
  the same optimum as on the explicit product automaton (its own bound), and brute force
  finds nothing cheaper.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random

import pytest
from test_plan_oracle import brute_force_optimum, letter, random_wts

from secmarl.abstraction.wts import WTS, Transition
from secmarl.errors import NoPlanError
from secmarl.plan import plan
from secmarl.plan.astar import _product_terminal_bound, solve_fast
from secmarl.plan.kernel_python import cycle_bound
from secmarl.plan.product_model import _Model
from secmarl.plan.task_automaton import ProductAutomaton, task_automaton

_SEQ = ("G F (a_{k} & F b_{k})", "G F a_{k} & G F b_{k}", "G (a_{k} -> F b_{k})", "G F b_{k}")


def _task(rng: random.Random, agents: int) -> str:
    return " & ".join(rng.choice(_SEQ).format(k=k) for k in range(1, agents + 1))


def _instance(seed: int):
    rng = random.Random(7700 + seed)
    agents = 2 if seed % 3 else 3
    wts = random_wts(rng, agents, rng.randint(2, 4) if agents == 2 else rng.randint(2, 3), 0.45)
    aut = task_automaton(_task(rng, agents), split=True)
    assert isinstance(aut, ProductAutomaton)
    return rng, wts, aut


def _micro_graph(wts, aut):
    """Reachable micro-move nodes ``(level, state, regions)`` and their ``(node, w)`` edges."""
    M = len(wts)

    def succ(node):
        lvl, s, q = node
        for r2, w in wts[lvl].successors(q[lvl]):
            q2 = q[:lvl] + (r2,) + q[lvl + 1 :]
            if lvl + 1 < M:
                yield (lvl + 1, s, q2), w
            else:
                for s2 in aut.successors(s, letter(wts, q2)):
                    yield (0, s2, q2), w

    init = set()
    for q in itertools.product(*(w.initial for w in wts)):
        for s0 in aut.initial:
            init.update((0, s, q) for s in aut.successors(s0, letter(wts, q)))
    edges, stack = {}, list(init)
    while stack:
        u = stack.pop()
        if u in edges:
            continue
        edges[u] = list(succ(u))
        stack.extend(v for v, _ in edges[u] if v not in edges)
    return edges


def _cost_to(edges, target) -> dict:
    """Exact cheapest cost from every node to ``target`` (0 at it), by Dijkstra backwards."""
    back: dict = {}
    for u, out in edges.items():
        for v, w in out:
            back.setdefault(v, []).append((u, w))
    dist, heap, tick = {target: 0.0}, [(0.0, 0, target)], itertools.count(1)
    while heap:
        d, _, x = heapq.heappop(heap)
        if d > dist[x]:
            continue
        for u, w in back.get(x, ()):
            if d + w < dist.get(u, math.inf):
                dist[u] = d + w
                heapq.heappush(heap, (d + w, next(tick), u))
    return dist


def _model(wts, aut, beta=0.5):
    """The planner's model without security (the bounds read only the real part of a node),
    with the per-agent product's prefix bound of :func:`secmarl.plan.astar.solve_fast`."""
    model = _Model(wts, aut, False, False, beta=beta)
    _product_terminal_bound(model, beta)
    return model


def _code(model, q) -> int:
    return sum(r * s for r, s in zip(q, model.stride, strict=True))


def _cycle_h(model, target):
    """The cycle search's bound back to ``target`` (the kernels' :func:`cycle_bound`)."""
    h = cycle_bound(model, target[1], _code(model, target[2]))
    return lambda node: h((node[0], node[1], _code(model, node[2])))


def _prefix_h(model):
    """The prefix search's bound (``model.to_accepting``, the per-agent product's)."""
    return lambda node: model.to_accepting((node[0], node[1], _code(model, node[2]), ()))


@pytest.mark.parametrize("seed", range(30))
def test_cycle_bound_is_admissible_and_consistent(seed):
    _, wts, aut = _instance(seed)
    model = _model(wts, aut)
    edges = _micro_graph(wts, aut)
    targets = sorted(u for u in edges if u[0] == 0 and u[1] in aut.accepting)
    for target in targets[:6]:
        h = _cycle_h(model, target)
        exact = _cost_to(edges, target)
        assert h(target) == 0.0
        for u, out in edges.items():
            hu = h(u)
            assert hu <= exact.get(u, math.inf) + 1e-9, (u, hu, exact.get(u))
            for v, w in out:
                assert hu <= w + h(v) + 1e-9, (u, v, w)


def _lasso_costs(edges, aut, factor: float) -> dict:
    """Per node, the cheapest ``d(u, a) + factor * cyc(a)`` over the accepting level-0 nodes
    ``a`` (``cyc``: the cheapest cycle of one step or more back to ``a``): the objective over
    ``beta`` of the best lasso through a node, minus the cost so far."""
    best: dict = {}
    for a in (u for u in edges if u[0] == 0 and u[1] in aut.accepting):
        to_a = _cost_to(edges, a)
        cyc = min((w + to_a.get(v, math.inf) for v, w in edges[a]), default=math.inf)
        if cyc == math.inf:
            continue
        for u, d in to_a.items():
            best[u] = min(best.get(u, math.inf), d + factor * cyc)
    return best


@pytest.mark.parametrize("seed", range(30))
def test_prefix_bound_is_admissible_and_consistent(seed):
    rng, wts, aut = _instance(seed)
    beta = rng.choice([0.25, 0.5, 0.75])
    model = _model(wts, aut, beta)
    assert model.stop_lb == 0.0 and getattr(model, "sync_tables", None) is not None
    h = _prefix_h(model)
    edges = _micro_graph(wts, aut)
    exact = _lasso_costs(edges, aut, (1 - beta) / beta)
    for u, out in edges.items():
        hu = h(u)
        assert hu <= exact.get(u, math.inf) + 1e-9, (u, hu, exact.get(u))
        for v, w in out:
            assert hu <= w + h(v) + 1e-9, (u, v, w)


def test_bounds_are_not_vacuous():
    """Somewhere the cycle bound exceeds every agent's plain shortest distance back, and the
    prefix bound is exact at many nodes with a lasso."""
    better = exact_hits = 0
    for seed in range(30):
        _, wts, aut = _instance(seed)
        model = _model(wts, aut)
        edges = _micro_graph(wts, aut)
        for target in sorted(u for u in edges if u[0] == 0 and u[1] in aut.accepting)[:3]:
            h = _cycle_h(model, target)
            for u in edges:
                plain = sum(_distance(w, u[2][i], target[2][i]) for i, w in enumerate(wts))
                better += h(u) > plain + 1e-9
        ph = _prefix_h(model)
        for u, v in _lasso_costs(edges, aut, 1.0).items():
            exact_hits += math.isclose(ph(u), v) and v > 0
    assert better >= 50
    assert exact_hits >= 20


def _line_wts(name, succ, labels, start):
    n = len(succ)
    return WTS(
        agent=name,
        states=tuple(f"q{j}" for j in range(n)),
        initial=(start,),
        transitions=tuple(Transition(s, t, w) for s, row in enumerate(succ) for t, w in row),
        labels=labels,
        observations=tuple("y" for _ in range(n)),
        secret=tuple(False for _ in range(n)),
    )


def test_synchronous_part_counts():
    """The prefix bound's synchronous part is what makes it tight when agents must wait: on a
    line 0-1-2-3 (unit moves, ``a`` at 3), agent 1 starts at 2, agent 2 at 0.  Alone, agent
    1 reaches 3 in one step and loops 3-2-3 (2), agent 2 in three steps, the same loop: 1 + 2
    + 3 + 2 = 8 with factor 1.  Together the prefix has one length: agent 1 must walk two more
    steps (3-2-3) before the common accepting position: 10, the true optimum."""
    line = [[(1, 1.0)], [(0, 1.0), (2, 1.0)], [(1, 1.0), (3, 1.0)], [(2, 1.0)]]
    labels = (frozenset(), frozenset(), frozenset(), frozenset({"a"}))
    wts = [_line_wts("r1", line, labels, 2), _line_wts("r2", line, labels, 0)]
    aut = task_automaton("G F a_1 & G F a_2", split=True)
    model = _model(wts, aut, 0.5)
    start = model.initial_nodes()[0]
    free_bound = aut.terminal_bound(model.succ, model.labels, 1.0, horizon=0)[0]
    free = free_bound(0, start[1], model.real_of(start[2]))
    exact = _lasso_costs(_micro_graph(wts, aut), aut, 1.0)
    node = (0, start[1], tuple(model.real_of(start[2])))
    assert free == pytest.approx(8.0)
    assert exact[node] == pytest.approx(10.0)
    assert model.to_accepting(start) == pytest.approx(10.0)


def _distance(w, r, t) -> float:
    dist, heap = {r: 0.0}, [(0.0, r)]
    while heap:
        d, x = heapq.heappop(heap)
        if x == t:
            return d
        if d > dist[x]:
            continue
        for y, c in w.successors(x):
            if d + c < dist.get(y, math.inf):
                dist[y] = d + c
                heapq.heappush(heap, (d + c, y))
    return math.inf


@pytest.mark.parametrize("seed", range(24))
def test_sequencing_plans_equal_across_kernels_and_the_explicit_product(seed):
    rng, wts, aut = _instance(100 + seed)
    security = ("none", "A", "B", "AB")[seed % 4]
    beta = rng.choice([0.25, 0.5, 0.75])
    runs = [solve_fast(wts, aut, security, beta, kernel=k) for k in ("compiled", "python")]
    if isinstance(runs[0], tuple):
        assert runs[0] == runs[1]
    else:
        a, b = runs
        assert (a.cost, a.prefix, a.suffix, a.nodes, a.states, a.edges, a.cycle_searches) == (
            b.cost,
            b.prefix,
            b.suffix,
            b.nodes,
            b.states,
            b.edges,
            b.cycle_searches,
        )
    explicit = aut.to_buchi()
    try:
        flat = plan(
            None, security=security, wts=wts, automaton=explicit, beta=beta, kernel="python"
        )
    except NoPlanError as err:
        assert isinstance(runs[0], tuple) and runs[0][0] == err.stage
        return
    assert not isinstance(runs[0], tuple)
    assert math.isclose(runs[0].cost, flat.cost, rel_tol=1e-9, abs_tol=1e-9)
    brute = brute_force_optimum(wts, explicit, security, beta, 4 if len(wts) == 2 else 3)
    if brute is not None:
        assert runs[0].cost <= brute[0] + 1e-9
