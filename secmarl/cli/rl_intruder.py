"""``secmarl rl intruder``: the built-in and a learned intruder against fixed drone policies.

For each drone policy (``--against``), scores the optimal possibilistic observer and a PPO
intruder trained for ``--steps`` samples (skip with ``--no-learned``; training needs the ``rl``
extra) over ``--episodes`` episodes, and writes ``intruder.md`` and ``intruder.json`` to
``--out``.  Exit codes: 0 done (it measures, it does not judge), 2 bad input or missing extra.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from secmarl.cli._args import positive_int

__all__ = ["register", "check_output_folder"]


def register(sub: Any) -> None:
    """Add ``intruder`` to the ``rl`` sub-commands."""
    from secmarl.rl.intruder import DRONE_POLICIES

    p = sub.add_parser(
        "intruder",
        help="built-in vs learned intruder against fixed drone policies",
        description="Train an intruder (PPO) against fixed drone policies and compare its "
        "secret detections with the optimal possibilistic observer's (docs/security-game.md).",
    )
    p.add_argument(
        "--scenario",
        default="two_drones",
        metavar="FILE",
        help="scenario file or packaged name (default: two_drones)",
    )
    p.add_argument(
        "--against",
        nargs="+",
        choices=DRONE_POLICIES,
        default=list(DRONE_POLICIES),
        help="drone policies: reference (Type-A/B plan), insecure (plan without security), "
        "random (default: all three)",
    )
    p.add_argument(
        "--steps",
        type=positive_int,
        default=20_000,
        metavar="N",
        help="PPO training samples per drone policy (default 20000)",
    )
    p.add_argument(
        "--episodes",
        type=positive_int,
        default=10,
        metavar="N",
        help="evaluation episodes per intruder (default 10)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="training seed (default 0)")
    p.add_argument(
        "--guess",
        choices=("secret", "region"),
        default="secret",
        help="intruder action: secret-now flag per drone, or a region guess (default secret)",
    )
    p.add_argument(
        "--observation-noise",
        type=float,
        default=0.0,
        metavar="P",
        help="probability of a random observation symbol per drone and sample (default 0)",
    )
    p.add_argument(
        "--knows-task",
        action="store_true",
        help="the built-in observer discards states violating the task's G !p conjuncts",
    )
    p.add_argument(
        "--no-learned", action="store_true", help="score only the built-in observer (no training)"
    )
    p.add_argument(
        "--out", default="rl_intruder", metavar="DIR", help="output folder (default rl_intruder)"
    )
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress lines (the final one-line verdict is still printed)",
    )
    p.set_defaults(func=_run)


def check_output_folder(path: str, *, field: str) -> None:
    """Make sure ``path`` is (or is created as) a writable folder, before the work starts.

    Raises
    ------
    OutputError
        Naming the path and ``field``: an existing non-folder, a folder that cannot be created
        (``/proc/x``) or is not writable.
    """
    import os
    from pathlib import Path

    from secmarl.errors import OutputError

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError("exists and is not a folder", file=path, field=field)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(
            f"cannot create the folder ({err.strerror or err})", file=path, field=field
        ) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError("the folder is not writable", file=path, field=field)


def _run(args: argparse.Namespace) -> int:
    import time

    from secmarl.cli.rl_verdict import emit, intruder_verdict
    from secmarl.rl.intruder import format_intruder_table, intruder_table
    from secmarl.util.atomic import atomic_path

    out = Path(args.out)
    check_output_folder(args.out, field="--out")  # before any training: exit 2 naming it
    started = time.perf_counter()
    rows = intruder_table(
        args.scenario,
        args.against,
        steps=args.steps,
        episodes=args.episodes,
        seed=args.seed,
        learned=not args.no_learned,
        guess=args.guess,
        observation_noise=args.observation_noise,
        knows_task=args.knows_task,
        progress=not args.no_progress,
    )
    table = format_intruder_table(rows)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "intruder.json") as tmp:
        tmp.write_text(json.dumps(rows, indent=2) + "\n")
    with atomic_path(out / "intruder.md") as tmp:
        tmp.write_text(table + "\n")
    print(json.dumps(rows, indent=2) if args.json else table)
    verdict = intruder_verdict(rows, seconds=time.perf_counter() - started, out=out)
    emit(verdict, json_output=args.json)
    return 0
