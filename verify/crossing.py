"""Type-A for every crossing order (``verify --crossing any-order``), on a logged path.

Agents that switch between the same two samples may have crossed in any order (ties allowed):
the step ``q -> q'`` with switching agents ``D`` (``n = |D|``) was, for the intruder, one of the
runs ``q, q[D_1], q[D_1 u D_2], ..., q'`` of an ordered partition ``(D_1, ..., D_k)`` of ``D``,
every agent taking one transition per sample (Definition 7 on the finer samples): an agent
crossing in block ``a + 1`` of ``k = a + b + 1`` shows its start region ``a`` more times and its
end region ``1 + b`` times (any ``a + b <= n - 1``), an agent that stays shows its region ``k``
times (any ``k <= n``).  The order may differ at every occurrence of a step, in every lap of a
lasso.  Type-A for every order: every such fine run has a copy (Definition 5 on the fine run).

Per agent (the gWTS is a product) the copies fitting a fine prefix are a set updated sample by
sample, waits included; Definition 5 picks the copy after the whole run, so a fine run is secure
iff its set never empties.  :func:`type_a_any_order` explores the sets reachable over all orders
(a breadth-first search over ``(step, set)``, steps unrolled around the cycle, a set skipped
when it contains a set already reached at the same position: it can only fail later) and
reports the first step at which some order leaves no copy, with that order as a witness: the
fine samples from step 0 (``fine``) and the ordered partition of every step (``orders``).

This module shares no code with ``secmarl.security`` (the planner's model of the same thing).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from secmarl.abstraction.wts import WTS

from .security import _Kernel

__all__ = ["AnyOrderA", "type_a_any_order", "fine_run"]


@dataclass(frozen=True)
class AnyOrderA:
    """Type-A for every order: the first exposed agent and step, with an exposing order.

    Attributes
    ----------
    secure : bool
    agent, step : int or None
        The agent and the (unrolled) step, the one a transition leads to, whose samples leave
        the agent without a copy in some order (insecure only; ``step = 0``: no initial copy).
    orders : tuple
        Insecure only: per unrolled step ``1 .. step``, the ordered partition of its switching
        agents (blocks of agent indices) of an exposing fine run.
    fine : ndarray or None
        That fine run's global states, ``(F, M)``, from the first sample to the end of ``step``.
    """

    secure: bool
    agent: int | None = None
    step: int | None = None
    orders: tuple[tuple[tuple[int, ...], ...], ...] = ()
    fine: np.ndarray | None = None


def _shapes(n: int, moving: bool) -> list[tuple[int, int]]:
    """``(a, b)``: ``a`` extra samples in the start region, ``1 + b`` in the end region."""
    if n <= 1:
        return [(0, 0)]
    if moving:
        return [(a, b) for a in range(n) for b in range(n - a)]
    return [(a, 0) for a in range(n)]


def _order(moving: list[int], i: int, shape: tuple[int, int]) -> tuple[tuple[int, ...], ...]:
    """An ordered partition of ``moving`` in which agent ``i`` sees ``shape``."""
    a, b = shape
    if not moving:
        return ((),)
    if i not in moving:  # a + 1 blocks
        head = [(m,) for m in moving[:a]]
        return (*head, tuple(moving[a:]))
    if a + b == 0:
        return (tuple(moving),)
    others = [m for m in moving if m != i]
    blocks = [(m,) for m in others[: a + b - 1]] + [tuple(others[a + b - 1 :])]
    return (*blocks[:a], (i,), *blocks[a:])


def fine_run(states: np.ndarray, loop: int | None, orders) -> np.ndarray:
    """The fine samples of the path ``states`` (lasso ``loop``) when unrolled step ``j + 1``
    happens in the order ``orders[j]`` (blocks of agent indices), from step 0."""
    N = states.shape[0]
    cur = [int(v) for v in states[0]]
    out = [tuple(cur)]
    for j, blocks in enumerate(orders):
        pos2 = _position(j + 1, N, loop)
        q2 = [int(v) for v in states[pos2]]
        for blk in blocks:
            for m in blk:
                cur[m] = q2[m]
            out.append(tuple(cur))
        cur = q2
    return np.array(out, dtype=np.int64).reshape(len(out), states.shape[1])


def _position(j: int, N: int, loop: int | None) -> int:
    if j < N or loop is None:
        return j
    return loop + (j - loop) % (N - loop)


def type_a_any_order(
    states: np.ndarray,
    loop: int | None,
    wts: Sequence[WTS],
    allowed: Sequence[int | None] | None = None,
) -> AnyOrderA:
    """Type-A of the path ``states`` (finite if ``loop`` is None, else the lasso) for every
    order of every step's switches (the module docstring); ``allowed`` per agent a bit mask
    of the states its copy may use (``None``: all)."""
    states = np.asarray(states, dtype=np.int64)
    N, M = states.shape
    if N == 0:
        raise ValueError("empty path")
    masks = list(allowed) if allowed is not None else [None] * len(wts)
    fails = []
    for i, w in enumerate(wts):
        out = _agent(w, states, loop, i, masks[i])
        if out is not None:
            fails.append((out[0], i, out[1]))
    if not fails:
        return AnyOrderA(True)
    step, agent, shapes = min(fails, key=lambda t: (t[0], t[1]))
    orders = []
    for j, shape in enumerate(shapes):
        q = states[_position(j, N, loop)]
        q2 = states[_position(j + 1, N, loop)]
        moving = [m for m in range(M) if q[m] != q2[m]]
        orders.append(_order(moving, agent, shape))
    orders_t = tuple(orders)
    return AnyOrderA(False, agent, step, orders_t, fine_run(states, loop, orders_t))


def _agent(w: WTS, states: np.ndarray, loop: int | None, i: int, allowed: int | None = None):
    """``(fail step, shapes of steps 1 .. fail step)`` of agent ``i``, or None if secure."""
    N = states.shape[0]
    ker = _Kernel(w, allowed)
    real = states[:, i].tolist()
    x0 = ker.init & ker.valid[real[0]]
    if not x0:
        return 0, []
    # nodes: (mask, parent index, shape of the step into it); layer = unrolled step
    nodes: list[tuple[int, int, tuple[int, int] | None]] = [(x0, -1, None)]
    seen: dict[int, list[int]] = {0: [x0]}
    frontier = [0]
    j = 0
    while frontier:
        if loop is None and j == N - 1:
            return None
        pos, pos2 = _position(j, N, loop), _position(j + 1, N, loop)
        q, q2 = states[pos], states[pos2]
        n = int(np.count_nonzero(q != q2))
        r, r2 = real[pos], real[pos2]
        shapes = _shapes(n, r != r2)
        nxt = []
        layer: dict[int, int] = {}
        for idx in frontier:
            x = nodes[idx][0]
            before = [x]
            for _ in range(max(a for a, _ in shapes)):
                before.append(ker.step(before[-1], r))
            for a, b in shapes:
                y = ker.step(before[a], r2)
                for _ in range(b):
                    y = ker.step(y, r2)
                if not y:
                    return j + 1, _trace(nodes, idx) + [(a, b)]
                if y not in layer:
                    layer[y] = len(nodes)
                    nodes.append((y, idx, (a, b)))
        old = seen.setdefault(pos2, [])
        for y in sorted(layer, key=lambda m: (m.bit_count(), m)):
            if any(z & ~y == 0 for z in old):
                continue  # contains a set already reached here: fails only if that one does
            old.append(y)
            nxt.append(layer[y])
        frontier = nxt
        j += 1
    return None


def _trace(nodes, idx: int) -> list[tuple[int, int]]:
    out = []
    while nodes[idx][1] >= 0:
        out.append(nodes[idx][2])
        idx = nodes[idx][1]
    out.reverse()
    return out
