"""Roofline of the solver's passes: the floating-point work and the bytes each pass
moves per particle-step, its measured time, and the fraction of this machine's measured
peak that makes.

    python -m sph_gym.bench_roofline [--radius 0.0125] [--threads 1] [--repeats 200]

The state: the reference dam break (``sph_gym.bench``) at peer radius ``--radius``,
0.3 simulated seconds in (the column is collapsing: a full-size working state). Every
pass of a DFSPH step is then called by itself ``--repeats`` times on that state and timed
(best of 5 rounds). The machine's peaks, measured here by compiled loops of the same kind
(Numba):

* arithmetic: ``x[i] = x[i] * b + c`` on 64 numbers per thread held in registers,
  vectorised with fused multiply-adds (fast-math, which the solver's loops do not
  get); also the same loop without fast-math over an L1-resident array, for reference;
* memory: the STREAM triad ``a[i] = b[i] + s c[i]`` on arrays of 4 MiB in all (in the
  L2/L3 caches, where the solver's working set lives at these sizes) and of 384 MiB
  (main memory).

Work and bytes per pass are counted from the source, per neighbour pair and per particle
(the counts are in ``PASSES`` below; a pair's neighbour index is 4 bytes, a position,
velocity or kernel gradient 16, a scalar 8). Bytes count every load and store the loop
makes, as if nothing stayed in registers across pairs: an upper bound of the traffic
between the core and its caches.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from numba import njit, prange

from .argtypes import int_at_least, positive_float
from .bench import check_scenes, reference_scene

# per pass: (flops per fluid-fluid pair, bytes per fluid-fluid pair, flops per
# fluid-boundary pair, bytes per fluid-boundary pair, flops per particle, bytes per
# particle), counted from sph_gym.fluid / sph_gym.neighbors
PASSES = {
    # density_and_factor: ff d += V w; a = V gw; g += a; sq += a.a | fb vk = Vb[k]; d += vk w;
    # b += vk gw | per particle: den, 1/den
    "density + DFSPH factor": (10, 24, 6, 36, 12, 40),
    # density_rate: s += V ((vi - vj) . gw): ff reads idx, v[j], gw; fb also Vb[k]
    "density rate (per solver iteration)": (7, 36, 8, 44, 0, 24),
    # apply_pressure: c = V (ki + kj); a += c gw | fb: c = mirror Vb[k] ki; a += c gw
    "pressure push (per solver iteration)": (6, 28, 6, 28, 4, 40),
    # non_pressure_acceleration: viscosity per ff pair; friction per fb pair (0 here)
    "viscosity + gravity": (18, 52, 0, 4, 2, 48),
    # the neighbour lists are counted per candidate, pair and point: see below
}
# neighbour lists (sph_gym.stepper._neighbors: counting_sort_into, then _build_into), per
# list. Per candidate (a source point in the 3 x 3 cells of a query, visited once, by the
# counting traversal): dx, dy, r2 and the compare; its position read, its slot written.
# Per pair (the writing pass, from the slots): the slot and the position again, r2,
# sqrt, W, dW (about 30 flops), the source's index read; index, W and grad W written.
# Per source point (the counting sort and the sorted copy): its cell (about 6 flops) from
# its position; cell written and read twice, the cell's count read and written twice,
# its place written; then its place read, its position gathered and written in order.
# Per query: its position, its count written, the running sum read and written.
BUILD_FLOPS_CANDIDATE, BUILD_BYTES_CANDIDATE = 6, 16 + 4
BUILD_FLOPS_PAIR, BUILD_BYTES_PAIR = 30, 4 + 16 + 8 + 4 + 8 + 16
BUILD_FLOPS_SOURCE, BUILD_BYTES_SOURCE = 6, 16 + 8 + 8 + 16 + 8 + 16 + 8 + 8 + 16 + 16
BUILD_BYTES_QUERY = 16 + 8 + 16


@njit(cache=True, parallel=True, fastmath=True)
def _flops_kernel(blocks, reps):
    """Fused multiply-adds on 64 numbers per block, vectorised and held in registers: the
    arithmetic peak (fast-math allows the fusing, which the solver's code never gets)."""
    out = np.zeros(blocks)
    for t in prange(blocks):
        x = np.empty(64)
        for i in range(64):
            x[i] = 1e-3 * i
        for _ in range(reps):
            for i in range(64):
                x[i] = x[i] * 0.999999 + 1e-7
        out[t] = x.sum()
    return out


@njit(cache=True)
def _flops_plain(a, reps):
    """The same without fast-math (separate multiply and add, as in the solver), on an
    array in L1."""
    for _ in range(reps):
        for i in range(a.shape[0]):
            a[i] = a[i] * 0.999999 + 1e-7
    return a[0]


@njit(cache=True, parallel=True)
def _triad(a, b, c, s, reps):
    for _ in range(reps):
        for i in prange(a.shape[0]):
            a[i] = b[i] + s * c[i]
    return a[0]


def _best(fn, repeats: int, rounds: int = 5) -> float:
    fn()
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def machine_peaks(threads: int) -> dict[str, float]:
    reps = 200000
    t = _best(lambda: _flops_kernel(threads, reps), 3)
    out = {"GFLOP/s": 2.0 * 64 * reps * threads / t / 1e9}
    a = np.ones(4096)
    t = _best(lambda: _flops_plain(a, 2000), 3)
    out["GFLOP/s plain"] = 2.0 * a.shape[0] * 2000 / t / 1e9  # one thread
    for name, nbytes in (("cache GB/s", 4 * 2**20), ("memory GB/s", 384 * 2**20)):
        n = nbytes // (3 * 8)
        x, y, z = np.zeros(n), np.ones(n), np.ones(n)
        reps = max(1, int(2**27 // nbytes))
        t = _best(lambda x=x, y=y, z=z, reps=reps: _triad(x, y, z, 0.5, reps), 3)
        out[name] = 3 * 8 * n * reps / t / 1e9  # 2 loads + 1 store per element
    return out


def _candidates(x, cell_start, grid) -> int:
    """Points the neighbour build visits for queries ``x``: all sources in the 3 x 3 cells
    around each query's cell (from the sources' counting sort ``cell_start``)."""
    nx, ny = grid.shape
    cell = np.clip(np.floor((x - grid.lo) / grid.cell).astype(int), 0, [nx - 1, ny - 1])
    counts = np.pad(np.diff(cell_start).reshape(ny, nx), 1)
    block = sum(counts[1 + dy:1 + dy + ny, 1 + dx:1 + dx + nx]
                for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    return int(block[cell[:, 1], cell[:, 0]].sum())


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m sph_gym.bench_roofline",
                                description=__doc__.split("\n")[0])
    p.add_argument("--radius", type=positive_float, default=0.0125)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int_at_least(1), default=200)
    args = p.parse_args(argv)
    check_scenes(p, "--radius", [args.radius], reference_scene)
    import numba

    if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
        p.error(f"--threads must be in [1, {numba.config.NUMBA_NUM_THREADS}] "
                "(NUMBA_NUM_THREADS)")
    numba.set_num_threads(args.threads)
    from .fluid import apply_pressure, density_and_factor, density_rate, non_pressure_acceleration
    from .neighbors import bin_points
    from .simulation import Simulation, _grid_tuple
    from .stepper import _neighbors as step_neighbors

    sim = Simulation(reference_scene(args.radius))
    sim.run(0.3)
    grid = _grid_tuple(sim.grid)
    sim._find_neighbors()
    sim._densities()
    ff, fb = sim.ff, sim.fb
    n, nff, nfb = sim.n_fluid, len(ff.idx), len(fb.idx)
    bins = bin_points(sim.x, sim.grid)
    cand = _candidates(sim.x, bins[0], sim.grid) + _candidates(
        sim.x, bin_points(sim.xb, sim.grid)[0], sim.grid)

    out = np.zeros(n)
    kappa = np.full(n, 1e-3)
    v = sim.v.copy()
    acc = np.zeros_like(sim.v)
    gx, gy = sim.scene.gravity
    timings = {
        # as the step builds them: both counting sorts, into the step's workspaces
        "neighbour lists (fluid and boundary)": _best(lambda: (
            step_neighbors(sim.x, sim.x, grid, sim.h, sim._work[0]),
            step_neighbors(sim.x, sim.xb, grid, sim.hb, sim._work[1])), args.repeats),
        "density + DFSPH factor": _best(lambda: density_and_factor(
            ff.start, ff.w, ff.gw, fb.start, fb.idx, fb.w, fb.gw, sim.V, sim.Vb, sim.mirror,
            sim.rho_hat, sim.alpha, sim.n_neighbors), args.repeats),
        "density rate (per solver iteration)": _best(lambda: density_rate(
            ff.start, ff.idx, ff.gw, fb.start, fb.idx, fb.gw, sim.V, sim.Vb, sim.v, sim.vb,
            sim.grad_correction, sim.corrected, out),
            args.repeats),
        "pressure push (per solver iteration)": _best(lambda: apply_pressure(
            ff.start, ff.idx, ff.gw, fb.start, fb.idx, fb.gw, sim.V, sim.Vb, sim.mirror, kappa,
            0.0, v, sim.grad_correction, sim.corrected), args.repeats),
        "viscosity + gravity": _best(lambda: non_pressure_acceleration(
            ff.start, ff.idx, ff.gw, fb.start, fb.idx, fb.gw, sim.x, sim.v, sim.xb, sim.vb,
            sim.V, sim.Vb, sim.rho_hat, gx, gy, sim.scene.fluid.viscosity, 0.0, sim.h, acc,
            0.0, False, None),
            args.repeats),
    }
    work = {"neighbour lists (fluid and boundary)": (
        BUILD_FLOPS_CANDIDATE * cand + BUILD_FLOPS_PAIR * (nff + nfb)
        + BUILD_FLOPS_SOURCE * (n + sim.n_boundary),
        BUILD_BYTES_CANDIDATE * cand + BUILD_BYTES_PAIR * (nff + nfb)
        + BUILD_BYTES_SOURCE * (n + sim.n_boundary) + BUILD_BYTES_QUERY * 2 * n)}
    for name, (fp, bp, fbf, fbb, f1, b1) in PASSES.items():
        work[name] = (fp * nff + fbf * nfb + f1 * n, bp * nff + fbb * nfb + b1 * n)

    peaks = machine_peaks(args.threads)
    print(f"command: python -m sph_gym.bench_roofline --radius {args.radius} --threads "
          f"{args.threads} --repeats {args.repeats}  ({os.cpu_count()} cores)")
    print(f"state: {n} fluid particles, {sim.n_boundary} boundary; {nff / n:.1f} fluid and "
          f"{nfb / n:.2f} boundary neighbours per particle; {cand / n:.1f} candidates per "
          "particle in the 3 x 3 cells")
    print(f"machine, {args.threads} thread(s): {peaks['GFLOP/s']:.1f} GFLOP/s (vectorised fused "
          f"multiply-add; {peaks['GFLOP/s plain']:.1f} on one thread without fast-math), "
          f"triad {peaks['cache GB/s']:.1f} GB/s in cache, {peaks['memory GB/s']:.1f} GB/s "
          "from memory")
    print()
    print("| pass | ns / particle | flops / particle | bytes / particle | flops / byte | "
          "GFLOP/s | % of peak flops | GB/s | % of cache bandwidth |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, t in timings.items():
        f, b = work[name]
        print(f"| {name} | {t / n * 1e9:.1f} | {f / n:.0f} | {b / n:.0f} | {f / b:.2f} | "
              f"{f / t / 1e9:.2f} | {100 * f / t / 1e9 / peaks['GFLOP/s']:.1f} | "
              f"{b / t / 1e9:.1f} | {100 * b / t / 1e9 / peaks['cache GB/s']:.0f} |")
    balance = peaks["GFLOP/s"] / peaks["cache GB/s"]
    print()
    print(f"machine balance: {balance:.2f} flops per byte of cache traffic; passes below it "
          "are bound by data movement, above it by arithmetic")


if __name__ == "__main__":
    main()
