# Online IN: a reference, not an estimator (docs/adaptive-afc.md, "References that know the
# best IN in hindsight"). FLRAC-AAFC's law with aafc_estimator: schedule: the starting IN for
# aafc_schedule_steps samples, then 0.6, the best of the fixed INs of aafc_frequency_20 in these
# cases, known beforehand: what K samples at the start cost. 20 N m on joint 1 at 20-200 rad/s;
# 2 starts x 4 K x 4 = 32 runs, 160 s (the compiled loop: reference_kernel). The oracle after
# 0.5 s against the fine grid: python -m rrr3_study.adaptive_afc_study - <folder> --oracle.
name: aafc_oracle
base:
  mode: flrac_aafc
  controller_overrides: {aafc_estimator: schedule, aafc_schedule_inertia: 0.6}
  disturbance: {model: harmonic, joint: 1, amplitude: 20.0, omega: 50.0, phase: 0.0}
grid:
  controller_overrides.afc_inertia: [0.05, 0.1]
  controller_overrides.aafc_schedule_steps: [4, 8, 12, 18]
  disturbance.omega: [20.0, 50.0, 100.0, 200.0]
