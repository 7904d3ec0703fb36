"""Shared fixtures."""

from __future__ import annotations

import numba
import pytest

TINY_SCENE = """\
spacing = 0.05
end_time = 1.0

[tank]
lo = [0.0, 0.0]
hi = [0.6, 0.6]

[[fluid_block]]
lo = [0.0, 0.0]
hi = [0.3, 0.4]

[[solid]]
shape = "circle"
center = [0.45, 0.1]
radius = 0.08

[output]
fps = 100.0
width = 96
height = 96
"""


@pytest.fixture
def tiny(tmp_path):
    """A tiny scene file (48 fluid particles, a circle), ``tiny.toml``: for the command
    line's tests."""
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SCENE)
    return path


@pytest.fixture(scope="module")
def one_thread():
    """One Numba thread for a module's tests (``pytest.mark.usefixtures("one_thread")``):
    tiny scenes run fastest on one thread, and do not stall on a busy machine."""
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)
