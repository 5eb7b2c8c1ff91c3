# Ravens-10's sweeping cell: the Ravens cell (ravens_cell.yaml) with a spatula in place of the
# suction cup, a 10 cm blade on the cup's tube (scenario.EndEffectorConfig), for the pushes of
# sweeping-piles.
name: ravens_spatula_cell
arm: {model: ur5e, initial_q: [-1.8715, -1.6955, 1.913, -1.7883, -1.5708, -0.3007],
      keyframe_seed: [-0.3007, -1.6955, 1.913, -1.7883, -1.5708, 1.2701]}
end_effector: {type: spatula, cup_radius: 0.01, cup_length: 0.10, blade_width: 0.10, blade_thickness: 0.005,
               blade_height: 0.04}
camera: {width: 640, height: 480, fx: 450.0, fy: 450.0, position: [1.25, 0.0, 0.75], target: [0.5, 0.0, 0.0],
         up: [0.0, 0.0, 1.0], depth_range: [0.1, 3.0]}
workspace: {table_size: [1.4, 1.6], table_center_xy: [0.5, 0.0], bounds_min: [0.25, -0.5], bounds_max: [0.75, 0.5]}
objects: {set: cubes, count: 0}
plant: {time_step: 0.008, contact_approximation: lagged, contact_model: hydroelastic_with_fallback,
        contact_surface_representation: triangle}
