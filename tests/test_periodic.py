"""Periodic tanks (``Tank.periodic``): x wraps around with the tank's width as the period.
The neighbour search across the period's ends, the scene's rules, the compiled step
against the reference step, and the flow: a periodic channel is the same everywhere along
x, so rolling its fluid by whole spacings must roll the flow and change nothing else."""

import math

import numpy as np
import pytest
from test_stepper import assert_same, build  # noqa: F401 (build: a fixture)

from sph_gym import Box, Circle, Fluid, FluidBlock, Scene, SceneError, Simulation, Solid, Tank
from sph_gym.neighbors import Grid, brute_force_neighbors, find_neighbors
from sph_gym.rigid import Body
from sph_gym.scene import Solver
from sph_gym.validation import (
    CHANNEL_SAMPLES,
    FULL,
    QUICK,
    channel_flow,
    channel_profile,
    couette_flow,
    couette_profile,
)


def _sets(nb, n):
    return [set(nb.idx[nb.start[i]:nb.start[i + 1]].tolist()) for i in range(n)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_periodic_neighbours_are_the_nearest_images(seed):
    """Identical sets to brute force with nearest images in x: random points, points on
    the period's ends and on cell borders, a lattice, and another set of sources; and the
    same kernel values as the points moved by a whole period would give."""
    rng = np.random.default_rng(seed)
    period, h = 0.5, 0.05
    grid = Grid.covering((0.0, 0.0), (period, 0.3), h, period=period)
    assert grid.shape[0] == 10 and grid.cell * grid.shape[0] == pytest.approx(period)
    n = 600
    pts = np.c_[rng.uniform(0.0, period, n), rng.uniform(0.0, 0.3, n)]
    pts[:20, 0] = 0.0
    pts[20:40, 0] = np.nextafter(period, 0.0)
    pts[40:80, 0] = grid.cell * rng.integers(0, grid.shape[0], 40)
    pts[80:100, 1] = grid.cell * rng.integers(0, grid.shape[1], 20)
    lattice = np.stack(np.meshgrid((np.arange(20) + 0.5) * 0.025,
                                   (np.arange(8) + 0.5) * 0.025), -1).reshape(-1, 2)
    for q, s in ((pts, pts), (lattice, lattice), (pts, lattice)):
        nb = find_neighbors(q, s, grid, h)
        assert _sets(nb, len(q)) == brute_force_neighbors(q, s, h, period)
    # a pair across the ends has the kernel of the pair brought together
    nb = find_neighbors(pts, pts, grid, h)
    for i in range(40):
        for k in range(nb.start[i], nb.start[i + 1]):
            j = nb.idx[k]
            d = pts[i] - pts[j]
            d[0] -= period * round(d[0] / period)
            r = math.hypot(*d)
            assert r < h
            if r > 0.0:  # grad W points along the nearest image's separation
                g = nb.gw[k]
                assert abs(g[0] * d[1] - g[1] * d[0]) < 1e-9 * (abs(g).max() * r + 1e-300)
                assert g @ d <= 0.0


def _channel(method="dfsph", closed_top=False, bodies=False, **fluid):
    """Water down a periodic channel 0.4 m long; ``bodies``: a static box straddling the
    period's ends on the floor, a floating box straddling them too and a heavy circle
    rolling along the floor towards the static box's image."""
    solids, floaters = [], []
    if bodies:
        solids = [Solid(shape=Box(center=(0.0, 0.03), size=(0.1, 0.06)))]
        floaters = [Body(parts=[Box(center=(0.38, 0.2), size=(0.12, 0.06))], density=500.0),
                    Body(parts=[Circle(center=(0.29, 0.05), radius=0.04)], density=3000.0,
                         friction=0.3)]
    return Scene(spacing=0.025, tank=Tank(lo=(0.0, 0.0), hi=(0.4, 0.4), periodic=True,
                                          closed_top=closed_top),
                 blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.4, 0.2))], solids=solids,
                 bodies=floaters, fluid=Fluid(**fluid), gravity=(0.5, -9.81),
                 solver=Solver(method=method, dt_max=2e-3))


def test_periodic_tank_scene_rules():
    """What a periodic tank allows, refused with the key and what is allowed."""
    ok = _channel()
    assert ok.period == pytest.approx(0.4)
    lo, hi = ok.domain
    assert (lo[0], hi[0]) == (0.0, 0.4)
    # a body may straddle the period's ends (no side walls to start through), not the floor
    Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.4), periodic=True),
          blocks=[FluidBlock(hi=(0.4, 0.1))],
          bodies=[Body(parts=[Circle(center=(0.0, 0.3), radius=0.05)],
                       density=500.0)]).validate()
    with pytest.raises(SceneError, match="narrower than half the period"):
        Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.4), periodic=True),
              blocks=[FluidBlock(hi=(0.4, 0.1))],
              bodies=[Body(parts=[Box(center=(0.2, 0.3), size=(0.25, 0.05))],
                           density=500.0)]).validate()
    with pytest.raises(SceneError, match="sticks out of the tank"):
        Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.4), periodic=True),
              blocks=[FluidBlock(hi=(0.4, 0.1))],
              bodies=[Body(parts=[Circle(center=(0.0, 0.02), radius=0.05)],
                           density=500.0)]).validate()
    # bodies and solids that overlap only across the ends (circles at x = 0.02 and 0.37 in
    # a period of 0.4: 0.05 apart through the ends, radii 0.05) start inside each other
    for other in ([Solid(shape=Circle(center=(0.37, 0.3), radius=0.05))], []):
        bodies = [Body(parts=[Circle(center=(0.02, 0.3), radius=0.05)], density=500.0)]
        if not other:
            bodies.append(Body(parts=[Circle(center=(0.37, 0.3), radius=0.05)],
                               density=500.0))
        for periodic in (True, False):
            tank = (Tank(hi=(0.4, 0.4), periodic=True) if periodic
                    else Tank(lo=(-0.1, 0.0), hi=(0.5, 0.4)))
            scene = Scene(spacing=0.025, tank=tank,
                          blocks=[FluidBlock(hi=(0.4, 0.1))], solids=other, bodies=bodies)
            if periodic:
                with pytest.raises(SceneError, match=r"overlaps (solid\[0\]|body\[1\]) across "
                                   r"the periodic tank's ends by 0\.0[45]"):
                    scene.validate()
            else:
                scene.validate()  # apart where there are no ends to wrap across
    with pytest.raises(SceneError, match="whole number of spacings"):
        Scene(spacing=0.025, tank=Tank(hi=(0.41, 0.4), periodic=True),
              blocks=[FluidBlock(hi=(0.41, 0.1))]).validate()
    with pytest.raises(SceneError, match="three kernel supports"):
        Scene(spacing=0.025, tank=Tank(hi=(0.1, 0.4), periodic=True),
              blocks=[FluidBlock(hi=(0.1, 0.1))]).validate()
    with pytest.raises(SceneError, match="domain_lo x"):
        Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.4), periodic=True),
              blocks=[FluidBlock(hi=(0.4, 0.1))], domain_lo=(-0.1, -0.1),
              domain_hi=(0.4, 0.5)).validate()
    with pytest.raises(SceneError, match="tank.periodic must be true or false"):
        Scene.from_dict({"spacing": 0.025, "tank": {"hi": [0.4, 0.4], "periodic": 1},
                         "fluid_block": [{"hi": [0.4, 0.1]}]})
    # a file says it as the builder does, and reads back the same
    again = Scene.from_dict(ok.to_dict())
    assert again.tank.periodic and again.period == ok.period
    # a channel filled to its lid has no free surface: DFSPH holds it at its mean density
    # (one filled to 0.1 m of its 0.2 m is not confined)
    full = Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.2), periodic=True),
                 blocks=[FluidBlock(hi=(0.4, 0.2))])
    assert Simulation(full).confined and not Simulation(ok).confined
    Simulation(Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.2), periodic=True),
                     blocks=[FluidBlock(hi=(0.4, 0.2))], solver=Solver(method="wcsph")))


def test_periodic_walls_are_continuous_contours():
    """Floor and lid are sampled every period / n and link across the period's ends; their
    Akinci volumes are those of an endless straight row. (The default wall samples every
    half spacing, 32 particles a row over the 0.4 m period; the mirrored one every
    spacing, 16.)"""
    from sph_gym.boundary import straight_wall_volume

    scene = _channel(closed_top=True)
    sim = Simulation(scene)
    xb, nxt, prv = sim.xb, sim.boundary_next, sim.boundary_prev
    per_row = round(0.4 / scene.boundary_sampling)
    assert per_row == {"akinci": 32, "mirrored": 16}[scene.solver.boundary_pressure]
    assert len(xb) == 2 * per_row
    d = xb[nxt] - xb
    d[:, 0] -= 0.4 * np.round(d[:, 0] / 0.4)
    assert np.allclose(np.hypot(*d.T), 0.4 / per_row)
    floor = xb[:, 1] < 0.0
    assert np.all(d[floor, 0] < 0.0) and np.all(d[~floor, 0] > 0.0)  # the solid on the left
    assert np.all(prv[nxt] == np.arange(len(xb)))
    assert np.allclose(sim.Vb, straight_wall_volume(0.4 / per_row, sim.hb))


@pytest.mark.usefixtures("build")  # the threaded and the serial build
@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_compiled_step_is_bit_identical_to_reference_in_a_periodic_tank(method):
    """Fluid flowing down a periodic channel (a tilted gravity) with wall viscosity and
    Akinci's wall friction: every step crosses the period's ends."""
    scene = _channel(method, closed_top=(method == "wcsph"), boundary_viscosity=0.01,
                     boundary_friction=0.1)
    a, b = Simulation(scene), Simulation(scene)
    a.v[:, 0] = b.v[:, 0] = 0.5
    for k in range(120):
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)
    assert np.all((a.x[:, 0] >= 0.0) & (a.x[:, 0] <= 0.4))
    assert a.time * 0.5 > 0.4 / 16  # the fluid moved by more than a spacing


@pytest.mark.usefixtures("build")
@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_compiled_step_is_bit_identical_to_reference_with_bodies_across_the_ends(method):
    """A floating box and a static box straddling the period's ends, and a heavy circle
    rolled by the flow into the static box's image: the fluid's pressure, friction and
    wall viscosity on bodies, and contacts, across the ends."""
    scene = _channel(method, bodies=True, boundary_viscosity=0.01, boundary_friction=0.1)
    a, b = Simulation(scene), Simulation(scene)
    contacts = 0
    for k in range(150 if method == "dfsph" else 300):
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)
        contacts += a._may_touch(2.0 * scene.boundary_depth)
    assert contacts > 0
    assert np.all((a.body_pos[:, 0] >= 0.0) & (a.body_pos[:, 0] < 0.4))


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_a_rolled_periodic_channel_flows_the_same(method):
    """Rolling the fluid of a periodic channel by whole spacings (the floor's particles are
    a spacing apart, so they map onto themselves) rolls the flow and nothing else: after
    60 steps of a shear flow with a vortex in it, every particle's velocity agrees with
    its counterpart's to 1e-9 m/s. Particles that start next to the period's ends in one
    run start in the middle in another."""
    def run(roll):
        scene = _channel(method)
        scene.fluid.boundary_viscosity = 0.01
        sim = Simulation(scene)
        x0 = sim.x.copy()
        y = x0[:, 1]
        phase = 2.0 * math.pi * x0[:, 0] / 0.4
        sim.v[:, 0] = 0.3 * y / 0.2 + 0.1 * np.sin(phase) * np.cos(math.pi * y / 0.2)
        sim.v[:, 1] = 0.05 * np.cos(phase) * np.sin(math.pi * y / 0.2)
        sim.x[:, 0] = (x0[:, 0] + roll * 0.025) % 0.4
        for _ in range(60):
            sim.step()
        back = (sim.x[:, 0] - roll * 0.025) % 0.4
        return np.c_[back, sim.x[:, 1]], sim.v.copy()

    x, v = run(0)
    assert np.abs(v).max() > 0.2
    for roll in (1, 5, 8):
        x1, v1 = run(roll)
        dx = x1 - x
        dx[:, 0] -= 0.4 * np.round(dx[:, 0] / 0.4)
        assert np.abs(dx).max() < 1e-9, roll
        assert np.abs(v1 - v).max() < 1e-9, (roll, np.abs(v1 - v).max())


def test_periodic_state_is_saved_and_restored_exactly(tmp_path):
    sim = Simulation(_channel())
    sim.run(0.1)
    sim.save(tmp_path / "state.npz")
    sim.run(0.2)
    other = Simulation.load(tmp_path / "state.npz")
    assert other.scene.tank.periodic
    other.run(0.2)
    assert np.array_equal(other.positions, sim.positions)
    assert np.array_equal(other.velocities, sim.velocities)


def test_channel_profile_solves_the_open_channel_problem():
    """The series of sph_gym.validation.channel_profile: at rest at t = 0, the parabola
    g y (2 H - y) / (2 nu) at late times, no slip at the floor, no shear at the surface,
    and u_t = nu u_yy + g in between (central differences)."""
    g, nu, H = 0.5, 0.05, 0.2
    y = np.linspace(0.0, H, 81)
    steady = g / (2 * nu) * y * (2 * H - y)
    assert np.abs(channel_profile(y, 0.0, g, nu, H)).max() < 1e-3 * steady.max()
    assert np.allclose(channel_profile(y, 50.0, g, nu, H), steady, atol=1e-12)
    for t in (0.05, 0.3, 1.0):
        u = channel_profile(y, t, g, nu, H)
        assert u[0] == pytest.approx(0.0, abs=1e-12)
        dy, dt = y[1] - y[0], 1e-5
        above, below = channel_profile(np.array([H + dy, H - dy]), t, g, nu, H)
        assert abs(above - below) < 1e-9  # du/dy = 0 at the surface: even about it
        u_t = (channel_profile(y, t + dt, g, nu, H) - channel_profile(y, t - dt, g, nu, H)) / (
            2 * dt)
        u_yy = (u[2:] - 2 * u[1:-1] + u[:-2]) / dy**2
        assert np.abs(u_t[1:-1] - nu * u_yy - g).max() < 1e-3 * g


@pytest.mark.parametrize("gradient", [
    pytest.param("symmetric", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): the flow reaches its steady profile too early, 9.8 % of the "
        "surface speed ahead at t = 2 T (H/dx = 16; the same at H/dx = 32 and with WCSPH): "
        "the symmetric pressure push gives the sheared lattice an elastic stiffness that "
        "carries momentum faster than viscosity; the corrected push takes it to 3.0 %; see "
        "docs/validation.md, \"Channel flow\""))),
    "corrected"])
def test_channel_flow_matches_the_series_solution(gradient):
    """An open channel flow from rest in a periodic tank (no-slip floor, Morris'
    Laplacian) follows the series solution within 5 % of its steady surface speed, at
    every row and sample (measured with the corrected push: 3.0 %, at the steady surface)."""
    res = channel_flow(**QUICK["channel_flow"], solver={"pressure_gradient": gradient})
    assert res.error is None, res.error
    assert len(res.sample_errors) == len(CHANNEL_SAMPLES)
    assert res.profile[-1, -1] > 0.9 * res.speed  # it got going
    assert res.max_error <= 0.05, res.sample_errors.round(4).tolist()


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_plane_poiseuille_flow_without_hydrostatic_pressure(method):
    """Plane Poiseuille flow from rest in a closed periodic channel (no-slip floor and
    lid, no gravity across the channel) follows the series within 5 % of its centre speed
    with the default push (measured: WCSPH 1.7 % up to t = 2 T, 3.9 % at 4 T; DFSPH, which
    holds the full channel at its mean density, Simulation.confined, 3.3 % at 4 T at
    depth 0.2 m): the lid, the confined fluid and the viscosity across the period's ends.
    Without hydrostatic pressure the lattice has no shear stiffness to speak of; with
    gravity across the channel the same flow is 5.4 % ahead at t = 2 T (docs/validation.md,
    "Channel flow")."""
    res = channel_flow(**QUICK["channel_flow"], depth=0.1, closed=True, vertical_gravity=0.0,
                       solver={"method": method})
    assert res.error is None, res.error
    assert res.profile[-1].max() > 0.9 * res.speed
    assert res.max_error <= 0.05, res.sample_errors.round(4).tolist()


def test_couette_profile_solves_the_couette_problem():
    """The series of sph_gym.validation.couette_profile: at rest at t = 0 (but at the lid),
    the line U y / L at late times, u = 0 at the floor and U at the lid at every time, and
    u_t = nu u_yy in between (central differences)."""
    U, nu, L = 0.2, 0.05, 0.2
    y = np.linspace(0.0, L, 81)
    # (at t = 0 the series converges slowly, as 1 / n: 400 terms leave 0.5 % of U at 0.9 L)
    assert np.abs(couette_profile(y[:-8], 0.0, U, nu, L)).max() < 6e-3 * U
    assert np.allclose(couette_profile(y, 50.0, U, nu, L), U * y / L, atol=1e-12)
    for t in (0.05, 0.1, 0.5):
        u = couette_profile(y, t, U, nu, L)
        assert u[0] == pytest.approx(0.0, abs=1e-12) and u[-1] == pytest.approx(U, abs=1e-9)
        dy, dt = y[1] - y[0], 1e-6
        u_t = (couette_profile(y, t + dt, U, nu, L) - couette_profile(y, t - dt, U, nu, L)) / (
            2 * dt)
        u_yy = (u[2:] - 2 * u[1:-1] + u[:-2]) / dy**2
        assert np.abs(u_t[1:-1] - nu * u_yy).max() < 1e-3 * np.abs(u_t).max()


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_couette_flow_matches_the_series_solution(method):
    """Plane Couette flow from rest in a periodic channel (a no-slip floor and a no-slip
    lid sliding at U, Tank.lid_velocity, no gravity) follows the series solution within
    5 % of U at every row and sample (measured at L/dx = 16: DFSPH, which holds the full
    channel at its mean density, Simulation.confined, 0.70 %; WCSPH 0.69 %, 0.63 % at
    L/dx = 32): the sliding lid drives the flow through the wall's viscosity."""
    res = couette_flow(**QUICK["couette_flow"], solver={"method": method})
    assert res.method == method
    assert res.error is None, res.error
    assert len(res.sample_errors) == len(CHANNEL_SAMPLES)
    assert res.profile[-1, -1] > 0.8 * res.speed  # the top row is carried along
    assert res.max_error <= 0.05, res.sample_errors.round(4).tolist()


def test_lid_velocity_rules_and_the_sliding_lid():
    """Tank.lid_velocity: it needs a lid, reads back from a scene file, moves only the lid's
    particles (which stay where they are), and drives a lid-driven cavity: the fluid under
    the lid follows it, the fluid at the floor flows back."""
    with pytest.raises(SceneError, match="lid_velocity .* needs a lid"):
        Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.4), closed_top=False, lid_velocity=0.1),
              blocks=[FluidBlock(hi=(0.4, 0.2))]).validate()
    with pytest.raises(SceneError, match="tank.lid_velocity must be a number"):
        Scene.from_dict({"spacing": 0.025, "tank": {"hi": [0.4, 0.4], "lid_velocity": "1"},
                         "fluid_block": [{"hi": [0.4, 0.1]}]})
    scene = Scene(spacing=0.025, tank=Tank(hi=(0.4, 0.4), lid_velocity=0.5), gravity=(0, 0),
                  blocks=[FluidBlock(hi=(0.4, 0.4))], solver=Solver(method="wcsph"))
    scene.fluid.viscosity = scene.fluid.boundary_viscosity = 0.02
    assert Scene.from_dict(scene.to_dict()).tank.lid_velocity == 0.5
    assert scene.speed_of_sound == pytest.approx(5.0)  # ten times the lid's speed
    sim = Simulation(scene)
    assert sim.runaway_speed >= 10 * 0.5  # fluid carried at the lid's speed is no runaway
    xb0 = sim.boundary_positions.copy()
    lid = sim.vb[:, 0] != 0.0
    top = 0.4 + scene.boundary_depth
    assert np.all(sim.vb[lid] == (0.5, 0.0)) and np.allclose(sim.xb[lid, 1], top)
    assert np.count_nonzero(np.isclose(sim.xb[:, 1], top)) == np.count_nonzero(lid)
    sim.run(0.5)
    assert np.array_equal(sim.boundary_positions, xb0)
    assert np.all(sim.vb[lid] == (0.5, 0.0)) and not np.any(sim.vb[~lid])
    x, v = sim.positions, sim.velocities
    assert v[x[:, 1] > 0.35, 0].mean() > 0.1
    assert v[x[:, 1] < 0.1, 0].mean() < 0.0


@pytest.mark.slow
def test_channel_flow_full_resolution():
    """The channel flow at H/dx = 32 with the corrected push and the mirrored wall, within
    5 % of the surface speed everywhere (measured 3.1 %)."""
    res = channel_flow(**FULL["channel_flow"], solver={"pressure_gradient": "corrected",
                                                       "boundary_pressure": "mirrored"})
    assert res.error is None, res.error
    assert res.max_error <= 0.05, res.sample_errors.round(4).tolist()


def test_fluid_is_kept_out_of_a_periodic_floor_across_the_ends():
    """A fluid particle pushed into the floor is put back in front of it, at the period's
    ends (over the floor's segment that runs across them) as in the middle."""
    sim = Simulation(_channel())
    target = sim.keep_out[0]
    floor_y = float(sim.xb[:, 1].min())
    low = np.argsort(sim.x[:, 1])[:3]
    for i, x in zip(low, (1e-4, 0.4 - 1e-4, 0.2), strict=True):
        sim.x[i] = (x, floor_y + 0.2 * target)
        sim.v[i] = (0.0, -1.0)
    assert sim._keep_out() == 3
    assert np.allclose(sim.x[low, 1], floor_y + target)
    assert np.allclose(sim.v[low, 1], 0.0)


@pytest.mark.parametrize("method, wall", [("dfsph", "akinci"), ("dfsph", "mirrored"),
                                          ("wcsph", "mirrored")])
def test_a_rolled_periodic_channel_with_bodies_moves_the_same(method, wall):
    """The channel of floating, rolling and static bodies rolled by whole spacings (fluid,
    walls, solid and bodies alike) is the same flow: after 80 steps the fluid's and the
    bodies' velocities agree with the unrolled run's to 1e-9 m/s, and the bodies' centres,
    rolled back, to 1e-9 m. The rolled run sums its pairs in another order, and the
    contacts grow that rounding: with WCSPH and the "akinci" wall the floating box's
    centre differs by 1.4e-9 m (the rest by 3e-11 or less), so that pair is not run at
    this bound."""
    def run(roll):
        scene = _channel(method, bodies=True, boundary_viscosity=0.01)
        scene.solver.boundary_pressure = wall
        sim = Simulation(scene)
        shift = roll * 0.025
        sim.x[:, 0] = (sim.x[:, 0] + shift) % 0.4
        static = slice(0, sim.first_body_particle)
        sim.xb[static, 0] += shift  # past the end: binned where its image lies
        sim.body_pos[:, 0] = (sim.body_pos[:, 0] + shift) % 0.4
        sim.body_pos0[:, 0] = sim.body_pos[:, 0]
        for _ in range(80):
            sim.step()
        back = (sim.body_pos[:, 0] - shift) % 0.4
        return sim.v.copy(), sim.body_vel.copy(), sim.body_omega.copy(), back

    v, bv, om, bx = run(0)
    assert np.abs(bv).max() > 0.05
    for roll in (3, 8, 13):
        v1, bv1, om1, bx1 = run(roll)
        assert np.abs(v1 - v).max() < 1e-9, (roll, np.abs(v1 - v).max())
        assert np.abs(bv1 - bv).max() < 1e-9, roll
        assert np.abs(om1 - om).max() < 1e-9, roll
        d = bx1 - bx
        assert np.abs(d - 0.4 * np.round(d / 0.4)).max() < 1e-9, roll


def test_boundary_positions_are_shown_inside_the_period():
    """A solid straddling the period's ends keeps particles beyond them inside the
    simulation; Simulation.boundary_positions (what videos and envs draw) brings them in."""
    sim = Simulation(_channel(bodies=True))
    assert sim.xb[:, 0].min() < 0.0 or sim.xb[:, 0].max() >= 0.4
    shown = sim.boundary_positions
    assert np.all((shown[:, 0] >= 0.0) & (shown[:, 0] < 0.4))
    d = shown[:, 0] - sim.xb[:, 0]
    assert np.allclose(d - 0.4 * np.round(d / 0.4), 0.0, atol=1e-12)
    assert np.array_equal(shown[:, 1], sim.xb[:, 1])
