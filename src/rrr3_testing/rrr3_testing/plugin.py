"""The pytest plugin ``rrr3_testing`` (entry-point group ``pytest11``): fixtures that run the
cell in the test's process (rrr3_testing.in_process).

* ``rrr3_cell``: a factory, ``rrr3_cell(scenario=None, *, mode=..., controller_node=...,
  duration=..., disturbance=..., **more) -> CellResult`` (``run_cell_in_process``'s arguments);
  each call is one whole run (nodes made, run in lockstep, torn down) on the session's domain.
  ``rrr3_cell.runs`` lists the results of the test's runs; a failed test's report carries one
  line per run (``CellResult.describe``).
* ``rrr3_domain``: the DDS domain of the session's runs (``private_domain``: one of the process's
  own, locked for its life).

Importing this module imports pytest only: rclpy and the cell are imported by the fixtures. A
session leaves the plugin out with ``-p no:rrr3_testing``.
"""

from __future__ import annotations

from collections.abc import Generator, Iterator
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from .in_process import CellResult

__all__ = ["CellRunner", "rrr3_cell", "rrr3_domain"]

#: the test's CellRunner, for its report
_RUNNER = pytest.StashKey["CellRunner"]()


class CellRunner:
    """The ``rrr3_cell`` fixture's object: ``__call__`` is ``run_cell_in_process`` on
    ``domain_id``; ``runs`` the results so far."""

    def __init__(self, domain_id: int):
        self.domain_id = domain_id
        self.runs: list[CellResult] = []

    def __call__(self, scenario: Any = None, **kwargs: Any) -> CellResult:
        from .in_process import run_cell_in_process

        kwargs.setdefault("domain_id", self.domain_id)
        result = run_cell_in_process(scenario, **kwargs)
        self.runs.append(result)
        return result


@pytest.fixture(scope="session")
def rrr3_domain() -> int:
    """The DDS domain id of the session's in-process cells (one of the process's own)."""
    from .in_process import private_domain

    return private_domain()


@pytest.fixture
def rrr3_cell(request: pytest.FixtureRequest, rrr3_domain: int) -> Iterator[CellRunner]:
    """A factory of in-process cell runs (module docstring)."""
    runner = CellRunner(rrr3_domain)
    request.node.stash[_RUNNER] = runner
    yield runner


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]
                              ) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    """A failed test that ran cells: one line per run in its report (section 'rrr3_cell')."""
    report = yield
    runner = item.stash.get(_RUNNER, None)
    if runner is not None and runner.runs and call.when == "call" and report.failed:
        report.sections.append(("rrr3_cell", "\n".join(r.describe() for r in runner.runs)))
    return report
