"""Tracking the task automaton on a trace: the set of reachable Büchi states.

The environment (:mod:`secmarl.envs.secure_drones`) feeds :class:`TaskTracker` one global letter
(``secmarl.ltl.labels.global_letter``) per step of the discrete path of Definition 7 and reads its
rewards and the automaton slice of the observations from the tracked states.

Examples
--------
>>> from secmarl.ltl import translate
>>> task = TaskTracker(translate("F a"))
>>> start = task.step(None, frozenset())
>>> sorted(task.step(start, frozenset({"a"}))) == sorted(task.accepting | start)
True
>>> max(task.step_laps(None, frozenset({"a"})).values())
1
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["TaskTracker"]


class TaskTracker:
    """The set of Büchi states reachable on a trace, fed one global state at a time.

    Parameters
    ----------
    automaton : BuchiAutomaton
        From ``secmarl.ltl.translate``.

    Notes
    -----
    ``distance[s]`` is the length of the shortest edge path from ``s`` to an accepting state
    that lies on a cycle (so that it can be visited infinitely often), from
    ``BuchiAutomaton.distance_to_accepting``; ``S`` (the number of states) stands for
    "unreachable".
    """

    def __init__(self, automaton: Any) -> None:
        self.automaton = automaton
        self.n_states = int(automaton.n_states)
        self.accepting = frozenset(int(s) for s in automaton.accepting)
        self.aps = frozenset(automaton.aps)
        self.distance = np.array(
            [d if np.isfinite(d) else self.n_states for d in automaton.distance_to_accepting()],
            dtype=np.int64,
        )
        self._cache: dict[tuple[frozenset[int], frozenset[str]], frozenset[int]] = {}
        self._best: dict[frozenset[int], int] = {}
        self._vectors: dict[tuple[frozenset[int], frozenset[int]], np.ndarray] = {}

    def step(self, states: frozenset[int] | None, letter: frozenset[str]) -> frozenset[int]:
        """States after reading ``letter``; ``None`` means "before the first letter"."""
        src = frozenset(int(s) for s in self.automaton.initial) if states is None else states
        key = (src, letter)
        out = self._cache.get(key)
        if out is None:
            out = frozenset(int(s) for s in self.automaton.step(src, letter))
            self._cache[key] = out
        return out

    def step_laps(self, laps: Mapping[int, int] | None, letter: frozenset[str]) -> dict[int, int]:
        """Per reachable state, the most accepting visits of one run reaching it.

        ``laps`` maps the current states to their counts (``None``: before the first letter).
        A *set* of tracked states can meet ``F`` again and again without any single run doing so
        (one run waits in a state while another accepts), so acceptance is counted per run: the
        result's maximum is the number of times one automaton run has visited ``F``.
        """
        if laps is None:
            laps = {int(s): 0 for s in self.automaton.initial}
        out: dict[int, int] = {}
        for s, k in laps.items():
            for t in self.step(frozenset((s,)), letter):
                v = k + (t in self.accepting)
                if out.get(t, -1) < v:
                    out[t] = v
        return out

    def best_distance(self, states: frozenset[int]) -> int:
        """Least ``distance`` over ``states`` (``S`` for the empty set)."""
        d = self._best.get(states)
        if d is None:
            d = self._best[states] = int(
                min((self.distance[s] for s in states), default=self.n_states)
            )
        return d

    @staticmethod
    def leaders(laps: Mapping[int, int]) -> frozenset[int]:
        """Tracked states reached by a run with the most accepting visits (keys of ``laps``)."""
        top = max(laps.values(), default=0)
        return frozenset(s for s, k in laps.items() if k == top)

    def vector(self, states: frozenset[int], leaders: frozenset[int]) -> np.ndarray:
        """The observation slice: 1 on ``leaders``, 0.5 on the other ``states``, 0 elsewhere.

        float32 of length ``S``; one cached (shared, not to be modified) array per argument pair.
        """
        key = (states, leaders)
        v = self._vectors.get(key)
        if v is None:
            v = np.zeros(self.n_states, dtype=np.float32)
            if states:
                v[list(states)] = 0.5
                v[list(leaders)] = 1.0
            self._vectors[key] = v
        return v
