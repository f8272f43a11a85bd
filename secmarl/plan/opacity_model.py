"""The randomised plan as data: :class:`OpacityPlan`, its runs, its JSON records (issue 21).

:func:`secmarl.plan.opacity.opacity_plan` makes an :class:`OpacityPlan`;
:func:`mixture_document` writes its ``policy`` field of ``secmarl.plan/1`` (region names),
:func:`read_mixture` reads such records back, and :func:`run_plan` gives one run as a
:class:`~secmarl.plan.result.Plan` (docs/opacity.md, docs/formats.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from secmarl.abstraction.gwts import GlobalState
from secmarl.abstraction.wts import WTS
from secmarl.errors import PlanFormatError
from secmarl.plan.opacity_lp import ObservationLasso
from secmarl.plan.result import Plan, PlanStats, lasso_costs, run_costs

__all__ = ["MixtureRun", "OpacityPlan", "mixture_document", "read_mixture", "run_plan"]


@dataclass(frozen=True)
class MixtureRun:
    """One run of a mixture: probability, real and copy lassos (region indices), its cost."""

    probability: Fraction
    prefix: tuple[GlobalState, ...]
    suffix: tuple[GlobalState, ...]
    copy_prefix: tuple[GlobalState, ...] | None
    copy_suffix: tuple[GlobalState, ...] | None
    cost: float
    prefix_cost: float
    suffix_cost: float


@dataclass(frozen=True)
class OpacityPlan:
    """A randomised secure plan: a mixture of lassos with posterior at most ``theta``.

    Attributes
    ----------
    runs : tuple of MixtureRun
        Probabilities (exact fractions) summing to 1.
    theta : float
        The bound asked for; ``max_posterior`` is the largest current-state posterior reached.
    cost, prefix_cost, suffix_cost : float
        Expected ``J``, ``J_prefix`` and ``J_suffix`` (module docstring).
    period : int
        ``c L``, the period of the policy (``J_suffix`` is per ``period`` steps).
    laps : int
        ``c``, the laps of the ring the optimum was found with.
    observations : ObservationLasso
        ``O``, what the intruder sees under every run.
    deterministic_cost : float
        ``Plan.cost`` of the deterministic optimal plan.
    smallest_theta : float or None
        The smallest ``theta`` the searched class admits (when computed).
    observe_switches : bool
        The intruder bounded also sees the step flag (``opacity_plan(..., observe_switches=
        True)``): every run shows the same symbols *and* switches region at the same steps.
    skipped : tuple of str
        The candidate searches of the class left out at their budget (``SearchClass``).
    security, beta, agents, regions, seconds
        As in :class:`~secmarl.plan.result.Plan`; ``seconds`` per stage (CPU).
    """

    runs: tuple[MixtureRun, ...]
    theta: float
    max_posterior: Fraction
    cost: float
    prefix_cost: float
    suffix_cost: float
    period: int
    laps: int
    observations: ObservationLasso
    deterministic_cost: float
    smallest_theta: float | None
    security: str
    beta: float
    agents: tuple[str, ...]
    regions: tuple[str, ...]
    seconds: dict
    observe_switches: bool = False
    skipped: tuple[str, ...] = ()

    @property
    def mixture(self) -> list[tuple[Fraction, tuple]]:
        """``[(p_j, (prefix_j, suffix_j)), ...]``, as :mod:`secmarl.security.posterior` reads it."""
        return [(r.probability, (r.prefix, r.suffix)) for r in self.runs]


def mixture_document(op: OpacityPlan) -> list[dict]:
    """The mixture as JSON-ready records with region *names* (the ``secmarl.plan/1`` style)."""

    def names(seq):
        return None if seq is None else [[op.regions[i] for i in q] for q in seq]

    return [
        {
            "probability": float(r.probability),
            "probability_exact": f"{r.probability.numerator}/{r.probability.denominator}",
            "prefix": names(r.prefix),
            "suffix": names(r.suffix),
            "copy_prefix": names(r.copy_prefix),
            "copy_suffix": names(r.copy_suffix),
            "cost": r.cost,
            "prefix_cost": r.prefix_cost,
            "suffix_cost": r.suffix_cost,
        }
        for r in op.runs
    ]


def read_mixture(records, wts: Sequence[WTS], *, field: str = "policy") -> list[tuple]:
    """``[(p, (prefix, suffix)), ...]`` (region indices) from :func:`mixture_document` records."""
    if not isinstance(records, list) or not records:
        raise PlanFormatError("must be a non-empty list of runs", field=field)
    out = []
    for j, rec in enumerate(records):
        where = f"{field}[{j}]"
        if not isinstance(rec, dict):
            raise PlanFormatError("must be an object", field=where)
        exact = rec.get("probability_exact")
        try:
            p = Fraction(exact) if isinstance(exact, str) else Fraction(rec["probability"])
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            raise PlanFormatError("needs a probability", field=where) from None
        run = []
        for key in ("prefix", "suffix"):
            seq = rec.get(key)
            if not isinstance(seq, list) or (key == "suffix" and not seq):
                raise PlanFormatError("must be a list of global states", field=f"{where}.{key}")
            states = []
            for q in seq:
                if not isinstance(q, list) or len(q) != len(wts):
                    raise PlanFormatError(f"one region per agent ({len(wts)})", field=where)
                try:
                    states.append(tuple(w.index(n) for w, n in zip(wts, q, strict=True)))
                except (KeyError, TypeError):
                    raise PlanFormatError(f"unknown region in {q!r}", field=where) from None
            run.append(tuple(states))
        out.append((p, tuple(run)))
    if sum(p for p, _ in out) != 1 and abs(float(sum(p for p, _ in out)) - 1.0) > 1e-9:
        raise PlanFormatError("the probabilities do not sum to 1", field=field)
    return out


def run_plan(op: OpacityPlan, j: int, wts: Sequence[WTS] | None = None) -> Plan:
    """Run ``j`` of ``op`` as a :class:`~secmarl.plan.result.Plan` (one deterministic lasso).

    What :func:`secmarl.trajectory.plan_trajectory`, the rollout writers and the figures take.
    ``cost``, ``prefix_cost``, ``suffix_cost`` are the lasso's own (``J_suffix`` one lap of
    *its* suffix, as for every ``Plan``), from ``wts`` when given, else from the run's
    policy-period costs; ``run_cost`` and the run's own split need ``wts`` (else NaN and the
    lasso's split); ``stats`` is empty (``algorithm="opacity"``).
    """
    r = op.runs[j]
    run_pc = run_sc = math.nan
    run_k, run_n = len(r.prefix), len(r.suffix)
    if wts is not None:
        pc, sc = lasso_costs(wts, r.prefix, r.suffix)
        run_pc, run_sc, run_k, run_n = run_costs(wts, r.prefix, r.suffix)
    else:
        pc, sc = r.prefix_cost, r.suffix_cost * len(r.suffix) / op.period
    return Plan(
        prefix=r.prefix,
        suffix=r.suffix,
        copy_prefix=r.copy_prefix,
        copy_suffix=r.copy_suffix,
        cost=op.beta * pc + (1.0 - op.beta) * sc,
        prefix_cost=pc,
        suffix_cost=sc,
        security=op.security,
        stats=PlanStats(0, 0, 0, {}, algorithm="opacity"),
        agents=op.agents,
        regions=op.regions,
        beta=op.beta,
        run_prefix=run_k,
        run_period=run_n,
        run_cost=op.beta * run_pc + (1.0 - op.beta) * run_sc,
        run_prefix_cost=run_pc,
        run_suffix_cost=run_sc,
    )
