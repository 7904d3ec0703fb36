"""argparse types of the command-line tools (``python -m sph_gym run``, the benchmarks):
each refuses a bad value with a message that argparse prefixes with the option's name."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity; ``os.cpu_count`` where that
    is not known)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def check_threads(ap: argparse.ArgumentParser, threads: int) -> None:
    """``ap.error`` for a ``--threads`` above :func:`usable_cores`: more threads than cores
    time the scheduler, not the code."""
    if threads > usable_cores():
        ap.error(f"--threads must be in 1..{usable_cores()} (the cores this process may "
                 f"use), got {threads}")


def int_at_least(lo: int):
    """argparse type: an integer of at least ``lo``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"must be at least {lo}, got {value}")
        return value

    parse.__name__ = f"integer >= {lo}"
    return parse


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = _finite(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = _finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0, got {text!r}")
    return value


def writable_file(text: str) -> str:
    """argparse type: a file path whose folder exists and is writable."""
    path = Path(text)
    folder = path.parent
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; give a file path")
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: its folder {str(folder)!r} does not "
                                         "exist or is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: its folder {str(folder)!r} is not "
                                         "writable")
    return text


def positive_float_at_most(most: float):
    """argparse type: a finite number > 0 and at most ``most``."""
    def parse(text: str) -> float:
        value = positive_float(text)
        if value > most:
            raise argparse.ArgumentTypeError(f"must be at most {most:g}, got {text!r}")
        return value

    parse.__name__ = f"number in (0, {most:g}]"
    return parse
