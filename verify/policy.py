"""A logged rollout scored against a randomised secure plan (issue 21, ``verify --policy``).

The randomised plan of ``secmarl plan --opacity THETA`` promises that an intruder who knows
the policy never has a posterior above ``THETA`` that an agent is in a secret region now
(docs/opacity.md).  :func:`score_rollout` replays what that intruder sees along one logged
rollout and computes its exact posterior after every step
(:func:`secmarl.security.posterior.score_observations`, rational arithmetic): the largest
posterior reached, the agent and step where, and whether the rollout left the policy's support
(an observation prefix of probability 0 under the policy, after which the promise says nothing).

**Steps.**  The policy's runs are sequences of plan steps, and every plan step takes one QP
horizon (``control.steps`` samples of the planner, the reference policy and the environment),
self-loop steps included.  So the rollout is read on that clock: the global state of plan step
``s`` is the one of the verifier's discrete path (Definition 7, :func:`~.discretize.discretize`,
with its facet rule and its checks) at record ``s * control.steps``, the step's first sample,
where the plan has every agent at the centroid of its region.  A discrete log (abstract
scenario) has one record per step.  Every move of the abstraction crosses its facet at the same
sample of the step (``control.crossing``), so the observations between those samples carry
nothing more; Definition 7's switching times are not used, since a step in which no agent
switches region is a step of the policy as well.  A lasso log is unrolled until its
observations and the policy are both periodic for two common periods, which covers every
prefix (the argument of docs/opacity.md).

Examples
--------
>>> import os, tempfile
>>> from secmarl.verify import write_discrete_rollout
>>> p = os.path.join(tempfile.mkdtemp(), "run.jsonl")
>>> write_discrete_rollout(p, scenario="example1", agents=["agent1", "agent2"],
...                        states=[["D", "E"], ["E", "B"]], loop=1)
>>> doc = {"policy": [{"probability": 1, "prefix": [["D", "E"]], "suffix": [["E", "B"]]}]}
>>> s = score_rollout(p, None, doc)
>>> s.consistent, s.max_posterior_exact, s.agent
(True, '1/1', 'agent2')
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from fractions import Fraction
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import ArgumentTypeError, PlanFormatError, RolloutError

from .discretize import DiscretePath, discretize
from .rollout import Rollout, read_rollout, rollout_path
from .rollout_checks import check_rollout

__all__ = ["PolicyScore", "score_rollout", "read_policy_document", "MAX_PLAN_BYTES"]

PLAN_FORMAT = "secmarl.plan/1"
#: Largest plan document read (16 MiB), as ``secmarl plan --evaluate`` reads.
MAX_PLAN_BYTES = 16 * 2**20


@dataclass(frozen=True)
class PolicyScore:
    """The policy-aware intruder's record on one rollout (:func:`score_rollout`).

    Attributes
    ----------
    ok : bool
        The rollout stays in the policy's support and its largest posterior is at most
        ``theta`` (without a ``theta`` in the document: it stays in the support).
    theta : float or None
        The document's ``opacity.theta``, the bound the policy promised.
    max_posterior : float
        The largest current-state posterior over the agents and the steps scored (of positive
        probability); ``max_posterior_exact`` the same as a fraction ``"p/q"``.
    agent, step : str or None, int or None
        Where it is first reached (``step``: plan step; ``None`` when no step was scored).
    record : int or None
        The log record of that step's first sample (lasso logs: within the log, wrapped).
    time : float or None
        The time of that sample in the unrolled execution (``None`` without times).
    consistent : bool
        Every step scored has positive probability under the policy.
    left_support_at : int or None
        The first plan step whose observation prefix has probability 0 (posteriors are
        undefined from there on), with ``left_support_record`` its record.
    steps : int
        Plan steps scored; ``samples_per_step`` records per step; ``runs`` runs of the policy.
    posteriors : tuple of tuple of float
        Per scored step of positive probability, the current posterior of every agent.
    visit : tuple of float
        Per agent, the posterior of "has visited a secret" after the last step scored.
    plan : str or None
        The plan document's file.
    switches : bool
        The intruder scored also saw the security game's step flag (the document's
        ``opacity.observe_switches``): runs that switch regions at other steps than the log
        are out of its posterior.
    """

    ok: bool
    theta: float | None
    max_posterior: float
    max_posterior_exact: str
    agent: str | None
    step: int | None
    record: int | None
    time: float | None
    consistent: bool
    left_support_at: int | None
    left_support_record: int | None
    steps: int
    samples_per_step: int
    runs: int
    posteriors: tuple[tuple[float, ...], ...]
    visit: tuple[float, ...]
    agents: tuple[str, ...]
    plan: str | None = None
    switches: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The ``policy`` field of a ``secmarl.verdict/1`` object (``docs/formats.md``)."""
        return {
            "ok": self.ok,
            "plan": self.plan,
            "theta": self.theta,
            "max_posterior": self.max_posterior,
            "max_posterior_exact": self.max_posterior_exact,
            "agent": self.agent,
            "step": self.step,
            "record": self.record,
            "time": self.time,
            "consistent": self.consistent,
            "left_support_at": self.left_support_at,
            "left_support_record": self.left_support_record,
            "steps": self.steps,
            "samples_per_step": self.samples_per_step,
            "runs": self.runs,
            "agents": list(self.agents),
            "posteriors": [list(p) for p in self.posteriors],
            "visit": list(self.visit),
            "switches": self.switches,
        }


def read_policy_document(path: str | os.PathLike) -> dict[str, Any]:
    """Read a ``secmarl.plan/1`` document that carries a ``policy`` (``plan --opacity``).

    Raises
    ------
    PlanFormatError
        Naming the file: unreadable, not a regular file, too large, not JSON, another
        format, or no ``policy`` field (a deterministic plan's document).
    """
    file = os.fspath(path)
    try:
        st = os.stat(file)
    except OSError as err:
        raise PlanFormatError(f"cannot read: {err.strerror}", file=file) from None
    if not Path(file).is_file():
        raise PlanFormatError("not a regular file; give a plan document", file=file)
    if st.st_size > MAX_PLAN_BYTES:
        raise PlanFormatError(f"larger than {MAX_PLAN_BYTES} bytes", file=file)
    try:
        text = Path(file).read_text(encoding="utf-8")
        doc = json.loads(text)
    except OSError as err:
        raise PlanFormatError(f"cannot read: {err.strerror}", file=file) from None
    except UnicodeDecodeError as err:
        raise PlanFormatError(f"not UTF-8 text (byte {err.start})", file=file) from None
    except json.JSONDecodeError as err:
        raise PlanFormatError(f"invalid JSON: {err.msg}", file=file, line=err.lineno) from None
    except (RecursionError, ValueError) as err:
        raise PlanFormatError(f"invalid JSON: {str(err)[:80]}", file=file) from None
    return _check_document(doc, file)


def _check_document(doc: Any, file: str | None) -> dict[str, Any]:
    if not isinstance(doc, dict):
        raise PlanFormatError("must be a JSON object (a plan document)", file=file)
    fmt = doc.get("format", PLAN_FORMAT)
    if fmt != PLAN_FORMAT:
        raise PlanFormatError(
            f"unknown format {fmt!r}, expected {PLAN_FORMAT!r}", file=file, field="format"
        )
    if "policy" not in doc:
        raise PlanFormatError(
            'has no "policy": not a randomised plan (secmarl plan SCENARIO --opacity THETA '
            "--json writes one)",
            file=file,
            field="policy",
        )
    return doc


def _theta(doc: dict[str, Any], file: str | None) -> float | None:
    section = doc.get("opacity")
    if section is None:
        return None
    theta = section.get("theta") if isinstance(section, dict) else None
    if isinstance(theta, bool) or not isinstance(theta, Real) or not 0 < theta < 1:
        raise PlanFormatError("must be a number in (0, 1)", file=file, field="opacity.theta")
    return float(theta)


def _samples_per_step(ro: Rollout, sc) -> int:
    """Records per plan step: one QP horizon of samples (discrete logs: 1)."""
    if ro.kind == "discrete":
        return 1
    horizon = float(sc.control.horizon)
    per = round(horizon / float(ro.dt))
    if per < 1 or abs(per * float(ro.dt) - horizon) > 1e-6 * horizon:
        raise RolloutError(
            f"dt = {ro.dt:g} does not divide the QP horizon {horizon:g} of the scenario: the "
            "policy's steps (one horizon each) cannot be found in the log",
            file=ro.file,
            line=1 if ro.lines is not None else None,
            field="dt",
        )
    return per


def _record_states(path: DiscretePath, n_records: int) -> np.ndarray:
    """The global state at every record ``0 .. n_records - 1`` (the first pass of the log)."""
    rec = np.asarray(path.record)
    keep = 1
    while keep < len(rec) and rec[keep] > rec[keep - 1]:
        keep += 1
    idx = np.searchsorted(rec[:keep], np.arange(n_records), side="right") - 1
    return np.asarray(path.states)[:keep][idx]


def _observes_switches(doc: dict) -> bool:
    """Whether the plan document's policy was made against the step flag as well
    (``opacity.observe_switches``, written by ``secmarl plan --opacity T --observe-switches``)."""
    opacity = doc.get("opacity")
    return isinstance(opacity, dict) and opacity.get("observe_switches") is True


def score_rollout(
    rollout: str | os.PathLike | Rollout,
    scenario: Any = None,
    policy_doc: dict[str, Any] | str | os.PathLike | None = None,
) -> PolicyScore:
    """The policy-aware intruder's posteriors along ``rollout`` (module docstring).

    Parameters
    ----------
    rollout
        A rollout file or a parsed :class:`~secmarl.verify.rollout.Rollout`.
    scenario
        As for :func:`secmarl.verify.verify` (default: the log header's).
    policy_doc
        The plan document of ``secmarl plan --opacity THETA --json`` (a parsed dict or its
        file): its ``policy`` (read by :func:`secmarl.plan.opacity.read_mixture`) and, if
        present, ``opacity.theta``.

    Returns
    -------
    PolicyScore

    Raises
    ------
    PlanFormatError
        A document without ``policy``, a malformed policy (a run, region or probability),
        or a policy of other agents than the scenario's.
    RolloutError
        As for :func:`secmarl.verify.verify`; a continuous log whose ``dt`` does not divide the
        QP horizon.
    """
    from secmarl.plan.opacity import read_mixture
    from secmarl.security.posterior import MAX_HORIZON, observations_of, score_observations

    from .api import _context, resolve_scenario

    file = None
    if isinstance(policy_doc, str | os.PathLike):
        file = os.fspath(policy_doc)
        doc = read_policy_document(policy_doc)
    elif isinstance(policy_doc, dict):
        doc = _check_document(policy_doc, None)
    else:
        raise ArgumentTypeError(
            f"must be a plan document (a dict) or its file, not {type(policy_doc).__name__}",
            field="policy_doc",
        )
    if isinstance(rollout, Rollout):
        ro = check_rollout(rollout)
    else:
        what = "a rollout file path (str or os.PathLike) or a secmarl.verify.Rollout"
        ro = read_rollout(rollout_path(rollout, "rollout", what))
    sc, wts, partition = _context(resolve_scenario(ro, scenario))
    agents = doc.get("agents")
    names = [a.name for a in sc.agents]
    if agents is not None and list(agents) != names:
        raise PlanFormatError(
            f"the policy is for agents {agents!r}, the scenario has {names!r}",
            file=file,
            field="agents",
        )
    try:
        mixture = read_mixture(doc["policy"], wts)
    except PlanFormatError as err:
        raise PlanFormatError(err.message, file=file, field=err.field) from None
    theta = _theta(doc, file)
    path = discretize(ro, sc, wts, partition if ro.kind == "continuous" else None)
    per = _samples_per_step(ro, sc)
    T = ro.n_records
    states = _record_states(path, T)
    t0 = max(len(pre) for _, (pre, _) in mixture)
    period = math.lcm(*(len(suf) for _, (_, suf) in mixture))
    loop = ro.loop
    if loop is None:
        n_steps = (T - 1) // per + 1
    else:
        lap = T - loop
        log_period = lap // math.gcd(lap, per)  # steps after which the records repeat
        settle = max(t0, -(-loop // per))
        n_steps = max(-(-T // per), settle + 2 * math.lcm(period, log_period))
        n_steps = min(n_steps, MAX_HORIZON)

    def record(s: int) -> int:
        k = s * per
        return k if k < T or loop is None else loop + (k - loop) % (T - loop)

    records = [record(s) for s in range(n_steps)]
    seq = [tuple(int(x) for x in states[k]) for k in records]
    observed = observations_of(wts, seq)
    switched = None
    if _observes_switches(doc):  # the policy bounds the flag-aware intruder: score as it sees
        switched = [False] + [a != b for a, b in zip(seq[1:], seq, strict=False)]
    score = score_observations(wts, mixture, observed, exact=True, switched=switched)
    peak = Fraction(score.peak)
    step = score.peak_step
    left = score.inconsistent_at
    ok = score.consistent and (theta is None or peak <= Fraction(repr(theta)))
    t_first = float(ro.t[0]) if ro.t is not None else 0.0
    dt = None if ro.dt is None else float(ro.dt)
    return PolicyScore(
        ok=bool(ok),
        theta=theta,
        max_posterior=float(peak),
        max_posterior_exact=f"{peak.numerator}/{peak.denominator}",
        agent=score.peak_agent,
        step=step,
        record=None if step is None else records[step],
        time=None if step is None or dt is None else t_first + step * per * dt,
        consistent=score.consistent,
        left_support_at=left,
        left_support_record=None if left is None else records[left],
        steps=n_steps,
        samples_per_step=per,
        runs=len(mixture),
        posteriors=tuple(tuple(float(p) for p in row) for row in score.per_step),
        visit=tuple(float(v) for v in score.visit),
        agents=tuple(names),
        plan=file,
        switches=switched is not None,
    )
