"""Score policies the way the paper scores plans: episodes -> rollouts -> verifier -> metrics.

Every episode (one seed each) is logged in the verifier's rollout format (``secmarl.rollout/1``)
and verified by :func:`secmarl.verify.verify`, so a learned policy and the synthesized planner are
judged by the same code.  Per episode:

``ltl``
    The task holds on the infinite run: the rollout is verified as a lasso when the policy knows
    its loop (the reference planner repeats its suffix lap; with noise this assumes that later
    laps visit the regions the logged last lap visited, which the planner's tracking QP is built
    to ensure), otherwise under the paper's stutter convention (the last global state repeats
    forever).
``ltl3``
    Three-valued verdict (LTL3) of the finite log, lasso loop dropped (``satisfied`` /
    ``violated`` / ``inconclusive``): what the logged samples alone prove.  A recurrence task
    (``G F ...``) is never ``satisfied`` by a finite log; ``violated`` is the informative value.
``type_a``, ``type_b``
    The verifier's Type-A and Type-B verdicts on the same run (``secure`` counts as success).
``detected``
    The intruder wrapper's online estimator concluded, at some step, that a secret was visited
    (or by whom).
``energy``
    ``sum_k sum_i |u_i[k]|^2 dt`` of the inputs actually applied (clipped to the box).
``path_cost``
    Sum of the gWTS weights ``w_g`` (the planner's cost measure, self-loop weights for drones
    that stay) over the steps of the verifier's discrete path of the logged episode (Definition
    7, no closing edge); ``nan`` if the log is not a run of the abstraction.  Two drones whose
    planned crossings are simultaneous may cross a few samples apart, which adds a step with
    self-loops, so the flown cost can exceed the plan's.
``return``
    Sum over steps and drones of the environment's rewards (with the security penalty the
    environment was built with).
``contacts``
    Physical contacts (walls, obstacles, drones) reported by the environment.
``invalid_moves``
    Region switches, summed over the drones, that are no move of the drone's WTS
    (``infos[agent]["invalid_moves"]`` of the environment at the end of the episode; ``nan``
    without it).  Any such switch makes the log no run of the abstraction (``valid`` false).
``accepting_visits``
    How often one run of the environment's task automaton visited an accepting state
    (``infos["nba_laps"]``; environments without it: region switches into a tracked set with an
    accepting state): the progress a finite episode makes on the recurrent part of the task
    (``GF ...``), which the stutter verdict cannot credit.  Counting per run matters: the
    tracked *set* can meet an accepting state at every re-entry of one region while no single
    run does (a policy that farmed that got 182 "visits" per episode without ever repeating the
    task's scan).
``laps``, ``safety``, ``task``, ``secure_task``
    The verifier's finite-log scores (:mod:`secmarl.verify.finite`, ``Verdict.finite``):
    accepting visits of one live run of the task automaton on the logged path (each checked
    against the automaton), the safety part of the task never violated (the log has a
    satisfying extension), ``task`` = at least ``K`` laps (default 2) and no safety violation,
    ``secure_task`` = ``task`` and Type-A/B secure on the logged prefix.  An invalid run
    scores ``nan`` laps and fails all three.
``shield_interventions``
    Control periods in which the security shield changed the policy's inputs (``nan``
    without a shield); ``energy`` counts the inputs the environment applied.
``valid``
    The log is a run of the abstraction (no jump between non-adjacent regions, no infeasible
    transition, stays in the workspace); an invalid run counts as failing LTL and both
    securities (the guarantees are about runs of the abstraction), and its LTL3 verdict is
    ``violated`` if the environment's automaton tracker died, else ``inconclusive``.

:func:`summarize` turns episodes into the ``{"episodes", "ltl_rate", ...}`` record of
``secmarl rl eval --json`` with 95% intervals (:mod:`secmarl.rl.stats`).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import RolloutError
from secmarl.rl.stats import bootstrap_interval, rate_interval

__all__ = [
    "EpisodeLog",
    "EpisodeScore",
    "run_episode",
    "score_episode",
    "evaluate_policy",
    "summarize",
    "RATE_FIELDS",
    "MEAN_FIELDS",
    "json_safe",
]

#: Boolean per-episode outcomes reported as rates, ``(json key, EpisodeScore attribute)``.
RATE_FIELDS: tuple[tuple[str, str], ...] = (
    ("ltl_rate", "ltl"),
    ("ltl3_satisfied_rate", "ltl3_satisfied"),
    ("ltl3_violated_rate", "ltl3_violated"),
    ("type_a_rate", "type_a"),
    ("type_b_rate", "type_b"),
    ("ok_rate", "ok"),
    ("detection_rate", "detected"),
    ("valid_rate", "valid"),
    ("task_rate", "task"),
    ("secure_task_rate", "secure_task"),
    ("safety_rate", "safety"),
)
#: Continuous per-episode quantities reported as means.
MEAN_FIELDS: tuple[tuple[str, str], ...] = (
    ("energy", "energy"),
    ("path_cost", "path_cost"),
    ("return", "ret"),
    ("contacts", "contacts"),
    ("invalid_moves", "invalid_moves"),
    ("accepting_visits", "accepting_visits"),
    ("laps", "laps"),
    ("shield_interventions", "shield_interventions"),
    ("steps", "steps"),
)


@dataclass(frozen=True, eq=False)
class EpisodeLog:
    """What one episode produced, before verification.

    Attributes
    ----------
    seed : int
    agents : tuple of str
    dt : float
        Control period.
    x : ndarray, shape (T + 1, M, n)
        States at every step (``x[0]`` after reset).
    u : ndarray, shape (T, M, m)
        Inputs applied on ``[k dt, (k+1) dt)``, clipped to the action boxes.
    ret : float
        Sum of all rewards.
    contacts : int
    detected : bool or None
        Whether the intruder's estimator detected a secret visit (``None``: no intruder info).
    loop : int or None
        Lasso loop record given by the policy.
    terminated : bool
        An agent terminated (left the workspace or hit an obstacle).
    accepting_visits : float
        Discrete steps at which the environment's task automaton entered an accepting state
        (``infos["nba_accepting"]`` after a region switch); ``nan`` without that information.
    task_dead : bool
        The environment's automaton tracker ended with no state left (``infos["nba_state"]``
        empty): the finite trace already violates the task.
    invalid_moves : float
        Region switches that are no move of the drones' WTSs (``infos[agent]["invalid_moves"]``
        summed over the drones); ``nan`` without that information.
    shield_interventions : float
        Control periods in which a :class:`~secmarl.rl.shield.SecurityShield` changed the
        inputs; ``nan`` without a shield.
    """

    seed: int
    agents: tuple[str, ...]
    dt: float
    x: np.ndarray
    u: np.ndarray
    ret: float
    contacts: int
    detected: bool | None
    loop: int | None
    terminated: bool
    accepting_visits: float = float("nan")
    task_dead: bool = False
    invalid_moves: float = float("nan")
    shield_interventions: float = float("nan")

    @property
    def steps(self) -> int:
        """Number of control periods."""
        return int(self.u.shape[0])

    @property
    def energy(self) -> float:
        """``sum |u|^2 dt`` over steps and agents."""
        return float(np.sum(self.u.astype(np.float64) ** 2) * self.dt)


@dataclass(frozen=True)
class EpisodeScore:
    """Verified outcome of one episode (see the module docstring for each field)."""

    seed: int
    ltl: bool
    ltl3: str
    type_a: bool
    type_b: bool
    ok: bool
    detected: bool
    valid: bool
    energy: float
    path_cost: float
    ret: float
    contacts: float
    steps: int
    accepting_visits: float = float("nan")
    invalid_moves: float = float("nan")
    rollout: str | None = None
    error: str | None = None
    laps: float = float("nan")
    safety: bool = False
    task: bool = False
    secure_task: bool = False
    shield_interventions: float = float("nan")

    @property
    def ltl3_satisfied(self) -> bool:
        return self.ltl3 == "satisfied"

    @property
    def ltl3_violated(self) -> bool:
        return self.ltl3 == "violated"


# -- episodes -----------------------------------------------------------------------------------


def _dt(env: Any) -> float:
    for obj in (env, getattr(env, "unwrapped", None), getattr(env, "env", None)):
        if obj is not None and getattr(obj, "dt", None) is not None:
            return float(obj.dt)
    raise AttributeError("the environment exposes no control period `dt`")


def _positions(infos: Mapping[str, Any], agents: Sequence[str], last: np.ndarray | None):
    rows = []
    for k, agent in enumerate(agents):
        info = infos.get(agent)
        if info is not None and "x" in info:
            rows.append(np.asarray(info["x"], dtype=np.float64).ravel())
        elif last is not None:
            rows.append(last[k])
        else:
            raise KeyError(f"infos[{agent!r}] has no state 'x'")
    return np.stack(rows)


def _contacts(info: Mapping[str, Any]) -> float:
    c = info.get("contacts", 0)
    if isinstance(c, Mapping):
        return float(sum(float(v) for v in c.values()))
    return float(np.sum(c))


def run_episode(env: Any, policy: Any, seed: int, *, lasso: bool = True) -> EpisodeLog:
    """Run ``policy`` in the parallel ``env`` from ``reset(seed=seed)`` until the episode ends.

    The environment's ``infos[agent]`` must carry the state ``"x"``; ``"contacts"`` (cumulative
    counts) and ``"intruder"["detected"]`` are used when present.  With ``lasso`` (use it only
    for a deterministic environment) a policy's ``lasso_loop`` closes the log into a lasso.
    """
    agents = tuple(env.possible_agents)
    spaces = {a: env.action_space(a) for a in agents}
    observations, infos = env.reset(seed=seed)
    policy.reset(seed)
    xs = [_positions(infos, agents, None)]
    us: list[np.ndarray] = []
    ret = 0.0
    detected: bool | None = None
    contacts = {a: 0.0 for a in agents}
    invalid = {a: 0.0 for a in agents}
    has_invalid = "invalid_moves" in infos.get(agents[0], {})
    terminated = False
    first = infos.get(agents[0], {})
    has_acc = "nba_accepting" in first and "path_step" in first
    path_step = first.get("path_step", 0)
    visits = 0
    has_nba = "nba_state" in first
    last_nba = first.get("nba_state")
    interventions = 0.0 if isinstance(first.get("shield"), Mapping) else float("nan")
    while env.agents:
        actions = policy(observations, infos)
        applied = {
            a: np.clip(np.asarray(actions[a], dtype=np.float64), spaces[a].low, spaces[a].high)
            for a in agents
            if a in env.agents
        }
        observations, rewards, terms, truncs, infos = env.step(
            {a: u.astype(spaces[a].dtype) for a, u in applied.items()}
        )
        # the input the environment applied (a shield may have changed the policy's)
        us.append(
            np.stack(
                [
                    np.asarray(
                        infos.get(a, {}).get("u", applied.get(a, np.zeros(spaces[a].shape))),
                        dtype=np.float64,
                    ).ravel()
                    for a in agents
                ]
            )
        )
        xs.append(_positions(infos, agents, xs[-1]))
        ret += float(sum(float(r) for r in rewards.values()))
        info0 = infos.get(agents[0], {})
        last_nba = info0.get("nba_state", last_nba)
        if "nba_laps" in info0:  # accepting visits of one automaton run (the environment's)
            visits = int(info0["nba_laps"])
        elif has_acc and info0.get("path_step", path_step) > path_step:
            path_step = info0["path_step"]
            visits += bool(info0.get("nba_accepting"))
        for agent, info in infos.items():
            shield = info.get("shield")
            if isinstance(shield, Mapping):
                interventions = float(shield.get("interventions", 0))
            contacts[agent] = _contacts(info)
            invalid[agent] = float(info.get("invalid_moves", invalid[agent]))
            intr = info.get("intruder")
            if isinstance(intr, Mapping) and "detected" in intr:
                detected = bool(detected) or bool(intr["detected"])
        if any(bool(v) for v in terms.values()):
            terminated = True
            break
        if any(bool(v) for v in truncs.values()):
            break
    x = np.stack(xs)
    u = np.stack(us) if us else np.zeros((0, len(agents), 1))
    loop_fn: Callable[[int], int | None] | None = getattr(policy, "lasso_loop", None)
    loop = None if loop_fn is None or terminated or not lasso else loop_fn(x.shape[0])
    return EpisodeLog(
        seed=seed,
        agents=agents,
        dt=_dt(env),
        x=x,
        u=u,
        ret=ret,
        contacts=int(round(sum(contacts.values()))),
        detected=detected,
        loop=loop,
        terminated=terminated,
        accepting_visits=float(visits) if has_acc else float("nan"),
        task_dead=bool(has_nba and not last_nba),
        invalid_moves=float(sum(invalid.values())) if has_invalid else float("nan"),
        shield_interventions=interventions,
    )


# -- verification -------------------------------------------------------------------------------


def _as_dict(verdict: Any) -> dict[str, Any]:
    """The verifier's verdict as its ``secmarl.verdict/1`` JSON-like dict."""
    if isinstance(verdict, Mapping):
        return dict(verdict)
    for name in ("to_json_dict", "to_dict", "as_dict", "to_json"):
        fn = getattr(verdict, name, None)
        if callable(fn):
            out = fn()
            if isinstance(out, str):
                import json

                out = json.loads(out)
            return dict(out)
    if dataclasses.is_dataclass(verdict):
        return dataclasses.asdict(verdict)
    raise TypeError(f"cannot read verdict of type {type(verdict).__name__}")


def _sub_verdict(d: Mapping[str, Any], key: str) -> str:
    part = d.get(key)
    if isinstance(part, Mapping):
        return str(part.get("verdict"))
    return str(part)


def _path_cost(path: Sequence[Sequence[Any]], wts: Sequence[Any]) -> float:
    """Sum of ``w_g`` along a global path given as region names (or indices) per agent."""
    total = 0.0
    for prev, cur in zip(path[:-1], path[1:], strict=True):
        for w, a, b in zip(wts, prev, cur, strict=True):
            ia = a if isinstance(a, int | np.integer) else w.index(a)
            ib = b if isinstance(b, int | np.integer) else w.index(b)
            if not w.has_transition(ia, ib):
                if ia == ib:
                    continue  # staying without a self-loop weight costs nothing
                return math.nan
            total += w.weight(ia, ib)
    return total


def score_episode(
    log: EpisodeLog,
    scenario: Any,
    *,
    security: str | None = None,
    rollout_path: str | Path,
    wts: Sequence[Any] | None = None,
    scenario_ref: str | None = None,
    metadata: Mapping[str, Any] | None = None,
    laps: int = 2,
) -> EpisodeScore:
    """Write ``log`` as a ``secmarl.rollout/1`` file and score it with the verifier.

    Parameters
    ----------
    log
        The episode.
    scenario
        A :class:`secmarl.scenario.Scenario` (or path / packaged name) for the verifier.
    security
        ``"A"``, ``"B"``, ``"AB"`` or ``"none"`` (default: the scenario's task).
    rollout_path
        Where to write the rollout (kept).
    wts
        The agents' WTSs for the path cost (``None``: path cost is ``nan``).
    scenario_ref
        The scenario string written into the rollout header.
    laps
        The lap threshold ``K`` of ``task`` (:func:`secmarl.verify.verify`'s ``laps``).
    """
    from secmarl.verify import read_rollout, verify, write_rollout

    t = np.arange(log.x.shape[0], dtype=np.float64) * log.dt
    u = np.concatenate([log.u, np.zeros((1, *log.u.shape[1:]))]) if log.u.size else None
    meta = {"seed": log.seed, "return": log.ret, "terminated": log.terminated}
    meta.update(metadata or {})
    ref = scenario_ref if scenario_ref is not None else str(getattr(scenario, "name", scenario))
    write_rollout(
        rollout_path,
        scenario=ref,
        agents=list(log.agents),
        dt=log.dt,
        t=t,
        x=log.x,
        u=u,
        loop=log.loop,
        metadata=meta,
    )
    base = {
        "seed": log.seed,
        "detected": bool(log.detected),
        "energy": log.energy,
        "ret": log.ret,
        "contacts": float(log.contacts),
        "steps": log.steps,
        "accepting_visits": log.accepting_visits,
        "invalid_moves": log.invalid_moves,
        "shield_interventions": log.shield_interventions,
        "rollout": str(rollout_path),
    }
    try:
        rollout = read_rollout(rollout_path)
        main = _as_dict(verify(rollout, scenario, security=security, semantics="stutter"))
        # LTL3 judges what was logged, whatever comes after: the lasso's loop is dropped
        finite_log = (
            dataclasses.replace(rollout, loop=None) if rollout.loop is not None else rollout
        )
        finite = _as_dict(
            verify(finite_log, scenario, security=security, semantics="finite", laps=laps)
        )
    except RolloutError as err:
        # Not a run of the abstraction (e.g. a corner cut between regions that only touch): the
        # verifier gives no verdict; the three-valued one falls back to the environment's own
        # automaton tracker, which read the same region sequence.
        return EpisodeScore(
            ltl=False,
            ltl3="violated" if log.terminated or log.task_dead else "inconclusive",
            type_a=False,
            type_b=False,
            ok=False,
            valid=False,
            path_cost=math.nan,
            error=str(err),
            **base,
        )
    ltl = _sub_verdict(main, "ltl") == "satisfied"
    type_a = _sub_verdict(main, "type_a") in ("secure", "not_checked")
    type_b = _sub_verdict(main, "type_b") in ("secure", "not_checked")
    path = [list(row) for row in (main.get("path") or [])]
    cost = _path_cost(path, wts) if wts is not None and path else math.nan
    fin = finite.get("finite") or {}
    return EpisodeScore(
        laps=float(fin.get("laps", math.nan)),
        safety=bool(fin.get("safety", False)),
        task=bool(fin.get("task", False)),
        secure_task=bool(fin.get("secure_task", False)),
        ltl=ltl,
        ltl3=_sub_verdict(finite, "ltl"),
        type_a=type_a,
        type_b=type_b,
        ok=bool(main.get("ok", ltl and type_a and type_b)),
        valid=True,
        path_cost=cost,
        **base,
    )


def evaluate_policy(
    env: Any,
    policy: Any,
    scenario: Any,
    *,
    episodes: int,
    seed: int = 0,
    security: str | None = None,
    rollout_dir: str | Path | None = None,
    wts: Sequence[Any] | None = None,
    scenario_ref: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    lasso: bool = True,
    name: str | None = None,
    laps: int = 2,
) -> list[EpisodeScore]:
    """Run and score ``episodes`` episodes with seeds ``seed, seed + 1, ...``.

    Rollouts go to ``rollout_dir`` as ``<policy>-<seed>.jsonl`` (a temporary folder that is
    removed afterwards when ``None``), ``<policy>`` being ``name`` or the policy's ``name``.
    ``lasso`` as in :func:`run_episode`; ``laps`` is the threshold ``K`` of ``task``;
    ``progress(done, episodes)`` is called before the first episode and after each.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    tmp = None
    if rollout_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="secmarl-rl-")
        rollout_dir = tmp.name
    folder = Path(rollout_dir)
    folder.mkdir(parents=True, exist_ok=True)
    name = str(name or getattr(policy, "name", "policy")).replace("/", "_")
    scores = []
    if progress is not None:
        progress(0, episodes)  # the start: the ETA counts the first episode too
    try:
        for k in range(episodes):
            s = seed + k
            log = run_episode(env, policy, s, lasso=lasso)
            scores.append(
                score_episode(
                    log,
                    scenario,
                    security=security,
                    rollout_path=folder / f"{name}-{s}.jsonl",
                    wts=wts,
                    scenario_ref=scenario_ref,
                    metadata={"policy": name},
                    laps=laps,
                )
            )
            if progress is not None:
                progress(k + 1, episodes)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return scores


def summarize(scores: Sequence[EpisodeScore]) -> dict[str, Any]:
    """The JSON record of one policy: rates and means, each with a ``<key>_ci95`` interval
    (rates: 95% Wilson; means: 95% bootstrap percentile over the episodes, inside the values'
    range, so never negative for counts; :mod:`secmarl.rl.stats`)."""
    n = len(scores)
    out: dict[str, Any] = {"episodes": n}
    for key, attr in RATE_FIELDS:
        r = rate_interval(sum(bool(getattr(s, attr)) for s in scores), n)
        out[key] = r.mean
        out[f"{key}_ci95"] = r.as_list()
    for key, attr in MEAN_FIELDS:
        m = bootstrap_interval([float(getattr(s, attr)) for s in scores])
        out[key] = m.mean
        out[f"{key}_ci95"] = m.as_list()
    out["ltl3"] = {
        v: sum(s.ltl3 == v for s in scores) for v in ("satisfied", "violated", "inconclusive")
    }
    out["seeds"] = [s.seed for s in scores]
    errors = sorted({s.error for s in scores if s.error})
    out["invalid_runs"] = errors[:3]  # why logs were not runs of the abstraction (a sample)
    return out


def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats as ``None`` (an undefined mean, e.g. the path cost of runs
    outside the abstraction, is ``null`` in strict JSON) and NumPy scalars as Python ones."""
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Mapping):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj
