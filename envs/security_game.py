"""The intruder as an agent: the paper's security question as a game (PettingZoo wrapper).

``secure_drones_v0.parallel_env(..., intruder="agent")`` returns this wrapper around the drones'
environment.  It adds one agent, ``intruder_0``, that sees exactly what the paper's intruder sees
(Section 3.1) and guesses, at every sample, whether each drone is in a secret region.

## The intruder agent

* name: `intruder_0` (option `intruder_name`);
* observation: `Box(0, 1, (M (K + 1) + 1,), float32)`: per drone a one-hot of its observation
  symbol `H_i(q)` over the `K` symbols of `env.observation_symbols` plus one "not seen" slot
  (outside the workspace), then a flag that is 1 when a discrete step (Definition 7: some drone
  switched region) happened at this sample.  Never positions, regions or labels;
* action, `guess="secret"`: `MultiDiscrete([2] * M)`, 1 = "drone `i` is in a secret region now";
* action, `guess="region"`: `MultiDiscrete([p + 1] * M)`, the guessed region index of drone `i`,
  `p` = no guess.  A guess must be integers of the space (a list, or an integer array): floats
  (`0.5`, even `1.0`), complex numbers, strings, booleans and integers beyond `int64` are an
  `InputError` naming the intruder, never cast;
* reward: the sum over drones of `detection_reward` for a correct detection and
  `-false_alarm_cost` for a wrong one (below).

The guess in ``step(actions)`` is about the sample the intruder has just observed (the state
before the step).  *Correct detection*: ``guess="secret"`` and the drone is in one of its secret
regions, or ``guess="region"`` naming the drone's region when that region is secret for it.
*False alarm*: ``guess="secret"`` while the drone is not in a secret region, or a region guess
naming another region.  A correct region guess of a non-secret region scores 0.

The drones' own rewards are unchanged except for ``- security_penalty * score_i``, where
``score_i`` is the intruder's score on drone ``i`` at that step: with ``security_penalty = 0``
(default) the drones play a cooperative game and ignore the intruder, with ``> 0`` the game is
adversarial (zero-sum per drone when ``security_penalty = 1``).

``intruder="builtin"`` plays the intruder with :class:`~secmarl.envs.belief.PossibilisticIntruder`
(the optimal possibilistic observer; no extra agent): the drones then train against it.
``intruder="bayes"`` plays it with :class:`~secmarl.envs.bayes.BayesIntruder`, the Bayes-optimal
intruder who also knows the drones' *policy* (option ``policy``: default the deterministic plan,
or an :class:`~secmarl.plan.opacity.OpacityPlan`; issue 21): it guesses "secret" when its exact
posterior ``P`` gives ``P * detection_reward > (1 - P) * false_alarm_cost``, and
``infos[drone]["intruder_game"]`` also holds ``bayes_posterior`` (per drone, ``None`` once no
run of the policy explains the symbols), ``bayes_max_posterior`` and ``bayes_off_policy_at``.
Option ``bayes_switches`` (default False): it also conditions on the discrete-step flag.

Options: ``observation_noise`` (probability that a drone's symbol is replaced by a uniformly
random symbol at a sample, independently per drone), ``knows_task`` (the built-in intruder
discards states that violate the task's ``G !p`` conjuncts).

``infos["intruder_0"]`` (and, with ``"builtin"``, ``infos[drone]["intruder_game"]``) holds
``score`` (this step, per drone), ``detections`` and ``false_alarms`` (per drone, so far),
``builtin_sure_secret`` / ``builtin_sure_visited`` (the built-in observer's verdicts on the
symbols seen) and ``builtin_first_detection`` (drone -> first ``path_step`` of a "now"
detection, or ``None``).

Examples
--------
>>> from secmarl.envs import secure_drones_v0
>>> env = secure_drones_v0.parallel_env(intruder="agent")
>>> obs, infos = env.reset(seed=0)
>>> env.agents[-1], env.action_space("intruder_0")
('intruder_0', MultiDiscrete([2 2]))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from secmarl.envs.belief import PossibilisticIntruder, intruder_model
from secmarl.envs.checks import check_guess, check_seed
from secmarl.errors import InputError

__all__ = ["SecurityGameWrapper", "INTRUDER_MODES", "GUESS_KINDS"]

INTRUDER_MODES = ("agent", "builtin", "bayes")
GUESS_KINDS = ("secret", "region")


class SecurityGameWrapper(BaseParallelWrapper):
    """Add the intruder (as an agent, or played by the built-in observer) to the drones' env.

    Parameters
    ----------
    env
        A ``secure_drones_v0`` parallel environment (possibly wrapped).
    intruder : {"agent", "builtin", "bayes"}
        ``"agent"`` adds ``intruder_name`` to the agents; ``"builtin"`` (possibilistic) and
        ``"bayes"`` (policy-aware) play it internally.
    intruder_name : str
        The intruder agent's name (PettingZoo convention ``name_index``).
    guess : {"secret", "region"}
        The intruder's action kind (module docstring).
    detection_reward, false_alarm_cost : float
        Scoring (>= 0).
    security_penalty : float
        Weight (>= 0) of the intruder's score in the drones' rewards.
    observation_noise : float
        Probability in ``[0, 1]`` of a random symbol per drone and sample.
    knows_task : bool
        The built-in observer uses the task's safety conjuncts.
    wts : sequence of WTS, optional
        The drones' WTSs (the intruder's model); default ``build_wts(scenario)``.
    policy : Plan, OpacityPlan or mixture, optional
        ``intruder="bayes"`` only: the policy the intruder knows
        (:func:`secmarl.envs.bayes.policy_runs`; default the deterministic plan).
    bayes_switches : bool
        ``intruder="bayes"`` only: it also sees the discrete-step flag.
    """

    def __init__(
        self,
        env: Any,
        *,
        intruder: str = "agent",
        intruder_name: str = "intruder_0",
        guess: str = "secret",
        detection_reward: float = 1.0,
        false_alarm_cost: float = 1.0,
        security_penalty: float = 0.0,
        observation_noise: float = 0.0,
        knows_task: bool = False,
        wts: Sequence[Any] | None = None,
        policy: Any = None,
        bayes_switches: bool = False,
    ) -> None:
        super().__init__(env)
        _choice("intruder", intruder, INTRUDER_MODES)
        _choice("guess", guess, GUESS_KINDS)
        for field, value in (
            ("detection_reward", detection_reward),
            ("false_alarm_cost", false_alarm_cost),
            ("security_penalty", security_penalty),
        ):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise InputError(f"must be a finite number >= 0, got {value!r}", field=field)
        if not (isinstance(observation_noise, (int, float)) and 0 <= observation_noise <= 1):
            raise InputError(
                f"must be a probability in [0, 1], got {observation_noise!r}",
                field="observation_noise",
            )
        base = env.unwrapped
        if wts is None:
            from secmarl.abstraction import build_wts

            wts = build_wts(base.scenario)
        self.mode = intruder
        self.guess = guess
        self.detection_reward = float(detection_reward)
        self.false_alarm_cost = float(false_alarm_cost)
        self.security_penalty = float(security_penalty)
        self.observation_noise = float(observation_noise)
        self.knows_task = bool(knows_task)
        self.model = intruder_model(wts, task=base.scenario.task.ltl if knows_task else None)
        self.observer = PossibilisticIntruder(self.model)
        if intruder != "bayes" and (policy is not None or bayes_switches):
            raise InputError("the Bayes intruder's options: need intruder='bayes'", field="policy")
        self.bayes = None
        if intruder == "bayes":
            from secmarl.envs.bayes import BayesIntruder

            self.bayes = BayesIntruder(
                base.scenario,
                wts,
                self.model,
                policy,
                noise=self.observation_noise,
                switches=bayes_switches,
            )
        self.drones = tuple(base.possible_agents)
        if intruder_name in self.drones:
            raise InputError(f"{intruder_name!r} is a drone's name", field="intruder_name")
        self.intruder_name = intruder_name
        self.observation_symbols = self.model.symbols
        extra = [intruder_name] if intruder == "agent" else []
        self.possible_agents = [*self.drones, *extra]
        self.agents: list[str] = []
        M, K, p = len(self.drones), len(self.model.symbols), len(self.model.states)
        self._intruder_obs_space = gymnasium.spaces.Box(
            0.0, 1.0, (M * (K + 1) + 1,), dtype=np.float32
        )
        nvec = [2] * M if guess == "secret" else [p + 1] * M
        self._intruder_act_space = gymnasium.spaces.MultiDiscrete(nvec, dtype=np.int64)
        self._rng = np.random.default_rng()
        self._regions = np.full(M, -1, dtype=np.int64)
        self._seen = np.full(M, -1, dtype=np.int64)
        self._new_step = False
        self._detections = np.zeros(M, dtype=np.int64)
        self._false_alarms = np.zeros(M, dtype=np.int64)
        self._first: dict[str, int | None] = {}
        self._path_step = 0

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        """Drones: the inner space; the intruder: its symbol one-hots and step flag."""
        if agent == self.intruder_name and self.mode == "agent":
            return self._intruder_obs_space
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        """Drones: the inner space; the intruder: ``MultiDiscrete`` guesses per drone."""
        if agent == self.intruder_name and self.mode == "agent":
            return self._intruder_act_space
        return self.env.action_space(agent)

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the drones and the observer (``seed`` also seeds the observation noise)."""
        seed = check_seed(seed)
        observations, infos = self.env.reset(seed=seed, options=options)
        self._rng = np.random.default_rng(None if seed is None else [seed, 0x5EC])
        self.agents = list(self.possible_agents)
        self._regions = self._regions_of(infos, self._regions)
        self._detections[:] = 0
        self._false_alarms[:] = 0
        self._first = dict.fromkeys(self.drones)
        self._path_step = 0
        self._new_step = False
        self._seen = self._noisy(self.model.symbols_of(self._regions))
        self.observer.reset(self._seen)
        if self.bayes is not None:
            self.bayes.reset(self._seen)
        self._note_first()
        zero = np.zeros(len(self.drones))
        return self._obs(observations), self._infos(infos, zero)

    def step(self, actions: Mapping[str, Any]):
        """Score the intruder's guess on the observed sample, then step the drones."""
        if not isinstance(actions, Mapping):
            raise InputError(
                f"must be a dict of one action per live agent, got {type(actions).__name__}",
                field="actions",
            )
        if self.mode == "agent":
            if self.intruder_name not in actions:
                raise InputError(
                    f"no action for {self.intruder_name!r}: every live agent must act",
                    field="actions",
                )
            guess = self._check_guess(actions[self.intruder_name])
        elif self.mode == "bayes":
            guess = self.bayes_guess()
        else:
            guess = self.builtin_guess()
        score = self._score(guess)
        drone_actions = {a: v for a, v in actions.items() if a != self.intruder_name}
        observations, rewards, terms, truncs, infos = self.env.step(drone_actions)
        if not infos:
            self.agents = []
            return observations, rewards, terms, truncs, infos
        regions = self._regions_of(infos, self._regions)
        changed = not np.array_equal(regions, self._regions) and bool((regions >= 0).all())
        self._regions = regions
        self._new_step = changed
        self._seen = self._noisy(self.model.symbols_of(regions))
        if changed:
            self._path_step += 1
            self.observer.update(self._seen)
            self._note_first()
        if self.bayes is not None:
            self.bayes.step(self._seen, changed)
        rewards = dict(rewards)
        if self.security_penalty:
            for i, a in enumerate(self.drones):
                if a in rewards:
                    rewards[a] = float(rewards[a]) - self.security_penalty * float(score[i])
        terms, truncs = dict(terms), dict(truncs)
        if self.mode == "agent":
            rewards[self.intruder_name] = float(score.sum())
            terms[self.intruder_name] = bool(any(terms.values()))
            truncs[self.intruder_name] = (
                bool(any(truncs.values())) and not terms[self.intruder_name]
            )
        if self.env.unwrapped.agents == []:
            self.agents = []
        return self._obs(observations), rewards, terms, truncs, self._infos(infos, score)

    def builtin_guess(self) -> np.ndarray:
        """The built-in observer's guess in this wrapper's action encoding."""
        if self.guess == "secret":
            return self.observer.sure_secret.astype(np.int64)
        r = self.observer.guess_region()
        return np.where(r >= 0, r, len(self.model.states)).astype(np.int64)

    def bayes_guess(self) -> np.ndarray:
        """The Bayes intruder's guess (``intruder="bayes"``) in this wrapper's action encoding."""
        r, c = self.detection_reward, self.false_alarm_cost
        if self.guess == "secret":
            return self.bayes.guess_secret(r, c)
        return self.bayes.guess_region(r, c)

    # ------------------------------------------------------------------ kernels
    def _check_guess(self, action: Any) -> np.ndarray:
        return check_guess(
            action,
            self._intruder_act_space,
            field="actions",
            what=f"intruder action (guess) of {self.intruder_name}",
        )

    def _score(self, guess: np.ndarray) -> np.ndarray:
        M, p = len(self.drones), len(self.model.states)
        r = self._regions
        inside = r >= 0
        secret = np.zeros(M, dtype=bool)
        secret[inside] = self.model.secret[np.flatnonzero(inside), r[inside]]
        if self.guess == "secret":
            hit = (guess == 1) & secret
            miss = (guess == 1) & ~secret
        else:
            named = guess < p
            hit = named & (guess == r) & secret
            miss = named & (guess != r)
        self._detections += hit
        self._false_alarms += miss
        return self.detection_reward * hit - self.false_alarm_cost * miss

    def _noisy(self, symbols: np.ndarray) -> np.ndarray:
        if self.observation_noise <= 0:
            return symbols
        K = len(self.model.symbols)
        flip = (self._rng.random(len(symbols)) < self.observation_noise) & (symbols >= 0)
        out = symbols.copy()
        out[flip] = self._rng.integers(0, K, int(flip.sum()))
        return out

    def _note_first(self) -> None:
        for i, a in enumerate(self.drones):
            if self._first[a] is None and self.observer.sure_secret[i]:
                self._first[a] = self._path_step

    def _regions_of(self, infos: Mapping[str, Mapping[str, Any]], old: np.ndarray) -> np.ndarray:
        out = old.copy()
        for i, a in enumerate(self.drones):
            if a in infos and "region_index" in infos[a]:
                out[i] = int(infos[a]["region_index"])
        return out

    def intruder_observation(self) -> np.ndarray:
        """The intruder's current observation vector (also used by ``builtin``)."""
        K = len(self.model.symbols)
        M = len(self.drones)
        v = np.zeros(M * (K + 1) + 1, dtype=np.float32)
        for i, s in enumerate(self._seen.tolist()):
            v[i * (K + 1) + (s if s >= 0 else K)] = 1.0
        v[-1] = float(self._new_step)
        return v

    def _obs(self, observations: dict[str, Any]) -> dict[str, Any]:
        if self.mode != "agent" or not self.agents:
            return observations
        return {**observations, self.intruder_name: self.intruder_observation()}

    def _infos(self, infos: dict[str, dict[str, Any]], score: np.ndarray) -> dict[str, dict]:
        view = {
            "score": score.tolist(),
            "detections": self._detections.tolist(),
            "false_alarms": self._false_alarms.tolist(),
            "builtin_sure_secret": self.observer.sure_secret.tolist(),
            "builtin_sure_visited": self.observer.sure_visited.tolist(),
            "builtin_first_detection": dict(self._first),
            "symbols_seen": [
                self.model.symbols[s] if s >= 0 else None for s in self._seen.tolist()
            ],
            "path_step": self._path_step,
        }
        if self.bayes is not None:
            view["bayes_posterior"] = self.bayes.posterior()
            view["bayes_max_posterior"] = list(self.bayes.max_posterior)
            view["bayes_off_policy_at"] = self.bayes.off_policy_at
        out = {a: dict(v) for a, v in infos.items()}
        if self.mode == "agent":
            out[self.intruder_name] = view
        else:
            for a in out:
                out[a]["intruder_game"] = view
        return out


def _choice(field: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise InputError(f"must be one of {', '.join(allowed)}; got {value!r}", field=field)
