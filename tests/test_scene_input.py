"""Bad scene input, from files and the Python builder: each is a SceneError (or, for a
shape made of strings, the shape's ValueError) naming the key, before any particle is
made. Only validate() runs here, on coarse scenes."""

from __future__ import annotations

import json

import pytest

from sph_gym import Box, Circle, FluidBlock, Polygon, Scene, SceneError, Solid, Tank
from sph_gym.rigid import Body
from sph_gym.scene import MAX_GRID_CELLS, solver_defaults


def small(**changes) -> Scene:
    """A small valid scene from the Python builder, with ``changes``."""
    kw = dict(spacing=0.05, tank=Tank(), blocks=[FluidBlock(hi=(0.5, 0.5))])
    return Scene(**{**kw, **changes})


def small_dict() -> dict:
    return {"spacing": 0.05, "tank": {}, "fluid_block": [{"hi": [0.5, 0.5]}]}


BOX = Box(center=(0.75, 0.75), size=(0.1, 0.1))


def test_the_small_scenes_are_valid():
    small().validate()
    Scene.from_dict(small_dict())


# ---------------------------------------------------------------- 1: string choices


@pytest.mark.parametrize("table, key, value", [
    ("solver", "boundary_pressure", ["akinci"]),
    ("solver", "boundary_pressure", {"model": "akinci"}),
    ("solver", "method", ["dfsph"]),
    ("solver", "pressure_gradient", {"a": 1}),
    ("fluid", "viscosity_model", ["morris"]),
    ("output", "color_by", {"by": "speed"}),
])
def test_a_choice_that_is_not_a_string_names_the_key(table, key, value):
    d = small_dict()
    d[table] = {key: value}
    with pytest.raises(SceneError, match=rf"{table}\.{key} must be one of \["):
        Scene.from_dict(d)


def test_a_shape_or_body_kind_that_is_not_a_string_names_the_key():
    d = small_dict()
    d["solid"] = [{"shape": ["box"]}]
    with pytest.raises(SceneError, match=r"solid\[0\]\.shape must be one of \['box'"):
        Scene.from_dict(d)
    body = Body(parts=[BOX], kind={"dynamic": 1}, density=500.0)
    with pytest.raises(SceneError, match=r"body\[0\]\.kind must be one of \['dynamic'"):
        small(bodies=[body]).validate()


def test_solver_defaults_refuse_a_list_too():
    with pytest.raises(SceneError, match="solver.boundary_pressure must be one of"):
        with solver_defaults(boundary_pressure=["akinci"]):
            pass


# ---------------------------------------------------------------- 2: huge JSON integers

HUGE = 10**400


@pytest.mark.parametrize("changes, message", [
    ({"spacing": HUGE}, r"spacing must be a finite number, got 1000+\.\.\.\(truncated\)$"),
    ({"gravity": [0, HUGE]}, r"gravity must be two finite numbers"),
    ({"output": {"width": HUGE}}, r"output\.width must be a finite number"),
    ({"tank": {"hi": [1, HUGE]}}, r"tank\.hi must be two finite numbers"),
    ({"solid": [{"shape": "polygon", "vertices": [[0, 0], [1, 0], [0, HUGE]]}]},
     r"solid\[0\]\.vertices must be pairs of finite numbers"),
])
def test_an_integer_too_large_for_a_float_is_not_finite(tmp_path, changes, message):
    path = tmp_path / "huge.json"
    path.write_text(json.dumps({**small_dict(), **changes}))
    with pytest.raises(SceneError, match=message) as err:
        Scene.from_file(path)
    assert len(str(err.value)) < 200  # the integer's 401 digits are cut


# ---------------------------------------------------------------- 3: the neighbour grid


def test_a_domain_needing_too_many_grid_cells_is_refused():
    scene = small(tank=Tank(hi=(1e4, 1e4)))
    with pytest.raises(SceneError, match="neighbour grid cells") as err:
        scene.validate()
    msg = str(err.value)
    assert "12,102,200,100" in msg and f"{MAX_GRID_CELLS:,}" in msg
    assert "shrink the tank or the domain, or coarsen the spacing" in msg
    with pytest.raises(SceneError, match="neighbour grid cells"):
        small(domain_lo=(-1e4, -1e4), domain_hi=(1e4, 1e4)).validate()
    small(tank=Tank(hi=(40.0, 40.0))).validate()  # 640,000 cells


# ---------------------------------------------------------------- 4: builder types


@pytest.mark.parametrize("changes, message", [
    (dict(blocks=FluidBlock(hi=(0.5, 0.5))), "blocks must be a list of FluidBlock, got FluidBlock"),
    (dict(blocks=[{"hi": [0.5, 0.5]}]), r"blocks\[0\] must be a FluidBlock, got dict"),
    (dict(solids=None), "solids must be a list of Solid, got NoneType"),
    (dict(tank=((0, 0), (1, 1))), "tank must be a Tank or None, got tuple"),
    (dict(fluid=None), "fluid must be a Fluid, got NoneType"),
    (dict(solver="wcsph"), "solver must be a Solver, got str"),
    (dict(output={}), "output must be an Output, got dict"),
    (dict(solids=[BOX]),
     r"solids\[0\] must be a Solid, got Box \(wrap a shape in Solid\(\.\.\.\)\)"),
    (dict(solids=[Solid(shape="box")]),
     r"solids\[0\]\.shape must be a Box, Circle or Polygon, got str"),
    (dict(bodies=None), "bodies must be a list of Body, got NoneType"),
    (dict(bodies=[BOX]), r"bodies\[0\] must be a Body, got Box"),
    (dict(bodies=[Body(parts=BOX, density=500.0)]),
     r"body\[0\]\.parts must be a list of Box, Circle or Polygon, got Box"),
    (dict(bodies=[Body(parts=["box"], density=500.0)]),
     r"body\[0\]\.parts\[0\] must be a Box, Circle or Polygon, got str"),
])
def test_a_wrong_type_in_the_builder_names_the_key(changes, message):
    with pytest.raises(SceneError, match=message):
        small(**changes).validate()


# ---------------------------------------------------------------- 5: shapes' numbers


@pytest.mark.parametrize("shape, field, value", [
    (Box(center=(0.75, 0.75), size=(0.1, 0.1), angle=float("nan")), "angle", "nan"),
    (Box(center=(0.75, 0.75), size=(0.1, 0.1), angle=float("inf")), "angle", "inf"),
    (Circle(center=(0.7, 0.7), radius=float("inf")), "radius", "inf"),
])
def test_a_shape_number_that_is_not_finite_names_the_key(shape, field, value):
    with pytest.raises(SceneError, match=rf"solid\[0\]\.{field} must be a finite number, "
                                         rf"got {value}"):
        small(solids=[Solid(shape)]).validate()
    with pytest.raises(SceneError, match=rf"body\[0\]\.parts\[0\]\.{field} must be a finite"):
        small(bodies=[Body(parts=[shape], kind="static")]).validate()


def test_a_shape_changed_after_it_was_made_is_checked_again():
    box = Box(center=(0.75, 0.75), size=(0.1, 0.1))
    box.size = (0.1, -0.1)
    with pytest.raises(SceneError, match=r"solid\[0\]\.size must be positive"):
        small(solids=[Solid(box)]).validate()


@pytest.mark.parametrize("make, message", [
    (lambda: Circle(center=(0.7, 0.7), radius="0.1"), "circle radius must be a number"),
    (lambda: Box(center=("0.7", "0.7"), size=(0.1, 0.1)), "box center must be two numbers"),
    (lambda: Box(center=(0.7, 0.7), size=(0.1, 0.1), angle=True), "box angle must be a number"),
    (lambda: Polygon([["0", "0"], [1, 0], [1, 1]]), "polygon vertices must be"),
])
def test_a_shape_made_of_strings_is_refused_not_converted(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_a_file_shape_made_of_strings_names_the_key():
    d = small_dict()
    d["solid"] = [{"shape": "circle", "center": [0.7, 0.7], "radius": "0.1"}]
    with pytest.raises(SceneError, match=r"solid\[0\]\.radius must be a number"):
        Scene.from_dict(d)


# ---------------------------------------------------------------- 6, 7: polygons

BOWTIE = [[0.6, 0.6], [0.9, 0.9], [0.9, 0.6], [0.6, 0.75]]


def test_a_self_intersecting_polygon_is_refused():
    with pytest.raises(SceneError, match=r"solid\[0\]\.vertices must outline a simple "
                                         r"polygon.*cross or touch") as err:
        small(solids=[Solid(Polygon(BOWTIE))]).validate()
    # the crossing edges, by their ends
    assert "[0.6, 0.6]-[0.9, 0.9]" in str(err.value) or "[0.9, 0.9]-[0.6, 0.6]" in str(err.value)
    d = small_dict()
    d["body"] = [{"kind": "static", "shape": "polygon", "vertices": BOWTIE}]
    with pytest.raises(SceneError, match=r"body\[0\]\.vertices must outline a simple polygon"):
        Scene.from_dict(d)
    # a vertex on another edge (touching) is not simple either
    touching = [[0.6, 0.6], [0.9, 0.6], [0.75, 0.6], [0.75, 0.9]]
    with pytest.raises(SceneError, match="cross or touch"):
        small(solids=[Solid(Polygon(touching))]).validate()


@pytest.mark.parametrize("vertices", [
    [[0.6, 0.6], [0.6, 0.6], [0.9, 0.6], [0.75, 0.9]],  # twice in a row
    [[0.6, 0.6], [0.9, 0.6], [0.75, 0.9], [0.6, 0.6]],  # the first again at the end
])
def test_a_repeated_vertex_is_refused(vertices):
    with pytest.raises(SceneError, match=r"solid\[0\]\.vertices .*the point \[0.6, 0.6\] "
                                         r"is repeated"):
        small(solids=[Solid(Polygon(vertices))]).validate()


def test_simple_polygons_pass():
    concave = [[0.6, 0.6], [0.9, 0.6], [0.9, 0.9], [0.75, 0.7], [0.6, 0.9]]
    for v in (concave, concave[::-1], [[0.6, 0.6], [0.9, 0.6], [0.75, 0.9]]):
        small(solids=[Solid(Polygon(v))]).validate()


# ---------------------------------------------------------------- 8, 9: files


def test_a_file_that_is_not_utf8_names_the_file(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(b"spacing = 0.05\n# caf\xe9\n")
    with pytest.raises(SceneError, match=r"'latin.toml' must be UTF-8 text \(byte 0xe9"):
        Scene.from_file(path)


def test_a_directory_is_not_a_scene_file(tmp_path):
    with pytest.raises(SceneError, match="is a directory"):
        Scene.from_file(tmp_path)


# ---------------------------------------------------------------- 10: bodies


@pytest.mark.parametrize("kind", ["static", "kinematic"])
@pytest.mark.parametrize("key, value", [("mass", -5.0), ("mass", float("nan")),
                                        ("density", 0.0), ("density", "heavy")])
def test_a_non_dynamic_body_refuses_a_bad_mass_or_density(kind, key, value):
    motion = {"period": 1.0} if kind == "kinematic" else None
    d = small_dict()
    d["body"] = [{"kind": kind, "shape": "box", "center": [0.75, 0.75], "size": [0.1, 0.1],
                  key: value, **({"motion": motion} if motion else {})}]
    with pytest.raises(SceneError, match=rf"body\[0\]\.{key} must be"):
        Scene.from_dict(d)


def test_a_static_body_may_carry_a_positive_mass():
    small(bodies=[Body(parts=[BOX], kind="static", mass=5.0)]).validate()


def test_a_body_name_must_be_a_string_in_python_too():
    with pytest.raises(SceneError, match=r"body\[0\]\.name must be a string, got 5"):
        small(bodies=[Body(parts=[BOX], density=500.0, name=5)]).validate()



# ---------------------------------------------------------------- kinematic motion


def test_a_kinematic_motion_that_leaves_the_domain_is_refused_before_running():
    from sph_gym.rigid import Oscillation

    paddle = Body(parts=[Box(center=(0.8, 0.7), size=(0.05, 0.2))], kind="kinematic",
                  motion=Oscillation(amplitude=(50.0, 0.0), period=1.0))
    with pytest.raises(SceneError, match=r"body\[0\]\.motion\.amplitude \[50\.0, 0\.0\]"):
        small(bodies=[paddle]).validate()
    paddle.motion = Oscillation(amplitude=(0.1, 0.0), period=1.0)
    small(bodies=[paddle]).validate()
