"""One point of a learning curve: the verified rates of a policy after some training steps."""

from __future__ import annotations

from typing import Any

from secmarl.rl.evaluate import evaluate_policy, summarize
from secmarl.rl.records import CURVE_FIELDS, CURVE_SEED_OFFSET

__all__ = ["curve_point"]


def curve_point(
    env: Any,
    policy: Any,
    scenario: Any,
    *,
    wts: Any,
    scenario_ref: str,
    seed: int,
    episodes: int,
    steps: int,
    **options: Any,
) -> dict[str, float]:
    """One learning-curve row (:data:`secmarl.rl.records.CURVE_FIELDS`) after ``steps`` steps.

    ``policy`` flies ``episodes`` verified episodes in ``env`` on the seeds
    ``CURVE_SEED_OFFSET + seed + k`` (:func:`evaluate_policy`, the scenario's own security
    kind; ``options`` are its further keywords, e.g. ``lasso`` and ``laps``), and the row
    holds ``steps`` and the :func:`summarize` rates.
    """
    scores = evaluate_policy(
        env,
        policy,
        scenario,
        episodes=episodes,
        seed=CURVE_SEED_OFFSET + seed,
        security=scenario.task.security,
        wts=wts,
        scenario_ref=scenario_ref,
        **options,
    )
    summary = summarize(scores)
    return {"steps": int(steps), **{k: float(summary[k]) for k in CURVE_FIELDS[1:]}}
