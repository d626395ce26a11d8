# The trajectory node's own parameters (rrr3_common.params.load_node_settings): what
# ButterflyParams (trajectory.yaml) does not hold. The setpoint grid period defaults to the
# controller's control_period (controller.yaml). Entry format: see rrr3_sim simulator_node.yaml.
lookahead:
  default: 0.05
  description: "publish setpoints this far ahead of /clock [s of simulation]; must cover the simulator's clock_decimation periods"
  lo: 0.0
  hi: 100.0
marker_rate:
  default: 30.0
  description: "publish /setpoint/pose (PoseStamped, the desired pose at the /clock time) at this rate; 0 = off [Hz of simulation time]"
  lo: 0.0
  hi: 1.0e+4
path_marker_rate:
  default: 1.0
  description: "publish the whole desired path on /robot_markers (namespace desired_path, frame world) at the first /clock and then at this rate; 0 = off [Hz of simulation time]"
  lo: 0.0
  hi: 1000.0
smoke_test:
  default: false
  description: "executables contract: accepted; the trajectory node runs until stopped either way [-]"
