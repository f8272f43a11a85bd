"""Direct lasso semantics against a path-walking oracle; automaton acceptance on hand cases."""

from __future__ import annotations

import random
from functools import cache

import pytest

from secmarl.ltl import BuchiAutomaton, Cube, Edge, Guard, accepts_lasso, evaluate_lasso, parse
from secmarl.ltl.formula import FALSE, TRUE, Formula, ap, rebuild


def walk_semantics(f: Formula, prefix, cycle) -> bool:
    """Textbook semantics by walking the lasso: a run from a position repeats after N steps."""
    word = list(prefix) + list(cycle)
    n = len(word)

    def nxt(i: int) -> int:
        return i + 1 if i + 1 < n else len(prefix)

    def path(i: int):
        for _ in range(n + 1):
            yield i
            i = nxt(i)

    @cache
    def holds(g: Formula, i: int) -> bool:
        op, args = g.op, g.args
        if op == "true":
            return True
        if op == "false":
            return False
        if op == "ap":
            return g.name in word[i]
        if op == "not":
            return not holds(args[0], i)
        if op == "and":
            return holds(args[0], i) and holds(args[1], i)
        if op == "or":
            return holds(args[0], i) or holds(args[1], i)
        if op == "xor":
            return holds(args[0], i) != holds(args[1], i)
        if op == "implies":
            return (not holds(args[0], i)) or holds(args[1], i)
        if op == "equiv":
            return holds(args[0], i) == holds(args[1], i)
        if op == "X":
            return holds(args[0], nxt(i))
        if op == "F":
            return any(holds(args[0], j) for j in path(i))
        if op == "G":
            return all(holds(args[0], j) for j in path(i))
        a, b = args
        for j in path(i):
            if op in ("U", "W"):
                if holds(b, j):
                    return True
                if not holds(a, j):
                    return False
            else:  # R, M: b must hold until and including the first a
                if not holds(b, j):
                    return False
                if holds(a, j):
                    return True
        return op in ("W", "R")  # the walk looped without deciding

    return holds(f, 0)


def random_formula(rng: random.Random, depth: int, props: list[str]) -> Formula:
    if depth == 0 or rng.random() < 0.25:
        r = rng.random()
        return TRUE if r < 0.05 else FALSE if r < 0.1 else ap(rng.choice(props))
    if rng.random() < 0.4:
        return rebuild(rng.choice(["not", "X", "F", "G"]), (random_formula(rng, depth - 1, props),))
    op = rng.choice(["and", "or", "U", "R", "W", "M", "implies", "equiv", "xor"])
    return rebuild(
        op, (random_formula(rng, depth - 1, props), random_formula(rng, depth - 1, props))
    )


def test_direct_semantics_matches_walking_oracle() -> None:
    rng = random.Random(11)
    props = ["a", "b", "c"]
    for _ in range(1500):
        f = random_formula(rng, 5, props)
        prefix = [
            frozenset(p for p in props if rng.random() < 0.5) for _ in range(rng.randint(0, 4))
        ]
        cycle = [
            frozenset(p for p in props if rng.random() < 0.5) for _ in range(rng.randint(1, 4))
        ]
        assert evaluate_lasso(f, prefix, cycle) == walk_semantics(f, prefix, cycle), str(f)


A, E = frozenset({"a"}), frozenset()


@pytest.mark.parametrize(
    ("text", "prefix", "cycle", "expected"),
    [
        ("G F a", [A], [E], False),
        ("G F a", [E], [E, A], True),
        ("F G a", [E, E], [A], True),
        ("X a", [E, A], [E], True),
        ("X a", [A, E], [A], False),
        ("a U b", [A, A], [frozenset({"b"})], True),
        ("a U b", [A, E], [frozenset({"b"})], False),
        ("a W b", [], [A], True),
        ("a U b", [], [A], False),
        ("a R b", [], [frozenset({"b"})], True),
        ("a M b", [], [frozenset({"b"})], False),
        ("a M b", [frozenset({"b"})], [frozenset({"a", "b"})], True),
    ],
)
def test_hand_examples(text, prefix, cycle, expected) -> None:
    assert evaluate_lasso(parse(text), prefix, cycle) is expected
    assert evaluate_lasso(text, prefix, cycle) is expected


def test_accepts_lasso_hand_automaton() -> None:
    # F G a: guess the point after which a holds forever
    a = Guard((Cube(frozenset({"a"}), frozenset()),))
    aut = BuchiAutomaton(
        2,
        (0,),
        frozenset({1}),
        (Edge(0, 0, Guard.true()), Edge(0, 1, a), Edge(1, 1, a)),
        frozenset({"a"}),
    )
    assert accepts_lasso(aut, [E, E], [A])
    assert not accepts_lasso(aut, [A], [A, E])
    assert accepts_lasso(aut, [], [A])
    # an accepting state reachable only in the prefix does not count
    bad = BuchiAutomaton(
        2, (0,), frozenset({0}), (Edge(0, 1, Guard.true()), Edge(1, 1, Guard.true())), frozenset()
    )
    assert not accepts_lasso(bad, [E], [E])


def test_empty_cycle_rejected() -> None:
    with pytest.raises(ValueError, match="non-empty cycle"):
        evaluate_lasso(parse("a"), [A], [])
