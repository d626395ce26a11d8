# The simulator's disturbance.* parameters: plant.yaml's disturbance mapping, flat (a harmonic or
# none; any other model as YAML text in `spec`). The node's defaults are plant.yaml's disturbance with
# the harmonic keys of disturbances.yaml `harmonic` (simulator_node.disturbance_parameters); the
# defaults below are those values (tests/test_params_schema.py checks it).
# Entry format (rrr3_model.schema): type, default, unit, description (unit in brackets), lo/hi
# (inclusive, every element), size, choices, read_only (default true). The one source of the
# defaults, the ROS declarations, the dataclass's field checks, docs/nodes.md and the --params-file
# files (tools/params_schema.py).

model:
  type: string
  default: none
  unit: '-'
  description: disturbance model on the active joints [-] (harmonic keys below; other models through disturbance.spec)
  choices: [none, harmonic, harmonics, step, noise]

joint:
  type: int
  default: 1
  unit: '-'
  description: 'harmonic disturbance: joint number (paper: 1) [-]'
  lo: 1
  hi: 3

amplitude:
  type: double
  default: 20.0
  unit: N m
  description: 'harmonic disturbance amplitude [N m] (paper: 20)'
  lo: -10000.0
  hi: 10000.0

omega:
  type: double
  default: 50.0
  unit: rad/s
  description: 'harmonic disturbance angular frequency [rad/s] (paper: 50)'
  lo: 0.0
  hi: 1000000.0

phase:
  type: double
  default: 0.0
  unit: rad
  description: harmonic disturbance phase [rad]
  lo: -100.0
  hi: 100.0

spec:
  type: string
  default: ''
  description: 'full disturbance mapping as YAML flow text, e.g. ''{model: step, time: 1.0, value: [5, 0, 0]}''; overrides the keys above when not empty [-]'
