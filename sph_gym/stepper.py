"""One time step in one compiled call.

:meth:`sph_gym.Simulation.step` runs :func:`step`, which does the whole algorithm of
:meth:`sph_gym.Simulation.step_reference` (the same passes, in the same order, on the same
arrays) inside Numba, so that a step costs one call from Python instead of some forty.
For the small scenes of the environments (a few hundred particles, a step of a few
hundred microseconds) the Python glue between the passes cost as much as the passes
themselves. Results are bit-identical to the reference path
(``tests/test_stepper.py``).

What stays in Python: the poses of kinematic bodies (their motion is a Python callable)
and gravity at the step's start time, which are inputs; the error messages, written
only when the compiled checks find a problem.

The arguments are grouped in tuples, built once per simulation (see
``Simulation._compiled_args``): ``fluid`` and ``bnd`` hold the particle arrays,
``bodies`` the rigid-body arrays, ``solver`` the solver's arrays, and ``params`` the
scene's constants. Arrays are the simulation's own and are changed in place.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .coupling import (
    body_factor,
    coupled_pairs,
    friction_reaction,
    keep_fluid_out,
    pressure_reaction,
)
from .fluid import (
    apply_pressure,
    density_and_factor,
    drift,
    first_bad_particle,
    gradient_correction,
    kick,
    non_pressure_acceleration,
    wrap_if_periodic,
)
from .jit import kernel, serial
from .neighbors import _build, _build_into, counting_sort, counting_sort_into, separation
from .rigid import (
    DYNAMIC,
    contact_constraints,
    contact_distances,
    contact_impulses,
    film_particles,
    place_particles,
    reduce_to_bodies,
)
from .solvers.dfsph import solve as dfsph_solve
from .solvers.wcsph import _tait

METHOD_DFSPH = 0
METHOD_WCSPH = 1


@njit(cache=True)
def time_step(v, acc, vb, dt_prev, pressure, pressure_peak, p):
    """CFL time step (see Simulation._time_step) and the new pressure peak."""
    # diffusion_nu: the larger of the fluid's and the wall's viscosity, visc_dt its limit
    (method, c_s, pressure_cfl, cfl, spacing, diffusion_nu, visc_dt, dt_min, dt_max, decay,
     rho0) = (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10])
    vmax2 = 0.0
    for i in range(v.shape[0]):
        px = v[i, 0] + dt_prev * acc[i, 0]
        py = v[i, 1] + dt_prev * acc[i, 1]
        vmax2 = max(vmax2, px * px + py * py)
    for k in range(vb.shape[0]):
        vmax2 = max(vmax2, vb[k, 0] * vb[k, 0] + vb[k, 1] * vb[k, 1])
    vmax = math.sqrt(vmax2)
    if method == METHOD_WCSPH:
        vmax += c_s
    elif pressure_cfl > 0.0 and pressure.shape[0] > 0:
        pmax = pressure[0]
        for i in range(1, pressure.shape[0]):
            pmax = max(pmax, pressure[i])
        pressure_peak = max(pmax, decay * pressure_peak)
        vmax = max(vmax, pressure_cfl * math.sqrt(pressure_peak / rho0))
    dt = cfl * spacing / vmax if vmax > 0 else dt_max
    if diffusion_nu > 0.0:
        dt = min(dt, visc_dt)
    return min(max(dt, dt_min), dt_max), pressure_peak


@njit(cache=True)
def kick_bodies(dt, impulse, gx, gy, bnd, bodies):
    """Simulation._kick_bodies: v += (J + dt F_ext) / m + dt g on dynamic bodies."""
    xb, vb, Vb, body_of, is_dynamic, dynamic_particles, body_local, first, _, _ = bnd
    (pos, angle, vel, omega, inv_mass, inv_inertia, kind, friction, force, force_point,
     torque, radius, J_step, L_step) = bodies
    J, L = reduce_to_bodies(first, body_of, xb, pos, impulse, pos.shape[0])
    for b in range(pos.shape[0]):
        J_step[b, 0] += J[b, 0]
        J_step[b, 1] += J[b, 1]
        L_step[b] += L[b]
        if kind[b] != DYNAMIC:
            continue
        c = math.cos(angle[b])
        s = math.sin(angle[b])
        rx = c * force_point[b, 0] - s * force_point[b, 1]
        ry = s * force_point[b, 0] + c * force_point[b, 1]
        ext_torque = torque[b] + rx * force[b, 1] - ry * force[b, 0]
        vel[b, 0] += (J[b, 0] + dt * force[b, 0]) * inv_mass[b] + dt * gx
        vel[b, 1] += (J[b, 1] + dt * force[b, 1]) * inv_mass[b] + dt * gy
        omega[b] += (L[b] + dt * ext_torque) * inv_inertia[b]
    place_particles(first, body_local, body_of, pos, angle, vel, omega, xb, vb)


@njit(cache=True)
def may_touch(pos, radius, kind, d0, box, period):
    """Simulation._may_touch; ``box`` = (has_box, lox, loy, hix, hiy) of the tank's
    particles (a periodic tank's x range is unbounded); ``period``: periodic in x."""
    if box[0] == 0.0:
        return True
    for b in range(pos.shape[0]):
        if kind[b] != DYNAMIC:
            continue
        if (pos[b, 0] - radius[b] - box[1] <= d0 or pos[b, 1] - radius[b] - box[2] <= d0
                or box[3] - pos[b, 0] - radius[b] <= d0 or box[4] - pos[b, 1] - radius[b] <= d0):
            return True
        for c in range(pos.shape[0]):
            if c != b and math.hypot(separation(pos[b, 0], pos[c, 0], period),
                                     pos[b, 1] - pos[c, 1]) <= radius[b] + radius[c] + d0:
                return True
    return False


@kernel(parallel=False)
def contacts(dt, bnd, bodies, cgrid, d0, reach, radius, iterations, bias, box, fb_start,
             fb_idx, film_params):
    """Simulation._contacts: body-wall and body-body contacts of dynamic bodies, along the
    solids' surface normals (rigid.contact_constraints); ``cgrid`` is the contact grid;
    ``fb_start``, ``fb_idx`` the fluid's boundary neighbours, which tell the contacts
    through a film (rigid.contact_distances; ``film_params``: its distance, reach and
    search radius)."""
    (xb, vb, Vb, body_of, is_dynamic, dynamic_particles, body_local, first, nxt,
     prv) = bnd
    (pos, angle, vel, omega, inv_mass, inv_inertia, kind, friction, force, force_point,
     torque, body_radius, J_step, L_step) = bodies
    d_film, film_reach, film_radius = film_params
    if dynamic_particles.shape[0] == 0 or not may_touch(pos, body_radius, kind,
                                                        max(radius, film_radius), box,
                                                        cgrid[5]):
        return
    film = np.zeros(xb.shape[0], dtype=np.bool_)
    wet = False
    if d_film > d0:
        film_particles(fb_start, fb_idx, body_of, film)
        for a in range(dynamic_particles.shape[0]):
            if film[dynamic_particles[a]]:
                wet = True
                break
    if wet:
        reach = film_reach
        radius = film_radius
    elif not may_touch(pos, body_radius, kind, radius, box, cgrid[5]):
        return
    nq = dynamic_particles.shape[0]
    q = np.empty((nq, 2))
    for a in range(nq):
        q[a, 0] = xb[dynamic_particles[a], 0]
        q[a, 1] = xb[dynamic_particles[a], 1]
    lox, loy, inv_cell, nx, ny, period = cgrid
    cell_start, order = counting_sort(xb, lox, loy, inv_cell, nx, ny, period)
    start, idx, _, _ = _build(q, xb, cell_start, order, lox, loy, inv_cell, nx, ny, period,
                              radius)
    pa = np.empty(idx.shape[0], dtype=np.int64)
    pb = np.empty(idx.shape[0], dtype=np.int64)
    nc = 0
    for a in range(nq):
        ka = dynamic_particles[a]
        ba = body_of[ka]
        for s in range(start[a], start[a + 1]):
            kb = idx[s]
            bb = body_of[kb]
            if bb != ba and (bb < 0 or kind[bb] != DYNAMIC or bb > ba):
                pa[nc] = ka
                pb[nc] = kb
                nc += 1
    if nc == 0:
        return
    point, surface, normal, sep = contact_constraints(pa[:nc], pb[:nc], xb, nxt, prv, d0,
                                                      reach, period)
    if point.shape[0] == 0:
        return
    dist = contact_distances(point, surface, film, d0, d_film)
    contact_impulses(point, surface, normal, sep, body_of, xb, pos, vel, omega, inv_mass,
                     inv_inertia, friction, dist, dt, iterations, bias, period)


@njit(cache=True)
def bodies_ok(bodies, runaway, lo, hi):
    """False when a body has a NaN state, a runaway speed or spin, or its centre outside
    the domain (Simulation._check_bodies then says which and why)."""
    (pos, angle, vel, omega, inv_mass, inv_inertia, kind, friction, force, force_point,
     torque, radius, J_step, L_step) = bodies
    for b in range(pos.shape[0]):
        state = (pos[b, 0], pos[b, 1], angle[b], vel[b, 0], vel[b, 1], omega[b])
        for val in state:
            if not math.isfinite(val):
                return False
        if math.hypot(vel[b, 0], vel[b, 1]) > runaway or abs(omega[b]) * radius[b] > runaway:
            return False
        if pos[b, 0] < lo[0] or pos[b, 1] < lo[1] or pos[b, 0] > hi[0] or pos[b, 1] > hi[1]:
            return False
    return True


@kernel(parallel=False)
def _neighbors(xq, xs, grid, h, work):
    """The neighbour list of queries ``xq`` among sources ``xs`` (sph_gym.neighbors), built
    in the workspace ``work``: ``(start, idx, w, gw)``."""
    lox, loy, inv_cell, nx, ny, period = grid
    cell_of, cell_start, order, sorted_xs, count, slots, idx, w, gw = work
    counting_sort_into(xs, lox, loy, inv_cell, nx, ny, period, cell_of, cell_start, order)
    return _build_into(xq, xs, cell_start, order, lox, loy, inv_cell, nx, ny, period, h,
                       sorted_xs, count, slots, idx, w, gw)


@kernel(parallel=False)
def step(fluid, bnd, bodies, solver, params, grid, work, dt_prev, pressure_peak, gx, gy):
    """One step of Simulation.step_reference, compiled; ``work`` holds the neighbour lists'
    workspaces (fluid-fluid, fluid-boundary: sph_gym.neighbors.neighbor_work), kept from
    step to step. Returns (dt, pressure_peak,
    pressure iterations, pressure error, divergence iterations, divergence error, index
    of the first bad fluid particle or -1, its cause, the largest squared speed, whether
    the bodies are sound)."""
    x, v, acc, rho_hat, alpha, n_nb, pressure, kappa_impulse, Lc = fluid
    xb, vb, Vb, body_of, is_dynamic, dynamic_particles, body_local, first, _, _ = bnd
    (pos, angle, vel, omega, inv_mass, inv_inertia, kind, friction, force, force_point,
     torque, radius, J_step, L_step) = bodies
    K, K_div, rate, kappa, res, K_old = solver
    (ts_params, V, mass, mirror, rho0, h, nu, friction_nu, divergence_solver, warm,
     eta_div, eta, min_it, max_it, gamma, c_s, d0, reach, radius, cgrid, contact_iterations,
     contact_bias, box, lo, hi, runaway, _, hb, weight, filtered, two_step, corrected,
     wall_nu, morris, confined, film_params) = params
    method = int(ts_params[0])
    n_bodies = pos.shape[0]

    # neighbours
    ff_start, ff_idx, ff_w, ff_gw = _neighbors(x, x, grid, h, work[0])
    fb_start, fb_idx, fb_w, fb_gw = _neighbors(x, xb, grid, hb, work[1])
    density_and_factor(ff_start, ff_w, ff_gw, fb_start, fb_idx, fb_w, fb_gw, V, Vb, mirror,
                       rho_hat, alpha, n_nb)
    if corrected:
        gradient_correction(ff_start, ff_idx, ff_gw, fb_start, x, V, rho_hat, Lc, grid[5])
    # the strong-coupling pairs and the step's fluid impulse on each body
    if dynamic_particles.shape[0] > 0:
        pair_i, pair_s = coupled_pairs(fb_start, fb_idx, is_dynamic)
        if method == METHOD_DFSPH:
            body_factor(pair_i, pair_s, fb_idx, fb_gw, Vb, mass * mirror, body_of, xb, pos,
                        inv_mass, inv_inertia, alpha)
    else:
        pair_i = np.zeros(0, dtype=np.int64)
        pair_s = np.zeros(0, dtype=np.int64)
    J_step[:] = 0.0
    L_step[:] = 0.0
    kappa_impulse[:] = 0.0
    div_it, div_err = 0, 0.0
    if method == METHOD_DFSPH and divergence_solver:
        div_it, div_err = dfsph_solve(
            1, warm, weight, ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror, v,
            vb, rho_hat, alpha, dt_prev, eta_div, min_it, max_it, K_div, kappa_impulse,
            rate, kappa, res, pair_i, pair_s, mass, body_of, xb, pos, vel, omega, inv_mass,
            inv_inertia, J_step, L_step, dynamic_particles, ff_w, filtered, K_old, two_step,
            Lc, corrected, confined, c_s * c_s)
    non_pressure_acceleration(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, x, v, xb, vb,
                              V, Vb, rho_hat, gx, gy, nu, friction_nu, h, acc, wall_nu, morris,
                              grid[5])
    friction_impulse = np.zeros((xb.shape[0] if n_bodies > 0 else 0, 2))
    if n_bodies > 0:
        friction_reaction(fb_start, fb_idx, fb_gw, x, v, xb, vb, rho_hat, Vb, mass,
                          friction_nu, h, first, friction_impulse, wall_nu, morris, grid[5])
    dt, pressure_peak = time_step(v, acc, vb, dt_prev, pressure, pressure_peak, ts_params)
    kick(v, acc, dt)
    friction_impulse *= dt
    strong = method == METHOD_DFSPH
    if n_bodies > 0 and strong:
        kick_bodies(dt, friction_impulse, gx, gy, bnd, bodies)
    if method == METHOD_DFSPH:
        p_it, p_err = dfsph_solve(
            0, warm, weight, ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror, v,
            vb, rho_hat, alpha, dt, eta, min_it, max_it, K, kappa_impulse, rate, kappa,
            res, pair_i, pair_s, mass, body_of, xb, pos, vel, omega, inv_mass, inv_inertia,
            J_step, L_step, dynamic_particles, ff_w, filtered, K_old, two_step, Lc, corrected,
            confined, c_s * c_s)
    else:
        B = rho0 * c_s * c_s / gamma
        _tait(rho_hat, B, gamma, rho0, kappa, res)
        apply_pressure(ff_start, ff_idx, ff_gw, fb_start, fb_idx, fb_gw, V, Vb, mirror, kappa,
                       dt, v, Lc, corrected)
        for i in range(kappa_impulse.shape[0]):
            kappa_impulse[i] += dt * kappa[i]
        p_it, p_err = 1, -1.0  # the caller takes the mean of res (numpy's summation)
    if n_bodies > 0:
        if not strong:
            pressure_reaction(fb_start, fb_idx, fb_gw, Vb, mass, mirror, kappa_impulse, first,
                              friction_impulse)
            kick_bodies(dt, friction_impulse, gx, gy, bnd, bodies)
        contacts(dt, bnd, bodies, cgrid, d0, reach, radius, contact_iterations, contact_bias,
                 box, fb_start, fb_idx, film_params)
        for b in range(n_bodies):
            if kind[b] == DYNAMIC:
                pos[b, 0] += dt * vel[b, 0]
                pos[b, 1] += dt * vel[b, 1]
                angle[b] += dt * omega[b]
        # a body whose centre left a periodic tank's range comes back at the other end (its
        # particles are placed from its centre, past the ends where it straddles them)
        wrap_if_periodic(pos, grid[0], grid[5])
    for i in range(pressure.shape[0]):
        pressure[i] = kappa_impulse[i] * (rho0 * (rho_hat[i] * rho_hat[i]) / dt)
    drift(x, v, dt)
    wrap_if_periodic(x, grid[0], grid[5])
    bad, cause, top = first_bad_particle(x, v, lo[0], lo[1], hi[0], hi[1], runaway * runaway)
    ok = bodies_ok(bodies, runaway, lo, hi) if n_bodies > 0 else True
    return dt, pressure_peak, p_it, p_err, div_it, div_err, bad, cause, top, ok


@kernel(parallel=False)
def keep_out(fluid, bnd, bodies, params, grid):
    """Simulation._keep_out: after a step, with every solid at its new pose, fluid
    particles closer to a solid than the boundary's pressure holds them are put back
    (coupling.keep_fluid_out); a dynamic body that took their impulse has its particles'
    velocities renewed. Returns the number of particles corrected."""
    x, v = fluid[0], fluid[1]
    xb, vb, Vb, body_of, is_dynamic, dynamic_particles, body_local, first, nxt, prv = bnd
    (pos, angle, vel, omega, inv_mass, inv_inertia, kind, friction, force, force_point,
     torque, radius, J_step, L_step) = bodies
    count, pushed = keep_fluid_out(x, v, params[2], xb, nxt, prv, body_of, pos, vel, omega,
                                   inv_mass, inv_inertia, kind, J_step, L_step, grid, params[26])
    if pushed:
        place_particles(first, body_local, body_of, pos, angle, vel, omega, xb, vb)
    return count


# ---- many steps in one call ------------------------------------------------------------
# The prescribed motion of a kinematic body as numbers (Simulation._motion_table), per
# body: [kind, start, amplitude x, amplitude y, angle amplitude, period, phase, ramp]; kind
# 0: no motion, 1: an sph_gym.rigid.Oscillation, 2: a DelayedOscillation (of t - start,
# at rest until ``start``)
MOTION_COLUMNS = 8
# run(until) and advance(until) stop once the time is within this fraction of the last
# step of ``until``: a step is never taken for what the rounding of the summed time
# leaves short (an absolute 1e-12 s took an extra step in long runs, whose summed time
# drifts by more, and so at a larger length and time scale than at a smaller one)
UNTIL_SLACK = 1e-6
LAST_SIZE = 8  # the diagnostics advance() leaves in ``last``


@njit(cache=True)
def place_kinematic(t, motion, pos0, pos, angle, vel, omega):
    """Simulation._place_bodies for motions in a table: the same arithmetic as
    sph_gym.rigid.Oscillation.__call__, in the same order."""
    for b in range(motion.shape[0]):
        if motion[b, 0] == 0.0:
            continue
        delayed = motion[b, 0] == 2.0
        start = motion[b, 1]
        if delayed and t <= start:
            ox = oy = ang = vx = vy = om = 0.0
        else:
            tt = t - start if delayed else t
            ax, ay, aa, period, phase, ramp = (motion[b, 2], motion[b, 3], motion[b, 4],
                                               motion[b, 5], motion[b, 6], motion[b, 7])
            w = 2.0 * math.pi / period
            sn = math.sin(w * tt + phase)
            cs = math.cos(w * tt + phase)
            f, df = 1.0, 0.0
            if ramp > 0.0 and tt < ramp:
                f = 0.5 * (1.0 - math.cos(math.pi * tt / ramp))
                df = 0.5 * math.pi / ramp * math.sin(math.pi * tt / ramp)
            ox = f * ax * sn
            oy = f * ay * sn
            rate = f * w * cs + df * sn
            vx = ax * rate
            vy = ay * rate
            ang = f * aa * sn
            om = aa * rate
        pos[b, 0] = pos0[b, 0] + ox
        pos[b, 1] = pos0[b, 1] + oy
        angle[b] = ang
        vel[b, 0] = vx
        vel[b, 1] = vy
        omega[b] = om


@njit(cache=True)
def gravity_at(t, g):
    """Scene.gravity_at; ``g`` = (gx, gy, ramp)."""
    if g[2] <= 0.0 or t >= g[2]:
        return g[0], g[1]
    f = 0.5 * (1.0 - math.cos(math.pi * t / g[2]))
    return f * g[0], f * g[1]


@kernel(parallel=False)
def advance(fluid, bnd, bodies, solver, params, grid, work, motion, pos0, gravity, clock,
            until, last):
    """Simulation.run(until) without a callback: steps (kinematic bodies placed, then
    :func:`step`) while ``clock[0] < until - UNTIL_SLACK * clock[1]``. ``clock`` = [time,
    dt, pressure peak, step count] is updated; ``last`` receives the last step's diagnostics [dt,
    pressure iterations, pressure error, divergence iterations, divergence error, largest
    squared speed, status (0 ok, 1 a bad fluid particle, 2 a bad body), fluid particles
    kept out of solids]. Stops after the first bad step. Returns the number of steps taken."""
    xb, vb, Vb, body_of, is_dynamic, dynamic_particles, body_local, first, _, _ = bnd
    pos, angle, vel, omega = bodies[0], bodies[1], bodies[2], bodies[3]
    n = 0
    while clock[0] < until - UNTIL_SLACK * clock[1]:
        t = clock[0]
        if pos.shape[0] > 0:
            place_kinematic(t, motion, pos0, pos, angle, vel, omega)
            place_particles(first, body_local, body_of, pos, angle, vel, omega, xb, vb)
        gx, gy = gravity_at(t, gravity)
        (dt, clock[2], p_it, p_err, div_it, div_err, bad, _, top,
         ok) = step(fluid, bnd, bodies, solver, params, grid, work, clock[1], clock[2], gx,
                    gy)
        clock[1] = dt
        clock[0] = t + dt
        clock[3] += 1.0
        n += 1
        last[0], last[1], last[2], last[3], last[4], last[5] = (dt, p_it, p_err, div_it,
                                                                 div_err, top)
        last[6] = 1.0 if bad >= 0 else (2.0 if not ok else 0.0)
        if last[6] != 0.0:
            break
        if pos.shape[0] > 0:
            place_kinematic(clock[0], motion, pos0, pos, angle, vel, omega)
            place_particles(first, body_local, body_of, pos, angle, vel, omega, xb, vb)
        last[7] = keep_out(fluid, bnd, bodies, params, grid)
    return n


# the serial builds (sph_gym.jit.serial: the same bits), which a small simulation or one
# Numba thread runs instead of the threaded ones (Simulation._serial), and which
# advance_many runs, one simulation per thread
STEP_SERIAL = serial(step)
KEEP_OUT_SERIAL = serial(keep_out)
ADVANCE_SERIAL = serial(advance)


@njit(cache=True, parallel=True)
def advance_many(sims, until, last, steps):
    """:func:`advance` for several simulations at once, one per thread (each simulation
    runs the serial build of every pass): ``sims`` is a typed list of advance's argument
    tuples, ``until``, ``last`` and ``steps`` have one row per simulation."""
    # the typed list is indexed with signed integers: prange's own index is unsigned, and
    # its cast would warn (NumbaTypeSafetyWarning) in every process using the vector env
    which = np.arange(until.shape[0])
    for e in prange(until.shape[0]):
        (fluid, bnd, bodies, solver, params, grid, work, motion, pos0, gravity,
         clock) = sims[which[e]]
        steps[e] = ADVANCE_SERIAL(fluid, bnd, bodies, solver, params, grid, work, motion,
                                  pos0, gravity, clock, until[e], last[e])
