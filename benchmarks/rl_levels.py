"""The levels benchmark of issue 22: learners and zero-sample baselines on every task level.

``run`` trains, for each level (``SecureDrones-L<k>-v0``) and learner, one run per training
seed, logs a learning curve, evaluates the final policy with the verifier over randomised starts
and writes one JSON record per run (format ``secmarl.rl-levels/1``, docs/rl.md) into
``benchmarks/rl_results/levels/L<k>/<algorithm>-seed<s>.json``; the baselines (random,
random-masked, greedy, reference) are evaluated on the same starts
(``L<k>/<baseline>.json``).  ``report`` builds the tables (IQM with 95% stratified bootstrap
intervals over the seeds, probability of improvement, rliable; :mod:`secmarl.rl.aggregate`) and
the figure from the record files only::

    nice -n 10 .venv/bin/python benchmarks/rl_levels.py run --levels 0 1 \
        --learners ppo ppo-lag options --seeds 0 1 2 3 4 --steps 50000 --episodes 20
    .venv/bin/python benchmarks/rl_levels.py report [--doc docs/rl.md] \
        [--figure docs/img/rl_levels.png]

Learners: ``ppo`` (centralized PPO on the continuous inputs), ``ppo-lag`` (PPO-Lagrangian on
the cost, :mod:`secmarl.rl.lagrangian`), ``ppo-lag-acc`` (the same on the accepting-frontier
reward ``reward="acceptance"``), ``ppo-lag-sec`` (PPO-Lagrangian on the secure potential
``reward="secure-abstraction"``, trained in the level's own randomised environment, the
hyperparameters :data:`SEC_HYPERPARAMETERS`), ``options`` (option-level masked PPO with the
secure-product mask, :mod:`secmarl.rl.options_train`) and, when ``secmarl.rl.marl`` provides
``train_benchmarl``, ``mappo``, ``ippo``, ``masac`` (BenchMARL).

Environments: learners train in the level's scenario through :class:`secmarl.rl.factory.EnvConfig`
(the task's process noise and input disturbance, its episode length, initial region drawn from
the scenario's initial set, the drone at its centroid, the intruder's estimator observed); every
policy is evaluated in :func:`level_env` (``secmarl.envs.make(task_id)`` with the task's default
randomised starts and noise, same observation layout) on seeds ``EVAL_SEED + k``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "rl_results" / "levels"
FORMAT = "secmarl.rl-levels/1"
LEARNERS = (
    "ppo",
    "ppo-lag",
    "ppo-lag-acc",
    "ppo-sec",
    "ppo-lag-sec",
    "options",
    "mappo",
    "ippo",
    "masac",
)
CONTINUOUS = tuple(name for name in LEARNERS if name != "options")
#: The learners trained in the level's own environment on the secure potential.
SECURE = ("ppo-sec", "ppo-lag-sec")
#: Dual step of ``ppo-lag-sec``: an episode of 900 control periods can cost hundreds (Type-B
#: at every insecure sample), so the default step (0.05) drives ``lambda`` past any reward
#: within a few rollouts and the policy learns to stand still (measured: lambda 45.6 after
#: 10^5 steps of ``ppo-lag`` on L1, 0 laps).
SEC_LAMBDA_LR = 0.001
#: PPO of ``ppo-lag-sec``: longer rollouts and larger minibatches than the small-budget
#: defaults (:func:`secmarl.rl.algos.default_hyperparameters`), for budgets of 10^5-10^6 steps.
SEC_HYPERPARAMETERS = {"n_steps": 2048, "batch_size": 256, "n_epochs": 10}
BASELINES = ("random", "random-masked", "greedy", "reference")
#: Evaluation episodes use seeds ``EVAL_SEED + k`` (disjoint from training and curve seeds).
EVAL_SEED = 20_000
#: The verifier's lap threshold ``K`` of ``task`` per level: a reach-avoid task (level 0) is done
#: after its first accepting visit, a recurrence task after two laps.
LAPS = {0: 1, 1: 2, 2: 2, 3: 2}
METRICS = (
    "task_rate",
    "secure_task_rate",
    "type_a_rate",
    "type_b_rate",
    "safety_rate",
    "valid_rate",
    "laps",
    "energy",
    "return",
)
CURVE_KEYS = ("steps", "task_rate", "secure_task_rate", "type_a_rate", "type_b_rate", "laps")
#: The issue's target on level 1: a continuous low-level learner, IQM over seeds.
TARGET = {"level": 1, "task_rate": 0.8, "type_a_rate": 0.8, "type_b_rate": 0.8, "steps": 10**6}
BEGIN, END = "<!-- rl-levels:begin -->", "<!-- rl-levels:end -->"


def task_id(level: int) -> str:
    return f"SecureDrones-L{level}-v0"


def level_env(level: int, **options: Any) -> Any:
    """The evaluation environment of ``level``: the one place a level becomes an environment."""
    import secmarl.envs as envs

    return envs.make(
        task_id(level),
        intruder_in_observation=True,
        normalize_actions=False,
        invalid_move_penalty=2.0,
        **options,
    )


def level_config(level: int) -> Any:
    """The training :class:`~secmarl.rl.factory.EnvConfig` of ``level`` (module docstring)."""
    from secmarl.envs.tasks import spec
    from secmarl.rl.factory import EnvConfig

    s = spec(task_id(level))
    o = s.options()
    return EnvConfig(
        scenario=s.scenario,
        max_cycles=int(o["max_cycles"]),
        process_noise=float(o["process_noise"]),
        input_disturbance=float(o["input_disturbance"]),
        reward=str(o["reward"]),
    )


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for mod in ("secmarl", "stable_baselines3", "sb3_contrib", "torch", "rliable", "benchmarl"):
        try:
            out[mod] = str(__import__(mod).__version__)
        except Exception:  # not installed, or no __version__
            continue
    return out


def _evaluate(level: int, policy: Any, episodes: int) -> dict[str, Any]:
    from secmarl.rl.evaluate import evaluate_policy, json_safe, summarize
    from secmarl.rl.factory import scenario_and_wts

    cfg = level_config(level)
    scenario, wts = scenario_and_wts(cfg.scenario)
    env = policy.__dict__.get("_eval_env") or level_env(level)
    scores = evaluate_policy(
        env,
        policy,
        scenario,
        episodes=episodes,
        seed=EVAL_SEED,
        security=scenario.task.security,
        wts=wts,
        scenario_ref=cfg.scenario,
        lasso=False,
        laps=LAPS[level],
    )
    s = summarize(scores)
    out = {k: s[k] for k in METRICS}
    out.update({f"{k}_ci95": s[f"{k}_ci95"] for k in METRICS})
    out["episodes"] = s["episodes"]
    out["eval_seeds"] = [EVAL_SEED, EVAL_SEED + episodes - 1]
    out["per_episode_task"] = [bool(x.task) for x in scores]
    return json_safe(out)


def _curve_from_csv(path: Path, level: int) -> list[dict[str, float]]:
    import csv

    rows = []
    with path.open() as fh:
        for row in csv.DictReader(fh):
            r = {k: float(row[k]) for k in CURVE_KEYS if k in row}
            if LAPS[level] != 2:  # the option learner's curve scores K = 2; one episode per point
                ok = r["laps"] >= LAPS[level] and float(row["ltl3_violated_rate"]) == 0.0
                r["task_rate"] = float(ok)
                r["secure_task_rate"] = float(ok and r["type_a_rate"] and r["type_b_rate"])
            rows.append(r)
    return rows


def _train(
    level: int, learner: str, seed: int, steps: int, folder: Path, episodes: int
) -> tuple[Any, dict]:
    """Train one run; returns ``(policy for evaluation, extra record fields)`` (BenchMARL:
    ``(None, ...)`` with ``metrics`` already evaluated on the same starts)."""
    cfg = level_config(level)
    points = 20
    if learner in ("ppo", "ppo-lag", "ppo-lag-acc", *SECURE):
        from secmarl.rl.centralized import CentralizedEnv
        from secmarl.rl.lagrangian import LAMBDA_LR, train_ppo_cost
        from secmarl.rl.policies import SB3Policy, load_model

        if learner == "ppo-lag-acc":
            cfg = cfg.with_(reward="acceptance")
        if learner in SECURE:  # the level's own env: random starts, sensor noise, cost
            from secmarl.rl.factory import task_config

            cfg = task_config(task_id(level), reward="secure-abstraction")
        rec = train_ppo_cost(
            cfg,
            steps=steps,
            seed=seed,
            out=folder,
            lagrangian=learner not in ("ppo", "ppo-sec"),
            lambda_lr=SEC_LAMBDA_LR if learner in SECURE else LAMBDA_LR,
            curve_points=points + 1,
            laps=LAPS[level],
            progress_bar=False,
            label=learner,
            hyperparameters=SEC_HYPERPARAMETERS if learner in SECURE else None,
        )
        env = level_env(level, reward=cfg.reward)
        policy = SB3Policy(
            load_model(folder / "model.zip", "ppo"), CentralizedEnv(env), name=learner
        )
        policy._eval_env = env
        curve = [{k: r[k] for k in CURVE_KEYS} for r in rec["curve"]]
        extra = {
            "env_steps": rec["env_steps"],
            "curve": curve,
            "lagrangian": rec["lagrangian"],
            "dual_final_lambda": rec["dual"][-1]["lambda"] if rec["dual"] else 0.0,
            "reward": cfg.reward,
            "hyperparameters": rec["hyperparameters"],
            "train_env": cfg.to_dict(),
        }
        return policy, extra
    if learner == "options":
        from secmarl.rl._deps import require_maskable_ppo
        from secmarl.rl.options import OptionPolicy
        from secmarl.rl.options_train import train_options

        res = train_options(
            cfg.with_(shield=True),
            steps=steps,
            seed=seed,
            out=folder,
            eval_freq=max(1, steps // points),
            eval_episodes=1,
            progress_bar=False,
            label="options",
        )
        env = level_env(level)
        model = require_maskable_ppo().load(str(res.model_path), device="cpu")
        policy = OptionPolicy(model, env, name="options", secure=True, live=True)
        policy._eval_env = env
        extra = {
            "env_steps": res.record["env_steps"],
            "curve": _curve_from_csv(folder / "learning_curve.csv", level),
            "options": res.record["options"],
            "reward": cfg.reward,
        }
        return policy, extra
    from secmarl.rl import marl
    from secmarl.rl.evaluate import json_safe

    rec = marl.train_benchmarl(
        task_id(level), learner, seed, steps, str(folder), curve_points=points, eval_episodes=0
    )
    summary = marl.evaluate_benchmarl(folder, episodes=episodes, seed=EVAL_SEED, laps=LAPS[level])
    metrics = {k: summary[k] for k in METRICS}
    metrics.update({f"{k}_ci95": summary[f"{k}_ci95"] for k in METRICS})
    metrics["episodes"] = summary["episodes"]
    metrics["eval_seeds"] = [EVAL_SEED, EVAL_SEED + episodes - 1]
    metrics["per_episode_task"] = [bool(e["task"]) for e in summary.get("per_episode", [])]
    extra = {
        "env_steps": rec.get("steps", steps),
        "curve": rec.get("curve", []),
        "benchmarl": {k: rec[k] for k in ("options", "versions") if k in rec},
        "metrics": json_safe(metrics),
    }
    return None, extra


def _available(learner: str) -> bool:
    if learner not in ("mappo", "ippo", "masac"):
        return True
    try:
        from secmarl.rl import marl
        from secmarl.rl.marl._deps import require_benchmarl

        require_benchmarl()
        return hasattr(marl, "train_benchmarl") and hasattr(marl, "evaluate_benchmarl")
    except Exception:
        return False


def _record(level: int, algorithm: str, seed: int | None, steps: int, **fields: Any) -> dict:
    return {
        "format": FORMAT,
        "task": task_id(level),
        "level": level,
        "algorithm": algorithm,
        "kind": "baseline" if algorithm in BASELINES else "learner",
        "continuous": algorithm in CONTINUOUS,
        "seed": seed,
        "steps": int(steps),
        **fields,
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": f"shared 2-core {platform.machine()}",
        "versions": _versions(),
    }


def _write(path: Path, record: dict) -> None:
    """Write ``record`` atomically, undefined values (NaN) as ``null`` (strict JSON)."""
    from secmarl.rl.evaluate import json_safe

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(json_safe(record), indent=1, allow_nan=False) + "\n")
    tmp.replace(path)


def cmd_run(args: argparse.Namespace) -> int:
    import shutil
    import tempfile

    from secmarl.rl._deps import require_torch
    from secmarl.util.progress import Progress, format_seconds

    require_torch()
    learners = [x for x in args.learners if _available(x)]
    skipped = sorted(set(args.learners) - set(learners))
    if skipped:
        print(
            f"rl_levels: skipping {skipped} (BenchMARL not usable: secmarl.rl.marl / extra marl)",
            file=sys.stderr,
        )
    jobs: list[tuple[int, str, int | None]] = []
    for level in args.levels:
        if not args.no_baselines:
            jobs += [(level, b, None) for b in BASELINES]
        jobs += [(level, a, s) for s in args.seeds for a in learners]  # seeds outer: a cut
        # run still has every learner with its first seeds
    out = Path(args.out)
    todo = []
    for level, alg, seed in jobs:
        name = alg if seed is None else f"{alg}-seed{seed}"
        path = out / f"L{level}" / f"{name}.json"
        if path.exists() and not args.force:
            continue
        todo.append((level, alg, seed, path))
    bar = Progress("rl_levels run", len(todo), unit="runs", interval=0.0, enabled=not args.quiet)
    bar.update(0)
    started = time.monotonic()
    cpu_total = 0.0
    for k, (level, alg, seed, path) in enumerate(todo):
        t0 = time.process_time()
        if seed is None:
            from secmarl.rl.baselines import make_baseline
            from secmarl.rl.factory import scenario_and_wts

            cfg = level_config(level)
            env = level_env(level)
            scenario, wts = scenario_and_wts(cfg.scenario)
            pol = make_baseline(alg, env, scenario=scenario, wts=wts)
            pol._eval_env = env
            metrics = _evaluate(level, pol, args.episodes)
            cpu = time.process_time() - t0
            rec = _record(
                level,
                alg,
                None,
                0,
                cpu_seconds=round(cpu, 2),
                train_cpu_seconds=0.0,
                curve=[],
                metrics=metrics,
            )
        else:
            folder = Path(tempfile.mkdtemp(prefix=f"rl_levels_L{level}_{alg}_{seed}_"))
            try:
                steps = (
                    args.options_steps if alg == "options" and args.options_steps else args.steps
                )
                policy, extra = _train(level, alg, seed, steps, folder, args.episodes)
                t1 = time.process_time()
                metrics = (
                    extra.pop("metrics")
                    if policy is None
                    else _evaluate(level, policy, args.episodes)
                )
                t2 = time.process_time()
            finally:
                shutil.rmtree(folder, ignore_errors=True)
            cpu = t2 - t0
            rec = _record(
                level,
                alg,
                seed,
                steps,
                cpu_seconds=round(cpu, 2),
                train_cpu_seconds=round(t1 - t0, 2),
                eval_cpu_seconds=round(t2 - t1, 2),
                **extra,
                metrics=metrics,
            )
        rec["command"] = "python benchmarks/rl_levels.py " + " ".join(sys.argv[1:])
        _write(path, rec)
        cpu_total += cpu
        bar.update(k + 1)
        done = k + 1
        eta = (time.monotonic() - started) / done * (len(todo) - done)
        m = rec["metrics"]
        print(
            f"[{done}/{len(todo)}] L{level} {alg}"
            + ("" if seed is None else f" seed {seed}")
            + f": task {m['task_rate']:.0%}, Type-A {m['type_a_rate']:.0%}, "
            f"Type-B {m['type_b_rate']:.0%}, {cpu:.0f} s CPU; ETA {format_seconds(eta)}",
            file=sys.stderr,
            flush=True,
        )
    bar.close()
    verdict = _verdict(load_records(out))
    print(f"rl_levels run: {len(todo)} runs in {cpu_total:.0f} s CPU, records in {out}; {verdict}")
    return 0


# -- report --------------------------------------------------------------------------------------


def load_records(folder: str | Path) -> list[dict]:
    """Every record file ``folder/L<k>/*.json`` of format ``secmarl.rl-levels/1``."""
    out = []
    for path in sorted(Path(folder).glob("L*/*.json")):
        rec = json.loads(path.read_text())
        if rec.get("format") == FORMAT:
            out.append(rec)
    return out


def _groups(records: list[dict]) -> dict[int, dict[str, list[dict]]]:
    by: dict[int, dict[str, list[dict]]] = {}
    for r in records:
        by.setdefault(r["level"], {}).setdefault(r["algorithm"], []).append(r)
    return by


def _scores(runs: list[dict], key: str) -> list[float]:
    """The runs' values of ``key``; a run where it is undefined (``null``: ``laps`` of a run
    whose every evaluation episode left the abstraction) is left out."""
    return [float(r["metrics"][key]) for r in runs if r["metrics"][key] is not None]


def _target(by: dict[int, dict[str, list[dict]]]) -> tuple[bool, str]:
    from secmarl.rl.aggregate import iqm

    level = TARGET["level"]
    best = None
    for alg, runs in by.get(level, {}).items():
        if alg not in CONTINUOUS or runs[0]["steps"] > TARGET["steps"]:
            continue
        vals = {k: iqm(_scores(runs, k)) for k in ("task_rate", "type_a_rate", "type_b_rate")}
        met = all(vals[k] >= TARGET[k] for k in vals)
        cand = (met, vals["task_rate"], alg, runs[0]["steps"], len(runs), vals)
        best = cand if best is None or cand[:2] > best[:2] else best
    if best is None:
        return False, f"L{level} target (continuous learner): no run recorded"
    met, _, alg, steps, n, vals = best
    txt = (
        f"L{level} target (continuous learner >= 80 % task and Type-A/B within 1e6 steps): "
        f"{'met' if met else 'NOT met'}; best {alg} ({n} seeds x {steps} steps): IQM task "
        f"{vals['task_rate']:.0%}, Type-A {vals['type_a_rate']:.0%}, "
        f"Type-B {vals['type_b_rate']:.0%}"
    )
    return met, txt


def _verdict(records: list[dict]) -> str:
    return _target(_groups(records))[1]


def _fmt(e: Any) -> str:
    return f"{e.point:.2f} [{e.low:.2f}, {e.high:.2f}]"


def estimates(algs: dict[str, list[dict]], key: str) -> dict[str, Any]:
    """Per policy: learners the IQM over their runs with rliable's 95% stratified bootstrap
    interval; baselines (one run) their value over the evaluation episodes with its 95%
    episode interval (Wilson for rates, bootstrap for means; :mod:`secmarl.rl.stats`)."""
    from secmarl.rl.aggregate import Estimate, interval_estimates

    learners = [a for a in LEARNERS if a in algs]
    out: dict[str, Any] = {}
    for a in BASELINES:
        if a in algs:
            m = algs[a][0]["metrics"]
            low, high = m[f"{key}_ci95"]
            out[a] = Estimate(float(m[key]), float(low), float(high))
    if learners:
        scores = {a: _scores(algs[a], key) for a in learners}
        out.update(interval_estimates({a: v for a, v in scores.items() if v}))
    return out


def level_tables(level: int, algs: dict[str, list[dict]], key: str) -> list[str]:
    """The markdown tables of one level (module docstring of :mod:`secmarl.rl.aggregate`)."""
    from secmarl.rl.aggregate import poi_estimates, separated

    order = [a for a in (*BASELINES, *LEARNERS) if a in algs]
    est = {
        k: estimates(algs, k)
        for k in ("task_rate", "secure_task_rate", "type_a_rate", "type_b_rate", "laps")
    }
    lines = [
        f"**Level {level}** (`{task_id(level)}`, task = at least K = {LAPS[level]} verified "
        f"accepting laps, safety part never violated; {algs[order[0]][0]['metrics']['episodes']} "
        "evaluation episodes per run over randomised starts). Learners: IQM over the runs "
        "(training seeds) with its 95% stratified bootstrap interval (rliable); baselines (no "
        "training, one run): the value over the episodes with its 95% episode interval (Wilson "
        "for rates, bootstrap percentile for laps).",
        "",
        "| policy | runs | steps | task | secure task | Type-A | Type-B | laps | CPU s per run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for a in order:
        runs = algs[a]
        cpu = sum(r["cpu_seconds"] for r in runs) / len(runs)
        lines.append(
            f"| {a} | {len(runs)} | {runs[0]['steps']} | {_fmt(est['task_rate'][a])} | "
            f"{_fmt(est['secure_task_rate'][a])} | {_fmt(est['type_a_rate'][a])} | "
            f"{_fmt(est['type_b_rate'][a])} | {_fmt(est['laps'][a])} | {cpu:.0f} |"
        )
    learners = [a for a in order if a not in BASELINES]
    lines.append("")
    if len(learners) >= 1:
        pairs = {}
        for i, x in enumerate(learners):
            for y in learners[i + 1 :]:
                pairs[f"{x} > {y}"] = (_scores(algs[x], key), _scores(algs[y], key))
            if "greedy" in algs:
                pairs[f"{x} > greedy"] = (_scores(algs[x], key), _scores(algs["greedy"], key))
        poi = poi_estimates(pairs)
        lines += [
            f"Probability of improvement on `{key}` (95% stratified bootstrap interval); "
            "separated = the IQM intervals of the two do not overlap:",
            "",
            "| comparison | P(X > Y) | IQM intervals separated |",
            "|---|---|---|",
        ]
        for name, e in poi.items():
            x, _, y = name.partition(" > ")
            sep = separated(est[key][x].as_list()[1:], est[key][y].as_list()[1:])
            lines.append(f"| {name} | {_fmt(e)} | {'yes' if sep else 'no'} |")
        best = max(learners, key=lambda a: est[key][a].point)
        g = est[key].get("greedy")
        if g is not None:
            beats = est[key][best].low > g.point
            lines += [
                "",
                f"Best learner on `{key}`: **{best}** (IQM {est[key][best].point:.2f}); "
                f"{'beats' if beats else 'does not beat'} the zero-sample greedy baseline "
                f"({g.point:.2f}) (beats = the learner's lower interval bound is above "
                "greedy's score).",
            ]
    lines.append("")
    return lines


def plot(by: dict[int, dict[str, list[dict]]], path: Path, key: str) -> None:
    """Per level: learning curves (top) and the final evaluation with intervals (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    styles = {
        "random": (":", "0.5"),
        "random-masked": ("-.", "tab:brown"),
        "greedy": ("--", "tab:green"),
        "reference": ((0, (6, 2, 1, 2)), "k"),
    }
    levels = sorted(by)
    fig, axes = plt.subplots(
        2, len(levels), figsize=(6.2 * len(levels), 8.6), squeeze=False, layout="constrained"
    )
    colors = [
        "tab:blue",
        "tab:orange",
        "tab:purple",
        "tab:red",
        "tab:cyan",
        "tab:olive",
        "tab:pink",
    ]
    label = key.replace("_", " ")
    for j, level in enumerate(levels):
        algs = by[level]
        ax = axes[0, j]
        for c, a in enumerate(x for x in LEARNERS if x in algs):
            curves = [r["curve"] for r in algs[a] if r.get("curve") and key in r["curve"][0]]
            if not curves:
                continue
            n = min(len(cv) for cv in curves)
            steps = np.array([curves[0][i]["steps"] for i in range(n)])
            vals = np.array([[cv[i][key] for i in range(n)] for cv in curves])
            col = colors[c % len(colors)]
            ax.plot(steps, vals.mean(axis=0), color=col, lw=1.6, label=f"{a} ({len(curves)} seeds)")
            ax.fill_between(steps, vals.min(axis=0), vals.max(axis=0), color=col, alpha=0.12)
        for b in (x for x in BASELINES if x in algs):
            v = float(algs[b][0]["metrics"][key])
            ls, col = styles[b]
            ax.axhline(v, ls=ls, lw=1.3, color=col, label=f"{b} = {v:.2f}")
        learned = any(x in algs for x in LEARNERS)
        if not learned:  # said in the title: a text in the axes would cross the baselines
            ax.set_xticks([])
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("environment steps of training")
        ax.set_ylabel(f"{label} (1 curve episode per point)")
        ax.set_title(
            f"L{level}: learning curves, mean and min-max band over seeds"
            if learned
            else f"L{level}: baselines only (no learner runs recorded)",
            fontsize=10,
        )
        ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3)
        ax = axes[1, j]
        order = [a for a in (*BASELINES, *LEARNERS) if a in algs]
        est = estimates(algs, key)
        for yi, a in enumerate(order):
            e = est[a]
            base = a in BASELINES
            ax.errorbar(
                [e.point],
                [yi],
                xerr=[[e.point - e.low], [e.high - e.point]],
                fmt="s" if base else "o",
                mfc="white" if base else "k",
                capsize=4,
                color="0.4" if base else "k",
            )
            ax.text(1.1, yi, f"{e.point:.2f}", va="center", fontsize=8)
        ax.set_yticks(
            np.arange(len(order)),
            [f"{a} (episodes)" if a in BASELINES else f"{a} ({len(algs[a])} seeds)" for a in order],
            fontsize=8,
        )
        ax.set_xlim(-0.05, 1.25)
        ax.set_xticks([0, 0.25, 0.5, 0.75, 1.0])
        ax.set_ylim(len(order) - 0.5, -0.5)
        ax.set_xlabel(f"{label} with 95% interval")
        ax.set_title(
            f"L{level}: final evaluation (dot: IQM over seeds, square: over episodes)", fontsize=10
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def cmd_report(args: argparse.Namespace) -> int:
    records = load_records(args.out)
    if not records:
        print(f"rl_levels report: no records in {args.out}", file=sys.stderr)
        return 1
    by = _groups(records)
    lines = [BEGIN, ""]
    cmds = sorted({r.get("command", "") for r in records})
    dates = sorted({r["date"][:10] for r in records})
    cpu = sum(r["cpu_seconds"] for r in records)
    lines += [
        f"Generated by `python benchmarks/rl_levels.py report` from {len(records)} records in "
        f"`benchmarks/rl_results/levels/` (runs of {', '.join(dates)} on a shared 2-core x86_64 "
        f"machine, {cpu:.0f} CPU s in total), written by:",
        "",
        *[f"* `{c}`" for c in cmds],
        "",
    ]
    for level in sorted(by):
        lines += level_tables(level, by[level], args.metric)
    met, txt = _target(by)
    lines += [f"**Target of issue 22:** {txt}.", "", END]
    text = "\n".join(lines) + "\n"
    if args.doc:
        doc = Path(args.doc)
        old = doc.read_text()
        if BEGIN in old and END in old:
            new = old[: old.index(BEGIN)] + text.rstrip("\n") + old[old.index(END) + len(END) :]
        else:
            new = old.rstrip("\n") + "\n\n" + text
        doc.write_text(new)
    else:
        print(text)
    if args.figure:
        plot(by, Path(args.figure), args.metric)
    print(f"rl_levels report: {len(records)} records, {len(by)} levels; {txt}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="train, evaluate and write records")
    r.add_argument("--levels", type=int, nargs="+", default=[0, 1], choices=range(4))
    r.add_argument("--learners", nargs="*", default=["ppo", "ppo-lag", "options"], choices=LEARNERS)
    r.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    r.add_argument("--steps", type=int, default=50_000, help="environment steps per run")
    r.add_argument(
        "--options-steps",
        type=int,
        default=None,
        help="steps of the options learner (default --steps)",
    )
    r.add_argument("--episodes", type=int, default=20, help="evaluation episodes per run")
    r.add_argument("--out", default=str(OUT))
    r.add_argument("--no-baselines", action="store_true")
    r.add_argument("--force", action="store_true", help="re-run runs whose record exists")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    p = sub.add_parser("report", help="tables and figure from the record files")
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--doc", default=None, help="replace the rl-levels block of this markdown file")
    p.add_argument("--figure", default=None, help="write the figure (PNG) here")
    p.add_argument("--metric", default="secure_task_rate", help="the separating metric")
    args = ap.parse_args(argv)
    return cmd_run(args) if args.cmd == "run" else cmd_report(args)


if __name__ == "__main__":
    sys.exit(main())
