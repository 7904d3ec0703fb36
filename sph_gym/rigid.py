"""Rigid bodies in 2D: shape, mass, inertia, prescribed motion, integration, contacts.

A body is one or more parts (boxes, circles, polygons) given in world coordinates at
time 0; their union is the body. Mass, centre of mass and moment of inertia come from the
shapes and the density (2D: per metre of depth, like the fluid), not from the particles.
Kinds:

* ``dynamic``: moved by the fluid, gravity, contacts and external forces;
* ``static``: never moves (a solid that can also be addressed as a body);
* ``kinematic``: follows a prescribed motion (:class:`Oscillation`, or any callable
  ``motion(t) -> (offset, angle, velocity, angular_velocity)``), pushes the fluid, is not
  pushed back.

Integration is symplectic Euler (Akinci 2012, sec. 4; METHOD.md): v += dt F / m, then
x += dt v (and the same for the angle), so the body's new position uses its new velocity,
once. Contacts between solids (body-wall, body-body) are velocity-level impulses on the
boundary particles of the two solids (sequential impulses with a positional bias, Catto
2005), since boundary particles of two solids do not interact through SPH. A contact
pushes along the normal of the other solid's sampled surface, not along the direction
between the two particles, so that a body can slide on a flat wall
(:func:`surface_separation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .neighbors import separation

KINDS = ("dynamic", "static", "kinematic")
DYNAMIC, STATIC, KINEMATIC = 0, 1, 2


@dataclass
class Oscillation:
    """Prescribed periodic motion about the body's initial pose:
    offset(t) = amplitude sin(2 pi t / period + phase), angle(t) likewise with
    ``angle_amplitude``; starts smoothly over ``ramp`` seconds."""

    amplitude: tuple[float, float] = (0.0, 0.0)  # m
    angle_amplitude: float = 0.0  # rad
    period: float = 1.0  # s
    phase: float = 0.0  # rad
    ramp: float = 0.0  # s

    def validate(self, key: str) -> None:
        from .scene import _number, _pair

        self.amplitude = _pair(self.amplitude, f"{key}.amplitude")
        _number(self.angle_amplitude, f"{key}.angle_amplitude")
        _number(self.period, f"{key}.period", lo=0.0, lo_open=True)
        _number(self.phase, f"{key}.phase")
        _number(self.ramp, f"{key}.ramp", lo=0.0)

    def __call__(self, t: float):
        w = 2.0 * math.pi / self.period
        s, c = math.sin(w * t + self.phase), math.cos(w * t + self.phase)
        f, df = 1.0, 0.0
        if self.ramp > 0.0 and t < self.ramp:
            f = 0.5 * (1.0 - math.cos(math.pi * t / self.ramp))
            df = 0.5 * math.pi / self.ramp * math.sin(math.pi * t / self.ramp)
        a = np.asarray(self.amplitude, dtype=np.float64)
        offset = f * a * s
        vel = a * (f * w * c + df * s)
        angle = f * self.angle_amplitude * s
        omega = self.angle_amplitude * (f * w * c + df * s)
        return offset, angle, vel, omega


@dataclass
class DelayedOscillation:
    """An :class:`Oscillation` that starts at time ``start`` (s), of ``t - start``: at rest
    in the initial pose until then (a wave maker switched on when an episode starts)."""

    oscillation: Oscillation = field(default_factory=Oscillation)
    start: float = 0.0

    def __call__(self, t: float):
        if t <= self.start:
            return np.zeros(2), 0.0, np.zeros(2), 0.0
        return self.oscillation(t - self.start)


@dataclass
class Body:
    """A rigid body of the scene. Give ``density`` (kg/m^3) or ``mass`` (kg per metre of
    depth) for a dynamic body."""

    parts: list = field(default_factory=list)  # Box | Circle | Polygon, world coords at t=0
    kind: str = "dynamic"
    density: float | None = None
    mass: float | None = None
    velocity: tuple[float, float] = (0.0, 0.0)  # m/s, initial
    angular_velocity: float = 0.0  # rad/s, initial
    motion: Oscillation | None = None  # kinematic bodies
    friction: float = 0.5  # Coulomb coefficient of solid-solid contacts
    name: str = ""

    def validate(self, key: str) -> None:
        """Check the body by the rules of a file's ``[[body]]`` table (the messages name
        ``key``), the Python builder's types included."""
        from .scene import (
            SHAPE_TYPES,
            SceneError,
            _check_shape_fields,
            _choice,
            _list_of,
            _number,
            _pair,
            short_repr,
        )

        _list_of(self.parts, SHAPE_TYPES, f"{key}.parts")
        _choice(self.kind, KINDS, f"{key}.kind")
        if not isinstance(self.name, str):
            raise SceneError(f"{key}.name must be a string, got {short_repr(self.name)}")
        if not self.parts:
            raise SceneError(f"{key} has no parts: give at least one box, circle or polygon")
        self.velocity = _pair(self.velocity, f"{key}.velocity")
        _number(self.angular_velocity, f"{key}.angular_velocity")
        _number(self.friction, f"{key}.friction", lo=0.0)
        if self.kind == "dynamic" and (self.density is None) == (self.mass is None):
            raise SceneError(f"{key}: a dynamic body needs exactly one of density "
                             f"(kg/m^3) or mass (kg per metre of depth)")
        for name in ("density", "mass"):  # ignored unless dynamic, but never nonsense
            if getattr(self, name) is not None:
                _number(getattr(self, name), f"{key}.{name}", lo=0.0, lo_open=True)
        for j, part in enumerate(self.parts):
            _check_shape_fields(vars(part), f"{key}.parts[{j}]")
        if self.kind == "kinematic":
            if self.motion is None:
                raise SceneError(f"{key}: a kinematic body needs a motion")
            if isinstance(self.motion, Oscillation):
                self.motion.validate(f"{key}.motion")
            elif not callable(self.motion):
                raise SceneError(f"{key}.motion must be an Oscillation or a callable")
        elif self.motion is not None:
            raise SceneError(f"{key}: only kinematic bodies take a motion (kind is "
                             f"{self.kind!r})")

    def mass_properties(self):
        """(area, centre of mass, polar second moment of area about it) of the union of
        the parts (assumed not to overlap)."""
        props = [p.mass_properties() for p in self.parts]
        area = sum(a for a, _, _ in props)
        com = sum(a * c for a, c, _ in props) / area
        polar = sum(j + a * float(np.sum((c - com) ** 2)) for a, c, j in props)
        return float(area), np.asarray(com, dtype=np.float64), float(polar)

    def contains(self, points, margin: float = 0.0) -> np.ndarray:
        inside = np.zeros(len(points), dtype=bool)
        for p in self.parts:
            inside |= p.contains(points, margin)
        return inside

    def sample(self, spacing: float, depth: float) -> np.ndarray:
        """One layer of boundary particles on the outline of the union of the parts."""
        return self.sample_contours(spacing, depth)[0]

    def sample_contours(self, spacing: float, depth: float):
        """:meth:`sample` and the particles' neighbours along the outline, ``(x, next,
        prev)`` (see :func:`sph_gym.boundary.contour_links`): each part's sample is one
        closed counter-clockwise contour; where a particle inside another part is left out,
        the contour ends (-1), and the contacts treat the end as a corner."""
        from .boundary import contour_links

        pts, nxt, prv = [], [], []
        first = 0
        for i, p in enumerate(self.parts):
            x = p.sample(spacing, depth)
            others = [q for j, q in enumerate(self.parts) if j != i]
            keep = np.ones(len(x), dtype=bool)
            for q in others:
                keep &= ~q.contains(x, margin=0.0)
            n_, p_ = contour_links(len(x), closed=len(x) > 1)
            new = np.full(len(x) + 1, -1, dtype=np.int64)  # old local index -> new global
            new[:-1][keep] = first + np.arange(int(keep.sum()))
            pts.append(x[keep])
            nxt.append(new[n_[keep]])  # -1 maps to new[-1] = -1
            prv.append(new[p_[keep]])
            first += int(keep.sum())
        return (np.concatenate(pts, axis=0), np.concatenate(nxt), np.concatenate(prv))


@njit(cache=True)
def place_particles(first, local, body_of, pos, angle, vel, omega, xb, vb):
    """Boundary particles of bodies from the bodies' poses:
    x_k = x_cm + R(theta) r_k,  v_k = v_cm + omega x (x_k - x_cm)  (METHOD.md)."""
    for k in range(first, xb.shape[0]):
        b = body_of[k]
        c = math.cos(angle[b])
        s = math.sin(angle[b])
        rx = c * local[k, 0] - s * local[k, 1]
        ry = s * local[k, 0] + c * local[k, 1]
        xb[k, 0] = pos[b, 0] + rx
        xb[k, 1] = pos[b, 1] + ry
        vb[k, 0] = vel[b, 0] - omega[b] * ry
        vb[k, 1] = vel[b, 1] + omega[b] * rx


@njit(cache=True)
def reduce_to_bodies(first, body_of, xb, pos, impulse, n_bodies):
    """Sum per-particle impulses to body impulse and angular impulse about the centre of
    mass, in particle order (deterministic): J = sum_k J_k, L = sum_k (x_k - x_cm) x J_k."""
    J = np.zeros((n_bodies, 2))
    L = np.zeros(n_bodies)
    for k in range(first, xb.shape[0]):
        b = body_of[k]
        J[b, 0] += impulse[k, 0]
        J[b, 1] += impulse[k, 1]
        L[b] += (xb[k, 0] - pos[b, 0]) * impulse[k, 1] - (xb[k, 1] - pos[b, 1]) * impulse[k, 0]
    return J, L


# sine of the smallest left turn of a contour (solid on its left) counted as a convex corner:
# the particles along a straight edge turn by rounding only (~1e-16)
CORNER_SIN = 1e-6


@njit(cache=True, inline="always")
def _direction(xb, i, j, period=None):
    """Unit vector and distance from boundary particle i to j (``period``: periodic in x,
    sph_gym.neighbors.separation)."""
    ex = separation(xb[j, 0], xb[i, 0], period)
    ey = xb[j, 1] - xb[i, 1]
    length = math.sqrt(ex * ex + ey * ey)
    if length < 1e-300:
        return 0.0, 0.0, 0.0
    return ex / length, ey / length, length


@njit(cache=True, inline="always")
def _is_corner(k, xb, nxt, prv, period):
    """Particle k is a convex corner of its contour (a left turn, the solid being on the
    left), an end of an open contour, or alone."""
    if nxt[k] < 0 or prv[k] < 0:
        return True
    ix, iy, _ = _direction(xb, prv[k], k, period)
    ox, oy, _ = _direction(xb, k, nxt[k], period)
    return ix * oy - iy * ox > CORNER_SIN


@njit(cache=True)
def surface_separation(p, s, xb, nxt, prv, d0, reach, period=None):
    """Separation of boundary particle ``p`` from the sampled surface of another solid at
    its particle ``s``: ``(found, nx, ny, d)``, with ``n`` the unit normal out of that
    solid's surface and ``d`` the distance along it, for ``d < reach`` (``reach >= d0``,
    see :func:`contact_impulses` for the contacts between d0 and reach).

    A solid's surface is its particles joined along the contour (``nxt``, ``prv``: see
    :func:`sph_gym.boundary.contour_links`), which runs with the solid on its left, so that
    the segment s -> nxt[s] has the outward normal n = (e_y, -e_x) for its direction e. The
    two solids' true surfaces lie ``d0 / 2`` outside their sampled ones, so they touch when
    the distance between the sampled surfaces is d0; that distance is measured from the
    particles of one solid to the surface of the other:

    * the segment s -> nxt[s] owns the points in front of it (their projection on it lies
      between its ends): d = (x_p - x_s) . n, the flat contact plane. A particle resting on
      a flat wall is held along the wall's normal wherever it lies between the wall's
      particles, so that it can slide; the pair direction held it in the gaps between
      them (measured, friction 0: a box pushed with 0.2 of its weight did not move, with
      0.3 it hopped along at a quarter of F / m).
    * a convex corner s (or an end of an open contour) owns the wedge outside both its
      segments, where the surface is the rounded corner: d = |x_p - x_s|, n along the pair.
      Only a corner p takes it: a particle p on a flat side of its own solid has that side's
      segments, which hold s from the other side (``contact_constraints`` asks both ways);
      the disc of s against p's flat side would make a bump at every particle of that side
      and stop a box's flat side sliding over a corner.
    * a concave corner owns nothing: its two segments cover the points in front of them.

    Points more than d0 behind a segment (``d <= -d0``) are left to the other sides of the
    solid: a thin solid's far side must not pull a particle through its near side.
    ``period``: periodic in x (sph_gym.neighbors.separation; None: not)."""
    rx = separation(xb[p, 0], xb[s, 0], period)
    ry = xb[p, 1] - xb[s, 1]
    j = nxt[s]
    if j >= 0:
        ex, ey, length = _direction(xb, s, j, period)
        along = rx * ex + ry * ey
        if length > 0.0 and 0.0 <= along <= length:
            nx = ey
            ny = -ex
            d = rx * nx + ry * ny
            return -d0 < d < reach, nx, ny, d
        if along >= 0.0:  # in front of the segment's far end: the next particle's
            return False, 0.0, 0.0, 0.0
    i = prv[s]
    if i >= 0:
        ex, ey, _ = _direction(xb, i, s, period)
        if rx * ex + ry * ey <= 0.0:  # in front of the incoming segment
            return False, 0.0, 0.0, 0.0
    if not (_is_corner(s, xb, nxt, prv, period) and _is_corner(p, xb, nxt, prv, period)):
        return False, 0.0, 0.0, 0.0
    d = math.sqrt(rx * rx + ry * ry)
    if d >= reach or d < 1e-12:
        return False, 0.0, 0.0, 0.0
    return True, rx / d, ry / d, d


@njit(cache=True)
def contact_constraints(pa, pb, xb, nxt, prv, d0, reach, period=None):
    """The contacts of candidate pairs (pa[c], pb[c]) of particles of two solids:
    :func:`surface_separation` of pa[c] from pb[c]'s solid and of pb[c] from pa[c]'s, in
    pair order. Returns (point, surface, normal, separation) of those closer than
    ``reach``. ``period``: periodic in x (None: not)."""
    nc = pa.shape[0]
    point = np.empty(2 * nc, dtype=np.int64)
    surface = np.empty(2 * nc, dtype=np.int64)
    normal = np.empty((2 * nc, 2))
    sep = np.empty(2 * nc)
    m = 0
    for c in range(nc):
        for way in range(2):
            p = pa[c] if way == 0 else pb[c]
            s = pb[c] if way == 0 else pa[c]
            found, nx, ny, d = surface_separation(p, s, xb, nxt, prv, d0, reach, period)
            if found:
                point[m] = p
                surface[m] = s
                normal[m, 0] = nx
                normal[m, 1] = ny
                sep[m] = d
                m += 1
    return point[:m].copy(), surface[:m].copy(), normal[:m].copy(), sep[:m].copy()


@njit(cache=True, inline="always")
def _point_velocity(x, y, b, pos, vel, omega, period):
    """Velocity of body b at the world point (x, y), and the lever (x, y) - x_cm; zero for
    a static wall (b = -1)."""
    if b < 0:
        return 0.0, 0.0, 0.0, 0.0
    rx = separation(x, pos[b, 0], period)
    ry = y - pos[b, 1]
    return vel[b, 0] - omega[b] * ry, vel[b, 1] + omega[b] * rx, rx, ry


@njit(cache=True, inline="always")
def _push(b, x, y, px, py, pos, vel, omega, inv_mass, inv_inertia, period):
    """Impulse p on body b (none for a static wall, b = -1) at the world point (x, y)."""
    if b < 0:
        return
    rx = separation(x, pos[b, 0], period)
    ry = y - pos[b, 1]
    vel[b, 0] += inv_mass[b] * px
    vel[b, 1] += inv_mass[b] * py
    omega[b] += inv_inertia[b] * (rx * py - ry * px)


@njit(cache=True, inline="always")
def _eff_inv_mass(b_a, rax, ray, b_b, rbx, rby, ex, ey, inv_mass, inv_inertia):
    """Inverse effective mass of a contact along direction e."""
    k = 0.0
    if b_a >= 0:
        ra = rax * ey - ray * ex
        k += inv_mass[b_a] + inv_inertia[b_a] * ra * ra
    if b_b >= 0:
        rb = rbx * ey - rby * ex
        k += inv_mass[b_b] + inv_inertia[b_b] * rb * rb
    return k


# the fastest that a contact pushes overlapping solids apart (m/s): Baumgarte's
# bias * overlap / dt grows as the step shrinks, and an overlap left by a long step then
# threw the body out at a short one (a circle's particle a whole contact distance past
# a wall's surface, at a 0.6 ms step: 20 m/s). Box2D caps its push the same way.
CONTACT_PUSH_SPEED = 1.0
# contact_impulses sweeps until no impulse changed by more than this fraction of the
# largest accumulated normal impulse in a sweep (or its ``iterations`` run out): a fixed 10
# sweeps left a tilted box landing on a corner at 0.84 m/s with 0.12 m/s downwards, where
# the converged solve leaves 0.21 m/s, and the answer depended on the contacts' order (the
# mirrored scene's box differed by 0.076 m/s)
CONTACT_TOLERANCE = 1e-6


@njit(cache=True)
def film_particles(fb_start, fb_idx, body_of, flags):
    """Marks (``flags[k] = True``) every boundary particle k that a fluid particle sees
    (within the boundary kernel's support) together with a particle of another solid: the
    solids' particles across a film of fluid between a dynamic body and another solid.
    ``fb_start``, ``fb_idx``: the fluid particles' boundary neighbour lists. Static solids
    and the tank's walls are one solid (``body_of`` -1); the contacts are only those of
    dynamic bodies."""
    flags[:] = False
    for i in range(fb_start.shape[0] - 1):
        lo, hi = fb_start[i], fb_start[i + 1]
        if hi - lo < 2:
            continue
        first = body_of[fb_idx[lo]]
        two = False
        for s in range(lo + 1, hi):
            if body_of[fb_idx[s]] != first:
                two = True
                break
        if two:
            for s in range(lo, hi):
                flags[fb_idx[s]] = True


@njit(cache=True)
def contact_distances(point, surface, film, d0, d_film):
    """The distance between the sampled surfaces at which each contact holds its two
    solids: ``d0`` (their true surfaces touch), or ``d_film`` where fluid lies between them
    (``film``, :func:`film_particles`, at either particle) and ``d_film > d0``: a film of
    fluid thinner than the sampling resolves is not squeezed out, it carries the load as a
    contact (docs/validation.md, "A heavy body may rest on one row of fluid")."""
    out = np.full(point.shape[0], d0)
    if d_film > d0:
        for c in range(point.shape[0]):
            if film[point[c]] or film[surface[c]]:
                out[c] = d_film
    return out


@njit(cache=True)
def contact_impulses(point, surface, normal, sep, body_of, xb, pos, vel, omega, inv_mass,
                     inv_inertia, friction, dist, dt, iterations, bias, period=None):
    """Sequential impulses (Catto 2005) on the contacts of :func:`contact_constraints`:
    particle point[c] at separation sep[c] < d0 from the surface of surface[c]'s solid,
    along that surface's outward normal normal[c]; ``dist[c]`` is the contact's d0
    (:func:`contact_distances`).

    Each contact pushes along n so that the normal relative velocity at the particle is at
    least ``bias * (d0 - d) / dt`` for an overlap (d < d0; Baumgarte: the overlap is removed
    over a few steps, no bounce), but not more than ``CONTACT_PUSH_SPEED``, and at least
    ``(d0 - d) / dt`` for a gap (a speculative contact, Catto 2013: the solids may close
    the gap in this step, not more). Without the
    speculative contacts a body resting on a wall would approach d0, lose its contacts,
    fall by g dt^2, be pushed back, and so on: it rocked and, with friction, spun up
    (measured: a box at rest rotating at 0.35 rad/s after 55 steps). With them it settles
    at d0. Accumulated impulses are clamped >= 0, and Coulomb friction
    |t-impulse| <= mu n-impulse. Both bodies take the impulse at the contact point
    x_point - (d / 2) n, where the true surfaces touch (half the contact distance outside
    each sampled surface), so that the pair's angular momentum is conserved and friction
    acts at the surface, not half a contact distance inside either solid. Changes ``vel`` and
    ``omega`` of dynamic bodies (static and kinematic ones have inverse mass 0); returns
    the accumulated normal impulse of each contact. Sweeps until a sweep changes no
    impulse by more than CONTACT_TOLERANCE times the largest normal impulse, at most
    ``iterations`` times."""
    nc = point.shape[0]
    jn = np.zeros(nc)
    jt = np.zeros(nc)
    for _ in range(iterations):
        change = 0.0
        top = 0.0
        for c in range(nc):
            a = body_of[point[c]]  # -1 for static walls
            b = body_of[surface[c]]
            nx = normal[c, 0]
            ny = normal[c, 1]
            x = xb[point[c], 0] - 0.5 * sep[c] * nx
            y = xb[point[c], 1] - 0.5 * sep[c] * ny
            # normal impulse
            vax, vay, rax, ray = _point_velocity(x, y, a, pos, vel, omega, period)
            vbx, vby, rbx, rby = _point_velocity(x, y, b, pos, vel, omega, period)
            kn = _eff_inv_mass(a, rax, ray, b, rbx, rby, nx, ny, inv_mass, inv_inertia)
            if kn <= 0.0:
                continue
            vn = (vax - vbx) * nx + (vay - vby) * ny
            old = jn[c]
            gap = dist[c] - sep[c]
            target = min(bias * gap / dt, CONTACT_PUSH_SPEED) if gap > 0.0 else gap / dt
            jn[c] = max(old + (target - vn) / kn, 0.0)
            dj = jn[c] - old
            change = max(change, abs(dj))
            top = max(top, jn[c])
            _push(a, x, y, dj * nx, dj * ny, pos, vel, omega, inv_mass, inv_inertia, period)
            _push(b, x, y, -dj * nx, -dj * ny, pos, vel, omega, inv_mass, inv_inertia, period)
            # friction impulse, bounded by the normal one
            tx = -ny
            ty = nx
            vax, vay, rax, ray = _point_velocity(x, y, a, pos, vel, omega, period)
            vbx, vby, rbx, rby = _point_velocity(x, y, b, pos, vel, omega, period)
            kt = _eff_inv_mass(a, rax, ray, b, rbx, rby, tx, ty, inv_mass, inv_inertia)
            vt = (vax - vbx) * tx + (vay - vby) * ty
            if a < 0:
                mu = friction[b]
            elif b < 0:
                mu = friction[a]
            else:
                mu = math.sqrt(friction[a] * friction[b])
            old = jt[c]
            jt[c] = min(max(old - vt / kt, -mu * jn[c]), mu * jn[c])
            dj = jt[c] - old
            change = max(change, abs(dj))
            _push(a, x, y, dj * tx, dj * ty, pos, vel, omega, inv_mass, inv_inertia, period)
            _push(b, x, y, -dj * tx, -dj * ty, pos, vel, omega, inv_mass, inv_inertia, period)
        if change <= CONTACT_TOLERANCE * top:
            break
    return jn
