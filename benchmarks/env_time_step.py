"""What the pressure term of the CFL condition costs and buys in an env: for each value of
``Solver.pressure_cfl`` (and one run at short steps as a reference), the substeps per env
step, env steps per second on one thread, the mean compression after the substeps, and
how fast the water the env settled (its reset snapshot) still moves.

    python benchmarks/env_time_step.py [--env SphGym/FloatUpright-v0] [--steps 60]
        [--episodes 3] [--values 0.8 0.6 0.5 0.4 0]

Timings on a busy machine move; the substeps, compressions and speeds do not.
docs/performance.md, "Tried and not kept", gives the figures of 2026-12-18.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numba
import numpy as np

import envs  # noqa: F401  registers the IDs


def measure(env_id: str, solver: dict, steps: int, episodes: int) -> dict:
    """One setting: ``episodes`` episodes of ``steps`` random actions (the same actions
    for every setting)."""
    env = gym.make(env_id, solver=solver)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (steps,) + env.action_space.shape).astype(np.float32)
    substeps, errors, rest, seconds, done, diverged = [], [], [], 0.0, 0, 0
    for seed in range(episodes):
        env.reset(seed=seed)
        sim = env.unwrapped.sim
        rest.append(float(np.sqrt(np.mean(np.sum(sim.v * sim.v, axis=1)))))
        t0 = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, info = env.step(a)
            if info["diverged"]:
                diverged += 1
                break
            done += 1
            substeps.append(info["substeps"])
            errors.append(sim.last_info.density_error)
            if terminated or truncated:
                break
        seconds += time.perf_counter() - t0
    env.close()
    return dict(substeps=float(np.mean(substeps)), steps_per_s=done / seconds,
                compression=float(np.mean(errors)), rest_rms=float(np.mean(rest)),
                diverged=diverged)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="SphGym/FloatUpright-v0")
    ap.add_argument("--steps", type=int, default=60, help="env steps per episode")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--values", type=float, nargs="+", default=[0.8, 0.6, 0.5, 0.4, 0.0],
                    help="pressure_cfl values")
    ap.add_argument("--reference-dt-max", type=float, default=0.0025,
                    help="dt_max of the reference run (at the first value), s")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.episodes < 1 or min(args.values) < 0.0 \
            or not args.reference_dt_max > 0.0:
        ap.error("--steps and --episodes must be at least 1, --values at least 0, and "
                 "--reference-dt-max positive")
    if args.env not in envs.ENV_IDS:
        ap.error(f"--env must be one of {', '.join(envs.ENV_IDS)}")
    numba.set_num_threads(1)
    runs = [(f"{args.values[0]:g}, dt_max {args.reference_dt_max:g} s (reference)",
             {"pressure_cfl": args.values[0], "dt_max": args.reference_dt_max})]
    runs += [(f"{v:g}", {"pressure_cfl": v}) for v in args.values]
    print(f"{args.env}, {args.episodes} episodes of {args.steps} random actions, 1 thread\n")
    print("| pressure_cfl | substeps / env step | env steps / s | mean compression (%) | "
          "settled water, rms speed (m/s) | diverged |")
    print("|---|---|---|---|---|---|")
    for label, solver in runs:
        r = measure(args.env, solver, args.steps, args.episodes)
        print(f"| {label} | {r['substeps']:.2f} | {r['steps_per_s']:.0f} | "
              f"{100 * r['compression']:.3f} | {r['rest_rms']:.3f} | {r['diverged']} |",
              flush=True)
    values = " ".join(f"{v:g}" for v in args.values)
    print(f"\nreproduce: python benchmarks/env_time_step.py --env {args.env} --steps "
          f"{args.steps} --episodes {args.episodes} --values {values}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
