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
    assert info["source_bin"] == "source_bin" and info["objects_in_source"] == 1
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
