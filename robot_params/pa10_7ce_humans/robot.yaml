# Sidecar of pa10_7ce_humans.urdf: what a URDF cannot carry.
# Schema: pa10_tuning robot sidecar, version 1 (see README, "Robot files").
schema_version: 1
name: pa10_7ce_humans
description: Mitsubishi PA10-7CE with the HuMAnS (INRIA 2005) parameter set, for comparison with pa10_7ce
urdf: pa10_7ce_humans.urdf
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
  Kinematics: as pa10_7ce (Campa et al. 2010 section 4.2). Masses, centres of mass and diagonal
  inertia tensors verbatim from siconos examples/Robotics/HuMAns_pa10/MapleCodeGeneration/DynamicData.maple
  (00664d31, "Mitsubishi PA10-7CE", INRIA 2005), converted to the URDF link frames (docs/model.md
  section 2.3). Rotor inertias: the MHI motor constants (HuMAnS gives none). Limits as pa10_7ce.

assumptions:
  A1: >-
    The HuMAnS masses (27.14 kg for links 1-7) disagree with the MHI set (31.16 kg); their origin is
    undocumented. This variant exists for comparison only.
  A2: >-
    The HuMAnS rotor data are absent; the MHI motor constants are used as armature.
  A3: >-
    The HuMAnS tensors are read as inertia about the centre of mass (the only physically valid reading;
    about the frame origin, as the HuMAnS code uses them, they have negative eigenvalues). They look like
    solid-cylinder approximations (link 4 copies link 3).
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
