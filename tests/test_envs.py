"""Conformance and task checks of the Gymnasium environments (envs/)."""

import copy
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs import ENV_IDS
from sph_gym.validation_coupling import still_water_level

pytestmark = pytest.mark.filterwarnings("error")


@pytest.fixture(scope="module", params=ENV_IDS)
def env_id(request):
    return request.param


def _make(env_id, **kw):
    return gym.make(env_id, **kw)


# ---- conformance ------------------------------------------------------------------------

def test_gymnasium_check_env_no_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    # its render check also opens every mode in metadata, "human" too (pygame, optional);
    # rgb_array frames are checked below
    env = _make(env_id).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def test_sb3_check_env_no_warnings(env_id):
    from stable_baselines3.common.env_checker import check_env

    env = _make(env_id).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    assert [str(w.message) for w in caught] == []


def test_make_in_fresh_interpreter():
    code = ("import gymnasium; e = gymnasium.make('envs:SphGym/FloatUpright-v0'); "
            "o, _ = e.reset(seed=0); print(e.spec.max_episode_steps, o['density'].shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ["200", "(128,)"]


def test_spaces_and_info(env_id):
    env = _make(env_id)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert obs["body"].dtype == np.float32 and obs["density"].dtype == np.float32
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert isinstance(r, float)
    terms = {k: v for k, v in info.items() if k.startswith("reward_")}
    assert terms and abs(sum(terms.values()) - r) < 1e-9
    assert info["diverged"] is False and info["substeps"] >= 1
    u = env.unwrapped
    assert u.metadata["render_fps"] == pytest.approx(1.0 / u.control_period)


def _rollout(env_id, seed, n=15, **kw):
    env = _make(env_id, **kw)
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    traj = [obs["body"].copy(), obs["density"].copy()]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        traj += [obs["body"].copy(), obs["density"].copy(), np.array([r])]
        if term or trunc:
            break
    return traj


def test_seeded_determinism(env_id):
    a, b = _rollout(env_id, 3), _rollout(env_id, 3)
    assert len(a) == len(b)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = _rollout(env_id, 4)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


def test_seeds_draw_different_episodes():
    env = _make("SphGym/FloatUpright-v0")
    infos = [env.reset(seed=s)[1] for s in range(3)]
    assert len({i["wave_amplitude"] for i in infos}) == 3
    assert len({i["wave_period"] for i in infos}) == 3
    env = _make("SphGym/FloatToTarget-v0")
    assert len({env.reset(seed=s)[1]["target"] for s in range(3)}) == 3


def test_reset_is_cheap_and_repeatable():
    env = _make("SphGym/FloatUpright-v0").unwrapped
    o1, _ = env.reset(seed=5)
    for _ in range(3):
        env.step(np.full(2, 0.5, np.float32))
    o2, _ = env.reset(seed=5)
    assert np.array_equal(o1["body"], o2["body"]) and np.array_equal(o1["density"],
                                                                      o2["density"])


def test_pickle(env_id):
    """An env as gym.make gives it (with its wrappers and its spec) pickles; the copy is
    rebuilt from its arguments (EzPickle) and runs after a reset."""
    env = _make(env_id)
    env.reset(seed=0)
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.observation_space == env.observation_space
    assert env2.spec == env.spec
    obs, _ = env2.reset(seed=0)
    assert env2.observation_space.contains(obs)
    env2.step(env2.action_space.sample())


def test_spec_round_trips_through_json(env_id):
    """No callable in the registration (gymnasium cannot write one): the spec goes to JSON
    and back, and makes the same env and the same vector env."""
    spec = gym.spec(env_id)
    again = gym.envs.registration.EnvSpec.from_json(spec.to_json())
    assert again == spec
    env = gym.make(again)
    assert type(env.unwrapped) is type(gym.make(env_id).unwrapped)
    vec = gym.make_vec(again, num_envs=2)
    assert isinstance(vec, envs.SphVectorEnv) and vec.num_envs == 2
    vec.close()


def test_deepcopy_goes_on_as_the_original(env_id):
    """copy.deepcopy(env) mid-episode is a full copy: the same actions give the same
    observations, rewards and ends, bit for bit, and it shares no state with the original
    (for planners that branch an episode)."""
    env = _make(env_id)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(2):
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    twin = copy.deepcopy(env)
    assert twin.unwrapped.sim is not env.unwrapped.sim
    assert not np.shares_memory(twin.unwrapped.sim.x, env.unwrapped.sim.x)
    actions = rng.uniform(-1, 1, (3,) + env.action_space.shape).astype(np.float32)
    ours = [env.step(a) for a in actions]
    x_after = env.unwrapped.sim.x.copy()
    theirs = [twin.step(a) for a in actions]
    for (o1, r1, te1, tr1, _), (o2, r2, te2, tr2, _) in zip(ours, theirs, strict=True):
        assert all(np.array_equal(o1[k], o2[k]) for k in o1)
        assert (r1, te1, tr1) == (r2, te2, tr2)
    assert np.array_equal(env.unwrapped.sim.x, x_after)  # the twin's steps left it alone
    # the random generator is copied too: the next unseeded resets draw the same episode
    assert all(np.array_equal(a, b) for a, b in zip(env.reset()[0].values(),
                                                    twin.reset()[0].values(), strict=True))


def test_make_vec():
    vec = gym.make_vec("SphGym/FloatUpright-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = vec.reset(seed=0)
    assert obs["body"].shape == (2, 7) and obs["density"].shape == (2, 128)
    obs, r, term, trunc, info = vec.step(vec.action_space.sample())
    assert r.shape == (2,)
    vec.close()


def test_sb3_subproc_vec_env():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env("envs:SphGym/CarryCup-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                       vec_env_kwargs={"start_method": "spawn"})
    obs = vec.reset()
    assert obs["body"].shape == (2, 9)
    obs, r, done, info = vec.step(np.zeros((2, 2), np.float32))
    assert r.shape == (2,)
    vec.close()


# ---- rendering ------------------------------------------------------------------------

def test_rgb_array_frame(env_id):
    env = _make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    w, h = env.unwrapped.render_size
    assert frame.shape == (h, w, 3) and frame.dtype == np.uint8
    px = frame.reshape(-1, 3)

    def count(rgb):
        return int(np.all(px == np.array(rgb, np.uint8), axis=1).sum())

    assert count((31, 119, 180)) > 50  # fluid (plain blue)
    assert count((196, 120, 52)) + count((120, 120, 140)) > 20  # bodies
    assert count((90, 90, 90)) > 50  # tank walls


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    # a folder that does not exist yet: RecordVideo warns about an existing one
    env = RecordVideo(_make("SphGym/FloatUpright-v0", render_mode="rgb_array"),
                      str(tmp_path / "videos"), episode_trigger=lambda e: True)
    env.reset(seed=0)
    env.action_space.seed(0)  # unseeded random actions capsized the float in 4 steps
    for _ in range(5):
        _, _, terminated, _, _ = env.step(0.2 * env.action_space.sample())
        if terminated:
            env.reset()
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))


def test_human_mode_needs_pygame():
    try:
        import pygame  # noqa: F401
    except ImportError:
        env = _make("SphGym/FloatUpright-v0", render_mode="human")
        with pytest.raises(ImportError, match="pygame"):
            env.reset(seed=0)
    else:
        pytest.skip("pygame is installed: a window would open")


def test_render_frames_collect_with_wrapper():
    from gymnasium.wrappers import RenderCollection

    env = RenderCollection(_make("SphGym/FloatToTarget-v0", render_mode="rgb_array"))
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frames = env.render()
    assert len(frames) == 2 and frames[0].shape == (160, 320, 3)


# ---- bad input ------------------------------------------------------------------------

@pytest.mark.parametrize("action, match", [
    (np.zeros(3, np.float32), "shape"),
    (np.array([np.nan, 0.0], np.float32), "finite"),
    ("left", "action"),
])
def test_bad_action(action, match):
    env = _make("SphGym/FloatUpright-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("kwargs, match", [
    ({"spacnig": 0.03}, "unknown keyword.*spacnig.*allowed.*spacing"),
    ({"spacing": -1.0}, "spacing must be in"),
    ({"wave_period_range": (2.0, 1.0)}, "low <= high"),
    ({"grid_shape": (0, 4)}, "grid_shape"),
    ({"render_mode": "ascii"}, "render_mode must be"),
    ({"solver": {"dt_maxx": 0.01}}, "unknown solver key"),
    ({"float_density": 1200.0}, "float_density must be in"),
    ({"numba_threads": 0}, "numba_threads must be in"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        envs.float_upright.FloatUprightEnv(**kwargs)


def test_bad_options_other_envs():
    with pytest.raises(ValueError, match="unknown keyword.*max_accel"):
        gym.make("SphGym/CarryCup-v0", max_accel=3.0)
    with pytest.raises(ValueError, match="target_range"):
        gym.make("SphGym/FloatToTarget-v0", target_range=(0.5, 0.3))
    # a cup wall one particle samples would let the water through
    with pytest.raises(ValueError, match="cup_wall 0.005 m is too thin for spacing 0.025"):
        gym.make("SphGym/CarryCup-v0", spacing=0.025, cup_wall=0.005)


def test_step_before_reset_and_divergence():
    env = envs.float_upright.FloatUprightEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    obs, _ = env.reset(seed=0)

    def blow_up(sim, action):  # a load no float survives: the simulation diverges
        sim.apply_force(1, force=(0.0, 1e9))

    env._apply_action = blow_up
    obs2, r, term, trunc, info = env.step(np.zeros(2, np.float32))
    assert term and info["diverged"] and "runs away" in info["message"], info
    assert np.array_equal(obs2["body"], obs["body"])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))


# ---- the tasks are meaningful: zero action fails, a hand-written controller succeeds ------

def upright_pd(obs):
    s, c, w = obs["body"][4], obs["body"][5], obs["body"][6] * 5.0
    return np.array([np.clip(-(6.0 * np.arctan2(s, c) + 1.0 * w), -1, 1), 0.0], np.float32)


def target_pd(obs):
    off, v = obs["body"][7] * 0.05, obs["body"][2] * 0.5
    return np.array([np.clip(30.0 * off - 10.0 * v, -1, 1)], np.float32)


def cup_tilt_pd(obs, kp=20.0, kd=2.5):
    """Torque action (of max_torque 10 N m) that levels the cup: PD on the tilt."""
    s, c, w = obs["body"][4], obs["body"][5], obs["body"][6] * 5.0
    return float(np.clip(-(kp * np.arctan2(s, c) + kd * w) / 10.0, -1, 1))


def cup_pd(obs):
    """Carry the cup at up to 0.3 m/s (speed towards 2/s x the offset, force ~23 kg x 3.3/s
    x the speed error, at most 32 N of max_force 120 N) and keep it level."""
    off, v = obs["body"][7] * 0.5, obs["body"][2] * 0.5
    vd = np.clip(2.0 * off, -0.3, 0.3)
    force = np.clip(77.0 * (vd - v), -32.0, 32.0)
    return np.array([force / 120.0, cup_tilt_pd(obs)], np.float32)


def zero(env_id):
    n = gym.spec(env_id).kwargs.get("n", None) or (1 if "Target" in env_id else 2)
    return lambda obs: np.zeros(n, np.float32)


def episode(env_id, policy, seed, max_steps=None):
    """Run one episode; returns the success measure of the task."""
    env = _make(env_id, max_episode_steps=max_steps) if max_steps else _make(env_id)
    obs, info = env.reset(seed=seed)
    succ = []
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        assert not info["diverged"], info.get("message")
        succ.append(info.get("is_success", not info.get("capsized", False)))
        if term or trunc:
            break
    if "Upright" in env_id:
        return not info["capsized"]  # survived the whole episode
    if "Target" in env_id:
        return float(np.mean(succ[-20:])) > 0.8  # held at the target at the end
    return bool(info["is_success"])


CONTROLLERS = {"SphGym/FloatUpright-v0": upright_pd, "SphGym/FloatToTarget-v0": target_pd,
               "SphGym/CarryCup-v0": cup_pd}
SHORT = {"SphGym/FloatUpright-v0": 60, "SphGym/FloatToTarget-v0": 120,
         "SphGym/CarryCup-v0": 80}


@pytest.mark.parametrize("eid", ENV_IDS)
def test_zero_fails_controller_succeeds_short(eid):
    seeds = range(2)
    assert sum(episode(eid, zero(eid), s, SHORT[eid]) for s in seeds) == 0
    assert sum(episode(eid, CONTROLLERS[eid], s, SHORT[eid]) for s in seeds) == 2


@pytest.mark.slow
@pytest.mark.parametrize("eid", ENV_IDS)
def test_zero_fails_controller_succeeds(eid):
    seeds = range(10)
    zero_ok = np.mean([episode(eid, zero(eid), s) for s in seeds])
    pd_ok = np.mean([episode(eid, CONTROLLERS[eid], s) for s in seeds])
    print(f"{eid}: success zero action {zero_ok:.0%}, controller {pd_ok:.0%}")
    assert zero_ok <= 0.2 and pd_ok >= 0.8


# ---- the physics of the scenes --------------------------------------------------------

@pytest.mark.parametrize("eid", ["SphGym/FloatUpright-v0", "SphGym/FloatToTarget-v0"])
def test_float_rests_at_archimedes_draft(eid):
    """Settled (and held upright while settling): the float's centre within 1 cm of the
    height at which density / rho0 of its height is below the still-water level. That
    level is the one the fluid's volume fills (validation_coupling.still_water_level,
    as in the Archimedes checks), not the nominal water_depth: the particles left out
    where the float and the walls are put it 0.5 to 0.7 cm lower at the envs' 3 cm
    spacing (measured, seed 0, with the envs' "akinci" wall: the float -0.58 and
    -0.31 cm from it here, against the nominal depth -1.23 and -0.80 cm; with the
    mirrored wall, before 2026-12-18, +0.37 and -0.01 cm)."""
    env = _make(eid).unwrapped
    env.reset(seed=0)
    level = still_water_level(env.sim, env.tank_size[0])
    rest = level - env.float_draft + 0.5 * env.float_size[1]
    assert abs(env.sim.body_pos[1, 1] - rest) < 0.01, env.sim.body_pos[1, 1] - rest
    assert float(np.mean(np.hypot(*env.sim.velocities.T))) < 0.05  # the water is at rest


def test_waves_reach_the_float():
    def heave(amplitudes):
        env = _make("SphGym/FloatToTarget-v0", wave_amplitude_range=amplitudes).unwrapped
        env.reset(seed=0)
        ys = []
        for _ in range(40):
            env.step(np.zeros(1, np.float32))
            ys.append(env.sim.body_pos[1, 1])
        return np.ptp(ys)

    calm, waves = heave((0.0, 0.0)), heave((0.04, 0.04))
    assert waves > 0.01 and waves > 3 * calm  # measured: 0.017 m against 0.004 m


def test_cup_spills_when_rushed():
    """Carried to the target at up to 1 m/s, kept level, the cup spills (measured 6 and 5
    particles at density tolerances 1e-3 and 1e-4; at up to 0.6 m/s it spilled 2 and 0,
    which is the solves' noise, not a spill)."""
    def rushed(obs):  # full force towards the target, kept level
        off, v = obs["body"][7] * 0.5, obs["body"][2] * 0.5
        return np.array([np.clip((np.clip(4.0 * off, -1.0, 1.0) - v) / 0.2, -1, 1),
                         cup_tilt_pd(obs)], np.float32)

    env = _make("SphGym/CarryCup-v0", max_episode_steps=60)
    obs, _ = env.reset(seed=0)
    spill = []
    while True:
        obs, r, term, trunc, info = env.step(rushed(obs))
        spill.append(info["reward_spill"])
        if term or trunc:
            break
    assert info["spilled"] > 0 and min(spill) < 0  # full throttle sloshes water out


def test_cup_is_held_and_the_water_pushes_back():
    """The hand holds a level cup in place; after a push the sloshing water (two-way
    coupling) changes the cup's velocity, which a kinematic or empty cup would keep."""
    env = _make("SphGym/CarryCup-v0").unwrapped
    obs, _ = env.reset(seed=0)
    sim = env.sim
    assert float(np.mean(np.hypot(*sim.velocities.T))) < 0.05  # settled at rest
    start = sim.body_pos[0].copy()
    for _ in range(40):
        obs, *_ = env.step(np.array([0.0, cup_tilt_pd(obs)], np.float32))
    assert np.all(np.abs(sim.body_pos[0] - start) < 0.01)
    for _ in range(4):
        obs, *_ = env.step(np.array([0.3, cup_tilt_pd(obs)], np.float32))
    vx = []
    for _ in range(20):
        obs, r, term, trunc, info = env.step(np.array([0.0, cup_tilt_pd(obs)], np.float32))
        vx.append(sim.body_vel[0, 0])
    assert not term and info["spilled"] == 0, info["spilled"]
    assert np.ptp(vx) > 0.1 * np.max(np.abs(vx))  # the slosh rocks the coasting cup


def test_cup_stops_at_a_wall():
    env = _make("SphGym/CarryCup-v0").unwrapped
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        obs, r, term, trunc, info = env.step(np.array([0.3, cup_tilt_pd(obs)], np.float32))
        if term:
            break
    assert term and info["hit_wall"] and not info["diverged"]
