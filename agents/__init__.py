"""PPO agents for the sph-gym environments: a features extractor for their ``Dict``
observations and typed, per-env training configurations (see :mod:`agents.config`).

    from agents import SphGymExtractor, load_config
    cfg = load_config("SphGym/FloatUpright-v0")
"""

from .config import CONFIG_DIR, ConfigError, TrainConfig, config_path, load_config
from .extractor import SphGymExtractor

__all__ = ["CONFIG_DIR", "ConfigError", "SphGymExtractor", "TrainConfig", "config_path",
           "load_config"]
