"""The bitset direct simulation of ``secmarl.ltl.reduce`` against two independent oracles.

* the symbolic quadratic fixpoint it replaced (``_direct_simulation_reference``: one Shannon
  expansion per pair and edge), and
* a brute-force greatest fixpoint over explicit letters (every subset of the propositions),
  straight from the definition of direct simulation;

on random automata (propositions on dense and on sparse bit positions); plus the alphabet's
letter sets against brute force, and the reduction's output equal on the bitset path and on the
symbolic fallback (past ``MAX_LETTER_VARS`` propositions).
"""

from __future__ import annotations

import random

import secmarl.ltl.alphabet as alphabet_mod
from secmarl.ltl import reduce as red
from secmarl.ltl.alphabet import alphabet


def _random_cube(rng: random.Random, nvars: int, spread: int = 0) -> tuple[int, int]:
    p = n = 0
    for v in range(nvars):
        x = rng.random()
        if x < 0.25:
            p |= 1 << (v + spread * v)
        elif x < 0.45:
            n |= 1 << (v + spread * v)
    return p, n


def _random_automaton(rng: random.Random, nvars: int, spread: int = 0):
    n = rng.randint(1, 7)
    trans = []
    for _ in range(n):
        edges = []
        for _ in range(rng.randint(0, 6)):
            p, q = _random_cube(rng, nvars, spread)
            edges.append((p, q, rng.randrange(n)))
        trans.append(edges)
    accepting = {s for s in range(n) if rng.random() < 0.4}
    return trans, accepting


def _letters(nvars: int, spread: int) -> list[int]:
    bits = [1 << (v + spread * v) for v in range(nvars)]
    out = []
    for k in range(1 << nvars):
        out.append(sum(b for i, b in enumerate(bits) if k >> i & 1))
    return out


def _brute_simulation(trans, accepting, letters) -> list[set[int]]:
    """Greatest fixpoint on explicit letters: r simulates q iff acc(q) -> acc(r) and for every
    letter a and q -a-> t there is r -a-> u with u simulating t."""
    n = len(trans)

    def post(s, a):
        return {t for p, m, t in trans[s] if p & ~a == 0 and m & a == 0}

    posts = [[post(s, a) for a in letters] for s in range(n)]
    rel = {(q, r) for q in range(n) for r in range(n) if q not in accepting or r in accepting}
    changed = True
    while changed:
        changed = False
        for q, r in sorted(rel):
            good = all(
                any((t, u) in rel for u in posts[r][i])
                for i in range(len(letters))
                for t in posts[q][i]
            )
            if not good:
                rel.discard((q, r))
                changed = True
    return [{r for r in range(n) if (q, r) in rel} for q in range(n)]


def test_simulation_against_reference_and_brute_force() -> None:
    rng = random.Random(25)
    nontrivial = 0
    for _ in range(300):
        nvars = rng.randint(1, 4)
        spread = rng.randint(0, 3)  # propositions on sparse bit positions too
        trans, accepting = _random_automaton(rng, nvars, spread)
        new = red.direct_simulation(trans, accepting)
        ref = red._direct_simulation_reference(trans, accepting)
        brute = _brute_simulation(trans, accepting, _letters(nvars, spread))
        assert new == ref == brute, (trans, accepting)
        nontrivial += sum(len(s) - 1 for s in new)
    assert nontrivial > 100  # the random automata do have non-trivial simulations


def test_simulation_reduce_same_on_both_paths(monkeypatch) -> None:
    rng = random.Random(7)
    cases = [_random_automaton(rng, rng.randint(1, 4)) for _ in range(200)]
    fast = [red.simulation_reduce(t, [0], a) for t, a in cases]
    monkeypatch.setattr(red, "alphabet", lambda cubes: None)  # the symbolic fallback
    slow = [red.simulation_reduce(t, [0], a) for t, a in cases]
    assert fast == slow
    assert sum(len(f[0]) for f in fast) < sum(len(t) for t, _ in cases)  # it did reduce


def test_alphabet_cube_sets_against_brute_force() -> None:
    rng = random.Random(3)
    for _ in range(100):
        nvars = rng.randint(1, 5)
        cubes = [_random_cube(rng, nvars) for _ in range(rng.randint(1, 8))]
        ab = alphabet(cubes)
        letters = _letters(nvars, 0)

        def holds(c, a):
            return c[0] & ~a == 0 and c[1] & a == 0

        for c in cubes:  # implication c -> union of others, both ways
            others = [d for d in cubes if d != c]
            brute = all(any(holds(d, a) for d in others) for a in letters if holds(c, a))
            assert (ab.cube(*c) & ~ab.guard(others) == 0) == brute
            assert (ab.cube(*c) == 0) == (c[0] & c[1] != 0)
        assert ab.guard([(0, 0)]) == ab.full


def test_alphabet_declines_past_max_letter_vars() -> None:
    limit = alphabet_mod.MAX_LETTER_VARS
    cubes = [(1 << (3 * i), 0) for i in range(limit + 1)]
    assert alphabet(cubes) is None
    assert alphabet(cubes[:limit]).size == 1 << limit


def test_simulation_falls_back_past_max_letter_vars(monkeypatch) -> None:
    rng = random.Random(11)
    calls = []
    reference = red._direct_simulation_reference
    monkeypatch.setattr(
        red, "_direct_simulation_reference", lambda t, a: calls.append(1) or reference(t, a)
    )
    monkeypatch.setattr(alphabet_mod, "MAX_LETTER_VARS", 2)
    for _ in range(50):
        trans, accepting = _random_automaton(rng, 4)
        brute = _brute_simulation(trans, accepting, _letters(4, 0))
        assert red.direct_simulation(trans, accepting) == brute
    assert calls  # some automata used more than two propositions
