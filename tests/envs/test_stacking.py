"""BlockStacking on a real diagram with three cubes and goal height 3: a cube placed on another
reports progress 2/3, taking it off again is a progress reversal, and the goal ends the episode; an
aligned pick turns square to the cube it sees in depth."""

import numpy as np
import pytest

from drake_manip.envs import BlockStacking
from drake_manip.envs.stacking import face_yaw, square_to

PICK, PLACE = 1, 2


def test_stacking_progress_reversal_and_goal():
    env = BlockStacking(goal_height=3, num_cubes=3)
    _, info = env.reset(seed=1)
    assert info["progress"] == pytest.approx(1 / 3) and info["stack_height"] == 1
    a, b, c = sorted(info["object_positions"])

    def at(name):
        row, col = env.obs_workspace.cell_of(np.asarray(info["object_positions"][name]))
        return int(row), int(col)

    def step(primitive, name):
        nonlocal info
        _, reward, terminated, truncated, info = env.step([primitive, *at(name), 0])
        assert info["planner_status"] == "done", info["planner_message"]
        return reward, terminated

    step(PICK, a)
    assert info["success"] and info["objects_held"] == [a]
    step(PLACE, b)
    assert info["success"] and info["progress"] == pytest.approx(2 / 3)
    assert info["stack_height"] == info["stack_height_depth"] == 2 and not info["progress_reversal"]
    step(PICK, a)  # a is now on top of b
    assert info["success"] and info["progress_reversal"] and info["progress"] == pytest.approx(1 / 3)
    step(PLACE, b)
    step(PICK, c)
    _, terminated = step(PLACE, b)
    assert info["success"] and info["progress"] == pytest.approx(1.0) and info["stack_height"] == 3
    assert terminated and info["done_reason"] == "task_done"
    env.close()


def square_top(yaw_deg: float, center=(120, 100), half_cells=12.5, height=0.05) -> np.ndarray:
    """A 224×224 heightmap holding one square top turned by yaw_deg (columns x, rows y)."""
    rows, cols = np.mgrid[:224, :224]
    yaw = np.radians(yaw_deg)
    x, y = cols - center[1], rows - center[0]
    u, v = x * np.cos(yaw) + y * np.sin(yaw), -x * np.sin(yaw) + y * np.cos(yaw)
    depth = np.zeros((224, 224), np.float32)
    depth[(np.abs(u) <= half_cells) & (np.abs(v) <= half_cells)] = height
    return depth


@pytest.mark.parametrize("yaw_deg", [0, 10, 30, 60, 80])
def test_face_yaw_reads_the_turn_of_a_square_top(yaw_deg):
    depth = square_top(yaw_deg)
    depth[40:66, 40:66] = 0.1  # another, higher top elsewhere does not count
    assert np.degrees(face_yaw(depth, 120, 100)) == pytest.approx(yaw_deg, abs=1.0)
    assert face_yaw(depth, 5, 200) is None  # bare table


def test_square_to_turns_the_least_to_a_face():
    yaw = np.radians(10)
    assert np.degrees(square_to(np.radians(50), yaw)) == pytest.approx(10)
    assert np.degrees(square_to(np.radians(60), yaw)) == pytest.approx(100)
    assert np.degrees(square_to(np.radians(-40), yaw)) == pytest.approx(-80)


def test_aligned_picks_grip_a_cube_square_to_its_faces():
    env = BlockStacking(goal_height=2, num_cubes=2, align_picks=True)
    _, info = env.reset(seed=3)
    name = sorted(info["object_positions"])[0]
    index = [o.name for o in env.station.objects].index(name)
    context = env.station.plant.GetMyContextFromRoot(env.simulator.get_context())
    yaw = env._bodies[index].EvalPoseInWorld(context).rotation().ToRollPitchYaw().yaw_angle()
    row, col = env.obs_workspace.cell_of(np.asarray(info["object_positions"][name]))
    def off_square(theta):
        off = np.degrees(theta - yaw) % 90
        return min(off, 90 - off)

    k = 6  # 67.5°, far from square to this cube
    assert off_square(k * np.pi / env.n_angles) > 20
    _, _, _, _, info = env.step([PICK, int(row), int(col), k])
    assert off_square(info["theta"]) < 2.0 and 0 <= info["theta"] < np.pi
    assert info["success"] and info["objects_held"] == [name]
    env.close()
