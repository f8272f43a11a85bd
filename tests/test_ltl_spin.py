"""Cross-check against SPIN's ``spin -f`` (skipped when ``spin`` is not on PATH).

SPIN 6.5 (Debian's package) rejects ``X`` and ``W``; the formulas sent to it are X-free and
``W``/``M`` are rewritten (``a W b = (a U b) || []a``, ``a M b = b U (a && b)``).  Each never
claim is parsed into a :class:`BuchiAutomaton` (``accept*`` labels are accepting; SPIN's
``atomic { (g) -> assert(!(g)) }`` shortcut is an edge on ``g`` into an accept-everything
state) and compared with the built-in automaton and the direct semantics on random lassos:
the 55 Dwyer-Avrunin-Corbett specification patterns (those free of ``X``) and random formulas.
"""

from __future__ import annotations

import random
import re
import shutil
import subprocess

import pytest

from secmarl.ltl import BuchiAutomaton, accepts_lasso, evaluate_lasso, parse, translate
from secmarl.ltl.backends import _boolean_cubes
from secmarl.ltl.formula import FALSE, TRUE, Formula, ap, rebuild
from secmarl.ltl.translate import ba_from_masks

SPIN = shutil.which("spin")
pytestmark = pytest.mark.skipif(SPIN is None, reason="spin is not on PATH (apt-get install spin)")

# Dwyer, Avrunin, Corbett: Property specification patterns (FMSP'98), as listed by Spot's
# genltl --dac-patterns (absence, existence, bounded existence, universality, precedence,
# response, precedence chains, response chains, constrained chains; 5 scopes each).
DAC = [
    "[](!p0)",
    "<>p2 -> (!p0 U p2)",
    "[](p1 -> [](!p0))",
    "[]((p1 & !p2 & <>p2) -> (!p0 U p2))",
    "[](p1 & !p2 -> (!p0 W p2))",
    "<>(p0)",
    "!p2 W (p0 & !p2)",
    "[](!p1) | <>(p1 & <>p0)",
    "[](p1 & !p2 -> (!p2 W (p0 & !p2)))",
    "[](p1 & !p2 -> (!p2 U (p0 & !p2)))",
    "(!p0 W (p0 W (!p0 W (p0 W []!p0))))",
    "<>p2 -> ((!p0 & !p2) U (p2 | ((p0 & !p2) U (p2 | ((!p0 & !p2) U (p2 | ((p0 & !p2) U (p2 | "
    "(!p0 U p2)))))))))",
    "<>p1 -> (!p1 U (p1 & (!p0 W (p0 W (!p0 W (p0 W []!p0))))))",
    "[]((p1 & <>p2) -> ((!p0 & !p2) U (p2 | ((p0 & !p2) U (p2 | ((!p0 & !p2) U (p2 | ((p0 & !p2) "
    "U (p2 | (!p0 U p2))))))))))",
    "[](p1 -> ((!p0 & !p2) U (p2 | ((p0 & !p2) U (p2 | ((!p0 & !p2) U (p2 | ((p0 & !p2) U (p2 | "
    "(!p0 W p2) | []p0)))))))))",
    "[](p0)",
    "<>p2 -> (p0 U p2)",
    "[](p1 -> [](p0))",
    "[]((p1 & !p2 & <>p2) -> (p0 U p2))",
    "[](p1 & !p2 -> (p0 W p2))",
    "!p0 W p3",
    "<>p2 -> (!p0 U (p3 | p2))",
    "[]!p1 | <>(p1 & (!p0 W p3))",
    "[]((p1 & !p2 & <>p2) -> (!p0 U (p3 | p2)))",
    "[](p1 & !p2 -> (!p0 W (p3 | p2)))",
    "[](p0 -> <>p3)",
    "<>p2 -> (p0 -> (!p2 U (p3 & !p2))) U p2",
    "[](p1 -> [](p0 -> <>p3))",
    "[]((p1 & !p2 & <>p2) -> ((p0 -> (!p2 U (p3 & !p2))) U p2))",
    "[](p1 & !p2 -> ((p0 -> (!p2 U (p3 & !p2))) W p2))",
    "<>p0 -> (!p0 U (p3 & !p0 & X(!p0 U p4)))",
    "<>p2 -> (!p0 U (p2 | (p3 & !p0 & X(!p0 U p4))))",
    "([]!p1) | (!p1 U (p1 & <>p0 -> (!p0 U (p3 & !p0 & X(!p0 U p4)))))",
    "[]((p1 & <>p2) -> (!p0 U (p2 | (p3 & !p0 & X(!p0 U p4)))))",
    "[](p1 -> (<>p0 -> (!p0 U (p2 | (p3 & !p0 & X(!p0 U p4))))))",
    "(<>(p3 & X<>p4)) -> ((!p3) U p0)",
    "<>p2 -> ((!(p3 & (!p2) & X(!p2 U (p4 & !p2)))) U (p2 | p0))",
    "([]!p1) | ((!p1) U (p1 & ((<>(p3 & X<>p4)) -> ((!p3) U p0))))",
    "[]((p1 & <>p2)->((!(p3 & (!p2) & X(!p2 U (p4 & !p2)))) U (p2|p0)))",
    "[](p1 -> (!(p3 & (!p2) & X(!p2 U (p4 & !p2))) U (p2 | p0) | [](!(p3 & X<>p4))))",
    "[] (p3 & X<> p4 -> X(<>(p4 & <> p0)))",
    "<>p2 -> (p3 & X(!p2 U p4) -> X(!p2 U (p4 & <> p0))) U p2",
    "[] (p1 -> [] (p3 & X<> p4 -> X(!p4 U (p4 & <> p0))))",
    "[] ((p1 & <>p2)->(p3 & X(!p2 U p4) -> X(!p2 U (p4 & <> p0))) U p2)",
    "[] (p1 -> (p3 & X(!p2 U p4) -> X(!p2 U (p4 & <> p0))) U (p2 | [] (p3 & X(!p2 U p4) -> "
    "X(!p2 U (p4 & <> p0)))))",
    "[] (p0 -> <>(p3 & X<>p4))",
    "<>p2 -> (p0 -> (!p2 U (p3 & !p2 & X(!p2 U p4)))) U p2",
    "[] (p1 -> [] (p0 -> (p3 & X<> p4)))",
    "[] ((p1 & <>p2) -> (p0 -> (!p2 U (p3 & !p2 & X(!p2 U p4)))) U p2)",
    "[] (p1 -> (p0 -> (!p2 U (p3 & !p2 & X(!p2 U p4)))) U (p2 | [] (p0 -> (p3 & X<> p4))))",
    "[] (p0 -> <>(p3 & !p5 & X(!p5 U p4)))",
    "<>p2 -> (p0 -> (!p2 U (p3 & !p2 & !p5 & X((!p2 & !p5) U p4)))) U p2",
    "[] (p1 -> [] (p0 -> (p3 & !p5 & X(!p5 U p4))))",
    "[] ((p1 & <>p2) -> (p0 -> (!p2 U (p3 & !p2 & !p5 & X((!p2 & !p5) U p4)))) U p2)",
    "[] (p1 -> (p0 -> (!p2 U (p3 & !p2 & !p5 & X((!p2 & !p5) U p4)))) U (p2 | [] (p0 -> (p3 & "
    "!p5 & X(!p5 U p4)))))",
]


_SPIN_BINARY = {"and": "&&", "or": "||", "implies": "->", "equiv": "<->", "U": "U", "R": "V"}


def _spin_node(op: str, a: list[str], name: str | None) -> str:
    if op in ("true", "false"):
        return op
    if op == "ap":
        return name
    if op == "X":
        raise ValueError("SPIN's Debian build rejects X")
    if op in ("not", "F", "G"):
        return {"not": "!", "F": "<>", "G": "[]"}[op] + f"({a[0]})"
    if op in _SPIN_BINARY:
        return f"(({a[0]}) {_SPIN_BINARY[op]} ({a[1]}))"
    if op == "xor":
        return f"!(({a[0]}) <-> ({a[1]}))"
    if op == "W":  # a W b = (a U b) || [] a
        return f"((({a[0]}) U ({a[1]})) || []({a[0]}))"
    return f"(({a[1]}) U (({a[0]}) && ({a[1]})))"  # M: a M b = b U (a && b)


def to_spin(f: Formula) -> str:
    """SPIN's LTL syntax, fully parenthesized (no X; W and M rewritten)."""
    out: dict[int, str] = {}
    for g in f.subformulas():
        out[id(g)] = _spin_node(g.op, [out[id(x)] for x in g.args], g.name)
    return out[id(f)]


_OPTION = re.compile(r"::\s*(.*?)\s*->\s*goto\s+(\w+)\s*$")
_ATOMIC = re.compile(r"::\s*atomic\s*\{\s*(.*?)\s*->\s*assert\(.*\)\s*\}\s*$")


def parse_never_claim(text: str, aps: frozenset[str]) -> BuchiAutomaton:
    """A never claim printed by ``spin -f`` as a Büchi automaton over ``aps``."""
    alias: dict[str, int] = {}
    accepting: set[int] = set()
    edges: dict[int, list[tuple[str, str]]] = {}
    pending: list[str] = []
    current = None
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("never") or line == "}" or line.startswith("/*"):
            continue
        if re.fullmatch(r"\w+:", line):
            pending.append(line[:-1])
            continue
        if pending:  # the labels just read name one new state
            current = len(edges)
            edges[current] = []
            for name in pending:
                alias[name] = current
                if name.startswith("accept"):
                    accepting.add(current)
            pending = []
        if line in ("do", "od;", "if", "fi;", "false;") or re.fullmatch(
            r"::\s*\(?false\)?;?", line
        ):
            continue  # no transition
        if line == "skip":
            edges[current].append(("1", "__self__"))
        elif m := _ATOMIC.match(line):
            edges[current].append((m.group(1), "__all__"))
        elif m := _OPTION.match(line):
            edges[current].append((m.group(1), m.group(2)))
        else:
            raise AssertionError(f"unexpected never-claim line {line!r}")
    all_state = len(edges)
    accepting.add(all_state)
    names = tuple(sorted(aps))
    trans: list[list[tuple[int, int, int]]] = [[] for _ in range(all_state + 1)]
    trans[all_state].append((0, 0, all_state))
    for s, opts in edges.items():
        for guard, target in opts:
            t = {"__self__": s, "__all__": all_state}.get(target)
            t = alias[target] if t is None else t
            g = parse(guard)
            for p, n in _boolean_cubes(g, names):
                trans[s].append((p, n, t))
    return ba_from_masks(trans, [0], accepting, names, aps)


SPIN_TIMEOUT = 1.0  # seconds; SPIN is exponential on some bounded-existence patterns


def spin_automaton(f: Formula) -> BuchiAutomaton:
    res = subprocess.run(
        [SPIN, "-f", to_spin(f)], capture_output=True, text=True, timeout=SPIN_TIMEOUT, check=False
    )
    assert res.returncode == 0 and "never" in res.stdout, res.stdout + res.stderr
    return parse_never_claim(res.stdout, f.aps)


def _agree(f: Formula, rng: random.Random, lassos: int) -> bool:
    """Compare on random lassos; ``False`` if SPIN did not finish within SPIN_TIMEOUT."""
    try:
        theirs = spin_automaton(f)
    except subprocess.TimeoutExpired:
        return False
    ours = translate(f)
    props = sorted(f.aps)
    for _ in range(lassos):
        pre = [frozenset(p for p in props if rng.random() < 0.5) for _ in range(rng.randint(0, 3))]
        cyc = [frozenset(p for p in props if rng.random() < 0.5) for _ in range(rng.randint(1, 3))]
        truth = evaluate_lasso(f, pre, cyc)
        assert accepts_lasso(theirs, pre, cyc) == truth, ("spin", str(f), pre, cyc)
        assert accepts_lasso(ours, pre, cyc) == truth, ("builtin", str(f), pre, cyc)
    return True


def test_never_claim_parser_on_known_shapes() -> None:
    for text, word, expect in [
        ("p U q", ([], [frozenset({"q"})]), True),
        ("true", ([], [frozenset()]), True),
        ("p && !p", ([], [frozenset({"p"})]), False),
        ("<>[]p", ([frozenset()], [frozenset({"p"})]), True),
        ("[]<>p && <>q", ([frozenset({"q"})], [frozenset()]), False),
    ]:
        f = parse(text.replace("&&", "&"))
        assert accepts_lasso(spin_automaton(f), *word) == expect, text


def test_dwyer_patterns_agree_with_spin() -> None:
    assert len(DAC) == 55
    rng = random.Random(55)
    checked = x_free = 0
    for text in DAC:
        f = parse(text)
        if any(g.op == "X" for g in f.subformulas()):
            continue  # Debian's SPIN rejects X
        x_free += 1
        checked += _agree(f, rng, 40)
    assert x_free == 30 and checked >= 25  # a few make SPIN itself run for minutes


def _random_formula(rng: random.Random, depth: int, props: list[str]) -> Formula:
    if depth == 0 or rng.random() < 0.25:
        r = rng.random()
        return TRUE if r < 0.03 else FALSE if r < 0.06 else ap(rng.choice(props))
    if rng.random() < 0.35:
        return rebuild(rng.choice(["not", "F", "G"]), (_random_formula(rng, depth - 1, props),))
    op = rng.choice(["and", "or", "U", "R", "W", "M", "implies", "equiv"])
    return rebuild(
        op, (_random_formula(rng, depth - 1, props), _random_formula(rng, depth - 1, props))
    )


def test_random_x_free_formulas_agree_with_spin() -> None:
    rng = random.Random(2026)
    checked = 0
    for _ in range(120):
        f = _random_formula(rng, rng.choice([3, 4]), ["a", "b", "c"][: rng.choice([2, 3])])
        checked += _agree(f, rng, 12)
    assert checked >= 110
