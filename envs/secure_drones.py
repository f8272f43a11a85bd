"""# Secure Drones

| property | value |
|---|---|
| import | `from secmarl.envs import secure_drones_v0` |
| registered id | `secmarl/secure_drones-v0` (`pettingzoo.make("parallel" or "aec", ...)`) |
| API | Parallel (`parallel_env`, `raw_env`) and AEC (`env`) |
| agents | the scenario's `[[agents]]` as PettingZoo ids (case study: `drone_1`, `drone_2`) |
| action space | `Box(u_min, u_max, (m,), float32)` or `Box(-1, 1)` with `normalize_actions=True` |
| observation space | `Box(float32)`, layout below |
| control period | `dt = control.horizon / control.steps` of the scenario |
| paper | Mitsos, Dimarogonas, Liu, Section 5 (case study), Eq. (1), Definition 7 |

Drones fly in the partitioned workspace of a *geometric* scenario (default: the paper's two-drone
case study) under the affine dynamics `x' = A x + B u + b`, integrated **exactly** under
zero-order hold (matrix exponential, :mod:`secmarl.envs.dynamics`), so the planner's QP
trajectories are reproduced to rounding error.  A pymunk layer (:mod:`secmarl.envs.physics`)
carries the workspace walls and, as options, solid obstacle regions and drone-drone contact; with
no contact a step lands exactly on the affine solution.

## Agent names

The scenario file's agent names are the user's choice; the environment's agent ids follow
PettingZoo's `<descriptor>_<number>` convention (so `pettingzoo.test.api_test` does not warn):
a scenario name of that form is kept, any other becomes `<descriptor>_<k>` with `k` the agent's
1-based position, the `k` of the task's `label_k` propositions (`drone1` -> `drone_1`; see
`pettingzoo_agent_names`).  `env.scenario_agent_names` maps ids to the scenario's names, which
the rollout logs (and so the verifier's verdicts) use; `agent_names="scenario"` keeps the
scenario's names as ids.  `reset(options=...)` accepts either name.

## Observations

`observation_space(agent)` is a `Box(float32)` of length `M n + p + L + S`, in this order:

| slice | content |
|---|---|
| `[0, n)` | the agent's own state `x_i` |
| `[n, M n)` | the other agents' states, in `possible_agents` order (the agent itself skipped) |
| next `p` | one-hot region of the agent (all zero outside the workspace) |
| next `L` | the region's labels, multi-hot over `env.label_names` (sorted label vocabulary) |
| next `S` | the tracked states of the task automaton over its `S` states (1 / 0.5 / 0, below) |

State bounds are the workspace's bounding box (the walls keep drones inside it); everything else is
in `[0, 1]`.  `env.observation_layout` gives the slices by name.

**Automaton state.** The task formula is translated to a Büchi automaton (`secmarl.ltl`).  The
environment tracks the *set* of automaton states reachable on the trace so far (the automaton is
nondeterministic), reading the letter of the global state (`secmarl.ltl.labels.global_letter`) from
the first sample on, as the planner's product does (docs/architecture.md, "Product convention").
The trace is the one of Definition 7: the automaton reads a new letter only when some agent
switches region, so staying in a region is stuttering, not a step.  Together with the positions
this makes the task Markov.  An empty set means the task is violated for good.  The slice is 1
for a tracked state reached by a run with the most accepting visits so far (the runs whose next
accepting visit pays the bonus, see Rewards; before the first acceptance every tracked state),
0.5 for the other tracked states, 0 for the rest.

## Actions

The input `u_i`, held over one period.  Every live agent needs an action (a missing one is an
`InputError`, as PettingZoo's parallel API expects), of `m` finite real numbers: strings,
complex numbers, booleans, NaN/inf and integers beyond the float range are an `InputError` (not
cast), in the AEC form too.  Out-of-box actions are clipped.  With
`normalize_actions=True` an action `a in [-1, 1]^m` maps affinely onto `[u_min, u_max]`.

## Rewards

Per step and agent (:mod:`secmarl.envs.rewards`; docs/env.md, "Rewards"), shared by all agents
except the obstacle term: a progress term, plus `acceptance_bonus` when one automaton run has
just visited `F` once more than any run before (laps are counted per run,
`TaskTracker.step_laps`, so a set of runs taking turns cannot farm it), less `obstacle_penalty`
for the agent that just entered a region labelled `obs`.  The progress term:

* `reward="progress"` (default): `d_prev - d_new`, `d` the least automaton distance from a
  tracked state to an accepting state on a cycle; `"acceptance"`: none;
* `"abstraction"`: `phi_prev - phi_new`, `phi = d + c` in the product of the gWTS with the
  automaton (:mod:`secmarl.envs.shaping`: `d` region switches to an accepting product state on
  a cycle, `c` in `[0, 1]` the way left to the next regions' centroids); dense and
  potential-based (Ng et al. 1999); products over 2e6 states fall back to `"progress"`;
* `"secure-abstraction"`: the same in the product restricted to the Type-B secure global states
  (`phi = d_max + 2` in an insecure one), less `(d_max + 2) * laps`, so that a lap and the switch
  after it pay (the plain potential jumps from 0 back to the way to the next lap there).

The WTSs can be passed as `wts` (default: built from the scenario).

## Invalid moves

At every step where some drone switches region (a step of the discrete path of Definition 7),
each drone's move ``previous region -> new region`` (a self-loop for a drone that stays) is
checked against its WTS (``secmarl.abstraction.build_wts``, or the ``wts`` argument): it is
*invalid* if it is not a transition of the WTS or the two regions share no facet
(``partition.adjacency``; e.g. a cut through a point where two regions only touch).  These are
the verifier's two checks (``secmarl.verify``), so a log is a run of the abstraction iff no step
flags a drone (leaving the workspace aside, which terminates the episode).  Each invalid move
costs that drone ``invalid_move_penalty`` (default 0: off) and, with
``terminate_on_invalid_move=True``, ends the episode (all agents).  Without ``wts`` the WTSs are
built (one QP per candidate transition) at the first region switch.

## Episode end

`terminations` when any drone leaves the workspace, touches a solid obstacle or (with
`terminate_on_invalid_move`) makes an invalid move (all agents end together: the task is
global); `truncations` at `max_cycles` steps.  `infos[agent]` holds:

| key | value |
|---|---|
| `region`, `region_index` | the agent's region name (`None` outside) and index (`-1` outside) |
| `labels` | sorted list of the region's labels |
| `nba_state` | sorted list of the tracked automaton states (the set representation) |
| `nba_accepting`, `nba_distance` | whether a tracked state is accepting; `d` above |
| `nba_laps` | most accepting visits of one automaton run so far (bonuses paid) |
| `contacts`, `contacts_step` | contacts of this drone so far in the episode, and in this step |
| `x`, `u`, `t` | state (list of floats), applied input (list, after clipping), time |
| `path_step` | number of discrete steps (global region switches) so far |
| `potential` | `phi` (only with `reward="abstraction"` or `"secure-abstraction"`) |
| `invalid_move` | this step's move of the agent is no move of its WTS (above) |
| `invalid_moves` | invalid moves of this agent so far in the episode |
| `termination_reason` | last step: `left_workspace`, `obstacle`, `invalid_move`, `max_cycles` |
| `termination_agents` | last step only: the agents that caused the end (`[]` for `max_cycles`) |
| `terminated_by_self` | last step only: this agent is in `termination_agents` |

`termination_reason` is the first that applies, in the order above (`obstacle`: touched a solid
obstacle; `max_cycles` is the truncation).

## Arguments

`scenario` (path, packaged name or `Scenario`), `normalize_actions`, `max_cycles`,
`process_noise` and `input_disturbance` (Gaussian standard deviations, see
:mod:`secmarl.envs.dynamics`), `solid_obstacles`, `drone_contact`, `drone_radius`, `render_mode`
(`"human"`, `"rgb_array"`), `reward`, `obstacle_penalty`, `acceptance_bonus`,
`render_copies` (copy trajectories to draw, shape `(T, M, n)`, e.g. the reference plan's),
`wts` (the agents' WTSs, for `reward="abstraction"` and the move check),
`invalid_move_penalty` (>= 0, default 0), `terminate_on_invalid_move` (default False),
`agent_names` (`"pettingzoo"`, default, or `"scenario"`, see Agent names),
`random_start` (default False: a drone starts at the centroid of its initial region; True: at a
uniform point of the region scaled by 0.8 about its centroid, drawn from `np_random`),
`sensor_noise` (default 0: Gaussian standard deviation added, per agent and entry, to the state
slices `[0, M n)` of the observations and clipped to the box; the region, label and automaton
slices, `state()` and `infos` stay exact).
`reset(seed=..., options={"initial": {agent: region}, "x": {agent: state}})` chooses where drones
start (default: the centroid of an initial region drawn from `np_random`).  `seed` is `None` or
an integer >= 0 (a bool, a float or a string is an `InputError`); `options` is `None` or a dict
(other keys are ignored, as PettingZoo's API tests expect) whose two keys each map agents (id
or scenario name, each at most once, not in both) to a region name or to `n` finite real
numbers inside the workspace; anything else is an `InputError` naming the option.
`intruder="agent"` adds the intruder as a PettingZoo agent `intruder_0` (`"builtin"`: played by
the optimal possibilistic observer), see :mod:`secmarl.envs.security_game` and
docs/security-game.md.

## Version History

* v0: initial release.

Examples
--------
>>> from secmarl.envs import secure_drones_v0
>>> env = secure_drones_v0.parallel_env()
>>> obs, infos = env.reset(seed=0)
>>> env.possible_agents
['drone_1', 'drone_2']
>>> infos["drone_1"]["region"]
'q4'
>>> actions = {a: env.action_space(a).sample() for a in env.agents}
>>> obs, rewards, terms, truncs, infos = env.step(actions)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from secmarl.envs._moves import _Locator, allowed_moves, checked_wts
from secmarl.envs.actions import InputBox, read_actions
from secmarl.envs.agent_names import agent_ids, pettingzoo_agent_names
from secmarl.envs.checks import check_seed, real_vector
from secmarl.envs.infos import agent_infos, end_of_episode, termination_reasons
from secmarl.envs.observations import ObservationModel
from secmarl.envs.rewards import REWARDS as REWARDS  # importable from here as before the split
from secmarl.envs.rewards import (
    abstraction_potential,
    check_penalty,
    check_reward,
    env_potential,
    step_rewards,
)
from secmarl.envs.task import TaskTracker
from secmarl.envs.world import OBSTACLE_LABEL, DroneWorld, scenario_from_state, scenario_state
from secmarl.envs.world import load_geometric_scenario as _load
from secmarl.errors import InputError
from secmarl.geometry import FACET_TOL  # noqa: F401 (importable from here before the split)
from secmarl.ltl.labels import global_letter

# pettingzoo_agent_names (agent_names.py), OBSTACLE_LABEL and _load (world.py), TaskTracker
# (task.py) and _Locator (_moves.py) are defined with the environment's parts, importable here.
__all__ = [
    "raw_env",
    "env",
    "parallel_env",
    "TaskTracker",
    "OBSTACLE_LABEL",
    "pettingzoo_agent_names",
]

DEFAULT_MAX_CYCLES = 480


class raw_env(ParallelEnv):  # noqa: N801 (PettingZoo naming convention)
    """The bare parallel environment; see the module docstring for the documentation."""

    metadata = {
        "name": "secure_drones_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Any = "two_drones",
        *,
        normalize_actions: bool = False,
        max_cycles: int = DEFAULT_MAX_CYCLES,
        process_noise: float = 0.0,
        input_disturbance: float = 0.0,
        solid_obstacles: bool = False,
        drone_contact: bool = False,
        drone_radius: float = 0.15,
        render_mode: str | None = None,
        reward: str | Callable[..., Mapping[str, float]] = "progress",
        obstacle_penalty: float = 1.0,
        acceptance_bonus: float = 1.0,
        render_copies: np.ndarray | None = None,
        wts: Any = None,
        invalid_move_penalty: float = 0.0,
        terminate_on_invalid_move: bool = False,
        agent_names: str = "pettingzoo",
        random_start: bool = False,
        sensor_noise: float = 0.0,
    ) -> None:
        super().__init__()
        from secmarl.geometry import partition_of
        from secmarl.ltl import translate

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(
                f"unknown render_mode {render_mode!r}; use one of {self.metadata['render_modes']}",
                field="render_mode",
            )
        check_reward(reward)
        if int(max_cycles) < 1:
            raise InputError(f"max_cycles must be >= 1, got {max_cycles!r}", field="max_cycles")
        self.scenario = sc = _load(scenario)
        self.partition = partition_of(sc)
        self._locate = _Locator(self.partition)
        self.possible_agents = names = agent_ids([a.name for a in sc.agents], agent_names)
        self.scenario_agent_names = {
            env_id: a.name for env_id, a in zip(names, sc.agents, strict=True)
        }
        self.agents: list[str] = []
        self.n_agents = len(sc.agents)
        self.world = world = DroneWorld.from_scenario(
            sc, self.partition, process_noise=process_noise, input_disturbance=input_disturbance
        )
        self.dt, self.dynamics, self.noise = world.dt, world.dynamics, world.noise
        self.n, self.m = world.n, world.m
        self.normalize_actions = bool(normalize_actions)
        self.max_cycles = int(max_cycles)
        self.render_mode = render_mode
        self.reward_kind = reward
        self.obstacle_penalty = float(obstacle_penalty)
        self.acceptance_bonus = float(acceptance_bonus)
        self.invalid_move_penalty = check_penalty(invalid_move_penalty, "invalid_move_penalty")
        self.terminate_on_invalid_move = bool(terminate_on_invalid_move)
        self.random_start = bool(random_start)
        self.sensor_noise = check_penalty(sensor_noise, "sensor_noise")
        self.render_copies = None if render_copies is None else np.asarray(render_copies)

        self._inputs = box = InputBox(world.u_min, world.u_max, self.normalize_actions)
        self.u_min, self.u_max, self._u_mid, self._u_half = box.u_min, box.u_max, box.mid, box.half
        self.region_names, self.region_labels = world.region_names, world.region_labels
        self.p = len(self.region_names)
        self.label_names, self._is_obstacle = world.label_names, world.is_obstacle
        self.centroids, self.x_low, self.x_high = world.centroids, world.x_low, world.x_high

        self.task = TaskTracker(translate(sc.task.ltl))
        # the WTSs are built on the first region switch if not given (move check)
        self.wts = wts = checked_wts(wts, self.n_agents, self.p)
        self._allowed: np.ndarray | None = None  # (M, p, p) moves of Definition 7, lazily
        self.potential = None
        if self.reward_kind in ("abstraction", "secure-abstraction"):
            # stacklevel 3: the warning of a fallback names the caller of raw_env
            self.potential, self.wts = abstraction_potential(
                sc,
                self.partition,
                self.task,
                self.centroids,
                wts,
                secure=self.reward_kind == "secure-abstraction",
            )
            if self.potential is None:
                self.reward_kind = "progress"
        self._phi = 0.0
        self._letters: dict[tuple[int, ...], frozenset[str]] = {}

        self.solid_obstacles = bool(solid_obstacles)
        self.drone_contact = bool(drone_contact)
        self.physics = world.physics_layer(
            drone_radius,
            solid_obstacles=solid_obstacles,
            drone_contact=drone_contact,
            render_mode=render_mode,
        )

        self._observer = ObservationModel(
            self.possible_agents, self.x_low, self.x_high, world.label_matrix, self.task
        )
        self._observation_spaces = self._observer.spaces
        self.observation_layout = self._observer.layout
        self.state_space = self._observer.state_space
        self._action_spaces = box.spaces(self.possible_agents)
        M = self.n_agents
        self.x = np.tile(self.centroids[0], (M, 1))
        self.regions = np.zeros(M, dtype=np.int64)
        self.nba: frozenset[int] = frozenset()
        self.nba_laps: dict[int, int] = {}
        self.leaders: frozenset[int] = frozenset()
        self.laps = 0
        self.t = 0.0
        self.cycles = 0
        self.path_step = 0
        self.contacts = np.zeros(M, dtype=np.int64)
        self._no_invalid = np.zeros(M, dtype=bool)
        self._no_invalid.flags.writeable = False  # shared by every step without a switch
        self.invalid_step = self._no_invalid
        self.invalid_moves = np.zeros(M, dtype=np.int64)
        self.last_u = np.zeros((M, self.m))
        self.trail: list[np.ndarray] = []
        self._renderer = None
        self.intruder_view: dict[str, dict[str, Any]] | None = None  # set by the intruder wrapper

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The observation space of ``agent`` (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The action space of ``agent`` (the same object on every call)."""
        return self._action_spaces[agent]

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode; see the module docstring for ``seed`` and ``options``."""
        seed = check_seed(seed)
        if seed is not None or not hasattr(self, "np_random"):
            self.np_random, _ = gymnasium.utils.seeding.np_random(seed)
        # checked before anything changes: a refused reset leaves the episode as it was
        x = self.world.initial_states(
            self.scenario.agents,
            self.possible_agents,
            options,
            self.np_random,
            random_start=self.random_start,
        )
        self.agents = list(self.possible_agents)
        self.x = x
        self.regions = self._locate(self.x)
        self.t = 0.0
        self.cycles = 0
        self.path_step = 0
        self.contacts[:] = 0
        self.invalid_step = self._no_invalid
        self.invalid_moves = np.zeros(self.n_agents, dtype=np.int64)
        self.last_u = np.zeros((self.n_agents, self.m))
        self.nba_laps = self.task.step_laps(None, self._letter(self.regions))
        self.nba = frozenset(self.nba_laps)
        self.laps = max(self.nba_laps.values(), default=0)
        self.leaders = self.task.leaders(self.nba_laps)
        if self.potential is not None:
            self._phi = env_potential(self)
        self.trail = [self.x.copy()]
        contacts_step = np.zeros(self.n_agents, dtype=np.int64)
        return self._observations(), agent_infos(self, contacts_step, with_u=False)

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Apply one input per agent for one control period."""
        if not self.agents:
            return {}, {}, {}, {}, {}
        u = self._inputs.inputs(read_actions(actions, self.agents, self.possible_agents, self.m))
        rng = self.np_random
        target = self.dynamics.step(self.x, self.noise.disturb_input(u, rng))
        target = self.noise.perturb_state(target, rng)
        moved = self.physics.move(self.x, target, self.dt)
        self.x = moved.x
        self.last_u = u
        self.contacts += moved.contacts
        self.cycles += 1
        self.t = self.cycles * self.dt
        previous = self.regions
        self.regions = self._locate(self.x, previous)
        outside = self.regions < 0

        d_prev = self.task.best_distance(self.nba)
        accepted = False
        self.invalid_step = self._no_invalid
        if not outside.any() and not np.array_equal(self.regions, previous):
            agents = np.arange(self.n_agents)
            self.invalid_step = ~self._moves()[agents, previous, self.regions]
            self.invalid_moves += self.invalid_step
            self.nba_laps = self.task.step_laps(self.nba_laps, self._letter(self.regions))
            self.nba = frozenset(self.nba_laps)
            self.path_step += 1
            laps = max(self.nba_laps.values(), default=0)
            accepted = laps > self.laps  # one run visited F once more than any run before
            self.laps = max(self.laps, laps)
            self.leaders = self.task.leaders(self.nba_laps)
        d_new = self.task.best_distance(self.nba)
        entered_obs = (~outside) & self._is_obstacle[np.maximum(self.regions, 0)]
        entered_obs &= self.regions != previous
        rewards, self._phi = step_rewards(self, accepted, d_prev - d_new, entered_obs)
        reasons = termination_reasons(
            outside,
            moved.hit_obstacle,
            self.invalid_step if self.terminate_on_invalid_move else (),
        )
        end = bool(reasons)
        trunc = self.cycles >= self.max_cycles
        terminations = dict.fromkeys(self.possible_agents, end)
        truncations = dict.fromkeys(self.possible_agents, trunc and not end)
        self.trail.append(self.x.copy())
        observations = self._observations()
        infos = agent_infos(self, moved.contacts, with_u=True)
        if end or trunc:
            end_of_episode(infos, self.possible_agents, reasons)
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ helpers
    def _moves(self) -> np.ndarray:
        """``allowed[i, a, b]``: agent ``i`` may go ``a -> b`` in one step of Definition 7.

        True iff ``a -> b`` is a transition of agent ``i``'s WTS and the regions are equal or
        share a facet (``partition.adjacency``), the two checks of the verifier
        (``secmarl.verify``).  The WTSs are built on first use unless given as ``wts``.
        """
        if self._allowed is None:
            if self.wts is None:
                from secmarl.abstraction import build_wts

                self.wts = tuple(build_wts(self.scenario))
            self._allowed = allowed_moves(self.partition, self.wts)
        return self._allowed

    def _letter(self, regions: np.ndarray) -> frozenset[str]:
        key = tuple(int(r) for r in regions)
        letter = self._letters.get(key)
        if letter is None:
            labels = [self.region_labels[r] if r >= 0 else frozenset() for r in key]
            letter = global_letter(labels, restrict=self.task.aps)
            self._letters[key] = letter
        return letter

    def _observations(self) -> dict[str, np.ndarray]:
        obs = self._observer.observe(self.x, self.regions, self.nba, self.leaders)
        if self.sensor_noise > 0:  # the states' slices, each agent its own draw, in the box
            k = self.n_agents * self.n
            noise = self.np_random.normal(0.0, self.sensor_noise, (self.n_agents, k))
            for i, agent in enumerate(self.possible_agents):
                space = self._observation_spaces[agent]
                v = obs[agent]
                v[:k] += noise[i]
                np.clip(v[:k], space.low[:k], space.high[:k], out=v[:k])
        return obs

    def state(self) -> np.ndarray:
        """Global state: all positions (agent order) and the automaton vector, float32."""
        return self._observer.state(self.x, self.nba, self.leaders)

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """Draw the workspace (``rgb_array``: an ``(H, W, 3)`` uint8 image; ``human``: a window)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; nothing drawn")
            return None
        if self._renderer is None:
            from secmarl.envs.render import Renderer

            self._renderer = Renderer(self, human=self.render_mode == "human")
        return self._renderer.draw(self)

    def close(self) -> None:
        """Release the renderer's figure."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["scenario"] = scenario_state(self.scenario)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state["scenario"] = scenario_from_state(state["scenario"])
        self.__dict__.update(state)


_GAME_OPTIONS = (
    "intruder_name",
    "guess",
    "detection_reward",
    "false_alarm_cost",
    "intruder_security_penalty",
    "observation_noise",
    "knows_task",
    "policy",
    "bayes_switches",
)


def parallel_env(scenario: Any = "two_drones", *, intruder: str | None = None, **kwargs: Any):
    """The parallel environment (actions are clipped to the box inside ``raw_env``).

    ``intruder="agent"`` adds the intruder agent ``intruder_0`` and ``intruder="builtin"`` plays
    it with the optimal possibilistic observer, ``intruder="bayes"`` with the policy-aware
    Bayes intruder (:mod:`secmarl.envs.security_game`; its options ``intruder_name``,
    ``guess``, ``detection_reward``, ``false_alarm_cost``, ``intruder_security_penalty`` (the
    drones' ``security_penalty`` in the game), ``observation_noise``, ``knows_task``,
    ``policy`` and ``bayes_switches`` are passed through).
    """
    game = {k: kwargs.pop(k) for k in _GAME_OPTIONS if k in kwargs}
    base = raw_env(scenario, **kwargs)
    if intruder is None:
        if game:
            raise InputError(
                f"{sorted(game)} need intruder='agent', 'builtin' or 'bayes'", field="intruder"
            )
        return base
    from secmarl.envs.security_game import SecurityGameWrapper

    if "intruder_security_penalty" in game:
        game["security_penalty"] = game.pop("intruder_security_penalty")
    return SecurityGameWrapper(base, intruder=intruder, wts=kwargs.get("wts"), **game)


def env(scenario: Any = "two_drones", **kwargs: Any):
    """The AEC form: ``parallel_to_aec`` with PettingZoo's out-of-bounds clipping wrapper.

    With ``intruder="agent"`` the intruder's discrete guesses are checked by the game wrapper
    (PettingZoo's clipping wrapper only handles ``Box`` actions, so it is not applied).
    """
    par = parallel_env(scenario, **kwargs)
    aec = parallel_to_aec(par)
    if par is par.unwrapped:
        aec = _CheckedClipWrapper(aec)
    return aec


class _CheckedClipWrapper(wrappers.ClipOutOfBoundsWrapper):
    """PettingZoo's clipping wrapper, with a bad action refused by an ``InputError`` naming the
    agent (PettingZoo's own checks are bare ``assert`` statements): an action of a live agent
    must be ``m`` finite real numbers, a finished agent's must be ``None``."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        done = self.terminations.get(agent, False) or self.truncations.get(agent, False)
        if done:
            if action is not None:
                raise InputError(
                    f"{agent} has finished its episode: its action must be None, got "
                    f"{type(action).__name__}",
                    field="action",
                )
        elif action is None:
            raise InputError(f"no action for the live agent {agent}", field="action")
        else:
            space = self.action_space(agent)
            checked = real_vector(action, space.shape[0], field="action", what=f"action of {agent}")
            given = np.asarray(action)
            if given.dtype.kind == "f":  # as given: the clipping wrapper sees its dtype
                action = given.reshape(space.shape)
            else:  # integers (no false out-of-bounds warning) and checked Python numbers
                with np.errstate(over="ignore"):  # beyond float32: inf, clipped below
                    action = checked.astype(space.dtype).reshape(space.shape)
        super().step(action)
