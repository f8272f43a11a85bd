"""Why a path violates the task: the counterexample of a ``violated`` (or ``inconclusive``) LTL
verdict.

* ``nba_states[k]``: the Büchi automaton's states reachable after reading the letters of steps
  ``0..k`` of the path (subset simulation, first pass over the path);
* ``bad_prefix``: the first step ``k`` after which *no* continuation can satisfy the task (the
  reachable states have an empty language: the task is irrevocably violated there; for a lasso
  an *unrolled* index, which may exceed the path's length in a later lap), or ``None`` when
  every finite prefix can still be extended (a liveness violation: the cycle repeated forever
  never passes an accepting state);
* ``conjuncts``: for a top-level conjunction, each conjunct checked on its own on the same path
  (direct lasso semantics; LTL3 for finite paths), so ``failing`` names the parts that fail.

Examples
--------
>>> from secmarl.ltl import translate
>>> a, b = frozenset({"a"}), frozenset({"b"})
>>> cx = counterexample("G !b & G F a", translate("G !b & G F a"), [a, b, a], loop=0)
>>> cx["bad_prefix"], cx["failing"]
(1, ['G !b'])
>>> cx["nba_states"][1]
[]
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["counterexample"]


def _conjuncts(formula):
    if formula.op != "and":
        return [formula]
    out = []
    for g in formula.args:
        out += _conjuncts(g)
    return out


def counterexample(formula: str, aut, letters: Sequence[frozenset], loop: int | None) -> dict:
    """The counterexample document of a path (``letters`` per step, ``loop`` as the verdict's).

    Returns a JSON-ready dict with ``nba_states``, ``accepting``, ``bad_prefix``, ``conjuncts``
    (``[{"formula", "verdict"}]``, one entry when the formula is no conjunction), ``failing``
    and a one-line ``reason``.
    """
    from secmarl.ltl import evaluate_lasso, ltl3, parse

    live = aut.nonempty_states()
    states = frozenset(aut.initial)
    per_step: list[list[int]] = []
    bad = None
    for k, a in enumerate(letters):
        states = aut.step(states, a)
        per_step.append(sorted(states))
        if bad is None and not (states & live):
            bad = k
    if bad is None and loop is not None:  # later laps: the state sets may still shrink
        n, k, seen = len(letters), len(letters) - 1, set()
        while bad is None and states not in seen:
            seen.add(states)
            for pos in range(loop, n):
                k += 1
                states = aut.step(states, letters[pos])
                if not (states & live):
                    bad = k
                    break
    parts = _conjuncts(parse(formula))
    conj = []
    for g in parts:
        if loop is None:
            verdict = ltl3(g, letters)
        else:
            ok = evaluate_lasso(g, letters[:loop], letters[loop:])
            verdict = "satisfied" if ok else "violated"
        conj.append({"formula": str(g), "verdict": verdict})
    failing = [c["formula"] for c in conj if c["verdict"] != "satisfied"]
    if bad is not None:
        reason = (
            f"after step {bad} no continuation can satisfy the task (the Büchi states reachable "
            "there accept no word)"
        )
    elif loop is None:
        reason = "every continuation of the finite path is still open (no bad prefix)"
    else:
        reason = (
            f"no finite prefix is bad: the cycle (steps {loop}..{len(letters) - 1}) repeated "
            "forever never lets the automaton accept (a liveness requirement is never met)"
        )
    if len(parts) > 1 and failing:
        reason += "; failing conjunct" + ("s" if len(failing) > 1 else "") + ": "
        reason += ", ".join(failing)
    return {
        "nba_states": per_step,
        "accepting": sorted(aut.accepting),
        "bad_prefix": bad,
        "conjuncts": conj,
        "failing": failing,
        "reason": reason,
    }
