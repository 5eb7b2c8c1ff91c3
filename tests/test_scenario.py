"""Scenario files: presets load, malformed files fail naming file, field and expectation."""

import pytest

from drake_manip.scenario import (
    Scenario, ScenarioError, load_scenario, parse_scenario, preset_names, with_plant_settings,
)

PRESETS = ("grasping_cell", "rl_cell", "suction_cell", "baxter_bench", "ravens_cell",
           "ravens_spatula_cell")


def test_all_presets_ship_and_load():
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
        # values Drake would otherwise fail on far from the field
        ("end_effector: {stroke: .inf}", ["end_effector.stroke", "finite", "inf"]),
        ("workspace: {table_height: .nan}", ["workspace.table_height", "finite", "nan"]),
        ("workspace: {table_size: [-1.0, 1.6]}", ["workspace.table_size", "positive sizes"]),
        ("arm: {initial_q: [0.0, -1.5, 1.9, -1.8]}", ["arm.initial_q", "6 joint angles", "ur5e"]),
        ("arm: {model: baxter, initial_q: [0, 0, 0, 0, 0, 0]}", ["arm.initial_q", "7 joint angles", "baxter"]),
        ("arm: {keyframe_seed: [0.0, -1.5, 1.9]}", ["arm.keyframe_seed", "6 joint angles", "ur5e"]),
        ("arm: {initial_q: [0.0, -1.5, .nan, -1.8, -1.6, 1.3]}", ["arm.initial_q[2]", "finite", "nan"]),
        ("workspace: {bins: [{inner_size: [0.3, .inf, 0.1]}]}", ["workspace.bins[0].inner_size[1]", "finite"]),
        ("end_effector:\n  stroke: 0.1\n  finger_length: 0.05\n  stroke: 0.2", ["stroke", "given twice", "line 2"]),
    ],
)
def test_malformed_scenarios_name_file_field_and_expectation(text, fragments):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="bad.yaml")
    message = str(info.value)
    assert "bad.yaml" in message
    for fragment in fragments:
        assert fragment in message


def test_exponents_without_a_dot_read_as_numbers_as_drake_reads_them():
    s = parse_scenario("end_effector: {stroke: 11e-2}\ncamera: {fx: 6e2, fy: 6.186E+2}")
    assert (s.end_effector.stroke, s.camera.fx, s.camera.fy) == (pytest.approx(0.11), 600.0, pytest.approx(618.6))
    with pytest.raises(ScenarioError, match="objects.count.*expected int"):  # still no float for an int field
        parse_scenario("objects: {count: 1e1}")


def test_workspace_capacity_counts_objects_side_by_side():
    assert load_scenario("grasping_cell").workspace.capacity() == 64  # 0.4 m square, 5 cm per object
    assert load_scenario("rl_cell").workspace.capacity() == 80  # 0.448 m square


def test_programmatic_scenarios_are_checked_for_finite_values_too():
    cell = load_scenario("grasping_cell")
    with pytest.raises(ScenarioError, match="plant.time_step.*finite"):
        with_plant_settings(cell, ["time_step=nan"])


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
