"""What every controller Diagram of this package shares: it is built
into itself from a DiagramBuilder, is named, keeps its ControllerGains,
and measures the plant through an input port "state" ([theta, phi,
thetadot, phidot], rad and rad/s)."""

from pydrake.systems.framework import Diagram

from ballbot_drake.control.gains import ControllerGains, as_gains


class ControllerDiagram(Diagram):
    """A Diagram subclass's common part: call ``finish`` at the end of
    ``__init__`` (after ``Diagram.__init__(self)`` and the building)."""

    def finish(self, builder, name, gains):
        """Builds builder into self, names it and keeps gains (None: the
        defaults; a TypeError for anything not ControllerGains)."""
        builder.BuildInto(self)
        self.set_name(name)
        self._gains = as_gains(gains)

    @property
    def gains(self) -> ControllerGains:
        """The gains the controller was built with."""
        return self._gains

    def get_state_input_port(self):
        return self.GetInputPort("state")
