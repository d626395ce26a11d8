# The demo of `make demo`: the paper's butterfly (Eq. 33-34) on the home pose of robot.yaml, the
# paper's harmonic disturbance 20 sin(50 t) N m on joint 1 (the named disturbance `harmonic` of
# rrr3_sim config/disturbances.yaml), FLRAC-AFC, for the path's duration (trajectory.yaml: 5 s, the
# paper's run length), started on the path (config/scenario.yaml).
# Keys: rrr3_study.scenario.Scenario (the same scenario runs ROS-free or through the graph).
name: demo
mode: flrac_afc
disturbance: harmonic
