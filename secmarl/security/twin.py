"""Twin-gWTS and Secure Twin-gWTS (paper Defs. 8-9) and the secure graph of each security kind.

* :func:`twin_wts` -- Definition 8: states are pairs ``(q1, q2)`` of global states with
  ``H_g(q1) = H_g(q2)`` (``q1`` the *real*, ``q2`` the *copy* state); a twin transition moves both
  components along ``->_g`` and keeps the observations equal; its weight is ``w_g(q1, q1')``:
  copy moves cost nothing; the label is the real state's.
* :func:`secure_twin` -- Definition 9: drop every twin state in which some agent's real and copy
  states are both secret.
* :func:`secure_system` -- the graph the planner searches for a security kind: ``T_g`` (none),
  ``T_g^B`` (B), ``V_s`` over ``T_g`` (A), and for A/B the Twin built "on top of" ``T_g^B``
  (Sec. 4.1).

For A/B the *real* component ranges over ``T_g^B`` and the *copy* component over ``T_g``.
Definition 5 quantifies the copy path over ``Path(T_g)`` and Proposition 2 (completeness) needs
exactly that; building both components from ``T_g^B`` would also force the copy to be Type-B
secure, which the definitions do not ask for and which can lose secure plans.  Pass
``copy=type_b_wts(g)`` to :func:`twin_wts` for that stricter reading.

Examples
--------
>>> from secmarl.abstraction.wts import WTS, Transition
>>> w = WTS(agent="a", states=("A", "B"), initial=(0, 1),
...         transitions=(Transition(0, 1, 1.0), Transition(1, 0, 1.0)),
...         labels=(frozenset(), frozenset()), observations=("y", "y"),
...         secret=(False, True))
>>> from secmarl.abstraction.gwts import global_wts
>>> vs = secure_twin(twin_wts(global_wts([w])))
>>> vs.states                     # ((1,), (1,)) is gone: the agent is secret in both
(((0,), (0,)), ((0,), (1,)), ((1,), (0,)))
>>> vs.edges[((0,), (1,))]
((((1,), (0,)), 1.0),)
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

from secmarl.abstraction.gwts import GlobalState, GlobalWTS, global_wts, observation
from secmarl.abstraction.wts import WTS
from secmarl.scenario.model import SECURITY_KINDS  # the kinds of [task] security, named once
from secmarl.security.type_b import is_type_b, type_b_wts

__all__ = [
    "TwinState",
    "TwinWTS",
    "twin_wts",
    "secure_twin",
    "secure_system",
    "initial_problem",
    "SECURITY_KINDS",
]

TwinState = tuple[GlobalState, GlobalState]
"""``(real global state, copy global state)``."""


@dataclass(frozen=True)
class TwinWTS:
    """A Twin-gWTS ``V`` (Def. 8) or Secure Twin-gWTS ``V_s`` (Def. 9).

    Attributes
    ----------
    wts : tuple of WTS
        The agents' transition systems (security data: ``observations``, ``secret``).
    states : tuple of TwinState
        ``X`` (or ``X_s``), sorted.
    initial : tuple of TwinState
        ``X_0 = X cap (Q_{g,0} x Q_{g,0})``.
    edges : mapping
        ``edges[x]`` lists ``(x', w_g(q1, q1'))``.
    """

    wts: tuple[WTS, ...]
    states: tuple[TwinState, ...]
    initial: tuple[TwinState, ...]
    edges: Mapping[TwinState, tuple[tuple[TwinState, float], ...]]

    def real(self, state: TwinState) -> GlobalState:
        """``Pi(x) = q1``, the real global state (it carries the label, ``L_V``)."""
        return state[0]

    @property
    def n_edges(self) -> int:
        """Number of transitions."""
        return sum(len(v) for v in self.edges.values())


def twin_wts(real: GlobalWTS, copy: GlobalWTS | None = None) -> TwinWTS:
    """The Twin-gWTS of ``real`` (Definition 8), with copies taken from ``copy`` (default: same).

    Parameters
    ----------
    real
        The gWTS the real component moves in.
    copy
        The gWTS the copy component moves in; ``None`` means ``real`` (Def. 8 verbatim).
    """
    copy = real if copy is None else copy
    wts = real.wts
    by_obs: dict[tuple[str, ...], list[GlobalState]] = {}
    for q2 in copy.states:
        by_obs.setdefault(observation(wts, q2), []).append(q2)
    states = sorted((q1, q2) for q1 in real.states for q2 in by_obs.get(observation(wts, q1), ()))
    state_set = set(states)
    real_init, copy_init = set(real.initial), set(copy.initial)
    initial = tuple(x for x in states if x[0] in real_init and x[1] in copy_init)
    edges: dict[TwinState, tuple[tuple[TwinState, float], ...]] = {}
    for q1, q2 in states:
        out = []
        for q1n, w in real.edges[q1]:
            h = observation(wts, q1n)
            for q2n, _ in copy.edges[q2]:
                if observation(wts, q2n) == h and (q1n, q2n) in state_set:
                    out.append(((q1n, q2n), w))
        edges[(q1, q2)] = tuple(out)
    return TwinWTS(wts, tuple(states), initial, edges)


def _both_secret(wts: tuple[WTS, ...], x: TwinState) -> bool:
    q1, q2 = x
    return any(w.secret[a] and w.secret[b] for w, a, b in zip(wts, q1, q2, strict=True))


def secure_twin(twin: TwinWTS) -> TwinWTS:
    """The Secure Twin-gWTS ``V_s`` (Definition 9): drop states where an agent is secret twice."""
    keep = {x for x in twin.states if not _both_secret(twin.wts, x)}
    states = tuple(x for x in twin.states if x in keep)
    initial = tuple(x for x in twin.initial if x in keep)
    edges = {x: tuple((t, w) for t, w in twin.edges[x] if t in keep) for x in states}
    return TwinWTS(twin.wts, states, initial, edges)


def secure_system(wts: tuple[WTS, ...] | list[WTS], security: str) -> GlobalWTS | TwinWTS:
    """The secure gWTS ``W`` that Algorithm 1 searches for ``security`` in none/A/B/AB."""
    if security not in SECURITY_KINDS:
        raise ValueError(f"security must be one of {SECURITY_KINDS}, not {security!r}")
    g = global_wts(tuple(wts))
    if security == "none":
        return g
    if security == "B":
        return type_b_wts(g)
    if security == "A":
        return secure_twin(twin_wts(g))
    return secure_twin(twin_wts(type_b_wts(g), copy=g))


def initial_problem(wts: tuple[WTS, ...] | list[WTS], security: str) -> tuple[str, str] | None:
    """``(stage, message)`` if the secure graph of ``security`` has no initial state, else None.

    Checked on the initial states only (cheap): Type-B first (Def. 10), then the secure twin
    (Defs. 8-9: an initial copy with the same observation that is never secret where the real
    agent is).
    """
    initial = list(itertools.product(*(w.initial for w in wts)))
    if security in ("B", "AB"):
        initial = [q for q in initial if is_type_b(wts, q)]
        if not initial:
            return ("type_b", "Type-B leaves no initial state")
    if security in ("A", "AB"):

        def has_copy(i: int, r: int) -> bool:
            w = wts[i]
            return any(
                w.observations[r] == w.observations[c] and not (w.secret[r] and w.secret[c])
                for c in w.initial
            )

        if not any(all(has_copy(i, r) for i, r in enumerate(q)) for q in initial):
            return (
                "twin",
                "the Secure Twin-gWTS has no initial state: no initial copy with the same"
                " observations that is never secret where the real agent is",
            )
    return None
