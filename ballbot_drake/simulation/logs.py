"""The closed loop's signal loggers (build_closed_loop's Logs): one
LogVectorOutput per signal, or (MuxedLogs) one per plane for all its
signals, read back by rows."""

from pydrake.systems.primitives import LogVectorOutput, Multiplexer


def _log_vector_output(port, builder, period):
    """A VectorLogSink of ``port``: every step (period 0) or periodic."""
    if period:
        return LogVectorOutput(port, builder, publish_period=period)
    return LogVectorOutput(port, builder)


class Logs:
    """The loggers of one plane, by name ("log_<name>_<plane>"); period 0
    logs every integrator step.  With ``enabled`` False nothing is logged
    and ``ports`` keeps each signal's port (replayed by simulate)."""

    def __init__(self, builder, plane, period, enabled=True):
        self._builder, self._plane, self._period = builder, plane, period
        self._enabled = enabled
        self.loggers, self.ports = {}, {}

    def add(self, name, port):
        if not self._enabled:
            self.ports[name] = port
            return None
        logger = _log_vector_output(port, self._builder, self._period)
        logger.set_name(f"log_{name}_{self._plane}")
        self.loggers[name] = logger
        return logger


class MuxedLogs(Logs):
    """Logs whose signals share one logger: a Multiplexer of them in the
    order added, logged by "log_<plane>" (one publish per step instead of
    one per signal, for the discrete-time multibody loop, whose steps are
    cheap enough that a dozen loggers cost a sixth of them).  Each
    ``loggers[name]`` is a RowsLogger of it, filled in as signals are
    added; the Multiplexer is wired when the builder builds (finish)."""

    def __init__(self, builder, plane, period, enabled=True):
        super().__init__(builder, plane, period, enabled)
        self._signals, self.logger = [], None

    def add(self, name, port):
        if not self._enabled:
            return super().add(name, port)
        start = sum(p.size() for _, p in self._signals)
        self._signals.append((name, port))
        self.loggers[name] = RowsLogger(self, slice(start,
                                                    start + port.size()))
        return self.loggers[name]

    def finish(self):
        """Wires the Multiplexer and its logger (call once, after every
        add; nothing to do with no signals)."""
        if not self._signals or self.logger is not None:
            return
        mux = self._builder.AddNamedSystem(
            f"logged_signals_{self._plane}",
            Multiplexer([port.size() for _, port in self._signals]))
        for i, (_, port) in enumerate(self._signals):
            self._builder.Connect(port, mux.get_input_port(i))
        self.logger = _log_vector_output(mux.get_output_port(),
                                         self._builder, self._period)
        self.logger.set_name(f"log_{self._plane}")


class RowsLogger:
    """Some rows of a logger, read as a logger of their own:
    FindLog(context) gives a LogData of those rows.  ``source`` is a
    VectorLogSink or a MuxedLogs (whose logger is wired at finish)."""

    def __init__(self, source, rows):
        self._source, self._rows = source, rows

    def FindLog(self, context):
        logger = getattr(self._source, "logger", self._source)
        log = logger.FindLog(context)
        return LogData(log.sample_times(), log.data()[self._rows])


class LogData:
    """A log's sample_times() and data() (as a VectorLog gives them)."""

    def __init__(self, times, data):
        self._times, self._data = times, data

    def sample_times(self):
        return self._times

    def data(self):
        return self._data
