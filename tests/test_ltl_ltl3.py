"""LTL3 verdicts against brute force over all lasso extensions up to a bound."""

from __future__ import annotations

import itertools
import random

import pytest

from secmarl.ltl import Monitor, evaluate_lasso, ltl3, parse
from secmarl.ltl.formula import FALSE, TRUE, Formula, ap, rebuild

PROPS = ["a", "b"]
LETTERS = [frozenset(s) for k in range(3) for s in itertools.combinations(PROPS, k)]
# every extension v w^omega with |v| <= 1 and 1 <= |w| <= 2
EXTENSIONS = [
    (list(v), list(w))
    for k in range(2)
    for m in range(1, 3)
    for v in itertools.product(LETTERS, repeat=k)
    for w in itertools.product(LETTERS, repeat=m)
]


def brute_verdict(f: Formula, prefix) -> str:
    values = {evaluate_lasso(f, list(prefix) + v, w) for v, w in EXTENSIONS}
    if values == {True}:
        return "satisfied"
    if values == {False}:
        return "violated"
    return "inconclusive"


def random_formula(rng: random.Random, depth: int) -> Formula:
    if depth == 0 or rng.random() < 0.3:
        r = rng.random()
        return TRUE if r < 0.05 else FALSE if r < 0.1 else ap(rng.choice(PROPS))
    if rng.random() < 0.45:
        return rebuild(rng.choice(["not", "X", "F", "G"]), (random_formula(rng, depth - 1),))
    op = rng.choice(["and", "or", "U", "R", "W", "implies"])
    return rebuild(op, (random_formula(rng, depth - 1), random_formula(rng, depth - 1)))


def test_ltl3_matches_brute_force() -> None:
    rng = random.Random(5)
    for _ in range(120):
        f = random_formula(rng, 3)
        for _ in range(3):
            prefix = [rng.choice(LETTERS) for _ in range(rng.randint(0, 3))]
            assert ltl3(f, prefix) == brute_verdict(f, prefix), (str(f), prefix)


A, B, E = frozenset({"a"}), frozenset({"b"}), frozenset()


@pytest.mark.parametrize(
    ("text", "prefix", "verdict"),
    [
        ("F a", [E, A], "satisfied"),
        ("F a", [E, E], "inconclusive"),
        ("G a", [A, E], "violated"),
        ("G a", [A, A], "inconclusive"),
        ("G F a", [A], "inconclusive"),
        ("a U b", [A, B], "satisfied"),
        ("a U b", [A, E], "violated"),
        ("X a", [], "inconclusive"),
        ("true", [], "satisfied"),
        ("false", [], "violated"),
        ("G a & F !a", [], "violated"),
    ],
)
def test_hand_verdicts(text, prefix, verdict) -> None:
    assert ltl3(parse(text), prefix) == verdict == brute_verdict(parse(text), prefix)


def test_monitor_is_incremental() -> None:
    m = Monitor("G !b & F a")
    word = [E, E, A, E, B, E]
    for k, letter in enumerate(word, start=1):
        assert m.step(letter) == ltl3("G !b & F a", word[:k])
    m.reset()
    assert m.verdict == "inconclusive"
