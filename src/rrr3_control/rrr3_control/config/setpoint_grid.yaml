# The trajectory node's setpoint grid period: the node's default is controller.yaml's control_period
# (the value below; tests/test_params_schema.py checks it).
# Entry format (rrr3_model.schema): type, default, unit, description (unit in brackets), lo/hi
# (inclusive, every element), size, choices, read_only (default true). The one source of the
# defaults, the ROS declarations, the dataclass's field checks, docs/nodes.md and the --params-file
# files (tools/params_schema.py).

period:
  type: double
  default: 0.001
  unit: s
  description: setpoint grid period [s] (= the controller's control period)
  lo: 1.0e-06
  hi: 1.0
