"""Asynchrony-robust security (``crossing="any-order"``): secure for every order of the crossings.

**Fine runs.**  Definition 7's global transitions switch all agents at one instant.  Real agents
cross their facets one after the other, in an order nobody controls, and the intruder samples
every crossing.  A global step ``q -> q'`` with crossing agents ``D = {i : q_i != q'_i}``,
``n = |D|``, happens in an *order*: an ordered partition ``(D_1, ..., D_k)`` of ``D`` (ties
allowed; ``k = 1`` is the synchronous step).  The intruder sees the global states
``p_0 = q, p_l = q[D_1 u ... u D_l], p_k = q'`` (``q[S]``: the agents of ``S`` already in
``q'``), and Definition 7 read on these samples makes them ``k`` global steps in which every
agent takes one transition: the agents of ``D_l`` cross, every other agent *waits* (repeats
its region).  Per agent, an order shows:

* ``i`` in ``D``, crossing in block ``a + 1`` of ``k = a + b + 1``: ``q_i`` for ``a`` more
  samples, then ``q'_i`` for ``1 + b`` samples, for every ``a, b >= 0`` with ``a + b <= n - 1``;
* ``i`` not in ``D``: ``q_i`` for ``k`` samples, every ``1 <= k <= max(n, 1)``.

A *fine run* of a plan replaces every step of the infinite run by one of its orders,
independently for every occurrence (the orders may differ from lap to lap of the cycle).  A plan
is **secure for every order** iff every fine run is Type-A/B secure (Definitions 5-6 on the fine
run; the copy is a path of ``T_g`` on the fine samples).  The real agent's waits need no
self-loop (it is still executing its move), the copy's do: the intruder checks its hypotheses
against the abstraction sample by sample, as the verifier does on a log.

**Type-B** is a condition on each sample.  Over all orders the samples of a step are exactly the
``q[S]``, ``S`` a subset of ``D`` (every subset lies on a chain), so the step is robust iff every
``q[S]`` is Type-B secure: :func:`type_b_step_ok` (``O(M^2)``, no enumeration of the subsets)
and :func:`step_is_robust` (the enumeration, for any state predicate).

**Type-A** is per agent (``T_g`` is a product).  The copies of agent ``i`` that fit a fine prefix
form a set ``X`` updated per sample by ``post(X, r) = succ(X) & allowed(r)`` (``r`` the real
region entered, ``allowed(r)``: equal observation, not both secret), a wait included: a waiting
real agent needs a copy that can wait too, by a self-loop or by a move to an equal-observation
region allowed there.  Definition 5 chooses the copy after the whole run, so a fine run is
Type-A secure iff its sets never become empty (Koenig's lemma).  Over all fine runs, the sets
reachable at a point of the plan form a *family*; the plan is secure iff no family contains the
empty set.  ``post`` is monotone, so only the family's minimal sets matter (an antichain).

* :func:`fine_images`: the sets after one step, one per shape of the agent's order;
* :func:`family_image`: the family after one step (``None`` if it holds the empty set);
* :func:`relations_image`: the same on relations (start copy -> sets), for a cycle: each
  relation is one fine run of the lap so far, the antichain of them is the lap's effect;
* :func:`closure_ok`: whether iterating the lap's relations from a family never empties a set.

The planner's search over this model is :class:`secmarl.plan.any_order.RobustModel`;
``docs/planning.md`` has the argument.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence

__all__ = [
    "CROSSINGS",
    "step_is_robust",
    "type_b_step_ok",
    "agent_shapes",
    "fine_images",
    "minimal",
    "covers",
    "family_image",
    "relations_image",
    "closure_ok",
]

CROSSINGS = ("synchronous", "any-order")

Post = Callable[[int, int], int]  # (copy set, real region entered) -> copy set


def step_is_robust(
    type_b_ok: Callable[[Sequence[int]], bool], q: Sequence[int], q2: Sequence[int]
) -> bool:
    """Whether every intermediate state ``q[S]`` of the step ``q -> q2`` passes ``type_b_ok``
    (``S`` a proper non-empty subset of the crossing agents; ``2^n`` states)."""
    moving = [i for i in range(len(q)) if q[i] != q2[i]]
    for k in range(1, len(moving)):  # S = {} and S = D are the step's ends
        for sub in itertools.combinations(moving, k):
            mid = list(q)
            for i in sub:
                mid[i] = q2[i]
            if not type_b_ok(mid):
                return False
    return True


def type_b_step_ok(
    obs: Sequence[Sequence[int]],
    secret: Sequence[Sequence[bool]],
    q: Sequence[int],
    q2: Sequence[int],
) -> bool:
    """Whether every ``q[S]``, ``S`` any subset of the crossing agents (the ends included), is
    Type-B secure; ``obs[i][r]`` / ``secret[i][r]``: agent ``i``'s observation / secrecy of ``r``.

    Agent ``i`` is exposed in some ``q[S]`` iff, at one of its positions there (``q_i``, or
    ``q2_i`` if it crosses) that is secret with observation ``o``, every other agent can show
    an observation other than ``o`` (a crossing agent at either end): ``S`` picks the positions
    independently.

    Agent 0 is secret in region 0; regions 0 and 1 look alike (``0``), region 2 does not:

    >>> obs, sec = [[0, 0, 1], [0, 0, 1]], [[True, False, False], [False, False, False]]
    >>> type_b_step_ok(obs, sec, (0, 0), (0, 1))  # agent 1 keeps sharing agent 0's symbol
    True
    >>> type_b_step_ok(obs, sec, (0, 0), (2, 2))  # both ends are secure, q[{1}] = (0, 2) not
    False
    """
    M = len(q)
    for i in range(M):
        for x in (q[i], q2[i]) if q[i] != q2[i] else (q[i],):
            if not secret[i][x]:
                continue
            o = obs[i][x]
            if all(
                obs[k][q[k]] != o or (q[k] != q2[k] and obs[k][q2[k]] != o)
                for k in range(M)
                if k != i
            ):
                return False
    return True


def agent_shapes(n: int, moving: bool) -> tuple[tuple[int, int], ...]:
    """The shapes ``(a, b)`` of an agent's view of a step with ``n`` crossing agents: ``a``
    repeats of the start region, then the end region ``1 + b`` times (an agent that stays shows
    its region ``a + 1`` times, ``b = 0``), in :func:`fine_images`' order.

    >>> agent_shapes(2, True), agent_shapes(2, False), agent_shapes(1, True)
    (((0, 0), (0, 1), (1, 0)), ((0, 0), (1, 0)), ((0, 0),))
    """
    if n <= 1:
        return ((0, 0),)
    if moving:
        return tuple((a, b) for a in range(n) for b in range(n - a))
    return tuple((a, 0) for a in range(n))


def fine_images(post: Post, x: int, r: int, r2: int, n: int) -> list[int]:
    """The copy sets after the step ``r -> r2`` of an agent from the set ``x``, one per shape of
    :func:`agent_shapes` (``n`` crossing agents; the agent crosses iff ``r != r2``)."""
    if n <= 1:
        return [post(x, r2)]
    before = [x]
    for _ in range(n - 1):
        before.append(post(before[-1], r))
    out = []
    for a in range(n):
        y = post(before[a], r2)
        out.append(y)
        if r != r2:
            for _ in range(n - 1 - a):
                y = post(y, r2)
                out.append(y)
    return out


def minimal(masks: Iterable[int]) -> tuple[int, ...]:
    """The inclusion-minimal sets among ``masks`` (bit masks), sorted: a canonical antichain."""
    keep: list[int] = []
    for m in sorted(set(masks), key=lambda v: (v.bit_count(), v)):
        if not any(k & ~m == 0 for k in keep):
            keep.append(m)
    return tuple(sorted(keep))


def covers(big: Sequence[int], small: Sequence[int]) -> bool:
    """Whether every set of the family ``big`` contains a set of ``small`` (``big`` can then do
    whatever ``small`` can: ``post`` is monotone)."""
    return all(any(z & ~y == 0 for z in small) for y in big)


def family_image(post: Post, fam: Sequence[int], r: int, r2: int, n: int) -> tuple[int, ...] | None:
    """The family (antichain) after the step ``r -> r2``; ``None`` if some order empties a set."""
    out = set()
    for x in fam:
        for y in fine_images(post, x, r, r2, n):
            if not y:
                return None
            out.add(y)
    return minimal(out)


def _minimal_relations(rels: Iterable[tuple[int, ...]]) -> tuple[tuple[int, ...], ...]:
    keep: list[tuple[int, ...]] = []
    for rel in sorted(set(rels), key=lambda t: (sum(v.bit_count() for v in t), t)):
        if not any(all(k & ~v == 0 for k, v in zip(kr, rel, strict=True)) for kr in keep):
            keep.append(rel)
    return tuple(sorted(keep))


def relations_image(
    post: Post, rels: Sequence[tuple[int, ...]], r: int, r2: int, n: int
) -> tuple[tuple[int, ...], ...]:
    """The relations after the step ``r -> r2``: every relation (row ``c``: the copies reachable
    from start copy ``c`` along one fine run) extended by every shape, the rowwise-minimal ones
    kept.  A row may be empty; whether that matters depends on the start family
    (:func:`closure_ok`)."""
    shapes = len(agent_shapes(n, r != r2))
    out = []
    for rel in rels:
        rows = [fine_images(post, row, r, r2, n) if row else None for row in rel]
        for k in range(shapes):
            out.append(tuple(0 if imgs is None else imgs[k] for imgs in rows))
    return _minimal_relations(out)


def apply(rel: Sequence[int], x: int) -> int:
    """The image of the set ``x`` under the relation ``rel`` (row per copy state)."""
    out, c = 0, 0
    while x:
        if x & 1:
            out |= rel[c]
        x >>= 1
        c += 1
    return out


def closure_ok(fam: Sequence[int], rels: Sequence[tuple[int, ...]]) -> bool:
    """Whether applying the lap relations ``rels`` to the family ``fam`` any number of times, in
    any sequence, never yields the empty set (sets containing one already seen are skipped:
    they fail only if that one does)."""
    seen = list(fam)
    todo = list(fam)
    while todo:
        x = todo.pop()
        for rel in rels:
            y = apply(rel, x)
            if not y:
                return False
            if any(z & ~y == 0 for z in seen):
                continue
            seen.append(y)
            todo.append(y)
    return True
