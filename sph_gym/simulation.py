"""The simulation: owns the particles, the solver and (later) the rigid bodies.

``Simulation.step()`` reads as the algorithm (Bender & Koschier 2017, alg. 1, with Akinci
2012 boundaries):

    neighbours -> densities and DFSPH factors -> divergence-free solve ->
    non-pressure forces -> CFL time step -> velocity kick -> pressure solve ->
    positions drift -> checks -> solids to their new poses, fluid kept out of them

The state is plain numpy arrays; :meth:`Simulation.save` writes all of it, and a run
continued from a saved state is bit-identical to one that never stopped.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numba
import numpy as np

from .boundary import (
    boundary_volumes,
    contour_links,
    periodic_tank_particles,
    tank_links,
    tank_particles,
    wall_viscosity_ratio,
)
from .coupling import (
    KEEP_OUT_MARGIN,
    body_factor,
    coupled_pairs,
    friction_reaction,
    pressure_reaction,
)
from .fluid import (
    density_and_factor,
    drift,
    first_bad_particle,
    gradient_correction,
    kick,
    non_pressure_acceleration,
    wrap_periodic,
)
from .neighbors import (
    WORK_BOUNDARY_PAIRS,
    WORK_FLUID_PAIRS,
    WORK_GROWTH,
    Grid,
    NeighborList,
    bin_points,
    find_neighbors,
    neighbor_work,
    period_arg,
    separation,
    work_pairs_needed,
)
from .rigid import (
    DYNAMIC,
    KINDS,
    KINEMATIC,
    DelayedOscillation,
    Oscillation,
    contact_constraints,
    contact_distances,
    contact_impulses,
    film_particles,
    place_particles,
    reduce_to_bodies,
)
from .scene import BOUNDARY_MODELS, Scene, SceneError, short_repr
from .solvers import SOLVER_CLASSES
from .stepper import (
    ADVANCE_SERIAL,
    KEEP_OUT_SERIAL,
    LAST_SIZE,
    METHOD_DFSPH,
    METHOD_WCSPH,
    MOTION_COLUMNS,
    STEP_SERIAL,
    UNTIL_SLACK,
)
from .stepper import advance as compiled_advance
from .stepper import keep_out as compiled_keep_out
from .stepper import step as compiled_step

STATE_VERSION = 1
METHOD_CODES = {"dfsph": METHOD_DFSPH, "wcsph": METHOD_WCSPH}  # for the compiled step

# a body whose density is below this fraction of the fluid's is light (the hint of a
# runaway body's error: such a body may need shorter steps or a finer spacing)
LIGHT_BODY_RATIO = 0.25
# a dynamic body lighter than this many fluid particles is not resolved by the coupling
# (a warning; docs/validation.md, "Light bodies")
UNRESOLVED_BODY_PARTICLES = 0.5
# a fluid particle this far below rest density has a free surface (_fills_its_container)
FREE_SURFACE_DEFICIT = 0.05
# ... unless it lies within this many kernel supports h of a solid's or a body's boundary
# particle: then it is in a gap left where the fluid's lattice was cut around it
# (_fills_its_container)
GAP_REACH = 2.0
# per step, of the pressure peak the time step follows (Solver.pressure_cfl): a spike is
# forgotten within some ten steps (0.9^7 = 0.48), so that dt does not swing with the
# pressure from step to step, but is not held for a hundred steps after it (0.995 until
# 2026-12-18: 1.3 to 1.4 times the steps; docs/performance.md, optimisation 10)
PRESSURE_PEAK_DECAY = 0.9
# Below this many fluid particles the compiled step runs its serial build even with
# several Numba threads (Simulation._serial): on 2 cores the two builds broke even at
# about 400 to 500 fluid particles of the reference dam break (docs/performance.md,
# optimisation 8, which also has what the environments gained on one thread)
SERIAL_BELOW = 500
# Explicit viscosity is stable for dt <= 2 / |lambda_max| of the SPH Laplacian of
# sph_gym.fluid; on a square lattice at h = 2 dx that is 0.0382 h^2 / nu (Fourier analysis,
# tests/test_physics.py::test_viscous_time_step_is_stable); 0.05 grew a lattice mode in
# a tank at rest within 20 steps. 80 % of the limit:
VISCOUS_CFL = 0.03
# the most sequential-impulse sweeps over the contacts of a step, for boundary particles
# one spacing apart (they stop once converged, rigid.CONTACT_TOLERANCE); solids sampled
# more finely have more contacts along a face and get proportionally more (Simulation.
# contact_iterations). A fixed 10 sweeps were not enough: a box under a sliding box crept
# 3.8e-5 m on the floor with 10 at half-spacing sampling, 0.0 with 16; a tilted box
# landing on a corner kept 0.12 m/s of its 0.84 against 0.21 converged
CONTACT_ITERATIONS = 500
CONTACT_BIAS = 0.2  # fraction of a contact's overlap removed per step
# contacts are also made up to this fraction of the contact distance beyond it, as
# speculative contacts that stop two solids closing the gap too far in one step (see
# rigid.contact_impulses): a body resting on a wall settles instead of rocking
CONTACT_MARGIN = 0.25

# Boundary pressure force (Solver.boundary_pressure; scene.BOUNDARY_MODELS). Akinci 2012
# eq. 9 gives a boundary particle the fluid particle's own pressure, -m_i Psi_k p_i /
# rho_i^2 grad W_ik (mirror 1). Seen through the fluid's kernel, such a wall pushes the
# first fluid row with 0.57 of what a mirrored fluid would (boundary.wall_push_ratio), so
# that row must carry about 1.6 times the hydrostatic pressure, and the pressure then
# oscillates row by row into the fluid (measured: +59 %, -10 %, +16 %, ... of rho0 g d).
# "mirrored" (pressure mirroring: Koschier et al. 2019, "SPH Techniques for
# the Physics Based Simulation of Fluids and Solids", sec. 5.1; Band et al. 2018), gives
# the boundary particle the pressure of the fluid particle, -m_i Psi_k 2 p_i / rho_i^2
# grad W_ik, which is hydrostatic within a few per cent down to the first row. Its price:
# the second half of that force is not the gradient of anything the pressure solve holds
# constant (the solve's velocity change is not the adjoint of the density change it
# measures), so the wall does work on the fluid: an inviscid column 1 m deep gains energy
# without bound, and with the default viscosity a deep column at rest keeps moving
# (docs/validation.md, "The mirrored wall does work"). "akinci", the default, keeps eq. 9,
# which does no work, and sees the wall through a shorter kernel
# (boundary.balanced_wall_support: 1.14 spacings, boundary particles every half spacing),
# at which the wall pushes the first row exactly as a mirrored fluid would, so the
# pressure next to walls is hydrostatic too; its solve runs with the residual filter and
# the two-step warm start (scene.BOUNDARY_MODELS).


class SimulationError(RuntimeError):
    """The simulation diverged; the message says at which step, where and why."""


class UnresolvedBodyWarning(UserWarning):
    """A dynamic body lighter than the coupling resolves (less than half a fluid
    particle's mass): it may be thrown by a pressure solve."""


@dataclass
class StepInfo:
    """Diagnostics of one time step."""

    step: int
    time: float  # simulated time at the end of the step, s
    dt: float  # s
    pressure_iterations: int
    divergence_iterations: int
    # mean compression max(rho/rho0 - 1, 0) the solver reached (DFSPH, a fluid that fills
    # its container: above the mean density, Simulation.confined)
    density_error: float
    divergence_error: float  # mean density change per step left by the divergence solve
    max_speed: float  # m/s
    kept_out: int = 0  # fluid particles put back outside a solid after the step


@dataclass
class StepContext:
    """What the solvers see of the current step (arrays are the simulation's own)."""

    ff: NeighborList
    fb: NeighborList
    V: float
    Vb: np.ndarray
    v: np.ndarray
    vb: np.ndarray
    rho_hat: np.ndarray
    alpha: np.ndarray
    n_neighbors: np.ndarray
    kappa_impulse: np.ndarray
    pressure: np.ndarray
    rho0: float
    speed_of_sound: float
    mirror: float
    coupling: Coupling
    grad_correction: np.ndarray  # (n, 6): L_xx, L_xy, L_yy, scratch (fluid.gradient_correction)
    corrected: bool  # Solver.pressure_gradient == "corrected"
    confined: bool  # Simulation.confined: DFSPH holds the fluid's mean density


@dataclass
class Coupling:
    """What a solver needs to move dynamic bodies during its iterations (strong coupling):
    the fluid-body pairs of the step, the bodies' state (the simulation's own arrays,
    changed in place) and the fluid impulse on each body, accumulated over the step."""

    pair_i: np.ndarray
    pair_s: np.ndarray
    mass: float
    body_of: np.ndarray
    xb: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    inv_mass: np.ndarray
    inv_inertia: np.ndarray
    J: np.ndarray
    L: np.ndarray
    dynamic_particles: np.ndarray


def lattice(lo, hi, spacing: float) -> np.ndarray:
    """Square lattice of cell centres filling [lo, hi] with cells of side ``spacing``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = np.maximum(np.round((hi - lo) / spacing).astype(int), 1)
    gx = lo[0] + (np.arange(n[0]) + 0.5) * spacing
    gy = lo[1] + (np.arange(n[1]) + 0.5) * spacing
    X, Y = np.meshgrid(gx, gy, indexing="xy")
    return np.stack([X.ravel(), Y.ravel()], axis=1)


def _real(value, name: str) -> float:
    """``value`` as a float, if it is one finite real number (not a bool, a string or an
    array of more than one number); else a ValueError naming ``name``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                      np.floating)):
        raise ValueError(f"{name} must be a finite number, got {short_repr(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond the floats
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {short_repr(value)}")
    return v


def _real_pair(value, name: str, what: str) -> np.ndarray:
    """``value`` as a float array of shape (2,), if it is two finite real numbers; else a
    ValueError naming ``name`` and ``what`` they are."""
    a = np.asarray(value) if not isinstance(value, (str, bytes)) else np.asarray([value])
    if a.shape != (2,) or a.dtype.kind not in "iuf" or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be two finite numbers {what}, got {short_repr(value)}")
    return a.astype(np.float64)


def _state_file(path) -> Path:
    """The file :meth:`Simulation.save` writes for ``path`` (and :meth:`Simulation.load`
    reads): ``path`` itself if it ends in ``.npz``, else with ``.npz`` added, as NumPy's
    savez does."""
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def _grid_tuple(g: Grid) -> tuple:
    """A grid as the compiled step takes it: (lo x, lo y, 1 / cell, nx, ny, period in x or
    None: sph_gym.neighbors.period_arg)."""
    return (float(g.lo[0]), float(g.lo[1]), 1.0 / g.cell, int(g.shape[0]), int(g.shape[1]),
            period_arg(g.period))


def _check_thickness(name: str, shape, sample: np.ndarray, spacing: float,
                     depth: float) -> None:
    """A solid thinner than twice the boundary layer's depth is sampled by a single
    particle (its layer lies ``depth`` inside the outline): fine for a small one, but one
    longer than two spacings would let the fluid through it. Refused, naming it."""
    if len(sample) != 1:
        return
    extent = float(np.max(np.ptp(shape.outline(), axis=0)))
    if extent > 2.0 * spacing:
        raise SceneError(
            f"{name} is too thin for spacing {spacing:g}: a single boundary particle samples "
            f"it (the boundary layer lies {depth:.3g} m inside a solid's outline), so fluid "
            f"would pass through its {extent:.3g} m; make it at least {2.0 * depth:.3g} m "
            "thick, or use a smaller spacing")


class Simulation:
    """A 2D SPH simulation of one scene. See the module docstring for the algorithm."""

    def __init__(self, scene: Scene):
        self.scene = scene.validate()
        s = self.scene
        dx = s.spacing
        self.h = s.h
        self.rho0 = float(s.fluid.density)
        self.V = dx * dx  # rest volume of a fluid particle
        self.mass = self.rho0 * self.V
        self.mirror = BOUNDARY_MODELS[s.solver.boundary_pressure]["mirror"]
        self.hb = s.boundary_support  # kernel support between fluid and boundary
        sampling = s.boundary_sampling
        offset = s.boundary_depth

        # boundary particles: one layer per solid, Akinci volumes from its own particles
        # and each particle's neighbours along its solid's contour (local indices here),
        # from which the contacts read the solid's surface and its normal
        solids_x, solids_V, solids_links = [], [], []
        outlines = []
        self.period = s.period  # x period of a periodic tank (0: none)
        self._period = period_arg(self.period)  # as the compiled passes take it
        if s.tank is not None and self.period > 0.0:
            xt, links = periodic_tank_particles(s.tank.lo, s.tank.hi, sampling, offset,
                                                s.tank.closed_top)
            solids_x.append(xt)
            solids_V.append(boundary_volumes(xt, self.hb, self.period, float(s.tank.lo[0])))
            solids_links.append(links)
        elif s.tank is not None:
            xt = tank_particles(s.tank.lo, s.tank.hi, sampling, offset, s.tank.closed_top)
            solids_x.append(xt)
            solids_V.append(boundary_volumes(xt, self.hb))
            solids_links.append(tank_links(len(xt), s.tank.closed_top))
        for k, solid in enumerate(s.solids):
            xs = solid.shape.sample(sampling, offset)  # one closed counter-clockwise contour
            _check_thickness(f"solid[{k}]", solid.shape, xs, dx, offset)
            solids_x.append(xs)
            solids_V.append(boundary_volumes(xs, self.hb))
            solids_links.append(contour_links(len(xs), closed=len(xs) > 1))
            outlines.append(solid.shape)
        self.first_body_particle = sum(len(x) for x in solids_x)
        # the static solids' boundary particles by name, for error messages (_near_solids)
        names = (["the tank's walls"] if s.tank is not None else []) + \
            [f"solid[{k}]" for k in range(len(s.solids))]
        ends = np.cumsum([len(x) for x in solids_x])
        self._static_solids = [(name, int(end - len(x)), int(end))
                               for name, x, end in zip(names, solids_x, ends, strict=True)]
        self._init_bodies(s.bodies, solids_x, solids_V, solids_links)
        self.xb = np.ascontiguousarray(np.concatenate(solids_x), dtype=np.float64)
        self.Vb = np.ascontiguousarray(np.concatenate(solids_V), dtype=np.float64)
        # boundary_next[k], boundary_prev[k]: the particles after and before k along its
        # solid's contour (global indices, -1: none), the solid on the contour's left
        first = np.cumsum([0] + [len(x) for x in solids_x[:-1]])
        links = list(zip(solids_links, first, strict=True))
        self.boundary_next = np.ascontiguousarray(np.concatenate(
            [np.where(n_ >= 0, n_ + f, -1) for (n_, _), f in links]))
        self.boundary_prev = np.ascontiguousarray(np.concatenate(
            [np.where(p_ >= 0, p_ + f, -1) for (_, p_), f in links]))
        self.vb = np.zeros_like(self.xb)
        if s.tank is not None and s.tank.lid_velocity != 0.0:
            # the lid's particles (the tank's top row, its corners included) slide along it
            top = float(s.tank.hi[1]) + offset
            tank_vb = self.vb[:len(solids_x[0])]
            tank_vb[np.abs(self.xb[:len(tank_vb), 1] - top) <= 1e-9 * max(1.0, abs(top)),
                    0] = float(s.tank.lid_velocity)
        self.solid_outlines = [sh.outline() for sh in outlines]
        self._place_bodies(0.0)

        # fluid particles; none inside a solid or closer than half a spacing to it
        # where blocks overlap, the first fills the overlap: a later block's particles
        # inside an earlier block are left out (two lattices offset from each other there
        # made twice the density, which blew up within two steps)
        xs, vs = [], []
        for k, b in enumerate(s.blocks):
            p = lattice(b.lo, b.hi, dx)
            for earlier in s.blocks[:k]:
                lo_e, hi_e = np.asarray(earlier.lo), np.asarray(earlier.hi)
                p = p[~np.all((p > lo_e + 1e-9 * dx) & (p < hi_e - 1e-9 * dx), axis=1)]
            xs.append(p)
            vs.append(np.tile(np.asarray(b.velocity, float), (len(p), 1)))
        x = np.concatenate(xs)
        v = np.concatenate(vs)
        keep = np.ones(len(x), dtype=bool)
        images = [0.0] if self.period == 0.0 else [0.0, -self.period, self.period]
        for shape in outlines + list(s.bodies):
            for shift in images:  # a solid straddling a periodic tank's ends
                keep &= ~shape.contains(x + np.array([shift, 0.0]),
                                        margin=0.5 * dx - 1e-9 * dx)
        if s.tank is not None:
            lo, hi = np.asarray(s.tank.lo), np.asarray(s.tank.hi)
            keep &= np.all((x > lo + 1e-9 * dx) & (x < hi - 1e-9 * dx), axis=1)
        # overlapping blocks: keep the first particle of each lattice site
        _, first = np.unique(np.round(x / (1e-6 * dx)).astype(np.int64), axis=0,
                             return_index=True)
        unique = np.zeros(len(x), dtype=bool)
        unique[first] = True
        keep &= unique
        self.x = np.ascontiguousarray(x[keep])
        self.v = np.ascontiguousarray(v[keep])
        n = len(self.x)
        if n == 0:
            raise ValueError("no fluid particle is left after removing those inside solids")

        lo, hi = s.domain
        self.domain = (lo, hi)
        # what fluid and bodies must stay in: the domain, but above an open tank whose
        # domain is derived they may rise without limit (a splash, which gravity brings
        # back; a jet up a wall reaches several times the tank's height). Particles above
        # the grid lie in its top row of cells, which the neighbour search still finds
        # exactly.
        self.bounds = (lo, hi)
        if s.tank is not None and not s.tank.closed_top and s.domain_hi is None:
            self.bounds = (lo, np.array([hi[0], np.inf]))
        if self.period > 0.0:  # x wraps around: the grid tiles the period exactly
            self.grid = Grid.covering((lo[0], lo[1] - self.h), (hi[0], hi[1] + self.h), self.h,
                                      period=self.period)
        else:
            self.grid = Grid.covering(lo - self.h, hi + self.h, self.h)
        self.keep_out = self._keep_out_params(offset)
        # contacts: two solids' true surfaces touch when their sampled surfaces are
        # contact_distance apart; contacts are made up to contact_reach; a particle at that
        # distance in front of a segment of another solid (at most ``spacing`` long) is
        # within contact_radius of the segment's first end
        self.contact_distance = 2.0 * offset
        # with fluid between them, solids of a boundary model that leaves films touch
        # when their true surfaces are its film thickness apart (0: the model has none)
        film = BOUNDARY_MODELS[s.solver.boundary_pressure]["film"]
        self.film_distance = 0.0 if film is None else 2.0 * offset + film * dx
        self.contact_iterations = int(math.ceil(CONTACT_ITERATIONS * dx / sampling - 1e-9))
        self.contact_reach = (1.0 + CONTACT_MARGIN) * self.contact_distance
        self.contact_radius = math.sqrt(self.contact_reach**2 + dx * dx) * (1.0 + 1e-9)
        # the same for contacts through a film, searched only when a body has one
        self.film_reach = (1.0 + CONTACT_MARGIN) * self.film_distance
        self.film_radius = (math.sqrt(self.film_reach**2 + dx * dx) * (1.0 + 1e-9)
                            if self.film_distance > 0.0 else 0.0)
        r = max(self.contact_radius, self.film_radius)
        if r <= self.h:
            self._contact_grid = self.grid
        elif self.period > 0.0:
            self._contact_grid = Grid.covering((lo[0], lo[1] - r), (hi[0], hi[1] + r), r,
                                               period=self.period)
        else:
            self._contact_grid = Grid.covering(lo - r, hi + r, r)
        outside = (self.xb < lo) | (self.xb > hi)
        if self.period > 0.0:  # a solid may straddle a periodic tank's ends
            outside[:, 0] = False
        bad = np.any(outside, axis=1)
        if np.any(bad):
            raise ValueError(f"{int(bad.sum())} boundary particles lie outside the domain "
                             f"{lo.tolist()}..{hi.tolist()}: enlarge domain_lo/domain_hi")

        self.rho_hat = np.ones(n)
        self.alpha = np.zeros(n)
        self.n_neighbors = np.zeros(n, dtype=np.int64)
        self.corrected = s.solver.pressure_gradient == "corrected"
        # the kernel gradient correction of each fluid particle, when it is used
        # (L_xx, L_xy, L_yy, then the push's scratch: sph_gym.fluid.apply_pressure)
        self.grad_correction = np.zeros((n if self.corrected else 0, 6))
        self.pressure = np.zeros(n)
        self.kappa_impulse = np.zeros(n)
        self.acc = np.zeros((n, 2))
        self.solver = SOLVER_CLASSES[s.solver.method](s.solver, n)
        self.time = 0.0
        self.step_count = 0
        # the scene's speed of sound as it is now, for the whole run: derived from the
        # motions the scene sets (Scene.start_speed), which an env may replace later
        self.speed_of_sound = float(s.speed_of_sound)
        self.dt = float(s.solver.dt_max)  # the divergence solve of step 0 uses this
        if s.solver.method == "wcsph":
            self.dt = min(self.dt, s.solver.cfl * dx / self.speed_of_sound)
        self.last_info: StepInfo | None = None
        self.pressure_peak = 0.0  # Pa, see _time_step
        self._compiled = None  # the argument tuples of the compiled step, made at step 1
        # the compiled step's neighbour lists are built into these, kept from step to step
        # (both are built for the fluid particles, one after the other: one scratch of
        # accepted slots serves both)
        ff_work = neighbor_work(n, n, self.grid, WORK_FLUID_PAIRS * n)
        self._work = (ff_work, neighbor_work(n, len(self.xb), self.grid,
                                             WORK_BOUNDARY_PAIRS * n, slots=ff_work[5]))
        self._clock = np.zeros(4)  # time, dt, pressure peak, step count: see advance()
        self._motion = np.zeros((self.n_bodies, MOTION_COLUMNS))
        self._gravity = np.array([*s.gravity, s.gravity_ramp], dtype=np.float64)
        self._body_radius = np.array([
            float(np.max(np.hypot(*self.body_local[self.body_of == b].T)))
            for b in range(self.n_bodies)])
        self.runaway_speed = self._runaway_speed()
        # where the tank's particles lie (``boundary_depth`` behind its inner walls), for
        # _may_touch; None when other static solids make it always search
        self._tank_particles_box = None
        if s.tank is not None and not s.solids:
            self._tank_particles_box = (np.asarray(s.tank.lo, float) - offset,
                                        np.asarray(s.tank.hi, float) + offset)
            if self.period > 0.0:  # no side walls
                self._tank_particles_box[0][0] = -np.inf
                self._tank_particles_box[1][0] = np.inf
        # confined: the fluid starts with no free surface (a closed tank filled to the lid),
        # and DFSPH holds it at its mean density instead of rest density
        # (sph_gym.solvers.dfsph._targets); decided once, from the scene's own start
        self.confined = s.solver.method == "dfsph" and self._fills_its_container()
        self._wall_nu()  # a boundary_offset that leaves no room for the wall viscosity
        self._check_time_step()

    def _check_time_step(self) -> None:
        """Refuse, before any step, a scene whose own numbers need steps shorter than
        ``solver.dt_min``: the time step is clamped at dt_min, and a step beyond its
        stability limit blows up at once (a viscosity of 1e9 m^2/s threw a particle out at
        174 m/s in step 1; a body started at 1e300 m/s overflowed the runaway check).
        The limits are the explicit viscosity's (VISCOUS_CFL h^2 / nu) and the CFL
        condition's for the fastest motion the scene sets (Scene.start_speed; with
        WCSPH plus the speed of sound) and for a particle falling from rest (gravity of
        1e200 m/s^2 threw the fluid 1e187 m in step 1)."""
        s, sv = self.scene, self.scene.solver
        nu = self._diffusion_nu()
        if nu > 0.0 and VISCOUS_CFL * self.h * self.h / nu < sv.dt_min:
            most = VISCOUS_CFL * self.h * self.h / sv.dt_min  # the largest viscosity allowed
            if nu == float(s.fluid.viscosity):
                which = f"fluid.viscosity = {nu:g} m^2/s"
            else:  # the wall's share of fluid.boundary_viscosity is the larger
                which = (f"fluid.boundary_viscosity = {s.fluid.boundary_viscosity:g} m^2/s "
                         f"(a wall viscosity of {nu:g} m^2/s at this spacing)")
                most *= float(s.fluid.boundary_viscosity) / nu
            raise SceneError(
                f"{which} needs time steps of at most {VISCOUS_CFL:g} h^2 / nu = "
                f"{VISCOUS_CFL * self.h * self.h / nu:.3g} s (the viscosity is explicit; "
                f"h = {self.h:g} m), below solver.dt_min = {sv.dt_min:g} s: lower it (at "
                f"most {most:.3g} m^2/s at this spacing), use a coarser spacing, or lower "
                "solver.dt_min")
        speed = float(s.start_speed)
        if sv.method == "wcsph":
            speed += self.speed_of_sound
        if not math.isfinite(speed) or (speed > 0.0 and sv.cfl * s.spacing / speed
                                        < sv.dt_min):
            sound = (f" plus the speed of sound, {self.speed_of_sound:.3g} m/s"
                     if sv.method == "wcsph" else "")
            raise SceneError(
                f"the scene starts at {s.start_speed:.3g} m/s{sound} (the fastest initial "
                "velocity of its fluid blocks, bodies, lid or oscillations), which needs "
                f"time steps of at most cfl dx / v = {sv.cfl * s.spacing / speed:.3g} s, "
                f"below solver.dt_min = {sv.dt_min:g} s: start it slower, or lower "
                "solver.dt_min")
        g = float(np.hypot(*s.gravity))
        # a particle falling from rest covers g dt^2 in its first step (the kick, then the
        # drift): cfl dx at most
        if g > 0.0 and math.sqrt(sv.cfl * s.spacing / g) < sv.dt_min:
            raise SceneError(
                f"gravity of {g:.3g} m/s^2 needs time steps of at most sqrt(cfl dx / |g|) = "
                f"{math.sqrt(sv.cfl * s.spacing / g):.3g} s, below solver.dt_min = "
                f"{sv.dt_min:g} s: lower it (at most {sv.cfl * s.spacing / sv.dt_min**2:.3g} "
                "m/s^2 at this spacing), or lower solver.dt_min")

    def _fills_its_container(self) -> bool:
        """Whether the fluid starts with no free surface (a closed tank filled to the lid):
        no fluid particle starts FREE_SURFACE_DEFICIT or more below rest density (at a
        surface a particle lacks the neighbours of its missing half, some 20 % or more),
        but in the gaps that cutting the fluid's lattice around a solid or a body leaves
        (within GAP_REACH of one of its boundary particles: 0.77 to 0.87 next to a circle,
        0.86 two spacings from a tilted box). Such a fluid cannot lower its mean density:
        the lattice it starts on already sums to 1.0009 of rest density, and its kernel
        sums grow as the particles leave the lattice. Held at rest density as a fluid with
        a surface is, it blew up within a tenth of a second: the solve raised the pressure
        every iteration, the pressure CFL shortened the steps, and the increments grew as
        1 / dt^2. So DFSPH holds it at its mean density instead
        (sph_gym.solvers.dfsph._targets): it keeps the density uniform, which is all that
        an incompressible fluid in a closed container can be asked (docs/validation.md, "A
        fluid that fills its container")."""
        n = self.n_fluid
        if n == 0:
            return False
        ff = find_neighbors(self.x, self.x, self.grid, self.h)
        fb = find_neighbors(self.x, self.xb, self.grid, self.hb)
        rho_hat = np.empty(n)
        density_and_factor(ff.start, ff.w, ff.gw, fb.start, fb.idx, fb.w, fb.gw, self.V,
                           self.Vb, self.mirror, rho_hat, np.empty(n),
                           np.empty(n, dtype=np.int64))
        short = np.nonzero(rho_hat < 1.0 - FREE_SURFACE_DEFICIT)[0]
        if short.size == 0:
            return True
        # the lattice is cut around the solids and bodies, not at the tank's walls
        tank = self._static_solids[0][2] if self.scene.tank is not None else 0
        cut = self.xb[tank:]
        if cut.shape[0] == 0:
            return False
        reach2 = (GAP_REACH * self.h) ** 2
        for lo in range(0, short.size, 256):  # a free surface is a short particle far
            q = self.x[short[lo:lo + 256]]    # from every solid and body
            dx = separation(q[:, None, 0], cut[None, :, 0], self._period)
            d2 = dx * dx + (q[:, None, 1] - cut[None, :, 1]) ** 2
            if np.any(d2.min(axis=1) > reach2):
                return False
        return True

    def _keep_out_params(self, depth: float) -> tuple:
        """The ``keep`` tuple of coupling.keep_fluid_out: fluid particles are held
        ``target`` in front of a solid's sampled surface (KEEP_OUT_MARGIN spacings outside
        its true surface, which lies ``depth`` in front of it); a particle within target
        of a segment is within ``radius`` of one of its ends, or of a corner."""
        target = depth + KEEP_OUT_MARGIN * self.scene.spacing
        nxt = self.boundary_next
        has = np.nonzero(nxt >= 0)[0]
        d = self.xb[nxt[has]] - self.xb[has]
        # a periodic wall's contour runs through the period's ends
        d[:, 0] = separation(self.xb[nxt[has], 0], self.xb[has, 0], self._period)
        longest = float(np.max(np.hypot(*d.T))) if len(has) else 0.0
        if math.sqrt(2.0) * target > self.grid.cell:
            deepest = (self.grid.cell / math.sqrt(2.0)) / self.scene.spacing - KEEP_OUT_MARGIN
            raise SceneError(f"boundary_offset puts the boundary layer {depth:.3g} m "
                             f"({depth / self.scene.spacing:.3g} spacings) behind the solids' "
                             f"surfaces: keeping fluid out of them allows at most "
                             f"{deepest:.3g} spacings")
        radius = max(math.sqrt(2.0) * target, math.hypot(target, 0.5 * longest))
        if radius > self.grid.cell:  # the search looks at the 3 x 3 cells around a particle
            raise ValueError(f"boundary particles {longest:.3g} m apart: keeping fluid out "
                             f"needs them at most {self.grid.cell:.3g} m apart")
        return (float(target), float(depth), radius * (1.0 + 1e-9))

    def _runaway_speed(self) -> float:
        """A speed no particle of this scene can reach unless the simulation diverged: ten
        times the free-fall speed over the domain plus ten times the fastest initial or
        prescribed motion (a sliding lid's too)."""
        s = self.scene
        lo, hi = self.domain
        g = float(np.hypot(*s.gravity))
        v0 = float(np.max(np.hypot(*self.v.T))) if len(self.v) else 0.0
        if s.tank is not None:
            v0 = max(v0, abs(float(s.tank.lid_velocity)))
        for b, body in enumerate(self.bodies):
            radius = float(np.max(np.hypot(*self.body_local[self.body_of == b].T)))
            v0 = max(v0, float(np.hypot(*body.velocity)) + abs(body.angular_velocity) * radius)
            if self.body_kind[b] == KINEMATIC:
                ts = np.linspace(0.0, 2.0 * max(getattr(body.motion, "period", 1.0), 1.0), 64)
                for t in ts:
                    _, _, vel, omega = body.motion(float(t))
                    v0 = max(v0, float(np.hypot(*vel)) + abs(omega) * radius)
        return 10.0 * math.sqrt(2.0 * g * float(np.max(hi - lo))) + 10.0 * max(v0, 0.1)

    # ---- rigid bodies -------------------------------------------------------------------
    def _init_bodies(self, bodies, solids_x, solids_V, solids_links) -> None:
        """Sample every body, compute its mass properties and body-frame particles."""
        s = self.scene
        nb = len(bodies)
        self.body_pos = np.zeros((nb, 2))
        self.body_angle = np.zeros(nb)
        self.body_vel = np.zeros((nb, 2))
        self.body_omega = np.zeros(nb)
        self.body_mass = np.zeros(nb)
        self.body_inertia = np.zeros(nb)
        self.body_inv_mass = np.zeros(nb)
        self.body_inv_inertia = np.zeros(nb)
        self.body_kind = np.zeros(nb, dtype=np.int64)
        self.body_friction = np.zeros(nb)
        self.body_force = np.zeros((nb, 2))  # external, held until changed
        self.body_force_point = np.zeros((nb, 2))  # body frame
        self.body_torque = np.zeros(nb)
        self.body_pos0 = np.zeros((nb, 2))
        self.body_area = np.zeros(nb)
        body_of = [np.full(sum(len(x) for x in solids_x), -1, dtype=np.int64)]
        local = [np.zeros((body_of[0].shape[0], 2))]
        for b, body in enumerate(bodies):
            for j, part in enumerate(body.parts):
                _check_thickness(f"body[{b}]" + (f".parts[{j}]" if len(body.parts) > 1 else ""),
                                 part, part.sample(s.boundary_sampling, s.boundary_depth),
                                 s.spacing, s.boundary_depth)
            area, com, polar = body.mass_properties()
            xk, nxt, prv = body.sample_contours(s.boundary_sampling, s.boundary_depth)
            solids_x.append(xk)
            solids_links.append((nxt, prv))
            solids_V.append(boundary_volumes(xk, self.hb))
            body_of.append(np.full(len(xk), b, dtype=np.int64))
            local.append(xk - com)
            density = body.density if body.density is not None else (
                body.mass / area if body.mass is not None else 0.0)
            self.body_area[b] = area
            self.body_mass[b] = density * area
            self.body_inertia[b] = density * polar
            self.body_pos[b] = self.body_pos0[b] = com
            self.body_vel[b] = body.velocity
            self.body_omega[b] = body.angular_velocity
            self.body_kind[b] = KINDS.index(body.kind)
            self.body_friction[b] = body.friction
            if body.kind == "dynamic":
                self.body_inv_mass[b] = 1.0 / self.body_mass[b]
                self.body_inv_inertia[b] = 1.0 / self.body_inertia[b]
                if self.body_mass[b] < UNRESOLVED_BODY_PARTICLES * self.mass:
                    name = f"body[{b}]" + (f" ({body.name})" if body.name else "")
                    warnings.warn(
                        f"{name} weighs {self.body_mass[b]:.3g} kg/m, "
                        f"{self.body_mass[b] / self.mass:.2g} of one fluid particle at spacing "
                        f"{s.spacing:g} m: the coupling does not resolve a body this light, "
                        "and a pressure solve may throw it; a spacing of at most "
                        f"{math.sqrt(self.body_mass[b] / self.rho0):.3g} m makes it weigh "
                        "one fluid particle", UnresolvedBodyWarning, stacklevel=3)
        self.body_of = np.ascontiguousarray(np.concatenate(body_of))
        self.body_local = np.ascontiguousarray(np.concatenate(local))
        self.bodies = list(bodies)
        owned = np.nonzero(self.body_of >= 0)[0]
        self._dynamic_particles = owned[self.body_kind[self.body_of[owned]] == DYNAMIC]
        self._is_dynamic = np.zeros(len(self.body_of), dtype=np.int8)
        self._is_dynamic[self._dynamic_particles] = 1
        self.body_impulse = np.zeros((nb, 2))  # fluid impulse on each body over the last step
        self.body_angular_impulse = np.zeros(nb)

    @property
    def n_bodies(self) -> int:
        return len(self.bodies)

    def _place_bodies(self, t: float) -> None:
        """Kinematic bodies to their pose at time t; boundary particles to all poses."""
        for b, body in enumerate(self.bodies):
            if self.body_kind[b] == KINEMATIC:
                offset, angle, vel, omega = body.motion(t)
                self.body_pos[b] = self.body_pos0[b] + offset
                self.body_angle[b] = angle
                self.body_vel[b] = vel
                self.body_omega[b] = omega
        if self.n_bodies:
            place_particles(self.first_body_particle, self.body_local, self.body_of,
                            self.body_pos, self.body_angle, self.body_vel, self.body_omega,
                            self.xb, self.vb)

    def apply_force(self, body: int, force=(0.0, 0.0), point=None, torque: float = 0.0):
        """Hold an external force (N per metre of depth) at a world ``point`` (default:
        the centre of mass) and a torque (N m per metre) on dynamic ``body`` from the next
        step on, until replaced by another call or :meth:`clear_forces`. The point moves
        with the body."""
        if isinstance(body, (bool, np.bool_)) or not isinstance(body, (int, np.integer)) \
                or not 0 <= body < self.n_bodies:
            raise ValueError(f"body must be an index in [0, {self.n_bodies}), got {body!r}")
        f = _real_pair(force, "force", "[fx, fy]")
        torque = _real(torque, "torque")
        if self.body_kind[body] != DYNAMIC:
            raise ValueError(f"body {body} is {KINDS[self.body_kind[body]]}: only dynamic "
                             "bodies take forces")
        r = np.zeros(2)
        if point is not None:
            p = _real_pair(point, "point", "[x, y]")
            c, sn = math.cos(self.body_angle[body]), math.sin(self.body_angle[body])
            d = p - self.body_pos[body]
            r = np.array([c * d[0] + sn * d[1], -sn * d[0] + c * d[1]])
        self.body_force[body] = f
        self.body_force_point[body] = r
        self.body_torque[body] = torque

    def clear_forces(self) -> None:
        self.body_force[:] = 0.0
        self.body_torque[:] = 0.0

    def _kick_bodies(self, dt: float, impulse: np.ndarray) -> None:
        """Dynamic bodies: v += (J + dt F_ext) / m + dt g from the per-particle fluid
        ``impulse`` (reduced in particle order), gravity and the external loads; the
        velocities of their boundary particles follow."""
        J, L = reduce_to_bodies(self.first_body_particle, self.body_of, self.xb, self.body_pos,
                                impulse, self.n_bodies)
        self.body_impulse += J
        self.body_angular_impulse += L
        g = np.asarray(self.scene.gravity_at(self.time), dtype=np.float64)
        dyn = self.body_kind == DYNAMIC
        # math.cos, not np.cos: the compiled step (libm) gives the same bits
        c = np.array([math.cos(a) for a in self.body_angle])
        sn = np.array([math.sin(a) for a in self.body_angle])
        r = np.stack([c * self.body_force_point[:, 0] - sn * self.body_force_point[:, 1],
                      sn * self.body_force_point[:, 0] + c * self.body_force_point[:, 1]], 1)
        ext_torque = self.body_torque + r[:, 0] * self.body_force[:, 1] \
            - r[:, 1] * self.body_force[:, 0]
        self.body_vel[dyn] += (J[dyn] + dt * self.body_force[dyn]) * \
            self.body_inv_mass[dyn, None] + dt * g
        self.body_omega[dyn] += (L[dyn] + dt * ext_torque[dyn]) * self.body_inv_inertia[dyn]
        place_particles(self.first_body_particle, self.body_local, self.body_of, self.body_pos,
                        self.body_angle, self.body_vel, self.body_omega, self.xb, self.vb)

    def _move_bodies(self, dt: float) -> None:
        """Symplectic Euler, second half: contacts on the new velocities, then positions
        from the new velocities."""
        dyn = self.body_kind == DYNAMIC
        self._contacts(dt)
        self.body_pos[dyn] += dt * self.body_vel[dyn]
        self.body_angle[dyn] += dt * self.body_omega[dyn]
        if self.period > 0.0:  # as the compiled step: a centre past an end comes back
            wrap_periodic(self.body_pos, float(self.grid.lo[0]), self.period)

    def _contacts(self, dt: float) -> None:
        """Body-wall and body-body contacts where two solids' sampled surfaces are closer
        than the distance at which their true surfaces touch (twice the boundary layer
        depth), along the surfaces' normals (see rigid.surface_separation)."""
        dyn_particles = self._dynamic_particles
        if len(dyn_particles) == 0:
            return
        # the velocities of body particles are those after the fluid's impulse
        d0 = self.contact_distance
        if not self._may_touch(max(self.contact_radius, self.film_radius)):
            return
        film = np.zeros(len(self.xb), dtype=np.bool_)
        wet = False
        if self.film_distance > d0:
            film_particles(self.fb.start, self.fb.idx, self.body_of, film)
            wet = bool(np.any(film[dyn_particles]))
        reach, radius = ((self.film_reach, self.film_radius) if wet
                         else (self.contact_reach, self.contact_radius))
        if not wet and not self._may_touch(radius):
            return
        # candidate pairs: a particle of a dynamic body and one of another solid (each
        # pair of dynamic bodies once), within the search radius
        q = np.ascontiguousarray(self.xb[dyn_particles])
        nb = find_neighbors(q, self.xb, self._contact_grid, radius)
        counts = np.diff(nb.start)
        pa = np.repeat(dyn_particles, counts)
        pb = nb.idx.astype(np.int64)
        ba, bb = self.body_of[pa], self.body_of[pb]
        other = (bb != ba) & ((bb < 0) | (self.body_kind[np.maximum(bb, 0)] != DYNAMIC)
                              | (bb > ba))
        pa, pb = np.ascontiguousarray(pa[other]), np.ascontiguousarray(pb[other])
        if len(pa) == 0:
            return
        period = self._period
        point, surface, normal, sep = contact_constraints(pa, pb, self.xb, self.boundary_next,
                                                          self.boundary_prev, d0, reach,
                                                          period)
        if len(point) == 0:
            return
        dist = contact_distances(point, surface, film, d0, self.film_distance)
        contact_impulses(point, surface, normal, sep, self.body_of, self.xb, self.body_pos,
                         self.body_vel, self.body_omega, self.body_inv_mass,
                         self.body_inv_inertia, self.body_friction, dist, dt,
                         self.contact_iterations, CONTACT_BIAS, period)

    def _may_touch(self, d0: float) -> bool:
        """False when no dynamic body's particles can be within ``d0`` of another solid's
        (bounding circles of the bodies' particles against each other and against the
        tank's walls), so that the contact search can be skipped; True when unsure."""
        if self._tank_particles_box is None:  # static solids, or no tank
            return True
        lo, hi = self._tank_particles_box
        pos, rad = self.body_pos, self._body_radius
        for b in range(self.n_bodies):
            if self.body_kind[b] != DYNAMIC:
                continue
            if np.any(pos[b] - rad[b] - lo <= d0) or np.any(hi - pos[b] - rad[b] <= d0):
                return True
            for c in range(self.n_bodies):
                d = (float(separation(pos[b, 0], pos[c, 0], self._period)),
                     pos[b, 1] - pos[c, 1])
                if c != b and math.hypot(*d) <= rad[b] + rad[c] + d0:
                    return True
        return False

    # ---- read-only views ------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        return self.x

    @property
    def velocities(self) -> np.ndarray:
        return self.v

    @property
    def densities(self) -> np.ndarray:
        """Densities (kg/m^3) at the positions where the last step computed them."""
        return self.rho0 * self.rho_hat

    @property
    def pressures(self) -> np.ndarray:
        return self.pressure

    @property
    def boundary_positions(self) -> np.ndarray:
        """The boundary particles' positions; in a periodic tank, each brought into the
        period (a copy: a solid that straddles the period's ends keeps its particles
        beyond them inside the simulation)."""
        if self.period == 0.0:
            return self.xb
        xb = self.xb.copy()
        lox = float(self.grid.lo[0])
        xb[:, 0] = lox + np.mod(xb[:, 0] - lox, self.period)
        return xb

    @property
    def n_fluid(self) -> int:
        return len(self.x)

    @property
    def n_boundary(self) -> int:
        return len(self.xb)

    # ---- the algorithm ------------------------------------------------------------------
    def _find_neighbors(self) -> None:
        fluid_bins = bin_points(self.x, self.grid)
        self.ff = find_neighbors(self.x, self.x, self.grid, self.h, binned=fluid_bins)
        self.fb = find_neighbors(self.x, self.xb, self.grid, self.hb)

    def _context(self) -> StepContext:
        if len(self._dynamic_particles):
            pair_i, pair_s = coupled_pairs(self.fb.start, self.fb.idx, self._is_dynamic)
            if self.solver.couples_bodies:
                body_factor(pair_i, pair_s, self.fb.idx, self.fb.gw, self.Vb,
                            self.mass * self.mirror, self.body_of, self.xb, self.body_pos,
                            self.body_inv_mass, self.body_inv_inertia, self.alpha)
        else:
            pair_i = pair_s = np.zeros(0, dtype=np.int64)
        self.body_impulse[:] = 0.0
        self.body_angular_impulse[:] = 0.0
        coupling = Coupling(pair_i=pair_i, pair_s=pair_s, mass=self.mass,
                            body_of=self.body_of, xb=self.xb, pos=self.body_pos,
                            vel=self.body_vel, omega=self.body_omega,
                            inv_mass=self.body_inv_mass, inv_inertia=self.body_inv_inertia,
                            J=self.body_impulse, L=self.body_angular_impulse,
                            dynamic_particles=self._dynamic_particles)
        return StepContext(ff=self.ff, fb=self.fb, V=self.V, Vb=self.Vb, v=self.v, vb=self.vb,
                           rho_hat=self.rho_hat, alpha=self.alpha, n_neighbors=self.n_neighbors,
                           kappa_impulse=self.kappa_impulse, pressure=self.pressure,
                           rho0=self.rho0, speed_of_sound=self.speed_of_sound,
                           mirror=self.mirror, coupling=coupling,
                           grad_correction=self.grad_correction, corrected=self.corrected,
                           confined=bool(self.confined))

    def _densities(self) -> None:
        ff, fb = self.ff, self.fb
        density_and_factor(ff.start, ff.w, ff.gw, fb.start, fb.idx, fb.w, fb.gw, self.V, self.Vb,
                           self.mirror, self.rho_hat, self.alpha, self.n_neighbors)
        if self.corrected:
            gradient_correction(ff.start, ff.idx, ff.gw, fb.start, self.x, self.V, self.rho_hat,
                                self.grad_correction, self._period)

    def _diffusion_nu(self) -> float:
        """The viscosity that limits the explicit step: the fluid's, or the wall's if
        larger (:meth:`_wall_nu`)."""
        return max(float(self.scene.fluid.viscosity), self._wall_nu())

    def _wall_nu(self) -> float:
        """The wall's viscosity in the viscous terms: ``Fluid.boundary_viscosity`` times the
        factor that makes a straight wall hold a linear shear flow through zero at its true
        surface (:func:`sph_gym.boundary.wall_viscosity_ratio`)."""
        s = self.scene
        nu = float(s.fluid.boundary_viscosity)
        if nu == 0.0:
            return 0.0
        try:
            return nu * wall_viscosity_ratio(float(s.spacing), float(self.h), float(self.hb),
                                             float(s.boundary_sampling),
                                             float(s.boundary_depth), s.fluid.viscosity_model)
        except ValueError as e:
            raise SceneError(f"fluid.boundary_viscosity needs the fluid's first row in front "
                             f"of the wall's true surface: {e}; lower boundary_offset or "
                             f"set fluid.boundary_viscosity = 0") from None

    def _morris(self) -> bool:
        """Whether the viscous terms take Morris' Laplacian (Fluid.viscosity_model)."""
        return self.scene.fluid.viscosity_model == "morris"

    def _friction_nu(self) -> float:
        """Akinci's nu_i rho_i: sigma h c_s / 2 (eq. 12)."""
        s = self.scene
        return 0.5 * s.fluid.boundary_friction * self.h * self.speed_of_sound

    def _non_pressure_forces(self) -> None:
        s = self.scene
        ff, fb = self.ff, self.fb
        friction_nu = self._friction_nu()
        gx, gy = s.gravity_at(self.time)
        non_pressure_acceleration(ff.start, ff.idx, ff.gw, fb.start, fb.idx, fb.gw, self.x,
                                  self.v, self.xb, self.vb, self.V, self.Vb, self.rho_hat,
                                  gx, gy, s.fluid.viscosity, friction_nu,
                                  self.h, self.acc, self._wall_nu(), self._morris(),
                                  self._period)

    def _time_step(self) -> float:
        """CFL: dt = cfl dx / v_max over fluid (after this step's forces) and boundary."""
        sv = self.scene.solver
        vpred = self.v + self.dt * self.acc
        vmax2 = float(np.max(np.sum(vpred * vpred, axis=1))) if len(vpred) else 0.0
        if len(self.vb):
            vmax2 = max(vmax2, float(np.max(np.sum(self.vb * self.vb, axis=1))))
        vmax = math.sqrt(vmax2)
        if sv.method == "wcsph":
            vmax += self.speed_of_sound
        elif sv.pressure_cfl > 0.0 and len(self.pressure):
            # pressure wave speed: see Solver.pressure_cfl
            # a peak that decays within a few steps (PRESSURE_PEAK_DECAY)
            self.pressure_peak = max(float(np.max(self.pressure)),
                                     PRESSURE_PEAK_DECAY * self.pressure_peak)
            vmax = max(vmax, sv.pressure_cfl * math.sqrt(self.pressure_peak / self.rho0))
        dt = sv.cfl * self.scene.spacing / vmax if vmax > 0 else sv.dt_max
        nu = self._diffusion_nu()
        if nu > 0.0:
            # explicit viscosity is a diffusion: dt <= C h^2 / nu (Monaghan 1992, Morris et
            # al. 1997), C for our support h; above it the fluid next to walls blows up
            dt = min(dt, VISCOUS_CFL * self.h * self.h / nu)
        return float(min(max(dt, sv.dt_min), sv.dt_max))

    def step(self) -> StepInfo:
        """Advance by one CFL time step: :meth:`step_reference`, compiled into one call
        (sph_gym.stepper); bit-identical to it."""
        self._place_bodies(self.time)
        gx, gy = self.scene.gravity_at(self.time)
        if self._compiled is None:
            self._compiled = self._compiled_args()
        fluid, bnd, bodies, solver, params, grid, work = self._compiled
        serial = self._serial()
        run = STEP_SERIAL if serial else compiled_step
        (dt, self.pressure_peak, p_it, p_err, div_it, div_err, bad, _, top,
         bodies_ok) = run(fluid, bnd, bodies, solver, params, grid, work, self.dt,
                          self.pressure_peak, float(gx), float(gy))
        self._grow_work()
        if p_err < 0.0:  # WCSPH: the mean compression, summed as numpy sums
            p_err = float(np.mean(self.solver._res))
        self.dt = dt
        self.time += dt
        self.step_count += 1
        if bad >= 0 or not bodies_ok:
            self._check()  # raises SimulationError with the message
        kept = self._keep_out(serial)
        self.last_info = StepInfo(step=self.step_count, time=self.time, dt=dt,
                                  pressure_iterations=p_it, divergence_iterations=div_it,
                                  density_error=p_err, divergence_error=div_err,
                                  max_speed=math.sqrt(top), kept_out=kept)
        return self.last_info

    def _keep_out(self, serial: bool | None = None) -> int:
        """End of a step: every solid to its pose at the new time, then fluid particles
        that came too close to one put back (coupling.keep_fluid_out); returns how many.
        ``serial``: which build (default: :meth:`_serial`)."""
        self._place_bodies(self.time)
        if self._compiled is None:
            self._compiled = self._compiled_args()
        fluid, bnd, bodies, _, params, grid, _ = self._compiled
        if serial is None:
            serial = self._serial()
        run = KEEP_OUT_SERIAL if serial else compiled_keep_out
        return int(run(fluid, bnd, bodies, params, grid))

    def _serial(self) -> bool:
        """Whether the compiled step runs the serial build of its passes (the same bits,
        sph_gym.jit.serial): with one Numba thread, whose threaded build still pays for
        starting and joining every parallel loop, or with fewer than SERIAL_BELOW fluid
        particles, where that costs more than a second thread gains (docs/performance.md,
        optimisation 8)."""
        return self.n_fluid < SERIAL_BELOW or numba.get_num_threads() == 1

    def _compiled_args(self) -> tuple:
        """The argument tuples of sph_gym.stepper.step: this simulation's own arrays
        (changed in place by the step) and the scene's constants."""
        s, sv = self.scene, self.scene.solver
        fluid = (self.x, self.v, self.acc, self.rho_hat, self.alpha, self.n_neighbors,
                 self.pressure, self.kappa_impulse, self.grad_correction)
        bnd = (self.xb, self.vb, self.Vb, self.body_of, self._is_dynamic,
               self._dynamic_particles, self.body_local, int(self.first_body_particle),
               self.boundary_next, self.boundary_prev)
        bodies = (self.body_pos, self.body_angle, self.body_vel, self.body_omega,
                  self.body_inv_mass, self.body_inv_inertia, self.body_kind,
                  self.body_friction, self.body_force, self.body_force_point,
                  self.body_torque, self._body_radius.astype(np.float64), self.body_impulse,
                  self.body_angular_impulse)
        sol = self.solver
        if sv.method == "dfsph":
            solver = (sol.K, sol.K_div, sol._rate, sol._kappa, sol._res, sol.K_old)
        else:
            solver = (np.zeros(0), np.zeros(0), np.zeros(0), sol._kappa, sol._res, np.zeros(0))
        nu = float(s.fluid.viscosity)
        nu_dt = self._diffusion_nu()
        ts = (float(METHOD_CODES[sv.method]), self.speed_of_sound,
              float(sv.pressure_cfl), float(sv.cfl), float(s.spacing), nu_dt,
              VISCOUS_CFL * self.h * self.h / nu_dt if nu_dt > 0.0 else math.inf,
              float(sv.dt_min), float(sv.dt_max), PRESSURE_PEAK_DECAY, float(self.rho0))
        if self._tank_particles_box is None:
            box = (0.0, 0.0, 0.0, 0.0, 0.0)
        else:
            (lox, loy), (hix, hiy) = self._tank_particles_box
            box = (1.0, float(lox), float(loy), float(hix), float(hiy))
        lo, hi = self.bounds
        cg = self._contact_grid
        params = (ts, float(self.V), float(self.mass), float(self.mirror), float(self.rho0),
                  float(self.h), nu, float(self._friction_nu()), bool(sv.divergence_solver),
                  bool(sv.warm_start), float(sv.max_divergence_error),
                  float(sv.max_density_error), int(sv.min_iterations),
                  int(sv.max_iterations), float(sv.wcsph_exponent),
                  self.speed_of_sound, float(self.contact_distance),
                  float(self.contact_reach), float(self.contact_radius), _grid_tuple(cg),
                  int(self.contact_iterations), float(CONTACT_BIAS), box,
                  np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64),
                  float(self.runaway_speed), self.keep_out, float(self.hb),
                  float(sv.jacobi_weight), sv.filters_residual,
                  bool(sv.warm_steps == 2), self.corrected, self._wall_nu(),
                  self._morris(), bool(self.confined),
                  (float(self.film_distance), float(self.film_reach), float(self.film_radius)))
        return fluid, bnd, bodies, solver, params, _grid_tuple(self.grid), self._work

    def _grow_work(self) -> None:
        """After a compiled step: a neighbour list that found more pairs than its workspace
        holds (the step allocated it anew) gets a workspace with room for WORK_GROWTH times
        as many, and the compiled arguments are made again with it."""
        grown = list(self._work)
        for k, work in enumerate(self._work):
            found = work_pairs_needed(work)
            if found is not None:
                n_sources = work[0].shape[0]
                grown[k] = neighbor_work(work[4].shape[0] - 1, n_sources, self.grid,
                                         int(WORK_GROWTH * found), slots=work[5])
        if any(a is not b for a, b in zip(grown, self._work, strict=True)):
            self._work = tuple(grown)
            self._compiled = None

    def advance(self, until: float) -> StepInfo | None:
        """Step until the simulated time reaches ``until``, as :meth:`run` without a
        callback does, in one compiled call (sph_gym.stepper.advance; bit-identical).
        Returns the last step's diagnostics (None if no step was needed). Falls back to
        :meth:`run` when a kinematic body's motion is a Python callable other than an
        Oscillation or DelayedOscillation."""
        until = self._until(until, "advance")
        args = self.advance_args()
        if args is None:
            infos = self.run(until)
            return infos[-1] if infos else self.last_info
        last = np.zeros(LAST_SIZE)
        run = ADVANCE_SERIAL if self._serial() else compiled_advance
        n = run(*args, float(until), last)
        return self.advance_done(n, last)

    def advance_args(self) -> tuple | None:
        """The argument tuple of sph_gym.stepper.advance (without ``until`` and ``last``),
        with the clock and the motion table brought up to date; None when a motion
        cannot be tabulated (see :meth:`advance`)."""
        motion = self._motion_table()
        if motion is None:
            return None
        if self._compiled is None:
            self._compiled = self._compiled_args()
        c = self._clock
        c[0], c[1], c[2], c[3] = self.time, self.dt, self.pressure_peak, self.step_count
        return (*self._compiled, motion, self.body_pos0, self._gravity, c)

    def advance_done(self, n: int, last: np.ndarray) -> StepInfo | None:
        """Take back the clock after a compiled advance of ``n`` steps whose last step's
        diagnostics are ``last``; raise SimulationError if that step went bad."""
        c = self._clock
        self.time, self.dt, self.pressure_peak = float(c[0]), float(c[1]), float(c[2])
        self.step_count = int(c[3])
        self._grow_work()
        if n == 0:
            return self.last_info
        if last[6] != 0.0:
            self._check()  # raises SimulationError with the message
        p_err = float(last[2])
        if p_err < 0.0:  # WCSPH: the mean compression, summed as numpy sums
            p_err = float(np.mean(self.solver._res))
        self.last_info = StepInfo(step=self.step_count, time=self.time, dt=float(last[0]),
                                  pressure_iterations=int(last[1]),
                                  divergence_iterations=int(last[3]), density_error=p_err,
                                  divergence_error=float(last[4]),
                                  max_speed=math.sqrt(last[5]), kept_out=int(last[7]))
        return self.last_info

    def _motion_table(self) -> np.ndarray | None:
        """The motions of kinematic bodies as the numbers of sph_gym.stepper.MOTION_COLUMNS
        (refreshed every call: an env may replace a motion between episodes)."""
        table = self._motion
        for b, body in enumerate(self.bodies):
            if self.body_kind[b] != KINEMATIC:
                continue
            m, kind, start = body.motion, 1.0, 0.0
            if isinstance(m, DelayedOscillation):
                m, kind, start = m.oscillation, 2.0, float(m.start)
            if not isinstance(m, Oscillation):
                return None
            table[b] = (kind, start, m.amplitude[0], m.amplitude[1], m.angle_amplitude,
                        m.period, m.phase, m.ramp)
        return table

    def step_reference(self) -> StepInfo:
        """Advance by one CFL time step, pass by pass from Python: the algorithm as it
        reads (the module docstring); :meth:`step` runs the same, compiled."""
        self._place_bodies(self.time)
        self._find_neighbors()
        self._densities()
        ctx = self._context()
        self.kappa_impulse[:] = 0.0
        div_it, div_err = 0, 0.0
        if self.scene.solver.divergence_solver:
            div_it, div_err = self.solver.divergence(ctx, self.dt)
        self._non_pressure_forces()
        if self.n_bodies:
            friction = np.zeros_like(self.xb)
            friction_reaction(self.fb.start, self.fb.idx, self.fb.gw, self.x, self.v, self.xb,
                              self.vb, self.rho_hat, self.Vb, self.mass, self._friction_nu(),
                              self.h, self.first_body_particle, friction, self._wall_nu(),
                              self._morris(), self._period)
        dt = self._time_step()
        kick(self.v, self.acc, dt)
        strong = self.solver.couples_bodies
        if self.n_bodies and strong:
            # bodies take gravity, loads and friction first, as the fluid did, so that the
            # pressure solve sees them move (it moves them further, see Coupling)
            self._kick_bodies(dt, dt * friction)
        p_it, p_err = self.solver.pressure(ctx, dt)
        if self.n_bodies:
            if not strong:
                # explicit solvers: the reaction of the pressure they applied, afterwards
                impulse = dt * friction
                pressure_reaction(self.fb.start, self.fb.idx, self.fb.gw, self.Vb, self.mass,
                                  self.mirror, self.kappa_impulse, self.first_body_particle,
                                  impulse)
                self._kick_bodies(dt, impulse)
            self._move_bodies(dt)
        # the pressure that acted over the step: both solves' impulse (the divergence solve
        # carries part of the load of the constant-density solve), p = rho0 rho_hat^2 K / dt
        np.multiply(self.kappa_impulse, self.rho0 * self.rho_hat**2 / dt, out=self.pressure)
        drift(self.x, self.v, dt)
        if self.period > 0.0:
            wrap_periodic(self.x, float(self.grid.lo[0]), self.period)
        self.dt = dt
        self.time += dt
        self.step_count += 1
        max_speed = self._check()
        kept = self._keep_out()
        self.last_info = StepInfo(step=self.step_count, time=self.time, dt=dt,
                                  pressure_iterations=p_it, divergence_iterations=div_it,
                                  density_error=p_err, divergence_error=div_err,
                                  max_speed=max_speed, kept_out=kept)
        return self.last_info

    def run(self, until: float, callback=None, progress: bool = False) -> list[StepInfo]:
        """Step until the simulated time reaches ``until`` (within a millionth of the last
        step, ``sph_gym.stepper.UNTIL_SLACK``, so that the rounding of the summed time
        never costs an extra step); ``callback(sim, info)`` after each step. Returns the
        diagnostics of every step (none if the time is already at or past ``until``)."""
        until = self._until(until, "run")
        infos = []
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=round(until - self.time, 6), unit="sim s", leave=False,
                       bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} sim s [{elapsed}<{remaining}]")
        while self.time < until - UNTIL_SLACK * self.dt:
            t0 = self.time
            info = self.step()
            infos.append(info)
            if bar is not None:
                bar.update(min(self.time, until) - min(t0, until))
            if callback is not None:
                callback(self, info)
        if bar is not None:
            bar.close()
        return infos

    @staticmethod
    def _until(until, method: str) -> float:
        """``until`` of :meth:`run` or :meth:`advance`, checked: a finite time, not
        negative. A time the simulation has already reached leaves nothing to do (so
        that a loop may ask for sample times closer together than a step)."""
        t = _real(until, f"{method}(until=...)")
        if t < 0.0:
            raise ValueError(f"{method}(until={t:g}): a simulation's time starts at 0 and "
                             "runs forward; to go back, restore a state (set_state, load)")
        return t

    def _check(self) -> float:
        """Raise SimulationError on a NaN, a particle out of the domain (``bounds``) or a
        runaway speed; otherwise return the largest fluid speed at the end of the step."""
        lo, hi = self.bounds
        i, cause, top = first_bad_particle(self.x, self.v, lo[0], lo[1], hi[0], hi[1],
                                           self.runaway_speed * self.runaway_speed)
        where = f"step {self.step_count} (t = {self.time:.6g} s)"
        if self.n_bodies:
            self._check_bodies(where)
        if i < 0:
            return math.sqrt(top)
        pos = f"({self.x[i, 0]:.4g}, {self.x[i, 1]:.4g})"
        if cause == 1:
            msg = f"{where}: fluid particle {i} has a NaN or infinite position or velocity"
        elif cause == 2:
            msg = (f"{where}: fluid particle {i} left the domain {lo.tolist()}..{hi.tolist()} "
                   f"at {pos}, speed {np.hypot(*self.v[i]):.3g} m/s; ")
            if math.isinf(hi[1]):  # an open tank: above it, fluid may rise without limit
                msg += ("it splashed out over the open tank's walls, or the run blew up: "
                        "enlarge the domain (domain lo and hi) to follow splashes, close the "
                        "tank's top (tank.closed_top = true), or try a smaller solver.dt_max "
                        "or cfl")
            else:
                msg += ("fluid leaking through a wall or a blow-up: try a smaller "
                        "solver.dt_max or cfl")
        else:
            near, squeezed = self._near_solids(i)
            msg = (f"{where}: fluid particle {i} at {pos}{near} runs away at "
                   f"{np.hypot(*self.v[i]):.3g} m/s (limit {self.runaway_speed:.3g} m/s); "
                   "the solver is unstable: ")
            msg += (f"it is squeezed between {squeezed}, in a gap too narrow for the "
                    "fluid's few particles to leave at these steps: try a smaller "
                    "solver.dt_max or cfl, or a finer spacing"
                    if squeezed else "try a smaller solver.cfl or dt_max")
        raise SimulationError(msg)

    def _near_solids(self, i: int) -> tuple[str, str]:
        """For an error message about fluid particle ``i``: the solids within the kernel
        support of it, nearest first (' (0.74 spacings from body 0, 1.01 from the tank's
        walls)', or ''), and, if two of them are each within 1.5 spacings of it, the two
        ('body 0 and the tank's walls': the fluid there is squeezed between solids, as
        under a heavy body slamming onto a thin layer), else ''."""
        dx = self.scene.spacing
        # the nearest image across a periodic tank's ends, as every pass takes it
        d = np.hypot(separation(self.xb[:, 0], self.x[i, 0], self._period),
                     self.xb[:, 1] - self.x[i, 1]) / dx
        found = [(float(np.min(d[a:b])), name) for name, a, b in self._static_solids
                 if b > a]
        for b in range(self.n_bodies):
            mine = self.body_of == b
            if np.any(mine):
                found.append((float(np.min(d[mine])), self._body_name(b)))
        found = sorted(f for f in found if f[0] <= self.h / dx)
        if not found:
            return "", ""
        near = ", ".join(f"{dist:.2f}" + (" spacings" if k == 0 else "") + f" from {name}"
                         for k, (dist, name) in enumerate(found))
        close = [name for dist, name in found if dist <= 1.5]
        return f" ({near})", " and ".join(close[:2]) if len(close) >= 2 else ""

    def _body_name(self, b: int) -> str:
        """Body ``b`` as error messages name it: 'body 0', or 'body 0 (crate)'."""
        return f"body {b}" + (f" ({self.bodies[b].name})" if self.bodies[b].name else "")

    def _check_bodies(self, where: str) -> None:
        """Raise SimulationError on a body with a NaN state, a runaway speed or spin (the
        speed of its farthest point), or its centre out of the domain (``bounds``)."""
        lo, hi = self.bounds
        for b in range(self.n_bodies):
            name = self._body_name(b)
            state = (*self.body_pos[b], self.body_angle[b], *self.body_vel[b], self.body_omega[b])
            if not all(math.isfinite(v) for v in state):
                raise SimulationError(f"{where}: {name} has a NaN or infinite position, angle "
                                      "or velocity")
            speed = math.hypot(*self.body_vel[b])
            spin = abs(self.body_omega[b]) * self._body_radius[b]
            if speed > self.runaway_speed or spin > self.runaway_speed:
                ratio = self.body_mass[b] / (self.body_area[b] * self.rho0) \
                    if self.body_area[b] > 0.0 else math.inf
                light = (f" (its density is {ratio:.2g} of the fluid's: a body much lighter "
                         "than the fluid, or than the few fluid particles next to it, may "
                         "need shorter steps or a finer spacing; try dt_max = 1e-3)") \
                    if ratio < LIGHT_BODY_RATIO else ""
                raise SimulationError(
                    f"{where}: {name} runs away at {speed:.3g} m/s, spinning at "
                    f"{self.body_omega[b]:.3g} rad/s (rim speed {spin:.3g} m/s; limit "
                    f"{self.runaway_speed:.3g} m/s): the coupling is unstable, try a smaller "
                    f"solver.cfl or dt_max{light}")
            if np.any(self.body_pos[b] < lo) or np.any(self.body_pos[b] > hi):
                raise SimulationError(f"{where}: {name} left the domain {lo.tolist()}.."
                                      f"{hi.tolist()} at {self.body_pos[b].round(4).tolist()}")

    # ---- state files --------------------------------------------------------------------
    _STATE = ("x", "v", "xb", "vb", "rho_hat", "alpha", "n_neighbors", "pressure",
              "kappa_impulse", "acc", "body_pos", "body_angle", "body_vel", "body_omega",
              "body_force", "body_force_point", "body_torque")

    def get_state(self) -> dict:
        """A copy of the whole dynamic state, in memory (what :meth:`save` writes):
        ``sim.set_state(state)`` later continues bit-identically from here. For resets
        of environments that start from a settled state."""
        state = {k: getattr(self, k).copy() for k in self._STATE}
        state.update({"solver_" + k: a.copy() for k, a in self.solver.state().items()})
        state.update(time=self.time, step_count=self.step_count, dt=self.dt,
                     pressure_peak=self.pressure_peak)
        return state

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` of this simulation (or of one built
        from the same scene), in place."""
        keys = (*self._STATE, *("solver_" + k for k in self.solver.state()), "time",
                "step_count", "dt", "pressure_peak")
        if not isinstance(state, dict):
            raise ValueError(f"state must be a dict from get_state(), got "
                             f"{type(state).__name__}")
        missing = [k for k in keys if k not in state]
        if missing:
            raise ValueError(f"state must be a dict from get_state() of a simulation of the "
                             f"same scene; it lacks {', '.join(map(repr, missing[:4]))}"
                             f"{' ...' if len(missing) > 4 else ''}")
        for k in self._STATE:
            a = getattr(self, k)
            if np.shape(state[k]) != a.shape:
                raise ValueError(f"state array {k!r} has shape {state[k].shape}, this "
                                 f"simulation has {a.shape}: not the same scene")
            a[...] = state[k]
        for k, a in self.solver.state().items():
            a[...] = state["solver_" + k]
        self.time, self.step_count = float(state["time"]), int(state["step_count"])
        self.dt, self.pressure_peak = float(state["dt"]), float(state["pressure_peak"])
        self.last_info = None

    def save(self, path) -> Path:
        """Write the whole state (scene included) to an ``.npz`` file: ``path``, with
        ``.npz`` added if it lacks that suffix (as :meth:`load` reads it). Returns the
        path written."""
        path = _state_file(path)
        arrays = {k: getattr(self, k) for k in self._STATE}
        arrays.update({"solver_" + k: a for k, a in self.solver.state().items()})
        meta = dict(version=STATE_VERSION, time=self.time, step_count=self.step_count,
                    dt=self.dt, pressure_peak=self.pressure_peak, scene=self.scene.to_dict())
        np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path) -> Simulation:
        """Restore a state written by :meth:`save` (to the same ``path``), exactly."""
        path = _state_file(path)
        if not path.is_file():
            raise FileNotFoundError(f"no state file {str(path)!r}"
                                    + (" (it is a folder)" if path.is_dir() else ""))
        not_state = f"{str(path)!r} is not a state file written by Simulation.save"
        try:
            f = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise ValueError(f"{not_state} ({e})") from None
        with f:
            keys = set(f.files)
            names = ("meta", *cls._STATE)
            if any(k not in keys for k in names):
                raise ValueError(f"{not_state}: it lacks "
                                 f"{', '.join(repr(k) for k in names if k not in keys)}")
            try:
                meta = json.loads(str(f["meta"]))
            except ValueError:
                meta = None
            if not isinstance(meta, dict):
                raise ValueError(f"{not_state}: its 'meta' is not the JSON object save writes")
            if meta.get("version") != STATE_VERSION:
                raise ValueError(f"{path}: state file version {meta.get('version')}, "
                                 f"this sph_gym reads version {STATE_VERSION}")
            sim = cls(Scene.from_dict(meta["scene"]))
            lacking = [k for k in sim.solver.state() if "solver_" + k not in keys]
            if lacking:
                raise ValueError(f"{not_state} for this solver: it lacks "
                                 f"{', '.join(repr('solver_' + k) for k in lacking)}")
            for k in cls._STATE:
                a = getattr(sim, k)
                if a.shape != f[k].shape:
                    raise ValueError(f"{path}: array {k!r} has shape {f[k].shape}, the scene "
                                     f"makes {a.shape}")
                a[:] = f[k]
            for k, a in sim.solver.state().items():
                a[:] = f["solver_" + k]
        sim.time = float(meta["time"])
        sim.step_count = int(meta["step_count"])
        sim.dt = float(meta["dt"])
        sim.pressure_peak = float(meta["pressure_peak"])
        return sim

    def summary(self) -> dict:
        return dict(fluid_particles=self.n_fluid, boundary_particles=self.n_boundary,
                    spacing=self.scene.spacing, solver=self.scene.solver.method,
                    time=self.time, steps=self.step_count,
                    last=asdict(self.last_info) if self.last_info else None)
