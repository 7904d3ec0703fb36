"""Features extractor for the sph-gym ``Dict`` observations.

``"density"`` is a coarse grid of fluid density, flattened row-major (SB3 would flatten a
2D non-image box anyway); it is reshaped to ``(1, rows, cols)`` and read by a small CNN.
``"body"`` goes through an MLP. Their outputs are concatenated and projected. Layer sizes
come from the observation space (a dummy forward pass), as in SB3's CombinedExtractor;
the extractor reaches PPO only through ``policy_kwargs``:

    policy_kwargs = dict(features_extractor_class=SphGymExtractor,
                         features_extractor_kwargs=dict(grid_shape=(8, 16)))
"""

from __future__ import annotations

import gymnasium as gym
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


class SphGymExtractor(BaseFeaturesExtractor):
    """CNN over the density grid + MLP over the body state, concatenated."""

    def __init__(self, observation_space: gym.spaces.Dict, grid_shape=(8, 16),
                 cnn_channels=(16, 32), body_hidden: int = 64, features_dim: int = 128):
        if not isinstance(observation_space, gym.spaces.Dict) or \
                set(observation_space.spaces) != {"body", "density"}:
            raise ValueError("SphGymExtractor needs a Dict observation space with keys "
                             f"'body' and 'density', got {observation_space}")
        rows, cols = (int(v) for v in grid_shape)
        n_density = int(observation_space["density"].shape[0])
        if rows * cols != n_density:
            raise ValueError(f"grid_shape {tuple(grid_shape)} has {rows * cols} cells but the "
                             f"'density' observation has {n_density}: pass the env's "
                             "grid_shape")
        super().__init__(observation_space, features_dim)
        self.grid_shape = (rows, cols)
        layers: list[nn.Module] = []
        c_in = 1
        for k, c in enumerate(cnn_channels):
            layers += [nn.Conv2d(c_in, int(c), kernel_size=3, stride=1 if k == 0 else 2,
                                 padding=1), nn.ReLU()]
            c_in = int(c)
        layers.append(nn.Flatten())
        self.cnn = nn.Sequential(*layers)
        with th.no_grad():
            n_cnn = self.cnn(th.zeros(1, 1, rows, cols)).shape[1]
        n_body = int(observation_space["body"].shape[0])
        self.body = nn.Sequential(nn.Linear(n_body, body_hidden), nn.Tanh())
        self.head = nn.Sequential(nn.Linear(n_cnn + body_hidden, features_dim), nn.ReLU())

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        grid = observations["density"].reshape(-1, 1, *self.grid_shape)
        return self.head(th.cat([self.cnn(grid), self.body(observations["body"])], dim=1))
