"""The continuous trajectory of a plan (Algorithm 1, line 11).

Every discrete step ``q -> q'`` of a plan is realised, per agent, by the QP segment of its local
transition ``(q^i, q^{i'})`` (:meth:`secmarl.abstraction.wts.WTS.segment`: sampled states and
zero-order-hold
inputs from one centroid to the next).  The trajectory concatenates the segments of the prefix
steps (``prefix[0] -> ... -> prefix[-1] -> suffix[0]``) and of ``laps`` laps of the suffix
(``suffix[0] -> ... -> suffix[-1] -> suffix[0]``), for the real agents and -- with Type-A -- the
copy agents.  The paper's centralized QP separates into these per-agent QPs (no coupling), so
this is the centralized solution.

Sampling: consecutive segments share their end point, which is kept once; ``u[k]`` is held on
``[t[k], t[k+1])``; the very last end point (the start of the lap again) is dropped, so ``loop``
is the sample execution jumps back to after the last sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from secmarl.abstraction.wts import WTS
from secmarl.errors import InputError

__all__ = ["Trajectory", "plan_trajectory"]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Sampled continuous trajectory of a plan.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Sample times, starting at 0.
    x : ndarray, shape (T, M, n)
        Real agents' states.
    u : ndarray, shape (T, M, m)
        Real agents' inputs, ``u[k]`` held on ``[t[k], t[k+1])``.
    loop : int or None
        Sample where the suffix lap starts (execution continues there after the last sample).
    copy_x : ndarray, shape (T, M, n), or None
        Copy agents' states (Type-A plans).
    step_index : ndarray of int, shape (T,)
        Index into ``prefix + suffix`` of the plan step (source state) each sample belongs to.
    copy_u : ndarray, shape (T, M, m), or None
        Copy agents' inputs.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    loop: int | None
    copy_x: np.ndarray | None
    step_index: np.ndarray
    copy_u: np.ndarray | None = None


def _steps(plan, laps: int) -> list[tuple[int, int]]:
    """``(source index, target index)`` into ``prefix + suffix`` for every transition."""
    k, n = len(plan.prefix), len(plan.prefix) + len(plan.suffix)
    out = [(i, i + 1) for i in range(k)]  # prefix steps, the last one into suffix[0]
    for _ in range(laps):
        out += [(i, i + 1 if i + 1 < n else k) for i in range(k, n)]
    return out


def _stack(seq, steps, wts: Sequence[WTS], who: str):
    xs, us = [], []
    for a, b in steps:
        qa, qb = seq[a], seq[b]
        xm, um = [], []
        for i, w in enumerate(wts):
            if not w.has_transition(qa[i], qb[i]):
                raise InputError(
                    f"{who} step {a}: {w.states[qa[i]]} -> {w.states[qb[i]]} is not a "
                    f"transition of agent {w.agent}",
                    field="plan",
                )
            seg = w.segment(qa[i], qb[i])
            if seg is None:
                raise InputError(
                    "the scenario is abstract: its transitions carry no QP segment, so a plan "
                    "has no continuous trajectory",
                    field="plan",
                )
            xm.append(seg.x[:-1])
            um.append(seg.u)
        xs.append(np.stack(xm, axis=1))
        us.append(np.stack(um, axis=1))
    return xs, us


def plan_trajectory(plan, wts, *, laps: int = 1) -> Trajectory:
    """Concatenate the QP segments of a plan's prefix and ``laps`` laps of its suffix.

    Parameters
    ----------
    plan : Plan
        From :func:`secmarl.plan.plan` (geometric scenario).
    wts : sequence of WTS, or Scenario, path or packaged name
        The agents' WTSs the plan was computed on (they carry the segments), or the scenario
        (its WTSs are built with :func:`secmarl.abstraction.build_wts`, cached per object).
    laps : int
        Number of suffix laps (>= 1).

    Returns
    -------
    Trajectory

    Raises
    ------
    InputError
        Abstract scenario (no segments), a step that is no transition, ``laps < 1``.
    """
    if laps < 1:
        raise InputError(f"must be >= 1, not {laps}", field="laps")
    if not (
        isinstance(wts, Sequence)
        and not isinstance(wts, str)
        and all(isinstance(w, WTS) for w in wts)
    ):
        from secmarl.abstraction import build_wts

        wts = build_wts(wts)
    steps = _steps(plan, laps)
    real = list(plan.prefix) + list(plan.suffix)
    xs, us = _stack(real, steps, wts, "real")
    per = xs[0].shape[0]
    times, start = [], 0.0
    for a, b in steps:
        seg = wts[0].segment(real[a][0], real[b][0])
        times.append(seg.t[:-1] + start)
        start += float(seg.t[-1])
    t = np.concatenate(times)
    step_index = np.repeat(np.array([a for a, _ in steps], dtype=np.int64), per)
    copy_x = copy_u = None
    if plan.copy_prefix is not None and plan.copy_suffix is not None:
        cseq = list(plan.copy_prefix) + list(plan.copy_suffix)
        cx, cu = _stack(cseq, steps, wts, "copy")
        copy_x, copy_u = np.concatenate(cx), np.concatenate(cu)
    return Trajectory(
        t=t,
        x=np.concatenate(xs),
        u=np.concatenate(us),
        loop=len(plan.prefix) * per,
        copy_x=copy_x,
        step_index=step_index,
        copy_u=copy_u,
    )
