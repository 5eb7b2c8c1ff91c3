# Chapter 6 real-world bin picking, simulated: UR10 with a suction cup over two bins; objects
# start in the source bin (bins[0]) and go to the destination bin (bins[1]).
name: suction_cell
# initial_q: the arm parked behind its base (-x), out of the camera's view; `home` returns here.
# keyframe_seed: the tool 35 cm over the middle of the cell, elbow up; solved from the parked pose
# instead, IK put the destination bin's pre-poses on a branch reaching back over the shoulder, and
# the sweep there ran the arm into the cell (blocked at joint 2).
arm: {model: ur10, initial_q: [2.8648, -1.698, 2.0404, -1.9133, -1.5708, 1.294],
      keyframe_seed: [-0.235, -1.534, 1.846, -1.875, -1.573, -0.231]}
end_effector:
  type: suction
  cup_radius: 0.015
  cup_length: 0.12
  max_load: 15.0
  seal_angle_deg: 25.0
camera:
  width: 640
  height: 480
  fx: 618.6
  fy: 618.6
  position: [0.7, 0.0, 1.25]
  target: [0.7, 0.0, 0.0]
  up: [1.0, 0.0, 0.0]
  depth_range: [0.1, 2.5]
workspace:
  table_size: [1.8, 1.8]
  table_center_xy: [0.5, 0.0]
  bounds_min: [0.476, 0.076]
  bounds_max: [0.924, 0.524]
  bins:
    - {name: source_bin, center_xy: [0.7, 0.3], inner_size: [0.4, 0.4, 0.12], wall: 0.01}
    - {name: destination_bin, center_xy: [0.7, -0.3], inner_size: [0.4, 0.4, 0.12], wall: 0.01}
objects: {set: household, count: 10, seed: 0, spawn_min: [0.56, 0.16], spawn_max: [0.84, 0.44]}
plant: {time_step: 0.008, contact_approximation: lagged, contact_model: hydroelastic_with_fallback,
        contact_surface_representation: triangle}
