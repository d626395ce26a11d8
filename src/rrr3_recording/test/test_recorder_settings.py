"""rrr3_recording.recorder_settings without ROS: the library's keywords take config/recorder.yaml's
defaults where None, the executable's own_loop and exit_on_done are off for the library, an empty
topic list (without all) and a missing output_dir are refused."""
from __future__ import annotations

from pathlib import Path

import pytest

from rrr3_common.params import load_node_settings
from rrr3_recording.errors import RecorderError
from rrr3_recording.recorder_settings import RecorderSettings


def test_keywords_take_the_files_defaults():
    cfg = load_node_settings("rrr3_recording", "recorder").defaults
    s = RecorderSettings.from_keywords("out/bag", None, "sqlite3", True, False, None, 0.5, None,
                                       None)
    assert s.output_dir == Path("out/bag") and s.storage == "sqlite3" and s.overwrite
    assert s.flush_period == 0.5 and s.discovery_timeout == cfg["discovery_timeout"]
    assert s.status_period == cfg["status_period"] and s.batches == cfg["batches"]
    assert not s.own_loop and not s.exit_on_done and s.topics is None
    assert RecorderSettings.from_keywords("b", ["clock"], "mcap", False, False, 1.0, 0.0, 0.0,
                                          True).batches is True


def test_the_executables_mapping():
    cfg = dict(load_node_settings("rrr3_recording", "recorder").defaults)
    cfg.update(output_dir="x", topics=None, own_loop=True, smoke_dir=None)
    s = RecorderSettings.from_mapping(cfg)
    assert s.own_loop and s.exit_on_done == bool(cfg["exit_on_done"])
    assert s.record_all == bool(cfg["all"])


def test_refused():
    with pytest.raises(RecorderError, match="no output_dir"):
        RecorderSettings.from_keywords(None, None, "mcap", False, False, None, None, None, None)
    with pytest.raises(RecorderError, match="the topic list is empty"):
        RecorderSettings.from_keywords("b", [], "mcap", False, False, None, None, None, None)
    assert RecorderSettings.from_keywords("b", [], "mcap", False, True, None, None, None,
                                          None).record_all
