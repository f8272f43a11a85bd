"""Deep input: formulas nested ~500 deep or with flat chains of ~500 terms never recurse.

Parser, printer, negation normal form, simplification, translation, both lasso semantics and
LTL3 are iterative; ``plan`` (via ``task.ltl``) and ``verify`` go through them.
"""

from __future__ import annotations

import random

import pytest

from secmarl.cli import main
from secmarl.errors import LTLSyntaxError, TranslationBudgetError
from secmarl.ltl import accepts_lasso, evaluate_lasso, ltl3, nnf, parse, simplify, translate
from secmarl.ltl.reduce import covers

N = 500
DEEP = {
    "X": "X " * N + "a",
    "not": "!" * N + "a",
    "F": "F " * N + "a",
    "G!": "G !" * N + "a",
    "paren": "(" * N + "a" + ")" * N,
    "U chain": " U ".join(["a"] * (N - 1) + ["b"]),
    "implies chain": " -> ".join(f"p{i}" for i in range(N)),
    "and chain": " & ".join(f"p{i}" for i in range(N)),
    "or chain": " | ".join(f"p{i}" for i in range(N)),
    "nested U": "a U (" * N + "b" + ")" * N,
    "nested X and": "".join(f"p{i} & X (" for i in range(N)) + "b" + ")" * N,
}


@pytest.mark.parametrize("name", sorted(DEEP))
def test_deep_formulas_parse_print_and_translate(name: str) -> None:
    text = DEEP[name]
    f = parse(text)
    assert parse(str(f)) is f
    assert len(f.aps) >= 1
    simplify(nnf(f))
    aut = translate(f)
    rng = random.Random(len(text))
    props = sorted(f.aps)
    for _ in range(5):
        pre = [frozenset(p for p in props if rng.random() < 0.9) for _ in range(rng.randint(0, 2))]
        cyc = [frozenset(p for p in props if rng.random() < 0.9) for _ in range(rng.randint(1, 2))]
        assert accepts_lasso(aut, pre, cyc) == evaluate_lasso(f, pre, cyc)
    assert ltl3(f, [frozenset(props)]) in ("satisfied", "violated", "inconclusive")


def test_deep_distinct_untils_stop_at_the_budget() -> None:
    text = "".join(f"p{i} U (" for i in range(N)) + "b" + ")" * N
    with pytest.raises(TranslationBudgetError) as info:
        translate(text)
    assert info.value.stage in ("vwaa", "degeneralize", "gba products")


@pytest.mark.parametrize(
    ("text", "position"),
    [("(" * N + "a" + ")" * (N - 1), 2 * N), ("(" * N + "a" + ")" * (N + 1), 2 * N + 1)],
)
def test_deep_syntax_errors_point_at_the_character(text: str, position: int) -> None:
    with pytest.raises(LTLSyntaxError) as info:
        parse(text)
    assert info.value.position == position


def test_covers_against_brute_force() -> None:
    rng = random.Random(5)
    for _ in range(3000):
        k = rng.randint(1, 5)
        cubes = []
        for _ in range(rng.randint(0, 6)):
            roll = [rng.random() for _ in range(k)]
            cubes.append(
                (
                    sum(1 << v for v in range(k) if roll[v] < 0.3),
                    sum(1 << v for v in range(k) if 0.3 <= roll[v] < 0.6),
                )
            )
        roll = [rng.random() for _ in range(k)]
        p = sum(1 << v for v in range(k) if roll[v] < 0.2)
        n = sum(1 << v for v in range(k) if 0.2 <= roll[v] < 0.4)
        brute = all(
            any(bits & cp == cp and not bits & cn for cp, cn in cubes)
            for bits in range(1 << k)
            if bits & p == p and not bits & n
        )
        assert covers(cubes, p, n) == brute, (cubes, p, n)
    many = [(0, 1 << i) for i in range(600)] + [(1 << 600, 0)]  # !p_0 | ... | !p_599 | p_600
    assert not covers(many, 0, 0) and covers(many + [(0, 1 << 600)], 0, 0)


def _scenario(tmp_path, ltl: str):
    sc = tmp_path / "deep.toml"
    sc.write_text(
        'format = "secmarl.scenario/1"\nname = "deep"\nkind = "abstract"\n'
        '[[regions]]\nname = "s"\nobservation = "y"\nlabels = ["s"]\n'
        '[[regions]]\nname = "n"\nobservation = "z"\nlabels = ["n"]\n'
        '[[transitions]]\nfrom = "s"\nto = ["s", "n"]\n'
        '[[transitions]]\nfrom = "n"\nto = ["n", "s"]\n'
        '[[agents]]\nname = "a1"\ninitial = ["s"]\n[[agents]]\nname = "a2"\ninitial = ["n"]\n'
        f'[task]\nltl = "{ltl}"\nsecurity = "none"\nbeta = 0.5\n'
    )
    return sc


@pytest.mark.parametrize(
    "ltl",
    [
        "(" * N + "G F s" + ")" * N,
        " & ".join(["G F s"] + [f"(s | n | {'!' * (2 * (i % 3))}s)" for i in range(N)]),
        "!" * (2 * N) + "G F n",
    ],
)
def test_plan_and_verify_with_deep_task(tmp_path, capsys, ltl: str) -> None:
    sc = _scenario(tmp_path, ltl)
    out = tmp_path / "run.jsonl"
    assert main(["plan", str(sc), "--security", "none", "--rollout", str(out)]) == 0
    assert main(["verify", str(out), "--security", "none"]) == 0
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("name", ["X", "and chain", "nested U"])
def test_deep_formulas_pickle(name: str) -> None:
    import pickle

    f = parse(DEEP[name])
    assert pickle.loads(pickle.dumps(f)) is f
    g = parse('"x-1" U G "F" & !"xor"')
    assert pickle.loads(pickle.dumps(g)) is g
