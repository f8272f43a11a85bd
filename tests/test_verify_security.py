"""Type-A / Type-B of the verifier against the definitions, by brute force (paper Defs. 5-6, 8-10).

Oracles here never call the verifier's kernels: Type-A is decided by enumerating every path of
the (g)WTS of the needed length and testing Definition 5 literally; Type-B by Definition 6 step
by step; the Secure Twin-gWTS (Definitions 8-10) is built directly from its definition.
"""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.verify import type_a, type_a_agent, type_b

# ----------------------------------------------------------------------------------------------
# helpers: random small WTSs and brute-force oracles


def random_wts(rng: random.Random, n: int, name: str = "a", n_obs: int = 2) -> WTS:
    trans = [Transition(s, t, 1.0) for s in range(n) for t in range(n) if rng.random() < 0.45]
    initial = tuple(sorted(rng.sample(range(n), rng.randint(1, n))))
    return WTS(
        agent=name,
        states=tuple(f"q{k}" for k in range(n)),
        initial=initial,
        transitions=tuple(trans),
        labels=tuple(frozenset() for _ in range(n)),
        observations=tuple(f"y{rng.randrange(n_obs)}" for _ in range(n)),
        secret=tuple(rng.random() < 0.4 for _ in range(n)),
    )


def succ(w: WTS, q: int) -> list[int]:
    return [tr.target for tr in w.transitions if tr.source == q]


def all_paths(w: WTS, length: int) -> list[tuple[int, ...]]:
    """Every path of ``w`` with ``length`` states, from its initial states (plain DFS)."""
    out = []

    def dfs(p):
        if len(p) == length:
            out.append(tuple(p))
            return
        for t in succ(w, p[-1]):
            dfs(p + [t])

    for q in w.initial:
        dfs([q])
    return out


def random_walk(rng, wts, length):
    """A random global path (every agent starts initial and follows its transitions)."""
    start = [rng.choice(w.initial) for w in wts]
    path = [tuple(start)]
    for _ in range(length - 1):
        nxt = []
        for i, w in enumerate(wts):
            s = succ(w, path[-1][i])
            if not s:
                return path
            nxt.append(rng.choice(s))
        path.append(tuple(nxt))
    return path


def def5_copy_ok(wts, real, copy) -> bool:
    """Definition 5 for aligned real/copy sequences (global states), both same length."""
    for j, (r, c) in enumerate(zip(real, copy, strict=True)):
        for i, w in enumerate(wts):
            if w.observations[r[i]] != w.observations[c[i]]:
                return False
            if w.secret[r[i]] and w.secret[c[i]]:
                return False
            if j == 0 and c[i] not in w.initial:
                return False
            if j > 0 and not w.has_transition(copy[j - 1][i], c[i]):
                return False
    return True


def brute_type_a_finite(wts, real) -> bool:
    """Exists a global copy path of the same length (enumerating all gWTS paths)."""
    per_agent = [all_paths(w, len(real)) for w in wts]
    for combo in itertools.product(*per_agent):
        copy = list(zip(*combo, strict=True))
        if def5_copy_ok(wts, real, copy):
            return True
    return False


def unroll(real, loop, n):
    L = len(real) - loop
    return [real[j] if j < len(real) else real[loop + (j - loop) % L] for j in range(n)]


def brute_first_fail_agent(w: WTS, real_i: list[int], loop, horizon: int) -> int | None:
    """First unrolled step s such that no copy prefix of length s + 1 exists (one agent)."""
    seq = unroll(real_i, loop, horizon) if loop is not None else real_i
    for s in range(len(seq)):
        ok = any(
            all(
                w.observations[c] == w.observations[r] and not (w.secret[c] and w.secret[r])
                for c, r in zip(p, seq[: s + 1], strict=True)
            )
            for p in all_paths(w, s + 1)
        )
        if not ok:
            return s
    return None


def def6_first_fail(wts, real):
    for j, g in enumerate(real):
        for i, w in enumerate(wts):
            if w.secret[g[i]] and not any(
                wts[k].observations[g[k]] == w.observations[g[i]] for k in range(len(wts)) if k != i
            ):
                return j, i
    return None


def check_witness(wts, real, loop, copy, copy_loop):
    """The verifier's copy is a valid copy path (finite or lasso form)."""
    copy = [tuple(int(v) for v in row) for row in copy]
    if loop is None:
        assert len(copy) == len(real)
        assert def5_copy_ok(wts, real, copy)
        return
    L = len(real) - loop
    per = len(copy) - copy_loop
    assert per > 0 and per % L == 0 and copy_loop >= loop
    assert (copy_loop - loop) % L == 0
    n = len(copy) + per + 3
    real_u = unroll(real, loop, n)
    copy_u = unroll(copy, copy_loop, n)
    assert def5_copy_ok(wts, real_u, copy_u)


# ----------------------------------------------------------------------------------------------
# Example 1 of the paper (hand-made WTS: rows y1 {A, F}, y2 {B, E}, y3 {C, D}; A, F, B secret)


def example1():
    names = ("A", "F", "B", "E", "C", "D")
    moves = {"A": "FB", "F": "AE", "B": "AEC", "E": "FBD", "C": "BD", "D": "EC"}
    ix = {n: k for k, n in enumerate(names)}
    trans = [Transition(ix[s], ix[t], 1.0) for s, ts in moves.items() for t in ts]
    trans += [Transition(k, k, 0.5) for k in range(6)]
    obs = ("y1", "y1", "y2", "y2", "y3", "y3")
    sec = (True, True, True, False, False, False)
    wts = tuple(
        WTS(a, names, tuple(range(6)), tuple(trans), (frozenset(),) * 6, obs, sec)
        for a in ("agent1", "agent2")
    )
    return wts, ix


def test_example1_secure_path_has_copy():
    wts, ix = example1()
    real = np.array([[ix["D"], ix["E"]], [ix["E"], ix["B"]]])
    a = type_a(real, None, wts)
    assert a.secure
    check_witness(wts, [tuple(r) for r in real.tolist()], None, a.copy, None)
    assert type_b(real, wts).secure
    # the paper's copy (C,E)(B,E) is one valid copy: our oracle accepts it too
    paper_copy = [(ix["C"], ix["E"]), (ix["B"], ix["E"])]
    assert def5_copy_ok(wts, [tuple(r) for r in real.tolist()], paper_copy)


def test_example1_insecure_path():
    wts, ix = example1()
    real = np.array([[ix["A"], ix["B"]], [ix["F"], ix["A"]]])
    a = type_a(real, None, wts)
    assert not a.secure and (a.agent, a.step) == (0, 0)  # agent 1 has no non-secret y1 state
    b = type_b(real, wts)
    assert not b.secure and b.step == 0  # the first step, as the paper says


def test_example1_scenario_cli(tmp_path, capsys):
    """The packaged example1 scenario end to end through ``secmarl verify --json``."""
    import json

    from secmarl.cli import main
    from secmarl.verify import write_discrete_rollout

    good, bad = tmp_path / "good.jsonl", tmp_path / "bad.jsonl"
    agents = ["agent1", "agent2"]
    write_discrete_rollout(
        good, scenario="example1", agents=agents, states=[["D", "E"], ["E", "B"]], loop=None
    )
    write_discrete_rollout(
        bad, scenario="example1", agents=agents, states=[["A", "B"], ["F", "A"]], loop=None
    )
    code = main(
        ["verify", str(good), str(bad), "--security", "AB", "--json", "--semantics", "finite"]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    g, b = out
    assert g["type_a"]["verdict"] == "secure" and g["type_b"]["verdict"] == "secure"
    wts, ix = example1()
    copy = [tuple(ix[s] for s in row) for row in g["type_a"]["copy"]]
    assert def5_copy_ok(wts, [(ix["D"], ix["E"]), (ix["E"], ix["B"])], copy)
    assert b["type_a"]["verdict"] == "insecure"
    assert b["type_b"]["verdict"] == "insecure" and b["type_b"]["step"] == 0


# ----------------------------------------------------------------------------------------------
# brute force on random small systems


@pytest.mark.parametrize("seed", range(60))
def test_type_a_finite_equals_brute_force(seed):
    rng = random.Random(seed)
    M = rng.choice([1, 2])
    wts = tuple(random_wts(rng, rng.randint(2, 4), f"a{i}") for i in range(M))
    real = random_walk(rng, wts, rng.randint(1, 4))
    out = type_a(np.array(real), None, wts)
    assert out.secure == brute_type_a_finite(wts, real)
    if out.secure:
        check_witness(wts, real, None, out.copy, None)
    else:
        fails = [
            brute_first_fail_agent(w, [g[i] for g in real], None, len(real))
            for i, w in enumerate(wts)
        ]
        expected = min((s, i) for i, s in enumerate(fails) if s is not None)
        assert (out.step, out.agent) == expected


@pytest.mark.parametrize("seed", range(80))
def test_type_a_lasso_equals_brute_force(seed):
    """Lasso real paths: an infinite copy exists iff a copy of unrolled length
    K + L * |Q| + 1 exists (a longer path repeats a (position, copy) node of the loop part,
    which closes a cycle), decided by enumerating every WTS path of that length."""
    rng = random.Random(1000 + seed)
    lasso = None
    while lasso is None:  # a random WTS with a real lasso: random walk until a state repeats
        n = rng.randint(2, 3)
        w = random_wts(rng, n)
        seq = [g[0] for g in random_walk(rng, (w,), 8)]
        firsts: dict[int, int] = {}
        for j, q in enumerate(seq):
            if q in firsts:
                lasso = (seq[:j], firsts[q])
                break
            firsts[q] = j
    real, K = lasso
    L = len(real) - K
    horizon = K + L * n + 1
    unrolled = unroll(real, K, horizon)
    brute = any(
        all(
            w.observations[c] == w.observations[r] and not (w.secret[c] and w.secret[r])
            for c, r in zip(p, unrolled, strict=True)
        )
        for p in all_paths(w, horizon)
    )
    out = type_a_agent(w, real, K)
    assert out.secure == brute
    if out.secure:
        check_witness((w,), [(q,) for q in real], K, [(c,) for c in out.copy], out.copy_loop)
    else:
        assert out.fail_step == brute_first_fail_agent(w, real, K, horizon)


def test_type_a_lasso_global_copy_combines_periods():
    """Two agents whose copies need different lap multiples: the global copy is still valid."""
    rng = random.Random(7)
    checked = 0
    for _ in range(400):
        wts = tuple(random_wts(rng, 3, f"a{i}") for i in range(2))
        walk = random_walk(rng, wts, 6)
        if len(walk) < 6 or walk[-1] not in walk[:-1]:
            continue
        K = walk.index(walk[-1])
        real = walk[:-1]
        if len(real) <= K:
            continue
        out = type_a(np.array(real), K, wts)
        if out.secure:
            check_witness(wts, real, K, out.copy, out.copy_loop)
            checked += 1
    assert checked > 5


@pytest.mark.parametrize("seed", range(40))
def test_type_b_equals_definition6(seed):
    rng = random.Random(5000 + seed)
    M = rng.randint(2, 4)
    wts = tuple(random_wts(rng, 4, f"a{i}", n_obs=3) for i in range(M))
    real = random_walk(rng, wts, 6)
    out = type_b(np.array(real), wts)
    expected = def6_first_fail(wts, real)
    assert out.secure == (expected is None)
    if expected is not None:
        assert (out.step, out.agent) == expected


# ----------------------------------------------------------------------------------------------
# Propositions 1 and 2 with a Secure Twin-gWTS built from Definitions 8-10


def secure_twin(wts, type_b_states: bool):
    """States, initial states and successor map of the Secure Twin-gWTS (optionally over the
    Type-B gWTS of Definition 10)."""
    M = len(wts)
    Qg = list(itertools.product(*(range(w.n_states) for w in wts)))

    def H(q):
        return tuple(wts[i].observations[q[i]] for i in range(M))

    def in_b(q):
        return all(
            not wts[i].secret[q[i]]
            or any(
                wts[k].observations[q[k]] == wts[i].observations[q[i]] for k in range(M) if k != i
            )
            for i in range(M)
        )

    if type_b_states:
        Qg = [q for q in Qg if in_b(q)]
    X = [
        (q1, q2)
        for q1 in Qg
        for q2 in Qg
        if H(q1) == H(q2)
        and not any(wts[i].secret[q1[i]] and wts[i].secret[q2[i]] for i in range(M))
    ]
    Xset = set(X)
    X0 = [
        x
        for x in X
        if all(x[0][i] in w.initial and x[1][i] in w.initial for i, w in enumerate(wts))
    ]

    def gstep(q, q2):
        return all(w.has_transition(q[i], q2[i]) for i, w in enumerate(wts))

    succ_map = {x: [y for y in X if gstep(x[0], y[0]) and gstep(x[1], y[1])] for x in X}
    return Xset, X0, succ_map


@pytest.mark.parametrize("seed", range(30))
def test_prop1_twin_walks_are_secure(seed):
    rng = random.Random(9000 + seed)
    X0 = []
    while not X0:
        wts = tuple(random_wts(rng, 3, f"a{i}") for i in range(2))
        _, X0, succ_map = secure_twin(wts, type_b_states=True)
    for _ in range(10):
        x = rng.choice(X0)
        walk = [x]
        while len(walk) < 7 and succ_map[walk[-1]]:
            nxt = rng.choice(succ_map[walk[-1]])
            if nxt in walk:  # a lasso of the twin: its projection is a real lasso
                K = walk.index(nxt)
                real = [s[0] for s in walk]
                a = type_a(np.array(real), K, wts)
                assert a.secure
                check_witness(wts, real, K, a.copy, a.copy_loop)
                assert type_b(np.array(real), wts).secure
                break
            walk.append(nxt)
        real = [s[0] for s in walk]
        assert type_a(np.array(real), None, wts).secure
        assert type_b(np.array(real), wts).secure


@pytest.mark.parametrize("seed", range(30))
def test_prop2_secure_paths_are_twin_projections(seed):
    """Every finite path that brute force calls Type-A (and Type-B) secure is the projection of
    a Secure Twin-gWTS path (copy component unrestricted by Type-B), and the verifier agrees."""
    rng = random.Random(12000 + seed)
    wts = tuple(random_wts(rng, 3, f"a{i}") for i in range(2))
    _, X0, succ_map = secure_twin(wts, type_b_states=False)
    for _ in range(8):
        real = random_walk(rng, wts, rng.randint(1, 3))
        secure_a = brute_type_a_finite(wts, real)
        secure_b = def6_first_fail(wts, real) is None
        assert type_a(np.array(real), None, wts).secure == secure_a
        assert type_b(np.array(real), wts).secure == secure_b
        if not secure_a:
            continue
        # search a twin path projecting onto real
        frontier = [x for x in X0 if x[0] == real[0]]
        for g in real[1:]:
            frontier = list({y for x in frontier for y in succ_map[x] if y[0] == g})
        assert frontier, "a Type-A secure path must be a projection of a twin path"


# ----------------------------------------------------------------------------------------------
# witness copies on the logged path's indexing (issue 12)
def test_unfold_copy_is_the_same_infinite_copy():
    from secmarl.verify.security import unfold_copy

    rng = random.Random(12)
    for _ in range(500):
        cl, per = rng.randint(0, 5), rng.randint(1, 4)
        rows = [rng.randint(0, 9) for _ in range(cl + per)]
        loop, lap = rng.randint(0, 5), rng.randint(1, 4)
        out, start = unfold_copy(rows, cl, loop, loop + lap)

        def at(seq, lp, j):
            return seq[j] if j < lp else seq[lp + (j - lp) % (len(seq) - lp)]

        assert all(at(out, start, j) == at(rows, cl, j) for j in range(60))
        assert start >= loop and (start - loop) % lap == 0 and (len(out) - start) % lap == 0
        if per and lap % per == 0 and cl <= loop:
            assert len(out) == loop + lap and start == loop


def test_folded_lasso_verdict_copy_has_the_paths_length(tmp_path):
    """A lasso logged with its cycle written twice gets a copy of the logged length."""
    from secmarl.errors import InputError
    from secmarl.verify import verify, write_discrete_rollout

    names = ["A", "B", "C", "D", "E", "F"]
    checked = 0
    for r1 in names:
        for r2 in names:
            p = tmp_path / f"{r1}{r2}.jsonl"
            states = [[r1, r2], [r1, r2]]
            write_discrete_rollout(
                p, scenario="example1", agents=["agent1", "agent2"], states=states, loop=0
            )
            try:
                v = verify(p, security="A")
            except InputError:
                continue  # not a transition of the abstraction
            if v.type_a.verdict != "secure":
                continue
            assert len(v.type_a.copy) == 2 and v.type_a.copy_loop == 0
            assert v.type_a.copy[0] == v.type_a.copy[1]
            checked += 1
    assert checked >= 1
