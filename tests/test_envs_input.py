"""Bad input to the Gymnasium environments (envs/) is refused with an error naming what is
wrong and what is allowed, before any simulation time is spent; valid input behaves as
before."""

import math

import gymnasium as gym
import numpy as np
import pytest

from envs import ENV_IDS
from envs.base import check_number, short_repr
from envs.float_upright import FloatUprightEnv
from sph_gym import Box
from sph_gym.rigid import Body

pytestmark = pytest.mark.filterwarnings("error")


@pytest.fixture(scope="module")
def reset_envs():
    """One reset env per ID (the first reset settles the tank, later ones copy it)."""
    made = {}
    for eid in ENV_IDS:
        env = gym.make(eid).unwrapped
        env.reset(seed=0)
        made[eid] = env
    return made


# ---- numbers --------------------------------------------------------------------------

def test_huge_int_is_not_finite():
    with pytest.raises(ValueError, match=r"max_force must be a finite number, got 1000"):
        gym.make("SphGym/FloatUpright-v0", max_force=10**400)
    with pytest.raises(ValueError, match="max_force must be a finite number"):
        gym.make("SphGym/FloatUpright-v0", max_force=10**5000)  # beyond str()'s digits
    with pytest.raises(ValueError, match=r"x must be in \[0, 1\], got 1000"):
        check_number("x", 10**300, 0, 1)  # a float, but out of range


def test_messages_show_a_short_repr():
    with pytest.raises(ValueError) as e:
        check_number("x", 10**400)
    assert str(e.value) == f"x must be a finite number, got {'1' + '0' * 59}...(truncated)"
    assert short_repr(list(range(100))) == repr(list(range(100)))[:60] + "...(truncated)"
    assert short_repr(0.5) == "0.5"
    assert short_repr(10**5000) == "<int too long to print>"


# ---- actions --------------------------------------------------------------------------

BAD_ACTIONS = {
    "strings": (lambda n: ["0.5"] * n, "dtype <U3"),
    "bools": (lambda n: [True] + [False] * (n - 1), "dtype bool"),
    "a bool among floats": (lambda n: [0.5] * (n - 1) + [True], "type bool"),
    "complex": (lambda n: np.array([1 + 2j] + [0] * (n - 1)), "dtype complex128"),
    "None": (lambda n: [None] + [0] * (n - 1), "type NoneType"),
    "ragged": (lambda n: [[0.5] * n, [0.5] * (n + 1)], r"got \[\[0.5"),
}


@pytest.mark.parametrize("kind", BAD_ACTIONS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_action_of_a_wrong_dtype_is_refused(reset_envs, env_id, kind):
    env = reset_envs[env_id]
    make, match = BAD_ACTIONS[kind]
    n = env.action_space.shape[0]
    t, steps = env.sim.time, env.sim.step_count
    with pytest.raises(ValueError, match=rf"action must be an array of real numbers of shape "
                                         rf"\({n},\).*{match}"):
        env.step(make(n))
    assert (env.sim.time, env.sim.step_count) == (t, steps)  # no time spent


def test_nan_action_is_refused_as_not_finite(reset_envs):
    env = reset_envs["SphGym/FloatUpright-v0"]
    with pytest.raises(ValueError, match=r"action must be finite \(no NaN or inf\), got "
                                         r"\[nan, 0.0\]"):
        env.step([math.nan, 0])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_real_actions_of_every_form_step_the_same(reset_envs, env_id):
    """Lists of Python floats and ints, numpy scalars, int and float arrays: all as the
    float64 array of the same values (clipped to [-1, 1]), bit for bit."""
    env = reset_envs[env_id]
    n = env.action_space.shape[0]
    forms = [np.array([1.0] + [-0.25] * (n - 1)), [1] + [-0.25] * (n - 1),
             np.array([1] + [-0.25] * (n - 1), np.float32), [np.float32(1)] + [-0.25] * (n - 1),
             [10**20] + [-0.25] * (n - 1), tuple([3] + [-0.25] * (n - 1)),
             np.array([1] + [0] * (n - 1), np.int64) if n == 1 else [1, -0.25]]
    results = []
    for action in forms:
        env.reset(seed=1)
        obs, reward, _, _, _ = env.step(action)
        results.append((obs, reward))
    for obs, reward in results[1:]:
        assert reward == results[0][1]
        assert all(np.array_equal(obs[k], results[0][0][k]) for k in obs)


# ---- contradictory geometry -------------------------------------------------------------

@pytest.mark.parametrize("env_id, kwargs, match", [
    ("SphGym/FloatUpright-v0", {"float_size": (0.6, 0.2), "float_x": 0.9},
     r"float_size\[0\] = 0.6 at float_x = 0.9 reaches x = 1.38 m, beyond the tank width "
     r"1.2 m"),
    ("SphGym/FloatToTarget-v0", {"float_size": (0.6, 0.1), "float_x": 0.9},
     r"float_size\[0\] = 0.6 at float_x = 0.9 reaches x = 1.38 m, beyond the tank width"),
    ("SphGym/FloatUpright-v0", {"float_size": (0.6, 0.2), "float_x": 0.3},
     r"float_size\[0\] = 0.6 at float_x = 0.3 reaches back to x = 0.06 m, into the wave "
     r"maker, which ends at x = 0.216 m"),
    ("SphGym/FloatUpright-v0", {"tank_size": (1.2, 0.35), "water_depth": 0.2,
                                "float_size": (0.1, 0.6)},
     r"float_size\[1\] = 0.6 at float_density = 500.0 floats 0.3 m deep, deeper than "
     r"water_depth = 0.2 m"),
    ("SphGym/FloatUpright-v0", {"tank_size": (1.2, 0.4), "water_depth": 0.3,
                                "float_size": (0.1, 0.3)},
     r"float_size\[1\] = 0.3 .* reaches y = 0.45 m, above the tank height 0.4 m"),
])
def test_float_that_does_not_fit_is_refused_by_the_constructor(env_id, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(env_id, **kwargs)


def test_float_touching_a_wall_is_fine():
    # exactly at the right wall, and within the scene's tolerance for touching bodies
    for width in (0.24, 0.245):
        env = gym.make("SphGym/FloatUpright-v0", float_size=(width, 0.2), float_x=0.9)
        assert env.unwrapped.sim is None  # construction makes no simulation


class _TwinFloat(FloatUprightEnv):
    """A scene the direct checks cannot see: a second float half through the first."""

    def _build_scene(self):
        scene = super()._build_scene()
        x, y = self.float_rest
        scene.bodies.append(Body(parts=[Box(center=(x + 0.5 * self.float_size[0], y),
                                            size=self.float_size)],
                                 density=self.float_density, name="twin"))
        return scene


def test_invalid_scene_is_refused_by_the_constructor_naming_the_arguments():
    with pytest.raises(ValueError, match=r"_TwinFloat: the constructor arguments spacing=0.03, "
                                         r"tank_size=\(1.2, 0.6\), .*float_x=0.6 give an "
                                         r"invalid scene \(body\[0\] is the wave maker, "
                                         r"body\[1\] is the float, body\[2\] is the twin\): "
                                         r"body\[1\] overlaps body\[2\]"):
        _TwinFloat()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_defaults_construct_without_a_simulation(env_id):
    assert gym.make(env_id).unwrapped.sim is None


@pytest.mark.parametrize("options", [{"target": 0.3}, ["target"], "target"])
def test_reset_refuses_options_it_does_not_take(reset_envs, options):
    """No task takes reset options, so a misspelt or misplaced one is an error naming it
    instead of being ignored; None and an empty dict (what SB3 and Gymnasium's vector envs
    pass) reset as before."""
    for env in reset_envs.values():
        with pytest.raises(ValueError, match=r"reset\(options=...\): the sph-gym envs take "
                                             r"no reset options .*target"):
            env.reset(seed=0, options=options)
        a, _ = env.reset(seed=0, options={})
        b, _ = env.reset(seed=0)
        assert all(np.array_equal(a[k], b[k]) for k in a)


def test_vector_reset_refuses_options_it_does_not_take(vec):
    with pytest.raises(ValueError, match=r"no reset options .*'target'"):
        vec.reset(seed=0, options={"target": 0.3, "reset_mask": np.ones(2, bool)})


# ---- the vector env -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def vec():
    v = gym.make_vec("SphGym/FloatUpright-v0", num_envs=2)
    v.reset(seed=0)
    yield v
    v.close()


@pytest.mark.parametrize("seed", [1.5, "ab", [1, 2.5], [1, -1], True, -3, np.array(3)])
def test_vector_reset_refuses_a_bad_seed(vec, seed):
    with pytest.raises(ValueError, match=r"seed must be None, an int >= 0 \(env i gets seed "
                                         r"\+ i\) or a list of 2 ints >= 0 or None"):
        vec.reset(seed=seed)


def test_vector_reset_takes_numpy_seeds(vec):
    a, _ = vec.reset(seed=[3, 4])
    b, _ = vec.reset(seed=np.array([3, 4]))
    c, _ = vec.reset(seed=np.int64(3))
    assert np.array_equal(a["body"], b["body"]) and np.array_equal(a["body"], c["body"])


@pytest.mark.parametrize("actions, match", [
    ([[0, 0], [math.nan, 0]], r"actions\[1\] must be finite \(no NaN or inf\)"),
    (np.array([[0, 0], [0, np.inf]], np.float32), r"actions\[1\] must be finite"),
    ([[0, 0], ["a", 0]], r"actions\[1\] must be an array of real numbers .* dtype <U"),
    ([[True, 0.5], [0, 0]], r"actions\[0\] must be an array of real numbers .* type bool"),
    ([[0, 0], [0]], r"actions must be an array of shape \(2, 2\)"),
])
def test_vector_step_names_the_bad_action(vec, actions, match):
    vec.reset(seed=0)
    times = [env.sim.time for env in vec.envs]
    with pytest.raises(ValueError, match=match):
        vec.step(actions)
    assert [env.sim.time for env in vec.envs] == times  # no env moved
