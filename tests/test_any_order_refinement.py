"""``crossing="any-order"`` against the fine runs it stands for (issue 26).

A step ``q -> q'`` whose agents ``D`` cross between two samples happens in an order: an ordered
partition of ``D`` (ties allowed), seen by the intruder as the samples ``q[D_1]``,
``q[D_1 u D_2]``, ..., ``q'``, with every agent taking one transition per sample (Definition 7
on the finer samples: agents that are not crossing wait).  The orders may differ at every
occurrence of a step.  Everything here is written from that and from Definitions 5-6 directly,
sharing no code with ``secmarl.security``, ``secmarl.plan`` or ``secmarl.verify.crossing``:

* :func:`orders`, :func:`fine_lasso`, :func:`fine_runs` -- the orders of a step and the fine
  runs of a lasso (each lap may be unrolled so that laps get different orders);
* Definition 5 on a fine lasso: ``copy_exists`` of ``test_plan_oracle`` (a copy of any period);
  on a finite fine prefix: :func:`copy_exists_finite`; Definition 6: ``type_b_ok``;
* :func:`secure_every_order_a`: Type-A for every fine run of a lasso, every occurrence with its
  own order: a breadth-first search over (step, set of copies), sets by plain subset
  construction over every global order.

``SECMARL_ANY_ORDER_CASES=N`` runs ``N`` random cases per test instead of the default few.
"""

from __future__ import annotations

import itertools
import math
import os
import random

import numpy as np
import pytest
from test_plan_oracle import (
    _same_shape_copy,
    _same_shape_run,
    copy_exists,
    lassos,
    letter,
    type_b_ok,
    weight,
)

from secmarl.abstraction import build_wts
from secmarl.errors import BudgetExceededError, NoPlanError, RolloutError
from secmarl.ltl import translate
from secmarl.plan import plan
from secmarl.scenario import load_scenario
from secmarl.util.budget import Budget, budget_scope
from secmarl.verify import verify
from secmarl.verify.crossing import type_a_any_order
from secmarl.verify.rollout_model import FORMAT, Rollout
from secmarl.verify.security import type_a, type_b

CASES = int(os.environ.get("SECMARL_ANY_ORDER_CASES", "0"))
FINE_CAP = 4000  # fine runs enumerated per lasso; above it a random sample of them

COUNTEREXAMPLE = """\
format = "secmarl.scenario/1"
kind = "abstract"
regions = [{name = "A", observation = "o"}, {name = "B", observation = "o"},
           {name = "N", observation = "o"},
           {name = "S", observation = "o", secret = true, labels = ["b"]}]
[[agents]]
name = "d1"
initial = ["A"]
transitions = [{from = "A", to = ["B"]}, {from = "B", to = ["A"]},
               {from = "A", to = ["A"], weight = 10.0}, {from = "B", to = ["B"], weight = 10.0}]
[[agents]]
name = "d2"
initial = ["N", "S"]
transitions = [{from = "N", to = ["S"]}, {from = "S", to = ["N"]},
               {from = "S", to = ["S"], weight = 10.0}]
[task]
ltl = "G F b_2"
security = "A"
"""


# -- fine runs --------------------------------------------------------------------------------
def orders(moving):
    """Every ordered partition of the agents ``moving`` (``()`` when nobody crosses)."""
    moving = tuple(moving)
    if not moving:
        yield ()
        return
    for r in range(1, len(moving) + 1):
        for first in itertools.combinations(moving, r):
            rest = tuple(m for m in moving if m not in first)
            for tail in orders(rest):
                yield (first, *tail)


def movers(q, q2):
    return tuple(i for i in range(len(q)) if q[i] != q2[i])


def samples(q, q2, order):
    """The samples after ``q`` of the step ``q -> q2`` in ``order``; the last one is ``q2``."""
    if not order:
        return [tuple(q2)]
    cur, out = list(q), []
    for blk in order:
        for m in blk:
            cur[m] = q2[m]
        out.append(tuple(cur))
    return out


def steps(seq, loop):
    closed = list(seq) + ([seq[loop]] if loop is not None else [])
    return list(zip(closed, closed[1:], strict=False))


def fine_lasso(seq, loop, choice):
    """The fine run of ``seq`` (lasso ``loop``) with ``choice[j]`` the order of step ``j``."""
    fine, at = [tuple(seq[0])], {0: 0}
    for j, ((a, b), order) in enumerate(zip(steps(seq, loop), choice, strict=True)):
        s = samples(a, b, order)
        if loop is not None and j == len(seq) - 1:
            s = s[:-1]  # the closing step ends in seq[loop], where the fine lasso loops to
        fine += s
        if j + 1 < len(seq):
            at[j + 1] = len(fine) - 1
    return fine, None if loop is None else at[loop]


def unroll(seq, loop, laps):
    return seq if loop is None else list(seq[:loop]) + list(seq[loop:]) * laps


def fine_runs(seq, loop, laps=1, rng=None):
    """The fine runs of the lasso unrolled ``laps`` times (every lap its own orders): all of
    them, or a random sample of ``FINE_CAP`` when there are more."""
    st = steps(unroll(seq, loop, laps), loop)
    options = [list(orders(movers(a, b))) for a, b in st]
    total = math.prod(len(o) for o in options)
    if total <= FINE_CAP:
        choices = itertools.product(*options)
    else:
        rng = rng or random.Random(0)
        choices = (tuple(rng.choice(o) for o in options) for _ in range(FINE_CAP))
    for choice in choices:
        yield fine_lasso(unroll(seq, loop, laps), loop, choice)


# -- Definitions 5 and 6 -------------------------------------------------------------------------
def _fits(w, c, r) -> bool:
    return w.observations[c] == w.observations[r] and not (w.secret[c] and w.secret[r])


def copy_exists_finite(w, real) -> bool:
    """Definition 5 for one agent on a finite path: a copy path with equal observations."""
    cur = {c for c in w.initial if _fits(w, c, real[0])}
    for r in real[1:]:
        cur = {t for c in cur for t, _ in w.successors(c) if _fits(w, t, r)}
    return bool(cur)


def secure_every_order_a(wts, seq, loop) -> bool:
    """Type-A of every fine run of ``seq`` (lasso ``loop``, or finite), any order anywhere."""
    st = steps(seq, loop)
    for i, w in enumerate(wts):
        start = frozenset(c for c in w.initial if _fits(w, c, seq[0][i]))
        if not start:
            return False
        seen, todo = {(0, start)}, [(0, start)]
        while todo:
            j, xs = todo.pop()
            if j == len(st):
                continue  # the end of a finite path
            a, b = st[j]
            j2 = j + 1 if j + 1 < len(seq) else loop
            for order in orders(movers(a, b)):
                ys = xs
                for s in samples(a, b, order):
                    ys = frozenset(t for c in ys for t, _ in w.successors(c) if _fits(w, t, s[i]))
                if not ys:
                    return False
                if (j2, ys) not in seen:
                    seen.add((j2, ys))
                    todo.append((j2, ys))
    return True


def secure_every_order_b(wts, seq, loop) -> bool:
    return type_b_ok(wts, seq) and all(
        type_b_ok(wts, samples(a, b, o)) for a, b in steps(seq, loop) for o in orders(movers(a, b))
    )


def fine_secure(wts, fine, floop, security, memo) -> bool:
    """Definitions 5/6 on one fine lasso (per agent for Type-A, memoised)."""
    if "B" in security and not type_b_ok(wts, fine):
        return False
    if "A" in security:
        for i, w in enumerate(wts):
            key = (i, tuple(q[i] for q in fine), floop)
            if key not in memo:
                real = [q[i] for q in fine]
                memo[key] = (
                    copy_exists_finite(w, real)
                    if floop is None
                    else copy_exists([w], [(r,) for r in real], floop)
                )
            if not memo[key]:
                return False
    return True


# -- the verifier, synchronous on a fine log -------------------------------------------------------
def _rollout(sc, seq, loop):
    names = [r.name for r in sc.regions]
    agents = tuple(a.name for a in sc.agents)
    q = tuple(tuple(names[r] for r in row) for row in seq)
    return Rollout(None, {"format": FORMAT, "agents": list(agents)}, "discrete", agents, None,
                   loop, q=q)  # fmt: skip


def verified(sc, wts, seq, loop, security, crossing="synchronous") -> tuple[bool, bool]:
    """``(type_a secure, type_b secure)`` of the verifier on the log ``seq``.  A fine log whose
    waiting real agent has no self-loop is not a run of the abstraction for ``verify``: the
    verifier's own path checks (what ``verify`` runs on a run) decide it."""
    try:
        v = verify(_rollout(sc, seq, loop), sc, security=security, crossing=crossing)
        return v.type_a.verdict != "insecure", v.type_b.verdict != "insecure"
    except RolloutError:
        assert crossing == "synchronous"
        states = np.array(seq, dtype=np.int64)
        a = "A" not in security or type_a(states, loop, wts).secure
        return a, "B" not in security or type_b(states, wts).secure


# -- random abstract scenarios -------------------------------------------------------------------
_TASKS = ("G F a_1 & G F b_2", "G F b", "G F (a & b)", "G F a_2 & F G !b_1", "G F b_1")


def random_scenario(rng: random.Random, path, agents=None, regions=None, density=None):
    agents = agents or rng.choice([2, 2, 3])
    density = density or rng.choice([0.3, 0.4, 0.5])  # sparse: copies that cannot wait
    p = regions or rng.randint(3, 5)
    n_obs = rng.randint(1, 2)
    names = [f"R{k}" for k in range(p)]
    labs = [[x for x in ("a", "b") if rng.random() < 0.4] for _ in range(p)]
    labs[rng.randrange(p)].append("a")
    labs[rng.randrange(p)].append("b")
    lines = ['format = "secmarl.scenario/1"', 'kind = "abstract"']
    for k, n in enumerate(names):
        lab = ", ".join(f'"{x}"' for x in sorted(set(labs[k])))
        lines.append(f'[[regions]]\nname = "{n}"\nobservation = "y{rng.randrange(n_obs)}"')
        lines.append(f"labels = [{lab}]")
    for i in range(agents):
        init = rng.sample(names, rng.randint(1, 2))
        lines.append(f'[[agents]]\nname = "g{i + 1}"\ninitial = {_toml(init)}')
        secret = [n for n in names if rng.random() < 0.3]
        if secret:
            lines.append(f"secret = {_toml(secret)}")
        for n in names:
            to = [t for t in names if rng.random() < density] or [rng.choice(names)]
            lines.append(f'[[agents.transitions]]\nfrom = "{n}"\nto = {_toml(to)}')
            lines.append(f"weight = {float(rng.randint(1, 4))}")
    security = rng.choice(["A", "A", "AB", "B"])
    task = rng.choice(_TASKS)
    beta = rng.choice([0.25, 0.5])
    lines.append(f'[task]\nltl = "{task}"\nsecurity = "{security}"\nbeta = {beta}')
    path.write_text("\n".join(lines) + "\n")
    return path


def _toml(names) -> str:
    return "[" + ", ".join(f'"{n}"' for n in names) + "]"


def _instance(seed, tmp_path, **kw):
    rng = random.Random(7100 + seed)
    sc = load_scenario(random_scenario(rng, tmp_path / f"s{seed}.toml", **kw))
    return sc, build_wts(sc), sc.task.security


def _plan(sc, crossing, security=None):
    try:
        return plan(sc, crossing=crossing, security=security, diagnose=False)
    except NoPlanError:
        return None


def _seq(p):
    return [tuple(q) for q in list(p.prefix) + list(p.suffix)], len(p.prefix)


# -- the counterexample of the issue ---------------------------------------------------------------
def test_issue_counterexample_every_order_of_the_plan_is_secure(tmp_path):
    path = tmp_path / "cx.toml"
    path.write_text(COUNTEREXAMPLE)
    sc = load_scenario(path)
    wts = build_wts(sc)
    sync = plan(sc)
    seq, loop = _seq(sync)
    assert seq == [(0, 3), (1, 2)] and loop == 0  # (A,S) (B,N): d1 and d2 cross together
    # d1 crosses one sample before d2: d2 stays in S, its copy would have to stay in N
    assert verified(sc, wts, [(0, 3), (1, 3), (1, 2)], 0, "A") == (False, True)
    assert not secure_every_order_a(wts, seq, loop)
    assert verified(sc, wts, seq, loop, "A", "any-order") == (False, True)
    p = plan(sc, crossing="any-order")
    seq, loop = _seq(p)
    assert secure_every_order_a(wts, seq, loop)
    assert math.isclose(p.cost, 11.0)  # d1 waits (weight 10) while d2 crosses: 0.5 * 22
    memo: dict = {}
    for laps in (1, 2):
        for fine, floop in fine_runs(seq, loop, laps):
            assert fine_secure(wts, fine, floop, "A", memo)
            assert verified(sc, wts, fine, floop, "A") == (True, True)
    assert verified(sc, wts, seq, loop, "A", "any-order") == (True, True)


# -- random plans: every fine run secure, the verifier agrees -------------------------------------
@pytest.mark.parametrize("seed", range(CASES or 30))
def test_every_fine_run_of_a_robust_plan_is_secure(seed, tmp_path):
    sc, wts, security = _instance(seed, tmp_path)
    p = _plan(sc, "any-order")
    if p is None:
        return
    seq, loop = _seq(p)
    assert "A" not in security or secure_every_order_a(wts, seq, loop)
    assert "B" not in security or secure_every_order_b(wts, seq, loop)
    assert verified(sc, wts, seq, loop, security, "any-order") == (True, True)
    memo: dict = {}
    rng = random.Random(seed)
    for laps in (1, 2):
        for k, (fine, floop) in enumerate(fine_runs(seq, loop, laps, rng)):
            assert fine_secure(wts, fine, floop, security, memo), (fine, floop)
            if k < 60:  # the verifier (slower) on the first ones
                assert verified(sc, wts, fine, floop, security) == (True, True)


def test_verifier_any_order_is_the_conjunction_over_fine_logs(tmp_path):
    """On random lassos: the verifier's any-order Type-A/B equals the oracle over all fine runs;
    an insecure verdict's witness order gives a fine log the synchronous verifier rejects, a
    secure one has every fine log (one lap's orders) verified secure."""
    exposed = secure = 0
    for seed in range(CASES or 24):
        sc, wts, _ = _instance(1000 + seed, tmp_path, agents=2 if seed % 3 else 3, density=0.3)
        memo: dict = {}  # per instance
        rng = random.Random(seed)
        cands = list(lassos(wts, 4))
        rng.shuffle(cands)
        picked = []  # mostly synchronously secure lassos where several agents cross at once
        for seq, loop in cands[:3000]:
            seq = [tuple(q) for q in seq]
            loop = loop if rng.random() < 0.8 else None
            crowd = any(len(movers(a, b)) >= 2 for a, b in steps(seq, loop))
            sync = type_a(np.array(seq), loop, wts).secure
            if (crowd and sync and len(picked) < 20) or (not sync and rng.random() < 0.02):
                picked.append((seq, loop, sync))
        for seq, loop, sync in picked:
            ok_a, ok_b = verified(sc, wts, seq, loop, "AB", "any-order")
            assert ok_a == secure_every_order_a(wts, seq, loop)
            assert ok_b == secure_every_order_b(wts, seq, loop)
            if not ok_a:
                exposed += sync
                _check_witness(sc, wts, seq, loop, memo)
                continue
            secure += 1
            for k, (fine, floop) in enumerate(fine_runs(seq, loop, 1, rng)):
                assert fine_secure(wts, fine, floop, "A", memo)
                if k < 20:
                    assert verified(sc, wts, fine, floop, "A")[0]
    # guard: lassos secure synchronously yet exposed in some order, and secure ones, occur
    assert exposed >= 10 and secure >= 30, (exposed, secure)


def _check_witness(sc, wts, seq, loop, memo):
    states = np.array(seq, dtype=np.int64)
    out = type_a_any_order(states, loop, wts)
    assert not out.secure and len(out.orders) == out.step
    # the witness is a fine run's prefix: every step's blocks partition its movers
    unrolled = unroll(seq, loop, out.step + 1)
    choice = []
    for j, order in enumerate(out.orders):
        a, b = unrolled[j], unrolled[j + 1] if j + 1 < len(unrolled) else unrolled[loop]
        assert order in set(orders(movers(a, b))) or (order == ((),) and a == b)
        choice.append(() if order == ((),) else order)
    prefix, _ = fine_lasso(unrolled[: out.step + 1], None, choice)
    assert [tuple(q) for q in out.fine.tolist()] == prefix
    assert not copy_exists_finite(wts[out.agent], [q[out.agent] for q in prefix])
    if loop is None:
        rest = [() if a == b else (movers(a, b),) for a, b in steps(seq, None)[out.step :]]
        fine, floop = fine_lasso(seq, None, choice + rest)
    else:  # enough laps for the witness, the rest synchronous, repeated
        laps = out.step // max(1, len(seq) - loop) + 1
        full = unroll(seq, loop, laps)
        rest = [() if a == b else (movers(a, b),) for a, b in steps(full, loop)[out.step :]]
        fine, floop = fine_lasso(full, loop, choice + rest)
    assert not fine_secure(wts, fine, floop, "A", memo)
    assert not verified(sc, wts, fine, floop, "A")[0]


# -- optimality on tiny instances -----------------------------------------------------------------
def brute_every_order(wts, aut, security, beta, max_len):
    """The cheapest lasso of Algorithm 1's form (a copy lasso of the same shape, the automaton
    accepting at the loop start) that is secure for every order, up to ``max_len`` states."""
    best = None
    for seq, loop in lassos(wts, max_len):
        seq = [tuple(q) for q in seq]
        if "B" in security and not secure_every_order_b(wts, seq, loop):
            continue
        if "A" in security and not (
            all(_same_shape_copy(w, [q[i] for q in seq], loop) for i, w in enumerate(wts))
            and secure_every_order_a(wts, seq, loop)
        ):
            continue
        if not _same_shape_run(aut, [letter(wts, q) & aut.aps for q in seq], loop):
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


@pytest.mark.parametrize("seed", range(CASES or 20))
def test_robust_plan_is_the_cheapest_short_lasso_secure_for_every_order(seed, tmp_path):
    sc, wts, security = _instance(2000 + seed, tmp_path, agents=2, regions=3)
    aut = translate(sc.task.ltl)
    p = _plan(sc, "any-order")
    brute = brute_every_order(wts, aut, security, sc.task.beta, 4)
    if p is None:
        assert brute is None
        return
    assert brute is None or p.cost <= brute + 1e-9
    seq, _ = _seq(p)
    if len(seq) <= 4:
        assert brute is not None and math.isclose(p.cost, brute, abs_tol=1e-9)
    sync = _plan(sc, "synchronous")
    assert sync is not None and p.cost >= sync.cost - 1e-9


def test_robust_plan_is_optimal_where_the_synchronous_plan_is_exposed(tmp_path):
    """Optimality where it matters: instances whose synchronous plan some order exposes."""
    checked = 0
    for seed in range(400):
        security = ("A", "AB")[seed % 2]
        sc, wts, _ = _instance(3000 + seed, tmp_path, agents=2, regions=3 + seed % 2, density=0.3)
        sync = _plan(sc, "synchronous", security)
        if sync is None or secure_every_order_a(wts, *_seq(sync)):
            continue
        p = _plan(sc, "any-order", security)
        brute = brute_every_order(wts, translate(sc.task.ltl), security, sc.task.beta, 4)
        if p is None:
            assert brute is None
        else:
            assert brute is None or p.cost <= brute + 1e-9
            if len(_seq(p)[0]) <= 4:
                assert brute is not None and math.isclose(p.cost, brute, abs_tol=1e-9)
            assert p.cost >= sync.cost - 1e-9  # a tie is possible: another optimum may be robust
        checked += 1
        if checked == (CASES or 8):
            break
    assert checked >= min(8, CASES or 8), checked


def test_waiting_copies_bite_on_random_instances(tmp_path):
    """Guard: Type-A alone (no Type-B) now makes some synchronous plans dearer or impossible."""
    bites = dearer = 0
    for seed in range(40):
        rng = random.Random(9100 + seed)
        path = tmp_path / f"b{seed}.toml"
        sc = load_scenario(random_scenario(rng, path, agents=2 + seed % 2, density=0.3))
        sync = _plan(sc, "synchronous", "A")
        if sync is None:
            continue
        seq, loop = _seq(sync)
        if not secure_every_order_a(build_wts(sc), seq, loop):
            bites += 1
            p = _plan(sc, "any-order", "A")
            assert p is None or p.cost >= sync.cost - 1e-9
            dearer += p is None or p.cost > sync.cost + 1e-9
    assert bites >= 5 and dearer >= 3, (bites, dearer)


# -- budgets ----------------------------------------------------------------------------------
def _many(path, agents):
    lines = [
        'format = "secmarl.scenario/1"',
        'kind = "abstract"',
        '[[regions]]\nname = "A"\nlabels = ["a"]\nobservation = "y"\nsecret = true',
        '[[regions]]\nname = "B"\nlabels = ["b"]\nobservation = "y"',
        '[[transitions]]\nfrom = "A"\nto = ["A", "B"]',
        '[[transitions]]\nfrom = "B"\nto = ["A", "B"]',
    ]
    lines += [f'[[agents]]\nname = "g{i}"\ninitial = ["B"]' for i in range(agents)]
    lines.append('[task]\nltl = "G F a"\nsecurity = "AB"')
    path.write_text("\n".join(lines) + "\n")
    return load_scenario(path)


@pytest.mark.parametrize(
    ("budget", "field"), [(Budget(timeout=0.5), "--timeout"), (Budget(max_states=500), "")]
)
def test_any_order_search_respects_the_budget(tmp_path, budget, field):
    import time

    sc = _many(tmp_path / "many.toml", 18)  # 2^18 candidate steps per node
    t = time.perf_counter()
    with pytest.raises(BudgetExceededError) as err, budget_scope(budget):
        plan(sc, crossing="any-order", diagnose=False)
    assert time.perf_counter() - t < 5
    assert (field or "--max-states") in str(err.value)


def test_type_b_step_check_is_the_subset_enumeration():
    """The planner's O(M^2) Type-B test of a step against the enumeration of every sample."""
    from test_plan_oracle import random_wts

    from secmarl.security.crossing import type_b_step_ok

    rng = random.Random(5)
    for _ in range(300):
        wts = random_wts(rng, rng.choice([2, 3, 4]), rng.randint(2, 4))
        p = wts[0].n_states
        q = tuple(rng.randrange(p) for _ in wts)
        q2 = tuple(rng.randrange(p) for _ in wts)
        symbols: dict[str, int] = {}
        obs = [[symbols.setdefault(o, len(symbols)) for o in w.observations] for w in wts]
        expect = all(type_b_ok(wts, samples(q, q2, o)) for o in orders(movers(q, q2)))
        expect = expect and type_b_ok(wts, [q])
        assert type_b_step_ok(obs, [w.secret for w in wts], q, q2) == expect
