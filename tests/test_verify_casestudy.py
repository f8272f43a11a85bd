"""The case study (two drones, paper Sec. 5) and LTL cross-checks of the verifier.

Continuous rollouts are assembled here directly from the WTS's QP segments (the contract of
``docs/architecture.md`` for plan trajectories: segments concatenated without repeating the
shared end point, ``loop`` at the first sample of the suffix lap), so these tests do not depend
on the planner.  A test of ``secmarl plan --rollout`` runs when that command exists.
"""

from __future__ import annotations

import dataclasses
import json
import random

import numpy as np
import pytest

from secmarl.cli import main
from secmarl.ltl import evaluate_lasso, ltl3, parse
from secmarl.ltl.labels import global_letter
from secmarl.verify import verify, write_discrete_rollout, write_rollout

REAL_PREFIX = ["q4 q4", "q4 q6", "q4 q7", "q4 q2", "q6 q3", "q6 q2", "q7 q7", "q2 q6"]
REAL_SUFFIX = ["q1 q4", "q2 q6"]


@pytest.fixture(scope="module")
def case():
    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario

    sc = load_scenario("two_drones")
    return sc, build_wts(sc)


def states(spec):
    return [tuple(s.split()) for s in spec]


def trajectory(sc, wts, prefix, suffix):
    """(t, x, loop) of the run prefix suffix^omega from the QP segments (one suffix lap)."""
    ix = sc.region_index
    run = prefix + suffix + [suffix[0]]
    xs = []
    for a, b in zip(run, run[1:], strict=False):
        seg = [wts[i].segment(ix(a[i]), ix(b[i])).x[:-1] for i in range(len(wts))]
        xs.append(np.stack(seg, axis=1))
    x = np.concatenate(xs)
    dt = sc.control.horizon / sc.control.steps
    loop = len(prefix) * sc.control.steps
    return np.arange(len(x)) * dt, x, loop, dt


def write_plan(path, sc, wts, prefix, suffix):
    t, x, loop, dt = trajectory(sc, wts, states(prefix), states(suffix))
    write_rollout(
        path,
        scenario="two_drones",
        agents=[a.name for a in sc.agents],
        dt=dt,
        t=t,
        x=x,
        u=None,
        loop=loop,
    )
    return t, x


def direct_ltl(v, sc, wts):
    """The verdict's path checked by the direct lasso semantics (no automaton)."""
    ix = sc.region_index
    letters = [global_letter([wts[i].labels[ix(q)] for i, q in enumerate(g)]) for g in v.path]
    return evaluate_lasso(parse(sc.task.ltl), letters[: v.loop], letters[v.loop :])


def test_paper_plan_rollout_verifies_ok(tmp_path, case):
    sc, wts = case
    p = tmp_path / "plan.jsonl"
    write_plan(p, sc, wts, REAL_PREFIX, REAL_SUFFIX)
    v = verify(p)
    assert v.semantics == "lasso"
    assert v.ltl.verdict == "satisfied" and direct_ltl(v, sc, wts)
    assert v.type_a.verdict == "secure" and v.type_b.verdict == "secure" and v.ok
    # the unrolled discrete path is the plan's run (Definition 7 merges no step here)
    run = states(REAL_PREFIX) + states(REAL_SUFFIX) * 3
    unrolled = [
        v.path[j if j < len(v.path) else v.loop + (j - v.loop) % (len(v.path) - v.loop)]
        for j in range(len(run))
    ]
    assert unrolled == run
    # the witness copy: a lasso of copy states aligned with the unrolled real path (Def. 5)
    copy, cl = v.type_a.copy, v.type_a.copy_loop
    assert cl >= v.loop and (len(copy) - cl) % (len(v.path) - v.loop) == 0
    ix = sc.region_index
    n = len(copy) + 2 * (len(copy) - cl)
    real_u = [
        v.path[v.loop + (j - v.loop) % (len(v.path) - v.loop)] if j >= v.loop else v.path[j]
        for j in range(n)
    ]
    copy_u = [copy[cl + (j - cl) % (len(copy) - cl)] if j >= cl else copy[j] for j in range(n)]
    for j in range(n):
        for i, w in enumerate(wts):
            r, c = ix(real_u[j][i]), ix(copy_u[j][i])
            assert w.observations[r] == w.observations[c]
            assert not (w.secret[r] and w.secret[c])
            assert c in w.initial if j == 0 else w.has_transition(ix(copy_u[j - 1][i]), c)
    # npz gives the same verdict
    q = tmp_path / "plan.npz"
    write_plan(q, sc, wts, REAL_PREFIX, REAL_SUFFIX)
    assert verify(q).to_dict() | {"rollout": None} == v.to_dict() | {"rollout": None}


def test_moved_secret_visit_fails_type_b(tmp_path, case, capsys):
    """Drone 2 enters the secret q3 one step before drone 1 reaches q6 (both y2): at that step
    no other drone shares drone 2's observation."""
    sc, wts = case
    moved = REAL_PREFIX[:4] + ["q4 q3", "q6 q2"] + REAL_PREFIX[6:]
    p = tmp_path / "moved.jsonl"
    t, x = write_plan(p, sc, wts, moved, REAL_SUFFIX)
    v = verify(p)
    assert v.type_b.verdict == "insecure" and v.type_b.agent == "drone_2"
    assert v.path[v.type_b.step] == ("q4", "q3") and v.type_b.step == 4
    # its time: the first sample strictly inside q3 (computed here from the geometry)
    q3 = sc.regions[sc.region_index("q3")].polytope
    inside = np.all(q3.b - x[:, 1] @ q3.A.T > 1e-9, axis=1)
    assert v.type_b.time == pytest.approx(t[np.argmax(inside)])
    assert main(["verify", str(p)]) == 1
    assert "insecure (drone_2 @4)" in capsys.readouterr().out


def test_rollout_through_obstacle_violates_ltl(tmp_path, case):
    sc, wts = case
    p = tmp_path / "obstacle.jsonl"
    write_plan(p, sc, wts, ["q4 q4", "q5 q4", "q1 q4", "q5 q4"], ["q4 q4"])
    v = verify(p)
    assert ("q5", "q4") in v.path
    assert v.ltl.verdict == "violated" and not direct_ltl(v, sc, wts) and not v.ok


@pytest.mark.parametrize("security", ["AB", "A", "B"])
def test_planner_plans_verify_ok(tmp_path, case, security):
    """Plans of the planner (secmarl.plan), executed on the QP segments, verify ok."""
    from secmarl.plan import plan

    sc, wts = case
    pl = plan(sc, security=security, wts=wts)
    names = sc.region_names
    prefix = [" ".join(names[q] for q in g) for g in pl.prefix]
    suffix = [" ".join(names[q] for q in g) for g in pl.suffix]
    p = tmp_path / "plan.npz"
    write_plan(p, sc, wts, prefix, suffix)
    v = verify(p, security=security)
    assert v.ok and v.ltl.verdict == "satisfied" and direct_ltl(v, sc, wts)
    assert v.type_a.verdict == ("secure" if "A" in security else "not_checked")
    assert v.type_b.verdict == ("secure" if "B" in security else "not_checked")


def test_plan_trajectory_rollout_verifies(tmp_path, case):
    """The same through the trajectory module's contract (when it exists)."""
    traj_mod = pytest.importorskip("secmarl.trajectory")
    from secmarl.plan import plan

    sc, wts = case
    tr = traj_mod.plan_trajectory(plan(sc, wts=wts), wts)
    p = tmp_path / "traj.jsonl"
    write_rollout(
        p,
        scenario="two_drones",
        agents=[a.name for a in sc.agents],
        dt=float(tr.t[1] - tr.t[0]),
        t=tr.t,
        x=tr.x,
        u=tr.u,
        loop=tr.loop,
    )
    assert verify(p).ok


def test_plan_cli_rollout_verifies(tmp_path, capsys):
    from secmarl.cli import build_parser

    if "plan" not in build_parser()._subparsers._group_actions[0].choices:
        pytest.skip("secmarl plan is not available yet")
    p = tmp_path / "plan.jsonl"
    assert main(["plan", "two_drones", "--security", "AB", "--rollout", str(p)]) == 0
    capsys.readouterr()
    assert main(["verify", str(p), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ok"] is True


# ----------------------------------------------------------------------------------------------
# LTL: automaton verdict against the direct evaluator / LTL3 on random abstract runs

FORMULAS = [
    "G F base",
    "F data",
    "G !data",
    "F G base_2",
    "G (data_1 -> F base_2)",
    "(!base U data) | G base",
    "X X base_1",
    "G F (base_1 & base_2)",
]


@pytest.mark.parametrize("formula", FORMULAS)
def test_ltl_automaton_equals_direct_semantics(tmp_path, formula):
    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario

    base = load_scenario("example1")
    sc = dataclasses.replace(base, task=dataclasses.replace(base.task, ltl=formula))
    wts = build_wts(sc)
    rng = random.Random(formula)
    names = wts[0].states
    outcomes = set()
    for k in range(25):
        g = [rng.choice(w.initial) for w in wts]
        run = [tuple(g)]
        for _ in range(rng.randint(0, 6)):
            g = [rng.choice([t for t, _ in w.successors(g[i])]) for i, w in enumerate(wts)]
            run.append(tuple(g))
        loop = None if k % 3 == 0 else rng.randrange(len(run))
        if loop is not None:
            last, head = run[-1], run[loop]
            if not all(w.has_transition(last[i], head[i]) for i, w in enumerate(wts)):
                loop = None
        p = tmp_path / f"r{k}.jsonl"
        write_discrete_rollout(
            p,
            scenario="example1",
            agents=["agent1", "agent2"],
            states=[[names[q] for q in s] for s in run],
            loop=loop,
        )
        letters = [global_letter([wts[i].labels[q] for i, q in enumerate(s)]) for s in run]
        v = verify(p, sc)
        if loop is None:
            expected = evaluate_lasso(parse(formula), letters[:-1], letters[-1:])  # stutter
            vf = verify(p, sc, semantics="finite")
            assert vf.ltl.verdict == ltl3(formula, letters)
        else:
            expected = evaluate_lasso(parse(formula), letters[:loop], letters[loop:])
        assert (v.ltl.verdict == "satisfied") == expected
        outcomes.add(expected)
    assert outcomes == {True, False}  # both verdicts occur, so the comparison can fail
