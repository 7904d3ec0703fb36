"""Physics tests: kernel, neighbour search and boundary volumes against exact references;
hydrostatic tanks against p = rho0 g (H - y); the dam break against Martin & Moyce (1952);
determinism and save/restore, bit for bit.

Tolerances are those of the validation issue (see docs/validation.md) and are written out
here, not imported, so that changing a constant in :mod:`sph_gym.validation` cannot loosen
a test. The resolutions are those of ``python -m sph_gym validate --quick``
(:data:`sph_gym.validation.QUICK`); the full resolutions run under ``-m slow``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sph_gym import Box, Circle, Fluid, FluidBlock, Scene, Simulation, Solver, Tank
from sph_gym.boundary import (
    boundary_volumes,
    sample_polyline,
    straight_wall_volume,
    wall_density,
    wall_push_ratio,
)
from sph_gym.kernels import kernel_grad, kernel_w
from sph_gym.neighbors import Grid, bin_points, brute_force_neighbors, find_neighbors
from sph_gym.rigid import Body, Oscillation
from sph_gym.scene import BOUNDARY_MODELS, solver_defaults
from sph_gym.validation import (
    FULL,
    QUICK,
    VORTEX_KEEP_TOL,
    WAVE_PERIOD_TOL,
    bessel_k1,
    cell_vortex,
    dam_break,
    ellipse_axes,
    elliptical_drop,
    free_slip,
    hydrostatic,
    no_slip,
    oscillating_cylinder,
    standing_wave,
    torricelli,
    wall_volume,
)

G = 9.81


# ---------------------------------------------------------------------------- kernels
@pytest.mark.parametrize("h", [0.05, 1.0])
def test_kernel_integrates_to_one_2d(h):
    n = 800  # midpoint rule on a fine grid over the support square
    c = (np.arange(n) + 0.5) / n * 2 * h - h
    X, Y = np.meshgrid(c, c)
    integral = kernel_w(np.hypot(X, Y), h).sum() * (2 * h / n) ** 2
    assert integral == pytest.approx(1.0, abs=1e-4)


def test_kernel_integrates_to_one_3d():
    h = 1.0
    r = (np.arange(200000) + 0.5) / 200000 * h
    integral = np.sum(4 * np.pi * r**2 * kernel_w(r, h, dim=3)) * (h / 200000)
    assert integral == pytest.approx(1.0, abs=1e-6)


def test_kernel_gradient_antisymmetric_and_matches_finite_differences():
    h = 0.1
    d = np.random.default_rng(1).uniform(-h, h, (500, 2))
    g = kernel_grad(d, h)
    assert np.array_equal(g, -kernel_grad(-d, h))
    eps = 1e-7
    fd = np.stack([(kernel_w(np.hypot(d[:, 0] + eps, d[:, 1]), h)
                    - kernel_w(np.hypot(d[:, 0] - eps, d[:, 1]), h)) / (2 * eps),
                   (kernel_w(np.hypot(d[:, 0], d[:, 1] + eps), h)
                    - kernel_w(np.hypot(d[:, 0], d[:, 1] - eps), h)) / (2 * eps)], axis=1)
    scale = np.abs(g).max()
    assert np.max(np.abs(g - fd)) < 1e-6 * scale
    assert np.array_equal(kernel_grad(np.zeros((1, 2)), h), np.zeros((1, 2)))


def test_fused_kernel_of_the_neighbour_search_matches_the_kernel():
    """cubic_w_dw (one division) against cubic_w and cubic_dw, inside the support."""
    from sph_gym.kernels import cubic_dw, cubic_sigma, cubic_w, cubic_w_dw

    h = 0.05
    sigma = cubic_sigma(h, 2)
    for r in np.linspace(0.0, h * (1 - 1e-9), 1001):
        w, dw = cubic_w_dw(r * r, 1.0 / h, sigma)
        assert w == pytest.approx(cubic_w(r, h, sigma), rel=1e-13, abs=1e-13 * sigma)
        assert dw == pytest.approx(cubic_dw(r, h, sigma), rel=1e-12,
                                   abs=1e-12 * sigma / h**2)


def test_kernel_zero_beyond_support():
    h = 0.1
    r = np.array([h, h * (1 + 1e-12), 1.5 * h, 10 * h])
    assert np.all(kernel_w(r, h) == 0.0)
    d = np.stack([r, np.zeros_like(r)], axis=1)
    assert np.all(kernel_grad(d, h) == 0.0)
    assert kernel_w(np.array([h * (1 - 1e-6)]), h)[0] > 0.0
    # continuous where the two polynomial pieces meet (q = 1/2)
    assert kernel_w(np.array([0.5 * h - 1e-12]), h)[0] == pytest.approx(
        kernel_w(np.array([0.5 * h + 1e-12]), h)[0], rel=1e-9)


# ---------------------------------------------------------------------------- viscosity
def _viscous_eigenvalue_bound(h_over_dx: float = 2.0) -> float:
    """Largest |lambda| (in nu / h^2) of the SPH Laplacian of sph_gym.fluid on an infinite
    square lattice, over all Fourier modes v_i = e exp(i k . x_i) and polarisations:
    a_i = 8 nu V sum_j (1 - cos(k . x_ij)) (e . x_ij) gradW_ij / (|x_ij|^2 + 0.01 h^2)."""
    dx, h = 1.0, h_over_dx
    r = np.arange(-3, 4, dtype=float)
    X, Y = np.meshgrid(r, r)
    x = np.stack([X.ravel(), Y.ravel()], axis=1) * dx
    d = np.hypot(*x.T)
    x, d = x[(d > 0) & (d < h)], d[(d > 0) & (d < h)]
    g = kernel_grad(x, h)  # = x * (dW/dr) / r
    best = 0.0
    for kx in np.linspace(0.0, np.pi, 33):
        for ky in np.linspace(0.0, np.pi, 33):
            c = (1.0 - np.cos(x @ np.array([kx, ky]))) / (d * d + 0.01 * h * h)
            M = 8.0 * dx * dx * np.einsum("n,ni,nj->ij", c, x, g)
            best = max(best, -float(np.linalg.eigvalsh(0.5 * (M + M.T)).min()))
    return best * h * h / (dx * dx)  # lambda h^2 / nu


def test_viscous_time_step_is_below_the_stability_limit():
    """Explicit viscosity is stable for dt <= 2 / |lambda_max|; the simulation's viscous
    time step (VISCOUS_CFL h^2 / nu) must stay below it with a margin."""
    from sph_gym.simulation import VISCOUS_CFL

    limit = 2.0 / _viscous_eigenvalue_bound()
    assert 0.035 < limit < 0.042, limit  # 0.0382: the analysis itself is pinned
    assert VISCOUS_CFL <= 0.85 * limit, (VISCOUS_CFL, limit)


def test_a_pressure_spike_shortens_the_time_step_for_a_few_steps_only():
    """The pressure term of the CFL condition follows a peak that decays
    (PRESSURE_PEAK_DECAY): a spike of 20 times the tank's pressure must shorten the steps
    at once, and be forgotten within 30 steps (with a decay of 0.5 % per step it held the
    steps down for some 500)."""
    scene = Scene(spacing=0.025, tank=Tank(lo=(0.0, 0.0), hi=(0.5, 0.5)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.5, 0.2))])
    sim = Simulation(scene)
    for _ in range(20):
        sim.step()
    assert sim.dt == scene.solver.dt_max  # a tank at rest: dt_max sets the step
    sim.pressure_peak = 20.0 * float(np.max(sim.pressures))
    dts = [sim.step().dt for _ in range(30)]
    assert dts[0] < 0.5 * scene.solver.dt_max, dts[0]
    assert dts[-1] == scene.solver.dt_max, dts


def test_still_fluid_without_gravity_stays_still():
    """A viscous fluid without gravity at the viscous time-step limit: the lattice's small
    start-up motion must decay or stay, not grow (it grew 30x in 50 steps at 0.05 h^2/nu)."""
    scene = Scene(spacing=0.01, tank=Tank(lo=(-0.2, 0.0), hi=(0.2, 0.4)),
                  blocks=[FluidBlock(lo=(-0.2, 0.0), hi=(0.2, 0.2))], gravity=(0.0, 0.0),
                  solver=Solver(dt_max=2e-3))
    sim = Simulation(scene)
    speeds = [sim.step().max_speed for _ in range(150)]
    assert sim.dt < 1.9e-3, "the viscous limit must set the time step here"
    assert max(speeds[50:]) <= 1.5 * max(speeds[:10]), (max(speeds[:10]), max(speeds[50:]))


# ------------------------------------------------------------------------- neighbours
def _check_neighbors(queries, sources, h, lo, hi):
    grid = Grid.covering(lo, hi, h)
    nb = find_neighbors(queries, sources, grid, h)
    ref = brute_force_neighbors(queries, sources, h)
    binned = bin_points(sources, grid)
    nb2 = find_neighbors(queries, sources, grid, h, binned=binned)
    for i, expected in enumerate(ref):
        got = nb.idx[nb.start[i]:nb.start[i + 1]].tolist()
        assert len(got) == len(set(got)), f"query {i}: a neighbour listed twice"
        assert set(got) == expected, f"query {i} at {queries[i]}: {sorted(got)} != " \
                                     f"{sorted(expected)}"
    assert np.array_equal(nb.idx, nb2.idx) and np.array_equal(nb.w, nb2.w)
    # the stored kernel values are those of the pair's distance
    qi = np.repeat(np.arange(len(queries)), np.diff(nb.start))
    dx = queries[qi] - sources[nb.idx]
    assert np.allclose(nb.w, kernel_w(np.hypot(dx[:, 0], dx[:, 1]), h), rtol=0,
                       atol=1e-12 * kernel_w(np.zeros(1), h)[0])
    assert np.allclose(nb.gw, kernel_grad(dx, h), rtol=1e-12, atol=1e-12 * np.abs(nb.gw).max())


def test_neighbors_random_points():
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, (700, 2))
    _check_neighbors(x, x, 0.07, (0.0, 0.0), (1.0, 1.0))


def test_neighbors_random_queries_and_separate_sources():
    rng = np.random.default_rng(3)
    q = rng.uniform(0.0, 1.0, (300, 2))
    s = rng.uniform(0.0, 1.0, (400, 2))
    _check_neighbors(q, s, 0.1, (0.0, 0.0), (1.0, 1.0))


def test_neighbors_crowded_queries_take_the_second_traversal():
    """More neighbours than the first traversal notes (neighbors.SLOTS): the same sets."""
    from sph_gym.neighbors import SLOTS

    rng = np.random.default_rng(4)
    x = rng.uniform(0.0, 1.0, (2000, 2))
    h = 0.1  # about 63 neighbours each
    assert np.pi * h * h * len(x) > 1.5 * SLOTS
    _check_neighbors(x, x, h, (0.0, 0.0), (1.0, 1.0))


def test_neighbors_lattice_with_pairs_exactly_at_h():
    dx = 0.05
    h = 2 * dx  # lattice neighbours at exactly h (excluded: strictly within h)
    k = np.arange(20) * dx
    X, Y = np.meshgrid(k, k)
    x = np.stack([X.ravel(), Y.ravel()], axis=1)
    _check_neighbors(x, x, h, (0.0, 0.0), (1.0, 1.0))


def test_neighbors_of_points_above_the_grid():
    """Splashes above an open tank may leave the grid through its top (its top row of
    cells then holds them): the neighbour sets are still exact, above, across and below
    the grid's top."""
    rng = np.random.default_rng(6)
    inside = rng.uniform(0.0, 1.0, (300, 2))
    above = np.stack([rng.uniform(0.0, 1.0, 200), rng.uniform(0.95, 1.6, 200)], axis=1)
    x = np.concatenate([inside, above])
    _check_neighbors(x, x, 0.1, (0.0, 0.0), (1.0, 1.0))


def test_neighbors_points_on_cell_borders_and_domain_edges():
    h = 0.1
    lo, hi = np.array([-0.3, 0.2]), np.array([0.7, 1.0])
    bx = lo[0] + h * np.arange(11)  # every cell border, lo and hi included
    by = lo[1] + h * np.arange(9)
    X, Y = np.meshgrid(bx, by)
    borders = np.stack([X.ravel(), Y.ravel()], axis=1)
    rng = np.random.default_rng(5)
    near = borders + rng.choice([-1e-12, 0.0, 1e-12], size=borders.shape)
    edges = np.concatenate([
        np.stack([np.full(50, lo[0]), rng.uniform(lo[1], hi[1], 50)], axis=1),
        np.stack([np.full(50, hi[0]), rng.uniform(lo[1], hi[1], 50)], axis=1),
        np.stack([rng.uniform(lo[0], hi[0], 50), np.full(50, lo[1])], axis=1),
        np.stack([rng.uniform(lo[0], hi[0], 50), np.full(50, hi[1])], axis=1),
        np.array([lo, hi, [lo[0], hi[1]], [hi[0], lo[1]]]),
    ])
    x = np.concatenate([borders, near, edges])
    _check_neighbors(x, x, h, lo, hi)


# --------------------------------------------------------------------- boundary volumes
@pytest.mark.parametrize("spacing", [0.025, 0.01, 0.3])
def test_straight_wall_volumes_match_analytic(spacing):
    h = 2 * spacing
    length = 30 * spacing
    pts = sample_polyline([[0.2, -1.0], [0.2 + length, -1.0]], spacing, closed=False)
    vol = boundary_volumes(pts, h)
    s = pts[:, 0] - 0.2
    interior = (s >= h - 1e-9 * spacing) & (s <= length - h + 1e-9 * spacing)
    assert interior.sum() >= 20
    v0 = straight_wall_volume(spacing, h)
    assert np.max(np.abs(vol[interior] - v0)) / v0 < 1e-12
    assert vol[0] > v0 and vol[-1] > v0  # the end particles miss a neighbour: larger


@pytest.fixture(scope="module")
def wall():
    return wall_volume(**QUICK["wall_volume"])


def test_wall_volume_check(wall):
    assert wall.volume_max_rel_error < 1e-12


def test_no_boundary_deficiency_first_row(wall):
    """The first fluid row of a lattice touching the floor, before any step, is within
    0.5 % of rest density (no deficiency, no excess), away from the corners."""
    assert abs(wall.floor_row_density - 1.0) < 5e-3, wall.floor_row_density
    assert abs(wall.wall_column_density - 1.0) < 5e-3, wall.wall_column_density


def test_akinci_wall_pushes_the_first_row_as_a_mirrored_fluid():
    """At uniform pressure the symmetric force on a first-row particle is
    -kappa (2 grad rho_fluid + mirror grad rho_wall). With Akinci's eq. 9 (mirror 1) and
    the fluid's kernel the wall gives 0.57 of the push that cancels it, the mirrored wall
    1.15; the "akinci" model's shorter boundary kernel gives 1, at its rest distance."""
    dx = 1.0
    assert wall_push_ratio(dx, 2 * dx, 2 * dx, dx, mirror=1.0) == pytest.approx(0.574, abs=1e-3)
    assert wall_push_ratio(dx, 2 * dx, 2 * dx, dx, mirror=2.0) == pytest.approx(1.147, abs=1e-3)
    scene = Scene(spacing=dx, solver=Solver(boundary_pressure="akinci"))
    hb, sampling = scene.boundary_support, scene.boundary_sampling
    assert 1.0 < hb / dx < 1.2 and sampling == 0.5 * dx
    assert wall_push_ratio(dx, 2 * dx, hb, sampling) == pytest.approx(1.0, abs=1e-9)
    d = scene.boundary_depth + 0.5 * dx
    assert wall_density(d, dx, 2 * dx, hb, sampling) == pytest.approx(1.0, abs=1e-12)


def test_akinci_wall_no_boundary_deficiency_first_row():
    """A lattice touching a tank of the "akinci" model's walls: first row and column at
    rest density before any step, as with the default wall."""
    dx = QUICK["wall_volume"]["spacing"]
    scene = Scene(spacing=dx, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.5))],
                  solver=Solver(boundary_pressure="akinci"))
    sim = Simulation(scene)
    sim._find_neighbors()
    sim._densities()
    x, rho = sim.positions, sim.rho_hat
    h = 2 * dx
    first_row = (x[:, 1] < dx) & (x[:, 0] > 2 * h) & (x[:, 0] < 1.0 - 2 * h)
    first_col = (x[:, 0] < dx) & (x[:, 1] > 2 * h) & (x[:, 1] < 0.5 - 2 * h)
    assert abs(rho[first_row].mean() - 1.0) < 5e-3, rho[first_row].mean()
    assert abs(rho[first_col].mean() - 1.0) < 5e-3, rho[first_col].mean()


# -------------------------------------------------------------------------- hydrostatic
# "At rest": the largest speed any flow in a tank of depth H can reach from gravity is
# the free-fall speed sqrt(2 g H) (3.1 m/s for H = 0.5 m). A residual max speed below 1 %
# of it (0.031 m/s) carries less than 1e-4 of that kinetic energy per unit mass, and moves
# a particle less than 0.03 spacings per time step at the largest step (5 ms, dx 0.025 m):
# two orders of magnitude below the flow scale, i.e. noise, not motion.
REST_FRACTION = 0.01


@pytest.fixture(scope="module")
def hydro_dfsph():
    return hydrostatic(**QUICK["hydrostatic_dfsph"])


@pytest.fixture(scope="module")
def hydro_wcsph():
    return hydrostatic(**QUICK["hydrostatic_wcsph"])


def _no_error(res):
    assert res.error is None, res.error


def test_hydrostatic_dfsph_density_error(hydro_dfsph):
    _no_error(hydro_dfsph)
    assert hydro_dfsph.density_error < 1e-3, hydro_dfsph.density_error


# The pressure rows of the DFSPH tank are judged averaged over the last 20 % of the run (as
# WCSPH's are): the last step alone carries an even-odd row pattern that moves with the
# solves' state (3.9 % to 8.0 % in runs of 3.5 to 5 s; averaged 4.0 % to 4.8 %); see
# docs/validation.md, known open items.
def test_hydrostatic_dfsph_pressure(hydro_dfsph):
    _no_error(hydro_dfsph)
    assert hydro_dfsph.n_rows >= 10
    assert hydro_dfsph.pressure_avg_max_rel_error < 0.05, hydro_dfsph.pressure_avg_max_rel_error


def test_hydrostatic_dfsph_at_rest(hydro_dfsph):
    """The default ("akinci") wall: the median over the last 20 % of the run of each step's
    largest speed is 0.30 % of sqrt(2 g H) (measured 2026-12-18)."""
    _no_error(hydro_dfsph)
    limit = REST_FRACTION * math.sqrt(2 * G * hydro_dfsph.depth)
    assert hydro_dfsph.late_max_speed < limit, (hydro_dfsph.late_max_speed, limit)


@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): with the mirrored wall the quick DFSPH tank is not at rest: the median "
    "over the last 20 % of the run of each step's largest speed is 1.7 % of sqrt(2 g H). "
    "It is a steady current down one side wall (0.031 m/s in the column next to it), which "
    "the mirrored wall's work drives; docs/validation.md, \"The quick tank's motion is a "
    "current down one wall\""))
def test_hydrostatic_dfsph_at_rest_mirrored_wall():
    res = hydrostatic(**QUICK["hydrostatic_dfsph"], boundary_pressure="mirrored")
    _no_error(res)
    limit = REST_FRACTION * math.sqrt(2 * G * res.depth)
    assert res.late_max_speed < limit, (res.late_max_speed, limit)


def test_hydrostatic_dfsph_nothing_escapes(hydro_dfsph):
    _no_error(hydro_dfsph)
    assert hydro_dfsph.escaped == 0


# A fluid at rest must not gain energy. An inviscid column 1 m deep (20 rows) is the
# sharpest test: nothing hides work done on it. Energy per unit mass, KE + g (mean height
# rise), counted from 0.2 s; limit 0.5 % of g H. Measured: the "akinci" wall +8e-6 (DFSPH)
# and +1.7e-4 (WCSPH); the mirrored wall +0.078 (DFSPH) and +13 (WCSPH, exploding).
ENERGY_GROWTH_LIMIT = 5e-3


def _inviscid_column(method, boundary_pressure):
    res = hydrostatic(method=method, spacing=0.05, width=0.5, depth=1.0, settle_time=2.0,
                      dt_max=1e-3, viscosity=0.0, boundary_pressure=boundary_pressure)
    _no_error(res)
    return res


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_akinci_wall_does_no_work_on_fluid_at_rest(method):
    res = _inviscid_column(method, "akinci")
    assert res.energy_growth < ENERGY_GROWTH_LIMIT, res.energy_growth


@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): the mirrored boundary pressure (the default until 2026-12-18) is not the "
    "adjoint of the boundary's density change, so it does work: the inviscid column gains "
    "7.8 % of g H in 1.8 s; see docs/validation.md, \"The mirrored wall does work\""))
def test_mirrored_wall_does_no_work_on_fluid_at_rest():
    res = _inviscid_column("dfsph", "mirrored")
    assert res.energy_growth < ENERGY_GROWTH_LIMIT, res.energy_growth


def _deep_column(boundary_pressure, dt_max=1e-3):
    res = hydrostatic(method="dfsph", spacing=0.05, width=0.5, depth=1.0, settle_time=5.0,
                      dt_max=dt_max, gravity_ramp=1.0, boundary_pressure=boundary_pressure)
    _no_error(res)
    return res


def test_a_diverging_jacobi_iteration_is_taken_back_and_damped():
    """sph_gym.solvers.dfsph.solve: a solve whose mean error grows DIVERGED_GROWTH times
    above the one it started from takes its iterations back and starts again at half the
    Jacobi weight. At weight 3 (outside the settings' range, set behind the validation's
    back) every iteration overshoots: before this, the first step threw the fluid 1e16 m
    out of the tank. Now every step holds the density tolerance and no particle is faster
    than the free fall from the column's height (the tank, released without a gravity ramp,
    still sloshes at 1 s: 0.25 m/s at its fastest, 0.06 m/s at weight 1)."""
    from sph_gym.solvers.dfsph import MAX_RESTARTS

    assert 3.0 * 0.5**MAX_RESTARTS < 1.0  # the last restart's weight converges
    sim = Simulation(Scene(spacing=0.025, tank=Tank(lo=(0.0, 0.0), hi=(0.5, 0.5)),
                           blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.5, 0.3))]))
    sim.scene.solver.jacobi_weight = 3.0
    infos = sim.run(until=1.0)
    assert max(i.density_error for i in infos) <= sim.scene.solver.max_density_error
    assert np.max(np.hypot(*sim.velocities.T)) < math.sqrt(2.0 * 9.81 * 0.3)
    assert not np.any(sim.positions < -0.025) and not np.any(sim.positions > 0.525)


@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): with the mirrored boundary pressure (the default until 2026-12-18) a "
    "column twice as deep as the quick check's keeps moving: the max speed at the end is 5.6 % of "
    "sqrt(2 g H) (limit 1 %), the mean 0.043 m/s; the work the mirrored wall does (the test "
    "above) drives it, the viscosity only limits it; see docs/validation.md"))
def test_hydrostatic_dfsph_deep_column_at_rest():
    res = _deep_column("mirrored")
    assert res.max_speed < REST_FRACTION * math.sqrt(2 * G * res.depth), res.max_speed


def test_hydrostatic_dfsph_deep_column_at_rest_akinci_wall():
    """The same column with the "akinci" wall settles (measured 0.43 % of sqrt(2 g H))."""
    res = _deep_column("akinci")
    assert res.max_speed < REST_FRACTION * math.sqrt(2 * G * res.depth), res.max_speed


# The solver settings that go with the "akinci" wall (docs/validation.md, "The mirrored
# wall does work"): increments from the neighbours' mean error, and a warm start from the
# mean of the last two steps' increments.
RECOMMENDED = dict(boundary_pressure="akinci", residual_filter=True, warm_start_steps=2)


def test_hydrostatic_dfsph_deep_column_at_rest_default_steps():
    """At the default dt_max (steps of 3 to 5 ms here) the warm-started density solve
    breathed even with the "akinci" wall: 4.2 % of sqrt(2 g H) alone, 1.1 % to 3.2 % with
    the recommended settings, while the residual filter gave particles that were not
    compressed their neighbours' increments. Without that spread (sph_gym.solvers.dfsph.
    _filter_residual) it settles: measured 0.46 %."""
    res = hydrostatic(method="dfsph", spacing=0.05, width=0.5, depth=1.0, settle_time=5.0,
                      gravity_ramp=1.0, solver=RECOMMENDED)
    _no_error(res)
    assert res.max_speed < REST_FRACTION * math.sqrt(2 * G * res.depth), res.max_speed


def test_hydrostatic_dfsph_deep_column_at_rest_default_steps_corrected():
    """With the corrected pressure gradient on top of the recommended settings, the same
    column at the default dt_max settles (measured 0.86 % of sqrt(2 g H); 0.91 to 0.94 %
    in earlier builds of the corrected push)."""
    res = hydrostatic(method="dfsph", spacing=0.05, width=0.5, depth=1.0, settle_time=5.0,
                      gravity_ramp=1.0, solver={**RECOMMENDED, "pressure_gradient": "corrected"})
    _no_error(res)
    assert res.max_speed < REST_FRACTION * math.sqrt(2 * G * res.depth), res.max_speed


@pytest.mark.parametrize("resolution, gradient", [
    ("quick", "symmetric"), ("quick", "corrected"), ("full", "symmetric"),
    ("full", "corrected"),
])
def test_hydrostatic_dfsph_recommended_settings(resolution, gradient):
    """The "akinci" wall with its solver settings meets every hydrostatic figure at both
    validation resolutions, which the default does not (the default at the full
    resolution: worst pressure row 7.3 %, max speed 1.78 % of sqrt(2 g H)). Measured
    since the residual filter leaves particles that are not compressed alone: worst row
    4.35 % and 4.36 % on the last step, max speed 0.32 % and 0.44 %; with the corrected
    pressure gradient 2.19 % and 1.38 %, 0.44 % and 0.34 %. (Before, with the filter's
    spread: 3.97 % and 5.06 %, 0.20 % and 0.26 %; corrected 3.05 % and 2.04 %.)"""
    res = hydrostatic(**{"quick": QUICK, "full": FULL}[resolution]["hydrostatic_dfsph"],
                      solver={**RECOMMENDED, "pressure_gradient": gradient})
    _no_error(res)
    assert res.density_error < 1e-3, res.density_error
    assert res.max_speed < REST_FRACTION * math.sqrt(2 * G * res.depth), res.max_speed
    assert res.n_rows >= 10
    assert res.pressure_max_rel_error < 0.05, res.pressure_max_rel_error
    assert res.escaped == 0


@pytest.mark.parametrize("gradient", ["symmetric", "corrected"])
def test_recommended_settings_do_no_work_on_fluid_at_rest(gradient):
    """Measured: 7.6e-6 of g H with the symmetric push; 2.1e-3 with the corrected one,
    which is not a constraint force of the kernel-sum density and does some work
    (1.3e-5 and 1.4e-3 while the residual filter gave particles that were not compressed
    their neighbours' increments)."""
    res = hydrostatic(method="dfsph", spacing=0.05, width=0.5, depth=1.0, settle_time=2.0,
                      dt_max=1e-3, viscosity=0.0,
                      solver={**RECOMMENDED, "pressure_gradient": gradient})
    _no_error(res)
    assert res.energy_growth < ENERGY_GROWTH_LIMIT, res.energy_growth


def test_hydrostatic_wcsph_density_error(hydro_wcsph):
    _no_error(hydro_wcsph)
    assert hydro_wcsph.density_error < 1e-2, hydro_wcsph.density_error


def test_hydrostatic_wcsph_pressure(hydro_wcsph):
    """WCSPH carries acoustic noise: at c_s = 31 m/s a density fluctuation of 0.1 % is a
    pressure fluctuation of about 1000 Pa, 40 % of the mean hydrostatic pressure, so the
    equation of state's pressure is judged by its mean over the last 20 % of the run (the
    instantaneous figure is in the validation report)."""
    _no_error(hydro_wcsph)
    assert hydro_wcsph.n_rows >= 10
    assert hydro_wcsph.pressure_avg_max_rel_error < 0.05, hydro_wcsph.pressure_avg_max_rel_error


def test_hydrostatic_wcsph_nothing_escapes(hydro_wcsph):
    _no_error(hydro_wcsph)
    assert hydro_wcsph.escaped == 0


# ---------------------------------------------------------------------------- dam break
def _check_dam_break(res):
    assert res.error is None, res.error
    assert res.wall_hit_T > 3.0, f"the front reached the far wall at T = {res.wall_hit_T:.3g}"
    worst = int(np.argmax(res.rel_error))
    assert res.max_rel_error < 0.10, (
        f"surge front off by {100 * res.max_rel_error:.1f} % at T = {res.T_exp[worst]:.3g} "
        f"(Z = {res.Z_sim[worst]:.3g}, Martin & Moyce {res.Z_exp[worst]:.3g})")


@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): with free-slip walls the surge front runs ahead of Martin & Moyce's "
    "square column by up to 12.8 % at a/dx = 40 (11.2 % at 20, 13.5 % at 80: the model, not "
    "the resolution), the same with WCSPH and with the 'akinci' wall; the largest error is "
    "at the experiment's second point, T = 0.62, before bed friction can act; wall friction "
    "lowers only the later error; see docs/validation.md"))
def test_dam_break_front_matches_martin_moyce():
    _check_dam_break(dam_break(**QUICK["dam_break"]))


@pytest.fixture(scope="module")
def wave():
    res = standing_wave(**QUICK["standing_wave"])
    _no_error(res)
    return res


def test_standing_wave_is_measured(wave):
    """The check itself: the oscillation is there, lasts, and starts at the imposed size
    (a mode of amplitude A moves mean(y cos k x) by about A H / 2 / H = A / 2 at first)."""
    assert wave.half_periods >= 6, wave.half_periods
    first = float(np.abs(wave.signal).max())
    assert 0.3 * wave.amplitude < first < 0.7 * wave.amplitude, first
    assert wave.damping > 0.0


def test_wave_period_of_a_damped_oscillation():
    """The estimator alone, on a damped sine of known period over the check's 4.5 periods,
    decaying so that 7 half periods last: the mean of the half periods read 1.0 % short
    (they alternate long and short about the signal's mean), the full periods read
    +0.13 %."""
    from sph_gym.validation import StandingWaveResult, _wave_period

    period, decay = 1.18, 0.37
    t = np.linspace(0.0, 4.5 * period, 6000)
    res = StandingWaveResult(method="dfsph", spacing=0.02, length=1.0, depth=0.5,
                             amplitude=0.02, settle_time=0.0, period_linear=period,
                             time=t, signal=0.01 * np.exp(-decay * t)
                             * np.sin(2.0 * math.pi * t / period))
    _wave_period(res)
    assert res.half_periods == 7, res.half_periods
    assert abs(res.period_rel_error) < 3e-3, res.period_rel_error


def test_standing_wave_period_with_the_corrected_gradient():
    """With the kernel gradient correction in the pressure push (no shear stiffness from
    the particle arrangement) the first mode's period is linear theory's: measured +0.36 %
    with the default "akinci" wall and its settings, whose tank is at rest before the wave
    (-0.29 % with the mirrored wall, whose tank is not). The period is the mean of full
    periods: the mean of half periods read +2.76 % here, where 7 of them lasted
    (docs/validation.md, "Standing waves: the cause")."""
    res = standing_wave(**QUICK["standing_wave"],
                        solver={**RECOMMENDED, "pressure_gradient": "corrected"})
    _no_error(res)
    assert res.half_periods >= 6, res.half_periods
    assert abs(res.period_rel_error) <= WAVE_PERIOD_TOL, res.period_rel_error


_SPRINGS_BACK = (
    "open (issue 2): under hydrostatic pressure the symmetric pressure push resists shear "
    "like an elastic solid; the cell turns back within 0.7 s (least ratio -0.46 with the "
    "mirrored wall, -0.33 with the default \"akinci\" one); see docs/validation.md, "
    "\"Standing waves\"")


@pytest.mark.parametrize("boundary, gradient", [
    pytest.param("akinci", "symmetric", marks=pytest.mark.xfail(strict=True,
                                                               reason=_SPRINGS_BACK)),
    pytest.param("akinci", "corrected", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): with the corrected push the cell no longer turns back, but the "
        "default wall's residual filter and two-step warm start damp it to 0.28 of the "
        "viscous decay's amplitude; docs/validation.md, \"The akinci wall's drag\""))),
    pytest.param("mirrored", "symmetric", marks=pytest.mark.xfail(strict=True,
                                                                 reason=_SPRINGS_BACK)),
    ("mirrored", "corrected")])
def test_cell_vortex_does_not_spring_back(boundary, gradient):
    """A steady Euler cell in a settled tank decays by viscosity, never turns back: its
    amplitude keeps at least half of exp(-nu (k^2 + l^2) t) over 1 s (measured with the
    corrected push and the mirrored wall: 0.67)."""
    res = cell_vortex(**QUICK["cell_vortex"], solver={"pressure_gradient": gradient,
                                                      "boundary_pressure": boundary})
    _no_error(res)
    assert len(res.time) >= 20
    assert res.min_ratio >= VORTEX_KEEP_TOL, (res.min_ratio, res.mode.round(3).tolist())


def test_ellipse_axes_keep_area_and_energy():
    """The exact drop is an ellipse of the circle's area, and with no gravity and no
    pressure on its surface its kinetic energy, rho/8 pi a b A^2 (a^2 + b^2), is
    conserved: A^2 (a^2 + b^2) = 2 A0^2 R^2 (A recovered as a'/a by differences)."""
    A0, R = 4.0, 0.25
    t = np.linspace(0.0, 0.19, 39)
    a, b = ellipse_axes(A0, R, t)
    np.testing.assert_allclose(a * b, R * R, rtol=1e-9)
    assert b[-1] / R > 1.9 and a[-1] < a[0]
    tm = 0.5 * (t[1:] + t[:-1])
    am, bm = ellipse_axes(A0, R, tm)
    A = (np.log(a[1:]) - np.log(a[:-1])) / np.diff(t)  # a' / a, to second order
    np.testing.assert_allclose(A * A * (am * am + bm * bm), 2 * A0 * A0 * R * R, rtol=1e-4)


@pytest.fixture(scope="module")
def drop():
    res = elliptical_drop(**QUICK["elliptical_drop"])
    _no_error(res)
    return res


def test_elliptical_drop_stretches(drop):
    """The drop released with (-A0 x, A0 y) stretches to about twice its radius; its
    semi-major axis b follows the exact one within 5 % (measured: 2.8 %; 2.7 % before the
    divergence solve's continuous surface weight)."""
    assert len(drop.time) == 41
    assert drop.b[-1] / drop.radius > 1.8, drop.b[-1]
    assert drop.b_error < 0.05, drop.b_error


@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): the kernel sum of the fluid's lattice grows under a strain that keeps "
    "the area (1.035 at A0 t = 0.32, 1.33 at 0.76), and DFSPH widens the drop to hold it "
    "at 1: a 38 % off, the area 1.34 times the circle's; see docs/validation.md, "
    "\"Elliptical drop\""))
def test_elliptical_drop_keeps_its_shape(drop):
    """Both semi-axes within 5 % of the exact ellipse over the classic run (A0 t = 0.76)."""
    assert drop.a_error < 0.05, drop.a_error
    assert abs(drop.area_end - 1.0) < 0.05, drop.area_end


@pytest.mark.parametrize("boundary", [
    "mirrored",
    pytest.param("akinci", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): the \"akinci\" wall, sampled every half spacing and seen through "
        "its short kernel, drags fluid gliding along it, 2 to 3 % of a no-slip floor's "
        "drag; see docs/validation.md, \"Free slip\""))),
])
def test_wall_without_friction_lets_fluid_glide(boundary):
    """A slab gliding along a floor without friction keeps its speed: the speed its middle
    loses is under 1 % of what a no-slip floor takes (Stokes' first problem at the
    fluid's viscosity; measured with the mirrored wall: 0.17 %)."""
    res = free_slip(**QUICK["free_slip"], solver={"boundary_pressure": boundary})
    _no_error(res)
    assert len(res.time) >= 8
    assert res.no_slip_lost > 0.1  # the no-slip reference is a real drag at this viscosity
    assert abs(res.drag_ratio) < 0.01, (res.drag_ratio, res.mean.round(4).tolist())


_MONAGHAN_ON_THE_LATTICE = (
    "open (issue 2): with Monaghan's Laplacian (the default viscosity model) the slab's "
    "lattice has 0.65 to 0.82 of the fluid's shear viscosity for a shear along its rows, "
    "and the slab loses 0.80 (mirrored) and 0.84 (\"akinci\") of Stokes' drag; see "
    "docs/validation.md, \"The viscosity on a particle lattice\"")


@pytest.mark.parametrize(("boundary", "model"), [
    ("mirrored", "morris"), ("akinci", "morris"),
    pytest.param("mirrored", "monaghan",
                 marks=pytest.mark.xfail(strict=True, reason=_MONAGHAN_ON_THE_LATTICE)),
    pytest.param("akinci", "monaghan",
                 marks=pytest.mark.xfail(strict=True, reason=_MONAGHAN_ON_THE_LATTICE)),
])
def test_wall_viscosity_holds_fluid_as_a_no_slip_wall(boundary, model):
    """The gliding slab over a floor with the fluid's viscosity (Fluid.boundary_viscosity)
    loses the speed Stokes' first problem gives, within 10 % (measured with Morris'
    Laplacian: 0.95 of it with the mirrored wall, 0.99 with "akinci")."""
    res = no_slip(**QUICK["no_slip"], solver={"boundary_pressure": boundary},
                  viscosity_model=model)
    _no_error(res)
    assert res.viscosity_model == model
    assert len(res.time) >= 8
    assert abs(res.drag_ratio - 1.0) <= 0.1, (res.drag_ratio, res.mean.round(4).tolist())


def _lattice_block(model: str) -> Simulation:
    """A square block of fluid on its lattice in a tank, no gravity, with viscosity model
    ``model`` (Fluid.viscosity_model)."""
    scene = Scene(spacing=0.02, gravity=(0.0, 0.0), tank=Tank(lo=(0.0, 0.0), hi=(0.6, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.6, 0.6))])
    scene.fluid.viscosity_model = model
    return Simulation(scene)


def _accelerations(sim) -> np.ndarray:
    sim._find_neighbors()
    sim._densities()
    sim._non_pressure_forces()
    return sim.acc / sim.scene.fluid.viscosity


@pytest.mark.parametrize("model", [
    "morris",
    pytest.param("monaghan", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): Monaghan's Laplacian has 0.65 of the fluid's shear viscosity on a "
        "square lattice for a shear along its rows, 1.31 along its diagonals; see "
        "docs/validation.md, \"The viscosity on a particle lattice\""))),
])
def test_viscosity_on_a_lattice_is_the_same_in_every_direction(model):
    """A shear flow with a uniform Laplacian on the fluid's square lattice, along its rows,
    at 22.5 degrees to them and along its diagonals: the viscous acceleration of the
    block's inner particles (two supports from its edges) is the fluid's viscosity times
    the Laplacian, within 5 % (Morris: 0.98 of it in every direction)."""
    sim = _lattice_block(model)
    for angle in (0.0, math.pi / 8, math.pi / 4):
        e1 = np.array([math.cos(angle), math.sin(angle)])
        e2 = np.array([-e1[1], e1[0]])
        c = np.array([0.3, 0.3])
        s = (sim.x - c) @ e2
        sim.v[:] = 0.5 * (s * s)[:, None] * e1[None, :]
        acc = _accelerations(sim)
        inner = np.all(np.abs(sim.x - c) < 0.3 - 2 * sim.h, axis=1)
        assert inner.sum() > 50
        along = acc[inner] @ e1
        across = acc[inner] @ e2
        assert np.all(np.abs(along - 1.0) < 0.05), (angle, along.min(), along.max())
        assert np.all(np.abs(across) < 0.05), (angle, np.abs(across).max())


@pytest.mark.parametrize("boundary", ["mirrored", "akinci"])
@pytest.mark.parametrize("model", ["monaghan", "morris"])
def test_wall_viscosity_holds_a_linear_shear_through_the_wall_s_surface(boundary, model):
    """With the wall viscosity at the fluid's, a linear shear flow ``u = gamma y`` through
    zero at the floor's true surface is steady: averaged over where the first row's
    particles lie between the wall's (the fluid lattice shifted along the floor in tenths
    of a spacing), their viscous acceleration is under 2 % of what the rows above alone
    give them, and under 10 % at each place (the wall's term is scaled by
    sph_gym.boundary.wall_viscosity_ratio, 0.67 to 2.0; without it the first row keeps
    half of that pull next to the mirrored wall, and is held back by half as much again
    by the "akinci" one)."""
    dx = 0.02
    scene = Scene(spacing=dx, gravity=(0.0, 0.0), tank=Tank(lo=(0.0, 0.0), hi=(0.8, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.8, 0.3))],
                  solver=Solver(boundary_pressure=boundary))
    scene.fluid.viscosity_model = model
    pull, held = [], []
    for shift in np.arange(10) * 0.1 * dx:
        for wall, out in ((0.0, pull), (scene.fluid.viscosity, held)):
            scene.fluid.boundary_viscosity = wall
            sim = Simulation(scene)
            sim.x[:, 0] += shift
            sim.v[:, 0] = sim.x[:, 1]  # gamma = 1 1/s, zero at the true surface y = 0
            acc = _accelerations(sim)
            row0 = (np.abs(sim.x[:, 1] - 0.5 * dx) < 0.1 * dx) & (np.abs(sim.x[:, 0] - 0.4)
                                                                    < 0.2)
            assert row0.sum() > 10
            out.append(acc[row0, 0])
    pull, held = np.concatenate(pull), np.concatenate(held)
    assert np.all(pull > 0.1), pull.min()
    assert abs(held.mean()) < 0.02 * pull.mean(), held.mean() / pull.mean()
    assert np.all(np.abs(held) < 0.1 * pull), ((held / pull).min(), (held / pull).max())


def test_bessel_k1_is_the_modified_bessel_function():
    """K1 at real arguments (tabulated values), and at complex ones it solves the modified
    Bessel equation z^2 K'' + z K' - (z^2 + 1) K = 0."""
    for z, k1 in ((0.5, 1.656441120003301), (1.0, 0.6019072301972346),
                  (2.0, 0.13986588181652243)):
        assert abs(bessel_k1(z).real - k1) < 1e-10 * k1, (z, bessel_k1(z), k1)
    e = 1e-3
    for z in (1.0 + 1.0j, 2.5 + 2.5j, 4.0 + 4.0j):
        k, kp, km = bessel_k1(z), bessel_k1(z + e), bessel_k1(z - e)
        d1, d2 = (kp - km) / (2 * e), (kp - 2 * k + km) / (e * e)
        assert abs(z * z * d2 + z * d1 - (z * z + 1) * k) < 1e-5 * abs(z * z * k), z


@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): the symmetric pressure push makes the particle arrangement resist "
    "shear like an elastic solid, so the turning circle moves the fluid too far out and too "
    "early (largest error 0.38 of U0; 0.17 with the corrected push); see "
    "docs/validation.md, \"Oscillating cylinder\""))
def test_oscillating_cylinder_drags_a_stokes_layer():
    """A circle turning to and fro in water, with a no-slip wall: the first harmonic of the
    fluid's azimuthal speed is Stokes' second problem's exact one (Bessel K1) within 0.1 of
    the surface speed, out to three layer depths."""
    res = oscillating_cylinder(**QUICK["oscillating_cylinder"])
    _no_error(res)
    assert len(res.gap) >= 10
    assert res.max_error < 0.1, (res.max_error, np.abs(res.measured).round(3).tolist())


def test_free_slip_check_sees_wall_friction():
    """The same slab over a floor with Akinci friction (sigma 0.5) loses a clear share of
    a no-slip floor's drag, so the free-slip check can tell the two apart."""
    res = free_slip(**QUICK["free_slip"], friction=0.5)
    _no_error(res)
    assert res.drag_ratio > 0.05, res.drag_ratio


def test_gradient_correction_is_exact_on_any_arrangement():
    """sum_j V x_ji (x) L_i gradW_ij = I to rounding for every fully corrected particle of
    a jittered block; particles that see the wall, those at the free surface and those
    whose moment matrix is far from I keep the plain gradient (L = I)."""
    dx = 0.05
    scene = Scene(spacing=dx, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.6))],
                  solver=Solver(pressure_gradient="corrected"))
    sim = Simulation(scene)
    sim.x += np.random.default_rng(3).uniform(-0.15 * dx, 0.15 * dx, sim.x.shape)
    sim._find_neighbors()
    sim._densities()
    ff, fb, L = sim.ff, sim.fb, sim.grad_correction
    full = plain = 0
    for i in range(sim.n_fluid):
        sl = slice(ff.start[i], ff.start[i + 1])
        r = sim.x[i] - sim.x[ff.idx[sl]]
        M = -sim.V * r.T @ ff.gw[sl]
        Li = np.array([[L[i, 0], L[i, 1]], [L[i, 1], L[i, 2]]])
        dev = np.abs(np.linalg.eigvalsh(M) - 1.0).max()
        if fb.start[i + 1] > fb.start[i] or sim.rho_hat[i] <= 0.9 or dev >= 0.4:
            assert np.array_equal(L[i, :3], [1.0, 0.0, 1.0]), (i, L[i])
            plain += 1
        elif sim.rho_hat[i] >= 0.98 and dev <= 0.2:
            assert np.allclose(M @ Li, np.eye(2), rtol=0.0, atol=1e-12), (i, M @ Li)
            assert not np.allclose(M, np.eye(2), atol=1e-3), "the jitter left M = I"
            full += 1
    assert full > 50 and plain > 20, (full, plain)


@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): the first sloshing mode's period is 4.35 % shorter than linear "
    "theory's (quick: H/dx = 25; at H/dx = 50, 3.84 %; WCSPH 4.37 %; the 'akinci' wall with "
    "its recommended settings 4.31 %), and as much at viscosities 0.005 to 0.02 m^2/s and "
    "amplitudes 0.01 to 0.04 m (measured with the period from half periods, 2026-12-15). "
    "The cause: the shear stiffness the symmetric pressure push gives a particle "
    "arrangement under pressure; with pressure_gradient='corrected' the period is -0.29 % "
    "(-0.96 % at H/dx = 50), +0.36 % with the recommended 'akinci' settings; see "
    "docs/validation.md, \"Standing waves: the cause\""))
def test_standing_wave_period_matches_linear_theory(wave):
    assert abs(wave.period_rel_error) <= WAVE_PERIOD_TOL, wave.period_rel_error


# ------------------------------------------------------------------- determinism, state
def _scene() -> Scene:
    return Scene(spacing=0.05, tank=Tank(lo=(0.0, 0.0), hi=(2.0, 1.0)),
                 blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.6, 0.6))],
                 solver=Solver(method="dfsph"))


def _steps(sim: Simulation, n: int) -> Simulation:
    for _ in range(n):
        sim.step()
    return sim


def test_two_runs_are_bit_identical():
    a = _steps(Simulation(_scene()), 60)
    b = _steps(Simulation(_scene()), 60)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.velocities, b.velocities)
    assert a.time == b.time


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_save_restore_continues_bit_identically(tmp_path, method):
    scene = _scene()
    scene.solver.method = method
    n, m = 40, 30
    straight = _steps(Simulation(scene), n + m)
    first = _steps(Simulation(scene), n)
    path = tmp_path / "state.npz"
    first.save(path)
    resumed = _steps(Simulation.load(path), m)
    assert resumed.step_count == straight.step_count
    assert resumed.time == straight.time
    assert np.array_equal(resumed.positions, straight.positions)
    assert np.array_equal(resumed.velocities, straight.velocities)
    assert np.array_equal(resumed.pressures, straight.pressures)


# ------------------------------------------------------------- full resolution (slow)
@pytest.mark.slow
@pytest.mark.parametrize("name, wall", [
    # With the mirrored wall, passes since the divergence solve's continuous surface
    # weight, at rest by a margin:
    # the averaged rows' worst 4.32 % (4.75 % and 4.92 % in runs of 5 and 7 s; 6.83 % to
    # 7.11 % before), the median largest speed 0.99 % of sqrt(2 g H) (1.06 % and 0.91 %;
    # 0.96 % to 1.07 % before). It was a strict xfail, judged on the last step (7.3 % and
    # 1.78 %); docs/validation.md, "A step continuous in the positions".
    ("hydrostatic_dfsph", "akinci"), ("hydrostatic_dfsph", "mirrored"),
    ("hydrostatic_wcsph", "akinci"),
    pytest.param("hydrostatic_wcsph", "mirrored", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): at dx = 0.0125 m WCSPH's time-averaged pressure carries, with the "
        "mirrored wall, the same even-odd pattern on the rows above the floor: -4.8, +6.4, "
        "-1.6, +4.3 % on rows 0 to 3 (limit 5 %; 8.3 % on the last step); "
        "docs/validation.md")))])
def test_hydrostatic_full_resolution(name, wall):
    """The validation's full-resolution tanks, judged as the check judges them: the
    pressure rows by their mean over the last 20 % of the run, and DFSPH's rest by the
    median over that window of each step's largest speed. With the default wall WCSPH's
    tank passes too (measured 2026-12-18: docs/validation.md, "The "akinci" wall as the
    simulator's default")."""
    res = hydrostatic(**FULL[name], boundary_pressure=wall)
    _no_error(res)
    tol = {"dfsph": 1e-3, "wcsph": 1e-2}[res.method]
    assert res.density_error < tol
    assert res.pressure_avg_max_rel_error < 0.05, res.pressure_avg_max_rel_error
    assert res.escaped == 0
    if res.method == "dfsph":
        limit = REST_FRACTION * math.sqrt(2 * G * res.depth)
        assert res.late_max_speed < limit, (res.late_max_speed, limit)


def _check_torricelli(res):
    """Within 5 % of Kirchhoff's pi / (pi + 2), written here again so that editing the
    module's constants cannot loosen the test."""
    _no_error(res)
    assert abs(res.discharge / (math.pi / (math.pi + 2.0)) - 1.0) < 0.05, res.discharge
    assert res.jet_ratio > 0.75, res.jet_ratio  # a jet, falling at about Torricelli's speed
    # the flow across the slot (its profile, summed) is the flow out of the vessel (its
    # level): one volume, measured twice (1 % apart at the quick spacing)
    late = res.time >= res.t_from
    t, h = res.time[late], res.head[late]
    from_level = -res.width * (h[-1] - h[0]) / (t[-1] - t[0])
    across_slot = res.slot_flux.sum() * res.spacing * res.spacing / (2.0 * res.spacing)
    assert abs(across_slot / from_level - 1.0) < 0.03, (across_slot, from_level)
    # the flow within half a spacing of the slot's sides is a small share; the separated
    # fluid there may flow back a little (the default wall at D/dx = 20: -5e-5)
    assert -0.01 < res.side_share() < 0.1, res.side_share()


@pytest.mark.parametrize("boundary", [
    "mirrored",
    pytest.param("akinci", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): the default \"akinci\" wall keeps the fast fluid about a quarter "
        "spacing further from the slot's sides than the mirrored wall: Cd 0.571 at the quick "
        "D/dx = 5, 6.5 % under Kirchhoff's value (0.602 at 10); docs/validation.md, "
        "\"Draining through a slot\"")))])
def test_draining_slot_discharge_matches_torricelli_and_kirchhoff(boundary):
    """Water drains through a slot in a vessel's floor at Q = Cd D sqrt(2 g h), Cd the
    contraction pi / (pi + 2) = 0.611 of a free jet from a slot (measured with the mirrored
    wall: 0.611 at the quick D/dx = 5, 0.621 at 10, 0.626 at the full 20)."""
    with solver_defaults(boundary_pressure=boundary):
        _check_torricelli(torricelli(**QUICK["torricelli"]))


@pytest.mark.slow
@pytest.mark.parametrize("boundary", ["mirrored", "akinci"])
def test_draining_slot_full_resolution(boundary):
    with solver_defaults(boundary_pressure=boundary):
        _check_torricelli(torricelli(**FULL["torricelli"]))


@pytest.mark.slow
@pytest.mark.parametrize("boundary", [
    "mirrored",
    pytest.param("akinci", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): the default \"akinci\" wall drags the gliding slab, 3.0 % of a "
        "no-slip floor's drag at dx = 0.01 m; docs/validation.md, \"Free slip\"")))])
def test_wall_without_friction_full_resolution(boundary):
    """The free-slip check at dx = 0.01 m (measured: -0.14 % of a no-slip floor's with the
    mirrored wall)."""
    res = free_slip(**FULL["free_slip"], solver={"boundary_pressure": boundary})
    _no_error(res)
    assert abs(res.drag_ratio) < 0.01, res.drag_ratio


@pytest.mark.slow
@pytest.mark.parametrize("boundary", ["mirrored", "akinci"])
def test_wall_viscosity_full_resolution(boundary):
    """The no-slip check at dx = 0.01 m, Morris' Laplacian (measured: 1.006 of Stokes'
    drag with the mirrored wall, 1.025 with "akinci")."""
    res = no_slip(**FULL["no_slip"], solver={"boundary_pressure": boundary})
    _no_error(res)
    assert abs(res.drag_ratio - 1.0) <= 0.1, res.drag_ratio


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): at a/dx = 80 the surge front runs 13.5 % ahead of Martin & Moyce at "
    "T = 0.62 (the quick check's strict xfail, 12.8 % at a/dx = 40); docs/validation.md, "
    "'Where the dam-break front's error comes from'"))
def test_dam_break_full_resolution():
    _check_dam_break(dam_break(**FULL["dam_break"]))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "open (issue 2): at R/dx = 40 the drop's minor axis is 40 % off and its area 1.38 "
    "times the circle's (the quick check's strict xfail); docs/validation.md, "
    "\"Elliptical drop\""))
def test_elliptical_drop_full_resolution():
    res = elliptical_drop(**FULL["elliptical_drop"])
    _no_error(res)
    assert res.a_error < 0.05 and res.b_error < 0.05, (res.a_error, res.b_error)

@pytest.mark.slow
def test_wave_and_vortex_full_resolution_corrected():
    """The corrected pressure gradient at the full resolution: the standing wave within
    2 % (measured +0.30 % with the recommended "akinci" settings) and the cell vortex
    never turning back (least ratio 0.69 with the mirrored wall; with the default one the
    residual filter and the two-step warm start damp it, as at the quick resolution)."""
    corrected = {"pressure_gradient": "corrected"}
    wave = standing_wave(**FULL["standing_wave"], solver={**RECOMMENDED, **corrected})
    _no_error(wave)
    assert abs(wave.period_rel_error) <= WAVE_PERIOD_TOL, wave.period_rel_error
    vortex = cell_vortex(**FULL["cell_vortex"],
                         solver={**corrected, "boundary_pressure": "mirrored"})
    _no_error(vortex)
    assert vortex.min_ratio >= VORTEX_KEEP_TOL, vortex.min_ratio


def test_scaled_scene_runs_the_same_steps_bit_for_bit():
    """Lengths scaled by s, times by sqrt(s) (gravity unchanged) and the viscosity by
    s^1.5 give the same flow; with s a power of 4 every operation scales exactly, so the
    positions over s are the same bits and the step counts the same: no absolute length
    or time is hidden in the step. Run to 4000 steps at dt_max, where an absolute
    tolerance on the summed time (1e-12 s) took an extra step at s = 256."""
    def run(s):
        r = s ** 0.5
        scene = Scene(spacing=0.1 * s, tank=Tank(lo=(0.0, 0.0), hi=(1.0 * s, 1.0 * s)),
                      blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0 * s, 0.5 * s))],
                      fluid=Fluid(viscosity=0.01 * s * r),
                      solver=Solver(dt_max=1e-3 * r), gravity_ramp=0.5 * r)
        sim = Simulation(scene)
        sim.advance(4.0 * r)
        return sim.step_count, sim.x / s, sim.v / r

    steps, x, v = run(1.0)
    assert steps == 4000
    for s in (1.0 / 256.0, 256.0):
        steps_s, x_s, v_s = run(s)
        assert steps_s == steps, (s, steps_s)
        assert np.array_equal(x_s, x) and np.array_equal(v_s, v), s

def _scene_with_bodies(method: str, s: float = 1.0, k: float = 1.0) -> Scene:
    """A 2 m x 1.5 m tank filled 0.5 m deep with a tilted box thrown in spinning, a heavy
    circle that sinks onto the floor (contacts), a kinematic paddle and the walls'
    friction (whose viscosity follows the derived speed of sound); lengths scaled by
    ``s``, times by ``sqrt(s)``, the viscosity by ``s^1.5`` and every density and mass
    by ``k``."""
    r = s ** 0.5
    return Scene(
        spacing=0.05 * s, tank=Tank(lo=(0.0, 0.0), hi=(2.0 * s, 1.5 * s)),
        blocks=[FluidBlock(lo=(0.0, 0.0), hi=(2.0 * s, 0.5 * s))],
        fluid=Fluid(density=1000.0 * k, viscosity=0.01 * s * r, boundary_friction=0.05),
        solver=Solver(method=method, dt_max=2e-3 * r), gravity_ramp=0.25 * r,
        bodies=[Body(parts=[Box(center=(0.6 * s, 0.9 * s), size=(0.2 * s, 0.2 * s),
                                angle=0.3)], density=800.0 * k, velocity=(0.5 * r, 0.0),
                     angular_velocity=1.0 / r),
                Body(parts=[Circle(center=(1.4 * s, 0.45 * s), radius=0.1 * s)],
                     mass=2500.0 * k * math.pi * (0.1 * s) ** 2),
                Body(parts=[Box(center=(1.8 * s, 0.6 * s), size=(0.1 * s, 0.4 * s))],
                     kind="kinematic",
                     motion=Oscillation(amplitude=(0.05 * s, 0.0), period=1.0 * r))])


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_scaled_scene_with_bodies_runs_the_same_bits(method):
    """The same scaling with bodies (:func:`_scene_with_bodies`): the same steps and bits
    at s = 1/256 and 256 as at 1."""
    def run(s):
        r = s ** 0.5
        sim = Simulation(_scene_with_bodies(method, s=s))
        sim.advance(1.0 * r)
        return (sim.step_count, sim.x / s, sim.v / r, sim.body_pos / s, sim.body_vel / r,
                sim.body_angle.copy())

    base = run(1.0)
    # the circle (radius 0.1) came down to the floor: with the default wall it touches the
    # floor through a film of fluid (scene.BOUNDARY_MODELS; measured 0.162 m)
    film = BOUNDARY_MODELS[Solver().boundary_pressure]["film"] or 0.0
    assert base[3][1, 1] < 0.1 + film * 0.05 + 0.01
    for s in (1.0 / 256.0, 256.0):
        out = run(s)
        assert out[0] == base[0], (s, out[0], base[0])
        for a, b in zip(out[1:], base[1:], strict=True):
            assert np.array_equal(a, b), s


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_scaled_densities_run_the_same_bits(method):
    """Every density (the fluid's rest density, the bodies' densities and masses) times k
    is the same flow with pressures times k; with k a power of 2, the same bits: no
    absolute density or pressure hides in a step (k = 1/1024 and 1024)."""
    def run(k):
        sim = Simulation(_scene_with_bodies(method, k=k))
        sim.advance(0.5)
        return (sim.step_count, sim.x.copy(), sim.v.copy(), sim.body_pos.copy(),
                sim.body_omega.copy(), sim.pressures / k)

    base = run(1.0)
    for k in (1.0 / 1024.0, 1024.0):
        out = run(k)
        assert out[0] == base[0], (k, out[0], base[0])
        for a, b in zip(out[1:], base[1:], strict=True):
            assert np.array_equal(a, b), k


def _turned(p, quarter_turns: int, shift=(0.0, 0.0), mirror: bool = False):
    """Point (or vector, with no shift) ``p`` mirrored in x if ``mirror``, turned by
    quarter_turns x 90 degrees, then shifted."""
    x, y = p
    if mirror:
        x = -x
    for _ in range(quarter_turns):
        x, y = -y, x
    return (x + shift[0], y + shift[1])


def _turned_back(p, quarter_turns: int, mirror: bool):
    """The inverse of :func:`_turned` for a vector (no shift)."""
    x, y = _turned(p, (4 - quarter_turns) % 4)
    return (-x, y) if mirror else (x, y)


def _moved_scene(method: str, shift=(0.0, 0.0), quarter_turns: int = 0,
                 mirror: bool = False) -> Scene:
    """The tank of :func:`_scene_with_bodies` (a box thrown in spinning, a heavy square
    sinking, a kinematic paddle pushing the surface), mirrored in x if ``mirror``, turned
    by quarter_turns x 90 degrees about the origin, gravity with it, and then shifted.
    Every solid is square or a rectangle, so that its sampling turns with it (a circle's
    particles start at a fixed angle)."""
    def at(p):
        return _turned(p, quarter_turns, shift, mirror)

    def vec(u):
        return _turned(u, quarter_turns, mirror=mirror)

    def span(lo, hi):
        a, b = np.array(at(lo)), np.array(at(hi))
        return tuple(np.minimum(a, b)), tuple(np.maximum(a, b))

    turn = quarter_turns * math.pi / 2.0
    sense = -1.0 if mirror else 1.0
    paddle = (0.1, 0.4) if quarter_turns % 2 == 0 else (0.4, 0.1)
    lo, hi = span((0.0, 0.0), (2.0, 1.5))
    return Scene(
        spacing=0.05, tank=Tank(lo=lo, hi=hi), blocks=[FluidBlock(*span((0.0, 0.0), (2.0, 0.5)))],
        gravity=vec((0.0, -9.81)),
        fluid=Fluid(viscosity=0.01, boundary_friction=0.05),
        solver=Solver(method=method, dt_max=2e-3), gravity_ramp=0.25,
        bodies=[Body(parts=[Box(center=at((0.6, 0.9)), size=(0.2, 0.2),
                                angle=sense * 0.3 + turn)],
                     density=800.0, velocity=vec((0.5, 0.0)), angular_velocity=sense * 1.0),
                Body(parts=[Box(center=at((1.4, 0.45)), size=(0.16, 0.16), angle=turn)],
                     density=2500.0),
                Body(parts=[Box(center=at((1.8, 0.6)), size=paddle)], kind="kinematic",
                     motion=Oscillation(amplitude=vec((0.05, 0.0)), period=1.0))])


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_a_moved_or_turned_scene_moves_the_same(method):
    """The same scene shifted by (3, 5) m, turned by 90 or 180 degrees (gravity too), or
    mirrored, is the same flow: after 40 steps (0.08 s) every fluid particle's velocity,
    mapped back, agrees with its counterpart's to 1e-9 m/s, and the bodies' too. These
    change only the last bits of the positions (and the order of the neighbours), so this
    asks that a step be a continuous function of them. It was not: the divergence solve
    left out particles by their neighbour count, and on the starting lattice pairs lie
    exactly at the support radius, so rounding decided whether the block's top row was in
    the solve; the shifted scene moved differently by 1e-2 m/s after one step. (The warm
    start, applied only where a particle is predicted compressed, is such a switch as
    well; it parts the runs later, at about step 120 to 170 here.)"""
    def run(shift, turns, mirror):
        sim = Simulation(_moved_scene(method, shift, turns, mirror))
        start = sim.x.copy()
        for _ in range(40):
            sim.step()
        x0 = np.array([_turned_back(p, turns, mirror) for p in start - np.array(shift)])
        v = np.array([_turned_back(u, turns, mirror) for u in sim.v])
        bv = np.array([_turned_back(u, turns, mirror) for u in sim.body_vel])
        omega = sim.body_omega * (-1.0 if mirror else 1.0)
        order = np.lexsort((np.round(x0[:, 0], 6), np.round(x0[:, 1], 6)))
        return x0[order], v[order], bv, omega, sim.step_count

    x0, v, bv, om, steps = run((0.0, 0.0), 0, False)
    assert np.abs(v).max() > 0.1  # the paddle and the bodies move the fluid
    for shift, turns, mirror in (((3.0, 5.0), 0, False), ((0.0, 0.0), 1, False),
                                 ((0.0, 0.0), 2, False), ((0.0, 0.0), 0, True)):
        case = (shift, turns, mirror)
        x1, v1, bv1, om1, steps1 = run(shift, turns, mirror)
        assert steps1 == steps, case
        assert np.abs(x1 - x0).max() < 1e-9, case  # the same lattice sites, matched
        assert np.abs(v1 - v).max() < 1e-9, (case, np.abs(v1 - v).max())
        assert np.abs(bv1 - bv).max() < 1e-9, case
        assert np.abs(om1 - om).max() < 1e-9, case


def test_get_state_set_state_continue_bit_identically():
    scene = Scene(spacing=0.05, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.4, 0.6))])
    sim = Simulation(scene)
    sim.run(0.1)
    state = sim.get_state()
    sim.run(0.2)
    x_ref = sim.positions.copy()
    sim.set_state(state)
    assert sim.time == pytest.approx(state["time"])
    sim.run(0.2)
    assert np.array_equal(sim.positions, x_ref)
    other = Simulation(Scene(spacing=0.1, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                             blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.4, 0.6))]))
    with pytest.raises(ValueError, match="not the same scene"):
        other.set_state(state)


def test_lid_driven_cavity_matches_ghia():
    """The lid-driven cavity at Re = 100 (DFSPH, which holds the full tank at its mean
    density, Simulation.confined; a sliding lid, Tank.lid_velocity, no-slip walls, Morris'
    Laplacian, L/dx = 80, 15 s from rest): the velocity along both centre lines, averaged
    over the last 3 s, within 5 % of the lid's speed of Ghia, Ghia & Shin (1982) at every
    point of theirs (measured 4.0 % and 4.3 %; WCSPH 3.9 % and 4.1 %; docs/validation.md,
    "Lid-driven cavity")."""
    from sph_gym.validation import QUICK, lid_driven_cavity

    res = lid_driven_cavity(**QUICK["lid_driven_cavity"])
    assert res.error is None, res.error
    assert res.method == "dfsph"
    assert not np.any(np.isnan(res.u)) and not np.any(np.isnan(res.v))
    assert res.u_error < 0.05 and res.v_error < 0.05, (res.u_error, res.v_error)


def test_lid_driven_cavity_with_the_recommended_akinci_settings():
    """The same cavity with the "akinci" wall and its recommended settings (the envs'
    solver). It ran away at 0.62 s (with the residual filter alone at 0.97 s) while the
    filter gave particles that were not compressed their compressed neighbours' increments
    (sph_gym.solvers.dfsph._filter_residual); measured since: 4.09 % and 4.36 %."""
    from sph_gym.validation import QUICK, lid_driven_cavity

    settings = dict(boundary_pressure="akinci", residual_filter=True, warm_start_steps=2)
    res = lid_driven_cavity(**QUICK["lid_driven_cavity"], solver=settings)
    assert res.error is None, res.error
    assert res.u_error < 0.05 and res.v_error < 0.05, (res.u_error, res.v_error)
