"""The wave tank shared by FloatUpright and FloatToTarget: a closed tank of water with a
kinematic plunger wave maker at its left end and one floating box."""

from __future__ import annotations

import math

import numpy as np

from sph_gym import Box, FluidBlock, Scene, Tank
from sph_gym.rigid import Body, DelayedOscillation, Oscillation
from sph_gym.scene import OVERLAP_TOLERANCE

from .base import SphEnv, check_number, check_pair, check_range, wrap_angle

PADDLE, FLOAT = 0, 1  # body indices

VEL_SCALE = 0.5  # m/s: velocities in the observation are divided by this
OMEGA_SCALE = 5.0  # rad/s


class WaveTankEnv(SphEnv):
    """A tank (``tank_size``, water ``water_depth`` deep) whose wave maker is a box that
    moves up and down at the water surface at the left end (a plunger wave maker: it
    crosses no wall, so the fluid behind a piston paddle cannot be squeezed out), with a
    float of ``float_size`` and ``float_density`` at ``float_x`` (fraction of the tank)."""

    def __init__(self, *, tank_size, water_depth, float_size, float_density, float_x,
                 wave_amplitude_range, wave_period_range, **base):
        tw, th = check_pair("tank_size", tank_size, 0.3, 10.0)
        self.tank_size = (tw, th)
        self.water_depth = check_number("water_depth", water_depth, 0.05, 0.8 * th)
        fw, fh = check_pair("float_size", float_size, 0.02, 0.5 * tw)
        self.float_size = (fw, fh)
        self.float_density = check_number("float_density", float_density, 50.0, 950.0)
        self.float_x = check_number("float_x", float_x, 0.3, 0.9)
        self.wave_amplitude_range = check_range("wave_amplitude_range", wave_amplitude_range,
                                                0.0, 0.25 * self.water_depth)
        self.wave_period_range = check_range("wave_period_range", wave_period_range, 0.2, 10.0)
        super().__init__(**base)
        if self.spacing > min(fw, fh, self.water_depth) / 3.0:
            raise ValueError(f"spacing {self.spacing} m is too coarse for a float of "
                             f"{list(self.float_size)} m in water {self.water_depth} m deep: "
                             f"it must be at most a third of the smallest")
        self._check_float_fits()
        self._check_scene()

    scene_args = ("spacing", "tank_size", "water_depth", "float_size", "float_density",
                  "float_x")

    def _check_float_fits(self) -> None:
        """The float at rest must lie inside the tank and clear of the wave maker (touching
        is fine, within the scene's tolerance for bodies that start in contact)."""
        tw, th = self.tank_size
        fw, fh = self.float_size
        tol = OVERLAP_TOLERANCE * self.spacing
        x, y = self.float_rest
        at = f"float_size[0] = {fw} at float_x = {self.float_x}"
        if x + 0.5 * fw > tw + tol:
            raise ValueError(f"{at} reaches x = {x + 0.5 * fw:.4g} m, beyond the tank width "
                             f"{tw} m")
        # the float and the wave maker both straddle the water line: they overlap where
        # their x ranges do
        paddle_end = self.paddle_center[0] + 0.5 * self.paddle_size[0]
        if x - 0.5 * fw < paddle_end - tol:
            raise ValueError(f"{at} reaches back to x = {x - 0.5 * fw:.4g} m, into the wave "
                             f"maker, which ends at x = {paddle_end:.4g} m "
                             f"({paddle_end / tw:.3g} of the tank width)")
        if y - 0.5 * fh < -tol:
            raise ValueError(f"float_size[1] = {fh} at float_density = {self.float_density} "
                             f"floats {self.float_draft:.4g} m deep, deeper than "
                             f"water_depth = {self.water_depth} m")
        if y + 0.5 * fh > th + tol:
            raise ValueError(f"float_size[1] = {fh} at float_density = {self.float_density} "
                             f"in water_depth = {self.water_depth} m reaches y = "
                             f"{y + 0.5 * fh:.4g} m, above the tank height {th} m")

    # ---- derived geometry -------------------------------------------------------------
    @property
    def paddle_size(self) -> tuple[float, float]:
        return (0.13 * self.tank_size[0], 0.2)

    @property
    def paddle_center(self) -> tuple[float, float]:
        return (0.05 * self.tank_size[0] + 0.5 * self.paddle_size[0], self.water_depth + 0.05)

    @property
    def float_draft(self) -> float:
        """Archimedes: the float sinks to density / rho0 of its height."""
        return self.float_density / 1000.0 * self.float_size[1]

    @property
    def float_rest(self) -> np.ndarray:
        """Centre of the float at rest."""
        return np.array([self.float_x * self.tank_size[0],
                         self.water_depth - self.float_draft + 0.5 * self.float_size[1]])

    def _build_scene(self) -> Scene:
        tw, th = self.tank_size
        paddle = Body(parts=[Box(center=self.paddle_center, size=self.paddle_size)],
                      kind="kinematic", motion=DelayedOscillation(Oscillation(), start=math.inf),
                      name="wave maker")
        flt = Body(parts=[Box(center=tuple(self.float_rest), size=self.float_size)],
                   density=self.float_density, name="float")
        return Scene(spacing=self.spacing, tank=Tank(lo=(0.0, 0.0), hi=(tw, th)),
                     blocks=[FluidBlock(lo=(0.0, 0.0), hi=(tw, self.water_depth))],
                     bodies=[paddle, flt])

    def _settle_control(self, sim) -> None:
        # hold the float upright (a PD torque held over a control period would ring) and
        # damp its bobbing while the water settles
        sim.body_angle[FLOAT] = 0.0
        sim.body_omega[FLOAT] = 0.0
        sim.body_vel[FLOAT, 0] = 0.0
        fy = -0.5 * sim.body_mass[FLOAT] * sim.body_vel[FLOAT, 1] / self.control_period
        sim.apply_force(FLOAT, force=(0.0, float(fy)))

    def _start_waves(self, sim) -> None:
        """Draw this episode's waves and start the wave maker now (ramped over a period)."""
        rng = self.np_random
        self.wave_amplitude = float(rng.uniform(*self.wave_amplitude_range))
        self.wave_period = float(rng.uniform(*self.wave_period_range))
        sim.bodies[PADDLE].motion = DelayedOscillation(
            Oscillation(amplitude=(0.0, self.wave_amplitude), period=self.wave_period,
                        ramp=self.wave_period), start=sim.time)

    def _float_state(self) -> list[float]:
        """x and y offsets from rest, velocity, sin, cos, angular velocity, all O(1)."""
        sim = self.sim
        p = sim.body_pos[FLOAT] - self.float_rest
        v = sim.body_vel[FLOAT]
        a = sim.body_angle[FLOAT]
        return [p[0] / (0.5 * self.tank_size[0]), p[1] / self.float_size[1],
                v[0] / VEL_SCALE, v[1] / VEL_SCALE, math.sin(a), math.cos(a),
                sim.body_omega[FLOAT] / OMEGA_SCALE]

    @property
    def tilt(self) -> float:
        """Angle of the float from upright, in (-pi, pi]."""
        return wrap_angle(float(self.sim.body_angle[FLOAT]))

    def _density_window(self):
        return (0.0, 0.0), self.tank_size

    def _reset_info(self):
        return {"wave_amplitude": self.wave_amplitude, "wave_period": self.wave_period}

