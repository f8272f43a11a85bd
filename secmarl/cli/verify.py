"""``secmarl verify ROLLOUT...``: check logged rollouts for the LTL task and Type-A/B security.

Prints a summary table (or, with ``--json``, the ``secmarl.verdict/1`` object for one log and a
JSON list of them for several).  Every log is verified even when some are bad; a bad log's
error goes to stderr as ``secmarl verify: error: file:line: field: message`` and, with
``--json``, appears as ``{"format": "secmarl.verdict/1", "rollout": ..., "ok": false, "error":
{...}}``.  Exit code: 2 if any log is bad input, else 1 if any property fails, else 0.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from secmarl.errors import InputError

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``verify`` sub-command."""
    p = subparsers.add_parser(
        "verify",
        help="verify logged rollouts (LTL task, Type-A/B security)",
        description="Check rollout logs (secmarl.rollout/1: .jsonl, .jsonl.gz, .npz) for the "
        "scenario's LTL task and Type-A/B security (paper Definitions 5-7).",
    )
    p.add_argument(
        "rollouts",
        nargs="+",
        metavar="ROLLOUT",
        help="rollout log files (regular files: a FIFO or a device is refused unread)",
    )
    p.add_argument(
        "--scenario", metavar="FILE", help="scenario file or packaged name (default: the header's)"
    )
    p.add_argument(
        "--security",
        choices=("none", "A", "B", "AB"),
        help="security to check (default: the scenario's task.security)",
    )
    p.add_argument(
        "--semantics",
        choices=("stutter", "finite"),
        default="stutter",
        help="finite logs: repeat the last state forever (stutter, default) or three-valued "
        "LTL on the finite path (finite); lasso logs are always exact",
    )
    p.add_argument(
        "--crossing",
        choices=("synchronous", "any-order"),
        default="synchronous",
        help="synchronous (default, Definition 7) or any-order: agents switching between the"
        " same two samples may have crossed in any order; Type-A/B on every such order",
    )
    p.add_argument(
        "--copies",
        choices=("paper", "task-safe"),
        default="paper",
        help="Type-A witnesses: paper (default, Definition 5: any copy) or task-safe: only"
        " copies that keep the task's invariants G b, as plan --copies task-safe (docs/formats.md)",
    )
    p.add_argument("--json", action="store_true", help="print secmarl.verdict/1 JSON")
    from secmarl.cli.verify_policy import add_argument

    add_argument(p)  # --policy PLAN.json (issue 21)
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="draw the (single) rollout over the partition with the verdict and the first "
        "failing step of each requirement (PNG, SVG or PDF by the suffix)",
    )
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="parallel worker processes")
    p.set_defaults(func=run)


def _one(job: tuple[str, str | None, str | None, str, str, str]) -> dict[str, Any]:
    """Verify one log; returns ``{"verdict": dict}`` or ``{"error": dict}`` (picklable)."""
    from secmarl.verify import verify

    path, scenario, security, semantics, crossing, copies, *policy = job
    try:
        v = verify(
            path, scenario, security=security, semantics=semantics, crossing=crossing, copies=copies
        )
        if policy and policy[0] is not None:  # --policy: the policy-aware intruder's score
            from secmarl.cli.verify_policy import score_into

            return {"verdict": score_into(v.to_dict(), path, scenario, policy[0])}
        return {"verdict": v.to_dict()}
    except InputError as err:
        return {
            "error": {
                "message": str(err),
                "file": err.file,
                "line": err.line,
                "field": err.field,
                "type": type(err).__name__,
            }
        }
    except (Exception, RecursionError, MemoryError) as err:  # noqa: BLE001  never lose the batch
        return _unexpected(path, err)


def _unexpected(path: str, err: BaseException) -> dict[str, Any]:
    """The error entry of a log whose verification failed in an unexpected way."""
    kind = type(err).__name__
    text = str(err).splitlines()[0][:200] if str(err) else ""
    if isinstance(err, MemoryError):  # not a bug: the work outgrew the machine
        message = (
            f"{path}: out of memory while verifying (the scenario's abstraction, the "
            "discretised log or the automaton product outgrew this machine); verify it on a "
            "machine with more memory, or with a coarser scenario or a shorter log"
        )
    else:
        message = (
            f"{path}: unexpected error while verifying ({kind}: {text}); "
            "please report it with this log"
        )
    return {
        "error": {
            "message": message,
            "file": path,
            "line": None,
            "field": None,
            "type": kind,
        }
    }


def _run_pool(jobs: list, workers: int) -> list[dict[str, Any]]:
    """Verify in worker processes; a crashed worker costs only its own log's verdict.

    When a worker dies (killed for memory, say), the pool breaks and every pending log fails
    with it: those are retried one by one in a fresh single-worker pool, so only the log that
    kills its worker again is reported (as an unexpected error).
    """
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_one, j) for j in jobs]
        for k, fut in enumerate(futures):
            try:
                results[k] = fut.result()
            except BrokenProcessPool:
                results[k] = None
            except Exception as err:  # noqa: BLE001  pickling and the like
                results[k] = _unexpected(jobs[k][0], err)
    for k, res in enumerate(results):
        if res is not None:
            continue
        try:
            with ProcessPoolExecutor(max_workers=1) as pool:
                results[k] = pool.submit(_one, jobs[k]).result()
        except Exception as err:  # noqa: BLE001
            results[k] = _unexpected(jobs[k][0], err)
    return results  # type: ignore[return-value]


def run(args: argparse.Namespace) -> int:
    """Handler of ``secmarl verify``."""
    if args.jobs < 1:
        raise InputError("must be >= 1", field="--jobs")
    scenario = args.scenario
    if scenario is not None and os.path.exists(scenario) and not os.path.isfile(scenario):
        kind = "a folder" if os.path.isdir(scenario) else "not a regular file"  # FIFO, device
        raise InputError(
            f"is {kind} (a FIFO, device or socket is never read): give a scenario file",
            file=scenario,
            field="--scenario",
        )
    if args.plot is not None:  # checked before any work: type, folder, not an input
        from secmarl.cli._args import check_image_type
        from secmarl.util.atomic import check_output

        if len(args.rollouts) != 1:
            raise InputError("draws one rollout: give exactly one ROLLOUT", field="--plot")
        check_output(args.plot, inputs=[*args.rollouts, args.scenario], field="--plot")
        check_image_type(args.plot, field="--plot")
    jobs = [
        (p, args.scenario, args.security, args.semantics, args.crossing, args.copies)
        for p in args.rollouts
    ]
    from secmarl.cli.verify_policy import load, report_lines

    policy = load(args)  # a document without "policy": exit 2 before any log is read
    jobs = [(*job, policy) for job in jobs]
    if args.jobs > 1 and len(jobs) > 1:
        results = _run_pool(jobs, min(args.jobs, len(jobs)))
    else:
        results = [_one(j) for j in jobs]
    code = 0
    objects = []
    for path, res in zip(args.rollouts, results, strict=True):
        if "error" in res:
            print(f"secmarl verify: error: {res['error']['message']}", file=sys.stderr)
            objects.append({"format": "secmarl.verdict/1", "rollout": path, "ok": False, **res})
            code = 2
        else:
            objects.append(res["verdict"])
            for w in res["verdict"]["warnings"]:
                print(f"secmarl verify: warning: {path}: {w}", file=sys.stderr)
            if not res["verdict"]["ok"] and code == 0:
                code = 1
    if args.json:
        out = objects[0] if len(objects) == 1 else objects
        print(json.dumps(out, indent=2))
    else:
        print(_table(args.rollouts, objects))
        for line in report_lines(args.rollouts, objects):
            print(line)
    if args.plot is not None and code != 2:  # after the verdict, so a drawing error cannot hide it
        _plot(args)
    return code


def _plot(args: argparse.Namespace) -> None:
    """Draw ``args.rollouts[0]`` with its verdict into ``args.plot``."""
    from secmarl.plots.partition import save_figure
    from secmarl.plots.rollout import rollout_figure
    from secmarl.verify import verify
    from secmarl.verify.api import resolve_scenario
    from secmarl.verify.rollout import read_rollout

    ro = read_rollout(args.rollouts[0])
    scenario = resolve_scenario(ro, args.scenario)
    verdict = verify(
        ro, scenario, security=args.security, semantics=args.semantics, copies=args.copies
    )
    save_figure(rollout_figure(ro, scenario, verdict), args.plot)


def _table(paths: list[str], objects: list[dict[str, Any]]) -> str:
    rows = [("rollout", "steps", "semantics", "ltl", "type_a", "type_b", "result")]
    for path, o in zip(paths, objects, strict=True):
        if "error" in o:
            rows.append((path, "-", "-", "-", "-", "-", "ERROR (bad input)"))
            continue
        ta, tb = o["type_a"], o["type_b"]
        a = ta["verdict"] + (f" ({ta['agent']} @{ta['step']})" if "agent" in ta else "")
        b = tb["verdict"] + (f" ({tb['agent']} @{tb['step']})" if tb["agent"] else "")
        rows.append(
            (
                path,
                str(len(o["path"])),
                o["semantics"],
                o["ltl"]["verdict"],
                a,
                b,
                "ok" if o["ok"] else "FAIL",
            )
        )
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in rows
    ]
    for path, o in zip(paths, objects, strict=True):
        cx = o.get("ltl", {}).get("counterexample")
        if cx is not None:
            lines.append(f"{path}: ltl {o['ltl']['verdict']}: {cx['reason']}")
    n_ok = sum(1 for o in objects if o.get("ok"))
    n_err = sum(1 for o in objects if "error" in o)
    lines.append(
        f"{len(objects)} rollout(s): {n_ok} ok, {len(objects) - n_ok - n_err} failed, "
        f"{n_err} bad input"
    )
    return "\n".join(lines)
