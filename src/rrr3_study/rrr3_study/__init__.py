"""ROS-free studies of the 3-RRR cell.

Scenarios, the closed loop (reference and compiled engines), divergence and metrics, sweeps and
their figures, plots, animation and the adaptive-AFC study. Nothing here imports ROS.
"""

__all__: list[str] = []
