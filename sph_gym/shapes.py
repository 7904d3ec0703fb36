"""Solid shapes in 2D: box, circle, convex or concave polygon.

A shape knows its outline, how to sample it with one layer of boundary particles
(see :mod:`sph_gym.boundary` for where the layer sits), whether points lie inside it,
and its area, centroid and second moment of area (for rigid bodies' mass and inertia).
A sample is one closed contour in counter-clockwise order (a single particle for a shape
thinner than the layer's depth): the contacts read the surface from that order
(:func:`sph_gym.boundary.contour_links`).
Shapes are given in world coordinates (static solids) or body coordinates (rigid bodies).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .boundary import box_vertices, offset_polygon, polygon_area, sample_circle, sample_polyline


def _is_text(value) -> bool:
    """A string (or bool), alone or inside a list of numbers: numpy would convert "1"
    silently."""
    if isinstance(value, (str, bytes, bool)):
        return True
    return isinstance(value, (list, tuple)) and any(_is_text(v) for v in value)


def _real(value, name: str) -> float:
    """``value`` as a float; a string or bool is refused rather than converted."""
    if _is_text(value):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def _vec2(value, name: str) -> np.ndarray:
    if _is_text(value):
        raise ValueError(f"{name} must be two numbers [x, y], got {value!r}")
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be two finite numbers [x, y], got {value!r}")
    return a


@dataclass
class Box:
    """Rectangle of ``size = (width, height)`` centred on ``center``, rotated by ``angle``
    (radians, counter-clockwise)."""

    center: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float] = (1.0, 1.0)
    angle: float = 0.0

    def __post_init__(self):
        self.center = _vec2(self.center, "box center")
        self.size = _vec2(self.size, "box size")
        if np.any(self.size <= 0):
            raise ValueError(f"box size must be positive, got {self.size.tolist()}")
        self.angle = _real(self.angle, "box angle")

    def vertices(self) -> np.ndarray:
        return box_vertices(self.center, self.size, self.angle)

    def as_polygon(self) -> Polygon:
        return Polygon(self.vertices())

    def sample(self, spacing: float, offset: float) -> np.ndarray:
        return self.as_polygon().sample(spacing, offset)

    def contains(self, points, margin: float = 0.0) -> np.ndarray:
        return self.as_polygon().contains(points, margin)

    def mass_properties(self):
        return self.as_polygon().mass_properties()

    def outline(self) -> np.ndarray:
        return self.vertices()


@dataclass
class Circle:
    """Disk of ``radius`` centred on ``center``."""

    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.5

    def __post_init__(self):
        self.center = _vec2(self.center, "circle center")
        self.radius = _real(self.radius, "circle radius")
        if not self.radius > 0:
            raise ValueError(f"circle radius must be positive, got {self.radius}")

    def sample(self, spacing: float, offset: float) -> np.ndarray:
        r = self.radius - offset
        if r <= 0.25 * spacing:
            return self.center[None, :].copy()
        return sample_circle(self.center, r, spacing)

    def contains(self, points, margin: float = 0.0) -> np.ndarray:
        d = np.hypot(*(np.asarray(points) - self.center).T)
        return d < self.radius + margin

    def mass_properties(self):
        """(area, centroid, polar second moment of area about the centroid)."""
        area = math.pi * self.radius**2
        return area, self.center.copy(), 0.5 * area * self.radius**2

    def outline(self, n: int = 48) -> np.ndarray:
        a = 2.0 * math.pi * np.arange(n) / n
        return self.center + self.radius * np.stack([np.cos(a), np.sin(a)], axis=1)


@dataclass
class Polygon:
    """Simple closed polygon (either orientation; stored counter-clockwise)."""

    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self):
        if _is_text(self.vertices):
            raise ValueError(f"polygon vertices must be [x, y] pairs of numbers, got "
                             f"{self.vertices!r}")
        v = np.asarray(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise ValueError("polygon vertices must be a list of at least 3 finite [x, y] "
                             f"pairs, got shape {v.shape}")
        area = polygon_area(v)
        if abs(area) < 1e-14:
            raise ValueError("polygon has zero area (collinear or repeated vertices)")
        self.vertices = v if area > 0 else v[::-1].copy()

    def sample(self, spacing: float, offset: float) -> np.ndarray:
        inner = offset_polygon(self.vertices, -offset)  # mitre joins
        if polygon_area(inner) > 0 and np.all(_point_in_polygon(inner, self.vertices)):
            return sample_polyline(inner, spacing, closed=True)
        # The mitred outline collapsed (its area turned negative) or, past a sharp corner,
        # left the polygon: a sliver's reached ten times its size, under the fluid. Then
        # the outline's samples, each moved ``offset`` inward along its edge's normal,
        # where that leaves them inside; and for a polygon thinner than twice the offset,
        # where none is left, one particle at the centroid.
        shifted = _shifted_outline(self.vertices, spacing, offset)
        if len(shifted) >= 3:
            return shifted
        return self.mass_properties()[1][None, :]

    def contains(self, points, margin: float = 0.0) -> np.ndarray:
        pts = np.asarray(points, dtype=np.float64)
        inside = _point_in_polygon(pts, self.vertices)
        if margin > 0:
            inside |= _distance_to_polyline(pts, self.vertices) < margin
        return inside

    def mass_properties(self):
        """(area, centroid, polar second moment of area about the centroid)."""
        v = self.vertices
        x0, y0 = v[:, 0], v[:, 1]
        x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
        cross = x0 * y1 - x1 * y0
        area = 0.5 * cross.sum()
        cx = ((x0 + x1) * cross).sum() / (6.0 * area)
        cy = ((y0 + y1) * cross).sum() / (6.0 * area)
        # second moments about the origin, then shifted to the centroid
        ixx = ((y0**2 + y0 * y1 + y1**2) * cross).sum() / 12.0
        iyy = ((x0**2 + x0 * x1 + x1**2) * cross).sum() / 12.0
        polar = ixx + iyy - area * (cx**2 + cy**2)
        return float(area), np.array([cx, cy]), float(polar)

    def outline(self) -> np.ndarray:
        return self.vertices.copy()


def polygon_problem(vertices) -> str | None:
    """Why the closed polygon ``vertices`` (n, 2) is not simple: a point repeated (twice in
    a row, or as the first and the last vertex) or two edges that meet other than
    neighbours at their shared corner; None if it is simple. O(n^2)."""
    v = np.asarray(vertices, dtype=np.float64)
    w = np.roll(v, -1, axis=0)  # edge i runs from v[i] to w[i]
    repeated = np.all(v == w, axis=1)
    if np.any(repeated):
        return f"the point {_point(v[np.argmax(repeated)])} is repeated"
    d = w - v
    lo, hi = np.minimum(v, w), np.maximum(v, w)
    n = len(v)
    for i in range(n - 2):
        j = np.arange(i + 2, n if i > 0 else n - 1)  # the edges that are not i's neighbours
        # each edge's ends on either side of (or on) the other edge's line, and their
        # bounding boxes overlapping (which decides for collinear edges)
        ends_j = np.sign(_cross(d[i], v[j] - v[i])) * np.sign(_cross(d[i], w[j] - v[i]))
        ends_i = np.sign(_cross(d[j], v[i] - v[j])) * np.sign(_cross(d[j], w[i] - v[j]))
        boxes = np.all((lo[j] <= hi[i]) & (lo[i] <= hi[j]), axis=1)
        meet = (ends_j <= 0) & (ends_i <= 0) & boxes
        if np.any(meet):
            k = j[np.argmax(meet)]
            return (f"the edges {_point(v[i])}-{_point(w[i])} and {_point(v[k])}-"
                    f"{_point(w[k])} cross or touch")
    return None


def _cross(a, b):
    """z of the cross product of 2D vectors (along the last axis)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _point(p) -> str:
    return f"[{float(p[0]):g}, {float(p[1]):g}]"


def _shifted_outline(v: np.ndarray, spacing: float, offset: float) -> np.ndarray:
    """A counter-clockwise polygon's outline sampled at most ``spacing`` apart, each sample
    moved ``offset`` inward along its edge's normal; the samples that end up less than
    ``offset / 2`` inside the polygon (across a thin part) are left out. In outline
    order."""
    pts = []
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        length = float(np.hypot(*(b - a)))
        if length == 0.0:
            continue
        inward = np.array([a[1] - b[1], b[0] - a[0]]) / length  # left of a -> b
        n = max(int(math.ceil(length / spacing - 1e-9)), 1)
        t = np.arange(n)[:, None] / n
        pts.append(a + t * (b - a) + offset * inward)
    x = np.concatenate(pts, axis=0)
    keep = _point_in_polygon(x, v) & (_distance_to_polyline(x, v) >= 0.5 * offset)
    return x[keep]


def _point_in_polygon(pts: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Even-odd rule, vectorised over points."""
    x, y = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = v[:, 0][None, :], v[:, 1][None, :]
    x1, y1 = np.roll(v[:, 0], -1)[None, :], np.roll(v[:, 1], -1)[None, :]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.sum(crosses & (x < xi), axis=1) % 2 == 1


def _distance_to_polyline(pts: np.ndarray, v: np.ndarray) -> np.ndarray:
    a = v[None, :, :]
    b = np.roll(v, -1, axis=0)[None, :, :]
    p = pts[:, None, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    d = p - (a + t[..., None] * ab)
    return np.sqrt(np.min(np.sum(d * d, axis=-1), axis=1))


SHAPES = {"box": Box, "circle": Circle, "polygon": Polygon}


def outline_points(shape, step: float) -> np.ndarray:
    """Points along a shape's outline, at most ``step`` apart (its vertices included)."""
    return sample_polyline(shape.outline(), step, closed=True)


def depth_inside(shape, points) -> np.ndarray:
    """How far each point lies inside ``shape``: the distance to its outline for a point
    inside, 0 for a point outside."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if isinstance(shape, Circle):
        return np.maximum(shape.radius - np.hypot(*(pts - shape.center).T), 0.0)
    v = shape.vertices() if isinstance(shape, Box) else shape.vertices
    return np.where(_point_in_polygon(pts, v), _distance_to_polyline(pts, v), 0.0)


def overlap(a_parts, b_parts, step: float, shift=(0.0, 0.0)) -> float:
    """How deep two sets of shapes (a body's parts, a solid) reach into each other: the
    largest depth of a point of either's outlines inside the other (0 if they are apart or
    only touch; outlines sampled ``step`` apart). ``shift``: ``b_parts`` moved by this
    vector (an image of them across a periodic tank's ends)."""
    s = np.asarray(shift, dtype=np.float64)
    deepest = 0.0
    # a point p of a lies in b + s where p - s lies in b; a point q + s of b + s in a
    for a, b, move in ((a_parts, b_parts, -s), (b_parts, a_parts, s)):
        for part in a:
            pts = outline_points(part, step) + move
            for other in b:
                deepest = max(deepest, float(np.max(depth_inside(other, pts))))
    return deepest


def area_below(vertices, level: float) -> float:
    """Area of the part of a closed polygon below the horizontal line y = ``level``
    (Sutherland-Hodgman clip against a half-plane), e.g. a floating body's displaced area."""
    v = np.asarray(vertices, dtype=np.float64)
    out = []
    n = len(v)
    for i in range(n):
        p, q = v[i], v[(i + 1) % n]
        p_in, q_in = p[1] <= level, q[1] <= level
        if p_in:
            out.append(p)
        if p_in != q_in:
            t = (level - p[1]) / (q[1] - p[1])
            out.append(p + t * (q - p))
    if len(out) < 3:
        return 0.0
    from .boundary import polygon_area

    return abs(polygon_area(np.array(out)))
