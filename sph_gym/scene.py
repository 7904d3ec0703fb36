"""Scene description: a documented file format (TOML or JSON) and a Python builder.

A scene is plain data (dataclasses); :class:`sph_gym.Simulation` turns it into particles.
Every key, its unit and its default is listed in ``docs/scene-format.md``. Values derived
from others (the speed of sound, the simulation domain) are computed when asked for, never
frozen as defaults.

    scene = Scene(spacing=0.025, tank=Tank(lo=(-2, 0), hi=(2, 4)),
                  blocks=[FluidBlock(lo=(-2, 0), hi=(-0.5, 1.5))])
    scene = Scene.from_file("dam_break.toml")

Errors name the key, what was wrong and what is allowed, before any particle is made.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, as the tomli package
    import tomli as tomllib

from .shapes import (
    SHAPES,
    Box,
    Circle,
    Polygon,
    _is_text,
    outline_points,
    overlap,
    polygon_problem,
)

SOLVERS = ("dfsph", "wcsph")
# The boundary models (Solver.boundary_pressure): the boundary pressure force on fluid
# particle i from boundary particle k as a multiple ``mirror`` of Akinci 2012 eq. 9,
# -m_i Psi_k p_i / rho_i^2 grad W_ik; the boundary particles' spacing along a surface, in
# fluid spacings (at most); and the support of the kernel between fluid and boundary
# particles, in fluid spacings (None: sph_gym.boundary.balanced_wall_support).
PRESSURE_GRADIENTS = ("symmetric", "corrected")  # Solver.pressure_gradient
BOUNDARY_MODELS = {
    # film: the thinnest film of fluid (m / spacing, between the true surfaces) that keeps
    # two solids apart, or None. The "akinci" wall holds a row of fluid between two solids
    # at rest density and never lets it drain, so the row carried a heavy body's weight and
    # the body slid on it with the tank's slosh; solids with fluid between them touch when
    # their true surfaces are this far apart, and the contact carries the load
    # (rigid.contact_distances; docs/validation.md, "A heavy body may rest on one row of
    # fluid"). The mirrored wall's doubled push drains such films, and its bodies touch.
    # residual_filter, warm_start_steps: the wall's own settings of the DFSPH solve, which a
    # Solver that leaves them unset (None) takes (docs/validation.md, "The recommended
    # settings for the "akinci" wall")
    "akinci": {"mirror": 1.0, "sampling": 0.5, "support": None, "film": 1.25,
               "residual_filter": True, "warm_start_steps": 2},
    "mirrored": {"mirror": 2.0, "sampling": 1.0, "support": 2.0, "film": None,
                 "residual_filter": False, "warm_start_steps": 1},
}
# The SPH Laplacians of the viscous terms (Fluid.viscosity_model), by their index in the
# compiled step
VISCOSITY_MODELS = ("monaghan", "morris")
COLOR_BY = ("speed", "pressure", "density")
# how deep (in spacings) a dynamic body may start inside a wall or another solid: sampled
# outlines that only touch read a little inside each other
OVERLAP_TOLERANCE = 0.25
SHAPE_TYPES = tuple(SHAPES.values())
# At most this many fluid particles (about 700 B each: docs/performance.md, 3.5 GB in all)
MAX_FLUID_PARTICLES = 5_000_000
# At most this many cells of the neighbour grid (side h, over the domain and one cell
# around it: sph_gym.simulation). Each neighbour list keeps its cells' starts as int64 (the
# fluid-fluid and fluid-boundary workspaces, and the sorts made when the scene is built),
# some 40 B per cell: 0.8 GB at the limit, on the scale of the particle limit's memory. A
# scene of the most fluid particles allowed, as a dam break (its column a tenth of the
# domain), needs 1.3e7 cells; the bundled scenes, the validation scenes and the envs need
# at most a few 1e5. Beyond the limit, a huge tank at fine spacing (1e4 m at 0.05 m: 1e10
# cells) ran out of memory while building the grid.
MAX_GRID_CELLS = 20_000_000
MAX_FPS = 1000.0  # output.fps: frames per simulated second


class SceneError(ValueError):
    """A scene that cannot be simulated; the message names the key and what is allowed."""


def short_repr(value, limit: int = 60) -> str:
    """``repr(value)`` for an error message, cut after ``limit`` characters (a JSON integer
    may have hundreds of digits, and one beyond Python's limit on digits has no repr)."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond Python's limit on digits to print
        return f"<{type(value).__name__} too long to print>"
    return text if len(text) <= limit else text[:limit] + "...(truncated)"


def _pair(value, key: str, positive: bool = False) -> tuple[float, float]:
    if _is_text(value):
        raise SceneError(f"{key} must be two numbers [x, y], got {short_repr(value)}")
    try:
        a = np.asarray(value, dtype=np.float64)
    except OverflowError:  # an integer too large for a float
        a = np.full(2, np.inf)
    except (TypeError, ValueError):
        raise SceneError(f"{key} must be two numbers [x, y], got {short_repr(value)}") from None
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise SceneError(f"{key} must be two finite numbers [x, y], got {short_repr(value)}")
    if positive and np.any(a <= 0):
        raise SceneError(f"{key} must be positive, got {short_repr(value)}")
    return float(a[0]), float(a[1])


def _number(value, key: str, lo=None, hi=None, lo_open=False, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise SceneError(f"{key} must be a number, got {short_repr(value)}")
    try:
        v = float(value)
    except OverflowError:  # an integer too large for a float
        v = math.inf
    if not math.isfinite(v):
        raise SceneError(f"{key} must be a finite number, got {short_repr(value)}")
    if integer and int(value) != value:
        raise SceneError(f"{key} must be an integer, got {short_repr(value)}")
    if integer:
        v = int(value)
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise SceneError(f"{key} must be {'>' if lo_open else '>='} {lo}, got {short_repr(value)}")
    if hi is not None and v > hi:
        raise SceneError(f"{key} must be <= {hi}, got {short_repr(value)}")
    return v


def _choice(value, choices, key: str) -> str:
    """``value``, one of the strings ``choices`` (a list or table is refused, not hashed)."""
    if not isinstance(value, str) or value not in choices:
        raise SceneError(f"{key} must be one of {list(choices)}, got {short_repr(value)}")
    return value


def _names(types: tuple) -> str:
    """'Solid', 'Box, Circle or Polygon', 'Tank or None': class names for a message."""
    names = ["None" if t is type(None) else t.__name__ for t in types]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def _instance(value, types: tuple, key: str, hint: str = "") -> None:
    """Refuse a ``value`` that is an instance of none of the classes ``types``."""
    if not isinstance(value, types):
        names = _names(types)
        raise SceneError(f"{key} must be {'an' if names[0] in 'AEIOU' else 'a'} {names}, got "
                         f"{type(value).__name__}{hint}")


def _list_of(value, types: tuple, key: str, hint: str = "") -> None:
    """Refuse a ``value`` that is not a list (or tuple) of instances of ``types``."""
    if not isinstance(value, (list, tuple)):
        raise SceneError(f"{key} must be a list of {_names(types)}, got {type(value).__name__}")
    for i, item in enumerate(value):
        _instance(item, types, f"{key}[{i}]", hint)


@dataclass
class Fluid:
    """Fluid material."""

    density: float = 1000.0  # rest density rho0, kg/m^3
    viscosity: float = 0.01  # kinematic viscosity of the SPH Laplacian, m^2/s
    boundary_friction: float = 0.0  # Akinci sigma (dimensionless) of fluid-solid friction
    # kinematic viscosity of the fluid's viscous term extended to the solids' particles,
    # with their velocities, m^2/s (0: none; the fluid's viscosity: a no-slip wall)
    boundary_viscosity: float = 0.0
    # the SPH Laplacian of the viscous terms (VISCOSITY_MODELS): "monaghan" (Monaghan 2005:
    # pairwise along the line of centres, conserves angular momentum, but on a particle
    # lattice its shear viscosity is 0.65 to 1.31 of ``viscosity`` by the shear's direction)
    # or "morris" (Morris, Fox & Zhu 1997: each velocity component's Laplacian, 0.95 to 0.98
    # of ``viscosity`` in every direction, as the channel flows of its paper need)
    viscosity_model: str = "monaghan"

    def validate(self, key: str = "fluid") -> None:
        _number(self.density, f"{key}.density", lo=0.0, lo_open=True)
        _number(self.viscosity, f"{key}.viscosity", lo=0.0)
        _number(self.boundary_friction, f"{key}.boundary_friction", lo=0.0)
        _number(self.boundary_viscosity, f"{key}.boundary_viscosity", lo=0.0)
        _choice(self.viscosity_model, VISCOSITY_MODELS, f"{key}.viscosity_model")


@dataclass
class Solver:
    """Pressure solver and time stepping."""

    method: str = "dfsph"  # "dfsph" (Bender & Koschier 2017) or "wcsph" (Becker & Teschner)
    max_density_error: float = 1e-3  # mean compression (rho/rho0 - 1) allowed, DFSPH
    max_divergence_error: float = 1e-3  # mean density change per step allowed, DFSPH
    min_iterations: int = 2
    max_iterations: int = 100
    divergence_solver: bool = True
    warm_start: bool = True  # DFSPH: start each solve from the last step's pressure
    # DFSPH: the speed sqrt(p_max / rho0) times this enters the CFL condition with the fluid
    # speed. The pressure solve is implicit in how velocities change densities but explicit
    # in how positions change pressure forces; at rest, the velocity CFL alone lets dt grow
    # until a deep column's bottom rows jitter and, at fine spacing, blow up.
    pressure_cfl: float = 1.0
    cfl: float = 0.4  # dt = cfl * dx / v_max
    dt_min: float = 1e-6  # s
    dt_max: float = 5e-3  # s
    # m/s; default 10 max(sqrt(2 |g| H), Scene.start_speed), H the fluid height
    speed_of_sound: float | None = None
    wcsph_exponent: float = 7.0  # Tait gamma
    # the boundary model (BOUNDARY_MODELS): "akinci" (the default: Akinci 2012 eq. 9, seen
    # through a shorter kernel whose wall pushes the first fluid row as a mirrored fluid
    # would: hydrostatic next to walls, and the wall does no work on the fluid) or
    # "mirrored" (the fluid particle's pressure mirrored onto the boundary particle,
    # Koschier et al. 2019 sec. 5.1, with the fluid's kernel: hydrostatic next to walls,
    # but it does work on the fluid; the default until 2026-12-18)
    boundary_pressure: str = "akinci"
    # DFSPH: each Jacobi increment is this fraction of the one that removes a particle's
    # own predicted error (1 in Bender & Koschier; 2/3 is the classic damped-Jacobi weight)
    jacobi_weight: float = 1.0
    # DFSPH constant-density solve: take each increment from the mean predicted error of
    # the particle's fluid neighbours (kernel-weighted) instead of its own (None: the
    # boundary model's own setting, on for "akinci", off for "mirrored")
    residual_filter: bool | None = None
    # DFSPH constant-density solve: warm-start from the last step's increments (1) or the
    # mean of the last two steps' (2) (None: the boundary model's own, 2 for "akinci", 1
    # for "mirrored")
    warm_start_steps: int | None = None
    # the gradient in the pressure push between fluid particles (and, in DFSPH, in the
    # density rate its solves remove): "symmetric" (the plain kernel gradient) or
    # "corrected" (each particle's kernel gradient correction, Bonet & Lok 1999, away from
    # walls and the free surface: removes the shear stiffness that the symmetric push gives
    # a particle arrangement under pressure; sph_gym.fluid.gradient_correction)
    pressure_gradient: str = "symmetric"

    def __post_init__(self) -> None:
        # solver_defaults(): other values for the fields left at their defaults
        for name, value in _SOLVER_DEFAULTS.items():
            if getattr(self, name) == _SOLVER_FIELD_DEFAULTS[name]:
                setattr(self, name, value)

    def _or_wall_own(self, name: str):
        """Field ``name``, or where it is unset (None) the boundary model's own."""
        value = getattr(self, name)
        return BOUNDARY_MODELS[self.boundary_pressure][name] if value is None else value

    @property
    def filters_residual(self) -> bool:
        """``residual_filter``, or where it is unset the boundary model's own."""
        return bool(self._or_wall_own("residual_filter"))

    @property
    def warm_steps(self) -> int:
        """``warm_start_steps``, or where it is unset the boundary model's own."""
        return int(self._or_wall_own("warm_start_steps"))

    def validate(self, key: str = "solver") -> None:
        _choice(self.method, SOLVERS, f"{key}.method")
        _number(self.max_density_error, f"{key}.max_density_error", lo=0.0, lo_open=True, hi=0.5)
        _number(self.max_divergence_error, f"{key}.max_divergence_error", lo=0.0, lo_open=True,
                hi=0.5)
        _number(self.min_iterations, f"{key}.min_iterations", lo=1, integer=True)
        _number(self.max_iterations, f"{key}.max_iterations", lo=1, integer=True)
        if self.max_iterations < self.min_iterations:
            raise SceneError(f"{key}.max_iterations ({self.max_iterations}) must be >= "
                             f"{key}.min_iterations ({self.min_iterations})")
        if self.warm_start_steps is not None:
            _number(self.warm_start_steps, f"{key}.warm_start_steps", lo=1, hi=2,
                    integer=True)
        _choice(self.pressure_gradient, PRESSURE_GRADIENTS, f"{key}.pressure_gradient")
        for name in ("divergence_solver", "warm_start", "residual_filter"):
            if name == "residual_filter" and self.residual_filter is None:
                continue
            if not isinstance(getattr(self, name), bool):
                raise SceneError(f"{key}.{name} must be true or false, got "
                                 f"{getattr(self, name)!r}")
        _number(self.cfl, f"{key}.cfl", lo=0.0, lo_open=True, hi=1.0)
        _number(self.pressure_cfl, f"{key}.pressure_cfl", lo=0.0)
        _number(self.dt_min, f"{key}.dt_min", lo=0.0, lo_open=True)
        _number(self.dt_max, f"{key}.dt_max", lo=0.0, lo_open=True)
        if self.dt_min > self.dt_max:
            raise SceneError(f"{key}.dt_min ({self.dt_min}) must be <= {key}.dt_max "
                             f"({self.dt_max})")
        if self.speed_of_sound is not None:
            _number(self.speed_of_sound, f"{key}.speed_of_sound", lo=0.0, lo_open=True)
        _number(self.wcsph_exponent, f"{key}.wcsph_exponent", lo=1.0)
        _number(self.jacobi_weight, f"{key}.jacobi_weight", lo=0.0, lo_open=True, hi=1.0)
        _choice(self.boundary_pressure, BOUNDARY_MODELS, f"{key}.boundary_pressure")


_SOLVER_DEFAULTS: dict[str, Any] = {}
_SOLVER_FIELD_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Solver)}


@contextlib.contextmanager
def solver_defaults(**settings):
    """Within the block, every :class:`Solver` made takes these values for the fields its
    maker leaves at their defaults (``python -m sph_gym validate --set``: run every check
    with, say, another boundary model). The values are checked as a scene's are."""
    unknown = sorted(set(settings) - set(_SOLVER_FIELD_DEFAULTS))
    if unknown:
        raise SceneError(f"unknown solver setting(s) {unknown}; the settings are "
                         f"{sorted(_SOLVER_FIELD_DEFAULTS)}")
    probe = Solver()
    for name, value in settings.items():
        setattr(probe, name, value)
    probe.validate("solver")
    saved = dict(_SOLVER_DEFAULTS)
    _SOLVER_DEFAULTS.update(settings)
    try:
        yield
    finally:
        _SOLVER_DEFAULTS.clear()
        _SOLVER_DEFAULTS.update(saved)


@dataclass
class Tank:
    """A rectangular tank; ``lo``/``hi`` bound the fluid side of its walls."""

    lo: tuple[float, float] = (0.0, 0.0)
    hi: tuple[float, float] = (1.0, 1.0)
    closed_top: bool = True
    # no side walls: x wraps around with the tank's width as the period (a channel whose
    # floor and lid run on; what leaves on the right comes back on the left)
    periodic: bool = False
    # m/s along +x: the lid slides along itself like a belt (its particles stay where they
    # are and carry this velocity into the viscous, friction and density terms), driving a
    # Couette flow in a periodic channel or a lid-driven cavity; needs closed_top
    lid_velocity: float = 0.0

    def validate(self, key: str = "tank") -> None:
        self.lo = _pair(self.lo, f"{key}.lo")
        self.hi = _pair(self.hi, f"{key}.hi")
        if not (self.hi[0] > self.lo[0] and self.hi[1] > self.lo[1]):
            raise SceneError(f"{key}.hi {list(self.hi)} must be above and right of {key}.lo "
                             f"{list(self.lo)}")
        for name in ("closed_top", "periodic"):
            if not isinstance(getattr(self, name), bool):
                raise SceneError(f"{key}.{name} must be true or false, got "
                                 f"{getattr(self, name)!r}")
        self.lid_velocity = _number(self.lid_velocity, f"{key}.lid_velocity")
        if self.lid_velocity != 0.0 and not self.closed_top:
            raise SceneError(f"{key}.lid_velocity ({self.lid_velocity:g}) needs a lid: set "
                             f"{key}.closed_top = true, or lid_velocity = 0")


@dataclass
class FluidBlock:
    """A rectangle filled with fluid particles on a square lattice of the scene spacing."""

    lo: tuple[float, float] = (0.0, 0.0)
    hi: tuple[float, float] = (1.0, 1.0)
    velocity: tuple[float, float] = (0.0, 0.0)

    def validate(self, key: str) -> None:
        self.lo = _pair(self.lo, f"{key}.lo")
        self.hi = _pair(self.hi, f"{key}.hi")
        self.velocity = _pair(self.velocity, f"{key}.velocity")
        if not (self.hi[0] > self.lo[0] and self.hi[1] > self.lo[1]):
            raise SceneError(f"{key}.hi {list(self.hi)} must be above and right of {key}.lo "
                             f"{list(self.lo)}")


@dataclass
class Solid:
    """A static solid obstacle: ``shape`` is a Box, Circle or Polygon in world coordinates."""

    shape: Box | Circle | Polygon = field(default_factory=Box)


@dataclass
class Output:
    """What the ``run`` command writes."""

    fps: float = 30.0  # frames per simulated second
    color_by: str = "speed"  # "speed", "pressure" or "density"
    width: int = 640  # video width, pixels
    height: int = 480

    def validate(self, key: str = "output") -> None:
        _number(self.fps, f"{key}.fps", lo=0.0, lo_open=True, hi=MAX_FPS)
        _choice(self.color_by, COLOR_BY, f"{key}.color_by")
        _number(self.width, f"{key}.width", lo=16, hi=8192, integer=True)
        _number(self.height, f"{key}.height", lo=16, hi=8192, integer=True)


@dataclass
class Scene:
    """Everything a simulation needs. Lengths in metres, times in seconds, SI throughout."""

    spacing: float = 0.025  # particle spacing dx, m; kernel support h = 2 dx
    end_time: float = 2.0  # s, how long the ``run`` command simulates
    gravity: tuple[float, float] = (0.0, -9.81)  # m/s^2
    gravity_ramp: float = 0.0  # s; gravity grows smoothly from 0 over this time (settling)
    domain_lo: tuple[float, float] | None = None  # default: tank and solids, plus margin
    domain_hi: tuple[float, float] | None = None
    boundary_offset: float | None = None  # boundary layer depth inside solids, in spacings;
    # default: where a straight wall holds fluid at rest density (0.61, see boundary.py)
    fluid: Fluid = field(default_factory=Fluid)
    solver: Solver = field(default_factory=Solver)
    tank: Tank | None = None
    blocks: list[FluidBlock] = field(default_factory=list)
    solids: list[Solid] = field(default_factory=list)
    bodies: list = field(default_factory=list)  # sph_gym.rigid.Body
    output: Output = field(default_factory=Output)

    # ---- derived values -------------------------------------------------------------
    def gravity_at(self, t: float) -> tuple[float, float]:
        """Gravity at time ``t``: ramped as 0.5 (1 - cos(pi t / gravity_ramp)), then full."""
        if self.gravity_ramp <= 0.0 or t >= self.gravity_ramp:
            return self.gravity
        f = 0.5 * (1.0 - math.cos(math.pi * t / self.gravity_ramp))
        return (f * self.gravity[0], f * self.gravity[1])

    @property
    def h(self) -> float:
        """Kernel support radius."""
        return 2.0 * self.spacing

    @property
    def boundary_sampling(self) -> float:
        """Largest spacing (m) of the boundary particles along a solid's surface."""
        return BOUNDARY_MODELS[self.solver.boundary_pressure]["sampling"] * self.spacing

    @property
    def boundary_support(self) -> float:
        """Support (m) of the kernel between fluid and boundary particles."""
        support = BOUNDARY_MODELS[self.solver.boundary_pressure]["support"]
        if support is not None:
            return support * self.spacing
        from .boundary import balanced_wall_support

        return balanced_wall_support(self.spacing, self.h, self.boundary_sampling)

    @property
    def boundary_depth(self) -> float:
        """Depth (m) of the boundary particle layer behind each solid's true surface."""
        if self.boundary_offset is not None:
            return float(self.boundary_offset) * self.spacing
        from .boundary import wall_rest_distance

        return wall_rest_distance(self.spacing, self.h, self.boundary_support,
                                  self.boundary_sampling) - 0.5 * self.spacing

    @property
    def fluid_height(self) -> float:
        """The fluid blocks' extent along gravity (m): with gravity pointing down, the top
        of the highest block minus the bottom of the lowest; without gravity, the same
        vertical extent; 1 m if there are no blocks."""
        if not self.blocks:
            return 1.0
        gx, gy = float(self.gravity[0]), float(self.gravity[1])
        g = math.hypot(gx, gy)
        ux, uy = (gx / g, gy / g) if g > 0.0 else (0.0, -1.0)
        depth = [x * ux + y * uy for b in self.blocks for x in (b.lo[0], b.hi[0])
                 for y in (b.lo[1], b.hi[1])]
        return max(depth) - min(depth)

    @property
    def speed_of_sound(self) -> float:
        """Numerical speed of sound: the solver's, or ten times the larger of the fastest
        free-fall speed over the fluid's height and :attr:`start_speed`."""
        if self.solver.speed_of_sound is not None:
            return float(self.solver.speed_of_sound)
        g = float(np.hypot(*self.gravity))
        return 10.0 * max(math.sqrt(max(2.0 * g * self.fluid_height, 1e-6)), self.start_speed)

    @property
    def start_speed(self) -> float:
        """The fastest motion the scene itself sets (m/s): its fluid blocks' initial
        velocities, the tank's lid (``Tank.lid_velocity``), its dynamic bodies' initial
        velocity plus spin times their reach, and its kinematic bodies' oscillations at
        their peak (with their ramp). A motion given as another callable is not counted."""
        from .rigid import Oscillation

        top = max((math.hypot(*b.velocity) for b in self.blocks), default=0.0)
        if self.tank is not None:
            top = max(top, abs(float(self.tank.lid_velocity)))
        for body in self.bodies:
            pts = np.concatenate([p.outline() for p in body.parts]) if body.parts else None
            reach = (float(np.max(np.hypot(*(pts - pts.mean(axis=0)).T)))
                     if pts is not None else 0.0)
            if body.kind == "dynamic":
                top = max(top, math.hypot(*body.velocity) + abs(body.angular_velocity) * reach)
            motion = getattr(body.motion, "oscillation", body.motion)
            if body.kind == "kinematic" and isinstance(motion, Oscillation):
                rate = 2.0 * math.pi / motion.period
                if motion.ramp > 0.0:
                    rate += 0.5 * math.pi / motion.ramp
                top = max(top, rate * (math.hypot(*motion.amplitude)
                                       + abs(motion.angle_amplitude) * reach))
        return top

    @property
    def period(self) -> float:
        """The x period of a periodic tank (``Tank.periodic``; its width), else 0."""
        if self.tank is not None and self.tank.periodic:
            return float(self.tank.hi[0]) - float(self.tank.lo[0])
        return 0.0

    @property
    def domain(self) -> tuple[np.ndarray, np.ndarray]:
        """Rectangle that every particle must stay in; leaving it is an error. A periodic
        tank's domain spans its width exactly in x (the particles wrap around in it)."""
        lo, hi = self._domain()
        if self.period > 0.0:
            lo = np.array([self.tank.lo[0], lo[1]], dtype=np.float64)
            hi = np.array([self.tank.hi[0], hi[1]], dtype=np.float64)
        return lo, hi

    def _domain(self) -> tuple[np.ndarray, np.ndarray]:
        if self.domain_lo is not None and self.domain_hi is not None:
            return np.array(self.domain_lo), np.array(self.domain_hi)
        los, his = [], []
        if self.tank is not None:
            los.append(self.tank.lo)
            his.append(self.tank.hi)
        outlines = [s.shape.outline() for s in self.solids]
        outlines += [p.outline() for b in self.bodies for p in b.parts]
        for o in outlines:
            los.append(o.min(axis=0))
            his.append(o.max(axis=0))
        for b in self.blocks:
            los.append(b.lo)
            his.append(b.hi)
        lo, hi = np.min(los, axis=0), np.max(his, axis=0)
        margin = 4.0 * self.h + 0.05 * float(np.max(hi - lo))
        lo = lo - margin if self.domain_lo is None else np.array(self.domain_lo)
        hi = hi + margin if self.domain_hi is None else np.array(self.domain_hi)
        return lo, hi

    # ---- validation -------------------------------------------------------------------
    def _check_periodic(self) -> None:
        """A periodic tank (``tank.periodic``): what it needs."""
        width = self.period
        cells = width / self.spacing
        if abs(cells - round(cells)) > 1e-6 * cells:
            raise SceneError(f"tank.periodic: the tank's width ({width:g} m) must be a whole "
                             f"number of spacings ({self.spacing:g} m; it is {cells:.6g}), so "
                             "that the fluid's lattice continues across the period's ends")
        if width < 3.0 * self.h * (1.0 - 1e-9):
            raise SceneError(f"tank.periodic: the tank's width ({width:g} m) must be at least "
                             f"three kernel supports (3 x {self.h:g} m)")
        for i, body in enumerate(self.bodies):
            xs = np.concatenate([p.outline()[:, 0] for p in body.parts])
            if float(xs.max() - xs.min()) >= 0.5 * width:
                raise SceneError(f"tank.periodic: body[{i}] is {float(xs.max() - xs.min()):g} m "
                                 f"wide; in a periodic tank a body must be narrower than half "
                                 f"the period ({0.5 * width:g} m), so that each of its points "
                                 "has one nearest image")
        for name, value in (("domain_lo", self.domain_lo), ("domain_hi", self.domain_hi)):
            edge = self.tank.lo[0] if name == "domain_lo" else self.tank.hi[0]
            if value is not None and abs(float(value[0]) - float(edge)) > 1e-9 * width:
                raise SceneError(f"tank.periodic: {name} x ({value[0]:g}) must be the "
                                 f"tank's {'left' if name == 'domain_lo' else 'right'} edge "
                                 f"({edge:g}): the domain wraps around the tank's width")

    def validate(self) -> Scene:
        """Check everything that can be checked before making particles; returns self."""
        from .rigid import Body

        _number(self.spacing, "spacing", lo=0.0, lo_open=True)
        _number(self.end_time, "end_time", lo=0.0)
        self.gravity = _pair(self.gravity, "gravity")
        _number(self.gravity_ramp, "gravity_ramp", lo=0.0)
        if self.boundary_offset is not None:
            _number(self.boundary_offset, "boundary_offset", lo=0.0, hi=1.5)
        # the Python builder's types, which a file's tables always have
        _instance(self.fluid, (Fluid,), "fluid")
        _instance(self.solver, (Solver,), "solver")
        _instance(self.output, (Output,), "output")
        _instance(self.tank, (Tank, type(None)), "tank")
        _list_of(self.blocks, (FluidBlock,), "blocks")
        _list_of(self.solids, (Solid,), "solids", " (wrap a shape in Solid(...))")
        _list_of(self.bodies, (Body,), "bodies", " (wrap shapes in Body(parts=[...]))")
        self.fluid.validate()
        self.solver.validate()
        self.output.validate()
        if self.tank is not None:
            self.tank.validate()
        if self.domain_lo is not None:
            self.domain_lo = _pair(self.domain_lo, "domain_lo")
        if self.domain_hi is not None:
            self.domain_hi = _pair(self.domain_hi, "domain_hi")
        for i, b in enumerate(self.blocks):
            b.validate(f"fluid_block[{i}]")
        if not self.blocks:
            raise SceneError("the scene has no fluid: add at least one [[fluid_block]]")
        if self.tank is None and not self.solids and not self.bodies:
            raise SceneError("the scene has no walls: add a [tank] or [[solid]] entries")
        for i, solid in enumerate(self.solids):
            _instance(solid.shape, SHAPE_TYPES, f"solids[{i}].shape")
            _check_shape_fields(vars(solid.shape), f"solid[{i}]")
        for i, b in enumerate(self.bodies):
            b.validate(f"body[{i}]")
        if self.period > 0.0:
            self._check_periodic()  # first: the start-free check takes the period as valid
        self._check_bodies_start_free()
        lo, hi = self.domain
        if not np.all(hi > lo):
            raise SceneError(f"domain_hi {hi.tolist()} must be above and right of domain_lo "
                             f"{lo.tolist()}")
        self._check_motions_in_domain(lo, hi)
        for i, b in enumerate(self.blocks):
            if np.any(np.array(b.lo) < lo) or np.any(np.array(b.hi) > hi):
                raise SceneError(f"fluid_block[{i}] [{list(b.lo)}, {list(b.hi)}] lies outside "
                                 f"the domain [{lo.tolist()}, {hi.tolist()}]")
            if self.tank is not None:
                t = self.tank
                if (b.lo[0] < t.lo[0] - 1e-12 or b.lo[1] < t.lo[1] - 1e-12
                        or b.hi[0] > t.hi[0] + 1e-12 or b.hi[1] > t.hi[1] + 1e-12):
                    raise SceneError(f"fluid_block[{i}] [{list(b.lo)}, {list(b.hi)}] sticks out "
                                     f"of the tank [{list(t.lo)}, {list(t.hi)}]")
            size = np.array(b.hi) - np.array(b.lo)
            if np.any(size < self.spacing):
                raise SceneError(f"fluid_block[{i}] is thinner than one particle spacing "
                                 f"({self.spacing} m): size {size.tolist()}")
        n_est = sum(np.prod(np.floor((np.array(b.hi) - np.array(b.lo)) / self.spacing))
                    for b in self.blocks)
        if n_est > MAX_FLUID_PARTICLES:
            raise SceneError(f"the scene would make about {int(n_est)} fluid particles (limit "
                             f"{MAX_FLUID_PARTICLES:,}): increase spacing")
        # the neighbour grid: cells of side h over the domain and one cell around it
        cells = float(np.prod(np.ceil((hi - lo) / self.h) + 2.0))
        if cells > MAX_GRID_CELLS:
            raise SceneError(f"the domain [{lo.tolist()}, {hi.tolist()}] needs {cells:,.0f} "
                             f"neighbour grid cells of side h = {self.h:g} m (limit "
                             f"{MAX_GRID_CELLS:,}): shrink the tank or the domain, or coarsen "
                             f"the spacing")
        return self

    def _check_motions_in_domain(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """A kinematic body's prescribed oscillation must keep its centre in the domain
        (the simulation stops a run whose body centre leaves it): at the extremes of the
        motion, the centre of mass plus or minus ``motion.amplitude``."""
        from .rigid import DelayedOscillation, Oscillation

        for i, body in enumerate(self.bodies):
            motion = body.motion
            if isinstance(motion, DelayedOscillation):
                motion = motion.oscillation
            if body.kind != "kinematic" or not isinstance(motion, Oscillation):
                continue
            centre = body.mass_properties()[1]
            a = np.asarray(motion.amplitude, dtype=np.float64)
            for far in (centre - a, centre + a):
                if np.any(far < lo) or np.any(far > hi):
                    raise SceneError(
                        f"body[{i}].motion.amplitude {a.tolist()} takes the body's centre "
                        f"from {centre.round(6).tolist()} to {far.round(6).tolist()}, "
                        f"outside the domain [{lo.tolist()}, {hi.tolist()}]: reduce the "
                        "amplitude or enlarge the domain (domain_lo, domain_hi)")

    def _check_bodies_start_free(self) -> None:
        """A dynamic body must start inside the tank and clear of the static solids and of
        the other bodies (touching is fine): one that starts through a wall or inside
        another solid is thrown out by the contacts and the boundary's pressure at once (a
        box placed 0.08 m through a tank's wall spun one and a half turns)."""
        tol = OVERLAP_TOLERANCE * self.spacing
        step = 0.25 * self.spacing
        for i, body in enumerate(self.bodies):
            if body.kind != "dynamic":
                continue
            if self.tank is not None:
                pts = np.concatenate([outline_points(p, step) for p in body.parts])
                lo, hi = np.asarray(self.tank.lo), np.asarray(self.tank.hi)
                out = np.maximum(lo - pts, pts - hi)
                if not self.tank.closed_top:
                    out[:, 1] = lo[1] - pts[:, 1]  # an open tank has no top
                if self.tank.periodic:
                    out[:, 0] = -np.inf  # nor side walls
                depth = float(np.max(out))
                if depth > tol:
                    raise SceneError(
                        f"body[{i}] sticks out of the tank [{list(self.tank.lo)}, "
                        f"{list(self.tank.hi)}] by {depth:.3g} m: a dynamic body must start "
                        "inside the tank's walls")
            others = [(f"solid[{j}]", [solid.shape]) for j, solid in enumerate(self.solids)]
            others += [(f"body[{j}]", other.parts) for j, other in enumerate(self.bodies)
                       if j != i and (other.kind != "dynamic" or j > i)]
            # in a periodic tank, against the others' images across the ends too
            images = [0.0] if self.period == 0.0 else [0.0, -self.period, self.period]
            for name, parts in others:
                for shift in images:
                    depth = overlap(body.parts, parts, step, shift=(shift, 0.0))
                    if depth > tol:
                        where = "" if shift == 0.0 else " across the periodic tank's ends"
                        raise SceneError(
                            f"body[{i}] overlaps {name}{where} by {depth:.3g} m at the start: "
                            "a dynamic body must start clear of the other solids (touching "
                            "is fine)")

    def to_dict(self) -> dict[str, Any]:
        """The scene as nested dicts of plain values, readable by :meth:`from_dict`
        (and writable as JSON or TOML)."""

        def plain(obj):
            if dataclasses.is_dataclass(obj):
                return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                        if getattr(obj, f.name) is not None}
            if isinstance(obj, np.ndarray):
                return obj.tolist()
            if isinstance(obj, (list, tuple)):
                return [plain(o) for o in obj]
            if isinstance(obj, (np.floating, np.integer)):
                return obj.item()
            return obj

        d = {k: plain(getattr(self, k)) for k in ("spacing", "end_time", "gravity",
                                                   "gravity_ramp")}
        if self.boundary_offset is not None:
            d["boundary_offset"] = self.boundary_offset
        d.update(fluid=plain(self.fluid), solver=plain(self.solver), output=plain(self.output))
        if self.tank is not None:
            d["tank"] = plain(self.tank)
        if self.domain_lo is not None or self.domain_hi is not None:
            lo, hi = self.domain
            d["domain"] = {"lo": lo.tolist(), "hi": hi.tolist()}
        d["fluid_block"] = [plain(b) for b in self.blocks]
        d["solid"] = [shape_to_dict(s.shape) for s in self.solids]
        d["body"] = [body_to_dict(b) for b in self.bodies]
        return d

    # ---- files --------------------------------------------------------------------------
    @classmethod
    def from_file(cls, path) -> Scene:
        """Read a ``.toml`` or ``.json`` scene file (see docs/scene-format.md)."""
        path = Path(path)
        if path.is_dir():
            raise SceneError(f"scene file {str(path)!r} is a directory, not a .toml or .json "
                             "file")
        if not path.is_file():
            raise SceneError(f"scene file {str(path)!r} does not exist")
        try:
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as e:
            raise SceneError(f"scene file {path.name!r} must be UTF-8 text (byte "
                             f"{e.object[e.start]:#04x} at offset {e.start} is not "
                             "UTF-8)") from None
        try:
            if path.suffix == ".toml":
                data = tomllib.loads(text)
            elif path.suffix == ".json":
                data = json.loads(text)
            else:
                raise SceneError(f"scene file {path.name!r}: suffix must be .toml or .json")
        except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
            raise SceneError(f"scene file {path.name!r} is not valid {path.suffix[1:]}: "
                             f"{e}") from None
        try:
            return cls.from_dict(data)
        except SceneError as e:
            raise SceneError(f"{path.name}: {e}") from None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scene:
        """Build a scene from nested dicts shaped like the file format."""
        if not isinstance(data, dict):
            raise SceneError("a scene must be a table of keys")
        data = dict(data)
        sub = {
            "fluid": _from_table(Fluid, data.pop("fluid", {}), "fluid"),
            "solver": _from_table(Solver, data.pop("solver", {}), "solver"),
            "output": _from_table(Output, data.pop("output", {}), "output"),
        }
        if "tank" in data:
            sub["tank"] = _from_table(Tank, data.pop("tank"), "tank")
        blocks = data.pop("fluid_block", [])
        solids = data.pop("solid", [])
        bodies = data.pop("body", [])
        domain = data.pop("domain", None)
        if domain is not None:
            d = _check_keys(domain, {"lo", "hi"}, "domain")
            sub["domain_lo"] = d.get("lo")
            sub["domain_hi"] = d.get("hi")
        top = {f.name for f in dataclasses.fields(cls)} - set(sub) - {
            "blocks", "solids", "bodies", "domain_lo", "domain_hi"}
        allowed = sorted(top | {"fluid", "solver", "output", "tank", "fluid_block", "solid",
                                "body", "domain"})
        for k in data:
            if k not in top:
                raise SceneError(f"unknown key {k!r}; allowed top-level keys: {allowed}")
        scene = cls(**data, **sub,
                    blocks=[_from_table(FluidBlock, b, f"fluid_block[{i}]")
                            for i, b in enumerate(_list(blocks, "fluid_block"))],
                    solids=[Solid(shape=shape_from_dict(s, f"solid[{i}]"))
                            for i, s in enumerate(_list(solids, "solid"))],
                    bodies=[body_from_dict(b, f"body[{i}]")
                            for i, b in enumerate(_list(bodies, "body"))])
        return scene.validate()


def _list(value, key):
    if isinstance(value, dict):
        return [value]
    if not isinstance(value, list):
        raise SceneError(f"{key} must be a list of tables ([[{key}]]), got {type(value).__name__}")
    return value


def _check_keys(table, allowed: set[str], key: str) -> dict:
    if not isinstance(table, dict):
        raise SceneError(f"{key} must be a table of keys, got {table!r}")
    for k in table:
        if k not in allowed:
            raise SceneError(f"unknown key {key}.{k}; allowed keys in {key}: {sorted(allowed)}")
    return table


def _from_table(cls, table, key: str):
    names = {f.name for f in dataclasses.fields(cls)}
    _check_keys(table, names, key)
    return cls(**table)


def shape_from_dict(table, key: str):
    """A Box, Circle or Polygon from ``{shape = "box", center = [...], size = [...]}``."""
    if not isinstance(table, dict) or "shape" not in table:
        raise SceneError(f"{key} needs a 'shape' key, one of {list(SHAPES)}")
    table = dict(table)
    kind = _choice(table.pop("shape"), SHAPES, f"{key}.shape")
    cls = SHAPES[kind]
    _check_keys(table, {f.name for f in dataclasses.fields(cls)}, f"{key} ({kind})")
    _check_shape_fields(table, key)  # here, so that the message names the key
    try:
        return cls(**table)
    except (TypeError, ValueError) as e:
        raise SceneError(f"{key}: {e}") from None


def _check_shape_fields(fields: dict, key: str) -> None:
    """Check a shape's fields, a file's table or a shape's attributes (``vars(shape)``):
    the same rules for files and the Python builder, the messages naming ``key``."""
    for name in ("center", "size"):
        if name in fields:
            _pair(fields[name], f"{key}.{name}", positive=name == "size")
    if "angle" in fields:
        _number(fields["angle"], f"{key}.angle")
    if "radius" in fields:
        _number(fields["radius"], f"{key}.radius", lo=0.0, lo_open=True)
    if "vertices" in fields:
        _check_vertices(fields["vertices"], f"{key}.vertices")


def _check_vertices(value, key: str) -> None:
    """A polygon's vertices: at least 3 finite [x, y] pairs outlining a simple polygon."""
    not_finite = f"{key} must be pairs of finite numbers, got {short_repr(value)}"
    try:
        v = None if _is_text(value) else np.asarray(value, dtype=np.float64)
    except OverflowError:  # an integer too large for a float
        raise SceneError(not_finite) from None
    except (TypeError, ValueError):
        v = None
    if v is None or v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise SceneError(f"{key} must be a list of at least 3 [x, y] pairs, got "
                         f"{short_repr(value)}")
    if not np.all(np.isfinite(v)):
        raise SceneError(not_finite)
    problem = polygon_problem(v)
    if problem is not None:
        raise SceneError(f"{key} must outline a simple polygon, each corner given once (the "
                         f"last vertex connects back to the first): {problem}")


def shape_to_dict(shape) -> dict[str, Any]:
    """Inverse of :func:`shape_from_dict`."""
    kind = {v: k for k, v in SHAPES.items()}[type(shape)]
    d = {"shape": kind}
    for f in dataclasses.fields(shape):
        val = getattr(shape, f.name)
        d[f.name] = val.tolist() if isinstance(val, np.ndarray) else val
    return d


def body_from_dict(table, key: str):
    """A :class:`sph_gym.rigid.Body` from ``{kind = ..., density = ..., parts = [...]}``;
    a single ``shape`` (with its keys) may stand for ``parts``."""
    from .rigid import Body, Oscillation

    if not isinstance(table, dict):
        raise SceneError(f"{key} must be a table of keys, got {table!r}")
    table = dict(table)
    single = "shape" in table
    if single:
        if "parts" in table:
            raise SceneError(f"{key}: give either 'shape' (one part) or 'parts', not both")
        shape_keys = {"shape"} | {f.name for cls in SHAPES.values()
                                  for f in dataclasses.fields(cls)}
        part = {k: table.pop(k) for k in list(table) if k in shape_keys}
        table["parts"] = [part]
    elif "parts" not in table:
        raise SceneError(f"{key} has no shape: give 'shape' (one of {list(SHAPES)}, its keys "
                         f"in the body table) or 'parts' (a list of shape tables)")
    parts = table.pop("parts")
    if not isinstance(parts, list) or not parts:
        raise SceneError(f"{key}.parts must be a non-empty list of shapes, got {parts!r}")
    motion = table.pop("motion", None)
    names = {f.name for f in dataclasses.fields(Body)} - {"parts", "motion"}
    for k in table:
        if k not in names:
            raise SceneError(f"unknown key {key}.{k}; allowed keys in {key}: "
                             f"{sorted(names | {'parts', 'motion', 'shape'})} (with 'shape', "
                             f"also that shape's keys)")
    if motion is not None:
        motion = _from_table(Oscillation, motion, f"{key}.motion")
    shapes = [shape_from_dict(p, key if single else f"{key}.parts[{j}]")
              for j, p in enumerate(parts)]
    return Body(parts=shapes, motion=motion, **table)


def body_to_dict(body) -> dict[str, Any]:
    """Inverse of :func:`body_from_dict` (a callable motion cannot be written)."""
    from .rigid import Oscillation

    d = {"kind": body.kind, "parts": [shape_to_dict(p) for p in body.parts],
         "velocity": list(body.velocity), "angular_velocity": body.angular_velocity,
         "friction": body.friction, "name": body.name}
    for k in ("density", "mass"):
        if getattr(body, k) is not None:
            d[k] = getattr(body, k)
    if body.motion is not None:
        if not isinstance(body.motion, Oscillation):
            raise SceneError(f"body {body.name!r} has a Python callable as motion, which a "
                             "scene file cannot hold; use sph_gym.rigid.Oscillation")
        d["motion"] = {f.name: (list(v) if isinstance(v := getattr(body.motion, f.name),
                                                     (tuple, np.ndarray)) else v)
                       for f in dataclasses.fields(Oscillation)}
    return d
