"""The synthesized secure planner as a policy of the drone environment (paper Algorithm 1).

:class:`SecurePlannerPolicy` plans once (:func:`secmarl.plan.plan`, the optimal Type-A/B secure
prefix-suffix plan), turns the plan into its continuous trajectory
(:func:`secmarl.trajectory.plan_trajectory`, the concatenated QP segments) and then, at every
control period, applies the planned input with a feedback correction, looping the suffix forever.

Feedback (per drone, with the exact ZOH map ``x+ = A_d x + B_d u + c_d`` of the environment):

* when the drone is on its planned state (``|x - x_ref| <= 1e-6``), the planned input plus the
  exact one-step correction ``u = u_ref - B_d^+ A_d (x - x_ref)`` (which cancels rounding drift);
  without noise this reproduces the planned trajectory to rounding error;
* otherwise a small tracking QP (piqp) over ``u`` in the input box: minimise
  ``|x+(u) - x_ref+|^2 + lambda |u - u_ref|^2`` subject to the planned next region's facets with
  a margin, ``A_R x+(u) <= b_R - delta`` (softened by a heavily penalised slack, so the QP is
  always feasible).  This is the discrete-time form of the plan's region-invariance (CBF)
  constraints: the correction keeps a drone ``delta`` inside the region the plan has it in at the
  next sample, so noise smaller than ``delta`` cannot make it switch region early or late; in
  particular drones whose plan switches region at the same sample (as Type-B security needs)
  still switch together.

Random starts (the registered tasks, ``secmarl.envs.make``): at the first call of an episode
the policy reads the drawn regions from ``infos``; when the plan does not start there, it plans
again on the WTSs with ``Q_0^i = {q_i}`` (cached per start) and flies that plan.  A plan, policy
or trajectory passed in, and a randomised plan, are flown as given.

A randomised secure plan (issue 21; ``opacity=theta`` or ``policy=OpacityPlan``) is a mixture
of lassos: at every :meth:`SecurePlannerPolicy.reset` the policy draws one run with its
probability and flies that run's trajectory, as above, for the episode.  With
``reset(seed=s)`` the draw depends on ``s`` alone (``numpy.random.default_rng([s, 0x0A9C])``):
:func:`~secmarl.envs.recorder.record_episode` passes the episode's seed (the one it gives
``env.reset``), so the same seed flies the same run.  Without a seed the draw comes from the
policy's own generator, seeded by its ``seed`` argument.

Examples
--------
>>> from secmarl.envs import secure_drones_v0
>>> env = secure_drones_v0.parallel_env()
>>> policy = SecurePlannerPolicy("two_drones")
>>> obs, infos = env.reset(seed=0)
>>> obs, rewards, terms, truncs, infos = env.step(policy(obs, infos))
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from secmarl.envs.dynamics import AffineZOH

__all__ = ["SecurePlannerPolicy", "CoordinatedPlannerPolicy"]

_ON_TRACK = 1e-6
_DRAW = 0x0A9C  # the stream of the run drawn from an episode's seed


class SecurePlannerPolicy:
    """Plan once, then track the plan's trajectory; ``actions = policy(observations, infos)``.

    Parameters
    ----------
    scenario : str, path or Scenario
        A geometric scenario (packaged name or file).
    security : {"none", "A", "B", "AB"} or None
        Security asked of the plan (``None``: the scenario's task).
    algorithm : {"fast", "paper"}
        Planner algorithm.
    normalize_actions : bool
        Return actions in ``[-1, 1]`` (for an environment built with ``normalize_actions=True``).
    feedback : bool
        Apply the feedback correction (``False``: pure feed-forward of the planned inputs).
    delta : float
        Largest margin kept from the planned region's facets by the tracking QP.
    plan, wts, trajectory : optional
        Precomputed plan, transition systems and trajectory (else computed here).
    dtype : numpy dtype
        dtype of the returned actions.  The default ``float64`` applies the planned inputs
        exactly (the environment computes in float64), so a noise-free rollout reproduces the plan
        to rounding error; ``float32`` actions (the action space's dtype) round the inputs to
        ~1e-7 relative, which moves the states by ~1e-8.
    opacity : float, optional
        Fly a randomised secure plan: ``plan(scenario, security=..., opacity=opacity)``
        (:func:`secmarl.plan.opacity.opacity_plan`), one run drawn per episode (module
        docstring).
    policy : OpacityPlan, optional
        The same with a precomputed randomised plan (of these WTSs).
    observe_switches : bool
        With ``opacity``: make the randomised plan against the security game's step flag too
        (``plan(..., observe_switches=True)``, docs/opacity.md); the default plan bounds the
        posterior over the symbols only.
    seed : int, optional
        Seeds the policy's own generator (draws by :meth:`reset` without a seed).

    Attributes
    ----------
    plan : Plan
        The plan flown (with a randomised plan: the run drawn, as a ``Plan``).
    trajectory : Trajectory
        One prefix and one lap of the suffix; ``trajectory.loop`` is the lap's first sample.
    dt : float
    policy : OpacityPlan or None
        The randomised plan; ``run_index`` and ``run_probability`` (a ``Fraction``) name the run
        drawn (``None`` for a deterministic plan).
    """

    def __init__(
        self,
        scenario: Any = "two_drones",
        security: str | None = "AB",
        *,
        algorithm: str = "fast",
        normalize_actions: bool = False,
        feedback: bool = True,
        delta: float = 0.1,
        plan: Any = None,
        wts: Sequence[Any] | None = None,
        trajectory: Any = None,
        dtype: Any = np.float64,
        opacity: float | None = None,
        policy: Any = None,
        seed: int | None = None,
        observe_switches: bool = False,
    ) -> None:
        from secmarl.abstraction import build_wts
        from secmarl.envs.world import load_geometric_scenario
        from secmarl.geometry import partition_of

        self.scenario = sc = (
            load_geometric_scenario(scenario)
            if isinstance(scenario, str | os.PathLike)
            else scenario
        )
        self.wts = tuple(wts) if wts is not None else build_wts(sc)
        # the planner's arguments, to plan again from a start the plan does not begin in
        # (random starts); None when the plan, policy or trajectory was given
        # (a randomised plan is not planned again: its runs are drawn per episode as given)
        given = plan is not None or policy is not None or trajectory is not None
        self._replan = None if given or opacity is not None else (security, algorithm)
        self._starts: dict[tuple[int, ...], tuple] = {}  # start -> (plan, trajectory, regions)
        self.policy = self._randomised(
            sc, security, algorithm, plan, trajectory, opacity, policy, observe_switches
        )
        self.run_index: int | None = None
        self.run_probability = None
        self._runs: dict[int, tuple] = {}  # run -> (plan, trajectory, regions)
        self._draws = np.random.default_rng(seed)
        if self.policy is None and plan is None:
            from secmarl.plan import plan as make_plan

            plan = make_plan(sc, security=security, algorithm=algorithm, wts=self.wts)
        from secmarl.envs.agent_names import pettingzoo_agent_names

        # the environment's default agent ids; observations keyed by the scenario's own names
        # (agent_names="scenario") are understood as well
        self.agents = pettingzoo_agent_names([a.name for a in sc.agents])
        self.dt = float(sc.control.horizon) / int(sc.control.steps)
        self.dynamics = AffineZOH.from_agents(sc.agents, self.dt)
        self.u_min = np.stack([np.asarray(a.u_min, dtype=float) for a in sc.agents])
        self.u_max = np.stack([np.asarray(a.u_max, dtype=float) for a in sc.agents])
        self.normalize_actions = bool(normalize_actions)
        self.feedback = bool(feedback)
        self.delta = float(delta)
        self.dtype = np.dtype(dtype)
        self.partition = partition_of(sc)
        if self.policy is None:
            self._fly(plan, trajectory)
        else:
            self._draw(None)
        self._K = np.stack(
            [
                np.linalg.pinv(self.dynamics.Bd[i]) @ self.dynamics.Ad[i]
                for i in range(len(self.agents))
            ]
        )
        self.k = 0
        self.qp_calls = 0

    # ------------------------------------------------------------------ schedule
    @property
    def prefix_samples(self) -> int:
        """Samples before the suffix lap starts."""
        return self.n_samples if self.loop is None else self.loop

    @property
    def lap_samples(self) -> int:
        """Samples of one suffix lap (0 without a loop)."""
        return 0 if self.loop is None else self.n_samples - self.loop

    def index(self, k: int) -> int:
        """Trajectory sample that environment step ``k`` tracks (the suffix repeats forever)."""
        if k < self.n_samples:
            return k
        if self.loop is None:
            return self.n_samples - 1
        return self.loop + (k - self.loop) % self.lap_samples

    def reference_states(self, n: int) -> np.ndarray:
        """Planned states of the first ``n`` samples, shape ``(n, M, n_x)``."""
        return self._x[[self.index(k) for k in range(n)]]

    def copy_states(self, n: int) -> np.ndarray | None:
        """The copy agents' planned states for the first ``n`` samples (``None`` without
        Type-A); pass it as the environment's ``render_copies`` to draw the copies."""
        copy_x = getattr(self.trajectory, "copy_x", None)
        if copy_x is None:
            return None
        return np.asarray(copy_x)[[self.index(k) for k in range(n)]]

    def episode_length(self, laps: int = 2) -> int:
        """Control periods for the prefix and ``laps`` suffix laps."""
        return self.prefix_samples + laps * self.lap_samples

    def lasso_loop(self, n_records: int) -> int | None:
        """Loop record of a rollout of ``n_records`` samples ``x_0 .. x_{n-1}`` of this policy.

        The policy repeats its suffix lap forever, so the execution after the last record
        continues like at record ``n_records - lap`` once that record lies in the suffix.
        """
        if self.loop is None or self.lap_samples == 0:
            return None
        k = n_records - self.lap_samples
        return k if k >= self.prefix_samples else None

    def reset(self, seed: int | None = None) -> None:
        """Restart the plan from its first sample (call it with every ``env.reset``); with a
        randomised plan, draw the episode's run (from ``seed`` if given, module docstring)."""
        self.k = 0
        if self.policy is not None:
            self._draw(seed)

    # ------------------------------------------------------------------ the plan flown
    def _randomised(
        self, sc, security, algorithm, plan, trajectory, opacity, policy, observe_switches
    ):
        """The randomised plan asked for (``opacity`` or ``policy``), or ``None``."""
        from secmarl.errors import InputError

        if observe_switches and opacity is None:
            raise InputError(
                "needs opacity=theta (it shapes the randomised plan)", field="observe_switches"
            )
        if opacity is None and policy is None:
            return None
        if opacity is not None and policy is not None:
            raise InputError("give opacity or policy, not both", field="policy")
        if plan is not None or trajectory is not None:
            raise InputError(
                "a randomised plan flies its own runs: not with plan or trajectory",
                field="policy",
            )
        if policy is None:
            from secmarl.plan import plan as make_plan

            return make_plan(
                sc,
                security=security,
                algorithm=algorithm,
                wts=self.wts,
                opacity=opacity,
                observe_switches=observe_switches,
            )
        from secmarl.plan.opacity import OpacityPlan

        if not isinstance(policy, OpacityPlan):
            raise InputError(
                f"must be an OpacityPlan (secmarl.plan.plan(..., opacity=theta)), not "
                f"{type(policy).__name__}",
                field="policy",
            )
        return policy

    def _draw(self, seed: int | None) -> None:
        """Draw a run of the randomised plan with its probability and fly it."""
        from fractions import Fraction

        rng = self._draws if seed is None else np.random.default_rng([int(seed), _DRAW])
        u = Fraction(float(rng.random()))
        runs = self.policy.runs
        j, total = len(runs) - 1, Fraction(0)
        for k, r in enumerate(runs):
            total += r.probability
            if u < total:
                j = k
                break
        self.run_index, self.run_probability = j, runs[j].probability
        if j not in self._runs:
            from secmarl.plan.opacity import run_plan

            self._fly(run_plan(self.policy, j, self.wts), None)
            self._runs[j] = (self.plan, self.trajectory, self._regions)
        else:
            self._fly(*self._runs[j])

    def _fly(self, plan: Any, trajectory: Any, regions: np.ndarray | None = None) -> None:
        """Make ``plan`` (its ``trajectory``, computed if ``None``) the plan flown."""
        from secmarl.envs._moves import _Locator

        if trajectory is None:
            from secmarl.trajectory import plan_trajectory

            trajectory = plan_trajectory(plan, self.wts, laps=1)
        self.plan, self.trajectory = plan, trajectory
        self._x = np.asarray(trajectory.x, dtype=float)
        self._u = np.asarray(trajectory.u, dtype=float)
        self.n_samples = self._x.shape[0]
        loop = trajectory.loop
        self.loop = int(loop) if loop is not None else None
        if regions is None:
            locate = _Locator(self.partition)
            regions = np.empty(self._x.shape[:2], dtype=np.int64)
            prev = None
            for k in range(self.n_samples):
                prev = regions[k] = locate(self._x[k], prev)
        self._regions = regions

    # ------------------------------------------------------------------ acting
    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any] | None = None
    ) -> dict[str, np.ndarray]:
        """Actions of all drones for the current step, then advance the schedule."""
        infos = infos or {}
        if self.k == 0:
            self._start_from(infos)
        x = self._states(observations, infos)
        j, j1 = self.index(self.k), self.index(self.k + 1)
        u = np.empty_like(self._u[j])
        for i in range(len(self.agents)):
            u[i] = self._act(i, x[i], j, j1)
        self.k += 1
        if self.normalize_actions:
            u = (2.0 * u - (self.u_max + self.u_min)) / (self.u_max - self.u_min)
        out = {}
        for i, a in enumerate(self.agents):
            key = a if a in observations else self._scenario_name(i)
            if key in observations:
                out[key] = u[i].astype(self.dtype)
        return out

    def _start_from(self, infos: Mapping[str, Any]) -> None:
        """Plan again when the episode starts in regions the plan does not start in.

        An environment with random starts (``secmarl.envs.make``) draws the initial regions in
        ``reset``; the plan is then made on the WTSs with ``Q_0^i = {q_i}`` (a plan secure there
        is secure for the episode: its copies start in the same regions), cached per start.
        """
        if self._replan is None:
            return
        start = []
        for i, a in enumerate(self.agents):
            info = infos.get(a) or infos.get(self._scenario_name(i)) or {}
            name = info.get("region")
            if name not in self.wts[i].states:
                return  # outside the workspace, or no region given: fly the plan as it is
            start.append(self.wts[i].states.index(name))
        start_t = tuple(start)
        current = tuple((self.plan.prefix or self.plan.suffix)[0])
        if start_t == current:
            return
        self._starts.setdefault(current, (self.plan, self.trajectory, self._regions))
        if start_t in self._starts:
            self._fly(*self._starts[start_t])
            return
        from dataclasses import replace

        from secmarl.plan import plan as make_plan

        own = tuple(replace(w, initial=(q,)) for w, q in zip(self.wts, start_t, strict=True))
        security, algorithm = self._replan
        self._fly(make_plan(self.scenario, security=security, algorithm=algorithm, wts=own), None)
        self._starts[start_t] = (self.plan, self.trajectory, self._regions)

    def _scenario_name(self, i: int) -> str:
        return self.scenario.agents[i].name

    def _states(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> np.ndarray:
        n = self._x.shape[2]
        rows = []
        for i, a in enumerate(self.agents):
            if a not in observations and a not in infos:
                a = self._scenario_name(i)
            info = infos.get(a)
            if info is not None and "x" in info:
                rows.append(np.asarray(info["x"], dtype=float))
            elif a in observations:
                rows.append(np.asarray(observations[a], dtype=float)[:n])
            else:
                rows.append(self._x[self.index(self.k), i])
        return np.stack(rows)

    def _act(self, i: int, x: np.ndarray, j: int, j1: int) -> np.ndarray:
        u_ref = self._u[j, i]
        if not self.feedback:
            return u_ref
        err = x - self._x[j, i]
        if np.max(np.abs(err)) <= _ON_TRACK:
            u = u_ref - self._K[i] @ err
            if np.all(u >= self.u_min[i]) and np.all(u <= self.u_max[i]):
                return u
        return self._tracking_qp(i, x, j, j1)

    def _tracking_qp(self, i: int, x: np.ndarray, j: int, j1: int) -> np.ndarray:
        import piqp

        self.qp_calls += 1
        dyn = self.dynamics
        Ad, Bd, cd = dyn.Ad[i], dyn.Bd[i], dyn.cd[i]
        m = Bd.shape[1]
        x_next = self._x[j1, i]
        u_ref = self._u[j, i]
        region = self.partition.regions[int(self._regions[j1, i])]
        A_R, b_R = np.asarray(region.A, dtype=float), np.asarray(region.b, dtype=float)
        K = A_R.shape[0]
        c0 = Ad @ x + cd
        lam = 1e-2 * self.dt**2
        rho, rho1 = 1e3, 1e2
        P = np.zeros((m + K, m + K))
        P[:m, :m] = 2.0 * (Bd.T @ Bd + lam * np.eye(m))
        P[m:, m:] = 2.0 * rho * np.eye(K)
        c = np.concatenate([2.0 * Bd.T @ (c0 - x_next) - 2.0 * lam * u_ref, np.full(K, rho1)])
        margin = np.full(K, self.delta)
        G = np.hstack([A_R @ Bd, -np.eye(K)])
        h_u = b_R - margin - A_R @ c0
        h_l = np.full(K, -1e30)
        x_l = np.concatenate([self.u_min[i], np.zeros(K)])
        x_u = np.concatenate([self.u_max[i], np.full(K, 1e30)])
        solver = piqp.DenseSolver()
        solver.settings.verbose = False
        solver.setup(np.asfortranarray(P), c, None, None, np.asfortranarray(G), h_l, h_u, x_l, x_u)
        status = solver.solve()
        if status != piqp.PIQP_SOLVED:
            return np.clip(u_ref - self._K[i] @ (x - self._x[j, i]), self.u_min[i], self.u_max[i])
        return np.clip(np.asarray(solver.result.x[:m]), self.u_min[i], self.u_max[i])


class CoordinatedPlannerPolicy(SecurePlannerPolicy):
    """:class:`SecurePlannerPolicy` that keeps the plan's crossing structure under noise.

    The policy follows the plan's trajectory on a *shared* clock ``j`` (a reference sample)
    instead of the environment's step counter.  A step ``j -> j + 1`` in which some drones'
    planned regions change (the *group*) is taken only when every drone of the group is
    **ready**: the tracking QP with the *next* region's facets as a hard CBF constraint
    (margin ``m_c``, below) is feasible for each of them.  Then all of them apply it and cross
    within that one sample -- the shared crossing instant.  Otherwise the clock holds: every
    drone tracks its current reference sample ``x_ref[j]`` (just before its facet for the group)
    with its current region's facets as a soft CBF constraint of margin ``delta``, and readiness
    is checked again at the next sample.  Steps without crossings are the parent's tracking.

    Noise bound (per sample, drone ``i``, facet normal ``n`` of the relevant region): with the
    one-step perturbation ``e = B_d w_u + w_x`` (input disturbance ``w_u``, process noise
    ``w_x``), a drone stays in its region while ``n^T e < delta`` at every sample and a ready
    group crosses together when ``n^T e < m_c`` for each of its drones, with
    ``m_c = min(delta, depth / 2)`` and ``depth`` the planned sample's depth inside the next
    region.  Gaussian noise only exceeds these with a small probability per sample
    (benchmarks/robustness.py measures the rate).

    The clock makes episodes longer than the plan by the holds: run an episode with
    :meth:`finished` (prefix and ``laps`` laps done) and :meth:`lasso_loop` (the record where
    the last lap started).
    """

    def __init__(self, *args, laps: int = 2, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.laps = int(laps)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.jj = 0  # unrolled reference clock
        self.records: list[int] = [0]  # reference clock of every record
        self.holds = 0

    @property
    def finished(self) -> bool:
        """The prefix and ``laps`` suffix laps are done (the last record ends the last lap)."""
        if self.loop is None:
            return self.jj >= self.n_samples - 1
        return self.jj >= self.prefix_samples + self.laps * self.lap_samples - 1

    def lasso_loop(self, n_records: int) -> int | None:
        """Record at which the last full lap started (see :meth:`finished`)."""
        if self.loop is None or not self.finished or n_records != len(self.records):
            return None
        start = self.prefix_samples + (self.laps - 1) * self.lap_samples
        return self.records.index(start)

    def __call__(self, observations, infos=None):
        x = self._states(observations, infos or {})
        j, j1 = self.index(self.jj), self.index(self.jj + 1)
        M = len(self.agents)
        group = [i for i in range(M) if self._regions[j1, i] != self._regions[j, i]]
        u = np.empty_like(self._u[j])
        advance = True
        if group:
            cross = {}
            for i in group:
                target_region = int(self._regions[j1, i])
                depth = self._depth(target_region, self._x[j1, i])
                res = self._qp(i, x[i], self._x[j1, i], target_region, min(self.delta, depth / 2))
                if res is None:
                    advance = False
                    break
                cross[i] = res
            if advance:
                for i in range(M):
                    u[i] = cross[i] if i in cross else self._act(i, x[i], j, j1)
        else:
            for i in range(M):
                u[i] = self._act(i, x[i], j, j1)
        if not advance:
            self.holds += 1
            for i in range(M):
                region = int(self._regions[j, i])
                u[i] = self._qp(i, x[i], self._x[j, i], region, self.delta, soft=True)
        else:
            self.jj += 1
        self.records.append(self.jj)
        self.k += 1
        if self.normalize_actions:
            u = (2.0 * u - (self.u_max + self.u_min)) / (self.u_max - self.u_min)
        return {a: u[i].astype(self.dtype) for i, a in enumerate(self.agents) if a in observations}

    def _depth(self, region: int, point: np.ndarray) -> float:
        poly = self.partition.regions[region]
        return float(np.min(np.asarray(poly.b) - np.asarray(poly.A) @ point))

    def _qp(self, i, x, target, region, margin, soft: bool = False):
        """One-step tracking QP towards ``target`` with ``region``'s facets (margin) as CBF.

        ``soft``: slack penalised (always returns an input); else the constraint is hard and
        ``None`` means infeasible (the drone is not ready).
        """
        import piqp

        self.qp_calls += 1
        dyn = self.dynamics
        Ad, Bd, cd = dyn.Ad[i], dyn.Bd[i], dyn.cd[i]
        m = Bd.shape[1]
        poly = self.partition.regions[region]
        A_R, b_R = np.asarray(poly.A, dtype=float), np.asarray(poly.b, dtype=float)
        K = A_R.shape[0]
        c0 = Ad @ x + cd
        n = m + (K if soft else 0)
        P = np.zeros((n, n))
        P[:m, :m] = 2.0 * (Bd.T @ Bd + 1e-6 * np.eye(m))
        c = np.zeros(n)
        c[:m] = 2.0 * Bd.T @ (c0 - target)
        G = A_R @ Bd
        h_u = b_R - margin - A_R @ c0
        x_l, x_u = self.u_min[i].copy(), self.u_max[i].copy()
        if soft:
            P[m:, m:] = 2.0 * 1e3 * np.eye(K)
            c[m:] = 1e2
            G = np.hstack([G, -np.eye(K)])
            x_l = np.concatenate([x_l, np.zeros(K)])
            x_u = np.concatenate([x_u, np.full(K, 1e30)])
        solver = piqp.DenseSolver()
        solver.settings.verbose = False
        solver.setup(
            np.asfortranarray(P),
            c,
            None,
            None,
            np.asfortranarray(G),
            np.full(K, -1e30),
            h_u,
            x_l,
            x_u,
        )
        status = solver.solve()
        if status != piqp.PIQP_SOLVED:
            if soft:
                return np.clip(target - c0, self.u_min[i], self.u_max[i])
            return None
        out = np.clip(np.asarray(solver.result.x[:m]), self.u_min[i], self.u_max[i])
        if not soft and np.any(G @ out > h_u + 1e-9):
            return None
        return out
