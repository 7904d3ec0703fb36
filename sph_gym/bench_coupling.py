"""Benchmark: the cost of two-way coupling. The reference dam break (sph_gym.bench) with
and without three floating boxes (density ratios 0.2, 0.5 and 0.8, placed at their
Archimedes draft on the water column), timed one after the other in this process.

    python -m sph_gym.bench_coupling [--radius 0.0125] [--sim-time 1.0] [--threads 2]

The coupling overhead is the ratio of ns per fluid particle-step with bodies to without:
the per-step cost of the coupling (body pairs, strong coupling inside the pressure
solve, contacts, body particles in the neighbour search). Wall seconds per simulated
second are reported too; they also include any change in the number of steps (bodies
make faster flow, so smaller CFL steps, and can need more solver iterations).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from .argtypes import int_at_least, positive_float
from .bench import BLOCK_HI, BLOCK_LO, check_scenes, reference_scene
from .rigid import Body
from .shapes import Box
from .simulation import Simulation

RATIOS = (0.2, 0.5, 0.8)
BOX_SIZE = 0.25  # m: 10 spacings at the reference radius 0.0125


def scene_with_boxes(radius: float):
    """The reference scene with three boxes floating on the water column."""
    scene = reference_scene(radius)
    x0, x1 = BLOCK_LO[0], BLOCK_HI[0]
    xs = np.linspace(x0, x1, len(RATIOS) + 2)[1:-1]
    level = BLOCK_HI[1]
    for x, ratio in zip(xs, RATIOS, strict=True):
        y = level - ratio * BOX_SIZE + 0.5 * BOX_SIZE
        scene.bodies.append(Body(parts=[Box(center=(float(x), y), size=(BOX_SIZE, BOX_SIZE))],
                                 density=1000.0 * ratio, name=f"box {ratio:g}"))
    return scene.validate()


def time_scene(scene, sim_time: float) -> dict:
    sim = Simulation(scene)
    sim.step()  # compile, first neighbour search
    t_begin, steps, it = sim.time, 0, 0
    t0 = time.perf_counter()
    while sim.time - t_begin < sim_time - 1e-12:
        info = sim.step()
        steps += 1
        it += info.pressure_iterations + info.divergence_iterations
    wall = time.perf_counter() - t0
    covered = sim.time - t_begin
    return dict(n_fluid=sim.n_fluid, n_boundary=sim.n_boundary, n_bodies=sim.n_bodies,
                steps=steps, wall_s=wall, wall_per_sim_s=wall / covered,
                mean_dt_ms=1e3 * covered / steps, iterations_per_step=it / steps,
                ns_per_particle_step=1e9 * wall / (steps * sim.n_fluid),
                body_y=[round(float(y), 3) for y in sim.body_pos[:, 1]])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sph_gym.bench_coupling",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--radius", type=positive_float, default=0.0125, help="particle radius, m")
    p.add_argument("--sim-time", type=positive_float, default=1.0,
                   help="simulated seconds timed")
    p.add_argument("--threads", type=int, default=None, help="numba threads")
    p.add_argument("--repeats", type=int_at_least(1), default=1,
                   help="alternate runs, best kept")
    a = p.parse_args(argv)
    check_scenes(p, "--radius", [a.radius], scene_with_boxes)
    import numba

    if a.threads is not None:
        if not 1 <= a.threads <= numba.config.NUMBA_NUM_THREADS:
            p.error(f"--threads must be in 1..{numba.config.NUMBA_NUM_THREADS}")
        numba.set_num_threads(a.threads)
    rows: dict[str, dict] = {}
    for _ in range(a.repeats):  # alternate, so that machine noise hits both alike
        for name, scene in (("no bodies", reference_scene(a.radius)),
                            ("3 floating boxes", scene_with_boxes(a.radius))):
            r = time_scene(scene, a.sim_time)
            if name not in rows or r["wall_s"] < rows[name]["wall_s"]:
                rows[name] = r
    cols = ("scene", "fluid", "bnd", "steps", "mean dt (ms)", "it/step", "ns/particle-step",
            "wall s / sim s")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for name, r in rows.items():
        print(f"| {name} | {r['n_fluid']} | {r['n_boundary']} | {r['steps']} | "
              f"{r['mean_dt_ms']:.3f} | {r['iterations_per_step']:.2f} | "
              f"{r['ns_per_particle_step']:.0f} | {r['wall_per_sim_s']:.3f} |")
    a0, b0 = rows["no bodies"], rows["3 floating boxes"]
    print(f"\ncoupling overhead per particle-step: "
          f"{b0['ns_per_particle_step'] / a0['ns_per_particle_step'] - 1:+.1%}; "
          f"per simulated second: {b0['wall_per_sim_s'] / a0['wall_per_sim_s'] - 1:+.1%}")
    print(f"box heights at the end (m): {b0['body_y']}")
    print(f"numba threads: {numba.get_num_threads()}")
    print("reproduce: python -m sph_gym.bench_coupling " + " ".join(
        sys.argv[1:] if argv is None else argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
