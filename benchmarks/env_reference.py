"""The secure planner as reference policy in the environment: tracking error and noise.

Flies the reference policy (``secmarl.envs.reference.SecurePlannerPolicy``, security AB) for the
prefix and two suffix laps of its plan, once without noise (max |x_env - x_plan|, tracking QPs,
verifier verdict) and over ``--seeds`` seeds with moderate (``process_noise=0.02``,
``input_disturbance=0.2``) and heavy (``0.05``, ``0.5``) noise, counting the episodes the
offline verifier calls ``ok``.  The numbers of docs/env.md, "Measured".

Usage::

    python benchmarks/env_reference.py                    # two_drones, 20 seeds
    python benchmarks/env_reference.py --scenario two_drones_open --seeds 10
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, peak_mb, progress, verdict  # noqa: E402

NOISE = {
    "moderate": {"process_noise": 0.02, "input_disturbance": 0.2},
    "heavy": {"process_noise": 0.05, "input_disturbance": 0.5},
}


def main(argv=None) -> int:
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.intruder import IntruderObservationWrapper
    from secmarl.envs.recorder import RolloutRecorder, record_episode
    from secmarl.envs.reference import SecurePlannerPolicy
    from secmarl.errors import RolloutError
    from secmarl.scenario import load_scenario
    from secmarl.verify import verify

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="two_drones", help="scenario (default two_drones)")
    parser.add_argument("--seeds", type=int, default=20, help="noisy episodes per level")
    add_progress_flag(parser)
    args = parser.parse_args(argv)
    print(header("benchmarks/env_reference.py", argv, "CPU seconds (time.process_time)"))
    sc = load_scenario(args.scenario)
    policy = SecurePlannerPolicy(sc, security="AB")
    steps = policy.episode_length(laps=2)

    def env(**noise):
        base = secure_drones_v0.parallel_env(scenario=sc, max_cycles=steps, **noise)
        return IntruderObservationWrapper(base, wts=policy.wts)

    bar = progress("env_reference.py", 1 + len(NOISE) * args.seeds, args, unit="episodes")
    with tempfile.TemporaryDirectory() as tmp:
        clean = Path(tmp) / "clean.jsonl"
        ep = record_episode(RolloutRecorder(env()), policy, clean, seed=0)
        err = float(np.max(np.abs(ep.x - policy.reference_states(steps + 1))))
        clean_ok = verify(clean, sc).ok
        bar.advance()
        print(
            f"{args.scenario}: prefix + 2 suffix laps = {steps} steps; noise off: "
            f"max |x_env - x_plan| = {err:.2e}, tracking QPs {policy.qp_calls}, "
            f"verifier ok {clean_ok}"
        )
        for label, noise in NOISE.items():
            ok = 0
            t = time.process_time()
            for seed in range(args.seeds):
                path = Path(tmp) / f"{label}{seed}.jsonl"
                record_episode(RolloutRecorder(env(**noise)), policy, path, seed=seed)
                with contextlib.suppress(RolloutError):  # not a run of the abstraction
                    ok += verify(path, sc).ok
                bar.advance()
            cpu = time.process_time() - t
            print(
                f"{label} noise {noise}: verifier ok in {ok}/{args.seeds} episodes "
                f"({cpu:.1f} CPU s)"
            )
    bar.close()
    print(f"peak memory {peak_mb():.0f} MB (this process)")
    verdict(bool(clean_ok), f"the noise-free flight verifies ({'ok' if clean_ok else 'NOT ok'})")
    return 0 if clean_ok else 1


if __name__ == "__main__":
    sys.exit(main())
