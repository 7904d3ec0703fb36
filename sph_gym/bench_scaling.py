"""Benchmark: cost per particle-step from 1,000 to 100,000 fluid particles, memory per
particle, and the speed-up of 2 threads over 1.

    python -m sph_gym.bench_scaling [--particles 1000 4000 16000 64000 100000]
                                    [--threads 1 2] [--steps 40] [--warmup-time 0.1]

The scene is the reference dam break of ``sph_gym.bench`` (a 1.5 m square column in a
4 m tank), its spacing chosen so that the column holds about the asked number of fluid
particles. Every (size, threads) pair runs in a fresh process: it compiles and steps a
tiny scene first (so no compilation is timed), reads its resident memory, builds the
scene, steps it untimed for ``--warmup-time`` simulated seconds, then times ``--steps``
steps of ``Simulation.step()``. The warm-up is a simulated time, not a number of steps, so
that every size is timed at the same moment of the same flow: a column released at rest
needs many solver iterations per step while its pressure builds up from zero, and at a
finer spacing (shorter steps) a fixed number of steps would end inside that phase (60
steps left the 100,000-particle column at 11.7 iterations per step against 4.0 at
16,000).

Columns: ns per fluid particle-step (wall time / (steps x fluid particles)); ns per
particle and solver pass (the same divided by the mean number of pressure and
divergence iterations plus the 4 passes every step makes, so that a resolution needing
more iterations does not read as a slower code); peak memory per particle (the peak
resident memory of the process minus its resident memory before the scene was built,
per fluid and boundary particle; Linux's /proc/self/status, its peak reset with
/proc/self/clear_refs before the build; at a few thousand particles it reads low, as
the scene's arrays fit in heap memory the process had already freed); the bytes of the
arrays the simulation holds per particle (its state, its solver's arrays and its
neighbour workspaces, counted from the arrays themselves); page faults per step (minor faults of the
process over the timed steps, ``getrusage``) and the kernel's share of the CPU time then
(system over user and system time): a step that allocates large arrays anew pays for
their fresh pages here (docs/performance.md, optimisation 7).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

from .argtypes import check_threads, int_at_least, non_negative_float, usable_cores
from .bench import BLOCK_HI, BLOCK_LO, check_scenes, reference_scene

MARK = "SPH_GYM_SCALING "
FIXED_PASSES = 4  # neighbour lists, density + factor, non-pressure forces, drift + checks


def _status_bytes(key: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"no {key} in /proc/self/status")


def held_bytes(obj, seen: set | None = None) -> int:
    """Bytes of the numpy arrays ``obj`` holds (a Simulation: its state, its solver's
    arrays, its neighbour workspaces), each array once, views not counted apart from
    their base."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes if obj.base is None else held_bytes(obj.base, seen)
    if isinstance(obj, (tuple, list)):
        return sum(held_bytes(o, seen) for o in obj)
    if isinstance(obj, dict):
        return sum(held_bytes(o, seen) for o in obj.values())
    if type(obj).__module__.startswith("sph_gym") and hasattr(obj, "__dict__"):
        return sum(held_bytes(o, seen) for o in vars(obj).values())
    return 0


def _reset_peak() -> None:
    """Make the peak resident memory (VmHWM) start again from the current one (Linux)."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def radius_for(n_fluid: int) -> float:
    """The reference scene's particle radius whose column holds about ``n_fluid``."""
    return 0.5 * (BLOCK_HI[0] - BLOCK_LO[0]) / np.sqrt(n_fluid)


def one(n_fluid: int, steps: int, warmup_time: float) -> dict:
    from .simulation import Simulation

    # compile or load from the cache both builds of the step and of the keep-out (a small
    # simulation runs the serial ones, Simulation._serial), so that neither is loaded in
    # the measured window
    from .stepper import KEEP_OUT_SERIAL, STEP_SERIAL
    from .stepper import keep_out as threaded_keep_out
    from .stepper import step as threaded_step

    warm = Simulation(reference_scene(0.1))
    warm.step()
    fluid, bnd, bodies, solver, params, grid, work = warm._compiled_args()
    for build in (threaded_step, STEP_SERIAL):
        build(fluid, bnd, bodies, solver, params, grid, work, warm.dt, warm.pressure_peak,
              0.0, -9.81)
    for build in (threaded_keep_out, KEEP_OUT_SERIAL):
        build(fluid, bnd, bodies, params, grid)
    radius = radius_for(n_fluid)
    _reset_peak()
    base = _status_bytes("VmRSS")
    sim = Simulation(reference_scene(radius))
    while sim.time < warmup_time:  # past the start, where the pressure builds up
        sim.step()
    t_timed = sim.time
    wall, iters = 0.0, 0
    before = resource.getrusage(resource.RUSAGE_SELF)
    for _ in range(steps):
        t0 = time.perf_counter()
        info = sim.step()
        wall += time.perf_counter() - t0
        iters += info.pressure_iterations + info.divergence_iterations
    after = resource.getrusage(resource.RUSAGE_SELF)
    user, system = after.ru_utime - before.ru_utime, after.ru_stime - before.ru_stime
    n = sim.n_fluid
    return dict(n_fluid=n, n_boundary=sim.n_boundary, steps=steps, wall=wall,
                ns=wall / (steps * n) * 1e9,
                ns_pass=wall / (steps * n) * 1e9 / (iters / steps + FIXED_PASSES),
                iterations=iters / steps, t0=t_timed, t1=sim.time,
                faults=(after.ru_minflt - before.ru_minflt) / steps,
                kernel_share=system / max(user + system, 1e-9),
                bytes_per_particle=(_status_bytes("VmHWM") - base) / (n + sim.n_boundary),
                held_per_particle=held_bytes(sim) / (n + sim.n_boundary))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m sph_gym.bench_scaling",
                                description=__doc__.split("\n")[0])
    p.add_argument("--particles", type=int_at_least(100), nargs="+",
                   default=[1000, 4000, 16000, 64000, 100000])
    p.add_argument("--threads", type=int_at_least(1), nargs="+", default=None,
                   help="thread counts (default: 1 and 2, as far as the cores go)")
    p.add_argument("--steps", type=int_at_least(1), default=40)
    p.add_argument("--warmup-time", type=non_negative_float, default=0.1,
                   help="simulated seconds stepped untimed first")
    p.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one is not None:
        print(MARK + json.dumps(one(args.one, args.steps, args.warmup_time)))
        return
    if args.threads is None:
        args.threads = sorted({1, min(2, usable_cores())})
    check_threads(p, max(args.threads))
    check_scenes(p, "--particles", args.particles, lambda n: reference_scene(radius_for(n)))
    rows = {}
    for t in args.threads:
        for n in args.particles:
            env = {**os.environ, "NUMBA_NUM_THREADS": str(t), "OMP_NUM_THREADS": str(t)}
            cmd = [sys.executable, "-m", "sph_gym.bench_scaling", "--one", str(n), "--steps",
                   str(args.steps), "--warmup-time", repr(args.warmup_time)]
            r = subprocess.run(cmd, env=env, capture_output=True, text=True)
            line = [x for x in r.stdout.splitlines() if x.startswith(MARK)]
            if r.returncode or not line:
                sys.exit(f"run n={n} threads={t} failed:\n{r.stderr[-2000:]}")
            rows[t, n] = json.loads(line[0][len(MARK):])
            print(f"  n={n} threads={t}: {rows[t, n]['ns']:.0f} ns/particle-step",
                  file=sys.stderr, flush=True)
    print(f"command: python -m sph_gym.bench_scaling --particles "
          f"{' '.join(map(str, args.particles))} --threads "
          f"{' '.join(map(str, args.threads))} --steps {args.steps} "
          f"--warmup-time {args.warmup_time:g}  "
          f"({os.cpu_count()} cores)")
    print()
    print("| threads | fluid | boundary | timed over t (s) | iterations / step | "
          "ns / particle-step | ns / particle-pass | peak memory / particle (B) | "
          "arrays held / particle (B) | page faults / step | kernel CPU (%) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for t in args.threads:
        for n in args.particles:
            r = rows[t, n]
            print(f"| {t} | {r['n_fluid']} | {r['n_boundary']} | {r['t0']:.3f}-{r['t1']:.3f} | "
                  f"{r['iterations']:.1f} | "
                  f"{r['ns']:.0f} | {r['ns_pass']:.1f} | {r['bytes_per_particle']:.0f} | "
                  f"{r['held_per_particle']:.0f} | "
                  f"{r['faults']:.0f} | {100 * r['kernel_share']:.1f} |")
    print()
    for t in args.threads:
        ns = [rows[t, n]["ns"] for n in args.particles]
        ps = [rows[t, n]["ns_pass"] for n in args.particles]
        print(f"{t} thread(s): ns/particle-step max/min over the sizes {max(ns) / min(ns):.2f} "
              f"(per pass {max(ps) / min(ps):.2f})")
    if 1 in args.threads and len(args.threads) > 1:
        for t in args.threads:
            if t == 1:
                continue
            sp = [rows[1, n]["ns"] / rows[t, n]["ns"] for n in args.particles]
            print(f"speed-up of {t} threads over 1: "
                  + ", ".join(f"{n}: {s:.2f}x" for n, s in zip(args.particles, sp, strict=True)))


if __name__ == "__main__":
    main()
