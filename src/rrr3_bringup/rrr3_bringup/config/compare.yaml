# The compare executable's ROS parameters (rrr3_common.params.load_node_settings); the inputs (bags,
# scenarios, SCENARIO:MODE), -o and --label are command-line arguments
# (`ros2 run rrr3_bringup compare <input>... [-o folder] [--label NAME ...]`).
# Entry format: see rrr3_sim simulator_node.yaml.
output_dir:
  default: "results/compare"
  description: "folder of comparison.md, comparison.csv, comparison.json and the overlay figures when -o is not given [-]"
duration:
  default: 0.0
  description: "simulated time of every scenario input [s]; 0 = each scenario's own duration (bags are as recorded)"
  lo: 0.0
  hi: 1.0e+4
engine:
  default: fast
  description: "closed loop of the scenario inputs: fast (rrr3_study.fast_loop, compiled; a plug-in law runs on the reference and its row says so) or reference [-]"
  choices: [fast, reference]
figures:
  default: true
  description: "write the overlay figures (<prefix>_error, _torques, _path and, with a disturbance or AFC, _disturbance .png) next to the table [-]"
prefix:
  default: compare
  description: "file prefix of the overlay figures [-]"
smoke_test:
  default: false
  description: "tiny job: two 0.02 s ROS-free runs (rac and flrac_afc on the demo scenario) compared in a temporary folder [-]"
