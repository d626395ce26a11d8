# The report executable's ROS parameters (rrr3_common.params.load_node_settings); its inputs are
# command-line arguments (bags, -o, --label, --overlay). Entry format: see rrr3_sim simulator_node.yaml.
animation:
  default: false
  description: "also render each run's mechanism moving to <output>/animation.<animation_format> (rrr3_study.animation) [-]"
animation_format:
  default: gif
  description: "animation file format: gif (Pillow) or mp4 (needs the imageio-ffmpeg wheel) [-]"
  choices: [gif, mp4]
smoke_test:
  default: false
  description: "tiny job: record a 0.02 s cell run into a temporary folder and report on that bag [-]"
