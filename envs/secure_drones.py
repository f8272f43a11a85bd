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
| paper | Mitsos, Dimarogonas, Liu, Section 5 (case study), Eq. (1), Definition 4 |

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
nondeterministic), reading the letter of the global state (`secmarl.labels.global_letter`) from
the first sample on, as the planner's product does (docs/architecture.md, "Product convention").
The trace is the one of Definition 4: the automaton reads a new letter only when some agent
switches region, so staying in a region is stuttering, not a step.  Together with the positions
this makes the task Markov.  An empty set means the task is violated for good.  The slice is 1
for a tracked state reached by a run with the most accepting visits so far (the runs whose next
accepting visit pays the bonus, see Rewards; before the first acceptance every tracked state),
0.5 for the other tracked states, 0 for the rest.

## Actions

The input `u_i`, held over one period.  Every live agent needs an action (a missing one is an
`InputError`, as PettingZoo's parallel API expects).  Out-of-box actions are clipped.  With
`normalize_actions=True` an action `a in [-1, 1]^m` maps affinely onto `[u_min, u_max]`.

## Rewards

`reward="progress"` (default), per step and agent, shared by all agents except the obstacle term:

    (d_prev - d_new) + acceptance_bonus * [one automaton run just completed one more lap]
    - obstacle_penalty * [this agent just entered a region labelled `obs`]

where `d` is the least distance (in automaton edges) from a tracked state to an accepting state
that lies on a cycle (`S` when no such state is reachable or the set is empty).  Laps are
counted per automaton run (`TaskTracker.step_laps`): the bonus is paid when the largest number
of accepting visits of a single run grows beyond its previous maximum, so the bonus of an
episode is the number of times one run has visited `F`.  (Paying whenever the tracked *set*
meets `F` can be farmed: one run waits in a state one letter before `F` while another accepts,
so re-entering that letter pays again without the task's other steps.)
`reward="acceptance"` keeps only the last two terms.

`reward="abstraction"` replaces the automaton distance by a potential in the product of the
agents' abstraction (the gWTS of `secmarl.abstraction.build_wts`) with the automaton
(:mod:`secmarl.envs.shaping`):

    (phi_prev - phi_new) + acceptance_bonus * [...] - obstacle_penalty * [...]

with `phi = d + c`: `d` the fewest global region switches from the current (regions, automaton
set) to an accepting product state on a cycle, `c` in `[0, 1]` the fraction of the way the moving
drones still have to go to the centroids of the next regions on a shortest product path
(relative to the farthest point of their current region).  It is
dense (every move towards the next region pays) and potential-based (Ng et al. 1999), so it sums
to `phi_0 - phi_T` over an episode.  Products with more than 2e6 states fall back to
`"progress"` with a warning.  The WTSs can be passed as `wts` (default: built from the scenario).

## Invalid moves

At every step where some drone switches region (a step of the discrete path of Definition 4),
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
| `potential` | `phi` (only with `reward="abstraction"`) |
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
`agent_names` (`"pettingzoo"`, default, or `"scenario"`, see Agent names).
`reset(seed=..., options={"initial": {agent: region}, "x": {agent: state}})` chooses where drones
start (default: the centroid of an initial region drawn from `np_random`).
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

import dataclasses
import os
import re
import warnings
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from secmarl.envs._moves import _Locator, allowed_moves
from secmarl.envs.dynamics import AffineZOH, NoiseModel
from secmarl.envs.physics import PhysicsLayer
from secmarl.envs.task import TaskTracker
from secmarl.errors import InputError
from secmarl.labels import global_letter
from secmarl.partition import FACET_TOL  # noqa: F401 (importable from here before the split)

# TaskTracker (envs/task.py) and _Locator (envs/_moves.py) stay importable from this module.
__all__ = [
    "raw_env",
    "env",
    "parallel_env",
    "TaskTracker",
    "OBSTACLE_LABEL",
    "pettingzoo_agent_names",
]

OBSTACLE_LABEL = "obs"
DEFAULT_MAX_CYCLES = 480
REWARDS = ("progress", "acceptance", "abstraction")


_PZ_NAME = re.compile(r"[a-z]+_[0-9]+")


def pettingzoo_agent_names(names: Sequence[str]) -> tuple[str, ...]:
    """Environment agent ids for the scenario's agent ``names``, in PettingZoo's convention.

    A name already of the form ``<descriptor>_<number>`` (``drone_1``) is kept; any other
    becomes ``<descriptor>_<k>`` with ``k`` its 1-based position (the ``k`` of the task's
    ``label_k`` propositions) and the descriptor its lower-case letters without the trailing
    digits (``drone1`` -> ``drone_1``, ``Scout-A`` -> ``scouta_1``; ``agent`` if none).  If that
    gives duplicates, every agent is ``agent_<k>``.

    >>> pettingzoo_agent_names(["drone1", "drone2"])
    ('drone_1', 'drone_2')
    >>> pettingzoo_agent_names(["drone_1", "relay"])
    ('drone_1', 'relay_2')
    """
    out = []
    for k, name in enumerate(names, start=1):
        if _PZ_NAME.fullmatch(name):
            out.append(name)
            continue
        descriptor = re.sub(r"[^a-z]", "", name.lower().rstrip("0123456789")) or "agent"
        out.append(f"{descriptor}_{k}")
    if len(set(out)) != len(out):
        out = [f"agent_{k}" for k in range(1, len(names) + 1)]
    return tuple(out)


def _load(scenario: Any) -> Any:
    from secmarl.scenario import load_scenario

    if isinstance(scenario, str | os.PathLike):
        scenario = load_scenario(scenario)
    if getattr(scenario, "kind", None) != "geometric":
        raise InputError(
            "the drone environment needs a geometric scenario (workspace, regions with geometry, "
            f"agent dynamics); {getattr(scenario, 'name', scenario)!r} is "
            f"{getattr(scenario, 'kind', 'not a scenario')}",
            file=getattr(scenario, "path", None),
            field="kind",
        )
    return scenario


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
    ) -> None:
        super().__init__()
        from secmarl.ltl import translate
        from secmarl.partition import partition_of

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(
                f"unknown render_mode {render_mode!r}; use one of {self.metadata['render_modes']}",
                field="render_mode",
            )
        if not (isinstance(reward, str) and reward in REWARDS) and not callable(reward):
            raise InputError(f"unknown reward {reward!r}; use one of {REWARDS}", field="reward")
        if int(max_cycles) < 1:
            raise InputError(f"max_cycles must be >= 1, got {max_cycles!r}", field="max_cycles")
        self.scenario = sc = _load(scenario)
        self.partition = partition_of(sc)
        self._locate = _Locator(self.partition)
        if agent_names not in ("pettingzoo", "scenario"):
            raise InputError(
                f"must be 'pettingzoo' or 'scenario', got {agent_names!r}", field="agent_names"
            )
        names = [a.name for a in sc.agents]
        if agent_names == "pettingzoo":
            names = list(pettingzoo_agent_names(names))
        self.possible_agents = names
        self.scenario_agent_names = {
            env_id: a.name for env_id, a in zip(names, sc.agents, strict=True)
        }
        self.agents: list[str] = []
        self.n_agents = len(sc.agents)
        self.dt = float(sc.control.horizon) / int(sc.control.steps)
        self.dynamics = AffineZOH.from_agents(sc.agents, self.dt)
        self.noise = NoiseModel(float(process_noise), float(input_disturbance))
        self.normalize_actions = bool(normalize_actions)
        self.max_cycles = int(max_cycles)
        self.render_mode = render_mode
        self.reward_kind = reward
        self.obstacle_penalty = float(obstacle_penalty)
        self.acceptance_bonus = float(acceptance_bonus)
        penalty = float(invalid_move_penalty)
        if not np.isfinite(penalty) or penalty < 0:
            raise InputError(
                f"must be a finite number >= 0, got {invalid_move_penalty!r}",
                field="invalid_move_penalty",
            )
        self.invalid_move_penalty = penalty
        self.terminate_on_invalid_move = bool(terminate_on_invalid_move)
        self.render_copies = None if render_copies is None else np.asarray(render_copies)

        self.n = int(self.dynamics.Ad.shape[1])
        self.m = int(self.dynamics.Bd.shape[2])
        self.u_min = np.stack([np.asarray(a.u_min, dtype=float) for a in sc.agents])
        self.u_max = np.stack([np.asarray(a.u_max, dtype=float) for a in sc.agents])
        self._u_mid = 0.5 * (self.u_max + self.u_min)
        self._u_half = 0.5 * (self.u_max - self.u_min)
        self.region_names = tuple(r.name for r in sc.regions)
        self.p = len(self.region_names)
        self.label_names = tuple(sorted({lab for r in sc.regions for lab in r.labels}))
        self.region_labels = tuple(frozenset(r.labels) for r in sc.regions)
        self._label_matrix = np.array(
            [[lab in r.labels for lab in self.label_names] for r in sc.regions], dtype=np.float32
        ).reshape(self.p, len(self.label_names))
        self._is_obstacle = np.array([OBSTACLE_LABEL in r.labels for r in sc.regions])
        self.centroids = np.stack(
            [np.asarray(poly.centroid, dtype=float) for poly in self.partition.regions]
        )

        self.task = TaskTracker(translate(sc.task.ltl))
        if wts is not None:
            wts = tuple(wts)
            if len(wts) != self.n_agents or any(int(w.n_states) != self.p for w in wts):
                raise InputError(
                    f"wts must be {self.n_agents} WTSs over the scenario's {self.p} regions",
                    field="wts",
                )
        self.wts = wts  # built on the first region switch if not given (move check)
        self._allowed: np.ndarray | None = None  # (M, p, p) moves of Definition 4, lazily
        self.potential = None
        if self.reward_kind == "abstraction":
            self.potential = self._build_potential(wts)
            if self.potential is None:
                self.reward_kind = "progress"
        self._phi = 0.0
        self._letters: dict[tuple[int, ...], frozenset[str]] = {}

        verts = np.asarray(self.partition.workspace.vertices, dtype=float)
        self.x_low = verts.min(axis=0)
        self.x_high = verts.max(axis=0)
        obstacles = [
            np.asarray(self.partition.regions[i].vertices, dtype=float)
            for i in np.flatnonzero(self._is_obstacle)
        ]
        if self.n != 2 and (solid_obstacles or drone_contact):
            raise InputError(
                f"solid obstacles and drone contact need a 2-D workspace, not n = {self.n}",
                field="solid_obstacles" if solid_obstacles else "drone_contact",
            )
        if self.n != 2 and render_mode is not None:
            raise InputError(
                f"rendering draws 2-D workspaces, not n = {self.n}", field="render_mode"
            )
        self.solid_obstacles = bool(solid_obstacles)
        self.drone_contact = bool(drone_contact)
        self.physics = PhysicsLayer(
            verts if self.n == 2 else None,
            self.n_agents,
            float(drone_radius),
            obstacles,
            solid_obstacles=self.solid_obstacles,
            drone_contact=self.drone_contact,
        )

        self._build_spaces()
        M, n = self.n_agents, self.n
        self._perm = np.array([[i] + [j for j in range(M) if j != i] for i in range(M)])
        self._eye_p = np.eye(self.p, dtype=np.float32)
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
        del n

    # ------------------------------------------------------------------ spaces
    def _build_spaces(self) -> None:
        M, n, p, L, S = self.n_agents, self.n, self.p, len(self.label_names), self.task.n_states
        margin = 1e-6 * max(1.0, float(np.max(self.x_high - self.x_low)))
        lo_x = np.tile(self.x_low - margin, M)
        hi_x = np.tile(self.x_high + margin, M)
        low = np.concatenate([lo_x, np.zeros(p + L + S)]).astype(np.float32)
        high = np.concatenate([hi_x, np.ones(p + L + S)]).astype(np.float32)
        self._obs_low, self._obs_high = low, high
        self._observation_spaces = {
            a: gymnasium.spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents
        }
        if self.normalize_actions:
            self._action_spaces = {
                a: gymnasium.spaces.Box(-1.0, 1.0, shape=(self.m,), dtype=np.float32)
                for a in self.possible_agents
            }
        else:
            self._action_spaces = {
                a: gymnasium.spaces.Box(
                    self.u_min[i].astype(np.float32),
                    self.u_max[i].astype(np.float32),
                    dtype=np.float32,
                )
                for i, a in enumerate(self.possible_agents)
            }
        self.observation_layout = {
            "own_state": slice(0, n),
            "other_states": slice(n, M * n),
            "region": slice(M * n, M * n + p),
            "labels": slice(M * n + p, M * n + p + L),
            "nba": slice(M * n + p + L, M * n + p + L + S),
        }
        self.state_space = gymnasium.spaces.Box(
            np.concatenate([lo_x, np.zeros(S)]).astype(np.float32),
            np.concatenate([hi_x, np.ones(S)]).astype(np.float32),
            dtype=np.float32,
        )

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
        """Start an episode; see the module docstring for ``options``."""
        if seed is not None or not hasattr(self, "np_random"):
            self.np_random, _ = gymnasium.utils.seeding.np_random(seed)
        options = dict(options or {})  # keys other than "initial" and "x" are ignored
        self.agents = list(self.possible_agents)
        self.x = self._initial_states(options)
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
            self._phi = self.potential.potential(self.regions, self.leaders, self.x)
        self.trail = [self.x.copy()]
        contacts_step = np.zeros(self.n_agents, dtype=np.int64)
        return self._observations(), self._infos(contacts_step, with_u=False)

    def _initial_states(self, options: Mapping[str, Any]) -> np.ndarray:
        x = np.empty((self.n_agents, self.n))
        initial = options.get("initial") or {}
        given = options.get("x") or {}
        for i, agent in enumerate(self.scenario.agents):
            env_id = self.possible_agents[i]
            key = env_id if env_id in given else agent.name  # either name is accepted
            if key in given:
                xi = np.asarray(given[key], dtype=float).reshape(-1)
                if xi.shape != (self.n,) or not np.all(np.isfinite(xi)):
                    raise InputError(
                        f"initial state of {env_id} must be {self.n} finite numbers",
                        field="options.x",
                    )
                x[i] = xi
                continue
            key = env_id if env_id in initial else agent.name
            if key in initial:
                name = initial[key]
            else:
                name = agent.initial[int(self.np_random.integers(len(agent.initial)))]
            if name not in self.region_names:
                raise InputError(f"unknown region {name!r}", field="options.initial")
            x[i] = self.centroids[self.region_names.index(name)]
        return x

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
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise InputError(
                f"no action for {missing}: give one action per live agent "
                f"({list(self.agents)}), as PettingZoo's parallel API expects",
                field="actions",
            )
        u = np.zeros((self.n_agents, self.m))
        for i, agent in enumerate(self.possible_agents):
            try:
                u[i] = np.asarray(actions[agent], dtype=float).reshape(self.m)
            except (TypeError, ValueError):
                raise InputError(
                    f"action of {agent} must be {self.m} numbers, got {actions[agent]!r}",
                    field="actions",
                ) from None
        if not np.isfinite(u).all():
            bad = [
                a
                for a, row in zip(self.possible_agents, u, strict=True)
                if not np.isfinite(row).all()
            ]
            raise InputError(
                f"actions must be finite numbers; got NaN/inf for {bad}", field="actions"
            )
        if self.normalize_actions:
            u = np.minimum(np.maximum(u, -1.0), 1.0)
            u = self._u_mid + self._u_half * u
        else:
            u = np.minimum(np.maximum(u, self.u_min), self.u_max)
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
        if callable(self.reward_kind):
            rewards = {a: float(r) for a, r in self.reward_kind(self).items()}
        else:
            shared = self.acceptance_bonus * accepted
            if self.reward_kind == "progress":
                shared += float(d_prev - d_new)
            elif self.potential is not None:
                phi = self.potential.potential(self.regions, self.leaders, self.x)
                shared += self._phi - phi
                self._phi = phi
            pen = (shared - self.obstacle_penalty * entered_obs).tolist()
            rewards = dict(zip(self.possible_agents, pen, strict=True))
        if self.invalid_move_penalty and self.invalid_step.any():
            for i in np.flatnonzero(self.invalid_step).tolist():
                rewards[self.possible_agents[i]] -= self.invalid_move_penalty
        reasons = [
            (name, np.flatnonzero(flags).tolist())
            for name, flags in (
                ("left_workspace", outside),
                ("obstacle", moved.hit_obstacle),
                ("invalid_move", self.invalid_step if self.terminate_on_invalid_move else ()),
            )
            if np.any(flags)
        ]
        end = bool(reasons)
        trunc = self.cycles >= self.max_cycles
        terminations = dict.fromkeys(self.possible_agents, end)
        truncations = dict.fromkeys(self.possible_agents, trunc and not end)
        self.trail.append(self.x.copy())
        observations = self._observations()
        infos = self._infos(moved.contacts, with_u=True)
        if end or trunc:
            reason = reasons[0][0] if end else "max_cycles"
            culprits = [self.possible_agents[i] for i in reasons[0][1]] if end else []
            for agent, info in infos.items():
                info["termination_reason"] = reason
                info["termination_agents"] = culprits
                info["terminated_by_self"] = agent in culprits
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ helpers
    def _moves(self) -> np.ndarray:
        """``allowed[i, a, b]``: agent ``i`` may go ``a -> b`` in one step of Definition 4.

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

    def _build_potential(self, wts: Any) -> Any:
        """The product potential of ``reward="abstraction"``, or ``None`` if too large."""
        from secmarl.envs.shaping import MAX_PRODUCT_STATES, AbstractionPotential

        p, S, M = self.p, self.task.n_states, self.n_agents
        if p**M * S > MAX_PRODUCT_STATES:  # checked before building the WTSs (QPs)
            warnings.warn(
                f"reward='abstraction': the product has {p}^{M} x {S} = {p**M * S} states "
                f"(more than {MAX_PRODUCT_STATES}); falling back to reward='progress'",
                stacklevel=3,
            )
            return None
        if wts is None:
            from secmarl.abstraction import build_wts

            wts = self.wts = tuple(build_wts(self.scenario))
        return AbstractionPotential.build(
            wts,
            self.task.automaton,
            centroids=self.centroids,
            vertices=[np.asarray(r.vertices, dtype=float) for r in self.partition.regions],
        )

    def _letter(self, regions: np.ndarray) -> frozenset[str]:
        key = tuple(int(r) for r in regions)
        letter = self._letters.get(key)
        if letter is None:
            labels = [self.region_labels[r] if r >= 0 else frozenset() for r in key]
            letter = global_letter(labels, restrict=self.task.aps)
            self._letters[key] = letter
        return letter

    def _observations(self) -> dict[str, np.ndarray]:
        M, lay = self.n_agents, self.observation_layout
        rows = np.zeros((M, self._obs_low.shape[0]), dtype=np.float32)
        rows[:, : lay["other_states"].stop] = np.minimum(
            np.maximum(self.x, self.x_low), self.x_high
        )[self._perm].reshape(M, -1)
        r = self.regions
        if r.min() >= 0:
            rows[:, lay["region"]] = self._eye_p[r]
            rows[:, lay["labels"]] = self._label_matrix[r]
        else:
            inside = r >= 0
            rows[inside, lay["region"]] = self._eye_p[r[inside]]
            rows[inside, lay["labels"]] = self._label_matrix[r[inside]]
        rows[:, lay["nba"]] = self.task.vector(self.nba, self.leaders)
        return {a: rows[i] for i, a in enumerate(self.possible_agents)}

    def _infos(self, contacts_step: np.ndarray, *, with_u: bool) -> dict[str, dict[str, Any]]:
        nba = sorted(self.nba)
        acc = bool(self.nba & self.task.accepting)
        dist = self.task.best_distance(self.nba)
        xs = self.x.tolist()
        us = self.last_u.tolist()
        regions = self.regions.tolist()
        contacts = self.contacts.tolist()
        step_contacts = contacts_step.tolist()
        invalid_step = self.invalid_step.tolist()
        invalid_moves = self.invalid_moves.tolist()
        out = {}
        for i, agent in enumerate(self.possible_agents):
            r = regions[i]
            info = {
                "region": self.region_names[r] if r >= 0 else None,
                "region_index": r,
                "labels": sorted(self.region_labels[r]) if r >= 0 else [],
                "nba_state": nba,
                "nba_accepting": acc,
                "nba_distance": dist,
                "contacts": contacts[i],
                "contacts_step": step_contacts[i],
                "x": xs[i],
                "t": float(self.t),
                "path_step": int(self.path_step),
                "nba_laps": int(self.laps),
                "invalid_move": invalid_step[i],
                "invalid_moves": invalid_moves[i],
            }
            if self.potential is not None:
                info["potential"] = float(self._phi)
            if with_u:
                info["u"] = us[i]
            out[agent] = info
        return out

    def state(self) -> np.ndarray:
        """Global state: all positions (agent order) and the automaton vector, float32."""
        pos = np.clip(self.x, self.x_low, self.x_high).reshape(-1)
        return np.concatenate([pos, self.task.vector(self.nba, self.leaders)]).astype(np.float32)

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
        state["scenario"] = _scenario_state(self.scenario)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state["scenario"] = _scenario_from_state(state["scenario"])
        self.__dict__.update(state)


def _scenario_state(scenario: Any) -> Any:
    """The scenario with its read-only mapping views as dicts (``mappingproxy`` cannot pickle)."""
    agents = tuple(dataclasses.replace(a, observation=dict(a.observation)) for a in scenario.agents)
    return dataclasses.replace(scenario, agents=agents)


def _scenario_from_state(scenario: Any) -> Any:
    agents = tuple(
        dataclasses.replace(a, observation=MappingProxyType(dict(a.observation)))
        for a in scenario.agents
    )
    return dataclasses.replace(scenario, agents=agents)


_GAME_OPTIONS = (
    "intruder_name",
    "guess",
    "detection_reward",
    "false_alarm_cost",
    "intruder_security_penalty",
    "observation_noise",
    "knows_task",
)


def parallel_env(scenario: Any = "two_drones", *, intruder: str | None = None, **kwargs: Any):
    """The parallel environment (actions are clipped to the box inside ``raw_env``).

    ``intruder="agent"`` adds the intruder agent ``intruder_0`` and ``intruder="builtin"`` plays
    it with the optimal possibilistic observer (:mod:`secmarl.envs.security_game`; its options
    ``intruder_name``, ``guess``, ``detection_reward``, ``false_alarm_cost``,
    ``intruder_security_penalty`` (the drones' ``security_penalty`` in the game),
    ``observation_noise`` and ``knows_task`` are passed through).
    """
    game = {k: kwargs.pop(k) for k in _GAME_OPTIONS if k in kwargs}
    base = raw_env(scenario, **kwargs)
    if intruder is None:
        if game:
            raise InputError(f"{sorted(game)} need intruder='agent' or 'builtin'", field="intruder")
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
        aec = wrappers.ClipOutOfBoundsWrapper(aec)
    return aec
