"""The built-in LTL -> NBA translator: Gastin-Oddoux's LTL2BA pipeline plus reductions.

Pipeline (each step language-preserving):

1. negation normal form and cheap rewrites (:func:`secmarl.ltl.formula.simplify`);
2. very weak alternating automaton with dominated transitions removed
   (:mod:`secmarl.ltl.vwaa`);
3. transition-based generalized Büchi automaton, with Gastin-Oddoux's on-the-fly removal of
   dominated transitions, then merged by bisimulation (:mod:`secmarl.ltl.gba`);
4. counter degeneralization to a state-based Büchi automaton, trying several orders of the
   acceptance sets and both initial levels and keeping the smallest result;
5. reductions beyond LTL2BA's: useless states removed, bisimulation quotient, direct-
   simulation quotient and little-brother pruning, repeated until nothing changes
   (:mod:`secmarl.ltl.reduce`).  Each can only remove states or edges, so the result is never
   larger than the plain LTL2BA construction of steps 1-4.  Budgets keep big cases fast: the
   simulation step is skipped above 200 states or 2500 transitions, only two acceptance orders
   are tried when the GBA has more than 400 transitions.

Guards stay symbolic (cubes of literals over bitmasks); ``2^AP`` is never enumerated.
"""

from __future__ import annotations

import itertools
from functools import lru_cache

from secmarl.ltl.automaton import BuchiAutomaton, Cube, Edge, Guard
from secmarl.ltl.formula import Formula, nnf, simplify
from secmarl.ltl.gba import build_gba, degeneralize
from secmarl.ltl.parser import parse
from secmarl.ltl.reduce import bisimulation_quotient, minimal_cover, simulation_reduce, trim
from secmarl.ltl.vwaa import build_vwaa

__all__ = ["translate_builtin", "ba_from_masks"]


def ba_from_masks(
    trans, initial, accepting, aps: tuple[str, ...], all_aps: frozenset[str]
) -> BuchiAutomaton:
    """Build a :class:`BuchiAutomaton` from bitmask transitions ``(pos, neg, target)``."""
    n = len(trans)
    if n == 0:  # empty language: one rejecting state, no edges
        return BuchiAutomaton(1, (0,), frozenset(), (), all_aps)
    edges = []
    for s in range(n):
        by_target: dict[int, list[tuple[int, int]]] = {}
        for p, q, t, *_ in trans[s]:
            by_target.setdefault(t, []).append((p, q))
        for t in sorted(by_target):
            cubes = tuple(
                Cube(
                    frozenset(a for i, a in enumerate(aps) if p >> i & 1),
                    frozenset(a for i, a in enumerate(aps) if q >> i & 1),
                )
                for p, q in minimal_cover(by_target[t])
            )
            edges.append(Edge(s, t, Guard(cubes)))
    return BuchiAutomaton(n, tuple(sorted(initial)), frozenset(accepting), tuple(edges), all_aps)


_FULL_REDUCTIONS = 1  # candidates that get the (costly) simulation step
_MANY_TRANSITIONS = 400  # above this many GBA transitions, try only two acceptance orders


def _reduce_ba(trans, initial, accepting, simulation: bool = True):
    trans4 = [[(p, q, t, 0) for p, q, t in ts] for ts in trans]
    trans4, initial, accepting = trim(trans4, initial, accepting)
    size = None
    while True:
        label = [s in accepting for s in range(len(trans4))]
        trans4, initial, label, _ = bisimulation_quotient(trans4, initial, label)
        accepting = {s for s, a in enumerate(label) if a}
        trans3 = [[(p, q, t) for p, q, t, _ in ts] for ts in trans4]
        if simulation:
            trans3, initial, accepting = simulation_reduce(trans3, initial, accepting)
        trans4 = [[(p, q, t, 0) for p, q, t in ts] for ts in trans3]
        trans4, initial, accepting = trim(trans4, initial, accepting)
        new_size = (len(trans4), sum(len(ts) for ts in trans4))
        if new_size == size:
            break
        size = new_size
    return [[(p, q, t) for p, q, t, _ in ts] for ts in trans4], initial, accepting


def _orders(r: int) -> list[tuple[int, ...]]:
    """Orders of the acceptance sets tried by the degeneralization (all of them if r <= 3)."""
    if r <= 3:
        return list(itertools.permutations(range(r)))
    base = list(range(r))
    out = []
    for seq in (base, base[::-1]):
        out += [tuple(seq[k:] + seq[:k]) for k in range(r)]
    return out


def _permute(acc: int, order: tuple[int, ...]) -> int:
    """Acceptance mask with set ``order[k]`` moved to position ``k``."""
    return sum(1 << k for k, j in enumerate(order) if acc >> j & 1)


def translate_builtin(formula: Formula | str) -> BuchiAutomaton:
    """Translate ``formula`` with the built-in LTL2BA-style pipeline (cached per formula).

    Examples
    --------
    >>> aut = translate_builtin("G F a")
    >>> aut.n_states, len(aut.edges), sorted(aut.accepting)
    (2, 4, [1])
    """
    f = parse(formula) if isinstance(formula, str) else formula
    return _translate_cached(f)


@lru_cache(maxsize=512)
def _translate_cached(f: Formula) -> BuchiAutomaton:
    g = simplify(nnf(f))
    aps = tuple(sorted(f.aps))
    vwaa = build_vwaa(g, aps)
    gba = build_gba(vwaa)
    trans, initial, label, _ = bisimulation_quotient(
        [list(ts) for ts in gba.trans], list(gba.initial), [0] * len(gba.trans)
    )
    cands = []
    orders = _orders(gba.n_acc)
    if sum(len(ts) for ts in trans) > _MANY_TRANSITIONS:
        orders = orders[:1] + [orders[-1]] if len(orders) > 1 else orders
    for order in orders:
        relabelled = [[(p, q, t, _permute(acc, order)) for p, q, t, acc in ts] for ts in trans]
        for start in dict.fromkeys((0, gba.n_acc)):  # initial level: any gives the same language
            ba, ba_init, ba_acc = degeneralize(relabelled, initial, gba.n_acc, start)
            cand = _reduce_ba(ba, ba_init, ba_acc, simulation=False)
            cands.append(((len(cand[0]), sum(len(ts) for ts in cand[0])), len(cands), cand))
    cands.sort()
    best = None
    for _, _, cand in cands[:_FULL_REDUCTIONS]:  # the costly simulation step on the best few
        full = _reduce_ba(*cand)
        size = (len(full[0]), sum(len(ts) for ts in full[0]))
        if best is None or size < best[0]:
            best = (size, full)
    ba, ba_init, ba_acc = best[1]
    return ba_from_masks(ba, ba_init, ba_acc, aps, frozenset(f.aps))
