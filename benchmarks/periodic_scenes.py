"""A robustness sweep, not a timing: random scenes in periodic tanks (``Tank.periodic``),
each run for 1 s at dx = 0.025 m; prints how each ended and the count of those that
stopped.

    python benchmarks/periodic_scenes.py --seed 0 [--scenes 20]

A scene: a channel 12 to 47 spacings long and 0.3 to 0.8 m high, open or closed (30 %),
filled over its whole length (70 %) or over part of it, 0 to 2 dynamic bodies (circles or
tilted boxes of aspect 2, 0.06 to 0.16 m across, density 200 to 3000 kg/m^3, anywhere along
the channel, across its ends too), a static box on the floor (40 %), gravity tilted by up
to 1 m/s^2 along the channel, DFSPH (70 %) or WCSPH. A scene the builder refuses (bodies
that start overlapping, or through the floor or the lid) is reported as refused.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from sph_gym import (
    Box,
    Circle,
    FluidBlock,
    Scene,
    SceneError,
    Simulation,
    SimulationError,
    Solid,
    Solver,
    Tank,
)
from sph_gym.rigid import Body

SPACING = 0.025
T_END = 1.0


def random_scene(rng) -> Scene:
    dx = SPACING
    width = dx * int(rng.integers(12, 48))
    height = rng.uniform(0.3, 0.8)
    depth = rng.uniform(0.1, 0.6) * height
    method = "dfsph" if rng.random() < 0.7 else "wcsph"
    closed = bool(rng.random() < 0.3)
    fill = width if rng.random() < 0.7 else width * rng.uniform(0.3, 0.8)
    bodies, solids = [], []
    for _ in range(int(rng.integers(0, 3))):
        r = rng.uniform(0.03, 0.08)
        center = (rng.uniform(0.0, width), rng.uniform(0.5 * depth, min(depth + 0.2,
                                                                         height - 0.1)))
        part = (Circle(center=center, radius=r) if rng.random() < 0.5
                else Box(center=center, size=(2.0 * r, r), angle=rng.uniform(-0.5, 0.5)))
        density = float(np.exp(rng.uniform(np.log(200.0), np.log(3000.0))))
        bodies.append(Body(parts=[part], density=density))
    if rng.random() < 0.4:
        solids.append(Solid(shape=Box(center=(rng.uniform(0.0, width), 0.04),
                                      size=(0.08, 0.08))))
    return Scene(spacing=dx, gravity=(rng.uniform(-1.0, 1.0), -9.81),
                 tank=Tank(lo=(0.0, 0.0), hi=(width, height), periodic=True,
                           closed_top=closed),
                 blocks=[FluidBlock(lo=(0.0, 0.0), hi=(fill, depth))], bodies=bodies,
                 solids=solids, solver=Solver(method=method))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scenes", type=int, default=20)
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    stopped = refused = 0
    print(f"command: python benchmarks/periodic_scenes.py --seed {args.seed} "
          f"--scenes {args.scenes}")
    for k in range(args.scenes):
        try:
            scene = random_scene(rng)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sim = Simulation(scene)
        except (SceneError, ValueError) as e:
            refused += 1
            print(f"{k}: refused: {e}")
            continue
        what = (f"{scene.solver.method}, {sim.n_fluid} fluid, {len(scene.bodies)} bodies, "
                f"{len(scene.solids)} solids, {'closed' if scene.tank.closed_top else 'open'}")
        t0 = time.perf_counter()
        try:
            sim.run(T_END)
        except SimulationError as e:
            stopped += 1
            print(f"{k}: STOPPED ({what}): {e}")
            continue
        print(f"{k}: ran {T_END:g} s ({what}), largest speed "
              f"{float(np.hypot(*sim.v.T).max()):.2f} m/s, {time.perf_counter() - t0:.1f} s")
    print(f"{stopped} of {args.scenes - refused} scenes stopped ({refused} refused)")


if __name__ == "__main__":
    main()
