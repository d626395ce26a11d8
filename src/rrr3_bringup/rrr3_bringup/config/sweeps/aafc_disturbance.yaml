# Issue 12: FLRAC-AFC (fixed IN) against FLRAC-AAFC (IN online, started from that IN), the harmonic
# disturbance on joint 1 at 1-200 rad/s and 0-40 N m, 5 s. 6 x 3 x 2 x 8 = 288 runs.
name: aafc_disturbance
base:
  disturbance: harmonic
grid:
  mode: [flrac_afc, flrac_aafc]
  controller_overrides.afc_inertia: [0.05, 0.1, 0.2, 0.4, 0.6, 0.7, 0.8, 1.0]
  disturbance.omega: [1.0, 5.0, 20.0, 50.0, 100.0, 200.0]
  disturbance.amplitude: [0.0, 20.0, 40.0]
