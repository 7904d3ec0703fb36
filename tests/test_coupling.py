"""Two-way rigid-fluid coupling: conservation laws, contacts, no fluid inside solids,
determinism. Fast scenes; the Archimedes and long stability runs are in
``python -m sph_gym validate`` (see docs/validation.md)."""

import math

import numpy as np
import pytest

from sph_gym import Box, Circle, FluidBlock, Scene, Simulation, Tank
from sph_gym.rigid import Body, Oscillation
from sph_gym.scene import BOUNDARY_MODELS, solver_defaults
from sph_gym.validation_coupling import (
    MOMENTUM_TOL,
    archimedes,
    body_outline,
    crowd,
    highest_after_impact,
    light_body_sweep,
    momentum,
    resting,
    slam_scene,
    still_water_level,
)


@pytest.fixture(scope="module")
def thrown():
    return momentum(spacing=0.025, t_end=0.3)


def test_momentum_of_body_and_fluid_is_conserved(thrown):
    """No gravity, no walls: a spinning box thrown through a blob of fluid."""
    assert thrown.error is None, thrown.error
    assert thrown.body_speed[-1] < 0.5 * thrown.body_speed[0], "the fluid did not slow the body"
    assert np.max(thrown.rel_error) < MOMENTUM_TOL, np.max(thrown.rel_error)


def test_newtons_third_law_per_step(thrown):
    """The body's impulse from the fluid equals minus the fluid's momentum change, to
    rounding (relative to the body's momentum), in every step."""
    assert thrown.third_law < 1e-12, thrown.third_law


@pytest.mark.parametrize("wall, model", [
    pytest.param("akinci", "monaghan", marks=pytest.mark.xfail(strict=True, reason=(
        "open (issue 2): with the default wall and Monaghan's Laplacian the box thrown "
        "through the blob is not slowed more by the wall viscosity than without it: 0.359 "
        "against 0.348 m/s at 0.3 s (momentum is still conserved to rounding); with Morris' "
        "Laplacian, and with the mirrored wall, it is"))),
    ("akinci", "morris"), ("mirrored", "monaghan"), ("mirrored", "morris")])
def test_wall_viscosity_acts_on_bodies_both_ways(wall, model):
    """With the wall viscosity (Fluid.boundary_viscosity) instead of Akinci's friction,
    in either of the fluid's viscosity models, the body's impulse is still the opposite of
    the fluid's, and the viscous wall slows the body more than the frictionless one."""
    with solver_defaults(boundary_pressure=wall):
        viscous = momentum(spacing=0.025, t_end=0.3, friction=0.0, wall_viscosity=0.01,
                           viscosity_model=model)
        plain = momentum(spacing=0.025, t_end=0.3, friction=0.0, viscosity_model=model)
    for res in (viscous, plain):
        assert res.error is None, res.error
    assert viscous.third_law < 1e-12, viscous.third_law
    assert np.max(viscous.rel_error) < MOMENTUM_TOL, np.max(viscous.rel_error)
    assert viscous.body_speed[-1] < plain.body_speed[-1], (viscous.body_speed[-1],
                                                           plain.body_speed[-1])


@pytest.fixture(scope="module")
def heavy():
    return resting(ratio=3.0, spacing=0.025, t_end=2.0)


def test_heavy_body_sinks_and_does_not_enter_the_floor(heavy):
    assert heavy.error is None, heavy.error
    assert heavy.min_gap > 0.75, heavy.min_gap


def test_no_fluid_particle_ever_passes_a_sinking_body_s_boundary_layer(heavy):
    assert heavy.max_depth < heavy.layer_depth, (heavy.max_depth, heavy.layer_depth)


def test_no_fluid_particle_ever_inside_a_sinking_body(heavy):
    assert heavy.fluid_inside == 0


def _thin_fast_scene():
    # a plate two spacings thick pushed fast through the fluid by a prescribed motion
    plate = Body(parts=[Box(center=(0.0, 0.3), size=(0.05, 0.3))], kind="kinematic",
                 motion=Oscillation(amplitude=(0.35, 0.0), period=0.8, ramp=0.1))
    return Scene(spacing=0.025, tank=Tank(lo=(-0.6, 0.0), hi=(0.6, 0.8)),
                 blocks=[FluidBlock(lo=(-0.6, 0.0), hi=(0.6, 0.5))], bodies=[plate])


@pytest.fixture(scope="module")
def thin_fast():
    """Fluid particle-steps inside the plate, and the deepest of them below its surface
    (in spacings), over 1.2 s of a thin plate pushed fast through the fluid."""
    sim = Simulation(_thin_fast_scene())
    part = sim.bodies[0].parts[0]
    half = 0.5 * np.asarray(part.size)
    inside, depth = 0, 0.0
    while sim.time < 1.2:
        sim.step()
        d = np.abs(sim.positions - sim.body_pos[0])
        within = np.all(d < half, axis=1)
        if np.any(within):
            inside += int(np.sum(within))
            depth = max(depth, float(np.max(np.min(half - d[within], axis=1))))
    assert sim.last_info.max_speed > 1.0, "the plate did not stir the fluid"
    return inside, depth / sim.scene.spacing, sim.scene.boundary_depth / sim.scene.spacing


def test_no_fluid_through_a_thin_fast_kinematic_plate_s_boundary_layer(thin_fast):
    _, depth, layer = thin_fast
    assert depth < layer, (depth, layer)


def test_no_fluid_inside_a_thin_fast_kinematic_plate(thin_fast):
    assert thin_fast[0] == 0


def test_two_runs_with_bodies_are_bit_identical():
    def run():
        scene = Scene(spacing=0.04, tank=Tank(lo=(0.0, 0.0), hi=(1.2, 0.8)),
                      blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.2, 0.4))],
                      bodies=[Body(parts=[Box(center=(0.4, 0.45), size=(0.16, 0.12))],
                                   density=500.0),
                              Body(parts=[Circle(center=(0.75, 0.6), radius=0.08)],
                                   density=2000.0)])
        sim = Simulation(scene)
        sim.run(0.4)
        return sim

    a, b = run(), run()
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.body_pos, b.body_pos)
    assert np.array_equal(a.body_angle, b.body_angle)


def test_external_force_moves_a_body_and_bad_input_is_refused():
    scene = Scene(spacing=0.04, gravity=(0.0, 0.0), tank=Tank(lo=(0.0, 0.0), hi=(1.2, 0.8)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.3, 0.3))],
                  bodies=[Body(parts=[Box(center=(0.8, 0.4), size=(0.1, 0.1))], density=500.0)])
    sim = Simulation(scene)
    sim.apply_force(0, force=(5.0, 0.0))
    sim.run(0.1)
    # a = F / m with m = 500 * 0.01 = 5 kg/m: v = 0.1 m/s after 0.1 s, before any contact
    assert sim.body_vel[0, 0] == pytest.approx(0.1, rel=1e-9)
    with pytest.raises(ValueError, match="force must be two finite numbers"):
        sim.apply_force(0, force=(np.nan, 0.0))
    with pytest.raises(ValueError, match="body must be an index"):
        sim.apply_force(3, force=(1.0, 0.0))


def test_mass_and_inertia_come_from_the_shape():
    scene = Scene(spacing=0.02, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.2))],
                  bodies=[Body(parts=[Box(center=(0.5, 0.6), size=(0.2, 0.1))], density=800.0),
                          Body(parts=[Circle(center=(0.2, 0.6), radius=0.05)], density=800.0)])
    sim = Simulation(scene)
    assert sim.body_mass[0] == pytest.approx(800 * 0.02)
    assert sim.body_inertia[0] == pytest.approx(800 * 0.02 * (0.2**2 + 0.1**2) / 12)
    assert sim.body_mass[1] == pytest.approx(800 * np.pi * 0.05**2)
    assert sim.body_inertia[1] == pytest.approx(0.5 * sim.body_mass[1] * 0.05**2)


def test_save_restore_with_bodies_continues_bit_identically(tmp_path):
    def scene():
        return Scene(spacing=0.04, tank=Tank(lo=(0.0, 0.0), hi=(1.2, 0.8)),
                     blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.2, 0.4))],
                     bodies=[Body(parts=[Box(center=(0.4, 0.45), size=(0.16, 0.12))],
                                  density=500.0),
                             Body(parts=[Box(center=(0.9, 0.4), size=(0.05, 0.3))],
                                  kind="kinematic",
                                  motion=Oscillation(amplitude=(0.1, 0.0), period=1.0))])

    straight = Simulation(scene())
    straight.apply_force(0, force=(1.0, 0.5), point=(0.45, 0.5))
    for _ in range(70):
        straight.step()
    first = Simulation(scene())
    first.apply_force(0, force=(1.0, 0.5), point=(0.45, 0.5))
    for _ in range(40):
        first.step()
    first.save(tmp_path / "state.npz")
    resumed = Simulation.load(tmp_path / "state.npz")
    for _ in range(30):
        resumed.step()
    assert resumed.time == straight.time
    assert np.array_equal(resumed.positions, straight.positions)
    assert np.array_equal(resumed.body_pos, straight.body_pos)
    assert np.array_equal(resumed.body_omega, straight.body_omega)


@pytest.mark.parametrize("shape,ratio,boundary_pressure", [
    ("box", 0.3, None), ("box", 0.8, None), ("circle", 0.5, None), ("circle", 0.3, None),
    # the "akinci" boundary model (measured at 3 s: 0.3104 and 0.7004)
    ("box", 0.3, "akinci"), ("circle", 0.7, "akinci")])
def test_archimedes_submerged_fraction(shape, ratio, boundary_pressure):
    """20 particles across the body: settled, the submerged fraction is the density ratio
    within 5 %, and it neither bobs nor drifts."""
    res = archimedes(shape, ratio, spacing=0.005, settle_time=1.6,
                     boundary_pressure=boundary_pressure)
    assert res.error is None, res.error
    assert res.mean_fraction == pytest.approx(ratio, rel=0.05), res.mean_fraction
    assert res.amplitude < 0.02, res.amplitude
    assert res.drift < 0.02, res.drift


def _pool(spacing: float, body: Body) -> Scene:
    """A tank 1 m wide and tall, water 0.4 m deep, and ``body``."""
    return Scene(spacing=spacing, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                 blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.4))], bodies=[body])


def _archimedes_draft(shape: str, size: float, ratio: float) -> float:
    """Depth of the floating body's lowest point below the level, from Archimedes."""
    if shape == "box":
        return ratio * size
    r, lo, hi = 0.5 * size, 0.0, size  # circle: the segment of area ratio * pi r^2

    def segment(d):
        return r * r * math.acos((r - d) / r) - (r - d) * math.sqrt(2.0 * r * d - d * d)

    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if segment(mid) < ratio * math.pi * r * r else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("shape,ratio", [("box", 0.05), ("circle", 0.05), ("circle", 0.1)])
def test_light_bodies_surface_and_float(shape, ratio):
    """A body 10 to 20 times lighter than water, released 0.1 m under the surface, rises
    and floats. Without the bodies' share in the DFSPH factor (sph_gym.coupling.body_factor)
    the first solve diverged: the box reached 1e142 m/s at step 2. Over 1 to 1.5 s its
    draft is within half a spacing of Archimedes' (measured: 0.22, 0.14 and 0.22 dx too
    shallow), and it rides the small waves it made (mean speed 0.027, 0.027, 0.028 m/s).
    The circle of ratio 0.05 weighs 0.63 fluid particles, near the least the coupling
    resolves (UnresolvedBodyWarning)."""
    dx, size = 0.025, 0.1
    part = Box(center=(0.5, 0.25), size=(size, size)) if shape == "box" else \
        Circle(center=(0.5, 0.25), radius=0.5 * size)
    sim = Simulation(_pool(dx, Body(parts=[part], density=1000.0 * ratio)))
    drafts, speeds = [], []
    while sim.time < 1.5:
        sim.step()
        if sim.time > 1.0:
            level = still_water_level(sim, 1.0)
            drafts.append(level - float(body_outline(sim, 0)[:, 1].min()))
            speeds.append(float(np.hypot(*sim.body_vel[0])))
    error = (np.mean(drafts) - _archimedes_draft(shape, size, ratio)) / dx
    assert abs(error) < 0.5, error
    assert np.mean(speeds) < 0.1, np.mean(speeds)


@pytest.mark.parametrize("density,spacing,warned", [
    (20.0, 0.025, True), (20.0, 0.0125, False), (50.0, 0.025, False)])
def test_a_body_lighter_than_half_a_fluid_particle_is_warned_of(density, spacing, warned):
    """A 0.1 m box of density 20 weighs 0.32 fluid particles at dx = 0.025 m (one solve
    threw it from rest to 3.5 m/s) and 1.3 at 0.0125 m; of density 50, 0.8 at 0.025 m."""
    import warnings

    from sph_gym import UnresolvedBodyWarning

    scene = _pool(spacing, Body(parts=[Box(center=(0.5, 0.45), size=(0.1, 0.1))],
                                density=density, name="foam"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Simulation(scene)
    found = [w for w in caught if issubclass(w.category, UnresolvedBodyWarning)]
    assert bool(found) == warned, [str(w.message) for w in caught]
    if warned:
        text = str(found[0].message)
        assert "body[0] (foam)" in text and "0.32 of one fluid particle" in text, text
        assert "at most 0.0141 m" in text, text


def test_random_light_bodies_run():
    """27 random scenes with one or two bodies of density ratio 0.02 to 0.4
    (sph_gym.validation_coupling.light_body_scenes, seed 1) run 1 s each; 5 of them ran
    away before the bodies' share went into the DFSPH factor. Every scene whose bodies
    the coupling resolves must run. Three have a body lighter than half a fluid particle,
    which the simulation warns it does not resolve (UnresolvedBodyWarning); since the
    time step's pressure peak decays within a few steps (2026-12-18), one of them stops
    (a box of 0.15 fluid particles, spun up at 0.83 s; at the shorter steps before it ran,
    though one step threw it to 551 rad/s). A stop without that warning fails the test."""
    runs = light_body_sweep(seed=1, n=30, t_end=1.0)
    assert len(runs) >= 25, len(runs)
    failed = [(r.index, r.bodies, r.error) for r in runs if r.error and not r.unresolved]
    assert not failed, failed
    unresolved = [r for r in runs if r.unresolved]
    assert sum(1 for r in unresolved if r.error) <= 1, [(r.index, r.error) for r in unresolved]


# The code takes lambda from the trigonometric solution of the 3 x 3 matrix's characteristic
# cubic, which is exact to rounding where the largest eigenvalue is simple and to about
# sqrt(eps), 1.5e-8 relative, where it is repeated: as for the square box under the
# "akinci" wall, whose sampling every half spacing makes its x and y responses equal (the
# eigenvalues 1.2073, 1.4904, 1.4904; measured 1.8e-9 against numpy's eigvalsh)
_LAMBDA_RTOL = {"mirrored": 1e-12, "akinci": 2e-8}


@pytest.mark.parametrize("wall", ["akinci", "mirrored"])
def test_body_factor_scales_only_next_to_light_bodies(wall):
    """sph_gym.coupling.body_factor against its definition, computed here with numpy.
    Each neighbour i's own share mu_i = alpha_i w_i^T C w_i of the body's response, of
    trace T = sum_i mu_i, is first capped at max(2, T - mu_i) (a particle that would carry
    more than all the others together, as one pinched between the body and a wall does);
    then the body's share lambda of an iteration's response (the largest eigenvalue of
    C^1/2 sum_i alpha_i w_i w_i^T C^1/2) scales every neighbour's factor by
    min(1, 2 / lambda). For a body of density ratio 0.5 the factor is left as it was, bit
    for bit, and the fluid away from bodies always is."""
    from sph_gym.coupling import BODY_SHARE_MAX, body_factor, coupled_pairs

    # (ratio, one neighbour's factor multiplied by this, as if pinched; which stages act)
    for ratio, pinch, capped, scaled in ((0.5, 1.0, False, False), (0.05, 1.0, False, True),
                                         (0.5, 1000.0, True, True)):
        scene = _pool(0.025, Body(parts=[Box(center=(0.5, 0.25), size=(0.1, 0.1))],
                                  density=1000.0 * ratio))
        scene.solver.boundary_pressure = wall
        sim = Simulation(scene)
        sim._find_neighbors()
        sim._densities()
        fb = sim.fb
        pair_i, pair_s = coupled_pairs(fb.start, fb.idx, sim._is_dynamic)
        sim.alpha[pair_i[len(pair_i) // 2]] *= pinch
        plain = sim.alpha.copy()
        body_factor(pair_i, pair_s, fb.idx, fb.gw, sim.Vb, sim.mass * sim.mirror, sim.body_of,
                    sim.xb, sim.body_pos, sim.body_inv_mass, sim.body_inv_inertia, sim.alpha)
        w = {}
        for i, slot in zip(pair_i, pair_s, strict=True):
            k = fb.idx[slot]
            g = sim.Vb[k] * fb.gw[slot]
            r = sim.xb[k] - sim.body_pos[0]
            w[i] = w.get(i, np.zeros(3)) + (g[0], g[1], r[0] * g[1] - r[1] * g[0])
        near = np.array(sorted(w))
        c2 = sim.mass * sim.mirror * np.array(
            [sim.body_inv_mass[0], sim.body_inv_mass[0], sim.body_inv_inertia[0]])
        mu = np.array([plain[i] * np.sum(c2 * w[i] ** 2) for i in near])
        cap = np.maximum(BODY_SHARE_MAX, mu.sum() - mu)
        assert np.any(mu > cap) == capped, (mu.max(), mu.sum())
        first = plain.copy()
        first[near] *= np.minimum(1.0, cap / mu)
        G = sum(first[i] * np.outer(w[i], w[i]) for i in near)
        c = np.sqrt(c2)
        lam = np.linalg.eigvalsh(c[:, None] * G * c[None, :])[-1]
        assert (lam > BODY_SHARE_MAX) == scaled, lam
        away = np.setdiff1d(np.arange(sim.n_fluid), near)
        assert np.array_equal(sim.alpha[away], plain[away])
        expected = first[near] * min(1.0, BODY_SHARE_MAX / lam)
        if capped or scaled:
            assert np.allclose(sim.alpha[near], expected, rtol=_LAMBDA_RTOL[wall], atol=0.0)
            assert np.sum(sim.alpha[near] != plain[near]) == (len(near) if scaled else 1)
        else:
            assert np.array_equal(sim.alpha[near], plain[near])


def test_a_heavy_box_lands_with_the_akinci_wall_and_the_corrected_push():
    """The resting check's box (density ratio 3) with every non-default setting the docs
    recommend for waves. Landing, one fluid particle pinched between the box and the floor
    got a factor 1270 times a lattice particle's; it dominated the box's share lambda, so
    the bodies' scaling weakened every neighbour of the box 40-fold, and a fluid particle
    ran away at 0.72 s. Capped on its own, it does not."""
    from sph_gym.scene import solver_defaults

    with solver_defaults(boundary_pressure="akinci", residual_filter=True, warm_start_steps=2,
                         pressure_gradient="corrected"):
        res = resting(ratio=3.0, spacing=0.025, t_end=1.0)
    assert res.error is None, res.error
    assert res.fluid_inside == 0
    assert res.min_gap > 0.75, res.min_gap


@pytest.mark.parametrize("angle", [0.0, 0.3])
def test_a_heavy_box_on_the_akinci_wall_rests_on_its_film(angle):
    """The resting check's box (density ratio 3) with the "akinci" wall and its
    recommended settings (the envs' wall). The one row of fluid it lands on never drains;
    it carried the box's weight, and the box slid on it with the tank's slosh (0.027 and
    0.018 m/s at 2 s, released at 0 and 0.3 rad). The contacts through a film now hold
    the box where its true surface is the film's thickness above the floor's, and their
    friction holds it (measured: at rest to 1e-12 m/s)."""
    from sph_gym.scene import solver_defaults

    with solver_defaults(boundary_pressure="akinci", residual_filter=True, warm_start_steps=2):
        res = resting(ratio=3.0, spacing=0.025, t_end=2.0, angle=angle)
    assert res.error is None, res.error
    assert res.final_speed < 1e-3, res.final_speed
    assert res.fluid_inside == 0
    # it lies flat, its lowest particles the film distance above the floor's (spacings)
    layer_gap = res.gap[-1] * 2.0 * res.layer_depth
    film = 2.0 * res.layer_depth + BOUNDARY_MODELS["akinci"]["film"]
    assert layer_gap == pytest.approx(film, abs=0.01), (layer_gap, film)


def test_contacts_through_a_film_are_told_from_dry_ones():
    """film_particles marks the boundary particles a fluid particle sees together with a
    particle of another solid; contact_distances gives those contacts the film's
    distance. A fluid particle next to one solid only, or next to the tank's walls and a
    static solid (one solid, body -1), marks nothing."""
    from sph_gym.rigid import contact_distances, film_particles

    body_of = np.array([-1, -1, 0, 0, 1, -1], dtype=np.int64)
    # fluid 0 sees walls 0, 1 and body 0's particle 2; fluid 1 sees body 0 only; fluid 2
    # sees the wall 1 and the static 5; fluid 3 sees bodies 0 and 1 (3 and 4)
    fb_start = np.array([0, 3, 4, 6, 8], dtype=np.int64)
    fb_idx = np.array([0, 1, 2, 3, 1, 5, 3, 4], dtype=np.int32)
    flags = np.ones(6, dtype=np.bool_)
    film_particles(fb_start, fb_idx, body_of, flags)
    assert flags.tolist() == [True, True, True, True, True, False]
    point = np.array([2, 3, 2, 0], dtype=np.int64)
    surface = np.array([0, 4, 5, 5], dtype=np.int64)
    flags[:] = [False, False, True, False, False, False]
    assert contact_distances(point, surface, flags, 0.5, 2.0).tolist() == [2.0, 0.5, 2.0,
                                                                          0.5]
    # a model without films (d_film 0) keeps d0 everywhere
    assert contact_distances(point, surface, flags, 0.5, 0.0).tolist() == [0.5] * 4


def _slam(ratio: float, y0: float, **solver) -> Simulation:
    """A circle 0.12 m across dropped from height y0 into water 0.08 m deep."""
    return Simulation(slam_scene(Circle(center=(0.5, y0), radius=0.06), 0.08, ratio,
                                 **solver))


@pytest.mark.parametrize("y0", [0.3, 0.6])
def test_a_heavy_circle_slams_into_a_thin_layer_of_fluid(y0):
    """A circle of density ratio 4, at the default settings. Squeezing the last rows of
    fluid under it made a solve's Jacobi iteration diverge, and both drops ran away
    within 0.33 s. The solve now takes back iterations that made its error grow and starts
    again at half the weight (sph_gym.solvers.dfsph.DIVERGED_GROWTH). They run 1 s, and
    the circle ends on the floor. (At ratio 8 from 0.3 m it still runs away: the solve does
    not converge at any weight there; docs/validation.md.) With the default wall the
    circle touches the floor through the film of fluid left under it, 1.25 spacings thick
    (scene.BOUNDARY_MODELS; measured: its centre at 0.0911 and 0.0910 m)."""
    sim = _slam(4.0, y0)
    sim.run(until=1.0)
    film = BOUNDARY_MODELS[sim.scene.solver.boundary_pressure]["film"] or 0.0
    assert abs(sim.body_pos[0, 1] - (0.06 + film * 0.025)) < 0.5 * 0.025, sim.body_pos[0]
    assert np.all(sim.positions[:, 1] > -sim.scene.boundary_depth)


@pytest.mark.parametrize("wall", ["akinci", "mirrored"])
def test_a_circle_slamming_into_thin_fluid_does_not_rise_above_its_release(wall):
    """Energy: a circle of density ratio 1.5 dropped from 0.6 m into water 0.08 m deep
    hits the floor's film at 3 m/s. The water may cushion it, never throw it higher than
    it fell from (and the contacts do not bounce). With the "akinci" wall it rises 1 mm
    after the impact. With the mirrored wall, whose push does work (docs/validation.md),
    the divergence solve in the squeezed film throws it up (docs/validation.md, "Slams"):
    to 0.76 m and 0.69 m when the time step's pressure peak decayed by 0.5 % per step, to
    0.27 m (its centre rests at 0.06 m) since that peak decays within a few steps
    (2026-12-18), which gives fewer, longer steps through the impact."""
    top, landed = highest_after_impact(_slam(1.5, 0.6, boundary_pressure=wall), 1.0)
    assert landed
    assert top < 0.6, top


def test_crowd_of_bodies_light_heavy_dropped_touching():
    """Five bodies (density ratios 0.1 to 3), two dropped in, one touching a wall: stable,
    no fluid through a surface, no solid inside another, floaters afloat, the heavy one
    on the floor, no energy growth. 5 s here; 20 s at dx = 0.0125 under -m slow."""
    res = crowd(spacing=0.025, t_end=5.0)
    failed = [f"{m.quantity}: {m.value_text()}" for m in res.measures() if m.passed is False]
    assert not failed, failed


@pytest.mark.slow
def test_crowd_twenty_seconds():
    """At dx = 0.0125 m (about 10 min on one core). The kinetic energy's largest value per
    2.5 s window was 62.0 J/m (the splash), then 0.09, 0.034, 0.0035, 0.004, 0.0032, 0.029,
    0.030 (4.8e-4 of the peak in the last quarter); with dt_max = 2 ms it stayed at 4-7 J/m,
    the level of the same tank without any body (see docs/validation.md)."""
    res = crowd(spacing=0.0125, t_end=20.0)
    failed = [f"{m.quantity}: {m.value_text()}" for m in res.measures() if m.passed is False]
    assert not failed, failed


@pytest.mark.parametrize("what,message", [("nan", "NaN"), ("spin", "spinning"),
                                          ("away", "runs away")])
def test_a_diverging_body_stops_the_run_with_a_clear_error(what, message):
    from sph_gym.simulation import SimulationError

    scene = Scene(spacing=0.05, tank=Tank(lo=(-0.5, 0.0), hi=(0.5, 1.0)),
                  blocks=[FluidBlock(lo=(-0.5, 0.0), hi=(0.5, 0.3))],
                  bodies=[Body(parts=[Box(center=(0.0, 0.6), size=(0.2, 0.2))], density=500.0,
                               name="crate")])
    sim = Simulation(scene)
    sim.step()
    if what == "nan":
        sim.body_omega[0] = np.nan
    elif what == "spin":
        sim.body_omega[0] = 1e4
    else:
        sim.body_vel[0] = (0.0, 1e3)
    with pytest.raises(SimulationError, match=f"body 0 \\(crate\\).*{message}"):
        sim.step()


def test_a_runaway_fluid_particle_names_the_solids_it_is_squeezed_between():
    """A fluid particle that runs away says which solids lie within the kernel support of
    it, nearest first, and when two lie within 1.5 spacings (a heavy body slamming onto a
    layer of fluid one or two particles deep: benchmarks/slams.py) that it is squeezed
    between them, with the advice that goes with it. Far from every solid, neither."""
    from sph_gym.simulation import SimulationError

    dx = 0.05
    scene = Scene(spacing=dx, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.3))],
                  bodies=[Body(parts=[Box(center=(0.5, 0.8), size=(0.2, 0.2))],
                               density=500.0, name="crate")])
    sim = Simulation(scene)
    i = int(np.argmin(np.hypot(sim.x[:, 0] - 0.5, sim.x[:, 1] - 0.15)))  # mid-depth
    sim.v[i] = (0.0, 2.0 * sim.runaway_speed)
    with pytest.raises(SimulationError, match="runs away") as err:
        sim._check()
    assert "spacings from" not in str(err.value) and "squeezed" not in str(err.value)
    # the body lowered onto the floor, the particle put in the gap under it
    sim.body_pos[0] = (0.5, 0.1 + 0.5 * dx)
    sim._place_bodies(sim.time)
    floor = float(np.min(sim.xb[:, 1]))
    sim.x[i] = (0.5, floor + 1.2 * dx)
    with pytest.raises(SimulationError, match="runs away") as err:
        sim._check()
    msg = str(err.value)
    assert "spacings from" in msg and "body 0 (crate)" in msg and "the tank's walls" in msg
    assert "squeezed between" in msg and "finer spacing" in msg, msg
