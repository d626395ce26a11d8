# The reproduce executable's ROS parameters (rrr3_common.params.load_node_settings); the same as
# its --output / --duration arguments. Entry format: see rrr3_sim simulator_node.yaml.
output_dir:
  default: results/reproduction
  description: "results folder (one sub-folder per run, metrics.json, table.md, overlays) [-]"
duration:
  default: 0.0
  description: "simulated time per run [s]; 0 = the path's duration (rrr3_control trajectory.yaml)"
  lo: 0.0
  hi: 1.0e+4
figures:
  default: true
  description: "the paper-style figures of every run and the overlays; false: metrics.json, table.md and runs.json only (the numbers are the same either way) [-]"
smoke_test:
  default: false
  description: "tiny job: one 0.02 s run (flrac_afc, harmonic) into a temporary folder [-]"
domain_id:
  default: -1
  description: "DDS domain of the run; -1 = ROS_DOMAIN_ID if set, else a free one of its own (rrr3_bringup.isolation, docs/processes.md) [-]"
  lo: -1
  hi: 232
