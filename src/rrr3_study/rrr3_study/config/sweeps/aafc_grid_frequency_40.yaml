# The fine grid of fixed IN (diagonal IN = c I) beside the fixed INs of aafc_frequency_40
# {0.05, 0.1, 0.6, 0.7, 1.0}: together 0.05-0.7 in steps of 0.05 and 1.0, where the study
# (python -m rrr3_study.adaptive_afc_study, docs/adaptive-afc.md) finds each case's best fixed IN,
# over the whole run and after 0.5 s. 10 x 6 = 60 runs.
name: aafc_grid_frequency_40
base:
  disturbance: {model: harmonic, joint: 1, amplitude: 40.0, omega: 50.0, phase: 0.0}
grid:
  mode: [flrac_afc]
  controller_overrides.afc_inertia: [0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.65]
  disturbance.omega: [1.0, 5.0, 20.0, 50.0, 100.0, 200.0]
