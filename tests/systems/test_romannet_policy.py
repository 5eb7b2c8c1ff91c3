"""RoManNetPolicy: the three Q maps and the greedy action, in a small diagram and in the station."""

from pathlib import Path

import numpy as np
import pytest
import torch
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

import drake_manip
from drake_manip.models.romannet import PRIMITIVES, RoManNet, best_action, load_romannet
from drake_manip.rl.agent import Agent
from drake_manip.rl.candidates import candidate_mask
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
from drake_manip.systems.romannet_policy import RoManNetPolicy

WEIGHTS = Path(drake_manip.__file__).parent / "models" / "pretrained" / "romannet_clutter.safetensors"
SIZE = 16


def _heightmaps(rng):
    return rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8), rng.uniform(0, 0.05, (SIZE, SIZE)).astype(np.float32)


def _policy_diagram(model, color, depth, **sources):
    """Constant heightmaps (and any other inputs by name) wired into a RoManNetPolicy."""
    builder = DiagramBuilder()
    policy = builder.AddNamedSystem("romannet", RoManNetPolicy(model))
    for name, value in {"color_heightmap": color, "depth_heightmap": depth, **sources}.items():
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(value)))
        builder.Connect(source.get_output_port(0), policy.GetInputPort(name))
    for name in (*(f"{p}_q" for p in PRIMITIVES), "action"):
        builder.ExportOutput(policy.GetOutputPort(name), name)
    diagram = builder.Build()
    return diagram, diagram.CreateDefaultContext()


def test_outputs_are_the_models_maps_and_the_masked_argmax():
    torch.manual_seed(0)
    model = RoManNet(4, input_size=SIZE)
    color, depth = _heightmaps(np.random.default_rng(0))
    diagram, context = _policy_diagram(model, color, depth)
    outputs = model.predict(color, depth)
    for p in PRIMITIVES:
        q = diagram.GetOutputPort(f"{p}_q").Eval(context)
        np.testing.assert_array_equal(q, outputs[p].value[0, 0].numpy())
        assert not q.flags.writeable
    action = diagram.GetOutputPort("action").Eval(context)
    assert action == best_action(outputs)
    only_pick = np.zeros((3, SIZE, SIZE), bool)
    only_pick[1, 3, 5] = True
    diagram, context = _policy_diagram(model, color, depth, candidates=only_pick)
    action = diagram.GetOutputPort("action").Eval(context)
    assert (action.primitive, action.row, action.col) == ("pick", 3, 5)


def test_pac_takes_the_previous_q_map():
    torch.manual_seed(1)
    model = RoManNet(4, pac=True, input_size=SIZE)
    color, depth = _heightmaps(np.random.default_rng(1))
    prev_q = np.random.default_rng(2).normal(size=(SIZE, SIZE)).astype(np.float32)
    diagram, context = _policy_diagram(model, color, depth)  # prev_q unconnected: zeros
    np.testing.assert_array_equal(diagram.GetOutputPort("pick_q").Eval(context),
                                  model.predict(color, depth)["pick"].value[0, 0].numpy())
    diagram, context = _policy_diagram(model, color, depth, prev_q=prev_q)
    np.testing.assert_array_equal(diagram.GetOutputPort("pick_q").Eval(context),
                                  model.predict(color, depth, prev_q)["pick"].value[0, 0].numpy())


def test_a_non_romannet_is_refused():
    with pytest.raises(TypeError, match="expects a RoManNet, got Linear"):
        RoManNetPolicy(torch.nn.Linear(1, 1))


def test_the_station_acts_with_the_shipped_weights_on_rendered_heightmaps():
    """A diagram that chooses RoManNet's action from the camera, without the env; the same action
    as the learner's greedy one on the same heightmaps."""
    scenario = load_scenario("rl_cell")
    scenario.objects.set, scenario.objects.count = "toy_blocks", 4
    model = load_romannet(WEIGHTS)
    station = build_station(scenario, with_planner=True, romannet=model)
    simulator = station.create_simulator()
    station.spawn_objects(simulator)
    context = simulator.get_mutable_context()
    color, depth = station.heightmaps(context)
    assert depth.max() > 0.01  # the blocks are seen
    action = station.diagram.GetOutputPort("romannet_action").Eval(context)
    greedy = Agent(model, "cpu").act((color, depth))
    assert (action.primitive, action.row, action.col) == (greedy.primitive, greedy.row, greedy.col)
    assert action.theta == pytest.approx(greedy.theta)
    np.testing.assert_array_equal(station.diagram.GetOutputPort(f"{action.primitive}_q").Eval(context),
                                  greedy.q_map)

    mask = candidate_mask(depth, holding=False, resolution=station.heightmap_workspace().resolution)
    station.diagram.GetInputPort("romannet_candidates").FixValue(context, mask)
    masked = station.diagram.GetOutputPort("romannet_action").Eval(context)
    assert mask[PRIMITIVES.index(masked.primitive), masked.row, masked.col]
    assert masked == best_action(model.predict(color, depth), mask)
