"""The built-in LTL -> NBA translator: Gastin-Oddoux's LTL2BA pipeline plus reductions.

Pipeline (each step language-preserving):

1. negation normal form and cheap rewrites (:func:`secmarl.ltl.formula.simplify`);
2. very weak alternating automaton with dominated transitions removed, ``G F psi`` as one
   state (:mod:`secmarl.ltl.vwaa`);
3. + 4. generalized Büchi automaton and its counter degeneralization, built together on the
   fly without enumerating the GBA's transitions (:mod:`secmarl.ltl.gba`); several orders of
   the acceptance sets (all for up to 4 sets) and both initial levels are tried and the
   smallest result is kept; a disjunction at the top gets one fresh initial state unless
   keeping one initial state per disjunct is smaller;
5. reductions beyond LTL2BA's: useless states removed (unreachable, or no accepting cycle
   reachable), bisimulation quotient (states with equal outgoing transitions and acceptance
   merged), direct-simulation quotient and little-brother pruning, repeated until nothing
   changes (:mod:`secmarl.ltl.reduce`).  Each can only remove states or edges, so the result
   is never larger than the automaton of steps 1-4.  Budgets keep big cases fast: the
   simulation step is skipped above 200 states or 2500 transitions, other acceptance orders
   are not tried past 400 states, and the whole translation stops with
   :class:`~secmarl.errors.TranslationBudgetError` past ``max_states`` (default
   :data:`DEFAULT_MAX_STATES`) Büchi states or 20 times as many transitions, or past
   ``VWAA_WORK_PER_STATE * max_states`` steps of the VWAA construction or
   ``WORK_PER_STATE * max_states`` of the GBA products.  Inside a planning run
   the budget's ``max_states`` lowers ``max_states`` and its clock (``--timeout``) is read in
   every stage (:mod:`secmarl.ltl.work`).

Guards stay symbolic (cubes of literals over bitmasks); ``2^AP`` is never enumerated.
"""

from __future__ import annotations

import contextlib
import itertools
from functools import lru_cache

from secmarl.errors import TranslationBudgetError
from secmarl.ltl.automaton import BuchiAutomaton, Cube, Edge, Guard
from secmarl.ltl.formula import Formula, nnf, simplify
from secmarl.ltl.gba import WORK_PER_STATE, Products, build_ba
from secmarl.ltl.parser import parse
from secmarl.ltl.reduce import bisimulation_quotient, minimal_cover, simulation_reduce, trim
from secmarl.ltl.vwaa import build_vwaa
from secmarl.ltl.work import clock
from secmarl.util.budget import state_limit

__all__ = [
    "translate_builtin",
    "ba_from_masks",
    "stages",
    "DEFAULT_MAX_STATES",
    "VWAA_WORK_PER_STATE",
]


def ba_from_masks(
    trans, initial, accepting, aps: tuple[str, ...], all_aps: frozenset[str]
) -> BuchiAutomaton:
    """Build a :class:`BuchiAutomaton` from bitmask transitions ``(pos, neg, target)``."""
    n = len(trans)
    if n == 0:  # empty language: one rejecting state, no edges
        return BuchiAutomaton(1, (0,), frozenset(), (), all_aps)
    edges = []
    for s in range(n):
        clock("guards", n, "states done")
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
_MANY_STATES = 400  # above this many Büchi states, no other acceptance order is tried
_FEW_SETS = 12  # above this many acceptance sets, initial level 0 only
DEFAULT_MAX_STATES = 5000  # Büchi states built before the degeneralization gives up
VWAA_WORK_PER_STATE = 4000
"""The VWAA construction's step budget (transition products and dominance checks) per state of
``max_states``: 20 million steps, about 2 s, under the default budget."""


def _reduce_ba(trans, initial, accepting, simulation: bool = True):
    trans4 = [[(p, q, t, 0) for p, q, t in ts] for ts in trans]
    trans4, initial, accepting = trim(trans4, initial, accepting)
    size = None
    while True:
        clock("reduction", len(trans4))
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


def _orders(vwaa) -> list[tuple[int, ...]]:
    """Orders of the acceptance sets tried by the degeneralization.

    All of them for up to 4 sets; otherwise the VWAA order, its reverse, and the orders by
    decreasing and increasing formula size (with their rotations for up to 8 sets).
    """
    acc = [q for q in range(len(vwaa.states)) if vwaa.final >> q & 1]
    r = len(acc)
    if r <= 4:
        return list(itertools.permutations(range(r)))
    base = list(range(r))
    by_size = sorted(base, key=lambda k: (-vwaa.states[acc[k]].size, k))
    seeds = [base, base[::-1], by_size, by_size[::-1]]
    out = [tuple(seq[k:] + seq[:k]) for seq in seeds for k in range(r if r <= 8 else 1)]
    return list(dict.fromkeys(out))


def _size(trans) -> tuple[int, int]:
    return len(trans), sum(len(ts) for ts in trans)


def translate_builtin(formula: Formula | str, *, max_states: int | None = None) -> BuchiAutomaton:
    """Translate ``formula`` with the built-in LTL2BA-style pipeline (cached per formula).

    Parameters
    ----------
    formula
        A formula or its text.
    max_states
        State budget of the degeneralized automaton before reduction (default
        :data:`DEFAULT_MAX_STATES`; lowered to an active planning budget's ``max_states``,
        :func:`secmarl.util.budget.state_limit`); it also bounds the work of the VWAA and GBA
        stages (:data:`VWAA_WORK_PER_STATE` and ``WORK_PER_STATE`` steps per state).  Beyond it
        :class:`~secmarl.errors.TranslationBudgetError` names the stage.  Inside a planning
        run with a timeout every stage reads the clock and stops with
        :class:`~secmarl.errors.BudgetExceededError` (``--timeout``) once it has run out.

    Examples
    --------
    >>> aut = translate_builtin("G F a")
    >>> aut.n_states, len(aut.edges), sorted(aut.accepting)
    (2, 4, [1])
    """
    f = parse(formula) if isinstance(formula, str) else formula
    limit = state_limit(DEFAULT_MAX_STATES if max_states is None else int(max_states))
    return _translate_cached(f, limit)


def stages(f: Formula, max_states: int = DEFAULT_MAX_STATES) -> dict[str, int]:
    """Sizes along the pipeline for ``f`` (for benchmarks and tests).

    ``vwaa_states``, ``acceptance_sets``; ``ba_states`` / ``ba_transitions``: the degeneralized
    automaton the result comes from, before any reduction; ``reduced_states`` /
    ``reduced_transitions``: the result; ``candidates``: degeneralizations built (orders,
    initial levels).
    """
    _, sizes = _pipeline(f, max_states)
    return dict(sizes)


@lru_cache(maxsize=512)
def _translate_cached(f: Formula, max_states: int = DEFAULT_MAX_STATES) -> BuchiAutomaton:
    return _pipeline(f, max_states)[0]


def _pipeline(f: Formula, max_states: int) -> tuple[BuchiAutomaton, dict[str, int]]:
    g = simplify(nnf(f))
    aps = tuple(sorted(f.aps))
    vwaa = build_vwaa(g, aps, VWAA_WORK_PER_STATE * max_states)
    r = vwaa.final.bit_count()
    products = Products(vwaa, WORK_PER_STATE * max_states)
    built = []  # (size, i, order, automaton) of every order at initial level 0
    first_error = None
    for order in _orders(vwaa):
        clock("degeneralize", sum(len(c[3][0]) for c in built))
        try:
            ba = build_ba(vwaa, order, False, max_states, products)
        except TranslationBudgetError as err:  # another order may fit
            first_error = first_error or err
            continue
        built.append((_size(ba[0]), len(built), order, ba))
        if len(ba[0]) > _MANY_STATES:
            break
    if not built:
        raise first_error
    built.sort(key=lambda c: c[:2])
    raw = []
    for _, _, order, ba in built[:2]:
        raw.append(ba)
        if 0 < r <= _FEW_SETS and len(ba[0]) <= _MANY_STATES:  # initial level r: same language
            with contextlib.suppress(TranslationBudgetError):
                raw.append(build_ba(vwaa, order, True, max_states, products))
    if len(vwaa.initial) > 1 and len(built[0][3][0]) <= _MANY_STATES:  # several initial states
        with contextlib.suppress(TranslationBudgetError):
            raw.append(build_ba(vwaa, built[0][2], False, max_states, products, False))
    cands = [
        (_size(c[0]), i, c) for i, c in enumerate(_reduce_ba(*c, simulation=False) for c in raw)
    ]
    cands.sort()
    best = None
    for _, i, cand in cands[:_FULL_REDUCTIONS]:  # the costly simulation step on the best few
        full = _reduce_ba(*cand)
        size = _size(full[0])
        if best is None or size < best[0]:
            best = (size, full, i)
    ba, ba_init, ba_acc = best[1]
    before = _size(raw[best[2]][0])
    sizes = {
        "vwaa_states": len(vwaa.states),
        "acceptance_sets": r,
        "candidates": len(built) + len(raw) - min(2, len(built)),
        "ba_states": before[0],
        "ba_transitions": before[1],
        "reduced_states": best[0][0],
        "reduced_transitions": best[0][1],
    }
    return ba_from_masks(ba, ba_init, ba_acc, aps, frozenset(f.aps)), sizes
