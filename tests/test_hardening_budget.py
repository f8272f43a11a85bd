"""Bounded work and cost overflow (issue 11): clean exit 2 naming the stage and the size reached.

On the old code the many-agent scenario ran until killed (> 300 s, 4.7 GB at 22 agents) and
weights of 1e308 made every cost ``inf``, reported as "no plan" (exit 1).
"""

from __future__ import annotations

import time

import pytest

from secmarl.cli import main
from secmarl.errors import BudgetExceededError, InputError, NoPlanError
from secmarl.util.budget import Budget, budget_scope, current


def _many(path, agents: int, weight: str = "1.0"):
    lines = [
        'format = "secmarl.scenario/1"',
        'kind = "abstract"',
        '[[regions]]\nname = "A"\nlabels = ["a"]\nobservation = "y"\nsecret = true',
        '[[regions]]\nname = "B"\nlabels = ["b"]\nobservation = "y"',
        f'[[transitions]]\nfrom = "A"\nto = ["A", "B"]\nweight = {weight}',
        f'[[transitions]]\nfrom = "B"\nto = ["A", "B"]\nweight = {weight}',
    ]
    lines += [f'[[agents]]\nname = "g{i}"\ninitial = ["B"]' for i in range(agents)]
    lines.append('[task]\nltl = "G F a"\nsecurity = "AB"')
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def test_max_states_stops_the_fast_search(tmp_path, capsys):
    sc = _many(tmp_path / "many.toml", 12)
    code, out, err = _run(capsys, "plan", sc, "--max-states", "1000")
    assert code == 2 and out == ""
    assert "--max-states: prefix search: 1001 states reached, above the budget of 1000" in err


def test_max_states_stops_the_paper_product_up_front(tmp_path, capsys):
    sc = _many(tmp_path / "many.toml", 22)
    t = time.perf_counter()
    code, _, err = _run(capsys, "plan", sc, "--algorithm", "paper", "--max-states", "100000")
    assert code == 2 and "global WTS: 4194304 states reached" in err
    assert time.perf_counter() - t < 10


def test_timeout_stops_a_blown_up_search(tmp_path, capsys):
    sc = _many(tmp_path / "many.toml", 22)
    t = time.perf_counter()
    code, _, err = _run(capsys, "plan", sc, "--timeout", "0.5")
    took = time.perf_counter() - t
    assert code == 2 and "--timeout: prefix search: stopped after" in err
    assert took < 15, took


def test_budget_is_off_by_default_in_the_library_and_scoped():
    assert current() is None
    b = Budget(max_states=5)
    with budget_scope(b):
        assert current() is b
        with pytest.raises(BudgetExceededError) as info:
            b.check("product", 6)
        assert info.value.stage == "product" and info.value.field == "--max-states"
    assert current() is None


def test_huge_weights_are_input_errors_not_no_plan(tmp_path, capsys):
    sc = _many(tmp_path / "w.toml", 1, weight="1e308")
    code, _, err = _run(capsys, "plan", sc)
    assert code == 2 and "transitions[0].weight" in err and "no plan" not in err


def test_overflowing_wts_weights_raise_input_error():
    from secmarl.abstraction.wts import WTS, Transition
    from secmarl.plan import plan

    w = WTS(
        agent="a",
        states=("A", "B"),
        initial=(0,),
        transitions=(Transition(0, 1, 1e300), Transition(1, 0, 1e300)),
        labels=(frozenset(), frozenset({"goal"})),
        observations=("y", "y"),
        secret=(False, False),
    )
    from secmarl.ltl import translate

    with pytest.raises(InputError, match="overflow") as info:
        plan(None, security="none", wts=[w], automaton=translate("G F goal"), beta=0.5)
    assert not isinstance(info.value, NoPlanError)
    ok = WTS(
        agent="a",
        states=("A", "B"),
        initial=(0,),
        transitions=(Transition(0, 1, 1e90), Transition(1, 0, 1e90)),
        labels=(frozenset(), frozenset({"goal"})),
        observations=("y", "y"),
        secret=(False, False),
    )
    p = plan(None, security="none", wts=[ok], automaton=translate("G F goal"), beta=0.5)
    assert p.cost == pytest.approx(0.5 * 1e90 + 0.5 * 2e90)
