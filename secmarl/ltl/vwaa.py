"""LTL -> very weak alternating automaton (Gastin and Oddoux 2001, Sec. 2), on bitmasks.

Propositions are bits of ``pos`` / ``neg`` masks; a transition is a triple
``(pos, neg, targets)``: a cube of literals and a *conjunction* of VWAA states (a bitmask over
``states``).  A state's transition list is a disjunction of such triples.

For an NNF formula over ``true false p !p & | X U R`` (``F G W M`` are rewritten first)::

    delta(p)        = {(p, {})}           delta(f & g) = delta(f) (x) delta(g)
    delta(X f)      = {(1, e) : e in bar(f)}        delta(f | g) = delta(f) u delta(g)
    delta(f U g)    = delta(g) u (delta(f) (x) {(1, {f U g})})
    delta(f R g)    = delta(g) (x) (delta(f) u {(1, {f R g})})

where ``(x)`` conjoins cubes and unions target sets, and ``bar`` is the DNF of a formula over
its temporal subformulas (states).  Each list is reduced by Gastin and Oddoux's simplification:
``(a1, e1)`` is dropped when another ``(a2, e2)`` has ``a1 => a2`` and ``e2`` a subset of ``e1``.

Acceptance lives on the states' own transitions (``mark``): every ``U`` state ``u`` and every
``G F`` state has an acceptance condition.  A ``U`` state's marked transitions are those that
leave it (``u`` not among the targets); a run must not stay in ``u`` forever.  ``G F psi`` is one
state ``q`` (as in LTL3BA, Babiak et al., TACAS 2012) instead of the pair ``G F psi`` /
``F psi``: ``delta(q) = {(a, e + {q}) marked : (a, e) in delta(psi)} + {(1, {q})}``; a branch in
``q`` must take marked transitions infinitely often.  This keeps ``G F a_1 & ... & G F a_n`` at
one GBA state instead of ``2^n``.

Every pass is iterative (explicit stacks), so formulas nested thousands deep are fine.
"""

from __future__ import annotations

from dataclasses import dataclass

from secmarl.ltl.formula import (
    FALSE,
    TRUE,
    Formula,
    land,
    lor,
    release,
    until,
)
from secmarl.ltl.work import Work

__all__ = ["VWAA", "build_vwaa", "to_core", "prune", "conjoin", "Trans", "MarkedTrans"]

Trans = tuple[int, int, int]  # (pos mask, neg mask, target-state mask)
MarkedTrans = tuple[int, int, int, int]  # (pos, neg, targets, mark: 1 = good for the state)


def _bits(x: int) -> int:
    return x.bit_count()


def prune(ts: list[Trans], work: Work | None = None) -> list[Trans]:
    """Remove duplicates and transitions dominated by another (weaker guard, fewer targets).

    ``work`` counts the comparisons (at most ``len(kept)`` per transition) against its budget.
    """
    uniq = sorted(set(ts), key=lambda t: (_bits(t[0]) + _bits(t[1]) + _bits(t[2]), t))
    kept: list[Trans] = []
    for p, n, e in uniq:
        if work is not None:
            work.charge(len(kept) + 1)
        for kp, kn, ke in kept:
            if kp & ~p == 0 and kn & ~n == 0 and ke & ~e == 0:
                break
        else:
            kept.append((p, n, e))
    return kept


def _dominates(u: Trans, t: Trans) -> bool:
    return u[0] & ~t[0] == 0 and u[1] & ~t[1] == 0 and u[2] & ~t[2] == 0


def prune_union(a: list[Trans], b: list[Trans], work: Work | None = None) -> list[Trans]:
    """``prune(a + b)`` for lists ``a`` and ``b`` that are already pruned (``O(|a| |b|)``)."""
    if not a or not b:
        return list(a or b)
    if work is not None:
        work.charge(2 * len(a) * len(b))
    in_a = set(a)
    keep = [t for t in a if not any(u != t and _dominates(u, t) for u in b)]
    keep += [t for t in b if t not in in_a and not any(_dominates(u, t) for u in a)]
    return keep


def conjoin(a: list[Trans], b: list[Trans], work: Work | None = None) -> list[Trans]:
    """The product ``a (x) b`` (contradictory cubes dropped), pruned.

    ``work`` (optional) is charged the ``|a| |b|`` products before they are formed, then the
    comparisons of the pruning: a product too large for the budget is never built.
    """
    if work is not None:
        work.charge(len(a) * len(b))
    out = []
    for p1, n1, e1 in a:
        for p2, n2, e2 in b:
            p, n = p1 | p2, n1 | n2
            if p & n == 0:
                out.append((p, n, e1 | e2))
    return prune(out, work)


def to_core(f: Formula) -> Formula:
    """Rewrite an NNF formula over ``true false p !p & | X U R`` only."""
    memo: dict[int, Formula] = {}
    for g in f.subformulas():  # children first: no recursion
        op = g.op
        if op in ("true", "false", "ap") or g.is_literal:
            out = g
        else:
            args = tuple(memo[id(a)] for a in g.args)
            if op == "F":
                out = until(TRUE, args[0])
            elif op == "G":
                out = release(FALSE, args[0])
            elif op == "W":  # a W b = b R (a | b)
                out = release(args[1], lor(args[0], args[1]))
            elif op == "M":  # a M b = b U (a & b)
                out = until(args[1], land(args[0], args[1]))
            elif op in ("and", "or", "X", "U", "R"):
                out = Formula(op, args)
            else:
                raise ValueError(f"formula not in negation normal form: operator {op!r}")
        memo[id(g)] = out
    return memo[id(f)]


@dataclass(frozen=True)
class VWAA:
    """A very weak alternating automaton on bitmasks.

    Attributes
    ----------
    aps
        Proposition of bit ``i`` is ``aps[i]``.
    states
        The formula each state stands for.
    delta
        ``delta[q]``: the transitions ``(pos, neg, targets, mark)`` of state ``q``.
    initial
        The initial *conjunctions* (state masks); the automaton accepts if one of them does.
    final
        Mask of the states with an acceptance condition (``U`` states and ``G F`` states).
    """

    aps: tuple[str, ...]
    states: tuple[Formula, ...]
    delta: tuple[tuple[MarkedTrans, ...], ...]
    initial: tuple[int, ...]
    final: int


def _gf_arg(f: Formula) -> Formula | None:
    """``psi`` if the core formula ``f`` is ``G F psi`` (``false R (true U psi)``)."""
    if f.op == "R" and f.args[0] is FALSE and f.args[1].op == "U" and f.args[1].args[0] is TRUE:
        return f.args[1].args[1]
    return None


def prune_marked(ts: list[MarkedTrans], work: Work | None = None) -> list[MarkedTrans]:
    """:func:`prune` for marked transitions: a dominator must carry at least the same mark."""
    uniq = sorted(set(ts), key=lambda t: (_bits(t[0]) + _bits(t[1]) + _bits(t[2]) - t[3], t))
    kept: list[MarkedTrans] = []
    for t in uniq:
        if work is not None:
            work.charge(len(kept) + 1)
        p, n, e, m = t
        for kp, kn, ke, km in kept:
            if kp & ~p == 0 and kn & ~n == 0 and ke & ~e == 0 and km >= m:
                break
        else:
            kept.append(t)
    return kept


def _evaluate(root: Formula, memo: dict, deps, compute):
    """``memo[root]`` computed children first with an explicit stack (no recursion)."""
    if root in memo:
        return memo[root]
    stack = [root]
    while stack:
        g = stack[-1]
        if g in memo:
            stack.pop()
            continue
        missing = [d for d in deps(g) if d not in memo]
        if missing:
            stack.extend(missing)
            continue
        stack.pop()
        memo[g] = compute(g)
    return memo[root]


class _Builder:
    def __init__(self, aps: tuple[str, ...], work: Work | None = None) -> None:
        self.work = work
        self.bit = {a: 1 << i for i, a in enumerate(aps)}
        self.index: dict[Formula, int] = {}
        self.states: list[Formula] = []
        self.memo: dict[Formula, list[Trans]] = {}
        self.bar_memo: dict[Formula, list[int]] = {}

    def state(self, f: Formula) -> int:
        i = self.index.get(f)
        if i is None:
            i = len(self.states)
            self.index[f] = i
            self.states.append(f)
        return 1 << i

    def bar(self, f: Formula) -> list[int]:
        """The DNF of ``f`` over its maximal temporal subformulas (as state masks)."""
        return _evaluate(f, self.bar_memo, self._bar_deps, self._bar)

    @staticmethod
    def _bar_deps(f: Formula) -> tuple[Formula, ...]:
        return f.args if f.op in ("and", "or") else ()

    def _bar(self, f: Formula) -> list[int]:
        op = f.op
        if op == "true":
            out = [0]
        elif op == "false":
            out = []
        elif op == "and":
            a, b = (self.bar_memo[x] for x in f.args)
            if self.work is not None:
                self.work.charge(len(a) * len(b))
            out = [x | y for x in a for y in b]
        elif op == "or":
            a, b = (self.bar_memo[x] for x in f.args)
            both = prune_union([(0, 0, e) for e in a], [(0, 0, e) for e in b], self.work)
            return [e for _, _, e in both]
        else:
            out = [self.state(f)]
        return [e for _, _, e in prune([(0, 0, e) for e in out], self.work)]

    def delta(self, f: Formula) -> list[Trans]:
        """Gastin-Oddoux's ``delta(f)`` (unmarked), see the module docstring."""
        return _evaluate(f, self.memo, self._delta_deps, self._delta)

    def _delta_deps(self, f: Formula) -> tuple[Formula, ...]:
        if f.op == "R" and _gf_arg(f) is not None:
            return ()
        if f.op in ("and", "or", "U", "R"):
            return f.args
        return ()

    def _delta(self, f: Formula) -> list[Trans]:
        op = f.op
        d = self.memo
        w = self.work
        if op == "true":
            out = [(0, 0, 0)]
        elif op == "false":
            out = []
        elif op == "ap":
            out = [(self.bit[f.name], 0, 0)]
        elif op == "not":
            out = [(0, self.bit[f.args[0].name], 0)]
        elif op == "and":
            out = conjoin(d[f.args[0]], d[f.args[1]], w)
        elif op == "or":
            out = prune_union(d[f.args[0]], d[f.args[1]], w)
        elif op == "X":
            out = [(0, 0, e) for e in self.bar(f.args[0])]
        elif op == "U":
            a, b = f.args
            loop = conjoin(d[a], [(0, 0, self.state(f))], w)
            out = prune(d[b] + loop, w)
        elif op == "R":
            a, b = f.args
            if _gf_arg(f) is not None:  # as a conjunct, G F psi just keeps its state alive
                out = [(0, 0, self.state(f))]
            else:
                out = conjoin(d[b], prune(d[a] + [(0, 0, self.state(f))], w), w)
        else:
            raise ValueError(f"operator {op!r} not in the core fragment")
        return out

    def state_delta(self, f: Formula) -> list[MarkedTrans]:
        """The marked transitions of the state ``f`` (see the module docstring)."""
        me = self.state(f)
        psi = _gf_arg(f)
        if psi is not None:
            good = [(p, n, e | me, 1) for p, n, e in self.delta(psi)]
            return prune_marked(good + [(0, 0, me, 0)], self.work)
        marked = f.op == "U"
        return [(p, n, e, int(marked and not e & me)) for p, n, e in self.delta(f)]


def build_vwaa(f: Formula, aps: tuple[str, ...] | None = None, max_work: int | None = None) -> VWAA:
    """The VWAA of the NNF formula ``f`` (reachable states only).

    ``max_work`` bounds the transition products and dominance checks (the transition lists
    of one state can be exponential in the formula: ``G ((a_1 -> F b_1) & ... )`` has
    ``3^n``); past it :class:`~secmarl.errors.TranslationBudgetError` (stage ``vwaa``).  The
    active planning budget's clock is read on the way (:mod:`secmarl.ltl.work`).
    """
    core = to_core(f)
    if aps is None:
        aps = tuple(sorted(core.aps))
    work = Work("vwaa", max_work, "very weak alternating automaton's construction")
    b = _Builder(aps, work)
    initial = b.bar(core)
    deltas: list[list[MarkedTrans]] = []
    i = 0
    while i < len(b.states):  # states discovered while computing deltas
        work.size = len(b.states)
        deltas.append(b.state_delta(b.states[i]))
        i += 1
    final = 0
    for i, s in enumerate(b.states):
        if s.op == "U" or _gf_arg(s) is not None:
            final |= 1 << i
    return VWAA(aps, tuple(b.states), tuple(tuple(d) for d in deltas), tuple(initial), final)
