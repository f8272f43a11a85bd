"""Type-B security (paper Definitions 6 and 10): secrets hidden behind shared observations.

A global state is Type-B secure when every agent in a secret region shares its observation with
some other agent (:func:`is_type_b`, the set ``Q_g^B``); :func:`type_b_wts` restricts ``T_g`` to
those states, ``T_g^B`` of Definition 10.

Examples
--------
>>> from secmarl.abstraction.gwts import global_wts
>>> from secmarl.abstraction.wts import WTS, Transition
>>> w = WTS(agent="a", states=("A", "B"), initial=(0,),
...         transitions=(Transition(0, 1, 1.0), Transition(1, 1, 1.0)),
...         labels=(frozenset(), frozenset({"goal"})), observations=("y", "y"),
...         secret=(False, True))
>>> type_b_wts(global_wts([w, w])).states   # (1, 1): both secret, both observe "y"
((0, 0), (0, 1), (1, 0), (1, 1))
"""

from __future__ import annotations

from collections.abc import Sequence

from secmarl.abstraction.gwts import GlobalState, GlobalWTS, observation
from secmarl.abstraction.wts import WTS

__all__ = ["is_type_b", "type_b_wts"]


def is_type_b(wts: Sequence[WTS], q: GlobalState) -> bool:
    """Whether ``q in Q_g^B``: each agent in a secret state shares its observation (Def. 10)."""
    obs = observation(wts, q)
    for i, (w, qi) in enumerate(zip(wts, q, strict=True)):
        if w.secret[qi] and not any(obs[k] == obs[i] for k in range(len(q)) if k != i):
            return False
    return True


def type_b_wts(g: GlobalWTS) -> GlobalWTS:
    """The Type-B gWTS ``T_g^B`` (Definition 10): ``T_g`` restricted to ``Q_g^B``.

    "All other components are inherited": initial states and transitions are those of ``T_g``
    between kept states.
    """
    keep = {q for q in g.states if is_type_b(g.wts, q)}
    states = tuple(q for q in g.states if q in keep)
    initial = tuple(q for q in g.initial if q in keep)
    edges = {q: tuple((t, w) for t, w in g.edges[q] if t in keep) for q in states}
    return GlobalWTS(g.wts, states, initial, edges)
