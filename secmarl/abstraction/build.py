"""Scenario -> one weighted transition system per agent (paper Definition 1, Section 4.2).

* Abstract scenarios list their transitions; a missing weight is ``1.0``.
* Geometric scenarios: the candidates of agent ``i`` are every self-loop ``(q, q)`` and every
  pair of adjacent regions ``(q, q')``; each candidate is checked by the sampled-data CBF QP of
  :mod:`secmarl.abstraction.feasibility`.  A feasible candidate becomes a
  :class:`~secmarl.abstraction.wts.Transition`
  carrying its QP :class:`~secmarl.abstraction.wts.Segment`; an infeasible one becomes a
  :class:`~secmarl.abstraction.wts.Rejected` with the reason.

The paper's centralized QP over all real and copy agents separates into one QP per agent and
local transition (no coupling term), so each local QP is solved once and reused for every
global and twin transition; agents with identical dynamics share the results.

Examples
--------
>>> from secmarl.scenario import load_scenario
>>> w1, w2 = build_wts(load_scenario("example1"))
>>> w1.states, w1.has_transition(w1.index("D"), w1.index("E")), w1.secret
(('A', 'F', 'B', 'E', 'C', 'D'), True, (True, True, True, False, False, False))
"""

from __future__ import annotations

import os
import weakref

from secmarl.abstraction.wts import WTS, Rejected, Transition
from secmarl.scenario import Agent, Scenario, as_scenario

__all__ = ["build_wts", "DEFAULT_WEIGHT"]

DEFAULT_WEIGHT = 1.0
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def build_wts(scenario: Scenario | str | os.PathLike, *, cache: bool = True) -> tuple[WTS, ...]:
    """One WTS per agent, in ``[[agents]]`` order (cached per scenario object).

    Parameters
    ----------
    scenario
        A :class:`~secmarl.scenario.Scenario`, a scenario file path or a packaged name.
    cache
        Reuse (and store) the result for this scenario object; ``False`` rebuilds (solving
        every QP again), e.g. for timing.

    Returns
    -------
    tuple of WTS
        ``states`` are the region names in file order; labels, observations and secrets are
        the agent's (after per-agent overrides).
    """
    scenario = as_scenario(scenario)
    cached = _CACHE.get(scenario) if cache else None
    if cached is not None:
        return cached
    if scenario.kind == "abstract":
        out = tuple(_abstract_wts(scenario, agent) for agent in scenario.agents)
    else:
        out = _geometric_wts(scenario)
    _CACHE[scenario] = out
    return out


def _frame(scenario: Scenario, agent: Agent, transitions, rejected=()) -> WTS:
    index = {r.name: i for i, r in enumerate(scenario.regions)}
    return WTS(
        agent=agent.name,
        states=scenario.region_names,
        initial=tuple(sorted({index[q] for q in agent.initial})),
        transitions=tuple(sorted(transitions, key=lambda t: (t.source, t.target))),
        labels=tuple(r.labels for r in scenario.regions),
        observations=tuple(agent.observation[r.name] for r in scenario.regions),
        secret=tuple(r.name in agent.secret for r in scenario.regions),
        rejected=tuple(sorted(rejected, key=lambda r: (r.source, r.target))),
    )


def _abstract_wts(scenario: Scenario, agent: Agent) -> WTS:
    index = {r.name: i for i, r in enumerate(scenario.regions)}
    specs = agent.transitions if agent.transitions is not None else scenario.transitions
    trans = [
        Transition(index[s.source], index[t], DEFAULT_WEIGHT if s.weight is None else s.weight)
        for s in specs
        for t in s.targets
    ]
    return _frame(scenario, agent, trans)


def _geometric_wts(scenario: Scenario) -> tuple[WTS, ...]:
    from secmarl.abstraction.feasibility import agent_transitions
    from secmarl.geometry import partition_of

    partition = partition_of(scenario)
    shared: dict[bytes | None, list] = {}
    out = []
    for agent in scenario.agents:
        key = agent.dynamics_key()
        if key not in shared:
            shared[key] = agent_transitions(scenario, partition, agent)
        results = shared[key]
        trans = [Transition(r.source, r.target, r.weight, r.segment) for r in results if r.feasible]
        rejected = [Rejected(r.source, r.target, r.reason) for r in results if not r.feasible]
        out.append(_frame(scenario, agent, trans, rejected))
    return tuple(out)
