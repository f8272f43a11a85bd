"""Exact LTL semantics on lasso words ``u v^omega`` (direct and via an automaton).

A lasso with prefix ``u`` (length ``k``) and cycle ``v`` (length ``m >= 1``) has ``k + m``
distinct positions; position ``i`` is followed by ``i + 1``, except the last, which is followed
by ``k`` (the start of the cycle).  :func:`evaluate_lasso` computes the truth value of every
subformula at every position bottom-up straight from the LTL semantics (``U F M`` as least,
``R G W`` as greatest fixpoints along the successor function) - no automaton is involved, so it
serves as an independent oracle.  :func:`accepts_lasso` builds the product of a Büchi automaton
with the lasso and looks for a reachable accepting cycle.

Examples
--------
>>> from secmarl.ltl.parser import parse
>>> a, e = frozenset({"a"}), frozenset()
>>> evaluate_lasso(parse("G F a"), [a], [e]), evaluate_lasso(parse("G F a"), [e], [e, a])
(False, True)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from secmarl.ltl.automaton import BuchiAutomaton, Letter, strongly_connected_components
from secmarl.ltl.formula import Formula

__all__ = ["evaluate_lasso", "accepts_lasso", "normalize_lasso"]


def normalize_lasso(
    prefix: Sequence[Iterable[str]], cycle: Sequence[Iterable[str]]
) -> tuple[tuple[Letter, ...], tuple[Letter, ...]]:
    """Letters as frozensets; raises ``ValueError`` on an empty cycle."""
    pre = tuple(a if isinstance(a, frozenset) else frozenset(a) for a in prefix)
    cyc = tuple(a if isinstance(a, frozenset) else frozenset(a) for a in cycle)
    if not cyc:
        raise ValueError("a lasso word needs a non-empty cycle")
    for a in (*pre, *cyc):
        if any(not isinstance(x, str) for x in a):
            raise ValueError(f"letters are sets of proposition names, got {sorted(a, key=str)}")
    return pre, cyc


def _fixpoint(n: int, succ: list[int], step, least: bool) -> list[bool]:
    val = [not least] * n
    while True:
        changed = False
        for i in range(n - 1, -1, -1):
            v = step(i, val[succ[i]])
            if v != val[i]:
                val[i] = v
                changed = True
        if not changed:
            return val


def evaluate_lasso(
    formula: Formula | str, prefix: Sequence[Iterable[str]], cycle: Sequence[Iterable[str]]
) -> bool:
    """Whether ``prefix cycle^omega`` satisfies ``formula`` (direct semantics).

    Parameters
    ----------
    formula
        A formula or its text.
    prefix, cycle
        Sequences of letters (sets of the propositions that are true); ``cycle`` non-empty.
    """
    if isinstance(formula, str):
        from secmarl.ltl.parser import parse

        formula = parse(formula)
    pre, cyc = normalize_lasso(prefix, cycle)
    word = pre + cyc
    n = len(word)
    succ = list(range(1, n)) + [len(pre)]
    val: dict[int, list[bool]] = {}
    for g in formula.subformulas():
        op = g.op
        args = [val[id(a)] for a in g.args]
        if op == "true":
            out = [True] * n
        elif op == "false":
            out = [False] * n
        elif op == "ap":
            out = [g.name in a for a in word]
        elif op == "not":
            out = [not x for x in args[0]]
        elif op == "and":
            out = [x and y for x, y in zip(*args, strict=True)]
        elif op == "or":
            out = [x or y for x, y in zip(*args, strict=True)]
        elif op == "xor":
            out = [x != y for x, y in zip(*args, strict=True)]
        elif op == "implies":
            out = [(not x) or y for x, y in zip(*args, strict=True)]
        elif op == "equiv":
            out = [x == y for x, y in zip(*args, strict=True)]
        elif op == "X":
            out = [args[0][succ[i]] for i in range(n)]
        elif op == "F":
            a = args[0]
            out = _fixpoint(n, succ, lambda i, nxt, a=a: a[i] or nxt, least=True)
        elif op == "G":
            a = args[0]
            out = _fixpoint(n, succ, lambda i, nxt, a=a: a[i] and nxt, least=False)
        elif op == "U":
            a, b = args
            out = _fixpoint(n, succ, lambda i, nxt, a=a, b=b: b[i] or (a[i] and nxt), True)
        elif op == "W":
            a, b = args
            out = _fixpoint(n, succ, lambda i, nxt, a=a, b=b: b[i] or (a[i] and nxt), False)
        elif op == "R":
            a, b = args
            out = _fixpoint(n, succ, lambda i, nxt, a=a, b=b: b[i] and (a[i] or nxt), False)
        elif op == "M":
            a, b = args
            out = _fixpoint(n, succ, lambda i, nxt, a=a, b=b: b[i] and (a[i] or nxt), True)
        else:  # pragma: no cover
            raise ValueError(f"unknown operator {op!r}")
        val[id(g)] = out
    return val[id(formula)][0]


def accepts_lasso(
    aut: BuchiAutomaton, prefix: Sequence[Iterable[str]], cycle: Sequence[Iterable[str]]
) -> bool:
    """Whether the Büchi automaton ``aut`` accepts ``prefix cycle^omega``.

    Product nodes ``(s, i)``: the automaton is in ``s`` before reading position ``i``; the word
    is accepted iff a reachable product SCC with a cycle contains an accepting ``s``.
    """
    pre, cyc = normalize_lasso(prefix, cycle)
    word = pre + cyc
    n = len(word)
    succ_pos = list(range(1, n)) + [len(pre)]
    tables = [aut.table(a) for a in word]

    def succ(node: int) -> list[int]:
        s, i = divmod(node, n)
        j = succ_pos[i]
        return [t * n + j for t in tables[i][s]]

    roots = [s * n for s in aut.initial]
    for comp in strongly_connected_components(aut.n_states * n, succ, roots):
        if not any(node // n in aut.accepting for node in comp):
            continue
        if len(comp) > 1 or comp[0] in succ(comp[0]):
            return True
    return False
