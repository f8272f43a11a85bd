"""The possibilistic intruder: what an observer of the drones' observation symbols can know.

The intruder of the paper (Section 3.1) knows every drone's transition system and sees, at every
discrete step of the path (Definition 7), each drone's observation symbol ``H_i(q)``.  Its
*belief* about drone ``i`` after the observations ``o_0 .. o_k`` is the set of states in which a
path of the drone's WTS with exactly those observations can end::

    B_0 = {q in Q_0 : H(q) = o_0}
    B_k = {q' : q -> q' for some q in B_{k-1}, H(q') = o_k}

(the gWTS is the synchronous product of the drones' WTSs, so the belief about the global state is
the product of the per-drone beliefs).  :class:`PossibilisticIntruder` tracks it forward and
declares, per drone,

* **now** (``sure_secret``): every state of ``B_k`` is secret, i.e. the intruder is certain that
  the drone is in a secret region at this step.  This is the optimal "in a secret region now"
  guess: it is never wrong (no false alarm without observation noise) and no sound observer can
  detect earlier;
* **visited** (``sure_visited``): every observation-consistent path has visited a secret region,
  i.e. the intruder is certain that the drone *has been* in a secret region (tracked as a belief
  over ``(state, visited)`` pairs).

Relation to Type-A security (Definition 5).  Let ``C_k`` be the verifier's copy set (the
consistent states reachable by a copy path that is non-secret at every step at which the real
drone is secret; Type-A fails at the first ``k`` with ``C_k`` empty).  Then, for every real path,

    first "visited" detection  <=  first Type-A failure  <=  first "now" detection

(``C_k`` subset of ``B_k``; an empty ``C_k`` means every consistent path shares a secret step
with the real one, so every consistent path visited a secret).  Hence a Type-A secure path is
never detected "now" and an insecure one is detected "visited" no later than the verifier's
failing step; when the secret's observation symbol is shared by no non-secret state reachable in
the same way (the common case, and the case study's) the three steps coincide.  The tests check
this sandwich against a brute-force enumeration of paths.

Knowing the task (``knows_task=True`` in the environment) the intruder also discards states that
violate the task's safety conjuncts ``G !p`` (``p`` an atomic proposition, a disjunction of them,
or a negated conjunction thereof), as an intruder who knows the drones obey ``G !obs`` would
discard a copy through the obstacle.

With observation noise the belief can become empty (no path explains the symbols seen); the
intruder then restarts from every state with the current symbol and counts the restart in
``inconsistencies`` (it is no longer optimal; the possibilistic notion has no noise model).

Examples
--------
>>> from secmarl.abstraction import build_wts
>>> from secmarl.scenario import load_scenario
>>> wts = build_wts(load_scenario("example1"))
>>> intruder = PossibilisticIntruder(intruder_model(wts))
>>> names = intruder.model.states
>>> intruder.reset(intruder.model.symbols_of([names.index("A"), names.index("B")]))
>>> [[names[q] for q in np.flatnonzero(b)] for b in intruder.belief]  # A, F: y1; B, E: y2
[['A', 'F'], ['B', 'E']]
>>> intruder.sure_secret.tolist()  # A and F are secret; E is not
[True, False]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from secmarl.abstraction.wts import WTS
from secmarl.ltl.formula import lnot
from secmarl.ltl.labels import split_proposition

__all__ = ["IntruderModel", "intruder_model", "PossibilisticIntruder", "safety_exclusions"]


@dataclass(frozen=True, eq=False)
class IntruderModel:
    """What the intruder knows of the drones: transitions, observations, secrets.

    Attributes
    ----------
    agents : tuple[str, ...]
        Drone names, in scenario order.
    states : tuple[str, ...]
        Region names (every drone's WTS has the same state list).
    symbols : tuple[str, ...]
        The observation-symbol vocabulary (sorted), shared by all drones.
    trans : ndarray, shape (M, p, p), bool
        ``trans[i, q, q']``: ``q -> q'`` is a transition of drone ``i``'s WTS.
    obs : ndarray, shape (M, p), int
        ``obs[i, q]``: index into ``symbols`` of ``H_i(q)``.
    secret : ndarray, shape (M, p), bool
    initial : ndarray, shape (M, p), bool
    excluded : ndarray, shape (M, p), bool
        States the intruder rules out (task knowledge; all False by default).
    """

    agents: tuple[str, ...]
    states: tuple[str, ...]
    symbols: tuple[str, ...]
    trans: np.ndarray
    obs: np.ndarray
    secret: np.ndarray
    initial: np.ndarray
    excluded: np.ndarray

    def symbols_of(self, regions: Sequence[int]) -> np.ndarray:
        """Symbol index of each drone in ``regions`` (``-1`` for a region index ``< 0``)."""
        r = np.asarray(regions, dtype=np.int64)
        out = np.full(len(self.agents), -1, dtype=np.int64)
        ok = r >= 0
        out[ok] = self.obs[np.flatnonzero(ok), r[ok]]
        return out


def intruder_model(wts: Sequence[WTS], *, task: str | None = None) -> IntruderModel:
    """Build the intruder's model from the drones' WTSs (and, optionally, the task it knows).

    Parameters
    ----------
    wts
        One WTS per drone (``secmarl.abstraction.build_wts``).
    task
        An LTL formula whose safety conjuncts the intruder assumes the drones obey (see
        :func:`safety_exclusions`); ``None`` for the paper's intruder.
    """
    wts = tuple(wts)
    if not wts:
        raise ValueError("intruder_model needs at least one WTS")
    states = tuple(wts[0].states)
    for w in wts:
        if tuple(w.states) != states:
            raise ValueError(f"WTS of {w.agent} has states {w.states}, expected {states}")
    symbols = tuple(sorted({o for w in wts for o in w.observations}))
    sid = {s: k for k, s in enumerate(symbols)}
    M, p = len(wts), len(states)
    trans = np.zeros((M, p, p), dtype=bool)
    for i, w in enumerate(wts):
        for tr in w.transitions:
            trans[i, tr.source, tr.target] = True
    obs = np.array([[sid[o] for o in w.observations] for w in wts], dtype=np.int64)
    secret = np.array([w.secret for w in wts], dtype=bool)
    initial = np.zeros((M, p), dtype=bool)
    for i, w in enumerate(wts):
        initial[i, list(w.initial)] = True
    excluded = np.zeros((M, p), dtype=bool)
    if task is not None:
        excluded = safety_exclusions(task, [w.labels for w in wts])
    return IntruderModel(
        tuple(w.agent for w in wts), states, symbols, trans, obs, secret, initial, excluded
    )


def safety_exclusions(task: str | Any, labels: Sequence[Sequence[frozenset[str]]]) -> np.ndarray:
    """Regions each drone can never be in if it satisfies the task's ``G !p`` conjuncts.

    Supported fragment: top-level conjuncts ``G !a``, ``G !(a | b | ...)`` and
    ``G (!a & !b ...)`` with atomic propositions ``label_k`` (drone ``k``, 1-based) or a bare
    ``label`` (every drone).  Other conjuncts are ignored (they exclude no single region).

    Examples
    --------
    >>> lab = [[frozenset(), frozenset({"obs"})], [frozenset(), frozenset({"obs"})]]
    >>> safety_exclusions("G F a_1 & G !obs_2", lab).tolist()
    [[False, False], [False, True]]
    """
    from secmarl.ltl import parse

    f = parse(task) if isinstance(task, str) else task
    M = len(labels)
    p = len(labels[0]) if M else 0
    out = np.zeros((M, p), dtype=bool)
    stack = [f]
    while stack:
        g = stack.pop()
        if g.op == "and":
            stack.extend(g.args)
            continue
        if g.op != "G":
            continue
        for name in _forbidden_aps(g.args[0]):
            label, k = split_proposition(name)
            drones = range(M) if k is None else [k - 1] if 1 <= k <= M else []
            for i in drones:
                for q in range(p):
                    if label in labels[i][q]:
                        out[i, q] = True
    return out


def _forbidden_aps(body: Any) -> list[str]:
    """The APs ``a`` such that ``body`` implies ``!a`` (``!a``, ``!(a|b)``, ``!a & !b``)."""
    if body.op == "not":
        inner = body.args[0]
        if inner.op == "ap":
            return [inner.name]
        if inner.op == "or":
            out: list[str] = []
            for arg in inner.args:
                if arg.op != "ap" and arg.op != "or":
                    return []
                out += _forbidden_aps(lnot(arg))
            return out
        return []
    if body.op == "and":
        return [a for arg in body.args for a in _forbidden_aps(arg)]
    return []


class PossibilisticIntruder:
    """Forward belief tracker of the possibilistic intruder (module docstring).

    Parameters
    ----------
    model
        The intruder's model (:func:`intruder_model`).
    """

    def __init__(self, model: IntruderModel) -> None:
        self.model = model
        M, p = model.obs.shape
        self._allowed = ~model.excluded
        self.belief = np.zeros((M, p), dtype=bool)
        self._visited = np.zeros((M, p), dtype=bool)  # (q, visited=True) consistent
        self._fresh = np.zeros((M, p), dtype=bool)  # (q, visited=False) consistent
        self.inconsistencies = np.zeros(M, dtype=np.int64)
        self.steps = 0

    # ------------------------------------------------------------------ verdicts
    @property
    def sure_secret(self) -> np.ndarray:
        """Per drone: the belief is non-empty and every state in it is secret."""
        nonempty = self.belief.any(axis=1)
        return nonempty & ~(self.belief & ~self.model.secret).any(axis=1)

    @property
    def sure_visited(self) -> np.ndarray:
        """Per drone: every consistent path has visited a secret region."""
        return self.belief.any(axis=1) & ~self._fresh.any(axis=1)

    def guess_region(self) -> np.ndarray:
        """Per drone: the region index when the belief is one secret region, else ``-1``."""
        one = self.belief.sum(axis=1) == 1
        r = self.belief.argmax(axis=1)
        ok = one & self.model.secret[np.arange(len(r)), r]
        return np.where(ok, r, -1)

    # ------------------------------------------------------------------ updates
    def reset(self, symbols: Sequence[int]) -> None:
        """Start from the initial observations (symbol indices, ``-1`` = not observed)."""
        self.steps = 0
        self.inconsistencies[:] = 0
        m = self.model
        match = self._match(symbols)
        self.belief = m.initial & match & self._allowed
        self._visited = self.belief & m.secret
        self._fresh = self.belief & ~m.secret
        self._repair(match)

    def update(self, symbols: Sequence[int]) -> None:
        """One discrete step: every drone moved along a WTS transition (self-loops included)."""
        self.steps += 1
        m = self.model
        match = self._match(symbols) & self._allowed
        vis = np.einsum("ip,ipq->iq", self._visited, m.trans) > 0
        fresh = np.einsum("ip,ipq->iq", self._fresh, m.trans) > 0
        vis = (vis | (fresh & m.secret)) & match
        fresh = fresh & ~m.secret & match
        self._visited, self._fresh = vis, fresh
        self.belief = vis | fresh
        self._repair(match)

    def _match(self, symbols: Sequence[int]) -> np.ndarray:
        s = np.asarray(symbols, dtype=np.int64).reshape(-1, 1)
        return (self.model.obs == s) | (s < 0)

    def _repair(self, match: np.ndarray) -> None:
        """Restart drones whose belief became empty (noise or an invalid move)."""
        empty = ~self.belief.any(axis=1)
        if not empty.any():
            return
        self.inconsistencies += empty
        restart = match & self._allowed & empty[:, None]
        self.belief = self.belief | restart
        self._fresh = self._fresh | restart  # never claim "visited" after a restart
