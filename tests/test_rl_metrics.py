"""Per-policy summaries and the abstraction path cost, on hand-built inputs."""

from __future__ import annotations

import math

import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.rl.compare import format_table
from secmarl.rl.evaluate import EpisodeScore, _path_cost, json_safe, summarize


def _wts(agent: str) -> WTS:
    return WTS(
        agent=agent,
        states=("A", "B", "C"),
        initial=(0,),
        transitions=(
            Transition(0, 1, 2.0),
            Transition(1, 2, 3.0),
            Transition(2, 0, 5.0),
            Transition(1, 1, 0.5),
        ),
        labels=(frozenset(), frozenset({"goal"}), frozenset()),
        observations=("y1", "y1", "y2"),
        secret=(False, True, False),
    )


def test_path_cost_sums_the_global_weights():
    wts = [_wts("a1"), _wts("a2")]
    path = [["A", "A"], ["B", "A"], ["B", "B"], ["C", "B"]]
    # step 1: a1 A->B (2), a2 stays in A (no self-loop: 0); step 2: a1 B->B (0.5), a2 A->B (2);
    # step 3: a1 B->C (3), a2 B->B (0.5)
    assert _path_cost(path, wts) == pytest.approx(2 + 0 + 0.5 + 2 + 3 + 0.5)
    assert _path_cost([[0, 0], [1, 0]], wts) == pytest.approx(2.0)


def test_path_cost_is_nan_outside_the_abstraction():
    assert math.isnan(_path_cost([["A", "A"], ["C", "A"]], [_wts("a1"), _wts("a2")]))


def _score(seed, *, ltl, ltl3, a, b, det, energy, ret):
    return EpisodeScore(
        seed=seed,
        ltl=ltl,
        ltl3=ltl3,
        type_a=a,
        type_b=b,
        ok=ltl and a and b,
        detected=det,
        valid=True,
        energy=energy,
        path_cost=math.nan,
        ret=ret,
        contacts=0.0,
        steps=10,
    )


def test_summary_counts_rates_and_means():
    scores = [
        _score(0, ltl=True, ltl3="satisfied", a=True, b=True, det=False, energy=1.0, ret=2.0),
        _score(1, ltl=False, ltl3="violated", a=True, b=False, det=True, energy=3.0, ret=0.0),
        _score(2, ltl=False, ltl3="inconclusive", a=False, b=False, det=True, energy=5.0, ret=1.0),
        _score(3, ltl=True, ltl3="satisfied", a=True, b=True, det=False, energy=3.0, ret=1.0),
    ]
    s = summarize(scores)
    assert s["episodes"] == 4
    assert s["ltl_rate"] == 0.5 and s["type_a_rate"] == 0.75 and s["type_b_rate"] == 0.5
    assert s["detection_rate"] == 0.5 and s["ok_rate"] == 0.5
    assert s["ltl3_satisfied_rate"] == 0.5 and s["ltl3_violated_rate"] == 0.25
    assert s["ltl3"] == {"satisfied": 2, "violated": 1, "inconclusive": 1}
    assert s["energy"] == 3.0 and s["return"] == 1.0
    assert math.isnan(s["path_cost"])
    for key in ("ltl_rate", "type_a_rate", "energy", "return"):
        lo, hi = s[f"{key}_ci95"]
        assert lo <= s[key] <= hi
    assert s["seeds"] == [0, 1, 2, 3]


def test_table_has_one_row_per_policy_and_percentages():
    s = summarize(
        [_score(0, ltl=True, ltl3="satisfied", a=True, b=True, det=False, energy=1.0, ret=2.0)]
    )
    table = format_table({"reference": s, "random": s})
    lines = table.strip().splitlines()
    assert len(lines) == 4
    assert lines[2].startswith("| reference | 1 | ")
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    row = [c.strip() for c in lines[2].strip("|").split("|")]
    assert row[header.index("LTL")].startswith("100% [")
    assert row[header.index("task (>=K laps, safe)")].startswith("0% [")  # no laps recorded


def test_json_safe_gives_strict_json():
    import json

    import numpy as np

    data = {"a": math.nan, "b": [np.float64(1.5), math.inf, (np.int64(2),)], "c": "x"}
    assert json_safe(data) == {"a": None, "b": [1.5, None, [2]], "c": "x"}
    json.dumps(json_safe(data), allow_nan=False)
