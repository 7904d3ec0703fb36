"""The command line, run in-process through ``sph_gym.__main__.main(argv)`` on tiny scenes."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest
from PIL import Image

from sph_gym.__main__ import bundled_scenes, main
from sph_gym.simulation import Simulation, SimulationError

# tiny scenes run fastest on one thread (and do not stall on a busy machine)
pytestmark = pytest.mark.usefixtures("one_thread")


def test_run_writes_frames_and_gif(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    gif = tmp_path / "video" / "run.gif"
    code = main(["run", str(tiny), "--until", "0.05", "--out", str(out), "--video", str(gif)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    frames = sorted((out / "frames").glob("frame_*.npz"))
    assert len(frames) >= 5  # t = 0, 0.01, ..., 0.05 at 100 fps
    assert frames[0].name == "frame_00000.npz"
    with np.load(frames[0]) as f:
        assert {"positions", "velocities", "densities", "pressures", "time"} <= set(f.files)
        n = f["positions"].shape[0]
        assert f["positions"].shape == (n, 2) and f["velocities"].shape == (n, 2)
        assert f["densities"].shape == (n,) and f["pressures"].shape == (n,)
        assert float(f["time"]) == 0.0
    with np.load(frames[-1]) as f:
        assert float(f["time"]) >= 0.04
    times = [float(np.load(p)["time"]) for p in frames]
    assert times == sorted(times)
    assert gif.is_file()
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.size == (96, 96)
        assert im.n_frames >= 2
    for word in ("fluid", "boundary", "steps", "ms", "density error", str(gif)):
        assert word in captured.out


def test_default_output_paths(tiny, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(tiny), "--until", "0.02", "--quiet"]) == 0
    assert (tmp_path / "out" / "tiny" / "tiny.gif").is_file()
    assert (tmp_path / "out" / "tiny" / "frames" / "frame_00000.npz").is_file()


def test_no_video_and_options(tiny, tmp_path, capsys):
    out = tmp_path / "o"
    code = main(["run", str(tiny), "--until", "0.02", "--out", str(out), "--no-video",
                 "--fps", "50", "--color-by", "pressure", "--solver", "dfsph", "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert not list(out.glob("*.gif"))
    assert len(list((out / "frames").glob("*.npz"))) == 2  # t = 0 and 0.02 at 50 fps


def test_spacing_option_changes_particle_count(tiny, tmp_path):
    for dx, name in ((0.05, "a"), (0.1, "b")):
        assert main(["run", str(tiny), "--until", "0", "--spacing", str(dx), "--no-video",
                     "--out", str(tmp_path / name), "--quiet"]) == 0
    n = [np.load(tmp_path / name / "frames" / "frame_00000.npz")["positions"].shape[0]
         for name in "ab"]
    assert n[0] > 2 * n[1]


def test_stale_frames_are_removed(tiny, tmp_path):
    out = tmp_path / "o"
    (out / "frames").mkdir(parents=True)
    (out / "frames" / "frame_00999.npz").write_bytes(b"old")
    assert main(["run", str(tiny), "--until", "0", "--out", str(out), "--no-video",
                 "--quiet"]) == 0
    assert [p.name for p in (out / "frames").iterdir()] == ["frame_00000.npz"]


def test_bundled_scene_by_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # no file of that name here
    code = main(["run", "hydrostatic", "--spacing", "0.05", "--until", "0.01", "--no-video",
                 "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "out" / "hydrostatic" / "frames" / "frame_00000.npz").is_file()
    assert {"dam_break", "hydrostatic", "obstacle", "channel"} <= set(bundled_scenes())


def test_bad_scene_exits_2_with_message(tiny, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(tiny.read_text().replace("[output]", "[solver]\nmetod = 'dfsph'\n\n[output]"))
    code = main(["run", str(bad), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ")
    assert "solver.metod" in err and "bad.toml" in err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()  # nothing simulated, nothing written


def test_malformed_toml_exits_2(tmp_path, capsys):
    bad = tmp_path / "broken.toml"
    bad.write_text("spacing = = 0.05\n")
    assert main(["run", str(bad), "--quiet"]) == 2
    assert "not valid toml" in capsys.readouterr().err


def test_bad_option_value_exits_2(tiny, tmp_path, capsys):
    out = str(tmp_path / "o")
    assert main(["run", str(tiny), "--out", out, "--spacing", "0.5", "--quiet"]) == 2
    assert "thinner than one particle spacing" in capsys.readouterr().err
    assert main(["run", str(tiny), "--out", out, "--video", "x.avi", "--quiet"]) == 2
    assert ".gif" in capsys.readouterr().err
    assert main(["run", str(tiny), "--fps", "-1"]) == 2  # argparse
    assert "fps" in capsys.readouterr().err
    assert main(["run", str(tiny), "--color-by", "vorticity"]) == 2
    assert "vorticity" in capsys.readouterr().err


def test_unknown_bundled_name_exits_2_naming_the_scenes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "no_such_scene"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no_such_scene" in err
    for name in ("dam_break", "hydrostatic", "obstacle"):
        assert name in err


def test_simulation_error_exits_1_and_keeps_frames(tiny, tmp_path, monkeypatch, capsys):
    real_step = Simulation.step

    def failing_step(self):
        if self.time >= 0.02:
            raise SimulationError("step 99: fluid particle 0 left the domain (test)")
        return real_step(self)

    monkeypatch.setattr(Simulation, "step", failing_step)
    out = tmp_path / "o"
    code = main(["run", str(tiny), "--until", "0.1", "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert code == 1
    assert "left the domain (test)" in captured.err
    assert "FAILED" in captured.out
    assert len(list((out / "frames").glob("*.npz"))) >= 2
    assert (out / "tiny.gif").is_file()


def test_help_exits_0(capsys):
    assert main(["--help"]) == 0
    assert "run" in capsys.readouterr().out
    assert main(["run", "--help"]) == 0
    assert "--until" in capsys.readouterr().out
    assert main([]) == 2  # a command is required


@pytest.mark.parametrize("command, module", [("validate", "sph_gym.validation"),
                                             ("bench", "sph_gym.bench")])
def test_validate_and_bench_delegate(command, module, monkeypatch):
    seen = []
    fake = types.ModuleType(module)
    fake.main = lambda argv: seen.append(argv) or 3
    monkeypatch.setitem(sys.modules, module, fake)
    assert main([command, "--quick", "x"]) == 3
    assert seen == [["--quick", "x"]]


@pytest.mark.parametrize("command, module", [("validate", "sph_gym.validation"),
                                             ("bench", "sph_gym.bench")])
def test_missing_delegate_is_an_error_not_a_crash(command, module, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, module, None)  # import raises ModuleNotFoundError
    assert main([command]) == 2
    assert module in capsys.readouterr().err


def test_a_figure_judged_with_numpy_fails_its_check():
    """A Measure's ``passed`` from a comparison of numpy figures is numpy's bool, which
    ``is False`` never is: a check whose heavy body missed the floor read "pass" with a
    FAIL row in its report. It is a Python bool now, and the check fails."""
    from types import SimpleNamespace

    from sph_gym.validation import Measure, passed

    m = Measure("x", 1.0, "0", "< 0.5", np.float64(1.0) < 0.5)
    assert m.passed is False
    assert Measure("y", 1.0, "0", "reported", None).passed is None
    result = SimpleNamespace(error=None, measures=lambda: [m])
    assert not passed(result)
