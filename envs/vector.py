"""Vector environments: N copies of an sph-gym task in one process, their simulations
stepped in one compiled call per step (``sph_gym.stepper.advance_many``, one simulation
per thread).

    import gymnasium
    import envs  # registers the IDs and their vector entry points
    vec = gymnasium.make_vec("SphGym/FloatUpright-v0", num_envs=8)  # an SphVectorEnv
    obs, info = vec.reset(seed=0)
    obs, reward, terminated, truncated, info = vec.step(vec.action_space.sample())

Each copy is the task's own env class (its observation, reward, termination and the
``info`` keys are the single env's); only the simulation's advance is batched. Results
are bit-identical to stepping the N envs one by one (``tests/test_envs.py``), with
Gymnasium's next-step autoreset: the step after an episode ends resets that copy
(its action is ignored, its reward is 0) and returns the first observation of the next
episode. Truncation after ``max_episode_steps`` (the registered 200) as ``TimeLimit``
does.

``threads`` (default: Numba's thread count) threads share the simulations; each
simulation runs serially within its thread. Other vectorisations stay available:
``gymnasium.make_vec(..., vectorization_mode="sync" | "async")``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numba
import numpy as np
from gymnasium.envs.registration import load_env_creator
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array
from numba.typed import List

from sph_gym import SimulationError
from sph_gym.stepper import LAST_SIZE, advance_many

from .base import SphEnv, check_number, short_repr


class SphVectorEnv(VectorEnv):
    """``num_envs`` copies of the env ``env_id`` (keyword arguments go to each copy)."""

    def __init__(self, env_id: str, num_envs: int, *, threads: int | None = None,
                 max_episode_steps: int | None = None, **env_kwargs):
        spec = gym.spec(env_id)
        self.num_envs = int(check_number("num_envs", num_envs, 1, 4096, integer=True))
        cores = numba.config.NUMBA_NUM_THREADS
        self.threads = int(check_number("threads", cores if threads is None else threads, 1,
                                        cores, integer=True))
        limit = spec.max_episode_steps if max_episode_steps is None else max_episode_steps
        self.max_episode_steps = None if limit is None else int(
            check_number("max_episode_steps", limit, 1, 10**9, integer=True))
        creator = load_env_creator(spec.entry_point)
        self.envs: list[SphEnv] = [creator(**{**spec.kwargs, **env_kwargs})
                                   for _ in range(self.num_envs)]
        first = self.envs[0]
        self.spec = spec
        self.render_mode = first.render_mode
        self.metadata = {**first.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False
        self._batch = None  # the typed list of the simulations' argument tuples
        self._batch_args: list = []  # what it was made of
        self._until = np.zeros(self.num_envs)
        self._last = np.zeros((self.num_envs, LAST_SIZE))
        self._steps = np.zeros(self.num_envs, dtype=np.int64)

    # ---- Gymnasium vector API ---------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        seeds = self._seeds(seed)
        # every argument checked before anything is reset
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset(options=...) must be None or a dict, got "
                             f"{short_repr(options)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:  # the tasks take none
            raise ValueError(f"reset(options=...): the sph-gym envs take no reset options but "
                             f"'reset_mask', got {sorted(map(str, options))}")
        mask = np.ones(self.num_envs, bool) if mask is None else np.asarray(mask, bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got "
                             f"{mask.shape}")
        if not self._started and not mask.all():
            raise ValueError("the first reset must reset every env (no reset_mask)")
        super().reset(seed=seeds[0])  # the vector env's own np_random
        obs, infos = [None] * self.num_envs, {}
        for i, env in enumerate(self.envs):
            if mask[i]:
                obs[i], info = env.reset(seed=seeds[i], options=options or None)
                self._elapsed[i] = 0
                self._autoreset[i] = False
                infos = self._add_info(infos, info, i)
            else:
                obs[i] = env._last_obs
        self._started = True
        return self._stack(obs), infos

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        want = (self.num_envs,) + self.single_action_space.shape
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError):  # ragged nesting
            raise ValueError(f"actions must be an array of shape {want} (one action per env), "
                             f"got {short_repr(actions)}") from None
        if a.shape != want:
            raise ValueError(f"actions must have shape {want} (one action per env), got "
                             f"{a.shape}")
        # all checked before any env moves (the actions of envs that autoreset are ignored);
        # a list's own rows, which numpy may have cast (one string makes all strings)
        rows = actions if isinstance(actions, (list, tuple)) else a
        checked = {i: env._check_action(rows[i], f"actions[{i}]")
                   for i, env in enumerate(self.envs) if not self._autoreset[i]}
        obs = [None] * self.num_envs
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        stepping = []
        for i, env in enumerate(self.envs):
            if self._autoreset[i]:
                obs[i], info = env.reset()
                self._elapsed[i] = 0
                infos = self._add_info(infos, info, i)
            else:
                env._begin_step(checked[i])
                stepping.append(i)
        errors = self._advance(stepping)
        for i in stepping:
            env = self.envs[i]
            obs[i], rewards[i], terminated[i], truncated[i], info = env._finish_step(errors[i])
            self._elapsed[i] += 1
            if self.max_episode_steps is not None and self._elapsed[i] >= self.max_episode_steps:
                truncated[i] = True
            infos = self._add_info(infos, info, i)
        self._autoreset = terminated | truncated
        return self._stack(obs), rewards, terminated, truncated, infos

    def _seeds(self, seed) -> list[int | None]:
        """One seed per env from reset's ``seed``: None, an int s (env i gets s + i) or a
        sequence of num_envs ints and Nones."""
        if seed is None:
            return [None] * self.num_envs
        if _is_seed(seed):
            return [int(seed) + i for i in range(self.num_envs)]
        try:
            seeds = None if isinstance(seed, (str, bytes)) else list(seed)
        except TypeError:  # not a sequence
            seeds = None
        if seeds is not None and len(seeds) != self.num_envs:
            raise ValueError(f"reset(seed=...) needs one seed per env ({self.num_envs}), got "
                             f"{len(seeds)}")
        if seeds is None or not all(s is None or _is_seed(s) for s in seeds):
            raise ValueError(f"seed must be None, an int >= 0 (env i gets seed + i) or a "
                             f"list of {self.num_envs} ints >= 0 or None (one per env), got "
                             f"{short_repr(seed)}")
        return [None if s is None else int(s) for s in seeds]

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()

    # ---- the batched advance ----------------------------------------------------------
    def _advance(self, stepping: list[int]) -> dict[int, SimulationError | None]:
        """Advance the simulations of the envs in ``stepping`` by one control period, all
        in one compiled call; the others stay where they are (zero steps)."""
        args = [env.sim.advance_args() for env in self.envs]  # clocks and motions refreshed
        errors: dict[int, SimulationError | None] = {}
        if any(x is None for x in args):  # a motion not in compiled form: one by one
            for i in stepping:
                try:
                    self.envs[i]._run(self.envs[i].sim, self.envs[i].sim.time
                                      + self.envs[i].control_period)
                    errors[i] = None
                except SimulationError as e:
                    errors[i] = e
            return errors
        # made again only when a simulation's arguments are other arrays than before (a
        # new simulation, or one whose neighbour workspace grew): the arrays are the
        # simulations' own, changed in place
        if self._batch is None or any(
                x is not y for a, b in zip(args, self._batch_args, strict=True)
                for x, y in zip(a, b, strict=True)):
            self._batch = List(args)
            self._batch_args = args
        for i, env in enumerate(self.envs):
            self._until[i] = env.sim.time
        for i in stepping:
            self._until[i] = self.envs[i].sim.time + self.envs[i].control_period
        before = numba.get_num_threads()
        numba.set_num_threads(self.threads)
        try:
            advance_many(self._batch, self._until, self._last, self._steps)
        finally:
            numba.set_num_threads(before)
        for i in stepping:
            try:
                self.envs[i].sim.advance_done(int(self._steps[i]), self._last[i])
                errors[i] = None
            except SimulationError as e:
                errors[i] = e
        return errors

    def _stack(self, obs: list) -> dict[str, np.ndarray]:
        out = create_empty_array(self.single_observation_space, self.num_envs)
        return concatenate(self.single_observation_space, obs, out)


def _is_seed(s) -> bool:
    """An int >= 0 (Python or numpy), not a bool."""
    return isinstance(s, (int, np.integer)) and not isinstance(s, bool) and int(s) >= 0


def vector_entry_point(env_id: str) -> str:
    """The ``vector_entry_point`` of ``env_id`` for gymnasium.register: the name of one
    of the module-level creators below, as a string (a closure would make the env's spec
    impossible to pickle or to write as JSON, and every env made from it with it)."""
    try:
        return f"envs.vector:{_CREATORS[env_id]}"
    except KeyError:
        raise ValueError(f"no vector env for {env_id!r}; the sph-gym IDs are "
                         f"{', '.join(_CREATORS)}") from None


def make_float_upright(num_envs: int = 1, **kwargs) -> SphVectorEnv:
    """``gymnasium.make_vec("SphGym/FloatUpright-v0", num_envs)``."""
    return SphVectorEnv("SphGym/FloatUpright-v0", num_envs, **kwargs)


def make_float_to_target(num_envs: int = 1, **kwargs) -> SphVectorEnv:
    """``gymnasium.make_vec("SphGym/FloatToTarget-v0", num_envs)``."""
    return SphVectorEnv("SphGym/FloatToTarget-v0", num_envs, **kwargs)


def make_carry_cup(num_envs: int = 1, **kwargs) -> SphVectorEnv:
    """``gymnasium.make_vec("SphGym/CarryCup-v0", num_envs)``."""
    return SphVectorEnv("SphGym/CarryCup-v0", num_envs, **kwargs)


_CREATORS = {"SphGym/FloatUpright-v0": make_float_upright.__name__,
             "SphGym/FloatToTarget-v0": make_float_to_target.__name__,
             "SphGym/CarryCup-v0": make_carry_cup.__name__}
