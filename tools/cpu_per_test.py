"""A pytest plugin that writes the CPU time of every test, of the pytest process and of the child
processes it waited for, to a JSON-lines file (docs/testing.md, "Where the time goes").

``tools/run_tests.sh`` loads it in every suite when ``RRR3_CPU_LOG`` names the file::

    RRR3_CPU_LOG=/tmp/cpu.jsonl make test

and sum it up with ``python tools/cpu_per_test.py /tmp/cpu.jsonl``. A line per test phase
(setup, call, teardown): ``{"nodeid", "when", "cpu_s", "wall_s", "worker"}``. The children's time
counts once they have been waited for (``RUSAGE_CHILDREN``); a process a fixture starts and a
later test reaps is counted in the later test.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from collections import defaultdict
from collections.abc import Generator
from typing import Any

import pytest

__all__ = ["pytest_runtest_setup", "pytest_runtest_call", "pytest_runtest_teardown", "summary"]


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _measure(item: pytest.Item, when: str) -> Generator[None, Any, None]:
    path = os.environ.get("RRR3_CPU_LOG")
    c0, t0 = _cpu(), time.monotonic()
    yield
    if path:
        line = {"nodeid": item.nodeid, "when": when, "cpu_s": round(_cpu() - c0, 3),
                "wall_s": round(time.monotonic() - t0, 3),
                "worker": os.environ.get("PYTEST_XDIST_WORKER", "main"),
                "rootdir": str(item.config.rootpath)}
        with open(path, "a", encoding="utf-8") as f:
            f.write(json.dumps(line) + "\n")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item: pytest.Item) -> Generator[None, Any, None]:
    """CPU and wall time of the test's setup."""
    yield from _measure(item, "setup")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Generator[None, Any, None]:
    """CPU and wall time of the test itself."""
    yield from _measure(item, "call")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item: pytest.Item) -> Generator[None, Any, None]:
    """CPU and wall time of the test's teardown."""
    yield from _measure(item, "teardown")


def summary(path: str, top: int = 40) -> str:
    """The sums per suite and the ``top`` tests by CPU, as text."""
    per_test: dict[tuple[str, str], float] = defaultdict(float)
    per_wall: dict[tuple[str, str], float] = defaultdict(float)
    per_suite: dict[str, float] = defaultdict(float)
    with open(path, encoding="utf-8") as f:
        for raw in f:
            rec = json.loads(raw)
            key = (os.path.basename(rec["rootdir"]), rec["nodeid"])
            per_test[key] += rec["cpu_s"]
            per_wall[key] += rec["wall_s"]
            suite = rec["nodeid"].split("/")[0] if "/" in rec["nodeid"] else rec["nodeid"]
            per_suite[f"{key[0]}:{suite}"] += rec["cpu_s"]
    lines = [f"total CPU over every test: {sum(per_test.values()):.1f} s"]
    lines += [f"  {s:50s} {c:8.1f} s" for s, c in sorted(per_suite.items(), key=lambda x: -x[1])]
    lines.append(f"top {top} tests by CPU [s] (wall [s]):")
    for key, c in sorted(per_test.items(), key=lambda x: -x[1])[:top]:
        lines.append(f"  {c:7.1f} ({per_wall[key]:6.1f})  {key[1]}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(summary(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 40))
