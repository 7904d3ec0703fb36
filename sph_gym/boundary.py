"""Boundaries: one layer of particles sampled on each solid's surface, and the Akinci
boundary volumes (Akinci et al. 2012, "Versatile Rigid-Fluid Coupling for Incompressible
SPH", eq. 4):

    V_k = 1 / sum_l W_kl        (l over the particles of the same solid, l = k included)

and the boundary "mass" seen by the fluid, Psi_k = rho0 V_k (eq. 5).

Where the surface is sampled. A single layer of Akinci particles gives rest density to
a fluid row about 1.11 spacings ``dx`` off the sampled line (:func:`wall_rest_distance`,
at h = 2 dx), whereas a fluid continued through the wall puts its first row half a
spacing off the wall. The sampled line is therefore placed ``offset`` =
``wall_rest_distance - dx / 2`` (0.61 dx) *inside* the solid, behind its true surface, so
that a fluid lattice touching the true surface is at rest density and the fluid sees the
solid's true size: a tank's walls lie 0.61 dx outside its interior, a body's particles
0.61 dx inside its outline. Buoyancy depends on it (see the Archimedes tests).

That is the "mirrored" boundary model (``Solver.boundary_pressure``). The default,
"akinci", samples surfaces every half spacing and sees them through a kernel of
support ``hb`` = :func:`balanced_wall_support` (1.14 dx) instead of h = 2 dx, chosen so
that Akinci's own pressure force (eq. 9) pushes the first fluid row as a mirrored fluid
would (:func:`wall_push_ratio`); its layer lies 0.13 dx behind the true surface. The
volumes are Akinci's, with that kernel.

Contours are closed: every edge of a polygon and the whole circumference of a circle are
sampled with spacing at most ``spacing`` (a gap would let fluid through).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .kernels import cubic_dw, cubic_sigma, cubic_w
from .neighbors import Grid, find_neighbors


def sample_polyline(vertices, spacing: float, closed: bool = True) -> np.ndarray:
    """Particles along a polyline with spacing at most ``spacing``; each vertex is sampled.

    A closed polyline also samples the edge from the last vertex back to the first."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 2:
        raise ValueError(f"a polyline needs at least 2 vertices of shape (n, 2), got {v.shape}")
    if spacing <= 0.0:
        raise ValueError(f"sampling spacing must be positive, got {spacing}")
    edges = [(v[i], v[(i + 1) % len(v)]) for i in range(len(v) if closed else len(v) - 1)]
    pts = []
    for a, b in edges:
        length = float(np.hypot(*(b - a)))
        if length == 0.0:
            continue
        n = max(int(math.ceil(length / spacing - 1e-9)), 1)
        t = np.arange(n)[:, None] / n
        pts.append(a + t * (b - a))
    if not closed:
        pts.append(v[-1:])
    return np.concatenate(pts, axis=0)


def sample_circle(center, radius: float, spacing: float) -> np.ndarray:
    """Particles on a full circle, spacing (chord) at most ``spacing``; the contour closes."""
    if radius <= 0.0:
        raise ValueError(f"circle radius must be positive, got {radius}")
    n = max(int(math.ceil(2.0 * math.pi * radius / spacing - 1e-9)), 3)
    a = 2.0 * math.pi * np.arange(n) / n
    c = np.asarray(center, dtype=np.float64)
    return c + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def polygon_area(vertices) -> float:
    """Signed area (positive for counter-clockwise vertices)."""
    v = np.asarray(vertices, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def offset_polygon(vertices, distance: float) -> np.ndarray:
    """Move every edge of a closed polygon ``distance`` along its outward normal (negative:
    inward) and intersect neighbouring edges (mitre joins). Orientation is detected."""
    v = np.asarray(vertices, dtype=np.float64)
    if distance == 0.0:
        return v.copy()
    sign = 1.0 if polygon_area(v) > 0 else -1.0
    n = len(v)
    out = np.empty_like(v)
    for i in range(n):
        p0, p1, p2 = v[i - 1], v[i], v[(i + 1) % n]
        e0 = (p1 - p0) / np.hypot(*(p1 - p0))
        e1 = (p2 - p1) / np.hypot(*(p2 - p1))
        # outward normal of a counter-clockwise edge (ex, ey) is (ey, -ex)
        n0 = sign * np.array([e0[1], -e0[0]])
        n1 = sign * np.array([e1[1], -e1[0]])
        bis = n0 + n1
        cos_half = float(np.dot(bis, n0)) / max(np.hypot(*bis), 1e-300)
        out[i] = p1 + distance * bis / max(np.hypot(*bis), 1e-300) / max(cos_half, 1e-3)
    return out


def box_vertices(center, size, angle: float = 0.0) -> np.ndarray:
    """Counter-clockwise corners of a box of ``size = (width, height)``."""
    w, h = 0.5 * float(size[0]), 0.5 * float(size[1])
    local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(center, dtype=np.float64) + local @ rot.T


def tank_particles(lo, hi, spacing: float, offset: float, closed_top: bool = True):
    """Walls of a rectangular tank whose fluid-side interior is ``[lo, hi]``, sampled
    ``offset`` outside the interior. An open tank has no lid."""
    lo = np.asarray(lo, dtype=np.float64) - offset
    hi = np.asarray(hi, dtype=np.float64) + offset
    corners = np.array([[lo[0], hi[1]], [lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    return sample_polyline(corners, spacing, closed=closed_top)


def contour_links(n: int, closed: bool = True, reverse: bool = False):
    """Neighbours along a contour of ``n`` particles sampled in order: ``(next, prev)``,
    local indices, -1 where an open contour ends. ``reverse`` walks it backwards.

    The contacts between solids (:func:`sph_gym.rigid.contact_constraints`) read a solid's
    surface from these links: the segment from a particle to its ``next`` is a piece of the
    sampled surface, with the solid on its left (counter-clockwise around a solid), so that
    its outward normal is the tangent turned clockwise. One particle alone has no links."""
    idx = np.arange(n, dtype=np.int64)
    nxt, prv = idx + 1, idx - 1
    if n > 1 and closed:
        nxt[-1], prv[0] = 0, n - 1
    else:
        nxt[-1], prv[0] = -1, -1
    if reverse:
        nxt, prv = prv, nxt
    return nxt, prv


def tank_links(n: int, closed_top: bool = True):
    """:func:`contour_links` of :func:`tank_particles`' walls, which run with the fluid on
    their left (down the left wall, along the floor, up the right wall): reversed, so that
    the walls' solid is on the left."""
    return contour_links(n, closed=closed_top, reverse=True)


def periodic_tank_particles(lo, hi, spacing: float, offset: float, closed_top: bool = True):
    """Walls of a tank without side walls, periodic in x with period ``hi[0] - lo[0]``: the
    floor ``offset`` below ``lo[1]`` and, if ``closed_top``, the lid ``offset`` above
    ``hi[1]``, each sampled every ``period / n`` (at most ``spacing``; ``n`` particles at
    ``lo[0] + (k + 1/2) period / n``, so that the row continues across the period's ends).
    Returns the particles and their contour links ``(next, prev)`` (local indices): each
    wall is a closed contour through the period's ends, with the solid on its left (the
    floor runs in -x, the lid in +x)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    period = float(hi[0] - lo[0])
    n = max(int(math.ceil(period / spacing - 1e-9)), 1)
    xs = lo[0] + (np.arange(n) + 0.5) * (period / n)
    floor = np.stack([xs[::-1], np.full(n, lo[1] - offset)], axis=1)
    parts = [floor]
    links = [contour_links(n, closed=True)]
    if closed_top:
        parts.append(np.stack([xs, np.full(n, hi[1] + offset)], axis=1))
        nxt, prv = contour_links(n, closed=True)
        links.append((nxt + n, prv + n))
    nxt = np.concatenate([a for a, _ in links])
    prv = np.concatenate([b for _, b in links])
    return np.concatenate(parts), (nxt, prv)


def boundary_volumes(points: np.ndarray, h: float, period: float = 0.0,
                     period_lo: float = 0.0) -> np.ndarray:
    """Akinci volumes V_k = 1 / sum_l W_kl of one solid's particles (its own only);
    ``period`` > 0: the solid is periodic in x over ``period_lo .. period_lo + period``."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    lo = points.min(axis=0) - h
    hi = points.max(axis=0) + h
    if period > 0.0:
        lo[0] = period_lo
    grid = Grid.covering(lo, hi, h, period=period)
    nb = find_neighbors(points, points, grid, h)
    sums = np.add.reduceat(nb.w, nb.start[:-1]) if len(nb.w) else np.zeros(len(points))
    return 1.0 / sums


def straight_wall_volume(spacing: float, h: float) -> float:
    """Analytic Akinci volume of a particle in an infinite straight row of ``spacing``."""
    sigma = cubic_sigma(h, 2)
    total = cubic_w(0.0, h, sigma)
    k = 1
    while k * spacing < h:
        total += 2.0 * cubic_w(k * spacing, h, sigma)
        k += 1
    return 1.0 / total


def _wall_terms(distance: float, spacing: float, h: float, hb: float, sampling: float):
    """The wall's and the fluid's share of rho / rho0 of a fluid particle at ``distance``
    from an infinite straight wall of Akinci particles (sampled every ``sampling``, kernel
    support ``hb``), in a half-lattice of fluid (spacing ``spacing``, support ``h``; rows at
    distance + k spacing), and their derivatives with the particle's distance:
    ``(wall, d wall / d distance, fluid, d fluid / d distance)``."""
    sigma, sigma_b = cubic_sigma(h, 2), cubic_sigma(hb, 2)
    vb = straight_wall_volume(sampling, hb)
    wall = dwall = 0.0
    reach = int(math.ceil(hb / sampling)) + 1
    for m in range(-reach, reach + 1):
        r = math.hypot(m * sampling, distance)
        wall += vb * cubic_w(r, hb, sigma_b)
        dwall += vb * cubic_dw(r, hb, sigma_b) * distance  # cubic_dw is W'(r) / r
    fluid = dfluid = 0.0
    reach = int(math.ceil(h / spacing)) + 1
    for m in range(-reach, reach + 1):
        for k in range(reach + 1):
            r = math.hypot(m * spacing, k * spacing)
            fluid += spacing * spacing * cubic_w(r, h, sigma)
            # the particle moves away from the wall, towards row k
            dfluid -= spacing * spacing * cubic_dw(r, h, sigma) * k * spacing
    return wall, dwall, fluid, dfluid


def wall_density(distance: float, spacing: float, h: float, hb: float | None = None,
                 sampling: float | None = None) -> float:
    """rho / rho0 of a fluid particle at ``distance`` from an infinite straight wall of
    Akinci particles, in a half-lattice of fluid (rows at distance + k spacing). The wall
    is sampled every ``sampling`` (default ``spacing``) and seen with the kernel support
    ``hb`` (default ``h``)."""
    if (hb is None or hb == h) and (sampling is None or sampling == spacing):
        # the wall of the mirrored model, summed as it always was (its depth, and so every
        # run with it, stays bit-identical)
        sigma = cubic_sigma(h, 2)
        vb = straight_wall_volume(spacing, h)
        reach = int(math.ceil(h / spacing)) + 1
        total = 0.0
        for m in range(-reach, reach + 1):
            x = m * spacing
            total += vb * cubic_w(math.hypot(x, distance), h, sigma)
            for k in range(reach + 1):
                total += spacing * spacing * cubic_w(math.hypot(x, k * spacing), h, sigma)
        return total
    wall, _, fluid, _ = _wall_terms(distance, spacing, h, hb, sampling)
    return wall + fluid


@functools.lru_cache(maxsize=256)  # a pure function of floats, asked for every step
def wall_rest_distance(spacing: float, h: float, hb: float | None = None,
                       sampling: float | None = None) -> float:
    """Distance from a straight Akinci wall at which the first fluid row has rest density
    (bisection on :func:`wall_density`)."""
    a, b = 0.5 * spacing, 2.0 * spacing
    for _ in range(60):
        m = 0.5 * (a + b)
        if wall_density(m, spacing, h, hb, sampling) > 1.0:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def wall_push_ratio(spacing: float, h: float, hb: float, sampling: float,
                    mirror: float = 1.0) -> float:
    """How hard a straight wall pushes the first fluid row at uniform pressure, against
    what a mirrored fluid would: ``mirror |d wall / d distance| / (2 d fluid / d
    distance)`` at :func:`wall_rest_distance`. The symmetric pressure force on a row-0
    particle at uniform kappa is ``-kappa (2 grad rho_fluid + mirror grad rho_wall)``;
    it vanishes, as it does for a particle inside the fluid, where this ratio is 1."""
    d = wall_rest_distance(spacing, h, hb, sampling)
    _, dwall, _, dfluid = _wall_terms(d, spacing, h, hb, sampling)
    return mirror * abs(dwall) / (2.0 * dfluid)


@functools.lru_cache(maxsize=64)
def balanced_wall_support(spacing: float, h: float, sampling: float) -> float:
    """The boundary kernel support ``hb`` at which a straight wall of Akinci particles with
    Akinci's own pressure force (eq. 9, ``mirror = 1``) pushes the first fluid row as a
    mirrored fluid would (:func:`wall_push_ratio` = 1; bisection, the ratio falls as
    ``hb`` grows). With the fluid's own support (``hb = h = 2 dx``) eq. 9 pushes with 0.57
    of it, which is why the first row must then carry 1.6 times its pressure."""
    a, b = spacing, h
    for _ in range(60):
        m = 0.5 * (a + b)
        if wall_push_ratio(spacing, h, m, sampling) > 1.0:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


PHASES = 64  # wall_viscosity_ratio: positions of the fluid particle along the wall


@functools.lru_cache(maxsize=64)
def wall_viscosity_ratio(spacing: float, h: float, hb: float, sampling: float, depth: float,
                         model: str = "monaghan") -> float:
    """The factor on a straight wall's viscous term (``Fluid.boundary_viscosity``) that
    makes it hold a linear shear flow through zero at the wall's true surface, as the fluid
    continued through the wall would.

    The flow is ``u = gamma y``, ``y`` the height above the true surface, which lies
    ``depth`` in front of the wall's particles (sampled every ``sampling``, support ``hb``).
    The first fluid row rests at :func:`wall_rest_distance` ``D`` from them, ``d1 = D -
    depth`` above the surface, in a half-lattice of fluid (spacing ``spacing``, support
    ``h``). In the fluid continued through the wall that flow is steady: the rows above
    row 0 pull it forward exactly as the rows below would hold it back. A single layer at
    rest must hold it back as hard, and the factor is the rows above's pull over the
    layer's hold, for the SPH Laplacian ``model`` (``Fluid.viscosity_model``):

    * ``"monaghan"``: ``8 nu sum_j V (v_ij . x_ij) / (r^2 + eps) gradW_ij``;
    * ``"morris"``: ``2 nu sum_j V (x_ij . gradW_ij) / (r^2 + eps) v_ij``;

    ``eps = 0.01 h^2``, as in :func:`sph_gym.fluid.non_pressure_acceleration`. With the
    mirrored wall (1.11 dx from its layer to the first row, near the edge of its particles'
    kernel) the factor is 2.00 (Monaghan's) and 1.96 (Morris'); with the ``"akinci"``
    wall's short kernel 0.68 and 0.67."""
    d = wall_rest_distance(spacing, h, hb, sampling)
    d1 = d - depth
    if d1 <= 0.0:
        raise ValueError(f"the wall's true surface ({depth:g} m in front of its particles) "
                         f"lies at or above the fluid's first row ({d:g} m from them)")
    sigma, sigma_b = cubic_sigma(h, 2), cubic_sigma(hb, 2)
    eps = 0.01 * h * h
    morris = model == "morris"
    pull = 0.0  # the rows above row 0 (k >= 1) on a row-0 particle, per unit gamma
    reach = int(math.ceil(h / spacing)) + 1
    for m in range(-reach, reach + 1):
        for k in range(1, reach + 1):
            x, y = m * spacing, k * spacing
            r2 = x * x + y * y
            dw = cubic_dw(math.sqrt(r2), h, sigma)  # W'(r) / r
            # v_ij = (-gamma y, 0), x_ij = (-x, -y)
            if morris:
                pull -= 2.0 * spacing * spacing * r2 * dw / (r2 + eps) * y
            else:
                pull -= 8.0 * spacing * spacing * y * x * x * dw / (r2 + eps)
    vb = straight_wall_volume(sampling, hb)
    # the layer at rest on a row-0 particle moving at gamma d1, per unit gamma, averaged
    # over where the particle lies between two of the layer's particles (a wall's sampling
    # is not the fluid's lattice: a tank's walls are sampled at most, not exactly, every
    # spacing): the mirrored wall's hold varies by +-8 % with it (Monaghan's)
    hold = 0.0
    reach = int(math.ceil(hb / sampling)) + 1
    for phase in range(PHASES):
        for m in range(-reach, reach + 1):
            x = (m + phase / PHASES) * sampling
            r2 = x * x + d * d
            dw = cubic_dw(math.sqrt(r2), hb, sigma_b)
            # v_ik = (gamma d1, 0), x_ik = (-x, d)
            if morris:
                hold += 2.0 * vb * r2 * dw / (r2 + eps) * d1
            else:
                hold += 8.0 * vb * d1 * x * x * dw / (r2 + eps)
    return -pull * PHASES / hold
