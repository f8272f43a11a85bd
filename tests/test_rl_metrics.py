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
    assert row[header.index("LTL (infinite run: lasso or stutter)")].startswith("100% [")
    # no laps recorded
    assert row[header.index("task (finite log: >=K laps, LTL3 safe)")].startswith("0% [")


def test_every_verdict_column_names_its_semantics():
    # "LTL 0 %" next to "task 100 %" (issue 24): each header says finite log or infinite run
    from secmarl.rl.compare_report import TABLE_NOTE

    s = summarize(
        [_score(0, ltl=False, ltl3="inconclusive", a=True, b=True, det=False, energy=1.0, ret=0.0)]
    )
    header = [c.strip() for c in format_table({"p": s}).splitlines()[0].strip("|").split("|")]
    verdicts = [
        h
        for h in header
        if h.split(" (")[0]
        in (
            "task",
            "secure task",
            "verified laps",
            "safety part",
            "LTL",
            "LTL3 sat.",
            "LTL3 viol.",
            "Type-A",
            "Type-B",
        )
    ]
    assert len(verdicts) == 9
    for h in verdicts:
        assert "(finite log" in h or "(infinite run" in h, h
    assert next(h for h in header if h.startswith("LTL (")).startswith("LTL (infinite run")
    assert next(h for h in header if h.startswith("task (")).startswith("task (finite log")
    assert "bootstrap percentile" in TABLE_NOTE and "Wilson" in TABLE_NOTE


def test_count_intervals_stay_non_negative():
    # issue 24: "contacts 648 [-375, 1.67e+03]" -- a t interval of a skewed count
    import dataclasses

    base = _score(0, ltl=False, ltl3="inconclusive", a=True, b=True, det=False, energy=0.0, ret=0.0)
    contacts = [0.0, 0.0, 0.0, 1900.0, 1340.0]
    scores = [
        dataclasses.replace(base, seed=k, contacts=c, energy=c / 10, invalid_moves=c // 500)
        for k, c in enumerate(contacts)
    ]
    s = summarize(scores)
    assert s["contacts"] == pytest.approx(648.0)
    for key, values in (
        ("contacts", contacts),
        ("energy", [c / 10 for c in contacts]),
        ("invalid_moves", [c // 500 for c in contacts]),
    ):
        lo, hi = s[f"{key}_ci95"]
        assert min(values) <= lo <= s[key] <= hi <= max(values), key
    assert s["contacts_ci95"][0] >= 0.0 and s["contacts_ci95"][1] > s["contacts"]


def test_json_safe_gives_strict_json():
    import json

    import numpy as np

    data = {"a": math.nan, "b": [np.float64(1.5), math.inf, (np.int64(2),)], "c": "x"}
    assert json_safe(data) == {"a": None, "b": [1.5, None, [2]], "c": "x"}
    json.dumps(json_safe(data), allow_nan=False)
