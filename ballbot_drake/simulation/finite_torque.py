"""FiniteTorque: the pass-through between a user's controller and the
plant that names a torque that is not finite."""

import numpy as np

from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem


@TemplateSystem.define("FiniteTorque_")
def FiniteTorque_(T):

    class Impl(LeafSystem_[T]):
        """Passes a user's controller torque (N m, ``size`` rows) through
        unchanged; on float, a ValueError naming the controller and the
        time when it is not finite, before an integrator sees it (a NaN
        torque makes Drake's implicit integrators recurse until the stack
        overflows).

        .. pydrake_system::

            name: FiniteTorque
            input_ports:
            - torque_in
            output_ports:
            - torque
        """

        def _construct(self, size=1, controller="controller",
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._size, self._controller = size, controller
            self._in = self.DeclareVectorInputPort("torque_in", size)
            self.DeclareVectorOutputPort("torque", size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._size, other._controller,
                            converter=converter)

        def _calc(self, context, output):
            value = self._in.Eval(context)
            if T is float and not np.all(np.isfinite(value)):
                raise ValueError(
                    f"{self._controller}'s torque output is "
                    f"{np.asarray(value).tolist()} at t = "
                    f"{context.get_time():.6g} s; a controller must output "
                    f"finite torques")
            output.SetFromVector(value)

    return Impl


FiniteTorque = FiniteTorque_[None]
