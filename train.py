"""Train, evaluate and record PPO agents on the sph-gym environments.

    python train.py                                   # PPO on SphGym/FloatUpright-v0
    python train.py train --env SphGym/CarryCup-v0 --timesteps 200000 --n-envs 2
    python train.py evaluate runs/FloatUpright-v0_seed0_... --episodes 20
    python train.py record runs/FloatUpright-v0_seed0_... --out float.gif

A run directory holds: ``model.zip`` and ``vecnormalize.pkl`` (final), ``best_model.zip``
and ``best_vecnormalize.pkl`` (best periodic evaluation), ``checkpoints/``, ``tb/``
(TensorBoard: ``tensorboard --logdir runs``), ``monitor.csv``, ``evaluations.npz``,
``learning_curve.png``, ``evaluation.md``, ``config.toml`` (the config used) and
``run.json``. Hyper-parameters: ``agents/configs/<env>.toml`` (see agents/config.py).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_ENV = "SphGym/FloatUpright-v0"
EVAL_SEED_START = 10_000  # evaluation seeds; training uses seed, seed + 1, ... < 1000
SUBCOMMANDS = ("train", "evaluate", "record")


class TrainError(RuntimeError):
    """Bad arguments, or a model that does not match its env; the message says which."""


# ---------------------------------------------------------------------------- helpers
def _env_ids() -> tuple[str, ...]:
    import envs

    return envs.ENV_IDS


def _check_env_id(env_id: str) -> str:
    ids = _env_ids()
    if env_id not in ids:
        raise TrainError(f"unknown env {env_id!r}; available: {', '.join(ids)}")
    return env_id


def _make_env(env_id: str, env_kwargs: dict, render_mode: str | None = None):
    import gymnasium

    import envs  # noqa: F401  (registration)

    try:
        return gymnasium.make(env_id, render_mode=render_mode, **env_kwargs)
    except (TypeError, ValueError) as e:
        raise TrainError(f"{env_id} rejects the [env] options {env_kwargs}: {e}") from None


def _env_fn(env_id: str, env_kwargs: dict):
    def make():
        return _make_env(env_id, env_kwargs)
    return make


def make_vec_env(env_id: str, env_kwargs: dict, n_envs: int, seed: int, monitor: Path | None):
    """``n_envs`` copies in subprocesses (one process when ``n_envs == 1``), monitored."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    fns = [_env_fn(env_id, env_kwargs) for _ in range(n_envs)]
    venv = SubprocVecEnv(fns) if n_envs > 1 else DummyVecEnv(fns)
    venv.seed(seed)
    return VecMonitor(venv, str(monitor) if monitor else None, info_keywords=("is_success",))


def _wrap_normalize(venv, cfg, training: bool):
    from stable_baselines3.common.vec_env import VecNormalize

    return VecNormalize(venv, training=training, norm_obs=cfg.train.normalize_obs,
                        norm_reward=cfg.train.normalize_reward and training,
                        norm_obs_keys=["body"], gamma=cfg.ppo.gamma)


def _policy_kwargs(cfg, grid_shape) -> dict:
    from agents import SphGymExtractor

    p = cfg.policy
    return dict(features_extractor_class=SphGymExtractor,
                features_extractor_kwargs=dict(grid_shape=tuple(grid_shape),
                                               cnn_channels=tuple(p.cnn_channels),
                                               body_hidden=p.body_hidden,
                                               features_dim=p.features_dim),
                net_arch=dict(pi=list(p.net_arch), vf=list(p.net_arch)),
                log_std_init=p.log_std_init)


def _make_dir(path: Path, option: str) -> None:
    """Create the directory ``path`` (and its parents), or TrainError naming ``option``."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        why = "a file is in the way" if isinstance(e, (FileExistsError, NotADirectoryError)) \
            else e.strerror
        raise TrainError(f"{option}: cannot create the directory {path} ({why}); give a "
                         "path where a directory can be created") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise TrainError(f"{option}: the directory {path} is not writable")


def _check_seed(option: str, seed: int) -> None:
    """TrainError unless ``seed`` can seed an episode (Gymnasium takes ints >= 0)."""
    if seed < 0:
        raise TrainError(f"{option} must be at least 0 (episodes are seeded with it), got {seed}")


def _resumed_steps(resume: Path) -> int:
    """The env steps the model file ``resume`` was trained for, or TrainError."""
    from stable_baselines3.common.save_util import load_from_zip_file

    if not resume.is_file():
        raise TrainError(f"--resume {resume}: no such model file")
    try:
        data, _, _ = load_from_zip_file(resume, device="cpu")
    except (ValueError, OSError) as e:
        raise TrainError(f"--resume {resume}: not a model saved by train.py ({e})") from None
    if not isinstance(data, dict) or "num_timesteps" not in data:
        raise TrainError(f"--resume {resume}: not a model saved by train.py (no step count)")
    return int(data["num_timesteps"])


def _grid_shape(env_id: str, env_kwargs: dict):
    env = _make_env(env_id, env_kwargs)
    try:
        return tuple(env.unwrapped.grid_shape)
    finally:
        env.close()


# ---------------------------------------------------------------------------- training
def train(args) -> Path:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from agents import load_config
    from agents.callbacks import RewardTermsCallback, SaveNormalizationCallback, TqdmCallback
    from agents.config import MAX_N_ENVS

    env_id = _check_env_id(args.env)
    cfg = load_config(env_id, args.config)
    if args.timesteps is not None:
        if args.timesteps < 1:
            raise TrainError(f"--timesteps must be positive, got {args.timesteps}")
        cfg.train.total_timesteps = args.timesteps
    if args.n_envs is not None:
        if not 1 <= args.n_envs <= MAX_N_ENVS:
            raise TrainError(f"--n-envs must be in 1..{MAX_N_ENVS}, got {args.n_envs}")
        cfg.train.n_envs = args.n_envs
    if not 0 <= args.seed < 1000:
        raise TrainError(f"--seed must be in 0..999 (seeds from {EVAL_SEED_START} on are "
                         f"kept for evaluation), got {args.seed}")
    if args.device not in ("cpu", "cuda", "auto") and not args.device.startswith("cuda:"):
        raise TrainError(f"--device must be cpu, cuda, cuda:N or auto, got {args.device!r}")
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise TrainError(f"--device {args.device}: torch sees no CUDA device; use --device cpu")
    # the smaller batch size of a run with fewer envs must still divide the rollout
    n_batch = cfg.ppo.n_steps * cfg.train.n_envs
    if n_batch % cfg.ppo.batch_size:
        raise TrainError(f"ppo.batch_size {cfg.ppo.batch_size} must divide n_steps * n_envs "
                         f"= {n_batch}: change --n-envs or the config")
    if not 1 <= args.torch_threads <= 256:
        raise TrainError(f"--torch-threads must be in 1..256, got {args.torch_threads}")
    if args.eval_episodes < 1:
        raise TrainError(f"--eval-episodes must be positive, got {args.eval_episodes}")
    if args.resume is not None:
        done = _resumed_steps(Path(args.resume))
        if cfg.train.total_timesteps <= done:
            raise TrainError(f"--resume {args.resume} was trained for {done} env steps: the "
                             f"total to reach (--timesteps, else the config's "
                             f"train.total_timesteps: {cfg.train.total_timesteps}) must be "
                             "more")
    # the envs' subprocesses keep the other cores busy during rollouts; torch's own
    # threads would wait on them (measured: see the README's Training section)
    torch.set_num_threads(args.torch_threads)
    name = env_id.split("/")[-1]
    out = Path(args.out) if args.out else Path("runs") / (
        f"{name}_seed{args.seed}_{time.strftime('%Y%m%d-%H%M%S')}")
    if args.resume is None and (out / "model.zip").exists():
        raise TrainError(f"{out} already holds a trained model: give another --out, or "
                         f"--resume {out}/model.zip to continue it")
    _make_dir(out, "--out")
    (out / "checkpoints").mkdir(exist_ok=True)
    shutil.copyfile(cfg.source, out / "config.toml")
    grid = _grid_shape(env_id, cfg.env)

    venv = make_vec_env(env_id, cfg.env, cfg.train.n_envs, args.seed, out / "monitor.csv")
    eval_venv = make_vec_env(env_id, cfg.env, 1, EVAL_SEED_START - 1000 + args.seed, None)
    if args.resume is not None:
        resume = Path(args.resume)
        stats = _stats_for(resume)
        venv = VecNormalize.load(str(stats), venv) if stats else _wrap_normalize(venv, cfg, True)
        try:
            model = PPO.load(str(resume), env=venv, device=args.device,
                             tensorboard_log=str(out / "tb"))
        except ValueError as e:
            raise TrainError(f"{resume} does not match {env_id}: {e}") from None
    else:
        venv = _wrap_normalize(venv, cfg, True)
        model = PPO("MultiInputPolicy", venv, seed=args.seed, device=args.device,
                    policy_kwargs=_policy_kwargs(cfg, grid), tensorboard_log=str(out / "tb"),
                    verbose=0, **cfg.ppo_kwargs())
    eval_venv = _wrap_normalize(eval_venv, cfg, False)
    n = cfg.train.n_envs
    callbacks = [
        RewardTermsCallback(),
        EvalCallback(eval_venv, n_eval_episodes=cfg.train.eval_episodes,
                     eval_freq=max(cfg.train.eval_freq // n, 1), log_path=str(out),
                     best_model_save_path=str(out), deterministic=True, verbose=0,
                     callback_on_new_best=SaveNormalizationCallback(
                         out / "best_vecnormalize.pkl")),
        CheckpointCallback(save_freq=max(cfg.train.checkpoint_freq // n, 1),
                           save_path=str(out / "checkpoints"), name_prefix="ppo",
                           save_vecnormalize=True),
    ]
    if not args.no_progress:
        callbacks.append(TqdmCallback(cfg.train.total_timesteps))
    (out / "run.json").write_text(json.dumps(dict(
        env_id=env_id, seed=args.seed, config=str(cfg.source), env_kwargs=cfg.env,
        total_timesteps=cfg.train.total_timesteps, n_envs=n, device=args.device,
        resume=args.resume, argv=sys.argv[1:]), indent=2))
    print(f"training PPO on {env_id}: {cfg.train.total_timesteps} steps, {n} envs, seed "
          f"{args.seed} -> {out}")
    t0 = time.perf_counter()
    start_steps = model.num_timesteps
    try:
        model.learn(cfg.train.total_timesteps - (start_steps if args.resume else 0),
                    callback=CallbackList(callbacks), tb_log_name="ppo",
                    reset_num_timesteps=args.resume is None)
    finally:
        wall = time.perf_counter() - t0
        model.save(str(out / "model.zip"))
        venv.save(str(out / "vecnormalize.pkl"))
        venv.close()
        eval_venv.close()
    steps = model.num_timesteps - (start_steps if args.resume else 0)
    rate = steps / wall if wall > 0 else math.nan
    print(f"trained {steps} env steps in {wall / 60:.1f} min: {rate:.0f} env steps/s "
          "(rollouts and updates)")
    (out / "throughput.json").write_text(json.dumps(dict(steps=steps, wall_s=wall,
                                                         steps_per_s=rate)))
    plot_learning_curve(out)
    rows = evaluate_run(out, episodes=args.eval_episodes, seed_start=EVAL_SEED_START,
                        baselines=True)
    table = format_table(env_id, rows, args.eval_episodes, EVAL_SEED_START)
    (out / "evaluation.md").write_text(table + "\n")
    print(table)
    return out


def _stats_for(model_path: Path) -> Path | None:
    """The VecNormalize statistics that belong to a model file."""
    p = model_path
    candidates = [p.with_name("vecnormalize.pkl") if p.name == "model.zip" else None,
                  p.with_name("best_vecnormalize.pkl") if p.name == "best_model.zip" else None,
                  p.with_name(p.stem.replace("ppo_", "ppo_vecnormalize_") + ".pkl")
                  if p.parent.name == "checkpoints" else None]
    for c in candidates:
        if c is not None and c.exists():
            return c
    return None


def plot_learning_curve(out: Path) -> Path | None:
    """``learning_curve.png``: training episode returns (rolling mean) and the periodic
    evaluations (mean and spread) against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    mon = out / "monitor.csv"
    # two header lines, then one line per finished episode (none in a very short run)
    if mon.exists() and len(mon.read_text().splitlines()) > 2:
        data = np.genfromtxt(mon, delimiter=",", skip_header=2, usecols=(0, 1))
        data = np.atleast_2d(data)
        if data.size and data.shape[1] == 2:
            r, ln = data[:, 0], data[:, 1]
            steps = np.cumsum(ln)
            k = max(1, min(20, len(r) // 5))
            smooth = np.convolve(r, np.ones(k) / k, mode="valid")
            ax.plot(steps, r, ".", color="0.75", ms=2, label="training episodes")
            ax.plot(steps[k - 1:], smooth, color="C0", label=f"training, mean of {k}")
    ev = out / "evaluations.npz"
    if ev.exists():
        with np.load(ev) as f:
            t, res = f["timesteps"], f["results"]
        m, s = res.mean(axis=1), res.std(axis=1)
        ax.errorbar(t, m, yerr=s, color="C1", marker="o", ms=3, capsize=2,
                    label="evaluation (deterministic)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title(json.loads((out / "run.json").read_text())["env_id"]
                 if (out / "run.json").exists() else out.name)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "learning_curve.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------- evaluation
def _load_run(run: Path, which: str = "best"):
    """(model, env_id, env_kwargs, VecNormalize or None) of a run directory or model."""
    import pickle

    from stable_baselines3 import PPO

    run = Path(run)
    if run.is_file():
        model_path, run_dir = run, run.parent
        if run_dir.name == "checkpoints":
            run_dir = run_dir.parent
    else:
        run_dir = run
        model_path = run / ("best_model.zip" if which == "best" else "model.zip")
        if not model_path.exists():
            model_path = run / "model.zip"
    if not model_path.exists():
        raise TrainError(f"{run}: no model.zip or best_model.zip (is it a run directory "
                         "written by train.py?)")
    meta_path = run_dir / "run.json"
    if not meta_path.exists():
        raise TrainError(f"{run_dir}: no run.json, so the env of this model is unknown")
    meta = json.loads(meta_path.read_text())
    env_id, env_kwargs = _check_env_id(meta["env_id"]), meta.get("env_kwargs", {})
    model = PPO.load(str(model_path), device="cpu")
    stats = _stats_for(model_path)
    norm = None
    if stats is not None:
        with open(stats, "rb") as f:
            norm = pickle.load(f)
    env = _make_env(env_id, env_kwargs)
    try:
        if model.observation_space != env.observation_space or \
                model.action_space != env.action_space:
            raise TrainError(f"{model_path} does not match {env_id}: the model's spaces "
                             f"{model.observation_space}, {model.action_space} differ from "
                             f"the env's {env.observation_space}, {env.action_space}")
    finally:
        env.close()
    return model, env_id, env_kwargs, norm, model_path


def _trained_policy(model, norm):
    """``policy(obs, env) -> action``: the model's deterministic action on the observation
    normalised as in training."""

    def policy(obs, env):
        a, _ = model.predict(_normalize(norm, obs), deterministic=True)
        return a

    return policy


def _normalize(norm, obs):
    if norm is None or not norm.norm_obs:
        return obs
    out = dict(obs)
    for k in norm.norm_obs_keys:
        rms = norm.obs_rms[k]
        out[k] = np.clip((obs[k] - rms.mean) / np.sqrt(rms.var + norm.epsilon),
                         -norm.clip_obs, norm.clip_obs).astype(np.float32)
    return out


def run_episodes(env_id, env_kwargs, policy, episodes: int, seed_start: int,
                 render: bool = False):
    """Returns, successes and (if ``render``) frames of seeded episodes under
    ``policy(obs, env) -> action``."""
    returns, successes, frames = [], [], []
    env = _make_env(env_id, env_kwargs, render_mode="rgb_array" if render else None)
    try:
        for k in range(episodes):
            obs, info = env.reset(seed=seed_start + k)
            env.action_space.seed(seed_start + k)
            total, done = 0.0, False
            while not done:
                if render:
                    frames.append(env.render())
                obs, r, term, trunc, info = env.step(policy(obs, env))
                total += float(r)
                done = term or trunc
            returns.append(total)
            successes.append(bool(info.get("is_success", False))
                             and not info.get("diverged", False))
    finally:
        env.close()
    return np.array(returns), np.array(successes), frames


def evaluate_run(run: Path, episodes: int = 20, seed_start: int = EVAL_SEED_START,
                 baselines: bool = True, which: str = "best", loaded=None) -> list[dict]:
    """Rows (policy, mean, std, success, episodes) of seeded episodes; ``loaded`` is a
    :func:`_load_run` result to reuse."""
    model, env_id, env_kwargs, norm, _ = loaded or _load_run(run, which)
    policies = {"PPO (trained)": _trained_policy(model, norm)}
    if baselines:
        policies["zero action"] = lambda obs, env: np.zeros(env.action_space.shape, np.float32)
        policies["random"] = lambda obs, env: env.action_space.sample()
    rows = []
    for name, pol in policies.items():
        R, S, _ = run_episodes(env_id, env_kwargs, pol, episodes, seed_start)
        rows.append(dict(policy=name, mean=float(R.mean()), std=float(R.std()),
                         success=float(S.mean()), episodes=episodes))
    return rows


SUCCESS = {
    "SphGym/FloatUpright-v0": "the float never capsizes in the episode (|tilt| <= 1 rad)",
    "SphGym/FloatToTarget-v0": "the float is within the env's tolerance of the target at the "
                               "episode's end",
    "SphGym/CarryCup-v0": "the env's `is_success` at the episode's end (see its docstring)",
}


def format_table(env_id: str, rows: list[dict], episodes: int, seed_start: int) -> str:
    lines = [f"{env_id}: {episodes} episodes, seeds {seed_start}..{seed_start + episodes - 1} "
             f"(never used in training). Success: {SUCCESS.get(env_id, 'info is_success')}.",
             "", "| policy | return (mean ± std) | success rate |", "|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['policy']} | {r['mean']:.1f} ± {r['std']:.1f} | "
                     f"{100 * r['success']:.0f} % |")
    return "\n".join(lines)


def evaluate(args) -> None:
    if args.episodes < 1:
        raise TrainError(f"--episodes must be positive, got {args.episodes}")
    _check_seed("--seed-start", args.seed_start)
    loaded = _load_run(Path(args.run), args.which)
    rows = evaluate_run(Path(args.run), args.episodes, args.seed_start,
                        baselines=not args.no_baselines, loaded=loaded)
    print(format_table(loaded[1], rows, args.episodes, args.seed_start))


def record(args) -> None:
    from sph_gym.render import write_video

    if args.episodes < 1:
        raise TrainError(f"--episodes must be positive, got {args.episodes}")
    if args.out and Path(args.out).suffix.lower() not in (".gif", ".mp4"):
        raise TrainError(f"--out must end in .gif or .mp4, got {args.out}")
    _check_seed("--seed", args.seed)
    model, env_id, env_kwargs, norm, model_path = _load_run(Path(args.run), args.which)
    out = Path(args.out) if args.out else model_path.parent / "policy.gif"
    if out.is_dir():
        raise TrainError(f"--out {out} is a directory; give a .gif or .mp4 file path")
    _make_dir(out.parent, "--out")
    env = _make_env(env_id, env_kwargs)
    fps = env.metadata["render_fps"]
    env.close()
    R, S, frames = run_episodes(env_id, env_kwargs, _trained_policy(model, norm),
                                args.episodes, args.seed, render=True)
    write_video(frames, out, fps=fps)
    print(f"{out}: {len(frames)} frames, returns {np.round(R, 1).tolist()}, "
          f"success {S.tolist()}")


# ---------------------------------------------------------------------------- command line
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="train.py", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command")
    t = sub.add_parser("train", help="train PPO (the default command)")
    t.add_argument("--env", default=DEFAULT_ENV, help=f"env ID (default {DEFAULT_ENV})")
    t.add_argument("--timesteps", type=int, default=None, help="total env steps (config)")
    t.add_argument("--n-envs", type=int, default=None, help="parallel envs (config)")
    t.add_argument("--seed", type=int, default=0, help="training seed, 0..999")
    t.add_argument("--config", default=None, help="config TOML (agents/configs/<env>.toml)")
    t.add_argument("--device", default="cpu", help="torch device: cpu, cuda, auto")
    t.add_argument("--torch-threads", type=int, default=1,
                   help="torch CPU threads of the training process (default 1)")
    t.add_argument("--out", default=None, help="run directory (runs/<env>_seed<seed>_<time>)")
    t.add_argument("--resume", default=None, help="continue from a model .zip")
    t.add_argument("--eval-episodes", type=int, default=20,
                   help="final evaluation episodes (default 20)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    e = sub.add_parser("evaluate", help="evaluate a run over seeded episodes")
    e.add_argument("run", help="run directory or model .zip")
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--seed-start", type=int, default=EVAL_SEED_START)
    e.add_argument("--which", choices=("best", "final"), default="best")
    e.add_argument("--no-baselines", action="store_true", help="skip zero-action and random")
    r = sub.add_parser("record", help="record a GIF or MP4 of a trained policy")
    r.add_argument("run", help="run directory or model .zip")
    r.add_argument("--out", default=None, help="output .gif or .mp4 (run/policy.gif)")
    r.add_argument("--episodes", type=int, default=1)
    r.add_argument("--seed", type=int, default=EVAL_SEED_START)
    r.add_argument("--which", choices=("best", "final"), default="best")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help")):
        argv = ["train", *argv]
    args = build_parser().parse_args(argv)
    try:
        {"train": train, "evaluate": evaluate, "record": record}[args.command](args)
    except TrainError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    # One Numba thread in this process and in the env subprocesses (they inherit it), set
    # before anything imports Numba: every env here runs its simulation on one thread
    # anyway, and with more, the idle OpenMP worker that Numba leaves after the evaluation
    # env's steps spins and made each PyTorch forward pass of the policy 100x slower
    # (0.6 ms to 62 ms; measured). Only when run as a program: Numba re-reads the variable
    # whenever it compiles and refuses a new value in a process whose threads have started.
    os.environ["NUMBA_NUM_THREADS"] = "1"
    from agents import ConfigError

    # a malformed config is an error, not a traceback; main() itself raises it, for callers
    # that inspect it (tests/test_train.py)
    try:
        code = main()
    except ConfigError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        code = 2
    raise SystemExit(code)
