schema_version: 1
name: cartesian_3p
description: Cartesian three-axis test arm with a diagonal, constant inertia (tests only)
urdf: cartesian_3p.urdf
tip_frame: tip
task_coordinates: [x, y, z]
sources: "Made up for tests; M = diag(9, 4, 1) kg and dg/dq = 0 by construction."
assumptions:
  T1: Point masses on ideal prismatic joints, no rotor inertia, no friction.
