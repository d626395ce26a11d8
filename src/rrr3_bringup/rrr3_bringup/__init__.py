"""Bring-up of the 3-RRR cell: the runners (one-process cell, cell_processes, reproduce, report,
sweep) and the launch file."""

__all__: list[str] = []
