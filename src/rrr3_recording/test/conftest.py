"""Set-up of this package's suite when pytest-xdist runs it (tools/run_tests.sh: ``-n 2``).

* Each worker takes a DDS domain of its own, locked for its life (rrr3_bringup.isolation),
  whatever ROS_DOMAIN_ID the controlling pytest process was given: the recorder tests of two
  workers never see each other's graphs. Their child processes inherit it. Without xdist the
  suite keeps the caller's domain (tools/run_tests.sh locks one per suite).
* The longest tests (the recorder beside the cell's processes: ~1 min each) start first, so that
  no worker takes one of them last and ends the run alone (docs/testing.md).
"""
from __future__ import annotations

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    from rrr3_bringup.isolation import isolate

    os.environ.pop("ROS_DOMAIN_ID", None)
    isolate()

#: Test files whose tests the workers start first, in this order (a scheduling hint only).
START_FIRST = ("test_recorder_processes.py", "test_recorder.py")


def _start_rank(nodeid: str) -> int:
    name = os.path.basename(nodeid.partition("::")[0])
    return START_FIRST.index(name) if name in START_FIRST else len(START_FIRST)


def pytest_collection_modifyitems(items: list) -> None:
    if os.environ.get("PYTEST_XDIST_WORKER"):  # every worker sorts alike: one collection
        items.sort(key=lambda item: _start_rank(item.nodeid))
