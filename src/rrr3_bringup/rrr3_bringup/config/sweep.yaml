# The sweep executable's ROS parameters (rrr3_common.params.load_node_settings); the spec and the
# output folder are command-line arguments (`ros2 run rrr3_bringup sweep <spec.yaml> [-o folder]`).
# Entry format: see rrr3_sim simulator_node.yaml.
scheduler:
  default: ""
  description: "address of a dask.distributed scheduler (e.g. tcp://host:8786); empty: a local process pool [-]"
workers:
  default: 0
  description: "local pool processes; 0: the CPU count, 1: in this process (unused with a scheduler) [-]"
  lo: 0
  hi: 1024
engine:
  default: fast
  description: "closed loop of each run: fast (rrr3_study.fast_loop, compiled, equal to the reference to 1e-12) or reference (the classes step by step) [-]"
  choices: [fast, reference]
output_dir:
  default: "results/sweeps"
  description: "folder of the sweep folders (<output_dir>/<spec name>) when -o is not given [-]"
figures:
  default: true
  description: "write the spec's figures (heatmaps, curves) next to the rows [-]"
smoke_test:
  default: false
  description: "tiny job: a 2-run sweep of 0.02 s runs in a temporary folder [-]"
