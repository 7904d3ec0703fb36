"""Bad input to the command-line tools (train.py, the benchmarks) is refused with exit code
2 and an error naming the option, before anything is trained, compiled or simulated. Every
test here stops at the argument checks: none trains or simulates."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numba
import pytest

from envs import bench as env_bench
from sph_gym import bench, bench_coupling, bench_roofline, bench_scaling

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def a_file(tmp_path) -> Path:
    """A plain file, to put output paths under."""
    path = tmp_path / "a_file"
    path.write_text("")
    return path


def _refused(main, argv, option, capsys, message=""):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert option in err and message in err, err


# ---- sph_gym.bench ------------------------------------------------------------------------

@pytest.mark.parametrize("argv,option,message", [
    (["--radii", "inf"], "--radii", "finite"),
    (["--radii", "10"], "--radii 10.0", "thinner than one particle spacing"),
    (["--radii", "1e-5"], "--radii 1e-05", "fluid particles"),
    (["--radii", "0.1", "0.1"], "--radii", "repeat"),
    (["--sim-time", "inf"], "--sim-time", "finite"),
    (["--pysph-sim-time", "inf"], "--pysph-sim-time", "finite"),
    (["--timeout", "0"], "--timeout", "positive"),
    (["--timeout", "-5"], "--timeout", "positive"),
    (["--timeout", "nan"], "--timeout", "finite"),
    (["--threads", "0"], "--threads", "at least 1"),
    (["--threads", "4096"], "--threads", "the cores this process may use"),
    (["--no-peer", "--peer-python", sys.executable], "--no-peer", "--peer-python"),
    (["--pysph-only", "--sim-time", "1"], "--sim-time", "--pysph-sim-time"),
])
def test_bench_refuses(argv, option, message, capsys):
    _refused(bench.main, argv, option, capsys, message)


def test_bench_json_must_be_writable(tmp_path, a_file, capsys):
    _refused(bench.main, ["--json", str(a_file / "x.json")], "--json", capsys, "folder")
    _refused(bench.main, ["--json", str(tmp_path)], "--json", capsys, "is a folder")
    _refused(bench.main, ["--json", str(tmp_path / "no" / "x.json")], "--json", capsys,
             "does not exist")


# ---- the other benchmarks -----------------------------------------------------------------

@pytest.mark.parametrize("argv,option", [
    (["--radius", "inf"], "--radius"),
    (["--radius", "1e-5"], "--radius"),
    (["--sim-time", "inf"], "--sim-time"),
    (["--repeats", "0"], "--repeats"),
])
def test_coupling_bench_refuses(argv, option, capsys):
    _refused(bench_coupling.main, argv, option, capsys)


@pytest.mark.parametrize("argv,option", [
    (["--radius", "-1"], "--radius"),
    (["--radius", "nan"], "--radius"),
    (["--radius", "10"], "--radius"),
    (["--repeats", "0"], "--repeats"),
])
def test_roofline_bench_refuses(argv, option, capsys):
    _refused(bench_roofline.main, argv, option, capsys)


@pytest.mark.parametrize("argv,option,message", [
    (["--particles", "50"], "--particles", "at least 100"),
    (["--particles", "100000000"], "--particles", "fluid particles"),
    (["--threads", "0"], "--threads", "at least 1"),
    (["--threads", "1", "4096"], "--threads", "the cores this process may use"),
    (["--steps", "0"], "--steps", "at least 1"),
    (["--warmup-time", "nan"], "--warmup-time", "finite"),
    (["--warmup-time", "-1"], "--warmup-time", "at least 0"),
])
def test_scaling_bench_refuses(argv, option, message, capsys):
    _refused(bench_scaling.main, argv, option, capsys, message)


@pytest.mark.parametrize("argv,option", [
    (["--ids", "SphGym/CarryCup-v0", "bogus"], "--ids"),
    (["--n-envs", "2", "0"], "--n-envs"),
    (["--steps", "x"], "--steps"),
    (["--threads", "4096"], "--threads"),
])
def test_env_bench_refuses(argv, option, capsys, monkeypatch):
    # envs.bench sets NUMBA_NUM_THREADS if unset: keep this process's value
    monkeypatch.setenv("NUMBA_NUM_THREADS", str(numba.config.NUMBA_NUM_THREADS))
    _refused(env_bench.main, argv, option, capsys)


# ---- train.py -----------------------------------------------------------------------------

@pytest.fixture
def train():
    pytest.importorskip("stable_baselines3")
    import train

    return train


def _train_refuses(train, argv, message, capsys):
    assert train.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err, err


def test_train_refuses_bad_output_and_evaluation(train, tmp_path, a_file, capsys):
    _train_refuses(train, ["train", "--eval-episodes", "0"], "--eval-episodes must be positive",
                   capsys)
    _train_refuses(train, ["train", "--out", str(a_file / "sub")], "--out: cannot create", capsys)
    _train_refuses(train, ["train", "--out", str(a_file)], "--out: cannot create", capsys)


def test_train_refuses_a_resume_that_is_not_a_model(train, tmp_path, capsys):
    junk = tmp_path / "junk.zip"
    junk.write_text("not a zip")
    out = tmp_path / "run"
    _train_refuses(train, ["train", "--resume", str(junk), "--out", str(out)], "--resume", capsys)
    _train_refuses(train, ["train", "--resume", str(tmp_path / "none.zip"), "--out", str(out)],
                   "no such model file", capsys)
    assert not out.exists()  # refused before the run directory was made


def test_train_refuses_a_resume_already_past_the_budget(train, tmp_path, capsys):
    from stable_baselines3.common.save_util import save_to_zip_file

    model = tmp_path / "model.zip"
    save_to_zip_file(model, data={"num_timesteps": 500})
    out = tmp_path / "run"
    argv = ["train", "--resume", str(model), "--timesteps", "500", "--out", str(out)]
    _train_refuses(train, argv, "trained for 500 env steps", capsys)
    assert not out.exists()


def test_evaluate_and_record_refuse_negative_seeds(train, tmp_path, capsys):
    _train_refuses(train, ["evaluate", str(tmp_path), "--seed-start", "-1"], "--seed-start", capsys)
    _train_refuses(train, ["record", str(tmp_path), "--seed", "-5"], "--seed", capsys)


def test_bad_config_values_are_refused(tmp_path):
    from agents import ConfigError, load_config

    bad = tmp_path / "bad.toml"
    for text, key in (("[ppo]\nent_coef = nan\n", "ppo.ent_coef"),
                      ("[ppo]\nlearning_rate = inf\n", "ppo.learning_rate"),
                      ("[policy]\nlog_std_init = nan\n", "policy.log_std_init"),
                      ("[policy]\ncnn_channels = [0]\n", "policy.cnn_channels"),
                      ("[policy]\nfeatures_dim = 0\n", "policy.features_dim"),
                      ("[train]\nn_envs = 1000\n", "train.n_envs")):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=key):
            load_config("SphGym/FloatUpright-v0", bad)
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config("SphGym/FloatUpright-v0", bad)


def test_train_program_reports_a_bad_config_without_a_traceback(tmp_path):
    """As a program, train.py turns a config error into exit code 2 (main() raises it)."""
    r = subprocess.run([sys.executable, str(ROOT / "train.py"), "--config",
                        str(tmp_path / "missing.toml")], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "train.py: error: no training config" in r.stderr
    assert "Traceback" not in r.stderr
