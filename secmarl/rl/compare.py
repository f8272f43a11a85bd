"""The one-command experiment: reference planner vs. random vs. PPO (plain, penalised, shielded).

:func:`compare` trains PPO three times in the same environment (identical observation, seeds and
budget): plain, with the intruder wrapper's security penalty, and inside the security shield
(:mod:`secmarl.rl.shield`), each with ``seeds`` training seeds; it scores all policies with the
verifier on the same evaluation seeds, and writes into ``out``:

``comparison.md``
    The table (rates with 95% Wilson intervals, means with 95% t intervals) and the budget.
``comparison.png``
    Top left: bars of the LTL, Type-A, Type-B and detection rates with their intervals.  Top
    right: accepting automaton visits per episode over training (dashed: the evaluated value of
    the reference and random policies).  Bottom: learning curves of both PPO runs over training
    steps, task (verified LTL, LTL3 violated, run of the abstraction) and security (Type-A,
    Type-B, intruder detection).
``comparison.json``
    ``{"format": "secmarl.rl-comparison/1", "budget": {...}, "policies": {...}}``.
``ppo/``, ``ppo_sec/``, ``ppo_shield/``
    The training runs (see :mod:`secmarl.rl.train`), one ``seed-<s>/`` folder per training
    seed when ``seeds > 1``.
``rollouts/<policy>/``
    Every evaluation episode as a ``secmarl.rollout/1`` log, to re-check with ``secmarl verify``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from secmarl._atomic import atomic_path
from secmarl.errors import InputError
from secmarl.rl.factory import DEFAULT_INVALID_MOVE_PENALTY, DEFAULT_REWARD, EnvConfig

__all__ = [
    "ComparisonResult",
    "compare",
    "evaluate_specs",
    "format_table",
    "plot_comparison",
    "DEFAULT_STEPS",
    "DEFAULT_EPISODES",
    "DEFAULT_PENALTY",
    "DEFAULT_SEEDS",
    "aggregate_seeds",
]

COMPARISON_FORMAT = "secmarl.rl-comparison/1"
DEFAULT_STEPS = 50_000
DEFAULT_EPISODES = 10
DEFAULT_PENALTY = 1.0
DEFAULT_SEEDS = 3

_TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    # (json key, header, kind)
    ("task_rate", "task (>=K laps, safe)", "rate"),
    ("secure_task_rate", "secure task", "rate"),
    ("laps", "verified laps", "mean"),
    ("safety_rate", "safety part", "rate"),
    ("ltl_rate", "LTL", "rate"),
    ("ltl3_satisfied_rate", "LTL3 sat.", "rate"),
    ("ltl3_violated_rate", "LTL3 viol.", "rate"),
    ("type_a_rate", "Type-A", "rate"),
    ("type_b_rate", "Type-B", "rate"),
    ("detection_rate", "detected", "rate"),
    ("valid_rate", "valid run", "rate"),
    ("energy", "energy", "mean"),
    ("path_cost", "path cost", "mean"),
    ("return", "return", "mean"),
    ("contacts", "contacts", "mean"),
    ("invalid_moves", "inv. moves", "mean"),
    ("accepting_visits", "acc. visits", "mean"),
)


@dataclass(frozen=True)
class ComparisonResult:
    """Paths of the outputs and the per-policy summaries."""

    out: Path
    markdown: Path
    figure: Path
    json: Path
    policies: dict[str, dict[str, Any]]


# -- formatting ---------------------------------------------------------------------------------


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


# -- evaluation of several policies -------------------------------------------------------------


def evaluate_specs(
    specs: Sequence[tuple[str, str]],
    config: EnvConfig,
    *,
    episodes: int,
    seed: int = 0,
    security: str | None = None,
    rollout_dir: str | Path | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """Score policies given as ``(name, spec)`` with ``spec`` as in ``secmarl rl eval --policy``.

    Reference and random act in the environment of ``config``; a model acts in the environment
    recorded in its ``train.json`` (same scenario as ``config``; the security penalty of
    ``config`` is used for every policy, so returns are comparable).
    """
    from secmarl.rl.evaluate import evaluate_policy, summarize
    from secmarl.rl.factory import make_parallel_env, scenario_and_wts
    from secmarl.rl.policies import load_policy, read_train_record, spec_model_path

    scenario, wts = scenario_and_wts(config.scenario)
    # rollout headers name the scenario by absolute path (the verifier resolves relative paths
    # against the log's folder) or by packaged name
    ref = os.path.abspath(config.scenario) if os.path.isfile(config.scenario) else config.scenario
    results: dict[str, dict[str, Any]] = {}
    for name, spec in specs:
        cfg = config
        model_path = spec_model_path(spec)
        if model_path is not None:
            record = read_train_record(model_path)
            if record is not None and "env" in record:
                trained = EnvConfig.from_dict(record["env"], file=str(Path(spec).parent))
                cfg = trained.with_(
                    scenario=config.scenario,
                    max_cycles=config.max_cycles,
                    security_penalty=config.security_penalty,
                    invalid_move_penalty=config.invalid_move_penalty,
                    process_noise=config.process_noise,
                    input_disturbance=config.input_disturbance,
                )
        env = make_parallel_env(cfg)
        try:
            policy = load_policy(spec, env, scenario=config.scenario, security=security)
            folder = None if rollout_dir is None else Path(rollout_dir) / name
            scores = evaluate_policy(
                env,
                policy,
                scenario,
                episodes=episodes,
                seed=seed,
                security=security,
                rollout_dir=folder,
                wts=wts,
                scenario_ref=ref,
                name=name,
                progress=None if progress is None else (lambda k, n, nm=name: progress(nm, k, n)),
            )
        finally:
            env.close()
        results[name] = summarize(scores)
    return results


def aggregate_seeds(per_seed: Mapping[int, Mapping[str, Any]]) -> dict[str, Any]:
    """One learner's record over training seeds from its per-seed :func:`summarize` records.

    Every rate and mean becomes the mean over training seeds, and ``<key>_ci95`` the 95%
    Student-t interval over the seeds' values (rates clipped to ``[0, 1]``): the spread a new
    training run would show, not the evaluation noise.  The pooled interval over all episodes
    stays available as ``<key>_episodes_ci95`` for rates (Wilson), the per-seed values as
    ``<key>_seeds``; ``per_seed`` keeps the full records.
    """
    from secmarl.rl.evaluate import MEAN_FIELDS, RATE_FIELDS
    from secmarl.rl.stats import mean_interval, rate_interval

    seeds = sorted(per_seed)
    recs = [per_seed[k] for k in seeds]
    episodes = sum(int(r["episodes"]) for r in recs)
    out: dict[str, Any] = {"episodes": episodes, "training_seeds": seeds}
    for key, kind in [(k, "rate") for k, _ in RATE_FIELDS] + [(k, "mean") for k, _ in MEAN_FIELDS]:
        vals = [float(r[key]) if r.get(key) is not None else math.nan for r in recs]
        m = mean_interval(vals)
        lo, hi = m.low, m.high
        if kind == "rate":
            lo, hi = max(0.0, lo), min(1.0, hi)
            succ = sum(
                round(v * int(r["episodes"]))
                for v, r in zip(vals, recs, strict=True)
                if math.isfinite(v)
            )
            out[f"{key}_episodes_ci95"] = rate_interval(int(succ), episodes).as_list()
        out[key] = m.mean
        out[f"{key}_ci95"] = [lo, hi]
        out[f"{key}_seeds"] = vals
    out["ltl3"] = {v: sum(r["ltl3"][v] for r in recs) for v in recs[0]["ltl3"]}
    out["seeds"] = recs[0]["seeds"]
    out["invalid_runs"] = sorted({e for r in recs for e in r.get("invalid_runs", [])})[:3]
    out["per_seed"] = {str(k): dict(r) for k, r in zip(seeds, recs, strict=True)}
    return out


# -- figure -------------------------------------------------------------------------------------

_BAR_KEYS = (
    ("task_rate", "task"),
    ("secure_task_rate", "secure task"),
    ("ltl_rate", "LTL"),
    ("type_a_rate", "Type-A"),
    ("type_b_rate", "Type-B"),
    ("detection_rate", "detected"),
)
_TASK_CURVES = (
    ("task_rate", "task (>=K laps, safe)", "-"),
    ("ltl_rate", "LTL", "-."),
    ("ltl3_violated_rate", "LTL3 violated", ":"),
    ("valid_rate", "run of the abstraction", "--"),
)
_SECURITY_CURVES = (
    ("type_a_rate", "Type-A", "-"),
    ("type_b_rate", "Type-B", "--"),
    ("detection_rate", "detected", ":"),
)


def _read_curve(path: Path) -> dict[str, list[float]]:
    import csv

    if not path.is_file():
        return {}
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}


def _seeded(read: Mapping[str, Any]) -> bool:
    return any(n > 1 for _, _, _, n in read.values())


def _mean_curve(paths: Path | str | Sequence[Path | str]):
    """``(mean, low, high, n)`` of the learning curves of ``n`` training seeds, per column
    (min and max over seeds as the band), cut to the points all runs have."""
    import numpy as np

    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    curves = [c for c in (_read_curve(Path(p)) for p in paths) if c.get("steps")]
    if not curves:
        return {}, {}, {}, 0
    length = min(len(c["steps"]) for c in curves)
    keys = [k for k in curves[0] if all(k in c for c in curves)]
    stack = {k: np.array([c[k][:length] for c in curves], dtype=float) for k in keys}
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-nan columns stay nan
        mean = {k: np.nanmean(v, axis=0).tolist() for k, v in stack.items()}
        low = {k: np.nanmin(v, axis=0).tolist() for k, v in stack.items()}
        high = {k: np.nanmax(v, axis=0).tolist() for k, v in stack.items()}
    return mean, low, high, len(curves)


def plot_comparison(
    policies: Mapping[str, Mapping[str, Any]],
    curves: Mapping[str, Path | Sequence[Path]],
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """Write the comparison figure (labelled bars with 95% intervals, learning curves).

    ``curves`` maps a learner to its ``learning_curve.csv`` or to one per training seed (then
    the mean is drawn with a min-max band over the seeds).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(2, 2, figsize=(17, 10), constrained_layout=True)
    (ax_bar, ax_acc), (ax_task, ax_sec) = axes
    names = list(policies)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {name: colours[k % len(colours)] for k, name in enumerate(names)}
    for k, name in enumerate(curves):
        colour.setdefault(name, colours[(len(names) + k) % len(colours)])

    width = 0.8 / max(1, len(names))
    x = np.arange(len(_BAR_KEYS))
    for k, name in enumerate(names):
        rec = policies[name]
        vals = np.array([rec[key] for key, _ in _BAR_KEYS], dtype=float)
        lo = np.array([rec[f"{key}_ci95"][0] for key, _ in _BAR_KEYS], dtype=float)
        hi = np.array([rec[f"{key}_ci95"][1] for key, _ in _BAR_KEYS], dtype=float)
        yerr = np.vstack([np.clip(vals - lo, 0, None), np.clip(hi - vals, 0, None)])
        bars = ax_bar.bar(
            x + (k - (len(names) - 1) / 2) * width,
            np.nan_to_num(vals),
            width,
            yerr=np.nan_to_num(yerr),
            capsize=3,
            color=colour[name],
            label=f"{name} (n={rec['episodes']})",
        )
        ax_bar.bar_label(
            bars,
            labels=["–" if not np.isfinite(v) else f"{100 * v:.0f}" for v in vals],
            padding=2,
            fontsize=6,
            rotation=90,
        )
    ax_bar.set_xticks(x, [label for _, label in _BAR_KEYS])
    ax_bar.set_ylim(0, 1.18)
    ax_bar.set_ylabel("fraction of evaluation episodes")
    seeded = any(len(rec.get("training_seeds", [])) > 1 for rec in policies.values())
    ax_bar.set_title(
        "verified outcomes in %\n(95% intervals: "
        + ("t over training seeds for learners,\n" if seeded else "")
        + "Wilson over episodes otherwise)"
    )
    ax_bar.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))

    read = {name: _mean_curve(p) for name, p in curves.items()}
    for ax, keys, title_ in (
        (ax_task, _TASK_CURVES, "learning curves: task (verifier)"),
        (ax_sec, _SECURITY_CURVES, "learning curves: security (verifier, intruder)"),
    ):
        for k, (name, (curve, low, high, n)) in enumerate(read.items()):
            if not curve.get("steps"):
                continue
            # runs with equal rates would hide each other: shift each run's curves a little
            shift = 0.015 * (k - (len(read) - 1) / 2)
            for j, (key, label, style) in enumerate(keys):
                if key in curve:
                    ax.plot(
                        curve["steps"],
                        np.asarray(curve[key], dtype=float) + shift,
                        style,
                        color=colour[name],
                        marker="osv"[j % 3],
                        markersize=4,
                        label=f"{name}: {label}" + (f" (mean of {n} seeds)" if n > 1 else ""),
                    )
                    if n > 1:
                        ax.fill_between(
                            curve["steps"],
                            np.asarray(low[key], dtype=float) + shift,
                            np.asarray(high[key], dtype=float) + shift,
                            color=colour[name],
                            alpha=0.12,
                        )
        ax.set_xlabel("training steps")
        ax.set_ylabel("fraction of learning-curve episodes\n(runs offset by 0.015)")
        ax.set_ylim(-0.04, 1.06)
        ax.set_title(title_ + ("\nbands: min-max over training seeds" if _seeded(read) else ""))
        if ax.lines:  # beside the axes: inside, the legend would hide the curves at 0 and 1
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))

    for name, (curve, low, high, n) in read.items():
        if curve.get("steps") and "accepting_visits" in curve:
            ax_acc.plot(
                curve["steps"],
                curve["accepting_visits"],
                "-o",
                color=colour[name],
                markersize=3,
                label=f"{name} (learning curve" + (f", mean of {n} seeds)" if n > 1 else ")"),
            )
            if n > 1:
                ax_acc.fill_between(
                    curve["steps"],
                    low["accepting_visits"],
                    high["accepting_visits"],
                    color=colour[name],
                    alpha=0.12,
                )
    for name in names:
        if name in read:
            continue
        v = policies[name].get("accepting_visits")
        if v is not None and np.isfinite(v):
            ax_acc.axhline(v, color=colour[name], lw=1.2, ls="--", label=f"{name} (evaluation)")
    ax_acc.set_xlabel("training steps")
    ax_acc.set_ylabel("accepting automaton visits per episode")
    ax_acc.set_title("task progress")
    if ax_acc.lines:
        ax_acc.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    out = Path(path)
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return out


# -- the experiment -----------------------------------------------------------------------------


def _finished_run(
    where: Path, steps: int, seed: int, penalty: float, shield: bool
) -> dict[str, Any] | None:
    """The ``train.json`` of a finished run in ``where`` with this budget, else ``None``."""
    try:
        record = json.loads((where / "train.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    env = record.get("env", {})
    same = (
        record.get("steps") == steps
        and record.get("seed") == seed
        and float(env.get("security_penalty", -1)) == float(penalty)
        and bool(env.get("shield", False)) == bool(shield)
        and (where / "model.zip").is_file()
    )
    return record if same else None


def _versions() -> dict[str, str]:
    import importlib.metadata as md
    import platform

    out = {"python": platform.python_version()}
    for pkg in ("secmarl", "stable-baselines3", "torch", "gymnasium", "pettingzoo", "numpy"):
        with contextlib.suppress(md.PackageNotFoundError):
            out[pkg] = md.version(pkg)
    return out


def _atomic_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def _seed_text(budget: Mapping[str, Any]) -> str:
    seeds = budget.get("training_seeds") or [budget["seed"]]
    return ", ".join(str(s) for s in seeds)


def _train_text(budget: Mapping[str, Any]) -> str:
    per = budget.get("train_seconds") or {}
    total = sum(sum(v) for v in per.values())
    return f"{total:.0f} s for {sum(len(v) for v in per.values())} runs"


def _markdown(
    policies: Mapping[str, Mapping[str, Any]], budget: Mapping[str, Any], command: str
) -> str:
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
        "Task (>=K laps, safe): the verifier's finite-log score (docs/rl.md, K = 2 accepting laps "
        "of one live run of the task automaton, safety part of the task never violated); "
        "secure task: and Type-A/B secure on the logged prefix.  "
        + (
            f"PPO rows: mean over {len(budget['training_seeds'])} training seeds with the 95% "
            "Student-t interval over the seeds (rates clipped to [0, 1]); reference and random "
            "rows: intervals over evaluation episodes.  "
            if len(budget.get("training_seeds", [0])) > 1
            else ""
        ),
        "Rates: fraction of episodes with 95% Wilson interval; other columns: mean with 95% "
        "Student-t interval.  LTL is verified on the infinite run (lasso for the reference "
        "planner, stutter convention otherwise); LTL3 is the three-valued verdict of the finite "
        "log alone (a `G F` task is never satisfied by one, violated is what counts); "
        "Type-A/B are the verifier's; detected is the intruder wrapper's online estimate; "
        "valid run: the log is a run of the abstraction (runs that are not count as failing LTL "
        "and both securities).  See docs/rl.md.",
        "",
        format_table(policies),
    ]
    return "\n".join(lines)


def compare(
    scenario: str = "two_drones",
    *,
    steps: int = DEFAULT_STEPS,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    security_penalty: float = DEFAULT_PENALTY,
    max_cycles: int = 480,
    process_noise: float = 0.0,
    input_disturbance: float = 0.0,
    reward: str = DEFAULT_REWARD,
    invalid_move_penalty: float = DEFAULT_INVALID_MOVE_PENALTY,
    out: str | os.PathLike = "rl_compare",
    curve_points: int = 5,
    curve_episodes: int = 3,
    progress_bar: bool = True,
    hyperparameters: Mapping[str, Any] | None = None,
    command: str | None = None,
    log: Callable[[str], None] | None = None,
    seeds: int = DEFAULT_SEEDS,
    shield: bool = True,
    resume: bool = False,
) -> ComparisonResult:
    """Train PPO without and with the security penalty and compare with reference and random.

    Parameters
    ----------
    scenario
        Scenario path or packaged name (default: the case study).
    steps
        PPO training steps per run.
    episodes
        Evaluation episodes per policy.
    seed
        Seed of the training runs and first evaluation seed.
    security_penalty
        Penalty weight of the second PPO run (must be > 0).
    max_cycles
        Episode length in control periods (training and evaluation).
    process_noise, input_disturbance
        Noise of the environment (training and evaluation; 0: the deterministic case study).
    reward
        The environment's reward (training and the reported return), see :class:`EnvConfig`.
    invalid_move_penalty
        Penalty of a region switch that is no move of the abstraction (training and the
        reported return), see :class:`EnvConfig`.
    out
        Output folder.
    curve_points, curve_episodes
        Learning-curve points per run and episodes per point.
    seeds
        Training seeds per learner (``seed .. seed + seeds - 1``, default 3).  With more than
        one, each learner's runs go to ``<run>/seed-<s>/`` and its table row is the mean over
        training seeds with a 95% t interval over them (:func:`aggregate_seeds`); with one,
        the run is ``<run>/`` and the intervals are over evaluation episodes.
    shield
        Also train ``ppo+shield`` (``ppo_shield/``): PPO without penalty inside the security
        shield (:mod:`secmarl.rl.shield`), trained and evaluated shielded.
    resume
        Reuse a finished run already in ``out`` (its ``train.json`` has the same steps, seed,
        security penalty and shield) instead of training it again, e.g. after an interrupted
        evaluation; its recorded training time is reported.
    """
    from secmarl.rl._deps import require_torch
    from secmarl.rl.evaluate import json_safe
    from secmarl.rl.train import train

    if security_penalty <= 0:
        raise InputError(f"must be > 0, got {security_penalty}", field="security_penalty")
    if episodes < 1:
        raise InputError(f"must be >= 1, got {episodes}", field="episodes")
    if seeds < 1:
        raise InputError(f"must be >= 1, got {seeds}", field="seeds")
    say = log or (lambda msg: print(msg, file=sys.stderr))
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    config = EnvConfig(
        scenario=scenario,
        max_cycles=max_cycles,
        process_noise=process_noise,
        input_disturbance=input_disturbance,
        reward=reward,
        invalid_move_penalty=invalid_move_penalty,
    )
    train_seeds = [seed + k for k in range(seeds)]
    runs: dict[str, dict[int, Path]] = {}
    train_seconds: dict[str, list[float]] = {}
    learners = [("ppo", 0.0, False, "ppo"), ("ppo+sec", security_penalty, False, "ppo_sec")]
    if shield:
        learners.append(("ppo+shield", 0.0, True, "ppo_shield"))
    for name, penalty, shielded, folder in learners:
        for s in train_seeds:
            where = out_dir / folder if seeds == 1 else out_dir / folder / f"seed-{s}"
            done = _finished_run(where, steps, s, penalty, shielded) if resume else None
            if done is not None:
                say(f"reusing {name} (seed {s}) from {where}")
                runs.setdefault(name, {})[s] = where
                train_seconds.setdefault(name, []).append(float(done["seconds"]))
                continue
            say(f"training {name} ({steps} steps, security penalty {penalty}, seed {s}) -> {where}")
            result = train(
                config.with_(security_penalty=penalty, shield=shielded),
                algo="ppo",
                steps=steps,
                seed=s,
                out=where,
                progress_bar=progress_bar,
                eval_freq=max(1, steps // max(1, curve_points)),
                eval_episodes=curve_episodes,
                hyperparameters=hyperparameters,
                label=name,
            )
            runs.setdefault(name, {})[s] = result.out
            train_seconds.setdefault(name, []).append(round(result.seconds, 3))
    trained = time.perf_counter()
    say(f"evaluating {2 + len(runs) * seeds} policies x {episodes} episodes")
    specs = [("reference", "reference"), ("random", "random")]
    for name, by_seed in runs.items():
        for s, path in by_seed.items():
            specs.append((name if seeds == 1 else f"{name}/seed-{s}", str(path / "model.zip")))
    scored = evaluate_specs(
        specs,
        config,
        episodes=episodes,
        seed=seed,
        rollout_dir=out_dir / "rollouts",
        progress=lambda name, k, n: say(f"  {name}: episode {k}/{n}") if k == n else None,
    )
    policies = {k: scored[k] for k in ("reference", "random")}
    for name, by_seed in runs.items():
        if seeds == 1:
            policies[name] = scored[name]
        else:
            policies[name] = aggregate_seeds({s: scored[f"{name}/seed-{s}"] for s in by_seed})
    seconds = time.perf_counter() - started
    budget = {
        "scenario": scenario,
        "algo": "ppo",
        "steps": steps,
        "episodes": episodes,
        "seed": seed,
        "security_penalty": security_penalty,
        "max_cycles": max_cycles,
        "process_noise": process_noise,
        "input_disturbance": input_disturbance,
        "reward": reward,
        "invalid_move_penalty": invalid_move_penalty,
        "seconds": seconds,
        "threads": int(require_torch().get_num_threads()),
        "training_seeds": train_seeds,
        "train_seconds": train_seconds,
        "eval_seconds": round(time.perf_counter() - trained, 3),
        "versions": _versions(),
    }
    cmd = command or (
        f"secmarl rl compare --scenario {scenario} --steps {steps} --episodes {episodes} "
        f"--seed {seed} --security-penalty {security_penalty} --max-cycles {max_cycles} "
        f"--process-noise {process_noise} --input-disturbance {input_disturbance} "
        f"--reward {reward} --invalid-move-penalty {invalid_move_penalty} --seeds {seeds} "
        f"--out {out}"
    )
    md = out_dir / "comparison.md"
    _atomic_text(md, _markdown(policies, budget, cmd))
    js = out_dir / "comparison.json"
    _atomic_text(
        js,
        json.dumps(
            json_safe(
                {
                    "format": COMPARISON_FORMAT,
                    "command": cmd,
                    "budget": budget,
                    "policies": policies,
                }
            ),
            indent=2,
            allow_nan=False,
        )
        + "\n",
    )
    png = plot_comparison(
        policies,
        {
            name: [p / "learning_curve.csv" for p in by_seed.values()]
            for name, by_seed in runs.items()
        },
        out_dir / "comparison.png",
        title=f"{scenario}: PPO {steps} steps/run x {seeds} training seed(s) (reward {reward}), "
        f"{episodes} evaluation episodes per policy and seed",
    )
    return ComparisonResult(out=out_dir, markdown=md, figure=png, json=js, policies=policies)
