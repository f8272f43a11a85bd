"""Regenerate the result tables of docs/rl.md from recorded runs (nothing typed by hand).

Reads a ``secmarl rl compare`` output (``comparison.json``) and, optionally, the target
benchmark's ``target.json`` (``benchmarks/rl_target.py``), and replaces the text between
``<!-- rl-tables:begin -->`` and ``<!-- rl-tables:end -->`` in docs/rl.md::

    python benchmarks/rl_tables.py --compare /tmp/cmp/comparison.json \
        [--target /tmp/rl_target/target.json] [--machine "2 shared cores, loaded"] [--check]

``--check`` exits 1 if the file would change (for CI or review), without writing.

``--block options`` fills the block ``<!-- rl-tables-options:begin -->`` ...
``<!-- rl-tables-options:end -->`` instead, with the target table alone (no ``--compare``): the
option-level learner's runs, measured on another date than the recorded compare run::

    python benchmarks/rl_tables.py --block options --target T1.json --target T2.json \
        --date 2026-12-19 --machine "..." [--title "..."]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

BEGIN, END = "<!-- rl-tables:begin -->", "<!-- rl-tables:end -->"
DOC = Path(__file__).resolve().parent.parent / "docs" / "rl.md"


def _compare_section(data: dict, machine: str, date: str) -> list[str]:
    from secmarl.rl.compare import format_table

    b = data["budget"]
    versions = ", ".join(f"{k} {v}" for k, v in b.get("versions", {}).items())
    seeds = b.get("training_seeds", [b["seed"]])
    per = b.get("train_seconds", {})
    runs = sum(len(v) for v in per.values())
    total = sum(sum(v) for v in per.values())
    return [
        f"### `secmarl rl compare` on `{b['scenario']}`",
        "",
        f"Command: `{data['command']}`; measured {date} on {machine}; {versions}; "
        f"{b['threads']} torch thread(s).  PPO {b['steps']} steps per run, training seeds "
        f"{', '.join(map(str, seeds))}, {b['episodes']} evaluation episodes per policy and seed "
        f"(seeds {b['seed']}..{b['seed'] + b['episodes'] - 1}) of {b['max_cycles']} control "
        f"periods, reward `{b['reward']}`, security penalty {b['security_penalty']} for "
        f"`ppo+sec`, invalid-move penalty {b['invalid_move_penalty']}, process noise "
        f"{b['process_noise']}, input disturbance {b['input_disturbance']}.  Wall time "
        f"{b['seconds']:.0f} s ({runs} training runs {total:.0f} s, evaluation "
        f"{b.get('eval_seconds', float('nan')):.0f} s).",
        "",
        _interval_text(b),
        "",
        format_table(data["policies"]).rstrip(),
        "",
    ]


def _interval_text(budget: dict) -> str:
    """How the recorded run's intervals were computed: runs since issue 24 record it in
    ``budget.intervals``; older runs used Student-t for means (which can go negative)."""
    iv = budget.get("intervals")
    if iv is None:
        return (
            "PPO rows: mean over the training seeds, interval = 95% Student-t over the seeds "
            "(rates clipped to [0, 1]) when there are several; reference and random: 95% "
            "intervals over evaluation episodes (Wilson for rates, Student-t for means: this run "
            "predates the bootstrap intervals of issue 24, so a count's interval can go "
            "negative)."
        )
    return (
        f"PPO rows: mean over the training seeds, interval = {iv['seeds']} over the seeds when "
        f"there are several; reference and random: {iv['rates']} for rates, {iv['means']} for "
        "means, over evaluation episodes."
    )


def _target_section(
    targets: list[dict], machine: str, date: str, title: str = "Target benchmark (issue 15)"
) -> list[str]:
    def pct(x):
        return "–" if x is None else f"{100 * x:.0f}%"

    lines = [f"### {title}", ""]
    for t in targets:
        versions = ", ".join(f"{k} {v}" for k, v in t.get("versions", {}).items())
        verdict = ", ".join(f"{k}: {'met' if v else 'NOT met'}" for k, v in t["targets"].items())
        how = "with" if t.get("evaluated_shielded") else "without"
        lines.append(f"* `{t['command']}` (evaluated {how} the shield): {verdict}; {versions}.")
    lines += [
        "",
        f"Measured {date} on {machine}. `steps` = environment steps (control periods) of "
        "training; `wall time` = training time up to the evaluated model (SB3's "
        "`time/time_elapsed`, or the option learner's training timer) plus the evaluation.",
        "",
        "| learner | training seed | evaluated | steps | episodes | task rate | secure task | "
        "verified laps | Type-A | Type-B | valid run | shield interventions | energy | "
        "wall time |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in targets:
        s = t["summary"]
        si = s.get("shield_interventions")
        lines.append(
            f"| {_learner(t)} | {t.get('seed', 0)} | "
            f"{'shielded' if t.get('evaluated_shielded') else 'unshielded'} | "
            f"{t['steps']} | {t['episodes']} | {pct(s['task_rate'])} | "
            f"{pct(s['secure_task_rate'])} | {s['laps']:.3g} | {pct(s['type_a_rate'])} | "
            f"{pct(s['type_b_rate'])} | {pct(s['valid_rate'])} | "
            f"{'–' if si is None else format(si, '.3g')} | {s['energy']:.3g} | "
            f"{t['seconds']:.0f} s |"
        )
    lines.append("")
    return lines


def _learner(t: dict) -> str:
    """The learner's label; an option learner's with its mask and entropy coefficient."""
    if "options" not in t:
        return t["learner"]
    ent = t.get("hyperparameters", {}).get("ent_coef")
    return f"{t['learner']} (mask {t['options']['mask']}, ent_coef {ent})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--compare", default=None, help="comparison.json of secmarl rl compare")
    ap.add_argument(
        "--block",
        choices=("main", "options"),
        default="main",
        help="main: the compare run and its targets (default); options: a target table alone",
    )
    ap.add_argument("--title", default=None, help="heading of the target table")
    ap.add_argument(
        "--target",
        action="append",
        default=[],
        help="target*.json of benchmarks/rl_target.py (repeatable: one table row each)",
    )
    ap.add_argument("--machine", default="the 2-core development machine, shared and loaded")
    ap.add_argument("--date", required=True, help="date of the runs (YYYY-MM-DD)")
    ap.add_argument(
        "--target-date",
        help="date of the --target runs when it is not --date (YYYY-MM-DD)",
    )
    ap.add_argument(
        "--target-machine", help="machine of the --target runs when it is not --machine"
    )
    ap.add_argument("--doc", default=str(DOC), help="the Markdown file to update")
    ap.add_argument("--check", action="store_true", help="exit 1 if the doc would change")
    args = ap.parse_args(argv)
    begin, end = BEGIN, END
    lines: list[str] = []
    if args.block == "main":
        if args.compare is None:
            print("error: --compare: required for the main block", file=sys.stderr)
            return 2
        lines = _compare_section(
            json.loads(Path(args.compare).read_text()), args.machine, args.date
        )
    else:
        begin = BEGIN.replace("rl-tables", "rl-tables-options")
        end = END.replace("rl-tables", "rl-tables-options")
        if not args.target:
            print("error: --target: at least one for the options block", file=sys.stderr)
            return 2
    if args.target:
        targets = [json.loads(Path(t).read_text()) for t in args.target]
        title = args.title or "Target benchmark (issue 15)"
        lines += _target_section(
            targets, args.target_machine or args.machine, args.target_date or args.date, title
        )
    doc = Path(args.doc)
    text = doc.read_text()
    if begin not in text or end not in text:
        print(f"error: {doc} has no {begin} ... {end} block", file=sys.stderr)
        return 2
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    new = head + begin + "\n" + "\n".join(lines) + end + tail
    if args.check:
        return int(new != text)
    doc.write_text(new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
