"""One surface for every command: progress on stderr (a bar on a
terminal, plain periodic lines elsewhere, nothing when quiet)."""

import io
import time

import pytest

from ballbot_drake import progress
from ballbot_drake.cli import main


class _Stream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self._tty = tty

    def isatty(self):
        return self._tty


def test_status_prints_periodic_plain_lines_off_a_terminal():
    stream = _Stream(False)
    with progress.status("planning", stream=stream, period_s=0.05):
        time.sleep(0.3)
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 3 and set(lines) == {"planning: 00:00 elapsed"}
    assert "\r" not in stream.getvalue()
    length = len(stream.getvalue())
    time.sleep(0.15)
    assert len(stream.getvalue()) == length  # the thread has stopped


def test_status_on_a_terminal_is_one_redrawn_line():
    stream = _Stream(True)
    with progress.status("planning", stream=stream):
        time.sleep(0.6)
    assert "\rplanning: 00:00 elapsed" in stream.getvalue()
    assert "\n" not in stream.getvalue()


def test_bar_off_a_terminal_is_plain_lines_and_quiet_is_nothing():
    stream = _Stream(False)
    with progress.bar(4, "samples", stream=stream, period_s=0.01) as bar:
        update = progress.counted(bar)
        for done in range(1, 5):
            time.sleep(0.02)
            update(done, 4)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("samples:  25%") and "4/4" in lines[-1]
    assert "\r" not in stream.getvalue()
    stream = _Stream(False)
    with progress.quiet():
        with progress.status("planning", stream=stream) as line:
            line.counter("simulating", unit="s")(1.0, 2.0)
        with progress.bar(4, "samples", stream=stream) as bar:
            bar.update(4)
    assert stream.getvalue() == ""


def test_status_turns_into_a_bar_once_the_length_is_known():
    stream = _Stream(False)
    with progress.status("planning", stream=stream, period_s=0.01) as line:
        time.sleep(0.03)
        update = line.counter("simulating", unit="s")
        for t in (0.5, 1.0, 2.0):
            time.sleep(0.02)
            update(t, 2.0)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "planning: 00:00 elapsed"
    assert lines[-1].startswith("simulating: 100%")


@pytest.mark.parametrize("quiet", [False, True])
def test_plan_command_progress_off_a_terminal(capsys, monkeypatch, quiet):
    monkeypatch.setattr(progress, "PERIOD_S", 1e-3)
    code = main(["plan", "--x", "0.5"] + (["--quiet"] if quiet else []))
    err = capsys.readouterr().err
    assert code == 0
    assert ("planning (snopt): " in err) != quiet
    assert "\r" not in err
