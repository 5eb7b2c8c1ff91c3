"""RoManNet as a LeafSystem: colour and depth heightmaps in, the three Q maps and the greedy action out."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_manip.models.romannet import PRIMITIVES, BestAction, RoManNet, best_action


class RoManNetPolicy(LeafSystem):
    """Runs a RoManNet (`models.romannet`) on a heightmap and acts greedily, so a diagram can act
    without the gymnasium env.

    Input ports (``Value[object]`` numpy arrays, as HeightmapSystem gives them):
      - ``color_heightmap``: H×W×3 uint8; ``depth_heightmap``: H×W heights in metres.
      - ``candidates`` (optional): 3×H×W bool (PRIMITIVES order), the actions allowed, e.g.
        `rl.candidates.candidate_mask`; unconnected, every action is.
      - ``prev_q`` (PAC-RoManNet only, optional): H×W, the previous action's Q map; unconnected,
        zeros (an episode's start).

    Output ports: ``push_q``, ``pick_q``, ``place_q`` (H×W float32, read-only: each pixel's Q at
    its best angle) and ``action`` (`BestAction`: primitive, row, col, θ in radians, Q). The nets
    run in one cache entry that depends only on the inputs: once per new heightmap, when an
    output is evaluated, never on simulator steps alone.
    """

    def __init__(self, model: RoManNet):
        super().__init__()
        if not isinstance(model, RoManNet):
            raise TypeError(f"RoManNetPolicy expects a RoManNet, got {type(model).__name__}")
        self.model = model
        self._color = self.DeclareAbstractInputPort("color_heightmap", Value[object]())
        self._depth = self.DeclareAbstractInputPort("depth_heightmap", Value[object]())
        self._candidates = self.DeclareAbstractInputPort("candidates", Value[object]())
        inputs = [self._color, self._depth, self._candidates]
        self._prev_q = None
        if model.pac:
            self._prev_q = self.DeclareAbstractInputPort("prev_q", Value[object]())
            inputs.append(self._prev_q)

        size = model.input_size
        empty = ({p: np.zeros((size, size), np.float32) for p in PRIMITIVES}, BestAction("push", 0, 0, 0.0, 0.0))
        self._result = self.DeclareCacheEntry(
            "Q maps and greedy action",
            ValueProducer(allocate=lambda: Value[object](empty), calc=self._calc_result),
            {port.ticket() for port in inputs},
        )
        for primitive in PRIMITIVES:
            self.DeclareAbstractOutputPort(
                f"{primitive}_q", alloc=lambda p=primitive: Value[object](empty[0][p]),
                calc=lambda context, output, p=primitive: output.set_value(self._result.Eval(context)[0][p]),
                prerequisites_of_calc={self._result.ticket()})
        self.DeclareAbstractOutputPort(
            "action", alloc=lambda: Value[object](empty[1]),
            calc=lambda context, output: output.set_value(self._result.Eval(context)[1]),
            prerequisites_of_calc={self._result.ticket()})

    def _optional(self, port, context):
        return port.Eval(context) if port is not None and port.HasValue(context) else None

    def _calc_result(self, context, value) -> None:
        """The three nets' Q maps and their masked argmax of the current inputs into the cache entry."""
        outputs = self.model.predict(self._color.Eval(context), self._depth.Eval(context),
                                     self._optional(self._prev_q, context))
        action = best_action(outputs, self._optional(self._candidates, context))
        q_maps = {}
        for primitive, maps in outputs.items():
            q_maps[primitive] = maps.value[0, 0].cpu().numpy()
            q_maps[primitive].flags.writeable = False
        value.set_value((q_maps, action))
