"""Recording of the 3-RRR cell: the recorder node, bag reading, reindexing and per-step coverage."""

__all__: list[str] = []
