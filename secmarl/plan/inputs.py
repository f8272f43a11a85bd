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
from secmarl.errors import ArgumentTypeError, InputError
from secmarl.ltl import BuchiAutomaton
from secmarl.plan.task_automaton import ProductAutomaton, task_automaton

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


def resolve(
    scenario: Scenario | None, wts: Sequence[WTS] | None, automaton, ltl: str | None = None
) -> Problem:
    """The inputs of a planning run with every default filled in from the scenario.

    ``wts`` defaults to :func:`secmarl.abstraction.build_wts` (its QPs are counted),
    ``automaton`` to the task automaton of ``ltl`` if given, else of ``task.ltl``
    (:func:`secmarl.plan.task_automaton.task_automaton`: per-class automata with their product
    on the fly when the formula splits into conjuncts over disjoint propositions, else one).

    Raises
    ------
    ArgumentTypeError
        ``wts`` is not a sequence of :class:`~secmarl.abstraction.wts.WTS`, ``automaton`` not
        an automaton (the field names the argument).
    InputError
        ``wts`` empty or inconsistent (state counts, one per agent of the scenario), an input
        missing without a scenario to take it from, a transition weight out of range.
    """
    if wts is not None:
        wts = _check_wts(wts, scenario)
    if automaton is not None:
        _check_automaton(automaton)
    if scenario is None and (wts is None or (automaton is None and ltl is None)):
        missing = "wts" if wts is None else "automaton"
        raise InputError(
            "give a scenario, or wts and an automaton (or ltl) to plan without one",
            field=missing,
        )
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
        automaton = task_automaton(scenario.task.ltl if ltl is None else ltl)
        seconds["ltl"] = time.perf_counter() - t
    _check_weights(wts)
    return Problem(scenario, tuple(wts), automaton, qps, seconds)


def _check_wts(wts, scenario) -> tuple[WTS, ...]:
    """``wts`` as a tuple after the checks of :func:`resolve`."""
    if isinstance(wts, str | bytes) or not isinstance(wts, Sequence):
        raise ArgumentTypeError(
            f"expected a sequence of WTS (one per agent), got {type(wts).__name__}", field="wts"
        )
    wts = tuple(wts)
    if not wts:
        raise InputError("needs one WTS per agent, got an empty sequence", field="wts")
    for k, w in enumerate(wts):
        if not isinstance(w, WTS):
            raise ArgumentTypeError(
                f"wts[{k}] has type {type(w).__name__}, not WTS "
                "(secmarl.abstraction.build_wts makes them)",
                field="wts",
            )
    sizes = {w.n_states for w in wts}
    if len(sizes) != 1 or 0 in sizes:
        raise InputError(
            "every agent's WTS needs the same, non-empty list of states, got "
            f"{', '.join(str(w.n_states) for w in wts)} states",
            field="wts",
        )
    if scenario is not None and (
        len(wts) != len(scenario.agents) or wts[0].n_states != len(scenario.regions)
    ):
        raise InputError(
            f"{len(wts)} WTS with {wts[0].n_states} states do not fit the scenario "
            f"({len(scenario.agents)} agents, {len(scenario.regions)} regions)",
            field="wts",
        )
    return wts


def _check_automaton(automaton) -> None:
    if not isinstance(automaton, BuchiAutomaton | ProductAutomaton):
        raise ArgumentTypeError(
            f"expected a BuchiAutomaton (secmarl.ltl.translate makes one), got "
            f"{type(automaton).__name__}",
            field="automaton",
        )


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
