schema: pa10_tuning.gains
schema_version: 1
name: planar_high
robot: .
description: Very high scalar PI gains that Proposition 1 certifies for the 2R test arm.
outer_loop:
  K_per_s: [2, 2]
inner_loop:
  location: controller
  Kp_Nm_s_per_rad: 2.0e7
  Ki_Nm_per_rad: 1.0e7
  period_s: 0.001
controller:
  period_s: 0.001
