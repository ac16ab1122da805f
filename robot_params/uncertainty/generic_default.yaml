# Default uncertainty of any arm for Monte Carlo robustness campaigns: every range relative to the model.
# Schema: pa10_tuning uncertainty, version 1 (pa10_tuning/uncertainty.py).
#
# No robot key: the file applies to any arm (ur5, panda, xarm7, pa10_7ce, a URDF of your own). Single
# ranges apply to every joint (link). Unlike pa10_default, no number here comes from the arm's own public
# data: every range is JUDGEMENT, a stated engineering margin around whatever the robot's files say, to be
# replaced by an arm's own file when its parameters' spread is known.
schema: pa10_tuning.uncertainty
schema_version: 1
name: generic_default
description: >-
  Parameter, payload, friction, sensing, timing and start uncertainty of any arm around its model: link masses
  +-10 %, centres of mass +-5 mm, inertia tensors a factor of two either way, a payload up to 10 % of the arm's
  moving mass, friction from none to a few percent of the joints' torque limits, encoder-scale speed noise and
  a healthy 10 ms real-time loop.

links:
  # JUDGEMENT: +-10 % on every link's mass (the margin pa10_default puts around its public sets), a few mm on
  # each coordinate of every centre of mass, and a factor of two either way on the rotational inertias about
  # the centres of mass (URDF tensors are often CAD estimates or solid approximations).
  mass_scale: [0.90, 1.10]
  com_offset_m: [-0.005, 0.005]
  inertia_scale: [0.50, 2.00]

payload:
  # A point mass at the tip frame. JUDGEMENT: up to 10 % of the arm's moving mass (the links' masses of the
  # model, base excluded: up to 3.1 kg on the PA10's 31.2 kg, 1.7 kg on the UR5's 17.0 kg and the Panda's
  # 16.8 kg with its hand, 1.0 kg on the xArm7's 10.4 kg), a tool well below the rated payloads; its centre of
  # mass within +-20 mm of the tip axis and 0-100 mm out of the tip frame, as pa10_default.
  mass_fraction_of_arm: [0.0, 0.10]
  com_offset_m:
    - [-0.02, 0.02]  # x [m]
    - [-0.02, 0.02]  # y [m]
    - [0.00, 0.10]   # z [m]

friction:
  # The plant's friction, replacing the robot file's. JUDGEMENT: from none (the shipped arms' default) up to
  # a viscous torque of 5 % of each joint's effort limit at its speed limit (b = 0.05 tau_max / qdot_max) and a
  # Coulomb friction of 2 % of its effort limit (pa10_default's Coulomb level), the limits read from the URDF.
  viscous_fraction_of_effort_at_speed_limit: [0.0, 0.05]
  coulomb_fraction_of_effort_limit: [0.0, 0.02]

sensing:
  # As pa10_default: no extra angle quantisation beyond the wire's counts (2 pi / 819200 rad; the emulator's
  # count scale for every arm); white speed noise of standard deviation 0 to 2 speed counts (2e-4 rad/s each).
  angle_quantum_rad: 0.0
  velocity_noise_rad_s: [0.0, 0.0004]

timing:
  # As pa10_default: a healthy 10 ms real-time loop, jitter standard deviation up to 0.5 ms, up to 1 in 1000
  # 'C' frames lost.
  period_jitter_s: [0.0, 0.0005]
  lost_frame_probability: [0.0, 0.001]

start:
  # As pa10_default: +-0.5 deg (+-0.0087266 rad) on every joint, the residual of a joint-space move to the start.
  offset_rad: [-0.0087266, 0.0087266]

sources: |
  No arm-specific source: every range is engineering judgement relative to the robot's own files (masses,
  centres of mass and inertia tensors of its URDF, its URDF effort and velocity limits for the friction levels,
  the links' total mass for the payload). Sensing, timing and start offset as pa10_default (the wire resolution
  of the emulator's count scale; a healthy 10 ms loop; 0.5 deg).
