"""``secmarl demo``: the whole paper at work on one scenario (default: the two-drone case study).

Steps: build the abstraction (QP-checked WTSs), plan the optimal secure prefix-suffix run
(Algorithm 1), fly it in the ``secure_drones_v0`` environment with the reference policy for the
prefix and ``--laps`` suffix laps (inside the intruder wrapper), log the rollout in the verifier's
format, verify it, and write

* ``rollout.jsonl``: the flown episode (a lasso: its last lap repeats forever);
* ``verdict.json``: the verifier's verdict;
* ``trajectories.png``: per drone, the real and the copy trajectory over the partition (the
  paper's Figure 2);
* ``episode.gif``: a short animation of the episode (a few dozen frames).

Exit code 0 when the verifier says ``ok`` and the environment reproduced the plan, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from secmarl._atomic import atomic_path
from secmarl.cli._args import nonnegative_float, positive_int

__all__ = ["register", "run_demo", "DemoResult"]

REPRODUCTION_TOL = 1e-6  # largest flown-vs-planned position error accepted without noise


class _Progress:
    """A one-line progress bar on stderr (redrawn in place on a terminal)."""

    def __init__(self, label: str, total: int, enabled: bool = True) -> None:
        self.label, self.total, self.enabled = label, max(int(total), 1), enabled
        self.tty = sys.stderr.isatty()
        self._last = -1

    def __call__(self, done: int, total: int | None = None) -> None:
        if not self.enabled:
            return
        pct = min(100, int(100 * done / self.total))
        step = 1 if self.tty else 25
        if pct // step == self._last // step and pct != 100:
            return
        self._last = pct
        bar = "#" * (pct // 5) + "." * (20 - pct // 5)
        end = "\r" if self.tty and pct < 100 else "\n"
        if self.tty or pct % 25 == 0:
            print(f"  {self.label:<10} [{bar}] {pct:3d}%", end=end, file=sys.stderr, flush=True)


@dataclass
class DemoResult:
    """What :func:`run_demo` measured and wrote."""

    ok: bool
    verdict: Any
    plan: Any
    max_error: float
    online: dict[str, bool]
    seconds: dict[str, float]
    files: dict[str, str] = field(default_factory=dict)
    steps: int = 0
    qp_calls: int = 0


def _region_names(states, regions) -> str:
    return " ".join("(" + ",".join(regions[q] for q in g) + ")" for g in states)


def _trajectories_png(path: Path, scenario, x_real, x_copy, agents, title: str) -> None:
    from matplotlib.figure import Figure

    from secmarl.plotting import draw_partition, save_figure

    M = len(agents)
    w, h = np.ptp(scenario.workspace.bbox, axis=1)[:2]
    fig = Figure(figsize=(8.5, M * (6.0 * h / w + 0.9)), layout="constrained")
    for i, agent in enumerate(agents):
        ax = fig.add_subplot(M, 1, i + 1)
        draw_partition(ax, scenario, names=True)
        ax.plot(
            x_real[:, i, 0], x_real[:, i, 1], "-", color="tab:blue", lw=1.6, label=f"{agent} (real)"
        )
        if x_copy is not None:
            ax.plot(
                x_copy[:, i, 0],
                x_copy[:, i, 1],
                "--",
                color="tab:orange",
                lw=1.6,
                label=f"{agent} (copy)",
            )
        ax.plot(*x_real[0, i, :2], "k^", ms=7, label="start")
        ax.set_title(f"({chr(97 + i)}) {agent}: real and copy trajectories", fontsize=10)
        handles, labels = ax.get_legend_handles_labels()
        old = ax.get_legend()  # the partition's legend (region kinds, observation zones)
        if old is not None:
            handles += list(old.legend_handles)
            labels += [t.get_text() for t in old.get_texts()]
        ax.legend(
            handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False
        )
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path)


def _write_gif(path: Path, frames: list[np.ndarray], fps: int) -> None:
    from PIL import Image

    images = [
        Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=64) for f in frames
    ]
    with atomic_path(path, suffix=".gif") as tmp:
        images[0].save(
            tmp,
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
            optimize=True,
        )


def run_demo(
    scenario: str | os.PathLike = "two_drones",
    out: str | os.PathLike = "demo-out",
    *,
    security: str | None = None,
    laps: int = 2,
    frames: int = 40,
    seed: int = 0,
    process_noise: float = 0.0,
    input_disturbance: float = 0.0,
    gif: bool = True,
    png: bool = True,
    progress: bool = True,
    report=print,
) -> DemoResult:
    """Plan, fly, log, verify and draw one scenario; see the module docstring.

    Returns
    -------
    DemoResult
    """
    from secmarl.abstraction import build_wts
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.intruder import IntruderObservationWrapper
    from secmarl.envs.recorder import RolloutRecorder, record_episode
    from secmarl.envs.reference import SecurePlannerPolicy
    from secmarl.envs.secure_drones import _load
    from secmarl.plan import plan as make_plan
    from secmarl.trajectory import plan_trajectory
    from secmarl.verify import verify

    seconds: dict[str, float] = {}
    t_all = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    sc = _load(scenario)
    wts = build_wts(sc)
    seconds["abstraction"] = time.perf_counter() - t
    t = time.perf_counter()
    plan = make_plan(sc, security=security, wts=wts)
    seconds["plan"] = time.perf_counter() - t
    t = time.perf_counter()
    traj = plan_trajectory(plan, wts, laps=1)
    seconds["trajectory"] = time.perf_counter() - t
    policy = SecurePlannerPolicy(sc, plan=plan, wts=wts, trajectory=traj)
    steps = policy.episode_length(laps)
    regions = [r.name for r in sc.regions]
    report(
        f"secmarl demo: {sc.name} ({len(sc.agents)} agents, {len(regions)} regions), "
        f"security {plan.security}"
    )
    report(f"  plan   prefix {_region_names(plan.prefix, regions)}")
    report(f"         suffix [{_region_names(plan.suffix, regions)}]^w")
    if plan.copy_prefix is not None:
        report(f"  copy   prefix {_region_names(plan.copy_prefix, regions)}")
        report(f"         suffix [{_region_names(plan.copy_suffix, regions)}]^w")
    report(
        f"  cost   J = {plan.cost:.4f} (prefix {plan.prefix_cost:.4f}, suffix "
        f"{plan.suffix_cost:.4f}, beta {plan.beta})"
    )

    copies = policy.copy_states(steps + 1)
    base = secure_drones_v0.parallel_env(
        scenario=sc,
        max_cycles=steps,
        process_noise=process_noise,
        input_disturbance=input_disturbance,
        render_mode="rgb_array" if gif else None,
        render_copies=copies,
    )
    intruder = IntruderObservationWrapper(base, wts=wts)
    env = RolloutRecorder(intruder)
    every = max(1, steps // max(frames, 1))
    images: list[np.ndarray] = []
    bar = _Progress("flying", steps, progress)

    def on_step(done: int, total: int | None) -> None:
        if gif and (done % every == 0 or done == steps):
            images.append(env.render())
        bar(done, total)

    t = time.perf_counter()
    rollout_path = out / "rollout.jsonl"
    episode = record_episode(
        env,
        policy,
        rollout_path,
        seed=seed,
        steps=steps,
        metadata={"policy": "SecurePlannerPolicy", "laps": laps},
        progress=on_step,
    )
    seconds["episode"] = time.perf_counter() - t
    ref = policy.reference_states(episode.x.shape[0])
    max_error = float(np.max(np.abs(episode.x - ref)))

    t = time.perf_counter()
    verdict = verify(rollout_path, sc, security=plan.security)
    seconds["verify"] = time.perf_counter() - t
    (out / "verdict.json").write_text(verdict.to_json(indent=2) + "\n", encoding="utf-8")
    online = {"type_a": intruder.type_a_secure, "type_b": intruder.type_b_secure}
    files = {"rollout": str(rollout_path), "verdict": str(out / "verdict.json")}
    if png:
        t = time.perf_counter()
        x_copy = policy.copy_states(episode.x.shape[0])
        _trajectories_png(
            out / "trajectories.png",
            sc,
            episode.x,
            x_copy,
            [a.name for a in sc.agents],
            f"{sc.name}: security {plan.security}, J = {plan.cost:.3f}",
        )
        seconds["png"] = time.perf_counter() - t
        files["trajectories"] = str(out / "trajectories.png")
    if gif and images:
        t = time.perf_counter()
        _write_gif(out / "episode.gif", images, fps=10)
        seconds["gif"] = time.perf_counter() - t
        files["gif"] = str(out / "episode.gif")
    base.close()
    seconds["total"] = time.perf_counter() - t_all

    noiseless = process_noise == 0 and input_disturbance == 0
    ok = bool(verdict.ok) and (not noiseless or max_error <= REPRODUCTION_TOL)
    report(
        f"  flown  {steps} steps of dt = {policy.dt:g} s ({policy.prefix_samples} prefix + "
        f"{laps} x {policy.lap_samples} suffix samples), max |x - x_plan| = {max_error:.2e}, "
        f"tracking QPs {policy.qp_calls}"
    )
    report(
        f"  verify {'ok' if verdict.ok else 'NOT OK'}: LTL {verdict.ltl.verdict} "
        f"({verdict.semantics}), Type-A {verdict.type_a.verdict}, "
        f"Type-B {verdict.type_b.verdict}"
    )
    report(
        "  online intruder: "
        + ", ".join(
            f"Type-{k} {'secure' if online['type_' + k.lower()] else 'insecure'}"
            + ("" if k in plan.security else " (not required by the plan)")
            for k in ("A", "B")
        )
    )
    report("  times  " + ", ".join(f"{k} {v:.2f} s" for k, v in seconds.items()))
    report("  wrote  " + ", ".join(files.values()))
    return DemoResult(ok, verdict, plan, max_error, online, seconds, files, steps, policy.qp_calls)


def _handler(args: argparse.Namespace) -> int:
    result = run_demo(
        args.scenario,
        args.out,
        security=args.security,
        laps=args.laps,
        frames=args.frames,
        seed=args.seed,
        process_noise=args.process_noise,
        input_disturbance=args.input_disturbance,
        gif=not args.no_gif,
        progress=not args.quiet,
    )
    if args.json:
        print(
            json.dumps(
                {
                    "ok": result.ok,
                    "max_error": result.max_error,
                    "cost": result.plan.cost,
                    "seconds": result.seconds,
                    "files": result.files,
                    "verdict": result.verdict.to_dict(),
                    "online": result.online,
                },
                indent=2,
            )
        )
    return 0 if result.ok else 1


def register(subparsers: Any) -> None:
    """Add ``secmarl demo`` to the CLI."""
    p = subparsers.add_parser(
        "demo",
        help="plan the case study, fly it in the environment, verify it, draw it",
        description="Plan a scenario (default: the two-drone case study), fly the plan in the "
        "environment, verify the logged rollout, and draw it.",
    )
    p.add_argument(
        "--scenario",
        default="two_drones",
        help="scenario file or packaged name (default: two_drones)",
    )
    p.add_argument("--out", default="demo-out", help="output folder (default: demo-out)")
    p.add_argument(
        "--security",
        choices=("none", "A", "B", "AB"),
        default=None,
        help="security of the plan (default: the scenario's task)",
    )
    p.add_argument("--laps", type=positive_int, default=2, help="suffix laps to fly (default 2)")
    p.add_argument("--frames", type=positive_int, default=40, help="GIF frames (default 40)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="environment seed (default 0)")
    p.add_argument(
        "--process-noise",
        type=nonnegative_float,
        default=0.0,
        metavar="SIGMA",
        help="std of the environment's Gaussian state noise per period (default 0)",
    )
    p.add_argument(
        "--input-disturbance",
        type=nonnegative_float,
        default=0.0,
        metavar="SIGMA",
        help="std of the environment's Gaussian input disturbance (default 0)",
    )
    p.add_argument("--no-gif", action="store_true", help="skip episode.gif")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--json", action="store_true", help="also print a JSON summary")
    p.set_defaults(func=_handler)
