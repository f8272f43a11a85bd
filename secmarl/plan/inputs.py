"""The inputs of a planning run: the scenario, its WTSs and the task automaton.

:func:`resolve` fills in what the caller did not give (the WTSs from the scenario's QPs, the
automaton from its task) and checks the transition weights; the result is one frozen
:class:`Problem` that the searches, the evaluation and the diagnosis read.  The choices of the
run, security and ``beta`` among them, are :class:`~secmarl.plan.options.PlanOptions`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from secmarl.abstraction.wts import WTS
from secmarl.errors import InputError
from secmarl.plan.task_automaton import task_automaton

if TYPE_CHECKING:
    from secmarl.scenario import Scenario

__all__ = ["Problem", "resolve", "as_scenario_or_none", "MAX_WEIGHT"]


@dataclass(frozen=True)
class Problem:
    """A planning run's inputs, defaults filled in (:func:`resolve`).

    ``qps`` counts the feasibility QPs solved to build ``wts`` (agents with equal dynamics share
    theirs) and ``seconds`` times the QP and translation stages (``"qp"``, ``"ltl"``).
    """

    scenario: Scenario | None
    wts: tuple[WTS, ...]
    automaton: object
    qps: int = 0
    seconds: dict[str, float] = field(default_factory=dict)


def as_scenario_or_none(scenario: Scenario | str | os.PathLike | None) -> Scenario | None:
    """:func:`secmarl.scenario.as_scenario`, passing ``None`` through (inputs given directly)."""
    if scenario is None:
        return None
    from secmarl.scenario import as_scenario  # loading a file needs the geometry (scipy)

    return as_scenario(scenario)


def resolve(scenario: Scenario | None, wts: Sequence[WTS] | None, automaton) -> Problem:
    """The inputs of a planning run with every default filled in from the scenario.

    ``wts`` defaults to :func:`secmarl.abstraction.build_wts` (its QPs are counted),
    ``automaton`` to the task automaton of ``task.ltl`` (:func:`secmarl.plan.task_automaton.
    task_automaton`: per-class automata with their product on the fly when the formula splits
    into conjuncts over disjoint propositions, else one).
    """
    seconds = {"qp": 0.0, "ltl": 0.0}
    qps = 0
    if wts is None:
        from secmarl.abstraction import build_wts  # the QPs (piqp), only when not given

        t = time.perf_counter()
        wts = build_wts(scenario)
        seconds["qp"] = time.perf_counter() - t
        if scenario.kind == "geometric":  # agents with equal dynamics share their QPs
            per_key = {}
            for agent, w in zip(scenario.agents, wts, strict=True):
                per_key[agent.dynamics_key()] = len(w.transitions) + len(w.rejected)
            qps = sum(per_key.values())
    if automaton is None:
        t = time.perf_counter()
        automaton = task_automaton(scenario.task.ltl)
        seconds["ltl"] = time.perf_counter() - t
    _check_weights(wts)
    return Problem(scenario, tuple(wts), automaton, qps, seconds)


#: Largest transition weight: any sum of up to 1e200 of them stays a finite float.
MAX_WEIGHT = 1e100


def _check_weights(wts) -> None:
    """Costs that would overflow to ``inf`` are bad input, not "no plan" (issue 11)."""
    for w in wts:
        for t in w.transitions:
            if not (0.0 <= t.weight <= MAX_WEIGHT):  # also rejects NaN
                raise InputError(
                    f"agent {w.agent!r}: transition {w.states[t.source]} -> "
                    f"{w.states[t.target]} has weight {t.weight!r}; weights must be finite "
                    f"and at most {MAX_WEIGHT:g} so that plan costs cannot overflow",
                    field="weight",
                )
