"""Type-A and Type-B security of one logged global path (paper Definitions 5 and 6).

**Type-A** (Definition 5) asks for a copy path ``tau'`` of the gWTS with the same observations
as the real path ``tau`` and, whenever an agent is in a secret state, a non-secret copy state
at that step.  The gWTS is a synchronous product without coupling, so a global copy exists iff
every agent has a local copy; per agent we search the twin construction *restricted to the real
path*: nodes ``(j, c)`` (step ``j``, copy state ``c``) with ``H_i(c) = H_i(tau_i(j))`` and ``c``
not secret when ``tau_i(j)`` is, initial nodes ``(0, c)`` with ``c`` in ``Q_0^i``, and edges
``(j, c) -> (j + 1, c')`` for ``c -> c'`` in the agent's WTS.  This is the Secure Twin-gWTS of
Definition 9 with the real component fixed to the path.

* Finite path of length ``N``: secure iff a node at step ``N - 1`` is reachable.
* Lasso ``tau(0..K-1) (tau(K..N-1))^omega``: steps past ``N - 1`` wrap to ``K``; secure iff a
  cycle is reachable.  We compute the *lap graph* on copy states at the loop start (``c -> c'``
  iff ``(K, c')`` is reachable from ``(K, c)`` in one lap of ``L = N - K`` steps), find a lap
  cycle reachable from the copies that arrive at the first lap start, and unroll it.

The witness copy of a lasso is returned as a lasso too: ``copy[:copy_loop]`` then
``copy[copy_loop:]`` forever, aligned step by step with the unrolled real path; its period is a
multiple of ``L`` (the least common multiple of the agents' lap cycles times ``L``).
:func:`unfold_copy` re-indexes it on the path as logged (a verdict on a folded lasso gets a copy
with the logged path's length whenever the copy's period divides the logged cycle).  When no
copy exists the first failing step is the first unrolled step at which no copy node is
reachable (it exists: without a reachable cycle the reachable layers die out within
``K + L * |Q|`` steps).

**Type-B** (Definition 6): at every step, every agent in a secret state needs another agent with
the same observation.

Sets of copy states are Python integers used as bit masks, so a step is a few dictionary look-ups
(memoised per ``(set, real state)``) even on paths of 10^5 steps.

Examples
--------
>>> from secmarl.abstraction.wts import WTS, Transition
>>> w = WTS("a", ("s", "n"), (0, 1), (Transition(0, 0, 1), Transition(1, 1, 1)),
...         (frozenset(), frozenset()), ("y", "y"), (True, False))
>>> r = type_a_agent(w, [0, 0], loop=None)
>>> r.secure, r.copy
(True, (1, 1))
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from secmarl.abstraction.wts import WTS

__all__ = [
    "AgentCopy",
    "type_a_agent",
    "type_a",
    "type_b",
    "type_b_any_order",
    "unfold_copy",
    "TypeAOutcome",
    "TypeBOutcome",
]


@dataclass(frozen=True)
class AgentCopy:
    """Type-A result for one agent.

    Attributes
    ----------
    secure : bool
    copy : tuple of int
        The copy states, aligned with the (unrolled) real path; empty when insecure.
    copy_loop : int or None
        For lassos, the index where the copy's cycle starts (``copy[copy_loop:]`` repeats).
    fail_step : int or None
        The first unrolled step at which no copy can exist (insecure only).
    """

    secure: bool
    copy: tuple[int, ...] = ()
    copy_loop: int | None = None
    fail_step: int | None = None


@dataclass(frozen=True)
class TypeAOutcome:
    """Type-A for the whole path: a global copy, or the first failing agent and step."""

    secure: bool
    copy: np.ndarray | None = None  # (len, M) copy global states
    copy_loop: int | None = None
    agent: int | None = None
    step: int | None = None


@dataclass(frozen=True)
class TypeBOutcome:
    """Type-B for the whole path: the first step and agent violating Definition 6, if any."""

    secure: bool
    agent: int | None = None
    step: int | None = None
    intermediate: tuple[int, ...] | None = None  # any-order: the failing intermediate state


class _Kernel:
    """Bit-mask transition kernel of one agent's twin graph restricted to a real path.

    ``allowed`` (a bit mask of copy states, ``None``: all) confines the copy further, e.g. to
    the regions the task's invariants allow (``copies="task-safe"``)."""

    def __init__(self, wts: WTS, allowed: int | None = None) -> None:
        n = wts.n_states
        self.n = n
        self.succ = [0] * n
        self.pred = [0] * n
        for tr in wts.transitions:
            self.succ[tr.source] |= 1 << tr.target
            self.pred[tr.target] |= 1 << tr.source
        obs = wts.observation_ids
        sec = np.asarray(wts.secret, dtype=bool)
        # valid[q]: copy states allowed when the real agent is in q
        keep = (1 << n) - 1 if allowed is None else int(allowed) & ((1 << n) - 1)
        self.valid = []
        for q in range(n):
            ok = (obs == obs[q]) & ~(sec & sec[q])
            self.valid.append(sum(1 << int(c) for c in np.nonzero(ok)[0]) & keep)
        self.init = sum(1 << int(c) for c in wts.initial) & keep
        self.public = sum(1 << c for c in range(n) if not wts.secret[c])
        self._image: dict[int, int] = {}
        self._memo: dict[tuple[int, int], int] = {}

    def image(self, mask: int) -> int:
        """Successors of a set of copy states."""
        out = self._image.get(mask)
        if out is None:
            out, m, c = 0, mask, 0
            while m:
                if m & 1:
                    out |= self.succ[c]
                m >>= 1
                c += 1
            self._image[mask] = out
        return out

    def step(self, mask: int, q: int) -> int:
        """Copy states reachable in one step from ``mask`` when the real agent enters ``q``."""
        key = (mask, q)
        out = self._memo.get(key)
        if out is None:
            out = self.image(mask) & self.valid[q]
            self._memo[key] = out
        return out

    def scan(self, start: int, real: Sequence[int]) -> list[int]:
        """Layers ``R_0 = start``, ``R_{j+1} = step(R_j, real[j])`` (``len(real) + 1`` masks)."""
        layers = [start]
        cur = start
        if not cur:
            return layers
        for q in real:
            cur = self.step(cur, q)
            layers.append(cur)
            if not cur:
                break
        return layers

    def pick(self, cand: int, real: int) -> int:
        """A readable choice among candidate copy states: the real state itself if allowed
        (then the copy simply follows the real agent), else a non-secret one, else the lowest."""
        if cand >> real & 1:
            return real
        pub = cand & self.public
        return _lowest(pub if pub else cand)

    def backtrack(self, layers: list[int], last: int, real: Sequence[int]) -> list[int]:
        """A copy sequence ``c_0 .. c_k`` with ``c_j`` in ``layers[j]`` ending in ``last``;
        ``real[j]`` is the real state at layer ``j`` (used to choose among candidates)."""
        out = [last]
        c = last
        for j in range(len(layers) - 2, -1, -1):
            c = self.pick(layers[j] & self.pred[c], real[j])
            out.append(c)
        out.reverse()
        return out


def _lowest(mask: int) -> int:
    return (mask & -mask).bit_length() - 1


def _bits(mask: int) -> list[int]:
    out, c = [], 0
    while mask:
        if mask & 1:
            out.append(c)
        mask >>= 1
        c += 1
    return out


def type_a_agent(
    wts: WTS, real: Sequence[int], loop: int | None, allowed: int | None = None
) -> AgentCopy:
    """Type-A copy of one agent's real path (finite if ``loop`` is None, else a lasso).

    Parameters
    ----------
    wts
        The agent's WTS (the intruder's model of it).
    real
        The agent's states along the path, ``tau_i(0 .. N-1)``.
    loop
        ``None`` for a finite path; ``K`` for the lasso ``real[:K] (real[K:])^omega``.
    allowed
        Bit mask of the states the copy may use (``None``: every state, Definition 5 as
        written); ``copies="task-safe"`` passes the regions the task's invariants allow.

    Returns
    -------
    AgentCopy
    """
    real = [int(q) for q in real]
    N = len(real)
    if N == 0:
        raise ValueError("empty path")
    ker = _Kernel(wts, allowed)
    start = ker.init & ker.valid[real[0]]
    if loop is None:
        layers = ker.scan(start, real[1:])
        if not layers[-1] or len(layers) < N:
            return AgentCopy(False, fail_step=len(layers) - 1)
        last = ker.pick(layers[-1], real[-1])
        return AgentCopy(True, tuple(ker.backtrack(layers, last, real)))
    K = int(loop)
    if not 0 <= K < N:
        raise ValueError(f"loop {K} out of range for a path of length {N}")
    lap = real[K + 1 :] + [real[K]]  # the real states entered during one lap from K
    # prefix: steps 0 .. K (layers[K] = copies at the first lap start)
    pre_layers = ker.scan(start, real[1 : K + 1])
    if len(pre_layers) < K + 1 or not pre_layers[-1]:
        return AgentCopy(False, fail_step=len(pre_layers) - 1)
    arrive = pre_layers[-1]
    # lap graph on copy states at the lap start
    lap_succ: dict[int, int] = {}

    def lap_of(c: int) -> int:
        if c not in lap_succ:
            layers = ker.scan(1 << c, lap)
            lap_succ[c] = layers[-1] if len(layers) == len(lap) + 1 else 0
        return lap_succ[c]

    # BFS over the lap graph from the arrival set; parents for the witness
    parent: dict[int, int | None] = {c: None for c in _bits(arrive)}
    order = deque(parent)
    while order:
        c = order.popleft()
        for d in _bits(lap_of(c)):
            if d not in parent:
                parent[d] = c
                order.append(d)
    on_cycle = [c for c in parent if _reaches(c, c, lap_of)]
    if not on_cycle:
        return AgentCopy(False, fail_step=_first_empty(ker, arrive, lap, K))
    target = min(on_cycle, key=lambda c: (_depth(c, parent), c != real[K], wts.secret[c], c))
    chain = [target]
    while parent[chain[-1]] is not None:
        chain.append(parent[chain[-1]])
    chain.reverse()  # lap starts from the arrival copy to the cycle entry
    cycle = _cycle_path(target, lap_of)  # target -> ... -> target (lap starts), len >= 2
    copy = ker.backtrack(pre_layers, chain[0], real)[:-1]  # steps 0 .. K-1
    lap_real = real[K:] + [real[K]]
    for a, b in zip(chain + cycle[1:-1], chain[1:] + cycle[1:], strict=True):
        copy += _lap_states(ker, a, b, lap, lap_real)
    copy_loop = K + len(lap) * (len(chain) - 1)
    return AgentCopy(True, tuple(copy), copy_loop)


def _depth(c: int, parent: dict[int, int | None]) -> int:
    d = 0
    while parent[c] is not None:
        c = parent[c]
        d += 1
    return d


def _reaches(src: int, dst: int, succ_of) -> bool:
    seen, todo = set(), [src]
    while todo:
        c = todo.pop()
        for d in _bits(succ_of(c)):
            if d == dst:
                return True
            if d not in seen:
                seen.add(d)
                todo.append(d)
    return False


def _cycle_path(c0: int, succ_of) -> list[int]:
    """Shortest lap-graph cycle ``c0 -> ... -> c0`` (as the list of lap starts)."""
    parent: dict[int, int] = {}
    order = deque([c0])
    seen = {c0}
    while order:
        c = order.popleft()
        for d in _bits(succ_of(c)):
            if d == c0:
                path = [c]
                while path[-1] != c0:
                    path.append(parent[path[-1]])
                path.reverse()
                return path + [c0]
            if d not in seen:
                seen.add(d)
                parent[d] = c
                order.append(d)
    raise AssertionError("no cycle through a node found on a cycle")


def _lap_states(ker: _Kernel, a: int, b: int, lap: list[int], lap_real: list[int]) -> list[int]:
    """Copy states at the ``L`` steps of one lap from lap start ``a`` to next lap start ``b``."""
    layers = ker.scan(1 << a, lap)
    return ker.backtrack(layers, b, lap_real)[:-1]


def _first_empty(ker: _Kernel, arrive: int, lap: list[int], K: int) -> int:
    """First unrolled step with no reachable copy node (no reachable lap cycle exists)."""
    cur, step = arrive, K
    for _ in range(ker.n + 2):
        for q in lap:
            cur = ker.step(cur, q)
            step += 1
            if not cur:
                return step
    raise AssertionError("reachable copies persist although no lap cycle is reachable")


def type_a(
    states: np.ndarray,
    loop: int | None,
    wts: Sequence[WTS],
    allowed: Sequence[int | None] | None = None,
) -> TypeAOutcome:
    """Type-A of a global path: a global copy path, or the first failing agent and step.

    Parameters
    ----------
    states
        ``(N, M)`` region indices of the real path.
    loop
        ``None`` (finite path) or the lasso's loop index.
    wts
        One WTS per agent.
    allowed
        Per agent, a bit mask of the states its copy may use (``None``: all).

    Returns
    -------
    TypeAOutcome
        When secure, ``copy`` is ``(len, M)``: for a finite path ``len = N``; for a lasso the
        copy is itself a lasso ``copy[:copy_loop] (copy[copy_loop:])^omega`` aligned with the
        unrolled real path.  When insecure, the agent with the earliest failing step (lowest
        index on ties) and that step.
    """
    masks = list(allowed) if allowed is not None else [None] * len(wts)
    results = [type_a_agent(w, states[:, i], loop, masks[i]) for i, w in enumerate(wts)]
    bad = [(r.fail_step, i) for i, r in enumerate(results) if not r.secure]
    if bad:
        step, agent = min(bad)
        return TypeAOutcome(False, agent=agent, step=step)
    if loop is None:
        return TypeAOutcome(True, copy=np.array([r.copy for r in results], dtype=np.int64).T)
    L = states.shape[0] - loop
    start = max(r.copy_loop for r in results)
    period = L * math.lcm(*((len(r.copy) - r.copy_loop) // L for r in results))
    cols = []
    for r in results:
        per = len(r.copy) - r.copy_loop
        cols.append(
            [
                r.copy[j] if j < r.copy_loop else r.copy[r.copy_loop + (j - r.copy_loop) % per]
                for j in range(start + period)
            ]
        )
    return TypeAOutcome(True, copy=np.array(cols, dtype=np.int64).T, copy_loop=start)


def unfold_copy(rows: list, copy_loop: int, loop: int, n: int) -> tuple[list, int]:
    """A witness copy lasso re-indexed on the real path ``path[:loop] (path[loop:n])^omega``.

    ``rows[:copy_loop] (rows[copy_loop:])^omega`` is aligned step by step with the unrolled
    real path (possibly computed on a folded form of it).  The result is the same infinite copy,
    with its cycle starting at ``loop + m * L`` (``L = n - loop``, ``m >= 0`` least such that
    this is ``>= copy_loop``) and a period ``lcm(P, L)`` (``P`` the copy's period): so copy step
    ``j >= loop`` goes with path step ``loop + (j - loop) % L``, and the copy has exactly the
    path's length whenever ``P`` divides ``L`` and ``copy_loop <= loop``.

    >>> unfold_copy([7], 0, 0, 2)  # a folded lasso's 1-state copy, on the 2-step path
    ([7, 7], 0)
    >>> unfold_copy([1, 2, 3], 1, 0, 1)  # copy period 2 from step 1, real period 1
    ([1, 2, 3], 1)
    >>> unfold_copy([4, 5, 6], 1, 0, 2)  # copy period 2 from step 1, real cycle of 2 steps
    ([4, 5, 6, 5], 2)
    """
    period = len(rows) - copy_loop
    lap = n - loop
    if period <= 0 or lap <= 0 or copy_loop < 0:
        raise ValueError(
            f"not a lasso: copy_loop={copy_loop}, {len(rows)} rows, loop={loop}, n={n}"
        )
    start = loop + max(0, -(-(copy_loop - loop) // lap)) * lap
    total = start + math.lcm(period, lap)

    def at(j: int):
        return rows[j] if j < copy_loop else rows[copy_loop + (j - copy_loop) % period]

    return [at(j) for j in range(total)], start


def type_b(states: np.ndarray, wts: Sequence[WTS]) -> TypeBOutcome:
    """Type-B of a global path (Definition 6), vectorised over steps.

    Checking the ``N`` distinct positions suffices for lassos too (the cycle repeats them).
    Returns the first failing step and, at that step, the lowest failing agent.
    """
    N, M = states.shape
    symbols: dict[str, int] = {}
    obs = np.empty((N, M), dtype=np.int64)
    sec = np.empty((N, M), dtype=bool)
    for i, w in enumerate(wts):
        ids = np.array([symbols.setdefault(s, len(symbols)) for s in w.observations])
        obs[:, i] = ids[states[:, i]]
        sec[:, i] = np.asarray(w.secret, dtype=bool)[states[:, i]]
    same = obs[:, :, None] == obs[:, None, :]  # (N, M, M)
    same[:, np.arange(M), np.arange(M)] = False
    fail = sec & ~same.any(axis=2)
    if not fail.any():
        return TypeBOutcome(True)
    step, agent = (int(v) for v in np.argwhere(fail)[0])
    return TypeBOutcome(False, agent=agent, step=step)


# -- asynchrony-robust Type-B (``crossing="any-order"``) ---------------------------------------
def type_b_any_order(states: np.ndarray, loop: int | None, wts: Sequence[WTS]) -> TypeBOutcome:
    """Type-B on every state the intruder may have seen, whatever the order of the crossings.

    A step ``states[j-1] -> states[j]`` in which the agents of ``D`` switch between the same two
    samples may have happened in any order, passing through every ``q[S]`` (agents of ``S``
    already switched, ``S`` a subset of ``D``).  Secure iff the path is Type-B secure
    (:func:`type_b`) and so is every such intermediate state, for every step (and the closing
    step of a lasso).  ``step`` of a failure is the step the transition leads to,
    ``intermediate`` the failing state.

    Notes
    -----
    The ``2^|D|`` intermediate states are not enumerated.  Agent ``i`` is exposed in some
    ``q[S]`` showing its state ``s`` (``q_i``, or ``q2_i`` when ``i`` moves) iff ``s`` is secret,
    no agent outside ``D`` shows ``H_i(s)``, and every other agent of ``D`` has at least one of
    its two states with another symbol: each agent of ``D`` picks its side independently.  The
    two ends ``S = {}`` and ``S = D`` are the path's own states, secure by :func:`type_b`, so an
    exposing choice is a proper intermediate state.  That is ``O(M^2)`` per step.
    """
    base = type_b(states, wts)
    if not base.secure:
        return base
    N, _ = states.shape
    pairs = [(j - 1, j) for j in range(1, N)]
    if loop is not None:
        pairs.append((N - 1, loop))
    seen: set[tuple] = set()
    for a, b in pairs:
        q, q2 = tuple(int(v) for v in states[a]), tuple(int(v) for v in states[b])
        if (q, q2) in seen:
            continue
        seen.add((q, q2))
        exposed = _exposed_intermediate(q, q2, wts)
        if exposed is not None:
            agent, mid = exposed
            return TypeBOutcome(False, agent=agent, step=b, intermediate=mid)
    return TypeBOutcome(True)


def _exposed_intermediate(q: tuple, q2: tuple, wts: Sequence[WTS]) -> tuple[int, tuple] | None:
    """The lowest agent exposed in an intermediate state of ``q -> q2``, and that state."""
    M = len(q)
    moving = [q[i] != q2[i] for i in range(M)]
    if sum(moving) < 2:
        return None
    for i, w in enumerate(wts):
        for s in (q[i], q2[i]) if moving[i] else (q[i],):
            if not w.secret[s]:
                continue
            symbol = w.observations[s]
            mid = list(q)
            mid[i] = s
            for k in range(M):
                if k == i:
                    continue
                side = (q[k], q2[k]) if moving[k] else (q[k],)
                other = [t for t in side if wts[k].observations[t] != symbol]
                if not other:
                    break
                mid[k] = other[0]
            else:
                return i, tuple(mid)
    return None
