"""VWAA -> transition-based generalized Büchi automaton -> Büchi automaton (Gastin-Oddoux).

GBA states are sets (bitmasks) of VWAA states; the transitions of a set are the products of
its members' transitions.  One acceptance set per ``U`` state ``q``: a transition
``(a, e')`` is in ``T_q`` iff ``q`` is not in ``e'``, or ``q`` has a VWAA transition
``(b, e'')`` with ``a => b``, ``e''`` a subset of ``e'`` and ``q`` not in ``e''`` (the until was
fulfilled).  Transitions are reduced on the fly: ``t1`` is dropped when some ``t2`` has a
weaker guard, fewer targets and is in at least the acceptance sets of ``t1``.

Degeneralization uses Gastin-Oddoux's counter: BA states ``(e, i)``, ``0 <= i <= r``; reading
``t`` from level ``i`` (``0`` if ``i == r``) climbs while ``t`` is in ``T_{j+1}``; ``(e, r)``
is accepting.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from secmarl.ltl.vwaa import VWAA

__all__ = ["GBA", "build_gba", "degeneralize", "LabelledTrans"]

LabelledTrans = tuple[int, int, int, int]  # (pos, neg, target, acceptance mask)


@dataclass(frozen=True)
class GBA:
    """Generalized Büchi automaton with transition-based acceptance (``n_acc`` sets).

    ``trans[s]`` lists ``(pos, neg, target_state, acc_mask)``; states are ``0..n-1``.
    ``sets[s]`` is the VWAA state set of GBA state ``s``.
    """

    sets: tuple[int, ...]
    trans: tuple[tuple[LabelledTrans, ...], ...]
    initial: tuple[int, ...]
    n_acc: int


def _dominated(t: LabelledTrans, u: LabelledTrans) -> bool:
    """Whether ``u`` makes ``t`` useless (weaker guard, subset of targets, superset of acc)."""
    return u[0] & ~t[0] == 0 and u[1] & ~t[1] == 0 and u[2] & ~t[2] == 0 and t[3] & ~u[3] == 0


_PRUNE_LIMIT = 160  # longer lists are pruned within groups of equal guards only


def _prune_sorted(ts: list[LabelledTrans]) -> list[LabelledTrans]:
    # a dominator has at most as many literals and targets and at least as many acceptance
    # marks, so after sorting by that balance it precedes what it dominates
    ts.sort(
        key=lambda t: (
            t[0].bit_count() + t[1].bit_count() + t[2].bit_count() - t[3].bit_count(),
            t,
        )
    )
    kept: list[LabelledTrans] = []
    for t in ts:
        if not any(_dominated(t, u) for u in kept):
            kept.append(t)
    return kept


def _prune_labelled(ts: list[LabelledTrans]) -> list[LabelledTrans]:
    """Drop duplicates and dominated transitions (quadratic; bucketed by guard when long)."""
    uniq = list(dict.fromkeys(ts))
    if len(uniq) <= _PRUNE_LIMIT:
        return _prune_sorted(uniq)
    buckets: dict[tuple[int, int], list[LabelledTrans]] = {}
    for t in uniq:
        buckets.setdefault((t[0], t[1]), []).append(t)
    return [t for group in buckets.values() for t in _prune_sorted(group)]


def build_gba(v: VWAA) -> GBA:
    """The (reachable part of the) GBA of ``v``; targets are VWAA sets, renumbered to ints."""
    until_states = [q for q in range(len(v.states)) if v.final >> q & 1]
    n_acc = len(until_states)
    # per until state: the transitions that leave it (fulfil the until)
    fulfil = {q: [(p, n, e) for p, n, e in v.delta[q] if not e >> q & 1] for q in until_states}
    until_mask = v.final
    # partial products: (pos, neg, targets, ok) where ok marks the until states whose own
    # component left them; dominance with ok-superset is preserved by any completion.
    prod_memo: dict[int, list[LabelledTrans]] = {0: [(0, 0, 0, 0)]}

    def product(mask: int) -> list[LabelledTrans]:
        hit = prod_memo.get(mask)
        if hit is not None:
            return hit
        low = mask & -mask
        q = low.bit_length() - 1
        mine = [
            (p, n, e, low if (until_mask & low and not e & low) else 0) for p, n, e in v.delta[q]
        ]
        out = []
        for p1, n1, e1, k1 in mine:
            for p2, n2, e2, k2 in product(mask & ~low):
                p, n = p1 | p2, n1 | n2
                if p & n == 0:
                    out.append((p, n, e1 | e2, k1 | k2))
        out = _prune_labelled(out)
        prod_memo[mask] = out
        return out

    def acceptance(p: int, n: int, e: int) -> int:
        acc = 0
        for j, q in enumerate(until_states):
            if not e >> q & 1:
                acc |= 1 << j
                continue
            for bp, bn, be in fulfil[q]:
                if bp & ~p == 0 and bn & ~n == 0 and be & ~e == 0:
                    acc |= 1 << j
                    break
        return acc

    index: dict[int, int] = {}
    sets: list[int] = []
    queue: deque[int] = deque()

    def intern(mask: int) -> int:
        i = index.get(mask)
        if i is None:
            i = len(sets)
            index[mask] = i
            sets.append(mask)
            queue.append(mask)
        return i

    initial = [intern(m) for m in v.initial]
    raw: dict[int, list[tuple[int, int, int, int]]] = {}
    while queue:
        mask = queue.popleft()
        ts = [(p, n, e, acceptance(p, n, e)) for p, n, e, _ in product(mask)]
        ts = _prune_labelled(ts)
        raw[index[mask]] = ts
        for _, _, e, _ in ts:
            intern(e)
    trans = tuple(tuple((p, n, index[e], acc) for p, n, e, acc in raw[i]) for i in range(len(sets)))
    return GBA(tuple(sets), trans, tuple(dict.fromkeys(initial)), n_acc)


def degeneralize(
    trans: list[list[LabelledTrans]], initial: list[int], n_acc: int, start: int = 0
) -> tuple[list[list[tuple[int, int, int]]], list[int], set[int]]:
    """Counter degeneralization of a transition-based GBA.

    Parameters
    ----------
    trans
        ``trans[s]`` lists ``(pos, neg, target, acc_mask)``.
    initial
        Initial GBA states.
    n_acc
        Number of acceptance sets (bits of ``acc_mask``).
    start
        Level of the initial states (``0`` or ``n_acc``; any level gives the same language).

    Returns
    -------
    (ba_trans, ba_initial, ba_accepting)
        A state-based Büchi automaton (reachable part), transitions ``(pos, neg, target)``.
    """
    r = n_acc
    index: dict[tuple[int, int], int] = {}
    out: list[list[tuple[int, int, int]]] = []
    accepting: set[int] = set()
    queue: deque[tuple[int, int]] = deque()

    def intern(key: tuple[int, int]) -> int:
        i = index.get(key)
        if i is None:
            i = len(out)
            index[key] = i
            out.append([])
            if key[1] == r:
                accepting.add(i)
            queue.append(key)
        return i

    ba_initial = [intern((s, start)) for s in initial]
    while queue:
        s, level = key = queue.popleft()
        src = index[key]
        start = 0 if level == r else level
        for p, n, t, acc in trans[s]:
            j = start
            while j < r and acc >> j & 1:
                j += 1
            out[src].append((p, n, intern((t, j))))
    return out, ba_initial, accepting
