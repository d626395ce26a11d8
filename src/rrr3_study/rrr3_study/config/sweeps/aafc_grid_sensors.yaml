# The fine grid of fixed IN (diagonal IN = c I) beside the fixed INs of aafc_sensors
# {0.05, 0.1, 0.6, 0.7, 1.0}: together 0.05-0.7 in steps of 0.05 and 1.0, where the study
# (python -m rrr3_study.adaptive_afc_study, docs/adaptive-afc.md) finds each case's best fixed IN,
# over the whole run and after 0.5 s. 10 x 5 = 50 runs.
name: aafc_grid_sensors
base:
  disturbance: harmonic
grid:
  mode: [flrac_afc]
  controller_overrides.afc_inertia: [0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.65]
  zip:
    sensor_overrides.acceleration: [exact, finite_difference, accelerometer, accelerometer, accelerometer]
    sensor_overrides.accelerometer_noise_density: [0.0, 0.0, 0.01, 0.03, 0.1]
    sensor_overrides.seed: [1, 1, 1, 1, 1]
