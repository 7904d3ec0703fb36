"""The vector env (envs.vector.SphVectorEnv, gymnasium.make_vec's default for the sph-gym
IDs): the same results as the single envs stepped one by one, Gymnasium's next-step
autoreset, and clear errors."""

import gymnasium as gym
import numba
import numpy as np
import pytest

import envs  # noqa: F401
from envs.vector import SphVectorEnv

N = 3


def test_make_vec_gives_the_compiled_vector_env():
    vec = gym.make_vec("SphGym/FloatUpright-v0", num_envs=2)
    assert isinstance(vec, SphVectorEnv)
    assert vec.max_episode_steps == 200
    assert vec.action_space.shape == (2, 2)
    assert vec.observation_space["density"].shape[0] == 2
    vec.close()


@pytest.mark.parametrize("env_id", ["SphGym/FloatUpright-v0", "SphGym/CarryCup-v0"])
def test_vector_env_matches_envs_stepped_one_by_one(env_id):
    """Bit for bit, through terminations, truncations and autoresets."""
    limit = 12
    threads = min(2, numba.config.NUMBA_NUM_THREADS)  # several simulations per thread
    vec = gym.make_vec(env_id, num_envs=N, max_episode_steps=limit, threads=threads)
    singles = [gym.make(env_id, max_episode_steps=limit) for _ in range(N)]
    obs, _ = vec.reset(seed=7)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=7 + i)
        assert all(np.array_equal(obs[k][i], o[k]) for k in o)
    rng = np.random.default_rng(1)
    done = [False] * N
    ends = 0
    for k in range(30):
        actions = rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32)
        obs, rew, term, trunc, info = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:  # next-step autoreset: the action is ignored
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = env.step(actions[i])
                assert info["substeps"][i] == inf["substeps"]
            done[i] = te or tr
            ends += done[i]
            assert all(np.array_equal(obs[key][i], o[key]) for key in o), (k, i)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr), (k, i)
    assert ends >= N, "no episode ended: the autoreset path was not exercised"
    vec.close()


def test_vector_env_reset_seeds_and_mask():
    vec = gym.make_vec("SphGym/FloatUpright-v0", num_envs=2)
    a, _ = vec.reset(seed=[3, 4])
    b, _ = vec.reset(seed=3)  # seeds 3 and 4 again
    assert np.array_equal(a["body"], b["body"])
    vec.step(np.zeros((2, 2), np.float32))
    moved, _, _, _, _ = vec.step(np.zeros((2, 2), np.float32))
    c, _ = vec.reset(seed=[3, None], options={"reset_mask": [True, False]})
    assert np.array_equal(c["body"][0], a["body"][0])
    assert np.array_equal(c["body"][1], moved["body"][1])
    vec.close()


def test_vector_env_bad_input():
    vec = gym.make_vec("SphGym/FloatUpright-v0", num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 2), np.float32))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        vec.step(np.zeros(2, np.float32))
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.array([[0.0, np.nan], [0.0, 0.0]], np.float32))
    with pytest.raises(ValueError, match="one seed per env"):
        vec.reset(seed=[1, 2, 3])
    vec.close()
    with pytest.raises(ValueError, match="num_envs"):
        SphVectorEnv("SphGym/FloatUpright-v0", 0)
    with pytest.raises(ValueError, match="threads"):
        SphVectorEnv("SphGym/FloatUpright-v0", 2, threads=10**6)


def test_vector_env_divergence_ends_that_episode_only():
    vec = gym.make_vec("SphGym/FloatUpright-v0", num_envs=2)
    vec.reset(seed=0)
    vec.envs[0]._apply_action = lambda sim, a: sim.apply_force(1, force=(0.0, 1e9))
    _, rew, term, trunc, info = vec.step(np.zeros((2, 2), np.float32))
    assert term.tolist() == [True, False] and rew[0] == 0.0
    assert info["diverged"].tolist() == [True, False]
    assert "runs away" in info["message"][0]
    vec.step(np.zeros((2, 2), np.float32))  # env 0 autoresets, env 1 goes on
    vec.close()


def test_vector_env_batch_follows_a_grown_workspace():
    """A simulation whose neighbour workspace grows gets new argument arrays: the vector
    env's batch is made again with them, so later steps build their lists in place."""
    from sph_gym.neighbors import neighbor_work, work_pairs_needed

    vec = gym.make_vec("SphGym/FloatUpright-v0", num_envs=2)
    vec.reset(seed=0)
    sim = vec.envs[0].sim
    sim._work = (sim._work[0], neighbor_work(len(sim.x), len(sim.xb), sim.grid, 0))
    sim._compiled = None
    vec.step(np.zeros((2, 2), np.float32))  # this step's boundary pairs do not fit: they grow
    grown = sim._work[1]
    assert grown[6].shape[0] > 0
    vec.step(np.zeros((2, 2), np.float32))
    assert any(args[6] is sim._work for args in vec._batch_args)
    assert sim._work[1] is grown and work_pairs_needed(grown) is None
    vec.close()
