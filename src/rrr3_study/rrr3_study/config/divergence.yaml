# The divergence verdict (rrr3_study.divergence; docs/robustness.md), read with
# rrr3_common.params.load_node_settings. A run is diverged from the first step at which EITHER
#   the Cartesian position error |(x, y)_des - (x, y)_act| exceeds max_position_error_m, OR
#   the |phi| error exceeds max_orientation_error_rad, OR
#   at least saturation_fraction of the last saturation_window_steps steps had a clipped torque.
# The closed loop stops a diverged run there; every metrics dict carries diverged / diverged_reason.
max_position_error_m:
  default: 0.1
  description: "position error bound [m] (the butterfly's amplitude: beyond it the platform is off the whole path; a paper run stays below 3.4 mm, the stray burst (stray_burst.PAPER_BURST) peaks at 63 mm and recovers)"
  lo: 0.0
max_orientation_error_rad:
  default: 0.5
  description: "orientation error bound [rad] (29 deg; a paper run stays below 0.07 rad)"
  lo: 0.0
saturation_window_steps:
  default: 200
  description: "length of the sliding window of the saturation criterion [steps] (0.2 s at 1 kHz)"
  lo: 1
  hi: 1000000
saturation_fraction:
  default: 0.9
  description: "fraction of the window's steps with a clipped torque that makes a run diverged [-] (a paper run clips none; the 10 ms stray burst clips 10 of 200)"
  lo: 0.0
  hi: 1.0
