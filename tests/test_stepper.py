"""The compiled step (sph_gym.stepper) against the step written pass by pass in Python
(Simulation.step_reference): the same state, bit for bit, after every step, in scenes
that exercise every branch (both solvers, dynamic bodies with contacts against each other
and the walls, a kinematic body, external loads, fluid friction, static solids)."""

import numpy as np
import pytest

from sph_gym import Box, Circle, Fluid, FluidBlock, Scene, Simulation, Solid, Solver, Tank
from sph_gym.rigid import Body, Oscillation
from sph_gym.simulation import SimulationError
from sph_gym.solvers.dfsph import CONFINED_CREEP
from sph_gym.stepper import LAST_SIZE


def crowded(method: str, solids: bool = False, gradient: str = "symmetric") -> Scene:
    """Two bodies dropped onto each other beside the right wall, a floater pushed by a
    held load, a kinematic paddle, boundary friction; optionally a static obstacle and the
    corrected pressure gradient."""
    bodies = [
        Body(parts=[Box(center=(0.43, 0.42), size=(0.12, 0.12))], density=2000.0,
             friction=0.4),
        Body(parts=[Circle(center=(0.41, 0.56), radius=0.06)], density=600.0),
        Body(parts=[Box(center=(-0.1, 0.3), size=(0.15, 0.08), angle=0.3)], density=500.0),
        Body(parts=[Box(center=(-0.3, 0.2), size=(0.04, 0.2))], kind="kinematic",
             motion=Oscillation(amplitude=(0.04, 0.0), period=0.4, ramp=0.1)),
    ]
    return Scene(spacing=0.025, tank=Tank(lo=(-0.5, 0.0), hi=(0.5, 1.0)),
                 blocks=[FluidBlock(lo=(-0.5, 0.0), hi=(0.5, 0.3))], bodies=bodies,
                 solids=[Solid(shape=Box(center=(0.0, 0.05), size=(0.1, 0.1)))] if solids
                 else [],
                 fluid=Fluid(boundary_friction=0.2),
                 solver=Solver(method=method, dt_max=2e-3, pressure_gradient=gradient))


STEPS = {"dfsph": 250, "wcsph": 600}


def assert_same(a: Simulation, b: Simulation, step: int) -> None:
    for key in Simulation._STATE + ("body_impulse", "body_angular_impulse"):
        x, y = getattr(a, key), getattr(b, key)
        assert np.array_equal(x, y), f"step {step}: {key} differs by {np.max(np.abs(x - y))}"
    for key, arr in a.solver.state().items():
        assert np.array_equal(arr, b.solver.state()[key]), f"step {step}: solver {key}"
    assert (a.time, a.dt, a.pressure_peak) == (b.time, b.dt, b.pressure_peak)


@pytest.fixture(params=["threaded", "serial"])
def build(request, monkeypatch):
    """Run the compiled step, keep-out and advance in the threaded or the serial build of
    their passes (sph_gym.jit), whatever Simulation._serial would choose for the scene."""
    monkeypatch.setattr(Simulation, "_serial", lambda self: request.param == "serial")
    return request.param


def test_small_or_one_thread_simulations_run_the_serial_build(monkeypatch):
    import numba

    from sph_gym import simulation

    small = Simulation(crowded("dfsph"))
    assert small.n_fluid < simulation.SERIAL_BELOW and small._serial()
    monkeypatch.setattr(simulation, "SERIAL_BELOW", 0)
    assert small._serial() == (numba.get_num_threads() == 1)
    if numba.config.NUMBA_NUM_THREADS > 1:
        before = numba.get_num_threads()
        try:
            numba.set_num_threads(1)
            assert small._serial()
        finally:
            numba.set_num_threads(before)


@pytest.mark.parametrize(("method", "solids", "gradient"), [
    ("dfsph", False, "symmetric"), ("dfsph", True, "symmetric"), ("wcsph", False, "symmetric"),
    ("wcsph", True, "symmetric"), ("dfsph", False, "corrected"), ("wcsph", True, "corrected")])
def test_compiled_step_is_bit_identical_to_reference(method, solids, gradient, build):
    scene = crowded(method, solids, gradient)
    a, b = Simulation(scene), Simulation(scene)
    contacts = 0
    for k in range(STEPS[method]):
        for sim in (a, b):
            sim.apply_force(2, force=(3.0 * np.sin(0.05 * k), 0.0), point=(-0.05, 0.32),
                            torque=0.2)
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)
        contacts += a._may_touch(2.0 * scene.boundary_depth)
    assert contacts > 0, "the scene never brought a body near a solid"
    assert a.last_info.max_speed > 0.5


@pytest.mark.parametrize(("method", "model"), [
    ("dfsph", "monaghan"), ("wcsph", "monaghan"), ("dfsph", "morris"), ("wcsph", "morris")])
def test_compiled_step_is_bit_identical_to_reference_with_wall_viscosity(method, model,
                                                                          build):
    """The wall viscosity (Fluid.boundary_viscosity) on walls, solids and bodies, with
    either of the fluid's viscosity models (Fluid.viscosity_model)."""
    scene = crowded(method, True, "symmetric")
    scene.fluid.boundary_viscosity = 0.01
    scene.fluid.viscosity_model = model
    a, b = Simulation(scene), Simulation(scene)
    for k in range(150):
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)


def test_compiled_step_is_bit_identical_to_reference_with_light_bodies():
    """Bodies light enough for the DFSPH factor next to them to be scaled
    (sph_gym.coupling.body_factor): a submerged box of density ratio 0.05 rising against
    a circle of ratio 0.1."""
    scene = Scene(spacing=0.025, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.4))],
                  bodies=[Body(parts=[Box(center=(0.45, 0.2), size=(0.1, 0.1))], density=50.0),
                          Body(parts=[Circle(center=(0.52, 0.34), radius=0.04)],
                               density=100.0)])
    a, b = Simulation(scene), Simulation(scene)
    for k in range(150):
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)
    assert a.body_pos[0, 1] > 0.3, "the light box did not rise"


def test_compiled_step_is_bit_identical_to_reference_in_a_full_tank(build):
    """A fluid that fills its container (Simulation.confined: DFSPH holds its mean
    density, with the uniform pressure of sph_gym.solvers.dfsph._mean_pressure), around a
    light box that rises to the lid."""
    scene = Scene(spacing=0.05, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 1.0))],
                  bodies=[Body(parts=[Box(center=(0.5, 0.4), size=(0.2, 0.2))],
                               density=500.0)])
    a, b = Simulation(scene), Simulation(scene)
    assert a.confined
    for k in range(150):
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)
    assert a.body_pos[0, 1] > 0.45, "the box did not rise"
    # the uniform pressure acts once the mean lies CONFINED_CREEP above rest density: in a
    # full tank 10 spacings square with the "akinci" wall from about 0.77 s on
    scene = Scene(spacing=0.1, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 1.0))],
                  solver=Solver(dt_max=1e-3, boundary_pressure="akinci"))
    a, b = Simulation(scene), Simulation(scene)
    held = 0
    for k in range(900):
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)
        held += np.mean(a.rho_hat) > 1.0 + CONFINED_CREEP
    assert held > 0, "the uniform pressure never acted"


def test_compiled_step_is_bit_identical_to_reference_with_contacts_through_a_film(build):
    """The "akinci" wall with its recommended settings: a heavy box tilted onto the floor
    through the water, its contacts then held at the film's distance
    (rigid.contact_distances)."""
    from sph_gym.rigid import film_particles

    scene = Scene(spacing=0.025, tank=Tank(lo=(-0.3, 0.0), hi=(0.3, 0.6)),
                  blocks=[FluidBlock(lo=(-0.3, 0.0), hi=(0.3, 0.3))],
                  bodies=[Body(parts=[Box(center=(0.0, 0.1), size=(0.2, 0.1), angle=0.3)],
                               density=3000.0)],
                  solver=Solver(dt_max=2e-3, boundary_pressure="akinci",
                                residual_filter=True, warm_start_steps=2))
    a, b = Simulation(scene), Simulation(scene)
    wet = 0
    for k in range(250):
        ia, ib = a.step(), b.step_reference()
        assert ia == ib, f"step {k}: {ia} != {ib}"
        assert_same(a, b, k)
        film = np.zeros(len(b.xb), dtype=np.bool_)
        film_particles(b.fb.start, b.fb.idx, b.body_of, film)
        wet += bool(np.any(film[b._dynamic_particles]))
    assert wet > 50, "the box never lay on a film"
    # the box's lowest particles the film distance above the floor's layer
    layer_gap = b.xb[b.first_body_particle:, 1].min() + scene.boundary_depth
    assert abs(layer_gap - b.film_distance) < 1e-3 * scene.spacing, layer_gap / scene.spacing


def test_compiled_step_raises_like_reference():
    """A run that blows up (a huge load on a body) stops with the same error."""
    msgs = []
    for name in ("step", "step_reference"):
        sim = Simulation(crowded("dfsph"))
        sim.apply_force(1, force=(0.0, 1e9))
        with pytest.raises(SimulationError) as err:
            for _ in range(50):
                getattr(sim, name)()
        msgs.append(str(err.value))
    assert msgs[0] == msgs[1]
    assert "body 1" in msgs[0]


def test_advance_is_bit_identical_to_stepping(build):
    """Simulation.advance (many steps in one call, kinematic motion computed in compiled
    code) against step() one by one (motion from the Python callables)."""
    from sph_gym.rigid import DelayedOscillation

    scene = crowded("dfsph")
    scene.bodies[3].motion = DelayedOscillation(
        Oscillation(amplitude=(0.03, 0.01), angle_amplitude=0.1, period=0.3, phase=0.2,
                    ramp=0.05), start=0.02)
    a, b = Simulation(scene), Simulation(scene)
    for until in (0.01, 0.05, 0.1, 0.2):
        a.apply_force(2, force=(2.0, 0.0), torque=0.1)
        b.apply_force(2, force=(2.0, 0.0), torque=0.1)
        info = a.advance(until)
        while b.time < until - 1e-12:
            b.step()
        assert info == b.last_info
        assert a.step_count == b.step_count
        assert_same(a, b, a.step_count)
    assert abs(a.body_pos[3, 0] - a.body_pos0[3, 0]) > 1e-3, "the paddle did not move"


def test_advance_many_is_bit_identical_to_one_by_one():
    from numba.typed import List

    from sph_gym.stepper import advance_many

    scenes = [crowded("dfsph"), crowded("dfsph", gradient="corrected"), crowded("wcsph")]
    scenes[1].bodies[3].motion = Oscillation(amplitude=(0.02, 0.0), period=0.5)
    batch = [Simulation(s) for s in scenes]
    alone = [Simulation(s) for s in scenes]
    until = np.array([0.05, 0.08, 0.03])
    sims = List()
    for sim in batch:
        sims.append(sim.advance_args())
    last = np.zeros((3, LAST_SIZE))
    steps = np.zeros(3, dtype=np.int64)
    advance_many(sims, until, last, steps)
    for k, (a, b) in enumerate(zip(batch, alone, strict=True)):
        a.advance_done(int(steps[k]), last[k])
        b.advance(until[k])
        assert a.last_info == b.last_info
        assert_same(a, b, a.step_count)


def test_neighbour_workspace_grows_and_keeps_the_bits():
    """The compiled step builds its neighbour lists into a workspace kept from step to
    step. A step that finds more pairs than the workspace holds allocates its lists anew
    (same bits as the reference) and the workspace grows to hold them: later steps build
    in place."""
    from sph_gym.neighbors import WORK_GROWTH, neighbor_work, work_pairs_needed

    scene = crowded("dfsph")
    a, b = Simulation(scene), Simulation(scene)
    ff = a._work[0]
    a._work = (ff, neighbor_work(len(a.x), len(a.xb), a.grid, 0))  # no room at all
    for k in range(30):
        a.step()
        b.step_reference()
        assert_same(a, b, k)
        if k == 0:
            fb = a._work[1]
            assert fb[6].shape[0] == int(WORK_GROWTH * b.fb.idx.shape[0])
        assert work_pairs_needed(a._work[0]) is None
        assert work_pairs_needed(a._work[1]) is None
    assert a._work[0] is ff, "the fluid pairs outgrew a workspace of 16 per particle"
    assert a._work[1] is fb, "the boundary workspace grew again"
    # the lists of the last step were built in the workspace: the same pairs, in place
    assert np.array_equal(fb[6][:b.fb.idx.shape[0]], b.fb.idx)
    assert np.array_equal(ff[6][:b.ff.idx.shape[0]], b.ff.idx)
    assert np.array_equal(ff[8][:b.ff.idx.shape[0]], b.ff.gw)
