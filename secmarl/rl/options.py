"""Option-level (hierarchical) RL: the learner picks abstract moves, the planner's QPs fly them.

The *options* are the moves of the planner's abstraction (paper Sec. 4.2): per drone, stay in
its region or go to a neighbouring region along a transition of its WTS.  An option is executed
by the feasibility QP's segment of that transition (:meth:`secmarl.abstraction.wts.WTS.segment`,
centroid to centroid in ``control.steps`` control periods, the segments the reference planner
flies), applied with the reference policy's exact one-step feedback correction ``u = u_ref - B_d^+
A_d (x - x_ref)`` (:class:`secmarl.envs.reference.SecurePlannerPolicy`).  All drones' options of one
decision start together and last the same number of periods, and every segment crosses its facet
at the same sample (``control.crossing``), so the drones that switch do so at one step of
Definition 7.  **The learner does not learn low-level control**: it learns which abstract move
to make in the product MDP, and the planner's abstraction supplies the controllers.

:class:`OptionLayer` holds the options and their execution; :class:`OptionEnv` is a gymnasium
environment over it (one step = one decision = ``control.steps`` control periods of the real
continuous environment, whose rewards it sums); :class:`OptionPolicy` acts with a trained SB3
model in the ordinary parallel environment, control period by control period, so it is scored
by the same evaluator and verifier as every other policy (``secmarl rl eval --policy
options:MODEL.zip``).

**Action**: one ``Discrete(W ** M)`` joint index, digit ``i`` (base ``W``, the most moves any
drone has in a region) is drone ``i``'s choice among its moves from its current region (stay
first, then the targets in region order); a digit beyond the region's moves means stay.

**Observation** (the product-MDP state, ``float32`` in ``[0, 1]``): per drone the region
one-hot, its Type-A copy-state set (multi-hot) and its Type-A / Type-B status (from the intruder
wrapper's estimator), then the task automaton slice of the environment's observation and the
elapsed fraction of the episode's decisions.

**Security at the option level** (``secure=True``, :attr:`EnvConfig.shield`): a joint move that
would leave the secure product (:class:`secmarl.rl.secure_product.SecureProduct`: a move of the
abstraction, Type-B, non-empty copy sets) is replaced by holding the smallest set of its
switching drones, the rule of the low-level shield (:mod:`secmarl.rl.shield`) applied to the
abstract move before it is flown.  :meth:`OptionLayer.mask` gives the allowed joint moves as an
action mask for masked policy-gradient learners (:mod:`secmarl.rl.options_train`); with
``live=True`` it also removes the moves after which no accepting cycle of the Type-B secure
product is reachable (:func:`secure_potential`), such as entering the obstacle.

Examples
--------
>>> from secmarl.rl.factory import EnvConfig
>>> env = OptionEnv(EnvConfig(shield=True))
>>> obs, info = env.reset(seed=0)
>>> env.action_space, obs.shape
(Discrete(25), (38,))
>>> obs, reward, terminated, truncated, info = env.step(0)  # both drones stay
>>> info["env_steps"], info["regions"]
(40, ['q4', 'q4'])
"""

from __future__ import annotations

import inspect
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np

from secmarl.errors import InputError

__all__ = [
    "OptionLayer",
    "OptionEnv",
    "OptionPolicy",
    "find_shield",
    "secure_potential",
    "SHAPINGS",
]

SHAPINGS = ("secure", "env")


class OptionLayer:
    """The drones' abstract moves and the QP segments that execute them.

    Parameters
    ----------
    parallel_env
        The (intruder-wrapped) parallel environment of :func:`secmarl.rl.factory.make_parallel_env`
        (its ``infos[agent]["intruder"]`` gives the copy sets).
    wts
        The drones' WTSs (default: built from the scenario); their transitions carry the segments.
    secure
        Replace joint moves that leave the secure product (see the module docstring).
    live
        With ``secure``: :meth:`mask` also removes the moves after which no accepting cycle of
        the Type-B secure product (:func:`secure_potential`) is reachable any more, moves that
        violate the task's safety part (the obstacle) or lead into a secure dead end.  Part of
        the shield: without ``secure`` it is off (the secure product would mask insecure moves).
    """

    def __init__(
        self,
        parallel_env: Any,
        wts: Sequence[Any] | None = None,
        *,
        secure: bool,
        live: bool = False,
    ):
        from secmarl.rl.secure_product import SecureProduct

        base = parallel_env.unwrapped
        if wts is None:
            from secmarl.abstraction import build_wts

            wts = build_wts(base.scenario)
        self.wts = tuple(wts)
        self.agents = tuple(base.possible_agents)
        self.region_names = tuple(base.region_names)
        self.secure = bool(secure)
        self.live = bool(live) and self.secure
        self.product = SecureProduct(base.partition, self.wts)
        M, p = len(self.agents), len(self.region_names)
        #: ``choices[i][r]``: drone ``i``'s targets from region ``r``, stay first
        self.choices = tuple(
            tuple(
                (r, *(int(t) for t in np.flatnonzero(self.product.moves[i, r]) if t != r))
                for r in range(p)
            )
            for i in range(M)
        )
        self.width = max(len(c) for per in self.choices for c in per)
        self.n_actions = self.width**M
        control = base.scenario.control
        self.segment_steps = int(control.steps)
        self.horizon = math.ceil(int(base.max_cycles) / self.segment_steps)
        dyn = base.dynamics
        self._K = np.stack([np.linalg.pinv(dyn.Bd[i]) @ dyn.Ad[i] for i in range(M)])
        self._u_min, self._u_max = np.asarray(base.u_min), np.asarray(base.u_max)
        self._nba = base.observation_layout["nba"]
        self.task_automaton = base.task.automaton
        self._potential: Any = None
        self._segments: list[Any] | None = None
        self._k = 0
        self.obs_size = M * (2 * p + 2) + (self._nba.stop - self._nba.start) + 1

    # ------------------------------------------------------------------ the abstract state
    def state(self, infos: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """``(regions, copies)`` of the drones: region indices and copy sets ``(M, p)``."""
        p = len(self.region_names)
        regions = np.array([int(infos[a]["region_index"]) for a in self.agents], dtype=np.int64)
        copies = np.zeros((len(self.agents), p), dtype=bool)
        for i, a in enumerate(self.agents):
            intruder = infos[a].get("intruder")
            if intruder is None:
                raise InputError(
                    "options need the intruder wrapper's copy sets (infos[agent]['intruder']); "
                    "build the environment with secmarl.rl.factory.make_parallel_env",
                    field="env",
                )
            copies[i, [self.region_names.index(q) for q in intruder["copy_states"]]] = True
        return regions, copies

    def observe(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any], decision: int
    ) -> np.ndarray:
        """The option-level observation (see the module docstring)."""
        regions, copies = self.state(infos)
        p = len(self.region_names)
        parts = []
        for i, a in enumerate(self.agents):
            onehot = np.zeros(p)
            if regions[i] >= 0:
                onehot[regions[i]] = 1.0
            intruder = infos[a]["intruder"]
            flags = [float(intruder["type_a_ok"]), float(intruder["type_b_ok"])]
            parts += [onehot, copies[i].astype(float), np.array(flags)]
        parts.append(np.asarray(observations[self.agents[0]], dtype=float)[self._nba])
        parts.append(np.array([min(1.0, decision / self.horizon)]))
        return np.concatenate(parts).astype(np.float32)

    # ------------------------------------------------------------------ decisions
    def targets(self, regions: np.ndarray, action: int) -> np.ndarray:
        """The target regions of joint ``action`` (a digit past a region's moves: stay)."""
        action = int(action)
        if not 0 <= action < self.n_actions:
            raise InputError(f"must be in [0, {self.n_actions}), got {action}", field="action")
        out = regions.copy()
        for i in range(len(self.agents)):
            digit = action // self.width ** (len(self.agents) - 1 - i) % self.width
            if regions[i] >= 0 and digit < len(self.choices[i][regions[i]]):
                out[i] = self.choices[i][regions[i]][digit]
        return out

    def action_of(self, regions: np.ndarray, target: Sequence[int]) -> int:
        """The joint action whose targets are ``target`` (inverse of :meth:`targets`)."""
        action = 0
        for i in range(len(self.agents)):
            digit = self.choices[i][regions[i]].index(int(target[i]))
            action = action * self.width + digit
        return action

    @property
    def potential(self) -> Any:
        """:func:`secure_potential` of this layer (built on first use)."""
        if self._potential is None:
            self._potential = secure_potential(self)
        return self._potential

    def live_after(self, regions: np.ndarray, target: np.ndarray, states: frozenset[int]) -> bool:
        """Whether an accepting cycle of the secure product is reachable after the move."""
        if not np.array_equal(target, regions):
            from secmarl.ltl.labels import global_letter

            labels = [self.wts[i].labels[int(t)] for i, t in enumerate(target)]
            letter = global_letter(labels, restrict=frozenset(self.task_automaton.aps))
            states = self.task_automaton.step(states, letter)
        return bool(np.isfinite(self.potential.abstract_distance(target, states)))

    def mask(
        self, regions: np.ndarray, copies: np.ndarray, states: frozenset[int] | None = None
    ) -> np.ndarray:
        """``mask[a]``: joint action ``a`` is a distinct move that the layer allows.

        Allowed: every move with ``secure`` off, else the moves that stay in the secure product
        and, with ``live`` (and the tracked automaton ``states`` given), after which an accepting
        cycle of the secure product is still reachable.  Never empty: if nothing else is
        allowed, staying is.
        """
        out = np.zeros(self.n_actions, dtype=bool)
        per = [range(len(self.choices[i][regions[i]])) for i in range(len(self.agents))]
        for digits in itertools.product(*per):
            action = 0
            for d in digits:
                action = action * self.width + d
            target = self.targets(regions, action)
            ok = not self.secure or self.product.safe(regions, copies, target)
            if ok and self.live and states is not None:
                ok = self.live_after(regions, target, states)
            out[action] = ok
        if not out.any():
            out[0] = True  # every digit 0: all drones stay
        return out

    def filter(
        self, regions: np.ndarray, copies: np.ndarray, target: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """``(target, changed)``: ``target`` with the fewest switching drones held if unsafe."""
        if self.product.safe(regions, copies, target):
            return target, False
        switching = [i for i in range(len(target)) if target[i] != regions[i]]
        for size in range(1, len(switching) + 1):
            for held in itertools.combinations(switching, size):
                trial = target.copy()
                trial[list(held)] = regions[list(held)]
                if self.product.safe(regions, copies, trial):
                    return trial, True
        return regions.copy(), True  # unreachable: holding all drones changes nothing

    # ------------------------------------------------------------------ execution
    def start(self, regions: np.ndarray, target: np.ndarray) -> None:
        """Begin flying every drone's segment ``regions[i] -> target[i]``."""
        pairs = zip(self.wts, regions, target, strict=True)
        self._segments = [w.segment(int(a), int(b)) for w, a, b in pairs]
        self._k = 0

    @property
    def finished(self) -> bool:
        """No option is being flown (none started, or the last one is complete)."""
        return self._segments is None or self._k >= self.segment_steps

    def reset(self) -> None:
        """Forget the option being flown."""
        self._segments, self._k = None, 0

    def inputs(self, x: np.ndarray) -> np.ndarray:
        """The inputs ``(M, m)`` of the current control period for states ``x``, then advance."""
        assert self._segments is not None
        k = self._k
        u = np.stack(
            [
                seg.u[k] - self._K[i] @ (np.asarray(x[i], dtype=float) - seg.x[k])
                for i, seg in enumerate(self._segments)
            ]
        )
        self._k += 1
        return np.clip(u, self._u_min, self._u_max)


def secure_potential(layer: OptionLayer) -> Any:
    """Distance to acceptance in the product of the Type-B secure gWTS with the task automaton.

    :class:`secmarl.envs.shaping.AbstractionPotential` restricted to the global states that
    satisfy Definition 6 (no drone in a secret region without another drone sharing its
    observation); the Type-A copy component is not part of it (the filter still enforces it).
    """
    from secmarl.envs.shaping import AbstractionPotential

    sizes = [len(layer.region_names)] * len(layer.agents)
    keep = np.array(
        [layer.product.type_b(np.array(g)) for g in itertools.product(*(range(n) for n in sizes))]
    )
    return AbstractionPotential.build(layer.wts, layer.task_automaton, keep=keep)


def find_shield(env: Any) -> Any:
    """The :class:`~secmarl.rl.shield.SecurityShield` in ``env``'s wrapper chain, or ``None``."""
    from secmarl.rl.shield import SecurityShield

    while env is not None:
        if isinstance(env, SecurityShield):
            return env
        env = getattr(env, "env", None)
    return None


class OptionEnv(gymnasium.Env):
    """Gymnasium environment of option-level decisions over the real continuous environment.

    Parameters
    ----------
    config
        The environment (:class:`secmarl.rl.factory.EnvConfig`); ``config.shield`` turns on the
        option-level security filter (and the low-level shield it wraps, which then never needs
        to act).
    end_when_violated
        End the episode (``terminated``) once the task is violated for good (the environment's
        automaton tracker has no state left, e.g. after entering the obstacle): nothing more can
        be earned, so training spends no further steps on it.  Evaluation always runs the full
        episode of the ordinary environment.

    Attributes
    ----------
    env_steps : int
        Control periods of the real environment run so far (all episodes): the budget the
        learner is charged.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        config: Any,
        *,
        end_when_violated: bool = True,
        shaping: str = "secure",
        live: bool = False,
    ) -> None:
        from secmarl.rl.factory import make_parallel_env, scenario_and_wts

        super().__init__()
        if shaping not in SHAPINGS:
            raise InputError(f"unknown {shaping!r}, expected one of {SHAPINGS}", field="shaping")
        self.config = config
        self.env = make_parallel_env(config)
        _, wts = scenario_and_wts(config.scenario)
        self.layer = OptionLayer(self.env, wts, secure=config.shield, live=live)
        base = self.env.unwrapped
        self.shaping = shaping
        self._psi = None
        if shaping == "secure" and getattr(base, "potential", None) is not None:
            self._psi = self.layer.potential
        self.action_space = gymnasium.spaces.Discrete(self.layer.n_actions)
        self.observation_space = gymnasium.spaces.Box(
            0.0, 1.0, shape=(self.layer.obs_size,), dtype=np.float32
        )
        self.end_when_violated = bool(end_when_violated)
        self.env_steps = 0
        self.interventions = 0
        self._obs: Mapping[str, Any] = {}
        self._infos: Mapping[str, Any] = {}
        self._decision = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        from secmarl.envs.checks import check_seed

        seed = check_seed(seed)  # an InputError naming seed, not gymnasium's bare Error
        super().reset(seed=seed)
        self._obs, self._infos = self.env.reset(seed=seed, options=options)
        self.layer.reset()
        self._decision = 0
        return self.layer.observe(self._obs, self._infos, 0), {}

    def action_masks(self) -> np.ndarray:
        """The secure joint moves now (for masked policy-gradient learners)."""
        states = frozenset(self._infos[self.layer.agents[0]].get("nba_state", ()))
        return self.layer.mask(*self.layer.state(self._infos), states)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        layer = self.layer
        regions, copies = layer.state(self._infos)
        target = layer.targets(regions, int(action))
        changed = False
        if layer.secure:
            target, changed = layer.filter(regions, copies, target)
        self.interventions += changed
        layer.start(regions, target)
        base = self.env.unwrapped
        phi0 = psi0 = 0.0
        if self._psi is not None:
            phi0 = float(self._infos[layer.agents[0]]["potential"])
            psi0 = self._psi.potential(regions, base.leaders)
        total, steps, terminated, truncated = 0.0, 0, False, False
        while not layer.finished and self.env.agents:
            x = np.stack([np.asarray(self._infos[a]["x"], dtype=float) for a in layer.agents])
            u = layer.inputs(x)
            actions = {a: u[i] for i, a in enumerate(layer.agents) if a in self.env.agents}
            self._obs, rewards, terms, truncs, self._infos = self.env.step(actions)
            total += float(sum(rewards.values()))
            steps += 1
            terminated = any(bool(v) for v in terms.values())
            truncated = any(bool(v) for v in truncs.values())
            if terminated or truncated:
                break
        if self._psi is not None:  # swap the environment's potential for the secure one
            now = layer.state(self._infos)[0]
            M = len(layer.agents)
            psi1 = self._psi.potential(now, base.leaders)
            phi1 = float(self._infos[layer.agents[0]]["potential"])
            total += M * ((phi1 - phi0) + (psi0 - psi1))
        violated = not self._infos[layer.agents[0]].get("nba_state", [0])
        if violated and self.end_when_violated:
            terminated = True
        self.env_steps += steps
        self._decision += 1
        obs = layer.observe(self._obs, self._infos, self._decision)
        info = {
            "env_steps": steps,
            "held": bool(changed),
            "regions": [self.layer.region_names[int(r)] for r in layer.state(self._infos)[0]],
            "laps": int(self._infos[layer.agents[0]].get("nba_laps", 0)),
            "task_violated": violated,
        }
        return obs, total, terminated, truncated and not terminated, info

    def close(self) -> None:
        self.env.close()


class OptionPolicy:
    """A trained option-level SB3 model acting in the ordinary parallel environment.

    At the start of every option (every ``control.steps`` control periods) the model picks the
    joint move from the option-level observation (a masked model with the mask of
    :meth:`OptionLayer.mask`); in between, the segment's inputs are applied.  The security part
    (the secure-product mask and filter) is on when the evaluation environment contains the
    security shield, so ``--unshielded`` evaluation scores the learnt choices alone.

    Parameters
    ----------
    model
        A loaded SB3 model trained on :class:`OptionEnv` (``MaskablePPO`` or ``PPO``).
    parallel_env
        The evaluation environment (:func:`secmarl.rl.factory.make_parallel_env`).
    name
        Label in tables.
    secure
        Secure-product mask and filter on/off (default: whether ``parallel_env`` is shielded).
    live
        Also mask moves into secure dead ends (:meth:`OptionLayer.live_after`), as in training.
    deterministic
        Act by the policy's mode (default).
    """

    def __init__(
        self,
        model: Any,
        parallel_env: Any,
        *,
        name: str = "options",
        secure: bool | None = None,
        live: bool = True,
        deterministic: bool = True,
    ) -> None:
        wts = getattr(parallel_env, "wts", None)  # the intruder wrapper's (or shield's) WTSs
        secure = find_shield(parallel_env) is not None if secure is None else bool(secure)
        self.layer = OptionLayer(parallel_env, wts, secure=secure, live=live)
        self.model = model
        self.name = name
        self.deterministic = deterministic
        self._masked = "action_masks" in inspect.signature(model.predict).parameters
        shape = getattr(model.observation_space, "shape", None)
        n = getattr(model.action_space, "n", None)
        if shape != (self.layer.obs_size,) or n != self.layer.n_actions:
            raise InputError(
                f"the model observes {shape} values and has {n} actions, but the options of "
                f"this environment give ({self.layer.obs_size},) and {self.layer.n_actions}: "
                "evaluate it in the environment it was trained in (see its train.json)",
                field="policy",
            )
        self.decisions = 0
        self.interventions = 0

    def reset(self, seed: int | None = None) -> None:
        self.layer.reset()
        self.decisions = 0

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        layer = self.layer
        if layer.finished:
            obs = layer.observe(observations, infos, self.decisions)
            regions, copies = layer.state(infos)
            kwargs = {}
            if self._masked:
                states = frozenset(infos[layer.agents[0]].get("nba_state", ()))
                kwargs["action_masks"] = layer.mask(regions, copies, states)
            action, _ = self.model.predict(obs, deterministic=self.deterministic, **kwargs)
            target = layer.targets(regions, int(np.asarray(action).reshape(-1)[0]))
            if layer.secure:
                target, changed = layer.filter(regions, copies, target)
                self.interventions += changed
            layer.start(regions, target)
            self.decisions += 1
        x = np.stack([np.asarray(infos[a]["x"], dtype=float) for a in layer.agents])
        u = layer.inputs(x)
        return {a: u[i] for i, a in enumerate(layer.agents) if a in observations}


def load_option_policy(path: str, parallel_env: Any, *, name: str | None = None) -> OptionPolicy:
    """:class:`OptionPolicy` of a model saved by :func:`secmarl.rl.options_train.train_options`.

    Raises
    ------
    InputError
        Missing file or not a model of the option-level learner.
    """
    from pathlib import Path

    from secmarl.rl._deps import require_maskable_ppo
    from secmarl.rl.records import read_train_record

    if not Path(path).is_file():
        raise InputError("no such model file", file=str(path), field="policy")
    record = read_train_record(path) or {}
    options = record.get("options") or {}
    algo = record.get("algo", "maskable_ppo")
    try:
        if algo == "maskable_ppo":
            model = require_maskable_ppo().load(str(path), device="cpu")
        else:
            from secmarl.rl.algos import load_model

            model = load_model(path, algo)
    except InputError:
        raise
    except Exception as err:  # SB3 raises many kinds for a wrong algorithm or a bad zip
        raise InputError(
            f"not a model of the option-level learner ({err})", file=str(path), field="policy"
        ) from err
    return OptionPolicy(
        model,
        parallel_env,
        name=name or Path(path).stem,
        live=bool(options.get("live", True)),
    )
