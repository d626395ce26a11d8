# The reindex executable's ROS parameters (rrr3_common.params.load_node_settings); its input is a
# command-line argument (the bag). Entry format: see rrr3_sim simulator_node.yaml.
smoke_test:
  default: false
  description: "tiny job: write a 10-message MCAP bag into a temporary folder, cut its end, reindex it [-]"
