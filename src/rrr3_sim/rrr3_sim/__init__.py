"""Plant of the 3-RRR cell: integrator, disturbances, torque limits (pure core) and the simulator
node (ROS shell)."""

__all__: list[str] = []
