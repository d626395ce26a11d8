# Defaults of every scenario (rrr3_study.scenario): a scenario file or make_scenario() call names
# only what differs from these.  mode, duration and disturbance are NOT here: a scenario that leaves
# them out takes the owner's packaged value (rrr3_control controller.yaml `mode`, rrr3_control
# trajectory.yaml `duration`, rrr3_sim plant.yaml `disturbance`).

# on_path: start at the path's pose and velocity at t = 0 (the paper's run is on the path from the
# start); rest: the path's start pose at zero velocity.
initial_state: on_path
initial_offset: [0.0, 0.0, 0.0]     # added to the start pose [m, m, rad]
controller_overrides: {}            # rrr3_control controller.yaml keys
controller_model_overrides: {}      # robot.yaml keys (+ payload_mass, payload_inertia), the controller's model
plant_robot_overrides: {}           # robot.yaml keys (+ payload_mass, payload_inertia), the plant's robot;
                                    # its home_pose and working_modes are the trajectory's and the model's
trajectory_overrides: {}            # rrr3_control trajectory.yaml keys (home_pose: see plant_robot_overrides)
plant_overrides: {}                 # rrr3_sim plant.yaml keys
sensor_overrides: {}                # rrr3_sim config/sensors.yaml keys ({} = exact sensors)
divergence_overrides: {}            # rrr3_bringup config/divergence.yaml keys (the verdict)
name: ""
