# Chapter 5 real-world bench, simulated: Baxter with a parallel gripper on its right arm; the
# camera sits behind and above the arm, looking over its shoulder at the table.
name: baxter_bench
# Home (where the camera looks from) swings the arm over the table's left half, off the workspace:
# from the default home over the workspace, the camera behind the shoulder saw the arm fill the crop
# and GR-ConvNet's every candidate lay on it.
arm: {model: baxter, side: right, initial_q: [1.5, -0.6, 0.0, 1.6, 0.0, 0.6, 0.0]}
end_effector:
  type: parallel_gripper
  stroke: 0.10
  finger_length: 0.06
  max_force: 40.0
  pick_to_mid_height: true  # fingers close below the widest part of round objects
  thin_pick_clearance: 0.002  # fingertips 2 mm over the table on thin objects (scenario.EndEffectorConfig)
  pad_modulus: 2.0e+6  # Pa: compliant finger pads
camera:
  width: 640
  height: 480
  fx: 618.6
  fy: 618.6
  position: [-0.25, -0.55, 0.9]
  target: [0.56, -0.25, 0.0]
  up: [0.0, 0.0, 1.0]
  depth_range: [0.1, 2.5]
  # D415-like depth (drake_manip/systems/depth_noise.py): sigma = 1 mm + z^2 * 0.08 px / (fx * 55 mm),
  # Intel's D400 RMS-error model, 2.4 mm at 1 m; 0.5 % of pixels dropped. Each protocol run seeds it.
  depth_noise: d415
  mask_off_table: true  # GR-ConvNet sees the table and its objects only, not the robot in the crop
  top_down_view: true  # GR-ConvNet sees the view re-rendered from straight above, as it was trained
# The workspace is a 0.4 m square (the grasping cell's) where the right arm plans a top-down pick
# at every yaw: beyond x = 0.8 m none plans (a probe of the pick planner on a 5 cm grid).
workspace:
  table_size: [1.0, 1.4]
  table_center_xy: [0.75, 0.0]
  bounds_min: [0.36, -0.45]
  bounds_max: [0.76, -0.05]
objects: {set: household, count: 5, seed: 0}
plant: {time_step: 0.008, contact_approximation: lagged, contact_model: hydroelastic_with_fallback,
        contact_surface_representation: triangle}
