"""From a logged rollout to a global path of the gWTS (paper Definition 7).

Continuous samples are located in the partition (vectorised, with the shared-facet rule of
``docs/architecture.md``: a sample on a facet keeps the previous sample's region if it is one of
the regions holding it).  A global state is recorded at every switching time of any agent, and
all agents take one transition there, simultaneously: an agent that does not switch takes its
self-loop.  Every consecutive pair of global states must be a transition of the gWTS; an agent
that leaves the workspace, jumps between non-adjacent regions, or moves through a transition its
WTS does not have (including a missing self-loop while another agent switches) makes the log
*not a run of the abstraction*: :class:`secmarl.errors.RolloutError` (CLI exit 2) naming the
agent, the samples (file and line) and the regions.

Discrete records are global states already: one record is one gWTS step (repetitions are
self-loop steps), checked in the same way.

Lasso logs (``loop = k``) continue at record ``k`` after the last record.  For continuous logs
the switching times of the loop part are taken from the *second* lap, whose first sample follows
the last sample (so whether record ``k`` starts a new global state is decided against the last
sample, not against sample ``k - 1``); the discrete cycle is the global states of one such lap,
and it closes into a cycle of the gWTS.  When the second lap has no switching time at all, the
system remains in one global state forever, which Definition 7 turns into its indefinite
repetition (``stutter``, see :class:`DiscretePath`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from secmarl.abstraction.wts import WTS
from secmarl.errors import RolloutError
from secmarl.geometry import FACET_TOL

from .rollout_model import Rollout

__all__ = ["DiscretePath", "discretize", "transition_matrices", "apply_semantics"]


@dataclass(frozen=True, eq=False)
class DiscretePath:
    """A global path ``tau`` extracted from a rollout.

    Attributes
    ----------
    states : ndarray of int, shape (N, M)
        ``states[j, i]`` is agent ``i``'s region at step ``j`` (0-based).
    loop : int or None
        ``None`` for a finite path; otherwise the path is the lasso
        ``states[:loop] (states[loop:])^omega``.
    stutter : bool
        The cycle is the single state ``states[-1]`` repeated by the convention of Definition 7
        (the system remains there), not by a self-loop transition: no self-loop is required.
    time : ndarray, shape (N,) or None
        Time of each step (the switching time; ``record * dt`` for discrete logs with ``dt``).
    record : ndarray of int, shape (N,)
        Index of the record (sample) at which each step begins.
    period : float or None
        Duration of one lap of the cycle (time of step ``j + (N - loop)`` = time of ``j`` +
        ``period``).
    warnings : tuple of str
        Notes for the user (e.g. a stutter state whose region has no self-loop).
    before : ndarray of int, shape (N,) or None
        The record just before each step's first record (-1 for step 0): the step from
        ``states[j-1]`` to ``states[j]`` happens between records ``before[j]`` and ``record[j]``.
    closing_before : int or None
        The same for the step closing the lasso (``states[-1] -> states[loop]``).
    """

    states: np.ndarray
    loop: int | None
    stutter: bool = False
    time: np.ndarray | None = None
    record: np.ndarray | None = None
    period: float | None = None
    warnings: tuple[str, ...] = field(default=())
    before: np.ndarray | None = field(default=None, repr=False)
    closing_before: int | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.states.shape[0])

    def position(self, step: int) -> int:
        """Index into :attr:`states` of unrolled step ``step`` (lasso positions wrap)."""
        N = len(self)
        if step < N or self.loop is None:
            return step
        return self.loop + (step - self.loop) % (N - self.loop)

    def time_of(self, step: int) -> float | None:
        """Time of unrolled step ``step`` (``None`` when the log has no times)."""
        if self.time is None:
            return None
        p = self.position(step)
        t = float(self.time[p])
        if step >= len(self) and self.period is not None:
            t += self.period * ((step - p) // (len(self) - self.loop))
        return t


def transition_matrices(wts: tuple[WTS, ...]) -> list[np.ndarray]:
    """Boolean ``(p, p)`` transition matrix of every agent's WTS."""
    out = []
    for w in wts:
        a = np.zeros((w.n_states, w.n_states), dtype=bool)
        for tr in w.transitions:
            a[tr.source, tr.target] = True
        out.append(a)
    return out


def discretize(rollout: Rollout, scenario, wts: tuple[WTS, ...], partition=None) -> DiscretePath:
    """The global path of ``rollout`` in the scenario's gWTS (Definition 7).

    Parameters
    ----------
    rollout
        A parsed log (:func:`secmarl.verify.read_rollout`).
    scenario
        The :class:`secmarl.scenario.Scenario` the log runs in.
    wts
        One WTS per agent (``secmarl.abstraction.build_wts(scenario)``).
    partition
        The scenario's partition (continuous logs only; default ``partition_of(scenario)``).

    Returns
    -------
    DiscretePath
        With ``loop`` from the log (``None`` for finite logs; see :func:`apply_semantics`).

    Raises
    ------
    RolloutError
        The log is not a run of the abstraction, or does not fit the scenario.
    """
    M = len(wts)
    if len(rollout.agents) != M:
        raise RolloutError(
            f"{len(rollout.agents)} agents in the log, {M} in scenario {scenario.name!r}",
            file=rollout.file,
            line=1 if rollout.lines is not None else None,
            field="agents",
        )
    if rollout.kind == "discrete":
        return _discrete(rollout, wts)
    if scenario.workspace is None:
        raise RolloutError(
            f"continuous records need a geometric scenario; {scenario.name!r} is abstract",
            file=rollout.file,
            line=rollout.line_of(0),
            field="x",
        )
    if partition is None:
        from secmarl.geometry import partition_of

        partition = partition_of(scenario)
    return _continuous(rollout, wts, partition)


def apply_semantics(path: DiscretePath, semantics: str) -> tuple[DiscretePath, str]:
    """Close a finite path for ``semantics`` (``"stutter"`` or ``"finite"``).

    Returns the path and the semantics actually used: ``"lasso"`` for lasso logs (exact; the
    option does not apply), ``"stutter"`` (the last global state repeats forever, Definition
    7's convention: ``loop = N - 1`` with ``stutter = True``) or ``"finite"`` (``loop = None``).
    """
    if semantics not in ("stutter", "finite"):
        raise ValueError(f"semantics must be 'stutter' or 'finite', got {semantics!r}")
    if path.loop is not None:
        return path, "lasso"
    if semantics == "finite":
        return path, "finite"
    return replace(path, loop=len(path) - 1, stutter=True), "stutter"


# ----------------------------------------------------------------------------------------------
# discrete records


def _discrete(rollout: Rollout, wts: tuple[WTS, ...]) -> DiscretePath:
    index = {name: k for k, name in enumerate(wts[0].states)}
    T, M = rollout.n_records, len(wts)
    states = np.empty((T, M), dtype=np.int64)
    for k, row in enumerate(rollout.q):
        for i, name in enumerate(row):
            s = index.get(name)
            if s is None:
                raise RolloutError(
                    f"unknown region {name!r} (record {k}; the scenario has "
                    f"{', '.join(wts[0].states)})",
                    file=rollout.file,
                    line=rollout.line_of(k),
                    field=f"q[{i}]",
                )
            states[k, i] = s
    record = np.arange(T)
    dt = rollout.dt
    time = None if dt is None else record * float(dt)
    period = None if dt is None or rollout.loop is None else (T - rollout.loop) * float(dt)
    path = DiscretePath(
        states,
        rollout.loop,
        time=time,
        record=record,
        period=period,
        before=record - 1,
        closing_before=T - 1,
    )
    _check_run(path, rollout, wts, adjacency=None)
    return path


# ----------------------------------------------------------------------------------------------
# continuous samples


_STRIDE = 16  # samples between anchors (fully located samples) in the first pass
_BLOCK = 1 << 16  # points per kernel call (bounds the temporary arrays)


class _Locator:
    """``Partition.locate`` with the same results, faster on many points.

    Facet distances ``b - A x`` are computed elementwise (no skinny matrix products) against
    the regions' stacked H-representations.  A distance within ``margin`` of the tolerance
    boundary ``-tol`` is *ambiguous* (rounding could decide it either way); only points with
    an ambiguous distance are passed to ``Partition.locate`` itself, so every decision is the
    one ``Partition.locate`` makes.  ``margin`` bounds the rounding of both formulas (and of
    the path lengths of :func:`_locate_all`) by a factor of ~10^4.
    """

    def __init__(self, partition, x: np.ndarray, tol: float) -> None:
        self.partition = partition
        self.tol = tol
        R = partition.regions
        n = partition.dim
        k = max((r.n_facets for r in R), default=1)
        A = np.empty((len(R), k, n))
        b = np.empty((len(R), k))
        for j, r in enumerate(R):  # pad with copies of row 0 (the minimum is unchanged)
            A[j], b[j] = r.A[0], r.b[0]
            A[j, : r.n_facets], b[j, : r.n_facets] = r.A, r.b
        self.A, self.b = A, b
        # largest |coordinate| without a temporary (NaN samples, which lie nowhere, ignored)
        xmax = max(
            float(np.fmax.reduce(x, axis=None, initial=0.0)),
            -float(np.fmin.reduce(x, axis=None, initial=0.0)),
        )
        scale = 1.0 + float(np.abs(b).max(initial=0.0)) + n * xmax
        self.margin = 1e-11 * scale

    def depth_all(self, pts: np.ndarray) -> np.ndarray:
        """``min_f (b_f - A_f x)`` of every point (shape (N, n)) in every region: (N, p)."""
        N, n = pts.shape
        out = np.empty((N, self.A.shape[0]))
        cols = [np.ascontiguousarray(pts[:, d]) for d in range(n)]
        acc = np.empty(N)
        tmp = np.empty(N)
        for j in range(self.A.shape[0]):
            for f in range(self.A.shape[1]):
                np.multiply(cols[0], -self.A[j, f, 0], out=acc)
                for d in range(1, n):
                    acc += np.multiply(cols[d], -self.A[j, f, d], out=tmp)
                acc += self.b[j, f]
                if f == 0:
                    out[:, j] = acc
                else:
                    np.minimum(out[:, j], acc, out=out[:, j])
        return out

    def depth_in(self, pts: np.ndarray, regs: np.ndarray) -> np.ndarray:
        """``min_f (b_f - A_f x)`` of every point (shape (N, n)) in its region ``regs[k]``."""
        N, n = pts.shape
        cols = [np.ascontiguousarray(pts[:, d]) for d in range(n)]
        out = np.full(N, np.inf)
        for f in range(self.A.shape[1]):  # per facet: gathers from (p,) tables
            acc = self.b[:, f].take(regs)
            for d in range(n):
                acc -= self.A[:, f, d].take(regs) * cols[d]
            np.minimum(out, acc, out=out)
        return out

    def locate(self, points: np.ndarray, previous=None) -> np.ndarray:
        """``partition.locate(points, previous, tol)`` (points of shape (N, n))."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.partition.dim)
        N = pts.shape[0]
        prev = (
            np.full(N, -1, dtype=np.int64)
            if previous is None
            else np.broadcast_to(np.asarray(previous, dtype=np.int64), (N,))
        )
        out = np.full(N, -1, dtype=np.int64)
        p = self.A.shape[0]
        if p == 0:
            return out
        for s in range(0, N, _BLOCK):
            P, pv = pts[s : s + _BLOCK], prev[s : s + _BLOCK]
            dep = self.depth_all(P)
            inside = dep >= -self.tol + self.margin
            unsure = np.abs(dep + self.tol) < self.margin
            res = np.where(inside.any(axis=1), inside.argmax(axis=1), -1)
            ok = (pv >= 0) & (pv < p)
            keep = np.zeros(len(P), dtype=bool)
            keep[ok] = inside[np.nonzero(ok)[0], pv[ok]]
            res = np.where(keep, pv, res)
            amb = np.nonzero(unsure.any(axis=1))[0]
            if amb.size:
                res[amb] = self.partition.locate(P[amb], previous=pv[amb], tol=self.tol)
            out[s : s + _BLOCK] = res
        return out


def _locate_all(partition, x: np.ndarray, tol: float = FACET_TOL, loc=None) -> np.ndarray:
    """For every point of ``x`` (shape (T, M, n)) *a* region holding it, or -1 outside all.

    Sample 0 gets the lowest-index region (as ``partition.locate``).  The others exploit that
    an agent stays in one region for many samples: every ``_STRIDE``-th sample (an *anchor*)
    is located in full, with its depth ``h`` (the smallest facet distance) in its deepest
    region; the facet rows have unit length, so a sample that the agent reaches from an anchor
    over a path shorter (in the 1-norm of the steps, an upper bound of every facet distance's
    change) than ``h + tol`` lies in that anchor's region.  Every sample between two anchors is
    tested this way against both (a cumulative sum and two comparisons per sample, no facet
    arithmetic, in cache-sized blocks of windows); the samples neither proves are tested
    against the two anchors' regions directly, and only the rest are located in full.  The
    facet rule is applied afterwards by :func:`_hysteresis`, which needs just this.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    T, M, n = x.shape
    S = _STRIDE
    loc = _Locator(partition, x, tol) if loc is None else loc
    W = (T - 1) // S  # full windows; anchors at samples 0, S, ..., W*S
    if W < 2 or not partition.regions:
        return loc.locate(x).reshape(T, M)
    anchors = np.ascontiguousarray(x[: W * S + 1 : S]).reshape(-1, n)  # ((W+1)*M, n)
    depth = np.concatenate(
        [loc.depth_all(anchors[s : s + _BLOCK]) for s in range(0, len(anchors), _BLOCK)]
    )
    c = depth.argmax(axis=1)
    h = depth[np.arange(len(c)), c]
    robust = h >= -tol + loc.margin
    thr = np.where(robust, h + (tol - loc.margin), -np.inf).reshape(W + 1, M)
    c = np.where(robust, c, -2).reshape(W + 1, M)
    thr, c = thr.T.copy(), c.T.copy()  # (M, W + 1): agent-major, like everything below
    rT = np.empty((M, T), dtype=np.int64)  # returned as its (T, M) view
    B = max(1, _BLOCK // (S * M))  # windows per block
    dist = np.empty((M, B * S))
    tmp = np.empty((M, B * S))
    fwd = np.empty((M, B, S), dtype=bool)
    bwd = np.empty((M, B, S), dtype=bool)
    unknown = []
    for w0 in range(0, W, B):
        nb = min(B, W - w0)
        xb = x[w0 * S : (w0 + nb) * S + 1]
        d, e = dist[:, : nb * S], tmp[:, : nb * S]
        # 1-norm of the steps, summed within each window: d3[i, w, s] = path length of agent i
        # from anchor w to sample w*S + s + 1
        np.subtract(xb[1:, :, 0].T, xb[:-1, :, 0].T, out=d)
        np.abs(d, out=d)
        for k in range(1, n):
            np.subtract(xb[1:, :, k].T, xb[:-1, :, k].T, out=e)
            np.abs(e, out=e)
            d += e
        d3 = d.reshape(M, nb, S)
        np.cumsum(d3, axis=2, out=d3)
        f3, b3, e3 = fwd[:, :nb], bwd[:, :nb], e.reshape(M, nb, S)
        np.less_equal(d3, thr[:, w0 : w0 + nb, None], out=f3)
        np.subtract(d3[:, :, -1:], thr[:, w0 + 1 : w0 + nb + 1, None], out=e3)
        np.greater_equal(d3, e3, out=b3)
        body = rT[:, w0 * S + 1 : (w0 + nb) * S + 1].reshape(M, nb, S)
        body[...] = -2
        np.copyto(body, c[:, w0 + 1 : w0 + nb + 1, None], where=b3)
        np.copyto(body, c[:, w0 : w0 + nb, None], where=f3)
        np.logical_or(f3, b3, out=f3)
        ai, wi, si = np.nonzero(~f3)
        if ai.size:
            unknown.append(((w0 + wi) * S + si + 1, ai, w0 + wi))
    r = rT.T
    r[: W * S + 1 : S] = c.T
    r[W * S + 1 :] = -2  # the tail after the last anchor
    r[0] = partition.locate(x[0], tol=tol)  # the lowest-index region
    ia, wa = np.nonzero(c[:, 1:] == -2)  # anchors without a robust region
    tail = np.arange(W * S + 1, T)
    rest_k = [(wa + 1) * S, np.repeat(tail, M)]
    rest_i = [ia, np.tile(np.arange(M), tail.size)]
    if unknown:
        k, i, w = (np.concatenate(v) for v in zip(*unknown, strict=True))
        pts = x[k, i]
        for nxt in (0, 1):  # the two anchors' regions first
            cand = c[i, w + nxt]
            ok = cand >= 0
            hit = np.zeros(k.size, dtype=bool)
            hit[ok] = loc.depth_in(pts[ok], cand[ok]) >= -tol + loc.margin
            r[k[hit], i[hit]] = cand[hit]
            k, i, w, pts = k[~hit], i[~hit], w[~hit], pts[~hit]
        rest_k.append(k)
        rest_i.append(i)
    k, i = np.concatenate(rest_k), np.concatenate(rest_i)  # the rest (and the tail) in full
    if k.size:
        r[k, i] = loc.locate(x[k, i])
    return r


def _hysteresis(locator, pts: np.ndarray, r: np.ndarray, prev0: int) -> np.ndarray:
    """Apply the facet rule along one agent's samples.

    ``r`` holds, for every sample, *some* region containing it (or -1); the result ``s``
    satisfies ``s[k] = locate(pts[k], previous=s[k-1])`` and ``s[0] = locate(pts[0], prev0)``.
    A sample whose region equals its predecessor's is already settled (that region holds it),
    so only switching samples are evaluated, and a change is propagated forward.
    ``locator`` is the partition or a :class:`_Locator` of it (same results).
    """
    r = r.copy()
    T = r.shape[0]
    if prev0 >= 0:
        r[0] = locator.locate(pts[:1], previous=np.array([prev0]))[0]
    cand = np.nonzero(r[1:] != r[:-1])[0] + 1
    while cand.size:
        new = np.asarray(locator.locate(pts[cand], previous=r[cand - 1]), dtype=np.int64)
        moved = new != r[cand]
        changed = cand[moved]
        r[changed] = new[moved]
        nxt = changed + 1
        nxt = nxt[nxt < T]
        cand = nxt[r[nxt] != r[nxt - 1]]
    return r


def _continuous(rollout: Rollout, wts: tuple[WTS, ...], partition) -> DiscretePath:
    t, x = rollout.t, np.ascontiguousarray(rollout.x, dtype=np.float64)
    T, M, n = x.shape
    if n != partition.dim:
        raise RolloutError(
            f"states have dimension {n}, the scenario's workspace has dimension {partition.dim}",
            file=rollout.file,
            line=rollout.line_of(0),
            field="x",
        )
    loc = _Locator(partition, x, FACET_TOL)
    first = _locate_all(partition, x, FACET_TOL, loc)
    r = np.empty_like(first)
    for i in range(M):
        r[:, i] = _hysteresis(loc, x[:, i], first[:, i], -1)
    outside = r < 0
    if outside.any():
        k, i = np.argwhere(outside)[0]
        raise RolloutError(
            f"agent {rollout.agents[i]!r} leaves the workspace at sample {k} "
            f"(t = {t[k]:g}, x = {np.round(x[k, i], 6).tolist()}): the log is not a run of "
            "the abstraction",
            file=rollout.file,
            line=rollout.line_of(int(k)),
            field=f"x[{i}]",
        )
    K = rollout.loop
    if K is None:
        ext_r, ext_idx, ext_t = r, np.arange(T), t
        period = None
    else:
        # second lap: sample K follows sample T-1
        lap = np.empty((T - K, M), dtype=np.int64)
        for i in range(M):
            prev = int(r[T - 1, i])
            for _ in range(3):
                lap[:, i] = _hysteresis(loc, x[K:, i], r[K:, i], prev)
                if lap[-1, i] == prev:
                    break
                prev = int(lap[-1, i])
            else:
                raise RolloutError(
                    f"agent {rollout.agents[i]!r}: the loop part never settles in one region "
                    "(it stays on a shared facet); the region sequence of the lasso is ambiguous",
                    file=rollout.file,
                    line=rollout.line_of(K),
                    field="loop",
                )
        period = float(t[T - 1] + rollout.dt - t[K])
        ext_r = np.concatenate([r, lap])
        ext_idx = np.concatenate([np.arange(T), np.arange(K, T)])
        ext_t = np.concatenate([t, t[K:] + period])
    switch = np.ones(ext_r.shape[0], dtype=bool)
    np.not_equal(ext_r[1:, 0], ext_r[:-1, 0], out=switch[1:])
    for i in range(1, M):  # an `any` over the short agent axis, column by column
        switch[1:] |= ext_r[1:, i] != ext_r[:-1, i]
    pos = np.nonzero(switch)[0]
    first_lap = pos[pos < T]
    states, record, time = ext_r[pos], ext_idx[pos], ext_t[pos]
    before = np.where(pos > 0, ext_idx[np.maximum(pos - 1, 0)], -1)
    closing_before = None
    stutter = False
    if K is None:
        loop = None
    else:
        cyc = pos[pos >= T]
        n0 = first_lap.shape[0]
        if cyc.size == 0:  # the system remains in one global state forever
            loop, stutter = n0 - 1, True
            states, record, time, before = states[:n0], record[:n0], time[:n0], before[:n0]
        else:
            closing_before = int(ext_idx[cyc[0] - 1])
            if cyc.size <= n0 and np.array_equal(ext_r[cyc], states[n0 - cyc.size : n0]):
                loop = n0 - cyc.size  # the first lap already is the cycle
                states, record, time, before = states[:n0], record[:n0], time[:n0], before[:n0]
            else:
                loop = n0
    path = DiscretePath(states, loop, stutter, time, record, period, (), before, closing_before)
    _check_run(path, rollout, wts, adjacency=_adjacency(partition, len(wts[0].states)))
    return path


def _adjacency(partition, p: int) -> np.ndarray:
    """Boolean ``(p, p)`` matrix: equal or adjacent regions (a move the partition allows)."""
    adj = np.eye(p, dtype=bool)
    for i, j in partition.adjacency:
        adj[i, j] = adj[j, i] = True
    return adj


# ----------------------------------------------------------------------------------------------
# is it a run of the gWTS?


def _check_run(
    path: DiscretePath, rollout: Rollout, wts: tuple[WTS, ...], adjacency: np.ndarray | None
) -> None:
    S = path.states
    N, M = S.shape
    names = wts[0].states
    agents = rollout.agents
    for i, w in enumerate(wts):
        if int(S[0, i]) not in w.initial:
            raise RolloutError(
                f"agent {agents[i]!r} starts in region {names[S[0, i]]!r}, which is not one of "
                f"its initial regions ({', '.join(names[q] for q in w.initial)})",
                file=rollout.file,
                line=rollout.line_of(int(path.record[0])),
                field=_field(rollout, i),
            )
    src, dst = S[:-1], S[1:]
    closing = path.loop is not None and not path.stutter
    if closing:
        src = np.vstack([src, S[-1:]])
        dst = np.vstack([dst, S[path.loop : path.loop + 1]])
    if src.shape[0] == 0:
        return
    feas = transition_matrices(wts)
    bad_feas = np.stack([~feas[i][src[:, i], dst[:, i]] for i in range(M)], axis=1)
    bad_jump = np.zeros_like(bad_feas) if adjacency is None else ~adjacency[src, dst]  # (steps, M)
    bad = bad_feas | bad_jump
    if not bad.any():
        return
    step, i = (int(v) for v in np.argwhere(bad)[0])
    a, b = int(src[step, i]), int(dst[step, i])
    to_pos = step + 1 if step + 1 < N else path.loop
    rec = int(path.record[to_pos])
    before = int(path.before[to_pos]) if step + 1 < N else int(path.closing_before)
    if rollout.kind == "continuous":
        where = (
            f"between samples {before} and {rec} (lines {rollout.line_of(before)} and "
            f"{rollout.line_of(rec)})"
            if rollout.lines is not None
            else f"between samples {before} and {rec}"
        )
    else:
        where = f"from record {before} to record {rec}"
    if bad_jump[step, i]:
        what = f"jumps from region {names[a]!r} to the non-adjacent region {names[b]!r}"
    elif a == b:
        what = (
            f"stays in region {names[a]!r} while another agent switches, but {names[a]} -> "
            f"{names[a]} (self-loop) is not a transition of its WTS"
        )
    else:
        reason = wts[i].rejected_reason(a, b)
        why = f" (rejected: {reason})" if reason else ""
        what = f"moves {names[a]} -> {names[b]}, which is not a feasible transition{why}"
    closing_note = " (the step closing the lasso)" if step + 1 >= N else ""
    raise RolloutError(
        f"agent {agents[i]!r} {what} {where}{closing_note}: the log is not a run of the "
        "abstraction",
        file=rollout.file,
        line=rollout.line_of(rec),
        field=_field(rollout, i),
    )


def _field(rollout: Rollout, i: int) -> str:
    return f"q[{i}]" if rollout.kind == "discrete" else f"x[{i}]"
