"""Built-in translation against the direct lasso semantics (an automaton-free oracle)."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from secmarl.ltl import (
    BuchiAutomaton,
    Cube,
    Edge,
    Guard,
    accepts_lasso,
    evaluate_lasso,
    parse,
    translate,
)
from secmarl.ltl.formula import FALSE, TRUE, Formula, ap, lnot, rebuild

CASE_STUDY = "G F (scan_1 & F (encode_1 & F transmit_2)) & F inspect_2 & G !obs"


def random_formula(rng: random.Random, depth: int, props: list[str]) -> Formula:
    if depth == 0 or rng.random() < 0.25:
        r = rng.random()
        return TRUE if r < 0.04 else FALSE if r < 0.08 else ap(rng.choice(props))
    if rng.random() < 0.4:
        return rebuild(rng.choice(["not", "X", "F", "G"]), (random_formula(rng, depth - 1, props),))
    op = rng.choice(["and", "or", "U", "R", "W", "M", "implies", "equiv", "xor"])
    return rebuild(
        op, (random_formula(rng, depth - 1, props), random_formula(rng, depth - 1, props))
    )


def random_letter(rng: random.Random, props: list[str]) -> frozenset[str]:
    return frozenset(p for p in props if rng.random() < 0.5)


@pytest.mark.parametrize("seed", range(4))
def test_automaton_agrees_with_direct_semantics(seed: int) -> None:
    """500 formulas per seed (2000 in all), each on 6 random lassos, and their negations."""
    rng = random.Random(seed)
    for _ in range(500):
        props = ["a", "b", "c"][: rng.choice([2, 3])]
        f = random_formula(rng, 4, props)
        pos, neg = translate(f), translate(lnot(f))
        for _ in range(6):
            prefix = [random_letter(rng, props) for _ in range(rng.randint(0, 3))]
            cycle = [random_letter(rng, props) for _ in range(rng.randint(1, 3))]
            truth = evaluate_lasso(f, prefix, cycle)
            assert accepts_lasso(pos, prefix, cycle) == truth, (str(f), prefix, cycle)
            assert accepts_lasso(neg, prefix, cycle) != truth, (str(f), prefix, cycle)


def all_lassos(props: list[str], max_prefix: int, max_cycle: int):
    letters = [
        frozenset(s) for k in range(len(props) + 1) for s in itertools.combinations(props, k)
    ]
    for k in range(max_prefix + 1):
        for m in range(1, max_cycle + 1):
            for pre in itertools.product(letters, repeat=k):
                for cyc in itertools.product(letters, repeat=m):
                    yield pre, cyc


@pytest.mark.parametrize(
    "text",
    [
        CASE_STUDY,
        "G (a -> F b)",
        "a U (b R c)",
        "G F a & G F b -> G F c",
        "F G a | G F !a",
        "(a W b) M c",
        "X X a <-> F b",
        "!(a U b) xor G c",
    ],
)
def test_exhaustive_small_lassos(text: str) -> None:
    f = parse(text)
    props = sorted(f.aps)
    if len(props) > 3:  # the case study: fix the irrelevant ones to keep it small
        lassos = [
            ([x | {"scan_1"} for x in pre], [x | {"encode_1"} for x in cyc])
            for pre, cyc in all_lassos(["inspect_2", "transmit_2", "obs"], 1, 2)
        ] + list(all_lassos(["scan_1", "encode_1", "transmit_2"], 1, 2))
    else:
        lassos = all_lassos(props, 2, 2)
    pos, neg = translate(f), translate(lnot(f))
    for pre, cyc in lassos:
        truth = evaluate_lasso(f, pre, cyc)
        assert accepts_lasso(pos, pre, cyc) == truth
        assert accepts_lasso(neg, pre, cyc) != truth


def test_case_study_is_small() -> None:
    aut = translate(CASE_STUDY)
    # one state per stage of scan -> encode -> transmit plus the inspect obligation
    assert aut.n_states <= 6
    assert aut.aps == {"scan_1", "encode_1", "transmit_2", "inspect_2", "obs"}
    assert all("obs" in cube.neg for e in aut.edges for cube in e.guard.cubes)


def brute_successors(aut: BuchiAutomaton, s: int, letter: frozenset[str]) -> tuple[int, ...]:
    return tuple(sorted({e.target for e in aut.edges if e.source == s and e.guard.holds(letter)}))


def test_successors_step_and_tables() -> None:
    aut = translate("G (a -> X (b U c)) & F G !d")
    props = sorted(aut.aps) + ["other"]
    letters = [
        frozenset(s) for k in range(len(props) + 1) for s in itertools.combinations(props, k)
    ]
    table = aut.transition_table(letters)
    matrix = aut.transition_matrix(letters)
    for i, letter in enumerate(letters):
        for s in range(aut.n_states):
            expect = brute_successors(aut, s, letter)
            assert aut.successors(s, letter) == expect
            assert aut.successors(s, set(letter)) == expect
            assert table[i][s] == expect
            assert tuple(map(int, matrix[i, s].nonzero()[0])) == expect
        assert aut.step(range(aut.n_states), letter) == frozenset(
            t for s in range(aut.n_states) for t in brute_successors(aut, s, letter)
        )


def test_guards_are_cubes_without_contradictions() -> None:
    aut = translate("(a U b) & G (c -> X !a) & F (a & !c)")
    for e in aut.edges:
        assert e.guard.cubes
        for cube in e.guard.cubes:
            assert not cube.pos & cube.neg
            assert cube.pos | cube.neg <= aut.aps


def brute_distance(aut: BuchiAutomaton) -> list[float]:
    succ = {s: {e.target for e in aut.edges if e.source == s} for s in range(aut.n_states)}

    def reach(s: int) -> dict[int, int]:
        dist, frontier = {s: 0}, [s]
        while frontier:
            nxt = []
            for x in frontier:
                for y in succ[x]:
                    if y not in dist:
                        dist[y] = dist[x] + 1
                        nxt.append(y)
            frontier = nxt
        return dist

    good = [f for f in aut.accepting if any(f in reach(t) for t in succ[f])]
    out = []
    for s in range(aut.n_states):
        r = reach(s)
        out.append(min((r[f] for f in good if f in r), default=math.inf))
    return out


def test_distance_to_accepting_hand_made() -> None:
    true = Guard.true()
    # 0 -> 1 -> 2 (accepting, no cycle); 0 -> 3 -> 4 <-> 4 (accepting self-loop); 5 isolated
    aut = BuchiAutomaton(
        6,
        (0,),
        frozenset({2, 4}),
        tuple(Edge(s, t, true) for s, t in [(0, 1), (1, 2), (0, 3), (3, 4), (4, 4)]),
        frozenset(),
    )
    assert aut.distance_to_accepting() == (2, math.inf, math.inf, 1, 0, math.inf)
    assert list(aut.distance_to_accepting()) == brute_distance(aut)


def test_distance_to_accepting_random() -> None:
    rng = random.Random(3)
    for _ in range(200):
        n = rng.randint(1, 7)
        pairs = {(rng.randrange(n), rng.randrange(n)) for _ in range(rng.randint(0, 12))}
        aut = BuchiAutomaton(
            n,
            (0,),
            frozenset(s for s in range(n) if rng.random() < 0.3),
            tuple(Edge(s, t, Guard.true()) for s, t in sorted(pairs)),
            frozenset(),
        )
        assert list(aut.distance_to_accepting()) == brute_distance(aut)


def test_json_round_trip_and_dot() -> None:
    aut = translate(CASE_STUDY)
    back = BuchiAutomaton.from_json(aut.to_json())
    assert back == aut
    dot = aut.to_dot()
    assert dot.startswith("digraph") and dot.count("->") == len(aut.edges) + len(aut.initial)


def test_unsatisfiable_and_valid() -> None:
    empty = translate("a & !a")
    assert empty.is_empty() and empty.initial == (0,) and not empty.edges
    valid = translate("G F a | F G !a")
    assert not valid.is_empty()
    assert accepts_lasso(valid, [], [frozenset()])


def test_cube_rejects_contradiction() -> None:
    with pytest.raises(ValueError, match="contradictory"):
        Cube(frozenset({"a"}), frozenset({"a"}))


def plain_ltl2ba(f: Formula, top: bool = False) -> BuchiAutomaton:
    """Steps 1-4 only (Gastin-Oddoux, no extra reductions), identity order, level 0 or r."""
    from secmarl.ltl.formula import nnf, simplify
    from secmarl.ltl.gba import build_ba
    from secmarl.ltl.translate import ba_from_masks
    from secmarl.ltl.vwaa import build_vwaa

    aps = tuple(sorted(f.aps))
    trans, init, acc = build_ba(build_vwaa(simplify(nnf(f)), aps), start_top=top)
    return ba_from_masks(trans, init, acc, aps, f.aps)


def test_plain_pipeline_is_correct_and_reductions_never_grow() -> None:
    rng = random.Random(99)
    for _ in range(300):
        props = ["a", "b", "c"][: rng.choice([2, 3])]
        f = random_formula(rng, 4, props)
        plain, reduced = plain_ltl2ba(f), translate(f)
        top = plain_ltl2ba(f, top=True)
        assert reduced.n_states <= max(plain.n_states, 1)
        for _ in range(4):
            prefix = [random_letter(rng, props) for _ in range(rng.randint(0, 3))]
            cycle = [random_letter(rng, props) for _ in range(rng.randint(1, 3))]
            truth = evaluate_lasso(f, prefix, cycle)
            assert accepts_lasso(plain, prefix, cycle) == truth, (str(f), prefix, cycle)
            assert accepts_lasso(top, prefix, cycle) == truth, (str(f), prefix, cycle)
