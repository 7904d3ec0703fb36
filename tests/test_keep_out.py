"""Fluid kept out of solids where the boundary's pressure cannot hold it (lone particles):
sph_gym.coupling.keep_fluid_out, run after every step."""

import numpy as np
import pytest

from sph_gym import Box, FluidBlock, Scene, Simulation, Solid, Solver, Tank
from sph_gym.coupling import KEEP_OUT_MARGIN
from sph_gym.rigid import Body

DX = 0.025


def _one_particle(at, velocity=(0.0, 0.0)):
    """A fluid block holding exactly one particle, centred at ``at``."""
    x, y = at
    return FluidBlock(lo=(x - 0.5 * DX, y - 0.5 * DX), hi=(x + 0.5 * DX, y + 0.5 * DX),
                      velocity=velocity)


def _box_outside(p, center, size):
    """How far point p is outside the box (negative: inside), along the nearest face."""
    d = np.abs(np.asarray(p) - center) - 0.5 * np.asarray(size)
    return float(np.max(d)) if np.max(d) < 0.0 else float(np.hypot(*np.maximum(d, 0.0)))


# The tests that need a lone particle to reach the margin use the mirrored wall, which
# lets one sink that far; the "akinci" wall holds it off by its own pressure (last test).
MIRRORED = Solver(boundary_pressure="mirrored")


def test_a_lone_particle_rests_on_a_box_at_the_margin_outside_its_surface():
    center, size = np.array([0.25, 0.1]), (0.2, 0.1)
    scene = Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(0.5, 0.5)),
                  blocks=[_one_particle((0.25, 0.3))], solids=[Solid(shape=Box(
                      center=tuple(center), size=size))], solver=MIRRORED)
    sim = Simulation(scene)
    assert sim.n_fluid == 1
    closest, kept = np.inf, 0
    while sim.time < 0.8:
        info = sim.step()
        kept += info.kept_out
        closest = min(closest, _box_outside(sim.positions[0], center, size))
    assert kept > 0, "the particle never reached the box"
    # held at the margin, at rest: without the correction it sank 0.27 dx into the box
    assert closest > (KEEP_OUT_MARGIN - 1e-6) * DX, closest / DX
    top = center[1] + 0.5 * size[1]
    assert sim.positions[0, 1] - top == pytest.approx(KEEP_OUT_MARGIN * DX, abs=1e-9)
    assert sim.positions[0, 0] == pytest.approx(0.25, abs=1e-9)
    assert np.hypot(*sim.velocities[0]) < 1e-9


@pytest.mark.parametrize("wall", ["mirrored", "akinci"])
def test_a_lone_particle_falling_past_a_box_corner_is_never_inside(wall):
    """Dropped just beside the box's edge (0.05 spacings out): it is never inside the box.
    The corner deflects it, and it falls to the floor: beside the box with the mirrored
    wall, and with the "akinci" wall, whose layer lies 0.13 spacings deep instead of
    0.61, into the gap under the box (measured: on the floor at x = 0.318 m, the box's
    edge at 0.35 m and its underside 2 spacings up)."""
    center, size = np.array([0.25, 0.1]), (0.2, 0.1)
    right = center[0] + 0.5 * size[0]
    scene = Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(0.5, 0.5)),
                  blocks=[_one_particle((right + 0.05 * DX, 0.3))],
                  solids=[Solid(shape=Box(center=tuple(center), size=size))],
                  solver=Solver(boundary_pressure=wall))
    sim = Simulation(scene)
    closest = np.inf
    while sim.time < 0.8:
        sim.step()
        closest = min(closest, _box_outside(sim.positions[0], center, size))
    assert closest > 0.0, closest / DX
    assert sim.positions[0, 1] < 0.5 * DX + 1e-6
    assert (sim.positions[0, 0] > right) == (wall == "mirrored"), sim.positions[0]


def test_a_lone_particle_in_a_tank_corner_stays_outside_both_walls():
    """Pulled down and to the left: it slides down the left wall, held at the margin, into
    the corner (whose two walls of boundary particles then push it off)."""
    scene = Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(0.5, 0.5)),
                  blocks=[_one_particle((0.5 * DX, 0.2))], gravity=(-6.0, -9.81))
    sim = Simulation(scene)
    low = np.inf
    while sim.time < 0.6:
        sim.step()
        low = min(low, float(np.min(sim.positions[0])))
    assert low > (KEEP_OUT_MARGIN - 1e-6) * DX, low / DX


def test_the_correction_keeps_momentum_and_the_third_law():
    """No gravity, no walls: a lone particle thrown at a free body. The body takes what
    the particle loses, and the step's fluid impulse on the body says so."""
    body = Body(parts=[Box(center=(0.0, 0.0), size=(0.1, 0.1))], density=500.0)
    scene = Scene(spacing=DX, gravity=(0.0, 0.0), domain_lo=(-1.0, -1.0), domain_hi=(1.0, 1.0),
                  blocks=[_one_particle((0.02, 0.15), velocity=(0.0, -2.0))], bodies=[body],
                  solver=MIRRORED)
    sim = Simulation(scene)
    mass = sim.mass
    kept, worst, third = 0, 0.0, 0.0
    p_start = mass * sim.v[0] + sim.body_mass[0] * sim.body_vel[0]
    while sim.time < 0.2:
        pf = mass * sim.v[0].copy()
        info = sim.step()
        kept += info.kept_out
        p = mass * sim.v[0] + sim.body_mass[0] * sim.body_vel[0]
        worst = max(worst, float(np.max(np.abs(p - p_start))) / float(np.hypot(*p_start)))
        third = max(third, float(np.max(np.abs(sim.body_impulse[0] + mass * sim.v[0] - pf))))
    assert kept > 0, "the particle never reached the body"
    assert worst < 1e-12, worst
    assert third < 1e-15, third
    # it moves with the body, not into it
    rel = sim.v[0] - sim.body_vel[0]
    assert rel[1] > -1e-12, rel
    assert sim.body_vel[0, 1] < 0.0


def test_fluid_held_by_pressure_is_never_corrected():
    """A tank of water at rest with a floating box: the boundary's pressure holds all of
    it half a spacing outside every surface, and the correction never acts."""
    body = Body(parts=[Box(center=(0.3, 0.2), size=(0.1, 0.1))], density=500.0)
    scene = Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(0.6, 0.4)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.6, 0.2))], bodies=[body],
                  solver=Solver(dt_max=0.001))
    sim = Simulation(scene)
    kept = 0
    while sim.time < 0.5:
        kept += sim.step().kept_out
    assert kept == 0


def test_the_akinci_wall_holds_a_lone_particle_off_by_its_pressure():
    """With the "akinci" boundary model the wall's pressure alone stops a lone particle
    dropped on a box outside the keep-out margin (measured: at rest 0.24 dx above the
    surface, never below 0.16 dx), so the correction never acts."""
    center, size = np.array([0.25, 0.1]), (0.2, 0.1)
    scene = Scene(spacing=DX, tank=Tank(lo=(0.0, 0.0), hi=(0.5, 0.5)),
                  blocks=[_one_particle((0.25, 0.3))], solids=[Solid(shape=Box(
                      center=tuple(center), size=size))],
                  solver=Solver(boundary_pressure="akinci"))
    sim = Simulation(scene)
    closest, kept = np.inf, 0
    while sim.time < 0.8:
        kept += sim.step().kept_out
        closest = min(closest, _box_outside(sim.positions[0], center, size))
    assert kept == 0
    assert closest > KEEP_OUT_MARGIN * DX, closest / DX
    assert np.hypot(*sim.velocities[0]) < 1e-6
