"""Fluid -> boundary reactions (Akinci et al. 2012, sec. 4): the force of every fluid
particle on every boundary particle of a moving body, equal and opposite to the force of
that boundary particle on the fluid (Newton's third law, to rounding), then reduced to the
body's force and torque in :mod:`sph_gym.rigid`.

The loops scatter into per-boundary-particle slots, so they run serially, over fluid
particles in index order: the sums are deterministic. Their cost is proportional to the
number of fluid-body pairs, a thin layer around each body.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pressure_reaction(fb_start, fb_idx, fb_gw, Vb, mass, mirror, kappa_impulse, first, out):
    """Impulse of the pressure solves on boundary particles ``k >= first``:
    J_k += m_i mirror Vb_k K_i gradW_ik, where the fluid received
    -m_i mirror Vb_k K_i gradW_ik (see sph_gym.fluid.apply_pressure)."""
    for i in range(fb_start.shape[0] - 1):
        ki = kappa_impulse[i]
        if ki == 0.0:
            continue
        for s in range(fb_start[i], fb_start[i + 1]):
            k = fb_idx[s]
            if k >= first:
                c = mass * mirror * Vb[k] * ki
                out[k, 0] += c * fb_gw[s, 0]
                out[k, 1] += c * fb_gw[s, 1]


@njit(cache=True)
def friction_reaction(fb_start, fb_idx, fb_gw, x, v, xb, vb, rho_hat, Vb, mass, friction_nu,
                      h, first, out):
    """Force of Akinci boundary friction (eqs. 11-12) on boundary particles ``k >= first``:
    F_k += m_i Vb_k Pi_ik gradW_ik, the reaction of the fluid's
    a_i -= Vb_k Pi_ik gradW_ik in sph_gym.fluid.non_pressure_acceleration."""
    if friction_nu <= 0.0:
        return
    eps = 0.01 * h * h
    for i in range(fb_start.shape[0] - 1):
        nui = friction_nu / rho_hat[i]
        for s in range(fb_start[i], fb_start[i + 1]):
            k = fb_idx[s]
            if k < first:
                continue
            dx = x[i, 0] - xb[k, 0]
            dy = x[i, 1] - xb[k, 1]
            vr = (v[i, 0] - vb[k, 0]) * dx + (v[i, 1] - vb[k, 1]) * dy
            if vr < 0.0:
                pi = -nui * vr / (dx * dx + dy * dy + eps)
                c = mass * Vb[k] * pi
                out[k, 0] += c * fb_gw[s, 0]
                out[k, 1] += c * fb_gw[s, 1]


@njit(cache=True)
def coupled_pairs(fb_start, fb_idx, is_dynamic):
    """The fluid-boundary pairs whose boundary particle belongs to a dynamic body, as
    (fluid index, slot in the fb lists), in fluid order."""
    n = fb_start.shape[0] - 1
    count = 0
    for s in range(fb_idx.shape[0]):
        if is_dynamic[fb_idx[s]]:
            count += 1
    pair_i = np.empty(count, dtype=np.int64)
    pair_s = np.empty(count, dtype=np.int64)
    p = 0
    for i in range(n):
        for s in range(fb_start[i], fb_start[i + 1]):
            if is_dynamic[fb_idx[s]]:
                pair_i[p] = i
                pair_s[p] = s
                p += 1
    return pair_i, pair_s


@njit(cache=True)
def push_bodies(pair_i, pair_s, fb_idx, fb_gw, Vb, mass_mirror, kappa, scale, body_of, xb,
                pos, vel, omega, inv_mass, inv_inertia, J, L, dynamic_particles, vb):
    """Strong coupling inside a pressure solve: the reaction of a pressure increment
    (the fluid received -m_i mirror Vb_k scale kappa_i gradW_ik from boundary particle k)
    changes the velocity of the dynamic bodies at once, and their boundary particles'
    velocities with it, so the next iteration's density prediction sees the body move.
    Sums in pair order (deterministic); J, L accumulate the step's fluid impulse."""
    nb = vel.shape[0]
    dJ = np.zeros((nb, 2))
    dL = np.zeros(nb)
    any_push = False
    for p in range(pair_i.shape[0]):
        ki = kappa[pair_i[p]]
        if ki == 0.0:
            continue
        any_push = True
        s = pair_s[p]
        k = fb_idx[s]
        b = body_of[k]
        c = mass_mirror * Vb[k] * ki * scale
        jx = c * fb_gw[s, 0]
        jy = c * fb_gw[s, 1]
        dJ[b, 0] += jx
        dJ[b, 1] += jy
        dL[b] += (xb[k, 0] - pos[b, 0]) * jy - (xb[k, 1] - pos[b, 1]) * jx
    if not any_push:
        return
    for b in range(nb):
        vel[b, 0] += dJ[b, 0] * inv_mass[b]
        vel[b, 1] += dJ[b, 1] * inv_mass[b]
        omega[b] += dL[b] * inv_inertia[b]
        J[b, 0] += dJ[b, 0]
        J[b, 1] += dJ[b, 1]
        L[b] += dL[b]
    for q in range(dynamic_particles.shape[0]):
        k = dynamic_particles[q]
        b = body_of[k]
        rx = xb[k, 0] - pos[b, 0]
        ry = xb[k, 1] - pos[b, 1]
        vb[k, 0] = vel[b, 0] - omega[b] * ry
        vb[k, 1] = vel[b, 1] + omega[b] * rx
