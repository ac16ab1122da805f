# Sidecar of pa10_7ce.urdf: what a URDF cannot carry.
# Schema: pa10_tuning robot sidecar, version 1 (see README, "Robot files").
schema_version: 1
name: pa10_7ce
description: Mitsubishi PA10-7CE, 7-DOF redundant arm (toolkit default model)
urdf: pa10_7ce.urdf
tip_frame: flange
# Operational coordinates x = [p; ZYX Euler angles], chapter section 4.2.
task_coordinates: [x, y, z, alpha, beta, gamma]

# Link-referenced rotor inertias (MHI motor constants Im1..Im7), added by Pinocchio's CRBA on the
# diagonal of M(q) as model.armature. They equal 50^2 times the OpenHRP3 motor-side rotorInertia.
armature_kg_m2: [0.75, 0.75, 0.2125, 0.2125, 0.00575, 0.00575, 0.00575]
gear_ratio: [50, 50, 50, 50, 50, 50, 50]

# The chapter's operating (software) limits, narrower than the URDF's Table 2 set; an option, not the default.
operating_limits_deg: [177, 94, 174, 137, 255, 165, 255]

drives:
  # The cabinet's ARCNET protocol and count scale (docs/arcnet.md), and the emulator's drive gains (docs/drives.md).
  transport: arcnet-pa10
  # Chapter section 4.1: velocity loop at 400 us and current loop at 100 us inside the servo drives
  # (not confirmed by any public source we could read, docs/model.md §3.6).
  velocity_loop_period_s: 0.0004
  current_loop_time_constant_s: 0.0001
  # Public driver documentation (orca-robotics MhiPA10Arcnet): the arm stops after 6 ms without a command.
  watchdog_public_doc_s: 0.006

friction:
  # No identified public data exists (docs/model.md §3.5): zero by default.
  viscous_Nm_s_per_rad: [0, 0, 0, 0, 0, 0, 0]
  coulomb_Nm: [0, 0, 0, 0, 0, 0, 0]

sources: >-
  Kinematics: Campa et al. (2010) section 4.2, standard DH d1=0.317, d3=0.450, d5=0.480, d7=0.070 m,
  twist signs +,-,+,-,+,-,0 (reproduces the chapter's -c1 s2 d3 term). Masses and centres of mass:
  MHI set as transcribed in zanoni-mbdyn/MBDyn tests/invdyn/pa10 (5a1b9afe) and siconos
  pa10-old/robotmodel.h (00664d31); link 1 (9.78 kg) from OpenHRP3 pa10.main.wrl. Inertia tensors:
  HuMAnS DynamicData.maple radii of gyration scaled to the MHI masses. Rotor inertias: MHI motor
  constants. Limits: chapter Table 2 (position), HuMAnS modele.sci (velocity, effort).

assumptions:
  A1: >-
    The MHI masses and centres of mass were published for the PA10-7C (0.315/0.45/0.50/0.08 m) and are
    reused unchanged on the 7CE lengths (0.317/0.45/0.48/0.07 m) as offsets in the same DH frames.
  A2: >-
    The NUS page cited as the source of the MHI data could not be accessed; the numbers come from two
    transcriptions (MBDyn, siconos) that agree exactly but may not be independent.
  A3: >-
    The inertia tensors are approximations (HuMAnS radii of gyration scaled to MHI masses, Iyy and Izz
    swapped on links 2, 4, 6), not measurements; they change M(q) by about 2.5 percent.
  A4: >-
    A gear ratio of 50 on all joints and the rotor-inertia interpretation are inferred from the exact
    ratio 2500 between the MHI link-referenced and the OpenHRP3 motor-side values.
  A5: >-
    Joint sign convention: the chapter's (convention A). MBDyn, HuMAnS and JSI data use convention B;
    negate q2, q4 and q6 to convert.
  A6: >-
    The position limits are the chapter's Table 2 set (+-180/97/180/143/270/180/270 deg), wider than the
    operating limits +-177/94/174/137/255/165/255 deg.
  A7: >-
    Payload (10 kg) and torque ratings (158/158/68/68/17/17/17 N m, rated or maximum unknown) were not
    verified against an MHI specification; friction is zero.
