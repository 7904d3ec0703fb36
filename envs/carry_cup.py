"""SphGym/CarryCup-v0: push a cup of water along the floor to a target without spilling."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from gymnasium.utils import EzPickle

from sph_gym import Box, Fluid, FluidBlock, Scene, Tank
from sph_gym.rigid import Body

from .base import SphEnv, check_number, check_pair, check_range, reject_unknown, wrap_angle

CUP = 0
VEL_SCALE = 0.5  # m/s
OMEGA_SCALE = 5.0  # rad/s


@dataclasses.dataclass
class CupMotion:
    """Horizontal motion of the cup from time t0: x = x0 + v0 (t - t0) + a (t - t0)^2 / 2
    (an offset from its start), as a kinematic body's ``motion(t)``."""

    t0: float = 0.0
    x0: float = 0.0
    v0: float = 0.0
    a: float = 0.0

    def position(self, t: float) -> float:
        tau = max(t - self.t0, 0.0)
        return self.x0 + self.v0 * tau + 0.5 * self.a * tau * tau

    def velocity(self, t: float) -> float:
        return self.v0 + self.a * max(t - self.t0, 0.0)

    def __call__(self, t: float):
        return np.array([self.position(t), 0.0]), 0.0, np.array([self.velocity(t), 0.0]), 0.0


class CarryCupEnv(SphEnv, EzPickle):
    """
    ## Description
    An open cup (a rigid compound body: a bottom and two side walls) holds water (SPH) just
    above the floor of an otherwise dry 2D tank. The agent carries the cup horizontally
    to a target x position drawn per episode, as a hand would: it sets the cup's
    horizontal acceleration, and water that sloshes over the rim is lost. The cup is a
    kinematic body (it pushes the water and is not pushed back): a dynamic cup resting on
    the floor sticks to it (its boundary particles sit in the gaps between the floor's,
    so it does not slide below ~5x its weight even without friction), and carrying
    rather than pushing is the task anyway.

    ## Action Space
    `Box(-1, 1, (1,), float32)`: the cup's horizontal acceleration over the next control
    period, times `max_accel` (m/s^2); the speed is limited to `max_speed` and the cup
    stops before a wall.

    ## Observation Space
    `Dict` with two `float32` entries:

    `"body"`: `Box(-10, 10, (9,))` (clipped):

    | Num | Observation                                   | Normalisation          |
    |-----|-----------------------------------------------|------------------------|
    | 0   | x of the cup's centre of mass minus its start | / (tank width / 2)     |
    | 1   | y of the centre of mass minus its start (0)   | / cup height           |
    | 2   | x velocity                                    | / 0.5 m/s              |
    | 3   | y velocity                                    | / 0.5 m/s              |
    | 4   | sine of the cup's angle                       |                        |
    | 5   | cosine of the cup's angle                     |                        |
    | 6   | angular velocity                              | / 5 rad/s              |
    | 7   | target x minus x of the centre of mass        | / 0.5 m                |
    | 8   | fraction of the water still in the cup        |                        |

    `"density"`: `Box(0, 2, (rows * columns,))`, a flattened row-major grid (reshape it to
    `env.unwrapped.grid_shape`): fluid density as a fraction of the rest density
    on a grid over a window that follows the cup (`density_window` = (width, height) m,
    centred on the cup in x, from the floor up; row 0 is the bottom), so the sloshing shows.

    ## Rewards
    Per step, each term also in `info`:
    - `reward_progress` = `progress_weight * (d_before - d_after) / 0.1 m`, d = |x - target|;
    - `reward_spill` = `-spill_weight * (particles spilled this step)`; a particle spills
      when it leaves the cup's inside (in the cup's frame: between the outer faces of the
      walls and below the rim plus one cup height) and stays counted;
    - `reward_hold` = `hold_bonus` while `|x - target| < tolerance`;
    - `reward_effort` = `-effort_weight * action^2`.
    `info["is_success"]`: within `tolerance` of the target with at most `max_spill` of the
    water lost; `info["spilled"]`: particles lost so far, `info["spilled_fraction"]`.

    ## Starting State
    The cup and its water settled once at rest (copied per reset). The target is uniform in
    `target_range` (m from the cup's start).

    ## Episode End
    - Termination: more than half the water spilled, or the simulation diverged
      (`info["diverged"]`, `info["message"]`; the observation is the last valid one).
    - Truncation: 200 steps (10 s), by the registered `TimeLimit`.

    ## Arguments
    | Argument | Default | Meaning |
    |---|---|---|
    | `spacing` | 0.02 | particle spacing, m (~40 fluid particles in the cup) |
    | `control_period` | 0.05 | s per env step (`render_fps` = 1 / it) |
    | `tank_size` | (1.5, 0.5) | m |
    | `cup_inner_size` | (0.2, 0.11) | inside width and wall height above the bottom, m |
    | `cup_wall` | 0.03 | wall and bottom thickness, m |
    | `fill_height` | 0.08 | water height in the cup, m |
    | `viscosity` | 0.002 | m^2/s; at the simulator's default 0.01 the water barely sloshes |
    | `target_range` | (0.3, 0.7) | target distance from the start, m |
    | `max_accel` | 8.0 | m/s^2 at action 1 |
    | `max_speed` | 0.6 | m/s |
    | `tolerance` | 0.05 | m |
    | `max_spill` | 0.1 | fraction of the water allowed lost for success |
    | `progress_weight`, `spill_weight` | 1.0, 2.0 | reward weights |
    | `hold_bonus`, `effort_weight` | 0.5, 0.05 | reward weights |
    | `grid_shape` | (8, 8) | density grid (rows, columns) |
    | `density_window` | (0.4, 0.3) | m |
    | `solver`, `numba_threads` | None, 1 | as FloatUpright-v0 |
    | `render_mode`, `render_size` | None, (320, 120) | as FloatUpright-v0 |

    ## Version History
    - v0: initial version.
    """

    def __init__(self, spacing: float = 0.02, control_period: float = 0.05,
                 tank_size=(1.5, 0.5), cup_inner_size=(0.2, 0.11), cup_wall: float = 0.03,
                 fill_height: float = 0.08, viscosity: float = 0.002, target_range=(0.3, 0.7),
                 max_accel: float = 8.0, max_speed: float = 0.6, tolerance: float = 0.05,
                 max_spill: float = 0.1,
                 progress_weight: float = 1.0, spill_weight: float = 2.0,
                 hold_bonus: float = 0.5, effort_weight: float = 0.05, grid_shape=(8, 8),
                 density_window=(0.4, 0.3), solver=None, numba_threads: int = 1,
                 render_mode: str | None = None,
                 render_size=(320, 120), **unknown):
        reject_unknown(type(self), unknown)
        EzPickle.__init__(self, spacing=spacing, control_period=control_period,
                          tank_size=tank_size, cup_inner_size=cup_inner_size,
                          cup_wall=cup_wall, fill_height=fill_height, viscosity=viscosity,
                          target_range=target_range, max_accel=max_accel, max_speed=max_speed,
                          tolerance=tolerance, max_spill=max_spill,
                          progress_weight=progress_weight, spill_weight=spill_weight,
                          hold_bonus=hold_bonus, effort_weight=effort_weight,
                          grid_shape=grid_shape, density_window=density_window,
                          solver=solver, numba_threads=numba_threads, render_mode=render_mode,
                          render_size=render_size)
        self.tank_size = check_pair("tank_size", tank_size, 0.2, 10.0)
        self.cup_inner_size = check_pair("cup_inner_size", cup_inner_size, 0.02, 2.0)
        self.cup_wall = check_number("cup_wall", cup_wall, 0.005, 0.2)
        self.fill_height = check_number("fill_height", fill_height, 0.0,
                                        self.cup_inner_size[1], lo_open=True)
        self.viscosity = check_number("viscosity", viscosity, 0.0, 1.0)
        self.target_range = check_range("target_range", target_range, 0.0, 10.0)
        self.max_accel = check_number("max_accel", max_accel, 0.0, 100.0, lo_open=True)
        self.max_speed = check_number("max_speed", max_speed, 0.0, 5.0, lo_open=True)
        self.tolerance = check_number("tolerance", tolerance, 0.0, 1.0, lo_open=True)
        self.max_spill = check_number("max_spill", max_spill, 0.0, 1.0)
        self.progress_weight = check_number("progress_weight", progress_weight, 0.0)
        self.spill_weight = check_number("spill_weight", spill_weight, 0.0)
        self.hold_bonus = check_number("hold_bonus", hold_bonus, 0.0)
        self.effort_weight = check_number("effort_weight", effort_weight, 0.0)
        self.density_window_size = check_pair("density_window", density_window, 0.01, 10.0)
        super().__init__(spacing=spacing, control_period=control_period, solver=solver,
                         numba_threads=numba_threads,
                         grid_shape=grid_shape, render_mode=render_mode,
                         render_size=render_size, n_actions=1)
        if self.spacing > min(self.cup_inner_size[0], self.fill_height) / 2.0:
            raise ValueError(f"spacing {self.spacing} m is too coarse for a cup "
                             f"{self.cup_inner_size[0]} m wide filled {self.fill_height} m: "
                             f"at most half of the smaller")
        far = self.cup_start_x + self.target_range[1] + self.cup_outer_width / 2
        if far > self.tank_size[0]:
            raise ValueError(f"target_range {list(self.target_range)} reaches x = {far:.3f} m,"
                             f" beyond the tank's width {self.tank_size[0]} m")

    n_body_obs = 9

    # ---- derived geometry -------------------------------------------------------------
    @property
    def cup_outer_width(self) -> float:
        return self.cup_inner_size[0] + 2.0 * self.cup_wall

    @property
    def cup_height(self) -> float:
        return self.cup_inner_size[1] + self.cup_wall

    @property
    def cup_start_x(self) -> float:
        return 0.1 * self.tank_size[0] + 0.5 * self.cup_outer_width

    def _build_scene(self) -> Scene:
        w, hw = self.cup_inner_size
        t = self.cup_wall
        cx = self.cup_start_x
        y0 = 0.002  # a hair above the floor; contacts take it from there
        parts = [Box(center=(cx, y0 + 0.5 * t), size=(w + 2 * t, t)),
                 Box(center=(cx - 0.5 * (w + t), y0 + t + 0.5 * hw), size=(t, hw)),
                 Box(center=(cx + 0.5 * (w + t), y0 + t + 0.5 * hw), size=(t, hw))]
        cup = Body(parts=parts, kind="kinematic", motion=CupMotion(), name="cup")
        water = FluidBlock(lo=(cx - 0.5 * w, y0 + t), hi=(cx + 0.5 * w, y0 + t + self.fill_height))
        return Scene(spacing=self.spacing, tank=Tank(lo=(0.0, 0.0), hi=self.tank_size),
                     blocks=[water], bodies=[cup], fluid=Fluid(viscosity=self.viscosity))

    # ---- episode ----------------------------------------------------------------------
    def _randomize(self, sim) -> None:
        sim.bodies[CUP].motion = CupMotion()
        self.start_pos = sim.body_pos[CUP].copy()
        self.target = float(self.start_pos[0] + self.np_random.uniform(*self.target_range))
        self.spilled_mask = np.zeros(sim.n_fluid, dtype=bool)
        self._update_spill()
        self._prev_distance = abs(self.distance)

    def _inside_cup(self) -> np.ndarray:
        sim = self.sim
        c, s = math.cos(sim.body_angle[CUP]), math.sin(sim.body_angle[CUP])
        d = sim.positions - sim.body_pos[CUP]
        # particle positions in the cup's frame, as world coordinates of the cup at t = 0
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], 1) \
            + sim.body_pos0[CUP]
        half = 0.5 * self.cup_outer_width
        cx = self.cup_start_x
        return ((local[:, 0] > cx - half) & (local[:, 0] < cx + half)
                & (local[:, 1] < 2.0 * self.cup_height))

    def _update_spill(self) -> int:
        new = ~self._inside_cup() & ~self.spilled_mask
        self.spilled_mask |= new
        return int(new.sum())

    @property
    def distance(self) -> float:
        return float(self.sim.body_pos[CUP, 0] - self.target)

    @property
    def spilled_fraction(self) -> float:
        return float(self.spilled_mask.mean())

    def _apply_action(self, sim, action: np.ndarray) -> None:
        """Constant acceleration over the control period, within the speed limit; stop
        (decelerate to rest over the period) where the cup would leave its track."""
        T = self.control_period
        m = sim.bodies[CUP].motion
        x0, v0 = m.position(sim.time), m.velocity(sim.time)
        v1 = float(np.clip(v0 + float(action[0]) * self.max_accel * T, -self.max_speed,
                           self.max_speed))
        lo = 0.5 * self.cup_outer_width + 0.02 - self.cup_start_x
        hi = self.tank_size[0] - 0.5 * self.cup_outer_width - 0.02 - self.cup_start_x
        if not lo <= x0 + 0.5 * (v0 + v1) * T <= hi:
            v1 = 0.0
        sim.bodies[CUP].motion = CupMotion(t0=sim.time, x0=x0, v0=v0, a=(v1 - v0) / T)

    def _get_body_obs(self) -> np.ndarray:
        sim = self.sim
        p = sim.body_pos[CUP] - self.start_pos
        v = sim.body_vel[CUP]
        a = sim.body_angle[CUP]
        return np.array([p[0] / (0.5 * self.tank_size[0]), p[1] / self.cup_height,
                         v[0] / VEL_SCALE, v[1] / VEL_SCALE, math.sin(a), math.cos(a),
                         sim.body_omega[CUP] / OMEGA_SCALE, -self.distance / 0.5,
                         1.0 - self.spilled_fraction], dtype=np.float64)

    def _get_rew(self, action):
        new_spill = self._update_spill()
        d = abs(self.distance)
        progress = self.progress_weight * (self._prev_distance - d) / 0.1
        self._prev_distance = d
        spill = -self.spill_weight * new_spill
        hold = self.hold_bonus if d < self.tolerance else 0.0
        effort = -self.effort_weight * float(np.mean(action**2))
        return progress + spill + hold + effort, {
            "reward_progress": progress, "reward_spill": spill, "reward_hold": hold,
            "reward_effort": effort}

    def _get_terminated(self) -> bool:
        return self.spilled_fraction > 0.5

    def _step_info(self):
        return {"distance": self.distance, "spilled": int(self.spilled_mask.sum()),
                "spilled_fraction": self.spilled_fraction,
                "tilt": wrap_angle(float(self.sim.body_angle[CUP])),
                "is_success": bool(abs(self.distance) < self.tolerance
                                   and self.spilled_fraction <= self.max_spill)}

    def _reset_info(self):
        return {"target": self.target}

    def _density_window(self):
        x = float(self.sim.body_pos[CUP, 0])
        w, h = self.density_window_size
        return (x - 0.5 * w, 0.0), (x + 0.5 * w, h)

    def _render_extras(self):
        t = self.sim.scene.tank
        w = 0.5 * self.spacing
        x = self.target
        marker = np.array([[x - w, t.lo[1]], [x + w, t.lo[1]], [x + w, t.hi[1]],
                           [x - w, t.hi[1]]])
        return [marker], [(40, 170, 60)]
