"""A security shield: the smallest change of a policy's inputs that keeps the run secure.

:class:`SecurityShield` wraps the intruder-wrapped parallel environment
(:func:`secmarl.rl.factory.make_parallel_env`) as an action filter built from the secure
construction of the planner (paper Sec. 4.1): the real component of the secure product lives in
the Type-B gWTS and the intruder's copy component must stay non-empty.  Before every control
period it predicts, with the environment's own noise-free dynamics, physics and point location,
the global region state the inputs lead to.  If the drones would switch regions and the new
global state

* is no move of the abstraction (a WTS transition between regions sharing a facet), or
* violates Type-B (Definition 6: a drone in a secret region with no other drone sharing its
  observation), or
* empties some drone's set of Type-A copy states (Definition 5, the forward estimator of
  :mod:`secmarl.envs.intruder`),

then the shield *holds* a smallest set of the switching drones in their regions (subsets tried
by size, so a safe part of a joint move still happens).  A held drone's input is the solution of
the region-invariance QP of the sampled-data controller (:mod:`secmarl.abstraction.feasibility`'s
constraint for a self-loop): ``min |u - u_policy|^2 + rho |s|^2`` subject to ``A_R (A_d x + B_d u +
c_d) <= b_R`` (hard), ``<= b_R - delta + s`` (soft margin), ``u`` in the input box.  Held drones
stay in their region, so the global state does not change and stays secure.

Guarantee: in the noise-free environment every step keeps the run a run of the abstraction that
is Type-B secure with non-empty copy sets, so the verifier finds every shielded log Type-A and
Type-B secure on its finite prefix (tested with random policies).  With process noise or input
disturbance the prediction is nominal and the guarantee is lost (the shield still filters).
``infos[agent]["shield"]``: ``held`` (this drone was held this step), ``interventions`` (steps
with any hold so far) and ``failed`` (steps where no hold kept the state; 0 in the noise-free
case study).

Examples
--------
>>> from secmarl.rl.factory import EnvConfig, make_parallel_env
>>> env = make_parallel_env(EnvConfig(shield=True))
>>> obs, infos = env.reset(seed=0)
>>> infos[env.possible_agents[0]]["shield"]
{'held': False, 'interventions': 0, 'failed': 0}
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

__all__ = ["SecurityShield"]


class SecurityShield(BaseParallelWrapper):
    """Action filter keeping the run in the secure product (see the module docstring).

    Parameters
    ----------
    env
        A parallel ``secure_drones_v0`` environment (optionally inside the intruder wrapper).
    wts
        The drones' WTSs (default: built from the scenario).
    delta
        Soft margin from the facets kept by the invariance QP.
    """

    def __init__(self, env: Any, wts: Sequence[Any] | None = None, delta: float = 0.05) -> None:
        super().__init__(env)
        from secmarl.rl.secure_product import SecureProduct

        base = env.unwrapped
        if wts is None:
            from secmarl.abstraction import build_wts

            wts = build_wts(base.scenario)
        self.wts = tuple(wts)
        self.delta = float(delta)
        self._base = base
        self._agents = tuple(base.possible_agents)
        p = len(base.region_names)
        self._product = SecureProduct(base.partition, self.wts)
        self._copies = np.zeros((len(self.wts), p), dtype=bool)
        self._regions = np.zeros(len(self.wts), dtype=np.int64)
        self.interventions = 0
        self.failures = 0
        self._held = np.zeros(len(self.wts), dtype=bool)

    # ------------------------------------------------------------------ security of a state
    def _advance(self, regions: np.ndarray) -> np.ndarray:
        return self._product.advance(self._copies, regions)

    def _safe(self, regions: np.ndarray) -> bool:
        return self._product.safe(self._regions, self._copies, regions)

    # ------------------------------------------------------------------ prediction and QP
    def _predict(self, u: np.ndarray) -> np.ndarray:
        b = self._base
        target = b.dynamics.step(b.x, u)
        x = b.physics.move(b.x, target, b.dt).x
        return b._locate(x, b.regions)

    def _hold(self, i: int, u: np.ndarray) -> np.ndarray:
        import piqp

        b = self._base
        Ad, Bd, cd = b.dynamics.Ad[i], b.dynamics.Bd[i], b.dynamics.cd[i]
        m = Bd.shape[1]
        region = b.partition.regions[int(self._regions[i])]
        A_R, b_R = np.asarray(region.A, dtype=float), np.asarray(region.b, dtype=float)
        K = A_R.shape[0]
        c0 = Ad @ b.x[i] + cd
        rho = 1e3
        P = np.zeros((m + K, m + K))
        P[:m, :m] = 2.0 * np.eye(m)
        P[m:, m:] = 2.0 * rho * np.eye(K)
        c = np.concatenate([-2.0 * u, np.zeros(K)])
        G = np.vstack([np.hstack([A_R @ Bd, -np.eye(K)]), np.hstack([A_R @ Bd, np.zeros((K, K))])])
        h_u = np.concatenate([b_R - self.delta - A_R @ c0, b_R - A_R @ c0])
        h_l = np.full(2 * K, -1e30)
        x_l = np.concatenate([b.u_min[i], np.zeros(K)])
        x_u = np.concatenate([b.u_max[i], np.full(K, 1e30)])
        solver = piqp.DenseSolver()
        solver.settings.verbose = False
        solver.setup(np.asfortranarray(P), c, None, None, np.asfortranarray(G), h_l, h_u, x_l, x_u)
        if solver.solve() == piqp.PIQP_SOLVED:
            return np.clip(np.asarray(solver.result.x[:m]), b.u_min[i], b.u_max[i])
        # no input keeps the drone inside for sure: the one that best stays where it is
        stay = np.linalg.lstsq(Bd, b.x[i] - c0, rcond=None)[0]
        return np.clip(stay, b.u_min[i], b.u_max[i])

    def filter(self, actions: dict[str, Any]) -> dict[str, np.ndarray]:
        """The shielded inputs for ``actions`` (raw inputs, as the inner environment takes)."""
        b = self._base
        self._held = np.zeros(len(self._agents), dtype=bool)
        u = np.zeros((len(self._agents), b.m))
        for i, a in enumerate(self._agents):
            if a in actions:
                u[i] = np.asarray(actions[a], dtype=float).reshape(b.m)
        if b.normalize_actions:
            u = b._u_mid + b._u_half * np.clip(u, -1.0, 1.0)
        u = np.clip(u, b.u_min, b.u_max)
        nxt = self._predict(u)
        if not self._safe(nxt):
            switching = [i for i in range(len(u)) if nxt[i] != self._regions[i]]
            done = False
            for size in range(1, len(switching) + 1):
                for held in itertools.combinations(switching, size):
                    trial = nxt.copy()
                    trial[list(held)] = self._regions[list(held)]
                    if not self._safe(trial):
                        continue
                    v = u.copy()
                    for i in held:
                        v[i] = self._hold(i, u[i])
                    if self._safe(self._predict(v)):
                        u, done = v, True
                        self._held[list(held)] = True
                        break
                if done:
                    break
            self.interventions += 1
            if not done:  # hold every switching drone (no change of the global state)
                for i in switching:
                    u[i] = self._hold(i, u[i])
                    self._held[i] = True
                self.failures += not self._safe(self._predict(u))
        if b.normalize_actions:
            u = (u - b._u_mid) / np.where(b._u_half > 0, b._u_half, 1.0)
        return {a: u[i] for i, a in enumerate(self._agents) if a in actions}

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self._regions = np.array(self._base.regions, dtype=np.int64)
        self._copies = self._product.initial_copies(self._regions)
        self.interventions = self.failures = 0
        self._held[:] = False
        return observations, self._infos(infos)

    def step(self, actions):
        safe = self.filter(actions)
        observations, rewards, terms, truncs, infos = self.env.step(safe)
        regions = np.array(self._base.regions, dtype=np.int64)
        if (regions >= 0).all() and not np.array_equal(regions, self._regions):
            self._copies = self._advance(regions)
            self._regions = regions
        return observations, rewards, terms, truncs, self._infos(infos)

    def _infos(self, infos: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        out = {}
        for i, a in enumerate(self._agents):
            if a in infos:
                info = dict(infos[a])
                info["shield"] = {
                    "held": bool(self._held[i]),
                    "interventions": int(self.interventions),
                    "failed": int(self.failures),
                }
                out[a] = info
        return out
