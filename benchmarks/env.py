"""Environment steps per second: ``secure_drones_v0`` next to MPE2's ``simple_spread``.

MPE2 renamed ``simple_spread_v3`` to ``simple_spread_v4`` in 1.2; the newest version the
installed MPE2 has is used (its name is printed in the table).

Both environments run side by side in one process, at the same agent count (2 and 6), with
uniformly random actions drawn in advance (continuous actions for MPE), interleaved runs and the
median over ``--repeat`` runs, timed in CPU seconds of this process (``time.process_time``: the
rates do not move with the machine's load).  Reported: steps per CPU second, agent-steps per
CPU second, and the ratio secmarl / MPE per agent-step (target: >= 1, i.e. not slower than
MPE); the run ends with the peak resident memory and a one-line verdict on the target.
Progress (one line per run when stderr is not a terminal) goes to stderr; ``--no-progress``
silences it.

secmarl scenarios: the case study ``two_drones`` for 2 drones, a 3 x 6 grid from
:func:`secmarl.scenario.generate.grid_scenario` for 6 drones.  Variants: the bare environment, with
drone-drone contact, and inside the intruder wrapper (WTS built outside the timing).  Random
actions push the drones into the walls often, so the pymunk contact path is exercised.

MPE2 is not a dependency of secmarl; install it into the benchmark's environment first::

    pip install mpe2
    python benchmarks/env.py [--steps 3000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, peak_mb, progress, verdict  # noqa: E402


def _actions(env, steps: int, seed: int) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        out.append(
            {
                a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
                for a in env.possible_agents
            }
        )
    return out


def _run(env, actions: list[dict[str, np.ndarray]], seed: int) -> float:
    """CPU seconds of ``len(actions)`` steps."""
    env.reset(seed=seed)
    t = time.process_time()
    for act in actions:
        if not env.agents:
            env.reset()
        env.step(act)
    return time.process_time() - t


def _secmarl_env(scenario, variant: str, wts=None):
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.intruder import IntruderObservationWrapper

    env = secure_drones_v0.parallel_env(
        scenario=scenario, max_cycles=10**9, drone_contact=variant == "contact"
    )
    if variant == "intruder":
        env = IntruderObservationWrapper(env, wts=wts)
    return env


def _simple_spread():
    """MPE2's newest ``simple_spread_vN`` module (v4 from mpe2 1.2 on, v3 before), or None."""
    import importlib

    for version in (5, 4, 3):
        try:
            return importlib.import_module(f"mpe2.simple_spread_v{version}")
        except ImportError:
            continue
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeat", type=int, default=3)
    add_progress_flag(parser)
    args = parser.parse_args(argv)
    spread = _simple_spread()
    if spread is None:
        print("benchmarks/env.py needs MPE2: pip install mpe2", file=sys.stderr)
        return 2
    spread_name = spread.__name__.rsplit(".", 1)[-1]
    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario
    from secmarl.scenario.generate import grid_scenario

    scenarios = {2: load_scenario("two_drones"), 6: grid_scenario(3, 6, 6, seed=0)}
    rows = []
    bar = progress("env.py", len(scenarios) * args.repeat, args, unit="rounds")
    for n, sc in scenarios.items():
        wts = build_wts(sc)
        mpe = spread.parallel_env(N=n, max_cycles=10**9, continuous_actions=True)
        mpe.reset(seed=0)
        mpe_actions = _actions(mpe, args.steps, 1)
        envs = {v: _secmarl_env(sc, v, wts) for v in ("bare", "contact", "intruder")}
        acts = _actions(envs["bare"], args.steps, 1)
        times: dict[str, list[float]] = {k: [] for k in ("mpe", *envs)}
        for r in range(args.repeat):
            times["mpe"].append(_run(mpe, mpe_actions, r))
            for v, env in envs.items():
                times[v].append(_run(env, acts, r))
            bar.advance()
        mpe_rate = args.steps * n / statistics.median(times["mpe"])
        for name in ("mpe", *envs):
            t = statistics.median(times[name])
            rate = args.steps / t
            label = f"mpe2 {spread_name}" if name == "mpe" else f"secure_drones_v0 ({name})"
            rows.append((n, label, rate, rate * n, rate * n / mpe_rate))
    bar.close()
    print(header("benchmarks/env.py", argv, "CPU seconds (time.process_time), this process"))
    print(
        f"{'agents':>6}  {'environment':<32} {'steps/CPU s':>12} {'agent-steps/CPU s':>18} "
        f"{'vs MPE':>7}"
    )
    for n, label, rate, arate, ratio in rows:
        print(f"{n:>6}  {label:<32} {rate:>12.0f} {arate:>18.0f} {ratio:>6.2f}x")
    print(f"peak memory {peak_mb():.0f} MB (this process)")
    worst = min(r[4] for r in rows if not r[1].startswith("mpe2"))
    met = worst >= 1.0
    verdict(met, f"slowest secmarl variant {worst:.2f}x MPE per agent-step; target >= 1")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
