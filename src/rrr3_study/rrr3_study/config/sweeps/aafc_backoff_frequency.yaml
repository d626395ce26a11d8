# Online IN: FLRAC-AAFC with the contraction tuner's back-off on (aafc_backoff 0.9, release 1.003 per
# stair; off by default), the cases of aafc_frequency_20 (20 N m on joint 1 at 1-200 rad/s), every
# starting IN, 5 s. 5 x 6 = 30 runs (docs/adaptive-afc.md: it fixes 100-200 rad/s, it costs with
# accelerometer noise: aafc_backoff_sensors).
name: aafc_backoff_frequency
base:
  mode: flrac_aafc
  disturbance: {model: harmonic, joint: 1, amplitude: 20.0, omega: 50.0, phase: 0.0}
  # the back-off on the tuner without its start options (first stairs, pooled measurement and
  # first growth, on by default): the back-off is the other answer to the same sawtooth
  controller_overrides: {aafc_backoff: 0.9, aafc_backoff_release: 1.003,
                         aafc_start_stair_samples: 6, aafc_pool_forgetting: 0.0,
                         aafc_start_step_factor: 0.0}
grid:
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  disturbance.omega: [1.0, 5.0, 20.0, 50.0, 100.0, 200.0]
