"""Passes over the fluid that every pressure solver shares.

Each pass is "for each fluid particle i (in parallel), for each neighbour in the
precomputed lists (:mod:`sph_gym.neighbors`)": ``ff`` lists fluid neighbours (i
included), ``fb`` boundary neighbours. Each iteration writes only particle ``i``'s own
outputs (gather, never scatter), so results do not depend on the thread count.

Notation (Koschier et al. 2019, "SPH Techniques for the Physics Based Simulation of
Fluids and Solids", sec. 3 and 4): fluid particles have rest volume ``V = m / rho0``,
boundary particles the Akinci volume ``Vb_k``; densities are carried as the ratio
``rho_hat = rho / rho0``. Pressure enters as ``kappa_i = p_i rho0 / rho_i^2`` (m^2/s^2),
so that the pressure acceleration reads

    a_i = - sum_j V (kappa_i + kappa_j) gradW_ij - mirror sum_k Vb_k kappa_i gradW_ik ,

with ``mirror = 1`` for Akinci 2012 eq. 9 (the default) and 2 for pressure mirroring (see
``Solver.boundary_pressure`` and the boundary-pressure note in ``sph_gym.simulation``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from .jit import kernel
from .neighbors import separation


@kernel()
def density_and_factor(ff_start, ff_w, ff_gw, fb_start, fb_idx, fb_w, fb_gw, V, Vb, mirror,
                       rho_hat, alpha, n_neighbors):
    """rho_hat_i = V sum_j W_ij + sum_k Vb_k W_ik (Akinci 2012, eq. 6), and the DFSPH
    factor alpha_i = 1 / (|sum_j V gradW_ij + sum_k Vb_k gradW_ik|^2 + sum_j |V gradW_ij|^2)
    (Bender & Koschier 2017, eq. 8, in volume form, boundary terms included), and each
    particle's count of fluid and boundary neighbours, ``n_neighbors`` (a diagnostic: no
    solve uses it since the divergence solve weighs particles by rho_hat,
    sph_gym.solvers.dfsph.DIVERGENCE_SURFACE)."""
    n = rho_hat.shape[0]
    for i in prange(n):
        d = 0.0
        gx = 0.0
        gy = 0.0
        sq = 0.0
        for s in range(ff_start[i], ff_start[i + 1]):
            d += V * ff_w[s]
            ax = V * ff_gw[s, 0]
            ay = V * ff_gw[s, 1]
            gx += ax
            gy += ay
            sq += ax * ax + ay * ay
        bx = 0.0
        by = 0.0
        for s in range(fb_start[i], fb_start[i + 1]):
            vk = Vb[fb_idx[s]]
            d += vk * fb_w[s]
            bx += vk * fb_gw[s, 0]
            by += vk * fb_gw[s, 1]
        rho_hat[i] = d
        # grad of the density (gx + bx) dotted with the pressure push (gx + MIRROR bx)
        den = (gx + bx) * (gx + mirror * bx) + (gy + by) * (gy + mirror * by) + sq
        alpha[i] = 1.0 / den if den > 1.0e-6 / V else 0.0
        n_neighbors[i] = (ff_start[i + 1] - ff_start[i]) + (fb_start[i + 1] - fb_start[i])


@kernel()
def density_rate(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, v, vb, L, corrected,
                 out):
    """D rho_hat_i / Dt = sum_j V (v_i - v_j) . gradW_ij + sum_k Vb_k (v_i - v_k) . gradW_ik
    (Bender & Koschier 2017, eq. 9, with the boundary's own velocity). ``corrected``: the
    fluid sum with the corrected gradient L_i gradW_ij (:func:`gradient_correction`; L_i is
    the identity wherever there are boundary neighbours), the divergence whose negative
    adjoint is the corrected pressure push of :func:`apply_pressure`."""
    n = out.shape[0]
    for i in prange(n):
        vx = v[i, 0]
        vy = v[i, 1]
        s_ = 0.0
        if corrected:
            txx = 0.0
            txy = 0.0
            tyx = 0.0
            tyy = 0.0
            for s in range(ff_start[i], ff_start[i + 1]):
                j = ff_idx[s]
                dvx = V * (vx - v[j, 0])
                dvy = V * (vy - v[j, 1])
                txx += dvx * ff_gw[s, 0]
                txy += dvx * ff_gw[s, 1]
                tyx += dvy * ff_gw[s, 0]
                tyy += dvy * ff_gw[s, 1]
            s_ = L[i, 0] * txx + L[i, 1] * (txy + tyx) + L[i, 2] * tyy
        else:
            for s in range(ff_start[i], ff_start[i + 1]):
                j = ff_idx[s]
                s_ += V * ((vx - v[j, 0]) * ff_gw[s, 0] + (vy - v[j, 1]) * ff_gw[s, 1])
        for s in range(fb_start[i], fb_start[i + 1]):
            k = fb_idx[s]
            s_ += Vb[k] * ((vx - vb[k, 0]) * fb_gw[s, 0] + (vy - vb[k, 1]) * fb_gw[s, 1])
        out[i] = s_


@kernel()
def apply_pressure(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror, kappa, dt, v,
                   L, corrected):
    """v_i -= dt a_i with the pressure acceleration of the module docstring; ``corrected``:
    with the corrected gradients of :func:`gradient_correction` in the fluid sum,
    a_i = - sum_j V (kappa_i L_i + kappa_j L_j) gradW_ij - ... (still antisymmetric in the
    pair, so momentum is conserved). ``L[:, 3:6]`` is scratch: kappa_i L_i, made first, so
    that the pair loop reads three numbers per neighbour instead of four (23 % faster)."""
    n = v.shape[0]
    if corrected:
        for i in prange(n):
            k = kappa[i]
            L[i, 3] = k * L[i, 0]
            L[i, 4] = k * L[i, 1]
            L[i, 5] = k * L[i, 2]
    for i in prange(n):
        ki = kappa[i]
        ax = 0.0
        ay = 0.0
        if corrected:
            qxx = L[i, 3]
            qxy = L[i, 4]
            qyy = L[i, 5]
            for s in range(ff_start[i], ff_start[i + 1]):
                j = ff_idx[s]
                gx = ff_gw[s, 0]
                gy = ff_gw[s, 1]
                cxy = qxy + L[j, 4]
                ax += (qxx + L[j, 3]) * gx + cxy * gy
                ay += cxy * gx + (qyy + L[j, 5]) * gy
            ax *= V
            ay *= V
        else:
            for s in range(ff_start[i], ff_start[i + 1]):
                c = V * (ki + kappa[ff_idx[s]])
                ax += c * ff_gw[s, 0]
                ay += c * ff_gw[s, 1]
        for s in range(fb_start[i], fb_start[i + 1]):
            c = mirror * Vb[fb_idx[s]] * ki
            ax += c * fb_gw[s, 0]
            ay += c * fb_gw[s, 1]
        v[i, 0] -= dt * ax
        v[i, 1] -= dt * ay


# gradient_correction: particles with rho_hat at or below the first value (the free
# surface, where the moment matrix lacks the neighbours above) keep the plain gradient,
# those at or above the second get the full correction, linearly in between; and the same
# in the moment matrix's largest eigenvalue deviation from 1: fully corrected up to the
# first value, plain from the second (a neighbourhood squeezed or torn apart, where the
# inverse would amplify the push; in a settled tank's interior the deviation is 0.036 at
# the median, 0.135 at the 99th percentile)
CORRECTION_DENSITY = (0.9, 0.98)
CORRECTION_DEVIATION = (0.2, 0.4)


@kernel()
def gradient_correction(ff_start, ff_idx, ff_gw, fb_start, x, V, rho_hat, L, period):
    """The kernel gradient correction of each fluid particle (Bonet & Lok 1999), stored as
    (L_xx, L_xy, L_yy) in ``L[:, :3]`` (``L[:, 3:]`` is :func:`apply_pressure`'s scratch).
    L_i is the inverse of the moment matrix M_i = - sum_j V x_ij (x) gradW_ij, so that
    sum_j V x_ji (x) L_i gradW_ij = I exactly, whatever the particles' arrangement. With
    the plain gradient that sum deviates from I wherever the arrangement is not isotropic,
    and under pressure the symmetric pressure push then resists shear like an elastic
    solid (docs/validation.md, "Standing waves: the cause"). L_i is the identity for
    particles with boundary neighbours (the wall models are calibrated with the plain
    gradient) and is blended to it at the free surface (CORRECTION_DENSITY) and where the
    neighbourhood is far from isotropic (CORRECTION_DEVIATION). ``period`` (None: none):
    periodic in x."""
    lo, hi = CORRECTION_DENSITY
    dev_full, dev_none = CORRECTION_DEVIATION
    for i in prange(L.shape[0]):
        L[i, 0] = 1.0
        L[i, 1] = 0.0
        L[i, 2] = 1.0
        if fb_start[i + 1] > fb_start[i]:
            continue
        f = (rho_hat[i] - lo) / (hi - lo)
        if f <= 0.0:
            continue
        if f > 1.0:
            f = 1.0
        mxx = 0.0
        mxy = 0.0
        myy = 0.0
        for s in range(ff_start[i], ff_start[i + 1]):
            j = ff_idx[s]
            rx = V * separation(x[i, 0], x[j, 0], period)
            ry = V * (x[i, 1] - x[j, 1])
            mxx -= rx * ff_gw[s, 0]
            mxy -= rx * ff_gw[s, 1]
            myy -= ry * ff_gw[s, 1]
        half = 0.5 * (mxx + myy)
        rad = math.sqrt(0.25 * (mxx - myy) * (mxx - myy) + mxy * mxy)
        dev = max(abs(half + rad - 1.0), abs(half - rad - 1.0))
        if dev >= dev_none:
            continue
        if dev > dev_full:
            f *= (dev_none - dev) / (dev_none - dev_full)
        det = mxx * myy - mxy * mxy
        L[i, 0] = 1.0 + f * (myy / det - 1.0)
        L[i, 1] = -f * mxy / det
        L[i, 2] = 1.0 + f * (mxx / det - 1.0)


@kernel()
def non_pressure_acceleration(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, x, v, xb, vb,
                              V, Vb, rho_hat, gx, gy, nu, friction_nu, h, acc, wall_nu, morris,
                              period):
    """Gravity, fluid viscosity, Akinci boundary friction and the wall viscosity.

    Viscosity: the SPH Laplacian of Monaghan (2005, eq. 6.11; Koschier et al. 2019,
    eq. 38) with kinematic viscosity ``nu``, 2D (d + 2 = 4):
        a_i += 2 (d + 2) nu sum_j V (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2) gradW_ij .
    Boundary friction (Akinci 2012, eqs. 11-12): a_i -= sum_k Psi_k / rho0 ... written with
    volumes, a_i -= sum_k Vb_k Pi_ik gradW_ik, Pi_ik = -nu_i min(v_ik . x_ik, 0) /
    (|x_ik|^2 + 0.01 h^2), nu_i = sigma h c_s / (2 rho_hat_i) with ``friction_nu = sigma h c_s / 2``
    (the rho0 of Psi_k = rho0 Vb_k cancels the rho0 of rho_i = rho0 rho_hat_i).
    With ``morris`` (``Fluid.viscosity_model = "morris"``) the viscosity is instead Morris,
    Fox & Zhu's (1997, eq. 8) Laplacian of each velocity component,
        a_i += 2 nu sum_j V (x_ij . gradW_ij) / (|x_ij|^2 + 0.01 h^2) v_ij ,
    whose shear viscosity on a particle lattice is the same in every direction, where
    Monaghan's, along the line of centres, depends on the shear's direction
    (docs/validation.md, "The viscosity on a particle lattice").
    Wall viscosity (``wall_nu``, ``Fluid.boundary_viscosity`` times
    :func:`sph_gym.boundary.wall_viscosity_ratio`): the viscous term extended to the
    solids' particles, with their velocities and volumes (:func:`wall_viscous_force`),
        a_i += 8 wall_nu sum_k Vb_k (v_ik . x_ik) / (|x_ik|^2 + 0.01 h^2) gradW_ik
    or Morris' form of it. ``period`` (None: none): periodic in x (separations are nearest images).
    """
    n = x.shape[0]
    eps = 0.01 * h * h
    c_visc = 8.0 * nu * V
    c_morris = 2.0 * nu * V
    for i in prange(n):
        ax = gx
        ay = gy
        if nu > 0.0 and morris:
            for s in range(ff_start[i], ff_start[i + 1]):
                j = ff_idx[s]
                dx = separation(x[i, 0], x[j, 0], period)
                dy = x[i, 1] - x[j, 1]
                c = c_morris * (dx * ff_gw[s, 0] + dy * ff_gw[s, 1]) / (dx * dx + dy * dy + eps)
                ax += c * (v[i, 0] - v[j, 0])
                ay += c * (v[i, 1] - v[j, 1])
        elif nu > 0.0:
            for s in range(ff_start[i], ff_start[i + 1]):
                j = ff_idx[s]
                dx = separation(x[i, 0], x[j, 0], period)
                dy = x[i, 1] - x[j, 1]
                vr = (v[i, 0] - v[j, 0]) * dx + (v[i, 1] - v[j, 1]) * dy
                c = c_visc * vr / (dx * dx + dy * dy + eps)
                ax += c * ff_gw[s, 0]
                ay += c * ff_gw[s, 1]
        if friction_nu > 0.0:
            nui = friction_nu / rho_hat[i]
            for s in range(fb_start[i], fb_start[i + 1]):
                k = fb_idx[s]
                dx = separation(x[i, 0], xb[k, 0], period)
                dy = x[i, 1] - xb[k, 1]
                vr = (v[i, 0] - vb[k, 0]) * dx + (v[i, 1] - vb[k, 1]) * dy
                if vr < 0.0:
                    pi = -nui * vr / (dx * dx + dy * dy + eps)
                    ax -= Vb[k] * pi * fb_gw[s, 0]
                    ay -= Vb[k] * pi * fb_gw[s, 1]
        if wall_nu > 0.0:
            for s in range(fb_start[i], fb_start[i + 1]):
                fx, fy = wall_viscous_force(x, v, xb, vb, Vb, fb_gw, wall_nu, eps, i, s,
                                            fb_idx[s], morris, period)
                ax += fx
                ay += fy
        acc[i, 0] = ax
        acc[i, 1] = ay


@njit(cache=True, inline="always")
def wall_viscous_force(x, v, xb, vb, Vb, fb_gw, wall_nu, eps, i, s, k, morris, period):
    """Fluid particle i's wall viscosity from solid particle k (slot s of the fb lists),
    per unit mass: ``8 wall_nu Vb_k (v_ik . x_ik) / (|x_ik|^2 + eps) gradW_ik``, or with
    ``morris`` ``2 wall_nu Vb_k (x_ik . gradW_ik) / (|x_ik|^2 + eps) v_ik``. Its reaction
    on k is the negative of it times the fluid particle's mass. ``period`` (None: none):
    periodic in x."""
    dx = separation(x[i, 0], xb[k, 0], period)
    dy = x[i, 1] - xb[k, 1]
    vx = v[i, 0] - vb[k, 0]
    vy = v[i, 1] - vb[k, 1]
    if morris:
        c = (2.0 * wall_nu * Vb[k] * (dx * fb_gw[s, 0] + dy * fb_gw[s, 1])
             / (dx * dx + dy * dy + eps))
        return c * vx, c * vy
    c = 8.0 * wall_nu * Vb[k] * (vx * dx + vy * dy) / (dx * dx + dy * dy + eps)
    return c * fb_gw[s, 0], c * fb_gw[s, 1]


@kernel()
def kick(v, acc, dt):
    """v += dt a (the velocity half of symplectic Euler, non-pressure forces)."""
    for i in prange(v.shape[0]):
        v[i, 0] += dt * acc[i, 0]
        v[i, 1] += dt * acc[i, 1]


@kernel()
def drift(x, v, dt):
    """x += dt v (the position half of symplectic Euler)."""
    for i in prange(x.shape[0]):
        x[i, 0] += dt * v[i, 0]
        x[i, 1] += dt * v[i, 1]


@njit(cache=True)
def wrap_periodic(x, lox, period):
    """Bring positions that left a periodic x range ``[lox, lox + period)`` back into it
    (after a drift: a particle moves less than a period per step)."""
    hix = lox + period
    for i in range(x.shape[0]):
        if x[i, 0] < lox:
            x[i, 0] += period
        elif x[i, 0] >= hix:
            x[i, 0] -= period


def wrap_if_periodic(x, lox, period):
    """:func:`wrap_periodic` where there is a period (compiled code; ``period`` as
    sph_gym.neighbors.period_arg gives it), nothing where it is None."""
    if period is not None:
        wrap_periodic(x, lox, period)


@overload(wrap_if_periodic)
def _wrap_if_periodic(x, lox, period):
    if isinstance(period, (types.NoneType, types.Omitted)):
        return lambda x, lox, period: None
    return lambda x, lox, period: wrap_periodic(x, lox, period)


@njit(cache=True)
def first_bad_particle(x, v, lox, loy, hix, hiy, vmax2):
    """Index and cause (1 NaN, 2 outside the domain, 3 runaway speed) of the first bad
    fluid particle, or (-1, 0); and the largest squared speed seen."""
    top = 0.0
    for i in range(x.shape[0]):
        a, b, c, d = x[i, 0], x[i, 1], v[i, 0], v[i, 1]
        if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(c) and np.isfinite(d)):
            return i, 1, top
        if a < lox or a > hix or b < loy or b > hiy:
            return i, 2, top
        s2 = c * c + d * d
        if s2 > vmax2:
            return i, 3, s2
        top = max(top, s2)
    return -1, 0, top
