"""``secmarl demo --opacity THETA``: what the demo reports about a randomised plan (issue 21).

The randomised plan (:func:`secmarl.plan.opacity.opacity_plan`) is a mixture of runs; the
reference policy draws one from the demo's ``--seed`` and flies it.  :func:`report_mixture`
lists the runs with their probabilities and names the one drawn; :func:`score_episode` scores
the flown rollout as ``secmarl verify --policy`` does (the policy-aware intruder's largest
posterior, against the bound ``THETA``).
"""

from __future__ import annotations

from typing import Any

__all__ = ["report_mixture", "score_episode"]


def _frac(p) -> str:
    return f"{p.numerator}/{p.denominator}"


def report_mixture(report, op, policy, seed: int) -> None:
    """The mixture's runs, the bound, and the run drawn from ``seed``."""
    peak = op.max_posterior
    report(
        f"  policy randomised: {len(op.runs)} runs, posterior bound theta {op.theta:g} "
        f"(largest posterior {_frac(peak)}), expected J = {op.cost:.4f} "
        f"(deterministic plan {op.deterministic_cost:.4f})"
    )
    for j, r in enumerate(op.runs):
        mark = "  <- drawn" if j == policy.run_index else ""
        report(f"         run {j}: probability {_frac(r.probability)}, J = {r.cost:.4f}{mark}")
    report(
        f"  drawn  run {policy.run_index} (probability {_frac(policy.run_probability)}) "
        f"from seed {seed}"
    )


def score_episode(rollout_path, scenario, op, wts, report, run: int | None = None) -> dict:
    """The policy-aware intruder's score of the flown episode (``verify --policy``), with the
    index ``run`` of the run flown and its probability."""
    from secmarl.cli.plan import plan_document
    from secmarl.cli.plan_opacity import opacity_document
    from secmarl.verify.policy import score_rollout

    doc = opacity_document(op, wts, scenario.name, plan_document)
    score = score_rollout(rollout_path, scenario, doc)
    where = f" ({score.agent} at step {score.step})" if score.agent else ""
    support = "" if score.consistent else ", left the policy's support at step "
    support += "" if score.consistent else str(score.left_support_at)
    report(
        f"  policy-aware intruder: largest posterior {score.max_posterior_exact}{where} on "
        f"this episode, bound theta {op.theta:g}{support}: {'ok' if score.ok else 'NOT OK'}"
    )
    out: dict[str, Any] = score.to_dict()
    out["run"] = run
    if run is not None:
        out["probability"] = _frac(op.runs[run].probability)
    return out
