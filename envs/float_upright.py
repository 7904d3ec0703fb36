"""SphGym/FloatUpright-v0: keep a top-heavy float upright in waves."""

from __future__ import annotations

import math

import numpy as np
from gymnasium.utils import EzPickle

from .base import check_number, reject_unknown
from .wave_tank import FLOAT, WaveTankEnv


class FloatUprightEnv(WaveTankEnv, EzPickle):
    """
    ## Description
    A tall, narrow box floats in a 2D wave tank simulated with SPH (DFSPH with two-way
    rigid-fluid coupling). Upright it is statically unstable: a box of width w, height H
    and density ratio s = rho / rho0 floats upright stably only if (w / H)^2 > 6 s (1 - s)
    (metacentric height > 0); the default w / H = 0.5, s = 0.5 gives 0.25 < 1.5, so left
    alone it rolls onto its side within a second or two. A plunger wave maker at the left
    end of the tank moves up and down and sends waves of an amplitude and period drawn per
    episode. The agent applies a torque and a horizontal force to the float's centre of
    mass to keep it upright.

    ## Action Space
    `Box(-1, 1, (2,), float32)`, scaled inside to physical loads (per metre of depth):

    | Num | Action                                  | Unit  | Scale          |
    |-----|-----------------------------------------|-------|----------------|
    | 0   | torque on the float (counter-clockwise) | N m/m | `max_torque`   |
    | 1   | horizontal force on the centre of mass  | N/m   | `max_force`    |

    ## Observation Space
    `Dict` with two `float32` entries:

    `"body"`: `Box(-10, 10, (7,))` (clipped):

    | Num | Observation                                  | Normalisation           |
    |-----|----------------------------------------------|-------------------------|
    | 0   | x of the centre of mass minus its rest x     | / (tank width / 2)      |
    | 1   | y of the centre of mass minus its rest y     | / float height          |
    | 2   | x velocity                                   | / 0.5 m/s               |
    | 3   | y velocity                                   | / 0.5 m/s               |
    | 4   | sine of the tilt angle                       |                         |
    | 5   | cosine of the tilt angle                     |                         |
    | 6   | angular velocity                             | / 5 rad/s               |

    `"density"`: `Box(0, 2, (rows * columns,))`, a flattened row-major grid (reshape it to
    `env.unwrapped.grid_shape`): fluid density over the whole tank on a grid of
    `grid_shape` = (rows, columns) cells, as a fraction of the rest density (cloud-in-cell
    deposition of the particles; 1 is full, 0 is air; row 0 is the bottom). It shows the
    waves coming.

    ## Rewards
    Per step, each term also in `info`:
    - `reward_upright` = `upright_weight * cos(tilt)`: up to 1 per step for standing;
    - `reward_effort` = `-effort_weight * mean(action^2)`.

    ## Starting State
    The tank's water and the float were settled once at rest (float held upright), and
    every reset copies that state; then the float is tilted by an angle uniform in
    `[-initial_tilt, initial_tilt]` rad and the wave maker starts with an amplitude uniform
    in `wave_amplitude_range` (m) and a period uniform in `wave_period_range` (s), ramped in
    over one period. `info` of `reset` gives `wave_amplitude` and `wave_period`.

    ## Episode End
    - Termination: the tilt exceeds `capsize_angle` rad (`info["capsized"]`), or the
      simulation diverged (`SimulationError`): then `terminated=True`, `info["diverged"]`
      is True, `info["message"]` says why, and the observation is the last valid one.
    - Truncation: 200 steps (10 s at the default control period), by the registered
      `TimeLimit`.

    ## Arguments
    ```python
    gymnasium.make("envs:SphGym/FloatUpright-v0", spacing=0.03, control_period=0.05, ...)
    ```
    | Argument | Default | Meaning |
    |---|---|---|
    | `spacing` | 0.03 | particle spacing, m (~370 fluid particles) |
    | `control_period` | 0.05 | s of simulation per env step (`render_fps` = 1 / it) |
    | `tank_size` | (1.2, 0.6) | tank width, height, m |
    | `water_depth` | 0.3 | m |
    | `float_size` | (0.1, 0.2) | float width, height, m |
    | `float_density` | 500.0 | kg/m^3 (water: 1000) |
    | `float_x` | 0.6 | float's position, fraction of the tank width |
    | `wave_amplitude_range` | (0.015, 0.04) | wave maker stroke amplitude, m |
    | `wave_period_range` | (0.7, 1.2) | wave maker period, s |
    | `initial_tilt` | 0.05 | largest initial tilt, rad |
    | `max_torque` | 4.0 | N m per metre at action 1 |
    | `max_force` | 20.0 | N per metre at action 1 |
    | `capsize_angle` | 1.0 | rad |
    | `upright_weight`, `effort_weight` | 1.0, 0.1 | reward weights |
    | `grid_shape` | (8, 16) | density grid (rows, columns) |
    | `numba_threads` | 1 | numba threads for this env's simulation (set per calling thread) |
    | `solver` | None | `sph_gym.Solver` or dict of its fields; None: `envs.base.default_solver()` |
    | `render_mode` | None | `"rgb_array"` or `"human"` (needs pygame: `sph-gym[human]`) |
    | `render_size` | (320, 160) | frame (width, height), px |

    ## Version History
    - v0: initial version.
    """

    def __init__(self, spacing: float = 0.03, control_period: float = 0.05,
                 tank_size=(1.2, 0.6), water_depth: float = 0.3, float_size=(0.1, 0.2),
                 float_density: float = 500.0, float_x: float = 0.6,
                 wave_amplitude_range=(0.015, 0.04), wave_period_range=(0.7, 1.2),
                 initial_tilt: float = 0.05, max_torque: float = 4.0, max_force: float = 20.0,
                 capsize_angle: float = 1.0, upright_weight: float = 1.0,
                 effort_weight: float = 0.1, grid_shape=(8, 16), solver=None,
                 numba_threads: int = 1,
                 render_mode: str | None = None, render_size=(320, 160), **unknown):
        reject_unknown(type(self), unknown)
        EzPickle.__init__(self, spacing=spacing, control_period=control_period,
                          tank_size=tank_size, water_depth=water_depth, float_size=float_size,
                          float_density=float_density, float_x=float_x,
                          wave_amplitude_range=wave_amplitude_range,
                          wave_period_range=wave_period_range, initial_tilt=initial_tilt,
                          max_torque=max_torque, max_force=max_force,
                          capsize_angle=capsize_angle, upright_weight=upright_weight,
                          effort_weight=effort_weight, grid_shape=grid_shape, solver=solver,
                          numba_threads=numba_threads,
                          render_mode=render_mode, render_size=render_size)
        self.initial_tilt = check_number("initial_tilt", initial_tilt, 0.0, 1.0)
        self.max_torque = check_number("max_torque", max_torque, 0.0, 1e4, lo_open=True)
        self.max_force = check_number("max_force", max_force, 0.0, 1e4)
        self.capsize_angle = check_number("capsize_angle", capsize_angle, 0.1, math.pi)
        self.upright_weight = check_number("upright_weight", upright_weight, 0.0)
        self.effort_weight = check_number("effort_weight", effort_weight, 0.0)
        super().__init__(tank_size=tank_size, water_depth=water_depth, float_size=float_size,
                         float_density=float_density, float_x=float_x,
                         wave_amplitude_range=wave_amplitude_range,
                         wave_period_range=wave_period_range, spacing=spacing,
                         control_period=control_period, solver=solver, grid_shape=grid_shape,
                         numba_threads=numba_threads,
                         render_mode=render_mode, render_size=render_size, n_actions=2)

    n_body_obs = 7

    def _randomize(self, sim) -> None:
        sim.body_angle[FLOAT] = self.np_random.uniform(-self.initial_tilt, self.initial_tilt)
        self._start_waves(sim)

    def _apply_action(self, sim, action: np.ndarray) -> None:
        sim.apply_force(FLOAT, force=(float(action[1]) * self.max_force, 0.0),
                        torque=float(action[0]) * self.max_torque)

    def _get_body_obs(self) -> np.ndarray:
        return np.array(self._float_state(), dtype=np.float64)

    def _get_rew(self, action):
        upright = self.upright_weight * math.cos(self.tilt)
        effort = -self.effort_weight * float(np.mean(action**2))
        return upright + effort, {"reward_upright": upright, "reward_effort": effort}

    def _get_terminated(self) -> bool:
        return abs(self.tilt) > self.capsize_angle

    def _step_info(self):
        capsized = abs(self.tilt) > self.capsize_angle
        # success (SB3's convention, read at the episode's end): upright all along
        return {"tilt": self.tilt, "capsized": capsized, "is_success": not capsized}
