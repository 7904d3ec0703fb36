"""Training smoke tests: every env trains for a few hundred steps, saves, loads,
evaluates and records; configs and arguments are checked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

import train  # noqa: E402
from agents import ConfigError, SphGymExtractor, load_config  # noqa: E402
from envs import ENV_IDS  # noqa: E402

TINY = """
[train]
total_timesteps = 128
n_envs = 1
eval_freq = 64
eval_episodes = 1
checkpoint_freq = 64
[ppo]
n_steps = 64
batch_size = 32
n_epochs = 1
[policy]
net_arch = [16]
cnn_channels = [4]
body_hidden = 8
features_dim = 16
[env]
"""


def _tiny(tmp_path: Path, env_id: str, extra: str = "") -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY.replace("[env]\n", "[env]\n" + extra))
    return p


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_train_save_load_evaluate(tmp_path, env_id, capsys):
    out = tmp_path / "run"
    rc = train.main(["train", "--env", env_id, "--config", str(_tiny(tmp_path, env_id)),
                     "--out", str(out), "--eval-episodes", "1", "--no-progress"])
    assert rc == 0
    for name in ("model.zip", "vecnormalize.pkl", "best_model.zip", "best_vecnormalize.pkl",
                 "evaluations.npz", "learning_curve.png", "evaluation.md", "run.json",
                 "monitor.csv"):
        assert (out / name).exists(), name
    assert list((out / "checkpoints").glob("ppo_*_steps.zip"))
    assert list((out / "tb").rglob("events.out.tfevents.*"))
    printed = capsys.readouterr().out
    assert "env steps/s" in printed and "| PPO (trained) |" in printed
    rows = train.evaluate_run(out, episodes=1, baselines=False, which="final")
    assert rows[0]["policy"] == "PPO (trained)" and rows[0]["episodes"] == 1


def test_resume_continues_the_step_count(tmp_path):
    env_id = ENV_IDS[0]
    cfg = _tiny(tmp_path, env_id)
    out = tmp_path / "run"
    assert train.main(["train", "--env", env_id, "--config", str(cfg), "--out", str(out),
                       "--eval-episodes", "1", "--no-progress"]) == 0
    out2 = tmp_path / "run2"
    assert train.main(["train", "--env", env_id, "--config", str(cfg), "--out", str(out2),
                       "--resume", str(out / "model.zip"), "--timesteps", "256",
                       "--eval-episodes", "1", "--no-progress"]) == 0
    from stable_baselines3 import PPO

    assert PPO.load(str(out2 / "model.zip")).num_timesteps >= 256


def test_record_writes_a_gif(tmp_path):
    env_id = ENV_IDS[0]
    out = tmp_path / "run"
    assert train.main(["train", "--env", env_id, "--config", str(_tiny(tmp_path, env_id)),
                       "--out", str(out), "--eval-episodes", "1", "--no-progress"]) == 0
    gif = tmp_path / "p.gif"
    assert train.main(["record", str(out), "--out", str(gif)]) == 0
    assert gif.stat().st_size > 1000


@pytest.mark.parametrize("argv,message", [
    (["train", "--env", "SphGym/Nope-v0"], "unknown env"),
    (["train", "--timesteps", "0"], "--timesteps must be positive"),
    (["train", "--n-envs", "0"], "--n-envs must be in"),
    (["train", "--seed", "10000"], "--seed must be in"),
    (["train", "--device", "tpu"], "--device must be"),
    (["train", "--torch-threads", "0"], "--torch-threads must be"),
    (["train", "--config", "missing.toml"], "no training config"),
    (["evaluate", "nowhere"], "no model.zip"),
])
def test_bad_arguments_say_what_is_wrong(argv, message, capsys):
    if "--config" in argv:
        with pytest.raises(ConfigError, match=message):
            train.main(argv)
        return
    assert train.main(argv) == 2
    assert message in capsys.readouterr().err


def test_model_of_another_env_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert train.main(["train", "--env", ENV_IDS[0], "--config", str(_tiny(tmp_path, "x")),
                       "--out", str(out), "--eval-episodes", "1", "--no-progress"]) == 0
    meta = json.loads((out / "run.json").read_text())
    meta["env_id"] = ENV_IDS[2]  # the cup env has other spaces
    (out / "run.json").write_text(json.dumps(meta))
    assert train.main(["evaluate", str(out), "--episodes", "1"]) == 2
    assert "does not match" in capsys.readouterr().err


def test_configs_of_every_env_load_and_unknown_keys_are_errors(tmp_path):
    for env_id in ENV_IDS:
        cfg = load_config(env_id)
        assert cfg.env_id == env_id
    bad = tmp_path / "bad.toml"
    bad.write_text("[ppo]\nlearning_rat = 0.1\n")
    with pytest.raises(ConfigError, match="unknown key.*learning_rat"):
        load_config(ENV_IDS[0], bad)
    bad.write_text("[ppo]\nn_steps = 'many'\n")
    with pytest.raises(ConfigError, match="ppo.*n_steps must be an integer"):
        load_config(ENV_IDS[0], bad)
    bad.write_text("[ppo]\nn_steps = 100\nbatch_size = 64\n")
    with pytest.raises(ConfigError, match="batch_size"):
        load_config(ENV_IDS[0], bad)
    bad.write_text("[trian]\n")
    with pytest.raises(ConfigError, match="unknown section"):
        load_config(ENV_IDS[0], bad)


def test_extractor_checks_the_grid_shape():
    import gymnasium as gym
    import numpy as np

    space = gym.spaces.Dict({"body": gym.spaces.Box(-1, 1, (7,), np.float32),
                             "density": gym.spaces.Box(0, 2, (128,), np.float32)})
    SphGymExtractor(space, grid_shape=(8, 16))
    with pytest.raises(ValueError, match="grid_shape"):
        SphGymExtractor(space, grid_shape=(8, 8))
