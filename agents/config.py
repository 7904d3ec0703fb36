"""Training configurations: PPO hyper-parameters as data, one TOML file per env ID in
``agents/configs/`` (``SphGym/FloatUpright-v0`` -> ``FloatUpright-v0.toml``), loaded into
typed dataclasses. An unknown key or a value of the wrong type is an error naming the
file, the key and what is allowed, never a silent default.

Sections: ``[train]`` (budget, parallel envs, normalisation, evaluation),
``[ppo]`` (keyword arguments of ``stable_baselines3.PPO``), ``[policy]`` (network sizes
and the features extractor's), ``[env]`` (keyword arguments of the env).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
MAX_N_ENVS = 64  # parallel envs (subprocesses), as train.py's --n-envs


class ConfigError(ValueError):
    """A configuration file is malformed; the message names the file and the key."""


@dataclass
class TrainSection:
    total_timesteps: int = 150_000
    n_envs: int = 2
    normalize_obs: bool = True  # VecNormalize on the "body" entry (density is normalised)
    normalize_reward: bool = True
    eval_freq: int = 10_000  # env steps (all envs together) between evaluations
    eval_episodes: int = 5
    checkpoint_freq: int = 50_000  # env steps between checkpoints


@dataclass
class PPOSection:
    learning_rate: float = 3e-4
    n_steps: int = 512  # per env and rollout
    batch_size: int = 128
    n_epochs: int = 10
    gamma: float = 0.98
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5


@dataclass
class PolicySection:
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    cnn_channels: list[int] = field(default_factory=lambda: [16, 32])
    body_hidden: int = 64
    features_dim: int = 128
    log_std_init: float = -0.5


@dataclass
class TrainConfig:
    env_id: str
    source: str  # the file it came from
    train: TrainSection = field(default_factory=TrainSection)
    ppo: PPOSection = field(default_factory=PPOSection)
    policy: PolicySection = field(default_factory=PolicySection)
    env: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> TrainConfig:
        t, p = self.train, self.ppo
        for name, value, lo in (("train.total_timesteps", t.total_timesteps, 1),
                                ("train.n_envs", t.n_envs, 1), ("train.eval_freq", t.eval_freq, 1),
                                ("train.eval_episodes", t.eval_episodes, 1),
                                ("train.checkpoint_freq", t.checkpoint_freq, 1),
                                ("ppo.n_steps", p.n_steps, 2), ("ppo.batch_size", p.batch_size, 2),
                                ("ppo.n_epochs", p.n_epochs, 1)):
            if value < lo:
                raise ConfigError(f"{self.source}: {name} must be at least {lo}, got {value}")
        if (p.n_steps * t.n_envs) % p.batch_size:
            raise ConfigError(f"{self.source}: ppo.batch_size ({p.batch_size}) must divide "
                              f"ppo.n_steps * train.n_envs ({p.n_steps * t.n_envs})")
        if t.n_envs > MAX_N_ENVS:
            raise ConfigError(f"{self.source}: train.n_envs must be at most {MAX_N_ENVS}, "
                              f"got {t.n_envs}")
        for name in ("learning_rate", "clip_range", "vf_coef", "max_grad_norm"):
            if not 0 < getattr(p, name) < math.inf:
                raise ConfigError(f"{self.source}: ppo.{name} must be a finite number > 0, "
                                  f"got {getattr(p, name)}")
        for name in ("gamma", "gae_lambda"):
            if not 0 < getattr(p, name) <= 1:
                raise ConfigError(f"{self.source}: ppo.{name} must be in (0, 1]")
        if not 0 <= p.ent_coef < math.inf:
            raise ConfigError(f"{self.source}: ppo.ent_coef must be a finite number >= 0, "
                              f"got {p.ent_coef}")
        if not math.isfinite(self.policy.log_std_init):
            raise ConfigError(f"{self.source}: policy.log_std_init must be a finite number, "
                              f"got {self.policy.log_std_init}")
        if not self.policy.net_arch or min(self.policy.net_arch) < 1:
            raise ConfigError(f"{self.source}: policy.net_arch must be a list of positive ints")
        if min(self.policy.cnn_channels, default=1) < 1:
            raise ConfigError(f"{self.source}: policy.cnn_channels must be positive ints, "
                              f"got {self.policy.cnn_channels}")
        for name in ("body_hidden", "features_dim"):
            if getattr(self.policy, name) < 1:
                raise ConfigError(f"{self.source}: policy.{name} must be at least 1, "
                                  f"got {getattr(self.policy, name)}")
        return self

    def ppo_kwargs(self) -> dict[str, Any]:
        return dataclasses.asdict(self.ppo)


def config_path(env_id: str) -> Path:
    """The default config file of an env ID."""
    return CONFIG_DIR / (env_id.split("/")[-1] + ".toml")


def _check_type(value, hint, where: str):
    """``value`` as type ``hint`` (int/float/bool/list[int]/dict), or ConfigError."""
    origin = getattr(hint, "__origin__", None)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        return float(value)
    if origin is list:
        if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool)
                                                  for v in value):
            raise ConfigError(f"{where} must be a list of integers, got {value!r}")
        return value
    return value


def _section(cls, data: Any, where: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a table")
    hints = get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(known)}")
    return cls(**{k: _check_type(v, hints[k], f"{where}.{k}") for k, v in data.items()})


def load_config(env_id: str, path: str | Path | None = None) -> TrainConfig:
    """Read ``path`` (default: the env ID's file in ``agents/configs``)."""
    path = Path(path) if path is not None else config_path(env_id)
    if not path.is_file():
        raise ConfigError(f"no training config {path} for {env_id}: give --config FILE "
                          f"(see {CONFIG_DIR} for examples)")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    sections = {"train": TrainSection, "ppo": PPOSection, "policy": PolicySection, "env": dict}
    unknown = sorted(set(data) - set(sections) - {"env_id"})
    if unknown:
        raise ConfigError(f"{path}: unknown section(s) {unknown}; allowed: "
                          f"{sorted(sections)} and env_id")
    if "env_id" in data and data["env_id"] != env_id:
        raise ConfigError(f"{path} is for {data['env_id']!r}, not {env_id!r}")
    env = data.get("env", {})
    if not isinstance(env, dict):
        raise ConfigError(f"{path}: [env] must be a table of the env's keyword arguments")
    return TrainConfig(env_id=env_id, source=str(path),
                       train=_section(TrainSection, data.get("train", {}), f"{path}: [train]"),
                       ppo=_section(PPOSection, data.get("ppo", {}), f"{path}: [ppo]"),
                       policy=_section(PolicySection, data.get("policy", {}),
                                       f"{path}: [policy]"),
                       env=dict(env)).validate()
