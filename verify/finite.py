"""Scores a finite log can honestly earn: verified laps, safety closure, security on the prefix.

A finite log of a recurrence task (``G F ...``) never satisfies the task (LTL3 ``satisfied`` is
impossible) and, closed by the stutter convention, fails it unless its last global state alone
satisfies it.  What the log *can* show, and what :func:`finite_scores` computes on the global path
``tau(0..N-1)`` of Definition 7, with the trace ``w = L(tau(0)) .. L(tau(N-1))`` read from its
first letter (the product convention of ``docs/architecture.md``):

``ltl3``
    The three-valued verdict of ``w`` (:func:`secmarl.ltl.ltl3`).
``laps``
    The most accepting visits of **one live run** of the task's Büchi automaton on ``w``: a run
    ``s_1 .. s_N`` with ``s_1`` in ``delta(S_0, w_0)`` and ``s_{j+1}`` in ``delta(s_j, w_j)``,
    every ``s_j`` having a non-empty language (so the run is the prefix of an accepting run),
    counting the ``j`` with ``s_j`` accepting.  ``lap_steps`` are the path steps of those visits
    and ``run`` the witness run itself, so every lap is checkable against the automaton.  If
    the prefix is violated, the count is over the longest prefix that still has a live run.
``safety``
    The safety part of the task was never violated: ``w`` has an extension satisfying the task
    (``ltl3 != "violated"``).  By Alpern and Schneider (1985) every property is the intersection
    of its safety closure (the smallest safety property containing it) and a liveness property;
    a finite word violates the closure iff it has no satisfying extension, so this is exactly
    "the safety part was never violated" without a syntactic split of the formula.
    ``violation_step`` is the first step after which no extension satisfies the task.
``type_a``, ``type_b``
    Definitions 5 and 6 on the finite path (a copy path of the same length, observations and
    no secret at secret steps; no lonely secret visit at any step); ``"not_checked"`` when the
    security kind does not ask for it.
``task``
    ``laps >= k`` and ``safety`` (``k`` defaults to 2: what the reference planner does in one
    400-step episode of the case study).  ``secure_task`` additionally requires the checked
    security properties to be ``secure``.  The "task rate" of ``secmarl rl`` tables is the
    fraction of episodes with ``task``.

The lap count depends on the automaton only through its runs: it is the number of accepting
visits a run can already show, computed by dynamic programming over (step, automaton state)
with parent pointers, O(N |S|^2).

Examples
--------
>>> from secmarl.ltl import translate
>>> a, e = frozenset({"a"}), frozenset()
>>> s = laps_of(translate("G F a"), [a, e, a, a])
>>> s.laps, s.lap_steps, s.violation_step
(3, (0, 2, 3), None)
>>> laps_of(translate("G !b & G F a"), [a, frozenset({"b"}), a]).violation_step
1
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["FiniteScores", "LapCount", "laps_of", "finite_scores", "DEFAULT_LAPS"]

#: Default number of accepting laps for ``task`` (the reference's laps in one episode).
DEFAULT_LAPS = 2


@dataclass(frozen=True)
class LapCount:
    """Accepting visits of the best live run on a finite word.

    Attributes
    ----------
    laps : int
        Accepting visits of the witness run.
    lap_steps : tuple of int
        The 0-based word positions ``j`` whose state ``s_{j+1}`` (after reading letter ``j``)
        is accepting.
    run : tuple of int
        The witness run: the automaton state after each letter that has a live run (length
        ``N``, or ``violation_step`` when the word is violated).
    violation_step : int or None
        The first position ``j`` after which no live run exists (the prefix ``w_0 .. w_j`` has
        no satisfying extension); ``None`` if every prefix has one.
    """

    laps: int
    lap_steps: tuple[int, ...]
    run: tuple[int, ...]
    violation_step: int | None


@dataclass(frozen=True)
class FiniteScores:
    """The finite-log scores of one rollout (see the module docstring).

    Attributes
    ----------
    ltl3 : {"satisfied", "violated", "inconclusive"}
    laps : int
    lap_steps : tuple of int
        Path steps of the accepting visits of the witness run.
    run : tuple of int
        Witness automaton run (state after each path step).
    safety : bool
    violation_step : int or None
    type_a, type_b : {"secure", "insecure", "not_checked"}
    k : int
        The lap threshold used for ``task``.
    task, secure_task : bool
    steps : int
        Length of the global path.
    """

    ltl3: str
    laps: int
    lap_steps: tuple[int, ...]
    run: tuple[int, ...]
    safety: bool
    violation_step: int | None
    type_a: str
    type_b: str
    k: int
    task: bool
    secure_task: bool
    steps: int

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the ``finite`` object of ``secmarl.verdict/1``, ``docs/formats.md``)."""
        return {
            "ltl3": self.ltl3,
            "laps": self.laps,
            "lap_steps": list(self.lap_steps),
            "run": list(self.run),
            "safety": self.safety,
            "violation_step": self.violation_step,
            "type_a": self.type_a,
            "type_b": self.type_b,
            "k": self.k,
            "task": self.task,
            "secure_task": self.secure_task,
            "steps": self.steps,
        }


def laps_of(automaton: Any, word: Sequence[frozenset[str]]) -> LapCount:
    """Accepting visits of the best live run of ``automaton`` on the finite ``word``.

    Parameters
    ----------
    automaton : BuchiAutomaton
    word : sequence of frozenset of str
        Letters (sets of true propositions), read from the first one.

    Returns
    -------
    LapCount
    """
    live = automaton.nonempty_states()
    acc = automaton.accepting
    # best[s] = (visits, parent index) of the best run ending in s after the current letter
    cur: dict[int, int] = {}
    parents: list[dict[int, int | None]] = []
    counts: list[dict[int, int]] = []
    violation = None
    for j, letter in enumerate(word):
        nxt: dict[int, int] = {}
        par: dict[int, int | None] = {}
        sources = [(None, 0)] if j == 0 else list(cur.items())
        for s, k in sources:
            succ = (
                automaton.step(automaton.initial, letter)
                if s is None
                else automaton.successors(s, letter)
            )
            for t in sorted(succ):
                if t not in live:
                    continue
                v = k + (t in acc)
                if v > nxt.get(t, -1):
                    nxt[t] = v
                    par[t] = s
        if not nxt:
            violation = j
            break
        parents.append(par)
        counts.append(nxt)
        cur = nxt
    if not counts:
        return LapCount(0, (), (), violation)
    last = counts[-1]
    s: int | None = min(last, key=lambda t: (-last[t], t))
    run = []
    for par in reversed(parents):
        run.append(s)
        s = par[s]
    run.reverse()
    steps = tuple(j for j, t in enumerate(run) if t in acc)
    return LapCount(len(steps), steps, tuple(int(t) for t in run), violation)


def finite_scores(
    letters: Sequence[frozenset[str]],
    automaton: Any,
    ltl3_verdict: str,
    type_a: str,
    type_b: str,
    *,
    k: int = DEFAULT_LAPS,
) -> FiniteScores:
    """Assemble :class:`FiniteScores` from the trace and the security verdicts on the prefix.

    Parameters
    ----------
    letters
        The trace of the global path (one letter per step).
    automaton
        The task's Büchi automaton.
    ltl3_verdict
        LTL3 verdict of ``letters``.
    type_a, type_b
        Security verdicts on the finite path (``"secure"``, ``"insecure"``, ``"not_checked"``).
    k
        Lap threshold for ``task``.
    """
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    lc = laps_of(automaton, letters)
    safety = ltl3_verdict != "violated"
    if letters and safety != (lc.violation_step is None):  # both read the same live states
        raise AssertionError("lap counter and LTL3 monitor disagree on the violation")
    task = safety and lc.laps >= k
    secure = "insecure" not in (type_a, type_b)
    return FiniteScores(
        ltl3=ltl3_verdict,
        laps=lc.laps,
        lap_steps=lc.lap_steps,
        run=lc.run,
        safety=safety,
        violation_step=lc.violation_step,
        type_a=type_a,
        type_b=type_b,
        k=int(k),
        task=task,
        secure_task=task and secure,
        steps=len(letters),
    )
