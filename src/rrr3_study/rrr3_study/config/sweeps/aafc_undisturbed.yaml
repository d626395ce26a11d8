# Online IN: FLRAC-AFC (fixed IN) against FLRAC-AAFC without disturbance (amplitude 0), 5 s. 10 runs.
name: aafc_undisturbed
base:
  # the contraction tuner's start options: first stairs, pooled measurement and first growth
  # (docs/adaptive-afc.md); no effect on the fixed-IN runs
  controller_overrides: {aafc_start_stair_samples: 4, aafc_pool_forgetting: 0.95,
                         aafc_start_step_factor: 2.0}
  disturbance: {model: harmonic, joint: 1, amplitude: 0.0, omega: 1.0, phase: 0.0}
grid:
  mode: [flrac_afc, flrac_aafc]
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
