"""``secmarl verify ROLLOUT... --policy PLAN.json``: the policy-aware intruder's posterior.

The part of ``secmarl verify`` that scores each log against a randomised secure plan (the
document of ``secmarl plan SCENARIO --opacity THETA --json``) with
:func:`secmarl.verify.policy.score_rollout`: each verdict gains a field ``policy`` (nothing
renamed), and its ``ok`` (hence the exit code) also requires that the log stays in the
policy's support and that the largest posterior is at most the document's ``opacity.theta``,
the bound the policy promised.  A document without ``policy`` is bad input (exit 2, naming the
file) before any log is read.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_argument", "load", "score_into", "report_lines"]


def add_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--policy PLAN.json`` to the ``verify`` parser."""
    p.add_argument(
        "--policy",
        metavar="PLAN.json",
        help="also score each log against this randomised plan (secmarl plan --opacity THETA "
        "--json): the intruder's largest posterior, where, and whether the log left the "
        "policy's support; above the document's theta, or outside the support, is a failure",
    )


def load(args: argparse.Namespace) -> tuple[str, dict[str, Any]] | None:
    """``(file, document)`` of ``--policy``, read and checked before any log (or ``None``)."""
    file = getattr(args, "policy", None)
    if file is None:
        return None
    from secmarl.verify.policy import read_policy_document

    return file, read_policy_document(file)


def score_into(
    verdict: dict[str, Any], rollout, scenario, policy: tuple[str, dict[str, Any]]
) -> dict[str, Any]:
    """``verdict`` (a ``secmarl.verdict/1`` dict) with the ``policy`` field and ``ok`` updated."""
    from secmarl.verify.policy import score_rollout

    file, doc = policy
    score = score_rollout(rollout, scenario, doc).to_dict()
    score["plan"] = file
    verdict["policy"] = score
    verdict["ok"] = bool(verdict["ok"] and score["ok"])
    return verdict


def report_lines(paths: list[str], objects: list[dict[str, Any]]) -> list[str]:
    """One line per scored log for the human-readable output."""
    lines = []
    for path, o in zip(paths, objects, strict=True):
        s = o.get("policy")
        if s is None:
            continue
        where = f" ({s['agent']} @ step {s['step']}, record {s['record']})" if s["agent"] else ""
        bound = "no theta in the document" if s["theta"] is None else f"theta {s['theta']:g}"
        left = (
            f"; left the policy's support at step {s['left_support_at']} "
            f"(record {s['left_support_record']})"
            if not s["consistent"]
            else ""
        )
        lines.append(
            f"{path}: policy {s['plan']}: largest posterior {s['max_posterior_exact']} "
            f"({s['max_posterior']:.6g}){where}, {bound}{left}: {'ok' if s['ok'] else 'FAIL'}"
        )
    return lines
