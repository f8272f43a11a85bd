"""Training and scoring the intruder against a fixed drone policy (the security game's other side).

:class:`IntruderTrainingEnv` is the single-agent gymnasium view of
:mod:`secmarl.envs.security_game`: the drones follow a fixed policy (the secure reference plan,
an insecure plan, random inputs), the intruder acts.  Its observation is the game's intruder
observation at the current sample and at the last ``history - 1`` discrete steps (a memoryless
policy cannot track the belief the possibilistic observer tracks, so it gets a window of the
symbol sequence), its action the per-drone guess, its reward the game's score.

:func:`evaluate_intruder` scores an intruder (``"builtin"``, the optimal possibilistic observer,
or a trained SB3 model) over episodes: the **detection rate** is the fraction of episodes with at
least one correct secret detection, with a 95% Wilson interval; false alarms are counted per
episode.  :func:`intruder_table` puts the built-in and the learned intruder side by side per drone
policy (``secmarl rl intruder``).

Examples
--------
>>> env = IntruderTrainingEnv("two_drones", "random", max_cycles=5)
>>> obs, info = env.reset(seed=0)
>>> obs.shape == env.observation_space.shape
True
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

from secmarl.errors import InputError
from secmarl.rl.stats import rate_interval

__all__ = [
    "DRONE_POLICIES",
    "IntruderTrainingEnv",
    "IntruderScore",
    "evaluate_intruder",
    "train_intruder",
    "intruder_table",
    "format_intruder_table",
]

#: Fixed drone policies the intruder is trained against.
DRONE_POLICIES = ("reference", "insecure", "random")


def _drone_policy(name: Any, env: Any) -> Any:
    """``reference`` (Type-A/B plan), ``insecure`` (plan without security) or ``random``."""
    if not isinstance(name, str):
        return name  # a policy object
    from secmarl.rl.policies import RandomPolicy, ReferencePolicy

    base = env.unwrapped
    if name == "random":
        return RandomPolicy({a: base.action_space(a) for a in base.possible_agents})
    if name in ("reference", "insecure"):
        security = "AB" if name == "reference" else "none"
        return ReferencePolicy(base.scenario, security=security, wts=env.model_wts)
    raise InputError(f"must be one of {', '.join(DRONE_POLICIES)}; got {name!r}", field="against")


class IntruderTrainingEnv(gymnasium.Env):
    """The intruder's side of the security game as a gymnasium environment.

    Parameters
    ----------
    scenario
        Scenario path, packaged name or :class:`~secmarl.scenario.Scenario`.
    drone_policy
        ``"reference"``, ``"insecure"``, ``"random"`` or a policy object
        (``actions = policy(observations, infos)``, optional ``reset(seed)``).
    guess : {"secret", "region"}
        The intruder's action kind.
    history : int
        Number of intruder observations stacked (current sample + last discrete steps).
    max_cycles : int, optional
        Episode length; default: two laps of the reference plan, else the env's default.
    **game
        Passed to ``secure_drones_v0.parallel_env`` (``observation_noise``, ``knows_task``,
        ``detection_reward``, ``false_alarm_cost``, ``process_noise`` ...).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: Any = "two_drones",
        drone_policy: Any = "reference",
        *,
        guess: str = "secret",
        history: int = 4,
        max_cycles: int | None = None,
        **game: Any,
    ) -> None:
        from secmarl.abstraction import build_wts
        from secmarl.envs import secure_drones_v0
        from secmarl.envs.world import load_geometric_scenario as _load

        if not (isinstance(history, int) and 1 <= history <= 64):
            raise InputError(f"must be an integer in 1..64, got {history!r}", field="history")
        sc = _load(scenario) if not hasattr(scenario, "agents") else scenario
        wts = build_wts(sc)
        self.game = secure_drones_v0.parallel_env(
            scenario=sc,
            intruder="agent",
            wts=wts,
            guess=guess,
            max_cycles=max_cycles or 400,
            **game,
        )
        self.game.model_wts = wts
        self.policy = policy = _drone_policy(drone_policy, self.game)
        inner = getattr(policy, "planner", None)
        if max_cycles is None and inner is not None:  # two laps of the reference plan
            self.game.unwrapped.max_cycles = inner.episode_length(laps=2)
        self.history = history
        self.name = self.game.intruder_name
        inner_space = self.game.observation_space(self.name)
        d = inner_space.shape[0]
        self.observation_space = gymnasium.spaces.Box(0.0, 1.0, (history * d,), dtype=np.float32)
        self.action_space = self.game.action_space(self.name)
        self._stack: deque[np.ndarray] = deque(maxlen=history)
        self._obs: dict[str, Any] = {}
        self._infos: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the game and the drone policy (seeded from ``seed``)."""
        from secmarl.envs.checks import check_seed

        seed = check_seed(seed)  # an InputError naming seed, not gymnasium's bare Error
        super().reset(seed=seed)
        obs, infos = self.game.reset(seed=seed, options=options)
        if hasattr(self.policy, "reset"):
            self.policy.reset(seed)
        self._stack.clear()
        self._push(obs[self.name], force=True)
        self._obs, self._infos = obs, infos
        return self._observation(), dict(infos[self.name])

    def step(self, action: Any):
        """One sample: the drones act by their policy, the intruder by ``action``."""
        drones = {a: self._obs[a] for a in self.game.drones}
        dinfos = {a: self._infos[a] for a in self.game.drones}
        actions = dict(self.policy(drones, dinfos))
        actions[self.name] = action  # checked by the game (no cast: 0.5 is not a guess)
        obs, rewards, terms, truncs, infos = self.game.step(actions)
        self._obs, self._infos = obs, infos
        if self.name in obs:
            self._push(obs[self.name], force=False)
        info = dict(infos.get(self.name, {}))
        return (
            self._observation(),
            float(rewards.get(self.name, 0.0)),
            bool(terms.get(self.name, False)),
            bool(truncs.get(self.name, False)),
            info,
        )

    def builtin_action(self) -> np.ndarray:
        """What the optimal possibilistic observer would guess now."""
        return self.game.builtin_guess()

    def _push(self, v: np.ndarray, *, force: bool) -> None:
        if force or v[-1] > 0.5 or not self._stack:  # a new discrete step: keep it
            self._stack.appendleft(np.asarray(v, dtype=np.float32))
        else:  # same step: refresh the current sample (noise may change the symbols)
            self._stack[0] = np.asarray(v, dtype=np.float32)

    def _observation(self) -> np.ndarray:
        d = self.observation_space.shape[0] // self.history
        out = np.zeros(self.history * d, dtype=np.float32)
        for k, v in enumerate(self._stack):
            out[k * d : (k + 1) * d] = v
        return out


@dataclass(frozen=True)
class IntruderScore:
    """An intruder's record against one drone policy.

    Attributes
    ----------
    intruder, against : str
    episodes : int
    detected : int
        Episodes with at least one correct secret detection.
    detection_rate : tuple[float, float, float]
        Rate, Wilson 95% low and high.
    detections, false_alarms : float
        Mean per episode.
    first_step : list of int or None
        Per episode, the first ``path_step`` with a correct detection.
    knew_visit : int
        Episodes at whose end the possibilistic observer was sure that some drone had visited a
        secret region (``builtin_sure_visited``; the same for every intruder, it depends only on
        the drones' path).
    """

    intruder: str
    against: str
    episodes: int
    detected: int
    detection_rate: tuple[float, float, float]
    detections: float
    false_alarms: float
    first_step: list[int | None] = field(default_factory=list)
    knew_visit: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "intruder": self.intruder,
            "against": self.against,
            "episodes": self.episodes,
            "detected": self.detected,
            "detection_rate": list(self.detection_rate),
            "detections_per_episode": self.detections,
            "false_alarms_per_episode": self.false_alarms,
            "first_detection_step": self.first_step,
            "knew_visit": self.knew_visit,
        }


def evaluate_intruder(
    env: IntruderTrainingEnv,
    intruder: Any = "builtin",
    *,
    episodes: int = 10,
    seed: int = 1000,
    label: str | None = None,
    against: str = "",
    progress: Any = None,
) -> IntruderScore:
    """Score ``intruder`` (``"builtin"`` or an SB3 model) over ``episodes`` seeded episodes;
    ``progress(done, episodes)`` is called before the first episode and after each."""
    detected, knew, dets, fas, firsts = 0, 0, [], [], []
    if progress is not None:
        progress(0, episodes)
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        done, first = False, None
        while not done:
            if intruder == "builtin":
                action = env.builtin_action()
            else:
                action, _ = intruder.predict(obs, deterministic=True)
            step_seen = int(info.get("path_step", 0))  # the guess is about this step
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
            if first is None and any(s > 0 for s in info.get("score", [])):
                first = step_seen
        d = int(sum(info.get("detections", [])))
        detected += d > 0
        knew += any(info.get("builtin_sure_visited", []))
        dets.append(d)
        fas.append(int(sum(info.get("false_alarms", []))))
        firsts.append(first)
        if progress is not None:
            progress(k + 1, episodes)
    iv = rate_interval(detected, episodes)
    name = label or (intruder if isinstance(intruder, str) else "learned")
    return IntruderScore(
        name,
        against,
        episodes,
        detected,
        (iv.mean, iv.low, iv.high),
        float(np.mean(dets)) if dets else float("nan"),
        float(np.mean(fas)) if fas else float("nan"),
        firsts,
        knew,
    )


def train_intruder(
    env: IntruderTrainingEnv, *, steps: int, seed: int = 0, progress: Any = None
) -> Any:
    """Train a PPO intruder (stable-baselines3, CPU, one torch thread) for ``steps`` samples;
    ``progress`` (a :class:`~secmarl.util.progress.Progress`) is moved forward per sample."""
    from secmarl.rl._deps import require_sb3

    if not (isinstance(steps, int) and steps > 0):
        raise InputError(f"must be a positive integer, got {steps!r}", field="steps")
    sb3 = require_sb3()
    model = sb3.PPO("MlpPolicy", env, seed=seed, n_steps=512, batch_size=128, verbose=0)
    callback = None
    if progress is not None:
        from secmarl.rl.progress import progress_callback, training_total

        progress.update(0, training_total("ppo", steps, {"n_steps": 512}))
        callback = progress_callback(progress)
    model.learn(total_timesteps=steps, callback=callback)
    return model


def intruder_table(
    scenario: Any = "two_drones",
    against: Sequence[str] = DRONE_POLICIES,
    *,
    steps: int = 20_000,
    episodes: int = 10,
    seed: int = 0,
    learned: bool = True,
    progress: bool = False,
    **game: Any,
) -> list[dict[str, Any]]:
    """Built-in vs learned intruder, per drone policy (rows of ``secmarl rl intruder``);
    ``progress``: report each stage with an ETA on stderr (:mod:`secmarl.util.progress`)."""
    from secmarl.util.progress import Progress

    rows = []
    for k, name in enumerate(against, 1):
        env = IntruderTrainingEnv(scenario, name, **game)
        t0 = time.perf_counter()
        tag = f"[{k}/{len(against)}] against {name}:"
        with Progress(
            f"{tag} built-in intruder", episodes, unit="episodes", enabled=progress
        ) as bar:
            builtin = evaluate_intruder(
                env, "builtin", episodes=episodes, against=name, progress=bar
            )
        row: dict[str, Any] = {"against": name, "builtin": builtin.to_dict()}
        if learned:
            with Progress(
                f"{tag} train PPO intruder", steps, unit="steps", enabled=progress
            ) as bar:
                model = train_intruder(env, steps=steps, seed=seed, progress=bar)
            with Progress(
                f"{tag} learned intruder", episodes, unit="episodes", enabled=progress
            ) as bar:
                score = evaluate_intruder(env, model, episodes=episodes, against=name, progress=bar)
            row["learned"] = {**score.to_dict(), "train_steps": steps, "seed": seed}
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows


def format_intruder_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table of :func:`intruder_table` rows."""

    def cell(rec: Mapping[str, Any] | None) -> str:
        if rec is None:
            return "–"
        r, lo, hi = rec["detection_rate"]
        return (
            f"{100 * r:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]; "
            f"{rec['detections_per_episode']:.1f} det., "
            f"{rec['false_alarms_per_episode']:.1f} f.a."
        )

    lines = [
        "| drone policy | built-in intruder | learned intruder (PPO) |",
        "|---|---|---|",
    ]
    for row in rows:
        lines.append(f"| {row['against']} | {cell(row['builtin'])} | {cell(row.get('learned'))} |")
    return "\n".join(lines)
