"""Contacts between solids: a body on a wall is held along the wall's surface normal, so
that it slides freely without friction and obeys Coulomb's law with it. Small dry scenes
(one fluid particle far away, since a scene needs fluid): a few seconds each."""

import math

import numpy as np
import pytest

from sph_gym import Box, FluidBlock, Polygon, Scene, Simulation, Solid, Solver, Tank
from sph_gym.boundary import contour_links, tank_links
from sph_gym.rigid import Body, contact_constraints, surface_separation

DX = 0.025
G = 9.81
W, H = 0.2, 0.1  # the box


def _on_floor(friction, bodies=None, boundary_pressure="mirrored"):
    box = Body(parts=[Box(center=(0.4, 0.5 * H), size=(W, H))], density=1000.0,
               friction=friction)
    scene = Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(1.5, 0.4)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(DX, DX))],
                  bodies=[box] + (bodies or []),
                  solver=Solver(boundary_pressure=boundary_pressure))
    sim = Simulation(scene)
    sim.run(0.2)  # settle
    return sim


def _push(sim, force, duration=0.4, body=0):
    """Hold ``force`` on the body for ``duration``; (velocity gained, displacement, largest
    vertical excursion, largest tilt)."""
    x0, y0, t0 = sim.body_pos[body].copy(), sim.body_pos[body, 1], sim.time
    v0 = sim.body_vel[body].copy()
    sim.apply_force(body, force=force)
    dy, tilt = [0.0], [0.0]

    def watch(s, info):
        dy.append(abs(s.body_pos[body, 1] - y0))
        tilt.append(abs(s.body_angle[body]))

    sim.run(t0 + duration, callback=watch)
    return (sim.body_vel[body] - v0, sim.body_pos[body] - x0, max(dy), max(tilt),
            sim.time - t0)


def test_a_box_rests_on_the_floor_at_the_contact_distance():
    """Its particles do not sink into the gaps of the floor's: its centre is half its
    height above the true floor, and it is at rest."""
    sim = _on_floor(0.5)
    assert sim.body_pos[0, 1] == pytest.approx(0.5 * H, abs=1e-6)
    assert np.hypot(*sim.body_vel[0]) < 1e-6
    assert abs(sim.body_omega[0]) < 1e-5


def _corner_landing(side, wall="mirrored", steps=60):
    """A box tilted by 0.3 rad dropped in air onto its corner, ``side`` = +1 or -1 for the
    scene mirrored in x (tank, box and a speck of fluid far away), ``steps`` steps of
    5 ms: it lands at about 2 m/s and comes to rest. The box's (vx, vy, omega) after every
    step."""
    box = Body(parts=[Box(center=(side * 0.4, 0.3), size=(W, H), angle=side * 0.3)],
               density=600.0)
    lo, hi = sorted((side * -1.0, side * -0.96))
    scene = Scene(spacing=0.04, tank=Tank(lo=(-1.0, 0.0), hi=(1.0, 1.5)),
                  blocks=[FluidBlock(lo=(lo, 0.0), hi=(hi, 0.04))], bodies=[box],
                  solver=Solver(dt_max=5e-3, boundary_pressure=wall))
    sim = Simulation(scene)
    motion = []
    for _ in range(steps):
        sim.step()
        motion.append((*sim.body_vel[0], sim.body_omega[0]))
    return sim, np.array(motion)


@pytest.mark.parametrize("wall, steps", [("mirrored", 60), ("akinci", 120)])
def test_a_landing_is_the_same_in_the_mirror(wall, steps):
    """The contacts' impulses are solved to convergence, so the same landing mirrored gives
    the mirrored motion at every step: the order of the contact points, which the mirror
    reverses, does not matter. With a fixed 10 sweeps the two boxes' velocities differed
    by up to 0.11 m/s and their spins by 1.5 rad/s after the impact. On the "akinci" wall's
    surface, sampled every half spacing, the box slides longer after the impact (0.046 m/s
    after 60 steps; at rest, 1e-15 m/s, after 120)."""
    a, ma = _corner_landing(1.0, wall, steps)
    b, mb = _corner_landing(-1.0, wall, steps)
    impact = np.max(np.abs(ma[:, 1]))
    assert impact > 1.9
    assert a.body_pos[0, 1] < 0.06 and np.hypot(*a.body_vel[0]) < 1e-3  # landed, at rest
    tol = 1e-5 * impact
    assert np.max(np.abs(ma[:, 0] + mb[:, 0])) < tol
    assert np.max(np.abs(ma[:, 1] - mb[:, 1])) < tol
    assert np.max(np.abs(ma[:, 2] + mb[:, 2])) * W < tol

@pytest.mark.parametrize("wall, t_end", [("mirrored", 0.6), ("akinci", 1.0)])
def test_a_deep_overlap_is_pushed_out_at_a_bounded_speed(wall, t_end):
    """A box pushed two contact distances into the floor (its particles that far past
    the floor's surface), stepped at 0.5 ms. Baumgarte's bias alone, 0.2 * 2 d0 / dt,
    threw it out at 26 m/s. Each contact's push is capped at rigid.CONTACT_PUSH_SPEED;
    the floor's particles inside the box push along several normals, which add up to
    more at the centre of mass (measured 1.65 m/s with the mirrored wall, 1.80 m/s with
    "akinci", with spin: 10 and 14 rad/s). The overlap is still removed: back at the
    contact distance within 0.5 s of the push (the mirrored wall) and 0.9 s ("akinci":
    the box thrown spinning harder lands later; 9 contact distances up after 0.5 s)."""
    from sph_gym.rigid import CONTACT_PUSH_SPEED

    box = Body(parts=[Box(center=(0.4, 0.5 * H), size=(W, H))], density=1000.0)
    sim = Simulation(Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(1.5, 0.4)),
                           blocks=[FluidBlock(lo=(0.0, 0.0), hi=(DX, DX))], bodies=[box],
                           solver=Solver(dt_max=5e-4, boundary_pressure=wall)))
    sim.run(0.1)  # settled at the contact distance
    d0 = sim.contact_distance
    rest = sim.body_pos[0, 1]
    sim.body_pos[0, 1] -= 2.0 * d0
    fastest = 0.0
    while sim.time < t_end:
        sim.step()
        fastest = max(fastest, float(np.hypot(*sim.body_vel[0])))
    assert fastest < 2.0 * CONTACT_PUSH_SPEED, fastest
    assert abs(sim.body_pos[0, 1] - rest) < 0.1 * d0, (sim.body_pos[0, 1] - rest) / d0


def test_frictionless_box_slides_with_f_over_m():
    sim = _on_floor(0.0)
    m = sim.body_mass[0]
    dv, _, dy, tilt, T = _push(sim, (0.1 * m * G, 0.0))
    assert dv[0] == pytest.approx(0.1 * G * T, rel=0.01), dv
    assert abs(dv[1]) < 1e-6 and dy < 1e-6 and tilt < 1e-6, (dv, dy, tilt)


def test_friction_holds_below_mu_m_g_and_slides_above():
    mu = 0.3
    sim = _on_floor(mu)
    m = sim.body_mass[0]
    state = sim.get_state()
    _, moved, dy, tilt, _ = _push(sim, (0.9 * mu * m * G, 0.0))
    assert abs(moved[0]) < 1e-6, moved
    assert dy < 1e-6 and tilt < 1e-5, (dy, tilt)
    sim.set_state(state)
    dv, _, dy, _, T = _push(sim, (1.6 * mu * m * G, 0.0))
    assert dv[0] == pytest.approx(0.6 * mu * G * T, rel=0.02), dv
    assert dy < 1e-5, dy


@pytest.mark.parametrize("boundary_pressure", ["mirrored", "akinci"])
def test_a_box_slides_on_a_box(boundary_pressure):
    """Body-body: a frictionless box on a box that sits on the floor with friction slides
    off it with F / m; the box below stays (with either boundary model's sampling: the
    "akinci" model's half-spacing particles give twice the contacts, and twice the sweeps;
    with ten sweeps the box below crept 3.8e-5 m)."""
    top = Body(parts=[Box(center=(0.4, 1.5 * H), size=(0.5 * W, H))], density=1000.0,
               friction=0.0)
    sim = _on_floor(0.5, bodies=[top], boundary_pressure=boundary_pressure)
    assert sim.body_pos[1, 1] == pytest.approx(1.5 * H, abs=1e-5)
    m = sim.body_mass[1]
    below = sim.body_pos[0].copy()
    dv, moved, dy, tilt, T = _push(sim, (0.1 * m * G, 0.0), duration=0.3, body=1)
    assert dv[0] == pytest.approx(0.1 * G * T, rel=0.01), dv
    # a stack converges more slowly in the iterations, and the top's contacts change as
    # its particles pass the lower box's: it jiggles by 5e-6 m and 1.05e-4 rad (measured)
    assert dy < 2e-5 and tilt < 3e-4, (dy, tilt)
    assert np.hypot(*(sim.body_pos[0] - below)) < 1e-5, sim.body_pos[0] - below


def _on_ramp(angle, friction):
    """A box at rest on a static ramp (a triangle on the tank's floor) rising at
    ``angle``."""
    x0, x1 = 0.1, 1.3
    ramp = Polygon([(x0, 0.0), (x1, 0.0), (x1, (x1 - x0) * math.tan(angle))])
    c, s = math.cos(angle), math.sin(angle)
    foot = np.array([x0 + 0.7 * (x1 - x0), 0.7 * (x1 - x0) * math.tan(angle)])
    centre = foot + 0.5 * H * np.array([-s, c])
    box = Body(parts=[Box(center=centre, size=(W, H), angle=angle)], density=1000.0,
               friction=friction)
    scene = Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(1.4, 0.8)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(DX, DX))],
                  solids=[Solid(shape=ramp)], bodies=[box])
    return Simulation(scene)


@pytest.mark.parametrize("friction", [0.0, 0.2])
def test_a_box_slides_down_a_ramp_below_its_friction_angle(friction):
    angle = 0.4  # tan = 0.42
    sim = _on_ramp(angle, friction)
    start = sim.body_pos[0].copy()
    sim.run(0.4)
    along = np.array([math.cos(angle), math.sin(angle)])
    a = G * (math.sin(angle) - friction * math.cos(angle))
    v = float(sim.body_vel[0] @ along)
    assert v == pytest.approx(-a * sim.time, rel=0.02), (v, -a * sim.time)
    # it stays on the ramp's surface, not lifting off or tilting
    normal = np.array([-math.sin(angle), math.cos(angle)])
    assert abs(float((sim.body_pos[0] - start) @ normal)) < 1e-4
    assert abs(sim.body_angle[0]) < 1e-3  # the angle is relative to the initial pose


def test_a_box_stays_on_a_ramp_steeper_than_its_friction():
    angle = 0.4
    sim = _on_ramp(angle, 0.6)  # tan 0.4 = 0.42 < 0.6
    start = sim.body_pos[0].copy()
    sim.run(0.5)
    assert np.hypot(*(sim.body_pos[0] - start)) < 1e-4
    assert np.hypot(*sim.body_vel[0]) < 1e-4


def test_contours_run_with_the_solid_on_their_left():
    """The floor's normal points up into the tank and a body's bottom's down out of it."""
    sim = _on_floor(0.5)
    nxt = sim.boundary_next
    floor = [k for k in range(sim.first_body_particle)
             if nxt[k] >= 0 and abs(sim.xb[k, 1] - sim.xb[nxt[k], 1]) < 1e-12
             and sim.xb[k, 1] < 0.0]
    assert floor
    for k in floor:
        e = sim.xb[nxt[k]] - sim.xb[k]
        assert e[1] == 0.0 and e[0] < 0.0  # outward normal (e_y, -e_x) = up
    body = np.nonzero(sim.body_of == 0)[0]
    bottom = [k for k in body if abs(sim.xb[k, 1] - sim.xb[nxt[k], 1]) < 1e-9
              and sim.xb[k, 1] < sim.body_pos[0, 1]]
    assert bottom
    for k in bottom:
        assert sim.xb[nxt[k], 0] > sim.xb[k, 0]  # normal down
    n_, p_ = contour_links(4)
    assert n_.tolist() == [1, 2, 3, 0] and p_.tolist() == [3, 0, 1, 2]
    n_, p_ = tank_links(3, closed_top=False)
    assert n_.tolist() == [-1, 0, 1] and p_.tolist() == [1, 2, -1]


def test_surface_separation_flat_side_and_corner():
    """Against a square (corner particles 0..3, counter-clockwise, one particle per side
    between them): a point above its top side is at its height above it along (0, 1)
    wherever it lies; a corner point beyond a corner at its distance from the corner; a
    point on a flat side does not take the corner's disc."""
    sq = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]], float)
    nxt, prv = contour_links(8)
    single = np.array([[0.5, 2.3], [2.2, 2.2]])  # lone particles: corners of themselves
    xb = np.concatenate([sq, single])
    nxt = np.concatenate([nxt, [-1, -1]])
    prv = np.concatenate([prv, [-1, -1]])
    found, nx, ny, d = surface_separation(8, 5, xb, nxt, prv, 0.5, 0.6)  # above side 5-6
    assert found and (nx, ny) == (0.0, 1.0) and d == pytest.approx(0.3)
    found, *_ = surface_separation(8, 4, xb, nxt, prv, 0.5, 0.6)  # owned by particle 5
    assert not found
    found, nx, ny, d = surface_separation(9, 4, xb, nxt, prv, 0.5, 0.6)  # beyond corner 4
    assert found and d == pytest.approx(0.2 * math.sqrt(2.0))
    assert (nx, ny) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    # particle 5 (a flat side) against lone particle 8: lone 8 is a disc, but 5 is not a
    # corner, so 8's disc does not hold 5 (5's side holds 8, the other way round)
    found, *_ = surface_separation(5, 8, xb, nxt, prv, 0.5, 0.6)
    assert not found
    point, surface, normal, sep = contact_constraints(np.array([5]), np.array([8]), xb, nxt,
                                                      prv, 0.5, 0.6)
    assert point.tolist() == [8] and surface.tolist() == [5]
    assert normal.tolist() == [[0.0, 1.0]] and sep == pytest.approx([0.3])


def test_contacts_rerun_bit_identically():
    def run():
        sim = _on_ramp(0.4, 0.2)
        sim.run(0.2)
        return sim

    a, b = run(), run()
    assert np.array_equal(a.body_pos, b.body_pos)
    assert np.array_equal(a.body_vel, b.body_vel)
    assert np.array_equal(a.body_omega, b.body_omega)


def test_a_compound_body_s_contour_ends_where_its_parts_join():
    """Two overlapping boxes: the particles of one inside the other are left out, the
    contours end there (-1), and next and prev are each other's inverse elsewhere."""
    body = Body(parts=[Box(center=(0.0, 0.0), size=(0.4, 0.1)),
                       Box(center=(0.0, 0.1), size=(0.1, 0.3))], density=500.0)
    x, nxt, prv = body.sample_contours(DX, 0.61 * DX)
    assert len(x) == len(body.sample(DX, 0.61 * DX))
    assert np.sum(nxt < 0) == np.sum(prv < 0) > 0
    for k in range(len(x)):
        if nxt[k] >= 0:
            assert prv[nxt[k]] == k
            assert np.hypot(*(x[nxt[k]] - x[k])) <= DX * (1 + 1e-9)
        if prv[k] >= 0:
            assert nxt[prv[k]] == k
