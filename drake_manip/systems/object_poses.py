"""Object poses by name, picked out of the plant's body poses."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem


class ObjectPoses(LeafSystem):
    """`body_poses` (all plant bodies) in, `object_poses` = {object name: X_WO} out."""

    def __init__(self, bodies: dict[str, int]):
        super().__init__()
        self._bodies = dict(bodies)
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareAbstractOutputPort(
            "object_poses", lambda: AbstractValue.Make({"": RigidTransform()}), self._calc)

    def _calc(self, context, output) -> None:
        poses = self.get_input_port(0).Eval(context)
        output.set_value({name: poses[i] for name, i in self._bodies.items()})
