"""Physics validation: sph_gym against analytic solutions and experiment.

Each check is a function that builds a scene, runs it and returns a small dataclass of
measured figures (plus the arrays to plot them); :func:`main` runs a selection of them and
writes a Markdown report with PNG plots::

    python -m sph_gym validate --out validation-report          # fine resolutions, minutes
    python -m sph_gym validate --quick --only hydrostatic_dfsph  # what the tests run

Checks (tolerances are those of the project's validation issue, see ``docs/validation.md``):

* :func:`hydrostatic` -- a tank of fluid at rest (DFSPH or WCSPH): density error, residual
  speed, pressure against ``p = rho0 g (H - y)``, no particle out of the tank.
* :func:`dam_break` -- collapse of a square water column; surge front against the
  experiment of Martin & Moyce (1952), :data:`MARTIN_MOYCE_SQUARE`.
* :func:`wall_volume` -- Akinci volumes of a straight wall against
  :func:`sph_gym.boundary.straight_wall_volume`, and the density of a fluid lattice that
  touches a tank wall before any step (no boundary deficiency).

matplotlib is imported only inside the plotting functions (Agg backend).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .boundary import boundary_volumes, sample_polyline, straight_wall_volume
from .rigid import Body, DelayedOscillation, Oscillation
from .scene import Fluid, FluidBlock, Scene, SceneError, Solid, Solver, Tank, solver_defaults
from .shapes import Box, Circle
from .simulation import Simulation, SimulationError

# ---- tolerances (from the validation issue; never loosen them to make a check pass) ------
DENSITY_ERROR_TOL = {"dfsph": 1e-3, "wcsph": 1e-2}  # mean compression after settling
PRESSURE_TOL = 0.05  # max relative error of per-row mean pressure, below the top 3 rows
REST_SPEED_TOL = 0.01  # max speed / sqrt(2 g H) for "at rest"
REST_SPEED_METHODS = ("dfsph",)  # the issue asks "at rest" of DFSPH; WCSPH's is reported
FRONT_TOL = 0.10  # max relative error of the surge front Z at the experimental T <= 3
WAVE_PERIOD_TOL = 0.02  # standing wave: period against linear theory
VORTEX_KEEP_TOL = 0.5  # cell vortex: least amplitude over the viscous decay's, over 1 s
VORTEX_SAMPLE = 0.05  # s, cell vortex: time between samples of the cell's amplitude
DROP_AXIS_TOL = 0.05  # elliptical drop: largest relative error of either semi-axis
DROP_SAMPLES = 40  # elliptical drop: samples of the semi-axes over the run
# free slip: the speed a gliding slab's middle loses to the floor, over what a no-slip
# floor (Stokes' first problem at the fluid's viscosity) would take in the same time
SLIP_DRAG_TOL = 0.01
SLIP_SAMPLE = 0.05  # s, free slip: time between samples of the slab's momentum
# no slip (the wall viscosity at the fluid's): the speed the slab loses against Stokes'
NO_SLIP_TOL = 0.1
# channel flow: largest error of the row-mean velocity profile over the samples, as a
# fraction of the steady surface speed
CHANNEL_TOL = 0.05
CHANNEL_SAMPLES = (0.5, 1.0, 2.0, 4.0)  # sample times, in units of the slowest mode's time
CYLINDER_TOL = 0.1  # oscillating cylinder: largest error of the first harmonic, of U0
CYLINDER_SAMPLES = 40  # per period
SLOT_CONTRACTION = math.pi / (math.pi + 2.0)  # a jet from a slot in a wall (Kirchhoff)
DISCHARGE_TOL = 0.05  # torricelli: discharge coefficient against SLOT_CONTRACTION, relative
WALL_VOLUME_TOL = 1e-12  # relative, interior particles of a straight wall
WALL_DENSITY_TOL = 5e-3  # |rho/rho0 - 1| of the first fluid row next to a wall
AVERAGE_WINDOW = 0.2  # hydrostatic: the end fraction whose mean pressure, median speed are judged
ENERGY_FROM = 0.1  # hydrostatic: energy growth counted from this fraction of the run on

# ---- experimental data ------------------------------------------------------------------
#: Martin & Moyce (1952), "Part IV. An experimental study of the collapse of liquid columns
#: on a rigid horizontal plane", Phil. Trans. R. Soc. Lond. A 244(882), 312-324,
#: doi:10.1098/rsta.1952.0006. Two-dimensional collapse of a square column (height = width
#: = a, n^2 = 1, a = 2.25 in) against a wall: surge front Z = z/a against
#: T = n t sqrt(g/a) (= t sqrt(g/a) for n = 1; Martin & Moyce's scaling, in which the
#: shallow-water (Ritter) front is Z = 1 + 2T for every n; Koshizuka & Oka 1996 use the
#: same scaling for their n^2 = 2 column, which is where ``t sqrt(2 g / a)`` comes from).
#: The Z values are Martin & Moyce's fixed stations (steps of 0.25 in, then 0.5 in, at
#: a = 2.25 in); the times were digitised from their figure by others: the values below
#: are those tabulated in the validation data of JAX-SPH (Toshev et al. 2024,
#: arXiv:2403.04750; repository tumaer/jax-sph, validation/ref/dambreak_data.py);
#: TrixiParticles.jl
#: (validation/dam_break_2d/exp_surge_front.csv) holds an independent digitisation of the
#: first ten points that agrees with them to 0.01.
#: Columns: T, Z.
MARTIN_MOYCE_SQUARE = np.array([
    [0.43, 1.11], [0.62, 1.22], [0.80, 1.44], [0.97, 1.67], [1.14, 1.89],
    [1.29, 2.11], [1.45, 2.33], [1.62, 2.56], [1.76, 2.78], [1.93, 3.00],
    [2.07, 3.22], [2.24, 3.44], [2.40, 3.67], [2.54, 3.89], [2.71, 4.11],
    [2.87, 4.33], [3.04, 4.56], [3.21, 4.78], [3.29, 4.89], [3.32, 5.00],
])

#: Resolutions of ``--quick`` (the test suite's) and of the default run.
QUICK = {
    "hydrostatic_dfsph": dict(method="dfsph", spacing=0.025, settle_time=4.0, dt_max=1e-3,
                              gravity_ramp=1.0),
    "hydrostatic_wcsph": dict(method="wcsph", spacing=0.025, settle_time=4.0, gravity_ramp=2.0),
    "dam_break": dict(spacing=0.0125),
    "standing_wave": dict(spacing=0.02),
    "cell_vortex": dict(spacing=0.02),
    "elliptical_drop": dict(spacing=0.0125),
    "free_slip": dict(spacing=0.025),
    "no_slip": dict(spacing=0.025),
    "oscillating_cylinder": dict(spacing=0.02),
    "channel_flow": dict(spacing=0.0125),
    "couette_flow": dict(spacing=0.0125),
    "lid_driven_cavity": dict(spacing=0.0125),
    "wall_volume": dict(spacing=0.025),
    "torricelli": dict(spacing=0.02),
    # coupling (sph_gym.validation_coupling): 20 particles across the 0.1 m floating body
    **{f"archimedes_{shape}_{ratio:g}": dict(shape=shape, ratio=ratio, spacing=0.005,
                                             settle_time=3.0)
       for shape in ("box", "circle") for ratio in (0.3, 0.7)},
    "momentum": dict(spacing=0.025),
    "resting": dict(spacing=0.025, t_end=2.0),
    "crowd": dict(spacing=0.025, t_end=5.0),
}
FULL = {
    "hydrostatic_dfsph": dict(method="dfsph", spacing=0.0125, settle_time=6.0, dt_max=5e-4,
                              gravity_ramp=2.0),
    "hydrostatic_wcsph": dict(method="wcsph", spacing=0.0125, settle_time=6.0, gravity_ramp=3.0),
    "dam_break": dict(spacing=0.00625),
    "standing_wave": dict(spacing=0.01, settle_time=6.0, dt_max=5e-4),
    "cell_vortex": dict(spacing=0.01, settle_time=6.0, dt_max=5e-4),
    "elliptical_drop": dict(spacing=0.00625),
    "free_slip": dict(spacing=0.01),
    "no_slip": dict(spacing=0.01),
    "oscillating_cylinder": dict(spacing=0.01),
    "channel_flow": dict(spacing=0.00625),
    "couette_flow": dict(spacing=0.00625),
    "lid_driven_cavity": dict(spacing=0.01),
    "wall_volume": dict(spacing=0.0125),
    "torricelli": dict(spacing=0.005),
    **{f"archimedes_{shape}_{ratio:g}": dict(shape=shape, ratio=ratio, spacing=0.0025,
                                             settle_time=4.0)
       for shape in ("box", "circle") for ratio in (0.3, 0.7)},
    "momentum": dict(spacing=0.0125),
    "resting": dict(spacing=0.0125, t_end=3.0),
    "crowd": dict(spacing=0.0125, t_end=20.0),
}


def _g(scene: Scene) -> float:
    return float(np.hypot(*scene.gravity))


def _densities_now(sim: Simulation) -> np.ndarray:
    """rho / rho0 at the current positions. ``step()`` recomputes neighbours and densities
    first, so this does not change the dynamics of a run that continues."""
    sim._find_neighbors()
    sim._densities()
    return sim.densities / sim.rho0


@dataclass
class Measure:
    """One row of the report: a measured figure against its reference and tolerance."""

    quantity: str
    value: float
    reference: str
    tolerance: str
    passed: bool | None  # None: reported, not judged
    unit: str = ""

    def __post_init__(self) -> None:
        # a comparison of numpy figures gives numpy's bool, which ``is False`` never is:
        # a failed figure would have counted as passed
        if self.passed is not None:
            self.passed = bool(self.passed)

    def value_text(self) -> str:
        if isinstance(self.value, (bool, np.bool_)):
            return "yes" if self.value else "no"
        if self.value is None or math.isnan(self.value):
            return "n/a"
        if math.isinf(self.value):
            return "never" if self.value > 0 else "-inf"
        return f"{self.value:.4g}{(' ' + self.unit) if self.unit else ''}"


# ============================================================================ hydrostatic
@dataclass
class HydrostaticResult:
    """Figures of :func:`hydrostatic` (NaN where the run diverged: see ``error``)."""

    method: str
    spacing: float
    width: float
    depth: float
    settle_time: float
    n_fluid: int
    gravity_ramp: float = 0.0
    steps: int = 0
    wall_seconds: float = 0.0
    density_error: float = math.nan  # mean max(rho/rho0 - 1, 0), all fluid particles
    max_density_ratio: float = math.nan
    max_speed: float = math.nan  # m/s
    # median over the last AVERAGE_WINDOW of the run of each step's largest speed, m/s: the
    # figure the at-rest check judges (the last step's alone is a snapshot of the jitter)
    late_max_speed: float = math.nan
    mean_speed: float = math.nan
    speed_scale: float = math.nan  # sqrt(2 g H), m/s
    pressure_max_rel_error: float = math.nan  # over rows below the top 3 spacings
    pressure_mean_rel_error: float = math.nan
    pressure_avg_max_rel_error: float = math.nan  # same, pressure averaged over the end
    n_rows: int = 0
    escaped: int = -1  # fluid particles outside the tank interior
    surface_height: float = math.nan  # max y + dx/2, m
    error: str | None = None  # SimulationError message if the run diverged
    # arrays for plots
    y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pressure: np.ndarray = field(default_factory=lambda: np.zeros(0))
    row_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    row_pressure: np.ndarray = field(default_factory=lambda: np.zeros(0))
    row_analytic: np.ndarray = field(default_factory=lambda: np.zeros(0))
    row_pressure_avg: np.ndarray = field(default_factory=lambda: np.zeros(0))
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_max_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    boundary_pressure: str = ""
    viscosity: float = math.nan  # m^2/s
    # mechanical energy per unit mass after each step, J/kg: mean kinetic energy plus
    # g times the rise of the mean height since the start
    energy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # the most the energy rose above its value at ENERGY_FROM of the run, over g H
    energy_growth: float = math.nan

    @property
    def name(self) -> str:
        return f"hydrostatic_{self.method}"

    def measures(self) -> list[Measure]:
        tol_rho = DENSITY_ERROR_TOL[self.method]
        judge_speed = self.method in REST_SPEED_METHODS
        # The pressure is judged time-averaged for both solvers. WCSPH's equation-of-state
        # pressure carries acoustic noise (a 0.1 % density fluctuation is ~40 % of the mean
        # pressure at c_s = 31 m/s); DFSPH's rows carry an even-odd pattern that moves with
        # the solves' state from step to step (docs/validation.md, known open items), so
        # that its last step alone read 3.9 % to 8.0 % in runs of 3.5 to 5 s.
        ok = self.error is None
        window = f"{100 * AVERAGE_WINDOW:g} %"
        return [
            Measure("density error (mean compression)", 100 * self.density_error, "0 %",
                    f"< {100 * tol_rho:g} %", ok and self.density_error < tol_rho, "%"),
            Measure(f"max speed / sqrt(2 g H), median over the last {window} of the run",
                    self.late_max_speed / self.speed_scale, "0",
                    f"< {REST_SPEED_TOL:g}" if judge_speed else "reported",
                    (ok and self.late_max_speed < REST_SPEED_TOL * self.speed_scale)
                    if judge_speed else None),
            Measure("max speed / sqrt(2 g H), last step", self.max_speed / self.speed_scale,
                    "0", "reported", None),
            Measure("mean speed", self.mean_speed, "0", "reported", None, "m/s"),
            Measure("pressure, max row error (below top 3 rows), last step",
                    100 * self.pressure_max_rel_error, "rho0 g (H - y)", "reported", None, "%"),
            Measure("pressure, mean row error", 100 * self.pressure_mean_rel_error,
                    "rho0 g (H - y)", "reported", None, "%"),
            Measure(f"pressure averaged over the last {window} of the run, max row error",
                    100 * self.pressure_avg_max_rel_error, "rho0 g (H - y)",
                    f"< {100 * PRESSURE_TOL:g} %",
                    ok and self.pressure_avg_max_rel_error < PRESSURE_TOL, "%"),
            Measure("particles outside the tank",
                    float(self.escaped) if self.escaped >= 0 else math.nan, "0", "0",
                    ok and self.escaped == 0),
            Measure("free-surface height", self.surface_height, f"{self.depth:g} m",
                    "reported", None, "m"),
        ]


@contextmanager
def checked(sim: Simulation, res):
    """The run of a check inside the block: a divergence is kept in ``res.error`` (the
    check then fails with it) instead of raised; ``res.wall_seconds`` and ``res.steps``
    are set either way."""
    t0 = time.perf_counter()
    try:
        yield
    except SimulationError as e:
        res.error = str(e)
    res.wall_seconds = time.perf_counter() - t0
    res.steps = sim.step_count


def run_checked(sim: Simulation, t_end: float, callback, res) -> None:
    """``sim.run(t_end, callback)`` for a check, :func:`checked`."""
    with checked(sim, res):
        sim.run(t_end, callback=callback)


def hydrostatic(method: str = "dfsph", spacing: float = 0.025, width: float = 1.0,
                depth: float = 0.5, settle_time: float = 1.0, dt_max: float | None = None,
                gravity_ramp: float = 0.0, max_density_error: float | None = None,
                boundary_pressure: str | None = None, viscosity: float | None = None,
                jacobi_weight: float | None = None, solver: dict | None = None
                ) -> HydrostaticResult:
    """Fluid at rest in a closed tank of interior ``[0, width] x [0, 1.5 depth]``, filled to
    ``depth``, run for ``settle_time`` seconds from a lattice at rest.

    Measured at the end: density error (mean of max(rho/rho0 - 1, 0) over all fluid
    particles, densities at the final positions), max and mean speed, pressure against
    ``rho0 g (H - y)`` (H = ``depth``, the fluid block's top) as the relative error of
    the mean pressure of each row (bins of one spacing in y) of the particles below
    ``H - 3 spacing``, and the number of fluid particles outside the tank interior.
    ``gravity_ramp`` (s, default off) is the scene's smooth switch-on of gravity;
    ``boundary_pressure``, ``jacobi_weight`` and ``viscosity`` (default: the scene's
    defaults) are the solver's and the fluid's settings; ``solver`` sets any other
    :class:`sph_gym.scene.Solver` fields. The mechanical energy is recorded
    after every step; a fluid at rest must not gain any (``energy_growth``)."""
    if method not in DENSITY_ERROR_TOL:
        raise ValueError(f"method must be one of {list(DENSITY_ERROR_TOL)}, got {method!r}")
    settings = solver
    solver = Solver(method=method, **(settings or {}))
    if boundary_pressure is not None:
        solver.boundary_pressure = boundary_pressure
    if jacobi_weight is not None:
        solver.jacobi_weight = float(jacobi_weight)
    if dt_max is not None:
        solver.dt_max = float(dt_max)
    if max_density_error is not None:
        solver.max_density_error = float(max_density_error)
    tank = Tank(lo=(0.0, 0.0), hi=(width, 1.5 * depth))
    scene = Scene(spacing=spacing, end_time=settle_time, tank=tank, solver=solver,
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(width, depth))])
    if gravity_ramp > 0.0:
        scene.gravity_ramp = float(gravity_ramp)
    if viscosity is not None:
        scene.fluid.viscosity = float(viscosity)
    sim = Simulation(scene)
    g = _g(scene)
    res = HydrostaticResult(method=method, spacing=spacing, width=width, depth=depth,
                            settle_time=settle_time, n_fluid=sim.n_fluid,
                            gravity_ramp=gravity_ramp, speed_scale=math.sqrt(2.0 * g * depth),
                            boundary_pressure=solver.boundary_pressure,
                            viscosity=float(scene.fluid.viscosity))
    # time average of each particle's pressure over the last ``AVERAGE_WINDOW`` of the run
    t_avg = (1.0 - AVERAGE_WINDOW) * settle_time
    p_sum = np.zeros(sim.n_fluid)
    w_sum = [0.0]
    y0 = float(np.mean(sim.x[:, 1]))
    energy = []

    def accumulate(s: Simulation, info) -> None:
        energy.append(0.5 * float(np.mean(np.einsum("ij,ij->i", s.v, s.v)))
                      + g * (float(np.mean(s.x[:, 1])) - y0))
        if s.time > t_avg:
            p_sum[:] += info.dt * s.pressures
            w_sum[0] += info.dt

    t0 = time.perf_counter()
    try:
        infos = sim.run(settle_time, callback=accumulate)
    except SimulationError as e:
        res.error = str(e)
        res.steps = sim.step_count
        res.wall_seconds = time.perf_counter() - t0
        return res
    res.wall_seconds = time.perf_counter() - t0
    res.steps = sim.step_count
    res.time = np.array([i.time for i in infos])
    res.step_max_speed = np.array([i.max_speed for i in infos])
    late = res.time >= (1.0 - AVERAGE_WINDOW) * settle_time
    if late.any():
        res.late_max_speed = float(np.median(res.step_max_speed[late]))
    res.energy = np.array(energy)
    start = int(np.searchsorted(res.time, ENERGY_FROM * settle_time))
    if start < len(energy):
        res.energy_growth = float(np.max(res.energy[start:]) - res.energy[start]) / (g * depth)

    x = sim.positions.copy()
    speed = np.hypot(*sim.velocities.T)
    p = sim.pressures.copy()
    rho = _densities_now(sim)
    res.density_error = float(np.mean(np.maximum(rho - 1.0, 0.0)))
    res.max_density_ratio = float(rho.max())
    res.max_speed = float(speed.max())
    res.mean_speed = float(speed.mean())
    lo, hi = np.asarray(tank.lo), np.asarray(tank.hi)
    res.escaped = int(np.sum(np.any((x < lo) | (x > hi), axis=1)))
    res.surface_height = float(x[:, 1].max() + 0.5 * spacing)

    H = depth
    rho0 = sim.rho0
    below = x[:, 1] < H - 3.0 * spacing
    row = np.floor((x[below, 1] - lo[1]) / spacing).astype(np.int64)
    yb, pb = x[below, 1], p[below]
    ry, rp, ra = [], [], []
    for k in np.unique(row):
        m = row == k
        ymean = float(yb[m].mean())
        ry.append(ymean)
        rp.append(float(pb[m].mean()))
        ra.append(rho0 * g * (H - ymean))
    res.row_y, res.row_pressure, res.row_analytic = np.array(ry), np.array(rp), np.array(ra)
    rel = np.abs(res.row_pressure - res.row_analytic) / res.row_analytic
    res.n_rows = len(rel)
    res.pressure_max_rel_error = float(rel.max()) if len(rel) else math.nan
    res.pressure_mean_rel_error = float(rel.mean()) if len(rel) else math.nan
    res.y, res.pressure = x[:, 1], p
    if w_sum[0] > 0.0:
        pa = (p_sum / w_sum[0])[below]
        res.row_pressure_avg = np.array([float(pa[row == k].mean()) for k in np.unique(row)])
        rel_avg = np.abs(res.row_pressure_avg - res.row_analytic) / res.row_analytic
        res.pressure_avg_max_rel_error = float(rel_avg.max()) if len(rel_avg) else math.nan
    return res


def plot_hydrostatic(res: HydrostaticResult, path: Path) -> None:
    """Pressure against depth: every particle, the row means and ``rho0 g (H - y)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    H = res.depth
    if len(res.y):
        ax.plot(H - res.y, res.pressure / 1e3, ".", ms=2, color="0.7", label="particles")
        ax.plot(H - res.row_y, res.row_pressure / 1e3, "o", ms=4, color="C0",
                label="row means (below top 3 rows)")
        if len(res.row_pressure_avg):
            ax.plot(H - res.row_y, res.row_pressure_avg / 1e3, "s", ms=3, color="C1",
                    label=f"row means, averaged over the last {100 * AVERAGE_WINDOW:g} %")
    d = np.linspace(0.0, H, 50)
    ax.plot(d, 1000.0 * 9.81 * d / 1e3, "k-", lw=1, label=r"$\rho_0 g (H - y)$")
    ax.axvline(3 * res.spacing, color="0.5", ls=":", lw=1)
    ax.set_xlabel("depth H - y (m)")
    ax.set_ylabel("pressure (kPa)")
    title = f"hydrostatic {res.method.upper()}, dx = {res.spacing:g} m, t = {res.settle_time:g} s"
    if res.error:
        title += " (diverged)"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ============================================================================== dam break
@dataclass
class DamBreakResult:
    """Figures of :func:`dam_break` (NaN where the run diverged: see ``error``)."""

    spacing: float
    column: float  # a, m
    tank_length: float
    method: str
    n_fluid: int
    t_end: float
    t_max_compare: float  # T up to which the front is compared
    steps: int = 0
    wall_seconds: float = 0.0
    max_rel_error: float = math.nan
    mean_rel_error: float = math.nan
    wall_hit_T: float = math.inf  # T when the front came within 2 dx of the far wall
    error: str | None = None
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s
    x_front: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m
    T: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    T_exp: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Z_exp: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Z_sim: np.ndarray = field(default_factory=lambda: np.zeros(0))  # at T_exp
    rel_error: np.ndarray = field(default_factory=lambda: np.zeros(0))

    name = "dam_break"

    def measures(self) -> list[Measure]:
        ok = self.error is None and self.wall_hit_T > self.t_max_compare
        return [
            Measure(f"surge front Z, max rel. error (T <= {self.t_max_compare:g})",
                    100 * self.max_rel_error, "Martin & Moyce 1952, n = 1",
                    f"< {100 * FRONT_TOL:g} %", ok and self.max_rel_error < FRONT_TOL, "%"),
            Measure("surge front Z, mean rel. error", 100 * self.mean_rel_error,
                    "Martin & Moyce 1952, n = 1", "reported", None, "%"),
            Measure("front reached the far wall at T", self.wall_hit_T,
                    f"> {self.t_max_compare:g}", f"> {self.t_max_compare:g}",
                    self.error is None and self.wall_hit_T > self.t_max_compare),
        ]


def surge_front(x: np.ndarray, spacing: float, h: float, floor: float = 0.0,
                min_neighbors: int = 1, candidates: int = 64) -> float:
    """Largest x of the fluid on the floor: the particles with ``y < floor + 2 spacing``
    that have at least ``min_neighbors`` other fluid particles within ``h`` (a lone splash
    does not count), plus half a spacing (the particle's own extent, so that a lattice
    column of width a has its front at a). NaN if there is none."""
    band = np.nonzero(x[:, 1] < floor + 2.0 * spacing)[0]
    if len(band) == 0:
        return math.nan
    order = band[np.argsort(-x[band, 0], kind="stable")]
    start = 0
    while start < len(order):
        cand = order[start:start + candidates]
        d2 = np.sum((x[cand, None, :] - x[None, :, :]) ** 2, axis=-1)
        count = np.sum(d2 < h * h, axis=1) - 1  # minus itself
        ok = np.nonzero(count >= min_neighbors)[0]
        if len(ok):
            return float(x[cand[ok[0]], 0] + 0.5 * spacing)
        start += candidates
    return math.nan


def dam_break(spacing: float = 0.0125, t_end: float | None = None, column: float = 0.5,
              tank_length: float | None = None, method: str = "dfsph",
              t_max_compare: float = 3.0, boundary_friction: float = 0.0) -> DamBreakResult:
    """Collapse of a square water column (width = height = ``column`` = a) against the
    left wall of a closed tank ``[0, tank_length] x [0, 2a]`` (default length 8a: even the
    shallow-water bound Z = 1 + 2T, an upper bound of the front, stays clear of the far wall
    up to T = 3.5; the experiment's front is at Z = 4.5 at T = 3).

    The surge front (:func:`surge_front`) is recorded after every step and compared, as
    ``Z = x_front / a`` against ``T = t sqrt(g / a)`` (Martin & Moyce's ``n t sqrt(g/a)``
    with n = 1), with :data:`MARTIN_MOYCE_SQUARE` at the experimental T up to
    ``t_max_compare``, interpolating the simulated curve. ``t_end`` (s) defaults to the
    time of the last experimental point."""
    a = float(column)
    L = 8.0 * a if tank_length is None else float(tank_length)
    tank = Tank(lo=(0.0, 0.0), hi=(L, 2.0 * a))
    scene = Scene(spacing=spacing, tank=tank, solver=Solver(method=method),
                  fluid=Fluid(boundary_friction=boundary_friction),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(a, a))])
    g = _g(scene)
    tscale = math.sqrt(a / g)  # T = t / tscale
    if t_end is None:
        t_end = float(MARTIN_MOYCE_SQUARE[-1, 0]) * tscale * 1.02
    scene.end_time = t_end
    sim = Simulation(scene)
    res = DamBreakResult(spacing=spacing, column=a, tank_length=L, method=method,
                         n_fluid=sim.n_fluid, t_end=t_end, t_max_compare=t_max_compare)
    times = [0.0]
    fronts = [surge_front(sim.positions, spacing, sim.h)]

    def record(s: Simulation, info) -> None:
        times.append(s.time)
        fronts.append(surge_front(s.positions, spacing, s.h))

    run_checked(sim, t_end, record, res)
    res.time = np.array(times)
    res.x_front = np.array(fronts)
    res.T = res.time / tscale
    res.Z = res.x_front / a
    near = np.nonzero(res.x_front >= L - 2.0 * spacing)[0]
    res.wall_hit_T = float(res.T[near[0]]) if len(near) else math.inf

    exp = MARTIN_MOYCE_SQUARE[MARTIN_MOYCE_SQUARE[:, 0] <= t_max_compare + 1e-12]
    res.T_exp, res.Z_exp = exp[:, 0], exp[:, 1]
    if res.error is None and res.T[-1] >= res.T_exp[-1]:
        res.Z_sim = np.interp(res.T_exp, res.T, res.Z)
        res.rel_error = np.abs(res.Z_sim - res.Z_exp) / res.Z_exp
        res.max_rel_error = float(res.rel_error.max())
        res.mean_rel_error = float(res.rel_error.mean())
    elif res.error is None:
        res.error = (f"the run ended at T = {res.T[-1]:.3g}, before the last experimental "
                     f"point compared (T = {res.T_exp[-1]:.3g}): give a longer t_end")
    return res


def plot_dam_break(res: DamBreakResult, path: Path) -> None:
    """Z against T, simulated curve and Martin & Moyce's points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(res.T, res.Z, "-", color="C0", label=f"sph_gym {res.method.upper()}, "
            f"a/dx = {res.column / res.spacing:g}")
    ax.plot(MARTIN_MOYCE_SQUARE[:, 0], MARTIN_MOYCE_SQUARE[:, 1], "k^", ms=5,
            label="Martin & Moyce 1952, n = 1")
    Tl = np.linspace(0.0, 3.5, 20)
    ax.plot(Tl, 1.0 + 2.0 * Tl, ":", color="0.5", lw=1, label="shallow water (Ritter) 1 + 2T")
    ax.axvline(res.t_max_compare, color="0.6", ls="--", lw=0.8)
    ax.set_xlim(0.0, 3.5)
    ax.set_ylim(0.8, 6.0)
    ax.set_xlabel(r"$T = t\,\sqrt{g/a}$")
    ax.set_ylabel(r"$Z = x_{front}/a$")
    ax.set_title("dam break, surge front" + (" (diverged)" if res.error else ""), fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ========================================================================== standing wave
@dataclass
class StandingWaveResult:
    """Figures of :func:`standing_wave` (NaN where the run diverged: see ``error``)."""

    method: str
    spacing: float
    length: float  # L, m
    depth: float  # H, m
    amplitude: float  # A, m
    settle_time: float
    n_fluid: int = 0
    steps: int = 0
    wall_seconds: float = 0.0
    error: str | None = None
    period_linear: float = math.nan  # s, 2 pi / omega, omega^2 = g k tanh(k H)
    period: float = math.nan  # s, measured
    period_rel_error: float = math.nan
    half_periods: int = 0  # zero-crossing intervals while the swings last (_wave_period)
    damping: float = math.nan  # 1/s, decay rate of the amplitude, measured
    damping_viscous: float = math.nan  # 1/s, 2 nu k^2
    settled_max_speed: float = math.nan  # m/s, before the wave is started
    wave_speed: float = math.nan  # m/s, the largest speed of the imposed wave
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s, from the start
    signal: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m, mean(y cos k x)

    name = "standing_wave"

    def measures(self) -> list[Measure]:
        ok = self.error is None and self.half_periods >= 4
        return [
            Measure("period, rel. error against linear theory", 100 * self.period_rel_error,
                    f"{self.period_linear:.4g} s (omega^2 = g k tanh k H)",
                    f"within {100 * WAVE_PERIOD_TOL:g} %",
                    ok and abs(self.period_rel_error) <= WAVE_PERIOD_TOL, "%"),
            Measure("period", self.period, "", "reported", None, "s"),
            Measure("amplitude decay rate", self.damping,
                    f"{self.damping_viscous:.3g} 1/s (2 nu k^2, viscous)", "reported", None,
                    "1/s"),
            Measure("fluid's largest speed before the wave / the wave's",
                    self.settled_max_speed / self.wave_speed, "0", "reported", None),
        ]


def _wave_tank(spacing: float, length: float, depth: float, dt_max: float | None,
               solver: dict | None, method: str | None = None) -> Scene:
    """The closed tank ``[0, L] x [0, 1.5 H]`` filled to ``H`` of :func:`standing_wave` and
    :func:`cell_vortex`, gravity ramped over 1 s; ``dt_max`` (unless None) over the
    ``solver`` fields."""
    settings = dict(solver or {})
    if dt_max is not None:
        settings["dt_max"] = dt_max
    if method is not None:
        settings["method"] = method
    return Scene(spacing=spacing, tank=Tank(lo=(0.0, 0.0), hi=(length, 1.5 * depth)),
                 solver=Solver(**settings), blocks=[FluidBlock(lo=(0.0, 0.0), hi=(length, depth))],
                 gravity_ramp=1.0)


def standing_wave(spacing: float = 0.02, method: str = "dfsph", length: float = 1.0,
                  depth: float = 0.5, amplitude: float = 0.02, settle_time: float = 3.0,
                  periods: float = 4.5, dt_max: float | None = 1e-3,
                  solver: dict | None = None) -> StandingWaveResult:
    """The first sloshing mode of a closed tank ``[0, L] x [0, 1.5 H]`` filled to ``H``,
    against linear wave theory: ``eta = A cos(k x) sin(omega t)``, ``k = pi / L``,
    ``omega^2 = g k tanh(k H)``.

    The tank settles first (gravity ramped over 1 s, ``settle_time`` s in all). Then every
    fluid particle is given the mode's velocity at the moment the surface is flat,
    ``u = (A g k / omega) cosh(k y) / cosh(k H) sin(k x)``, ``v = -(A g k / omega)
    sinh(k y) / cosh(k H) cos(k x)`` (y from the floor), and the run goes on for
    ``periods`` linear periods. The signal is the mode's moment of the fluid,
    ``mean(y cos k x)`` over the particles, after every step. The period is the mean
    time from each of its zero crossings to the next but one, while the oscillation is
    at least a quarter of its first swing. The decay rate is fitted to the logarithm of
    the swings; linear theory with viscosity ``nu`` (free-slip walls) gives
    ``2 nu k^2``. ``dt_max`` defaults to 1 ms, as for the DFSPH hydrostatic tank, which
    does not settle at the default 5 ms (docs/validation.md). ``solver`` sets any other
    :class:`sph_gym.scene.Solver` fields, e.g. ``{"pressure_gradient": "corrected"}``."""
    L, H, A = float(length), float(depth), float(amplitude)
    scene = _wave_tank(spacing, L, H, dt_max, solver, method)
    g = _g(scene)
    k = math.pi / L
    omega = math.sqrt(g * k * math.tanh(k * H))
    sim = Simulation(scene)
    res = StandingWaveResult(method=method, spacing=spacing, length=L, depth=H, amplitude=A,
                             settle_time=settle_time, n_fluid=sim.n_fluid,
                             period_linear=2.0 * math.pi / omega,
                             damping_viscous=2.0 * scene.fluid.viscosity * k * k)
    run_checked(sim, settle_time, None, res)
    if res.error is not None:
        return res
    res.settled_max_speed = float(np.sqrt((sim.velocities**2).sum(axis=1)).max())
    x = sim.positions
    c = A * g * k / omega / math.cosh(k * H)
    sim.v[:, 0] = c * np.cosh(k * x[:, 1]) * np.sin(k * x[:, 0])
    sim.v[:, 1] = -c * np.sinh(k * x[:, 1]) * np.cos(k * x[:, 0])
    res.wave_speed = float(np.sqrt((sim.v**2).sum(axis=1)).max())
    t0, wall0 = sim.time, res.wall_seconds
    times, signal = [0.0], [float(np.mean(x[:, 1] * np.cos(k * x[:, 0])))]

    def record(s: Simulation, info) -> None:
        p = s.positions
        times.append(s.time - t0)
        signal.append(float(np.mean(p[:, 1] * np.cos(k * p[:, 0]))))

    run_checked(sim, t0 + periods * res.period_linear, record, res)
    res.wall_seconds += wall0  # res.steps counts both runs already
    res.time = np.array(times)
    res.signal = np.array(signal) - signal[0]
    if res.error is None:
        _wave_period(res)
    return res


def _wave_period(res: StandingWaveResult) -> None:
    """The period and decay rate of ``res.signal`` (see :func:`standing_wave`)."""
    t, m = res.time, res.signal - res.signal.mean()
    cross = []
    for i in range(1, len(m)):
        if m[i - 1] != 0.0 and np.sign(m[i - 1]) != np.sign(m[i]):
            cross.append(t[i - 1] + (t[i] - t[i - 1]) * m[i - 1] / (m[i - 1] - m[i]))
    swings = [float(np.abs(m[(t > a) & (t < b)]).max(initial=0.0))
              for a, b in zip(cross[:-1], cross[1:], strict=True)]
    kept = [i for i, sw in enumerate(swings) if sw >= 0.25 * swings[0]] if swings else []
    res.half_periods = len(kept)
    # full periods, from each crossing to the next but one: the signal's mean is not the
    # mode's rest level (the record ends within a period, and the swings decay), and
    # an offset moves the rising crossings one way and the falling ones the other, so
    # half periods alternate long and short; the mean of an odd number of them (7 or 8
    # by the damping) read 2.4 % long
    full = [cross[i + 2] - cross[i] for i in kept if i + 1 in kept]
    if not full:
        return
    res.period = float(np.mean(full))
    res.period_rel_error = res.period / res.period_linear - 1.0
    mid = [0.5 * (cross[i] + cross[i + 1]) for i in kept]
    res.damping = -float(np.polyfit(mid, np.log([swings[i] for i in kept]), 1)[0])


@dataclass
class CellVortexResult:
    """Figures of :func:`cell_vortex`."""

    spacing: float
    speed: float  # m/s, the imposed cell's largest speed
    settle_time: float
    duration: float  # s, sampled after the start of the cell
    method: str
    pressure_gradient: str
    n_fluid: int = 0
    error: str | None = None
    decay_rate: float = math.nan  # 1/s, nu (k^2 + l^2): what viscosity alone gives
    steps: int = 0
    wall_seconds: float = 0.0
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s, from the start
    mode: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the cell's amplitude / U
    min_ratio: float = math.nan  # least mode / exp(-decay_rate t) over the run
    min_mode: float = math.nan  # least amplitude: negative if the cell turned back

    name = "cell_vortex"

    def measures(self) -> list[Measure]:
        ok = self.error is None and len(self.time) >= round(self.duration / VORTEX_SAMPLE)
        return [
            Measure("cell amplitude over the viscous decay's, least over the run",
                    self.min_ratio, "1 (exp(-nu (k^2 + l^2) t))",
                    f">= {VORTEX_KEEP_TOL:g} (never turns back)",
                    ok and self.min_ratio >= VORTEX_KEEP_TOL),
            Measure("least cell amplitude (negative: turned back)", self.min_mode,
                    "> 0", "reported", None),
            Measure("viscous decay rate nu (k^2 + l^2)", self.decay_rate, "", "reported",
                    None, "1/s"),
        ]


def cell_vortex(spacing: float = 0.02, speed: float = 0.05, settle_time: float = 3.0,
                duration: float = 1.0, dt_max: float = 1e-3,
                solver: dict | None = None) -> CellVortexResult:
    """Shear stiffness: does a steady vortex decay, or spring back? The tank of
    :func:`standing_wave` settles; then every fluid particle gets the velocity of the
    cell ``psi = sin(k x) sin(l y)`` (``k = pi / L``, ``l = pi / H``, largest speed
    ``speed``), a steady flow of the Euler equations with the surface at rest, which a
    fluid's viscosity decays as ``exp(-nu (k^2 + l^2) t)`` and nothing turns back. The
    cell's amplitude (the velocity field projected on it, over ``speed``) is sampled every
    ``VORTEX_SAMPLE`` s for ``duration`` s. A fluid whose particle arrangement resists shear under
    pressure (docs/validation.md, "Standing waves") springs back: the amplitude changes
    sign. ``solver`` sets any other :class:`sph_gym.scene.Solver` fields."""
    L, H = 1.0, 0.5
    scene = _wave_tank(spacing, L, H, dt_max, solver)
    k, l_ = math.pi / L, math.pi / H
    sim = Simulation(scene)
    res = CellVortexResult(spacing=spacing, speed=speed, settle_time=settle_time,
                           duration=duration, method=scene.solver.method,
                           pressure_gradient=scene.solver.pressure_gradient, n_fluid=sim.n_fluid,
                           decay_rate=scene.fluid.viscosity * (k * k + l_ * l_))

    def cell(x: np.ndarray) -> np.ndarray:  # unit largest speed
        return np.stack([np.sin(k * x[:, 0]) * np.cos(l_ * x[:, 1]),
                         -(k / l_) * np.cos(k * x[:, 0]) * np.sin(l_ * x[:, 1])], axis=1)

    with checked(sim, res):
        sim.advance(settle_time)
        sim.v[:] = speed * cell(sim.positions)
        t0, times, mode = sim.time, [0.0], [1.0]
        for t in np.arange(VORTEX_SAMPLE, duration + 1e-9, VORTEX_SAMPLE):
            sim.advance(t0 + t)
            c = cell(sim.positions)
            times.append(sim.time - t0)
            mode.append(float((sim.v * c).sum() / (c * c).sum()) / speed)
    if res.error is not None:
        return res
    res.time, res.mode = np.array(times), np.array(mode)
    res.min_ratio = float(np.min(res.mode / np.exp(-res.decay_rate * res.time)))
    res.min_mode = float(np.min(res.mode))
    return res


def plot_cell_vortex(res: CellVortexResult, path: Path) -> None:
    """The cell's amplitude against time, with the viscous decay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.8))
    if len(res.time):
        ax.plot(res.time, res.mode, "o-", ms=3, color="C0",
                label=f"sph_gym, pressure gradient {res.pressure_gradient!r}, "
                f"dx = {res.spacing:g} m")
        t = np.linspace(0.0, float(res.time[-1]), 100)
        ax.plot(t, np.exp(-res.decay_rate * t), "--", color="k", lw=1,
                label="viscous decay exp(-nu (k^2 + l^2) t)")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("t after the start of the cell (s)")
    ax.set_ylabel("cell amplitude / initial")
    ax.set_title(f"cell vortex: least amplitude over the viscous decay's {res.min_ratio:.3g}"
                 + (" (diverged)" if res.error else ""), fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ======================================================================= elliptical drop
def ellipse_axes(strain_rate: float, radius: float, times) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes ``(a, b)`` at ``times`` of an inviscid, incompressible circular drop
    (radius ``radius``, no gravity, no surface tension) released with the velocity
    ``u = -strain_rate x``, ``v = strain_rate y`` (Monaghan 1994, "Simulating free surface
    flows with SPH", J. Comput. Phys. 110; Colagrossi 2005). The flow stays linear,
    ``u = A x``, ``v = -A y``, and the drop an ellipse with ``a' = A a``, ``b' = -A b`` and
    ``A' = A^2 (b^2 - a^2) / (a^2 + b^2)`` (from the Euler equations with the pressure
    ``p0 (1 - x^2 / a^2 - y^2 / b^2)``, zero on the surface), so ``a b = radius^2``.
    Integrated with classical Runge-Kutta at steps of at most 1e-3 / strain_rate."""

    def rate(s):
        A, a, b = s
        return np.array([A * A * (b * b - a * a) / (a * a + b * b), A * a, -A * b])

    times = np.asarray(times, dtype=float)
    out = np.empty((len(times), 2))
    state, t = np.array([-strain_rate, radius, radius]), 0.0
    for k in np.argsort(times):
        n = max(int(math.ceil((times[k] - t) * strain_rate / 1e-3)), 1)
        h = (times[k] - t) / n
        for _ in range(n):
            k1 = rate(state)
            k2 = rate(state + 0.5 * h * k1)
            k3 = rate(state + 0.5 * h * k2)
            k4 = rate(state + h * k3)
            state = state + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t = times[k]
        out[k] = state[1:]
    return out[:, 0], out[:, 1]


@dataclass
class EllipticalDropResult:
    """Figures of :func:`elliptical_drop`."""

    spacing: float
    radius: float
    strain_rate: float  # 1/s, A0 of the initial velocity (-A0 x, A0 y)
    t_end: float
    method: str
    pressure_gradient: str
    n_fluid: int = 0
    error: str | None = None
    steps: int = 0
    wall_seconds: float = 0.0
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    a: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m, from the second moments
    b: np.ndarray = field(default_factory=lambda: np.zeros(0))
    a_exact: np.ndarray = field(default_factory=lambda: np.zeros(0))
    b_exact: np.ndarray = field(default_factory=lambda: np.zeros(0))
    b_extent: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m, max |y| + dx / 2
    a_error: float = math.nan  # largest |a / a_exact - 1| over the run
    b_error: float = math.nan
    area_end: float = math.nan  # a b / radius^2 at the end (1: the area kept)
    x_end: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # positions at the end

    name = "elliptical_drop"

    def measures(self) -> list[Measure]:
        ok = self.error is None and len(self.time) > DROP_SAMPLES
        return [
            Measure("semi-axis a (the exact one shrinks to a/R = "
                    f"{self.a_exact[-1] / self.radius if len(self.a_exact) else math.nan:.3g}), "
                    "largest error", 100 * self.a_error, "Monaghan's ODE",
                    f"< {100 * DROP_AXIS_TOL:g} %", ok and self.a_error < DROP_AXIS_TOL, "%"),
            Measure("semi-axis b (grows to b/R = "
                    f"{self.b_exact[-1] / self.radius if len(self.b_exact) else math.nan:.3g}), "
                    "largest error", 100 * self.b_error, "Monaghan's ODE",
                    f"< {100 * DROP_AXIS_TOL:g} %", ok and self.b_error < DROP_AXIS_TOL, "%"),
            Measure("area a b / R^2 at the end", self.area_end, "1", "reported", None),
        ]


def elliptical_drop(spacing: float = 0.0125, radius: float = 0.25, strain_rate: float = 4.0,
                    strain: float = 0.76, method: str = "dfsph",
                    solver: dict | None = None) -> EllipticalDropResult:
    """Free-surface flow under large strain: a circular drop of radius ``radius`` (the
    fluid lattice's sites inside the circle), no gravity, released with the velocity
    ``(-strain_rate x, strain_rate y)`` and run to ``strain_rate t = strain`` (0.76: the
    classic test, in which the drop stretches to about twice its radius). The semi-axes
    from the particles' second moments (``a = R sqrt(<x^2> / <x^2>_0)``, and ``b`` from
    ``y``: for a uniform ellipse ``<x^2> = a^2 / 4``) against :func:`ellipse_axes`,
    ``DROP_SAMPLES`` times over the run. The tank's walls are two radii from the drop
    at its longest, where no fluid reaches. ``solver`` sets any other
    :class:`sph_gym.scene.Solver` fields."""
    n = int(round(radius / spacing))
    blocks = []
    for k in range(-n, n):  # the drop, row by row: the lattice sites inside the circle
        y = (k + 0.5) * spacing
        m = int(math.floor(math.sqrt(max(radius * radius - y * y, 0.0)) / spacing + 0.5))
        if m > 0:  # a hair more than one row high, so that the row is not cut by rounding
            blocks.append(FluidBlock(lo=(-m * spacing, k * spacing),
                                     hi=(m * spacing, (k + 1) * spacing + 1e-9 * spacing)))
    side = 4.0 * radius
    scene = Scene(spacing=spacing, tank=Tank(lo=(-side, -side), hi=(side, side)),
                  blocks=blocks, gravity=(0.0, 0.0),
                  # the derived speed of sound cannot see the velocities given after the
                  # build: ten times the fastest of them, as Scene.speed_of_sound derives
                  solver=Solver(method=method, **{"speed_of_sound": 10.0 * strain_rate * radius,
                                                  **(solver or {})}))
    sim = Simulation(scene)
    t_end = strain / strain_rate
    res = EllipticalDropResult(spacing=spacing, radius=radius, strain_rate=strain_rate,
                               t_end=t_end, method=method,
                               pressure_gradient=scene.solver.pressure_gradient,
                               n_fluid=sim.n_fluid)
    x = sim.positions
    sim.v[:, 0] = -strain_rate * x[:, 0]
    sim.v[:, 1] = strain_rate * x[:, 1]
    sim.runaway_speed = sim._runaway_speed()  # of the velocities given after the build
    m0 = np.mean(x * x, axis=0)
    times, a, b, ext = [], [], [], []

    def sample():
        x = sim.positions
        m = np.mean(x * x, axis=0)
        times.append(sim.time)
        a.append(radius * math.sqrt(m[0] / m0[0]))
        b.append(radius * math.sqrt(m[1] / m0[1]))
        ext.append(float(np.max(np.abs(x[:, 1]))) + 0.5 * spacing)

    with checked(sim, res):
        sample()
        for t in np.linspace(0.0, t_end, DROP_SAMPLES + 1)[1:]:
            sim.advance(t)
            sample()
    if res.error is not None:
        return res
    res.time, res.a, res.b, res.b_extent = map(np.array, (times, a, b, ext))
    res.a_exact, res.b_exact = ellipse_axes(strain_rate, radius, res.time)
    res.a_error = float(np.max(np.abs(res.a / res.a_exact - 1.0)))
    res.b_error = float(np.max(np.abs(res.b / res.b_exact - 1.0)))
    res.area_end = float(res.a[-1] * res.b[-1] / radius**2)
    res.x_end = sim.positions.copy()
    return res


def plot_elliptical_drop(res: EllipticalDropResult, path: Path) -> None:
    """The semi-axes against time with the exact ones; the drop at the end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.2),
                                  gridspec_kw={"width_ratios": [1.4, 1]})
    if len(res.time):
        s = res.strain_rate * res.time
        t = np.linspace(0.0, res.t_end, 100)
        ea, eb = ellipse_axes(res.strain_rate, res.radius, t)
        ax.plot(res.strain_rate * t, ea / res.radius, "--", color="k", lw=1, label="exact")
        ax.plot(res.strain_rate * t, eb / res.radius, "--", color="k", lw=1)
        ax.plot(s, res.a / res.radius, "o-", ms=3, color="C0", label="a, second moment")
        ax.plot(s, res.b / res.radius, "o-", ms=3, color="C1", label="b, second moment")
        ax.plot(s, res.b_extent / res.radius, ":", color="C1", label="b, extent")
        ax.plot(s, res.a * res.b / res.radius**2, "-", color="C2", lw=1,
                label="area a b / R^2")
    ax.set_xlabel("A0 t")
    ax.set_ylabel("semi-axis / R")
    ax.set_title(f"elliptical drop, {res.method.upper()}, dx = {res.spacing:g} m: largest "
                 f"error a {100 * res.a_error:.3g} %, b {100 * res.b_error:.3g} %"
                 + (" (diverged)" if res.error else ""), fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    if len(res.x_end):
        th = np.linspace(0.0, 2.0 * math.pi, 200)
        ax2.plot(res.x_end[:, 0], res.x_end[:, 1], ".", ms=2, color="C0")
        ax2.plot(res.a_exact[-1] * np.cos(th), res.b_exact[-1] * np.sin(th), "-", color="k",
                 lw=1, label="exact ellipse")
        ax2.set_aspect("equal")
        ax2.legend(fontsize=8, loc="upper right")
        ax2.set_title(f"at A0 t = {res.strain_rate * res.t_end:.3g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@dataclass
class FreeSlipResult:
    """Figures of :func:`free_slip`."""

    spacing: float
    speed: float  # m/s, the slab's initial speed U
    depth: float  # m, the slab's depth H
    t_end: float
    viscosity: float  # m^2/s, the fluid's
    boundary_pressure: str
    method: str = "dfsph"
    friction: float = 0.0  # the fluid's Akinci wall friction
    wall_viscosity: float = 0.0  # m^2/s, Fluid.boundary_viscosity
    viscosity_model: str = "monaghan"  # Fluid.viscosity_model
    n_fluid: int = 0
    error: str | None = None
    steps: int = 0
    wall_seconds: float = 0.0
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s
    mean: np.ndarray = field(default_factory=lambda: np.zeros(0))  # middle's mean vx / U
    floor: np.ndarray = field(default_factory=lambda: np.zeros(0))  # its floor rows' / U
    speed_lost: float = math.nan  # mean of 1 - mean / U over the samples
    no_slip_lost: float = math.nan  # the same for a no-slip floor (Stokes)
    drag_ratio: float = math.nan  # speed_lost / no_slip_lost

    name = "free_slip"

    def measures(self) -> list[Measure]:
        return [Measure("speed lost to the floor / a no-slip floor's (Stokes)",
                        self.drag_ratio, "0 (free slip)", f"< {SLIP_DRAG_TOL:g}",
                        self._sampled() and abs(self.drag_ratio) < SLIP_DRAG_TOL),
                *self._reported("0", "1")]

    def _sampled(self) -> bool:
        return self.error is None and len(self.time) >= 4

    def _reported(self, lost_reference: str, floor_reference: str) -> list[Measure]:
        return [
            Measure("speed lost by the slab's middle, mean over the samples",
                    100.0 * self.speed_lost, lost_reference, "reported", None, "% of U"),
            Measure("floor rows' mean speed / U at the end",
                    float(self.floor[-1]) if len(self.floor) else math.nan, floor_reference,
                    "reported", None),
        ]


@dataclass
class NoSlipResult(FreeSlipResult):
    """Figures of :func:`no_slip`."""

    name = "no_slip"

    def measures(self) -> list[Measure]:
        return [Measure("speed lost to the floor / Stokes' first problem", self.drag_ratio,
                        "1 (no slip)", f"within {NO_SLIP_TOL:g}",
                        self._sampled() and abs(self.drag_ratio - 1.0) <= NO_SLIP_TOL),
                *self._reported(f"{100.0 * self.no_slip_lost:.4g} (Stokes)", "")]


def _stokes_loss(t, nu: float, depth: float):
    """The share of its speed a layer ``depth`` deep has lost by ``t`` to a no-slip floor
    (Stokes' first problem: wall stress ``rho U sqrt(nu / (pi t))``)."""
    return 2.0 * np.sqrt(nu * np.asarray(t, dtype=np.float64) / math.pi) / depth


def free_slip(spacing: float = 0.025, speed: float = 0.2, depth: float = 0.2,
              t_end: float = 0.4, friction: float = 0.0, solver: dict | None = None,
              viscosity_model: str | None = None) -> FreeSlipResult:
    """Does a wall without friction let fluid glide along it? See :func:`_gliding_slab`,
    run with no wall viscosity; ``friction`` is the fluid's Akinci wall friction
    (``Fluid.boundary_friction``, none by default)."""
    return _gliding_slab(FreeSlipResult, spacing, speed, depth, t_end, friction, 0.0, solver,
                         viscosity_model)


def no_slip(spacing: float = 0.025, speed: float = 0.2, depth: float = 0.2,
            t_end: float = 0.4, solver: dict | None = None,
            viscosity_model: str | None = "morris") -> NoSlipResult:
    """Does a wall with the fluid's viscosity (``Fluid.boundary_viscosity`` = the fluid's
    ``viscosity``) hold the fluid as a no-slip wall does? :func:`_gliding_slab`, judged
    against Stokes' first problem itself (the speed lost over Stokes' within
    ``NO_SLIP_TOL``).

    It runs Morris' Laplacian (``viscosity_model``; None: the scene's default), whose
    shear viscosity on the slab's lattice is the fluid's. Monaghan's is 0.65 to 0.82 of it
    for a shear along the rows, and the check would measure that instead of the wall
    (docs/validation.md, "The viscosity on a particle lattice")."""
    nu = Fluid().viscosity
    return _gliding_slab(NoSlipResult, spacing, speed, depth, t_end, 0.0, nu, solver,
                         viscosity_model)


def _gliding_slab(cls, spacing: float, speed: float, depth: float, t_end: float,
                  friction: float, wall_viscosity: float, solver: dict | None,
                  viscosity_model: str | None = None):
    """A slab of fluid ``depth`` deep and 50 depths long, in a tank 60 depths long,
    starts moving along the floor at ``speed`` (gravity on from the start). Nothing but
    the floor can change the mean speed of its middle (the 30 depths around its centre,
    which moves with it, out of reach of the collapse of its ends over the run): a
    free-slip floor takes nothing, a no-slip one what Stokes' first problem gives at the
    fluid's viscosity, ``2 sqrt(nu t / pi) / H`` of ``U`` by ``t``. The middle's mean
    speed is sampled every ``SLIP_SAMPLE`` s; the speed it lost (``1 - vx / U``, averaged
    over the samples, which smooths the slab's bouncing) is compared with what a no-slip
    floor takes at the same samples (``drag_ratio``). ``friction`` and
    ``wall_viscosity`` are the fluid's ``boundary_friction`` and ``boundary_viscosity``,
    ``viscosity_model`` its ``viscosity_model`` (None: the default); ``solver`` sets
    :class:`sph_gym.scene.Solver` fields (e.g. the boundary model). ``cls`` is the
    result's class."""
    H, U = float(depth), float(speed)
    if not (U > 0.0 and H > 0.0 and t_end >= 4 * SLIP_SAMPLE):
        raise ValueError(f"the gliding slab needs speed > 0, depth > 0 and t_end >= "
                         f"{4 * SLIP_SAMPLE:g} s, got {speed}, {depth} and {t_end}")
    scene = Scene(spacing=spacing, tank=Tank(lo=(0.0, 0.0), hi=(60.0 * H, 3.0 * H)),
                  solver=Solver(**(solver or {})),
                  blocks=[FluidBlock(lo=(5.0 * H, 0.0), hi=(55.0 * H, H), velocity=(U, 0.0))])
    scene.fluid.boundary_friction = float(friction)
    scene.fluid.boundary_viscosity = float(wall_viscosity)
    if viscosity_model is not None:
        scene.fluid.viscosity_model = viscosity_model
    sim = Simulation(scene)
    nu = float(scene.fluid.viscosity)
    res = cls(spacing=spacing, speed=U, depth=H, t_end=t_end, viscosity=nu,
              method=scene.solver.method, friction=float(friction),
              wall_viscosity=float(wall_viscosity),
              viscosity_model=scene.fluid.viscosity_model,
              boundary_pressure=scene.solver.boundary_pressure, n_fluid=sim.n_fluid)
    times, mean, floor = [], [], []
    with checked(sim, res):
        for t in np.arange(SLIP_SAMPLE, t_end + 1e-9, SLIP_SAMPLE):
            sim.advance(float(t))
            x, vx = sim.positions, sim.velocities[:, 0]
            middle = np.abs(x[:, 0] - 30.0 * H - U * sim.time) < 15.0 * H
            low = middle & (x[:, 1] < 2.0 * spacing)
            times.append(sim.time)
            mean.append(float(vx[middle].mean()) / U)
            floor.append(float(vx[low].mean()) / U)
    if res.error is not None:
        return res
    res.time, res.mean, res.floor = np.array(times), np.array(mean), np.array(floor)
    res.speed_lost = float(np.mean(1.0 - res.mean))
    res.no_slip_lost = float(np.mean(_stokes_loss(res.time, nu, H)))
    res.drag_ratio = res.speed_lost / res.no_slip_lost
    return res


def plot_free_slip(res: FreeSlipResult, path: Path) -> None:
    """The middle's mean speed and its floor rows' against time, with a no-slip floor's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.8))
    if len(res.time):
        t = np.linspace(0.0, res.time[-1], 100)
        ax.plot(np.r_[0.0, res.time], np.r_[1.0, res.mean], "o-", ms=3, color="C0",
                label="slab's middle, mean vx / U")
        ax.plot(np.r_[0.0, res.time], np.r_[1.0, res.floor], "s-", ms=3, color="C1",
                label="its floor rows")
        ax.plot(t, 1.0 - _stokes_loss(t, res.viscosity, res.depth), "k--", lw=1,
                label=f"no-slip floor (Stokes), nu = {res.viscosity:g} m^2/s")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("vx / U")
    kind = "No slip" if res.wall_viscosity else "Free slip"
    ax.set_title(f"{kind}, {res.boundary_pressure!r} wall, dx = {res.spacing:g} m: drag "
                 f"{res.drag_ratio:.3g} of a no-slip floor's")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_standing_wave(res: StandingWaveResult, path: Path) -> None:
    """The mode's moment against time, with the linear-theory oscillation of the same
    first swing and the viscous decay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.8))
    if len(res.time):
        ax.plot(res.time, 1e3 * res.signal, "-", color="C0",
                label=f"sph_gym {res.method.upper()}, H/dx = {res.depth / res.spacing:g}")
        w = 2.0 * math.pi / res.period_linear
        first = float(np.abs(res.signal).max())
        lin = -first * np.exp(-res.damping_viscous * res.time) * np.sin(w * res.time)
        ax.plot(res.time, 1e3 * lin, "--", color="k", lw=1,
                label=f"linear theory, T = {res.period_linear:.4g} s, decay 2 nu k^2")
    ax.set_xlabel("t after the start of the wave (s)")
    ax.set_ylabel(r"mean$(y \cos kx)$ (mm)")
    ax.set_title(f"standing wave, first mode: T = {res.period:.4g} s "
                 f"({100 * res.period_rel_error:+.2f} %)" + (" (diverged)" if res.error else ""),
                 fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# =========================================================================== channel flow
def channel_profile(y, t: float, g: float, nu: float, depth: float, terms: int = 400):
    """The speed ``u(y, t)`` of an open channel flow started from rest: a layer ``depth``
    deep on a no-slip floor (``y = 0``) under a free surface (no shear at ``y = depth``),
    pulled along the floor by the body force ``g`` (per unit mass), kinematic viscosity
    ``nu``. ``u_t = nu u_yy + g``, so

        u = g / (2 nu) y (2 H - y)
            - sum_k 16 g H^2 / (nu pi^3 k^3) sin(k pi y / 2 H) exp(-k^2 pi^2 nu t / 4 H^2)

    over odd k (the first of them, k = 1, decays over ``4 H^2 / (pi^2 nu)``); the steady
    surface speed is ``g H^2 / (2 nu)``. It is half of plane Poiseuille flow started from
    rest (Morris, Fox & Zhu 1997, whose SPH test it is)."""
    y = np.asarray(y, dtype=np.float64)
    H = float(depth)
    u = g / (2.0 * nu) * y * (2.0 * H - y)
    for n in range(terms):
        k = 2 * n + 1
        decay = math.exp(-(k * math.pi) ** 2 * nu * t / (4.0 * H * H))
        if decay == 0.0:
            break
        u = u - (16.0 * g * H * H / (nu * math.pi**3 * k**3) * decay
                 * np.sin(k * math.pi * y / (2.0 * H)))
    return u


def couette_profile(y, t: float, speed: float, nu: float, gap: float, terms: int = 400):
    """The speed ``u(y, t)`` of plane Couette flow started from rest: fluid between a
    still floor (``y = 0``) and a lid (``y = gap``) that slides at ``speed`` from ``t = 0``,
    kinematic viscosity ``nu``. ``u_t = nu u_yy``, ``u(0) = 0``, ``u(gap) = speed``, so

        u = U y / L - sum_n 2 U (-1)^(n+1) / (n pi) sin(n pi y / L) exp(-n^2 pi^2 nu t / L^2)

    (the first mode decays over ``L^2 / (pi^2 nu)``; Morris, Fox & Zhu 1997)."""
    y = np.asarray(y, dtype=np.float64)
    L, U = float(gap), float(speed)
    u = U * y / L
    for n in range(1, terms + 1):
        decay = math.exp(-(n * math.pi) ** 2 * nu * t / (L * L))
        if decay == 0.0:
            break
        u = u - (2.0 * U * (-1.0) ** (n + 1) / (n * math.pi) * decay
                 * np.sin(n * math.pi * y / L))
    return u


@dataclass
class ChannelFlowResult:
    """Figures of :func:`channel_flow` (NaN where the run diverged: see ``error``)."""

    spacing: float
    depth: float  # H, m
    width: float  # the period, m
    viscosity: float  # m^2/s
    speed: float  # steady surface speed g H^2 / (2 nu), m/s
    force: float  # body force along the floor, m/s^2
    time_scale: float  # 4 H^2 / (pi^2 nu), s: the slowest mode's decay time
    closed: bool  # plane Poiseuille (or Couette) flow between floor and lid, not open
    vertical_gravity: float  # m/s^2, across the channel
    method: str
    pressure_gradient: str
    viscosity_model: str
    boundary_pressure: str
    n_fluid: int = 0
    steps: int = 0
    wall_seconds: float = 0.0
    error: str | None = None
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s, the samples
    y: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m, the rows' mean heights
    profile: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # m/s, sample x row
    exact: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # m/s, the same
    max_error: float = math.nan  # largest |profile - exact| / speed over samples and rows
    sample_errors: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per sample
    surface_error: float = math.nan  # top row at the last sample, (sim - exact) / speed
    lid: bool = False  # plane Couette flow: the lid slides at ``speed``, no body force

    @property
    def name(self) -> str:
        return "couette_flow" if self.lid else "channel_flow"

    @property
    def height(self) -> float:
        """The fluid's height: H open or Couette, 2 H between floor and lid (Poiseuille)."""
        return (2.0 if self.closed and not self.lid else 1.0) * self.depth

    def exact_profile(self, y, t: float):
        """The series solution of this flow at heights ``y`` and time ``t``."""
        if self.lid:
            return couette_profile(y, t, self.speed, self.viscosity, self.depth)
        if self.closed:  # the upper half mirrors the lower one
            y = np.minimum(y, 2.0 * self.depth - np.asarray(y))
        return channel_profile(y, t, self.force, self.viscosity, self.depth)

    def measures(self) -> list[Measure]:
        ok = self.error is None and len(self.sample_errors) == len(CHANNEL_SAMPLES)
        of = "the lid's speed" if self.lid else "the surface speed"
        rows = [Measure("largest error of the velocity profile, all samples",
                        100.0 * self.max_error, "0 (the series solution)",
                        f"within {100 * CHANNEL_TOL:g} % of {of}",
                        ok and self.max_error <= CHANNEL_TOL, "% of U")]
        for f, e in zip(CHANNEL_SAMPLES, self.sample_errors, strict=False):
            rows.append(Measure(f"largest error of the profile at t = {f:g} T", 100.0 * e,
                                "0", "reported", None, "% of U"))
        where = "middle" if self.lid else "centre line" if self.closed else "surface"
        rows.append(Measure(f"speed at the {where} at the end, error", 100.0 * self.surface_error,
                            "0", "reported", None, "% of U"))
        return rows


def _no_slip_scene(spacing: float, tank: Tank, fluid_top: float, gravity, nu: float,
                   viscosity_model: str | None, solver: dict) -> Scene:
    """A tank filled to ``fluid_top`` with fluid of viscosity ``nu`` whose walls hold it
    with the same viscosity (no slip), for the viscous flows of the channels and the
    cavity; ``viscosity_model`` None keeps the scene's default."""
    scene = Scene(spacing=spacing, gravity=gravity, solver=Solver(**solver), tank=tank,
                  blocks=[FluidBlock(lo=tank.lo, hi=(tank.hi[0], fluid_top))])
    scene.fluid.viscosity = nu
    scene.fluid.boundary_viscosity = nu
    if viscosity_model is not None:
        scene.fluid.viscosity_model = viscosity_model
    return scene


def channel_flow(spacing: float = 0.0125, depth: float = 0.2, viscosity: float = 0.05,
                 speed: float = 0.2, columns: int = 24, solver: dict | None = None,
                 viscosity_model: str | None = "morris", closed: bool = False,
                 vertical_gravity: float = 9.81) -> ChannelFlowResult:
    """An open channel flow started from rest (:func:`channel_profile`): a periodic tank
    (``Tank.periodic``) ``columns`` spacings long, filled ``depth`` deep, with a no-slip
    floor (``Fluid.boundary_viscosity`` = the fluid's ``viscosity``) and a free surface;
    gravity tilted so that its component along the floor drives a steady surface speed
    ``speed``. At ``CHANNEL_SAMPLES`` times of the slowest mode's decay time the mean
    velocity of each row of particles (bins one spacing high) is compared with the series
    solution at the row's mean height. Judged: the largest error over rows and samples, of
    the steady surface speed (``CHANNEL_TOL``); a bin that the rows leave empty is not
    compared.

    It runs Morris' Laplacian (``viscosity_model``; None: the scene's default), whose shear
    viscosity on the lattice is the fluid's; Monaghan's has 0.65 of it for a shear along
    the rows, which is this flow (docs/validation.md, "The viscosity on a particle
    lattice"). ``solver`` sets :class:`sph_gym.scene.Solver` fields.

    ``closed``: plane Poiseuille flow instead, between the floor and a lid ``2 depth``
    apart, both no-slip, the channel full (no free surface: DFSPH holds it at its mean
    density, Simulation.confined); its halves are the open channel's (the centre line
    has no shear), and ``vertical_gravity`` (default 9.81 m/s^2 across the channel,
    downwards) may be 0."""
    H, nu, U = float(depth), float(viscosity), float(speed)
    if not (H > 0.0 and nu > 0.0 and U > 0.0 and columns >= 6):
        raise ValueError("the channel flow needs depth, viscosity and speed > 0 and "
                         f"columns >= 6, got {depth}, {viscosity}, {speed} and {columns}")
    rows = int(round((2.0 if closed else 1.0) * H / spacing))
    if abs(rows * spacing - (2.0 if closed else 1.0) * H) > 1e-9 * H:
        raise ValueError(f"the channel's depth ({H:g} m) must be a whole number of spacings "
                         f"({spacing:g} m)")
    force = 2.0 * nu * U / (H * H)
    width = columns * spacing
    scene = _no_slip_scene(spacing, Tank(lo=(0.0, 0.0), hi=(width, 2.0 * H), periodic=True,
                                         closed_top=closed),
                           2.0 * H if closed else H, (force, -float(vertical_gravity)), nu,
                           viscosity_model, solver or {})
    sim = Simulation(scene)
    tv = 4.0 * H * H / (math.pi**2 * nu)
    res = ChannelFlowResult(spacing=spacing, depth=H, width=width, viscosity=nu, speed=U,
                            force=force, time_scale=tv, closed=bool(closed),
                            vertical_gravity=float(vertical_gravity),
                            method=scene.solver.method,
                            pressure_gradient=scene.solver.pressure_gradient,
                            viscosity_model=scene.fluid.viscosity_model,
                            boundary_pressure=scene.solver.boundary_pressure,
                            n_fluid=sim.n_fluid)
    return _sample_rows(sim, res, rows)


def _sample_rows(sim: Simulation, res: ChannelFlowResult, rows: int) -> ChannelFlowResult:
    """Run a channel flow's ``sim`` to each of ``CHANNEL_SAMPLES`` times its time scale
    and compare the mean speed of each row of particles (``rows`` bins one spacing high)
    with ``res.exact_profile`` at the row's mean height; fills in ``res``."""
    spacing = res.spacing
    times, ys, profiles, exacts = [], [], [], []
    with checked(sim, res):
        for f in CHANNEL_SAMPLES:
            sim.advance(f * res.time_scale)
            y, vx = sim.positions[:, 1], sim.velocities[:, 0]
            row = np.clip(np.floor(y / spacing).astype(np.int64), 0, rows - 1)
            count = np.bincount(row, minlength=rows).astype(np.float64)
            count[count == 0] = np.nan  # a bin the rows left empty (the fluid may
            # settle into rows that are not one spacing apart) is not compared
            ym = np.bincount(row, weights=y, minlength=rows) / count
            um = np.bincount(row, weights=vx, minlength=rows) / count
            times.append(sim.time)
            ys.append(ym)
            profiles.append(um)
            exacts.append(res.exact_profile(ym, sim.time))
    if res.error is not None:
        return res
    res.time = np.array(times)
    res.y = np.nanmean(ys, axis=0)
    res.profile, res.exact = np.array(profiles), np.array(exacts)
    err = np.abs(res.profile - res.exact) / res.speed
    res.sample_errors = np.nanmax(err, axis=1)
    res.max_error = float(np.nanmax(err))
    top = rows // 2 if res.closed else -1  # the surface, or the centre line (the middle)
    res.surface_error = float((res.profile[-1, top] - res.exact[-1, top]) / res.speed)
    return res


def couette_flow(spacing: float = 0.0125, gap: float = 0.2, viscosity: float = 0.05,
                 speed: float = 0.2, columns: int = 24, solver: dict | None = None,
                 viscosity_model: str | None = "morris",
                 vertical_gravity: float = 0.0) -> ChannelFlowResult:
    """Plane Couette flow started from rest (:func:`couette_profile`): a periodic tank
    (``Tank.periodic``) ``columns`` spacings long and ``gap`` high, full of fluid, between a
    still no-slip floor and a no-slip lid that slides at ``speed`` (``Tank.lid_velocity``),
    both with ``Fluid.boundary_viscosity`` = the fluid's ``viscosity``; no gravity
    (``vertical_gravity``, m/s^2 downwards across the channel, presses it instead). At
    ``CHANNEL_SAMPLES`` times of the slowest mode's decay time ``gap^2 / (pi^2 nu)`` the
    rows' mean speeds are compared with the series solution, as in :func:`channel_flow`
    (judged: the largest error, of the lid's speed, ``CHANNEL_TOL``).

    The channel has no free surface: DFSPH holds it at its mean density
    (Simulation.confined); ``solver`` sets :class:`sph_gym.scene.Solver` fields. Morris'
    Laplacian as in :func:`channel_flow`."""
    L, nu, U = float(gap), float(viscosity), float(speed)
    if not (L > 0.0 and nu > 0.0 and U > 0.0 and columns >= 6):
        raise ValueError("the Couette flow needs gap, viscosity and speed > 0 and columns "
                         f">= 6, got {gap}, {viscosity}, {speed} and {columns}")
    rows = int(round(L / spacing))
    if abs(rows * spacing - L) > 1e-9 * L:
        raise ValueError(f"the Couette flow's gap ({L:g} m) must be a whole number of "
                         f"spacings ({spacing:g} m)")
    width = columns * spacing
    scene = _no_slip_scene(spacing, Tank(lo=(0.0, 0.0), hi=(width, L), periodic=True,
                                         lid_velocity=U),
                           L, (0.0, -float(vertical_gravity)), nu, viscosity_model,
                           solver or {})
    sim = Simulation(scene)
    res = ChannelFlowResult(spacing=spacing, depth=L, width=width, viscosity=nu, speed=U,
                            force=0.0, time_scale=L * L / (math.pi**2 * nu), closed=True,
                            vertical_gravity=float(vertical_gravity),
                            method=scene.solver.method,
                            pressure_gradient=scene.solver.pressure_gradient,
                            viscosity_model=scene.fluid.viscosity_model,
                            boundary_pressure=scene.solver.boundary_pressure,
                            n_fluid=sim.n_fluid, lid=True)
    return _sample_rows(sim, res, rows)


# ====================================================================== lid-driven cavity
# Ghia, Ghia & Shin (1982), Re = 100: u / U along the vertical line through the cavity's
# centre (their table I) and v / U along the horizontal one (table II), at the heights and
# abscissae of their grid, the walls' points left out
GHIA_Y = (0.9766, 0.9688, 0.9609, 0.9531, 0.8516, 0.7344, 0.6172, 0.5, 0.4531, 0.2813,
          0.1719, 0.1016, 0.0703, 0.0625, 0.0547)
GHIA_U = (0.84123, 0.78871, 0.73722, 0.68717, 0.23151, 0.00332, -0.13641, -0.20581,
          -0.21090, -0.15662, -0.10150, -0.06434, -0.04775, -0.04192, -0.03717)
GHIA_X = (0.9688, 0.9609, 0.9531, 0.9453, 0.9063, 0.8594, 0.8047, 0.5, 0.2344, 0.2266,
          0.1563, 0.0938, 0.0781, 0.0703, 0.0625)
GHIA_V = (-0.05906, -0.07391, -0.08864, -0.10313, -0.16914, -0.22445, -0.24533, 0.05454,
          0.17527, 0.17507, 0.16077, 0.12317, 0.10890, 0.10091, 0.09233)
CAVITY_TOL = 0.05  # of the lid's speed


@dataclass
class CavityResult:
    """Figures of :func:`lid_driven_cavity` (NaN where the run diverged: see ``error``)."""

    spacing: float
    size: float  # L, m
    speed: float  # U, the lid's, m/s
    viscosity: float  # m^2/s
    reynolds: float  # U L / nu
    t_end: float  # s
    average: float  # s, the window the profiles are averaged over
    method: str
    viscosity_model: str
    n_fluid: int = 0
    steps: int = 0
    wall_seconds: float = 0.0
    error: str | None = None
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))  # u / U at GHIA_Y
    v: np.ndarray = field(default_factory=lambda: np.zeros(0))  # v / U at GHIA_X
    u_error: float = math.nan  # largest |u - u_Ghia| / U
    v_error: float = math.nan  # largest |v - v_Ghia| / U
    lowest_density: float = math.nan  # least rho / rho0 over the samples

    name = "lid_driven_cavity"

    def measures(self) -> list[Measure]:
        ok = self.error is None and len(self.u) == len(GHIA_Y)
        tol = f"< {100 * CAVITY_TOL:g} % of U"
        return [
            Measure("u on the vertical centre line, largest error", 100.0 * self.u_error,
                    "Ghia et al. 1982, Re = 100", tol, ok and self.u_error < CAVITY_TOL,
                    "% of U"),
            Measure("v on the horizontal centre line, largest error", 100.0 * self.v_error,
                    "Ghia et al. 1982, Re = 100", tol, ok and self.v_error < CAVITY_TOL,
                    "% of U"),
            Measure("least density over the samples, rho / rho0", self.lowest_density, "1",
                    "reported", None),
        ]


def lid_driven_cavity(spacing: float = 0.0125, reynolds: float = 100.0, t_end: float = 15.0,
                      average: float = 3.0, solver: dict | None = None,
                      viscosity_model: str | None = "morris") -> CavityResult:
    """The lid-driven cavity at ``reynolds`` (only 100 has reference data here): a closed
    tank 1 m square, full of water, whose lid slides at 1 m/s (``Tank.lid_velocity``), all
    walls no-slip (``Fluid.boundary_viscosity`` = the fluid's viscosity, ``1 / reynolds``
    m^2/s), no gravity, from rest to ``t_end``. The velocity along the two centre lines,
    averaged over the last ``average`` seconds (every 0.1 s; particles within a spacing of
    the line, in bins one spacing long around each reference point), against Ghia, Ghia &
    Shin (1982). Judged: the largest error of each, of the lid's speed (``CAVITY_TOL``).
    The cavity is full: DFSPH holds it at its mean density (Simulation.confined);
    ``solver`` sets Solver fields (``{"method": "wcsph"}``, say). Morris' Laplacian
    (``viscosity_model``), as the channel flows."""
    if reynolds != 100.0:
        raise ValueError(f"reference data are for Re = 100 only, got reynolds={reynolds}")
    L, U = 1.0, 1.0
    nu = U * L / reynolds
    if not 0.0 < average < t_end:
        raise ValueError(f"average ({average}) must be in (0, t_end = {t_end})")
    scene = _no_slip_scene(spacing, Tank(lo=(0.0, 0.0), hi=(L, L), lid_velocity=U), L,
                           (0.0, 0.0), nu, viscosity_model, solver or {})
    sim = Simulation(scene)
    res = CavityResult(spacing=spacing, size=L, speed=U, viscosity=nu, reynolds=reynolds,
                       t_end=t_end, average=average, method=scene.solver.method,
                       viscosity_model=scene.fluid.viscosity_model, n_fluid=sim.n_fluid)
    gy, gx = np.array(GHIA_Y) * L, np.array(GHIA_X) * L
    su, sv = np.zeros(len(gy)), np.zeros(len(gx))
    count_u, count_v = np.zeros(len(gy)), np.zeros(len(gx))
    lowest = math.inf
    samples = np.arange(t_end - average, t_end + 1e-9, 0.1)
    with checked(sim, res):
        for t in samples:
            sim.advance(float(t))
            x, v = sim.positions, sim.velocities
            lowest = min(lowest, float(np.min(sim.densities)) / scene.fluid.density)
            for line, ref, comp, acc, cnt in ((0, gy, 0, su, count_u),
                                              (1, gx, 1, sv, count_v)):
                near = np.abs(x[:, line] - 0.5 * L) < spacing  # along the other axis
                for k, p in enumerate(ref):
                    m = near & (np.abs(x[:, 1 - line] - p) < 0.5 * spacing)
                    acc[k] += float(np.sum(v[m, comp]))
                    cnt[k] += np.count_nonzero(m)
    if res.error is not None:
        return res
    with np.errstate(invalid="ignore", divide="ignore"):
        res.u, res.v = su / count_u / U, sv / count_v / U
    res.u_error = float(np.nanmax(np.abs(res.u - np.array(GHIA_U))))
    res.v_error = float(np.nanmax(np.abs(res.v - np.array(GHIA_V))))
    res.lowest_density = lowest
    return res


def plot_lid_driven_cavity(res: CavityResult, path: Path) -> None:
    """Both centre lines' profiles against Ghia et al."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
    a.plot(GHIA_U, GHIA_Y, "ks", ms=4, mfc="none", label="Ghia et al. 1982")
    b.plot(GHIA_X, GHIA_V, "ks", ms=4, mfc="none", label="Ghia et al. 1982")
    if len(res.u):
        a.plot(res.u, GHIA_Y, "o-", ms=3, label="sph-gym")
        b.plot(GHIA_X, res.v, "o-", ms=3, label="sph-gym")
    a.set_xlabel("u / U at x = L / 2")
    a.set_ylabel("y / L")
    b.set_xlabel("x / L")
    b.set_ylabel("v / U at y = L / 2")
    for ax in (a, b):
        ax.legend(fontsize=8)
    fig.suptitle(f"lid-driven cavity, Re = {res.reynolds:g}, {res.method.upper()}, "
                 f"L/dx = {res.size / res.spacing:g}: largest errors "
                 f"{100 * res.u_error:.1f} % and {100 * res.v_error:.1f} % of U"
                 + (" (diverged)" if res.error else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_channel_flow(res: ChannelFlowResult, path: Path) -> None:
    """The rows' mean speed against height at each sample, with the series solution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    yy = np.linspace(0.0, res.height, 200)
    for k, t in enumerate(res.time):
        c = f"C{k}"
        ax.plot(res.exact_profile(yy, float(t)) / res.speed, yy / res.depth, "-", color=c, lw=1)
        ax.plot(res.profile[k] / res.speed, res.y / res.depth, "o", ms=3, color=c,
                label=f"t = {t / res.time_scale:.2g} T")
    ax.plot([], [], "-", color="k", lw=1, label="series solution")
    ax.set_xlabel("u / U (U: the lid's speed)" if res.lid
                  else "u / U (U: the steady surface speed)")
    ax.set_ylabel("y / L" if res.lid else "y / H")
    kind = "plane Couette" if res.lid else "plane Poiseuille" if res.closed else "channel"
    ax.set_title(f"{kind} flow, "
                 f"{res.method.upper()}, {res.pressure_gradient} push, "
                 f"{'L' if res.lid else 'H'}/dx = {res.depth / res.spacing:g}: largest error "
                 f"{100 * res.max_error:.1f} % of U" + (" (diverged)" if res.error else ""),
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# =================================================================== oscillating cylinder
@dataclass
class OscillatingCylinderResult:
    """Figures of :func:`oscillating_cylinder` (NaN where the run diverged: see ``error``)."""

    spacing: float
    radius: float  # m, R
    period: float  # s
    angle_amplitude: float  # rad
    viscosity: float  # m^2/s
    viscosity_model: str
    boundary_pressure: str
    pressure_gradient: str
    n_fluid: int = 0
    error: str | None = None
    steps: int = 0
    wall_seconds: float = 0.0
    surface_speed: float = math.nan  # U0 = R angle_amplitude omega, m/s
    layer: float = math.nan  # delta = sqrt(2 nu / omega), m
    gap: np.ndarray = field(default_factory=lambda: np.zeros(0))  # r - R, bin middles, m
    # the first harmonic of the mean azimuthal speed in each ring, over U0 (complex: its
    # amplitude, and its phase, negative when behind the surface), and the exact one's
    measured: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    exact: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    max_error: float = math.nan  # largest |measured - exact| for r - R < 3 delta
    amplitude_at_layer: float = math.nan  # |measured| / |exact| at r - R = delta
    lag_error_at_layer: float = math.nan  # measured lag - exact lag at r - R = delta, rad

    name = "oscillating_cylinder"

    def measures(self) -> list[Measure]:
        ok = self.error is None and len(self.gap) > 0
        return [
            Measure("largest |u - u_exact| / U0 of the first harmonic, r - R < 3 delta",
                    self.max_error, "0", f"< {CYLINDER_TOL:g}",
                    ok and self.max_error < CYLINDER_TOL),
            Measure("amplitude at r - R = delta over the exact one", self.amplitude_at_layer,
                    "1", "reported", None),
            Measure("phase lag at r - R = delta minus the exact one", self.lag_error_at_layer,
                    "0", "reported", None, "rad"),
        ]


def bessel_k1(z):
    """The modified Bessel function of the second kind K_1 for complex ``z`` with
    ``Re z > 0``, from its integral ``int_0^inf exp(-z cosh t) cosh t dt`` (trapezoid rule
    on [0, 8]; the tests check it to 1e-10 at tabulated real values, and against the
    Bessel equation at complex ones)."""
    t = np.linspace(0.0, 8.0, 8001)
    f = np.exp(-np.multiply.outer(np.asarray(z, dtype=complex), np.cosh(t))) * np.cosh(t)
    dt = t[1] - t[0]
    return dt * (f.sum(axis=-1) - 0.5 * (f[..., 0] + f[..., -1]))


def oscillating_cylinder(spacing: float = 0.02, radius: float = 0.2, period: float = 2.0,
                         angle_amplitude: float = 0.1, periods: int = 3,
                         settle_time: float = 1.0, solver: dict | None = None,
                         viscosity_model: str = "morris") -> OscillatingCylinderResult:
    """Stokes' second problem around a cylinder: a circle of ``radius`` in a tank of
    water turns to and fro about its centre, ``angle_amplitude sin(omega t)``, at
    ``period``, with a no-slip wall (``Fluid.boundary_viscosity`` at the fluid's
    viscosity, ``viscosity_model``: Morris' Laplacian, see :func:`no_slip`). It displaces
    no fluid, so only viscosity can move the fluid: a layer of depth
    ``delta = sqrt(2 nu / omega)`` follows the surface, later and less with distance. The
    exact azimuthal speed is ``Re[U0 K1(lambda r) / K1(lambda R) e^(i omega t)]``,
    ``lambda = sqrt(i omega / nu)``, ``U0 = R angle_amplitude omega``.

    The tank settles for ``settle_time`` s, the motion starts over half a second and runs
    ``periods`` periods; the first harmonic of the mean azimuthal speed in rings one
    spacing wide is fitted over the last two, and compared with the exact one within
    three layer depths of the surface. ``solver`` sets :class:`sph_gym.scene.Solver`
    fields."""
    omega = 2.0 * math.pi / period
    centre = np.array([1.0, 0.5])
    scene = Scene(spacing=spacing, tank=Tank(lo=(0.0, 0.0), hi=(2.0, 1.3)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(2.0, 1.1))],
                  bodies=[Body(parts=[Circle(center=tuple(centre), radius=radius)],
                               kind="kinematic", motion=DelayedOscillation(
                                   Oscillation(angle_amplitude=angle_amplitude, period=period,
                                               ramp=0.5), start=settle_time))],
                  solver=Solver(**(solver or {})))
    scene.fluid.viscosity_model = viscosity_model
    nu = float(scene.fluid.viscosity)
    scene.fluid.boundary_viscosity = nu
    sim = Simulation(scene)
    u0 = radius * angle_amplitude * omega
    delta = math.sqrt(2.0 * nu / omega)
    res = OscillatingCylinderResult(
        spacing=spacing, radius=radius, period=period, angle_amplitude=angle_amplitude,
        viscosity=nu, viscosity_model=viscosity_model,
        boundary_pressure=scene.solver.boundary_pressure,
        pressure_gradient=scene.solver.pressure_gradient, n_fluid=sim.n_fluid,
        surface_speed=u0, layer=delta)
    edges = np.arange(0.0, 3.0 * delta + 0.5 * spacing, spacing)
    samples = CYLINDER_SAMPLES * periods
    times, rings = [], []
    with checked(sim, res):
        sim.advance(settle_time)
        for k in range(1, samples + 1):
            sim.advance(settle_time + k * period / CYLINDER_SAMPLES)
            x = sim.positions - centre
            r = np.hypot(x[:, 0], x[:, 1])
            speed = (x[:, 0] * sim.v[:, 1] - x[:, 1] * sim.v[:, 0]) / np.maximum(r, 1e-12)
            ring = np.digitize(r - radius, edges) - 1
            inside = (ring >= 0) & (ring < len(edges) - 1)
            total = np.bincount(ring[inside], speed[inside], minlength=len(edges) - 1)
            count = np.bincount(ring[inside], minlength=len(edges) - 1)
            times.append(sim.time - settle_time)
            rings.append(total / np.maximum(count, 1))
    if res.error is not None:
        return res
    t, u = np.array(times), np.array(rings)
    fit = t >= period * (periods - 2)
    basis = np.stack([np.cos(omega * t[fit]), np.sin(omega * t[fit]),
                      np.ones(int(fit.sum()))], axis=1)
    coef = np.linalg.lstsq(basis, u[fit], rcond=None)[0]
    # u = a cos(wt) + b sin(wt) = Re[(a - i b) e^(i w t)]: the phasor a - i b
    res.gap = 0.5 * (edges[:-1] + edges[1:])
    res.measured = (coef[0] - 1j * coef[1]) / u0
    lam = np.sqrt(1j * omega / nu)
    res.exact = bessel_k1(lam * (radius + res.gap)) / bessel_k1(lam * radius)
    res.max_error = float(np.max(np.abs(res.measured - res.exact)))
    m = np.interp(delta, res.gap, res.measured.real) + 1j * np.interp(delta, res.gap,
                                                                          res.measured.imag)
    e = bessel_k1(lam * (radius + delta)) / bessel_k1(lam * radius)
    res.amplitude_at_layer = float(abs(m) / abs(e))
    res.lag_error_at_layer = float(np.angle(e) - np.angle(m))
    return res


def plot_oscillating_cylinder(res: OscillatingCylinderResult, path: Path) -> None:
    """Amplitude and phase lag of the first harmonic against r - R, with the exact ones."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    if len(res.gap):
        g = res.gap / res.layer
        a1.plot(g, np.abs(res.measured), "o-", ms=3, label="sph_gym")
        a1.plot(g, np.abs(res.exact), "k--", lw=1, label="exact (K1)")
        a2.plot(g, -np.unwrap(np.angle(res.measured)), "o-", ms=3, label="sph_gym")
        a2.plot(g, -np.unwrap(np.angle(res.exact)), "k--", lw=1, label="exact (K1)")
    a1.set_xlabel("(r - R) / delta")
    a1.set_ylabel("amplitude / U0")
    a2.set_xlabel("(r - R) / delta")
    a2.set_ylabel("phase lag (rad)")
    a1.legend(fontsize=8)
    fig.suptitle(f"Oscillating cylinder, {res.viscosity_model!r} Laplacian, "
                 f"{res.pressure_gradient!r} push, dx = {res.spacing:g} m: largest error "
                 f"{res.max_error:.3g} U0", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ============================================================================= torricelli
@dataclass
class TorricelliResult:
    """Figures of :func:`torricelli` (NaN where the run diverged: see ``error``)."""

    spacing: float
    orifice: float  # D, m
    depth: float  # H0, initial water depth above the orifice, m
    width: float  # B, the vessel's inner width, m
    viscosity: float
    n_fluid: int
    t_end: float
    t_from: float  # the discharge is measured from this time on
    steps: int = 0
    wall_seconds: float = 0.0
    discharge: float = math.nan  # Cd, mean over the windows
    discharge_spread: float = math.nan  # largest |Cd of a window - mean|
    jet_ratio: float = math.nan
    error: str | None = None
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s
    head: np.ndarray = field(default_factory=lambda: np.zeros(0))  # h over the orifice, m
    jet_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m/s
    window_time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s, middles
    window_cd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # across the slot, in bins of a quarter spacing from its left side to its right, the
    # fluid in the slot (between the floor's two faces) from t_from on, averaged over time
    # step by step: particles per bin, and their downward speeds summed (m/s)
    slot_bins: np.ndarray = field(default_factory=lambda: np.zeros(0))  # bin middles, m
    slot_count: np.ndarray = field(default_factory=lambda: np.zeros(0))
    slot_flux: np.ndarray = field(default_factory=lambda: np.zeros(0))

    name = "torricelli"

    def measures(self) -> list[Measure]:
        ok = self.error is None
        rel = abs(self.discharge / SLOT_CONTRACTION - 1.0)
        return [
            Measure(f"discharge coefficient Q / (D sqrt(2 g h)), t >= {self.t_from:g} s",
                    self.discharge, f"pi / (pi + 2) = {SLOT_CONTRACTION:.4f} (Kirchhoff)",
                    f"within {100 * DISCHARGE_TOL:g} %", ok and rel < DISCHARGE_TOL),
            Measure("discharge coefficient, largest departure of a 0.1 s window",
                    self.discharge_spread, "", "reported", None),
            Measure("jet speed just below the orifice / sqrt(2 g h)", self.jet_ratio,
                    "1 at the vena contracta", "reported", None),
            Measure("share of the flow through the slot within half a spacing of its sides",
                    self.side_share(), "", "reported", None),
        ]

    def side_share(self) -> float:
        """The fraction of the slot's flow (``slot_flux``) in the bins within half a
        spacing of the slot's two sides (NaN without a profile)."""
        f = self.slot_flux
        if len(f) < 4 or not f.sum() > 0.0:
            return math.nan
        return float((f[:2].sum() + f[-2:].sum()) / f.sum())


def torricelli(spacing: float = 0.02, orifice: float = 0.1, depth: float = 0.8,
               width: float = 1.0, viscosity: float | None = 1e-3, t_end: float = 1.0,
               t_from: float = 0.3, sample: float = 0.01,
               window: float = 0.1) -> TorricelliResult:
    """Draining through a slot: a vessel ``width`` wide, made of static boxes (walls and a
    floor two spacings thick, with a slot of width ``orifice`` in the floor's middle),
    stands in an open tank that catches the jet, and starts filled ``depth`` above the
    floor's underside. By Torricelli the jet leaves at ``sqrt(2 g h)`` (``h`` the head of
    the free surface over the orifice), and by free-streamline theory (Kirchhoff 1869) a
    jet from a slot in a wall contracts to ``pi / (pi + 2) = 0.611`` of the slot's width
    (0.612 for a slot a tenth of the vessel's width, von Mises 1917). So the discharge
    per unit depth is ``Q = Cd D sqrt(2 g h)`` with ``Cd = 0.611``: the check measures
    the contraction and Torricelli's speed together, from the flow rate alone.

    Every ``sample`` s the free surface is taken from the vessel's fluid volume (n dx^2 /
    width over the floor). ``Q = -width dh/dt`` comes from a straight fit of the level
    over each ``window`` s from ``t_from`` (after the jet has formed) to ``t_end``, and
    each window's Cd from it and the window's mean head; the judged figure is the mean of
    the windows' Cd. Also reported: the mean downward speed of the fluid within the
    slot's width and one slot width below it, over ``sqrt(2 g h)`` at the middle of that
    band (a mix of the accelerating flow at the exit and the contracted jet).

    The theory is inviscid; the check runs at ``viscosity`` 1e-3 m^2/s (a Reynolds number
    v D / nu of about 370; ``None``: the fluid's default, 0.01, about 37, where a real
    orifice's Cd also lies above the inviscid value)."""
    dx = float(spacing)
    D, H, B = float(orifice), float(depth), float(width)
    wall = 2.0 * dx  # thickness of the vessel's walls and floor
    floor_y = 0.5 * H  # the floor's underside: the orifice's exit
    x0 = wall  # the vessel's inner left side
    mid = x0 + 0.5 * B
    plate = 0.5 * (B - D) + wall  # each half of the floor, from the outer side to the slot
    top = floor_y + wall + 1.25 * H
    solids = [Solid(Box(center=(0.5 * plate, floor_y + 0.5 * wall), size=(plate, wall))),
              Solid(Box(center=(x0 + B + wall - 0.5 * plate, floor_y + 0.5 * wall),
                        size=(plate, wall))),
              Solid(Box(center=(0.5 * wall, 0.5 * (floor_y + top)), size=(wall, top - floor_y))),
              Solid(Box(center=(x0 + B + 0.5 * wall, 0.5 * (floor_y + top)),
                        size=(wall, top - floor_y)))]
    fluid = Fluid() if viscosity is None else Fluid(viscosity=viscosity)
    scene = Scene(spacing=dx, tank=Tank(lo=(0.0, 0.0), hi=(B + 2.0 * wall, top),
                                        closed_top=False),
                  fluid=fluid, solids=solids,
                  blocks=[FluidBlock(lo=(x0, floor_y + wall), hi=(x0 + B, floor_y + H))])
    g = _g(scene)
    sim = Simulation(scene)
    res = TorricelliResult(spacing=dx, orifice=D, depth=H, width=B,
                           viscosity=scene.fluid.viscosity, n_fluid=sim.n_fluid,
                           t_end=t_end, t_from=t_from)
    times, heads, speeds = [], [], []
    edges = np.linspace(mid - 0.5 * D, mid + 0.5 * D, max(int(round(4.0 * D / dx)), 1) + 1)
    slot_count, slot_flux, slot_time = np.zeros(len(edges) - 1), np.zeros(len(edges) - 1), [0.0]

    def record(s: Simulation, info) -> None:
        x, v = s.positions, s.velocities
        if s.time >= t_from:
            slot = (x[:, 1] > floor_y) & (x[:, 1] < floor_y + wall)
            slot_count[:] += info.dt * np.histogram(x[slot, 0], edges)[0]
            slot_flux[:] += info.dt * np.histogram(x[slot, 0], edges, weights=-v[slot, 1])[0]
            slot_time[0] += info.dt
        if s.time + 1e-12 < sample * (len(times) + 1):
            return
        inside = (x[:, 0] > x0) & (x[:, 0] < x0 + B) & (x[:, 1] > floor_y + wall)
        level = floor_y + wall + np.count_nonzero(inside) * dx * dx / B
        jet = (np.abs(x[:, 0] - mid) < 0.5 * D) & (x[:, 1] < floor_y) & (x[:, 1] > floor_y - D)
        times.append(s.time)
        heads.append(level - floor_y)
        speeds.append(float(-np.mean(v[jet, 1])) if np.any(jet) else math.nan)

    run_checked(sim, t_end, record, res)
    res.time, res.head, res.jet_speed = np.array(times), np.array(heads), np.array(speeds)
    res.slot_bins = 0.5 * (edges[:-1] + edges[1:])
    res.slot_count = slot_count / max(slot_time[0], 1e-300)
    res.slot_flux = slot_flux / max(slot_time[0], 1e-300)
    if res.error is not None:
        return res
    mids, cds = [], []
    for start in np.arange(t_from, t_end - 0.5 * window, window):
        w = (res.time >= start) & (res.time < start + window)
        if np.count_nonzero(w) < 3:
            continue
        slope = np.polyfit(res.time[w], res.head[w], 1)[0]
        mids.append(start + 0.5 * window)
        cds.append(-B * slope / (D * math.sqrt(2.0 * g * float(np.mean(res.head[w])))))
    res.window_time, res.window_cd = np.array(mids), np.array(cds)
    late = res.time >= t_from
    ratio = res.jet_speed[late] / np.sqrt(2.0 * g * (res.head[late] + 0.5 * D))
    if len(cds) and np.all(np.isfinite(ratio)):
        res.discharge = float(np.mean(cds))
        res.discharge_spread = float(np.max(np.abs(res.window_cd - res.discharge)))
        res.jet_ratio = float(np.mean(ratio))
    else:
        res.error = "no jet below the orifice, or too few samples to fit the level"
    return res


def plot_torricelli(res: TorricelliResult, path: Path) -> None:
    """The discharge coefficient of each window against time, with Kirchhoff's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    if len(res.window_time):
        ax.plot(res.window_time, res.window_cd, "o-", color="C0", ms=4,
                label=f"sph_gym, D/dx = {res.orifice / res.spacing:g}")
    ax.axhline(SLOT_CONTRACTION, color="k", ls="--", lw=1,
               label=r"Kirchhoff $\pi / (\pi + 2)$")
    for sign in (-1, 1):
        ax.axhline(SLOT_CONTRACTION * (1 + sign * DISCHARGE_TOL), color="0.6", ls=":", lw=0.8)
    ax.set_ylim(0.5, 0.72)
    ax.set_xlabel("t (s), middle of each window")
    ax.set_ylabel(r"$C_d = Q / (D \sqrt{2 g h})$")
    ax.set_title(f"Draining through a slot: Cd = {res.discharge:.4f}"
                 + (" (diverged)" if res.error else ""), fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ============================================================================ wall volume
@dataclass
class WallVolumeResult:
    """Figures of :func:`wall_volume`."""

    spacing: float
    h: float
    analytic_volume: float
    volume_max_rel_error: float  # interior particles (>= h from the ends)
    floor_row_density: float  # mean rho/rho0, first fluid row above the floor, off corners
    wall_column_density: float  # mean rho/rho0, first fluid column next to the left wall
    bulk_density: float  # mean rho/rho0, >= 2h from every wall and the free surface
    lattice_density: float  # rho/rho0 of an infinite lattice (sum of V W): the bulk's ideal
    wall_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    volumes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    row_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    row_density: np.ndarray = field(default_factory=lambda: np.zeros(0))

    name = "wall_volume"

    def measures(self) -> list[Measure]:
        return [
            Measure("boundary volume, max rel. error (interior)", self.volume_max_rel_error,
                    f"{self.analytic_volume:.6g} m^2 (analytic)", f"< {WALL_VOLUME_TOL:g}",
                    self.volume_max_rel_error < WALL_VOLUME_TOL),
            Measure("first row above floor, rho/rho0 - 1", 100 * (self.floor_row_density - 1),
                    "0 %", f"within {100 * WALL_DENSITY_TOL:g} %",
                    abs(self.floor_row_density - 1) < WALL_DENSITY_TOL, "%"),
            Measure("first column at side wall, rho/rho0 - 1",
                    100 * (self.wall_column_density - 1), "0 %",
                    f"within {100 * WALL_DENSITY_TOL:g} %",
                    abs(self.wall_column_density - 1) < WALL_DENSITY_TOL, "%"),
            Measure("bulk, rho/rho0 - 1", 100 * (self.bulk_density - 1),
                    f"{100 * (self.lattice_density - 1):.3g} % (lattice sum)", "reported",
                    None, "%"),
        ]


def wall_volume(spacing: float = 0.025) -> WallVolumeResult:
    """Akinci volumes of a straight wall (:func:`sph_gym.boundary.sample_polyline`, open,
    length 40 spacings) against :func:`sph_gym.boundary.straight_wall_volume` for the
    particles at least the boundary kernel support from both ends (the default boundary model's
    sampling and kernel); and rho/rho0 of a fluid lattice filling
    ``[0, 1] x [0, 0.5]`` of a closed unit tank before any step (neighbours and densities
    only): the first row above the floor and the first column at the left wall, both at
    least ``2h`` from the corners and the free surface, and the bulk."""
    h = 2.0 * spacing
    width, depth = 1.0, 0.5
    scene = Scene(spacing=spacing, tank=Tank(lo=(0.0, 0.0), hi=(width, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(width, depth))])
    # the wall as the default boundary model samples it and sees it
    hb, sampling = scene.boundary_support, scene.boundary_sampling
    length = 40 * spacing
    pts = sample_polyline([[0.0, 0.0], [length, 0.0]], sampling, closed=False)
    vol = boundary_volumes(pts, hb)
    s = pts[:, 0]
    interior = (s >= hb - 1e-12) & (s <= length - hb + 1e-12)
    v0 = straight_wall_volume(sampling, hb)
    rel = float(np.max(np.abs(vol[interior] - v0)) / v0)

    sim = Simulation(scene)
    rho = _densities_now(sim)
    x = sim.positions
    off_x = (x[:, 0] > 2 * h) & (x[:, 0] < width - 2 * h)
    off_y = (x[:, 1] > 2 * h) & (x[:, 1] < depth - 2 * h)
    floor_row = off_x & (x[:, 1] < spacing)
    wall_col = off_y & (x[:, 0] < spacing)
    bulk = off_x & off_y
    rows = np.floor(x[off_x, 1] / spacing).astype(np.int64)
    ry = np.array([x[off_x, 1][rows == k].mean() for k in np.unique(rows)])
    rr = np.array([rho[off_x][rows == k].mean() for k in np.unique(rows)])
    # the lattice sum V sum_j W_ij of an infinite square lattice, the bulk's ideal value
    k = np.arange(-3, 4)
    X, Y = np.meshgrid(k * spacing, k * spacing)
    from .kernels import kernel_w

    lattice = float(np.sum(kernel_w(np.hypot(X, Y), h)) * spacing * spacing)
    return WallVolumeResult(spacing=spacing, h=h, analytic_volume=v0, volume_max_rel_error=rel,
                            floor_row_density=float(rho[floor_row].mean()),
                            wall_column_density=float(rho[wall_col].mean()),
                            bulk_density=float(rho[bulk].mean()), lattice_density=lattice,
                            wall_s=s, volumes=vol, row_y=ry, row_density=rr)


def plot_wall_volume(res: WallVolumeResult, path: Path) -> None:
    """Boundary volumes along the wall, and rho/rho0 of each fluid row against height."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    a1.plot(res.wall_s / res.spacing, res.volumes / res.spacing**2, "o", ms=3,
            label="boundary_volumes")
    a1.axhline(res.analytic_volume / res.spacing**2, color="k", lw=1,
               label="straight_wall_volume")
    a1.set_xlabel("position along the wall / dx")
    a1.set_ylabel(r"$V_k / dx^2$")
    a1.legend(fontsize=8)
    a2.plot(res.row_density, res.row_y / res.spacing, "o-", ms=3)
    a2.axvline(1.0, color="k", lw=1)
    a2.axvspan(1 - WALL_DENSITY_TOL, 1 + WALL_DENSITY_TOL, color="C2", alpha=0.15)
    a2.set_xlim(0.98, 1.02)  # the free-surface rows (deficient by design) fall off scale
    a2.set_xlabel(r"row mean $\rho/\rho_0$ (step 0; free-surface rows off scale)")
    a2.set_ylabel("height y / dx")
    fig.suptitle(f"Akinci wall, dx = {res.spacing:g} m", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ================================================================================ runner
def _coupling(name: str):
    """``sph_gym.validation_coupling.<name>``, imported when called: that module imports
    this one (for :class:`Measure`), so it cannot be imported at the top of this one."""

    def call(*args, **kwargs):
        from . import validation_coupling

        return getattr(validation_coupling, name)(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    return call


CHECKS = {
    "hydrostatic_dfsph": (hydrostatic, plot_hydrostatic,
                          "Hydrostatic tank, DFSPH"),
    "hydrostatic_wcsph": (hydrostatic, plot_hydrostatic,
                          "Hydrostatic tank, WCSPH"),
    "dam_break": (dam_break, plot_dam_break, "Dam break, surge front (Martin & Moyce 1952)"),
    "standing_wave": (standing_wave, plot_standing_wave,
                      "Standing wave, first sloshing mode (linear theory)"),
    "cell_vortex": (cell_vortex, plot_cell_vortex,
                    "Cell vortex, a steady flow that only viscosity may decay"),
    "elliptical_drop": (elliptical_drop, plot_elliptical_drop,
                        "Elliptical drop, a free surface under large strain (Monaghan 1994)"),
    "free_slip": (free_slip, plot_free_slip,
                  "Free slip, fluid gliding along a wall without friction"),
    "no_slip": (no_slip, plot_free_slip,
                "No slip, the fluid's viscosity at the wall (Stokes' first problem)"),
    "oscillating_cylinder": (oscillating_cylinder, plot_oscillating_cylinder,
                             "Oscillating cylinder, Stokes' second problem around a circle"),
    "channel_flow": (channel_flow, plot_channel_flow,
                     "Channel flow started from rest, a periodic tank (Morris et al. 1997)"),
    "couette_flow": (couette_flow, plot_channel_flow,
                     "Couette flow started from rest, a sliding lid (Morris et al. 1997)"),
    "lid_driven_cavity": (lid_driven_cavity, plot_lid_driven_cavity,
                          "Lid-driven cavity, Re = 100 (Ghia, Ghia & Shin 1982)"),
    "wall_volume": (wall_volume, plot_wall_volume,
                    "Akinci boundary volumes and wall density"),
    "torricelli": (torricelli, plot_torricelli,
                   "Draining through a slot (Torricelli, Kirchhoff's contraction)"),
    **{f"archimedes_{shape}_{ratio:g}": (
        _coupling("archimedes"), _coupling("plot_archimedes"),
        f"Archimedes, floating {shape}, density ratio {ratio:g}")
       for shape in ("box", "circle") for ratio in (0.3, 0.7)},
    "momentum": (_coupling("momentum"), _coupling("plot_momentum"),
                 "Momentum of body and fluid, Newton's third law"),
    "resting": (_coupling("resting"), _coupling("plot_resting"),
                "Heavy body sinking to rest on the floor"),
    "crowd": (_coupling("crowd"), _coupling("plot_crowd"),
              "Five bodies at once for a long run, two of them dropped in"),
}


def passed(result) -> bool:
    """A check passes when it did not diverge and every judged figure is within tolerance."""
    if getattr(result, "error", None):
        return False
    return all(m.passed is not False for m in result.measures())


def _describe(name: str, res) -> str:
    if name.startswith("hydrostatic"):
        return (f"dx = {res.spacing:g} m, {res.n_fluid} fluid particles, tank "
                f"{res.width:g} x {1.5 * res.depth:g} m filled to {res.depth:g} m, settled "
                f"{res.settle_time:g} s in {res.steps} steps ({res.wall_seconds:.1f} s wall)"
                + (f", gravity ramped over {res.gravity_ramp:g} s" if res.gravity_ramp else ""))
    if name == "dam_break":
        return (f"{res.method.upper()}, dx = {res.spacing:g} m, column a = {res.column:g} m "
                f"(a/dx = {res.column / res.spacing:g}, {res.n_fluid} fluid particles), tank "
                f"length {res.tank_length:g} m, t_end = {res.t_end:.3g} s in {res.steps} steps "
                f"({res.wall_seconds:.1f} s wall)")
    if name == "standing_wave":
        return (f"{res.method.upper()}, dx = {res.spacing:g} m (H/dx = "
                f"{res.depth / res.spacing:g}, {res.n_fluid} fluid particles), a closed tank "
                f"{res.length:g} m long filled {res.depth:g} m deep, settled {res.settle_time:g} "
                f"s, then the first sloshing mode started from a flat surface at amplitude "
                f"{res.amplitude:g} m (k A = {math.pi * res.amplitude / res.length:.3g}); "
                f"{res.steps} steps in all ({res.wall_seconds:.1f} s wall). Signal: mean(y "
                "cos k x) over the fluid particles after every step; period: the mean time "
                "from each zero crossing to the next but one; decay rate from its swings.")
    if name == "cell_vortex":
        return (f"{res.method.upper()}, pressure gradient {res.pressure_gradient!r}, dx = "
                f"{res.spacing:g} m "
                f"({res.n_fluid} fluid particles), the standing wave's tank settled "
                f"{res.settle_time:g} s, then every particle given the velocity of the cell "
                f"psi = sin(pi x / L) sin(pi y / H) at largest speed {res.speed:g} m/s; "
                f"{res.steps} steps in all ({res.wall_seconds:.1f} s wall). Amplitude: the "
                f"velocity field projected on the cell, every {VORTEX_SAMPLE:g} s for "
                f"{res.duration:g} s.")
    if name == "elliptical_drop":
        return (f"{res.method.upper()}, pressure gradient {res.pressure_gradient!r}, dx = "
                f"{res.spacing:g} m ({res.n_fluid} fluid particles, R/dx = "
                f"{res.radius / res.spacing:g}), no gravity: a drop of radius {res.radius:g} m "
                f"released with the velocity (-A0 x, A0 y), A0 = {res.strain_rate:g} 1/s, run "
                f"to A0 t = {res.strain_rate * res.t_end:.3g} in {res.steps} steps "
                f"({res.wall_seconds:.1f} s wall). Semi-axes from the particles' second "
                f"moments, {DROP_SAMPLES} times, against the ellipse that the Euler equations "
                "give (Monaghan 1994).")
    if name in ("free_slip", "no_slip"):
        return (f"{res.method.upper()}, {res.boundary_pressure!r} wall, dx = {res.spacing:g} m "
                f"({res.n_fluid} fluid particles), viscosity {res.viscosity:g} m^2/s "
                f"({res.viscosity_model!r} Laplacian), "
                + (f"wall friction {res.friction:g}" if res.friction else "no wall friction")
                + (f", wall viscosity {res.wall_viscosity:g} m^2/s" if res.wall_viscosity
                   else "")
                + f": a slab {res.depth:g} m deep and {50 * res.depth:g} m long "
                f"starts gliding at {res.speed:g} m/s along the floor of a tank "
                f"{60 * res.depth:g} m long, {res.t_end:g} s in {res.steps} steps "
                f"({res.wall_seconds:.1f} s wall). The mean horizontal speed of the middle "
                f"{30 * res.depth:g} m of the slab (moving with it) every {SLIP_SAMPLE:g} s; "
                "the speed it lost, averaged over the samples, against what a no-slip floor "
                "takes at the same times, 2 sqrt(nu t / pi) / H of U (Stokes' first "
                "problem).")
    if name == "oscillating_cylinder":
        return (f"DFSPH, {res.boundary_pressure!r} wall, {res.pressure_gradient!r} pressure "
                f"push, dx = {res.spacing:g} m ({res.n_fluid} fluid particles), viscosity "
                f"{res.viscosity:g} m^2/s ({res.viscosity_model!r} Laplacian) and the wall "
                f"viscosity at it: a circle of radius {res.radius:g} m in a tank 2 m x 1.1 m "
                f"of water turns to and fro about its centre, {res.angle_amplitude:g} rad at "
                f"a period of {res.period:g} s (surface speed U0 = "
                f"{res.surface_speed:.4g} m/s, layer depth delta = sqrt(2 nu / omega) = "
                f"{res.layer:.4g} m); {res.steps} steps ({res.wall_seconds:.1f} s wall). The "
                "first harmonic of the mean azimuthal speed in rings one spacing wide, "
                "fitted over the last two periods, against the exact "
                "U0 K1(lambda r) / K1(lambda R), lambda = sqrt(i omega / nu).")
    if name == "channel_flow":
        return (f"{res.method.upper()}, {res.boundary_pressure!r} wall, "
                f"{res.pressure_gradient!r} pressure push, dx = {res.spacing:g} m (H/dx = "
                f"{res.depth / res.spacing:g}, {res.n_fluid} fluid particles), viscosity "
                f"{res.viscosity:g} m^2/s ({res.viscosity_model!r} Laplacian) and the wall "
                f"viscosity at it: a periodic tank {res.width:g} m long filled "
                f"{res.depth:g} m deep, open above, gravity tilted to pull the water along "
                f"the floor at {res.force:.4g} m/s^2 (steady surface speed U = "
                f"{res.speed:g} m/s; slowest mode T = 4 H^2 / (pi^2 nu) = "
                f"{res.time_scale:.4g} s), from rest; {res.steps} steps "
                f"({res.wall_seconds:.1f} s wall). Each row's mean speed at t = "
                + ", ".join(f"{f:g}" for f in CHANNEL_SAMPLES)
                + " T against the series solution at the row's mean height.")
    if name == "couette_flow":
        return (f"{res.method.upper()}, {res.boundary_pressure!r} wall, "
                f"{res.pressure_gradient!r} pressure push, dx = {res.spacing:g} m (L/dx = "
                f"{res.depth / res.spacing:g}, {res.n_fluid} fluid particles), viscosity "
                f"{res.viscosity:g} m^2/s ({res.viscosity_model!r} Laplacian) and the wall "
                f"viscosity at it: a periodic tank {res.width:g} m long and {res.depth:g} m "
                f"high, full of water, no gravity; its lid slides at U = {res.speed:g} m/s "
                f"from t = 0 (slowest mode T = L^2 / (pi^2 nu) = {res.time_scale:.4g} s); "
                f"{res.steps} steps ({res.wall_seconds:.1f} s wall). Each row's mean speed at "
                "t = " + ", ".join(f"{f:g}" for f in CHANNEL_SAMPLES)
                + " T against the series solution at the row's mean height.")
    if name == "lid_driven_cavity":
        return (f"{res.method.upper()}, dx = {res.spacing:g} m (L/dx = "
                f"{res.size / res.spacing:g}, {res.n_fluid} fluid particles), viscosity "
                f"{res.viscosity:g} m^2/s ({res.viscosity_model!r} Laplacian) and the wall "
                f"viscosity at it: a closed tank {res.size:g} m square, full of water, no "
                f"gravity; its lid slides at U = {res.speed:g} m/s (Re = "
                f"{res.reynolds:g}) from rest to t = {res.t_end:g} s; {res.steps} steps "
                f"({res.wall_seconds:.1f} s wall). The velocity along both centre lines, "
                f"averaged over the last {res.average:g} s, against Ghia, Ghia & Shin "
                "(1982) at their grid's points.")
    if name == "torricelli":
        return (f"DFSPH, dx = {res.spacing:g} m ({res.n_fluid} fluid particles), viscosity "
                f"{res.viscosity:g} m^2/s: a vessel {res.width:g} m wide, filled "
                f"{res.depth:g} m deep over its floor's underside, drains through a slot "
                f"{res.orifice:g} m wide ({res.orifice / res.spacing:g} particles across) in "
                "its floor (two spacings thick) into the open tank it stands in; "
                f"{res.t_end:g} s in {res.steps} steps ({res.wall_seconds:.1f} s wall). The "
                "free surface from the vessel's fluid volume every 0.01 s; the flow rate "
                "from a straight fit of it over each 0.1 s from "
                f"{res.t_from:g} s on; Cd = Q / (D sqrt(2 g h)) per window, and their mean.")
    if name.startswith("archimedes"):
        size = f"side {res.size:g} m" if res.shape == "box" else f"diameter {res.size:g} m"
        return (f"DFSPH, a {res.shape} of {size} ({res.size / res.spacing:g} particles across, "
                f"dx = {res.spacing:g} m) and density {1000 * res.ratio:g} kg/m^3 (ratio "
                f"{res.ratio:g} to the fluid), placed upright at its Archimedes draft in the "
                f"middle of a tank {6 * res.size:g} m wide filled {3 * res.size:g} m deep "
                f"({res.n_fluid} fluid particles), gravity ramped over 0.3 s, run "
                f"{res.settle_time:g} s in {res.steps} steps ({res.wall_seconds:.1f} s wall). "
                "Submerged fraction: area of the body's outline below the still-water level "
                "(where the fluid's rest volume, n dx^2, plus the body's area below the level "
                "fill the tank's width) over the outline's area, every 0.02 s; the judged "
                "figure is its mean over the last half of the run.")
    if name == "momentum":
        return (f"DFSPH, no gravity, no walls: a 0.12 x 0.08 m box of density 700 kg/m^3 "
                f"thrown at (2, 0.3) m/s and spinning at 1 rad/s into a 0.6 x 0.6 m blob of "
                f"fluid at rest (dx = {res.spacing:g} m, {res.n_fluid} fluid particles, "
                f"boundary friction {res.friction:g}), {res.t_end:g} s in {res.steps} steps "
                f"({res.wall_seconds:.1f} s wall). Total linear momentum of body and fluid "
                "after every step, against the initial one; and, per step, the body's "
                "impulse from the fluid plus the fluid's momentum change (Newton's third "
                "law), over the body's initial momentum.")
    if name == "resting":
        return (f"DFSPH, a 0.2 x 0.1 m box of density {1000 * res.ratio:g} kg/m^3 (ratio "
                f"{res.ratio:g}) tilted by 0.3 rad, released at rest fully immersed (centre "
                "0.15 m below the surface) in a tank 1.2 m wide filled 0.6 m deep "
                f"(dx = {res.spacing:g} m, {res.n_fluid} fluid particles), {res.t_end:g} s "
                f"in {res.steps} steps ({res.wall_seconds:.1f} s wall). It sinks, hits the "
                "floor and must come to rest on it. The gap is the smallest vertical "
                "distance between the body's and the floor's boundary particles over the "
                "contact distance (twice the boundary layer depth: 1 when the true surfaces "
                "touch), over every step; fluid particles inside the body's outline are "
                "counted after every step.")
    if name == "crowd":
        return (f"DFSPH, dx = {res.spacing:g} m ({res.n_fluid} fluid particles), a tank 1.2 m "
                "wide filled 0.4 m deep, five 0.1 m bodies: boxes of density ratio 0.1 and "
                "0.8 (the latter touching the right wall) and a circle of 0.5 afloat, a "
                "circle of 3 and a tilted box of 0.3 dropped from 0.3 and 0.5 m above the "
                f"water, {res.t_end:g} s in {res.steps} steps ({res.wall_seconds:.1f} s "
                "wall). A fluid particle whose centre is inside a body's outline is counted "
                "and its depth below the surface measured every step (none may be inside; "
                "leaking through would take it to the boundary layer, 0.61 dx behind the "
                "surface). Solids: the closest particles of two different "
                "solids, every 10 steps, over the contact distance. Kinetic energy (fluid "
                "and bodies) every 10 steps: its largest value in the last quarter of the "
                "run over its largest in the run (the splash).")
    return f"dx = {res.spacing:g} m, h = {res.h:g} m"


def _setting(item: str) -> tuple[str, object]:
    """``KEY=VALUE`` of ``validate --set``: the value as TOML/JSON reads it (true, 2,
    0.5), or as a string."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ValueError(f"--set takes KEY=VALUE, got {item!r}")
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        value = text
    return key.strip(), value


def write_report(results: dict, out: Path, quick: bool, settings: dict | None = None
                 ) -> Path:
    """``out/report.md``: a table of every figure and a section per check."""
    extra = ("Solver settings: " + ", ".join(f"`{k} = {v!r}`" for k, v in settings.items())
             + ". ") if settings else ""
    lines = ["# sph_gym physics validation", "",
             f"Date: {time.strftime('%Y-%m-%d')}. "
             f"Mode: {'quick (test resolutions)' if quick else 'full'}. " + extra +
             f"Overall: **{'PASS' if all(passed(r) for r in results.values()) else 'FAIL'}**.",
             "", "| check | quantity | measured | reference | tolerance | result |",
             "|---|---|---|---|---|---|"]

    def cell(text) -> str:  # a "|" in a cell would end it
        return str(text).replace("|", "\\|")

    for name, res in results.items():
        for m in res.measures():
            verdict = "reported" if m.passed is None else ("pass" if m.passed else "**FAIL**")
            lines.append(f"| {name} | {cell(m.quantity)} | {cell(m.value_text())} | "
                         f"{cell(m.reference)} | {cell(m.tolerance)} | {verdict} |")
    lines.append("")
    for name, res in results.items():
        lines += [f"## {CHECKS[name][2]}", "", _describe(name, res), ""]
        if getattr(res, "error", None):
            lines += [f"**Run failed:** {res.error}", ""]
        lines += [f"![{name}]({name}.png)", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def run_check(name: str, quick: bool = True):
    """Run one named check at the ``--quick`` or the full resolution."""
    func = CHECKS[name][0]
    return func(**(QUICK if quick else FULL)[name])


def main(argv: list[str] | None = None) -> int:
    """``python -m sph_gym validate [--out DIR] [--quick] [--only NAME ...]``; exit code 0
    if every check passes, 1 otherwise."""
    ap = argparse.ArgumentParser(prog="sph_gym validate",
                                 description="Run the physics validation checks and write "
                                 "DIR/report.md with PNG plots.")
    ap.add_argument("--out", default="validation-report", help="output folder "
                    "(default: %(default)s)")
    ap.add_argument("--quick", action="store_true",
                    help="coarse resolutions (those of the test suite), seconds per check")
    ap.add_argument("--only", nargs="+", choices=list(CHECKS), metavar="NAME",
                    help=f"run only these checks: {', '.join(CHECKS)}")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a solver setting for every check's scenes where the check leaves "
                    "it at its default (repeatable), e.g. --set boundary_pressure=mirrored "
                    "(the default until 2026-12-18) or --set residual_filter=false")
    args = ap.parse_args(argv)
    try:
        overrides = dict(_setting(item) for item in args.set)
        with solver_defaults(**overrides):
            pass  # the settings are checked before any simulation time is spent
    except (SceneError, ValueError) as e:
        ap.error(str(e))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        ap.error(f"--out {args.out!r}: a file is in the way of that folder")
    except OSError as e:
        ap.error(f"--out {args.out!r}: cannot create the folder ({e.strerror})")
    results = {}
    with solver_defaults(**overrides):
        for name in args.only or list(CHECKS):
            t0 = time.perf_counter()
            res = run_check(name, quick=args.quick)
            CHECKS[name][1](res, out / f"{name}.png")
            results[name] = res
            ok = passed(res)
            print(f"{name}: {'pass' if ok else 'FAIL'} ({time.perf_counter() - t0:.1f} s)")
            for m in res.measures():
                flag = "" if m.passed is None else (" ok" if m.passed else " FAIL")
                print(f"    {m.quantity}: {m.value_text()} (tolerance {m.tolerance}){flag}")
            if getattr(res, "error", None):
                print(f"    run failed: {res.error}")
    report = write_report(results, out, args.quick, overrides)
    print(f"report: {report}")
    return 0 if all(passed(r) for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
