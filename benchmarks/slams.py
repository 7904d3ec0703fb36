"""A robustness sweep, not a timing: heavy bodies dropped into thin layers of fluid, each
run for 1 s at dx = 0.025 m in a 1 m tank; prints what stopped each drop that did not run
to the end, and the count; or, with ``rebound``, how high a slamming circle rises again.

    python benchmarks/slams.py grid [--set KEY=VALUE ...]
    python benchmarks/slams.py random --seed 1 [--drops 40] [--set KEY=VALUE ...]
    python benchmarks/slams.py rebound [--set KEY=VALUE ...]

- ``grid``: 24 drops, a circle 0.12 m across of density ratio 1.5, 2.4, 4 or 8, onto water
  0.03, 0.05 or 0.08 m deep, from 0.3 or 0.6 m.
- ``random``: a circle (60 %) or a tilted box of aspect 2, 0.08 to 0.18 m across, density
  ratio log-uniform in 1.3 to 10, onto water 0.03 to 0.1 m deep, from 0.25 to 0.7 m.
- ``rebound``: five drops of a circle; the highest its centre rises after it first moves
  up (it rests on the floor at 0.06 m; the contacts do not bounce).

``--set`` is a solver setting for every drop (as ``python -m sph_gym validate --set``),
e.g. ``--set boundary_pressure=akinci``. docs/validation.md, "Slams: a diverging solve
taken back, and the mirrored wall's rebound", gives the counts.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import warnings

import numpy as np

from sph_gym import Box, Circle, Simulation, SimulationError, Solver
from sph_gym.validation import _setting
from sph_gym.validation_coupling import highest_after_impact, slam_scene

SPACING = 0.025
T_END = 1.0
REBOUND_DROPS = ((0.08, 1.5, 0.6), (0.08, 2.4, 0.6), (0.05, 2.4, 0.6), (0.08, 4.0, 0.6),
                 (0.08, 1.5, 0.3))  # water depth (m), density ratio, release height (m)


def grid_drops():
    for depth in (0.03, 0.05, 0.08):
        for ratio in (1.5, 2.4, 4.0, 8.0):
            for y0 in (0.3, 0.6):
                yield (f"circle, ratio {ratio:g}, from {y0:g} m onto {depth:g} m",
                       Circle(center=(0.5, y0), radius=0.06), depth, ratio)


def random_drops(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        depth = rng.uniform(0.03, 0.1)
        ratio = float(np.exp(rng.uniform(math.log(1.3), math.log(10.0))))
        y0 = rng.uniform(0.25, 0.7)
        r = rng.uniform(0.04, 0.09)
        x0 = rng.uniform(0.3, 0.7)
        if rng.random() < 0.6:
            part, name = Circle(center=(x0, y0), radius=r), "circle"
        else:
            part = Box(center=(x0, y0), size=(2.0 * r, r), angle=rng.uniform(-0.5, 0.5))
            name = "box"
        yield (f"{name} {2.0 * r:.3f} m, ratio {ratio:.2f}, from {y0:.2f} m onto "
               f"{depth:.3f} m", part, depth, ratio)


def run_drops(drops, solver: dict) -> list[tuple[str, str | None]]:
    out = []
    for label, part, depth, ratio in drops:
        sim = Simulation(slam_scene(part, depth, ratio, SPACING, **solver))
        try:
            sim.run(until=T_END)
            out.append((label, None))
        except SimulationError as e:
            out.append((label, str(e)))
    return out


def rebound(solver: dict) -> list[tuple[str, float, str | None]]:
    out = []
    for depth, ratio, y0 in REBOUND_DROPS:
        sim = Simulation(slam_scene(Circle(center=(0.5, y0), radius=0.06), depth, ratio,
                                    SPACING, **solver))
        top, error = -math.inf, None
        try:
            top, _ = highest_after_impact(sim, T_END)
        except SimulationError as e:
            error = str(e)
        out.append((f"ratio {ratio:g}, from {y0:g} m onto {depth:g} m", top, error))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("grid", "random", "rebound"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--drops", type=int, default=40, help="random drops")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a solver setting for every drop (repeatable)")
    args = ap.parse_args(argv)
    if args.drops < 1:
        ap.error("--drops must be at least 1")
    try:
        solver = dict(_setting(item) for item in args.set)
    except ValueError as e:
        ap.error(str(e))
    known = {f.name for f in dataclasses.fields(Solver)}
    unknown = sorted(set(solver) - known)
    if unknown:
        ap.error(f"--set: unknown solver setting {', '.join(unknown)}; the settings are "
                 f"{', '.join(sorted(known))}")
    try:
        Solver(**solver).validate()
    except ValueError as e:
        ap.error(f"--set: {e}")
    warnings.simplefilter("ignore")  # the scenes' own warnings; the table says what stopped
    sets = "".join(f" --set {item}" for item in args.set)
    if args.what == "rebound":
        print("| drop | highest centre after the impact, m | stopped by |")
        print("|---|---|---|")
        for label, top, error in rebound(solver):
            print(f"| {label} | {top:.3f} | {(error or '')[:120]} |")
        print(f"\nreproduce: python benchmarks/slams.py rebound{sets}")
        return 0
    if args.what == "grid":
        runs, cmd = run_drops(grid_drops(), solver), "grid"
    else:
        runs = run_drops(random_drops(args.seed, args.drops), solver)
        cmd = f"random --seed {args.seed} --drops {args.drops}"
    print("| drop | stopped by |")
    print("|---|---|")
    for label, error in runs:
        if error:
            print(f"| {label} | {error[:120]} |")
    stopped = sum(error is not None for _, error in runs)
    print(f"\n{stopped} of {len(runs)} drops stopped")
    print(f"reproduce: python benchmarks/slams.py {cmd}{sets}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
