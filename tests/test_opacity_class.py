"""The widened class of randomised secure plans (issue 21) against brute force.

On small random systems the test enumerates, by itself, every lasso of the secure system (for
Type-A: a real run with its copy run, both periodic with the same cycle; for Type-B: Type-B
states only) with a prefix of at most ``M`` steps and a cycle of at most ``L`` steps, groups the
real runs by the observation lasso they show, and solves for every group the LP of the cheapest
mixture with posterior at most ``theta`` at every step.  Every such mixture belongs to the
exhaustive class ``SearchClass(exhaustive=(M, L), laps=(1,))`` (docs/opacity.md), so the
planner must find a plan whenever the brute force does, no dearer than it, and exactly as cheap
when its own optimum uses one-lap runs only.  Every returned plan is checked independently: the
runs are secure satisfying paths, the posterior grouped by observation prefix here is at most
``theta``, the cost recomputed.  The systems are chosen so that ``theta < 1/2`` is often
feasible: a posterior of 1/3 needs three runs that look alike and take turns at the secret.
"""

from __future__ import annotations

import itertools
import math
import random
from fractions import Fraction

import numpy as np
import pytest
from scipy.optimize import linprog

from secmarl.abstraction.wts import WTS, Transition
from secmarl.errors import NoPlanError
from secmarl.ltl import translate
from secmarl.ltl.labels import global_letter
from secmarl.ltl.lasso import evaluate_lasso
from secmarl.plan.opacity import SearchClass, opacity_plan, smallest_theta
from secmarl.security.posterior import posterior

M, L, LAPS = 1, 3, (1, 2, 3)  # the bounds of the exhaustive class; run cycles <= L too


def _system(seed: int):
    """One agent of 5 states or two agents of 3 states; ``G F g_1`` with ``g`` on a secret."""
    rng = random.Random(seed)
    agents, n = (1, 5) if seed % 2 == 0 else (2, 3)
    wts = []
    for a in range(agents):
        trans = {(q, (q + 1) % n) for q in range(n)} | {(q, q) for q in range(n)}
        trans |= {(rng.randrange(n), rng.randrange(n)) for _ in range(n)}
        labels = [frozenset() for _ in range(n)]
        labels[1] = frozenset({"g"})  # the task visits a secret: decoys needed
        secret = [False] * n
        secret[1] = True
        obs = [rng.choice("yz") if a == 0 else "y" for _ in range(n)]
        obs[1] = obs[2] = "y"
        if n == 5:
            secret[3] = rng.random() < 0.5
            obs[4] = "y"
        wts.append(
            WTS(
                agent=f"d{a + 1}",
                states=tuple("ABCDE"[:n]),
                initial=tuple(sorted({0, rng.randrange(n)})),
                transitions=tuple(
                    Transition(u, v, float(rng.randint(1, 4))) for u, v in sorted(trans)
                ),
                labels=tuple(labels),
                observations=tuple(obs),
                secret=tuple(secret),
            )
        )
    security = (
        ("none", "A", "B", "AB")[(seed // 2) % 4] if agents == 2 else ("none", "A")[(seed // 2) % 2]
    )
    return wts, "G F g_1", security


def _obs(wts, q):
    return tuple(w.observations[x] for w, x in zip(wts, q, strict=True))


def _step(wts, a, b) -> bool:
    return all(w.has_transition(x, y) for w, x, y in zip(wts, a, b, strict=True))


def _type_b(wts, q) -> bool:
    return all(
        not w.secret[q[i]]
        or any(wts[k].observations[q[k]] == w.observations[q[i]] for k in range(len(wts)) if k != i)
        for i, w in enumerate(wts)
    )


def _twin_ok(wts, q, c) -> bool:
    return _obs(wts, q) == _obs(wts, c) and not any(
        w.secret[a] and w.secret[b] for w, a, b in zip(wts, q, c, strict=True)
    )


def _lassos(wts, security):
    """Every secure lasso (real run with its copy for Type-A) with prefix <= M, cycle <= L."""
    glob = list(itertools.product(*(range(w.n_states) for w in wts)))
    real_states = [q for q in glob if _type_b(wts, q)] if "B" in security else glob
    twin = "A" in security
    nodes = (
        [(q, c) for q in real_states for c in glob if _twin_ok(wts, q, c)]
        if twin
        else [(q, None) for q in real_states]
    )

    def start(x):
        q, c = x
        return all(v in w.initial for w, v in zip(wts, q, strict=True)) and (
            c is None or all(v in w.initial for w, v in zip(wts, c, strict=True))
        )

    def edge(x, y):
        return _step(wts, x[0], y[0]) and (x[1] is None or _step(wts, x[1], y[1]))

    succ = {x: [y for y in nodes if edge(x, y)] for x in nodes}
    out = set()

    def grow(path):
        n = len(path)
        for m in range(0, min(M, n - 1) + 1):
            if n - m <= L and edge(path[-1], path[m]):
                out.add((tuple(x[0] for x in path[:m]), tuple(x[0] for x in path[m:])))
        if n < M + L:
            for y in succ[path[-1]]:
                grow([*path, y])

    for x in nodes:
        if start(x):
            grow([x])
    return out


def _cycle_of(seq):
    n = len(seq)
    d = next(d for d in range(1, n + 1) if n % d == 0 and seq == seq[d:] + seq[:d])
    return seq[:d]


def _at(run, t):
    pre, suf = run
    return pre[t] if t < len(pre) else suf[(t - len(pre)) % len(suf)]


def _cost(wts, beta, pre, suf, period):
    full, cyc = [*pre, suf[0]], [*suf, suf[0]]

    def w(path):
        return sum(
            sum(x.weight(a, b) for x, a, b in zip(wts, p, q, strict=True))
            for p, q in zip(path, path[1:], strict=False)
        )

    return beta * w(full) + (1 - beta) * w(cyc) * period / len(suf)


def _brute_force(wts, security, theta, beta=0.5):
    """``(min J at theta or None, min theta)`` over mixtures of one-lap lassos per ``(O, c)``.

    For ``O`` (prefix ``m``, minimal cycle ``L``) and ``c``: the lassos with prefix ``m``
    showing ``O`` whose cycle of ``n`` steps, ``L | n | c L``, holds a ``g_1``; their mixtures
    repeat every ``c L`` steps.  ``J`` at the split ``m``, the suffix per ``c L`` steps."""
    by_o: dict = {}
    for pre, suf in _lassos(wts, security):
        letters = [global_letter([w.labels[x] for w, x in zip(wts, q, strict=True)]) for q in suf]
        if not any("g_1" in a for a in letters):
            continue  # G F g_1: g_1 in the cycle
        ocyc = _cycle_of(tuple(_obs(wts, q) for q in suf))
        key = (tuple(_obs(wts, q) for q in pre), ocyc)
        by_o.setdefault(key, []).append((pre, suf))
    best_j, best_theta = None, 1.0
    for (opre, ocyc), all_runs in by_o.items():
        for c in LAPS:
            period = c * len(ocyc)
            runs = [r for r in all_runs if period % len(r[1]) == 0]
            if not runs or period > L:
                continue
            horizon = len(opre) + 2 * period
            sec = np.array(
                [
                    [float(w.secret[_at(r, t)[i]]) for r in runs]
                    for t in range(horizon)
                    for i, w in enumerate(wts)
                ]
            )
            costs = [_cost(wts, beta, pre, suf, period) for pre, suf in runs]
            k = len(runs)
            res = linprog(
                costs,
                A_ub=sec - theta,
                b_ub=np.zeros(len(sec)),
                A_eq=np.ones((1, k)),
                b_eq=[1.0],
                bounds=[(0, None)] * k,
                method="highs",
            )
            if res.status == 0 and (best_j is None or res.fun < best_j):
                best_j = res.fun
            res = linprog(  # min theta: variables (p, theta)
                [0.0] * k + [1.0],
                A_ub=np.hstack([sec, -np.ones((len(sec), 1))]),
                b_ub=np.zeros(len(sec)),
                A_eq=np.hstack([np.ones((1, k)), [[0.0]]]),
                b_eq=[1.0],
                bounds=[(0, None)] * k + [(0, 1)],
                method="highs",
            )
            if res.status == 0:
                best_theta = min(best_theta, res.x[-1])
    return best_j, best_theta


def _check_plan(wts, formula, security, op, theta):
    assert sum(r.probability for r in op.runs) == 1
    for r in op.runs:
        states = [*r.prefix, *r.suffix, r.suffix[0]]
        assert all(_step(wts, a, b) for a, b in zip(states, states[1:], strict=False))
        assert all(x in w.initial for w, x in zip(wts, states[0], strict=True))
        letters = [
            global_letter([w.labels[x] for w, x in zip(wts, q, strict=True)]) for q in states[:-1]
        ]
        assert evaluate_lasso(formula, letters[: len(r.prefix)], letters[len(r.prefix) :])
        if "B" in security:
            assert all(_type_b(wts, q) for q in states)
        if "A" in security:
            copy = [*r.copy_prefix, *r.copy_suffix, r.copy_suffix[0]]
            assert all(_step(wts, a, b) for a, b in zip(copy, copy[1:], strict=False))
            assert all(_twin_ok(wts, q, c) for q, c in zip(states, copy, strict=True))
    runs = [(r.probability, (r.prefix, r.suffix)) for r in op.runs]
    horizon = max(len(r.prefix) for r in op.runs) + 2 * math.lcm(*(len(r.suffix) for r in op.runs))
    peak = Fraction(0)
    for t in range(horizon):  # grouped by observation prefix, here
        groups: dict = {}
        for p, run in runs:
            key = tuple(_obs(wts, _at(run, s)) for s in range(t + 1))
            groups.setdefault(key, []).append((p, run))
        for members in groups.values():
            mass = sum(p for p, _ in members)
            for i, w in enumerate(wts):
                peak = max(peak, sum(p for p, run in members if w.secret[_at(run, t)[i]]) / mass)
    assert peak <= Fraction(repr(theta))
    assert peak == op.max_posterior == posterior(wts, op.mixture, exact=True).max_current
    m, period = len(op.observations.prefix), op.period
    expected = 0.0
    for r in op.runs:  # J at the common split m, the suffix per period
        assert len(r.prefix) == m
        full, cyc = [*r.prefix, r.suffix[0]], [*r.suffix, r.suffix[0]]
        pc = sum(
            sum(x.weight(a, b) for x, a, b in zip(wts, p, q, strict=True))
            for p, q in zip(full, full[1:], strict=False)
        )
        sc = sum(
            sum(x.weight(a, b) for x, a, b in zip(wts, p, q, strict=True))
            for p, q in zip(cyc, cyc[1:], strict=False)
        )
        expected += float(r.probability) * (
            op.beta * pc + (1 - op.beta) * sc * period / len(r.suffix)
        )
    assert op.cost == pytest.approx(expected)


EXHAUSTIVE = SearchClass(laps=LAPS, exhaustive=(M, L))
SEEDS = range(16)


@pytest.mark.parametrize("seed", SEEDS)
def test_exhaustive_class_matches_brute_force(seed):
    wts, formula, security = _system(seed)
    aut = translate(formula)
    kw = {"security": security, "wts": wts, "automaton": aut, "beta": 0.5}
    low_bf, planned = None, False
    for theta in (0.34, 0.5, 0.7):
        bf, low_bf = _brute_force(wts, security, theta)
        try:
            op = opacity_plan(None, theta, search=EXHAUSTIVE, **kw)
        except NoPlanError as err:
            assert bf is None, f"brute force finds J {bf} at theta {theta}: {err}"
            planned = planned or err.stage == "opacity"
            continue
        planned = True
        _check_plan(wts, formula, security, op, theta)
        if bf is not None:
            assert op.cost <= bf + 1e-6
            if all(op.period % len(r.suffix) == 0 for r in op.runs):  # one-lap runs
                assert op.cost == pytest.approx(bf, abs=1e-6)
    if planned:
        assert smallest_theta(None, search=EXHAUSTIVE, **kw) <= low_bf + 1e-9


def test_theta_below_one_half_is_reached():
    """Some of the random systems admit theta 0.34 (the brute force says which); the planner
    finds all of them, with an exact posterior below 1/2."""
    reached = 0
    for seed in SEEDS:
        wts, formula, security = _system(seed)
        bf, _ = _brute_force(wts, security, 0.34)
        if bf is None:
            continue
        op = opacity_plan(
            None,
            0.34,
            search=EXHAUSTIVE,
            security=security,
            wts=wts,
            automaton=translate(formula),
            beta=0.5,
        )
        assert op.max_posterior <= Fraction(34, 100) < Fraction(1, 2)
        reached += 1
    assert reached >= 2
