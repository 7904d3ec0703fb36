"""Write a GIF of each env under a hand-written controller into docs/img/.

    python -m envs.record [--out docs/img] [--steps 160]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401
from sph_gym.render import write_gif


def upright(obs):
    s, c, w = obs["body"][4], obs["body"][5], obs["body"][6] * 5.0
    return np.array([np.clip(-(6.0 * np.arctan2(s, c) + w), -1, 1), 0.0], np.float32)


def to_target(obs):
    off, v = obs["body"][7] * 0.05, obs["body"][2] * 0.5
    return np.array([np.clip(30.0 * off - 10.0 * v, -1, 1)], np.float32)


def carry(obs):
    off, v = obs["body"][7] * 0.5, obs["body"][2] * 0.5
    s, c, w = obs["body"][4], obs["body"][5], obs["body"][6] * 5.0
    force = np.clip(77.0 * (np.clip(2.0 * off, -0.3, 0.3) - v), -32.0, 32.0) / 120.0
    torque = np.clip(-(20.0 * np.arctan2(s, c) + 2.5 * w) / 10.0, -1, 1)
    return np.array([force, torque], np.float32)


POLICIES = {"SphGym/FloatUpright-v0": upright, "SphGym/FloatToTarget-v0": to_target,
            "SphGym/CarryCup-v0": carry}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m envs.record")
    p.add_argument("--out", default="docs/img")
    p.add_argument("--steps", type=int, default=160)
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for env_id, policy in POLICIES.items():
        env = gym.make(env_id, render_mode="rgb_array", render_size=(240, 120))
        obs, _ = env.reset(seed=0)
        frames = [env.render()]
        for _ in range(args.steps):
            obs, _, term, trunc, _ = env.step(policy(obs))
            frames.append(env.render())
            if term or trunc:
                obs, _ = env.reset()
        name = env_id.split("/")[1].split("-")[0].lower()
        path = out / f"{name}.gif"
        write_gif(frames, path, fps=env.unwrapped.metadata["render_fps"])
        print(f"{path}: {len(frames)} frames, {path.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
