"""Translator scaling: the GF and F conjunction families, the state budget, merged disjunctions.

Language is checked against the direct semantics (:func:`evaluate_lasso`) on random lassos;
sizes against the known minima (``G F a_1 & ... & G F a_n``: n + 1 states; ``F a_1 & ... &
F a_n``: 2^n states, the fooling-set lower bound of ``docs/ltl.md``).
"""

from __future__ import annotations

import random

import pytest

from secmarl.cli import main
from secmarl.errors import InputError, TranslationBudgetError
from secmarl.ltl import accepts_lasso, evaluate_lasso, parse, translate
from secmarl.ltl.translate import stages


def _gf(n: int) -> str:
    return " & ".join(f"G F a{i}" for i in range(1, n + 1))


def _f(n: int) -> str:
    return " & ".join(f"F a{i}" for i in range(1, n + 1))


def _check_language(text: str, aut, rng: random.Random, lassos: int = 60) -> None:
    f = parse(text)
    props = sorted(f.aps)
    for _ in range(lassos):
        density = rng.choice([0.5, 0.8, 0.95])
        pre = [
            frozenset(p for p in props if rng.random() < density) for _ in range(rng.randint(0, 3))
        ]
        cyc = [
            frozenset(p for p in props if rng.random() < density) for _ in range(rng.randint(1, 4))
        ]
        assert accepts_lasso(aut, pre, cyc) == evaluate_lasso(f, pre, cyc), (text, pre, cyc)


@pytest.mark.parametrize("n", [2, 5, 9, 30])
def test_gf_conjunction_has_n_plus_one_states(n: int) -> None:
    text = _gf(n)
    aut = translate(parse(text), max_states=10**6)  # uncached: a fresh formula object per n
    assert aut.n_states == n + 1  # (its speed: benchmarks/ltl.py)
    _check_language(text, aut, random.Random(n))


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_f_conjunction_is_minimal(n: int) -> None:
    aut = translate(_f(n))
    assert aut.n_states == 2**n
    _check_language(_f(n), aut, random.Random(n))


def test_budget_stops_cleanly_with_stage_and_size() -> None:
    with pytest.raises(TranslationBudgetError) as info:
        translate(_f(8), max_states=100)
    err = info.value
    assert isinstance(err, InputError) and isinstance(err, ValueError)
    assert err.stage == "degeneralize" and err.limit == 100 and err.size == 100
    assert "100 states" in str(err) and "degeneralization" in str(err)
    assert translate(_f(6), max_states=64).n_states == 64  # exactly at the budget is fine


def test_cli_max_states(capsys) -> None:
    assert main(["ltl", "translate", _f(7), "--max-states", "50"]) == 2
    err = capsys.readouterr().err
    assert "state budget of 50" in err and "degeneralization stage" in err
    assert "Traceback" not in err
    assert main(["ltl", "translate", _gf(3), "--max-states", "4"]) == 0
    for bad in ("0", "-3", "x"):
        with pytest.raises(SystemExit) as info:
            main(["ltl", "translate", "a", "--max-states", bad])
        assert info.value.code == 2


@pytest.mark.parametrize(
    ("text", "states", "initial"),
    [
        ("p | q | s", 2, 1),
        ("(r | q) | ((r -> s) | p)", 1, 1),
        ("G a | G b | G c", 3, 3),  # one state per disjunct beats a fresh initial state
        ("F a | F b", 2, 1),
    ],
)
def test_disjunctions_are_merged(text: str, states: int, initial: int) -> None:
    aut = translate(text)
    assert (aut.n_states, len(aut.initial)) == (states, initial)
    _check_language(text, aut, random.Random(7))


def test_stages_report_before_and_after() -> None:
    sizes = stages(parse("(r | q) | ((r -> s) | p)"))
    assert sizes["ba_states"] >= 2 and sizes["reduced_states"] == 1
    sizes = stages(parse(_gf(4)))
    assert sizes["vwaa_states"] == 4 and sizes["acceptance_sets"] == 4
    assert sizes["reduced_states"] == 5 <= sizes["ba_states"]
