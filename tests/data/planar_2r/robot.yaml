schema_version: 1
name: planar_2r
description: Planar 2R test arm with closed-form dynamics (tests only)
urdf: planar_2r.urdf
tip_frame: tip
task_coordinates: [x, z]
sources: Made up for tests; the closed forms are in tests/test_bounds.py.
assumptions:
  T1: Point-mass-plus-inertia links, no rotor inertia, no friction.
