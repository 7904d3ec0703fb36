"""Env steps per second of every registered env at its defaults, in one process and with
N subprocesses (SB3 SubprocVecEnv); numba limited to one thread per process.

    python -m envs.bench [--steps 400] [--n-envs 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402,F401
from envs import ENV_IDS  # noqa: E402


def single(env_id: str, steps: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(20):  # compile and warm up
        _, _, term, trunc, _ = env.step(env.action_space.sample() * 0.2)
        if term or trunc:
            env.reset()
    env.reset(seed=1)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample() * 0.2)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def subproc(env_id: str, steps: int, n_envs: int) -> float:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env(f"envs:{env_id}", n_envs=n_envs, seed=0, vec_env_cls=SubprocVecEnv,
                       vec_env_kwargs={"start_method": "spawn"})
    vec.reset()
    rng = np.random.default_rng(0)
    shape = (n_envs,) + vec.action_space.shape
    for _ in range(20):
        vec.step(rng.uniform(-0.2, 0.2, shape).astype(np.float32))
    n = max(steps // n_envs, 1)
    t0 = time.perf_counter()
    for _ in range(n):
        vec.step(rng.uniform(-0.2, 0.2, shape).astype(np.float32))
    rate = n * n_envs / (time.perf_counter() - t0)
    vec.close()
    return rate


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m envs.bench", description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=400, help="env steps timed per env")
    p.add_argument("--n-envs", type=int, default=2, help="subprocesses for SubprocVecEnv")
    args = p.parse_args(argv)
    print(f"command: python -m envs.bench --steps {args.steps} --n-envs {args.n_envs}  "
          f"(NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}, {os.cpu_count()} cores)")
    print(f"| env | fluid particles | substeps / step | steps/s, 1 process | "
          f"steps/s, {args.n_envs} subprocesses |")
    print("|---|---|---|---|---|")
    for env_id in ENV_IDS:
        env = gym.make(env_id)
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        n_fluid = env.unwrapped.sim.n_fluid
        subs = []
        for _ in range(20):
            _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
            subs.append(info["substeps"])
            if term or trunc:
                env.reset()
        one = single(env_id, args.steps)
        many = subproc(env_id, args.steps, args.n_envs)
        print(f"| {env_id} | {n_fluid} | {np.mean(subs):.1f} | {one:.0f} | {many:.0f} |",
              flush=True)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
