"""Independent oracles for the planner tests (no code shared with secmarl's search).

Everything here is written from the paper's definitions directly:

* :func:`type_b_ok` -- Definition 6, step by step.
* :func:`copy_exists` -- Definition 5 on a lasso: per agent (the conditions of Def. 5 are a
  conjunction over agents and ``T_g`` paths are tuples of local paths), the copy is an infinite
  path of the agent's WTS from an initial state with equal observations and never secret where
  the real agent is; on the finite graph (position, copy state) an infinite path exists iff an
  initial node survives the pruning of nodes without successors.
* :func:`brute_force_optimum` -- enumerate every real lasso of ``T_g`` up to a total length and,
  for each, decide whether it is a lasso of the secure product with the same shape in
  Algorithm 1's form (a copy lasso and an automaton run that both close on the lasso's loop, the
  run being in an accepting state where the loop starts); return the cheapest under ``J``.
* :func:`random_wts` / :func:`random_formula` -- random small instances.

The tests of this file check the oracles themselves on the paper's Example 1.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Sequence

from secmarl.abstraction.wts import WTS, Transition
from secmarl.ltl.labels import global_letter

Q = tuple[int, ...]


# -- instances -------------------------------------------------------------------------------
def random_wts(rng: random.Random, agents: int, regions: int, density: float = 0.35) -> list[WTS]:
    """Random agents over shared regions: random observations, secrets, labels, weights."""
    n_obs = rng.randint(1, 3)
    obs = tuple(f"y{rng.randrange(n_obs)}" for _ in range(regions))
    labels = tuple(frozenset(a for a in ("a", "b") if rng.random() < 0.35) for _ in range(regions))
    out = []
    for i in range(agents):
        trs = []
        for s in range(regions):
            targets = [t for t in range(regions) if rng.random() < density]
            if not targets:
                targets = [rng.randrange(regions)]
            trs += [Transition(s, t, float(rng.randint(1, 5))) for t in targets]
        secret = tuple(rng.random() < 0.3 for _ in range(regions))
        initial = tuple(sorted(rng.sample(range(regions), rng.randint(1, 2))))
        out.append(
            WTS(
                agent=f"r{i + 1}",
                states=tuple(f"q{j}" for j in range(regions)),
                initial=initial,
                transitions=tuple(trs),
                labels=labels,
                observations=obs,
                secret=secret,
            )
        )
    return out


def random_formula(rng: random.Random, agents: int, depth: int = 2) -> str:
    """A random small LTL formula over ``a``, ``b`` and agent-suffixed variants."""
    atoms = ["a", "b"] + [f"{x}_{k}" for x in ("a", "b") for k in range(1, agents + 1)]
    if depth == 0:
        return rng.choice(atoms)
    op = rng.choice(["F", "G", "GF", "!", "&", "|", "U", "X", "atom"])
    sub = lambda: random_formula(rng, agents, depth - 1)  # noqa: E731
    if op == "atom":
        return rng.choice(atoms)
    if op in ("F", "G", "!", "X"):
        return f"{op} ({sub()})"
    if op == "GF":
        return f"G F ({sub()})"
    return f"({sub()}) {op} ({sub()})"


# -- definitions ------------------------------------------------------------------------------
def letter(wts: Sequence[WTS], q: Q) -> frozenset[str]:
    return global_letter([w.labels[qi] for w, qi in zip(wts, q, strict=True)])


def weight(wts: Sequence[WTS], a: Q, b: Q) -> float:
    return sum(w.weight(x, y) for w, x, y in zip(wts, a, b, strict=True))


def is_path(wts: Sequence[WTS], seq: Sequence[Q], loop: int) -> bool:
    """``seq`` with the closing step ``seq[-1] -> seq[loop]`` is an initial path of ``T_g``."""
    if any(seq[0][i] not in w.initial for i, w in enumerate(wts)):
        return False
    closed = list(seq) + [seq[loop]]
    return all(
        w.has_transition(a[i], b[i])
        for a, b in zip(closed, closed[1:], strict=False)
        for i, w in enumerate(wts)
    )


def type_b_ok(wts: Sequence[WTS], seq: Sequence[Q]) -> bool:
    """Definition 6 at every step of ``seq``."""
    for q in seq:
        for i, w in enumerate(wts):
            if w.secret[q[i]] and not any(
                wts[k].observations[q[k]] == w.observations[q[i]] for k in range(len(wts)) if k != i
            ):
                return False
    return True


def _copy_graph(w: WTS, real: Sequence[int], loop: int):
    n = len(real)
    nxt = [j + 1 if j + 1 < n else loop for j in range(n)]
    nodes = {
        (j, c)
        for j in range(n)
        for c in range(w.n_states)
        if w.observations[c] == w.observations[real[j]] and not (w.secret[c] and w.secret[real[j]])
    }
    succ = {
        v: [(nxt[v[0]], c2) for c2 in range(w.n_states) if w.has_transition(v[1], c2)]
        for v in nodes
    }
    succ = {v: [u for u in s if u in nodes] for v, s in succ.items()}
    return nodes, succ


def copy_exists(wts: Sequence[WTS], seq: Sequence[Q], loop: int) -> bool:
    """Definition 5 for the lasso ``seq[:loop] seq[loop:]^omega`` (copy of any period)."""
    for i, w in enumerate(wts):
        nodes, succ = _copy_graph(w, [q[i] for q in seq], loop)
        alive = set(nodes)
        changed = True
        while changed:
            changed = False
            for v in list(alive):
                if not any(u in alive for u in succ[v]):
                    alive.discard(v)
                    changed = True
        if not any((0, c) in alive for c in w.initial):
            return False
    return True


def check_copy_run(wts, seq, copy_seq, loop) -> bool:
    """A given copy lasso (same shape) satisfies Definition 5 against the real lasso."""
    if len(copy_seq) != len(seq) or not is_path(wts, copy_seq, loop):
        return False
    for q, c in zip(seq, copy_seq, strict=True):
        for i, w in enumerate(wts):
            if w.observations[q[i]] != w.observations[c[i]]:
                return False
            if w.secret[q[i]] and w.secret[c[i]]:
                return False
    return True


def _same_shape_copy(w: WTS, real: Sequence[int], loop: int) -> bool:
    """A copy lasso of exactly this shape: reach (loop, c) and return to it in one lap."""
    nodes, succ = _copy_graph(w, real, loop)
    frontier = {(0, c) for c in w.initial if (0, c) in nodes}
    at = {0: frontier}
    for j in range(1, len(real)):
        at[j] = {u for v in at[j - 1] for u in succ[v] if u[0] == j}
    for c_star in {c for (_, c) in at[loop]}:
        cur = {(loop, c_star)}
        for _ in range(len(real) - loop):
            cur = {u for v in cur for u in succ[v]}
        if (loop, c_star) in cur:
            return True
    return False


def _same_shape_run(aut, letters: Sequence[frozenset[str]], loop: int) -> bool:
    """An automaton run reading ``letters`` whose state at the loop start is accepting and
    repeats after one lap (Algorithm 1's lassos: the suffix starts at an accepting state)."""
    n = len(letters)
    cur = {s for s0 in aut.initial for s in aut.successors(s0, letters[0])}
    for j in range(1, loop + 1):
        cur = {s2 for s in cur for s2 in aut.successors(s, letters[j])} if j < n else cur
    # cur: states after reading letters[0..loop]; the lap reads letters[loop+1..n-1], letters[loop]
    lap = list(letters[loop + 1 :]) + [letters[loop]]
    for s_star in cur & set(aut.accepting):
        reach = {s_star}
        for lt in lap:
            reach = {s2 for s in reach for s2 in aut.successors(s, lt)}
        if s_star in reach:
            return True
    return False


def lassos(wts: Sequence[WTS], max_len: int):
    """Every initial lasso ``(seq, loop)`` of ``T_g`` with ``len(seq) <= max_len``."""
    init = list(itertools.product(*(w.initial for w in wts)))

    def succ(q):
        return itertools.product(
            *(tuple(t for t, _ in w.successors(qi)) for w, qi in zip(wts, q, strict=False))
        )

    stack = [[q] for q in init]
    while stack:
        seq = stack.pop()
        last = seq[-1]
        nexts = list(succ(last))
        for loop in range(len(seq)):
            if seq[loop] in nexts:
                yield seq, loop
        if len(seq) < max_len:
            stack.extend(seq + [q] for q in nexts)


def brute_force_optimum(wts, aut, security: str, beta: float, max_len: int):
    """``(cost, seq, loop)`` of the cheapest secure product lasso of length <= ``max_len``.

    Also returns whether any secure satisfying lasso (direct semantics would be checked by the
    caller) exists: ``(best, found_any)`` with ``best = None`` if none.
    """
    best = None
    for seq, loop in lassos(wts, max_len):
        if security in ("B", "AB") and not type_b_ok(wts, seq):
            continue
        if security in ("A", "AB") and not all(
            _same_shape_copy(w, [q[i] for q in seq], loop) for i, w in enumerate(wts)
        ):
            continue
        letters = [letter(wts, q) & aut.aps for q in seq]
        if not _same_shape_run(aut, letters, loop):
            continue
        closed = seq + [seq[loop]]
        pc = sum(
            weight(wts, a, b)
            for a, b in zip(closed[: loop + 1], closed[1 : loop + 1], strict=False)
        )
        sc = sum(weight(wts, a, b) for a, b in zip(closed[loop:], closed[loop + 1 :], strict=False))
        j = beta * pc + (1 - beta) * sc
        if best is None or j < best[0] - 1e-12:
            best = (j, seq, loop)
    return best


# -- the oracles on the paper's Example 1 ---------------------------------------------------------
def _example1():
    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario

    sc = load_scenario("example1")
    return sc, build_wts(sc)


def test_example1_paths_of_the_paper():
    sc, wts = _example1()
    idx = sc.region_index
    good = [(idx("D"), idx("E")), (idx("E"), idx("B"))]
    bad = [(idx("A"), idx("B")), (idx("F"), idx("A"))]
    assert type_b_ok(wts, good)
    assert not type_b_ok(wts, bad[:1])  # Type-B fails at the first step
    copy = [(idx("C"), idx("E")), (idx("B"), idx("E"))]
    for q, c in zip(good, copy, strict=True):
        for i, w in enumerate(wts):
            assert w.observations[q[i]] == w.observations[c[i]]
            assert not (w.secret[q[i]] and w.secret[c[i]])


def test_copy_exists_detects_a_lonely_secret():
    w = WTS(
        agent="a",
        states=("s", "n"),
        initial=(0,),
        transitions=(Transition(0, 0, 1.0), Transition(1, 1, 1.0), Transition(0, 1, 1.0)),
        labels=(frozenset(), frozenset()),
        observations=("y", "y"),
        secret=(True, False),
    )
    # real stays in the secret state: the copy must be in n at step 0, but n is not initial
    assert not copy_exists([w], [(0,)], 0)
    w2 = WTS(
        agent="a",
        states=w.states,
        initial=(0, 1),
        transitions=w.transitions,
        labels=w.labels,
        observations=w.observations,
        secret=w.secret,
    )
    assert copy_exists([w2], [(0,)], 0)
