"""Shared machinery of the sph-gym environments: one :class:`SphEnv` base class.

The base class owns the :class:`sph_gym.Simulation`, the constant control rate (each env step
runs the simulation to ``t + control_period``, over however many CFL substeps the solver
takes), the settled start state, seeding, rendering and the plumbing of observation, reward
and episode end. The physics knows nothing about rewards; a task subclass says what the
scene is, how an action becomes forces, what the agent observes and what it is paid:

    _build_scene()            -> Scene (settled once per env, then copied per reset)
    _settle_control(sim)      forces held while settling (e.g. keep a float upright)
    _settle_substep           None, or a callback(sim, info) after each settling substep
    _randomize(sim)           per-episode randomness, from self.np_random only
    _apply_action(sim, a)     a in [-1, 1]^n -> physical forces (N, N m per metre of depth)
    _get_body_obs()           -> float32 vector, O(1)
    _get_rew(action)          -> (reward, {term: value})
    _get_terminated()         -> bool
    _density_window()         -> (lo, hi) world rectangle of the density grid

and its __init__ ends with ``self._check_scene()``: the scene built and validated once, so
that contradictory arguments (named in ``scene_args``) are refused by the constructor.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from sph_gym import Scene, SceneError, Simulation, SimulationError, Solver
from sph_gym.scene import short_repr

BODY_OBS_BOUND = 10.0  # the body vector is clipped to +-this (it is O(1) in normal play)
DENSITY_OBS_MAX = 2.0  # density grid: fraction of rest density, clipped to [0, this]


def default_solver() -> Solver:
    """Solver settings for fast training at coarse spacing (measured: envs/bench.py,
    benchmarks/env_wall.py):

    - ``dt_max`` 0.01 s, and the pressure term of the CFL condition at 0.8 (at 0 the time
      step reaches ``dt_max`` and the water's bottom rows never settle: 0.3 m/s jitter at
      rest), about 7 substeps per 0.05 s;
    - 1 % mean compression, reached in 2-4 DFSPH iterations instead of 10-20 at 0.1 %;
    - the ``"akinci"`` wall with its recommended settings (``residual_filter``,
      ``warm_start_steps = 2``; docs/validation.md, "The recommended settings for the
      "akinci" wall"), named here although they are the simulator's defaults since
      2026-12-18, so that the envs keep them. Its walls do no work on the water, where the
      mirrored wall does, so the water an env settles moves at half its speed or less
      (rms 0.021 against 0.050 m/s in FloatUpright-v0, 0.013 against 0.040 m/s in
      CarryCup-v0), at 0.86 to 0.95 times its env steps per second."""
    return Solver(dt_max=0.01, pressure_cfl=0.8, max_density_error=0.01,
                  max_divergence_error=0.01, boundary_pressure="akinci", residual_filter=True,
                  warm_start_steps=2)


# ------------------------------------------------------------------------- validation

def check_number(name: str, value, lo=None, hi=None, lo_open=False, integer=False):
    """A finite number within [lo, hi] (lo open if asked), or a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {short_repr(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond the largest float
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {short_repr(value)}")
    if integer and v != int(v):
        raise ValueError(f"{name} must be an integer, got {short_repr(value)}")
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and v > hi
    if bad_lo or bad_hi:
        left = "(" if lo_open else "["
        raise ValueError(f"{name} must be in {left}{lo if lo is not None else '-inf'}, "
                         f"{hi if hi is not None else 'inf'}], got {short_repr(value)}")
    return int(v) if integer else v


def _is_real(x) -> bool:
    """An int or a float (Python or numpy, or a 0-d array of one), not a bool."""
    if isinstance(x, (int, float)):
        return not isinstance(x, bool)
    return np.asarray(x).dtype.kind in "iuf"


def check_real_array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` (an array or nested lists of ints and floats) as a finite float64 array of
    ``shape``, or a ValueError naming it: bools, strings, complex numbers and None are
    refused, not cast."""
    want = f"{name} must be an array of real numbers of shape {shape}"
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise ValueError(f"{want}, got {short_repr(value)}") from None
    if a.dtype.kind not in "iufO":
        raise ValueError(f"{want}, got dtype {a.dtype}")
    if a.dtype.kind == "O" or isinstance(value, (list, tuple)):
        # each element: numpy casts [True, 0.5] to floats, and keeps [None, 0] as objects
        bad = [x for x in np.asarray(value, dtype=object).flat if not _is_real(x)]
        if bad:
            raise ValueError(f"{want}, got {short_repr(value)} (an element of type "
                             f"{type(bad[0]).__name__})")
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {a.shape}")
    a = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got "
                         f"{short_repr(a.tolist())}")
    return a


def check_range(name: str, value, lo=None, hi=None, lo_open=False) -> tuple[float, float]:
    """A pair (a, b) with a <= b, both within [lo, hi]."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    a = check_number(f"{name}[0]", a, lo, hi, lo_open)
    b = check_number(f"{name}[1]", b, lo, hi, lo_open)
    if a > b:
        raise ValueError(f"{name} must be (low, high) with low <= high, got {value!r}")
    return a, b


def check_pair(name: str, value, lo, hi) -> tuple[float, float]:
    """A pair (width, height) of numbers, each in (lo, hi]."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (width, height), got {value!r}") from None
    return (check_number(f"{name}[0]", a, lo, hi, lo_open=True),
            check_number(f"{name}[1]", b, lo, hi, lo_open=True))


def check_shape(name: str, value) -> tuple[int, int]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (rows, columns), got {value!r}") from None
    return (check_number(f"{name}[0]", a, 1, 256, integer=True),
            check_number(f"{name}[1]", b, 1, 256, integer=True))


def check_solver(solver) -> Solver:
    """None (the default), a Solver or a dict of Solver fields."""
    if solver is None:
        return default_solver()
    if isinstance(solver, dict):
        names = {f.name for f in dataclasses.fields(Solver)}
        unknown = sorted(set(solver) - names)
        if unknown:
            raise ValueError(f"unknown solver key(s) {unknown}; allowed: {sorted(names)}")
        solver = dataclasses.replace(default_solver(), **solver)
    if not isinstance(solver, Solver):
        raise ValueError(f"solver must be None, a sph_gym.Solver or a dict of its fields, "
                         f"got {type(solver).__name__}")
    try:
        solver.validate()
    except ValueError as e:
        raise ValueError(f"solver: {e}") from None
    return solver


def reject_unknown(cls, unknown: dict) -> None:
    """Unknown keyword arguments: a ValueError listing the allowed ones."""
    if unknown:
        allowed = [p for p in inspect.signature(cls.__init__).parameters
                   if p not in ("self", "unknown")]
        raise ValueError(f"{cls.__name__}: unknown keyword argument(s) {sorted(unknown)}; "
                         f"allowed: {allowed}")


# ------------------------------------------------------------------------- helpers

def density_grid(positions: np.ndarray, lo, hi, shape: tuple[int, int],
                 spacing: float) -> np.ndarray:
    """Fluid density on a (rows, columns) grid over the world rectangle [lo, hi], as a
    fraction of rest density: particles deposited with cloud-in-cell (bilinear) weights,
    each carrying its rest area spacing^2. Row 0 is the bottom row."""
    ny, nx = shape
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    cell = (hi - lo) / np.array([nx, ny])
    grid = _deposit(positions, lo[0], lo[1], cell[0], cell[1], nx, ny)
    out = grid[1:-1, 1:-1] * (spacing * spacing / (cell[0] * cell[1]))
    return np.clip(out, 0.0, DENSITY_OBS_MAX).astype(np.float32)


@njit(cache=True)
def _deposit(positions, lox, loy, cellx, celly, nx, ny):
    """Cloud-in-cell weights of every particle on a grid with one ghost cell each side
    (particles outside the window land in the ghost cells, which are dropped)."""
    grid = np.zeros((ny + 2, nx + 2))
    for p in range(positions.shape[0]):
        gx = (positions[p, 0] - lox) / cellx - 0.5  # cell-centred coordinates
        gy = (positions[p, 1] - loy) / celly - 0.5
        ix = math.floor(gx)
        iy = math.floor(gy)
        fx = gx - ix
        fy = gy - iy
        for dx_ in range(2):
            cx = min(max(int(ix) + dx_ + 1, 0), nx + 1)
            wx = fx if dx_ else 1.0 - fx
            for dy_ in range(2):
                cy = min(max(int(iy) + dy_ + 1, 0), ny + 1)
                grid[cy, cx] += wx * (fy if dy_ else 1.0 - fy)
    return grid


def body_polygon(sim: Simulation, b: int, part: int = 0) -> np.ndarray:
    """World vertices of part ``part`` of body ``b`` at the body's current pose."""
    outline = sim.bodies[b].parts[part].outline()
    c, s = math.cos(sim.body_angle[b]), math.sin(sim.body_angle[b])
    r = outline - sim.body_pos0[b]
    return sim.body_pos[b] + np.stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]], 1)


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


# ------------------------------------------------------------------------- base class

class SphEnv(gym.Env):
    """Base class of the sph-gym environments (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    # physical time the fluid is left to settle under gravity before the state is cached
    settle_time: float = 1.0
    gravity_ramp: float = 0.3

    def __init__(self, *, spacing: float, control_period: float, solver, grid_shape,
                 render_mode: str | None, render_size, n_actions: int, numba_threads: int = 1):
        self.spacing = check_number("spacing", spacing, 0.005, 0.1)
        self.control_period = check_number("control_period", control_period, 0.001, 1.0)
        self.solver = check_solver(solver)
        self.grid_shape = check_shape("grid_shape", grid_shape)
        import numba

        self.numba_threads = check_number("numba_threads", numba_threads, 1,
                                          numba.config.NUMBA_NUM_THREADS, integer=True)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        try:
            w, h = render_size
        except (TypeError, ValueError):
            raise ValueError(f"render_size must be (width, height), got {render_size!r}") \
                from None
        self.render_size = (check_number("render_size[0]", w, 16, 4096, integer=True),
                            check_number("render_size[1]", h, 16, 4096, integer=True))
        # derived from the control period, per instance (never frozen in the class)
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_period}

        self.action_space = spaces.Box(-1.0, 1.0, (n_actions,), dtype=np.float32)
        self.observation_space = spaces.Dict({
            "body": spaces.Box(-BODY_OBS_BOUND, BODY_OBS_BOUND, (self.n_body_obs,),
                               dtype=np.float32),
            # flat, row-major: SB3 warns about (and flattens) 2D non-image observations
            "density": spaces.Box(0.0, DENSITY_OBS_MAX, (self.grid_shape[0] * self.grid_shape[1],),
                                  dtype=np.float32),
        })
        self.sim: Simulation | None = None
        self._snapshot: dict[str, Any] | None = None
        self._last_obs = None
        self._needs_reset = True
        self._window = None

    # pickling: the task classes mix in EzPickle, which pickles the constructor's
    # arguments and rebuilds the env from them; the registered spec (which gymnasium.make
    # sets after the constructor) travels with them, so the copy keeps its ID
    def __getstate__(self):
        state = super().__getstate__()
        return {**state, "spec": self.spec} if "_ezpickle_args" in state else state

    def __setstate__(self, state):
        if "_ezpickle_args" not in state:
            self.__dict__.update(state)
            return
        state = dict(state)
        spec = state.pop("spec", None)
        super().__setstate__(state)
        self.spec = spec

    def __deepcopy__(self, memo):
        """A full copy that goes on exactly as this env would: its simulation, episode and
        random generator are copied (a human-render window is not; the copy opens its
        own). For tree search and other planners that branch an episode. Pickling
        (EzPickle) instead rebuilds the env from its arguments, and the result needs a
        reset, as Gymnasium's own envs do."""
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            new.__dict__[key] = None if key == "_window" else copy.deepcopy(value, memo)
        return new

    # ---- what a task provides ---------------------------------------------------------
    n_body_obs: int = 0

    def _build_scene(self) -> Scene:
        raise NotImplementedError

    def _settle_control(self, sim: Simulation) -> None:
        """Forces held during one control period of settling (default: none)."""

    # called as ``sim.run``'s callback(sim, info) after every substep of settling (e.g. to
    # pin a dynamic body in place); None: no callback
    _settle_substep = None

    def _randomize(self, sim: Simulation) -> None:
        raise NotImplementedError

    def _apply_action(self, sim: Simulation, action: np.ndarray) -> None:
        raise NotImplementedError

    def _get_body_obs(self) -> np.ndarray:
        raise NotImplementedError

    def _get_rew(self, action: np.ndarray) -> tuple[float, dict[str, float]]:
        raise NotImplementedError

    def _get_terminated(self) -> bool:
        return False

    def _density_window(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _render_extras(self) -> tuple[list, list]:
        """Extra (polygons, colours) drawn on top, e.g. a target marker."""
        return [], []

    def _target_marker(self, x: float) -> tuple[list, list]:
        """A green bar half a spacing wide over the tank's height at ``x``."""
        t = self.sim.scene.tank
        w = 0.5 * self.spacing
        marker = np.array([[x - w, t.lo[1]], [x + w, t.lo[1]], [x + w, t.hi[1]],
                           [x - w, t.hi[1]]])
        return [marker], [(40, 170, 60)]

    def _render_bounds(self):
        t = self.sim.scene.tank
        m = 1.5 * self.spacing  # the walls' particles lie just outside the tank
        return ((t.lo[0] - m, t.hi[0] + m), (t.lo[1] - m, t.hi[1] + m))

    # ---- the simulation ---------------------------------------------------------------
    def _scene(self) -> Scene:
        scene = self._build_scene()
        scene.solver = self.solver
        scene.gravity_ramp = self.gravity_ramp
        return scene

    # the constructor arguments the scene is made of (attributes of the same names), named
    # by _check_scene's error
    scene_args: tuple[str, ...] = ()

    def _check_scene(self) -> None:
        """Build and validate the scene once, as reset would (no particles: about a
        millisecond), so that contradictory constructor arguments are refused here rather
        than by the first reset. For the end of a task's __init__, after its own checks."""
        scene = self._scene()
        try:
            scene.validate()
        except SceneError as e:
            args = ", ".join(f"{n}={getattr(self, n)!r}" for n in self.scene_args)
            names = ", ".join(f"body[{i}] is the {b.name}" for i, b in enumerate(scene.bodies)
                              if b.name)
            raise ValueError(f"{type(self).__name__}: the constructor arguments {args} give "
                             f"an invalid scene{f' ({names})' if names else ''}: {e}") from None

    def _run(self, sim: Simulation, until: float, callback=None) -> None:
        """sim.advance (sim.run with a callback) with this env's numba thread count
        (numba's setting is per calling thread, so other code in the process keeps its
        own). A few hundred particles gain
        nothing from threads, and on a busy machine the threads' waits cost 100x."""
        import numba

        before = numba.get_num_threads()
        numba.set_num_threads(self.numba_threads)
        try:
            if callback is None:
                sim.advance(until)  # one compiled call
            else:
                sim.run(until, callback=callback)
        finally:
            numba.set_num_threads(before)

    def _settle(self) -> None:
        """Build the scene, let it settle once, and keep its state for every reset."""
        sim = Simulation(self._scene())
        while sim.time < self.settle_time - 1e-9:
            self._settle_control(sim)
            self._run(sim, sim.time + self.control_period, callback=self._settle_substep)
        sim.clear_forces()
        self.sim = sim
        self._snapshot = self._save_state(sim)

    @staticmethod
    def _save_state(sim: Simulation) -> dict[str, Any]:
        return sim.get_state()

    @staticmethod
    def _restore_state(sim: Simulation, state: dict[str, Any]) -> None:
        sim.set_state(state)

    # ---- Gymnasium API ----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and (not isinstance(options, dict) or options):
            # none of the tasks takes reset options: a misspelt or misplaced one would
            # otherwise be ignored without a word
            got = sorted(map(str, options)) if isinstance(options, dict) else short_repr(options)
            raise ValueError(f"reset(options=...): the sph-gym envs take no reset options "
                             f"(None or an empty dict), got {got}")
        super().reset(seed=seed)
        if self._snapshot is None:
            self._settle()
        self._restore_state(self.sim, self._snapshot)
        self.sim.clear_forces()
        self._randomize(self.sim)
        self._needs_reset = False
        self._episode_start = self.sim.time
        obs = self._get_obs()
        self._last_obs = obs
        if self.render_mode == "human":
            self.render()
        return obs, self._reset_info()

    def _reset_info(self) -> dict[str, Any]:
        return {}

    def _check_action(self, action, name: str = "action") -> np.ndarray:
        """The action as float64, clipped to [-1, 1], or a ValueError naming it."""
        return np.clip(check_real_array(name, action, self.action_space.shape), -1.0, 1.0)

    def step(self, action):
        self._begin_step(self._check_action(action))
        try:
            self._run(self.sim, self.sim.time + self.control_period)
        except SimulationError as e:
            return self._finish_step(e)
        return self._finish_step(None)

    # a step in two halves around the simulation's advance, so that a vector env
    # (envs.vector) can advance many simulations in one call between them
    def _begin_step(self, action: np.ndarray) -> None:
        """Apply an action checked by _check_action."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (at the start, or after the "
                               "episode terminated)")
        self._apply_action(self.sim, action)
        self._action = action
        self._step_count0 = self.sim.step_count

    def _finish_step(self, error: SimulationError | None):
        if error is not None:
            # the state is no longer valid: end the episode on the last valid observation
            self._needs_reset = True
            info = {"diverged": True, "message": str(error), "is_success": False}
            return self._last_obs, 0.0, True, False, info
        a = self._action
        obs = self._get_obs()
        reward, terms = self._get_rew(a)
        terminated = bool(self._get_terminated())
        info = {**terms, "diverged": False, "substeps": self.sim.step_count - self._step_count0}
        info.update(self._step_info())
        self._last_obs = obs
        if terminated:
            self._needs_reset = True
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, False, info

    def _step_info(self) -> dict[str, Any]:
        return {}

    def _get_obs(self) -> dict[str, np.ndarray]:
        body = np.clip(self._get_body_obs(), -BODY_OBS_BOUND, BODY_OBS_BOUND)
        lo, hi = self._density_window()
        dens = density_grid(self.sim.positions, lo, hi, self.grid_shape, self.spacing)
        return {"body": body.astype(np.float32), "density": dens.ravel()}

    # ---- rendering --------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass "
                            "render_mode='rgb_array' or 'human' to the constructor")
            return None
        frame = self._render_frame()
        if self.render_mode == "rgb_array":
            return frame
        from sph_gym.render import show_frame  # imports pygame (the "human" extra)

        self._window = show_frame(frame, self._window)
        return None

    def _render_frame(self) -> np.ndarray:
        from sph_gym.render import render_frame

        if self.sim is None:
            self._settle()
        sim = self.sim
        polys = [body_polygon(sim, b, p) for b in range(sim.n_bodies)
                 for p in range(len(sim.bodies[b].parts))]
        colors = [self._body_color(b) for b in range(sim.n_bodies)
                  for _ in sim.bodies[b].parts]
        extra_polys, extra_colors = self._render_extras()
        return render_frame(sim.positions, None, bounds=self._render_bounds(),
                            size=self.render_size, spacing=self.spacing,
                            boundary_positions=sim.boundary_positions[
                                :sim.first_body_particle],
                            polygons=polys + extra_polys, polygon_colors=colors + extra_colors,
                            text=f"t = {sim.time - getattr(self, '_episode_start', 0.0):.2f} s")

    def _body_color(self, b: int) -> tuple[int, int, int]:
        return (196, 120, 52) if self.sim.body_kind[b] == 0 else (120, 120, 140)

    def close(self):
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None
