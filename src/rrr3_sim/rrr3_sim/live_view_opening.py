"""Opening the simulator's live view from its settings (pure core: no ROS; the Foxglove SDK is
imported only when the view is on: ~0.15 s of CPU per start otherwise spent for nothing).

``open_live_view`` gives None when ``foxglove_port`` is 0, else a ``live_view.LiveView`` whose
rate, port and host are the settings' ``foxglove_rate_hz``, ``foxglove_port`` and
``foxglove_host``, whose trails have the length and decimation of ``robot_markers``
(``marker_trail_length``, ``marker_trail_decimation``), and whose scene and joint rates are those
of the node's standard outputs. ``desired_pose`` turns the trajectory's viewer pose (a
geometry_msgs/PoseStamped's position and orientation, read by attribute) into the view's desired
pose; ``opened_line`` is what the node logs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .live_view import LiveView

__all__ = ["open_live_view", "desired_pose", "opened_line"]


def open_live_view(settings: Mapping[str, Any], dt: float, joint_names: Sequence[str],
                   views: Any, path: Callable[[str, Any], Any], name: str) -> LiveView | None:
    """The live view of ``settings`` (module docstring) for a plant step ``dt`` [s]: ``views``
    gives ``joint_rates`` and ``mechanism`` (standard_outputs.SimulatorOutputs), ``path`` the
    trails' row (rrr3_common.visualization.path_marker), ``name`` the server's name. None when
    ``foxglove_port`` is 0; LiveViewError when the server cannot start."""
    if not settings["foxglove_port"]:
        return None
    from .live_view import LiveView

    return LiveView(port=int(settings["foxglove_port"]), host=str(settings["foxglove_host"]),
                    rate_hz=float(settings["foxglove_rate_hz"]), dt=dt,
                    joint_names=joint_names, joint_rates=views.joint_rates,
                    scene=views.mechanism, path=path,
                    trail_length=int(settings["marker_trail_length"]),
                    trail_decimation=int(settings["marker_trail_decimation"]), name=name)


def desired_pose(live: LiveView, stamp_ns: int, position: Any, orientation: Any) -> None:
    """Hand ``live`` the trajectory's viewer pose at ``stamp_ns`` [ns]: (x, y) of ``position``,
    the planar angle of the quaternion ``orientation`` (its z and w)."""
    from .live_view import planar_angle

    live.desired(stamp_ns, (position.x, position.y, planar_angle(orientation.z, orientation.w)))


def opened_line(live: LiveView, host: str) -> str:
    """The node's log line of an opened view."""
    return (f"live view: Foxglove server on ws://{host}:{live.port} (a sample every "
            f"{live.every} steps)")
