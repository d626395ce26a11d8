# Online IN: FLRAC-AAFC with the diagonal tuner (aafc_estimator: diagonal, off by default), the
# cases of aafc_frequency_20 (20 N m on joint 1 at 1-200 rad/s), every starting IN, 5 s.
# 5 x 6 = 30 runs (docs/adaptive-afc.md, "A diagonal IN").
name: aafc_diagonal_frequency_20
base:
  mode: flrac_aafc
  disturbance: {model: harmonic, joint: 1, amplitude: 20.0, omega: 50.0, phase: 0.0}
  controller_overrides: {aafc_estimator: diagonal}
grid:
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  disturbance.omega: [1.0, 5.0, 20.0, 50.0, 100.0, 200.0]
