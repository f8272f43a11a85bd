"""The one-line verdict that ends every long ``secmarl rl`` command.

What was done, the headline result and where the files went, in one line, e.g.::

    rl train: ppo trained 256 steps (seed 3) in 4.1 s; last learning-curve point (256 steps,
    3 episodes): task 0%, Type-A 100%, Type-B 100%; files in rl_runs/ppo (model.zip, ...)

(one line on screen).  It is the last line on stdout, or on stderr when stdout carries JSON
(``--json``), so the JSON stays parseable.  ``--no-progress`` silences the progress lines, not
the verdict: it is the result.

Examples
--------
>>> pct(0.5), pct(None), pct(float("nan"))
('50%', '–', '–')
"""

from __future__ import annotations

import csv
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from secmarl.util.progress import format_seconds

__all__ = ["emit", "pct", "train_verdict", "eval_verdict", "compare_verdict", "intruder_verdict"]


def emit(text: str, *, json_output: bool = False) -> None:
    """Print the verdict: last line of stdout, or of stderr when stdout is JSON."""
    print(text, file=sys.stderr if json_output else sys.stdout, flush=True)


def pct(value: Any) -> str:
    """A rate as ``50%`` (``–`` when undefined)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{100 * float(value):.0f}%"


def _policies(n: int) -> str:
    return f"{n} polic{'y' if n == 1 else 'ies'}"


def _last_curve_point(path: Path) -> dict[str, str] | None:
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        return None
    return rows[-1] if rows else None


def _security(rec: Mapping[str, Any]) -> str:
    return f"Type-A {pct(rec.get('type_a_rate'))}, Type-B {pct(rec.get('type_b_rate'))}"


def train_verdict(result: Any, *, what: str) -> str:
    """``result`` a :class:`secmarl.rl.records.TrainResult`; ``what`` names the learner."""
    rec = result.record
    done = f"rl train: {what} trained {rec['steps']} steps (seed {rec['seed']})"
    if rec.get("decisions") is not None:
        done += f", {rec['decisions']} decisions"
    done += f" in {format_seconds(result.seconds)}"
    point = None
    if rec.get("learning_curve"):
        point = _last_curve_point(result.out / rec["learning_curve"])
    if point is None:
        head = "no learning curve (--eval-freq 0): score it with secmarl rl eval"
    else:
        rates = {k: float(v) for k, v in point.items() if k != "steps" and v not in ("", None)}
        head = (
            f"last learning-curve point ({point['steps']} steps): task "
            f"{pct(rates.get('task_rate'))}, {_security(rates)}, laps "
            f"{rates.get('laps', math.nan):.3g}"
        )
    files = ", ".join(p.name for p in sorted(result.out.iterdir()) if not p.name.startswith("."))
    return f"{done}; {head}; files in {result.out} ({files})"


def eval_verdict(
    policies: Mapping[str, Mapping[str, Any]],
    *,
    episodes: int,
    seconds: float,
    rollouts: str | None,
) -> str:
    """The verdict of ``rl eval``: per policy its task rate and security rates."""
    heads = "; ".join(
        f"{name} task {pct(rec.get('task_rate'))}, {_security(rec)}"
        for name, rec in policies.items()
    )
    where = (
        f"rollouts in {rollouts}" if rollouts else "rollouts not kept (--rollouts DIR keeps them)"
    )
    return (
        f"rl eval: {_policies(len(policies))} x {episodes} episodes in {format_seconds(seconds)}: "
        f"{heads}; {where}"
    )


def compare_verdict(result: Any, *, seconds: float, steps: int, seeds: int) -> str:
    """``result`` a :class:`secmarl.rl.compare.ComparisonResult`."""
    learners = len(result.policies) - 2
    heads = ", ".join(
        f"{name} {pct(rec.get('task_rate'))}" for name, rec in result.policies.items()
    )
    return (
        f"rl compare: {learners} learners x {seeds} seed(s) x {steps} steps, "
        f"{_policies(len(result.policies))} scored in {format_seconds(seconds)}; task rate: "
        f"{heads}; written to {result.out} ({result.markdown.name}, {result.figure.name}, "
        f"{result.json.name})"
    )


def intruder_verdict(rows: Sequence[Mapping[str, Any]], *, seconds: float, out: Path) -> str:
    """The verdict of ``rl intruder``: detection rates of the built-in and learned intruder."""

    def rate(rec: Mapping[str, Any] | None) -> str:
        return "–" if rec is None else pct(rec["detection_rate"][0])

    heads = "; ".join(
        f"against {row['against']} built-in {rate(row['builtin'])}, learned "
        f"{rate(row.get('learned'))}"
        for row in rows
    )
    return (
        f"rl intruder: {len(rows)} drone {_policies(len(rows)).split(' ', 1)[1]} in "
        f"{format_seconds(seconds)}; detection rate "
        f"{heads}; written to {out / 'intruder.md'}, {out / 'intruder.json'}"
    )
