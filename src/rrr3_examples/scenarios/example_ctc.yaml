# A scenario running the example plug-in law (any runner takes it by path: the ROS-free loop,
# `cell --ros-args -p scenario:=<this file>`, cell_processes, a sweep's base):
#   python -m rrr3_study.closed_loop run src/rrr3_examples/scenarios/example_ctc.yaml
name: example_ctc
mode: example_ctc
disturbance: harmonic
duration: 1.0
controller_overrides:
  example_ctc.kp: [400.0, 400.0, 400.0]
  example_ctc.kd: [40.0, 40.0, 40.0]
