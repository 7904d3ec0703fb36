"""SphGym/CarryCup-v0: carry a cup of water through the air to a target without spilling."""

from __future__ import annotations

import math

import numpy as np
from gymnasium.utils import EzPickle

from sph_gym import Box, Fluid, FluidBlock, Scene, Tank
from sph_gym.rigid import Body

from .base import (
    SphEnv,
    body_polygon,
    check_number,
    check_pair,
    check_range,
    reject_unknown,
    wrap_angle,
)

CUP = 0
VEL_SCALE = 0.5  # m/s
OMEGA_SCALE = 5.0  # rad/s


class CarryCupEnv(SphEnv, EzPickle):
    """
    ## Description
    An open cup (a dynamic rigid compound body: a bottom and two side walls) holds water
    (SPH) in the air of an otherwise dry 2D tank. A "hand" holds it up: the env applies a
    constant upward force equal to the weight of the cup plus the water still in it, at
    the cup's centre of mass, so that at the zero action the cup hovers. The agent adds a
    horizontal force and a torque to carry the cup to a target x drawn per episode. The
    coupling is two-way: the water's pressure is the only thing that pushes it along with
    the cup, and water that sloshes pushes the cup back (and tilts it: the water's weight
    acts above the hand, so an untended cup slowly tips). Water that sloshes over the rim
    falls to the tank floor and is lost. (Carried rather than pushed along the floor: a
    dynamic cup resting on the floor sticks to it, its boundary particles sitting in the
    gaps between the floor's.)

    ## Action Space
    `Box(-1, 1, (2,), float32)`: `[horizontal force / max_force, torque / max_torque]`
    (N and N m per metre of depth), held over the next control period on top of the
    hand's weight support. At the defaults `max_force` 120 N is ~5.2 m/s^2 on the cup and
    its water (23.2 kg per metre), and full force sloshes water out (the free surface
    tilts by a/g: 0.05 m at the wall against 0.03 m of freeboard). `max_torque` 10 N m
    matches the water's tipping torque, ~10 N m per radian of tilt (estimated: its centre
    of mass sits 2 cm above the cup's and it runs to the low side; an untended cup tips
    over in ~1 s), so the agent has to act on the tilt early.

    ## Observation Space
    `Dict` with two `float32` entries:

    `"body"`: `Box(-10, 10, (9,))` (clipped):

    | Num | Observation                                   | Normalisation          |
    |-----|-----------------------------------------------|------------------------|
    | 0   | x of the cup's centre of mass minus its start | / (tank width / 2)     |
    | 1   | y of the centre of mass minus its start       | / cup height           |
    | 2   | x velocity                                    | / 0.5 m/s              |
    | 3   | y velocity                                    | / 0.5 m/s              |
    | 4   | sine of the cup's angle                       |                        |
    | 5   | cosine of the cup's angle                     |                        |
    | 6   | angular velocity                              | / 5 rad/s              |
    | 7   | target x minus x of the centre of mass        | / 0.5 m                |
    | 8   | fraction of the water still in the cup        |                        |

    `"density"`: `Box(0, 2, (rows * columns,))`, a flattened row-major grid (reshape it to
    `env.unwrapped.grid_shape`): fluid density as a fraction of the rest density on a grid
    over a window that follows the cup (`density_window` = (width, height) m, centred on
    the cup's centre of mass; row 0 is the bottom), so the sloshing shows.

    ## Rewards
    Per step, each term also in `info`:
    - `reward_progress` = `progress_weight * (d_before - d_after) / 0.1 m`, d = |x - target|;
    - `reward_spill` = `-spill_weight * (particles spilled this step)`; a particle spills
      when it leaves the cup's inside (in the cup's frame: between the outer faces of the
      walls, above the bottom's underside and below the rim plus one cup height) and stays
      counted (by particle index);
    - `reward_hold` = `hold_bonus` while `|x - target| < tolerance`;
    - `reward_effort` = `-effort_weight * mean(action^2)`;
    - `reward_fail` = `-fail_penalty` on the step that ends the episode early (half the
      water spilled, or the cup at a wall): without it, ending the episode would be a way
      to stop the spill penalties.
    `info["is_success"]`: within `tolerance` of the target with at most `max_spill` of the
    water lost; `info["spilled"]`: particles lost so far, `info["spilled_fraction"]`,
    `info["tilt"]` (rad), `info["hit_wall"]`, `info["hand_force"]` (N, the support).

    ## Starting State
    The water settled once in the cup held fixed in the air (its bottom `hold_height`
    above the floor; pinned at rest after every substep of settling), copied per reset;
    the cup starts at rest and level. The target is uniform in `target_range` (m from the
    cup's start).

    ## Episode End
    - Termination: more than half the water spilled; the cup came within `clearance` of a
      tank wall, the floor or the lid (`info["hit_wall"]`: the hand does not put it down);
      or the simulation diverged (`info["diverged"]`, `info["message"]`; the observation is
      the last valid one).
    - Truncation: 200 steps (10 s), by the registered `TimeLimit`.

    ## Arguments
    | Argument | Default | Meaning |
    |---|---|---|
    | `spacing` | 0.02 | particle spacing, m (40 fluid particles in the cup) |
    | `control_period` | 0.05 | s per env step (`render_fps` = 1 / it) |
    | `tank_size` | (1.5, 0.5) | m |
    | `cup_inner_size` | (0.2, 0.11) | inside width and wall height above the bottom, m |
    | `cup_wall` | 0.03 | wall and bottom thickness, m; over 0.27 spacings (the envs' wall) |
    | `cup_density` | 500.0 | kg/m^3 (7.2 kg per metre at the defaults) |
    | `fill_height` | 0.08 | water height in the cup, m (16 kg per metre) |
    | `hold_height` | 0.15 | height of the cup's underside above the floor at the start, m |
    | `viscosity` | 0.002 | m^2/s; at the simulator's default 0.01 the water barely sloshes |
    | `target_range` | (0.3, 0.7) | target distance from the start, m |
    | `max_force` | 120.0 | N per metre at action 1 (horizontal) |
    | `max_torque` | 10.0 | N m per metre at action 1 |
    | `clearance` | 0.02 | m kept between the cup and the tank's walls, floor and lid |
    | `tolerance` | 0.05 | m |
    | `max_spill` | 0.1 | fraction of the water allowed lost for success |
    | `progress_weight`, `spill_weight` | 1.0, 2.0 | reward weights |
    | `hold_bonus`, `effort_weight` | 0.5, 0.05 | reward weights |
    | `fail_penalty` | 20.0 | reward lost when the episode ends early |
    | `grid_shape` | (8, 8) | density grid (rows, columns) |
    | `density_window` | (0.4, 0.3) | m |
    | `solver`, `numba_threads` | None, 1 | as FloatUpright-v0 |
    | `render_mode`, `render_size` | None, (320, 120) | as FloatUpright-v0 |

    ## Version History
    - v0: a dynamic cup carried by forces (weight support + agent's horizontal force and
      torque), a penalty for ending the episode early; an earlier draft of v0 moved a
      kinematic cup along the floor by acceleration.
    """

    def __init__(self, spacing: float = 0.02, control_period: float = 0.05,
                 tank_size=(1.5, 0.5), cup_inner_size=(0.2, 0.11), cup_wall: float = 0.03,
                 cup_density: float = 500.0, fill_height: float = 0.08,
                 hold_height: float = 0.15, viscosity: float = 0.002,
                 target_range=(0.3, 0.7), max_force: float = 120.0, max_torque: float = 10.0,
                 clearance: float = 0.02, tolerance: float = 0.05, max_spill: float = 0.1,
                 progress_weight: float = 1.0, spill_weight: float = 2.0,
                 hold_bonus: float = 0.5, effort_weight: float = 0.05,
                 fail_penalty: float = 20.0, grid_shape=(8, 8),
                 density_window=(0.4, 0.3), solver=None, numba_threads: int = 1,
                 render_mode: str | None = None,
                 render_size=(320, 120), **unknown):
        reject_unknown(type(self), unknown)
        EzPickle.__init__(self, spacing=spacing, control_period=control_period,
                          tank_size=tank_size, cup_inner_size=cup_inner_size,
                          cup_wall=cup_wall, cup_density=cup_density, fill_height=fill_height,
                          hold_height=hold_height, viscosity=viscosity,
                          target_range=target_range, max_force=max_force,
                          max_torque=max_torque, clearance=clearance,
                          tolerance=tolerance, max_spill=max_spill,
                          progress_weight=progress_weight, spill_weight=spill_weight,
                          hold_bonus=hold_bonus, effort_weight=effort_weight,
                          fail_penalty=fail_penalty, grid_shape=grid_shape,
                          density_window=density_window,
                          solver=solver, numba_threads=numba_threads, render_mode=render_mode,
                          render_size=render_size)
        self.tank_size = check_pair("tank_size", tank_size, 0.2, 10.0)
        self.cup_inner_size = check_pair("cup_inner_size", cup_inner_size, 0.02, 2.0)
        self.cup_wall = check_number("cup_wall", cup_wall, 0.005, 0.2)
        self.cup_density = check_number("cup_density", cup_density, 0.0, 1e5, lo_open=True)
        self.fill_height = check_number("fill_height", fill_height, 0.0,
                                        self.cup_inner_size[1], lo_open=True)
        self.clearance = check_number("clearance", clearance, 0.0, 1.0)
        self.hold_height = check_number("hold_height", hold_height, self.clearance, 10.0,
                                        lo_open=True)
        self.viscosity = check_number("viscosity", viscosity, 0.0, 1.0)
        self.target_range = check_range("target_range", target_range, 0.0, 10.0)
        self.max_force = check_number("max_force", max_force, 0.0, 1e5, lo_open=True)
        self.max_torque = check_number("max_torque", max_torque, 0.0, 1e5, lo_open=True)
        self.tolerance = check_number("tolerance", tolerance, 0.0, 1.0, lo_open=True)
        self.max_spill = check_number("max_spill", max_spill, 0.0, 1.0)
        self.progress_weight = check_number("progress_weight", progress_weight, 0.0)
        self.spill_weight = check_number("spill_weight", spill_weight, 0.0)
        self.hold_bonus = check_number("hold_bonus", hold_bonus, 0.0)
        self.effort_weight = check_number("effort_weight", effort_weight, 0.0)
        self.fail_penalty = check_number("fail_penalty", fail_penalty, 0.0)
        self.density_window_size = check_pair("density_window", density_window, 0.01, 10.0)
        super().__init__(spacing=spacing, control_period=control_period, solver=solver,
                         numba_threads=numba_threads,
                         grid_shape=grid_shape, render_mode=render_mode,
                         render_size=render_size, n_actions=2)
        if self.spacing > min(self.cup_inner_size[0], self.fill_height) / 2.0:
            raise ValueError(f"spacing {self.spacing} m is too coarse for a cup "
                             f"{self.cup_inner_size[0]} m wide filled {self.fill_height} m: "
                             f"at most half of the smaller")
        depth = self._scene().boundary_depth  # the boundary layer, inside the cup's outline
        if self.cup_wall <= 2.0 * depth:
            raise ValueError(f"cup_wall {self.cup_wall} m is too thin for spacing "
                             f"{self.spacing} m: a wall must be thicker than twice the "
                             f"boundary layer's depth ({2.0 * depth:.4g} m here), or a single "
                             "particle samples each wall and the water runs through it")
        far = self.cup_start_x + self.target_range[1] + self.cup_outer_width / 2
        if far > self.tank_size[0] - self.clearance:
            raise ValueError(f"target_range {list(self.target_range)} reaches x = {far:.3f} m,"
                             f" beyond the tank's width {self.tank_size[0]} m less the "
                             f"clearance")
        top = self.hold_height + self.cup_height + self.clearance
        if top > self.tank_size[1]:
            raise ValueError(f"hold_height {self.hold_height} m puts the cup's rim at "
                             f"{top - self.clearance:.3f} m: within the clearance of the "
                             f"tank's lid at {self.tank_size[1]} m")
        self._check_scene()

    scene_args = ("spacing", "tank_size", "cup_inner_size", "cup_wall", "cup_density",
                  "fill_height", "hold_height", "viscosity")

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
        y0 = self.hold_height
        parts = [Box(center=(cx, y0 + 0.5 * t), size=(w + 2 * t, t)),
                 Box(center=(cx - 0.5 * (w + t), y0 + t + 0.5 * hw), size=(t, hw)),
                 Box(center=(cx + 0.5 * (w + t), y0 + t + 0.5 * hw), size=(t, hw))]
        cup = Body(parts=parts, kind="dynamic", density=self.cup_density, name="cup")
        water = FluidBlock(lo=(cx - 0.5 * w, y0 + t), hi=(cx + 0.5 * w, y0 + t + self.fill_height))
        return Scene(spacing=self.spacing, tank=Tank(lo=(0.0, 0.0), hi=self.tank_size),
                     blocks=[water], bodies=[cup], fluid=Fluid(viscosity=self.viscosity))

    # ---- the hand ---------------------------------------------------------------------
    def _support(self, sim, n_water: int, t: float) -> float:
        """Upward force (N per metre) that holds the cup and ``n_water`` particles at time
        ``t`` (gravity ramps in at the start of settling)."""
        g = -float(sim.scene.gravity_at(t)[1])
        return (float(sim.body_mass[CUP]) + n_water * float(sim.mass)) * g

    def _settle_control(self, sim) -> None:
        sim.apply_force(CUP, force=(0.0, self._support(sim, sim.n_fluid,
                                                       sim.time + 0.5 * self.control_period)))

    settle_time = 2.0  # s: the water in the pinned cup still rocks after 1 s

    def _settle(self) -> None:
        """Settle (cup pinned), then take the water's remaining net momentum out: pinning
        the cup absorbs the cup's share of the water's rocking, and what is left would
        carry the free cup and its water off at a steady ~1 cm/s."""
        super()._settle()
        sim = self.sim
        sim.v[...] -= sim.v.mean(axis=0)
        sim.body_vel[CUP] = 0.0
        sim.body_omega[CUP] = 0.0
        self._snapshot = self._save_state(sim)

    def _settle_substep(self, sim, info) -> None:
        """Pin the cup at its start pose, at rest, while the water settles in it."""
        sim.body_pos[CUP] = sim.body_pos0[CUP]
        sim.body_angle[CUP] = 0.0
        sim.body_vel[CUP] = 0.0
        sim.body_omega[CUP] = 0.0

    # ---- episode ----------------------------------------------------------------------
    def _randomize(self, sim) -> None:
        self.start_pos = sim.body_pos[CUP].copy()
        self.target = float(self.start_pos[0] + self.np_random.uniform(*self.target_range))
        self.spilled_mask = np.zeros(sim.n_fluid, dtype=bool)
        self._update_spill()
        self._prev_distance = abs(self.distance)
        self.hit_wall = False
        sim.apply_force(CUP, force=(0.0, self.hand_force))

    def _inside_cup(self) -> np.ndarray:
        sim = self.sim
        c, s = math.cos(sim.body_angle[CUP]), math.sin(sim.body_angle[CUP])
        d = sim.positions - sim.body_pos[CUP]
        # particle positions in the cup's frame, as world coordinates of the cup at t = 0
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], 1) \
            + sim.body_pos0[CUP]
        half = 0.5 * self.cup_outer_width
        cx = self.cup_start_x
        y0 = self.hold_height
        return ((local[:, 0] > cx - half) & (local[:, 0] < cx + half)
                & (local[:, 1] > y0) & (local[:, 1] < y0 + 2.0 * self.cup_height))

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

    @property
    def hand_force(self) -> float:
        """The hand's upward support now: the cup and the water not yet spilled."""
        return self._support(self.sim, int((~self.spilled_mask).sum()), self.sim.time)

    def _wall_gap(self) -> float:
        """Smallest distance (m) from the cup's corners to the tank's walls, floor and lid."""
        sim = self.sim
        pts = np.concatenate([body_polygon(sim, CUP, p)
                              for p in range(len(sim.bodies[CUP].parts))])
        lo, hi = sim.scene.tank.lo, sim.scene.tank.hi
        return float(min(np.min(pts[:, 0] - lo[0]), np.min(hi[0] - pts[:, 0]),
                         np.min(pts[:, 1] - lo[1]), np.min(hi[1] - pts[:, 1])))

    def _apply_action(self, sim, action: np.ndarray) -> None:
        sim.apply_force(CUP, force=(float(action[0]) * self.max_force, self.hand_force),
                        torque=float(action[1]) * self.max_torque)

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
        fail = -self.fail_penalty if self._failed() else 0.0
        return progress + spill + hold + effort + fail, {
            "reward_progress": progress, "reward_spill": spill, "reward_hold": hold,
            "reward_effort": effort, "reward_fail": fail}

    def _failed(self) -> bool:
        return self.spilled_fraction > 0.5 or self._wall_gap() < self.clearance

    def _get_terminated(self) -> bool:
        self.hit_wall = self._wall_gap() < self.clearance
        return self.spilled_fraction > 0.5 or self.hit_wall

    def _step_info(self):
        return {"distance": self.distance, "spilled": int(self.spilled_mask.sum()),
                "spilled_fraction": self.spilled_fraction,
                "tilt": wrap_angle(float(self.sim.body_angle[CUP])),
                "hit_wall": self.hit_wall, "hand_force": self.hand_force,
                "is_success": bool(abs(self.distance) < self.tolerance
                                   and self.spilled_fraction <= self.max_spill)}

    def _reset_info(self):
        return {"target": self.target}

    def _density_window(self):
        x, y = (float(v) for v in self.sim.body_pos[CUP])
        w, h = self.density_window_size
        return (x - 0.5 * w, y - 0.5 * h), (x + 0.5 * w, y + 0.5 * h)

    def _render_extras(self):
        return self._target_marker(self.target)
