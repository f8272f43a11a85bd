"""The verifier's result: :class:`Verdict` and its JSON form ``secmarl.verdict/1``.

Examples
--------
>>> v = Verdict(ok=True, semantics="lasso", path=(("q4", "q4"),), loop=0,
...             ltl=LTLResult("satisfied", "G !obs"), type_a=TypeAResult("not_checked"),
...             type_b=TypeBResult("not_checked"))
>>> d = v.to_dict()
>>> d["format"], d["ok"], d["path"], d["type_b"]["verdict"]
('secmarl.verdict/1', True, [['q4', 'q4']], 'not_checked')
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["VERDICT_FORMAT", "Verdict", "LTLResult", "TypeAResult", "TypeBResult"]

VERDICT_FORMAT = "secmarl.verdict/1"

SecurityVerdict = Literal["secure", "insecure", "not_checked"]


@dataclass(frozen=True)
class LTLResult:
    """LTL acceptance of the path's trace.

    Attributes
    ----------
    verdict : {"satisfied", "violated", "inconclusive"}
        ``inconclusive`` only under ``finite`` semantics (LTL3).
    formula : str
        The task formula that was checked.
    method : str
        ``"lasso"`` (a satisfied lasso, decided by the direct LTL semantics on its folded word,
        without translating the formula), ``"automaton"`` (product of the Büchi automaton with
        the lasso: every violated lasso, whose counterexample names Büchi states) or
        ``"ltl3"`` (finite semantics).
    counterexample : dict or None
        When not satisfied: why (:func:`secmarl.verify.counterexample.counterexample`: the
        Büchi states along the path, the first step after which no continuation can satisfy
        the task, the verdict of each top-level conjunct).
    """

    verdict: Literal["satisfied", "violated", "inconclusive"]
    formula: str
    method: str = "automaton"
    counterexample: dict[str, Any] | None = field(default=None, compare=False)

    def to_dict(self) -> dict[str, Any]:
        d = {"verdict": self.verdict, "formula": self.formula, "method": self.method}
        if self.counterexample is not None:
            d["counterexample"] = self.counterexample
        return d


@dataclass(frozen=True)
class TypeAResult:
    """Type-A security (Definition 5).

    Attributes
    ----------
    verdict : {"secure", "insecure", "not_checked"}
    copy : tuple of tuple of str or None
        A witness copy path when secure (region per agent per step).  For a lasso it is a lasso
        too: ``copy[:copy_loop]`` then ``copy[copy_loop:]`` forever, aligned step by step with
        the unrolled real path, ``copy_loop >= loop`` (its period is a multiple of the real
        cycle's length).  Under ``stutter`` semantics it has the real path's length and its last
        state repeats.
    copy_loop : int or None
        Where the copy's cycle starts (lassos and stutter), else ``None``.
    agent, step, time
        The first agent (name) and unrolled step (0-based) at which no copy can exist, and the
        time of that step; when insecure.
    """

    verdict: SecurityVerdict
    copy: tuple[tuple[str, ...], ...] | None = None
    copy_loop: int | None = None
    agent: str | None = None
    step: int | None = None
    time: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"verdict": self.verdict}
        if self.verdict == "secure":
            d["copy"] = [list(s) for s in self.copy]
            d["copy_loop"] = self.copy_loop
        elif self.verdict == "insecure":
            d.update(agent=self.agent, step=self.step, time=self.time)
        return d


@dataclass(frozen=True)
class TypeBResult:
    """Type-B security (Definition 6).

    Attributes
    ----------
    verdict : {"secure", "insecure", "not_checked"}
    agent, step, time
        First violation: the agent (name) in a secret region that no other agent shares the
        observation with, the 0-based step, and its time (``None`` if the log has no times).
    region, observation
        The agent's region and observation symbol at that step.
    intermediate : tuple of str or None
        ``crossing="any-order"``: the intermediate global state (region per agent) of the
        step into ``step`` in which the agent is exposed (``None`` if the step end is).
    """

    verdict: SecurityVerdict
    agent: str | None = None
    step: int | None = None
    time: float | None = None
    region: str | None = None
    observation: str | None = None
    intermediate: tuple[str, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "verdict": self.verdict,
            "agent": self.agent,
            "step": self.step,
            "time": self.time,
        }
        if self.verdict == "insecure":
            d.update(region=self.region, observation=self.observation)
            if self.intermediate is not None:
                d["intermediate"] = list(self.intermediate)
        return d


@dataclass(frozen=True)
class Verdict:
    """The verdict on one rollout.

    Attributes
    ----------
    ok : bool
        The LTL task is ``satisfied`` and no checked security property is ``insecure``.
    semantics : {"lasso", "stutter", "finite"}
        How the path was closed: a lasso log exactly, a finite log by repeating its last global
        state (``stutter``) or three-valued on the finite path (``finite``).
    path : tuple of tuple of str
        The global path (region per agent per step).
    loop : int or None
        For ``lasso`` and ``stutter``: the path is ``path[:loop] (path[loop:])^omega``.
    ltl, type_a, type_b
        The three checks.
    rollout, scenario : str or None
        The log file and the scenario's name.
    warnings : tuple of str
        Notes (e.g. a stutter state without self-loop, agent names that differ from the
        scenario's).
    scenario_file, scenario_sha256 : str or None
        The scenario file the verifier used (absolute path) and the SHA-256 of its bytes;
        ``None`` for a scenario built in memory.
    finite : FiniteScores or None
        With ``semantics="finite"`` requested: the scores a finite log can earn (verified
        accepting laps, safety part, Type-A/B on the logged prefix, ``task``;
        :mod:`secmarl.verify.finite`), computed on the logged path without its loop.
    copies : {"paper", "task-safe"}
        Which copies could witness Type-A: any copy of Definition 5 (``paper``) or only those
        that keep the task's invariants (``task-safe``, ``verify(..., copies=...)``).
    """

    ok: bool
    semantics: Literal["lasso", "stutter", "finite"]
    path: tuple[tuple[str, ...], ...]
    loop: int | None
    ltl: LTLResult
    type_a: TypeAResult
    type_b: TypeBResult
    rollout: str | None = None
    scenario: str | None = None
    warnings: tuple[str, ...] = field(default=())
    scenario_file: str | None = None
    scenario_sha256: str | None = None
    crossing: str = "synchronous"
    finite: Any = None
    copies: str = "paper"

    def to_dict(self) -> dict[str, Any]:
        """The ``secmarl.verdict/1`` JSON object (see ``docs/formats.md``)."""
        return {
            "format": VERDICT_FORMAT,
            "ok": self.ok,
            "rollout": self.rollout,
            "scenario": self.scenario,
            "scenario_file": self.scenario_file,
            "scenario_sha256": self.scenario_sha256,
            "semantics": self.semantics,
            "path": [list(s) for s in self.path],
            "loop": self.loop,
            "ltl": self.ltl.to_dict(),
            "type_a": self.type_a.to_dict(),
            "type_b": self.type_b.to_dict(),
            "warnings": list(self.warnings),
            "crossing": self.crossing,
            "copies": self.copies,
            **({"finite": self.finite.to_dict()} if self.finite is not None else {}),
        }

    def to_json(self, **kwargs: Any) -> str:
        """:meth:`to_dict` as a JSON string (``kwargs`` go to :func:`json.dumps`)."""
        return json.dumps(self.to_dict(), **kwargs)
