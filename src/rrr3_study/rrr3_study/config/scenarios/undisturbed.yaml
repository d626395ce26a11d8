# The butterfly without disturbance, FLRAC-AFC, for the path's duration (trajectory.yaml), started on
# the path (config/scenario.yaml).
name: undisturbed
mode: flrac_afc
disturbance: none
