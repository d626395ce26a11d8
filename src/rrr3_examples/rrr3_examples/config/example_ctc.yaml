# Parameters of the example_ctc plug-in law (rrr3_examples.example_ctc), in the format of every
# parameter schema (rrr3_model.schema). The controller node declares them as example_ctc.<name>
# (-p example_ctc.kp:=[400.0, 400.0, 400.0]); a scenario sets them in controller_overrides as
# example_ctc.<name>.
#
# The error dynamics per joint are e'' + kd e' + kp e = 0 (exact model): kp = w^2, kd = 2 zeta w;
# the defaults are w = 20 rad/s, critically damped.
kp:
  type: double_array
  default: [400.0, 400.0, 400.0]
  unit: 1/s^2
  description: joint-space proportional gain per joint [1/s^2]
  lo: 0.0
  hi: 1.0e+6
  size: 3
kd:
  type: double_array
  default: [40.0, 40.0, 40.0]
  unit: 1/s
  description: joint-space derivative gain per joint [1/s]
  lo: 0.0
  hi: 1.0e+4
  size: 3
