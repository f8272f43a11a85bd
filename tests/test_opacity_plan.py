"""Randomised secure plans (issue 21): every run correct, posterior <= theta, optimal in class.

Every check here is independent of the planner: the task by the formula's own lasso
semantics, Type-A by a search for a copy path per agent (Def. 5), Type-B on every state
(Def. 6), the posterior by grouping the runs by observation prefix in the test itself.
"""

from __future__ import annotations

import itertools
import json
import math
import random
from fractions import Fraction

import numpy as np
import pytest
from scipy.optimize import linprog

from secmarl.abstraction.wts import WTS, Transition
from secmarl.errors import InputError, NoPlanError
from secmarl.ltl import translate
from secmarl.ltl.labels import global_letter
from secmarl.ltl.lasso import evaluate_lasso
from secmarl.plan.opacity import mixture_document, opacity_plan, read_mixture

FORMULAS = ("G F s_1", "G F s_1 & G F g_2", "G F (s_1 | s_2)")


def _system(seed: int):
    rng = random.Random(seed)
    wts = []
    for a in range(2):
        n = 3
        trans = {(q, q) for q in range(n)} | {(q, (q + 1) % n) for q in range(n)}
        trans |= {(rng.randrange(n), rng.randrange(n)) for _ in range(2)}
        labels = [frozenset() for _ in range(n)]
        labels[1] = frozenset({"s"})
        labels[2] = frozenset({"g"})
        wts.append(
            WTS(
                agent=f"d{a + 1}",
                states=("A", "B", "C"),
                initial=(0,),
                transitions=tuple(
                    Transition(u, v, float(rng.randint(1, 4))) for u, v in sorted(trans)
                ),
                labels=tuple(labels),
                observations=("y", "y", rng.choice("yz")),
                secret=(False, True, False),
            )
        )
    return wts, FORMULAS[seed % len(FORMULAS)], ("A", "AB", "B")[seed % 3]


def _at(run, t):
    pre, suf = run
    return pre[t] if t < len(pre) else suf[(t - len(pre)) % len(suf)]


def _obs(wts, q):
    return tuple(w.observations[x] for w, x in zip(wts, q, strict=False))


def _type_a(wts, pre, suf) -> bool:
    """Def. 5 per agent: an infinite copy path with equal observations, never secret with it."""
    n = len(pre) + len(suf)
    nxt = [*range(1, n), len(pre)]
    states = [*pre, *suf]
    for i, w in enumerate(wts):

        def ok(pos, c, i=i, w=w):
            r = states[pos][i]
            return w.observations[c] == w.observations[r] and not (w.secret[r] and w.secret[c])

        nodes = {(0, c) for c in w.initial if ok(0, c)}
        frontier = list(nodes)
        while frontier:  # forward reachable part of (position, copy state)
            pos, c = frontier.pop()
            for d, _ in w.successors(c):
                v = (nxt[pos], d)
                if v not in nodes and ok(*v):
                    nodes.add(v)
                    frontier.append(v)
        alive = set(nodes)  # greatest fixpoint: states with a successor in the set
        while True:
            keep = {
                (p, c) for p, c in alive if any((nxt[p], d) in alive for d, _ in w.successors(c))
            }
            if keep == alive:
                break
            alive = keep
        if not any(p == 0 for p, _ in alive) or not alive:
            return False
    return True


def _type_b(wts, q) -> bool:
    for i, w in enumerate(wts):
        if w.secret[q[i]] and not any(
            wts[k].observations[q[k]] == w.observations[q[i]] for k in range(len(wts)) if k != i
        ):
            return False
    return True


def _is_path(wts, states) -> bool:
    return all(
        all(w.has_transition(a, b) for w, a, b in zip(wts, p, q, strict=False))
        for p, q in zip(states, states[1:], strict=False)
    )


def _brute_posterior(wts, mixture, horizon):
    """Largest current-state posterior over all observation prefixes up to ``horizon``."""
    best = Fraction(0)
    for t in range(horizon):
        groups = {}
        for p, run in mixture:
            key = tuple(_obs(wts, _at(run, s)) for s in range(t + 1))
            groups.setdefault(key, []).append((p, run))
        for members in groups.values():
            mass = sum(p for p, _ in members)
            for i, w in enumerate(wts):
                sec = sum(p for p, run in members if w.secret[_at(run, t)[i]])
                best = max(best, sec / mass)
    return best


def _check(wts, formula, security, op, theta):
    assert sum(r.probability for r in op.runs) == 1
    for r in op.runs:
        states = [*r.prefix, *r.suffix, r.suffix[0]]
        assert _is_path(wts, states)
        assert all(w.initial.count(x) for w, x in zip(wts, states[0], strict=False))
        letters = [
            global_letter([w.labels[x] for w, x in zip(wts, q, strict=False)]) for q in states[:-1]
        ]
        assert evaluate_lasso(formula, letters[: len(r.prefix)], letters[len(r.prefix) :])
        if "A" in security:
            assert _type_a(wts, r.prefix, r.suffix)
            copy = [*r.copy_prefix, *r.copy_suffix, r.copy_suffix[0]]
            assert _is_path(wts, copy)
            for q, c in zip(states, copy, strict=False):
                assert _obs(wts, q) == _obs(wts, c)
                assert not any(
                    w.secret[a] and w.secret[b] for w, a, b in zip(wts, q, c, strict=False)
                )
        if "B" in security:
            assert all(_type_b(wts, q) for q in states)
    horizon = max(len(r.prefix) for r in op.runs) + 2 * math.lcm(*(len(r.suffix) for r in op.runs))
    assert _brute_posterior(wts, op.mixture, horizon) <= Fraction(repr(theta))
    period = op.period
    expected = 0.0
    for r in op.runs:
        cyc = [*r.suffix, r.suffix[0]]
        pre = [*r.prefix, r.suffix[0]]
        pc = sum(
            sum(w.weight(a, b) for w, a, b in zip(wts, p, q, strict=False))
            for p, q in zip(pre, pre[1:], strict=False)
        )
        sc = sum(
            sum(w.weight(a, b) for w, a, b in zip(wts, p, q, strict=False))
            for p, q in zip(cyc, cyc[1:], strict=False)
        )
        j = op.beta * pc + (1 - op.beta) * sc * period / len(r.suffix)
        assert j == pytest.approx(r.cost)
        expected += float(r.probability) * j
    assert op.cost == pytest.approx(expected)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("theta", [0.5, 0.75])
def test_random_systems(seed, theta):
    wts, formula, security = _system(seed)
    aut = translate(formula)
    try:
        op = opacity_plan(
            None, theta, security=security, wts=wts, automaton=aut, beta=0.5, laps=(1, 2)
        )
    except NoPlanError as err:
        assert "theta" in str(err) or err.stage != "opacity"
        return
    _check(wts, formula, security, op, theta)
    assert op.max_posterior <= Fraction(repr(theta))
    doc = json.loads(json.dumps(mixture_document(op)))
    back = read_mixture(doc, wts)
    assert [(p, run) for p, run in back] == op.mixture


def _class_runs(wts, formula, security, o, c):
    """All secure lassos showing ``o`` whose cycle is one lap of ``c L`` steps with, for
    ``G F p`` (the automaton enters its accepting state exactly on reading ``p``), a
    ``p``-letter in it.  Any mixture of them is in ``Pi(o, c)`` (its distribution repeats
    every lap).
    """
    assert formula.startswith("G F ")
    p_text = formula[len("G F ") :]
    m, period = len(o.prefix), c * len(o.cycle)
    out = []
    glob = list(itertools.product(*(range(w.n_states) for w in wts)))
    for length in (period,):

        def extend(path, length=length):
            t = len(path)
            if t == m + length:
                yield path
                return
            want = o.at(t)
            prev = path[-1] if path else None
            for q in glob:
                if _obs(wts, q) != want:
                    continue
                if prev is None and not all(x in w.initial for w, x in zip(wts, q, strict=False)):
                    continue
                if prev is not None and not _is_path(wts, [prev, q]):
                    continue
                yield from extend([*path, q])

        for path in extend([]):
            pre, suf = tuple(path[:m]), tuple(path[m:])
            if not _is_path(wts, [suf[-1], suf[0]]):
                continue
            letters = [
                global_letter([w.labels[x] for w, x in zip(wts, q, strict=False)]) for q in path
            ]
            laps = [letters[k : k + period] for k in range(m, m + length, period)]
            if not all(any(evaluate_lasso(p_text, [], [a]) for a in lap) for lap in laps):
                continue
            assert evaluate_lasso(formula, letters[:m], letters[m:])
            if "A" in security and not _type_a(wts, pre, suf):
                continue
            if "B" in security and not all(_type_b(wts, q) for q in path):
                continue
            out.append((pre, suf))
    return out


@pytest.mark.parametrize("seed", [0, 2, 3, 5, 6, 8, 11, 14])
def test_optimal_over_the_class(seed):
    """On tiny instances the LP's optimum is no worse than the best mixture of all one-lap runs
    of ``Pi(O, c)`` (enumerated), and equal to it when the optimum uses one-lap runs only."""
    wts, formula, security = _system(seed)
    theta, beta = 0.5, 0.5
    aut = translate(formula)
    try:
        op = opacity_plan(
            None, theta, security=security, wts=wts, automaton=aut, beta=beta, laps=(1, 2)
        )
    except NoPlanError:
        pytest.skip("no randomised plan in the class")
    o, c = op.observations, op.laps
    if len(o.prefix) + c * len(o.cycle) > 10:
        pytest.skip("too long to enumerate")
    runs = _class_runs(wts, formula, security, o, c)
    period = c * len(o.cycle)
    costs = []
    for pre, suf in runs:
        cyc = [*suf, suf[0]]
        full = [*pre, suf[0]]
        pc = sum(
            sum(w.weight(a, b) for w, a, b in zip(wts, p, q, strict=False))
            for p, q in zip(full, full[1:], strict=False)
        )
        sc = sum(
            sum(w.weight(a, b) for w, a, b in zip(wts, p, q, strict=False))
            for p, q in zip(cyc, cyc[1:], strict=False)
        )
        costs.append(beta * pc + (1 - beta) * sc * period / len(suf))
    horizon = len(o.prefix) + 2 * 2 * period
    rows = []
    for t in range(horizon):  # all runs show o: one observation prefix per step
        for i, w in enumerate(wts):
            rows.append([float(w.secret[_at(r, t)[i]]) - theta for r in runs])
    res = linprog(
        costs,
        A_ub=np.array(rows),
        b_ub=np.zeros(len(rows)),
        A_eq=np.ones((1, len(runs))),
        b_eq=[1.0],
        bounds=[(0, None)] * len(runs),
        method="highs",
    )
    one_lap = all(len(r.suffix) <= period for r in op.runs)
    if res.status != 0:  # the optimum needs runs of several laps
        assert not one_lap
        return
    assert op.cost <= res.fun + 1e-6
    if one_lap:
        assert op.cost == pytest.approx(res.fun, abs=1e-6)


def _brute_posterior_flags(wts, mixture, horizon):
    """As ``_brute_posterior``, the observation of step ``s >= 1`` with the step flag
    "some agent's state at ``s`` differs from ``s - 1``'s"."""
    best = Fraction(0)
    for t in range(horizon):
        groups = {}
        for p, run in mixture:
            key = tuple(
                (_obs(wts, _at(run, s)), s > 0 and _at(run, s) != _at(run, s - 1))
                for s in range(t + 1)
            )
            groups.setdefault(key, []).append((p, run))
        for members in groups.values():
            mass = sum(p for p, _ in members)
            for i, w in enumerate(wts):
                sec = sum(p for p, run in members if w.secret[_at(run, t)[i]])
                best = max(best, sec / mass)
    return best


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("theta", [0.5, 0.75])
def test_random_systems_with_the_step_flag(seed, theta):
    wts, formula, security = _system(seed)
    aut = translate(formula)
    kw = {"security": security, "wts": wts, "automaton": aut, "beta": 0.5, "laps": (1, 2)}
    try:
        op = opacity_plan(None, theta, observe_switches=True, **kw)
    except NoPlanError as err:
        assert "theta" in str(err) or err.stage != "opacity"
        return
    assert op.observe_switches
    _check(wts, formula, security, op, theta)
    t0 = max(len(r.prefix) for r in op.runs) + 1
    horizon = t0 + 2 * math.lcm(*(len(r.suffix) for r in op.runs)) + 3
    assert _brute_posterior_flags(wts, op.mixture, horizon) <= Fraction(repr(theta))
    for r in op.runs:  # every run switches at the steps of the plan's flag lasso
        o = op.observations
        assert all(
            o.flag(t) == (_at((r.prefix, r.suffix), t) != _at((r.prefix, r.suffix), t - 1))
            for t in range(1, horizon)
        )


def test_two_drones():
    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario

    scenario = load_scenario("two_drones")
    wts = build_wts(scenario)
    op = opacity_plan(scenario, 0.6, wts=wts, laps=(1,))
    _check(wts, scenario.task.ltl, "AB", op, 0.6)
    assert op.max_posterior <= Fraction(3, 5)
    assert op.cost >= op.deterministic_cost
    with pytest.raises(NoPlanError, match="smallest feasible theta within it is 0.5"):
        opacity_plan(scenario, 0.4, wts=wts, laps=(1,))


def test_bad_theta():
    wts, formula, security = _system(0)
    for theta in (0, 1, 1.5, -0.1, True):
        with pytest.raises(InputError):
            opacity_plan(
                None, theta, security=security, wts=wts, automaton=translate(formula), beta=0.5
            )
