"""The ROS-free packages run in an interpreter where ROS cannot be imported.

ROS-free: every module of rrr3_model and rrr3_study, and the core modules of rrr3_sim and
rrr3_control: all but their ROS shell, the nodes (``*_node``), the standard-message outputs
(``standard_outputs``), the message conversions (``rrr3_control.conversions``), the controller's
setpoint intake (``rrr3_control.setpoint_intake``: it reads the messages) and the trajectory
executable's module (``rrr3_control.trajectory_main``, its node's ``main``). A fresh
interpreter gets a meta-path finder that refuses rclpy, rcl_interfaces, the rosidl and ament
modules, every message package (``*_msgs``, ``*_interfaces``), launch, and the ROS-side packages of
this workspace (rrr3_common, rrr3_msgs, rrr3_recording, rrr3_bringup); it then imports every
ROS-free module and runs a short closed loop on both engines, so an import hidden in a function body
that the run reaches fails too. The same finder refusing ``rclpy`` itself is checked, so the probe
cannot pass by not blocking anything.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

ROS_FREE_PACKAGES = ("rrr3_model", "rrr3_study")
CORE_OF = ("rrr3_sim", "rrr3_control")
TIMEOUT_S = 300.0

_PROBE = r'''
import importlib, importlib.abc, json, pkgutil, sys

BLOCKED_TOP = {"rclpy", "rcl_interfaces", "rcl", "rmw", "launch", "launch_ros",
               "ament_index_python", "builtin_interfaces", "rosgraph_msgs", "rpyutils",
               "rrr3_common", "rrr3_msgs", "rrr3_recording", "rrr3_bringup"}

def blocked(name):
    top = name.split(".")[0]
    return (top in BLOCKED_TOP or top.startswith(("rosidl", "ament_", "rcl_", "rmw_"))
            or top.endswith(("_msgs", "_interfaces", "_srvs")))

class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if blocked(name):
            raise ModuleNotFoundError(f"ROS module {name!r} refused (ROS-free probe)", name=name)
        return None

sys.meta_path.insert(0, Refuse())
mode = sys.argv[1]
if mode == "self-check":
    try:
        import rclpy  # noqa: F401
    except ModuleNotFoundError as exc:
        print(json.dumps({"refused": str(exc)}))
    else:
        print(json.dumps({"refused": ""}))
    sys.exit(0)

modules = []
for pkg in sys.argv[2].split(","):
    mod = importlib.import_module(pkg)
    modules.append(pkg)
    for info in pkgutil.walk_packages(mod.__path__, prefix=pkg + "."):
        modules.append(info.name)
core = []
for pkg in sys.argv[3].split(","):
    mod = importlib.import_module(pkg)
    core.append(pkg)
    for info in pkgutil.walk_packages(mod.__path__, prefix=pkg + "."):
        if not info.name.endswith(("_node", ".standard_outputs", ".conversions",
                                   ".setpoint_intake", ".trajectory_main")):
            core.append(info.name)
for name in modules + core:
    importlib.import_module(name)

from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.scenario import make_scenario

results = {}
for engine in ("reference", "fast"):
    _trace, metrics = run_closed_loop(make_scenario(mode="flrac_afc", duration=0.05), engine=engine)
    results[engine] = float(metrics["rms_pos_err_m"])
leaked = sorted(m for m in sys.modules if blocked(m))
print(json.dumps({"modules": modules + core, "rms": results, "leaked": leaked}))
'''


def _run(*args: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _PROBE, *args], capture_output=True, text=True,
                          timeout=TIMEOUT_S, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    assert proc.returncode == 0, f"the ROS-free probe failed:\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_probe_refuses_rclpy():
    assert "refused" in _run("self-check")["refused"]


@pytest.fixture(scope="module")
def probe() -> dict:
    return _run("modules", ",".join(ROS_FREE_PACKAGES), ",".join(CORE_OF))


def test_ros_free_packages_import_and_run_without_ros(probe):
    names = set(probe["modules"])
    for expected in ("rrr3_model.dynamics", "rrr3_study.closed_loop", "rrr3_study.fast_loop",
                     "rrr3_study.divergence", "rrr3_study.sweep", "rrr3_study.plots",
                     "rrr3_sim.plant", "rrr3_control.controllers"):
        assert expected in names, f"{expected} was not imported by the probe"
    assert not probe["leaked"], probe["leaked"]
    rms = probe["rms"]
    assert rms["reference"] > 0.0
    assert abs(rms["fast"] - rms["reference"]) <= 1e-9 * rms["reference"], rms
