"""Weakly compressible SPH (WCSPH): Becker & Teschner, "Weakly compressible SPH for free
surface flows", SCA 2007, with Akinci boundary terms.

Tait equation (eq. 7): p_i = B ((rho_i / rho0)^gamma - 1), B = rho0 c_s^2 / gamma,
negative pressures clamped to zero (free surface). The pressure acceleration is the
symmetric one of :mod:`sph_gym.fluid` (eq. 6 of the paper; boundary term from Akinci
2012, eq. 9). The time step must also obey the acoustic limit dt <= cfl dx / c_s, which
:class:`sph_gym.Simulation` applies for this solver.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..fluid import apply_pressure
from ..jit import kernel


@kernel()
def _tait(rho_hat, B, gamma, rho0, kappa, res):
    for i in prange(rho_hat.shape[0]):
        r = rho_hat[i]
        p = B * (r**gamma - 1.0)
        if p < 0.0:
            p = 0.0
        kappa[i] = p / (rho0 * r * r)
        res[i] = r - 1.0 if r > 1.0 else 0.0


class WCSPH:
    """Reference solver: simple, needs small time steps."""

    name = "wcsph"
    couples_bodies = False  # the simulation applies the reaction after the step

    def __init__(self, settings, n: int):
        self.settings = settings
        self._kappa = np.zeros(n)
        self._res = np.zeros(n)

    def pressure(self, ctx, dt):
        """Pressure from the equation of state; one explicit velocity update."""
        gamma = float(self.settings.wcsph_exponent)
        B = ctx.rho0 * ctx.speed_of_sound**2 / gamma
        _tait(ctx.rho_hat, B, gamma, ctx.rho0, self._kappa, self._res)
        ff, fb = ctx.ff, ctx.fb
        apply_pressure(ff.start, ff.idx, ff.gw, fb.start, fb.idx, fb.gw, ctx.V, ctx.Vb,
                       ctx.mirror, self._kappa, dt, ctx.v, ctx.grad_correction, ctx.corrected)
        ctx.kappa_impulse += dt * self._kappa
        return 1, float(np.mean(self._res)) if len(self._res) else 0.0

    def divergence(self, ctx, dt):
        return 0, 0.0

    def state(self) -> dict[str, np.ndarray]:
        return {}
