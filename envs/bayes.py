"""The Bayes-optimal policy-aware intruder of the security game (issue 21).

The possibilistic observer (:mod:`secmarl.envs.belief`) knows the drones' transition systems;
this one also knows their *policy*: a finite mixture of lassos ``{(p_j, r_j)}`` (a randomised
secure plan of :func:`secmarl.plan.opacity.opacity_plan`, or the deterministic plan as a
mixture of one run), flown by :class:`~secmarl.envs.reference.SecurePlannerPolicy`.  For each
run it knows the planned trajectory (the QP segments, :func:`secmarl.trajectory.plan_trajectory`)
and so the region, the observation symbol and the secret flag of every drone at every sample.
After the symbols ``s(0..k)`` of the samples so far it holds the exact posterior over the runs,

    P(r_j | s(0..k))  proportional to  p_j * prod_t L(s(t) | symbols of r_j at sample t)

(``L`` is 1 or 0 without observation noise; with the game's ``observation_noise = eta`` a drone's
symbol is replaced by a uniform one of the ``K`` symbols, so ``L = (1 - eta) [s = s'] + eta / K``
per drone), and its posterior that drone ``i`` is in a secret region *now*,
``P(q_i(k) in Q_S^i | s(0..k))`` (:meth:`BayesIntruder.posterior`).  It guesses "secret" when
that maximises the expected score of the guess: ``posterior * detection_reward > (1 - posterior)
* false_alarm_cost`` (with the default unit scores: posterior above 1/2).

**What it sees.**  The symbols of every sample and the clock (the sample index since the reset:
it knows the policy, hence the timing of its steps).  With ``switches=True`` it also conditions
on the game's discrete-step flag (some drone switched region at this sample), which the
intruder agent observes too; a switch between two regions of the same symbol is then visible,
which Definitions 5-7 and the default bound of docs/opacity.md do not hide (plans made with
``observe_switches=True`` do).

**Why its posterior is the bounded one.**  Every move of the abstraction crosses its facet at
the same sample of the step (``control.crossing``), and self-loops stay; so the symbols of the
samples of plan step ``s`` are those of ``q(s)`` before that sample and of ``q(s+1)`` from it
on, for every run alike.  The symbols seen up to sample ``k`` are therefore a function of the
step observations ``o(0..s)`` (or ``o(0..s+1)``), and the posterior at sample ``k`` is the
step posterior of :mod:`secmarl.security.posterior` at that step: at most ``theta`` for a
theta-opaque policy.  With ``switches=True`` the flags seen are the step flags
``[q(s+1) != q(s)]`` (the crossing sample of every move of a step is the same), so the bound
holds against a plan made with ``observe_switches=True``
(``secmarl.security.posterior.posterior(..., switches=True)``), and not against the others.

Examples
--------
>>> from secmarl.abstraction import build_wts
>>> from secmarl.envs.belief import intruder_model
>>> from secmarl.scenario import load_scenario
>>> sc = load_scenario("two_drones")
>>> wts = build_wts(sc)
>>> bayes = BayesIntruder(sc, wts, intruder_model(wts))
>>> bayes.reset(bayes.expected_symbols(0))
>>> bayes.posterior()  # the deterministic plan: the intruder knows the run
[0.0, 0.0]
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from types import SimpleNamespace
from typing import Any

import numpy as np

from secmarl.errors import InputError

__all__ = ["BayesIntruder", "policy_runs", "sample_regions"]


def policy_runs(policy: Any, scenario: Any, wts: Sequence[Any]) -> list[tuple[Fraction, Any]]:
    """``[(probability, plan-like run), ...]`` of a policy given to the Bayes intruder.

    ``policy``: ``None`` (the scenario's deterministic plan, :func:`secmarl.plan.plan` with
    its task's security), a :class:`~secmarl.plan.result.Plan`, an
    :class:`~secmarl.plan.opacity.OpacityPlan`, or a mixture ``[(p, (prefix, suffix)), ...]``
    of region-index lassos (as :mod:`secmarl.security.posterior` reads it).
    """
    from secmarl.plan.opacity import OpacityPlan, run_plan
    from secmarl.plan.result import Plan

    if policy is None:
        from secmarl.plan import plan

        policy = plan(scenario, wts=wts)
    if isinstance(policy, Plan):
        return [(Fraction(1), policy)]
    if isinstance(policy, OpacityPlan):
        return [(r.probability, run_plan(policy, j, wts)) for j, r in enumerate(policy.runs)]
    try:
        runs = [
            (Fraction(p), SimpleNamespace(prefix=tuple(pre), suffix=tuple(suf)))
            for p, (pre, suf) in policy
        ]
    except (TypeError, ValueError):
        raise InputError(
            "must be None, a Plan, an OpacityPlan or a mixture [(p, (prefix, suffix)), ...]",
            field="policy",
        ) from None
    total = sum(p for p, _ in runs)
    if not runs or abs(float(total) - 1.0) > 1e-9 or any(p < 0 for p, _ in runs):
        raise InputError("the probabilities must be >= 0 and sum to 1", field="policy")
    return [(p / total, r) for p, r in runs]


def sample_regions(run: Any, wts: Sequence[Any], partition: Any) -> tuple[np.ndarray, int | None]:
    """The planned region of every drone at every sample of ``run`` (one prefix and one lap,
    as :class:`~secmarl.envs.reference.SecurePlannerPolicy` flies it) and the lap's first
    sample."""
    from secmarl.envs._moves import _Locator
    from secmarl.trajectory import plan_trajectory

    plan = SimpleNamespace(prefix=run.prefix, suffix=run.suffix, copy_prefix=None, copy_suffix=None)
    tr = plan_trajectory(plan, wts, laps=1)
    locate = _Locator(partition)
    regions = np.empty(tr.x.shape[:2], dtype=np.int64)
    prev = None
    for k in range(tr.x.shape[0]):
        prev = regions[k] = locate(tr.x[k], prev)
    return regions, tr.loop


class BayesIntruder:
    """The exact policy-aware observer (module docstring); ``reset``, then ``step`` per sample.

    Parameters
    ----------
    scenario, wts
        The geometric scenario and its WTSs.
    model : IntruderModel
        The game's symbol vocabulary and secret table (:func:`~secmarl.envs.belief.intruder_model`).
    policy
        See :func:`policy_runs` (default: the deterministic plan).
    noise : float
        The game's ``observation_noise`` (the likelihood above).
    switches : bool
        Also condition on the discrete-step flag.
    """

    def __init__(
        self,
        scenario: Any,
        wts: Sequence[Any],
        model: Any,
        policy: Any = None,
        *,
        noise: float = 0.0,
        switches: bool = False,
    ) -> None:
        from secmarl.geometry import partition_of

        self.model = model
        self.noise = float(noise)
        self.switches = bool(switches)
        partition = partition_of(scenario)
        runs = policy_runs(policy, scenario, wts)
        self.prior = [p if self.noise == 0 else float(p) for p, _ in runs]
        self.runs = [r for _, r in runs]
        self._regions, self._loops = [], []
        for r in self.runs:
            regions, loop = sample_regions(r, wts, partition)
            self._regions.append(regions)
            self._loops.append(loop)
        self._symbols = [np.stack([model.symbols_of(row) for row in reg]) for reg in self._regions]
        self.weights: list = list(self.prior)
        self.k = 0
        self.max_posterior = [0.0] * len(model.agents)
        self.off_policy_at: int | None = None

    # ------------------------------------------------------------------ the clock
    def _index(self, j: int, k: int) -> int:
        n, loop = self._regions[j].shape[0], self._loops[j]
        if k < n:
            return k
        return n - 1 if loop is None else loop + (k - loop) % (n - loop)

    def expected_symbols(self, k: int, run: int = 0) -> np.ndarray:
        """The symbols run ``run`` shows at sample ``k``."""
        return self._symbols[run][self._index(run, k)]

    def region(self, j: int, k: int) -> np.ndarray:
        """Run ``j``'s planned regions at sample ``k``."""
        return self._regions[j][self._index(j, k)]

    # ------------------------------------------------------------------ updates
    def reset(self, seen: Sequence[int]) -> None:
        """A new episode; ``seen``: the symbol indices of sample 0."""
        self.weights = list(self.prior)
        self.k = 0
        self.max_posterior = [0.0] * len(self.model.agents)
        self.off_policy_at = None
        self._update(np.asarray(seen), None)

    def step(self, seen: Sequence[int], switched: bool) -> None:
        """The next sample: its symbol indices and whether some drone switched region."""
        self.k += 1
        self._update(np.asarray(seen), bool(switched))

    def _update(self, seen: np.ndarray, switched: bool | None) -> None:
        K = len(self.model.symbols)
        for j, w in enumerate(self.weights):
            if w == 0:
                continue
            pred = self.expected_symbols(self.k, j)
            if switched is not None and self.switches:
                moved = bool((self.region(j, self.k) != self.region(j, self.k - 1)).any())
                if moved != switched:
                    self.weights[j] = 0 * w
                    continue
            if self.noise == 0:
                if not np.array_equal(pred, seen):
                    self.weights[j] = 0 * w
                continue
            lik = np.where(pred < 0, (pred == seen).astype(float), self.noise / K)
            lik = lik + np.where((pred >= 0) & (pred == seen), 1.0 - self.noise, 0.0)
            self.weights[j] = w * float(np.prod(lik))
        total = sum(self.weights)
        if total > 0 and self.noise > 0:  # renormalised (floats would underflow)
            self.weights = [w / total for w in self.weights]
        post = self.posterior()
        if post is None:
            if self.off_policy_at is None:
                self.off_policy_at = self.k
            return
        self.max_posterior = [max(a, b) for a, b in zip(self.max_posterior, post, strict=True)]

    # ------------------------------------------------------------------ beliefs
    def _exact_posterior(self) -> list | None:
        total = sum(self.weights)
        if total == 0:
            return None
        M = len(self.model.agents)
        out = []
        for i in range(M):
            mass = sum(
                (
                    w
                    for j, w in enumerate(self.weights)
                    if w and self.model.secret[i, self.region(j, self.k)[i]]
                ),
                0 * total,
            )
            out.append(mass / total)
        return out

    def posterior(self) -> list[float] | None:
        """Per drone, ``P(in a secret region now | symbols so far)``; ``None`` off the policy
        (no run of positive probability explains the symbols)."""
        post = self._exact_posterior()
        return None if post is None else [float(p) for p in post]

    def region_posterior(self) -> np.ndarray | None:
        """``P(q_i(k) = q | symbols so far)``, shape ``(M, p)``; ``None`` off the policy."""
        total = float(sum(self.weights))
        if total == 0:
            return None
        M, p = len(self.model.agents), len(self.model.states)
        out = np.zeros((M, p))
        for j, w in enumerate(self.weights):
            if w:
                out[np.arange(M), self.region(j, self.k)] += float(w) / total
        return out

    def guess_secret(self, detection_reward: float, false_alarm_cost: float) -> np.ndarray:
        """1 for drone ``i`` when ``posterior * reward > (1 - posterior) * cost``."""
        post = self._exact_posterior()
        M = len(self.model.agents)
        if post is None:
            return np.zeros(M, dtype=np.int64)
        r, c = Fraction(detection_reward), Fraction(false_alarm_cost)
        if self.noise > 0:
            r, c = float(r), float(c)
        return np.array([int(p * r > (1 - p) * c) for p in post], dtype=np.int64)

    def guess_region(self, detection_reward: float, false_alarm_cost: float) -> np.ndarray:
        """Per drone the region whose naming scores best in expectation (a secret region ``q``
        scores ``P(q) reward - (1 - P(q)) cost``; naming a non-secret one cannot gain), or
        ``p`` (no guess) when no naming has a positive expected score."""
        dist = self.region_posterior()
        M, p = len(self.model.agents), len(self.model.states)
        out = np.full(M, p, dtype=np.int64)
        if dist is None:
            return out
        value = dist * detection_reward - (1.0 - dist) * false_alarm_cost
        value = np.where(self.model.secret, value, -np.inf)
        best = value.argmax(axis=1)
        ok = value[np.arange(M), best] > 0
        out[ok] = best[ok]
        return out
