"""Bad arguments to Simulation's methods and to the command line's outputs: a clear error
naming the argument, before simulation time is spent; and the video's pace."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from sph_gym import Box, FluidBlock, Scene, Tank
from sph_gym.__main__ import main
from sph_gym.rigid import Body
from sph_gym.simulation import Simulation
from sph_gym.validation import main as validate_main

# tiny scenes run fastest on one thread (and do not stall on a busy machine)
pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def sim():
    scene = Scene(spacing=0.05, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
                  blocks=[FluidBlock(lo=(0.0, 0.0), hi=(1.0, 0.4))],
                  bodies=[Body(parts=[Box(center=(0.5, 0.45), size=(0.2, 0.1))],
                               density=500.0)])
    return Simulation(scene)


@pytest.mark.parametrize("until", ["0.1", None, np.array([0.1, 0.2]), True, float("nan"),
                                   -5.0])
@pytest.mark.parametrize("method", ["run", "advance"])
def test_run_and_advance_refuse_a_bad_time(sim, method, until):
    with pytest.raises(ValueError, match=rf"{method}\(until="):
        getattr(sim, method)(until)


def test_a_time_already_reached_is_nothing_to_do(sim):
    t = sim.time
    assert sim.run(t) == []
    assert sim.time == t


@pytest.mark.parametrize("kwargs, name", [
    (dict(body=0.5), "body"), (dict(body="0"), "body"), (dict(body=None), "body"),
    (dict(body=np.bool_(False)), "body"),
    (dict(body=0, force="ab"), "force"), (dict(body=0, force=("1", "2")), "force"),
    (dict(body=0, force=(True, False)), "force"), (dict(body=0, force=(1j, 0.0)), "force"),
    (dict(body=0, torque="1"), "torque"), (dict(body=0, torque=None), "torque"),
    (dict(body=0, torque=np.array([1.0, 2.0])), "torque"),
    (dict(body=0, point=("0.5", "0.5")), "point"),
])
def test_apply_force_names_the_bad_argument(sim, kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        sim.apply_force(**kwargs)


def test_apply_force_takes_numbers_of_any_numeric_type(sim):
    sim.apply_force(np.int64(0), force=np.array([1, 2]), point=[0.5, 0.45],
                    torque=np.float32(0.5))
    assert np.array_equal(sim.body_force[0], [1.0, 2.0]) and sim.body_torque[0] == 0.5
    sim.clear_forces()


def test_set_state_names_what_the_state_lacks(sim):
    with pytest.raises(ValueError, match="get_state.*lacks 'x'"):
        sim.set_state({})
    with pytest.raises(ValueError, match="must be a dict"):
        sim.set_state([1, 2])


def test_save_and_load_use_the_same_file_name(sim, tmp_path):
    written = sim.save(tmp_path / "state")
    assert written == tmp_path / "state.npz" and written.is_file()
    back = Simulation.load(tmp_path / "state")
    assert np.array_equal(back.positions, sim.positions) and back.time == sim.time


def test_load_says_what_is_wrong_with_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no state file"):
        Simulation.load(tmp_path / "missing.npz")
    (tmp_path / "folder.npz").mkdir()
    with pytest.raises(FileNotFoundError, match="folder"):
        Simulation.load(tmp_path / "folder.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a state file written by Simulation.save"):
        Simulation.load(garbage)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(ValueError, match="lacks 'meta'"):
        Simulation.load(other)


def test_run_refuses_a_video_path_that_is_a_folder_before_simulating(tiny, tmp_path,
                                                                     capsys):
    folder = tmp_path / "a.gif"
    folder.mkdir()
    out = tmp_path / "out"
    assert main(["run", str(tiny), "--video", str(folder), "--out", str(out),
                 "--quiet"]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert not (out / "frames").exists()  # refused before anything was made


def test_run_names_the_fps_option_and_its_limit(tiny, capsys):
    assert main(["run", str(tiny), "--fps", "5000"]) == 2
    assert "--fps: must be at most 1000" in capsys.readouterr().err


def _gif_durations(path) -> list[int]:
    out = []
    with Image.open(path) as im:
        for k in range(im.n_frames):
            im.seek(k)
            out.append(im.info["duration"])
    return out


def test_video_keeps_the_simulated_pace_when_steps_are_longer_than_a_frame(tiny, tmp_path,
                                                                             capsys):
    # at 1000 fps every CFL step (about 5 ms here) passes several frame times
    gif = tmp_path / "fast.gif"
    out = tmp_path / "out"
    assert main(["run", str(tiny), "--fps", "1000", "--until", "0.05", "--out", str(out),
                 "--video", str(gif), "--quiet"]) == 0, capsys.readouterr().err
    frames = sorted((out / "frames").glob("frame_*.npz"))
    times = [float(np.load(f)["time"]) for f in frames]
    assert len(frames) < 51  # one .npz frame per step, not per frame time
    assert times == sorted(times) and times[-1] >= 0.05 - 1e-12
    # 51 frame times (t = 0, 1, ..., 50 ms), shown at 10 ms each: GIF's shortest frame
    # (above 100 fps it plays slower than asked, as documented)
    assert sum(_gif_durations(gif)) == 10 * 51


def test_gif_keeps_the_frame_rate_on_average(tiny, tmp_path, capsys):
    gif = tmp_path / "thirty.gif"
    assert main(["run", str(tiny), "--fps", "30", "--until", "0.3", "--out",
                 str(tmp_path / "o"), "--video", str(gif), "--quiet"]) == 0
    durations = _gif_durations(gif)
    n = 1 + 9  # t = 0 and 9 frame times up to 0.3 s
    assert len(durations) == n and set(durations) <= {30, 40}
    assert sum(durations) == round(1000 * n / 30, -1)


def test_validate_refuses_an_output_folder_that_is_a_file(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(SystemExit) as e:
        validate_main(["--out", str(afile), "--only", "wall_volume", "--quick"])
    assert e.value.code == 2
    assert "a file is in the way" in capsys.readouterr().err


def test_a_run_without_video_says_that_the_video_beside_its_frames_is_an_earlier_one(
        tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(tiny), "--until", "0.01", "--out", str(out), "--quiet"]) == 0
    assert (out / "tiny.gif").is_file()
    capsys.readouterr()
    assert main(["run", str(tiny), "--until", "0.01", "--out", str(out), "--no-video",
                 "--quiet"]) == 0
    assert "tiny.gif is an earlier run's video" in capsys.readouterr().err
