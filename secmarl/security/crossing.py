"""Asynchrony-robust security (``crossing="any-order"``): a step secure for every crossing order.

Definition 7's global transitions switch all agents at the same instant.  Real agents cross
their facets one after the other, in an order nobody controls, and the intruder sees each
crossing as it happens.  A global step ``q -> q'`` with crossing agents ``D = {i : q_i != q'_i}``
passes, for an order of ``D`` (ties allowed), through the states ``q[S]`` (agents of ``S``
already in ``q'``, the others still in ``q``) for the sets ``S`` of a chain from ``{}`` to
``D``; over all orders these are exactly the ``q[S]`` with ``S`` a subset of ``D``.  A step is
**robust** iff

* (Type-B) every ``q[S]``, ``S`` a subset of ``D``, is Type-B secure (Def. 6), and
* (Type-A) for every order the copy can cross so that every intermediate observation matches
  and no agent is secret in both runs.  Observations are per agent and the copy is the
  intruder's hypothesis, so the copy of agent ``i`` crosses at the instant the real agent ``i``
  crosses (or at any instant if the real one stays): its intermediate pairs are the step's end
  pairs ``(q_i, c_i)`` and ``(q'_i, c'_i)``, already checked.  Type-A adds no condition.

A plan is robust iff all its steps are; the planner's search over robust steps is
:class:`secmarl.plan.any_order.RobustModel`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

__all__ = ["CROSSINGS", "step_is_robust"]

CROSSINGS = ("synchronous", "any-order")


def step_is_robust(
    type_b_ok: Callable[[Sequence[int]], bool], q: Sequence[int], q2: Sequence[int]
) -> bool:
    """Whether every intermediate state ``q[S]`` of the step ``q -> q2`` passes ``type_b_ok``."""
    moving = [i for i in range(len(q)) if q[i] != q2[i]]
    for k in range(1, len(moving)):  # S = {} and S = D are the step's ends
        for sub in itertools.combinations(moving, k):
            mid = list(q)
            for i in sub:
                mid[i] = q2[i]
            if not type_b_ok(mid):
                return False
    return True
