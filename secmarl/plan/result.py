"""What the planner returns: :class:`Plan`, its :class:`PlanStats`, and :class:`Evaluation`.

A plan is the lasso ``prefix + suffix^omega`` of real global states (and, for Type-A, of copy
global states), with its cost ``J = beta J_prefix + (1 - beta) J_suffix`` (paper Sec. 4.3).
:func:`lasso_costs` gives the two sums of a lasso, :func:`run_split` the real run's own split
(shortest pre-period and period; the ``run`` objective), :func:`make_plan` builds a
:class:`Plan` from the ``(real, copy)`` pairs a search returns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from secmarl.abstraction.gwts import GlobalState
from secmarl.abstraction.wts import WTS

__all__ = ["Plan", "PlanStats", "Evaluation", "lasso_costs", "run_split", "run_costs", "make_plan"]


@dataclass(frozen=True)
class PlanStats:
    """What a planner call explored and where its time went.

    Attributes
    ----------
    product_states : int
        Product states reached (fast: level-0 nodes of the micro-move graph; paper: nodes of the
        explicit product).
    product_edges : int
        Edges generated (fast: micro-edges; paper: edges of the explicit product).
    qps : int
        QPs solved inside the call (fast: one per local candidate transition, by the abstraction;
        paper: that plus one centralized QP per transition of the secure graph).
    seconds : mapping
        ``qp``, ``product``, ``search``, ``total`` (and ``ltl``), measured in the process.
    nodes : int
        Fast only: all nodes of the micro-move graph reached (intermediate levels included).
    kernel : str
        Fast only: the search kernel that ran, ``"compiled"`` or ``"python"`` (see ``plan``'s
        ``kernel``); empty for the other algorithms.
    """

    product_states: int
    product_edges: int
    qps: int
    seconds: Mapping[str, float]
    algorithm: str = "fast"
    nodes: int = 0
    kernel: str = ""


@dataclass(frozen=True)
class Plan:
    """An optimal secure plan ``prefix + suffix^omega``.

    The run fields hold region *indices*; the ``named_*`` properties give the same runs with
    region *names* (what the CLI and the plan document print), and ``str(plan)`` is a readable
    summary::

        plan.prefix        == ((3, 3), (4, 2))          # index tuples, state i is regions[i]
        plan.named_prefix  == (("q4", "q4"), ("q5", "q3"))

    Attributes
    ----------
    prefix, suffix : tuple of GlobalState
        The real run as region indices (one per agent); ``prefix`` may be empty when the
        optimal cycle starts at an initial state (then ``suffix[0]`` is initial), otherwise
        ``prefix[0]`` is initial.
    copy_prefix, copy_suffix : tuple of GlobalState or None
        The copy run (Type-A, same lengths) as region indices, ``None`` without Type-A.
    cost, prefix_cost, suffix_cost : float
        ``J = beta J_prefix + (1 - beta) J_suffix``; ``J_prefix`` sums ``w_g`` over
        ``prefix[0] -> ... -> prefix[-1] -> suffix[0]``, ``J_suffix`` over one lap of the suffix.
    security : str
        ``none``, ``A``, ``B`` or ``AB``.
    stats : PlanStats
    agents, regions : tuple of str
        Agent names and region names (state ``i`` is ``regions[i]``).
    beta : float
    objective : {"lasso", "run"}
        ``lasso`` (Algorithm 1): the costs are those of the listed lasso.  ``run``: the listed
        twin lasso is one description of the run; ``prefix_cost`` and ``suffix_cost`` are those
        of the *real* run's own split (:func:`run_split`).
    run_prefix, run_period : int
        The real run's shortest pre-period and period (states), so that its own split is
        ``states[:run_prefix]`` and ``states[run_prefix:run_prefix + run_period]``.
    copies : {"paper", "task-safe"}
        ``task-safe``: the copy was required to keep the task's invariants
        (:mod:`secmarl.security.credible`).
    credible : bool or None
        Whether the listed copy keeps the task's invariants (``None``: no Type-A, no task
        formula known, or a task outside the supported fragment).  With ``copies="paper"`` the
        planner still breaks ties between copies of the same real run towards credible ones.
    crossing : {"synchronous", "any-order"}
        ``any-order``: the plan is secure for every order of the agents' crossings
        (:mod:`secmarl.plan.any_order`).
    run_cost, run_prefix_cost, run_suffix_cost : float
        The same real run scored by the *run objective*, independent of the automaton: at the
        run's own split (shortest pre-period, shortest period; :func:`run_costs`).  ``cost``
        depends on where the automaton lets the lasso start its suffix; ``run_cost`` does not,
        so it is the number to compare across automata and with published plans
        (docs/planning.md, "Which cost to compare").  ``run_cost <= cost`` always.
    """

    prefix: tuple[GlobalState, ...]
    suffix: tuple[GlobalState, ...]
    copy_prefix: tuple[GlobalState, ...] | None
    copy_suffix: tuple[GlobalState, ...] | None
    cost: float
    prefix_cost: float
    suffix_cost: float
    security: str
    stats: PlanStats
    agents: tuple[str, ...] = ()
    regions: tuple[str, ...] = ()
    beta: float = 0.5
    objective: str = "lasso"
    run_prefix: int = 0
    run_period: int = 0
    copies: str = "paper"
    credible: bool | None = None
    crossing: str = "synchronous"
    run_cost: float = math.nan
    run_prefix_cost: float = math.nan
    run_suffix_cost: float = math.nan

    def _named(self, seq) -> tuple[tuple[str, ...], ...] | None:
        if seq is None:
            return None
        return tuple(tuple(self.regions[i] for i in q) for q in seq)

    @property
    def named_prefix(self) -> tuple[tuple[str, ...], ...]:
        """``prefix`` with region names instead of indices."""
        return self._named(self.prefix)

    @property
    def named_suffix(self) -> tuple[tuple[str, ...], ...]:
        """``suffix`` with region names instead of indices."""
        return self._named(self.suffix)

    @property
    def named_copy_prefix(self) -> tuple[tuple[str, ...], ...] | None:
        """``copy_prefix`` with region names (``None`` without Type-A)."""
        return self._named(self.copy_prefix)

    @property
    def named_copy_suffix(self) -> tuple[tuple[str, ...], ...] | None:
        """``copy_suffix`` with region names (``None`` without Type-A)."""
        return self._named(self.copy_suffix)

    def __str__(self) -> str:
        def run(p, s) -> str:
            fmt = " ".join("(" + ", ".join(q) + ")" for q in p)
            return (
                (fmt + " " if fmt else "")
                + "["
                + " ".join("(" + ", ".join(q) + ")" for q in s)
                + "]^w"
            )

        lines = [
            f"Plan(security {self.security}, cost {self.cost:.6g} = {self.beta:g} * "
            f"{self.prefix_cost:.6g} + {1 - self.beta:g} * {self.suffix_cost:.6g}; "
            f"agents {', '.join(self.agents)})",
            f"  real {run(self.named_prefix, self.named_suffix)}",
        ]
        if self.copy_suffix is not None:
            lines.append(f"  copy {run(self.named_copy_prefix, self.named_copy_suffix)}")
        return "\n".join(lines)


@dataclass(frozen=True)
class Evaluation:
    """Result of :func:`evaluate`.

    ``ok`` says whether the lasso is a run of the secure product; then ``cost`` and friends are
    those of the cheapest product lasso projecting onto it (``laps`` suffix laps per product
    cycle, ``plan`` the unrolled run with its copy); otherwise ``reason`` says why not and
    ``step`` (0-based index into ``prefix + suffix``) where, if it is one step.  ``run_cost``:
    the run objective's cost of the real run (automaton-independent); ``split``: ``product``
    (the cheapest product lasso, as the planner scores its own plans) or ``stated`` (the lasso
    as written).
    """

    ok: bool
    cost: float = math.inf
    prefix_cost: float = math.inf
    suffix_cost: float = math.inf
    laps: int = 0
    reason: str = ""
    step: int | None = None
    plan: Plan | None = None
    run_cost: float = math.inf
    split: str = "product"


def lasso_costs(
    wts: Sequence[WTS], prefix: Sequence[GlobalState], suffix: Sequence[GlobalState]
) -> tuple[float, float]:
    """``(J_prefix, J_suffix)`` of a lasso, summing ``w_g`` step by step (contract order)."""

    def wg(a: GlobalState, b: GlobalState) -> float:
        return float(sum(w.weight(p, q) for w, p, q in zip(wts, a, b, strict=True)))

    seq = list(prefix) + [suffix[0]]
    pc = sum((wg(a, b) for a, b in zip(seq, seq[1:], strict=False)), 0.0)
    cyc = list(suffix) + [suffix[0]]
    sc = sum((wg(a, b) for a, b in zip(cyc, cyc[1:], strict=False)), 0.0)
    return pc, sc


def run_split(prefix: Sequence[GlobalState], suffix: Sequence[GlobalState]) -> tuple[int, int]:
    """``(k, n)``: shortest pre-period and period of the infinite run ``prefix suffix^omega``.

    >>> run_split([(0,), (1,), (2,)], [(1,), (2,)])
    (1, 2)
    >>> run_split([], [(0,), (1,), (0,), (1,)])
    (0, 2)
    """
    seq = [tuple(q) for q in prefix] + [tuple(q) for q in suffix]
    k, n = len(prefix), len(suffix)
    period = next(
        d
        for d in range(1, n + 1)
        if n % d == 0 and all(seq[k + j] == seq[k + (j + d) % n] for j in range(n))
    )
    while k > 0 and seq[k - 1] == seq[k - 1 + period]:
        k -= 1
    return k, period


def run_costs(wts, prefix, suffix) -> tuple[float, float, int, int]:
    """``(J_prefix, J_suffix, k, n)`` of the real run at its own split (:func:`run_split`)."""
    k, n = run_split(prefix, suffix)
    seq = [tuple(q) for q in prefix] + [tuple(q) for q in suffix]
    seq = seq + seq[len(prefix) :] * 2  # long enough for k + n
    pc, sc = lasso_costs(wts, seq[:k], seq[k : k + n])
    return pc, sc, k, n


def make_plan(
    wts, prefix, suffix, security, beta, stats, objective="lasso", copies="paper", credible=None
) -> Plan:
    real_p = tuple(tuple(r) for r, _ in prefix)
    real_s = tuple(tuple(r) for r, _ in suffix)
    type_a = security in ("A", "AB")
    copy_p = tuple(tuple(c) for _, c in prefix) if type_a else None
    copy_s = tuple(tuple(c) for _, c in suffix) if type_a else None
    run_pc, run_sc, run_k, run_n = run_costs(wts, real_p, real_s)
    if objective == "run":
        pc, sc, k, n = run_pc, run_sc, run_k, run_n
    else:
        pc, sc = lasso_costs(wts, real_p, real_s)
        k, n = len(real_p), len(real_s)
    return Plan(
        prefix=real_p,
        suffix=real_s,
        copy_prefix=copy_p,
        copy_suffix=copy_s,
        cost=beta * pc + (1.0 - beta) * sc,
        prefix_cost=pc,
        suffix_cost=sc,
        security=security,
        stats=stats,
        agents=tuple(w.agent for w in wts),
        regions=tuple(wts[0].states) if wts else (),
        beta=beta,
        objective=objective,
        run_prefix=k,
        run_period=n,
        copies=copies,
        credible=credible,
        run_cost=beta * run_pc + (1.0 - beta) * run_sc,
        run_prefix_cost=run_pc,
        run_suffix_cost=run_sc,
    )
