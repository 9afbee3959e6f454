"""The command line's input checks: bounded numbers (argparse types of
the range table, model.ranges, whose errors argparse prefixes with the
flag), output paths checked before any work (the --save and --log-period
flags simulate and navigate share), and solver chatter silenced."""

import argparse
import contextlib
import os
import sys
import tempfile
from pathlib import Path

from ballbot_drake.model.ranges import number

#: The range-table entry (model.ranges.RANGES) of each bounded option.
OPTION_RANGES = {
    "target": "Scenario.target_x_m", "max_lean_deg": "Scenario.max_lean_deg",
    "settle": "Scenario.settle_s",
    "floor_friction": "MultibodyParameters.floor_friction",
    "log_period": "ClosedLoopConfig.log_period_s",
    **{name: f"simulate.{name}"
       for name in ("max_step", "accuracy", "fall_limit_deg")}}


class CommandError(Exception):
    """A user error: printed as one line, exit code 2."""


def bounded(name):
    """An argparse type: a finite number in the range-table entry of the
    option ``name`` (OPTION_RANGES, else "--name" with dashes)."""
    return number(OPTION_RANGES.get(name, "--" + name.replace("_", "-")))


#: simulate's --torque-limit none: the paper's unlimited drive
#: (ClosedLoopConfig.torque_limit_Nm None).
UNLIMITED_TORQUE = "none"


def torque_limit(text):
    """An argparse type: a motor torque limit, N m, in the range of
    --max-torque, or "none" (UNLIMITED_TORQUE)."""
    if text.strip().lower() == UNLIMITED_TORQUE:
        return UNLIMITED_TORQUE
    try:
        return bounded("max_torque")(text)
    except argparse.ArgumentTypeError as e:
        raise argparse.ArgumentTypeError(f"{e} (or 'none')") from None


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


def add_run_file_flags(parser):
    """--log-period and --save, which simulate and navigate share."""
    parser.add_argument("--log-period", type=bounded("log_period"),
                        help="log the run every S s, in [0, 10] (default: "
                        "at every integrator step)", metavar="S")
    parser.add_argument("--save", metavar="FILE", help="save the run's "
                        "time series, config and metrics as FILE.npz or "
                        "FILE.csv (docs/runs.md; default none)")


def check_save(flag, filename):
    """CommandError unless ``filename`` is a writable .npz or .csv."""
    from ballbot_drake.simulation.runs import run_format
    check_output_file(flag, filename)
    if filename is not None:
        try:
            run_format(filename)
        except ValueError as e:
            raise CommandError(f"{flag}: {e}") from e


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
