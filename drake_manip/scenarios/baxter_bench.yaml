# Chapter 5 real-world bench, simulated: Baxter with a parallel gripper on its right arm; the
# camera sits behind and above the arm, looking over its shoulder at the table.
name: baxter_bench
arm: {model: baxter, side: right}
end_effector:
  type: parallel_gripper
  stroke: 0.10
  finger_length: 0.06
  max_force: 40.0
  pick_to_mid_height: true  # fingers close below the widest part of round objects
  pad_modulus: 2.0e+6  # Pa: compliant finger pads
camera:
  width: 640
  height: 480
  fx: 618.6
  fy: 618.6
  position: [-0.25, -0.55, 0.9]
  target: [0.65, -0.25, 0.0]
  up: [0.0, 0.0, 1.0]
  depth_range: [0.1, 2.5]
workspace:
  table_size: [1.0, 1.4]
  table_center_xy: [0.75, 0.0]
  bounds_min: [0.45, -0.5]
  bounds_max: [0.9, -0.05]
objects: {set: household, count: 5, seed: 0}
plant: {time_step: 0.008, contact_approximation: lagged, contact_model: hydroelastic_with_fallback,
        contact_surface_representation: triangle}
