"""Testing one's own controller on the 3-RRR cell.

``run_cell_in_process(scenario, mode=..., controller_node=..., duration=...) -> CellResult``
(rrr3_testing.in_process) runs the simulator, the trajectory and a built-in mode, a plug-in law or
one's own rclpy node in one process, on a private rclpy context and DDS domain, in lockstep, and
hands back the trace, the metrics and a summary. The pytest plugin ``rrr3_testing``
(rrr3_testing.plugin, entry-point group ``pytest11``) gives the fixture ``rrr3_cell`` around it.

The names above are loaded on first use: importing this package (as pytest does with the plugin in
every session) imports neither rclpy nor the cell.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__all__ = ["CellError", "CellResult", "private_domain", "run_cell_in_process"]


def __getattr__(name: str) -> Any:
    """``rrr3_testing.run_cell_in_process`` and the other names of ``__all__``, from
    rrr3_testing.in_process on first use."""
    if name in __all__:
        return getattr(import_module(".in_process", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
