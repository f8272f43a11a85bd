"""The Markdown of a comparison: the per-policy table and the ``comparison.md`` report.

:func:`format_table` renders :func:`secmarl.rl.evaluate.summarize` records (or a learner's
record over training seeds, :func:`secmarl.rl.compare_scores.aggregate_seeds`) as one Markdown
row per policy: rates with their 95% Wilson intervals, means with their 95% bootstrap percentile
intervals (:mod:`secmarl.rl.stats`), every verdict column's header naming its semantics
(finite log or infinite run; :data:`TABLE_NOTE` explains them).
:func:`comparison_markdown` is the whole ``comparison.md`` of :func:`secmarl.rl.compare.compare`:
the command, the budget, what the columns mean, and the table.

Examples
--------
>>> rec = {"episodes": 4, "task_rate": 0.5, "task_rate_ci95": [0.15, 0.85]}
>>> format_table({"random": rec}).splitlines()[2].split(" | ")[:4]
['| random', '4', '50% [15, 85]', '–']
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["format_table", "comparison_markdown", "TABLE_NOTE"]

_TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    # (json key, header, kind).  Each verdict column says in its header which semantics it
    # uses: "finite log" = the logged samples alone (lasso loop dropped: laps of one live
    # automaton run, LTL3); "infinite run" = the log closed as an infinite run (the lasso the
    # policy knows, else the stutter convention: the last state repeats forever).
    ("task_rate", "task (finite log: >=K laps, LTL3 safe)", "rate"),
    ("secure_task_rate", "secure task (finite log)", "rate"),
    ("laps", "verified laps (finite log)", "mean"),
    ("safety_rate", "safety part (finite log, LTL3)", "rate"),
    ("ltl_rate", "LTL (infinite run: lasso or stutter)", "rate"),
    ("ltl3_satisfied_rate", "LTL3 sat. (finite log)", "rate"),
    ("ltl3_violated_rate", "LTL3 viol. (finite log)", "rate"),
    ("type_a_rate", "Type-A (infinite run)", "rate"),
    ("type_b_rate", "Type-B (infinite run)", "rate"),
    ("detection_rate", "detected", "rate"),
    ("valid_rate", "valid run", "rate"),
    ("energy", "energy", "mean"),
    ("path_cost", "path cost", "mean"),
    ("return", "return", "mean"),
    ("contacts", "contacts", "mean"),
    ("invalid_moves", "inv. moves", "mean"),
    ("accepting_visits", "acc. visits", "mean"),
)

#: What the table's columns and intervals mean, printed under it by ``secmarl rl eval``.
TABLE_NOTE = (
    "Semantics: 'finite log' columns judge the logged samples alone (laps of one live run of "
    "the task automaton, LTL3); 'infinite run' columns close the log as an infinite run (the "
    "reference planner's lasso, else the stutter convention), under which a finite log of a "
    "`G F` task fails unless its last state alone satisfies it, so LTL 0% next to task 100% is "
    "expected for learned policies.  Intervals (95%): rates Wilson over episodes; means "
    "bootstrap percentile over episodes (4000 resamples, inside the values' range: never "
    "negative for counts); rows over training seeds: bootstrap percentile over the seeds.  "
    "docs/rl.md."
)


def _fmt_rate(rec: Mapping[str, Any], key: str) -> str:
    v = rec.get(key)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    lo, hi = rec.get(f"{key}_ci95", [math.nan, math.nan])
    return f"{100 * v:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"


def _fmt_mean(rec: Mapping[str, Any], key: str) -> str:
    v = rec.get(key)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    lo, hi = rec.get(f"{key}_ci95", [math.nan, math.nan])
    if not hi - lo > 1e-9 * max(1.0, abs(v)):  # equal episodes (or one): no interval to show
        return f"{v:.3g}"
    return f"{v:.3g} [{lo:.3g}, {hi:.3g}]"


def format_table(policies: Mapping[str, Mapping[str, Any]]) -> str:
    """A Markdown table of :func:`secmarl.rl.evaluate.summarize` records, one row per policy."""
    header = ["policy", "episodes"] + [h for _, h, _ in _TABLE_COLUMNS]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, rec in policies.items():
        cells = [name, str(rec.get("episodes", 0))]
        for key, _, kind in _TABLE_COLUMNS:
            cells.append(_fmt_rate(rec, key) if kind == "rate" else _fmt_mean(rec, key))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _seed_text(budget: Mapping[str, Any]) -> str:
    seeds = budget.get("training_seeds") or [budget["seed"]]
    return ", ".join(str(s) for s in seeds)


def _train_text(budget: Mapping[str, Any]) -> str:
    per = budget.get("train_seconds") or {}
    total = sum(sum(v) for v in per.values())
    return f"{total:.0f} s for {sum(len(v) for v in per.values())} runs"


def comparison_markdown(
    policies: Mapping[str, Mapping[str, Any]], budget: Mapping[str, Any], command: str
) -> str:
    """The text of ``comparison.md``: command, budget, the columns' meaning, the table.

    Parameters
    ----------
    policies
        Per-policy records, as for :func:`format_table`.
    budget
        The ``budget`` of ``comparison.json`` (steps, episodes, seeds, noise, reward, timings,
        versions, ...), as :func:`secmarl.rl.compare.compare` builds it.
    command
        The command line that reproduces the comparison.
    """
    lines = [
        f"# RL comparison on `{budget['scenario']}`",
        "",
        f"Command: `{command}`",
        "",
        f"Budget: PPO {budget['steps']} steps per run (centralized controller, "
        f"training seeds {_seed_text(budget)}), security penalty "
        f"{budget['security_penalty']} for `ppo+sec`; "
        f"{budget['episodes']} evaluation episodes per policy (seeds {budget['seed']}.."
        f"{budget['seed'] + budget['episodes'] - 1}) of {budget['max_cycles']} control periods, "
        f"process noise {budget['process_noise']}, input disturbance "
        f"{budget['input_disturbance']}, reward `{budget.get('reward', 'progress')}`, "
        f"invalid-move penalty {budget.get('invalid_move_penalty', 0.0)}; "
        f"wall time {budget['seconds']:.0f} s on {budget['threads']} torch thread(s) "
        f"(training {_train_text(budget)}, evaluation {budget.get('eval_seconds', 0):.0f} s); "
        f"versions: {', '.join(f'{k} {v}' for k, v in budget.get('versions', {}).items())}.",
        "",
        "Task (finite log: >=K laps, LTL3 safe): the verifier's finite-log score (docs/rl.md, "
        "K = 2 accepting laps of one live run of the task automaton, safety part of the task "
        "never violated); secure task: and Type-A/B secure on the logged prefix.  "
        + (
            f"PPO rows: mean over {len(budget['training_seeds'])} training seeds with the 95% "
            "bootstrap percentile interval over the seeds (inside the seeds' range; a rough "
            "band with so few seeds, the per-seed values are in comparison.json); reference "
            "and random rows: intervals over evaluation episodes.  "
            if len(budget.get("training_seeds", [0])) > 1
            else ""
        ),
        "Rates: fraction of episodes with 95% Wilson interval; other columns: mean with 95% "
        "bootstrap percentile interval over episodes (never outside the values' range, so never "
        "negative for counts).  LTL is verified on the infinite run (lasso for the reference "
        "planner, stutter convention otherwise); LTL3 is the three-valued verdict of the finite "
        "log alone (a `G F` task is never satisfied by one, violated is what counts); "
        "Type-A/B are the verifier's on the infinite run; detected is the intruder wrapper's "
        "online estimate; valid run: the log is a run of the abstraction (runs that are not "
        "count as failing LTL and both securities).  See docs/rl.md.",
        "",
        format_table(policies),
    ]
    return "\n".join(lines)
