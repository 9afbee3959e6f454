"""The command line's input checks: bounded numbers (argparse types whose
errors argparse prefixes with the flag), output paths checked before any
work, and a status line on a terminal for long work."""

import argparse
import contextlib
import math
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from ballbot_drake.simulation import Scenario

#: The sane range of every bounded option: (low, high, low open, high
#: open), in the option's unit (the scenario fields' from Scenario.RANGES).
RANGES = {
    "target": (*Scenario.RANGES["target_x"], False, False),     # m
    "tf": (0.0, 1000.0, True, False),                 # s
    "max_torque": (0.0, 1e5, True, False),            # N m
    "max_lean_deg": (*Scenario.RANGES["max_lean_deg"], True, True),
    "settle": (*Scenario.RANGES["settle_s"], True, False),      # s
    "max_step": (1e-6, 10.0, False, False),           # s
    "accuracy": (0.0, 1.0, True, False),
    "fall_limit_deg": (0.0, 90.0, True, False),       # deg
    "goal_tolerance": (0.0, 1000.0, True, False),     # m
    "speed_tolerance": (0.0, 100.0, True, False),     # m/s
    "sample_timeout": (0.0, 86400.0, True, False),    # s
    "connect_timeout": (0.0, 600.0, True, False),     # s
    "floor_friction": (0.0, 10.0, True, False),       # ball-floor mu
    "initial_lean_deg": (-30.0, 30.0, False, False),  # deg
}


class CommandError(Exception):
    """A user error: printed as one line, exit code 2."""


def _interval(lo, hi, lo_open, hi_open):
    return (f"{'(' if lo_open else '['}{lo:g}, {hi:g}"
            f"{')' if hi_open else ']'}")


def bounded(name):
    """An argparse type: a finite number in RANGES[name]."""
    lo, hi, lo_open, hi_open = RANGES[name]

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not a number: {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if value < lo or value > hi or (lo_open and value == lo) or (
                hi_open and value == hi):
            raise argparse.ArgumentTypeError(
                f"must be in {_interval(lo, hi, lo_open, hi_open)}, got "
                f"{text!r}")
        return value
    parse.__name__ = name  # argparse names the type in its messages
    return parse


#: simulate's --torque-limit none: the paper's unlimited drive
#: (ClosedLoopConfig.torque_limit None).
UNLIMITED_TORQUE = "none"


def torque_limit(text):
    """An argparse type: a motor torque limit, N m, in RANGES["max_torque"],
    or "none" (UNLIMITED_TORQUE)."""
    if text.strip().lower() == UNLIMITED_TORQUE:
        return UNLIMITED_TORQUE
    try:
        return bounded("max_torque")(text)
    except argparse.ArgumentTypeError as e:
        raise argparse.ArgumentTypeError(f"{e} (or 'none')") from None


def integer(lo, hi=None):
    """An argparse type: an integer >= lo (and <= hi)."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not an integer: {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {text!r}")
        if hi is not None and value > hi:
            raise argparse.ArgumentTypeError(f"must be <= {hi}, got {text!r}")
        return value
    parse.__name__ = "integer"
    return parse


def _writable_directory(flag, directory):
    """CommandError unless ``directory`` exists as a writable directory
    or could be created (its nearest existing ancestor is one)."""
    path = Path(directory).absolute()
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise CommandError(f"{flag}: {probe} is not a directory")
    try:  # os.access says yes to root even where nothing can be created
        handle, name = tempfile.mkstemp(dir=probe, prefix=".probe-")
    except OSError as e:
        raise CommandError(f"{flag}: cannot write in {probe}: "
                           f"{e.strerror}") from e
    os.close(handle)
    os.unlink(name)


def check_output_file(flag, filename):
    """CommandError unless ``filename`` can be written (not a directory,
    its directory creatable and writable)."""
    if filename is None:
        return
    path = Path(filename)
    if not str(filename).strip():
        raise CommandError(f"{flag}: the file name is empty")
    if path.is_dir() or str(filename).endswith(os.sep):
        raise CommandError(f"{flag}: {filename} is a directory; give a "
                           f"file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise CommandError(f"{flag}: cannot write {filename}")
    _writable_directory(flag, path.parent)


def check_output_directory(flag, directory):
    """CommandError unless ``directory`` is or can be made a writable
    directory."""
    if directory is None:
        return
    if not str(directory).strip():
        raise CommandError(f"{flag}: the directory name is empty")
    _writable_directory(flag, directory)


@contextlib.contextmanager
def status(text, enabled=True, stream=None):
    """A status line with the elapsed seconds on stderr while the block
    runs, only when ``enabled`` and the stream is a terminal."""
    stream = sys.stderr if stream is None else stream
    if not (enabled and stream.isatty()):
        yield
        return
    done = threading.Event()
    start = time.perf_counter()

    def show():
        while not done.wait(0.5):
            stream.write(f"\r{text}... {time.perf_counter() - start:.0f} s")
            stream.flush()
    thread = threading.Thread(target=show, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        stream.write("\r\033[K")
        stream.flush()


@contextlib.contextmanager
def quiet_stdout():
    """Solver chatter written straight to file descriptor 1 (SNOPT's
    "XXX Singular basis") goes to /dev/null while the block runs; the
    command prints its own output afterwards."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
