"""Private helpers of :mod:`secmarl.scenario`: the limits a scenario must respect.

``scenario check`` accepts only what ``plan`` / ``show`` can run: every number has a finite
range (:data:`~secmarl.scenario.fields.MAX_ABS`, and per field below), the state and input
dimensions are small, and the largest array the pipeline builds for one agent (the dense
re-simulation map of the feasibility QP, ``(steps + 1) n x steps m`` floats) must fit in
:data:`MEMORY_BUDGET`; the message gives the estimate.  The accepted ranges are listed in
``docs/scenario-format.md`` ("Limits").

Not part of the public API: import from :mod:`secmarl.scenario`.

Examples
--------
>>> qp_memory_bytes(n=2, m=2, steps=40)
58336
>>> _gib(qp_memory_bytes(n=2, m=2, steps=100_000))
'298 GiB'
"""

from __future__ import annotations

import math

import numpy as np

__all__: list[str] = []  # private module; the names are used by secmarl.scenario

#: Largest ``[control] steps`` (samples per transition QP).
MAX_STEPS = 10_000
#: Largest ``[control] horizon`` in seconds.
MAX_HORIZON = 1e6
#: Largest ``[control] gamma`` and ``epsilon``.
MAX_GAMMA = 1e6
#: Largest state dimension ``n`` (workspace) and input dimension ``m`` (columns of ``B``).
MAX_STATE_DIM = 8
MAX_INPUT_DIM = 8
#: Largest ``||A||_2 * dt``: beyond it ``exp(A dt)`` leaves the float range (or nearly so).
MAX_A_DT = 700.0
#: Memory one agent's feasibility QP may take (bytes): 2 GiB.
MEMORY_BUDGET = 2 * 1024**3


def qp_memory_bytes(n: int, m: int, steps: int) -> int:
    """Bytes of the dense arrays one agent's transition QP builds (``float64``).

    The re-simulation map ``Gamma`` (``(steps + 1) n x steps m``) dominates; ``Phi``, the
    offsets, the bounds and the objective diagonal are added for completeness.
    """
    N = int(steps)
    nx, nu = (N + 1) * n, N * m
    return 8 * (nx * nu + nx * n + nx + 3 * (nx + nu))


def _gib(nbytes: float) -> str:
    gib = nbytes / 1024**3
    return f"{gib:.3g} GiB" if gib < 100 else f"{gib:.0f} GiB"


def check_dynamics_limits(ctx, agents_spec, agents, control, dim) -> None:
    """Dimensions, memory budget and ``exp(A dt)`` range of a geometric scenario's agents.

    ``agents_spec`` are the raw ``[[agents]]`` tables (for the field names); errors are
    recorded on ``ctx`` at the field to change.
    """
    if control is None:
        return
    if dim is not None and dim > MAX_STATE_DIM:
        ctx.error(
            "workspace",
            f"dimension {dim} is above the limit {MAX_STATE_DIM} (the partition checks and the "
            "QP's input-box corners grow exponentially with it)",
        )
        return
    worst = None
    for i, agent in enumerate(agents):
        if agent.B is None:
            continue
        n, m = agent.B.shape
        fld = f"agents[{i}].B" if "B" in agents_spec[i] else "dynamics.B"
        if m > MAX_INPUT_DIM:
            ctx.error(fld, f"{m} input columns, above the limit {MAX_INPUT_DIM}")
            continue
        need = qp_memory_bytes(n, m, control.steps)
        if worst is None or need > worst[0]:
            worst = (need, n, m)
        norm = float(np.linalg.norm(agent.A, 2))
        if norm * control.dt > MAX_A_DT or not math.isfinite(norm):
            fa = f"agents[{i}].A" if "A" in agents_spec[i] else "dynamics.A"
            ctx.error(
                fa,
                f"||A|| * dt = {norm * control.dt:.3g} is above {MAX_A_DT:g}: exp(A dt) "
                "overflows (lower control.horizon or raise control.steps)",
            )
    if worst is not None and worst[0] > MEMORY_BUDGET:
        need, n, m = worst
        ctx.error(
            "control.steps",
            f"steps = {control.steps} needs about {_gib(need)} per agent for the feasibility QP "
            f"(n = {n}, m = {m}; 8 (steps+1) n steps m bytes), above the memory budget "
            f"{_gib(MEMORY_BUDGET)}: lower steps",
        )
