"""The verifier's fast path for satisfied lassos (issue 25, item 5) agrees with the automaton.

``verify`` decides a satisfied lasso by the direct LTL semantics on its folded word (``method
"lasso"``, no translation) and falls back to the Büchi product for violations.  Oracle: the
product of the formula's own automaton with the same word (``accepts_lasso``), computed here
from the regions' labels, on random lasso runs of ``example1`` and random formulas.
"""

from __future__ import annotations

import dataclasses
import random

import pytest
from test_plan_oracle import random_formula

from secmarl.abstraction import build_wts
from secmarl.ltl import accepts_lasso, translate
from secmarl.ltl.labels import global_letter
from secmarl.scenario import load_scenario
from secmarl.verify import verify
from secmarl.verify.rollout_model import FORMAT, Rollout

SC = load_scenario("example1")
WTS = build_wts(SC)


def _random_lasso(rng: random.Random):
    while True:
        q = [tuple(rng.choice(w.initial) for w in WTS)]
        for _ in range(rng.randint(0, 5)):
            q.append(
                tuple(
                    rng.choice([t for t, _ in w.successors(s)])
                    for w, s in zip(WTS, q[-1], strict=True)
                )
            )
        loops = [
            k
            for k in range(len(q))
            if all(w.has_transition(a, b) for w, a, b in zip(WTS, q[-1], q[k], strict=True))
        ]
        if loops:
            return q, rng.choice(loops)


def _relabel(formula: str) -> str:  # test_plan_oracle's atoms a/b -> example1's labels
    return formula.replace("a", "data").replace("b", "base")


@pytest.mark.parametrize("seed", range(80))
def test_verdict_equals_the_automaton_product(seed):
    rng = random.Random(4100 + seed)
    formula = _relabel(random_formula(rng, 2))
    q, loop = _random_lasso(rng)
    sc = dataclasses.replace(SC, task=dataclasses.replace(SC.task, ltl=formula))
    names = [[WTS[i].states[s] for i, s in enumerate(g)] for g in q]
    log = Rollout(
        None,
        {"format": FORMAT, "agents": [w.agent for w in WTS]},
        "discrete",
        tuple(w.agent for w in WTS),
        None,
        loop,
        q=tuple(map(tuple, names)),
    )
    res = verify(log, sc, security="none").ltl
    letters = [global_letter([WTS[i].labels[s] for i, s in enumerate(g)]) for g in q]
    expected = accepts_lasso(translate(formula), letters[:loop], letters[loop:])
    assert (res.verdict == "satisfied") == expected, (formula, names, loop)
    assert res.method == ("lasso" if expected else "automaton")
    if not expected:
        assert res.counterexample is not None
