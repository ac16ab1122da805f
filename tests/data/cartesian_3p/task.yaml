schema: pa10_tuning.task
schema_version: 1
name: cartesian_line
robot: .
description: A short cycloid of the Cartesian test arm.
start_configuration_deg: [0, 0, 0]
trajectory:
  type: cycloid
  duration_s: 2.0
  displacement: {x: 0.1, y: 0.05, z: 0.02}
initial_error_bound: 0.01
