"""One cost convention, stated (issue 24): the run objective beside J, the stated split.

``Plan.run_cost`` is checked against a brute force over every split ``u v^omega`` of the real
run (the definition of the run objective, docs/planning.md); ``evaluate(split="stated")``
against the lasso's weights summed by hand.  The case-study numbers of docs/planning.md
("Which cost to compare") are re-derived through the CLI.
"""

from __future__ import annotations

import json
import math
import random

import pytest
from test_plan_oracle import random_formula, random_wts

from secmarl.cli import main
from secmarl.errors import InputError, NoPlanError
from secmarl.ltl import translate
from secmarl.plan import evaluate, plan


def _w(wts, a, b) -> float:
    return sum(w.weight(x, y) for w, x, y in zip(wts, a, b, strict=True))


def _brute_run_cost(wts, prefix, suffix, beta) -> float:
    """min over splits (k, d) of the infinite run of beta w(u) + (1 - beta) w(v)."""
    k0, n = len(prefix), len(suffix)
    seq = list(prefix) + list(suffix) * (2 * k0 // n + 6)  # beyond every index used below
    best = math.inf
    for k in range(k0 + n + 1):
        for d in range(1, 2 * n + 1):
            if any(seq[k + j] != seq[k + j + d] for j in range(k0 + 2 * n)):
                continue  # not a period of the run from k on
            wu = sum(_w(wts, seq[i], seq[i + 1]) for i in range(k))
            wv = sum(_w(wts, seq[i], seq[i + 1]) for i in range(k, k + d))
            best = min(best, beta * wu + (1 - beta) * wv)
    return best


@pytest.mark.parametrize("seed", range(30))
def test_run_cost_is_the_cheapest_split_of_the_real_run(seed):
    rng = random.Random(900 + seed)
    wts = random_wts(rng, 2, rng.randint(2, 4))
    aut = translate(random_formula(rng, 2))
    beta = rng.choice([0.0, 0.3, 0.5, 1.0])
    security = ("none", "A", "B", "AB")[seed % 4]
    try:
        p = plan(None, security=security, wts=wts, automaton=aut, beta=beta, diagnose=False)
    except NoPlanError:
        return
    assert p.run_cost == pytest.approx(_brute_run_cost(wts, p.prefix, p.suffix, beta))
    assert p.run_cost <= p.cost + 1e-9
    ev = evaluate(None, p.prefix, p.suffix, copy_prefix=p.copy_prefix,
                  copy_suffix=p.copy_suffix, security=security, wts=wts, automaton=aut,
                  beta=beta, split="stated")  # fmt: skip
    assert ev.ok
    seq = list(p.prefix) + [p.suffix[0]]
    cyc = list(p.suffix) + [p.suffix[0]]
    stated_u = sum(_w(wts, a, b) for a, b in zip(seq, seq[1:], strict=False))
    stated_v = sum(_w(wts, a, b) for a, b in zip(cyc, cyc[1:], strict=False))
    assert ev.cost == pytest.approx(beta * stated_u + (1 - beta) * stated_v)
    assert ev.run_cost == pytest.approx(p.run_cost)


def test_case_study_numbers_of_the_docs(capsys):
    assert main(["plan", "two_drones", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cost"] == pytest.approx(39.6592, abs=1e-4)
    assert doc["run_cost"] == pytest.approx(33.0525, abs=1e-4)
    got = {}
    for split in ("product", "stated"):
        argv = ["plan", "two_drones", "--evaluate", "tests/data/paper_plan.json", "--json"]
        assert main([*argv, "--split", split]) == 0
        got[split] = json.loads(capsys.readouterr().out)
    assert got["product"]["cost"] == pytest.approx(39.9775, abs=1e-4)
    assert got["stated"]["cost"] == pytest.approx(36.1632, abs=1e-4)
    assert got["stated"]["split"] == "stated" and got["product"]["split"] == "product"
    for g in got.values():
        assert g["run_cost"] == pytest.approx(33.3708, abs=1e-4)  # above the optimum's 33.0525


def test_stated_split_needs_the_lasso_objective():
    with pytest.raises(InputError, match="split"):
        evaluate("example1", [(0, 0)], [(0, 0)], objective="run", split="stated")
    with pytest.raises(InputError, match="split"):
        evaluate("example1", [(0, 0)], [(0, 0)], split="as written")
