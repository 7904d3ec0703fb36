"""Physics checks of the rigid-fluid coupling (the buoyancy and coupling part of
``python -m sph_gym validate``): Archimedes, Newton's third law and momentum balance,
a heavy body resting on the floor, no fluid inside solids.

Each check returns a result with ``measures()`` (rows of the report, see
:mod:`sph_gym.validation`) and the arrays its plot needs; ``plot_*`` write its PNG
(matplotlib imported inside them, Agg backend).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .boundary import polygon_area
from .neighbors import find_neighbors
from .rigid import Body
from .scene import Fluid, FluidBlock, Scene, Solver, Tank
from .shapes import Box, Circle, area_below
from .simulation import Simulation, SimulationError, UnresolvedBodyWarning
from .validation import Measure, checked, run_checked

ARCHIMEDES_TOL = 0.05  # relative error of the submerged fraction (the issue's)
MOMENTUM_TOL = 1e-6  # relative, body + fluid, no gravity, no walls


def body_outline(sim: Simulation, b: int, n: int = 96) -> np.ndarray:
    """World outline of body ``b``'s first part at its current pose."""
    part = sim.bodies[b].parts[0]
    out = part.outline(n) if isinstance(part, Circle) else part.outline()
    com0 = sim.body_pos0[b]
    c, s = math.cos(sim.body_angle[b]), math.sin(sim.body_angle[b])
    rot = np.array([[c, s], [-s, c]])
    return sim.body_pos[b] + (out - com0) @ rot


def still_water_level(sim: Simulation, width: float, floor: float = 0.0) -> float:
    """Level of the free surface in a tank of interior ``width`` holding the simulation's
    fluid and its floating bodies, from volume conservation: the fluid's rest volume plus
    the bodies' area below the level fills the width up to the level (waves average out,
    which a height read off the particles would not)."""
    fluid = sim.n_fluid * sim.V
    level = floor + fluid / width
    for _ in range(50):
        below = sum(area_below(body_outline(sim, b), level) for b in range(sim.n_bodies))
        level = floor + (fluid + below) / width
    return level


def _surface_far(sim: Simulation, x_body: float, distance: float) -> float:
    """For the plot: the mean over columns one spacing wide, farther than ``distance`` from
    ``x_body``, of the highest fluid particle plus half a spacing (the mean elevation of the
    free surface there, waves included)."""
    x = sim.positions
    dx = sim.scene.spacing
    far = np.abs(x[:, 0] - x_body) > distance
    if not np.any(far):
        return math.nan
    col = np.floor(x[far, 0] / dx).astype(np.int64)
    col -= col.min()
    tops = np.full(col.max() + 1, -np.inf)
    np.maximum.at(tops, col, x[far, 1])
    return float(np.mean(tops[np.isfinite(tops)]) + 0.5 * dx)


@dataclass
class ArchimedesResult:
    shape: str
    ratio: float
    spacing: float
    size: float
    settle_time: float
    n_fluid: int = 0
    steps: int = 0
    wall_seconds: float = 0.0
    error: str | None = None
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fraction: np.ndarray = field(default_factory=lambda: np.zeros(0))
    level: np.ndarray = field(default_factory=lambda: np.zeros(0))  # still water, m
    surface: np.ndarray = field(default_factory=lambda: np.zeros(0))  # far from body, m
    body_y: np.ndarray = field(default_factory=lambda: np.zeros(0))  # centre of mass, m
    angle: np.ndarray = field(default_factory=lambda: np.zeros(0))  # rad
    mean_fraction: float = math.nan  # over the last half of the run
    amplitude: float = math.nan  # max deviation from the mean over the last half
    drift: float = math.nan  # |x| of the body at the end (m)

    @property
    def name(self) -> str:
        return f"archimedes_{self.shape}_{self.ratio:g}"

    @property
    def rel_error(self) -> float:
        return abs(self.mean_fraction - self.ratio) / self.ratio

    def measures(self) -> list[Measure]:
        ok = self.error is None
        return [
            Measure(f"{self.shape} density ratio {self.ratio:g}: submerged fraction",
                    self.mean_fraction, f"{self.ratio:g}", f"within {100 * ARCHIMEDES_TOL:g} %",
                    ok and self.rel_error < ARCHIMEDES_TOL),
            Measure("fraction oscillation amplitude (last half)", self.amplitude, "0",
                    "reported", None),
            Measure("horizontal drift of the body", self.drift, "0", "reported", None, "m"),
        ]


def archimedes(shape: str = "box", ratio: float = 0.5, spacing: float = 0.005,
               size: float = 0.1, settle_time: float = 3.0, dt_max: float = 2e-3,
               record_every: float = 0.02, boundary_pressure: str | None = None
               ) -> ArchimedesResult:
    """A box (side ``size``) or circle (diameter ``size``) of density ``ratio * rho0``
    placed upright at its Archimedes draft in a tank ``6 size`` wide filled ``3 size``
    deep; run ``settle_time`` s; the submerged fraction (area of the body's outline below
    the still-water level, :func:`still_water_level`, over its area) is averaged over the
    last half of the run.
    ``size / spacing`` is the number of particles across the body (20 at the defaults);
    ``boundary_pressure`` the solver's boundary model (default: the solver's default)."""
    if shape not in ("box", "circle"):
        raise ValueError(f"shape must be 'box' or 'circle', got {shape!r}")
    W, H = 6.0 * size, 3.0 * size
    # initial draft: the Archimedes one, so the body starts at rest where it should stay
    if shape == "box":
        y = H - ratio * size + 0.5 * size
        part = Box(center=(0.0, y), size=(size, size))
    else:
        R = 0.5 * size
        lo, hi = 0.0, 2 * R  # depth d of the bottom below the surface: area(d) = ratio pi R^2
        for _ in range(60):
            d = 0.5 * (lo + hi)
            th = 2.0 * math.acos(1.0 - d / R)
            area = 0.5 * R * R * (th - math.sin(th))
            lo, hi = (d, hi) if area < ratio * math.pi * R * R else (lo, d)
        part = Circle(center=(0.0, H - 0.5 * (lo + hi) + R), radius=R)
    scene = Scene(spacing=spacing, tank=Tank(lo=(-0.5 * W, 0.0), hi=(0.5 * W, 2.0 * H)),
                  blocks=[FluidBlock(lo=(-0.5 * W, 0.0), hi=(0.5 * W, H))],
                  bodies=[Body(parts=[part], density=ratio * 1000.0)],
                  fluid=Fluid(density=1000.0), solver=Solver(dt_max=dt_max), gravity_ramp=0.3)
    if boundary_pressure is not None:
        scene.solver.boundary_pressure = boundary_pressure
    sim = Simulation(scene)
    res = ArchimedesResult(shape=shape, ratio=ratio, spacing=spacing, size=size,
                           settle_time=settle_time, n_fluid=sim.n_fluid)
    ts, fr, levels, surfaces, ys, angles = [], [], [], [], [], []
    with checked(sim, res):
        t = 0.0
        while t < settle_time - 1e-12:
            t = min(t + record_every, settle_time)
            sim.run(t)
            level = still_water_level(sim, W)
            outline = body_outline(sim, 0)
            ts.append(sim.time)
            # over the outline's own area: a circle's polygon is a little smaller than pi R^2
            fr.append(area_below(outline, level) / abs(polygon_area(outline)))
            levels.append(level)
            surfaces.append(_surface_far(sim, float(sim.body_pos[0, 0]), 1.5 * size))
            ys.append(float(sim.body_pos[0, 1]))
            angles.append(float(sim.body_angle[0]))
    res.time, res.fraction = np.array(ts), np.array(fr)
    res.level, res.body_y, res.angle = np.array(levels), np.array(ys), np.array(angles)
    res.surface = np.array(surfaces)
    if res.error is None and len(fr):
        late = res.time > 0.5 * settle_time
        res.mean_fraction = float(np.mean(res.fraction[late]))
        res.amplitude = float(np.max(np.abs(res.fraction[late] - res.mean_fraction)))
        res.drift = float(abs(sim.body_pos[0, 0]))
    return res


@dataclass
class MomentumResult:
    spacing: float
    t_end: float = math.nan
    friction: float = math.nan
    n_fluid: int = 0
    steps: int = 0
    wall_seconds: float = 0.0
    error: str | None = None
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rel_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    body_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    third_law_step: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per step
    third_law: float = math.nan  # max |J_body + dP_fluid| per step / initial body momentum

    @property
    def name(self) -> str:
        return "momentum"

    def measures(self) -> list[Measure]:
        ok = self.error is None
        worst = float(np.max(self.rel_error)) if len(self.rel_error) else math.nan
        return [
            Measure("total momentum change / initial (body + fluid)", worst, "0",
                    f"< {MOMENTUM_TOL:g}", ok and worst < MOMENTUM_TOL),
            Measure("Newton's third law: |J_body + dP_fluid| per step / initial body momentum",
                    self.third_law, "0", "< 1e-12", ok and self.third_law < 1e-12),
        ]


def momentum(spacing: float = 0.02, t_end: float = 0.5, friction: float = 0.1,
             wall_viscosity: float = 0.0,
             viscosity_model: str | None = None) -> MomentumResult:
    """No gravity, no walls: a box thrown through a blob of fluid, spinning. Records the
    total momentum of body and fluid, and, each step, the body's impulse from the fluid
    against the fluid's momentum change (Newton's third law). ``friction`` and
    ``wall_viscosity`` are the fluid's ``boundary_friction`` and ``boundary_viscosity``,
    ``viscosity_model`` its ``viscosity_model`` (None: the default)."""
    model = {} if viscosity_model is None else {"viscosity_model": viscosity_model}
    scene = Scene(spacing=spacing, gravity=(0.0, 0.0),
                  blocks=[FluidBlock(lo=(-0.3, -0.3), hi=(0.3, 0.3))],
                  bodies=[Body(parts=[Box(center=(-0.5, 0.0), size=(0.12, 0.08))],
                               density=700.0, velocity=(2.0, 0.3), angular_velocity=1.0)],
                  fluid=Fluid(boundary_friction=friction, boundary_viscosity=wall_viscosity,
                              **model), domain_lo=(-1.5, -1.5),
                  domain_hi=(1.5, 1.5))
    sim = Simulation(scene)
    res = MomentumResult(spacing=spacing, t_end=t_end, friction=friction, n_fluid=sim.n_fluid)

    def total() -> np.ndarray:
        return sim.mass * sim.velocities.sum(axis=0) + sim.body_mass[0] * sim.body_vel[0]

    p0 = total()
    scale = float(np.hypot(*p0))
    body_momentum = float(sim.body_mass[0] * np.hypot(*sim.body_vel[0]))
    ts, errs, speeds, third = [], [], [], []
    with checked(sim, res):
        while sim.time < t_end:
            pf = sim.mass * sim.velocities.sum(axis=0)
            sim.step()
            dpf = sim.mass * sim.velocities.sum(axis=0) - pf
            J = sim.body_impulse[0]
            third.append(float(np.hypot(*(J + dpf))) / body_momentum)
            ts.append(sim.time)
            errs.append(float(np.hypot(*(total() - p0)) / scale))
            speeds.append(float(np.hypot(*sim.body_vel[0])))
    res.time, res.rel_error, res.body_speed = np.array(ts), np.array(errs), np.array(speeds)
    res.third_law_step = np.array(third)
    res.third_law = max(third) if third else math.nan
    return res


@dataclass
class RestingResult:
    ratio: float
    spacing: float
    t_end: float
    n_fluid: int = 0
    steps: int = 0
    wall_seconds: float = 0.0
    error: str | None = None
    final_speed: float = math.nan
    min_gap: float = math.nan  # smallest body-floor particle distance / contact distance
    fluid_inside: int = -1  # fluid particle-steps with the centre inside the body's outline
    max_depth: float = 0.0  # deepest such centre below the body's surface / dx
    layer_depth: float = math.nan  # of the boundary particles behind the surface / dx
    # after every step
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    body_y: np.ndarray = field(default_factory=lambda: np.zeros(0))  # centre of mass, m
    gap: np.ndarray = field(default_factory=lambda: np.zeros(0))  # / contact distance
    speed: np.ndarray = field(default_factory=lambda: np.zeros(0))  # body, m/s

    @property
    def name(self) -> str:
        return f"resting_{self.ratio:g}"

    def measures(self) -> list[Measure]:
        ok = self.error is None
        return [
            Measure(f"body of density ratio {self.ratio:g}: final speed", self.final_speed,
                    "0", "< 0.01 m/s", ok and self.final_speed < 0.01, "m/s"),
            Measure("closest body-floor particle gap / contact distance", self.min_gap, "1",
                    "> 0.75", ok and self.min_gap > 0.75),
            Measure("fluid particle-steps inside the body's outline", float(self.fluid_inside),
                    "0", "0", ok and self.fluid_inside == 0),
            Measure("deepest of them below the surface / dx", self.max_depth,
                    f"boundary layer at {self.layer_depth:.2f}",
                    f"< {self.layer_depth:.2f} (not through the layer)",
                    ok and self.max_depth < self.layer_depth),
        ]


def resting(ratio: float = 3.0, spacing: float = 0.02, t_end: float = 3.0,
            angle: float = 0.3) -> RestingResult:
    """A box denser than the fluid, tilted by ``angle`` (rad), dropped in a tank: it must
    sink, come to rest on the floor without entering it, and no fluid particle may ever be
    inside it."""
    part = Box(center=(0.1, 0.45), size=(0.2, 0.1), angle=angle)
    scene = Scene(spacing=spacing, tank=Tank(lo=(-0.6, 0.0), hi=(0.6, 0.9)),
                  blocks=[FluidBlock(lo=(-0.6, 0.0), hi=(0.6, 0.6))],
                  bodies=[Body(parts=[part], density=ratio * 1000.0)])
    sim = Simulation(scene)
    res = RestingResult(ratio=ratio, spacing=spacing, t_end=t_end, n_fluid=sim.n_fluid)
    d0 = 2.0 * scene.boundary_depth
    floor = -scene.boundary_depth
    inside = 0
    ts, ys, gaps, speeds = [], [], [], []

    depth = 0.0

    def check(s: Simulation, info) -> None:
        nonlocal inside, depth
        out = body_outline(s, 0)
        within = _inside_polygon(s.positions, out)
        if np.any(within):
            inside += int(np.sum(within))
            depth = max(depth, float(np.max(_depth(s.positions[within], out))) / spacing)
        xb = s.boundary_positions[s.first_body_particle:]
        gaps.append((float(xb[:, 1].min()) - floor) / d0)
        ts.append(s.time)
        ys.append(float(s.body_pos[0, 1]))
        speeds.append(float(np.hypot(*s.body_vel[0])))

    run_checked(sim, t_end, check, res)
    res.time, res.body_y = np.array(ts), np.array(ys)
    res.gap, res.speed = np.array(gaps), np.array(speeds)
    res.final_speed = float(np.hypot(*sim.body_vel[0]))
    res.min_gap = float(min(gaps)) if gaps else math.nan
    res.fluid_inside = inside
    res.max_depth = depth
    res.layer_depth = scene.boundary_depth / spacing
    return res


@dataclass
class CrowdResult:
    spacing: float
    t_end: float
    n_fluid: int = 0
    steps: int = 0
    wall_seconds: float = 0.0
    error: str | None = None
    fluid_inside: int = -1  # fluid particle-steps with the centre inside a body's outline
    max_depth: float = math.nan  # deepest such centre below the body's surface / dx
    layer_depth: float = math.nan  # of the boundary particles behind the surface / dx
    min_body_gap: float = math.nan  # closest particles of two solids / contact distance
    ratios: tuple = ()
    final_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    final_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    energy_growth: float = math.nan  # max KE in the last quarter / max KE
    energy: np.ndarray = field(default_factory=lambda: np.zeros(0))  # J/m, every 10 steps
    max_omega: float = math.nan
    level: float = math.nan
    floor_y: np.ndarray = field(default_factory=lambda: np.zeros(0))  # rest height on floor
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    body_y: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def name(self) -> str:
        return "crowd"

    def measures(self) -> list[Measure]:
        ok = self.error is None
        out = [Measure("ran without diverging", float(ok), "1", "1", ok),
               Measure("fluid particle-steps with the centre inside a body's outline",
                       float(self.fluid_inside), "0", "0", ok and self.fluid_inside == 0),
               Measure("deepest fluid particle centre inside a body / dx", self.max_depth,
                       "0", f"< {self.layer_depth:.2f}, the boundary layer's depth (leaking "
                       "through reaches the layer)", ok and self.max_depth < self.layer_depth),
               Measure("closest particles of two solids / contact distance",
                       self.min_body_gap, "1", "> 0.5", ok and self.min_body_gap > 0.5)]
        for b, r in enumerate(self.ratios):
            if r < 1.0:
                out.append(Measure(f"body {b} (ratio {r:g}) afloat at the end: centre above "
                                   "the still-water level minus its size", self.final_y[b],
                                   f"> {self.level - CROWD_SIZE:.3g} m", "afloat",
                                   ok and self.final_y[b] > self.level - CROWD_SIZE, "m"))
            else:
                out.append(Measure(f"body {b} (ratio {r:g}) on the floor at the end: centre "
                                   "height", self.final_y[b], f"{self.floor_y[b]:.3g} m",
                                   "within 0.5 dx", ok and abs(self.final_y[b] - self.floor_y[b])
                                   < 0.5 * self.spacing, "m"))
        out.append(Measure("kinetic energy of fluid and bodies: largest in the last quarter "
                           "of the run / largest in the run", self.energy_growth, "0",
                           "< 0.05 (settles, no energy injected)",
                           ok and self.energy_growth < 0.05))
        return out


CROWD_SIZE = 0.1  # m, the bodies' size
# The crowd's longest time step, per metre of spacing: 1 ms at dx = 0.025 m, 0.5 ms at
# 0.0125 m. The tank without any body (water at rest, 0.4 m deep) does not stay at rest
# with longer steps: its kinetic energy (every 10th step, per 2.5 s window over 20 s) is
# 0.4-0.6 J/m on average with peaks of 2-4.2 J/m at dx = 0.025 m and dt_max = 2 ms, and
# 0.8-0.9 J/m (peaks 3.7-7.5 J/m) at dx = 0.0125 m with dt_max 2 ms or 1 ms, while the
# splash peaks at 60 J/m: the check of the bodies' energy measured the fluid's jitter.
# At 1 ms (0.025 m) and 0.5 ms (0.0125 m) the tank at rest keeps below 0.03 J/m.
CROWD_DT_MAX_PER_SPACING = 0.04  # s/m


def crowd(spacing: float = 0.0125, t_end: float = 20.0) -> CrowdResult:
    """Several bodies at once for ``t_end`` s: a light box (density ratio 0.1) and a 0.5
    circle afloat, a 0.8 box touching the right wall, and a heavy circle (ratio 3) and a
    light box (0.3) dropped from above into the water (a splash) next to them. None may
    diverge, let fluid through its surface, or enter another solid; the light ones end
    afloat, the heavy one on the floor, and the kinetic energy must not grow."""
    W, H, s = 1.2, 0.4, CROWD_SIZE
    half = 0.5 * W
    ratios = (0.1, 0.5, 0.8, 3.0, 0.3)
    parts = [Box(center=(-0.35, H - 0.1 * s + 0.5 * s), size=(s, s)),
             Circle(center=(-0.1, H), radius=0.5 * s),
             Box(center=(half - 0.5 * s - 0.5 * spacing, H - 0.8 * s + 0.5 * s), size=(s, s)),
             Circle(center=(0.15, H + 0.3), radius=0.5 * s),
             Box(center=(0.13, H + 0.5), size=(s, 0.5 * s), angle=0.4)]
    bodies = [Body(parts=[p], density=1000.0 * r, name=f"ratio {r:g}")
              for p, r in zip(parts, ratios, strict=True)]
    scene = Scene(spacing=spacing, tank=Tank(lo=(-half, 0.0), hi=(half, 3.0 * H)),
                  blocks=[FluidBlock(lo=(-half, 0.0), hi=(half, H))], bodies=bodies,
                  solver=Solver(dt_max=CROWD_DT_MAX_PER_SPACING * spacing))
    sim = Simulation(scene)
    res = CrowdResult(spacing=spacing, t_end=t_end, n_fluid=sim.n_fluid, ratios=ratios,
                      layer_depth=scene.boundary_depth / spacing)
    d0 = 2.0 * scene.boundary_depth
    inside, gap, depth = 0, math.inf, 0.0
    max_omega = 0.0
    ts, ys, energy = [], [], []
    owner = sim.body_of

    def check(sm: Simulation, info) -> None:
        nonlocal inside, gap, max_omega, depth
        for b in range(sm.n_bodies):
            out = body_outline(sm, b)
            ins = _inside_polygon(sm.positions, out)
            if np.any(ins):
                inside += int(np.sum(ins))
                depth = max(depth, float(np.max(_depth(sm.positions[ins], out))) / spacing)
        if sm.step_count % 10 == 0:
            ke = 0.5 * sm.mass * float(np.sum(sm.velocities**2))
            ke += 0.5 * float(np.sum(sm.body_mass * np.sum(sm.body_vel**2, axis=1)
                                     + sm.body_inertia * sm.body_omega**2))
            energy.append(ke)
            nb = find_neighbors(sm.xb[sm.first_body_particle:], sm.xb, sm.grid, 2.0 * d0)
            a = np.repeat(np.arange(sm.first_body_particle, len(sm.xb)), np.diff(nb.start))
            other = owner[a] != owner[nb.idx]
            if np.any(other):
                d = np.hypot(*(sm.xb[a[other]] - sm.xb[nb.idx[other]]).T)
                gap = min(gap, float(d.min()) / d0)
            ts.append(sm.time)
            ys.append(sm.body_pos[:, 1].copy())
        max_omega = max(max_omega, float(np.max(np.abs(sm.body_omega))))

    run_checked(sim, t_end, check, res)
    res.fluid_inside, res.min_body_gap, res.max_omega = inside, gap, max_omega
    res.max_depth = depth
    res.energy = np.array(energy)
    q = len(energy) // 4
    if q:
        res.energy_growth = float(np.max(res.energy[3 * q:]) / np.max(res.energy))
    res.final_y = sim.body_pos[:, 1].copy()
    res.final_speed = np.hypot(*sim.body_vel.T)
    res.level = still_water_level(sim, W)
    # the heavy circle resting on the floor: its centre one radius above the true floor,
    # and a film's thickness more where the boundary model's solids touch through the
    # water between them (Simulation.film_distance)
    film = max(sim.film_distance - sim.contact_distance, 0.0)
    res.floor_y = np.array([0.5 * s + film if r >= 1.0 else math.nan for r in ratios])
    res.time, res.body_y = np.array(ts), np.array(ys)
    return res


def plot_crowd(res: CrowdResult, path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for b, r in enumerate(res.ratios):
        if res.body_y.size:
            ax.plot(res.time, res.body_y[:, b], label=f"ratio {r:g}")
    if math.isfinite(res.level):
        ax.axhline(res.level, color="k", lw=0.8, ls="--", label="still-water level")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("body centre height (m)")
    ax.set_title("Five bodies at once (two dropped in)")
    if res.energy.size:
        ax2 = ax.twinx()
        ax2.semilogy(np.linspace(0, res.t_end, len(res.energy)), res.energy, color="0.6",
                     lw=0.8)
        ax2.set_ylabel("kinetic energy (J/m)", color="0.4")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _depth(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance from each point to the closed polyline ``vertices``."""
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pnk,nk->pn", points[:, None, :] - a[None], ab)
                / np.sum(ab * ab, axis=1), 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.min(np.hypot(*(points[:, None, :] - closest).transpose(2, 0, 1)), axis=1)


def _inside_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    from .shapes import Polygon

    return Polygon(vertices).contains(points)


# ================================================================================== plots
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _positive(a: np.ndarray) -> np.ndarray:
    """For a log axis: zeros (exact conservation in a step) as gaps, not as -inf."""
    a = np.asarray(a, dtype=np.float64)
    return np.where(a > 0.0, a, np.nan)


def plot_archimedes(res: ArchimedesResult, path) -> None:
    """Submerged fraction against time, the density ratio (Archimedes) and its +-5 % band,
    the averaging window (last half of the run) and its mean; below, the body's centre and
    the mean free surface far from it, both over the still-water level, and its angle."""
    plt = _pyplot()
    fig, (ax, a2) = plt.subplots(2, 1, figsize=(6, 6.5), sharex=True,
                                 gridspec_kw=dict(height_ratios=(2, 1)))
    r = res.ratio
    ax.axhspan(r * (1 - ARCHIMEDES_TOL), r * (1 + ARCHIMEDES_TOL), color="C2", alpha=0.25,
               label=f"Archimedes +-{100 * ARCHIMEDES_TOL:g} %")
    ax.axhline(r, color="k", lw=1, label=f"density ratio {r:g}")
    lo, hi = r * (1 - 2 * ARCHIMEDES_TOL), r * (1 + 2 * ARCHIMEDES_TOL)
    if len(res.time):
        ax.plot(res.time, res.fraction, "-", color="C0", lw=1.2, label="submerged fraction")
        lo, hi = min(lo, float(np.min(res.fraction))), max(hi, float(np.max(res.fraction)))
        a2.plot(res.time, res.body_y - res.level, "-", color="C0",
                label="body centre - still-water level")
        a2.plot(res.time, res.surface - res.level, "-", color="C2", lw=1,
                label="surface far from the body (column tops) - still-water level")
        a2.legend(fontsize=7, loc="upper right")
        a2b = a2.twinx()
        a2b.plot(res.time, np.degrees(res.angle), "-", color="C3", lw=1)
        a2b.set_ylabel("body angle (deg)", color="C3")
    ax.axvline(0.5 * res.settle_time, color="0.5", ls=":", lw=1)
    if math.isfinite(res.mean_fraction):
        ax.plot([0.5 * res.settle_time, res.settle_time], [res.mean_fraction] * 2, "--",
                color="C1", lw=1.5, label=f"mean over the last half: {res.mean_fraction:.4g}")
    ax.set_xlim(0.0, res.settle_time)
    ax.set_ylim(max(0.0, lo - 0.02), min(1.02, hi + 0.02))
    ax.set_ylabel("submerged area / body area")
    title = (f"Archimedes, {res.shape}, density ratio {r:g}, "
             f"{res.size / res.spacing:g} particles across")
    ax.set_title(title + (" (diverged)" if res.error else ""), fontsize=10)
    ax.legend(fontsize=8, loc="best")
    a2.set_xlabel("time (s)")
    a2.set_ylabel("height (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_momentum(res: MomentumResult, path) -> None:
    """Total momentum error and Newton's third law residual per step (log), and the body's
    speed, against time."""
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    if len(res.time):
        a1.plot(res.time, _positive(res.rel_error), "-", color="C0", lw=1,
                label="|P(t) - P(0)| / |P(0)|, body + fluid")
        a1.plot(res.time, _positive(res.third_law_step), ".", color="C3", ms=2,
                label="|J_body + dP_fluid| per step / body momentum")
        a2.plot(res.time, res.body_speed, "-", color="C0")
    a1.axhline(MOMENTUM_TOL, color="C0", ls="--", lw=1, label=f"tolerance {MOMENTUM_TOL:g}")
    a1.axhline(1e-12, color="C3", ls="--", lw=1, label="tolerance 1e-12 (per step)")
    a1.set_yscale("log")
    a1.set_xlabel("time (s)")
    a1.set_ylabel("relative error")
    a1.legend(fontsize=7, loc="center right")
    a2.set_xlabel("time (s)")
    a2.set_ylabel("body speed (m/s)")
    a2.set_ylim(bottom=0.0)
    fig.suptitle(f"momentum, box thrown through a fluid blob, no gravity, dx = {res.spacing:g} m"
                 + (" (diverged)" if res.error else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_resting(res: RestingResult, path) -> None:
    """Body height, body-floor particle gap (against 0.75 contact distances) and body speed
    (log, against 0.01 m/s) after every step."""
    plt = _pyplot()
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(6, 7), sharex=True)
    if len(res.time):
        a1.plot(res.time, res.body_y, "-", color="C0")
        a2.plot(res.time, res.gap, "-", color="C0")
        a3.plot(res.time, _positive(res.speed), "-", color="C0")
    a1.set_ylabel("body centre y (m)")
    a2.axhline(0.75, color="C3", ls="--", lw=1, label="tolerance 0.75")
    a2.axhline(1.0, color="k", lw=0.8, label="surfaces touch")
    a2.set_ylabel("body-floor gap / contact dist.")
    a2.set_ylim(0.0, None)
    a2.legend(fontsize=8, loc="upper right")
    a3.axhline(0.01, color="C3", ls="--", lw=1, label="tolerance 0.01 m/s (final)")
    a3.set_yscale("log")
    a3.set_ylabel("body speed (m/s)")
    a3.set_xlabel("time (s)")
    a3.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"heavy body at rest, density ratio {res.ratio:g}, dx = {res.spacing:g} m, "
                 f"fluid inside: {res.fluid_inside}" + (" (diverged)" if res.error else ""),
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@dataclass
class SweepRun:
    """One random scene of :func:`light_body_sweep`: its bodies, and the error that
    stopped it (None if it ran to the end)."""

    index: int
    spacing: float
    bodies: str  # e.g. "circle 0.031, box 0.127": shape and density ratio of each
    error: str | None
    unresolved: bool = False  # a body lighter than the coupling resolves (its warning)


def light_body_scenes(seed: int, n: int):
    """``n`` random scenes, reproducible from ``seed``: a tank 1 m wide filled 0.4 m deep,
    spacing 0.025, 0.02 or 0.0125 m, and one or two dynamic bodies much lighter than the
    fluid (density ratio log-uniform in [0.02, 0.4]): circles, or boxes of aspect 0.5 to
    1.5 tilted by up to 1 rad, 0.06 to 0.2 m, centred anywhere in x in [0.2, 0.8],
    y in [0.1, 0.5], so under, at or above the surface. Yields (index, scene,
    description); scenes whose bodies overlap are left out (the scene refuses them)."""
    rng = np.random.default_rng(seed)
    for index in range(n):
        dx = float(rng.choice([0.025, 0.02, 0.0125], p=[0.5, 0.3, 0.2]))
        bodies, names = [], []
        for _ in range(int(rng.integers(1, 3))):
            ratio = float(np.exp(rng.uniform(math.log(0.02), math.log(0.4))))
            size = float(rng.uniform(0.06, 0.2))
            c = (float(rng.uniform(0.2, 0.8)), float(rng.uniform(0.1, 0.5)))
            if rng.random() < 0.5:
                part, name = Circle(center=c, radius=0.5 * size), "circle"
            else:
                part = Box(center=c, size=(size, float(rng.uniform(0.5, 1.5)) * size),
                           angle=float(rng.uniform(0.0, 1.0)))
                name = "box"
            bodies.append(Body(parts=[part], density=1000.0 * ratio))
            names.append(f"{name} {ratio:.3f}")
        scene = Scene(spacing=dx, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                      blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.4))], bodies=bodies)
        try:
            scene.validate()
        except ValueError:
            continue
        yield index, scene, ", ".join(names)


def light_body_sweep(seed: int = 2, n: int = 80, t_end: float = 1.0) -> list[SweepRun]:
    """Run every scene of :func:`light_body_scenes` for ``t_end`` seconds and keep what
    stopped each (docs/validation.md, "Light bodies")."""
    runs = []
    for index, scene, names in light_body_scenes(seed, n):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UnresolvedBodyWarning)
            try:
                sim = Simulation(scene)
            except ValueError:
                continue
        unresolved = any(issubclass(w.category, UnresolvedBodyWarning) for w in caught)
        error = None
        try:
            sim.run(until=t_end)
        except SimulationError as e:
            error = str(e)
        runs.append(SweepRun(index=index, spacing=scene.spacing, bodies=names, error=error,
                             unresolved=unresolved))
    return runs


def slam_scene(part, depth: float, ratio: float, spacing: float = 0.025, **solver) -> Scene:
    """A heavy body ``part`` of density ratio ``ratio`` over water ``depth`` deep in a tank
    1 m wide and tall (benchmarks/slams.py; docs/validation.md, "Slams")."""
    return Scene(spacing=spacing, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                 blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, depth))],
                 bodies=[Body(parts=[part], density=1000.0 * ratio)], solver=Solver(**solver))


def highest_after_impact(sim: Simulation, t_end: float) -> tuple[float, bool]:
    """Step ``sim`` to ``t_end``; the highest centre of its body 0 once it first moved up
    (-inf if it never did), and whether it did."""
    top, up = -math.inf, False
    while sim.time < t_end:
        sim.step()
        up = up or sim.body_vel[0, 1] > 0.0
        if up:
            top = max(top, float(sim.body_pos[0, 1]))
    return top, up
