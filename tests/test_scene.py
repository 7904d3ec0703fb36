"""Scene files and the Python builder: bundled scenes, round trips, validation messages, rigid
bodies in scene files, and the removal of fluid particles inside static solids and bodies."""

from __future__ import annotations

import copy
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

import sph_gym
from sph_gym import (
    Box,
    Circle,
    Fluid,
    FluidBlock,
    Output,
    Polygon,
    Scene,
    SceneError,
    Simulation,
    SimulationError,
    Solid,
    Solver,
    Tank,
)
from sph_gym.rigid import Body, Oscillation
from sph_gym.scene import BOUNDARY_MODELS, tomllib  # tomllib: the stdlib parser, or tomli on 3.10
from sph_gym.solvers.dfsph import CONFINED_CREEP

SCENES_DIR = Path(sph_gym.__file__).resolve().parent / "scenes"  # shipped in the package
DOC = Path(__file__).resolve().parents[1] / "docs" / "scene-format.md"
BUNDLED = sorted(p.stem for p in SCENES_DIR.glob("*.toml"))


# tiny scenes run fastest on one thread (and do not stall on a busy machine)
pytestmark = pytest.mark.usefixtures("one_thread")


def small() -> dict:
    """A small valid scene as a dict shaped like the file format."""
    return {
        "spacing": 0.05,
        "end_time": 0.1,
        "tank": {"lo": [0.0, 0.0], "hi": [1.0, 1.0]},
        "fluid_block": [{"lo": [0.0, 0.0], "hi": [0.5, 0.5]}],
    }


# ---------------------------------------------------------------------------- bundled scenes


def test_the_scenes_are_bundled():
    assert {"dam_break", "hydrostatic", "obstacle", "floating"} <= set(BUNDLED)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scene_loads_and_builds(name):
    scene = Scene.from_file(SCENES_DIR / f"{name}.toml")
    assert scene.validate() is scene
    sim = Simulation(scene)  # builds the particles only; no step
    assert sim.n_fluid > 0 and sim.n_boundary > 0
    lo, hi = sim.domain
    assert np.all(sim.positions >= lo) and np.all(sim.positions <= hi)


def test_dam_break_is_the_reference_scene():
    s = Scene.from_file(SCENES_DIR / "dam_break.toml")
    assert s.spacing == 0.025 and s.end_time == 3.0
    assert s.tank.lo == (-2.0, 0.0) and s.tank.hi == (2.0, 4.0) and s.tank.closed_top
    assert len(s.blocks) == 1
    assert s.blocks[0].lo == (-2.0, 0.0) and s.blocks[0].hi == (-0.5, 1.5)
    assert s.fluid.density == 1000.0 and s.fluid.viscosity == 0.01
    sv = s.solver
    assert sv.method == "dfsph" and sv.dt_max == 0.005
    assert sv.max_density_error == 0.001 and sv.max_divergence_error == 0.001
    assert sv.min_iterations == 2 and sv.max_iterations == 100
    assert sv.speed_of_sound is None  # derived, not frozen


def test_derived_speed_of_sound_follows_the_fastest_start():
    """Ten times the free-fall speed over the fluid's height, or ten times the fastest
    motion the scene sets, whichever is larger: a block thrown without gravity gets a
    stiff enough WCSPH (it got 0.01 m/s), a still scene keeps the free-fall figure."""
    def scene(**kw):
        return Scene(spacing=0.05, tank=Tank(lo=(0, 0), hi=(2, 2)), **kw)

    still = scene(blocks=[FluidBlock(lo=(0, 0), hi=(1, 0.5))])
    assert still.start_speed == 0.0
    assert still.speed_of_sound == pytest.approx(10 * np.sqrt(2 * 9.81 * 0.5))
    thrown = scene(blocks=[FluidBlock(lo=(0.5, 0.5), hi=(1, 1), velocity=(3.0, 4.0))],
                   gravity=(0.0, 0.0))
    assert thrown.speed_of_sound == pytest.approx(50.0)
    spun = scene(blocks=[FluidBlock(lo=(0, 0), hi=(2, 0.5))],
                 bodies=[Body(parts=[Box(center=(1.0, 1.0), size=(0.2, 0.2))], density=500.0,
                              velocity=(30.0, 0.0), angular_velocity=100.0)])
    assert spun.start_speed == pytest.approx(30.0 + 100.0 * np.hypot(0.1, 0.1))
    paddle = scene(blocks=[FluidBlock(lo=(0, 0), hi=(2, 0.5))],
                   bodies=[Body(parts=[Box(center=(1.0, 1.0), size=(0.2, 0.2))],
                                kind="kinematic",
                                motion=Oscillation(amplitude=(0.5, 0.0), period=0.1))])
    assert paddle.start_speed == pytest.approx(2 * np.pi / 0.1 * 0.5)
    assert paddle.speed_of_sound == pytest.approx(10 * paddle.start_speed)
    # a simulation keeps the value of its build, as its compiled step does, when a motion
    # is replaced later (an env may do so between episodes)
    sim = Simulation(paddle)
    c_s = sim.speed_of_sound
    paddle.bodies[0].motion = Oscillation(amplitude=(1.0, 0.0), period=0.1)
    assert paddle.speed_of_sound > c_s and sim.speed_of_sound == c_s
    assert scene(blocks=[FluidBlock(lo=(0, 0), hi=(1, 0.5))], gravity=(0.0, 0.0),
                 solver=Solver(speed_of_sound=7.0)).speed_of_sound == 7.0
    # the height is the fluid's extent along gravity, whichever way it points
    sideways = scene(blocks=[FluidBlock(lo=(0, 0), hi=(1, 0.5))], gravity=(-9.81, 0.0))
    assert sideways.fluid_height == pytest.approx(1.0)
    assert sideways.speed_of_sound == pytest.approx(10 * np.sqrt(2 * 9.81 * 1.0))
    tilted = scene(blocks=[FluidBlock(lo=(0, 0), hi=(1, 0.5))], gravity=(-3.0, -4.0))
    assert tilted.fluid_height == pytest.approx(0.6 * 1.0 + 0.8 * 0.5)

def test_hydrostatic_and_obstacle_scenes():
    h = Scene.from_file(SCENES_DIR / "hydrostatic.toml")
    assert h.spacing == 0.02 and h.end_time == 3.0
    assert h.tank.hi[0] - h.tank.lo[0] == pytest.approx(1.0)
    assert h.fluid_height == pytest.approx(0.5)
    o = Scene.from_file(SCENES_DIR / "obstacle.toml")
    kinds = sorted(type(s.shape).__name__ for s in o.solids)
    assert kinds == ["Box", "Circle"]


def test_floating_scene():
    s = Scene.from_file(SCENES_DIR / "floating.toml")
    assert s.spacing == 0.02 and s.end_time == 5.0
    assert s.tank.lo == (0.0, 0.0) and s.tank.hi == (2.0, 1.2) and s.tank.closed_top
    assert s.fluid_height == pytest.approx(0.6)
    assert [b.density for b in s.bodies] == [200.0, 500.0, 800.0]
    surface = s.blocks[0].hi[1]
    for b in s.bodies:
        assert b.kind == "dynamic" and b.mass is None and len(b.parts) == 1
        box = b.parts[0]
        assert isinstance(box, Box) and tuple(box.size) == (0.2, 0.2)
        # each starts at its rest draft: submerged depth = density / rho0 * height
        draft = surface - (box.center[1] - 0.1)
        assert draft == pytest.approx(b.density / s.fluid.density * 0.2)


@pytest.mark.parametrize("name", BUNDLED)
def test_every_key_in_bundled_scene_is_commented(name):
    for i, line in enumerate((SCENES_DIR / f"{name}.toml").read_text().splitlines(), 1):
        if re.match(r"\s*[A-Za-z_]+\s*=", line):
            assert "#" in line, f"{name}.toml line {i} has no comment: {line!r}"


def test_docs_list_every_key():
    doc = DOC.read_text()
    for cls in (Scene, Fluid, Solver, Tank, FluidBlock, Output, Box, Circle, Polygon, Body,
                Oscillation):
        for f in dataclasses.fields(cls):
            if cls is Scene and f.name in ("blocks", "solids", "bodies", "domain_lo",
                                           "domain_hi", "fluid", "solver", "tank", "output"):
                continue  # tables and arrays of tables, documented under their file names
            assert f"`{f.name}`" in doc, f"docs/scene-format.md misses {cls.__name__}.{f.name}"
    for table in ("[fluid]", "[solver]", "[tank]", "[domain]", "[[fluid_block]]", "[[solid]]",
                  "[[body]]", "[body.motion]", "[output]"):
        assert table in doc
    for kind in ("dynamic", "static", "kinematic"):
        assert f'`"{kind}"`' in doc
    assert "`shape`" in doc  # the single-shape form of a body


def test_docs_example_is_a_valid_scene():
    doc = DOC.read_text()
    toml_blocks = re.findall(r"```toml\n(.*?)```", doc, re.S)
    assert toml_blocks
    kinds = set()
    for body in toml_blocks:
        scene = Scene.from_dict(tomllib.loads(body))
        kinds |= {b.kind for b in scene.bodies}
        if any(len(b.parts) > 1 for b in scene.bodies):
            kinds.add("compound")
    assert {"dynamic", "kinematic", "compound"} <= kinds  # floating box, cup, paddle


# ---------------------------------------------------------------------------- round trips


def full_scene() -> Scene:
    return Scene(
        spacing=0.05, end_time=0.5, gravity=(0.0, -9.0), gravity_ramp=0.25,
        boundary_offset=0.6,
        domain_lo=(-0.5, -0.5), domain_hi=(2.5, 1.5),
        fluid=Fluid(density=998.0, viscosity=0.02, boundary_friction=0.1),
        solver=Solver(method="wcsph", max_density_error=0.01, max_divergence_error=0.02,
                      min_iterations=3, max_iterations=50, divergence_solver=False,
                      warm_start=False, pressure_cfl=0.5, cfl=0.3,
                      dt_min=1e-5, dt_max=1e-3, speed_of_sound=40.0, wcsph_exponent=5.0),
        tank=Tank(lo=(0.0, 0.0), hi=(2.0, 1.0), closed_top=False),
        blocks=[FluidBlock(lo=(0.0, 0.0), hi=(0.5, 0.5), velocity=(0.1, 0.0)),
                FluidBlock(lo=(1.5, 0.0), hi=(2.0, 0.3))],
        solids=[Solid(Box(center=(1.0, 0.2), size=(0.2, 0.4), angle=0.3)),
                Solid(Circle(center=(1.0, 0.7), radius=0.1)),
                Solid(Polygon(vertices=[[0.6, 0.8], [0.8, 0.8], [0.7, 0.95]]))],
        bodies=[Body(parts=[Box(center=(0.25, 0.6), size=(0.2, 0.1), angle=0.1)],
                     density=500.0, velocity=(0.1, -0.2), angular_velocity=0.5, friction=0.3,
                     name="raft"),
                Body(parts=[Box(center=(1.7, 0.5), size=(0.3, 0.04)),
                            Box(center=(1.57, 0.6), size=(0.04, 0.16)),
                            Box(center=(1.83, 0.6), size=(0.04, 0.16))],
                     mass=4.0, name="cup"),
                Body(parts=[Circle(center=(0.8, 0.85), radius=0.05)], kind="static"),
                Body(parts=[Polygon(vertices=[[1.2, 0.7], [1.3, 0.7], [1.25, 0.9]])],
                     kind="kinematic", motion=Oscillation(amplitude=(0.05, 0.0),
                                                          angle_amplitude=0.2, period=0.8,
                                                          phase=0.5, ramp=0.2))],
        output=Output(fps=20.0, color_by="density", width=320, height=160),
    ).validate()


@pytest.mark.parametrize("make", [full_scene, *[
    (lambda n=n: Scene.from_file(SCENES_DIR / f"{n}.toml")) for n in BUNDLED]])
def test_round_trip_to_dict_from_dict(make):
    scene = make()
    d = scene.to_dict()
    again = Scene.from_dict(copy.deepcopy(d))
    assert again.to_dict() == d
    assert json.loads(json.dumps(d)) == d  # plain values only


def test_round_trip_keeps_every_value():
    d = full_scene().to_dict()
    s = Scene.from_dict(d)
    assert s.solver.method == "wcsph" and s.solver.speed_of_sound == 40.0
    assert s.boundary_offset == 0.6 and s.tank.closed_top is False
    assert s.domain_lo == (-0.5, -0.5) and s.domain_hi == (2.5, 1.5)
    assert [type(x.shape) for x in s.solids] == [Box, Circle, Polygon]
    assert s.solids[0].shape.angle == 0.3
    assert s.blocks[0].velocity == (0.1, 0.0)
    assert s.output.color_by == "density"
    assert s.gravity_ramp == 0.25
    assert s.solver.warm_start is False and s.solver.pressure_cfl == 0.5
    raft, cup, ball, wedge = s.bodies
    assert raft.kind == "dynamic" and raft.density == 500.0 and raft.mass is None
    assert raft.velocity == (0.1, -0.2) and raft.angular_velocity == 0.5
    assert raft.friction == 0.3 and raft.name == "raft" and raft.parts[0].angle == 0.1
    assert cup.mass == 4.0 and cup.density is None and len(cup.parts) == 3
    assert ball.kind == "static" and isinstance(ball.parts[0], Circle)
    assert wedge.kind == "kinematic" and isinstance(wedge.parts[0], Polygon)
    assert wedge.motion == Oscillation(amplitude=(0.05, 0.0), angle_amplitude=0.2, period=0.8,
                                       phase=0.5, ramp=0.2)


def test_derived_values_stay_derived():
    d = Scene.from_dict(small()).to_dict()
    assert "speed_of_sound" not in d["solver"]
    assert "boundary_offset" not in d and "domain" not in d


def test_json_file_round_trip(tmp_path):
    d = full_scene().to_dict()
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(d))
    assert Scene.from_file(path).to_dict() == d


# ---------------------------------------------------------------------------- bad input


def _set(path: str, value):
    """A mutation of the small scene: set ``a.b`` (or ``a.0.b`` into lists) to ``value``."""

    def mutate(d):
        keys = path.split(".")
        target = d
        for k in keys[:-1]:
            target = target[int(k)] if isinstance(target, list) else target.setdefault(k, {})
        target[keys[-1]] = value

    return mutate


BAD = [
    # (id, mutation, substrings the message must contain)
    ("unknown top-level key", _set("spacng", 0.05), ["spacng", "allowed top-level keys"]),
    ("unknown solver key", _set("solver.metod", "dfsph"), ["solver.metod", "method"]),
    ("unknown fluid key", _set("fluid.rho", 1000.0), ["fluid.rho"]),
    ("unknown block key", _set("fluid_block.0.vel", [0, 0]), ["fluid_block[0].vel"]),
    ("unknown solver method", _set("solver.method", "sph"), ["solver.method", "dfsph", "wcsph"]),
    ("zero spacing", _set("spacing", 0.0), ["spacing", "> 0"]),
    ("negative spacing", _set("spacing", -0.05), ["spacing", "> 0"]),
    ("block outside the domain", _set("domain", {"lo": [0.2, -0.5], "hi": [1.5, 1.5]}),
     ["fluid_block[0]", "outside the domain"]),
    ("block sticks out of the tank", _set("fluid_block.0.hi", [1.2, 0.5]),
     ["fluid_block[0]", "sticks out of the tank"]),
    ("block thinner than a spacing", _set("fluid_block.0.hi", [0.5, 0.01]),
     ["fluid_block[0]", "thinner"]),
    ("block hi below lo", _set("fluid_block.0.hi", [-0.5, 0.5]), ["fluid_block[0].hi"]),
    ("max < min iterations", _set("solver.max_iterations", 1),
     ["solver.max_iterations", "solver.min_iterations"]),
    ("non-integer iterations", _set("solver.max_iterations", 2.5),
     ["solver.max_iterations", "integer"]),
    ("infinite iterations", _set("solver.max_iterations", float("inf")),
     ["solver.max_iterations", "finite"]),
    ("dt_min > dt_max", _set("solver.dt_min", 0.01), ["solver.dt_min", "solver.dt_max"]),
    ("cfl above 1", _set("solver.cfl", 1.5), ["solver.cfl"]),
    ("bad shape name", _set("solid", [{"shape": "triangle", "center": [0.5, 0.5]}]),
     ["solid[0].shape", "box", "circle", "polygon"]),
    ("shape missing", _set("solid", [{"center": [0.5, 0.5]}]), ["solid[0]", "shape"]),
    ("unknown shape key", _set("solid", [{"shape": "circle", "centre": [0.5, 0.5]}]),
     ["solid[0]", "centre"]),
    ("polygon with 2 vertices", _set("solid", [{"shape": "polygon",
                                                "vertices": [[0, 0], [1, 1]]}]),
     ["solid[0].vertices", "3"]),
    ("circle with negative radius", _set("solid", [{"shape": "circle", "radius": -1.0}]),
     ["solid[0].radius"]),
    ("box with a string size", _set("solid", [{"shape": "box", "size": "big"}]),
     ["solid[0].size"]),
    ("string spacing", _set("spacing", "0.05"), ["spacing", "must be a number"]),
    ("string viscosity", _set("fluid.viscosity", "low"), ["fluid.viscosity", "number"]),
    ("unknown viscosity model", _set("fluid.viscosity_model", "sph"),
     ["fluid.viscosity_model", "monaghan", "morris"]),
    ("numeric viscosity model", _set("fluid.viscosity_model", 1),
     ["fluid.viscosity_model", "monaghan"]),
    ("string in a vector", _set("gravity", ["0", "down"]), ["gravity"]),
    ("numeric strings in a vector", _set("fluid_block.0.hi", ["0.5", "0.5"]),
     ["fluid_block[0].hi", "two numbers"]),
    ("string vertices", _set("solid", [{"shape": "polygon",
                                        "vertices": [["0", "0"], [1, 0], [1, 1]]}]),
     ["solid[0].vertices"]),
    ("bool where a number goes", _set("fluid.density", True), ["fluid.density", "number"]),
    ("number where a bool goes", _set("tank.closed_top", 1), ["tank.closed_top", "true"]),
    ("bad color_by", _set("output.color_by", "vorticity"), ["output.color_by", "speed"]),
    ("non-positive fps", _set("output.fps", 0), ["output.fps"]),
    ("table where a value goes", _set("tank", 3), ["tank"]),
    ("no fluid", _set("fluid_block", []), ["fluid_block"]),
    ("negative gravity_ramp", _set("gravity_ramp", -1.0), ["gravity_ramp", ">= 0"]),
    ("number where warm_start goes", _set("solver.warm_start", 1),
     ["solver.warm_start", "true or false"]),
    ("negative pressure_cfl", _set("solver.pressure_cfl", -0.5), ["solver.pressure_cfl"]),
    ("unknown pressure_gradient", _set("solver.pressure_gradient", "renormalised"),
     ["solver.pressure_gradient", "symmetric", "corrected"]),
]

FLOATER = {"shape": "box", "center": [0.5, 0.5], "size": [0.2, 0.2], "density": 500.0}
PADDLE = {"kind": "kinematic", "shape": "box", "center": [0.8, 0.5], "size": [0.05, 0.4],
          "motion": {"amplitude": [0.05, 0.0], "period": 1.0}}


def _body(**changes):
    """Set ``body`` of the small scene to one body: ``FLOATER`` with ``changes`` (a value of
    None removes the key)."""
    b = {**FLOATER, **changes}
    return _set("body", [{k: v for k, v in b.items() if v is not None}])


BAD_BODIES = [
    ("unknown body key", _body(colour="red"), ["body[0].colour", "allowed keys", "density"]),
    ("shape key in the parts form", _set("body", [{"parts": [{"shape": "box"}],
                                                   "density": 500.0, "radius": 0.1}]),
     ["body[0].radius"]),
    ("key of another shape", _body(radius=0.1), ["body[0] (box).radius", "size"]),
    ("unknown kind", _body(kind="floating"), ["body[0].kind", "dynamic", "static",
                                              "kinematic"]),
    ("both density and mass", _body(mass=3.0), ["body[0]", "exactly one", "density", "mass"]),
    ("neither density nor mass", _body(density=None), ["body[0]", "exactly one", "density",
                                                       "mass"]),
    ("zero density", _body(density=0.0), ["body[0].density", "> 0"]),
    ("string mass", _body(density=None, mass="heavy"), ["body[0].mass", "number"]),
    ("kinematic without motion", _body(kind="kinematic", density=None),
     ["body[0]", "kinematic", "motion"]),
    ("motion on a dynamic body", _body(motion={"period": 1.0}),
     ["body[0]", "only kinematic", "motion", "dynamic"]),
    ("motion on a static body", _body(kind="static", motion={"period": 1.0}),
     ["body[0]", "only kinematic", "static"]),
    ("unknown motion key", _set("body", [{**PADDLE, "motion": {"periode": 1.0}}]),
     ["body[0].motion.periode", "period"]),
    ("motion not a table", _set("body", [{**PADDLE, "motion": 2.0}]),
     ["body[0].motion", "table"]),
    ("zero period", _set("body", [{**PADDLE, "motion": {"period": 0.0}}]),
     ["body[0].motion.period", "> 0"]),
    ("bad amplitude", _set("body", [{**PADDLE, "motion": {"amplitude": 0.1}}]),
     ["body[0].motion.amplitude", "[x, y]"]),
    ("empty parts", _set("body", [{"parts": [], "density": 500.0}]),
     ["body[0].parts", "non-empty"]),
    ("no shape and no parts", _set("body", [{"density": 500.0}]),
     ["body[0]", "shape", "parts"]),
    ("shape and parts", _body(parts=[{"shape": "circle"}]), ["body[0]", "shape", "parts",
                                                              "not both"]),
    ("part without a shape", _set("body", [{"parts": [{"shape": "box"}, {"radius": 0.1}],
                                            "density": 500.0}]),
     ["body[0].parts[1]", "shape"]),
    ("bad part size", _set("body", [{"parts": [{"shape": "box", "size": [0.1, -0.1]}],
                                     "density": 500.0}]),
     ["body[0].parts[0].size", "positive"]),
    ("negative friction", _body(friction=-0.1), ["body[0].friction", ">= 0"]),
    ("bad velocity", _body(velocity=[1.0]), ["body[0].velocity"]),
    ("name not a string", _body(name=3), ["body[0].name", "string"]),
    ("body not a table", _set("body", [3]), ["body[0]", "table"]),
]
BAD += BAD_BODIES


@pytest.mark.parametrize("mutate, words", [(m, w) for _, m, w in BAD], ids=[b[0] for b in BAD])
def test_bad_input_raises_scene_error_naming_the_key(mutate, words):
    d = small()
    mutate(d)
    with pytest.raises(SceneError) as err:
        Scene.from_dict(d)
    msg = str(err.value)
    for w in words:
        assert w in msg, f"{w!r} not in message {msg!r}"


def test_bodies_are_walls_too():
    d = small()
    del d["tank"]
    d["body"] = [{"kind": "static", "shape": "box", "center": [0.25, -0.1], "size": [1, 0.2]}]
    assert Scene.from_dict(d).bodies[0].kind == "static"


def test_no_walls():
    d = small()
    del d["tank"]
    with pytest.raises(SceneError, match="no walls"):
        Scene.from_dict(d)


def test_builder_errors_too():
    with pytest.raises(SceneError, match="solver.dt_min"):
        Scene(tank=Tank(), blocks=[FluidBlock(hi=(0.5, 0.5))],
              solver=Solver(dt_min=1.0, dt_max=0.1)).validate()
    with pytest.raises(SceneError, match="spacing"):
        Simulation(Scene(spacing=-1.0, tank=Tank(), blocks=[FluidBlock()]))


def test_malformed_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('spacing = 0.05\n[solver\nmethod = "dfsph"\n')
    with pytest.raises(SceneError, match="broken.toml.*not valid toml"):
        Scene.from_file(path)


def test_file_errors_name_the_file(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text("spacing = 0.05\n[tank]\n[[fluid_block]]\nhi = [0.5, 0.5]\n"
                    "[solver]\nmax_iteration = 10\n")
    with pytest.raises(SceneError, match=r"typo.toml: unknown key solver.max_iteration"):
        Scene.from_file(path)
    with pytest.raises(SceneError, match="does not exist"):
        Scene.from_file(tmp_path / "missing.toml")
    other = tmp_path / "scene.yaml"
    other.write_text("spacing: 0.05\n")
    with pytest.raises(SceneError, match=r"\.toml or \.json"):
        Scene.from_file(other)


# ---------------------------------------------------------------------------- bodies

BODIES_TOML = """
spacing = 0.05
gravity_ramp = 0.5

[tank]
lo = [0.0, 0.0]
hi = [2.0, 1.0]

[[fluid_block]]
lo = [0.0, 0.0]
hi = [2.0, 0.5]

[[body]]                  # the single-shape form
name = "float"
density = 500.0
shape = "circle"
center = [0.5, 0.5]
radius = 0.1

[[body]]                  # the parts form: an open cup of three boxes
name = "cup"
mass = 6.0
friction = 0.2
velocity = [0.0, -0.5]
angular_velocity = 0.1

[[body.parts]]
shape = "box"
center = [1.2, 0.62]
size = [0.3, 0.04]

[[body.parts]]
shape = "box"
center = [1.07, 0.74]
size = [0.04, 0.2]

[[body.parts]]
shape = "box"
center = [1.33, 0.74]
size = [0.04, 0.2]

[[body]]                  # a kinematic paddle, parts inline
name = "paddle"
kind = "kinematic"
parts = [{shape = "box", center = [1.8, 0.5], size = [0.05, 0.6], angle = 0.0}]

[body.motion]
amplitude = [0.1, 0.0]
angle_amplitude = 0.05
period = 2.0
phase = 0.0
ramp = 1.0

[[body]]
kind = "static"
shape = "polygon"
vertices = [[0.1, 0.8], [0.3, 0.8], [0.2, 0.95]]
"""


def test_bodies_parse_from_toml(tmp_path):
    path = tmp_path / "bodies.toml"
    path.write_text(BODIES_TOML)
    s = Scene.from_file(path)
    assert s.gravity_ramp == 0.5
    assert [b.name for b in s.bodies] == ["float", "cup", "paddle", ""]
    assert [b.kind for b in s.bodies] == ["dynamic", "dynamic", "kinematic", "static"]
    fl, cup, paddle, wedge = s.bodies
    assert len(fl.parts) == 1 and isinstance(fl.parts[0], Circle)
    assert fl.parts[0].radius == 0.1 and tuple(fl.parts[0].center) == (0.5, 0.5)
    assert fl.density == 500.0 and fl.mass is None and fl.motion is None
    assert fl.friction == 0.5 and fl.velocity == (0.0, 0.0)  # defaults
    assert len(cup.parts) == 3 and all(isinstance(p, Box) for p in cup.parts)
    assert cup.mass == 6.0 and cup.density is None and cup.friction == 0.2
    assert cup.velocity == (0.0, -0.5) and cup.angular_velocity == 0.1
    assert tuple(cup.parts[1].size) == (0.04, 0.2)
    assert isinstance(paddle.motion, Oscillation)
    assert paddle.motion.amplitude == (0.1, 0.0) and paddle.motion.period == 2.0
    assert paddle.motion.angle_amplitude == 0.05 and paddle.motion.ramp == 1.0
    assert isinstance(wedge.parts[0], Polygon) and len(wedge.parts[0].vertices) == 3
    # the domain covers the bodies too
    lo, hi = s.domain
    for b in s.bodies:
        for part in b.parts:
            assert np.all(part.outline() >= lo) and np.all(part.outline() <= hi)
    # and the whole thing survives a round trip, through JSON too
    d = s.to_dict()
    assert all("parts" in b and "shape" not in b for b in d["body"])
    assert Scene.from_dict(json.loads(json.dumps(d))).to_dict() == d


def test_single_shape_equals_one_part():
    a = small()
    a["body"] = [dict(FLOATER)]
    b = small()
    b["body"] = [{"density": 500.0, "parts": [{"shape": "box", "center": [0.5, 0.5],
                                               "size": [0.2, 0.2]}]}]
    assert Scene.from_dict(a).to_dict() == Scene.from_dict(b).to_dict()


def test_callable_motion_cannot_be_written():
    scene = Scene.from_dict({**small(), "body": [dict(PADDLE)]})
    scene.bodies[0].motion = lambda t: (np.zeros(2), 0.0, np.zeros(2), 0.0)
    scene.validate()  # a callable is a valid motion in Python
    with pytest.raises(SceneError, match="callable"):
        scene.to_dict()


def test_gravity_ramp():
    s = Scene.from_dict({**small(), "gravity_ramp": 0.4})
    assert s.gravity_at(0.0) == pytest.approx((0.0, 0.0))
    assert s.gravity_at(0.2) == pytest.approx((0.0, -9.81 / 2))
    assert s.gravity_at(0.4) == s.gravity_at(1.0) == s.gravity
    assert Scene.from_dict(small()).gravity_at(0.0) == (0.0, -9.81)


def test_overlapping_blocks_fill_the_overlap_once():
    """Two blocks whose lattices are offset from each other: the first fills the overlap.
    Both lattices there made twice the density, and the run blew up at step 2."""
    dx = 0.02
    first, second = FluidBlock(lo=(0, 0), hi=(0.5, 0.5)), FluidBlock(lo=(0.31, 0.013),
                                                                     hi=(0.8, 0.4))
    sim = Simulation(Scene(spacing=dx, tank=Tank(lo=(0, 0), hi=(1, 1)),
                           blocks=[first, second]))
    x = sim.positions
    gaps = np.hypot(*(x[:, None, :] - x[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() > 0.6 * dx  # at the seam; none doubled
    area = 0.5 * 0.5 + (0.8 - 0.5) * (0.4 - 0.013)  # the union
    assert abs(sim.n_fluid * dx * dx / area - 1.0) < 0.03, sim.n_fluid
    sim.run(until=0.3)  # and it runs


def test_fluid_inside_bodies_is_removed():
    dx = 0.05
    bodies = [
        Body(parts=[Box(center=(0.3, 0.3), size=(0.2, 0.3), angle=0.4)], density=500.0),
        # a cup: walls thicker than twice the boundary layer's depth (1.22 dx), or each
        # would be one particle and hold no fluid (test_a_solid_thinner_than_...)
        Body(parts=[Box(center=(0.7, 0.42), size=(0.3, 0.07)),
                    Box(center=(0.57, 0.54), size=(0.07, 0.2)),
                    Box(center=(0.83, 0.54), size=(0.07, 0.2))], mass=2.0),
        Body(parts=[Circle(center=(0.3, 0.75), radius=0.1)], kind="static"),
        Body(parts=[Polygon(vertices=[[0.6, 0.75], [0.9, 0.75], [0.75, 0.95]])],
             kind="kinematic", motion=Oscillation(amplitude=(0.02, 0.0))),
    ]
    scene = Scene(spacing=dx, tank=Tank(lo=(0, 0), hi=(1, 1)),
                  blocks=[FluidBlock(lo=(0, 0), hi=(1, 1))], bodies=bodies)
    sim = Simulation(scene)  # builds only; no step
    x = sim.positions
    assert 0 < sim.n_fluid < 20 * 20
    for i, body in enumerate(scene.bodies):
        assert not np.any(body.contains(x)), f"fluid inside body {i}"
        # and none closer than half a spacing to its surface
        assert not np.any(body.contains(x, margin=0.5 * dx - 1e-6)), f"fluid at body {i}"
    # the cup's inside (between its walls, above its floor) keeps its fluid
    inside_cup = (x[:, 0] > 0.6) & (x[:, 0] < 0.8) & (x[:, 1] > 0.47) & (x[:, 1] < 0.64)
    assert np.any(inside_cup)


def test_fluid_inside_the_floating_scene_bodies_is_removed():
    scene = Scene.from_file(SCENES_DIR / "floating.toml")
    scene.spacing = 0.05  # build only, coarse
    sim = Simulation(scene)
    assert sim.n_fluid > 0
    for body in scene.bodies:
        assert not np.any(body.contains(sim.positions))


# ---------------------------------------------------------------------------- solids


def test_fluid_inside_static_solids_is_removed():
    box = Box(center=(0.3, 0.3), size=(0.2, 0.3), angle=0.4)
    circle = Circle(center=(0.7, 0.6), radius=0.15)
    tri = Polygon(vertices=[[0.2, 0.7], [0.45, 0.7], [0.3, 0.9]])
    dx = 0.05
    scene = Scene(spacing=dx, tank=Tank(lo=(0, 0), hi=(1, 1)),
                  blocks=[FluidBlock(lo=(0, 0), hi=(1, 1))],
                  solids=[Solid(box), Solid(circle), Solid(tri)])
    sim = Simulation(scene)
    x = sim.positions
    assert 0 < sim.n_fluid < 20 * 20
    for shape in (box, circle, tri):
        assert not np.any(shape.contains(x)), f"fluid inside {shape}"
        # and none closer than half a spacing to the surface
        assert not np.any(shape.contains(x, margin=0.5 * dx - 1e-6))
    # the solids' outlines are there for the renderer
    assert len(sim.solid_outlines) == 3
    assert all(o.ndim == 2 and o.shape[1] == 2 and len(o) >= 3 for o in sim.solid_outlines)


def test_solid_covering_all_fluid_is_an_error():
    scene = Scene(spacing=0.05, tank=Tank(lo=(0, 0), hi=(1, 1)),
                  blocks=[FluidBlock(lo=(0.2, 0.2), hi=(0.4, 0.4))],
                  solids=[Solid(Box(center=(0.3, 0.3), size=(0.5, 0.5)))])
    with pytest.raises(ValueError, match="no fluid particle"):
        Simulation(scene)


def _full_tank(method: str, top: float = 1.0, body: bool = False) -> Scene:
    bodies = [Body(parts=[Box(center=(0.5, 0.5), size=(0.2, 0.2))], density=500.0)] \
        if body else []
    return Scene(spacing=0.1, tank=Tank(lo=(0, 0), hi=(1, 1)),
                 blocks=[FluidBlock(lo=(0, 0), hi=(1, top))], bodies=bodies,
                 solver=Solver(method=method))


@pytest.mark.parametrize("wall", ["akinci", "mirrored"])
@pytest.mark.parametrize("body", [False, True])
def test_dfsph_holds_a_fluid_that_fills_its_container(body, wall):
    """A closed tank filled to the lid (around a light box too). Held at rest density such
    a fluid blew up within 0.1 s (step 38 at dx = 0.05 m): the lattice it starts on sums to
    1.0009 of rest density, and it cannot expand. DFSPH holds it at its mean density
    instead (Simulation.confined, sph_gym.solvers.dfsph._targets). Over 2 s: every solve
    meets its tolerance, the fluid stays in the tank, its mean density creeps no further
    than the CONFINED_CREEP beyond which a uniform pressure holds it as WCSPH holds the
    density (_mean_pressure), its
    pressure grows with depth as rho0 g (time-averaged slope over the last 0.5 s: measured
    1.02 and 1.04 of it), and the box rises to the lid. With the mirrored wall the mean
    stays above rest density; with the "akinci" wall, which does no work, the uniform
    pressure brings it back down past it (to 0.99895 at 1.49 s without the box, 0.99993
    with it; measured 2026-12-18), so the band is then WCSPH's 1 % on either side."""
    scene = _full_tank("dfsph", body=body)
    scene.solver.boundary_pressure = wall
    scene.spacing = 0.05
    scene.solver.dt_max = 1e-3
    sim = Simulation(scene)
    assert sim.confined
    slopes, means = [], []
    while sim.time < 2.0:
        info = sim.step()
        assert info.density_error <= scene.solver.max_density_error, (sim.time, info)
        means.append(float(np.mean(sim.rho_hat)))
        if sim.time > 1.5:
            y = sim.positions[:, 1]
            mid = (y > 0.2) & (y < 0.8)
            slopes.append(-np.polyfit(y[mid], sim.pressures[mid], 1)[0]
                          / (scene.fluid.density * 9.81))
    x = sim.positions
    assert np.all((x > 0.0) & (x < 1.0))
    # beyond CONFINED_CREEP the mean is held as WCSPH holds the density: within WCSPH's
    # tolerance (1 %) of it (measured 1.0104 to 1.0124 of rest density)
    lowest = 1.0 if wall == "mirrored" else 1.0 - 0.01
    assert lowest < min(means) and max(means) < 1.0 + CONFINED_CREEP + 0.01, (min(means),
                                                                               max(means))
    assert np.mean(slopes) == pytest.approx(1.0, abs=0.1), np.mean(slopes)
    if body:  # the box's top rests against the lid (through the film the wall keeps)
        film = BOUNDARY_MODELS[wall]["film"] or 0.0
        assert sim.body_pos[0, 1] > 0.85 - film * scene.spacing, sim.body_pos


def test_a_viscosity_that_needs_steps_below_dt_min_is_refused():
    """The explicit viscosity's stable step is VISCOUS_CFL h^2 / nu; a scene whose
    viscosity puts it below solver.dt_min (the clamp of every step) is refused before any
    step, with the largest viscosity the spacing allows (before, 1e9 m^2/s threw a particle
    out at 174 m/s in step 1, with advice about cfl and dt_max)."""
    scene = _full_tank("dfsph", top=0.5)
    scene.fluid.viscosity = 1e9
    with pytest.raises(SceneError, match="fluid.viscosity = 1e\\+09") as err:
        Simulation(scene)
    # the largest allowed: 0.03 h^2 / dt_min, h = 0.2 m
    assert "dt_min" in str(err.value) and "at most 1.2e+03 m^2/s" in str(err.value)
    scene.fluid.viscosity = 1000.0  # below the limit: allowed
    Simulation(scene)
    scene.fluid.viscosity = 0.01
    scene.fluid.boundary_viscosity = 1e9  # the wall's share is named by its own key
    with pytest.raises(SceneError, match="fluid.boundary_viscosity = 1e\\+09"):
        Simulation(scene)


@pytest.mark.parametrize("method", ["dfsph", "wcsph"])
def test_a_start_speed_that_needs_steps_below_dt_min_is_refused(method):
    """A body started at 1e300 m/s overflowed the runaway check (an OverflowError with a
    traceback); any start speed whose CFL step lies below solver.dt_min is now refused
    before any step, naming the speed and dt_min."""
    scene = _full_tank(method, top=0.5)
    scene.bodies = [Body(parts=[Box(center=(0.5, 0.8), size=(0.2, 0.1))], density=500.0,
                         velocity=(1e300, 0.0))]
    with pytest.raises(SceneError, match="starts at 1e\\+300 m/s") as err:
        Simulation(scene)
    assert "dt_min" in str(err.value)
    scene.bodies[0].velocity = (1.0, 0.0)
    Simulation(scene)


def test_a_gravity_that_needs_steps_below_dt_min_is_refused():
    """Gravity of 1e200 m/s^2 threw the fluid 1e187 m out in step 1 (the advice: a smaller
    dt_max); a particle falling from rest covers g dt^2 in its first step, so a gravity
    above cfl dx / dt_min^2 is refused before any step."""
    scene = _full_tank("dfsph", top=0.5)
    scene.gravity = (0.0, -1e200)
    with pytest.raises(SceneError, match="gravity of 1e\\+200 m/s\\^2") as err:
        Simulation(scene)
    assert "dt_min" in str(err.value)
    scene.gravity = (0.0, -1e6)
    Simulation(scene)


def test_wall_viscosity_refuses_a_wall_surface_above_the_first_row():
    """``fluid.boundary_viscosity`` is scaled for a linear shear through zero at the
    wall's true surface; a boundary_offset that puts that surface at or above the first
    fluid row (1.2 spacings, beyond the rest distance of 1.11) leaves no such flow, and the
    scene is refused before any step, naming both keys."""
    scene = _full_tank("dfsph", top=0.5)
    scene.boundary_offset = 1.2
    Simulation(scene)  # no wall viscosity: the offset alone is allowed
    scene.fluid.boundary_viscosity = 0.01
    with pytest.raises(SceneError, match="fluid.boundary_viscosity") as err:
        Simulation(scene)
    assert "boundary_offset" in str(err.value)


def test_a_boundary_layer_too_deep_to_keep_fluid_out_is_refused():
    """boundary_offset may be up to 1.5 spacings, but the keep-out correction
    (sph_gym.coupling.keep_fluid_out) searches the 3 x 3 cells of side h around a particle
    and reaches 1.31 spacings at most: a deeper layer is refused, naming the key (it raised
    a ValueError about the particles' spacing before)."""
    scene = _full_tank("dfsph", top=0.5)
    scene.boundary_offset = 1.4
    with pytest.raises(SceneError, match="boundary_offset") as err:
        Simulation(scene)
    assert "1.31 spacings" in str(err.value)


def test_a_confined_fluid_does_not_draw_together_in_pairs():
    """Nothing in the solves of a confined fluid holds its mean density (they keep it
    uniform); in a full tank 10 spacings square with the "akinci" wall the particles drew
    together in pairs, uniformly, until the mean kernel-sum density was 1.25 of rest
    density after 2.4 s. The uniform pressure of sph_gym.solvers.dfsph._mean_pressure
    holds it (measured: at most 1.009 over 3 s)."""
    scene = _full_tank("dfsph")
    scene.solver.dt_max = 1e-3
    scene.solver.boundary_pressure = "akinci"
    sim = Simulation(scene)
    assert sim.confined
    most = 0.0
    while sim.time < 3.0:
        sim.step()
        most = max(most, float(np.mean(sim.rho_hat)))
    assert most < 1.0 + CONFINED_CREEP + 0.01, most  # as in the full tank above


def test_fluid_with_a_free_surface_or_wcsph_is_not_confined():
    """Simulation.confined is DFSPH's, for a fluid with no free surface at the start; the
    gaps that cutting the lattice around a body leaves are no free surface."""
    for top, method, confined in ((0.9, "dfsph", False),  # one row of air below the lid
                                  (1.0, "wcsph", False),  # WCSPH compresses it
                                  (1.0, "dfsph", True)):
        sim = Simulation(_full_tank(method, top=top))
        assert sim.confined == confined, (top, method)
        sim.step()
    circle = _full_tank("dfsph")
    circle.bodies = [Body(parts=[Circle(center=(0.5, 0.5), radius=0.12)], density=500.0)]
    circle.spacing = 0.05
    assert Simulation(circle).confined


def _fountain(**domain) -> Scene:
    """An open tank whose water is thrown straight up at 5 m/s: it rises some 1.4 m, almost
    five times the tank's height, and falls back in."""
    return Scene(spacing=0.05, tank=Tank(lo=(0, 0), hi=(1, 0.3), closed_top=False),
                 blocks=[FluidBlock(lo=(0.3, 0.0), hi=(0.7, 0.2), velocity=(0.0, 5.0))],
                 **domain)


def test_splashes_rise_without_limit_above_an_open_tank():
    sim = Simulation(_fountain())
    top = sim.domain[1][1]
    highest = 0.0
    while sim.time < 1.0:  # up and back down (at 1.0 s all 32 particles are in the tank)
        sim.step()
        highest = max(highest, float(sim.positions[:, 1].max()))
    assert highest > top + 0.5, (highest, top)  # well above the derived domain
    assert sim.positions[:, 1].max() < 0.5  # and back in the tank


def test_a_given_domain_still_bounds_an_open_tank():
    sim = Simulation(_fountain(domain_lo=(-0.5, -0.5), domain_hi=(1.5, 0.8)))
    with pytest.raises(SimulationError, match="left the domain"):
        sim.run(until=1.0)


def test_fluid_splashed_out_of_an_open_tank_says_so():
    scene = _fountain()
    scene.blocks[0].velocity = (4.0, 5.0)  # thrown up and over the right wall
    with pytest.raises(SimulationError, match="splashed out over the open tank"):
        Simulation(scene).run(until=2.0)


def _with_bodies(*centers, solids=(), closed_top=True) -> Scene:
    return Scene(spacing=0.03, tank=Tank(lo=(0, 0), hi=(1.2, 1), closed_top=closed_top),
                 blocks=[FluidBlock(lo=(0, 0), hi=(1.2, 0.3))], solids=list(solids),
                 bodies=[Body(parts=[Box(center=c, size=(0.2, 0.1))], density=500.0)
                         for c in centers])


@pytest.mark.parametrize("scene, words", [
    # through the tank's wall (it spun one and a half turns when thrown out), and outside
    (lambda: _with_bodies((0.02, 0.5)), "body[0] sticks out of the tank"),
    (lambda: _with_bodies((1.5, 0.5)), "body[0] sticks out of the tank"),
    (lambda: _with_bodies((0.6, 0.98)), "body[0] sticks out of the tank"),  # the lid
    (lambda: _with_bodies((0.6, 0.5), (0.65, 0.52)), "body[0] overlaps body[1]"),
    (lambda: _with_bodies((0.6, 0.5), solids=[Solid(Circle(center=(0.65, 0.5), radius=0.05))]),
     "body[0] overlaps solid[0]"),
    (lambda: _with_bodies((0.6, 0.5), solids=[Solid(Circle(center=(0.6, 0.5), radius=0.02))]),
     "body[0] overlaps solid[0]"),  # a solid wholly inside the body
])
def test_a_dynamic_body_must_start_clear_of_walls_and_solids(scene, words):
    with pytest.raises(SceneError, match=re.escape(words)):
        scene().validate()


def test_bodies_may_start_touching():
    _with_bodies((0.1, 0.5)).validate()  # its left face on the tank's wall
    _with_bodies((0.6, 0.05)).validate()  # on the floor
    _with_bodies((0.6, 0.5), (0.6, 0.6)).validate()  # stacked
    _with_bodies((0.6, 1.5), closed_top=False).validate()  # above an open tank


@pytest.mark.parametrize("where", ["solid", "body"])
@pytest.mark.parametrize("wall, thickness", [("mirrored", 0.02), ("akinci", 0.005)])
def test_a_solid_thinner_than_its_boundary_layer_is_refused(where, wall, thickness):
    """A plank thinner than twice the boundary layer's depth is sampled by one particle
    (the layer lies 0.61 dx inside the outline with the mirrored wall, 0.13 dx with
    "akinci"), and fluid went through the rest of it: at dx = 0.025 m, planks of 0.02 m
    and 0.005 m. One of 0.02 m is two rows of the "akinci" wall's particles, 0.55 dx
    apart, and is accepted."""
    plank = Box(center=(0.5, 0.6), size=(0.3, thickness), angle=0.2)
    kw = dict(solids=[Solid(plank)]) if where == "solid" else \
        dict(bodies=[Body(parts=[plank], density=500.0)])
    scene = Scene(spacing=0.025, tank=Tank(lo=(0, 0), hi=(1, 1)),
                  blocks=[FluidBlock(lo=(0, 0), hi=(1, 0.4))],
                  solver=Solver(boundary_pressure=wall), **kw)
    with pytest.raises(SceneError, match=rf"{where}\[0\] is too thin for spacing 0.025"):
        Simulation(scene)
    if wall == "akinci":
        plank.size = (0.3, 0.02)
        Simulation(scene)


@pytest.mark.parametrize("vertices", [
    [[1.466, 0.328], [1.443, 0.271], [1.453, 0.288]],  # a sliver: one particle
    [[0.0, 0.0], [0.5, 0.0], [0.5, 0.044]],  # a 5 degree wedge
    [[0.0, 0.0], [0.3, 0.0], [0.3, 0.05], [0.05, 0.05], [0.05, 0.3], [0.0, 0.3]],  # an L
    # a pentagon 0.11 m across with sharp corners, whose mitred inner outline turned
    # inside out: it was one particle
    [[1.0114, 0.2991], [0.9065, 0.3345], [0.9113, 0.3012], [0.9018, 0.3077],
     [1.0063, 0.2447]],
])
def test_a_polygon_is_sampled_inside_itself(vertices):
    """The boundary layer lies inside the outline. A sliver's inner outline, taken past its
    sharp corners' mitres, once reached ten times the sliver's size (below a tank's floor,
    under the fluid), and the run blew up at step 1."""
    shape = Polygon(vertices=vertices)
    x = shape.sample(0.02, 0.0123)
    assert np.all(shape.contains(x)), x[~shape.contains(x)]
    thin = np.ptp(vertices, axis=0).max() < 0.1  # only the sliver is one particle
    assert (len(x) == 1) == thin, len(x)


def test_small_solids_may_be_one_particle():
    Simulation(Scene(spacing=0.025, tank=Tank(lo=(0, 0), hi=(1, 1)),
                     blocks=[FluidBlock(lo=(0, 0), hi=(1, 0.4))],
                     solids=[Solid(Circle(center=(0.5, 0.6), radius=0.01))]))


@pytest.mark.parametrize("density, hint", [(50.0, True), (500.0, False)])
def test_a_runaway_light_body_is_told_why(density, hint):
    """A body much lighter than the fluid that runs away (here pushed by a huge force) is
    told that it may need shorter steps or a finer spacing; a heavier one is not."""
    sim = Simulation(Scene(spacing=0.025, tank=Tank(lo=(0, 0), hi=(1, 1)),
                           blocks=[FluidBlock(lo=(0, 0), hi=(1, 0.4))],
                           bodies=[Body(parts=[Box(center=(0.5, 0.7), size=(0.1, 0.1))],
                                        density=density)]))
    sim.apply_force(0, force=(0.0, 1e9))
    with pytest.raises(SimulationError, match="runs away") as err:
        sim.run(until=0.5)
    assert ("much lighter than the fluid" in str(err.value)) == hint


def test_the_solves_settings_follow_the_wall_unless_set():
    """residual_filter and warm_start_steps, left unset, are the boundary model's own
    (scene.BOUNDARY_MODELS): on and 2 for the default "akinci" wall, off and 1 for the
    mirrored one; set, they are what they are set to, and a scene file keeps them unset."""
    assert (Solver().filters_residual, Solver().warm_steps) == (True, 2)
    mirrored = Solver(boundary_pressure="mirrored")
    assert (mirrored.filters_residual, mirrored.warm_steps) == (False, 1)
    own = Solver(boundary_pressure="mirrored", residual_filter=True, warm_start_steps=2)
    assert (own.filters_residual, own.warm_steps) == (True, 2)
    off = Solver(residual_filter=False, warm_start_steps=1)
    assert (off.filters_residual, off.warm_steps) == (False, 1)
    solver = Scene.from_dict(_full_tank("dfsph").to_dict()).solver
    assert solver.residual_filter is None and solver.warm_start_steps is None
    with pytest.raises(SceneError, match="residual_filter must be true or false"):
        Solver(residual_filter=1).validate()


def test_solver_defaults_apply_within_the_block_only():
    from sph_gym.scene import solver_defaults

    with solver_defaults(boundary_pressure="mirrored", warm_start_steps=2):
        s = Solver(dt_max=1e-3)
        assert (s.boundary_pressure, s.warm_start_steps, s.dt_max) == ("mirrored", 2, 1e-3)
        assert Scene().solver.boundary_pressure == "mirrored"
    assert Solver().boundary_pressure == "akinci" and Solver().warm_start_steps is None
    with pytest.raises(SceneError, match="bogus"):
        with solver_defaults(bogus=1):
            pass
    with pytest.raises(SceneError, match="boundary_pressure"):
        with solver_defaults(boundary_pressure="ghost"):
            pass
    assert Solver().boundary_pressure == "akinci"


def test_validate_refuses_a_bad_setting_before_running():
    from sph_gym.validation import main

    for bad in (["--set", "bogus=1"], ["--set", "warm_start_steps=3"], ["--set", "novalue"]):
        with pytest.raises(SystemExit) as e:
            main(["--quick", "--only", "wall_volume", *bad])
        assert e.value.code == 2
