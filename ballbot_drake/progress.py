"""Progress of long work on stderr, drawn by tqdm: a bar or a status line
on a terminal, a plain line every PERIOD_S seconds on anything else (a
log file, a pipe, CI; work shorter than that prints nothing there),
nothing while quiet.

    with progress.bar(20, "samples") as bar:   # N items
        for item in items:
            ...
            bar.update(1)
    with progress.status("planning the corridor"):  # unknown length
        ...

``quiet()`` (the CLI's --quiet and --json) silences both.
"""

import contextlib
import re
import sys
import threading

from tqdm import tqdm

#: Off a terminal, a progress line at most this often (s).
PERIOD_S = 5.0
#: On a terminal, the bar or status line redrawn this often (s).
TERMINAL_PERIOD_S = 0.5

_silenced = threading.Event()


@contextlib.contextmanager
def quiet(enabled=True):
    """No progress while the block runs (when ``enabled``)."""
    was = _silenced.is_set()
    if enabled:
        _silenced.set()
    try:
        yield
    finally:
        if not was:
            _silenced.clear()


def set_quiet(enabled=True):
    """No progress from now on (``enabled``), or progress again."""
    (_silenced.set if enabled else _silenced.clear)()


class _Lines:
    """A file for tqdm off a terminal: each redraw ("\\r" + text) becomes
    one plain line."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        for line in re.split(r"[\r\n]", text):
            if line.strip():
                self._stream.write(line.rstrip() + "\n")

    def flush(self):
        self._stream.flush()


def _terminal(stream):
    return hasattr(stream, "isatty") and stream.isatty()


def _period(stream, period_s):
    """The redraw period: TERMINAL_PERIOD_S on a terminal, else
    ``period_s`` (default PERIOD_S)."""
    if _terminal(stream):
        return TERMINAL_PERIOD_S
    return PERIOD_S if period_s is None else period_s


def _tqdm(stream, period_s, **options):
    tty = _terminal(stream)
    period = _period(stream, period_s)
    return tqdm(file=stream if tty else _Lines(stream),
                disable=_silenced.is_set(), dynamic_ncols=tty,
                mininterval=period, maxinterval=max(period, PERIOD_S),
                delay=0 if tty else period, **options)


def bar(total, text, *, unit="it", stream=None, period_s=None):
    """A tqdm bar of ``total`` items (or seconds: unit="s"; None: not yet
    known) on stderr (or ``stream``; off a terminal a line at most every
    ``period_s``, default PERIOD_S); use it as a context manager, advance
    it with update(n).  Quiet: a disabled bar that prints nothing."""
    stream = sys.stderr if stream is None else stream
    return _tqdm(stream, period_s, total=total, desc=text, unit=unit,
                 unit_scale=unit == "s", leave=True)


def counted(bar):
    """A callback ``(done, total=None)`` moving ``bar`` to ``done`` (and
    its total to ``total`` when given): ordered_map's progress,
    simulate's (simulated time, end time)."""
    def update(done, total=None):
        if total is not None and bar.total != total:
            bar.total = total
        bar.update(done - bar.n)
    return update


class status:
    """A context manager: while the block runs, "text: elapsed" on stderr
    (or ``stream``), redrawn by a daemon thread, cleared when it ends.
    Off a terminal the line is printed every ``period_s`` (default
    PERIOD_S).  ``describe(text)`` names the stage the work is in;
    ``counter(text, unit)`` gives a callback ``(done,
    total)`` that, once the length of the work is known, replaces the
    line with a bar."""

    def __init__(self, text, *, stream=None, period_s=None):
        self._stream = sys.stderr if stream is None else stream
        self._period = period_s
        self._text, self._bar = text, None
        self._line, self._thread = None, None
        self._done = threading.Event()

    def __enter__(self):
        self._line = _tqdm(self._stream, self._period, total=None,
                           desc=self._text, leave=False,
                           bar_format="{desc}: {elapsed} elapsed")
        if not self._line.disable:
            self._thread = threading.Thread(
                target=self._redraw, daemon=True,
                args=(_period(self._stream, self._period),))
            self._thread.start()
        return self

    def _redraw(self, period):
        while not self._done.wait(period):
            self._line.refresh()

    def _stop_line(self):
        self._done.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self._line.close()

    def describe(self, text):
        """From now on the line reads "<its text>: ``text``: elapsed" (a
        stage of the work)."""
        if self._bar is None:
            self._line.set_description_str(f"{self._text}: {text}",
                                           refresh=False)

    def counter(self, text, *, unit="it"):
        """A callback ``(done, total)``: at its first call the status
        line ends and a bar of ``total`` starts."""
        def update(done, total=None):
            if self._bar is None:
                self._stop_line()
                self._bar = bar(total, text, unit=unit,
                                stream=self._stream,
                                period_s=self._period)
            counted(self._bar)(done, total)
        return update

    def __exit__(self, *exc):
        self._stop_line()
        if self._bar is not None:
            self._bar.close()
        return False
