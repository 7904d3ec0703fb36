"""Divergence-free SPH (DFSPH): Bender & Koschier, "Divergence-Free SPH for Incompressible
and Viscous Fluids", IEEE TVCG 23(3), 2017 (algorithms 2 and 3), with Akinci boundary
terms in the density, the factor alpha, the density rate and the pressure acceleration.

Both solves are Jacobi iterations on per-particle stiffness values:

* constant density (alg. 3): the predicted error e_i = max(rho_hat_i + dt D rho_hat_i/Dt - 1, 0)
  gives kappa_i = w e_i alpha_i / dt^2 (m^2/s^2, the pressure as p_i rho0 / rho_i^2; w the
  Jacobi weight ``Solver.jacobi_weight``, 1 as in the paper by default), and the
  velocity changes by -dt a^p(kappa); until the mean compression mean(e_i) is at most
  ``max_density_error``;
* divergence-free (alg. 2): e_i = max(dt D rho_hat_i/Dt, 0) (the density change over a
  step) gives kappa_i = w e_i alpha_i / dt (m^2/s, a pressure impulse), the velocity changes
  by -a^p(kappa); until mean(e_i) is at most ``max_divergence_error``. Particles with few
  neighbours (at the free surface) are left out of this solve, as in SPlisHSPlasH.

Every increment is a push (e_i >= 0), which keeps the Jacobi iteration monotone and
stable. Warm start (as in SPlisHSPlasH, TimeStepDFSPH.cpp): the sum K of a solve's
increments is kept for the next step, which applies it first to the particles it finds
compressed (all of K for the density solve, half of it for the divergence solve). Iteration
loops run in compiled code: one call per solve.

A fluid that fills its container (``Simulation.confined``: a closed tank filled to the lid,
a full periodic channel) cannot be held at rest density: the lattice it starts on sums to
1.0009 of it, and no motion lowers the mean of a fluid that cannot expand. For it the
solves hold, in place of 1 and 0, the mean predicted density (where it lies above 1) and
the mean density rate (``_targets``): the density stays uniform, and the pressure is what
keeps it so, up to the level no incompressible fluid in a closed container has of its own
(here, zero where the fluid is least compressed). Pushes between fluid particles do not
change the mean of the linearised prediction; with a free surface that mean lies below 1,
and the same targets would be 1 and 0. Nothing in the solves then holds the mean itself;
beyond CONFINED_CREEP above rest density a uniform pressure does (``_mean_pressure``).

Dynamic rigid bodies are coupled strongly: each increment's reaction on a body (Akinci
2012, eq. 10, with the mirrored pressure) changes the body's velocity inside the iteration,
so the fluid's next density prediction sees the body give way, as in the interlinked
solvers of Gissler et al., "Interlinked SPH Pressure Solvers for Strong Fluid-Rigid
Coupling", ACM TOG 38(1), 2019. Treating the body as a fixed wall during the solve and
applying the reaction afterwards (weak coupling) launches light bodies out of the water:
the fluid pushes as if the body had infinite mass (measured: a box of density ratio 0.3
floated at a submerged fraction of 0.10 and bobbed by 0.12). Next to a body much lighter
than the fluid the factor alpha is scaled down (sph_gym.coupling.body_factor): all the
particles next to it push it at once, and without that the iteration diverged.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..coupling import push_bodies
from ..fluid import apply_pressure, density_rate
from ..jit import kernel

# The divergence-free solve leaves out particles at a thin free surface (a sheet, a splash),
# whose velocity divergence it would otherwise hold at zero and so stick them together. How
# much of a particle's error it counts goes from 0 to 1 as its kernel-sum density rho_hat
# (fluid and boundary) goes from DIVERGENCE_SURFACE[0] to DIVERGENCE_SURFACE[1]. On the
# lattice the fluid starts on (h = 2 dx), a one-particle sheet has rho_hat 0.682, the top
# row of a block 0.841, the inside 1.0009; a settled surface's top layer 0.84 to 0.92. This
# replaced a cut at 7 neighbours (SPlisHSPlasH's kind), which was not a continuous function
# of the positions: on a lattice, pairs lie exactly at the support radius, and rounding
# decided whether the top row of a block was in the solve (a scene shifted by 3 m moved
# differently by 1e-2 m/s after one step).
DIVERGENCE_SURFACE = (0.7, 0.8)
# a confined fluid's mean density may lie this far above rest density before a uniform
# pressure holds it (_mean_pressure)
CONFINED_CREEP = 0.01
WARM_START = (1.0, 0.5)  # fraction of last step's K applied first, per mode
# a solve whose mean error grows this many times above the one it started from (or that ends
# above it) has its iterations taken back and starts again at half the Jacobi weight, at
# most MAX_RESTARTS times
DIVERGED_GROWTH = 4.0
MAX_RESTARTS = 3


@njit(cache=True)
def _targets(rate, mean_rho_hat, dt, confined):
    """What the solves hold: (the density, the density rate). 1 and 0, but for a fluid
    that fills its container (``confined``) whose mean predicted density lies above 1:
    that mean and the mean density rate, which no pressure can change. (Below 1 the
    fluid still has gaps to fill, as around a body cut out of its lattice.)
    ``mean_rho_hat``: the mean of rho_hat, which a solve does not change."""
    if not confined:
        return 1.0, 0.0
    mean_rate = _serial_mean(rate)
    mean_rho = mean_rho_hat + dt * mean_rate
    if mean_rho <= 1.0:
        return 1.0, 0.0
    return mean_rho, mean_rate


@njit(cache=True)
def _mean_pressure(mean_rho_hat, c2):
    """The stiffness (m^2/s^2) of a uniform pressure that holds a confined fluid's mean
    density ``mean_rho_hat``: ``c2 (mean_rho_hat - 1 - CONFINED_CREEP)``, and 0 below.
    The solves hold the density uniform but cannot change its mean (:func:`_targets`);
    the particles' own jitter raises that mean step by step, and with nothing against it
    they drew together in pairs (a tank 10 spacings square, the "akinci" wall: 1.25 of
    rest density after 2.4 s, uniformly). A uniform pressure pushes each particle down its
    density gradient, which parts them, as the hydrostatic pressure does in a fluid with a
    free surface.
    ``c2`` is the square of the scene's speed of sound: beyond CONFINED_CREEP the mean is
    held as WCSPH holds the density. Below it the pressure is left off: applied from rest
    density on, it held the mean to 0.3 % and brought a full tank closer to rest, but it
    weakened the lid-driven cavity's vortex (docs/validation.md, "A fluid that fills its
    container")."""
    return c2 * max(mean_rho_hat - 1.0 - CONFINED_CREEP, 0.0)


@kernel()
def _residual(rate, rho_hat, alpha, dt, mode, weight, kappa, res, ref, ref_rate):
    """Predicted compression per particle (``res``) and the stiffness increment
    (``kappa``), ``weight`` times the one that would remove particle i's error alone.
    mode 0: constant density ``ref``; mode 1: divergence-free (density rate ``ref_rate``);
    see :func:`_targets`."""
    for i in prange(rate.shape[0]):
        if mode == 0:
            e = rho_hat[i] + dt * rate[i] - ref
        else:
            s = (rho_hat[i] - DIVERGENCE_SURFACE[0]) / (DIVERGENCE_SURFACE[1]
                                                       - DIVERGENCE_SURFACE[0])
            e = dt * (rate[i] - ref_rate) * min(max(s, 0.0), 1.0)
        if e < 0.0:
            e = 0.0
        kappa[i] = weight * e * alpha[i] / (dt * dt if mode == 0 else dt)
        res[i] = e


@kernel()
def _filter_residual(ff_start, ff_idx, ff_w, res, alpha, dt, weight, out, kappa):
    """Constant-density increments from the predicted errors averaged over each particle's
    fluid neighbours, ``out_i = sum_j W_ij res_j / sum_j W_ij``: a density error that
    alternates from row to row of a lattice cannot be removed by any pressure (a pressure
    alternating so exerts no force on it), and from the unfiltered error the solve answers
    it with such a pressure, which it never takes back.

    A particle that is not compressed (``res_i = 0``) gets no increment, as without the
    filter. Given its compressed neighbours' mean, it pushed them back into the place they
    were compressed in: where a compressed particle sat among expanded ones (the
    lid-driven cavity's downstream top corner, into which the lid drives the fluid), the
    solve stopped converging, and one particle's density climbed to 1.23 of rest until
    the run ran away (docs/validation.md, "The residual filter's spread")."""
    for i in prange(res.shape[0]):
        if res[i] == 0.0:
            out[i] = 0.0
            kappa[i] = 0.0
            continue
        num = 0.0
        den = 0.0
        for s in range(ff_start[i], ff_start[i + 1]):
            w = ff_w[s]
            num += w * res[ff_idx[s]]
            den += w
        out[i] = num / den if den > 0.0 else 0.0
        kappa[i] = weight * out[i] * alpha[i] / (dt * dt)


@njit(cache=True)
def _serial_mean(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i]
    return s / max(a.shape[0], 1)


@kernel(parallel=False)
def solve(mode, warm, weight, ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror,
          v, vb, rho_hat, alpha, dt, eta, min_it, max_it, K, kappa_impulse, rate, kappa, res,
          pair_i, pair_s, mass, body_of, xb, pos, vel, omega, inv_mass, inv_inertia, J, L,
          dynamic_particles, ff_w, filtered, K_old, two_step, Lc, corrected, confined,
          mean_c2):
    """One DFSPH solve (mode 0 constant density, 1 divergence-free), warm-started from
    ``K`` (last step's increments), which it replaces by this step's. Adds the applied
    pressure impulse into ``kappa_impulse``. Dynamic bodies are coupled strongly: the
    reaction of every increment (on the fluid-body pairs ``pair_i, pair_s``, see
    sph_gym.coupling.push_bodies) changes their velocities ``vel, omega`` and their
    particles' ``vb`` before the next density prediction. In the constant-density solve,
    ``filtered`` takes each increment from the neighbours' mean error
    (``_filter_residual``, weights ``ff_w``), and ``two_step`` warm-starts from the mean
    of the last two steps' increments (``K_old`` holds the older ones). ``corrected``: the
    density rate and the push with the gradient correction ``Lc``
    (sph_gym.fluid.gradient_correction). ``confined``: the fluid fills its container, and
    the solves hold its mean density and density rate (:func:`_targets`); the constant
    density solve's first push adds the uniform stiffness of :func:`_mean_pressure`
    (``mean_c2``, the speed of sound squared). An attempt whose mean error grows
    ``DIVERGED_GROWTH`` times above the one after the warm start, or ends its
    ``max_it`` iterations above it, is taken back (one push with the negated sum of its
    increments, which the bodies take too) and the solve starts again at half the Jacobi
    weight, at most ``MAX_RESTARTS`` times; after the last, the warm-started state stays.
    Returns (iterations, final mean error)."""
    scale = dt if mode == 0 else 1.0
    n = K.shape[0]
    mass_mirror = mass * mirror
    filt = filtered and mode == 0
    if two_step and mode == 0:
        for i in range(n):
            last = K[i]
            K[i] = 0.5 * (K[i] + K_old[i])
            K_old[i] = last
    # warm start where the fluid is predicted to be compressed
    density_rate(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, v, vb, Lc, corrected,
                 rate)
    mean_rho_hat = _serial_mean(rho_hat) if confined else 1.0
    ref, ref_rate = _targets(rate, mean_rho_hat, dt, confined)
    _residual(rate, rho_hat, alpha, dt, mode, weight, kappa, res, ref, ref_rate)
    frac = WARM_START[mode] if warm else 0.0
    level = _mean_pressure(mean_rho_hat, mean_c2) if confined and mode == 0 else 0.0
    for i in range(n):
        kappa[i] = (frac * K[i] if res[i] > 0.0 else 0.0) + level
        kappa_impulse[i] += scale * kappa[i]
        K[i] = 0.0
    apply_pressure(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror, kappa, scale,
                   v, Lc, corrected)
    push_bodies(pair_i, pair_s, fb_idx, fb_gw, Vb, mass_mirror, kappa, scale, body_of, xb, pos,
                vel, omega, inv_mass, inv_inertia, J, L, dynamic_particles, vb)
    it = 0
    first = 0  # the iteration at which this attempt began
    err0 = 0.0
    w = weight
    restarts = 0
    while True:
        density_rate(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, v, vb, Lc,
                     corrected, rate)
        ref, ref_rate = _targets(rate, mean_rho_hat, dt, confined)
        _residual(rate, rho_hat, alpha, dt, mode, w, kappa, res, ref, ref_rate)
        err = _serial_mean(res)
        if it == 0:
            err0 = err
        if err > eta and ((it - first >= max_it and err > err0)
                          or err > DIVERGED_GROWTH * err0):
            # the iterations made it worse: take them back, and start again at half the
            # Jacobi weight (DIVERGED_GROWTH)
            for i in range(n):
                kappa[i] = -K[i]
                kappa_impulse[i] -= scale * K[i]
                K[i] = 0.0
            apply_pressure(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror,
                           kappa, scale, v, Lc, corrected)
            push_bodies(pair_i, pair_s, fb_idx, fb_gw, Vb, mass_mirror, kappa, scale, body_of,
                        xb, pos, vel, omega, inv_mass, inv_inertia, J, L, dynamic_particles, vb)
            if restarts == MAX_RESTARTS or err0 <= eta:
                return it, err0
            restarts += 1
            w *= 0.5
            first = it
            continue  # predict again, at the new weight
        if (it >= min_it and err <= eta) or it - first >= max_it:
            return it, err
        if filt:  # rate is free until the next prediction
            _filter_residual(ff_start, ff_idx, ff_w, res, alpha, dt, w, rate, kappa)
        apply_pressure(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror, kappa,
                       scale, v, Lc, corrected)
        push_bodies(pair_i, pair_s, fb_idx, fb_gw, Vb, mass_mirror, kappa, scale, body_of, xb,
                    pos, vel, omega, inv_mass, inv_inertia, J, L, dynamic_particles, vb)
        for i in range(n):
            K[i] += kappa[i]
            kappa_impulse[i] += scale * kappa[i]
        it += 1


class DFSPH:
    """The default solver. ``settings`` is a :class:`sph_gym.scene.Solver`."""

    name = "dfsph"
    couples_bodies = True  # moves dynamic bodies inside its iterations

    def __init__(self, settings, n: int):
        self.settings = settings
        self.K = np.zeros(n)  # last step's increments of the density solve, m^2/s^2
        self.K_div = np.zeros(n)  # ... of the divergence-free solve, m^2/s
        self.K_old = np.zeros(n)  # the density solve's increments of the step before
        self._rate = np.zeros(n)
        self._kappa = np.zeros(n)
        self._res = np.zeros(n)

    def _solve(self, mode, ctx, dt, eta, K):
        s = self.settings
        ff, fb, c = ctx.ff, ctx.fb, ctx.coupling
        it, err = solve(mode, s.warm_start, float(s.jacobi_weight), ff.start, ff.idx, ff.gw,
                        fb.start, fb.idx, fb.gw, ctx.V, ctx.Vb, ctx.mirror,
                        ctx.v, ctx.vb, ctx.rho_hat, ctx.alpha, dt, eta,
                        s.min_iterations, s.max_iterations, K, ctx.kappa_impulse, self._rate,
                        self._kappa, self._res, c.pair_i, c.pair_s, c.mass, c.body_of, c.xb,
                        c.pos, c.vel, c.omega, c.inv_mass, c.inv_inertia, c.J, c.L,
                        c.dynamic_particles, ff.w, s.filters_residual, self.K_old,
                        s.warm_steps == 2, ctx.grad_correction, ctx.corrected,
                        ctx.confined, ctx.speed_of_sound**2)
        return int(it), float(err)

    def state(self) -> dict[str, np.ndarray]:
        """Arrays that carry over between steps (saved with the simulation)."""
        state = {"K": self.K, "K_div": self.K_div}
        if self.settings.warm_steps == 2:
            state["K_old"] = self.K_old
        return state

    def divergence(self, ctx, dt):
        """Make the velocity field divergence-free (Bender & Koschier 2017, alg. 2)."""
        return self._solve(1, ctx, dt, self.settings.max_divergence_error, self.K_div)

    def pressure(self, ctx, dt):
        """Correct velocities so that the density after the step is rest density (alg. 3)."""
        return self._solve(0, ctx, dt, self.settings.max_density_error, self.K)
