"""``secmarl ltl`` sub-commands, the word syntax, and the Spot backend (skipped without Spot)."""

from __future__ import annotations

import json
import random

import pytest

from secmarl.cli import main
from secmarl.errors import BackendUnavailableError, InputError, LTLSyntaxError
from secmarl.ltl import (
    BuchiAutomaton,
    accepts_lasso,
    evaluate_lasso,
    format_word,
    parse,
    parse_word,
    spot_available,
    translate,
)
from secmarl.ltl.formula import lnot

A, B, E = frozenset({"a"}), frozenset({"b"}), frozenset()


def test_parse_word() -> None:
    assert parse_word("a & b; !a; cycle{b}") == ((A | B, E), (B,))
    assert parse_word("cycle{1}") == ((), (E,))
    assert parse_word(' "x y" ; cycle{ a ; true }') == ((frozenset({"x y"}),), (A, E))
    pre, cyc = parse_word("a; b & a; cycle{!a; b}")
    assert parse_word(format_word(pre, cyc)) == (pre, cyc)


@pytest.mark.parametrize(
    ("word", "position"),
    [
        ("a; b", 4),
        ("a; cycle{}", 9),
        ("a cycle{b}", 2),
        ("a; cycle{b} c", 12),
        ("a | b; cycle{a}", 0),
        ("a & !a; cycle{a}", 0),
        ("a; cycle{b; (c}", 14),
        ("a;; cycle{b}", 2),
    ],
)
def test_bad_words(word: str, position: int) -> None:
    with pytest.raises(LTLSyntaxError) as info:
        parse_word(word)
    assert info.value.position == position


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["ltl", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_check_exit_codes(capsys) -> None:
    for method in ("automaton", "direct"):
        assert run(capsys, "check", "G F a", "--word", "b; cycle{a; !a}", "--method", method)[
            :2
        ] == (
            0,
            "satisfied\n",
        )
        assert run(capsys, "check", "G a", "--word", "a; cycle{!a}", "--method", method)[:2] == (
            1,
            "violated\n",
        )


def test_bad_input_exits_2(capsys) -> None:
    code, out, err = run(capsys, "check", "G (a", "--word", "cycle{a}")
    assert code == 2 and out == ""
    assert "position 4" in err and err.rstrip().endswith("^")
    code, _, err = run(capsys, "check", "G a", "--word", "a; cycle{}")
    assert code == 2 and "--word" in err
    assert run(capsys, "translate", "a U")[0] == 2


def test_translate_outputs(capsys) -> None:
    code, out, _ = run(capsys, "translate", "G (a -> F b)")
    assert code == 0 and "states:" in out and "accepting:" in out
    code, out, _ = run(capsys, "translate", "G (a -> F b)", "--json")
    doc = json.loads(out)
    aut = BuchiAutomaton.from_json(doc)
    assert aut == translate("G (a -> F b)")
    code, out, _ = run(capsys, "translate", "F a", "--dot")
    assert code == 0 and out.startswith("digraph")


def test_unknown_backend_is_input_error() -> None:
    with pytest.raises(InputError, match="unknown LTL backend"):
        translate("a", backend="ltl3ba")


@pytest.mark.skipif(spot_available(), reason="Spot is installed")
def test_spot_missing_says_how_to_install(capsys) -> None:
    with pytest.raises(BackendUnavailableError, match="conda-forge"):
        translate("F a", backend="spot")
    code, _, err = run(capsys, "translate", "F a", "--backend", "spot")
    assert code == 2 and "Spot" in err


@pytest.mark.skipif(not spot_available(), reason="Spot's Python bindings are not installed")
def test_spot_backend_agrees_with_semantics() -> None:
    rng = random.Random(2)
    for text in ["G F a & F G !b", "a U (b R c)", "G (a -> X F b)", "F a xor G b"]:
        f = parse(text)
        aut, neg = translate(f, backend="spot"), translate(lnot(f), backend="spot")
        props = sorted(f.aps)
        for _ in range(100):
            pre = [
                frozenset(p for p in props if rng.random() < 0.5) for _ in range(rng.randint(0, 3))
            ]
            cyc = [
                frozenset(p for p in props if rng.random() < 0.5) for _ in range(rng.randint(1, 3))
            ]
            truth = evaluate_lasso(f, pre, cyc)
            assert accepts_lasso(aut, pre, cyc) == truth
            assert accepts_lasso(neg, pre, cyc) != truth


def test_translate_and_check_stop_at_the_timeout(capsys, monkeypatch) -> None:
    """``--timeout`` stops a long translation with exit 2, naming the stage; short ones finish."""
    import time

    clock = iter(range(0, 10_000_000, 100))  # each reading of the clock: 100 s later
    monkeypatch.setattr(time, "monotonic", lambda: float(next(clock)))
    big = " & ".join(f"G F (a{k} & F (b{k} & F c{k}))" for k in range(3))
    assert main(["ltl", "translate", big, "--timeout", "50"]) == 2
    err = capsys.readouterr().err
    assert "--timeout" in err and "translation (" in err and "Traceback" not in err
    assert main(["ltl", "check", big, "--word", "cycle{a0}", "--timeout", "50"]) == 2
    assert "translation (" in capsys.readouterr().err
    monkeypatch.undo()
    assert main(["ltl", "translate", "G F a", "--timeout", "60"]) == 0
    assert main(["ltl", "check", "G F a", "--word", "cycle{a}", "--timeout", "60"]) == 0
