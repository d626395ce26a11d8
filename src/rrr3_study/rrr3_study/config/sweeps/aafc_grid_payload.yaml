# The fine grid of fixed IN (diagonal IN = c I) beside the fixed INs of aafc_payload
# {0.05, 0.1, 0.6, 0.7, 1.0}: together 0.05-0.7 in steps of 0.05 and 1.0, where the study
# (python -m rrr3_study.adaptive_afc_study, docs/adaptive-afc.md) finds each case's best fixed IN,
# over the whole run and after 0.5 s. 10 x 6 = 60 runs.
name: aafc_grid_payload
base:
  disturbance: harmonic
grid:
  mode: [flrac_afc]
  controller_overrides.afc_inertia: [0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.65]
  zip:
    plant_robot_overrides.payload_mass: [0.0, 1.6, 3.2, 4.8, 6.4, 8.0]
    plant_robot_overrides.payload_inertia: [0.0, 0.01634, 0.03268, 0.04902, 0.06536, 0.0817]
