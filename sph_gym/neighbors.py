"""Neighbour search on a uniform grid with a counting sort.

The grid has cells of side ``h`` (the kernel support), so every neighbour of a point
lies in the 3 x 3 block of cells around it. Points are binned with a counting sort
(O(N), stable: within a cell, points keep their index order, so neighbour order and
every sum over neighbours is deterministic).

A grid may be periodic in x (a tank without side walls, ``Tank.periodic``): its
``period`` is the tank's width, its cells tile that width exactly (a little wider than
``h``), the block of a point in the first or last column of cells takes in the column at
the other end as well, and every separation is the nearest image, :func:`separation`
(compiled once with the period and once without: :func:`period_arg`).

The traversal of the 3 x 3 block is written once, in :func:`_visit`. It is used by a
counting pass and a filling pass that build a compressed (CSR) neighbour list holding,
for each pair, the index of the neighbour, the kernel value ``W_ij`` and its gradient
``grad W_ij`` (with respect to the query point). Every physics pass then loops over
these lists: the pressure solvers' many iterations reuse the kernel values instead of
recomputing them. The block itself is :func:`block_of`, which the search for fluid too
close to a solid (sph_gym.coupling.keep_fluid_out) walks too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from .jit import kernel
from .kernels import cubic_sigma, cubic_w_dw


@dataclass
class Grid:
    """A uniform grid over a rectangle ``lo .. lo + cell * shape``; cells of side ``cell``.
    ``period`` > 0: periodic in x, ``period = cell * shape[0]`` (0: not periodic; the
    compiled passes take it as :func:`period_arg`)."""

    lo: np.ndarray  # (2,)
    cell: float
    shape: tuple[int, int]
    period: float = 0.0

    @classmethod
    def covering(cls, lo, hi, cell: float, period: float = 0.0) -> Grid:
        """Cells of side at least ``cell`` over ``lo .. hi``; with ``period`` > 0 the x
        extent is ``lo[0] .. lo[0] + period``, tiled by whole cells (at least
        PERIODIC_MIN_CELLS of them, so that a block's three columns are distinct)."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        if cell <= 0.0:
            raise ValueError(f"grid cell size must be positive, got {cell}")
        if period > 0.0:
            nx = int(math.floor(period / cell * (1.0 + 1e-12)))
            if nx < PERIODIC_MIN_CELLS:
                raise ValueError(f"a periodic grid's period ({period:g}) must be at least "
                                 f"{PERIODIC_MIN_CELLS} cells of {cell:g}")
            cell = period / nx
            ny = max(int(math.ceil((hi[1] - lo[1]) / cell)), 1)
            return cls(lo=lo, cell=float(cell), shape=(nx, ny), period=float(period))
        n = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        return cls(lo=lo, cell=float(cell), shape=(int(n[0]), int(n[1])))


PERIODIC_MIN_CELLS = 3


def period_arg(period: float):
    """A period as the compiled passes take it: the float, or None where there is none
    (period 0). The passes are compiled for each: with None, :func:`separation` is a plain
    difference and :func:`wrap_column` -1, so a scene that is not periodic runs the code
    it ran before periodic tanks, at its speed."""
    return float(period) if period > 0.0 else None


def _nearest_image(d, period):
    """The nearest image of a separation ``d`` along an axis of period ``period``."""
    if d > 0.5 * period:
        d -= period
    elif d < -0.5 * period:
        d += period
    return d


def _end_column(cx, nx):
    """The column at the other end of a periodic grid next to column ``cx`` (-1: none)."""
    if cx == 0:
        return nx - 1
    if cx == nx - 1:
        return 0
    return -1


_nearest_image_c = njit(cache=True)(_nearest_image)
_end_column_c = njit(cache=True)(_end_column)


def separation(a, b, period):
    """``a - b``, or along a periodic axis (``period`` not None) its nearest image: the
    one separation every pass uses, so that all of them see the same pair geometry.
    Compiled code gets a build for the period's type (:func:`_separation`); from Python,
    ``a`` and ``b`` may be arrays (the same arithmetic, element by element)."""
    d = np.asarray(a, dtype=np.float64) - b
    if period is None:
        return d
    return np.where(d > 0.5 * period, d - period, np.where(d < -0.5 * period, d + period, d))


def wrap_column(cx, nx, period):
    """The column of cells that a periodic grid's block around column ``cx`` takes in
    from the other end (-1: none, and always without a period). Compiled code gets a
    build for the period's type."""
    return -1 if period is None else _end_column(cx, nx)


def _no_period(period) -> bool:
    return isinstance(period, (types.NoneType, types.Omitted))


@overload(separation)
def _separation(a, b, period):
    if _no_period(period):
        return lambda a, b, period: a - b
    return lambda a, b, period: _nearest_image_c(a - b, period)


@overload(wrap_column)
def _wrap_column(cx, nx, period):
    if _no_period(period):
        return lambda cx, nx, period: -1
    return lambda cx, nx, period: _end_column_c(cx, nx)


@dataclass
class NeighborList:
    """CSR neighbour list: neighbours of query ``i`` are ``idx[start[i]:start[i+1]]``."""

    start: np.ndarray  # (Nq + 1,) int64
    idx: np.ndarray  # (nnz,) int32, index into the source points
    w: np.ndarray  # (nnz,) W_ij
    gw: np.ndarray  # (nnz, 2) grad_i W_ij


def _wrapped_offset(u, period):
    """``u`` brought into ``[0, period)``."""
    if u < 0.0 or u >= period:
        u -= period * math.floor(u / period)
    return u


_wrapped_offset_c = njit(cache=True)(_wrapped_offset)


def offset_in_period(u, period):
    """An x offset from the grid's left edge, brought into the period where there is one
    (compiled code gets a build for the period's type): a solid's particles may lie past
    a periodic grid's ends, and are binned where their image inside lies."""
    return u if period is None else _wrapped_offset(u, period)


@overload(offset_in_period)
def _offset_in_period(u, period):
    if _no_period(period):
        return lambda u, period: u
    return lambda u, period: _wrapped_offset_c(u, period)


@njit(cache=True)
def _cell_of(x, y, lox, loy, inv_cell, nx, ny, period):
    cx = int(math.floor(offset_in_period(x - lox, period) * inv_cell))
    cy = int(math.floor((y - loy) * inv_cell))
    cx = min(max(cx, 0), nx - 1)
    cy = min(max(cy, 0), ny - 1)
    return cx, cy


@njit(cache=True, inline="always")
def block_of(x, y, lox, loy, inv_cell, nx, ny, period):
    """The 3 x 3 block of cells around the point (x, y), as the grid rows ``gy0 <= gy <
    gy1`` and, in each, the cells ``c0 <= cx < c1``: the points of a row's cells are the
    sorted positions ``cell_start[gy * nx + c0] : cell_start[gy * nx + c1]``; and ``cw``,
    the column a periodic grid adds from its other end (:func:`wrap_column`, -1: none),
    whose points in a row are ``cell_start[gy * nx + cw] : cell_start[gy * nx + cw + 1]``.
    Use :func:`block_run` to walk them."""
    cx, cy = _cell_of(x, y, lox, loy, inv_cell, nx, ny, period)
    return (max(cy - 1, 0), min(cy + 2, ny), max(cx - 1, 0), min(cx + 2, nx),
            wrap_column(cx, nx, period))


@njit(cache=True, inline="always")
def block_run(cell_start, row, c0, c1, cw, part):
    """The sorted positions of part ``part`` (0: the cells ``c0 .. c1``, 1: the wrapped
    column ``cw``) of a block's row ``row`` (= gy * nx): ``(first, end)``, empty where
    there is no such part."""
    if part == 0:
        return cell_start[row + c0], cell_start[row + c1]
    if cw < 0:
        return 0, 0
    return cell_start[row + cw], cell_start[row + cw + 1]


@njit(cache=True)
def sorted_points(xs, order):
    """The points ``xs`` in cell order: ``out[s] = xs[order[s]]`` (see counting_sort)."""
    out = np.empty((order.shape[0], 2))
    sorted_points_into(xs, order, out)
    return out


@njit(cache=True)
def sorted_points_into(xs, order, out):
    """:func:`sorted_points` into ``out`` (at least as many rows as ``order``)."""
    for s in range(order.shape[0]):
        out[s, 0] = xs[order[s], 0]
        out[s, 1] = xs[order[s], 1]


@njit(cache=True)
def counting_sort(xs, lox, loy, inv_cell, nx, ny, period):
    """Bin points into cells. Returns ``(cell_start, order)``: the points of cell ``c``
    (row-major, ``c = cy * nx + cx``) are ``order[cell_start[c]:cell_start[c+1]]``."""
    n = xs.shape[0]
    cell_of = np.empty(n, dtype=np.int64)
    counts = np.empty(nx * ny + 1, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    counting_sort_into(xs, lox, loy, inv_cell, nx, ny, period, cell_of, counts, order)
    return counts, order


@njit(cache=True)
def counting_sort_into(xs, lox, loy, inv_cell, nx, ny, period, cell_of, counts, order):
    """:func:`counting_sort` into given arrays (a step's workspace, :func:`neighbor_work`):
    ``cell_of`` and ``order`` of ``len(xs)``, ``counts`` of ``nx * ny + 1`` (int64).
    ``counts`` ends as ``cell_start``."""
    n = xs.shape[0]
    ncell = nx * ny
    counts[:] = 0
    for i in range(n):
        cx, cy = _cell_of(xs[i, 0], xs[i, 1], lox, loy, inv_cell, nx, ny, period)
        c = cy * nx + cx
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    # counts[c] is the cursor of cell c while the points are placed; it ends at the start
    # of cell c + 1, and the shift afterwards makes it the start of cell c again
    for i in range(n):
        c = cell_of[i]
        order[counts[c]] = i
        counts[c] += 1
    for c in range(ncell, 0, -1):
        counts[c] = counts[c - 1]
    counts[0] = 0


# accepted neighbours remembered per query by the first traversal (int32: 128 bytes per
# query, scratch that the compiled step's two lists share in their workspaces); a query
# with more (none in a 2D fluid at
# h = 2 dx, which has about 13, up to ~20 compressed) is traversed again by the second
SLOTS = 32


@njit(cache=True, inline="always")
def _visit(i, xq, sorted_xs, cell_start, order, lox, loy, inv_cell, nx, ny, period, h,
           sigma, out, idx, w, gw, slots):
    """The one neighbour traversal: visit every source point within ``h`` of query ``i``.

    ``sorted_xs`` holds the source positions in cell order (``sorted_xs[s] =
    xs[order[s]]``): the three cells of a row of the 3 x 3 block are consecutive in that
    order, so the block is three contiguous runs of positions, read in sequence. Visiting
    cells and points in that order is the order of the row-major cells, so the neighbour
    order does not depend on how the block is walked. A periodic grid's wrapped column
    (:func:`block_of`) comes after a row's own cells.

    With ``out < 0`` it counts, and notes the slot ``s`` of each accepted point in
    ``slots`` (up to its length). The loop has no branch on the distance: the slot is
    written every time and the count grows by the comparison's 0 or 1 (about two in
    three candidates are rejected, at random, which a branch mispredicts). With
    ``out >= 0`` it writes the pair data from position ``out``. Returns the number of
    neighbours."""
    xi = xq[i, 0]
    yi = xq[i, 1]
    gy0, gy1, c0, c1, cw = block_of(xi, yi, lox, loy, inv_cell, nx, ny, period)
    h2 = h * h
    inv_h = 1.0 / h
    cap = slots.shape[0]
    k = 0
    for gy in range(gy0, gy1):
        row = gy * nx
        for part in range(2):
            first, end = block_run(cell_start, row, c0, c1, cw, part)
            for s in range(first, end):
                dx = separation(xi, sorted_xs[s, 0], period)
                dy = yi - sorted_xs[s, 1]
                r2 = dx * dx + dy * dy
                if out < 0:
                    if k < cap:
                        slots[k] = s
                    k += 1 if r2 < h2 else 0
                elif r2 < h2:
                    _write(out + k, s, dx, dy, r2, inv_h, sigma, order, idx, w, gw)
                    k += 1
    return k


@njit(cache=True, inline="always")
def _write(p, s, dx, dy, r2, inv_h, sigma, order, idx, w, gw):
    wk, f = cubic_w_dw(r2, inv_h, sigma)
    idx[p] = order[s]
    w[p] = wk
    gw[p, 0] = dx * f
    gw[p, 1] = dy * f


@kernel(parallel=False)
def _build(xq, xs, cell_start, order, lox, loy, inv_cell, nx, ny, period, h):
    """:func:`_build_into` with arrays of its own: ``(start, idx, w, gw)``."""
    nq = xq.shape[0]
    return _build_into(xq, xs, cell_start, order, lox, loy, inv_cell, nx, ny, period, h,
                       np.empty((xs.shape[0], 2)), np.empty(nq + 1, dtype=np.int64),
                       np.empty((nq, SLOTS), dtype=np.int32), np.empty(0, dtype=np.int32),
                       np.empty(0), np.empty((0, 2)))


@kernel()
def _build_into(xq, xs, cell_start, order, lox, loy, inv_cell, nx, ny, period, h, sorted_xs,
                count, slots, idx, w, gw):
    """Two passes over the queries: count (and note the accepted slots), then write the
    pairs of each query from the slots, or by a second traversal if it had more than
    SLOTS neighbours. ``sorted_xs`` (a row per source), ``count`` (``nq + 1``), ``slots``
    (``nq x SLOTS``) and the pair arrays ``idx``, ``w``, ``gw`` are a workspace
    (:func:`neighbor_work`) kept from step to step: a step that allocates its lists anew
    pays for the fresh pages. Returns ``(count, idx, w, gw)`` cut to the pairs found:
    views of the workspace, or new arrays if it holds fewer pairs than were found
    (``count[nq]``)."""
    sigma = cubic_sigma(h, 2)
    inv_h = 1.0 / h
    nq = xq.shape[0]
    sorted_points_into(xs, order, sorted_xs)
    count[0] = 0
    no_i = np.empty(0, dtype=np.int32)
    no_w = np.empty(0, dtype=np.float64)
    no_g = np.empty((0, 2), dtype=np.float64)
    for i in prange(nq):
        count[i + 1] = _visit(i, xq, sorted_xs, cell_start, order, lox, loy, inv_cell, nx, ny,
                              period, h, sigma, -1, no_i, no_w, no_g, slots[i])
    for i in range(nq):
        count[i + 1] += count[i]
    nnz = count[nq]
    if nnz > idx.shape[0]:
        idx = np.empty(nnz, dtype=np.int32)
        w = np.empty(nnz, dtype=np.float64)
        gw = np.empty((nnz, 2), dtype=np.float64)
    else:
        idx = idx[:nnz]
        w = w[:nnz]
        gw = gw[:nnz]
    for i in prange(nq):
        k = count[i + 1] - count[i]
        if k > SLOTS:
            _visit(i, xq, sorted_xs, cell_start, order, lox, loy, inv_cell, nx, ny, period, h,
                   sigma, count[i], idx, w, gw, slots[i])
            continue
        xi = xq[i, 0]
        yi = xq[i, 1]
        for m in range(k):
            s = slots[i, m]
            dx = separation(xi, sorted_xs[s, 0], period)
            dy = yi - sorted_xs[s, 1]
            _write(count[i] + m, s, dx, dy, dx * dx + dy * dy, inv_h, sigma, order, idx, w, gw)
    return count, idx, w, gw


# pairs a fresh workspace holds per query: a 2D fluid at h = 2 dx has about 13 fluid
# neighbours; next to walls a fluid particle has a few boundary ones, in the bulk none.
# A step that finds more pairs allocates its lists anew, and the simulation then grows
# the workspace (Simulation._grow_work)
WORK_FLUID_PAIRS = 16
WORK_BOUNDARY_PAIRS = 2
WORK_GROWTH = 1.25


def neighbor_work(n_queries: int, n_sources: int, grid: Grid, pairs: int,
                  slots: np.ndarray | None = None) -> tuple:
    """A workspace for one neighbour list of the compiled step (counting_sort_into and
    _build_into): ``(cell_of, counts, order, sorted_xs, count, slots, idx, w, gw)``,
    with room for ``pairs`` pairs. ``slots`` is scratch within one build: lists built one
    after the other with the same queries may share it (pass another workspace's)."""
    if slots is None:
        slots = np.empty((n_queries, SLOTS), dtype=np.int32)
    return (np.empty(n_sources, dtype=np.int64),
            np.zeros(grid.shape[0] * grid.shape[1] + 1, dtype=np.int64),
            np.empty(n_sources, dtype=np.int64), np.empty((n_sources, 2)),
            np.zeros(n_queries + 1, dtype=np.int64), slots, np.empty(pairs, dtype=np.int32),
            np.empty(pairs), np.empty((pairs, 2)))


def work_pairs_needed(work: tuple) -> int | None:
    """The pairs the last build into ``work`` found, if more than it holds (else None):
    the size to grow it to, with a margin, is ``WORK_GROWTH`` times that."""
    found = int(work[4][-1])
    return found if found > work[6].shape[0] else None


def find_neighbors(queries: np.ndarray, sources: np.ndarray, grid: Grid, h: float,
                   binned=None) -> NeighborList:
    """All sources within distance ``h`` (strictly) of each query, with W and grad W.

    ``binned`` is an optional ``(cell_start, order)`` from :func:`bin_points` for
    ``sources``, so that several queries can reuse one sort."""
    if binned is None:
        binned = bin_points(sources, grid)
    cell_start, order = binned
    start, idx, w, gw = _build(queries, sources, cell_start, order, grid.lo[0], grid.lo[1],
                               1.0 / grid.cell, grid.shape[0], grid.shape[1],
                               period_arg(grid.period), h)
    return NeighborList(start=start, idx=idx, w=w, gw=gw)


def bin_points(points: np.ndarray, grid: Grid):
    """Counting sort of ``points`` into ``grid``: ``(cell_start, order)``."""
    return counting_sort(points, grid.lo[0], grid.lo[1], 1.0 / grid.cell,
                         grid.shape[0], grid.shape[1], period_arg(grid.period))


def brute_force_neighbors(queries: np.ndarray, sources: np.ndarray, h: float,
                          period: float = 0.0) -> list[set]:
    """Reference O(N^2) neighbour sets, for tests (``period`` > 0: nearest images in x)."""
    d = queries[:, None, :] - sources[None, :, :]
    d[..., 0] = separation(queries[:, None, 0], sources[None, :, 0], period_arg(period))
    d2 = np.sum(d**2, axis=-1)
    return [set(np.nonzero(row < h * h)[0].tolist()) for row in d2]
