"""One step of the secure product: is a global region move allowed, Type-B secure, Type-A alive?

The planner's secure construction (paper Sec. 4.1) keeps the real drones in the Type-B gWTS and
the intruder's copy component non-empty.  :class:`SecureProduct` holds the tables this needs,
built from the drones' WTSs, and answers the one question both the low-level security shield
(:mod:`secmarl.rl.shield`) and the option-level learner (:mod:`secmarl.rl.options`) ask before a
global move ``regions -> target``:

* every drone's move is a move of the abstraction (a WTS transition between regions that are
  equal or share a facet, :func:`secmarl.envs._moves.allowed_moves`);
* Type-B (Definition 6): no drone in a secret region without another drone sharing its
  observation;
* Type-A (Definition 5): every drone's set of copy states stays non-empty after the step
  (the forward estimator of :mod:`secmarl.envs.intruder`).

A move that changes no region is no step of Definition 7 and always passes.

Examples
--------
>>> from secmarl.rl.factory import scenario_and_wts
>>> sc, wts = scenario_and_wts("two_drones")
>>> from secmarl.geometry.partition import partition_of
>>> sp = SecureProduct(partition_of(sc), wts)
>>> q = {name: k for k, name in enumerate(wts[0].states)}
>>> start = np.array([q["q4"], q["q4"]])
>>> copies = sp.initial_copies(start)
>>> bool(sp.safe(start, copies, np.array([q["q4"], q["q6"]])))
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["SecureProduct"]


class SecureProduct:
    """Tables of the secure product for one step check (see the module docstring).

    Parameters
    ----------
    partition
        The workspace partition (for the facet adjacency of the moves).
    wts
        One WTS per drone over the partition's regions.

    Attributes
    ----------
    moves : numpy.ndarray
        ``moves[i, a, b]``: drone ``i`` may go ``a -> b`` in one step (shape ``(M, p, p)``).
    """

    def __init__(self, partition: Any, wts: Sequence[Any]) -> None:
        from secmarl.envs._moves import allowed_moves

        self.wts = tuple(wts)
        p = len(partition.regions)
        self.moves = allowed_moves(partition, self.wts)
        self._trans = np.zeros((len(self.wts), p, p), dtype=bool)
        for i, w in enumerate(self.wts):
            for tr in w.transitions:
                self._trans[i, tr.source, tr.target] = True
        symbols = {
            s: k for k, s in enumerate(sorted({o for w in self.wts for o in w.observations}))
        }
        self._obs = np.array([[symbols[s] for s in w.observations] for w in self.wts])
        self._secret = np.array([w.secret for w in self.wts], dtype=bool)
        self._initial = np.zeros((len(self.wts), p), dtype=bool)
        for i, w in enumerate(self.wts):
            self._initial[i, list(w.initial)] = True

    def _compatible(self, i: int, r: int) -> np.ndarray:
        """Copy states of drone ``i`` that may stand for its real region ``r``."""
        ok = self._obs[i] == self._obs[i, r]
        if self._secret[i, r]:
            ok = ok & ~self._secret[i]
        return ok

    def initial_copies(self, regions: np.ndarray) -> np.ndarray:
        """The copy sets at the start, ``(M, p)`` boolean."""
        return np.stack(
            [self._initial[i] & self._compatible(i, int(r)) for i, r in enumerate(regions)]
        )

    def type_b(self, regions: np.ndarray) -> bool:
        """Definition 6 at one global state."""
        for i, r in enumerate(regions):
            if self._secret[i, r] and not any(
                k != i and self._obs[k, regions[k]] == self._obs[i, r] for k in range(len(regions))
            ):
                return False
        return True

    def advance(self, copies: np.ndarray, regions: np.ndarray) -> np.ndarray:
        """The copy sets after a step into ``regions``."""
        return np.stack(
            [
                (copies[i] @ self._trans[i]) & self._compatible(i, int(r))
                for i, r in enumerate(regions)
            ]
        )

    def safe(self, regions: np.ndarray, copies: np.ndarray, target: np.ndarray) -> bool:
        """Whether the global move ``regions -> target`` stays in the secure product."""
        target = np.asarray(target)
        if (target < 0).any():
            return False
        if np.array_equal(target, regions):
            return True
        idx = np.arange(len(target))
        if not self.moves[idx, regions, target].all():
            return False
        return self.type_b(target) and bool(self.advance(copies, target).any(axis=1).all())
