"""Fluid -> boundary reactions (Akinci et al. 2012, sec. 4): the force of every fluid
particle on every boundary particle of a moving body, equal and opposite to the force of
that boundary particle on the fluid (Newton's third law, to rounding), then reduced to the
body's force and torque in :mod:`sph_gym.rigid`.

The loops scatter into per-boundary-particle slots, so they run serially, over fluid
particles in index order: the sums are deterministic. Their cost is proportional to the
number of fluid-body pairs, a thin layer around each body.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .fluid import wall_viscous_force
from .jit import kernel
from .neighbors import block_of, block_run, counting_sort, separation, sorted_points
from .rigid import CORNER_SIN, DYNAMIC, _direction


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
                      h, first, out, wall_nu, morris, period):
    """Force of Akinci boundary friction (eqs. 11-12) on boundary particles ``k >= first``:
    F_k += m_i Vb_k Pi_ik gradW_ik, the reaction of the fluid's
    a_i -= Vb_k Pi_ik gradW_ik in sph_gym.fluid.non_pressure_acceleration; then the
    reaction of its wall viscosity (``wall_nu``, Morris' form with ``morris``), F_k -= m_i
    a_ik with a_ik of sph_gym.fluid.wall_viscous_force. ``period``: periodic in x (None:
    not)."""
    eps = 0.01 * h * h
    if wall_nu > 0.0:
        _wall_viscosity_reaction(fb_start, fb_idx, fb_gw, x, v, xb, vb, Vb, mass, wall_nu, eps,
                                 first, out, morris, period)
    if friction_nu <= 0.0:
        return
    for i in range(fb_start.shape[0] - 1):
        nui = friction_nu / rho_hat[i]
        for s in range(fb_start[i], fb_start[i + 1]):
            k = fb_idx[s]
            if k < first:
                continue
            dx = separation(x[i, 0], xb[k, 0], period)
            dy = x[i, 1] - xb[k, 1]
            vr = (v[i, 0] - vb[k, 0]) * dx + (v[i, 1] - vb[k, 1]) * dy
            if vr < 0.0:
                pi = -nui * vr / (dx * dx + dy * dy + eps)
                c = mass * Vb[k] * pi
                out[k, 0] += c * fb_gw[s, 0]
                out[k, 1] += c * fb_gw[s, 1]


@njit(cache=True)
def _wall_viscosity_reaction(fb_start, fb_idx, fb_gw, x, v, xb, vb, Vb, mass, wall_nu, eps,
                             first, out, morris, period):
    for i in range(fb_start.shape[0] - 1):
        for s in range(fb_start[i], fb_start[i + 1]):
            k = fb_idx[s]
            if k < first:
                continue
            fx, fy = wall_viscous_force(x, v, xb, vb, Vb, fb_gw, wall_nu, eps, i, s, k, morris,
                                        period)
            out[k, 0] -= mass * fx
            out[k, 1] -= mass * fy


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


# the largest share of a Jacobi iteration's response that the dynamic bodies next to a fluid
# particle may take before its DFSPH factor is scaled down (body_factor)
BODY_SHARE_MAX = 2.0


@njit(cache=True)
def _largest_eigenvalue(a00, a01, a02, a11, a12, a22):
    """The largest eigenvalue of a symmetric 3 x 3 matrix (the trigonometric solution of
    its characteristic cubic)."""
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    if p1 == 0.0:
        return max(a00, a11, a22)
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1) / 6.0)
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
           + a02 * (a01 * a12 - b11 * a02))
    r = min(max(det / (2.0 * p * p * p), -1.0), 1.0)
    return q + 2.0 * p * math.cos(math.acos(r) / 3.0)


@njit(cache=True)
def _share(a, w, b, mass_mirror, inv_mass, inv_inertia):
    """A fluid particle's share of body b's response, a w^T C w (body_factor)."""
    return a * mass_mirror * (inv_mass[b] * (w[b, 0] * w[b, 0] + w[b, 1] * w[b, 1])
                              + inv_inertia[b] * w[b, 2] * w[b, 2])


@njit(cache=True)
def body_factor(pair_i, pair_s, fb_idx, fb_gw, Vb, mass_mirror, body_of, xb, pos, inv_mass,
                inv_inertia, alpha):
    """The DFSPH factor of the fluid next to dynamic bodies, with the bodies' give in it.

    Inside the solves an increment kappa_i moves body b (:func:`push_bodies`), and that
    lowers the predicted compression of every fluid particle j next to b by
    dt^2 kappa_i A_ij (mode 0; dt kappa_i A_ij in mode 1), with
    A_ij = m mirror (B_i . B_j / M_b + T_i T_j / I_b), B_i = sum_k Vb_k gradW_ik and
    T_i = sum_k r_k x Vb_k gradW_ik over b's particles k. The fluid's own factor
    alpha_i = 1 / den_i leaves that out: all the particles next to a body push it at
    once, each as if alone, so the Jacobi iteration overshoots on the body's motion by
    the largest eigenvalue lambda_b of diag(alpha) A restricted to b (that of the 3 x 3
    matrix C^1/2 sum_i alpha_i w_i w_i^T C^1/2, w_i = (B_i, T_i), C = m mirror (1/M_b,
    1/M_b, 1/I_b)): lambda_b is the body's share of one iteration's response, against
    the fluid's own share of 1. For a box it is about 0.63 / (density ratio) submerged,
    0.32 / ratio afloat. A Jacobi iteration of the linear problem would diverge above
    1; the solves' increments only push, and they held up to 6.3 (a submerged box of
    ratio 0.1 rose and floated) but diverged at 12.7 (ratio 0.05: 1e142 m/s in the first
    solve). So where the lambdas of the bodies a particle touches sum to more than
    ``BODY_SHARE_MAX``, its factor is multiplied by BODY_SHARE_MAX / (that sum): bodies
    down to a density ratio of about 0.3 keep the factor as it was, bit for bit, and
    lighter ones converge. Before that, each particle's own share of a body's response,
    mu_i = alpha_i w_i^T C w_i (the shares of b's neighbours sum to the trace T_b, which
    bounds lambda_b), is capped at the larger of 2 and T_b - mu_i, all the other shares
    together. Only a pinched particle has a share that large: between a body and a wall
    its factor is hundreds of times a lattice particle's (its density hardly changes under
    its own pressure), and it would otherwise make lambda_b, and so the scaling of every
    neighbour of the body, its own.
    (Dividing every factor by 1 + lambda, the linear problem's choice, left a heavy box
    on a film of fluid above the floor at every release angle; so did a Gershgorin
    row-sum bound, which counts the fluid on every side as pushing the same way.) The
    factor is a preconditioner: the solves' fixed point, the state in which no particle
    is compressed, is the same. Pairs are in fluid order, so every sum runs in a fixed
    order."""
    nb = pos.shape[0]
    npairs = pair_i.shape[0]
    if npairs == 0:
        return
    G = np.zeros((nb, 6))  # per body: sum_i alpha_i w_i w_i^T (xx, xy, xT, yy, yT, TT)
    w = np.zeros((nb, 3))  # w of the current fluid particle, per body
    seen = np.zeros(nb, dtype=np.bool_)
    trace = np.zeros(nb)  # per body: sum_i mu_i, mu_i = alpha_i w_i^T C w_i
    lam = np.zeros(nb)
    # pass 0: the traces; pass 1: a dominant particle's share capped, then the sums G;
    # pass 2: each particle's factor
    for rep in range(3):
        p = 0
        while p < npairs:
            i = pair_i[p]
            start = p
            while p < npairs and pair_i[p] == i:
                s = pair_s[p]
                k = fb_idx[s]
                b = body_of[k]
                if not seen[b]:
                    seen[b] = True
                    w[b, 0] = w[b, 1] = w[b, 2] = 0.0
                gx = Vb[k] * fb_gw[s, 0]
                gy = Vb[k] * fb_gw[s, 1]
                w[b, 0] += gx
                w[b, 1] += gy
                w[b, 2] += (xb[k, 0] - pos[b, 0]) * gy - (xb[k, 1] - pos[b, 1]) * gx
                p += 1
            if rep == 1:
                scale = 1.0
                for q in range(start, p):
                    b = body_of[fb_idx[pair_s[q]]]
                    mu = _share(alpha[i], w, b, mass_mirror, inv_mass, inv_inertia)
                    cap = max(BODY_SHARE_MAX, trace[b] - mu)
                    if mu > cap:
                        scale = min(scale, cap / mu)
                if scale < 1.0:
                    alpha[i] = alpha[i] * scale
            total = 0.0
            for q in range(start, p):
                b = body_of[fb_idx[pair_s[q]]]
                if not seen[b]:
                    continue
                seen[b] = False
                a = alpha[i]
                if rep == 0:
                    trace[b] += _share(a, w, b, mass_mirror, inv_mass, inv_inertia)
                elif rep == 1:
                    G[b, 0] += a * w[b, 0] * w[b, 0]
                    G[b, 1] += a * w[b, 0] * w[b, 1]
                    G[b, 2] += a * w[b, 0] * w[b, 2]
                    G[b, 3] += a * w[b, 1] * w[b, 1]
                    G[b, 4] += a * w[b, 1] * w[b, 2]
                    G[b, 5] += a * w[b, 2] * w[b, 2]
                else:
                    total += lam[b]
            if rep == 2 and total > BODY_SHARE_MAX:
                alpha[i] = alpha[i] * (BODY_SHARE_MAX / total)
        if rep == 1:
            for b in range(nb):
                cm = mass_mirror * inv_mass[b]
                ci = mass_mirror * inv_inertia[b]
                cmi = math.sqrt(cm * ci)
                lam[b] = _largest_eigenvalue(cm * G[b, 0], cm * G[b, 1], cmi * G[b, 2],
                                             cm * G[b, 3], cmi * G[b, 4], ci * G[b, 5])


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


# ---- keeping fluid out of solids ------------------------------------------------------
# The pressure of the Akinci boundary holds the fluid out of a solid only where the fluid
# is dense enough to be compressed: a particle with few fluid neighbours (a droplet, a
# splash) feels no pressure until the solid's particles alone raise its density to rest
# density, and comes to rest about 0.27 spacings inside the true surface (0.34 from the
# sampled one). A position correction catches those: after every step a fluid particle
# whose centre is less than KEEP_OUT_MARGIN spacings outside a solid's true surface is put
# back at that distance along the surface normal, and its velocity into the surface (relative
# to the solid) is removed, the reaction going to the solid (a perfectly inelastic
# collision, as in Ihmsen et al. 2010, "Boundary handling and adaptive time-stepping for
# PCISPH"). Fluid held by pressure rests about half a spacing outside the surface and is
# never touched.
KEEP_OUT_MARGIN = 0.1  # spacings
KEEP_OUT_PASSES = 3  # corrections per particle and step (a concave corner takes two)


@njit(cache=True, inline="always")
def _segment_push(px, py, a, b, xb, target, lim, period):
    """Push (> 0, along the outward normal n) that takes point p to ``target`` in front of
    the sampled segment a -> b, if p lies over the segment between ``lim`` behind it and
    ``target`` in front; else 0. ``period`` (None: none): periodic in x."""
    ex, ey, length = _direction(xb, a, b, period)
    if length == 0.0:
        return 0.0, 0.0, 0.0
    rx = separation(px, xb[a, 0], period)
    ry = py - xb[a, 1]
    along = rx * ex + ry * ey
    if along < 0.0 or along > length:
        return 0.0, 0.0, 0.0
    d = rx * ey - ry * ex  # along n = (e_y, -e_x)
    if d <= -lim or d >= target:
        return 0.0, 0.0, 0.0
    return target - d, ey, -ex


@njit(cache=True, inline="always")
def _feature_push(px, py, k, xb, nxt, prv, target, lim, period):
    """The smallest push out of the surface features at boundary particle k: the segments
    k -> next and prev -> k, and, at a convex corner, the corner itself, whose true
    outline is the meeting of the two segments' offset lines (points in the wedge beyond
    both segments are inside when they are less than ``target`` in front of both lines).
    Returns (push, nx, ny), push 0 when p is outside all of them."""
    best, bx, by = 0.0, 0.0, 0.0
    j = nxt[k]
    i = prv[k]
    if j >= 0:
        push, nx, ny = _segment_push(px, py, k, j, xb, target, lim, period)
        if push > 0.0:
            best, bx, by = push, nx, ny
    if i >= 0:
        push, nx, ny = _segment_push(px, py, i, k, xb, target, lim, period)
        if push > 0.0 and (best == 0.0 or push < best):
            best, bx, by = push, nx, ny
    if i >= 0 and j >= 0:
        ix, iy, li = _direction(xb, i, k, period)
        ox, oy, lo = _direction(xb, k, j, period)
        if li > 0.0 and lo > 0.0 and ix * oy - iy * ox > CORNER_SIN:
            rx = separation(px, xb[k, 0], period)
            ry = py - xb[k, 1]
            if rx * ix + ry * iy > 0.0 and rx * ox + ry * oy < 0.0:
                d_in = rx * iy - ry * ix
                d_out = rx * oy - ry * ox
                if d_in < target and d_out < target:
                    if target - d_in <= target - d_out:
                        push, nx, ny = target - d_in, iy, -ix
                    else:
                        push, nx, ny = target - d_out, oy, -ox
                    if best == 0.0 or push < best:
                        best, bx, by = push, nx, ny
    return best, bx, by


@njit(cache=True, inline="always")
def _smallest_push(px, py, sorted_xb, order, cell_start, lox, loy, inv_cell, nx, ny, period,
                   r2max, xb, nxt, prv, target, lim):
    """:func:`_feature_push` over the boundary particles within sqrt(r2max) of p: the
    smallest push and the particle whose feature gives it (-1 if none)."""
    gy0, gy1, c0, c1, cw = block_of(px, py, lox, loy, inv_cell, nx, ny, period)
    best, bx, by, bk = 0.0, 0.0, 0.0, -1
    for gy in range(gy0, gy1):
        row = gy * nx
        for part in range(2):
            first, end = block_run(cell_start, row, c0, c1, cw, part)
            for s in range(first, end):
                dx = separation(px, sorted_xb[s, 0], period)
                dy = py - sorted_xb[s, 1]
                if dx * dx + dy * dy >= r2max:
                    continue
                k = order[s]
                push, ux, uy = _feature_push(px, py, k, xb, nxt, prv, target, lim, period)
                if push > 0.0 and (bk < 0 or push < best):
                    best, bx, by, bk = push, ux, uy, k
    return best, bx, by, bk


@kernel()
def _flag_inside(x, sorted_xb, order, cell_start, lox, loy, inv_cell, nx, ny, period, r2max,
                 xb, nxt, prv, target, lim, flag):
    """flag[i] = 1 where fluid particle i needs a correction (see keep_fluid_out). Most
    particles have no solid particle in their 3 x 3 cells: they are told apart first, by
    the cells' counts alone (the full search costs four times as much even when it finds
    nothing to look at, docs/performance.md, optimisation 9)."""
    for i in prange(x.shape[0]):
        px = x[i, 0]
        py = x[i, 1]
        gy0, gy1, c0, c1, cw = block_of(px, py, lox, loy, inv_cell, nx, ny, period)
        empty = True
        for gy in range(gy0, gy1):
            row = gy * nx
            for part in range(2):
                first, end = block_run(cell_start, row, c0, c1, cw, part)
                if end > first:
                    empty = False
        if empty:
            flag[i] = 0
            continue
        _, _, _, k = _smallest_push(px, py, sorted_xb, order, cell_start, lox, loy, inv_cell,
                                    nx, ny, period, r2max, xb, nxt, prv, target, lim)
        flag[i] = 1 if k >= 0 else 0


@kernel(parallel=False)
def keep_fluid_out(x, v, mass, xb, nxt, prv, body_of, pos, vel, omega, inv_mass, inv_inertia,
                   kind, J, L, grid, keep):
    """Put fluid particles that came closer than ``target`` to a solid's sampled surface
    back at ``target``, and remove their velocity into the solid (see KEEP_OUT_MARGIN);
    the solid's particles ``xb`` must be at the poses the fluid's positions ``x`` belong to.
    A dynamic body takes the reaction at once (``vel``, ``omega``) and adds it to the step's
    fluid impulse ``J``, ``L``. ``keep`` = (target; lim, how far behind a sampled surface a
    particle still counts as having come through it (the boundary depth); radius, within
    which lie the solid particles whose features may hold a particle). Corrections run
    serially, in particle order (deterministic). Returns (particles corrected, whether a
    dynamic body took an impulse)."""
    target, lim, radius = keep
    n = x.shape[0]
    if n == 0 or xb.shape[0] == 0:
        return 0, False
    lox, loy, inv_cell, nx, ny, period = grid
    cell_start, order = counting_sort(xb, lox, loy, inv_cell, nx, ny, period)
    sorted_xb = sorted_points(xb, order)
    r2max = radius * radius
    flag = np.empty(n, dtype=np.int8)
    _flag_inside(x, sorted_xb, order, cell_start, lox, loy, inv_cell, nx, ny, period, r2max, xb,
                 nxt, prv, target, lim, flag)
    count = 0
    pushed_body = False
    for i in range(n):
        if flag[i] == 0:
            continue
        count += 1
        for _ in range(KEEP_OUT_PASSES):
            push, ux, uy, k = _smallest_push(x[i, 0], x[i, 1], sorted_xb, order, cell_start,
                                             lox, loy, inv_cell, nx, ny, period, r2max, xb,
                                             nxt, prv, target, lim)
            if k < 0:
                break
            x[i, 0] += push * ux
            x[i, 1] += push * uy
            b = body_of[k]
            sx, sy, rx, ry = 0.0, 0.0, 0.0, 0.0
            if b >= 0:  # the solid's velocity where the particle touches it
                rx = separation(x[i, 0], pos[b, 0], period)
                ry = x[i, 1] - pos[b, 1]
                sx = vel[b, 0] - omega[b] * ry
                sy = vel[b, 1] + omega[b] * rx
            vn = (v[i, 0] - sx) * ux + (v[i, 1] - sy) * uy
            if vn >= 0.0:
                continue
            v[i, 0] -= vn * ux
            v[i, 1] -= vn * uy
            if b >= 0 and kind[b] == DYNAMIC:
                jx = mass * vn * ux  # the solid takes what the particle lost
                jy = mass * vn * uy
                lz = rx * jy - ry * jx
                vel[b, 0] += jx * inv_mass[b]
                vel[b, 1] += jy * inv_mass[b]
                omega[b] += lz * inv_inertia[b]
                J[b, 0] += jx
                J[b, 1] += jy
                L[b] += lz
                pushed_body = True
    return count, pushed_body
