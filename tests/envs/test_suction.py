"""SuctionBinPicking on the suction cell with one object: a pick from the source bin and a place
into the destination bin move it, and the emptied source makes the bins swap roles."""

import numpy as np

from drake_manip.envs import SuctionBinPicking
from drake_manip.envs.base import FREE_HEIGHT
from drake_manip.envs.suction import interior_mask
from drake_manip.success import object_in_bin

PICK, PLACE = 1, 2


def test_pick_from_source_then_place_in_destination_swaps_the_bins():
    env = SuctionBinPicking(1, transfers=1)
    obs, info = env.reset(seed=0)
    assert info["source_bin"] == "source_bin" and info["objects_in_source"] == 1 and info["objects_outside_bins"] == 0
    (name, p_WO), = info["object_positions"].items()
    row, col = (int(v) for v in env.obs_workspace.cell_of(np.asarray(p_WO)))
    assert obs["depth"][row, col] > FREE_HEIGHT

    _, _, terminated, _, info = env.step([PICK, row, col, 0])
    assert info["planner_status"] == "done", info["planner_message"]
    assert info["success"] and info["objects_held"] == [name] and info["progress"] == 1.0
    assert not terminated

    obs, reward, terminated, truncated, info = env.step([PLACE, 112, 112, 0])
    assert info["planner_status"] == "done", info["planner_message"]
    destination = env.bins[1]
    assert np.allclose(info["p_W"][:2], destination.center_xy, atol=0.005)
    assert object_in_bin(info["object_positions"][name], destination, env.station.scenario.workspace.table_height)
    assert info["success"] and reward == 1.0
    assert info["bins_swapped"] and info["swaps"] == 1 and info["source_bin"] == destination.name
    assert info["objects_in_source"] == 1 and info["objects_in_destination"] == 0
    floor = interior_mask(env.bin_workspaces[1], destination)
    assert np.count_nonzero(obs["depth"][floor] > FREE_HEIGHT) > 50  # seen in the new source
    assert terminated and not truncated and info["done_reason"] == "task_done"
    env.close()


def test_an_object_on_the_table_between_the_bins_is_counted_outside_them_and_left_out():
    from pydrake.math import RigidTransform

    env = SuctionBinPicking(1, transfers=1)
    env.reset(seed=0)
    plant = env.station.plant
    table = env.station.scenario.workspace.table_height
    plant.SetFreeBodyPose(env._plant_context(), env._bodies[0], RigidTransform([0.7, 0.0, table + 0.06]))
    empty = interior_mask(env.obs_workspace, env.bins[0])
    row, col = (int(v) for v in np.argwhere(empty)[0])
    _, _, terminated, _, info = env.step([PICK, row, col, 0])  # nothing there: the object just settles
    assert not info["success"] and info["objects_outside_bins"] == 1
    assert info["objects_in_source"] == 0 and info["objects_in_destination"] == 0
    assert terminated and info["done_reason"] == "objects_lost"
    env.close()


def test_the_surface_normal_of_a_tilted_face_and_the_approach_it_gives():
    from drake_manip.envs.suction import MAX_APPROACH_TILT, SEAL_MARGIN, approach_normal, surface_normal

    rows, cols = np.mgrid[0:60, 0:60]
    resolution, slope = 0.002, np.tan(np.deg2rad(39.0))
    depth = 0.05 + slope * (cols - 30) * resolution  # rises along +x (columns) at 39°
    depth[:, :10] = 0.0  # the bin floor beside the face is another surface, left out of the fit
    n = surface_normal(depth, resolution, 30, 30)
    assert np.allclose(n, [-np.sin(np.deg2rad(39.0)), 0.0, np.cos(np.deg2rad(39.0))], atol=1e-6)
    seal = np.deg2rad(25.0)
    approach = approach_normal(n, seal)  # tilted towards the face only as far as the seal cone needs
    assert np.isclose(np.arccos(approach[2]), np.deg2rad(39.0) - (seal - SEAL_MARGIN)) and approach[0] < 0
    assert np.degrees(np.arccos(np.dot(approach, n))) < 25.0
    assert approach_normal(np.array([np.sin(0.3), 0.0, np.cos(0.3)]), seal) is None  # 17°: the cone reaches it
    flat = surface_normal(np.full((60, 60), 0.05), resolution, 30, 30)
    assert np.allclose(flat, [0, 0, 1]) and approach_normal(flat, seal) is None
    steep = approach_normal(np.array([np.sin(1.4), 0.0, np.cos(1.4)]), seal)
    assert np.isclose(np.arccos(steep[2]), MAX_APPROACH_TILT) and steep[0] > 0


def test_candidates_stay_off_the_walls_and_places_clear_of_them():
    """The bins' walls are occupied cells of the heightmap: picks there seal on the rim and lift
    nothing, and an object released beside a wall can land on it."""
    from drake_manip.envs.suction import PLACE_MARGIN
    from drake_manip.rl.candidates import env_candidates

    env = SuctionBinPicking(3, transfers=1)
    obs, info = env.reset(seed=0)
    floor = interior_mask(env.obs_workspace, env.bins[0])
    walls = (obs["depth"] > FREE_HEIGHT) & ~interior_mask(env.obs_workspace, env.bins[0], 0.0)
    assert walls.sum() > 1000
    picks = env_candidates(env, obs, info)[PICK]
    assert picks.any() and not (picks & ~floor).any()
    places = env_candidates(env, obs, {**info, "objects_held": ["held"]})[PLACE]
    assert np.array_equal(places, interior_mask(env.bin_workspaces[1], env.bins[1], PLACE_MARGIN))
    assert not places[:30].any() and places[40:180, 40:180].all()
    env.close()


def test_an_object_in_the_destination_bin_is_picked_from_the_parked_arm():
    """Solved from the parked pose, IK put the destination bin's pre-poses on a branch reaching back
    over the shoulder, and the move there ended blocked; the cell's keyframe seed keeps them elbow up."""
    from pydrake.math import RigidTransform

    from drake_manip import objects

    env = SuctionBinPicking(1, transfers=1)
    env.reset(seed=0)
    destination = env.bins[1]
    plant = env.station.plant
    plant_context = plant.GetMyMutableContextFromRoot(env.simulator.get_mutable_context())
    body = objects.object_body(plant, env.station.object_instances[0])
    z_floor = env.station.scenario.workspace.table_height
    plant.SetFreeBodyPose(plant_context, body, RigidTransform([*destination.center_xy, z_floor + 0.1]))
    objects.settle(env.simulator, plant, env.station.object_instances)
    p_WO = body.EvalPoseInWorld(plant_context).translation()
    workspace = env.bin_workspaces[1]
    row, col = (int(v) for v in workspace.cell_of(p_WO))
    env._source, env.obs_workspace = 1, workspace  # as after a swap: picks come from the destination bin
    env._observe()
    _, _, _, _, info = env.step([PICK, row, col, 0])
    assert info["planner_status"] == "done", info["planner_message"]
    assert info["success"] and info["objects_held"] == [env.station.objects[0].name]
    env.close()
