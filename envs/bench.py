"""Env steps per second of every registered env at its defaults: one env in one process
(one thread), and N envs three ways: N subprocesses (SB3's SubprocVecEnv and
Gymnasium's AsyncVectorEnv, one thread each) and one process (envs.vector.SphVectorEnv,
the simulations advanced in one compiled call, ``--threads`` threads). Actions are
uniform random over the whole action box, as a policy early in training sends them.
Also the cold start: Numba's compile time with an empty cache, and a cached start.

    python -m envs.bench [--steps 400] [--n-envs 2 8] [--threads 2] [--no-cold-start]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

COLD = """
import time
t0 = time.perf_counter()
import gymnasium as gym, numpy as np
import envs
t1 = time.perf_counter()
env = gym.make("{env_id}")
env.reset(seed=0)
t2 = time.perf_counter()
env.step(np.zeros(env.action_space.shape, np.float32))
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def _rate(step, reset, n_envs: int, steps: int, shape, warmup: int = 10) -> float:
    reset()
    rng = np.random.default_rng(0)
    for _ in range(warmup):  # compile, load caches, fill pipes
        step(rng.uniform(-1.0, 1.0, shape).astype(np.float32))
    n = max(steps // n_envs, 1)
    t0 = time.perf_counter()
    for _ in range(n):
        step(rng.uniform(-1.0, 1.0, shape).astype(np.float32))
    return n * n_envs / (time.perf_counter() - t0)


def single(env_id: str, steps: int) -> tuple[float, float, int]:
    """(steps/s, mean substeps per step, fluid particles) of one env."""
    import gymnasium as gym

    env = gym.make(env_id)
    subs = []

    def step(a):
        _, _, term, trunc, info = env.step(a)
        subs.append(info["substeps"])
        if term or trunc:
            env.reset()

    rate = _rate(step, lambda: env.reset(seed=1), 1, steps, env.action_space.shape)
    n_fluid = env.unwrapped.sim.n_fluid
    env.close()
    return rate, float(np.mean(subs)), n_fluid


@contextlib.contextmanager
def one_thread_children():
    """Subprocesses spawned inside read NUMBA_NUM_THREADS=1 when they start, so that no
    idle OpenMP worker of theirs spins beside the other processes (README, Threads). Only
    while they are spawned: Numba re-reads the variable whenever it compiles, and refuses
    a change of the thread count in a process whose threads have started."""
    before = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        yield
    finally:
        if before is None:
            del os.environ["NUMBA_NUM_THREADS"]
        else:
            os.environ["NUMBA_NUM_THREADS"] = before


def sb3_subproc(env_id: str, steps: int, n_envs: int) -> float:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    with one_thread_children():
        vec = make_vec_env(f"envs:{env_id}", n_envs=n_envs, seed=0,
                           vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"})
    shape = (n_envs,) + vec.action_space.shape
    rate = _rate(vec.step, vec.reset, n_envs, steps, shape)
    vec.close()
    return rate


def gym_async(env_id: str, steps: int, n_envs: int) -> float:
    import gymnasium as gym

    with one_thread_children():
        vec = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="async",
                           vector_kwargs={"context": "spawn"})
    rate = _rate(vec.step, lambda: vec.reset(seed=0), n_envs, steps, vec.action_space.shape)
    vec.close()
    return rate


def compiled_vector(env_id: str, steps: int, n_envs: int, threads: int) -> float:
    import gymnasium as gym

    vec = gym.make_vec(env_id, num_envs=n_envs, threads=threads)
    rate = _rate(vec.step, lambda: vec.reset(seed=0), n_envs, steps, vec.action_space.shape)
    vec.close()
    return rate


def cold_start(env_id: str) -> tuple[list[float], list[float]]:
    """(imports, make + reset, first step) seconds in a fresh process with an empty
    Numba cache, then again in a second process on the cache the first one filled."""
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", COLD.format(env_id=env_id)], env=env,
                               capture_output=True, text=True, check=True)
            out.append([float(v) for v in r.stdout.split()])
    return out[0], out[1]


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (here, not sph_gym.bench's: that imports Numba, which
    must wait until NUMBA_NUM_THREADS is set)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m envs.bench", description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=_positive_int, default=400,
                   help="env steps timed per measurement")
    p.add_argument("--n-envs", type=_positive_int, nargs="+", default=[2, 8],
                   help="numbers of envs for the vectorised measurements")
    p.add_argument("--threads", type=_positive_int, default=None,
                   help="threads of the compiled vector env (default: all cores)")
    p.add_argument("--ids", nargs="+", default=None, help="env IDs (default: all)")
    p.add_argument("--no-cold-start", action="store_true", help="skip the compile timing")
    args = p.parse_args(argv)
    # this process: up to ``threads`` Numba threads for the vector env (the single env
    # uses one, its numba_threads default); set before anything imports numba (sph_gym's
    # helpers below do), unset: numba's own default, all cores
    if args.threads is not None:
        os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))
    import numba

    import envs  # noqa: F401
    from envs import ENV_IDS
    from sph_gym.argtypes import check_threads, usable_cores

    if args.threads is None:
        args.threads = usable_cores()
    check_threads(p, args.threads)
    args.threads = min(args.threads, numba.config.NUMBA_NUM_THREADS)

    unknown = [i for i in args.ids or () if i not in ENV_IDS]
    if unknown:
        p.error(f"--ids: unknown env ID(s) {', '.join(unknown)}; available: "
                f"{', '.join(ENV_IDS)}")
    ids = args.ids or list(ENV_IDS)
    cmd = (f"python -m envs.bench --steps {args.steps} --n-envs "
           f"{' '.join(map(str, args.n_envs))} --threads {args.threads}")
    print(f"command: {cmd}   ({os.cpu_count()} cores)")
    print("env steps per second; single env and subprocesses 1 Numba thread each, vector "
          f"env {args.threads} threads; random actions over the whole action box")
    print()
    print("| env | fluid particles | substeps / step | 1 env | N | SB3 SubprocVecEnv | "
          "gymnasium AsyncVectorEnv | SphVectorEnv | vector / best subprocess |")
    print("|---|---|---|---|---|---|---|---|---|")
    for env_id in ids:
        one, subs, n_fluid = single(env_id, args.steps)
        for n in args.n_envs:
            sb3 = sb3_subproc(env_id, args.steps, n)
            asy = gym_async(env_id, args.steps, n)
            vec = compiled_vector(env_id, args.steps, n, args.threads)
            print(f"| {env_id} | {n_fluid} | {subs:.1f} | {one:.0f} | {n} | {sb3:.0f} | "
                  f"{asy:.0f} | {vec:.0f} | {vec / max(sb3, asy):.2f} |", flush=True)
    if not args.no_cold_start:
        print()
        print("| env | cache | imports (s) | make + reset (s) | first step (s) |")
        print("|---|---|---|---|---|")
        for env_id in ids[:1]:
            cold, warm = cold_start(env_id)
            for name, t in (("empty (compiles)", cold), ("filled", warm)):
                print(f"| {env_id} | {name} | {t[0]:.2f} | {t[1]:.2f} | {t[2]:.3f} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
