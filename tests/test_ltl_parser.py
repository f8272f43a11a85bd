"""Parser: Spot's precedence and associativity, round trip, quoting, errors with positions."""

from __future__ import annotations

import random

import pytest

from secmarl.errors import InputError, LTLSyntaxError
from secmarl.ltl import parse
from secmarl.ltl.formula import (
    FALSE,
    TRUE,
    Formula,
    always,
    ap,
    equiv,
    eventually,
    implies,
    land,
    lnot,
    lor,
    lxor,
    next_,
    rebuild,
    release,
    strong_release,
    until,
    weak_until,
)

a, b, c, d = ap("a"), ap("b"), ap("c"), ap("d")

# Expected trees follow Spot's parsetl.yy: -> <-> (right) < | < xor < & < U R W M (right)
# < unary operators.
PRECEDENCE = [
    ("a | b & c", lor(a, land(b, c))),
    ("a & b | c", lor(land(a, b), c)),
    ("a xor b & c", lxor(a, land(b, c))),
    ("a | b xor c", lor(a, lxor(b, c))),
    ("a -> b | c", implies(a, lor(b, c))),
    ("a -> b -> c", implies(a, implies(b, c))),
    ("a <-> b -> c", equiv(a, implies(b, c))),
    ("a & b & c", land(land(a, b), c)),
    ("a | b | c", lor(lor(a, b), c)),
    ("a U b U c", until(a, until(b, c))),
    ("a U b & c", land(until(a, b), c)),
    ("a & b U c", land(a, until(b, c))),
    ("!a U b", until(lnot(a), b)),
    ("F a U b", until(eventually(a), b)),
    ("X a & b", land(next_(a), b)),
    ("G F a", always(eventually(a))),
    ("GFa", always(eventually(a))),
    ("[]<>a", always(eventually(a))),
    ("~a", lnot(a)),
    ("a R b W c M d", release(a, weak_until(b, strong_release(c, d)))),
    ("a V b", release(a, b)),
    ("a && b || c", lor(land(a, b), c)),
    ("a => b <=> c", implies(a, equiv(b, c))),
    ("a ^ b", lxor(a, b)),
    ("true & 1 | false & 0", lor(land(TRUE, TRUE), land(FALSE, FALSE))),
    ("TRUE", TRUE),
    ('"F" & "a b"', land(ap("F"), ap("a b"))),
    ("X1 & aUb", land(ap("X1"), ap("aUb"))),
    ("Fun", eventually(ap("un"))),
    ("(a -> b) -> c", implies(implies(a, b), c)),
    ("scan_1 & F transmit_2", land(ap("scan_1"), eventually(ap("transmit_2")))),
]


@pytest.mark.parametrize(("text", "tree"), PRECEDENCE)
def test_precedence_and_associativity(text: str, tree: Formula) -> None:
    assert parse(text) is tree


def random_formula(rng: random.Random, depth: int, props: list[str]) -> Formula:
    if depth == 0 or rng.random() < 0.2:
        r = rng.random()
        return TRUE if r < 0.05 else FALSE if r < 0.1 else ap(rng.choice(props))
    if rng.random() < 0.4:
        return rebuild(rng.choice(["not", "X", "F", "G"]), (random_formula(rng, depth - 1, props),))
    op = rng.choice(["and", "or", "xor", "implies", "equiv", "U", "R", "W", "M"])
    return rebuild(
        op, (random_formula(rng, depth - 1, props), random_formula(rng, depth - 1, props))
    )


def test_round_trip_random() -> None:
    rng = random.Random(7)
    props = ["a", "b", "F", "x y", "true_1", "G0", "U", "xor"]
    for _ in range(2000):
        f = random_formula(rng, 5, props)
        assert parse(str(f)) is f


def test_hash_consing() -> None:
    assert parse("a & F b") is parse("(a) & (F (b))")
    assert parse("a & b") is not parse("b & a")


@pytest.mark.parametrize(
    ("text", "position"),
    [
        ("a & (b", 6),
        ("a &", 3),
        ("", 0),
        ("   ", 0),
        (")", 0),
        ("a b", 2),
        ("a # b", 2),
        ("3 & a", 0),
        ('"abc', 0),
        ("(a | b))", 7),
        ("G", 1),
        ("a U U b", 4),
    ],
)
def test_syntax_errors_point_at_the_character(text: str, position: int) -> None:
    with pytest.raises(LTLSyntaxError) as info:
        parse(text)
    err = info.value
    assert err.position == position
    assert isinstance(err, InputError)
    lines = str(err).splitlines()
    assert lines[1] == "  " + text
    assert lines[2] == "  " + " " * position + "^"
    assert f"position {position}" in lines[0]
