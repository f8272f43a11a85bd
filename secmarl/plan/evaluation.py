"""The cost of a given lasso under the plan objective, or why it is no secure run.

:func:`evaluate` restricts the secure product (real lasso, copies if given, the task's automaton)
to the runs that project onto the given lasso and returns the cost of its cheapest accepting
lasso (Algorithm 1 on the restricted product), so a hand-written or published plan (the paper's)
can be scored exactly as the planner scores its own.  An active budget
(:mod:`secmarl.util.budget`, ``secmarl plan --evaluate --max-states/--timeout``) bounds the
restricted product's states and the time of its searches.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence

import networkx as nx

from secmarl.abstraction.gwts import GlobalState, letter_of, observation
from secmarl.abstraction.wts import WTS
from secmarl.errors import InputError
from secmarl.plan.inputs import as_scenario_or_none, resolve
from secmarl.plan.options import PlanOptions
from secmarl.plan.result import Evaluation, PlanStats, lasso_costs, make_plan, run_costs
from secmarl.security.type_b import is_type_b
from secmarl.util.budget import current as current_budget

__all__ = ["evaluate"]


def _path_problem(wts, seq, nxt, k, security) -> tuple[str, int] | None:
    """Why the real lasso is not a path of the secure gWTS (reason, step), or ``None``."""
    M = len(wts)
    for step, q in enumerate(seq):
        if len(q) != M:
            return f"has {len(q)} regions, expected one per agent ({M})", step
    if any(seq[0][i] not in wts[i].initial for i in range(M)):
        bad = next(i for i in range(M) if seq[0][i] not in wts[i].initial)
        return f"agent {wts[bad].agent} does not start in an initial region", 0
    for step, q in enumerate(seq):
        q2 = seq[nxt[step]]
        for i in range(M):
            if not wts[i].has_transition(q[i], q2[i]):
                a, b = wts[i].states[q[i]], wts[i].states[q2[i]]
                return f"agent {wts[i].agent}: {a} -> {b} is not a transition", step
        if security in ("B", "AB") and not is_type_b(wts, q):
            return "violates Type-B (Def. 6): a secret agent's observation is unshared", step
    return None


def evaluate(
    scenario,
    prefix: Sequence[GlobalState],
    suffix: Sequence[GlobalState],
    *,
    copy_prefix: Sequence[GlobalState] | None = None,
    copy_suffix: Sequence[GlobalState] | None = None,
    security: str | None = None,
    wts: Sequence[WTS] | None = None,
    automaton=None,
    beta: float | None = None,
    objective: str = "lasso",
    split: str = "product",
) -> Evaluation:
    """Check a lasso is a run of the secure product and give its cost under the plan objective.

    The product is restricted to runs whose real projection is ``prefix + suffix^omega`` (and
    whose copy projection is ``copy_prefix + copy_suffix^omega`` if given); the cost is that of
    the cheapest lasso of this restricted product (Algorithm 1 on it), which may go round the
    suffix ``laps > 1`` times when the copy or the automaton needs a longer period.  With
    ``objective="run"`` the cost is instead that of the real run at its own split
    (:func:`run_split`), whatever product lasso realises it.  ``split="stated"`` scores the
    lasso exactly as written, ``prefix`` then one lap of ``suffix`` (after the same check that it
    is a secure accepting run): the cost under the split a published plan states.  Whatever the
    objective, ``Evaluation.run_cost`` is the run objective's cost.
    """
    if split not in ("product", "stated"):
        raise InputError(f"must be 'product' or 'stated', got {split!r}", field="split")
    if split == "stated" and objective != "lasso":
        raise InputError(
            "split='stated' scores the lasso as written: use objective='lasso'", field="split"
        )
    scenario = as_scenario_or_none(scenario)
    options = PlanOptions(security=security, beta=beta, objective=objective)
    options = options.with_defaults(scenario)
    problem = resolve(scenario, wts, automaton)
    options.check_args()
    security, beta, wts, automaton = options.security, options.beta, problem.wts, problem.automaton
    prefix = [tuple(q) for q in prefix]
    suffix = [tuple(q) for q in suffix]
    if not suffix:
        return Evaluation(False, reason="the suffix is empty")
    seq = prefix + suffix
    k, n = len(prefix), len(seq)
    nxt = [i + 1 if i + 1 < n else k for i in range(n)]
    problem = _path_problem(wts, seq, nxt, k, security)
    if problem is not None:
        return Evaluation(False, reason=problem[0], step=problem[1])
    type_a = security in ("A", "AB")
    copies = None
    if type_a and copy_suffix is not None:
        cseq = [tuple(q) for q in (copy_prefix or [])] + [tuple(q) for q in copy_suffix]
        if len(cseq) != n:
            return Evaluation(False, reason="copy run and real run differ in length")
        if any(len(c) != len(wts) for c in cseq):
            return Evaluation(False, reason="copy states need one region per agent")
        copies = [[c] for c in cseq]
    graph, init = _restricted_product(wts, automaton, seq, nxt, type_a, copies)
    acc = [v for v in graph.nodes if v[2] in automaton.accepting]
    best = (math.inf, None, None, math.inf, math.inf)
    pdist, pparent = _dijkstra(graph, init, "evaluate: prefix search")  # once for all
    for a in acc:
        if a not in pdist or a[0] < k:  # a prefix position is on no cycle
            continue
        pc = pdist[a]
        dist, parent = _dijkstra(graph, [a], "evaluate: cycle search")
        for pred in graph.predecessors(a):
            if pred in dist:
                sc = dist[pred] + graph.edges[pred, a]["weight"]
                j = beta * pc + (1.0 - beta) * sc
                if j < best[0]:
                    best = (j, _path(pparent, a)[:-1], _path(parent, pred), pc, sc)
    if best[1] is None:
        if not init:
            why = "no initial product state (no initial copy for Type-A, or the first letter)"
        else:
            why = "no accepting product lasso projects onto this run"
            why += " (no copy run for Type-A, Def. 5, or the trace violates the task)"
        return Evaluation(False, reason=why)
    j, ppath, cpath, pc, sc = best
    laps = sum(1 for v in cpath if v[0] == cpath[0][0])
    run_pc, run_sc, _, _ = run_costs(wts, prefix, suffix)
    if objective == "run":
        pc, sc = run_pc, run_sc
        j = beta * pc + (1.0 - beta) * sc
    elif split == "stated":
        pc, sc = lasso_costs(wts, prefix, suffix)
        j, laps = beta * pc + (1.0 - beta) * sc, 1
    pl = make_plan(
        wts,
        [(seq[v[0]], v[1]) for v in ppath],
        [(seq[v[0]], v[1]) for v in cpath],
        security,
        beta,
        PlanStats(graph.number_of_nodes(), graph.number_of_edges(), 0, {}, "evaluate"),
    )
    return Evaluation(
        True,
        cost=j,
        prefix_cost=pc,
        suffix_cost=sc,
        laps=laps,
        plan=pl,
        run_cost=beta * run_pc + (1.0 - beta) * run_sc,
        split=split,
    )


def _dijkstra(graph, sources, stage: str):
    """Distances and parents from ``sources`` (networkx's multi-source Dijkstra, same order
    and ties, but ``O(n)`` parents instead of a path per node), under the active budget."""
    budget = current_budget()
    adj, dist, seen, parent = graph.adj, {}, {}, {}
    fringe, tick = [], itertools.count()
    for v in sources:
        seen[v], parent[v] = 0, None
        heapq.heappush(fringe, (0, next(tick), v))
    while fringe:
        d, _, v = heapq.heappop(fringe)
        if v in dist:
            continue
        dist[v] = d
        if budget is not None:
            budget.check(stage, len(dist))
        for u, e in adj[v].items():
            du = d + e["weight"]
            if u not in dist and (u not in seen or du < seen[u]):
                seen[u], parent[u] = du, v
                heapq.heappush(fringe, (du, next(tick), u))
    return dist, parent


def _path(parent, v) -> list:
    out = [v]
    while parent[out[-1]] is not None:
        out.append(parent[out[-1]])
    return out[::-1]


def _restricted_product(wts, automaton, seq, nxt, type_a, copies):
    """Product of the given real lasso (positions), copies and the NBA, as a networkx graph."""
    M = len(wts)
    letter = letter_of(wts, automaton.aps)
    budget = current_budget()

    def copy_options(pos):
        if not type_a:
            return [None]
        if copies is not None:
            return copies[pos]
        q = seq[pos]
        per_agent = []
        for i, w in enumerate(wts):
            per_agent.append(
                [
                    c
                    for c in range(w.n_states)
                    if w.observations[c] == w.observations[q[i]]
                    and not (w.secret[c] and w.secret[q[i]])
                ]
            )
        if budget is not None:  # before the product is built
            budget.check("evaluate: copy states", math.prod(map(len, per_agent)))
        return list(itertools.product(*per_agent))

    options, total = [], 0
    for p in range(len(seq)):
        options.append(copy_options(p))
        total += len(options[-1])
        if budget is not None:
            budget.check("evaluate: restricted product", total)

    def copy_ok(c, c2) -> bool:
        return c is None or all(wts[i].has_transition(c[i], c2[i]) for i in range(M))

    def secure(pos, c) -> bool:
        if c is None:
            return True
        q = seq[pos]
        return observation(wts, q) == observation(wts, c) and not any(
            w.secret[a] and w.secret[b] for w, a, b in zip(wts, q, c, strict=True)
        )

    graph = nx.DiGraph()
    init = []
    l0 = frozenset(letter(seq[0]))
    for c in options[0]:
        if c is not None and any(c[i] not in wts[i].initial for i in range(M)):
            continue
        if not secure(0, c):
            continue
        for s0 in automaton.initial:
            for s in automaton.successors(s0, l0):
                init.append((0, c, s))
    init = list(dict.fromkeys(init))
    stack = list(init)
    graph.add_nodes_from(init)
    while stack:
        if budget is not None:
            budget.check("evaluate: restricted product", graph.number_of_nodes())
        pos, c, s = stack.pop()
        p2 = nxt[pos]
        wgt = float(sum(w.weight(a, b) for w, a, b in zip(wts, seq[pos], seq[p2], strict=True)))
        lt = frozenset(letter(seq[p2]))
        for c2 in options[p2]:
            if not (copy_ok(c, c2) and secure(p2, c2)):
                continue
            for s2 in automaton.successors(s, lt):
                v = (p2, c2, s2)
                if v not in graph:
                    graph.add_node(v)
                    stack.append(v)
                graph.add_edge((pos, c, s), v, weight=wgt)
    return graph, init
