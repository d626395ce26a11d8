# Seeded Monte Carlo: the plant's platform mass and inertia drawn around robot.yaml's (controller
# nominal), FLRAC vs FLRAC-AFC, harmonic disturbance, 2 s. 2 modes x 12 draws = 24 runs.
name: model_mismatch_mc
base:
  disturbance: harmonic
  duration: 2.0
grid:
  mode: [flrac, flrac_afc]
monte_carlo:
  runs: 12
  seed: 11
  keys:
    plant_robot_overrides.platform_mass: {uniform: [6.0, 12.0]}
    plant_robot_overrides.platform_inertia: {uniform: [0.06, 0.12]}
figures:
  - {kind: curve, x: plant_robot_overrides.platform_mass, value: rms_pos_err_m, by: mode, file: model_mismatch_mc.png}
