# Campa et al. (2010), section 6.3.2, Case B: RMRC in the real-time software, PI in the drives (velocity mode).
schema: pa10_tuning.gains
schema_version: 1
name: paper_case_b
robot: pa10_7ce
robots: [pa10_7ce, pa10_7ce_humans]   # the models it fits: one kinematic chain, two inertial parameter sets
description: The chapter's experimental gains for Case B (RMRC at 10 ms, velocity PI inside the drives).
outer_loop:
  K_per_s: [24, 24, 24, 8, 8, 8]              # K = diag{24, 24, 24, 8, 8, 8}
inner_loop:
  location: drives                            # the servo drives' own velocity PI, velocity mode
  Kp_Nm_s_per_rad: null                       # unknown: the drives' internal gains are not public
  Ki_Nm_per_rad: null                         # unknown
  period_s: 0.0004                            # the drives' 400 us velocity loop (chapter section 4.1)
controller:
  period_s: 0.01
null_space:
  gain: 0.7                                   # "its final value was lambda = 0.7"
notes:
  - >-
    The inner PI runs in the PA10 servo drives with gains that neither the chapter nor any public
    source gives. The certificate can therefore not assess Proposition 1 for this set: it reports what
    the outer loop alone determines and what PI gains the drives would need.
