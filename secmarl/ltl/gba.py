"""VWAA -> generalized Büchi -> Büchi automaton, built on the fly (Gastin-Oddoux, symbolic).

The generalized Büchi automaton (GBA) of a VWAA has, as states, sets (bitmasks) of VWAA states;
its transitions from a set ``s`` are the products of one transition per member.  There is one
acceptance set per VWAA state ``q`` with an acceptance condition (``U`` and ``G F`` states): a
product is in set ``q`` iff ``q`` is not among its targets, or ``q``'s own component took a
marked transition (a ``U`` state leaving itself, a ``G F`` state taking a good step).

The GBA's transitions are **never enumerated**: ``G F a_1 & ... & G F a_n`` has one GBA state
with ``2^n`` product transitions (each subset of fulfilled ``a_i``).  Instead the counter
degeneralization asks, for a Büchi state ``(s, i)`` and each level ``k >= i``, only for the
products that lie in the acceptance sets ``i .. k-1`` (members of those sets restricted to their
marked transitions, absent ones forbidden as targets); members whose sets are not asked for keep
only their undominated transitions.  Partial products are pruned on the fly (Gastin-Oddoux: a
product is dropped when another has a weaker guard and a subset of the targets); a product is
emitted at the level its own acceptance reaches - the standard counter construction
``(s, i) -> (t, k)`` with ``k`` the highest level the transition climbs to, states ``(s, r)``
accepting.  A product dropped in the batch for level ``k`` is dominated by one that reaches at
least level ``k``, so the language is unchanged (the run-DAG argument of Gastin-Oddoux, with a
positional accepting strategy; see ``docs/ltl.md``).  For ``G F a_1 & ... & G F a_n`` each
batch has one product, and the automaton has ``n + 1`` states and ``O(n^2)`` edges.

Work is bounded by ``max_states`` (and ``TRANSITIONS_PER_STATE`` times as many transitions,
``WORK_PER_STATE`` times as many product steps): past it,
:class:`~secmarl.errors.TranslationBudgetError` names the stage and the size reached.  Inside a
planning run the planner's clock (``--timeout``) is read on the way (:mod:`secmarl.ltl.work`).
"""

from __future__ import annotations

from collections import deque

from secmarl.errors import TranslationBudgetError
from secmarl.ltl.vwaa import VWAA
from secmarl.ltl.work import CLOCK_EVERY, clock

__all__ = ["build_ba", "BATrans", "Products"]

BATrans = tuple[int, int, int]  # (pos, neg, target BA state)
Partial = tuple[int, int, int, int]  # (pos, neg, targets, marked members)

TRANSITIONS_PER_STATE = 20  # the transition budget is this many per allowed state
WORK_PER_STATE = 1000  # the product-step budget is this many per allowed state
_PRUNE_LIMIT = 160  # longer partial-product lists are pruned within groups of equal guards


def _prune_sorted(ts: list[Partial]) -> list[Partial]:
    # a dominator has at most as many literals and targets (ties: more marks first), so after
    # sorting it precedes what it dominates
    ts.sort(key=lambda t: (t[0].bit_count() + t[1].bit_count() + t[2].bit_count(), -t[3], t))
    kept: list[Partial] = []
    for t in ts:
        p, n, e, _ = t
        for u in kept:
            if u[0] & ~p == 0 and u[1] & ~n == 0 and u[2] & ~e == 0:
                break
        else:
            kept.append(t)
    return kept


def _prune(ts: list[Partial]) -> list[Partial]:
    """Drop products dominated by another (weaker guard, subset of targets)."""
    if len(ts) <= _PRUNE_LIMIT:
        return _prune_sorted(ts)
    buckets: dict[tuple[int, int], list[Partial]] = {}
    for t in ts:
        buckets.setdefault((t[0], t[1]), []).append(t)
    return [t for group in buckets.values() for t in _prune_sorted(group)]


class Products:
    """The pruned products of a GBA state, per (must-mark members, forbidden targets)."""

    def __init__(self, v: VWAA, max_work: int | None = None) -> None:
        self.delta = v.delta
        self.memo: dict[tuple[int, int, int], list[Partial]] = {}
        self.work = 0  # partial products formed so far
        self.max_work = max_work
        self._next_clock = CLOCK_EVERY  # the planner's clock is read every CLOCK_EVERY steps

    def __call__(self, s: int, must: int, forbidden: int) -> list[Partial]:
        key = (s, must, forbidden)
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        partial: list[Partial] = [(0, 0, 0, 0)]
        rest = s
        while rest and partial:
            low = rest & -rest
            rest ^= low
            q = low.bit_length() - 1
            mine = [t for t in self.delta[q] if t[3] or not must & low]
            out = []
            for p1, n1, e1, m1 in partial:
                for p2, n2, e2, mk in mine:
                    p, n, e = p1 | p2, n1 | n2, e1 | e2
                    if p & n or e & forbidden:
                        continue
                    out.append((p, n, e, m1 | low if mk else m1))
            partial = _prune(out) if len(out) > 1 else out
            self.charge(len(out))
        self.memo[key] = partial
        return partial

    def charge(self, work: int) -> None:
        """Count ``work`` steps against the budget."""
        self.work += work
        if self.max_work is not None and self.work > self.max_work:
            raise TranslationBudgetError(
                f"the generalized Büchi products exceed the work budget of {self.max_work} "
                f"steps ({WORK_PER_STATE} per state of --max-states) (GBA product stage, "
                f"{len(self.memo)} product lists built); raise --max-states "
                "or simplify the formula",
                stage="gba products",
                size=self.work,
                limit=self.max_work,
            )
        if self.work >= self._next_clock:
            self._next_clock = self.work + CLOCK_EVERY
            clock("gba products", len(self.memo), "product lists built")


def build_ba(
    v: VWAA,
    order: tuple[int, ...] | None = None,
    start_top: bool = False,
    max_states: int | None = None,
    products: Products | None = None,
    merge_initial: bool = True,
) -> tuple[list[list[BATrans]], list[int], set[int]]:
    """The degeneralized Büchi automaton of ``v`` (reachable part), built on the fly.

    Parameters
    ----------
    v
        The very weak alternating automaton.
    order
        Order of the acceptance sets: level ``k`` waits for the ``order[k]``-th VWAA state with
        an acceptance condition (default: state order).
    start_top
        Start at level ``r`` (accepting) instead of ``0``; either gives the same language.
    max_states
        Raise :class:`~secmarl.errors.TranslationBudgetError` beyond this many states or
        beyond ``TRANSITIONS_PER_STATE * max_states`` transitions.
    products
        A product cache of ``v`` to share between calls (``Products(v)``).
    merge_initial
        Replace several initial states by one fresh state (the default) or keep them all.

    Returns
    -------
    (trans, initial, accepting)
        ``trans[s]`` lists ``(pos, neg, target)``; with ``merge_initial``, one initial state (a
        fresh one whose edges are the union of the initial states' when the formula's top level
        is a disjunction).
    """
    acc_states = [q for q in range(len(v.states)) if v.final >> q & 1]
    r = len(acc_states)
    if order is None:
        order = tuple(range(r))
    acc_bits = [1 << acc_states[j] for j in order]  # acceptance set of level k: acc_bits[k]
    if products is None:
        products = Products(v, None if max_states is None else WORK_PER_STATE * max_states)
    index: dict[tuple[int, int], int] = {}
    out: list[list[BATrans]] = []
    accepting: set[int] = set()
    queue: deque[tuple[int, int]] = deque()

    def intern(key: tuple[int, int]) -> int:
        i = index.get(key)
        if i is None:
            i = len(out)
            if max_states is not None and i >= max_states:
                raise TranslationBudgetError(
                    f"the Büchi automaton exceeds the state budget of {max_states} states "
                    f"(degeneralization stage, {i} states built, {len(queue)} unexplored, "
                    f"{r} acceptance sets); raise --max-states or simplify the formula",
                    stage="degeneralize",
                    size=i,
                    limit=max_states,
                )
            index[key] = i
            out.append([])
            if key[1] == r:
                accepting.add(i)
            queue.append(key)
        return i

    max_edges = None if max_states is None else TRANSITIONS_PER_STATE * max_states
    n_edges = 0
    start = r if start_top else 0
    initial = list(dict.fromkeys(intern((m, start)) for m in v.initial))
    while queue:
        s, level = key = queue.popleft()
        src = index[key]
        if src & 63 == 0:
            clock("degeneralize", len(out))
        low = 0 if level == r else level
        must = forbidden = 0
        edges = out[src]
        for k in range(low, r + 1):  # batch k: the products in acceptance sets low..k-1
            batch = products(s, must & s, forbidden)
            if not batch:  # later batches only add constraints
                break
            for p, n, e, marks in batch:
                good = (s & marks) | (~s & ~e)  # members that took marked steps, absent sets
                j = k
                while j < r and good & acc_bits[j]:
                    j += 1
                products.charge(j - k + 1)
                if j == k:  # products climbing higher are emitted (or dominated) in batch j
                    edges.append((p, n, intern((e, k))))
                    n_edges += 1
            if max_edges is not None and n_edges > max_edges:
                raise TranslationBudgetError(
                    f"the Büchi automaton exceeds the transition budget of {max_edges} "
                    f"transitions ({TRANSITIONS_PER_STATE} per state of --max-states) "
                    f"(degeneralization stage, {len(out)} states and {n_edges} transitions "
                    f"built, {r} acceptance sets); raise --max-states or simplify the formula",
                    stage="degeneralize",
                    size=len(out),
                    limit=max_states,
                )
            if k < r:
                bit = acc_bits[k]
                if s & bit:
                    must |= bit
                else:
                    forbidden |= bit
    if (
        merge_initial and len(initial) > 1
    ):  # one fresh initial state with the union of the initial states' edges
        fresh = len(out)
        out.append([t for i in initial for t in out[i]])
        if any(i in accepting for i in initial):
            accepting.add(fresh)
        initial = [fresh]
    return out, initial, accepting
