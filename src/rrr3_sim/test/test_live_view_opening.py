"""live_view_opening: no view (and no Foxglove import) when foxglove_port is 0; the desired
pose of a PoseStamped-like message; the log line; save_summary's path and error (pure core, no
ROS)."""

import math
import subprocess
import sys
from types import SimpleNamespace

from rrr3_sim.live_view_opening import desired_pose, open_live_view, opened_line
from rrr3_sim.run_report import save_summary


def test_port_zero_opens_nothing_and_imports_no_foxglove():
    code = ("import sys\nfrom rrr3_sim.live_view_opening import open_live_view\n"
            "assert open_live_view({'foxglove_port': 0}, 1e-3, [], None, None, 'x') is None\n"
            "print('foxglove' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip()
    assert out == "False"
    assert open_live_view({"foxglove_port": 0}, 1e-3, [], None, lambda *_: None, "x") is None


def test_the_desired_pose_is_the_planar_angle_of_the_quaternion():
    got = []
    live = SimpleNamespace(desired=lambda ns, pose: got.append((ns, pose)), port=8765, every=33)
    phi = -1.9635
    desired_pose(live, 7, SimpleNamespace(x=0.5, y=0.3),  # type: ignore[arg-type]
                 SimpleNamespace(z=math.sin(phi / 2), w=math.cos(phi / 2)))
    (ns, pose), = got
    assert ns == 7 and pose[:2] == (0.5, 0.3) and math.isclose(pose[2], phi, abs_tol=1e-12)
    assert opened_line(live, "127.0.0.1") == (  # type: ignore[arg-type]
        "live view: Foxglove server on ws://127.0.0.1:8765 (a sample every 33 steps)")


def test_save_summary_writes_or_says_why_not(tmp_path):
    calls = []

    def summary():
        calls.append(1)
        return {"steps": 3}

    assert save_summary("", summary) == (None, None) and not calls  # nothing computed
    path = str(tmp_path / "s.json")
    assert save_summary(path, summary) == (path, None)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    written, error = save_summary(str(blocker / "s.json"), summary)
    assert written is None and error is not None and "cannot write summary_path" in error
