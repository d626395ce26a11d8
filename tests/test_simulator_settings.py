"""The simulator's own settings that only the node can check: inconsistent diagnostics
thresholds ([warn, error] with warn > error) are refused at start-up as a package error,
``rrr3_sim.errors.PlantConfigError`` naming the rule, so that ``main`` reports ``refused to
start`` and exits 2 (a private rclpy.Context for the node; ``main`` in this process, its own
context, no subprocess)."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

from rrr3_common.entry_point import EXIT_REFUSED
from rrr3_sim.errors import PlantConfigError, SimError
from rrr3_sim.simulator_node import SimulatorNode, main

BAD = "diagnostics_deadline_misses"
MESSAGE = (r"simulator: bad diagnostics thresholds: diagnostics timing/deadline_misses: need "
           r"1 <= warn <= error, got \[50, 1\]")


def test_inconsistent_diagnostics_thresholds_are_a_package_error_naming_them(graph):
    ctx, _, _ = graph
    with pytest.raises(PlantConfigError, match=MESSAGE) as err:
        SimulatorNode(context=ctx, parameter_overrides=[Parameter(BAD, value=[50, 1])])
    assert isinstance(err.value, SimError)  # what main reports as a refused start


def test_main_refuses_to_start_with_them_and_exits_2(capfd):
    rc = main(["--ros-args", "-p", f"{BAD}:=[50, 1]"])
    err = capfd.readouterr().err
    assert rc == EXIT_REFUSED, err
    assert "refused to start" in err and "bad diagnostics thresholds" in err, err
    assert "Traceback" not in err and "NameError" not in err, err
