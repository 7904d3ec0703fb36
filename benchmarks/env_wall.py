"""The envs' wall model. For each env and each of four boundary settings (the mirrored
wall, the simulator's default until 2026-12-18; the ``"akinci"`` wall alone; with the
two-step warm start; and with its recommended solver settings, the two-step warm start
and the residual filter, the envs' default and, since 2026-12-18, the simulator's):

- how fast the water the env settled still moves (its reset snapshot, rms speed);
- substeps per env step and env steps per second on one thread, the settings alternated
  over ``--rounds`` rounds of 300 steps of random actions (a third of the action box);
- episodes of random actions over the whole action box that diverged;
- for the two floats, with the waves off: where the float rests (mean centre height over
  env steps 10 to 40, FloatUpright-v0 held upright by a PD controller) against the height
  at which it would displace its own mass below the still-water level that the fluid's
  volume fills (``sph_gym.validation_coupling.still_water_level``).

    python benchmarks/env_wall.py [--episodes 6] [--rounds 3]

Timings on a busy machine move; the speeds, heights and substeps do not. docs/performance.md,
"The envs' wall (2026-12-18)", gives the figures.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numba
import numpy as np

import envs  # noqa: F401  registers the IDs
from envs.record import upright  # the PD controller that holds the float upright
from sph_gym.validation_coupling import still_water_level

SETTINGS = {
    "mirrored": dict(boundary_pressure="mirrored", residual_filter=False, warm_start_steps=1),
    "akinci": dict(boundary_pressure="akinci", residual_filter=False, warm_start_steps=1),
    "akinci, two-step warm start": dict(boundary_pressure="akinci", residual_filter=False,
                                        warm_start_steps=2),
    "akinci + recommended": dict(boundary_pressure="akinci", residual_filter=True,
                                 warm_start_steps=2),
}
FLOATS = ("SphGym/FloatUpright-v0", "SphGym/FloatToTarget-v0")


def settled_and_diverged(env_id: str, solver: dict, episodes: int) -> tuple[float, int, int]:
    """The rms speed of the reset snapshot's water (mean over the episodes), and how many of
    the episodes of random actions diverged, of how many env steps in all."""
    env = gym.make(env_id, solver=solver)
    rng = np.random.default_rng(1)
    rms, diverged, steps = [], 0, 0
    for ep in range(episodes):
        env.reset(seed=100 + ep)
        v = env.unwrapped.sim.velocities
        rms.append(float(np.sqrt(np.mean(np.sum(v * v, axis=1)))))
        while True:
            a = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
            _, _, terminated, truncated, info = env.step(a)
            steps += 1
            if info["diverged"]:
                diverged += 1
            if terminated or truncated:
                break
    env.close()
    return float(np.mean(rms)), diverged, steps


def float_height(env_id: str, solver: dict, seeds=(0, 1, 2)) -> float:
    """Mean over ``seeds`` of the float's centre height, less the Archimedes height, m."""
    out = []
    for seed in seeds:
        env = gym.make(env_id, solver=solver, wave_amplitude_range=(0.0, 0.0)).unwrapped
        obs, _ = env.reset(seed=seed)
        level = still_water_level(env.sim, env.tank_size[0])
        rest = level - env.float_draft + 0.5 * env.float_size[1]
        zero = np.zeros(env.action_space.shape, np.float32)
        ys = []
        for _ in range(40):
            obs, *_ = env.step(upright(obs) if "Upright" in env_id else zero)
            ys.append(env.sim.body_pos[1, 1])
        out.append(float(np.mean(ys[10:])) - rest)
        env.close()
    return float(np.mean(out))


def timed(envs_made: dict, rounds: int, steps: int = 300) -> dict:
    """Env steps per second and substeps per env step, the settings alternated."""
    rate = {name: [] for name in envs_made}
    subs = {name: [] for name in envs_made}
    for env in envs_made.values():  # compile and warm up
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape, np.float32))
    for r in range(rounds):
        for name, env in envs_made.items():
            env.reset(seed=r)
            rng = np.random.default_rng(r)
            n = substeps = 0
            t0 = time.perf_counter()
            while n < steps:
                a = (rng.uniform(-1.0, 1.0, env.action_space.shape) / 3.0).astype(np.float32)
                _, _, terminated, truncated, info = env.step(a)
                n += 1
                substeps += info["substeps"]
                if terminated or truncated:
                    env.reset(seed=r + 10 * n)
            rate[name].append(n / (time.perf_counter() - t0))
            subs[name].append(substeps / n)
    return {name: (max(rate[name]), float(np.mean(subs[name]))) for name in envs_made}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=6,
                    help="seeded episodes of random actions per env and setting")
    ap.add_argument("--rounds", type=int, default=3, help="timed rounds, settings alternated")
    ap.add_argument("--env", nargs="+", default=list(envs.ENV_IDS), choices=envs.ENV_IDS)
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.rounds < 1:
        ap.error("--episodes and --rounds must be at least 1")
    numba.set_num_threads(1)
    print(f"python benchmarks/env_wall.py --episodes {args.episodes} --rounds {args.rounds}"
          f" (1 thread; env steps per second: the best of the rounds)\n")
    print("| env | wall | settled water, rms speed (m/s) | substeps / env step | "
          "env steps / s | vs mirrored | diverged episodes | float height - Archimedes (cm) |")
    print("|---|---|---|---|---|---|---|---|")
    for env_id in args.env:
        made = {name: gym.make(env_id, solver=s) for name, s in SETTINGS.items()}
        speed = timed(made, args.rounds)
        for env in made.values():
            env.close()
        for name, solver in SETTINGS.items():
            rms, diverged, _ = settled_and_diverged(env_id, solver, args.episodes)
            height = (f"{100.0 * float_height(env_id, solver):+.2f}" if env_id in FLOATS
                      else "")
            rate, substeps = speed[name]
            print(f"| {env_id} | {name} | {rms:.4f} | {substeps:.2f} | {rate:.0f} | "
                  f"{rate / speed['mirrored'][0]:.2f} | {diverged} of {args.episodes} | "
                  f"{height} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
