"""Benchmark: the reference 2D dam break at several resolutions, beside the peer SPlisHSPlasH.

    python -m sph_gym.bench [--radii 0.025 0.0125 0.00625] [--sim-time T] [--threads N]
                            [--peer-python PATH] [--solver dfsph] [--json out.json]

The scene is the reference dam break of SPlisHSPlasH's ``DamBreakModel_2D.json``: a closed
tank, interior x in [-2, 2] m, y in [0, 4] m; a fluid block x in [-2, -0.5], y in [0, 1.5];
rest density 1000 kg/m^3, viscosity 0.01; DFSPH with 0.1 % density and divergence error,
2 to 100 iterations; CFL time steps of at most 5 ms. A peer particle radius ``r`` is our
particle spacing ``2 r``. The scene is built here with the Python builder
(:func:`reference_scene`).

What is measured (benchmarks/README.md explains every column):

* Numba compile time: a tiny version of the scene is built and stepped once in a fresh
  process whose ``NUMBA_CACHE_DIR`` is an empty temporary folder (cold cache), then again
  in a second process with that now-filled folder (warm cache).
* For each radius, in a fresh process of this module (hidden flag ``--one``, so that its
  peak resident memory, ``ru_maxrss``, belongs to that radius alone): build, one untimed
  warm-up step, then steps until ``T`` simulated seconds have been covered; the wall time
  of each ``Simulation.step()`` call, its dt and its solver iterations are recorded.
* The peer, when a Python with ``pysplishsplash`` is named (``--peer-python`` or the
  environment variable ``SPH_GYM_SPLASH_PYTHON``): the same scene, particle radius and
  simulated time through ``benchmarks/splash_bench.py`` with Akinci boundaries
  (``boundaryHandlingMethod=0``), and at r = 0.00625 also with its default volume-map
  boundaries. ``SPH_GYM_SPLASH_PRELOAD`` (or ``--peer-preload``) sets its ``LD_PRELOAD``.

* PySPH, when a Python with PySPH is named (``--pysph-python`` or the environment variable
  ``SPH_GYM_PYSPH_PYTHON``): PySPH's own 2D dam break example (``dam_break_2d``, WCSPH,
  dx 0.03) through ``benchmarks/pysph_bench.py``, and beside it sph-gym's DFSPH on the same
  tank, column, spacing and gravity (:func:`pysph_scene`), for the same ``--pysph-sim-time``
  simulated seconds, in a second table. ``--pysph-only`` skips everything else.

Both codes run with ``--threads`` threads (``NUMBA_NUM_THREADS`` and ``OMP_NUM_THREADS``).
A run counts as diverged when a fluid particle is faster than 100 m/s, is more than one
particle radius outside the tank, or the simulation raises :class:`SimulationError`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import __version__
from .argtypes import check_threads, int_at_least, positive_float, usable_cores, writable_file
from .scene import Fluid, FluidBlock, Scene, SceneError, Solver, Tank
from .simulation import Simulation, SimulationError

TANK_LO, TANK_HI = (-2.0, 0.0), (2.0, 4.0)
BLOCK_LO, BLOCK_HI = (-2.0, 0.0), (-0.5, 1.5)
DEFAULT_RADII = (0.025, 0.0125, 0.00625)
DEFAULT_SIM_TIME = 1.0  # s
# Below this radius the default simulated time is FINE_SIM_TIME: at r = 0.00625 (14,400
# particles) a step took 20-110 ms on 2 shared cores with dt near 0.1-0.8 ms, and the
# peer with Akinci boundaries needs about 90 wall s per simulated s (it diverges there).
FINE_RADIUS = 0.01  # m
FINE_SIM_TIME = 0.25  # s
PEER_DEFAULT_BOUNDARY_RADII = (0.00625,)  # also run the peer's own default boundary here
COMPILE_PROBE_RADIUS = 0.1  # tiny scene (64 fluid particles) for the compile timing
DIVERGED_SPEED = 100.0  # m/s
BUSY_WARNING = 0.15  # warn when other work used more than this fraction of the CPUs
PEER_AKINCI = 0  # SPlisHSPlasH boundaryHandlingMethod
PEER_BOUNDARY_NAMES = {0: "Akinci 2012", 1: "density maps (Koschier 2017)",
                       2: "volume maps (Bender 2019)", 3: "Nogina 2026"}
OURS_BOUNDARY = "Akinci 2012"
ONE_MARK = "SPH_GYM_BENCH_ONE "
PROBE_MARK = "SPH_GYM_BENCH_COMPILE "
PEER_MARK = "SPLASH_RESULT "
PEER_ENV = "SPH_GYM_SPLASH_PYTHON"
PRELOAD_ENV = "SPH_GYM_SPLASH_PRELOAD"
PEER_DRIVER = Path(__file__).resolve().parents[1] / "benchmarks" / "splash_bench.py"
# PySPH's 2D dam break example, pysph.examples.dam_break_2d (its module constants)
PYSPH_DX = 0.03  # m, the example's particle spacing
PYSPH_TANK = (4.0, 4.0)  # m, width and wall height of its open tank
PYSPH_COLUMN = (1.0, 2.0)  # m, nominal width and height of its water column
# s: the collapse, until just before the front hits the far wall (about 0.68 s). The
# example runs to 2.5 s, but its WCSPH blows up after that impact (speeds of hundreds of
# m/s near 0.9 s) and the process then crashes in its neighbour search.
PYSPH_SIM_TIME = 0.6
PYSPH_MARK = "PYSPH_RESULT "
PYSPH_ENV = "SPH_GYM_PYSPH_PYTHON"
PYSPH_DRIVER = PEER_DRIVER.with_name("pysph_bench.py")


class BenchError(RuntimeError):
    """The benchmark cannot run as asked; the message says what to change."""


def check_scenes(ap: argparse.ArgumentParser, option: str, values, make) -> None:
    """``ap.error`` naming ``option`` and the value unless ``make(value)`` builds a valid
    scene for every value: checked before anything is compiled or run."""
    for value in values:
        try:
            make(value)
        except (BenchError, SceneError) as e:
            ap.error(f"{option} {value!r}: {e}")


# ---- the scene ----------------------------------------------------------------------------
def reference_scene(radius: float, solver: str = "dfsph") -> Scene:
    """The reference dam break at particle spacing ``2 * radius`` (peer radius ``radius``).

    ``cfl`` 0.4 per spacing is SPlisHSPlasH's CFL rule with its ``cflFactor`` 1
    (dt = 0.4 cflFactor 2r / v_max)."""
    if not radius > 0:
        raise BenchError(f"particle radius must be positive, got {radius}")
    return Scene(
        spacing=2.0 * radius,
        end_time=DEFAULT_SIM_TIME,
        gravity=(0.0, -9.81),
        fluid=Fluid(density=1000.0, viscosity=0.01),
        solver=Solver(method=solver, max_density_error=1e-3, max_divergence_error=1e-3,
                      min_iterations=2, max_iterations=100, divergence_solver=True,
                      cfl=0.4, dt_max=5e-3),
        tank=Tank(lo=TANK_LO, hi=TANK_HI, closed_top=True),
        blocks=[FluidBlock(lo=BLOCK_LO, hi=BLOCK_HI)],
    ).validate()


def pysph_scene(solver: str = "dfsph", dx: float = PYSPH_DX) -> Scene:
    """PySPH's 2D dam break (``pysph.examples.dam_break_2d``) for sph-gym, at spacing ``dx``,
    with the solver, fluid and time-step settings of :func:`reference_scene`.

    The tank is PySPH's: 4 m wide, walls 4 m high, open at the top. The fluid side of its
    walls is taken on its innermost layer of wall particles (x = 0, y = 0): PySPH's first
    fluid particles sit one dx from that layer, sph-gym's half a spacing from its wall.
    PySPH's right-wall layer is at x = 4.02 at dx 0.03, so its fluid sees a tank 3.99 m
    wide against 4 m here. PySPH's ``get_2d_block`` puts
    ``int(w / dx) + 1`` particles on each side of the nominal 1 m x 2 m column, slightly
    closer than dx (34 x 67 = 2278 at dx 0.03); here the column holds the same number of
    particles on sph-gym's lattice of spacing dx (1.02 m x 2.01 m), so the fluid mass,
    ``2278 dx^2 rho0``, is the same too."""
    if not dx > 0:
        raise BenchError(f"particle spacing must be positive, got {dx}")
    width, height = (int(side / dx) * dx + dx for side in PYSPH_COLUMN)
    return Scene(
        spacing=dx,
        end_time=PYSPH_SIM_TIME,
        gravity=(0.0, -9.81),
        fluid=Fluid(density=1000.0, viscosity=0.01),
        solver=reference_scene(0.5 * dx, solver).solver,
        tank=Tank(lo=(0.0, 0.0), hi=PYSPH_TANK, closed_top=False),
        blocks=[FluidBlock(lo=(0.0, 0.0), hi=(width, height))],
        # room above the open top for the jet up the far wall (PySPH's domain is unbounded)
        domain_lo=(-0.5, -0.5), domain_hi=(PYSPH_TANK[0] + 0.5, 3.0 * PYSPH_TANK[1]),
    ).validate()


def default_sim_time(radius: float) -> float:
    """Simulated seconds timed at ``radius`` when ``--sim-time`` is not given."""
    return FINE_SIM_TIME if radius < FINE_RADIUS else DEFAULT_SIM_TIME


def peak_rss_mib() -> float:
    """Peak resident memory of this process so far (``ru_maxrss``), MiB."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / 2**20 if sys.platform == "darwin" else rss / 2**10  # bytes / KiB


# ---- in the child processes ---------------------------------------------------------------
def compile_probe(solver: str = "dfsph") -> dict:
    """Build the tiny scene and make one step; the times include any Numba compilation."""
    t0 = time.perf_counter()
    sim = Simulation(reference_scene(COMPILE_PROBE_RADIUS, solver))
    t1 = time.perf_counter()
    sim.step()
    t2 = time.perf_counter()
    return dict(build_s=t1 - t0, first_step_s=t2 - t1, build_and_step_s=t2 - t0,
                n_fluid=sim.n_fluid)


def run_one(radius: float, sim_time: float, solver: str = "dfsph",
            wall_limit: float = math.inf) -> dict:
    """Time the reference scene at ``radius`` for ``sim_time`` simulated seconds, in this
    process. Returns one row of the table (see benchmarks/README.md for the keys)."""
    return run_scene(reference_scene(radius, solver), sim_time, wall_limit)


def run_scene(scene: Scene, sim_time: float, wall_limit: float = math.inf) -> dict:
    """Time ``scene`` for ``sim_time`` simulated seconds, in this process; its particle
    radius is half its spacing, and a fluid particle more than that outside the tank
    (below, beside, or above a closed top) has escaped."""
    import numba

    rss_before = peak_rss_mib()
    radius = 0.5 * scene.spacing
    t0 = time.perf_counter()
    sim = Simulation(scene)
    build_s = time.perf_counter() - t0
    row: dict = dict(code="sph-gym", version=__version__, boundary=OURS_BOUNDARY,
                     solver=scene.solver.method, radius=radius, spacing=scene.spacing,
                     n_fluid=sim.n_fluid, n_boundary=sim.n_boundary,
                     requested_sim_time=sim_time, build_s=build_s,
                     numba_threads=numba.get_num_threads())
    lo = np.asarray(scene.tank.lo) - radius
    hi = np.asarray(scene.tank.hi) + radius
    if not scene.tank.closed_top:
        hi[1] = np.inf
    rho0 = scene.fluid.density
    dts: list[float] = []
    p_it: list[int] = []
    d_it: list[int] = []
    wall: list[float] = []
    max_speed = max_comp = max_solver_err = 0.0
    escaped_max = 0
    error = None
    hit_wall_limit = False
    t_start = time.perf_counter()
    try:
        t0 = time.perf_counter()
        sim.step()
        row["warmup_s"] = time.perf_counter() - t0
        t_begin = sim.time
        while sim.time - t_begin < sim_time - 1e-12:
            if time.perf_counter() - t_start > wall_limit:
                hit_wall_limit = True
                break
            t0 = time.perf_counter()
            info = sim.step()
            wall.append(time.perf_counter() - t0)
            dts.append(info.dt)
            p_it.append(info.pressure_iterations)
            d_it.append(info.divergence_iterations)
            max_speed = max(max_speed, info.max_speed)
            max_solver_err = max(max_solver_err, info.density_error)
            max_comp = max(max_comp, float(np.mean(np.maximum(sim.densities / rho0 - 1.0, 0.0))))
            x = sim.positions
            escaped_max = max(escaped_max, int(np.count_nonzero(np.any((x < lo) | (x > hi),
                                                                        axis=1))))
    except SimulationError as e:
        error = str(e)
    row["threading_layer"] = _threading_layer()
    steps = len(wall)
    covered = float(sum(dts))
    total = float(sum(wall))
    why = []
    if error is not None:
        why.append(error)
    if max_speed > DIVERGED_SPEED:
        why.append(f"speed {max_speed:.0f} m/s")
    if escaped_max:
        why.append(f"{escaped_max} particles escaped")
    row.update(
        steps=steps, sim_time=covered, wall_s=total,
        mean_dt=covered / steps if steps else None,
        ms_per_step=1e3 * total / steps if steps else None,
        median_ms_per_step=1e3 * float(np.median(wall)) if steps else None,
        ns_per_particle_step=1e9 * total / (steps * sim.n_fluid) if steps else None,
        wall_per_sim_s=total / covered if covered > 0 else None,
        mean_pressure_iterations=float(np.mean(p_it)) if steps else None,
        mean_divergence_iterations=float(np.mean(d_it)) if steps else None,
        max_speed=max_speed, escaped_max=escaped_max, max_compression=max_comp,
        max_solver_density_error=max_solver_err,
        stable=not why, diverged_because="; ".join(why) or None,
        stopped_by_wall_limit=hit_wall_limit,
        rss_before_build_mib=rss_before, peak_rss_mib=peak_rss_mib(),
        per_step=dict(dt=dts, pressure_iterations=p_it, divergence_iterations=d_it,
                      wall_ms=[1e3 * w for w in wall]),
    )
    return row


def _threading_layer() -> str | None:
    import numba

    try:
        return numba.threading_layer()
    except ValueError:  # no parallel function has run
        return None


# ---- the parent: subprocesses -----------------------------------------------------------
def _env(threads: int, **extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = str(threads)
    env["OMP_NUM_THREADS"] = str(threads)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    env.update(extra)
    return env


def _last_marked(text: str, mark: str) -> dict | None:
    for line in reversed(text.splitlines()):
        if line.startswith(mark):
            return json.loads(line[len(mark):])
    return None


def _tail(text: str, n: int = 600) -> str:
    text = text.strip()
    return text if len(text) <= n else "..." + text[-n:]


def _run_child(cmd: list[str], env: dict, timeout: float, mark: str) -> tuple[dict | None, str]:
    """Run ``cmd``; returns (the JSON after ``mark``, or None, and an error text)."""
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout,
                           check=False)
    except subprocess.TimeoutExpired:
        return None, f"killed after {timeout:.0f} s (raise --timeout)"
    result = _last_marked(p.stdout, mark)
    if result is None or p.returncode != 0:
        why = f"exit status {p.returncode}" if p.returncode != 0 else "no result line"
        return result, f"{why}: {_tail(p.stderr or p.stdout)}"
    return result, ""


def measure_compile(threads: int, solver: str, cache_dir: str, timeout: float) -> dict:
    """Compile time with a cold and then a warm Numba cache in ``cache_dir`` (empty)."""
    out = {}
    cmd = [sys.executable, "-m", "sph_gym.bench", "--compile-probe", "--solver", solver]
    env = _env(threads, NUMBA_CACHE_DIR=cache_dir)
    for label in ("cold", "warm"):
        t0 = time.perf_counter()
        result, err = _run_child(cmd, env, timeout, PROBE_MARK)
        process_s = time.perf_counter() - t0
        if result is None or err:
            raise BenchError(f"the compile-time probe ({label} cache) failed: {err}")
        result["process_s"] = process_s
        out[label] = result
    return out


def run_ours(radius: float, sim_time: float, solver: str, threads: int, timeout: float,
             cache_dir: str | None, pysph: bool = False) -> dict:
    """One sph-gym run in a fresh process: the reference scene at ``radius``, or, with
    ``pysph``, PySPH's dam break (:func:`pysph_scene`, whose spacing ignores ``radius``)."""
    scene = ["--one-pysph"] if pysph else ["--one", repr(radius)]
    cmd = [sys.executable, "-m", "sph_gym.bench", *scene, "--sim-time", repr(sim_time),
           "--solver", solver, "--wall-limit", repr(max(timeout - 60.0, 1.0))]
    extra = {"NUMBA_CACHE_DIR": cache_dir} if cache_dir else {}
    result, err = _run_child(cmd, _env(threads, **extra), timeout, ONE_MARK)
    if result is None:
        return dict(code="sph-gym", boundary=OURS_BOUNDARY, solver=solver,
                    radius=0.5 * PYSPH_DX if pysph else radius, requested_sim_time=sim_time,
                    stable=False, failed=err)
    return result


def run_peer(python: str, radius: float, sim_time: float, boundary: int | None, threads: int,
             preload: str | None, timeout: float, driver: Path = PEER_DRIVER,
             settings: tuple[str, ...] = ()) -> dict:
    """One peer run through benchmarks/splash_bench.py; ``boundary`` None: the scene's own;
    ``settings``: more ``KEY=VALUE`` overrides of its scene (splash_bench.py's ``--set``),
    named in the row's boundary label."""
    cmd = [python, str(driver), "--radius", repr(radius), "--sim-time", repr(sim_time),
           "--tank", *map(repr, TANK_LO + TANK_HI), "--wall-limit",
           repr(max(timeout - 60.0, 1.0))]
    if boundary is not None:
        cmd += ["--set", f"boundaryHandlingMethod={boundary}"]
    for item in settings:
        cmd += ["--set", item]
    extra = {"LD_PRELOAD": preload} if preload else {}
    result, err = _run_child(cmd, _env(threads, **extra), timeout, PEER_MARK)
    label = PEER_BOUNDARY_NAMES.get(boundary, "scene default") if boundary is not None \
        else "scene default"
    suffix = "".join(f", {item}" for item in settings)
    if result is None or "error" in result:
        return dict(code="SPlisHSPlasH", boundary=label + suffix, radius=radius,
                    requested_sim_time=sim_time, stable=False,
                    failed=err or result.get("error", "failed"))
    method = result.get("boundary_method")
    result["boundary"] = PEER_BOUNDARY_NAMES.get(method, f"method {method}")
    if boundary is None:
        result["boundary"] += " (default)"
    result["boundary"] += suffix
    result["settings"] = list(settings)
    result["requested_sim_time"] = sim_time
    if err:
        result["failed"] = err
    return result


def run_pysph(python: str, sim_time: float, threads: int, timeout: float,
              driver: Path = PYSPH_DRIVER) -> dict:
    """PySPH's own 2D dam break through benchmarks/pysph_bench.py. On one thread it runs
    PySPH's default serial build (as fast as its OpenMP build on one thread), on more its
    OpenMP build with ``OMP_NUM_THREADS`` = ``threads``."""
    cmd = [python, str(driver), "--sim-time", repr(sim_time), "--wall-limit",
           repr(max(timeout - 60.0, 1.0))]
    if threads == 1:
        cmd.append("--no-openmp")
    result, err = _run_child(cmd, _env(threads), timeout, PYSPH_MARK)
    if result is None or "error" in result:
        return dict(code="PySPH", scheme="wcsph", dx=PYSPH_DX, requested_sim_time=sim_time,
                    stable=False, failed=err or result.get("error", "failed"))
    result["requested_sim_time"] = sim_time
    if err:
        result["failed"] = err
    return result


def _resolve_python(flag: str | None, flag_name: str, env: str, package: str,
                    disabled_by: str) -> str | None:
    python = flag or os.environ.get(env) or None
    if python is not None and shutil.which(python) is None and not os.access(python, os.X_OK):
        src = flag_name if flag else f"${env}"
        raise BenchError(f"{src} {python!r} is not an executable: point it at the python of "
                         f"the virtualenv where {package} is installed "
                         f"(see benchmarks/README.md){disabled_by}")
    return python


def resolve_peer(flag: str | None, disabled: bool) -> str | None:
    """The peer's Python: ``--peer-python``, else $SPH_GYM_SPLASH_PYTHON, else none."""
    if disabled:
        return None
    return _resolve_python(flag, "--peer-python", PEER_ENV, "pysplishsplash",
                           ", or pass --no-peer")


def resolve_pysph(flag: str | None) -> str | None:
    """PySPH's Python: ``--pysph-python``, else $SPH_GYM_PYSPH_PYTHON, else none."""
    return _resolve_python(flag, "--pysph-python", PYSPH_ENV, "PySPH", "")


# ---- the table ----------------------------------------------------------------------------
def _f(value, spec: str = ".3g") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, int) and spec == ".3g":
        return str(value)
    return format(value, spec)


def outcome(row: dict) -> str:
    """'stable', or why the run failed or diverged (and where it stopped)."""
    if row.get("failed") and not row.get("steps"):
        return f"FAILED: {row['failed']}"
    parts = []
    if not row.get("stable", False):
        why = row.get("diverged_because") or "unstable"
        parts.append(f"DIVERGED ({why if len(why) <= 160 else why[:157] + '...'})")
    if row.get("stopped_diverged_at") is not None:
        parts.append(f"stopped there, at {row['stopped_diverged_at']:.3g} s")
    if row.get("stopped_by_wall_limit"):
        parts.append(f"stopped by wall limit at {_f(row.get('sim_time'), '.3g')} s")
    if row.get("failed"):
        parts.append(f"warning: {row['failed']}")
    return "; ".join(parts) or "stable"


COLUMNS = ("code", "boundary", "r (m)", "fluid", "bnd", "sim s", "steps", "mean dt (ms)",
           "p-iter", "div-iter", "ms/step", "median ms/step", "ns/particle-step",
           "wall s/sim s", "peer/ours", "peak RSS (MiB)", "max ρ err (%)", "max speed (m/s)",
           "CPUs busy before (%)", "outcome")


def table_rows(rows: list[dict]) -> list[list[str]]:
    """Table cells for ``rows``; a peer row's ``peer/ours`` compares it with our row of
    the same radius (wall seconds per simulated second, peer / ours)."""
    ours = {round(r["radius"], 12): r for r in rows if r.get("code") == "sph-gym"}
    cells = []
    for r in rows:
        ratio = None
        mine = ours.get(round(r["radius"], 12))
        if r.get("code") != "sph-gym" and mine is not None:
            a, b = r.get("wall_per_sim_s"), mine.get("wall_per_sim_s")
            ratio = a / b if a and b else None
        dt = r.get("mean_dt")
        comp = r.get("max_compression")
        nb = r.get("n_boundary")
        busy = r.get("cpu_busy_before")
        cells.append([
            r.get("code", "?"), r.get("boundary", "?"), _f(r.get("radius"), "g"),
            _f(r.get("n_fluid")), "—" if not nb else _f(nb), _f(r.get("sim_time"), ".3g"),
            _f(r.get("steps")), _f(1e3 * dt if dt else None, ".3g"),
            _f(r.get("mean_pressure_iterations"), ".1f"),
            _f(r.get("mean_divergence_iterations"), ".1f"),
            _f(r.get("ms_per_step"), ".3g"), _f(r.get("median_ms_per_step"), ".3g"),
            _f(r.get("ns_per_particle_step"), ".0f"), _f(r.get("wall_per_sim_s"), ".3g"),
            _f(ratio, ".2f"), _f(r.get("peak_rss_mib"), ".0f"),
            _f(100.0 * comp if comp is not None else None, ".3f"),
            _f(r.get("max_speed"), ".3g"),
            _f(100.0 * busy if busy is not None else None, ".0f"), outcome(r),
        ])
    return cells


def format_table(rows: list[dict]) -> str:
    """A markdown table of the benchmark rows."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for cells in table_rows(rows):
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines)


PYSPH_COLUMNS = ("code", "scheme", "dx (m)", "fluid", "bnd", "threads", "sim s", "steps",
                 "mean dt (ms)", "ms/step", "median ms/step", "ns/particle-step",
                 "wall s/sim s", "PySPH/ours", "setup + 1st step (s)", "max ρ err (%)",
                 "max speed (m/s)", "escaped", "CPUs busy before (%)", "outcome")


def pysph_table_rows(rows: list[dict]) -> list[list[str]]:
    """Table cells for the PySPH comparison; ``PySPH/ours`` on the PySPH row is its wall
    seconds per simulated second over sph-gym's (above 1, sph-gym is faster)."""
    mine = next((r for r in rows if r.get("code") == "sph-gym"), {})
    cells = []
    for r in rows:
        ratio = None
        if r.get("code") == "PySPH":
            a, b = r.get("wall_per_sim_s"), mine.get("wall_per_sim_s")
            ratio = a / b if a and b else None
            scheme = str(r.get("scheme", "?")).upper()
            dx = r.get("dx")
            threads = f"{r['omp_threads']} ({'OpenMP' if r.get('openmp') else 'serial'})" \
                if r.get("omp_threads") else "—"
            setup = (r.get("setup_s") or 0.0) + (r.get("first_step_s") or 0.0) \
                if r.get("setup_s") is not None else None
        else:
            scheme = f"{str(r.get('solver', '?')).upper()} (0.1 % ρ err)"
            dx = r.get("spacing")
            threads = _f(r.get("numba_threads"))
            setup = (r.get("build_s") or 0.0) + (r.get("warmup_s") or 0.0) \
                if r.get("build_s") is not None else None
        setup_text = _f(setup, ".2f")
        if r.get("compiled"):
            setup_text += " (compiled)"
        dt = r.get("mean_dt")
        comp = r.get("max_compression")
        busy = r.get("cpu_busy_before")
        cells.append([
            r.get("code", "?"), scheme, _f(dx, "g"), _f(r.get("n_fluid")),
            _f(r.get("n_boundary")), threads, _f(r.get("sim_time"), ".3g"), _f(r.get("steps")),
            _f(1e3 * dt if dt else None, ".3g"), _f(r.get("ms_per_step"), ".3g"),
            _f(r.get("median_ms_per_step"), ".3g"), _f(r.get("ns_per_particle_step"), ".0f"),
            _f(r.get("wall_per_sim_s"), ".3g"), _f(ratio, ".2f"), setup_text,
            _f(100.0 * comp if comp is not None else None, ".3f"),
            _f(r.get("max_speed"), ".3g"), _f(r.get("escaped_max")),
            _f(100.0 * busy if busy is not None else None, ".0f"), outcome(r),
        ])
    return cells


def format_pysph(rows: list[dict], sim_time: float) -> str:
    """The PySPH comparison: a heading that says what differs, and a two-row table."""
    lines = [
        "## Beside PySPH: its 2D dam break example (pysph.examples.dam_break_2d)",
        "",
        f"Same tank ({PYSPH_TANK[0]:g} m x {PYSPH_TANK[1]:g} m, open top), water column "
        f"({PYSPH_COLUMN[0]:g} m x {PYSPH_COLUMN[1]:g} m nominal, the same particle count), "
        f"spacing, gravity and {sim_time:g} simulated s, same threads. The schemes differ: "
        "PySPH runs its example's default, WCSPH (weakly compressible: a stiff equation of "
        "state, the time step set by its artificial sound speed); sph-gym runs DFSPH "
        "(incompressible to 0.1 % density error, CFL time step). Their time steps differ "
        "several-fold, so wall seconds per simulated second is the fair figure; "
        "ns/particle-step counts steps of each code's own size.",
        "",
        "| " + " | ".join(PYSPH_COLUMNS) + " |",
        "|" + "---|" * len(PYSPH_COLUMNS),
    ]
    for cells in pysph_table_rows(rows):
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines)


def linear_cost(rows: list[dict], code: str = "sph-gym", boundary: str | None = None) -> dict:
    """ns per particle-step at the finest radius / at the coarsest (1 = linear cost)."""
    sel = [r for r in rows if r.get("code") == code and r.get("ns_per_particle_step")
           and (boundary is None or r.get("boundary") == boundary)]
    if len(sel) < 2:
        return {}
    fine = min(sel, key=lambda r: r["radius"])
    coarse = max(sel, key=lambda r: r["radius"])
    if fine is coarse:
        return {}
    return dict(code=code, boundary=boundary, fine_radius=fine["radius"],
                coarse_radius=coarse["radius"],
                ratio=fine["ns_per_particle_step"] / coarse["ns_per_particle_step"],
                both_stable=bool(fine.get("stable") and coarse.get("stable")))


def format_linear(check: dict) -> str:
    if not check:
        return ""
    name = check["code"] + (f" ({check['boundary']})" if check.get("boundary") else "")
    note = "" if check["both_stable"] else " (a run diverged: the ratio is not meaningful)"
    return (f"Linear-cost check, {name}: ns/particle-step at r = {check['fine_radius']:g} / "
            f"at r = {check['coarse_radius']:g} = {check['ratio']:.2f}{note}")


def format_compile(compile_times: dict) -> str:
    if not compile_times:
        return "Numba compile time: not measured (--skip-compile-time)."
    c, w = compile_times["cold"], compile_times["warm"]
    return (f"Numba compile time (tiny scene, build + 1 step): cold cache "
            f"{c['build_and_step_s']:.2f} s (whole process {c['process_s']:.2f} s); warm "
            f"cache {w['build_and_step_s']:.2f} s (whole process {w['process_s']:.2f} s).")


def reproduce_command(args: argparse.Namespace, peer_python: str | None,
                      preload: str | None, pysph_python: str | None = None) -> str:
    """The command line that repeats this benchmark, with every setting spelled out."""
    env = []
    if peer_python and not args.peer_python:
        env.append(f"{PEER_ENV}={shlex.quote(peer_python)}")
    if pysph_python and not args.pysph_python:
        env.append(f"{PYSPH_ENV}={shlex.quote(pysph_python)}")
    if preload and not args.peer_preload:
        env.append(f"{PRELOAD_ENV}={shlex.quote(preload)}")
    cmd = ["python", "-m", "sph_gym.bench"]
    if not args.pysph_only:
        cmd += ["--radii", *map(repr, args.radii)]
    if args.sim_time is not None and not args.pysph_only:
        cmd += ["--sim-time", repr(args.sim_time)]
    cmd += ["--threads", str(args.threads), "--solver", args.solver]
    if args.peer_python:
        cmd += ["--peer-python", args.peer_python]
    if args.peer_preload:
        cmd += ["--peer-preload", args.peer_preload]
    if peer_python is None and not args.pysph_only:
        cmd += ["--no-peer"]
    for item in args.peer_set if peer_python is not None else []:
        cmd += ["--peer-set", shlex.quote(item)]
    if args.pysph_python:
        cmd += ["--pysph-python", args.pysph_python]
    if pysph_python is not None:
        cmd += ["--pysph-sim-time", repr(args.pysph_sim_time)]
    if args.pysph_only:
        cmd += ["--pysph-only"]
    if args.skip_compile_time:
        cmd += ["--skip-compile-time"]
    if args.timeout != DEFAULT_TIMEOUT:
        cmd += ["--timeout", repr(args.timeout)]
    if args.json:
        cmd += ["--json", args.json]
    return " ".join(env + [shlex.quote(c) for c in cmd])


def format_report(result: dict) -> str:
    """The whole printed report: header, compile times, table, linear-cost checks."""
    m = result["machine"]
    pysph_rows = result.get("pysph_rows", [])
    busy = ""
    fractions = [r["cpu_busy_before"] for r in result["rows"] + pysph_rows
                 if r.get("cpu_busy_before") is not None]
    if fractions and max(fractions) > BUSY_WARNING:
        busy = (f"\n\nWARNING: other work kept the CPUs busy before some runs (up to "
                f"{100 * max(fractions):.0f} % of all CPU time in the 0.5 s before a run; "
                f"1-min load average {_f(m['load_before'], '.2f')} at the start): timings are "
                "unreliable, parallel loops suffer most; rerun on an idle machine.")
    machine = (f"{m['platform']}, {m['cpus']} CPUs, {result['threads']} threads for both "
               f"codes; solver {result['solver']}")
    if result.get("pysph_only"):
        lines = ["## sph-gym benchmark beside PySPH", "", f"{machine}.{busy}", "",
                 format_compile(result["compile"])]
    else:
        times = ", ".join(f"r = {r}: {t:g} s" for r, t in result["sim_times"].items())
        lines = [
            "## sph-gym benchmark: reference 2D dam break",
            "",
            f"{machine}; simulated time per radius: {times}.{busy}",
            "",
            format_compile(result["compile"]),
            "",
            format_table(result["rows"]),
            "",
        ]
        for check in result["linear_cost"]:
            lines.append(format_linear(check))
        if not any(r.get("code") != "sph-gym" for r in result["rows"]):
            lines.append(f"Peer not run (give --peer-python or set ${PEER_ENV}).")
    if pysph_rows:
        lines += ["", format_pysph(pysph_rows, result["pysph_sim_time"])]
    lines += ["", "Reproduce with:", "", "    " + result["command"]]
    return "\n".join(lines)


# ---- the command --------------------------------------------------------------------------
DEFAULT_TIMEOUT = 3600.0


def cpu_busy(seconds: float = 0.5) -> float | None:
    """Fraction of all CPUs' time spent busy over ``seconds`` (Linux /proc/stat), else None.

    Other work on the machine slows OpenMP-style parallel loops far more than its share:
    a thread that is descheduled holds up every barrier."""
    def sample():
        with open("/proc/stat") as f:
            vals = [float(v) for v in f.readline().split()[1:]]
        return vals[3] + vals[4], sum(vals)  # idle + iowait, total

    try:
        idle0, total0 = sample()
        time.sleep(seconds)
        idle1, total1 = sample()
    except (OSError, ValueError, IndexError):
        return None
    total = total1 - total0
    return 1.0 - (idle1 - idle0) / total if total > 0 else None


def _load() -> float | None:
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m sph_gym.bench",
        description="Benchmark the reference 2D dam break at several particle radii, beside "
                    "the peer SPlisHSPlasH when it is installed, and PySPH's 2D dam break "
                    "beside PySPH when it is (see benchmarks/README.md).")
    ap.add_argument("--radii", type=positive_float, nargs="+", default=list(DEFAULT_RADII),
                    metavar="R", help="peer particle radii r, m; our spacing is 2 r "
                                      "(default: %(default)s)")
    ap.add_argument("--sim-time", type=positive_float, default=None, metavar="T",
                    help=f"simulated seconds timed per radius (default {DEFAULT_SIM_TIME:g} s, "
                         f"{FINE_SIM_TIME:g} s for r < {FINE_RADIUS:g})")
    ap.add_argument("--threads", type=int_at_least(1), default=usable_cores(),
                    help="threads for both codes (default: all cores, %(default)s)")
    ap.add_argument("--solver", choices=("dfsph", "wcsph"), default="dfsph")
    ap.add_argument("--peer-python", default=None, metavar="PATH",
                    help=f"python of the virtualenv with pysplishsplash (default: ${PEER_ENV})")
    ap.add_argument("--peer-preload", default=None, metavar="LIB",
                    help=f"LD_PRELOAD for the peer (default: ${PRELOAD_ENV})")
    ap.add_argument("--no-peer", action="store_true", help="do not run the peer")
    ap.add_argument("--peer-set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a setting of the peer's scene in every peer run (its "
                         "Configuration keys, e.g. cflFactor=0.6 or DFSPH.maxError=0.05; "
                         "repeatable; named in the table)")
    ap.add_argument("--pysph-python", default=None, metavar="PATH",
                    help="python of a virtualenv with PySPH: also run its 2D dam break "
                         f"beside sph-gym on the same geometry (default: ${PYSPH_ENV})")
    ap.add_argument("--pysph-sim-time", type=positive_float, default=PYSPH_SIM_TIME,
                    metavar="T",
                    help="simulated seconds timed in the PySPH comparison "
                         "(default %(default)g)")
    ap.add_argument("--pysph-only", action="store_true",
                    help="run only the PySPH comparison (and the compile-time probe)")
    ap.add_argument("--skip-compile-time", action="store_true",
                    help="do not measure the Numba compile time")
    ap.add_argument("--timeout", type=positive_float, default=DEFAULT_TIMEOUT, metavar="S",
                    help="wall seconds allowed per run (default %(default)g)")
    ap.add_argument("--json", type=writable_file, default=None, metavar="PATH",
                    help="also write every number, per-step records included, to this file")
    # hidden: one measurement in this process, printed as one JSON line
    ap.add_argument("--one", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--one-pysph", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--compile-probe", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--wall-limit", type=float, default=math.inf, help=argparse.SUPPRESS)
    return ap


def run_benchmark(args: argparse.Namespace, log=None) -> dict:
    """Run everything ``args`` asks for; returns the result (what --json writes)."""
    def say(msg):
        if log is not None:
            print(msg, file=log, flush=True)

    for item in args.peer_set:
        key, eq, value = item.partition("=")
        if not eq or not key.strip() or not value.strip():
            raise BenchError(f"--peer-set {item!r}: expected KEY=VALUE, a key of the peer's "
                             "scene (e.g. cflFactor=0.6 or DFSPH.maxError=0.05)")
    peer = resolve_peer(args.peer_python, args.no_peer or args.pysph_only)
    preload = args.peer_preload or os.environ.get(PRELOAD_ENV) or None
    if peer is not None and not PEER_DRIVER.is_file():
        raise BenchError(f"the peer driver {PEER_DRIVER} is missing: run from a checkout of "
                         "sph-gym (it lives in benchmarks/), or pass --no-peer")
    pysph = resolve_pysph(args.pysph_python)
    if args.pysph_only and pysph is None:
        raise BenchError(f"--pysph-only needs PySPH: give --pysph-python or set ${PYSPH_ENV}")
    if pysph is not None and not PYSPH_DRIVER.is_file():
        raise BenchError(f"the PySPH driver {PYSPH_DRIVER} is missing: run from a checkout "
                         f"of sph-gym (it lives in benchmarks/), or unset ${PYSPH_ENV}")
    sim_times = {r: (args.sim_time if args.sim_time is not None else default_sim_time(r))
                 for r in args.radii}
    load_before = _load()
    rows: list[dict] = []
    pysph_rows: list[dict] = []
    compile_times: dict = {}
    cache = tempfile.mkdtemp(prefix="sph_gym_numba_cache_")
    try:
        if not args.skip_compile_time:
            say("compile time: cold then warm Numba cache ...")
            compile_times = measure_compile(args.threads, args.solver, cache, args.timeout)
        for r in [] if args.pysph_only else args.radii:
            t = sim_times[r]
            say(f"r = {r:g}: sph-gym, {t:g} simulated s ...")
            busy = cpu_busy()
            rows.append(run_ours(r, t, args.solver, args.threads, args.timeout,
                                 cache if compile_times else None))
            rows[-1]["cpu_busy_before"] = busy
            if peer is None:
                continue
            boundaries: list[int | None] = [PEER_AKINCI]
            if any(math.isclose(r, x, rel_tol=1e-6) for x in PEER_DEFAULT_BOUNDARY_RADII):
                boundaries.append(None)
            for b in boundaries:
                say(f"r = {r:g}: SPlisHSPlasH, boundary "
                    f"{PEER_BOUNDARY_NAMES.get(b, 'scene default')}, {t:g} simulated s ...")
                busy = cpu_busy()
                rows.append(run_peer(peer, r, t, b, args.threads, preload, args.timeout,
                                     settings=tuple(args.peer_set)))
                rows[-1]["cpu_busy_before"] = busy
        if pysph is not None:
            t = args.pysph_sim_time
            say(f"PySPH's dam break geometry: sph-gym, {t:g} simulated s ...")
            busy = cpu_busy()
            pysph_rows.append(run_ours(0.5 * PYSPH_DX, t, args.solver, args.threads,
                                       args.timeout, cache if compile_times else None,
                                       pysph=True))
            pysph_rows[-1]["cpu_busy_before"] = busy
            say(f"PySPH's dam break: PySPH, {t:g} simulated s ...")
            busy = cpu_busy()
            pysph_rows.append(run_pysph(pysph, t, args.threads, args.timeout))
            pysph_rows[-1]["cpu_busy_before"] = busy
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    checks = [linear_cost(rows)]
    if peer is not None:
        checks.append(linear_cost(rows, "SPlisHSPlasH", PEER_BOUNDARY_NAMES[PEER_AKINCI]))
    result = dict(
        command=reproduce_command(args, peer, preload, pysph), threads=args.threads,
        solver=args.solver, sim_times={repr(r): t for r, t in sim_times.items()},
        machine=dict(platform=platform.platform(), python=platform.python_version(),
                     cpus=os.cpu_count(), load_before=load_before, load_after=_load()),
        compile=compile_times, rows=rows, linear_cost=[c for c in checks if c],
    )
    if pysph is not None:
        result.update(pysph_only=args.pysph_only, pysph_sim_time=args.pysph_sim_time,
                      pysph_rows=pysph_rows)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.compile_probe:
        print(PROBE_MARK + json.dumps(compile_probe(args.solver)), flush=True)
        return 0
    if args.one_pysph:
        t = args.sim_time if args.sim_time is not None else PYSPH_SIM_TIME
        row = run_scene(pysph_scene(args.solver), t, args.wall_limit)
        print(ONE_MARK + json.dumps(row), flush=True)
        return 0
    if args.one is not None:
        t = args.sim_time if args.sim_time is not None else default_sim_time(args.one)
        row = run_one(args.one, t, args.solver, args.wall_limit)
        print(ONE_MARK + json.dumps(row), flush=True)
        return 0
    if args.no_peer and args.peer_python:
        ap.error("--no-peer and --peer-python contradict each other: give one of them")
    if args.pysph_only and args.sim_time is not None:
        ap.error("--sim-time does not apply with --pysph-only (it times the radii): give "
                 "--pysph-sim-time")
    if len(set(args.radii)) < len(args.radii):
        ap.error(f"--radii must not repeat a radius, got {' '.join(map(repr, args.radii))}")
    check_threads(ap, args.threads)
    if not args.pysph_only:
        check_scenes(ap, "--radii", args.radii, lambda r: reference_scene(r, args.solver))
    try:
        result = run_benchmark(args, log=sys.stderr)
    except BenchError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_report(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
