"""Private helper of :mod:`secmarl.scenario`: validation of ``task.ltl`` against the scenario.

The formula is parsed with the public parser (:func:`secmarl.ltl.parse`) and every proposition is
checked against the regions and agents (``label_k`` names agent ``k``, 1-based, and a region
label ``label``; a bare ``label`` names any agent):

* a syntax error, an agent index outside ``1..M`` -- always an error;
* a proposition whose label no region carries -- an error unless ``task.allow_unknown = true``
  (then the proposition is simply false everywhere, as the planner and verifier read it).

Each problem names the file, the line of ``task.ltl`` and shows the formula with a caret under
the offending proposition.

Not part of the public API: :func:`secmarl.scenario.task_problems` is.

Examples
--------
>>> from secmarl.scenario import Region
>>> regs = (Region("q1", frozenset({"relay"}), "y", False),)
>>> print(task_problems("G F rely_1", regs, 1)[0].message)
unknown proposition 'rely_1': no region is labelled 'rely' (did you mean 'relay_1'?); set
task.allow_unknown = true if it is meant to be always false
  G F rely_1
      ^
>>> [p.message.splitlines()[0] for p in task_problems("F relay_2", regs, 1)]
["proposition 'relay_2' names agent 2, but the scenario has 1 agent (use relay_1 .. relay_1)"]
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

from secmarl.errors import LTLSyntaxError, ScenarioError
from secmarl.ltl.labels import split_proposition

__all__: list[str] = []  # private module


@dataclass(frozen=True)
class TaskProblem:
    """One problem of ``task.ltl``: ``kind`` is ``syntax``, ``agent`` or ``unknown``.

    ``message`` already carries the formula and the caret; ``offset`` is the 0-based character
    offset in the formula text.
    """

    kind: str
    message: str
    offset: int


def caret(formula: str, offset: int) -> tuple[str, int]:
    """The formula line holding ``offset`` with a caret under it, and that line's index."""
    lines = formula.split("\n")
    start = 0
    for k, text in enumerate(lines):
        if offset <= start + len(text) or k == len(lines) - 1:
            col = max(0, min(offset - start, len(text)))
            return f"\n  {text}\n  {' ' * col}^", k
        start += len(text) + 1
    return "", 0  # pragma: no cover  (the loop always returns)


def _ap_positions(ltl: str) -> dict[str, int]:
    from secmarl.ltl.parser import tokenize

    out: dict[str, int] = {}
    for tok in tokenize(ltl):
        if tok.kind == "ap":
            out.setdefault(tok.value, tok.pos)
    return out


def task_problems(ltl: str, regions, n_agents: int, *, allow_unknown: bool = False):
    """Problems of ``ltl`` against ``regions`` (with ``labels``) and ``n_agents`` agents.

    Returns a list of :class:`TaskProblem`; ``unknown`` problems are left out when
    ``allow_unknown`` is true.
    """
    from secmarl.ltl import parse

    try:
        formula = parse(ltl)
    except LTLSyntaxError as err:
        text, _ = caret(ltl, err.position)
        return [TaskProblem("syntax", f"syntax error: {err.message}{text}", err.position)]
    labels = sorted({lab for r in regions for lab in r.labels})
    known = set(labels)
    where = _ap_positions(ltl)
    out: list[TaskProblem] = []
    for ap in sorted(formula.aps, key=lambda a: (where.get(a, 0), a)):
        pos = where.get(ap, 0)
        label, k = split_proposition(ap)
        if k is not None and not 1 <= k <= n_agents:
            s = "" if n_agents == 1 else "s"
            msg = (
                f"proposition {ap!r} names agent {k}, but the scenario has {n_agents} agent{s} "
                f"(use {label}_1 .. {label}_{n_agents})"
            )
            out.append(TaskProblem("agent", msg + caret(ltl, pos)[0], pos))
            continue
        if label in known or allow_unknown:
            continue
        msg = f"unknown proposition {ap!r}: no region is labelled {label!r}"
        close = difflib.get_close_matches(label, labels, n=1)
        if close:
            better = close[0] if k is None else f"{close[0]}_{k}"
            msg += f" (did you mean {better!r}?)"
        elif labels:
            msg += f" (labels: {', '.join(labels)})"
        else:
            msg += " (no region has labels)"
        msg += "; set task.allow_unknown = true if it is meant to be always false"
        out.append(TaskProblem("unknown", msg + caret(ltl, pos)[0], pos))
    return out


def unknown_propositions(ltl: str, regions) -> tuple[str, ...]:
    """Propositions of ``ltl`` whose label no region carries (false everywhere)."""
    from secmarl.ltl import parse

    known = {lab for r in regions for lab in r.labels}
    return tuple(sorted(ap for ap in parse(ltl).aps if split_proposition(ap)[0] not in known))


def check_task(ctx, task, regions, agents, text_line: int | None = None) -> None:
    """Record the problems of ``task.ltl`` in ``ctx`` (line of the formula line hit).

    ``text_line`` is the line of ``task.ltl`` (default: looked up only when there is a problem).
    """
    problems = task_problems(task.ltl, regions, len(agents), allow_unknown=task.allow_unknown)
    if problems and text_line is None:
        text_line = ctx.line_of("task.ltl")
    for p in problems:
        _, k = caret(task.ltl, p.offset)
        line = text_line
        if line is not None:
            line += k + _multiline_start(ctx, line)
        ctx.errors.append(ScenarioError(p.message, file=ctx.source, line=line, field="task.ltl"))


def _multiline_start(ctx, line: int) -> int:
    """1 if ``task.ltl`` at ``line`` opens a multi-line string starting on the next line."""
    src = ctx.lines[line - 1] if 0 < line <= len(ctx.lines) else ""
    m = re.search(r"=\s*(\"\"\"|''')(.*)$", src)
    return 1 if m is not None and not m.group(2).strip() else 0
