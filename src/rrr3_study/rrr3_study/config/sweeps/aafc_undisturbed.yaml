# Online IN: FLRAC-AFC (fixed IN) against FLRAC-AAFC without disturbance (amplitude 0), 5 s. 10 runs.
name: aafc_undisturbed
base:
  disturbance: {model: harmonic, joint: 1, amplitude: 0.0, omega: 1.0, phase: 0.0}
grid:
  mode: [flrac_afc, flrac_aafc]
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
