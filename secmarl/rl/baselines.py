"""Zero-sample baselines for every RL comparison: random, random-masked, greedy, reference.

None of these policies is trained; each is scored by the same evaluator and verifier as the
learners (:mod:`secmarl.rl.evaluate`) and has the interface of :mod:`secmarl.rl.policies`
(``name``, ``reset(seed)``, ``actions = policy(observations, infos)``).

``random``
    Inputs uniform in every drone's input box (:class:`secmarl.rl.policies.RandomPolicy`).
``random-masked``
    :class:`RandomMaskedPolicy`: at every decision of the option layer
    (:class:`secmarl.rl.options.OptionLayer`, one decision = one QP segment of ``control.steps``
    periods) a joint move drawn uniformly among those the option-level learner's mask allows
    (secure product, and live: an accepting cycle of the Type-B secure product stays reachable).
    The same options and mask as the option-level masked PPO, without learning.
``greedy``
    :class:`GreedyPolicy`: at every decision, among the allowed joint moves other than "all
    drones stay", the one that first maximises the accepting visits of one run of the task
    automaton (:meth:`secmarl.envs.task.TaskTracker.step_laps`) and then minimises the secure
    potential after the move: the number of global region switches, in the product of the
    Type-B secure gWTS with the task automaton (:func:`secmarl.rl.options.secure_potential`),
    until a run with the most accepting visits visits the accepting set again (the potential's
    distance, or ``1 +`` the least distance after one more move of the same run when it sits
    on an accepting product state already counted; see :meth:`GreedyPolicy._distance`).  Ties
    go to the lowest joint action index.  No samples are used: the potential is the planner's
    graph.
``reference``
    The planner's optimal secure plan (:class:`secmarl.rl.policies.ReferencePolicy`).

:func:`make_baseline` builds one by name for a parallel environment of
:func:`secmarl.rl.factory.make_parallel_env`.

Examples
--------
>>> from secmarl.rl.factory import EnvConfig, make_parallel_env
>>> env = make_parallel_env(EnvConfig())
>>> pol = make_baseline("greedy", env, scenario="two_drones")
>>> obs, infos = env.reset(seed=0); pol.reset(0)
>>> sorted(pol(obs, infos)) == sorted(env.possible_agents)
True
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import Any

import numpy as np

from secmarl.errors import InputError

__all__ = ["BASELINES", "GreedyPolicy", "RandomMaskedPolicy", "make_baseline"]

#: The baselines' names, in table order.
BASELINES = ("random", "random-masked", "greedy", "reference")


class _OptionBaseline:
    """A policy that picks a joint abstract move per decision and flies it with the QP segments.

    Parameters
    ----------
    parallel_env
        The intruder-wrapped evaluation environment (it supplies the copy sets).
    wts
        The drones' WTSs (default: the environment's).
    """

    name = "option-baseline"

    def __init__(self, parallel_env: Any, wts: Any = None) -> None:
        from secmarl.rl.options import OptionLayer

        wts = wts if wts is not None else getattr(parallel_env, "wts", None)
        self.layer = OptionLayer(parallel_env, wts, secure=True, live=True)
        self._base = parallel_env.unwrapped
        self._task = self._base.task
        self._rng = np.random.default_rng()
        self._laps: dict[int, int] | None = None
        self._regions: np.ndarray | None = None
        self.decisions = 0

    def reset(self, seed: int | None = None) -> None:
        self.layer.reset()
        self._rng = np.random.default_rng(seed)
        self._laps, self._regions = None, None
        self.decisions = 0

    def _track(self, regions: np.ndarray) -> dict[int, int]:
        """Per automaton state, the most accepting visits of one run (the env's tracker rule)."""
        if self._laps is None or not np.array_equal(regions, self._regions):
            self._laps = self._task.step_laps(self._laps, self._letter(regions))
            self._regions = regions.copy()
        return self._laps

    def _letter(self, regions: np.ndarray) -> frozenset[str]:
        from secmarl.ltl.labels import global_letter

        labels = [self.layer.wts[i].labels[int(r)] for i, r in enumerate(regions)]
        return global_letter(labels, restrict=frozenset(self.layer.task_automaton.aps))

    def choose(self, regions: np.ndarray, laps: Mapping[int, int], mask: np.ndarray) -> int:
        """The joint action index among ``mask`` (overridden)."""
        raise NotImplementedError

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        layer = self.layer
        if layer.finished:
            regions, copies = layer.state(infos)
            laps = self._track(regions)
            states = frozenset(infos[layer.agents[0]].get("nba_state", ()))
            mask = layer.mask(regions, copies, states)
            target = layer.targets(regions, self.choose(regions, laps, mask))
            target, _ = layer.filter(regions, copies, target)
            layer.start(regions, target)
            self.decisions += 1
        x = np.stack([np.asarray(infos[a]["x"], dtype=float) for a in layer.agents])
        u = layer.inputs(x)
        return {a: u[i] for i, a in enumerate(layer.agents) if a in observations}


class RandomMaskedPolicy(_OptionBaseline):
    """A joint move uniform among the allowed ones at every decision (module docstring)."""

    name = "random-masked"

    def choose(self, regions: np.ndarray, laps: Mapping[int, int], mask: np.ndarray) -> int:
        return int(self._rng.choice(np.flatnonzero(mask)))


class GreedyPolicy(_OptionBaseline):
    """One-step greedy on the secure potential among the allowed moves (module docstring)."""

    name = "greedy"

    def choose(self, regions: np.ndarray, laps: Mapping[int, int], mask: np.ndarray) -> int:
        task = self._task
        top = max(laps.values(), default=0)
        best, best_key = 0, (np.inf, np.inf)
        for action in np.flatnonzero(mask):
            target = self.layer.targets(regions, int(action))
            if np.array_equal(target, regions):
                continue  # all drones staying is no step of the abstraction
            after = task.step_laps(laps, self._letter(target))
            key = (top - max(after.values(), default=0), self._distance(target, after))
            if key < best_key:
                best, best_key = int(action), key
        return best

    def _distance(self, regions: np.ndarray, laps: Mapping[int, int]) -> float:
        """Switches until a run with the most accepting visits visits the accepting set again.

        Per automaton state ``s`` of such a run: the potential's distance ``D(regions, s)``,
        or, when that is 0 (the run is on an accepting product state, its visit already
        counted), ``1 +`` the least ``D`` after one joint move of that same run.  Runs with
        fewer visits are left out: their next acceptance is no new lap.
        """
        task, layer = self._task, self.layer
        top = max(laps.values(), default=0)
        moves = [np.asarray(t) for t in itertools.product(*self._choices(regions))]
        moves = [t for t in moves if not np.array_equal(t, regions)]
        out = np.inf
        for s, k in laps.items():
            if k < top:
                continue
            d = layer.potential.abstract_distance(regions, (s,))
            if d > 0:
                out = min(out, d)
                continue
            for t in moves:
                nxt = task.step(frozenset((s,)), self._letter(t))
                if nxt:
                    out = min(out, 1.0 + layer.potential.abstract_distance(t, nxt))
        return out

    def _choices(self, regions: np.ndarray) -> list[tuple[int, ...]]:
        return [self.layer.choices[i][int(r)] for i, r in enumerate(regions)]


def make_baseline(
    name: str, parallel_env: Any, *, scenario: Any, wts: Any = None, security: str | None = None
) -> Any:
    """The baseline ``name`` (one of :data:`BASELINES`) for ``parallel_env``.

    Parameters
    ----------
    name
        ``"random"``, ``"random-masked"``, ``"greedy"`` or ``"reference"``.
    parallel_env
        The evaluation environment (:func:`secmarl.rl.factory.make_parallel_env`).
    scenario
        Scenario path, packaged name or loaded scenario (for the reference planner).
    wts
        The drones' WTSs (default: built from the scenario).
    security
        The reference planner's security (default: the scenario's task).
    """
    from secmarl.rl.policies import RandomPolicy, ReferencePolicy

    if name == "random":
        spaces = {a: parallel_env.action_space(a) for a in parallel_env.possible_agents}
        return RandomPolicy(spaces)
    if name == "random-masked":
        return RandomMaskedPolicy(parallel_env, wts)
    if name == "greedy":
        return GreedyPolicy(parallel_env, wts)
    if name == "reference":
        if isinstance(scenario, str):
            from secmarl.rl.factory import scenario_and_wts

            scenario, built = scenario_and_wts(scenario)
            wts = wts if wts is not None else built
        return ReferencePolicy(scenario, security=security, wts=wts)
    raise InputError(f"unknown baseline {name!r}, expected one of {BASELINES}", field="baseline")
