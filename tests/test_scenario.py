"""Scenario files: presets load, malformed files fail naming file, field and expectation."""

import pytest

from drake_manip.scenario import (
    Scenario, ScenarioError, load_scenario, parse_scenario, preset_names, with_plant_settings,
)

PRESETS = ("grasping_cell", "rl_cell", "suction_cell", "baxter_bench")


def test_all_four_presets_ship_and_load():
    assert set(PRESETS) <= set(preset_names())
    for name in PRESETS:
        s = load_scenario(name)
        assert isinstance(s, Scenario) and s.name == name


def test_preset_values_follow_the_dissertation_setups():
    assert load_scenario("grasping_cell").end_effector.stroke == pytest.approx(0.140)
    rl = load_scenario("rl_cell")
    assert rl.end_effector.stroke == pytest.approx(0.110)
    assert (rl.camera.width, rl.camera.height) == (640, 480)
    assert rl.camera.fx == pytest.approx(618.6)
    side = [hi - lo for lo, hi in zip(rl.workspace.bounds_min, rl.workspace.bounds_max)]
    assert side == pytest.approx([0.448, 0.448])
    suction = load_scenario("suction_cell")
    assert suction.arm.model == "ur10" and suction.end_effector.type == "suction"
    assert len(suction.workspace.bins) == 2
    assert load_scenario("baxter_bench").arm.model == "baxter"


@pytest.mark.parametrize(
    "text, fragments",
    [
        ("arm: {model: kuka}", ["arm.model", "one of", "kuka"]),
        ("camera: {fx: fast}", ["camera.fx", "expected a number", "fast"]),
        ("camera: {position: [1, 2]}", ["camera.position", "3 numbers"]),
        ("workspace: {bins: [{inner_size: [0.3, x, 0.1]}]}", ["workspace.bins[0].inner_size[1]", "number"]),
        ("objects: {cout: 3}", ["objects.cout", "unknown", "count"]),
        ("objects: {set: marbles}", ["objects.set", "toy_blocks"]),
        ("plant: {time_step: 0.5}", ["plant.time_step"]),
        ("plant: {contact_surface_representation: quad}", ["plant.contact_surface_representation", "polygon"]),
        ("end_effector: {stroke: -1}", ["end_effector.stroke", "positive"]),
        ("end_effector: {pick_depth: 0.07, finger_length: 0.06}", ["end_effector.pick_depth", "finger_length"]),
        ("end_effector: {pad_modulus: -1.0}", ["end_effector.pad_modulus", "rigid"]),
        ("end_effector: {coupled_fingers: true}\nplant: {contact_approximation: tamsi}",
         ["end_effector.coupled_fingers", "tamsi", "SAP"]),
        ("arm: [ur5e]", ["arm", "mapping"]),
        ("camera: {depth_range: [2.0, 1.0]}", ["camera.depth_range", "near < far"]),
    ],
)
def test_malformed_scenarios_name_file_field_and_expectation(text, fragments):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="bad.yaml")
    message = str(info.value)
    assert "bad.yaml" in message
    for fragment in fragments:
        assert fragment in message


def test_bad_yaml_syntax_and_missing_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("arm: {model: ur5e\n")
    with pytest.raises(ScenarioError, match="broken.yaml.*not valid YAML"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "missing.yaml")
    with pytest.raises(ScenarioError, match="presets"):
        load_scenario("no_such_preset")


def test_grasping_cells_have_compliant_finger_pads_and_the_rl_cell_rigid_ones():
    assert load_scenario("grasping_cell").end_effector.pad_modulus == 2.0e6
    assert load_scenario("baxter_bench").end_effector.pad_modulus == 2.0e6
    assert load_scenario("rl_cell").end_effector.pad_modulus == 0.0


def test_plant_settings_overridden_from_strings_leave_the_original_and_are_checked():
    cell = load_scenario("grasping_cell")
    sap = with_plant_settings(cell, ["contact_approximation=sap", "time_step=0.004"])
    assert (sap.plant.contact_approximation, sap.plant.time_step) == ("sap", 0.004)
    assert (cell.plant.contact_approximation, cell.plant.time_step) == ("lagged", 0.008)
    for items, fragment in [(["time_step=0.1"], "plant.time_step"), (["time_step=fast"], "expected a float"),
                            (["contact=sap"], "FIELD one of"), (["contact_approximation=rigid"], "plant.contact_approximation")]:
        with pytest.raises(ScenarioError, match=fragment):
            with_plant_settings(cell, items)
