# Online IN: FLRAC-AFC (fixed IN) against FLRAC-AAFC (IN online, started from that IN), the harmonic
# disturbance of 40 N m on joint 1 at 1-200 rad/s, 5 s. 2 x 5 x 6 = 60 runs.
name: aafc_frequency_40
base:
  disturbance: {model: harmonic, joint: 1, amplitude: 40.0, omega: 50.0, phase: 0.0}
grid:
  mode: [flrac_afc, flrac_aafc]
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  disturbance.omega: [1.0, 5.0, 20.0, 50.0, 100.0, 200.0]
