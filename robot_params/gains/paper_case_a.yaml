# Campa et al. (2010), section 6.3.1, Case A: RMRC and PI in the real-time software, drives in torque mode.
schema: pa10_tuning.gains
schema_version: 1
name: paper_case_a
robot: pa10_7ce
robots: [pa10_7ce, pa10_7ce_humans]   # the models it fits: one kinematic chain, two inertial parameter sets
description: The chapter's experimental gains for Case A (both loops in the control computer, 10 ms).
outer_loop:
  K_per_s: [40, 50, 40, 12, 12, 12]           # K = diag{40, 50, 40, 12, 12, 12}
inner_loop:
  location: controller                        # PI in the controller; drives in torque mode
  Kp_Nm_s_per_rad: [80, 120, 40, 48, 5, 8, 15]
  Ki_Nm_per_rad: [36, 50, 24, 20, 10, 10, 10]
  period_s: 0.01                              # the PI runs at the controller's 10 ms period
controller:
  period_s: 0.01                              # "using a sampling period of 10 ms"
null_space:
  gain: 2.5                                   # "the weighting factor for the secondary task ... lambda = 2.5"
notes:
  - >-
    The chapter gives the gains without units; they are read as SI (Kp in N m s/rad, Ki in N m/rad,
    K in 1/s), as the controller equations (13)-(15) require.
