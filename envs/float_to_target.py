"""SphGym/FloatToTarget-v0: push a float to a target position and hold it against waves."""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from .base import check_number, check_range, reject_unknown
from .wave_tank import FLOAT, WaveTankEnv


class FloatToTargetEnv(WaveTankEnv, EzPickle):
    """
    ## Description
    A wide, stable float (default 0.3 m x 0.1 m, half the density of water) lies in a 2D
    SPH wave tank whose plunger wave maker at the left end sends waves of an amplitude and
    period drawn per episode; they push the float around. The agent applies a horizontal
    force to the float to bring it to a target x position, drawn per episode, and to hold it
    there.

    ## Action Space
    `Box(-1, 1, (1,), float32)`: the horizontal force on the float's centre of mass,
    times `max_force` (N per metre of depth).

    ## Observation Space
    `Dict` with two `float32` entries:

    `"body"`: `Box(-10, 10, (8,))` (clipped):

    | Num | Observation                                  | Normalisation           |
    |-----|----------------------------------------------|-------------------------|
    | 0   | x of the centre of mass minus its rest x     | / (tank width / 2)      |
    | 1   | y of the centre of mass minus its rest y     | / float height          |
    | 2   | x velocity                                   | / 0.5 m/s               |
    | 3   | y velocity                                   | / 0.5 m/s               |
    | 4   | sine of the tilt angle                       |                         |
    | 5   | cosine of the tilt angle                     |                         |
    | 6   | angular velocity                             | / 5 rad/s               |
    | 7   | target x minus x of the centre of mass       | / `tolerance`, clipped  |

    `"density"`: `Box(0, 2, (rows * columns,))`: the flattened grid of fluid density over
    the tank as a fraction of the rest density (see FloatUpright-v0).

    ## Rewards
    Per step, each term also in `info`:
    - `reward_distance` = `-distance_weight * |x - target| / (tank width / 2)`;
    - `reward_hold` = `hold_bonus` while `|x - target| < tolerance` (`info["is_success"]`);
    - `reward_effort` = `-effort_weight * action^2`.

    ## Starting State
    The settled tank (copied per reset). The target is uniform in `target_range` (fraction
    of the tank width), at least `min_target_distance` m from the float's start; the float
    starts with a horizontal velocity uniform in `[-initial_speed, initial_speed]`; the
    waves as in FloatUpright-v0 (`info` of `reset` gives `target`, `wave_amplitude`,
    `wave_period`).

    ## Episode End
    - Termination: only if the simulation diverged (`info["diverged"]`, `info["message"]`;
      the observation is the last valid one).
    - Truncation: 200 steps (10 s), by the registered `TimeLimit`.

    ## Arguments
    As FloatUpright-v0 (`spacing`, `control_period`, `tank_size`, `water_depth`,
    `float_x`, `wave_amplitude_range`, `wave_period_range`, `grid_shape`, `solver`,
    `numba_threads`, `render_mode`, `render_size`), plus:

    | Argument | Default | Meaning |
    |---|---|---|
    | `float_size` | (0.3, 0.1) | m |
    | `float_density` | 500.0 | kg/m^3 |
    | `target_range` | (0.35, 0.85) | target x, fraction of the tank width |
    | `min_target_distance` | 0.15 | m |
    | `initial_speed` | 0.05 | m/s |
    | `max_force` | 20.0 | N per metre at action 1 |
    | `tolerance` | 0.05 | m |
    | `distance_weight`, `hold_bonus`, `effort_weight` | 1.0, 0.5, 0.05 | reward weights |

    ## Version History
    - v0: initial version.
    """

    def __init__(self, spacing: float = 0.03, control_period: float = 0.05,
                 tank_size=(1.2, 0.6), water_depth: float = 0.3, float_size=(0.3, 0.1),
                 float_density: float = 500.0, float_x: float = 0.6,
                 wave_amplitude_range=(0.015, 0.04), wave_period_range=(0.7, 1.2),
                 target_range=(0.35, 0.85), min_target_distance: float = 0.15,
                 initial_speed: float = 0.05, max_force: float = 20.0,
                 tolerance: float = 0.05, distance_weight: float = 1.0,
                 hold_bonus: float = 0.5, effort_weight: float = 0.05, grid_shape=(8, 16),
                 solver=None, numba_threads: int = 1, render_mode: str | None = None,
                 render_size=(320, 160),
                 **unknown):
        reject_unknown(type(self), unknown)
        EzPickle.__init__(self, spacing=spacing, control_period=control_period,
                          tank_size=tank_size, water_depth=water_depth, float_size=float_size,
                          float_density=float_density, float_x=float_x,
                          wave_amplitude_range=wave_amplitude_range,
                          wave_period_range=wave_period_range, target_range=target_range,
                          min_target_distance=min_target_distance, initial_speed=initial_speed,
                          max_force=max_force, tolerance=tolerance,
                          distance_weight=distance_weight, hold_bonus=hold_bonus,
                          effort_weight=effort_weight, grid_shape=grid_shape, solver=solver,
                          numba_threads=numba_threads,
                          render_mode=render_mode, render_size=render_size)
        self.target_range = check_range("target_range", target_range, 0.2, 0.95)
        self.min_target_distance = check_number("min_target_distance", min_target_distance,
                                                0.0, 1.0)
        self.initial_speed = check_number("initial_speed", initial_speed, 0.0, 1.0)
        self.max_force = check_number("max_force", max_force, 0.0, 1e4, lo_open=True)
        self.tolerance = check_number("tolerance", tolerance, 0.0, 1.0, lo_open=True)
        self.distance_weight = check_number("distance_weight", distance_weight, 0.0)
        self.hold_bonus = check_number("hold_bonus", hold_bonus, 0.0)
        self.effort_weight = check_number("effort_weight", effort_weight, 0.0)
        super().__init__(tank_size=tank_size, water_depth=water_depth, float_size=float_size,
                         float_density=float_density, float_x=float_x,
                         wave_amplitude_range=wave_amplitude_range,
                         wave_period_range=wave_period_range, spacing=spacing,
                         control_period=control_period, solver=solver, grid_shape=grid_shape,
                         numba_threads=numba_threads,
                         render_mode=render_mode, render_size=render_size, n_actions=1)
        lo, hi = (r * self.tank_size[0] for r in self.target_range)
        x0 = self.float_rest[0]
        if max(x0 - lo, hi - x0) < self.min_target_distance:
            raise ValueError(f"target_range {list(self.target_range)} has no target at least "
                             f"min_target_distance = {self.min_target_distance} m from the "
                             f"float's start x = {x0:.3f} m")

    n_body_obs = 8

    def _randomize(self, sim) -> None:
        rng = self.np_random
        lo, hi = (r * self.tank_size[0] for r in self.target_range)
        x0 = self.float_rest[0]
        # uniform over the part of the range far enough from the start
        left = max(0.0, (x0 - self.min_target_distance) - lo)
        right = max(0.0, hi - (x0 + self.min_target_distance))
        u = rng.uniform(0.0, left + right)
        self.target = lo + u if u < left else x0 + self.min_target_distance + (u - left)
        sim.body_vel[FLOAT, 0] = rng.uniform(-self.initial_speed, self.initial_speed)
        self._start_waves(sim)

    def _apply_action(self, sim, action: np.ndarray) -> None:
        sim.apply_force(FLOAT, force=(float(action[0]) * self.max_force, 0.0))

    @property
    def distance(self) -> float:
        return float(self.sim.body_pos[FLOAT, 0] - self.target)

    def _get_body_obs(self) -> np.ndarray:
        off = float(np.clip(-self.distance / self.tolerance, -9.0, 9.0))
        return np.array(self._float_state() + [off], dtype=np.float64)

    def _get_rew(self, action):
        d = abs(self.distance)
        dist = -self.distance_weight * d / (0.5 * self.tank_size[0])
        hold = self.hold_bonus if d < self.tolerance else 0.0
        effort = -self.effort_weight * float(np.mean(action**2))
        return dist + hold + effort, {"reward_distance": dist, "reward_hold": hold,
                                      "reward_effort": effort}

    def _step_info(self):
        return {"distance": self.distance, "is_success": abs(self.distance) < self.tolerance}

    def _reset_info(self):
        return {**super()._reset_info(), "target": self.target}

    def _render_extras(self):
        return self._target_marker(self.target)

