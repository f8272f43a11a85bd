"""The fast planner (``algorithm="fast"``): the cheapest lasso of (secure twin) x NBA, on the fly.

The optimum is exactly Algorithm 1's on the product of Definition 11 (reading the first letter)
over :func:`secmarl.security.twin.secure_system`:

``J* = min over accepting a = (q, c, s) of  beta d(a) + (1 - beta) cyc(a)``

(``q`` real, ``c`` copy global state, ``s`` NBA state; ``d`` the cheapest product path from the
initial states, ``cyc`` the cheapest product cycle through ``a``).  Three ideas make it cheap:

1. **Copies as exact sets, closed by membership.**  Copy moves cost nothing and, by Defs. 8-9,
   constrain each agent separately (equal observation, not both secret, a WTS move).  So along a
   real path the copies it admits are, per agent, exactly a set ``C_i`` that evolves
   deterministically (the post-image restricted to the admissible copies of the new real
   region).  A twin prefix to ``a`` of real cost ``g`` exists iff a real path of cost ``g``
   reaches ``(q, s)`` with ``c_i in C_i`` for all ``i``, so ``d(a)`` is the cost at which the
   first *subset node* ``(q, s, C)`` with ``c in C`` is settled.  For the cycle the copy must
   come back to the same ``c``: the cycle search tracks per agent the *relation* (start copy ->
   current copies), starting from the identity on ``C``, and closes at ``(q, s)`` when some start
   copy of every agent has come back to itself.  The lasso closes on the whole twin state -- this
   is *not* the subset construction that closes on the set (that one changes the cost).
2. **Micro-moves.**  A synchronous step is serialised into one move per agent (agent ``0``, then
   ``1``, ...); when the last agent has moved, Type-B (Def. 10) is checked on the new real state
   and the automaton reads its letter.  A path between two level-0 nodes is one product edge of
   weight ``sum_i w_i = w_g``, so costs are unchanged while the edges per step drop from the
   product of the agents' branchings to their sum.
3. **One bounded search.**  A multi-source A* settles exact prefix costs ``g`` in the order of
   ``g + h``, where ``h`` is a consistent lower bound on the cost to an accepting node: the sum
   over agents of each agent's cheapest cost in its own relaxation of the product (a guard only
   checks that agent's literals and the negated bare ones).  Each accepting node it settles
   starts one cycle search (A* with ``h`` = the agents' shortest walks back) bounded by the
   budget ``(J - beta g) / (1 - beta)`` it needs to win; the prefix search stops once
   ``beta (g + h) + (1 - beta) c_min >= J`` (``c_min``: the cheapest closed walks of all agents).
   A settled subset node whose copy sets are contained in those of an earlier settled node with
   the same real state, NBA state and level is dominated (the copy post-image is monotone) and
   is not expanded.  (The bounds actually used are stronger, :mod:`secmarl.plan.bounds`:
   terminal cycle costs, coupled pairs, and for a per-agent product automaton layered and
   synchronous tables, :func:`_product_terminal_bound`; every one is consistent.)

Every candidate lasso found is a real product lasso (so its ``J >= J*``), and for the optimal
``a*`` the first subset node containing its copy is settled at ``d(a*)`` and its cycle search
finds a cycle of cost ``<= cyc(a*)``: the minimum is ``J*``.

Modules: :mod:`secmarl.plan.product_model` holds the on-the-fly product (idea 1 and 2),
:mod:`secmarl.plan.bounds` the A* bounds, :mod:`secmarl.plan.kernel_python` (reference) and
:mod:`secmarl.plan.kernel_compiled` (C++) the searches of idea 3; this module runs them and
rebuilds the lasso.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from secmarl.abstraction.wts import WTS
from secmarl.plan import kernel_compiled
from secmarl.plan.any_order import RobustModel
from secmarl.plan.kernel_python import _INF, _Found, search_python
from secmarl.plan.product_model import _bits, _Model, _terminal_factor
from secmarl.security.twin import initial_problem

__all__ = ["FastResult", "solve_fast"]

GlobalPair = tuple[tuple[int, ...], tuple[int, ...] | None]


@dataclass
class FastResult:
    """Raw result of :func:`solve_fast` (``(real, copy)`` global states of the lasso)."""

    prefix: list[GlobalPair]
    suffix: list[GlobalPair]
    prefix_cost: float
    suffix_cost: float
    cost: float
    nodes: int = 0  # distinct micro-nodes expanded or reached by the prefix search
    states: int = 0  # distinct level-0 (subset product) states among them
    edges: int = 0  # micro-edges generated
    cycle_searches: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    kernel: str = "python"  # the search kernel that ran: "compiled" or "python"


def _copy_run(model: _Model, reals: list[list[int]], first: list[int], last: list[int]):
    """A copy global path along ``reals`` starting in ``first`` (per-agent allowed start sets
    as masks) and ending in the copy ``last``: backtracking over per-agent forward sets."""
    n = len(reals)
    out = [[0] * model.M for _ in range(n)]
    for i in range(model.M):
        sets = [first[i] & model.allowed[i][reals[0][i]]]
        for j in range(1, n):
            sets.append(model.post(i, sets[-1], reals[j][i]))
        c = last[i]
        assert (sets[-1] >> c) & 1, "copy reconstruction lost its end state"
        out[n - 1][i] = c
        for j in range(n - 2, -1, -1):
            c = next(b for b in _bits(sets[j]) if (model.csucc[i][b] >> c) & 1)
            out[j][i] = c
    return [tuple(row) for row in out]


def solve_fast(
    wts: Sequence[WTS],
    automaton,
    security: str,
    beta: float,
    copy_masks=None,
    crossing: str = "synchronous",
    kernel: str = "auto",
    bound: str = "cycle",
) -> FastResult | tuple[str, str]:
    """Cheapest lasso of ``secure_system(wts, security) x automaton`` under ``J``.

    Returns a :class:`FastResult`, or ``(stage, message)`` when no lasso exists.  The cyclic
    garbage collector is paused during the search: it only allocates acyclic tuples, and with
    millions of live dictionary keys the collector's passes would dominate the run time.
    ``copy_masks`` (per agent, regions a copy may visit) restricts the copies
    (``copies="task-safe"``, :mod:`secmarl.security.credible`); ``crossing="any-order"`` searches
    the plans secure for every crossing order (:mod:`secmarl.plan.any_order`, its own search).
    ``kernel``: ``"python"`` (the reference search of :mod:`secmarl.plan.kernel_python`), else
    the C++ search of :mod:`secmarl.plan.kernel_compiled` wherever it is built and supports the
    model (:func:`secmarl.plan.kernel_compiled.unsupported`), Python elsewhere; both give the
    same plan.  ``bound``: ``"cycle"`` (default: the A* bound carries each agent's
    cheapest accepting closed walk as a terminal cost, :mod:`secmarl.plan.bounds`) or ``"plain"``
    (the bound before issue 17: distances to acceptance only, for benchmarks and tests); both
    give the same optimum.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _solve(wts, automaton, security, beta, copy_masks, crossing, kernel, bound)
    finally:
        if enabled:
            gc.enable()


def _solve(
    wts,
    automaton,
    security: str,
    beta: float,
    copy_masks=None,
    crossing="synchronous",
    kernel: str = "auto",
    bound: str = "cycle",
) -> FastResult | tuple[str, str]:
    t0 = time.perf_counter()
    problem = initial_problem(wts, security)
    if problem is not None:
        return problem
    model_cls = _Model if crossing == "synchronous" else RobustModel
    model = model_cls(
        wts,
        automaton,
        type_a=security in ("A", "AB"),
        type_b=security in ("B", "AB"),
        beta=beta if bound == "cycle" else None,
    )
    if bound == "plain":
        model.stop_lb = model.cycle_lb
    elif model_cls is _Model and hasattr(automaton, "terminal_bound"):
        _product_terminal_bound(model, beta)
    if copy_masks is not None and model.type_a:
        model.restrict_copies(copy_masks)
    init = model.initial_nodes()
    t1 = time.perf_counter()
    if not init:
        if copy_masks is not None and model.type_a:
            return ("twin", "no initial copy satisfies the task's invariants (copies task-safe)")
        return ("prefix", "the automaton rejects the first letter of every initial state")
    found = _search(model, init, beta, kernel)
    t2 = time.perf_counter()
    if found.cost == _INF:
        if found.accepting_seen == 0:
            return ("prefix", "no accepting product state is reachable")
        return ("suffix", "no accepting cycle reachable")
    real_p = [model.real_of(c) for c in found.prefix_codes]  # ends with the accepting state
    real_c = [model.real_of(c) for c in found.cycle_codes]
    copy_a = found.copy
    if model.type_a:
        copy_p = _copy_run(model, real_p, model.cinit, list(copy_a))
        copy_c = _copy_run(model, real_c + [real_c[0]], [1 << c for c in copy_a], list(copy_a))
        copy_c = copy_c[:-1]
    else:
        copy_p = [None] * len(real_p)
        copy_c = [None] * len(real_c)
    prefix = [(tuple(r), c) for r, c in zip(real_p[:-1], copy_p[:-1], strict=True)]
    suffix = [(tuple(r), c) for r, c in zip(real_c, copy_c, strict=True)]
    res = FastResult(
        prefix=prefix,
        suffix=suffix,
        prefix_cost=found.prefix_cost,
        suffix_cost=found.suffix_cost,
        cost=found.cost,
        nodes=found.nodes,
        states=found.states,
        edges=found.edges,
        cycle_searches=found.cycle_searches,
        kernel=found.kernel,
    )
    res.seconds = {"product": t1 - t0, "search": t2 - t1}
    return res


def _product_terminal_bound(model: _Model, beta: float) -> None:
    """Give the prefix search of a per-agent product automaton the terminal cycle costs the
    monolithic bound has, and its synchronous version
    (:meth:`~secmarl.plan.task_automaton.ProductAutomaton.terminal_bound`, issue 25):
    ``model``'s bound becomes it, its tables go to the compiled kernel
    (``model.layered_tables``, ``model.sync_tables``) and the stop share ``stop_lb`` drops to
    0 (every agent's cycle share is in the bound).  Nothing changes when ``beta`` is 0 or 1
    or the factor ``(1 - beta) / beta`` would overflow
    (:func:`~secmarl.plan.product_model._terminal_factor`).
    """
    aut = model.aut
    layered = aut.layered(model.succ, model.labels)
    walks = [
        {x: float(v) for x, v in enumerate(layered(j, i).closed_walks())}
        for j in range(aut.n_parts)
        for i in range(model.M)
    ]
    factor = _terminal_factor(beta, walks)
    if factor is None:
        return
    model._bound, model.layered_tables, model.sync_tables = aut.terminal_bound(
        model.succ, model.labels, factor, layered=layered
    )
    model.layered_relaxations = layered  # shared with the cycle searches' tables
    model._hd.clear()
    model.stop_lb = 0.0


def _search(model: _Model, init: list[tuple], beta: float, kernel: str) -> _Found:
    """The prefix search with the kernel ``kernel`` (see :func:`solve_fast`)."""
    if isinstance(model, RobustModel):  # crossing="any-order": its own nodes and searches
        return model.search(init, beta)
    if kernel != "python" and kernel_compiled.unsupported(model) is None:
        return kernel_compiled.search(model, init, beta)
    return search_python(model, init, beta)
