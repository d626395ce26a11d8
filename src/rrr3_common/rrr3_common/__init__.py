"""ROS-side helpers shared by the nodes of several packages (parameters, QoS, stamps; no
physics)."""

__all__: list[str] = []
