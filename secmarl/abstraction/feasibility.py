"""Transition feasibility: the paper's sampled-data CBF QP (Sec. 4.2, Problem 2, Lemma 3, Rem. 3-4).

For one agent ``x' = A x + B u + b`` and one candidate transition ``(q, q')`` (adjacent regions, or
a self-loop ``q = q'``) the QP finds inputs ``u_0 .. u_{N-1}`` held constant on
``[k dt, (k+1) dt)`` (zero-order hold), ``dt = t_f / N``, such that

* the states follow the *exact* ZOH discretisation ``x_{k+1} = Ad x_k + Bd u_k + cd``
  (matrix exponential of the augmented matrix, :func:`zoh`), so a QP trajectory is the
  trajectory the environment produces;
* ``x_0`` and ``x_N`` are the centroids of ``q`` and ``q'``; ``u_min <= u_k <= u_max``;
* ``x_{k_c}`` lies on the exit facet ``h_c(x) = 0``, ``k_c = round(crossing * N)``;
* on every facet ``j`` of ``q`` for ``k < k_c`` (of ``q'`` for ``k >= k_c``) the discrete-time
  CBF condition ``h_j(x_{k+1}) - eps >= (1 - gamma dt) (h_j(x_k) - eps)`` holds (the sampled
  form of the paper's ``p_j^T (A x + B u + b) >= -gamma (h_j(x) - eps)``), except on the exit
  facet of ``q``, where a CBF would forbid reaching ``h_c = 0``; there the plain state constraint
  below and a transversality condition at ``t_c`` are used instead;
* sampled-data closure: every sample satisfies ``h_j(x_k) >= delta`` with
  ``delta = D dt^2 / 8``, where ``D`` bounds ``|p^T x''(t)|``; together with the slope conditions
  ``|dh_c/dt| >= D dt / 2`` on both sides of ``t_c`` this proves the continuous trajectory stays
  in ``q`` on ``[0, t_c]`` and in ``q'`` on ``[t_c, t_f]`` (``docs/feasibility.md``).

The objective is ``sum_k |u_k|^2 dt``.  The paper's centralized QP over real and copy agents has
no coupling, so it separates; :func:`solve_centralized` stacks the moves into one piqp problem
(tests check it equals the sum of the per-agent optima).

Examples
--------
>>> from secmarl.scenario import load_scenario
>>> from secmarl.geometry.partition import partition_of
>>> sc = load_scenario("two_drones")
>>> part = partition_of(sc)
>>> res = solve_transition(sc, part, 0, sc.region_index("q4"), sc.region_index("q6"))
>>> res.feasible, res.segment.crossing_index == sc.control.crossing_index
(True, True)
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import piqp
import scipy.sparse as sp
from scipy.linalg import expm

from secmarl.abstraction.wts import Segment
from secmarl.errors import BudgetExceededError, SolverError
from secmarl.geometry import Partition
from secmarl.scenario import Agent, Control, Scenario
from secmarl.util.budget import check_time

__all__ = [
    "WEIGHT_FLOOR",
    "LocalResult",
    "CentralizedResult",
    "TransitionQP",
    "transition_qp",
    "zoh",
    "simulate",
    "curvature_bound",
    "solve_transition",
    "agent_transitions",
    "candidates",
    "solve_centralized",
]

WEIGHT_FLOOR = 1e-3
"""Smallest transition weight: keeps self-loops (zero distance, possibly zero energy) positive."""

_CHECK_TOL = 1e-6

#: Largest transition QP, in constraint nonzeros (estimated before it is built): else exit 2.
MAX_QP_NONZEROS = 5_000_000  # about 1 GB with piqp (measured: 60 MB at 256k)
#: Largest dense re-simulation map (entries, 32 MB); longer horizons re-simulate step by step.
DENSE_RESIMULATION = 1 << 22


# ---------------------------------------------------------------------------------- dynamics
def zoh(A: np.ndarray, B: np.ndarray, b: np.ndarray, dt: float):
    """Exact zero-order-hold discretisation of ``x' = A x + B u + b`` over ``dt``.

    Returns ``(Ad, Bd, cd)`` with ``x(t + dt) = Ad x(t) + Bd u + cd`` for constant ``u``,
    from the matrix exponential of ``[[A, B, b], [0, 0, 0]] dt``.

    Examples
    --------
    >>> Ad, Bd, cd = zoh(np.zeros((1, 1)), np.ones((1, 1)), np.array([0.5]), 2.0)
    >>> Ad.item(), Bd.item(), cd.item()
    (1.0, 2.0, 1.0)
    """
    n, m = B.shape
    M = np.zeros((n + m + 1, n + m + 1))
    M[:n, :n] = A
    M[:n, n : n + m] = B
    M[:n, -1] = b
    E = expm(M * dt)
    return E[:n, :n], E[:n, n : n + m], E[:n, -1]


def simulate(A, B, b, x0, u, dt: float, substeps: int = 1):
    """Exact ZOH simulation; returns states at ``substeps`` points per input interval.

    Parameters
    ----------
    u : ndarray, shape (N, m)
        Inputs held on each interval of length ``dt``.

    Returns
    -------
    ndarray, shape (N * substeps + 1, n)
    """
    Ad, Bd, cd = zoh(
        np.asarray(A, float), np.asarray(B, float), np.asarray(b, float), dt / substeps
    )
    x = np.asarray(x0, dtype=float).copy()
    out = [x]
    for uk in np.asarray(u, dtype=float):
        drive = Bd @ uk + cd
        for _ in range(substeps):
            x = Ad @ x + drive
            out.append(x)
    return np.array(out)


def curvature_bound(agent: Agent, workspace_vertices: np.ndarray, dt: float) -> float:
    """``D`` with ``|p^T x''(t)| <= D`` for unit ``p`` on any sampling interval.

    With ``u`` constant, ``x'' = A x'`` and ``|x'(t)| <= |x'(t_k)| e^{|A| dt}`` (Gronwall), where
    ``x(t_k)`` is a sample, hence in the workspace; ``|x'(t_k)|`` is maximal at a vertex of
    workspace x input box (a convex function on a polytope).
    """
    A, B, b = agent.A, agent.B, agent.b
    normA = float(np.linalg.norm(A, 2))
    if normA == 0.0:
        return 0.0
    m = B.shape[1]
    corners = (
        np.array(
            np.meshgrid(
                *[(lo, hi) for lo, hi in zip(agent.u_min, agent.u_max, strict=True)], indexing="ij"
            )
        )
        .reshape(m, -1)
        .T
    )
    vel = workspace_vertices @ A.T + b  # (v, n)
    speeds = np.linalg.norm(vel[:, None, :] + (corners @ B.T)[None, :, :], axis=2)
    return normA * float(speeds.max()) * float(np.exp(normA * dt))


# ---------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class LocalResult:
    """Outcome of one local QP (one agent, one candidate transition)."""

    source: int
    target: int
    feasible: bool
    cost: float  # QP objective sum |u|^2 dt (nan if infeasible)
    weight: float  # WTS weight per control.weight (nan if infeasible)
    segment: Segment | None
    reason: str  # "" if feasible


@dataclass(frozen=True)
class CentralizedResult:
    """Outcome of the stacked QP of :func:`solve_centralized`."""

    feasible: bool
    cost: float
    segments: tuple[Segment | None, ...]
    status: str


@dataclass(frozen=True)
class _QPData:
    P: sp.csc_matrix
    c: np.ndarray
    Aeq: sp.csc_matrix
    beq: np.ndarray
    G: sp.csc_matrix
    hu: np.ndarray
    xl: np.ndarray
    xu: np.ndarray


# ---------------------------------------------------------------------------------- the QP
class TransitionQP:
    """The local QPs of one agent's dynamics on one partition (matrices built once, reused).

    Parameters
    ----------
    partition, agent, control
        The workspace partition, the agent (dynamics and input box) and ``[control]``.
    exit_facet : {"state", "cbf"}
        Treatment of the exit facet of ``q`` on ``[0, t_c]``: ``"state"`` (default) imposes
        ``h_c(x_k) >= delta`` plus the transversality condition; ``"cbf"`` imposes the paper's
        shifted CBF literally, which keeps ``h_c >= eps`` and so makes every crossing
        infeasible (kept to demonstrate that, see ``docs/feasibility.md``).
    """

    def __init__(
        self, partition: Partition, agent: Agent, control: Control, exit_facet: str = "state"
    ) -> None:
        if exit_facet not in ("state", "cbf"):
            raise ValueError(f"exit_facet must be 'state' or 'cbf', got {exit_facet!r}")
        self.exit_facet = exit_facet
        if agent.A is None:
            raise ValueError("TransitionQP needs a geometric agent (with dynamics)")
        self.partition, self.agent, self.control = partition, agent, control
        A, B = agent.A, agent.B
        self.n, self.m = B.shape
        N = self.N = control.steps
        self.dt = control.dt
        self.kc = control.crossing_index
        self.Ad, self.Bd, self.cd = zoh(A, B, agent.b, self.dt)
        self.D = curvature_bound(agent, partition.workspace.vertices, self.dt)
        self.delta = self.D * self.dt**2 / 8.0
        self.slope = self.D * self.dt / 2.0
        self.decay = 1.0 - control.gamma * self.dt
        n, m = self.n, self.m
        self.nx, self.nz = (N + 1) * n, (N + 1) * n + N * m
        # objective dt * sum |u|^2 = 1/2 z^T P z (diagonal: P is its own upper triangle)
        diag = np.concatenate([np.zeros(self.nx), np.full(N * m, 2.0 * self.dt)])
        self.P = sp.diags(diag, format="csc")
        # equalities: dynamics x_{k+1} - Ad x_k - Bd u_k = cd (N n rows), x_0 (n), x_N (n)
        eq = _Rows()
        k = np.repeat(np.arange(N), n)  # row -> step
        r = np.tile(np.arange(n), N)  # row -> component
        cols = np.concatenate(
            [
                ((k + 1) * n + r)[:, None],
                k[:, None] * n + np.arange(n),
                self.nx + k[:, None] * m + np.arange(m),
            ],
            axis=1,
        )
        vals = np.concatenate([np.ones((N * n, 1)), -self.Ad[r], -self.Bd[r]], axis=1)
        eq.add(cols, vals)
        eq.add(np.arange(n)[:, None], np.ones((n, 1)))
        eq.add(N * n + np.arange(n)[:, None], np.ones((n, 1)))
        self._eq = eq
        self._beq_dyn = np.tile(self.cd, N)
        self.xl = np.concatenate([np.full(self.nx, -np.inf), np.tile(agent.u_min, N)])
        self.xu = np.concatenate([np.full(self.nx, np.inf), np.tile(agent.u_max, N)])
        self.t = np.linspace(0.0, control.horizon, N + 1)
        self._built: dict[tuple[int, int], _QPData] = {}
        self._Gamma = None  # long horizons: re-simulated step by step (Gamma is O(N^2))
        if (N + 1) * n * N * m > DENSE_RESIMULATION:
            return
        # exact re-simulation as one affine map: x = Phi x_0 + Gamma vec(u) + C
        Phi = np.zeros((N + 1, n, n))
        Gamma = np.zeros((N + 1, n, N * m))
        C = np.zeros((N + 1, n))
        Phi[0] = np.eye(n)
        for k in range(1, N + 1):
            Phi[k] = self.Ad @ Phi[k - 1]
            Gamma[k] = self.Ad @ Gamma[k - 1]
            Gamma[k, :, (k - 1) * m : k * m] = self.Bd
            C[k] = self.Ad @ C[k - 1] + self.cd
        self._Phi = Phi.reshape((N + 1) * n, n)
        self._Gamma = Gamma.reshape((N + 1) * n, N * m)
        self._C = C.reshape(-1)

    # -------------------------------------------------------------- building
    def build(self, source: int, target: int) -> _QPData:
        """The QP matrices of the candidate ``source -> target`` (built once, then reused)."""
        data = self._built.get((source, target))
        if data is None:
            self._check_size(source, target)
            data = self._built[(source, target)] = self._build(source, target)
        return data

    def _check_size(self, source: int, target: int) -> None:
        """Refuse, before allocating, a QP with more than :data:`MAX_QP_NONZEROS` nonzeros."""
        regions = self.partition.regions
        facets = regions[source].n_facets + regions[target].n_facets
        n, m, N = self.n, self.m, self.N
        nnz = N * n * (1 + n + m) + 3 * n * (N + 1) * facets  # dynamics + facet constraints
        if nnz > MAX_QP_NONZEROS:
            raise BudgetExceededError(
                f"the QP of transition {source} -> {target} (region indices) would have about "
                f"{nnz} nonzeros ({N} steps, state dimension {n}, {facets} facets), above the "
                f"limit of {MAX_QP_NONZEROS}; lower control.steps",
                stage="abstraction",
                field="control.steps",
            )

    def _build(self, source: int, target: int) -> _QPData:
        regions = self.partition.regions
        q, q2 = regions[source], regions[target]
        N, n, m = self.N, self.n, self.m
        loop = source == target
        eps, delta = self.control.epsilon, self.delta
        G = _Rows()
        beq = [self._beq_dyn, q.centroid, q2.centroid]
        eq = self._eq
        if loop:
            self._plain(G, q.A, q.b, np.arange(0, N + 1), delta)
            self._cbf(G, q.A, q.b, np.arange(0, N), eps)
        else:
            kc = self.kc
            jc = self.partition.shared_facet(source, target)
            keep = np.arange(q.n_facets) != jc
            # region q on [0, t_c]: exit facet by a plain state constraint, the others by CBF
            self._plain(G, q.A[keep], q.b[keep], np.arange(0, kc + 1), delta)
            self._plain(G, q.A[jc : jc + 1], q.b[jc : jc + 1], np.arange(0, kc), delta)
            cbf = slice(None) if self.exit_facet == "cbf" else keep
            self._cbf(G, q.A[cbf], q.b[cbf], np.arange(0, kc), eps)
            # region q' on [t_c, t_f]: every facet by CBF (the entry facet starts at h = 0)
            je = self.partition.shared_facet(target, source)
            keep2 = np.arange(q2.n_facets) != je
            self._plain(G, q2.A[keep2], q2.b[keep2], np.arange(kc, N + 1), delta)
            self._plain(G, q2.A[je : je + 1], q2.b[je : je + 1], np.arange(kc + 1, N + 1), delta)
            self._cbf(G, q2.A, q2.b, np.arange(kc, N), eps)
            # crossing: h_c(x_kc) = 0, and transversal crossing on both sides of t_c:
            # a^T (A x_kc + B u_ku + b) >= slope for ku = kc - 1 and kc
            a = q.A[jc]
            eq = eq.copy()
            eq.add((kc * n + np.arange(n))[None, :], a[None, :])
            beq.append(np.array([q.b[jc]]))
            row = -np.concatenate([a @ self.agent.A, a @ self.agent.B])
            for ku in (kc - 1, kc):
                G.add(
                    np.concatenate([kc * n + np.arange(n), self.nx + ku * m + np.arange(m)])[
                        None, :
                    ],
                    row[None, :],
                    np.array([a @ self.agent.b - self.slope]),
                )
        return _QPData(
            self.P,
            np.zeros(self.nz),
            eq.matrix(self.nz),
            np.concatenate(beq),
            G.matrix(self.nz),
            G.rhs(),
            self.xl,
            self.xu,
        )

    def _plain(self, G: _Rows, A_R, b_R, ks: np.ndarray, lo: float) -> None:
        """``A_R x_k <= b_R - lo`` for every sample ``k`` in ``ks`` (i.e. ``h(x_k) >= lo``)."""
        if len(ks) == 0 or len(A_R) == 0:
            return
        n, J = self.n, len(A_R)
        k = np.repeat(ks, J)
        G.add(k[:, None] * n + np.arange(n), np.tile(A_R, (len(ks), 1)), np.tile(b_R - lo, len(ks)))

    def _cbf(self, G: _Rows, A_R, b_R, ks: np.ndarray, eps: float) -> None:
        """``h(x_{k+1}) - eps >= decay (h(x_k) - eps)`` for ``k`` in ``ks``."""
        if len(ks) == 0 or len(A_R) == 0:
            return
        n, J, c = self.n, len(A_R), self.decay
        k = np.repeat(ks, J)
        cols = np.concatenate(
            [k[:, None] * n + np.arange(n), (k + 1)[:, None] * n + np.arange(n)], axis=1
        )
        A_t = np.tile(A_R, (len(ks), 1))
        G.add(
            cols, np.concatenate([-c * A_t, A_t], axis=1), np.tile((1.0 - c) * (b_R - eps), len(ks))
        )

    # -------------------------------------------------------------- solving
    def solve(self, source: int, target: int) -> LocalResult:
        """Solve the QP of ``source -> target`` and check the solution."""
        q = self.partition.regions[source]
        q2 = self.partition.regions[target]
        need = max(self.control.epsilon, self.delta)
        for r, name in ((q, "source"), (q2, "target")):
            if float(r.h(r.centroid).min()) < need:
                return self._reject(
                    source,
                    target,
                    f"the {name} centroid is closer than epsilon={need:.3g} to a facet",
                )
        data = self.build(source, target)
        ok, x, status = _run_piqp(data)
        if not ok:
            verdict = "infeasible" if "infeasible" in status else "not solved"
            return self._reject(source, target, f"QP {verdict} (piqp: {status})")
        return self._result(source, target, x[self.nx :].reshape(self.N, self.m))

    def _reject(self, source, target, reason) -> LocalResult:
        return LocalResult(source, target, False, float("nan"), float("nan"), None, reason)

    def _result(self, source: int, target: int, u: np.ndarray) -> LocalResult:
        """Re-simulate the clipped inputs exactly and check every constraint of the QP."""
        agent = self.agent
        u = np.clip(u, agent.u_min, agent.u_max)
        q = self.partition.regions[source]
        q2 = self.partition.regions[target]
        x0 = q.centroid
        if self._Gamma is not None:
            x = (self._Phi @ x0 + self._Gamma @ u.ravel() + self._C).reshape(self.N + 1, self.n)
        else:  # step by step: O(N) memory
            x, drive = np.empty((self.N + 1, self.n)), u @ self.Bd.T + self.cd
            for k in range(self.N):
                x[k + 1] = self.Ad @ (x0 if k == 0 else x[k]) + drive[k]
        x[0] = x0
        kc = 0 if source == target else self.kc
        problems = []
        if np.linalg.norm(x[-1] - q2.centroid) > _CHECK_TOL:
            problems.append("end point off the target centroid")
        hq = q.h(x[: (self.N + 1 if source == target else kc + 1)])
        hq2 = q2.h(x[kc:])
        if hq.min() < -_CHECK_TOL or hq2.min() < -_CHECK_TOL:
            problems.append("samples leave the regions")
        if problems:
            return self._reject(
                source, target, "QP solution failed the check: " + ", ".join(problems)
            )
        cost = float(self.dt * np.sum(u**2))
        if self.control.weight == "energy":
            weight = cost
        else:
            weight = float(np.linalg.norm(q2.centroid - q.centroid))
        seg = Segment(t=_ro(self.t.copy()), x=_ro(x), u=_ro(u), cost=cost, crossing_index=kc)
        return LocalResult(source, target, True, cost, max(weight, WEIGHT_FLOOR), seg, "")


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class _Rows:
    """Sparse rows collected block by block (each block: equal nonzeros per row), then CSC."""

    def __init__(self) -> None:
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.counts: list[np.ndarray] = []
        self.rhs_parts: list[np.ndarray] = []

    def add(self, cols: np.ndarray, vals: np.ndarray, rhs: np.ndarray | None = None) -> None:
        self.cols.append(np.asarray(cols, dtype=np.int64).ravel())
        self.vals.append(np.asarray(vals, dtype=float).ravel())
        self.counts.append(np.full(cols.shape[0], cols.shape[1], dtype=np.int64))
        if rhs is not None:
            self.rhs_parts.append(rhs)

    def copy(self) -> _Rows:
        out = _Rows()
        out.cols, out.vals = list(self.cols), list(self.vals)
        out.counts, out.rhs_parts = list(self.counts), list(self.rhs_parts)
        return out

    def rhs(self) -> np.ndarray:
        return np.concatenate(self.rhs_parts) if self.rhs_parts else np.zeros(0)

    def matrix(self, nz: int) -> sp.csc_matrix:
        if not self.counts:
            return sp.csc_matrix((0, nz))
        counts = np.concatenate(self.counts)
        indptr = np.concatenate([[0], np.cumsum(counts)])
        csr = sp.csr_matrix(
            (np.concatenate(self.vals), np.concatenate(self.cols), indptr), shape=(len(counts), nz)
        )
        return csr.tocsc()


def _block_diag(mats: Sequence[sp.csc_matrix]) -> sp.csc_matrix:
    """Block-diagonal stacking of CSC matrices by offsetting their index arrays."""
    rows = np.cumsum([0] + [M.shape[0] for M in mats])
    nnz = np.cumsum([0] + [M.nnz for M in mats])
    data = np.concatenate([M.data for M in mats])
    indices = np.concatenate([M.indices + r for M, r in zip(mats, rows, strict=False)])
    indptr = np.concatenate([[0]] + [M.indptr[1:] + z for M, z in zip(mats, nnz, strict=False)])
    shape = (int(rows[-1]), sum(M.shape[1] for M in mats))
    return sp.csc_matrix((data, indices, indptr), shape=shape)


def _run_piqp(d: _QPData) -> tuple[bool, np.ndarray | None, str]:
    solver = piqp.SparseSolver()
    solver.settings.verbose = False
    solver.settings.max_iter = 400
    solver.setup(d.P, d.c, d.Aeq, d.beq, d.G, np.full(d.G.shape[0], -np.inf), d.hu, d.xl, d.xu)
    status = solver.solve()
    name = getattr(status, "name", str(status)).removeprefix("PIQP_").lower().replace("_", " ")
    if status == piqp.PIQP_SOLVED:
        return True, np.array(solver.result.x), name
    if status in (
        piqp.PIQP_PRIMAL_INFEASIBLE,
        piqp.PIQP_DUAL_INFEASIBLE,
        piqp.PIQP_MAX_ITER_REACHED,
        piqp.PIQP_NUMERICS,
    ):
        return False, None, name
    raise SolverError(f"piqp returned {name}")


# ---------------------------------------------------------------------------------- public
def candidates(partition: Partition) -> list[tuple[int, int]]:
    """Candidate transitions: every self-loop and every ordered pair of adjacent regions."""
    pairs = [(i, i) for i in range(len(partition))]
    for i, j in partition.adjacency:
        pairs += [(i, j), (j, i)]
    return sorted(pairs)


_QP_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def transition_qp(partition: Partition, agent: Agent, control: Control) -> TransitionQP:
    """The :class:`TransitionQP` of ``agent``'s dynamics on ``partition`` (cached)."""
    per_partition = _QP_CACHE.setdefault(partition, {})
    key = (agent.dynamics_key(), control)
    qp = per_partition.get(key)
    if qp is None:
        qp = per_partition[key] = TransitionQP(partition, agent, control)
    return qp


def agent_transitions(scenario: Scenario, partition: Partition, agent: Agent) -> list[LocalResult]:
    """Solve every candidate of ``agent`` (self-loops, adjacent pairs); ``--timeout`` per QP."""
    qp = transition_qp(partition, agent, scenario.control)
    out = []
    for k, (i, j) in enumerate(candidates(partition)):
        check_time("abstraction (transition QPs)", k, "QPs solved")
        out.append(qp.solve(i, j))
    return out


def solve_transition(
    scenario: Scenario, partition: Partition, agent_index: int, source: int, target: int
) -> LocalResult:
    """Solve one local QP (``source == target`` for a self-loop, else they must be adjacent)."""
    if source != target and not partition.adjacent(source, target):
        raise ValueError(f"regions {source} and {target} are not adjacent")
    qp = transition_qp(partition, scenario.agents[agent_index], scenario.control)
    return qp.solve(source, target)


def solve_centralized(
    scenario: Scenario, partition: Partition, moves: Sequence[tuple[int, int, int]]
) -> CentralizedResult:
    """The paper's centralized QP (Problem 2): all ``moves`` stacked into one piqp problem.

    Parameters
    ----------
    moves
        ``(agent_index, source_region, target_region)`` per real or copy agent.

    Returns
    -------
    CentralizedResult
        ``cost`` is the summed objective ``sum_i sum_k |u_i,k|^2 dt``; the problem has no
        coupling, so it equals the sum of the local optima (``nan`` if infeasible).
    """
    qps: dict[int, TransitionQP] = {}
    datas, owners = [], []
    for agent_index, source, target in moves:
        if source != target and not partition.adjacent(source, target):
            return CentralizedResult(
                False, float("nan"), (), f"regions {source} and {target} are not adjacent"
            )
        if agent_index not in qps:
            qps[agent_index] = transition_qp(
                partition, scenario.agents[agent_index], scenario.control
            )
        datas.append(qps[agent_index].build(source, target))
        owners.append(qps[agent_index])
    if not datas:
        return CentralizedResult(True, 0.0, (), "solved")
    stacked = _QPData(
        _block_diag([d.P for d in datas]),
        np.concatenate([d.c for d in datas]),
        _block_diag([d.Aeq for d in datas]),
        np.concatenate([d.beq for d in datas]),
        _block_diag([d.G for d in datas]),
        np.concatenate([d.hu for d in datas]),
        np.concatenate([d.xl for d in datas]),
        np.concatenate([d.xu for d in datas]),
    )
    ok, z, status = _run_piqp(stacked)
    if not ok:
        return CentralizedResult(False, float("nan"), (), status)
    segments, cost, off = [], 0.0, 0
    for (_, source, target), qp in zip(moves, owners, strict=True):
        u = z[off + qp.nx : off + qp.nz].reshape(qp.N, qp.m)
        off += qp.nz
        res = qp._result(source, target, u)
        segments.append(res.segment)
        cost += float(qp.dt * np.sum(np.clip(u, qp.agent.u_min, qp.agent.u_max) ** 2))
    return CentralizedResult(True, cost, tuple(segments), status)
