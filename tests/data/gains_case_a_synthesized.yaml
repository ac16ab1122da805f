# A Case A gain set that runs healthy on the default task (no saturation, no limit cycle), for the engine
# agreement tests: the recommended set of `pa10-tune tune` (objective ultimate-bound, PI at 10 ms) on the
# PA10-7CE default, rounded to 6 digits. Not certified (Proposition 1); implementable per the sampled-data check.
schema: pa10_tuning.gains
schema_version: 1
name: case_a_synthesized
robot: pa10_7ce
outer_loop:
  K_per_s: [2.84360, 2.84360, 2.84360, 2.84360, 2.84360, 2.84360]
inner_loop:
  location: controller
  Kp_Nm_s_per_rad: [37.7876, 78.3875, 9.79125, 22.9668, 0.334782, 0.311940, 0.251105]
  Ki_Nm_per_rad: [401.451, 1167.21, 128.896, 396.004, 5.77246, 5.37860, 3.15248]
  period_s: 0.01
controller:
  period_s: 0.01
null_space:
  gain: 2.5
