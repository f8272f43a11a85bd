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
its temporal subformulas (states).  The co-Büchi final states are the ``U`` states.  Each list
is reduced by Gastin and Oddoux's simplification: ``(a1, e1)`` is dropped when another
``(a2, e2)`` has ``a1 => a2`` and ``e2`` a subset of ``e1``.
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

__all__ = ["VWAA", "build_vwaa", "to_core", "prune", "conjoin", "Trans"]

Trans = tuple[int, int, int]  # (pos mask, neg mask, target-state mask)


def _bits(x: int) -> int:
    return x.bit_count()


def prune(ts: list[Trans]) -> list[Trans]:
    """Remove duplicates and transitions dominated by another (weaker guard, fewer targets)."""
    uniq = sorted(set(ts), key=lambda t: (_bits(t[0]) + _bits(t[1]) + _bits(t[2]), t))
    kept: list[Trans] = []
    for p, n, e in uniq:
        for kp, kn, ke in kept:
            if kp & ~p == 0 and kn & ~n == 0 and ke & ~e == 0:
                break
        else:
            kept.append((p, n, e))
    return kept


def conjoin(a: list[Trans], b: list[Trans]) -> list[Trans]:
    """The product ``a (x) b`` (contradictory cubes dropped), pruned."""
    out = []
    for p1, n1, e1 in a:
        for p2, n2, e2 in b:
            p, n = p1 | p2, n1 | n2
            if p & n == 0:
                out.append((p, n, e1 | e2))
    return prune(out)


def to_core(f: Formula) -> Formula:
    """Rewrite an NNF formula over ``true false p !p & | X U R`` only."""
    memo: dict[int, Formula] = {}

    def go(g: Formula) -> Formula:
        hit = memo.get(id(g))
        if hit is not None:
            return hit
        op = g.op
        if op in ("true", "false", "ap") or g.is_literal:
            out = g
        else:
            args = tuple(go(a) for a in g.args)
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
        return out

    return go(f)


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
        ``delta[q]``: the transitions of state ``q``.
    initial
        The initial *conjunctions* (state masks); the automaton accepts if one of them does.
    final
        Mask of the co-Büchi final states (the ``U`` states).
    """

    aps: tuple[str, ...]
    states: tuple[Formula, ...]
    delta: tuple[tuple[Trans, ...], ...]
    initial: tuple[int, ...]
    final: int


class _Builder:
    def __init__(self, aps: tuple[str, ...]) -> None:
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
        hit = self.bar_memo.get(f)
        if hit is not None:
            return hit
        op = f.op
        if op == "true":
            out = [0]
        elif op == "false":
            out = []
        elif op == "and":
            a, b = (self.bar(x) for x in f.args)
            out = [x | y for x in a for y in b]
        elif op == "or":
            out = self.bar(f.args[0]) + self.bar(f.args[1])
        else:
            out = [self.state(f)]
        out = [e for _, _, e in prune([(0, 0, e) for e in out])]
        self.bar_memo[f] = out
        return out

    def delta(self, f: Formula) -> list[Trans]:
        hit = self.memo.get(f)
        if hit is not None:
            return hit
        op = f.op
        if op == "true":
            out = [(0, 0, 0)]
        elif op == "false":
            out = []
        elif op == "ap":
            out = [(self.bit[f.name], 0, 0)]
        elif op == "not":
            out = [(0, self.bit[f.args[0].name], 0)]
        elif op == "and":
            out = conjoin(self.delta(f.args[0]), self.delta(f.args[1]))
        elif op == "or":
            out = prune(self.delta(f.args[0]) + self.delta(f.args[1]))
        elif op == "X":
            out = [(0, 0, e) for e in self.bar(f.args[0])]
        elif op == "U":
            a, b = f.args
            loop = conjoin(self.delta(a), [(0, 0, self.state(f))])
            out = prune(self.delta(b) + loop)
        elif op == "R":
            a, b = f.args
            out = conjoin(self.delta(b), prune(self.delta(a) + [(0, 0, self.state(f))]))
        else:
            raise ValueError(f"operator {op!r} not in the core fragment")
        self.memo[f] = out
        return out


def build_vwaa(f: Formula, aps: tuple[str, ...] | None = None) -> VWAA:
    """The VWAA of the NNF formula ``f`` (reachable states only)."""
    core = to_core(f)
    if aps is None:
        aps = tuple(sorted(core.aps))
    b = _Builder(aps)
    initial = b.bar(core)
    deltas: list[list[Trans]] = []
    i = 0
    while i < len(b.states):  # states discovered while computing deltas
        deltas.append(b.delta(b.states[i]))
        i += 1
    final = 0
    for i, s in enumerate(b.states):
        if s.op == "U":
            final |= 1 << i
    return VWAA(aps, tuple(b.states), tuple(tuple(d) for d in deltas), tuple(initial), final)
