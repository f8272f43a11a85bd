"""``secmarl demo``: the whole paper at work on one scenario (default: the two-drone case study).

Steps: build the abstraction (QP-checked WTSs), plan the optimal secure prefix-suffix run
(Algorithm 1), fly it in the ``secure_drones_v0`` environment with the reference policy for the
prefix and ``--laps`` suffix laps (inside the intruder wrapper), log the rollout in the verifier's
format, verify it, and write

* ``rollout.jsonl``: the flown episode (a lasso: its last lap repeats forever);
* ``verdict.json``: the verifier's verdict;
* ``trajectories.png``: per drone, the real and the copy trajectory over the partition (the
  paper's Figure 2, :mod:`secmarl.plots.paths`);
* ``timeline.png``: the security argument step by step (:mod:`secmarl.plots.timeline`);
* ``episode.gif``: an animation of the episode (``--frames``, default 150, from t = 0; drone
  colours, real vs copy markers and the intruder's view in a panel beside the map).

Exit code 0 when the verifier says ``ok`` and the environment reproduced the plan, 1 otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.cli._args import nonnegative_float, nonnegative_int, positive_int
from secmarl.cli.demo_out import DEMO_FILES, MANIFEST, check_out_folder, staged_output
from secmarl.util.atomic import atomic_path

__all__ = [
    "register",
    "run_demo",
    "DemoResult",
    "DEMO_FILES",
    "MANIFEST",
    "check_out_folder",
]

REPRODUCTION_TOL = 1e-6  # largest flown-vs-planned position error accepted without noise
GIF_FPS = 10  # episode.gif: 100 ms a frame, exact in GIF's 1/100 s; 131 frames play in 13.1 s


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


def _trajectories_png(path: Path, scenario, episode, x_copy, policy, title: str) -> None:
    from secmarl.plots.partition import save_figure
    from secmarl.plots.paths import PathSet, trajectories_figure

    period = policy.lap_samples * policy.dt
    paths = PathSet("flown", episode.t, episode.x, x_copy, policy.prefix_samples, period)
    save_figure(trajectories_figure(scenario, paths, title=title), path)


def _write_gif(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """An animated GIF with one palette for all frames (no flicker, small deltas).

    GIF frame durations are whole hundredths of a second, so only frame rates whose period is a
    multiple of 10 ms play as stated (100, 50, 25, 20, 10 fps ...); others are refused.
    """
    from PIL import Image

    if fps <= 0 or 1000 % fps or (1000 // fps) % 10:
        raise ValueError(f"a GIF cannot play at exactly {fps} fps (durations in 1/100 s)")

    picks = [frames[0], frames[len(frames) // 2], frames[-1]]
    palette = Image.fromarray(np.concatenate(picks, axis=0)).quantize(
        colors=255, method=Image.Quantize.MAXCOVERAGE
    )
    images = [
        Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames
    ]
    with atomic_path(path, suffix=".gif") as tmp:
        images[0].save(
            tmp,
            save_all=True,
            append_images=images[1:],
            duration=1000 // fps,
            loop=0,
            optimize=False,
        )


class _FirstFrame:
    """Wraps the policy so that the frame at ``t = 0`` is taken before the first step."""

    def __init__(self, policy, grab) -> None:
        self._policy, self._grab, self._calls = policy, grab, 0

    def __call__(self, observations, infos):
        if self._calls == 0:
            self._grab()
        self._calls += 1
        return self._policy(observations, infos)

    def reset(self, seed: int | None = None) -> None:
        self._calls = 0
        if hasattr(self._policy, "reset"):
            self._policy.reset(seed=seed)

    def lasso_loop(self, n_records: int):
        return self._policy.lasso_loop(n_records)


def run_demo(
    scenario: str | os.PathLike = "two_drones",
    out: str | os.PathLike = "demo-out",
    *,
    security: str | None = None,
    laps: int = 2,
    frames: int = 150,
    seed: int = 0,
    process_noise: float = 0.0,
    input_disturbance: float = 0.0,
    gif: bool = True,
    png: bool = True,
    progress: bool = True,
    report=print,
    opacity: float | None = None,
) -> DemoResult:
    """Plan, fly, log, verify and draw one scenario; see the module docstring.

    With ``opacity=theta`` the plan is randomised (``plan(..., opacity=theta)``, issue 21):
    the reference policy draws one run of the mixture from ``seed`` and flies it; the report
    names the run and its probability, and the policy-aware intruder's largest posterior on the
    flown episode (:func:`secmarl.verify.policy.score_rollout`) against the bound.

    Returns
    -------
    DemoResult

    Raises
    ------
    OutputError
        ``out`` is unusable (see :func:`check_out_folder`); checked before any work.

    Notes
    -----
    Everything is written into a temporary sibling folder; when all is written, each file moves
    into ``out`` (:mod:`secmarl.cli.demo_out`).  Only files an earlier demo wrote (recorded in
    ``out``'s manifest) are ever replaced, and an interrupted run leaves ``out`` as it was.
    """
    seconds: dict[str, float] = {}
    t_all = time.perf_counter()
    final = check_out_folder(out)
    with staged_output(final) as staging:
        result = _run_demo_in(
            staging,
            final,
            scenario,
            security,
            laps,
            frames,
            seed,
            process_noise,
            input_disturbance,
            gif,
            png,
            progress,
            report,
            seconds,
            t_all,
            opacity,
        )
    report("  wrote  " + ", ".join(result.files.values()))
    return result


def _run_demo_in(
    out,
    final,
    scenario,
    security,
    laps,
    frames,
    seed,
    process_noise,
    input_disturbance,
    gif,
    png,
    progress,
    report,
    seconds,
    t_all,
    opacity=None,
) -> DemoResult:
    """The demo's work, writing into the temporary folder ``out`` (renamed to ``final``)."""
    from secmarl.abstraction import build_wts
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.intruder import IntruderObservationWrapper
    from secmarl.envs.recorder import RolloutRecorder, record_episode
    from secmarl.envs.reference import SecurePlannerPolicy
    from secmarl.envs.world import load_geometric_scenario as _load
    from secmarl.plan import plan as make_plan
    from secmarl.trajectory import plan_trajectory
    from secmarl.verify import verify

    t = time.perf_counter()
    sc = _load(scenario)
    wts = build_wts(sc)
    seconds["abstraction"] = time.perf_counter() - t
    t = time.perf_counter()
    mixture = (
        None if opacity is None else make_plan(sc, security=security, wts=wts, opacity=opacity)
    )
    plan = make_plan(sc, security=security, wts=wts) if mixture is None else None
    seconds["plan"] = time.perf_counter() - t
    t = time.perf_counter()
    if mixture is None:
        traj = plan_trajectory(plan, wts, laps=1)
        policy = SecurePlannerPolicy(sc, plan=plan, wts=wts, trajectory=traj)
    else:  # the run flown is the one record_episode's reset(seed) draws: drawn here the same
        policy = SecurePlannerPolicy(sc, wts=wts, policy=mixture)
        policy.reset(seed=seed)
        plan = policy.plan
    seconds["trajectory"] = time.perf_counter() - t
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
    if mixture is not None:
        from secmarl.cli.demo_opacity import report_mixture

        report_mixture(report, mixture, policy, seed)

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
    every = max(1, -(-steps // max(frames, 1)))  # ceil: at most `frames` frames after t = 0
    images: list[np.ndarray] = []
    bar = _Progress("flying", steps, progress)

    def on_step(done: int, total: int | None) -> None:
        if gif and (done % every == 0 or done == steps):
            images.append(env.render())
        bar(done, total)

    t = time.perf_counter()
    rollout_path = out / "rollout.jsonl"
    flown = _FirstFrame(policy, lambda: images.append(env.render())) if gif else policy
    episode = record_episode(
        env,
        flown,
        rollout_path,
        seed=seed,
        steps=steps,
        metadata={"policy": "SecurePlannerPolicy", "laps": laps}
        | ({} if mixture is None else {"policy_run": policy.run_index, "opacity": opacity}),
        progress=on_step,
    )
    seconds["episode"] = time.perf_counter() - t
    ref = policy.reference_states(episode.x.shape[0])
    max_error = float(np.max(np.abs(episode.x - ref)))

    t = time.perf_counter()
    credible = "task-safe" if plan.credible else "paper"  # a credible plan: credible witness
    verdict = verify(rollout_path, sc, security=plan.security, copies=credible)
    verdict = dataclasses.replace(verdict, rollout=str(final / "rollout.jsonl"))
    seconds["verify"] = time.perf_counter() - t
    with atomic_path(out / "verdict.json") as tmp:
        tmp.write_text(verdict.to_json(indent=2) + "\n", encoding="utf-8")
    online = {"type_a": intruder.type_a_secure, "type_b": intruder.type_b_secure}
    if mixture is not None:
        from secmarl.cli.demo_opacity import score_episode

        online["policy"] = score_episode(
            rollout_path, sc, mixture, wts, report, run=policy.run_index
        )
    files = {"rollout": str(final / "rollout.jsonl"), "verdict": str(final / "verdict.json")}
    if png:
        from secmarl.plots.paths import plan_title

        t = time.perf_counter()
        x_copy = policy.copy_states(episode.x.shape[0])
        _trajectories_png(
            out / "trajectories.png", sc, episode, x_copy, policy, plan_title(sc.name, plan)
        )
        from secmarl.plots.partition import save_figure
        from secmarl.plots.timeline import timeline_figure

        if mixture is None:
            fig = timeline_figure(sc, plan, title=plan_title(sc.name, plan))
        else:  # the mixture: every run with its probability, the posterior over time
            from secmarl.plots.timeline_mixture import mixture_timeline_figure

            fig = mixture_timeline_figure(sc, mixture, flown=policy.run_index)
        save_figure(fig, out / "timeline.png")
        seconds["png"] = time.perf_counter() - t
        files["trajectories"] = str(final / "trajectories.png")
        files["timeline"] = str(final / "timeline.png")
    if gif and images:
        t = time.perf_counter()
        _write_gif(out / "episode.gif", images, fps=GIF_FPS)
        seconds["gif"] = time.perf_counter() - t
        files["gif"] = str(final / "episode.gif")
    base.close()
    seconds["total"] = time.perf_counter() - t_all

    noiseless = process_noise == 0 and input_disturbance == 0
    ok = bool(verdict.ok) and (not noiseless or max_error <= REPRODUCTION_TOL)
    ok = ok and online.get("policy", {}).get("ok", True)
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
        opacity=args.opacity,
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
    p.add_argument(
        "--frames",
        type=positive_int,
        default=150,
        help="GIF frames, about evenly spread over the episode, plus t = 0 (default 150)",
    )
    p.add_argument(
        "--seed", type=nonnegative_int, default=0, metavar="S", help="environment seed (default 0)"
    )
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
    from secmarl.cli.plan_opacity import open_unit_interval

    p.add_argument(
        "--opacity",
        type=open_unit_interval,
        default=None,
        metavar="THETA",
        help="fly a randomised secure plan with posterior bound THETA (0 < THETA < 1, "
        "docs/opacity.md): one run drawn from --seed; the report names it and the posterior",
    )
    p.add_argument("--no-gif", action="store_true", help="skip episode.gif")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--json", action="store_true", help="also print a JSON summary")
    p.set_defaults(func=_handler)
