# Online IN: FLRAC-AAFC with the diagonal tuner (aafc_estimator: diagonal, off by default: IN
# per joint from each joint's own measured contraction), the cases of aafc_payload (payload 0 to
# +100 %, the paper's harmonic disturbance), every starting IN, 5 s. 5 x 6 = 30 runs
# (docs/adaptive-afc.md, "A diagonal IN").
name: aafc_diagonal_payload
base:
  mode: flrac_aafc
  disturbance: harmonic
  controller_overrides: {aafc_estimator: diagonal}
grid:
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  zip:
    plant_robot_overrides.payload_mass: [0.0, 1.6, 3.2, 4.8, 6.4, 8.0]
    plant_robot_overrides.payload_inertia: [0.0, 0.01634, 0.03268, 0.04902, 0.06536, 0.0817]
