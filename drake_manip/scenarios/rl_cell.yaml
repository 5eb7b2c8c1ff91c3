# Chapter 6 simulation: UR5e with an RG2-like gripper (110 mm stroke), the 0.448 m square
# workspace in front of the robot, a 640x480 camera with fx = fy = 618.6.
name: rl_cell
# initial_q: the arm parked to the side (-y), out of the camera's view; `home` returns here.
arm: {model: ur5e, initial_q: [-1.8715, -1.6955, 1.913, -1.7883, -1.5708, -0.3007]}
end_effector:
  type: parallel_gripper
  stroke: 0.110
  finger_length: 0.05
  finger_width: 0.02
  max_force: 40.0
  release_time: 0.5  # a place eases the grip off: opening at once kicked stacked cubes off
  close_until_still: true  # a pick lifts once the fingers have stopped on the object
camera:
  width: 640
  height: 480
  fx: 618.6
  fy: 618.6
  position: [0.5, 0.0, 0.75]
  target: [0.5, 0.0, 0.0]
  up: [1.0, 0.0, 0.0]
  depth_range: [0.1, 2.0]
workspace:
  table_size: [1.6, 1.6]
  table_center_xy: [0.3, 0.0]
  bounds_min: [0.276, -0.224]
  bounds_max: [0.724, 0.224]
objects: {set: toy_blocks, count: 10, seed: 0}
# "similar", not "lagged": at 8 ms "lagged" shot 26 blocks out of the cell over 316 greedy clutter
# actions (a light block squeezed by the fingers), "similar" 1 over 317 (scenario.PlantSettings).
plant: {time_step: 0.008, contact_approximation: similar, contact_model: hydroelastic_with_fallback,
        contact_surface_representation: triangle}
