"""Credible copies (``copies="task-safe"``) and the default tie-break, against oracles.

The oracle enumerates real lassos of ``T_g`` and decides, per agent, whether a copy exists that
obeys Definition 5 *and* stays in the regions where the agent's invariant clauses hold, written
here from the definitions (graph of ``(position, copy region)`` nodes, independent of the
planner): for Algorithm 1's objective a copy of the lasso's own shape, for ``objective="run"`` a
copy of any period.  The invariant masks are recomputed here from the region labels.
"""

from __future__ import annotations

import math
import random
import re

import pytest
from test_plan_oracle import is_path, lassos, letter, random_wts, type_b_ok, weight
from test_plan_run import brute_run_cost

from secmarl.errors import InputError, NoPlanError
from secmarl.ltl import evaluate_lasso, translate
from secmarl.plan import plan

# (formula, agent -> region predicate of the invariant) for 2 agents
_TASKS = (
    ("G F a_1 & G F b_2 & G !b", lambda i, lab: "b" not in lab),
    ("G F (a & X b) & G !a_2", lambda i, lab: i != 1 or "a" not in lab),
    ("F G b_1 & G (a_1 -> b_1) & G F a", lambda i, lab: i != 0 or "a" not in lab or "b" in lab),
    ("G F a_2 & G (!b_1 & F a_1)", lambda i, lab: i != 0 or "b" not in lab),
)


def _instance(seed: int):
    rng = random.Random(7000 + seed)
    wts = random_wts(rng, 2, rng.randint(3, 4), density=0.5)
    formula, pred = _TASKS[seed % len(_TASKS)]
    security = ("A", "AB")[(seed // 4) % 2]
    return wts, formula, pred, security, rng.choice([0.25, 0.5, 0.75])


def _nodes(w, real, loop, ok):
    n = len(real)
    nxt = [j + 1 if j + 1 < n else loop for j in range(n)]
    nodes = {
        (j, c)
        for j in range(n)
        for c in range(w.n_states)
        if ok(c)
        and w.observations[c] == w.observations[real[j]]
        and not (w.secret[c] and w.secret[real[j]])
    }
    succ = {
        v: [(nxt[v[0]], c) for c in range(w.n_states) if w.has_transition(v[1], c)] for v in nodes
    }
    return nodes, {v: [u for u in s if u in nodes] for v, s in succ.items()}


def _copy_any_period(w, real, loop, ok) -> bool:
    nodes, succ = _nodes(w, real, loop, ok)
    alive = set(nodes)
    while True:
        dead = {v for v in alive if not any(u in alive for u in succ[v])}
        if not dead:
            break
        alive -= dead
    return any((0, c) in alive for c in w.initial)


def _copy_same_shape(w, real, loop, ok) -> bool:
    nodes, succ = _nodes(w, real, loop, ok)
    cur = {(0, c) for c in w.initial if (0, c) in nodes}
    for _ in range(loop):
        cur = {u for v in cur for u in succ[v]}
    for v0 in cur:
        reach = {v0}
        for _ in range(len(real) - loop):
            reach = {u for v in reach for u in succ[v]}
        if v0 in reach:
            return True
    return False


def _same_shape_run(aut, letters, loop) -> bool:
    cur = {s for s0 in aut.initial for s in aut.successors(s0, letters[0])}
    for j in range(1, loop + 1):
        cur = {s2 for s in cur for s2 in aut.successors(s, letters[j])}
    lap = list(letters[loop + 1 :]) + [letters[loop]]
    for s_star in cur & set(aut.accepting):
        reach = {s_star}
        for lt in lap:
            reach = {s2 for s in reach for s2 in aut.successors(s, lt)}
        if s_star in reach:
            return True
    return False


def _oks(wts, pred):
    return [lambda c, i=i, w=w: pred(i, w.labels[c]) for i, w in enumerate(wts)]


def _brute(wts, formula, pred, security, beta, objective, max_len=4):
    aut = translate(formula)
    oks = _oks(wts, pred)
    best = None
    for seq, loop in lassos(wts, max_len):
        if security == "AB" and not type_b_ok(wts, seq):
            continue
        reals = [[q[i] for q in seq] for i in range(len(wts))]
        letters = [letter(wts, q) for q in seq]
        if objective == "run":
            if not all(_copy_any_period(w, reals[i], loop, oks[i]) for i, w in enumerate(wts)):
                continue
            if not evaluate_lasso(formula, letters[:loop], letters[loop:]):
                continue
            j = brute_run_cost(wts, seq, loop, beta)
        else:
            if not all(_copy_same_shape(w, reals[i], loop, oks[i]) for i, w in enumerate(wts)):
                continue
            if not _same_shape_run(aut, [lt & aut.aps for lt in letters], loop):
                continue
            closed = seq + [seq[loop]]
            pc = sum(
                weight(wts, a, b) for a, b in zip(closed[:loop], closed[1 : loop + 1], strict=True)
            )
            sc = sum(
                weight(wts, a, b) for a, b in zip(closed[loop:-1], closed[loop + 1 :], strict=True)
            )
            j = beta * pc + (1 - beta) * sc
        best = j if best is None else min(best, j)
    return best


def _plan(wts, formula, security, beta, **kw):
    try:
        return plan(
            None,
            security=security,
            wts=wts,
            automaton=translate(formula),
            beta=beta,
            ltl=formula,
            **kw,
        )
    except NoPlanError as err:
        return err


@pytest.mark.parametrize("objective", ["lasso", "run"])
@pytest.mark.parametrize("seed", range(24))
def test_task_safe_copies_are_credible_and_optimal(seed, objective):
    wts, formula, pred, security, beta = _instance(seed)
    p = _plan(wts, formula, security, beta, copies="task-safe", objective=objective)
    brute = _brute(wts, formula, pred, security, beta, objective)
    if isinstance(p, NoPlanError):
        assert brute is None
        return
    seq = list(p.prefix) + list(p.suffix)
    cseq = list(p.copy_prefix) + list(p.copy_suffix)
    loop = len(p.prefix)
    assert is_path(wts, seq, loop) and is_path(wts, cseq, loop)
    for q, c in zip(seq, cseq, strict=True):
        for i, w in enumerate(wts):
            assert pred(i, w.labels[c[i]]), "a credible copy left the invariant"
            assert w.observations[q[i]] == w.observations[c[i]]
            assert not (w.secret[q[i]] and w.secret[c[i]])
    assert p.credible is True and p.copies == "task-safe"
    if brute is not None:
        assert p.cost <= brute + 1e-9
    if len(seq) <= 4 or (objective == "run" and p.run_prefix + p.run_period <= 4):
        assert brute is not None and math.isclose(p.cost, brute, abs_tol=1e-9)
    default = _plan(wts, formula, security, beta, objective=objective)
    assert default.cost <= p.cost + 1e-9  # credibility can only cost


@pytest.mark.parametrize("seed", [*range(24), 38, 99, 109, 154])
def test_default_breaks_ties_towards_credible_copies(seed):
    wts, formula, pred, security, beta = _instance(seed)
    blind = _plan(wts, formula, security, beta)  # ltl given: tie-break on
    aut = translate(formula)
    try:  # without the formula the planner cannot know the invariants: no tie-break
        raw = plan(None, security=security, wts=wts, automaton=aut, beta=beta)
    except NoPlanError:
        assert isinstance(blind, NoPlanError)
        return
    assert raw.credible is None
    assert raw.prefix == blind.prefix and raw.suffix == blind.suffix
    assert raw.cost == blind.cost
    seq = list(blind.prefix) + list(blind.suffix)
    cseq = list(blind.copy_prefix) + list(blind.copy_suffix)
    loop = len(blind.prefix)
    assert is_path(wts, cseq, loop)
    oks = _oks(wts, pred)
    for i, w in enumerate(wts):
        exists = _copy_same_shape(w, [q[i] for q in seq], loop, oks[i])
        kept = all(oks[i](c[i]) for c in cseq)
        assert kept == exists, (i, exists, kept)
        for q, c in zip(seq, cseq, strict=True):
            assert w.observations[q[i]] == w.observations[c[i]]
            assert not (w.secret[q[i]] and w.secret[c[i]])


def test_the_instances_exercise_the_tie_break():
    """Guard: Definition 5's cheapest copy breaks the invariant in a few instances, and the
    tie-break then changes it (cheap: no brute force here)."""
    changed = 0
    for seed in range(200):
        wts, formula, pred, security, beta = _instance(seed)
        try:
            raw = plan(None, security=security, wts=wts, automaton=translate(formula), beta=beta)
        except NoPlanError:
            continue
        oks = _oks(wts, pred)
        cseq = list(raw.copy_prefix) + list(raw.copy_suffix)
        fixed = _plan(wts, formula, security, beta)
        c2 = list(fixed.copy_prefix) + list(fixed.copy_suffix)
        changed += any(not oks[i](c[i]) for c in cseq for i in range(2)) and c2 != cseq
    assert changed >= 2, changed


@pytest.mark.parametrize(
    "task",
    ["G F a & G (a_1 -> X b_1)", "G F a & G !(a_1 & b_2)", "G F a & G b", "a_1 & G F b"],
)
def test_safety_outside_the_fragment_is_rejected(task):
    wts, _, _, _, _ = _instance(0)
    with pytest.raises(InputError) as err:
        plan(
            None,
            security="A",
            wts=wts,
            automaton=translate(task),
            beta=0.5,
            ltl=task,
            copies="task-safe",
        )
    assert err.value.field == "copies"


def test_case_study_default_copy_keeps_the_invariants():
    from secmarl.scenario import load_scenario

    sc = load_scenario("two_drones")
    p = plan(sc)
    assert p.credible is True
    # derived from the scenario: the labels of the task's `G !label` conjuncts
    banned = set(re.findall(r"G\s*!\s*([A-Za-z]\w*)", sc.task.ltl))
    assert banned
    for c in list(p.copy_prefix) + list(p.copy_suffix):
        for r in c:
            assert not (sc.regions[r].labels & banned)
