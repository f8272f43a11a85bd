"""Algorithm 1 as the paper writes it: the baseline every speed claim is measured against.

1. Build the secure gWTS ``W`` explicitly (:func:`secmarl.security.twin.secure_system`) over the
   *candidate* transitions: for geometric scenarios every local move the abstraction considered
   (the WTS transitions plus the rejected ones), for abstract scenarios the given transitions.
2. Geometric scenarios: check every transition of ``W`` with one centralized QP over all real
   and copy agents (:func:`secmarl.abstraction.feasibility.solve_centralized`), with no reuse
   between
   transitions; an infeasible QP removes the transition.  (Abstract scenarios have no QP.)
3. Build the product ``A_P = W x B`` explicitly with networkx
   (:func:`secmarl.plan.product.product`).
4. For each accepting state: a Dijkstra from the initial states for the prefix and a Dijkstra
   from the accepting state for the cheapest cycle back to it; keep the best
   ``J = beta J_prefix + (1 - beta) J_suffix``.

Weights are the WTS weights ``w_V = w_g(real move)`` (the QP decides feasibility), so both
algorithms optimise the same numbers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import networkx as nx

from secmarl.abstraction.gwts import GlobalWTS, letter_of
from secmarl.abstraction.wts import WTS, Transition
from secmarl.plan.product import product
from secmarl.security.twin import TwinWTS, initial_problem, secure_system
from secmarl.util.budget import current as current_budget

__all__ = ["PaperResult", "solve_paper"]


@dataclass
class PaperResult:
    """Raw result of :func:`solve_paper` (``(real, copy)`` per step; copy ``None`` w/o Type-A)."""

    prefix: list[tuple[tuple[int, ...], tuple[int, ...] | None]]
    suffix: list[tuple[tuple[int, ...], tuple[int, ...] | None]]
    prefix_cost: float
    suffix_cost: float
    cost: float
    states: int = 0
    edges: int = 0
    qps: int = 0
    seconds: dict[str, float] = field(default_factory=dict)


def _candidates(wts: Sequence[WTS]) -> tuple[WTS, ...]:
    """WTSs whose transitions are all candidate moves (feasible ones keep their weights)."""
    out = []
    for w in wts:
        extra = tuple(
            Transition(r.source, r.target, math.nan)
            for r in w.rejected
            if not w.has_transition(r.source, r.target)
        )
        out.append(
            WTS(
                agent=w.agent,
                states=w.states,
                initial=w.initial,
                transitions=tuple(w.transitions) + extra,
                labels=w.labels,
                observations=w.observations,
                secret=w.secret,
            )
        )
    return tuple(out)


def _moves(x, system) -> tuple[tuple[int, ...], ...]:
    """The global states that move in a transition out of ``x``: real (and copy)."""
    return (x[0], x[1]) if isinstance(system, TwinWTS) else (x,)


def _qp_filter(system, wts: Sequence[WTS], scenario) -> tuple[object, int]:
    """Check every transition of ``system`` with one centralized QP (no reuse)."""
    from secmarl.abstraction.feasibility import solve_centralized  # geometric scenarios only
    from secmarl.geometry import partition_of

    partition = partition_of(scenario)
    qps = 0
    edges = {}
    guard = current_budget()
    for x in system.states:
        if guard is not None:
            guard.check_time("QP filter", len(edges))
        kept = []
        for x2, _ in system.edges[x]:
            moves = []
            for a, b in zip(_moves(x, system), _moves(x2, system), strict=True):
                moves.extend((i, a[i], b[i]) for i in range(len(a)))
            qps += 1
            result = solve_centralized(scenario, partition, moves)
            real_a, real_b = system.real(x), system.real(x2)
            pairs = list(zip(wts, real_a, real_b, strict=True))
            # the per-agent WTS holds the same QPs solved separately (the centralized QP
            # separates); a disagreement would be a solver tolerance issue: keep the verdict
            # of the per-agent abstraction so both algorithms search the same graph.
            if _feasible(result) and all(w.has_transition(p, q) for w, p, q in pairs):
                kept.append((x2, float(sum(w.weight(p, q) for w, p, q in pairs))))
        edges[x] = tuple(kept)
    cls = TwinWTS if isinstance(system, TwinWTS) else GlobalWTS
    return cls(system.wts, system.states, system.initial, edges), qps


def _feasible(result) -> bool:
    if result is None:
        return False
    for name in ("feasible", "ok", "success"):
        if hasattr(result, name):
            return bool(getattr(result, name))
    return bool(result)


def solve_paper(
    wts: Sequence[WTS], automaton, security: str, beta: float, scenario=None
) -> PaperResult | tuple[str, str]:
    """Algorithm 1 on the explicit product; returns a result or ``(stage, message)``."""
    t0 = time.perf_counter()
    problem = initial_problem(wts, security)
    if problem is not None:
        return problem
    geometric = scenario is not None and getattr(scenario, "kind", "abstract") == "geometric"
    qps = 0
    if geometric:
        system = secure_system(_candidates(wts), security)
        t_build = time.perf_counter()
        system, qps = _qp_filter(system, wts, scenario)
    else:
        system = secure_system(wts, security)
        t_build = time.perf_counter()
    t1 = time.perf_counter()
    graph, initial, accepting = product(system, automaton, letter_of(wts, automaton.aps))
    t2 = time.perf_counter()
    if not initial:
        return ("prefix", "the automaton rejects the first letter of every initial state")
    best = math.inf
    best_prefix: list = []
    best_cycle: list = []
    best_pc = best_sc = math.inf
    reached_accepting = False
    for acc in accepting:
        try:
            pc, ppath = nx.multi_source_dijkstra(graph, initial, target=acc)
        except nx.NetworkXNoPath:
            continue
        reached_accepting = True
        dist, paths = nx.single_source_dijkstra(graph, acc)
        sc, spath = math.inf, None
        for pred in graph.predecessors(acc):
            if pred in dist:
                c = dist[pred] + graph.edges[pred, acc]["weight"]
                if c < sc:
                    sc, spath = c, paths[pred]
        if spath is None:
            continue
        j = beta * pc + (1.0 - beta) * sc
        if j < best:
            best, best_prefix, best_cycle, best_pc, best_sc = j, ppath[:-1], spath, pc, sc
    t3 = time.perf_counter()
    if best == math.inf:
        if not reached_accepting:
            return ("prefix", "no accepting product state is reachable")
        return ("suffix", "no accepting cycle reachable")

    def states(nodes):
        out = []
        for x, _ in nodes:
            out.append((x[0], x[1]) if isinstance(system, TwinWTS) else (x, None))
        return out

    return PaperResult(
        prefix=states(best_prefix),
        suffix=states(best_cycle),
        prefix_cost=best_pc,
        suffix_cost=best_sc,
        cost=best,
        states=graph.number_of_nodes(),
        edges=graph.number_of_edges(),
        qps=qps,
        seconds={"qp": t1 - t_build, "product": (t_build - t0) + (t2 - t1), "search": t3 - t2},
    )
