# Online IN: FLRAC-AAFC with the diagonal tuner (aafc_estimator: diagonal, off by default)
# without disturbance (the case of aafc_undisturbed), every starting IN, 5 s. 5 runs
# (docs/adaptive-afc.md, "A diagonal IN").
name: aafc_diagonal_undisturbed
base:
  mode: flrac_aafc
  disturbance: {model: harmonic, joint: 1, amplitude: 0.0, omega: 1.0, phase: 0.0}
  controller_overrides: {aafc_estimator: diagonal}
grid:
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
