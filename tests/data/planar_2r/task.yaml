schema: pa10_tuning.task
schema_version: 1
name: planar_line
robot: .                     # the folder of this file: tests/data/planar_2r
description: Tip of the planar 2R arm along a short cycloid in x and z.
start_configuration_deg: [-30, 90]
trajectory:
  type: cycloid
  duration_s: 4.0
  displacement: {x: 0.15, z: -0.10}
initial_error_bound: 0.05
