# Chapter 5 simulation: UR5e with a 140 mm stroke parallel gripper (like a Robotiq 2F-140),
# an RGB-D camera over the workspace and a placement basket beside it.
name: grasping_cell
# initial_q: the arm parked to the side (-y), out of the camera's view; `home` returns here.
arm: {model: ur5e, initial_q: [-1.8715, -1.6955, 1.913, -1.7883, -1.5708, -0.3007]}
end_effector:
  type: parallel_gripper
  stroke: 0.140
  finger_length: 0.06
  finger_width: 0.025
  max_force: 60.0
  pick_to_mid_height: true  # fingers close below the widest part of round objects
  thin_pick_clearance: 0.002  # fingertips 2 mm over the table on thin objects (scenario.EndEffectorConfig)
  pad_modulus: 2.0e+6  # Pa: compliant finger pads
  close_until_still: true  # a pick lifts once the fingers have stopped on the object
  release_until_still: true  # ... and a place retreats once they have opened
  time_optimal_carry: true  # carries at constant acceleration, within the velocity limits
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
  bounds_min: [0.3, -0.2]
  bounds_max: [0.7, 0.2]
  basket: {name: basket, center_xy: [0.05, -0.5], inner_size: [0.3, 0.3, 0.12], wall: 0.01}
objects: {set: household, count: 10, seed: 0, drop_box: true}
plant: {time_step: 0.008, contact_approximation: lagged, contact_model: hydroelastic_with_fallback,
        contact_surface_representation: triangle}
