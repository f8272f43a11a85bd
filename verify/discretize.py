"""From a logged rollout to a global path of the gWTS (paper Definition 4).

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
system remains in one global state forever, which Definition 4 turns into its indefinite
repetition (``stutter``, see :class:`DiscretePath`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from secmarl.errors import RolloutError
from secmarl.partition import FACET_TOL
from secmarl.wts import WTS

from .rollout import Rollout

__all__ = ["DiscretePath", "discretize", "transition_matrices", "apply_semantics"]

_CHUNK = 1 << 17  # points per locate() call (bounds the temporary membership arrays)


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
        The cycle is the single state ``states[-1]`` repeated by the convention of Definition 4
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
    """The global path of ``rollout`` in the scenario's gWTS (Definition 4).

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
        from secmarl.partition import partition_of

        partition = partition_of(scenario)
    return _continuous(rollout, wts, partition)


def apply_semantics(path: DiscretePath, semantics: str) -> tuple[DiscretePath, str]:
    """Close a finite path for ``semantics`` (``"stutter"`` or ``"finite"``).

    Returns the path and the semantics actually used: ``"lasso"`` for lasso logs (exact; the
    option does not apply), ``"stutter"`` (the last global state repeats forever, Definition
    4's convention: ``loop = N - 1`` with ``stutter = True``) or ``"finite"`` (``loop = None``).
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


_STRIDE = 32  # samples between full point locations in the first pass


def _locate_all(partition, x: np.ndarray, tol: float = FACET_TOL) -> np.ndarray:
    """For every point of ``x`` (shape (T, M, n)) *a* region holding it, or -1 outside all.

    Sample 0 gets ``partition.locate`` (the lowest-index region).  The others exploit that an
    agent stays in one region for many samples: the samples are cut into windows of
    ``_STRIDE``, the first sample of every window is located in full, every sample is then
    tested against the region of its window's first sample, then of the next window's (one
    region's facets instead of all, one matrix product per region), and only the samples
    failing both tests are located in full.  The facet rule is applied afterwards by
    :func:`_hysteresis`, which needs just this.
    """
    T, M, n = x.shape
    S = _STRIDE
    W = -(-T // S)  # windows of S samples per agent; window w starts at a located sample
    pad = np.concatenate([x, np.repeat(x[-1:], W * S - T, axis=0)])  # (W*S, M, n)
    X = np.ascontiguousarray(pad.transpose(1, 0, 2)).reshape(M * W, S, n)
    coarse = np.asarray(partition.locate(X[:, 0]), dtype=np.int64).reshape(M, W)
    nxt = np.concatenate([coarse[:, 1:], coarse[:, -1:]], axis=1).reshape(-1)
    res = np.full((M * W, S), -1, dtype=np.int32)

    def inside(j: int, w: np.ndarray) -> np.ndarray:
        reg = partition.regions[j]
        d = X[w] @ reg.A.T - reg.b  # (len(w), S, k) facet violations
        worst = d[..., 0]
        for f in range(1, d.shape[2]):  # a max over a short axis, without ufunc.reduce
            worst = np.maximum(worst, d[..., f])
        return worst <= tol

    g0 = coarse.reshape(-1)
    step = max(1, _CHUNK // S)
    for j in np.unique(g0[g0 >= 0]).tolist():  # each window against its first sample's region
        sel = np.nonzero(g0 == j)[0]
        for s in range(0, sel.size, step):
            w = sel[s : s + step]
            res[w] = np.where(inside(j, w), j, -1)
    open_ = np.nonzero((res < 0).any(axis=1) & (nxt >= 0))[0]
    for j in np.unique(nxt[open_]).tolist():  # the rest against the next window's region
        w = open_[nxt[open_] == j]
        sub = res[w]
        sub[(sub < 0) & inside(j, w)] = j
        res[w] = sub
    r = res.reshape(M, W * S)[:, :T].T.astype(np.int64)  # (T, M)
    miss = np.argwhere(r < 0)
    if miss.size:
        r[miss[:, 0], miss[:, 1]] = partition.locate(x[miss[:, 0], miss[:, 1]])
    r[0] = partition.locate(x[0])
    out = r
    return out


def _hysteresis(partition, pts: np.ndarray, r: np.ndarray, prev0: int) -> np.ndarray:
    """Apply the facet rule along one agent's samples.

    ``r`` holds, for every sample, *some* region containing it (or -1); the result ``s``
    satisfies ``s[k] = locate(pts[k], previous=s[k-1])`` and ``s[0] = locate(pts[0], prev0)``.
    A sample whose region equals its predecessor's is already settled (that region holds it),
    so only switching samples are evaluated, and a change is propagated forward.
    """
    r = r.copy()
    T = r.shape[0]
    if prev0 >= 0:
        r[0] = partition.locate(pts[:1], previous=np.array([prev0]))[0]
    cand = np.nonzero(r[1:] != r[:-1])[0] + 1
    while cand.size:
        new = np.asarray(partition.locate(pts[cand], previous=r[cand - 1]), dtype=np.int64)
        moved = new != r[cand]
        changed = cand[moved]
        r[changed] = new[moved]
        nxt = changed + 1
        nxt = nxt[nxt < T]
        cand = nxt[r[nxt] != r[nxt - 1]]
    return r


def _continuous(rollout: Rollout, wts: tuple[WTS, ...], partition) -> DiscretePath:
    t, x = rollout.t, rollout.x
    T, M, n = x.shape
    if n != partition.dim:
        raise RolloutError(
            f"states have dimension {n}, the scenario's workspace has dimension {partition.dim}",
            file=rollout.file,
            line=rollout.line_of(0),
            field="x",
        )
    first = _locate_all(partition, x)
    r = np.empty_like(first)
    for i in range(M):
        r[:, i] = _hysteresis(partition, x[:, i], first[:, i], -1)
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
                lap[:, i] = _hysteresis(partition, x[K:, i], r[K:, i], prev)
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
    switch = np.concatenate([[True], np.any(ext_r[1:] != ext_r[:-1], axis=1)])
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
