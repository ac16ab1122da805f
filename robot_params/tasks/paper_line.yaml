# Default task: the chapter's straight line (section 6.1) with the joint-centring secondary task (6.2).
# Schema: pa10_tuning task, version 1 (README, "Task files").
schema: pa10_tuning.task
schema_version: 1
name: paper_line
robot: pa10_7ce
robots: [pa10_7ce, pa10_7ce_humans]   # the models it fits: one kinematic chain, two inertial parameter sets
description: >-
  The end effector moves along the base Y axis while turning about the base Z axis: y and alpha follow
  the cycloid of Eq. (54); x, z, beta and gamma stay constant. The secondary task keeps the joints near
  the centres of the Table 2 ranges (Eq. (55)).
start_configuration_deg: [-45, -45, 25, -90, -50, 85, -70]
trajectory:
  type: cycloid              # chapter Eq. (54), all moving coordinates share duration_s
  duration_s: 20.0           # the chapter's RMS window T = 20 s (Table 3)
  displacement:              # s_f - s_i per moving task coordinate [m or rad]
    y: 0.30                  # [m]
    alpha: 0.5235987755982988  # [rad] (30 deg)
secondary_task:
  type: joint_centring       # chapter Eq. (55), q_max = -q_min from Table 2 (joint 5 in deg, erratum E15)
  joint_range_deg: [360, 194, 360, 286, 540, 360, 540]
  joint_center_deg: [0, 0, 0, 0, 0, 0, 0]
initial_error_bound: 0.01    # r0 >= |z(t0)| (SI); the arm starts at rest at h(q0) after a joint move
assumptions:
  - >-
    The chapter's Table 1 (trajectory values) was lost in extraction. The start configuration, the
    displacements (0.30 m on y, 30 deg on alpha) and the start pose h(q0) = (0.636, -0.277, 0.371) m,
    (-70.2, -5.2, -51.1) deg are this toolkit's choice: along the kinematic RMRC path with the Case A
    gains, sigma_min(J) stays >= 0.26 (the default s_min is 0.1), |cos beta| >= 0.99 (default c_min 0.5) and
    every joint below 70 percent of its limit.
  - >-
    r0 = 0.01 bounds the residual error of the joint-space move to the start pose. At rest on h(q0),
    z(t0) is not zero when the secondary task is on: x̃ = 0 and ξ = 0, but the null-space term already
    asks for a joint velocity, so ṽ(t0) = (I - J†J) q̇0(q0). The certificate adds that |z(t0)| (0.124 with
    λ = 2.5) to r0.
