# Online IN, ablation: RAC-AFC (linear PD outer loop, fixed IN) against RAC-AAFC (IN online, started
# from that IN), the harmonic disturbance of 20 N m on joint 1 at 1-200 rad/s, 5 s.
# 2 x 5 x 6 = 60 runs.
name: aafc_rac
base:
  disturbance: {model: harmonic, joint: 1, amplitude: 20.0, omega: 50.0, phase: 0.0}
grid:
  mode: [rac_afc, rac_aafc]
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  disturbance.omega: [1.0, 5.0, 20.0, 50.0, 100.0, 200.0]
