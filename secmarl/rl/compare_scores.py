"""The per-policy records of a comparison: policies scored by name, learners over their seeds.

:func:`evaluate_specs` scores policies given as ``(name, spec)``, ``spec`` as in ``secmarl rl
eval --policy``, each in the environment it was trained in, with the verifier on the same
evaluation seeds, into one :func:`secmarl.rl.evaluate.summarize` record per policy.
:func:`aggregate_seeds` turns a learner's records of several training seeds into one record
whose intervals are over the training seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from secmarl.rl.factory import EnvConfig

__all__ = ["evaluate_specs", "aggregate_seeds"]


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
    from secmarl.rl.policies import load_policy, spec_model_path
    from secmarl.rl.records import read_train_record

    scenario, wts = scenario_and_wts(config.scenario)
    # rollout headers name the scenario by absolute path (the verifier resolves relative paths
    # against the log's folder) or by packaged name
    ref = config.absolute().scenario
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
    bootstrap percentile interval over the seeds' values
    (:func:`~secmarl.rl.stats.bootstrap_interval`): the spread between training runs, not the
    evaluation noise, and inside the seeds' range, so a rate stays in ``[0, 1]`` and a count is
    never negative (a Student-t interval over 2-3 seeds is not).  With so few seeds it is a
    rough band, narrower than the true uncertainty: the per-seed values are kept as
    ``<key>_seeds``.  The pooled interval over all episodes stays available as
    ``<key>_episodes_ci95`` for rates (Wilson); ``per_seed`` keeps the full records.
    """
    from secmarl.rl.evaluate import MEAN_FIELDS, RATE_FIELDS
    from secmarl.rl.stats import bootstrap_interval, rate_interval

    seeds = sorted(per_seed)
    recs = [per_seed[k] for k in seeds]
    episodes = sum(int(r["episodes"]) for r in recs)
    out: dict[str, Any] = {"episodes": episodes, "training_seeds": seeds}
    for key, kind in [(k, "rate") for k, _ in RATE_FIELDS] + [(k, "mean") for k, _ in MEAN_FIELDS]:
        vals = [float(r[key]) if r.get(key) is not None else math.nan for r in recs]
        m = bootstrap_interval(vals)
        lo, hi = m.low, m.high
        if kind == "rate":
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
