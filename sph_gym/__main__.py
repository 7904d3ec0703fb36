"""Command line: ``python -m sph_gym`` (or the ``sph-gym`` console script).

    python -m sph_gym run dam_break                      # a bundled scene, by name
    python -m sph_gym run my_scene.toml --until 1 --video run.mp4 --color-by pressure
    python -m sph_gym validate ...                       # sph_gym.validation.main(argv)
    python -m sph_gym bench ...                          # sph_gym.bench.main(argv)

``run`` builds the simulation first, so every error in the scene or the options is
reported (``error: <message>`` on stderr, exit code 2) before a single step is taken. A
simulation that diverges exits with code 1, after writing the frames it made. Every
``1 / fps`` simulated seconds it writes the particle state to ``DIR/frames/frame_NNNNN.npz``
(arrays ``positions``, ``velocities``, ``densities``, ``pressures``, scalars ``time`` and
``step``) and renders a video frame; the video goes to ``DIR/<scene>.gif`` unless
``--video`` or ``--no-video`` says otherwise. ``DIR`` defaults to ``out/<scene>``. Frames
are taken at the end of the step that reaches their time; a step longer than ``1 / fps``
gives one .npz frame (its ``time`` says when), shown in the video at every frame time it
passed, so that the video plays at the simulated pace.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .argtypes import non_negative_float, positive_float, positive_float_at_most
from .scene import MAX_FPS

COLOR_BY = ("speed", "pressure", "density")
SOLVERS = ("dfsph", "wcsph")
VIDEO_SUFFIXES = (".gif", ".mp4")
DELEGATED = {"validate": "sph_gym.validation", "bench": "sph_gym.bench"}

# colour map and unit of each --color-by choice
_CMAP = {"speed": "turbo", "pressure": "plasma", "density": "coolwarm"}
_UNIT = {"speed": "m/s", "pressure": "Pa", "density": "kg/m3"}


class UsageError(Exception):
    """Bad input on the command line or in the scene: exit code 2."""


# ---------------------------------------------------------------------------------- scenes


def bundled_scenes() -> dict[str, Any]:
    """Name -> resource of every scene shipped in ``sph_gym/scenes``."""
    folder = resources.files("sph_gym").joinpath("scenes")
    if not folder.is_dir():
        return {}
    return {Path(p.name).stem: p for p in folder.iterdir() if p.name.endswith(".toml")}


def load_scene(spec: str):
    """The scene named by ``spec``: a ``.toml``/``.json`` path, or a bundled scene's name.

    Returns ``(scene, name)``; the name (the file's stem) names the output folder."""
    from .scene import Scene

    path = Path(spec)
    if path.is_file():
        return Scene.from_file(path), path.stem
    scenes = bundled_scenes()
    name = path.stem if path.suffix == ".toml" and len(path.parts) == 1 else spec
    if name in scenes:
        with resources.as_file(scenes[name]) as p:
            return Scene.from_file(p), name
    available = ", ".join(sorted(scenes)) or "(none)"
    raise UsageError(f"no scene file {spec!r} and no bundled scene of that name; "
                     f"bundled scenes: {available}")


# ---------------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    names = ", ".join(sorted(bundled_scenes())) or "(none)"
    parser = argparse.ArgumentParser(
        prog="sph-gym", description="2D SPH fluid simulation: run scenes, validate, benchmark.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    run = sub.add_parser(
        "run", help="simulate a scene, write frames (.npz) and a video",
        description="Simulate a scene; save a frame every 1/fps simulated seconds "
                    "(DIR/frames/frame_NNNNN.npz) and write a video.")
    run.add_argument("scene", metavar="SCENE",
                     help=f"a .toml/.json scene file, or a bundled scene name ({names})")
    run.add_argument("--until", type=non_negative_float, metavar="T",
                     help="simulated time to stop at, s (default: the scene's end_time)")
    run.add_argument("--out", metavar="DIR", help="output folder (default: out/<scene>)")
    video = run.add_mutually_exclusive_group()
    video.add_argument("--video", metavar="PATH",
                       help="video file, .gif or .mp4 (default: DIR/<scene>.gif); "
                            ".mp4 needs pip install 'sph-gym[video]'")
    video.add_argument("--no-video", action="store_true",
                       help="write the .npz frames only, no rendering and no video")
    run.add_argument("--color-by", choices=COLOR_BY,
                     help="particle colour (default: the scene's output.color_by)")
    run.add_argument("--fps", type=positive_float_at_most(MAX_FPS), metavar="F",
                     help="frames per simulated second, at most "
                          f"{MAX_FPS:g} (default: the scene's output.fps)")
    run.add_argument("--spacing", type=positive_float, metavar="DX",
                     help="particle spacing, m (default: the scene's spacing)")
    run.add_argument("--solver", choices=SOLVERS,
                     help="pressure solver (default: the scene's solver.method)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")

    for name, module in DELEGATED.items():
        sub.add_parser(name, add_help=False,
                       help=f"run {module}.main with the remaining arguments "
                            f"(see: sph-gym {name} --help)")
    return parser


# ---------------------------------------------------------------------------------- run


def _video_path(args, out_dir: Path, name: str) -> Path | None:
    if args.no_video:
        return None
    path = Path(args.video) if args.video else out_dir / f"{name}.gif"
    if path.is_dir():
        raise UsageError(f"--video {str(path)!r} is a folder: name a .gif or .mp4 file")
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise UsageError(f"--video {str(path)!r}: the suffix must be one of "
                         f"{', '.join(VIDEO_SUFFIXES)}")
    if path.suffix.lower() == ".mp4":
        try:
            importlib.import_module("imageio")
            importlib.import_module("imageio_ffmpeg")
        except ImportError:
            raise UsageError('--video .mp4 needs imageio and imageio-ffmpeg: pip install '
                             '"sph-gym[video]" (or write a .gif)') from None
    return path


def _color_range(scene, color_by: str) -> tuple[float, float]:
    """A fixed colour range per quantity, so that colours mean the same in every frame."""
    rho0 = float(scene.fluid.density)
    g = max(float(np.hypot(*scene.gravity)), 1e-6)
    height = max(scene.fluid_height, scene.spacing)
    if color_by == "speed":  # up to the free-fall speed from the top of the fluid
        return 0.0, max(math.sqrt(2.0 * g * height), scene.start_speed, 1e-6)
    if color_by == "pressure":  # up to the hydrostatic pressure at the bottom
        return 0.0, rho0 * g * height
    return 0.98 * rho0, 1.02 * rho0  # density: +-2 % around rest density


class _Recorder:
    """Saves a frame (npz, and an RGB image unless video is off) every 1/fps simulated s."""

    def __init__(self, sim, frames_dir: Path, fps: float, color_by: str, render: bool,
                 name: str):
        self.sim = sim
        self.frames_dir = frames_dir
        self.fps = fps
        self.color_by = color_by
        self.render = render
        self.name = name
        self.images: list[np.ndarray] = []
        self.n_frames = 0
        self.next_index = 0
        self.seconds = 0.0  # wall time spent writing and rendering
        s = sim.scene
        lo, hi = sim.domain
        self.bounds = ((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])))
        self.size = (int(s.output.width), int(s.output.height))
        self.vmin, self.vmax = _color_range(s, color_by)

    def values(self) -> np.ndarray:
        sim = self.sim
        if self.color_by == "speed":
            return np.hypot(sim.velocities[:, 0], sim.velocities[:, 1])
        if self.color_by == "pressure":
            return np.asarray(sim.pressures, dtype=np.float64)
        return np.asarray(sim.densities, dtype=np.float64)

    def __call__(self, sim=None, info=None) -> None:
        """Save a frame if the simulated time reached the next frame time. A step longer
        than 1 / fps passes several frame times: the state after it is saved once, and the
        video shows it at each of them, so that the video keeps the simulated pace."""
        reached = int(math.floor(self.sim.time * self.fps + 1e-9)) + 1  # frame times so far
        if reached <= self.next_index:
            return
        t0 = time.perf_counter()
        self.save(reached - self.next_index)
        self.next_index = reached
        self.seconds += time.perf_counter() - t0

    def save(self, video_frames: int = 1) -> None:
        """One .npz frame of the present state, and ``video_frames`` video frames of it."""
        from .render import render_frame

        sim = self.sim
        np.savez(self.frames_dir / f"frame_{self.n_frames:05d}.npz",
                 positions=sim.positions, velocities=sim.velocities, densities=sim.densities,
                 pressures=sim.pressures, time=np.float64(sim.time),
                 step=np.int64(sim.step_count))
        self.n_frames += 1
        if self.render:
            text = (f"{self.name}  t = {sim.time:.2f} s\n"
                    f"{self.color_by} {self.vmin:.4g}..{self.vmax:.4g} {_UNIT[self.color_by]}")
            image = render_frame(
                sim.positions, self.values(), bounds=self.bounds, size=self.size,
                spacing=sim.scene.spacing, vmin=self.vmin, vmax=self.vmax,
                cmap=_CMAP[self.color_by], boundary_positions=sim.boundary_positions,
                polygons=sim.solid_outlines, text=text)
            self.images.extend([image] * video_frames)


def _setup(args):
    """Everything that can fail on bad input, before simulating: returns the pieces."""
    from .simulation import Simulation

    scene, name = load_scene(args.scene)
    if args.spacing is not None:
        scene.spacing = args.spacing
    if args.solver is not None:
        scene.solver.method = args.solver
    if args.fps is not None:
        scene.output.fps = args.fps
    if args.color_by is not None:
        scene.output.color_by = args.color_by
    scene.validate()
    until = float(scene.end_time if args.until is None else args.until)
    out_dir = Path(args.out) if args.out else Path("out") / name
    video = _video_path(args, out_dir, name)
    sim = Simulation(scene)
    frames_dir = out_dir / "frames"
    try:
        frames_dir.mkdir(parents=True, exist_ok=True)
        if video is not None:
            video.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create the output folder: {e}") from None
    for old in frames_dir.glob("frame_*.npz"):  # frames of an earlier run
        old.unlink()
    return scene, name, sim, until, frames_dir, video


def _summary(sim, infos, step_seconds, name, until, wall, rec, frames_dir, video,
             status: str) -> str:
    steps = len(infos)
    sim_time = sim.time
    step_wall = float(sum(step_seconds))
    lines = [f"{name}: {status}",
             f"  particles        {sim.n_fluid} fluid, {sim.n_boundary} boundary "
             f"(spacing {sim.scene.spacing:g} m, {sim.scene.solver.method})",
             f"  steps            {steps}",
             f"  simulated time   {sim_time:.4g} s (of {until:g} s)",
             f"  wall time        {wall:.3g} s ({step_wall:.3g} s stepping, "
             f"{rec.seconds:.3g} s writing frames)"]
    if steps:
        dts = np.array([i.dt for i in infos])
        # the first step loads (or compiles) the Numba kernels: leave it out of the rates
        # when there are other steps
        skip = 1 if steps > 1 else 0
        rate_wall = float(sum(step_seconds[skip:]))
        rate_time = float(dts[skip:].sum())
        note = f" (steps after the first, which took {1e3 * step_seconds[0]:.3g} ms)" \
            if skip else ""
        lines += [
            f"  wall / simulated {rate_wall / max(rate_time, 1e-300):.3g} s per simulated s"
            + note,
            f"  per step         {1e3 * rate_wall / (steps - skip):.3g} ms",
            f"  mean dt          {1e3 * float(dts.mean()):.3g} ms",
            f"  iterations       {np.mean([i.pressure_iterations for i in infos]):.3g} "
            f"pressure, {np.mean([i.divergence_iterations for i in infos]):.3g} divergence "
            "(mean per step)",
            f"  density error    {100 * max(i.density_error for i in infos):.3g} % (max over "
            "steps of the mean compression)",
        ]
    lines.append(f"  frames           {rec.n_frames} in {frames_dir}")
    if video is not None:
        lines.append(f"  video            {video} ({len(rec.images)} frames at "
                     f"{rec.fps:g} fps)")
    return "\n".join(lines)


def cmd_run(args) -> int:
    from .scene import SceneError
    from .simulation import SimulationError

    try:
        scene, name, sim, until, frames_dir, video = _setup(args)
    except (UsageError, SceneError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    rec = _Recorder(sim, frames_dir, float(scene.output.fps), scene.output.color_by,
                    render=video is not None, name=name)
    code, status, failure = 0, "done", None
    infos: list = []
    step_seconds: list[float] = []  # wall time of each step, frame writing excluded
    last = [0.0]

    def callback(s, info):
        step_seconds.append(time.perf_counter() - last[0])
        infos.append(info)
        rec(s, info)
        last[0] = time.perf_counter()

    t0 = time.perf_counter()
    try:
        rec()  # the initial state is frame 0
        last[0] = time.perf_counter()
        sim.run(until, callback=callback, progress=not args.quiet)
    except SimulationError as e:
        code, status, failure = 1, "FAILED", str(e)
    except KeyboardInterrupt:
        code, status, failure = 130, "interrupted", "interrupted"
    wall = time.perf_counter() - t0

    if video is not None and rec.images:
        from .render import write_video

        write_video(rec.images, video, fps=float(scene.output.fps))
    print(_summary(sim, infos, step_seconds, name, until, wall, rec, frames_dir,
                   video if rec.images else None, status))
    stale = frames_dir.parent / f"{name}.gif"
    if video is None and stale.is_file():
        print(f"note: {stale} is an earlier run's video (this run wrote none)",
              file=sys.stderr)
    if failure is not None:
        print(f"error: {failure}", file=sys.stderr)
    return code


# ---------------------------------------------------------------------------------- main


def _delegate(command: str, argv: list[str]) -> int:
    module_name = DELEGATED[command]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        if e.name != module_name:
            raise
        print(f"error: the {command} command is not available: {module_name} is not "
              "installed in this version of sph_gym", file=sys.stderr)
        return 2
    try:
        code = module.main(argv)
    except SystemExit as e:  # argparse inside the delegate
        code = e.code
    if code is None:
        return 0
    return code if isinstance(code, int) else 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m sph_gym`` and ``sph-gym``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED:  # everything after the command is theirs
        return _delegate(argv[0], argv[1:])
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, or a usage error argparse has already printed
        return e.code if isinstance(e.code, int) else 2
    if args.command == "run":
        return cmd_run(args)
    return 2  # not reached: argparse only accepts the commands above


if __name__ == "__main__":
    sys.exit(main())
