# The play executable's ROS parameters (rrr3_common.params.load_node_settings); the bag is its
# command-line argument (or the bag parameter). Entry format: see rrr3_sim simulator_node.yaml.
bag:
  default: ""
  description: "rosbag2 bag directory to play (MCAP or sqlite3) when no bag is given as the command-line argument; '' = the argument [-]"
rate:
  default: 1.0
  description: "playback speed: the recorded receive-time intervals are divided by it (2.0 plays twice as fast) [-]"
  lo: 1.0e-3
  hi: 1.0e+3
clock:
  default: true
  description: "publish /clock (rosgraph_msgs/Clock) carrying the bag time, clock_rate times per second of wall time, as ros2 bag play --clock; a /clock recorded in the bag is then not played (false: it is played like any topic) [-]"
clock_rate:
  default: 100.0
  description: "how often /clock is published with clock true [Hz wall]"
  lo: 1.0
  hi: 1.0e+4
topics:
  default: [""]
  description: "topics to play (relative names are taken as absolute, as stored in bags); [''] = every topic of the bag; a name the bag lacks is an error [-]"
start_offset:
  default: 0.0
  description: "start this far into the bag, from its first receive time [s of bag time]"
  lo: 0.0
  hi: 1.0e+9
loop:
  default: false
  description: "play the bag again from start_offset after its end, until stopped [-]"
delay:
  default: 0.0
  description: "wait this long after the publishers are made before the first message, so that subscribers can match them (as ros2 bag play --delay) [s wall]"
  lo: 0.0
  hi: 3600.0
smoke_test:
  default: false
  description: "with no bag given: write an 11-message bag into a temporary folder and play it (ends by itself) [-]"
