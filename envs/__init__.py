"""Gymnasium environments over sph_gym; importing this package registers them.

    import gymnasium
    env = gymnasium.make("envs:SphGym/FloatUpright-v0", render_mode="rgb_array")

| ID | Task |
|---|---|
| `SphGym/FloatUpright-v0` | keep a top-heavy float upright in waves (torque + horizontal force) |
| `SphGym/FloatToTarget-v0` | push a stable float to a target x and hold it against the waves |
| `SphGym/CarryCup-v0` | carry a cup of water (held up, pushed and tilted) to a target unspilled |

(Not to be confused with the unrelated PyPI package named ``envs``.)
"""

from gymnasium.envs.registration import register

register(id="SphGym/FloatUpright-v0", entry_point="envs.float_upright:FloatUprightEnv",
         max_episode_steps=200)
register(id="SphGym/FloatToTarget-v0", entry_point="envs.float_to_target:FloatToTargetEnv",
         max_episode_steps=200)
register(id="SphGym/CarryCup-v0", entry_point="envs.carry_cup:CarryCupEnv",
         max_episode_steps=200)

ENV_IDS = ("SphGym/FloatUpright-v0", "SphGym/FloatToTarget-v0", "SphGym/CarryCup-v0")

__all__ = ["ENV_IDS"]
