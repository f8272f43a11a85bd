"""The intruder's view of the drones and its online Type-A/B estimator (paper Section 3.1).

The passive intruder knows every drone's transition system and sees, at every sample, each
drone's observation symbol ``H_i(q)`` (Section 3.1).  :class:`IntruderObservationWrapper` shows
that stream and runs the two security checks forward, one discrete step at a time (the steps of
Definition 7: a step happens when some drone switches region):

* **Type-A** (Definition 5), per drone: the set ``C_i`` of *copy states* still possible, i.e. the
  last states of the copy paths ``tau'_i`` that start in an initial state, follow the drone's
  feasible WTS transitions (self-loops included), emit the same observations as the real drone,
  and are non-secret whenever the real drone is secret.  Initially
  ``C_i = {c in Q_0 : H(c) = H(q_0), q_0 secret => c not secret}``; at each step
  ``C_i' = {c' : c -> c' for some c in C_i, H(c') = H(q'), q' secret => c' not secret}``.
  ``C_i`` empty means the intruder now *knows* that drone ``i`` visited a secret region.
  (The gWTS is the synchronous product of the drones' WTSs, so a global copy path exists iff a
  copy path exists for every drone; this is also how the verifier checks it.)
* **Type-B** (Definition 6), per drone and step: a drone in a secret region needs another drone
  with the same observation at that step.

Added to ``infos[agent]["intruder"]``:

| key | value |
|---|---|
| `observation` | ``H_i`` of the drone's current region (``None`` outside the workspace) |
| `copy_states` | sorted region names of ``C_i`` |
| `type_a_ok` | ``C_i`` is non-empty (once empty it stays empty) |
| `type_b_ok` | Type-B holds for this drone at the current step |
| `secret` | the drone is in one of its secret regions |
| `detected` | the intruder has learnt something: ``C_i`` empty, or Type-B failed at some step |

Options: ``security_penalty`` is subtracted from a drone's reward at every step its Type-B check
fails and once when its ``C_i`` becomes empty; ``in_observation=True`` appends
``[multi-hot C_i over the regions, type_a_ok, type_b_ok]`` to each drone's observation, and
the wrapper's ``observation_layout`` names these slices too (``copy_states``, ``type_a_ok``,
``type_b_ok``) after the inner environment's.
:attr:`IntruderObservationWrapper.intruder_log` is the stream the intruder saw, one record per
sample: ``{"t", "path_step", "observations": [H_1, ..., H_M]}``.

Examples
--------
>>> from secmarl.envs import secure_drones_v0
>>> env = IntruderObservationWrapper(secure_drones_v0.parallel_env())
>>> obs, infos = env.reset(seed=0)
>>> infos["drone_1"]["intruder"]["type_a_ok"], infos["drone_1"]["intruder"]["copy_states"]
(True, ['q4'])
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from secmarl.errors import InputError

__all__ = ["IntruderObservationWrapper"]


class IntruderObservationWrapper(BaseParallelWrapper):
    """Intruder's observations, online Type-A/B estimator and security penalty.

    Parameters
    ----------
    env : ParallelEnv
        A ``secure_drones_v0`` parallel environment (possibly wrapped).
    security_penalty : float
        Penalty (>= 0) per failed Type-B step and per copy set that becomes empty.
    in_observation : bool
        Append the estimator's state to the observations.
    wts : sequence of WTS, optional
        The drones' transition systems; default ``secmarl.abstraction.build_wts(scenario)``.
    """

    def __init__(
        self,
        env: Any,
        security_penalty: float = 0.0,
        in_observation: bool = False,
        wts: Sequence[Any] | None = None,
    ) -> None:
        super().__init__(env)
        if not (
            isinstance(security_penalty, numbers.Real)
            and not isinstance(security_penalty, bool)
            and np.isfinite(security_penalty)
            and security_penalty >= 0
        ):
            raise InputError(
                f"must be a finite number >= 0, got {security_penalty!r}", field="security_penalty"
            )
        self.security_penalty = float(security_penalty)
        self.in_observation = bool(in_observation)
        base = env.unwrapped
        if wts is None:
            from secmarl.abstraction import build_wts

            wts = build_wts(base.scenario)
        self.wts = tuple(wts)
        names = tuple(base.region_names)
        self._names = names
        p = len(names)
        self._trans = []
        self._obs_id = []
        self._symbols = []
        self._secret = []
        self._initial = []
        symbol_ids = {
            s: k for k, s in enumerate(sorted({o for w in self.wts for o in w.observations}))
        }
        for w in self.wts:
            if tuple(w.states) != names:
                raise ValueError(f"WTS of {w.agent} has states {w.states}, expected {names}")
            T = np.zeros((p, p), dtype=bool)
            for tr in w.transitions:
                T[tr.source, tr.target] = True
            self._trans.append(T)
            self._symbols.append(tuple(w.observations))
            self._obs_id.append(np.array([symbol_ids[s] for s in w.observations]))
            self._secret.append(np.array(w.secret, dtype=bool))
            init = np.zeros(p, dtype=bool)
            init[list(w.initial)] = True
            self._initial.append(init)
        self._agents = tuple(base.possible_agents)
        self._copies = np.zeros((len(self._agents), p), dtype=bool)
        self._regions = np.full(len(self._agents), -1, dtype=np.int64)
        self._b_failed = np.zeros(len(self._agents), dtype=bool)
        self._b_ok = np.ones(len(self._agents), dtype=bool)
        self._views: dict[str, dict[str, Any]] | None = None
        self.first_type_a_failure: tuple[str, int] | None = None
        self.first_type_b_failure: tuple[str, int] | None = None
        self.intruder_log: list[dict[str, Any]] = []
        self._spaces: dict[str, gymnasium.spaces.Box] = {}
        if self.in_observation:
            for a in self._agents:
                inner = env.observation_space(a)
                low = np.concatenate([inner.low, np.zeros(p + 2, dtype=np.float32)])
                high = np.concatenate([inner.high, np.ones(p + 2, dtype=np.float32)])
                self._spaces[a] = gymnasium.spaces.Box(low, high, dtype=np.float32)

    @property
    def observation_layout(self) -> dict[str, slice]:
        """Named slices of the observation this wrapper returns (every value is covered).

        The inner environment's layout, plus with ``in_observation=True`` ``copy_states``
        (multi-hot ``C_i`` over the regions), ``type_a_ok`` and ``type_b_ok`` (one value each).
        """
        inner = dict(self.env.observation_layout)
        if not self.in_observation:
            return inner
        n0 = int(self.env.observation_space(self._agents[0]).shape[0])
        p = len(self._names)
        inner["copy_states"] = slice(n0, n0 + p)
        inner["type_a_ok"] = slice(n0 + p, n0 + p + 1)
        inner["type_b_ok"] = slice(n0 + p + 1, n0 + p + 2)
        return inner

    # ----------------------------------------------------------------- verdicts
    @property
    def type_a_secure(self) -> bool:
        """Whether every drone still has a copy state (Type-A holds on the path so far)."""
        return bool(self._copies.any(axis=1).all())

    @property
    def type_b_secure(self) -> bool:
        """Whether Type-B held at every step so far."""
        return not bool(self._b_failed.any())

    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        """The inner space, extended by the estimator's state when ``in_observation``."""
        if self.in_observation:
            return self._spaces[agent]
        return self.env.observation_space(agent)

    # ----------------------------------------------------------------- API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        regions = self._regions_of(infos)
        self._regions = regions
        self._b_failed[:] = False
        self.first_type_a_failure = None
        self.first_type_b_failure = None
        self.intruder_log = []
        for i in range(len(self._agents)):
            r = regions[i]
            self._copies[i] = self._initial[i] & self._allowed(i, r) if r >= 0 else False
        b_ok = self._b_ok = self._type_b(regions)
        self._views = None
        self._note_failures(b_ok, path_step=0, newly_empty=~self._copies.any(axis=1))
        self._log(infos, regions)
        return self._observations(observations, b_ok), self._infos(infos, b_ok)

    def step(self, actions):
        observations, rewards, terms, truncs, infos = self.env.step(actions)
        if not infos:
            return observations, rewards, terms, truncs, infos
        regions = self._regions_of(infos)
        before = self._copies.any(axis=1)
        changed = not np.array_equal(regions, self._regions)
        moved = changed and bool((regions >= 0).all())
        if moved:  # a step of Definition 7: the estimator advances
            for i in range(len(self._agents)):
                reach = self._copies[i] @ self._trans[i] if self._copies[i].any() else None
                if reach is None:
                    continue
                self._copies[i] = reach & self._allowed(i, regions[i])
            self._regions = regions
        if changed:
            self._b_ok = self._type_b(regions)
            self._views = None
        b_ok = self._b_ok
        newly_empty = before & ~self._copies.any(axis=1)
        if changed:
            path_step = int(next(iter(infos.values())).get("path_step", 0))
            self._note_failures(b_ok, path_step=path_step, newly_empty=newly_empty)
        if self.security_penalty > 0:
            rewards = dict(rewards)
            for i, a in enumerate(self._agents):
                if a in rewards:
                    pen = float(not b_ok[i]) + float(newly_empty[i])
                    rewards[a] = float(rewards[a]) - self.security_penalty * pen
        self._log(infos, regions)
        return (
            self._observations(observations, b_ok),
            rewards,
            terms,
            truncs,
            self._infos(infos, b_ok),
        )

    # ----------------------------------------------------------------- kernels
    def _regions_of(self, infos: dict[str, dict[str, Any]]) -> np.ndarray:
        out = self._regions.copy()
        for i, a in enumerate(self._agents):
            if a in infos and "region_index" in infos[a]:
                out[i] = int(infos[a]["region_index"])
        return out

    def _allowed(self, i: int, r: int) -> np.ndarray:
        """Copy states compatible with drone ``i`` being in region ``r``."""
        ok = self._obs_id[i] == self._obs_id[i][r]
        if self._secret[i][r]:
            ok = ok & ~self._secret[i]
        return ok

    def _type_b(self, regions: np.ndarray) -> np.ndarray:
        M = len(self._agents)
        ok = np.ones(M, dtype=bool)
        for i in range(M):
            r = regions[i]
            if r < 0 or not self._secret[i][r]:
                continue
            sym = self._symbols[i][r]
            ok[i] = any(
                k != i and regions[k] >= 0 and self._symbols[k][regions[k]] == sym for k in range(M)
            )
        return ok

    def _note_failures(self, b_ok: np.ndarray, *, path_step: int, newly_empty: np.ndarray) -> None:
        for i, a in enumerate(self._agents):
            if not b_ok[i]:
                self._b_failed[i] = True
                if self.first_type_b_failure is None:
                    self.first_type_b_failure = (a, path_step)
            if newly_empty[i] and self.first_type_a_failure is None:
                self.first_type_a_failure = (a, path_step)

    def _symbol(self, i: int, r: int) -> str | None:
        return self._symbols[i][r] if r >= 0 else None

    def _log(self, infos: dict[str, dict[str, Any]], regions: np.ndarray) -> None:
        first = next(iter(infos.values()), {})
        self.intruder_log.append(
            {
                "t": float(first.get("t", 0.0)),
                "path_step": int(first.get("path_step", 0)),
                "observations": [self._symbol(i, int(r)) for i, r in enumerate(regions)],
            }
        )

    def _infos(self, infos: dict[str, dict[str, Any]], b_ok: np.ndarray) -> dict[str, dict]:
        if self._views is None:
            regions = self._regions_of(infos).tolist()
            views = {}
            for i, a in enumerate(self._agents):
                r = regions[i]
                a_ok = bool(self._copies[i].any())
                views[a] = {
                    "observation": self._symbol(i, r),
                    "copy_states": [self._names[c] for c in np.flatnonzero(self._copies[i])],
                    "type_a_ok": a_ok,
                    "type_b_ok": bool(b_ok[i]),
                    "secret": bool(r >= 0 and self._secret[i][r]),
                    "detected": bool(not a_ok or self._b_failed[i]),
                }
            self._views = views
            self.env.unwrapped.intruder_view = views
        out = {}
        for a, info in infos.items():
            info = dict(info)
            view = self._views.get(a)
            if view is not None:
                info["intruder"] = {**view, "copy_states": list(view["copy_states"])}
            out[a] = info
        return out

    def _observations(self, observations: dict[str, np.ndarray], b_ok: np.ndarray):
        if not self.in_observation:
            return observations
        out = {}
        for i, a in enumerate(self._agents):
            if a not in observations:
                continue
            extra = np.concatenate(
                [self._copies[i].astype(np.float32), [self._copies[i].any(), b_ok[i]]]
            ).astype(np.float32)
            out[a] = np.concatenate([observations[a], extra]).astype(np.float32)
        return out
