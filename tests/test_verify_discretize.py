"""Definition 7 (samples -> global path) against a sequential oracle written from the text.

The partition is a 2 x 2 grid of unit squares; the oracle locates every sample with plain box
tests, applies the shared-facet rule of ``docs/architecture.md`` sample by sample, records a
global state at every switching time and checks the moves itself (grid adjacency, WTS
transitions).  Lattice-valued random trajectories put many samples exactly on facets.
"""

from __future__ import annotations

import random
from types import SimpleNamespace

import numpy as np
import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.errors import RolloutError
from secmarl.geometry import Partition, Polytope
from secmarl.verify import Rollout, apply_semantics, discretize

CELLS = [((0, 1), (0, 1)), ((1, 2), (0, 1)), ((0, 1), (1, 2)), ((1, 2), (1, 2))]
PARTITION = Partition(
    Polytope.from_bounds([[0, 2], [0, 2]]), tuple(Polytope.from_bounds(c) for c in CELLS)
)
SCENARIO = SimpleNamespace(name="grid", workspace=PARTITION.workspace)


def grid_adjacent(a: int, b: int) -> bool:
    (ax, ay), (bx, by) = divmod(a, 2)[::-1], divmod(b, 2)[::-1]
    return abs(ax - bx) + abs(ay - by) == 1


def make_wts(rng: random.Random | None, M: int) -> tuple[WTS, ...]:
    out = []
    for i in range(M):
        trans = [
            Transition(a, b, 1.0)
            for a in range(4)
            for b in range(4)
            if (a == b or grid_adjacent(a, b)) and (rng is None or rng.random() < 0.85)
        ]
        out.append(
            WTS(
                f"a{i}",
                ("c0", "c1", "c2", "c3"),
                (0, 1, 2, 3),
                tuple(trans),
                (frozenset(),) * 4,
                ("y",) * 4,
                (False,) * 4,
            )
        )
    return tuple(out)


def rollout(x: np.ndarray, loop=None) -> Rollout:
    T, M, _ = x.shape
    t = np.arange(T) * 0.1
    return Rollout(None, {}, "continuous", tuple(f"a{i}" for i in range(M)), 0.1, loop, t=t, x=x)


def containing(p) -> list[int]:
    tol = 1e-9
    return [
        k
        for k, ((x0, x1), (y0, y1)) in enumerate(CELLS)
        if x0 - tol <= p[0] <= x1 + tol and y0 - tol <= p[1] <= y1 + tol
    ]


def oracle_regions(xs, prev=-1) -> list[int]:
    out = []
    for p in xs:
        c = containing(p)
        if not c:
            out.append(-1)
        elif prev in c:
            out.append(prev)
        else:
            out.append(min(c))
        prev = out[-1]
    return out


class Bad(Exception):
    pass


def oracle_path(x: np.ndarray, wts, loop=None):
    """(states, loop, stutter) by Definition 7, or raise Bad(kind)."""
    T, M, _ = x.shape
    r = [oracle_regions(x[:, i]) for i in range(M)]
    if any(-1 in ri for ri in r):
        raise Bad("outside")
    seq = [tuple(r[i][k] for i in range(M)) for k in range(T)]
    n_first = T
    if loop is not None:  # the second lap follows the last sample
        lap = [oracle_regions(x[loop:, i], prev=r[i][-1]) for i in range(M)]
        seq += [tuple(lap[i][k] for i in range(M)) for k in range(T - loop)]
    states, first_lap = [seq[0]], 1
    for k in range(1, len(seq)):
        if seq[k] != seq[k - 1]:
            states.append(seq[k])
            if k < n_first:
                first_lap += 1
    if any(states[0][i] not in w.initial for i, w in enumerate(wts)):
        raise Bad("initial")
    if loop is None:
        out_loop, stutter, steps = None, False, list(zip(states, states[1:], strict=False))
    else:
        cyc = states[first_lap:]
        if not cyc:
            states, out_loop, stutter = states[:first_lap], first_lap - 1, True
        elif states[first_lap - len(cyc) : first_lap] == cyc:
            states, out_loop, stutter = states[:first_lap], first_lap - len(cyc), False
        else:
            out_loop, stutter = first_lap, False
        steps = list(zip(states, states[1:], strict=False))
        if not stutter:
            steps.append((states[-1], states[out_loop]))
    for a, b in steps:
        for i, w in enumerate(wts):
            if a[i] != b[i] and not grid_adjacent(a[i], b[i]):
                raise Bad("jump")
            if not w.has_transition(a[i], b[i]):
                raise Bad("infeasible")
    return states, out_loop, stutter


def random_trajectory(rng: random.Random, T: int, M: int, allow_out: bool) -> np.ndarray:
    lo, hi = (-1, 9) if allow_out else (0, 8)
    pos = [[rng.randint(0, 8), rng.randint(0, 8)] for _ in range(M)]
    xs = []
    for _ in range(T):
        for p in pos:
            d = rng.choice([(0, 0), (0, 0), (1, 0), (-1, 0), (0, 1), (0, -1), (2, 2)])
            p[0] = min(hi, max(lo, p[0] + d[0]))
            p[1] = min(hi, max(lo, p[1] + d[1]))
        xs.append([[p[0] / 4, p[1] / 4] for p in pos])
    return np.array(xs, dtype=float)


def compare(x, wts, loop=None):
    try:
        expected = oracle_path(x, wts, loop)
    except Bad as err:
        with pytest.raises(RolloutError):
            discretize(rollout(x, loop), SCENARIO, wts, PARTITION)
        return err.args[0]
    got = discretize(rollout(x, loop), SCENARIO, wts, PARTITION)
    states, out_loop, stutter = expected
    assert [tuple(s) for s in got.states.tolist()] == states
    assert (got.loop, got.stutter) == (out_loop, stutter)
    return "ok"


def slow_trajectory(rng: random.Random, T: int, M: int) -> np.ndarray:
    """Long walks on a 1/32 lattice: many samples per region, many exactly on facets."""
    pos = [[rng.randint(0, 64), rng.randint(0, 64)] for _ in range(M)]
    xs = []
    for _ in range(T):
        for p in pos:
            axis, step = rng.randrange(2), rng.choice([-1, 0, 0, 1])
            p[axis] = min(64, max(0, p[axis] + step))
        xs.append([[p[0] / 32, p[1] / 32] for p in pos])
    return np.array(xs, dtype=float)


@pytest.mark.parametrize("seed", range(6))
def test_long_slow_runs_match_oracle(seed):
    """Thousands of samples, so the windowed fast path of the locator is exercised."""
    rng = random.Random(900 + seed)
    M = rng.randint(1, 3)
    T = rng.randint(2000, 4000)
    x = slow_trajectory(rng, T, M)
    assert compare(x, make_wts(None, M), loop=None if seed % 2 else rng.randrange(T)) == "ok"


@pytest.mark.parametrize("seed", range(60))
def test_finite_matches_oracle(seed):
    rng = random.Random(seed)
    M = rng.randint(1, 3)
    x = random_trajectory(rng, rng.randint(1, 40), M, allow_out=seed % 4 == 0)
    compare(x, make_wts(rng if seed % 3 == 0 else None, M))


@pytest.mark.parametrize("seed", range(60))
def test_lasso_matches_oracle(seed):
    rng = random.Random(500 + seed)
    M = rng.randint(1, 2)
    T = rng.randint(2, 30)
    x = random_trajectory(rng, T, M, allow_out=False)
    compare(x, make_wts(rng if seed % 3 == 0 else None, M), loop=rng.randrange(T))


def test_oracle_outcomes_are_mixed():
    """The random cases above reach every branch (ok and each kind of error)."""
    kinds = set()
    for seed in range(60):
        rng = random.Random(seed)
        M = rng.randint(1, 3)
        x = random_trajectory(rng, rng.randint(1, 40), M, allow_out=seed % 4 == 0)
        kinds.add(compare(x, make_wts(rng if seed % 3 == 0 else None, M)))
    assert {"ok", "outside", "jump", "infeasible"} <= kinds


def test_facet_rule_switches_once_strictly_inside():
    # agent moves right along y = 0.5 with a sample exactly on the facet x = 1
    xs = np.array([[[0.5, 0.5]], [[1.0, 0.5]], [[1.5, 0.5]], [[1.0, 0.5]], [[0.5, 0.5]]])
    p = discretize(rollout(xs), SCENARIO, make_wts(None, 1), PARTITION)
    assert p.states[:, 0].tolist() == [0, 1, 0]
    assert p.record.tolist() == [0, 2, 4]  # switches at the first sample strictly inside


def test_errors_name_agent_samples_and_regions():
    wts = make_wts(None, 2)
    x = np.array([[[0.5, 0.5], [0.5, 0.5]], [[0.5, 0.5], [1.5, 1.5]]])  # agent 2: c0 -> c3
    with pytest.raises(RolloutError) as e:
        discretize(rollout(x), SCENARIO, wts, PARTITION)
    msg = str(e.value)
    assert "'a1'" in msg and "c0" in msg and "c3" in msg and "non-adjacent" in msg
    assert "samples 0 and 1" in msg
    x = np.array([[[0.5, 0.5]], [[2.5, 0.5]]])
    with pytest.raises(RolloutError, match="leaves the workspace at sample 1"):
        discretize(rollout(x), SCENARIO, make_wts(None, 1), PARTITION)


def test_missing_self_loop_while_other_agent_switches():
    full = make_wts(None, 2)
    no_loop = WTS(
        "a0",
        full[0].states,
        full[0].initial,
        tuple(t for t in full[0].transitions if t.source != t.target),
        full[0].labels,
        full[0].observations,
        full[0].secret,
    )
    x = np.array([[[0.5, 0.5], [0.5, 0.5]], [[0.5, 0.5], [1.5, 0.5]]])
    with pytest.raises(RolloutError, match="self-loop"):
        discretize(rollout(x), SCENARIO, (no_loop, full[1]), PARTITION)


def test_stutter_semantics_closes_finite_path():
    x = np.array([[[0.5, 0.5]], [[1.5, 0.5]]])
    p = discretize(rollout(x), SCENARIO, make_wts(None, 1), PARTITION)
    assert p.loop is None
    s, sem = apply_semantics(p, "stutter")
    assert (sem, s.loop, s.stutter) == ("stutter", 1, True)
    f, sem = apply_semantics(p, "finite")
    assert (sem, f.loop) == ("finite", None)


def test_lasso_loop_sample_switch_decided_against_last_sample():
    # samples: c0 c0 c1 ; loop = 1: after c1 comes sample 1 (c0): the cycle is c0 c1
    x = np.array([[[0.5, 0.5]], [[0.6, 0.5]], [[1.5, 0.5]]])
    p = discretize(rollout(x, loop=1), SCENARIO, make_wts(None, 1), PARTITION)
    seq = p.states[:, 0].tolist()
    # unrolled: c0 c1 (c0 c1)^omega
    assert seq[p.loop :] in ([0, 1], [1, 0])
    unrolled = [seq[p.position(j)] for j in range(8)]
    assert unrolled == [0, 1, 0, 1, 0, 1, 0, 1]
