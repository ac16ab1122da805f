# Default uncertainty of the PA10-7CE for Monte Carlo robustness campaigns.
# Schema: pa10_tuning uncertainty, version 1 (pa10_tuning/uncertainty.py).
#
# Every range is relative to the toolkit's default model robot_params/pa10_7ce (MHI masses and centres of
# mass, tensors from HuMAnS radii of gyration, MHI rotor inertias, zero friction). Per-joint lists run base to
# tip, joints S1 S2 S3 E1 E2 W1 W2 (links 1..7). Each comment says whether a number is a FACT (read in, or
# computed from, a named public source) or JUDGEMENT (an engineering choice, no public measurement exists).
schema: pa10_tuning.uncertainty
schema_version: 1
name: pa10_default
robot: pa10_7ce
description: >-
  Parameter, payload, friction, sensing, timing and start uncertainty of the PA10-7CE around the toolkit's
  default model: the masses cover the disagreement between the public MHI and HuMAnS sets, the inertia tensors
  (approximations) vary by a factor of two or more, a 0-2 kg tool, friction from none to the HuMAnS
  placeholder, encoder-scale speed noise and a healthy 10 ms real-time loop.

links:
  # Factor on each link's mass. FACT: the public sets disagree per link by these ratios (HuMAnS / MHI):
  #   link 1: 9.22/9.78 = 0.943      link 2: 4.51/8.41 = 0.536     link 3: 5.64/3.51 = 1.607
  #   link 4: 2.04/4.31 = 0.473      link 5: 2.61/3.45 = 0.757 (OpenRAVE pa10.kinbody.xml: 4.01/3.45 = 1.162)
  #   link 6: 2.07/1.46 = 1.418      link 7: 1.05/0.24 = 4.375
  # MHI: the manufacturer's PA10-7C data as transcribed in MBDyn tests/invdyn/pa10 (5a1b9afe) and siconos
  # pa10-old/robotmodel.h (00664d31); link 1 from OpenHRP3 pa10.main.wrl. HuMAnS: siconos HuMAns_pa10
  # DynamicData.maple (00664d31, "Mitsubishi PA10-7CE", INRIA 2005). Neither states how it was obtained.
  # JUDGEMENT: each range spans nominal +-10 % (the MHI set is for the 7C, reused on 7CE lengths, assumption A1)
  # widened to include every public value, rounded outwards to 0.05. Draws are independent per link, so the
  # box also holds mass distributions that no source gives (links 1-7 total 22.2-37.9 kg, against 27.14 kg
  # for HuMAnS and 31.16 kg for MHI).
  mass_scale:
    - [0.90, 1.10]   # link 1
    - [0.50, 1.10]   # link 2
    - [0.90, 1.65]   # link 3
    - [0.45, 1.10]   # link 4
    - [0.75, 1.20]   # link 5
    - [0.90, 1.45]   # link 6
    - [0.90, 4.40]   # link 7
  # Added to each coordinate x, y, z of each link's centre of mass, link frame [m].
  # FACT: OpenHRP3/OpenRAVE centre-of-mass heights agree with the MHI ones within 1.5 mm (links 2, 4, 6, 7)
  # and 3.4 mm (link 3); the 7CE differs from the 7C by +2 mm (d1), -20 mm (d5, forearm) and -10 mm (d7,
  # flange). The two sets disagree on which side of W1 the wrist's centre of mass lies: at q = (0, 90 deg,
  # 0, ...) the gravity torque at W1 is +0.33 N m with the MHI set and -1.08 N m with HuMAnS.
  # JUDGEMENT: +-10 mm on links 1-4 (a few times the corroborated spread), +-20 mm on link 5 (the forearm
  # length change), +-50 mm on links 6 and 7, the least that, with the mass ranges, reaches the HuMAnS W1
  # torque at that pose. The HuMAnS centres of mass of links 2 and 4 (137 and 69 mm from MHI) belong to its
  # own mass distribution and are not covered point by point; at that pose the mass ranges alone already
  # reach its S2 and E1 gravity torques (-94.3 and -28.2 N m, against -79.7 and -20.3 nominal). The HuMAnS
  # set as a whole is robot_params/pa10_7ce_humans, a separate nominal model.
  com_offset_m:
    - [-0.01, 0.01]  # link 1
    - [-0.01, 0.01]  # link 2
    - [-0.01, 0.01]  # link 3
    - [-0.01, 0.01]  # link 4
    - [-0.02, 0.02]  # link 5
    - [-0.05, 0.05]  # link 6
    - [-0.05, 0.05]  # link 7
  # Factor on each link's rotational inertia about its centre of mass.
  # FACT: no per-link tensor is published for the 7-DOF arm; the default tensors are the HuMAnS ones scaled by
  # m_MHI/m_HuMAnS (solid-cylinder fits, link 4 a copy of link 3), so the HuMAnS tensors themselves are the
  # default times the mass ratios above (0.47-4.4). The link tensors are about 2.5 % of M(q) at J1 with the arm
  # horizontal (assumption A3), the rest being point masses and rotor inertia (armature, not scaled here).
  # JUDGEMENT: a factor of two either way (radii of gyration off by up to 41 %) on every link, widened on
  # links 4 and 7 to include the unscaled HuMAnS tensors.
  inertia_scale:
    - [0.50, 2.00]   # link 1
    - [0.50, 2.00]   # link 2
    - [0.50, 2.00]   # link 3
    - [0.45, 2.00]   # link 4
    - [0.50, 2.00]   # link 5
    - [0.50, 2.00]   # link 6
    - [0.50, 4.40]   # link 7

payload:
  # A point mass at the flange (tip frame; z points away from the arm, out of the flange face).
  # FACT: the PA10-7CE's rated payload is 10 kg (commonly quoted, not verified against an MHI specification,
  # assumption A7). With the arm horizontal, S2 holds about 80 N m for the arm itself and 10 N m per kg at the
  # flange (1.0 m out), so the full payload does not fit the 158 N m S2 torque rating there.
  # JUDGEMENT: 0-2 kg, a typical tool (a gripper, or a force sensor and a small gripper), its centre of mass
  # within +-20 mm of the flange axis and 0-100 mm out of the flange face.
  mass_kg: [0.0, 2.0]
  com_offset_m:
    - [-0.02, 0.02]  # x [m]
    - [-0.02, 0.02]  # y [m]
    - [0.00, 0.10]   # z [m]

friction:
  # The plant's friction, replacing the robot file's (zero).
  # FACT: no identified public friction data exists for the PA10 (Bompos et al. 2007 reportedly identified it;
  # its content is not public). HuMAnS RobotModel.h (siconos 00664d31) uses viscous 10/10/5/5/2/2/2 N m s/rad
  # and Coulomb 0, unsourced placeholders; the README's Case A run uses that viscous set.
  # JUDGEMENT: viscous from none (the model's default) up to the HuMAnS placeholder. Coulomb small: from none
  # up to about 2 % of the joint torque limits (158/158/68/68/17/17/17 N m, HuMAnS modele.sci).
  viscous_Nm_s_per_rad:
    - [0.0, 10.0]
    - [0.0, 10.0]
    - [0.0, 5.0]
    - [0.0, 5.0]
    - [0.0, 2.0]
    - [0.0, 2.0]
    - [0.0, 2.0]
  coulomb_Nm:
    - [0.0, 3.0]
    - [0.0, 3.0]
    - [0.0, 1.4]
    - [0.0, 1.4]
    - [0.0, 0.35]
    - [0.0, 0.35]
    - [0.0, 0.35]

sensing:
  # FACT: the ARCNET 'C' reply carries the angle in counts of 2 pi/819200 = 7.67e-6 rad (orca-robotics
  # MhiPA10Arcnet COUNT_TO_DEGREE, RoboticsFeng/PA10_Training REZ_TO_DEG and RobWork PA10Driver agree) and the
  # speed in counts of 1/5000 = 2e-4 rad/s (orca-robotics speedFromCounts); the emulator's codec quantises to
  # both.
  # JUDGEMENT: no extra angle quantisation (no evidence of a coarser sensor than the wire's counts); white
  # speed noise of standard deviation 0 to 2 counts (the wire's rounding alone is 0.29 counts rms).
  angle_quantum_rad: 0.0
  velocity_noise_rad_s: [0.0, 0.0004]

timing:
  # JUDGEMENT: a healthy 10 ms real-time loop. Jitter standard deviation up to 0.5 ms (5 % of the period; a
  # PREEMPT_RT host usually stays within tens of microseconds, the upper end is a loaded host). Lost 'C'
  # frames up to 1 in 1000: with the emulator's 30 ms watchdog two consecutive losses stop the arm, which this
  # makes a rare event (about 2e-3 per 2000-frame run at the upper end).
  # FACT: the cabinet's watchdog is a ROM parameter; public drivers report 6 ms (orca-robotics MhiPA10Arcnet
  # driver.h, under which a single lost frame at 10 ms would stop the arm), 10 ms (its arcnetio.cpp) and
  # 400 ms (RobWork PA10.hpp). The emulator's default is 30 ms.
  period_jitter_s: [0.0, 0.0005]
  lost_frame_probability: [0.0, 0.001]

start:
  # Offset of the start configuration from the task's q0, every joint [rad].
  # JUDGEMENT: +-0.5 deg (+-0.0087266 rad), the residual of a joint-space move to the start pose. At the
  # paper_line q0 it moves the flange by 6 mm rms (18 mm at a corner of the box), of the order of the task's
  # r0 = 0.01.
  offset_rad: [-0.0087266, 0.0087266]

sources: |
  Masses (links.mass_scale): the range of each link includes the MHI PA10-7C mass of the default model
  (MBDyn tests/invdyn/pa10 5a1b9afe; siconos pa10-old/robotmodel.h 00664d31; link 1 OpenHRP3 pa10.main.wrl),
  the HuMAnS "Mitsubishi PA10-7CE" mass (siconos HuMAns_pa10 DynamicData.maple 00664d31) and OpenRAVE's link 5
  (pa10.kinbody.xml 25240d81), plus +-10 % engineering margin.
  Centres of mass (links.com_offset_m): engineering judgement from the 7C-to-7CE length changes (Campa et al.
  2010 section 4.2 against the MHI 7C lengths) and the OpenHRP3/OpenRAVE corroboration; links 6-7 widened to
  reach the HuMAnS wrist gravity torque.
  Inertia (links.inertia_scale): engineering judgement, a factor of two on approximated tensors (HuMAnS radii
  of gyration; no per-link tensor is published), widened to include the unscaled HuMAnS tensors.
  Payload: engineering judgement, a 0-2 kg tool (rated payload 10 kg, unverified).
  Friction: HuMAnS RobotModel.h placeholder viscous friction as the upper end (no identified public data);
  Coulomb engineering judgement, about 2 % of the HuMAnS modele.sci torque limits.
  Sensing: wire resolution of the ARCNET 'C' reply (819200 counts/rev, 5000 counts per rad/s: orca-robotics
  MhiPA10Arcnet, RoboticsFeng/PA10_Training, RobWork PA10Driver); noise level engineering judgement. Timing and start offset: engineering judgement (healthy 10 ms loop, 0.5 deg).
