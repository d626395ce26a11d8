"""Scenario.replace: the one way to copy a scenario with overrides (validated, unknown keys
refused)."""
from __future__ import annotations

import pytest

from rrr3_study.errors import ScenarioError
from rrr3_study.scenario import make_scenario


def test_replace_copies_with_overrides_and_validates():
    sc = make_scenario(mode="rac", duration=0.5, name="a")
    b = sc.replace(mode="flrac", duration=0.25)
    assert (b.mode, b.duration, b.name, b.disturbance) == ("flrac", 0.25, "a", sc.disturbance)
    assert sc.mode == "rac"  # frozen original untouched
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) \['mdoe'\]"):
        sc.replace(mdoe="rac")
    with pytest.raises(ScenarioError, match="duration must be a positive"):
        sc.replace(duration=-1.0)
