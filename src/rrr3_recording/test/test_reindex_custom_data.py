"""reindex keeps what it does not rebuild: the custom_data entries of an intact bag (the
recorder's live coverage among them) survive a reindex, from metadata.yaml or, when that is gone,
from the copy a finalised bag holds in its storage file; a bag cut before it was finalised has
only reindex's own entry. Both storages; the bag opens in rosbags' AnyReader afterwards."""

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from rrr3_recording.recording import COVERAGE_KEY
from rrr3_recording.reindex import REINDEX_KEY, reindex

STORE = get_typestore(Stores.ROS2_JAZZY)
STR = STORE.types["std_msgs/msg/String"]
COVERAGE = json.dumps({"topics": {"/notes": {"highest": 9, "missing": 0}}, "dt_ns": 1000000})
STORAGES = [StoragePlugin.MCAP, StoragePlugin.SQLITE3]


def _bag(path: Path, storage, finalise: bool = True) -> Path:
    """Ten messages on /notes with the coverage and one more custom_data entry, closed (finalised)
    or left as a killed writer leaves it."""
    w = Writer(path, version=9, storage_plugin=storage)
    w.open()
    conn = w.add_connection("/notes", STR.__msgtype__, typestore=STORE)
    for k in range(10):
        w.write(conn, 1_000 + k, STORE.serialize_cdr(STR(data=f"note {k}"), STR.__msgtype__))
    w.set_custom_data(COVERAGE_KEY, COVERAGE)
    w.set_custom_data("site", "lab 2")
    if finalise:
        w.close()
    else:
        store: Any = w.storage  # rosbags' McapWriter or Sqlite3Writer
        if storage == StoragePlugin.MCAP:
            store.close_chunk()
            store.bio.flush()
        else:
            store.conn.commit()
    return path


def _custom(bag: Path) -> dict:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return meta.get("custom_data") or {}


def _opens(bag: Path) -> int:
    with AnyReader([bag], default_typestore=STORE) as reader:
        return sum(1 for _ in reader.messages())


@pytest.mark.parametrize("storage", STORAGES, ids=["mcap", "sqlite3"])
def test_an_intact_bag_keeps_its_custom_data(tmp_path, storage):
    bag = _bag(tmp_path / "bag", storage)
    result = reindex(bag)
    custom = _custom(bag)
    assert custom[COVERAGE_KEY] == COVERAGE and custom["site"] == "lab 2", custom
    assert json.loads(custom[REINDEX_KEY])["messages"] == 10
    assert result["kept_custom_data"] == sorted([COVERAGE_KEY, "site"])
    assert _opens(bag) == 10
    # again: the same entries, reindex's own written anew (one)
    reindex(bag)
    again = _custom(bag)
    assert set(again) == set(custom) and again[COVERAGE_KEY] == COVERAGE, again


@pytest.mark.parametrize("storage", STORAGES, ids=["mcap", "sqlite3"])
def test_metadata_yaml_wins_and_its_copy_in_the_storage_file_stands_in_for_it(tmp_path, storage):
    bag = _bag(tmp_path / "bag", storage)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["custom_data"]["site"] = "lab 3"
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    reindex(bag)
    assert _custom(bag)["site"] == "lab 3"          # metadata.yaml, edited, wins
    (bag / "metadata.yaml").unlink()                 # as the README's example does
    result = reindex(bag)
    custom = _custom(bag)
    # the storage file's copy, which the first reindex wrote from the edited metadata.yaml
    assert custom[COVERAGE_KEY] == COVERAGE and custom["site"] == "lab 3", custom
    assert result["kept_custom_data"] == sorted([COVERAGE_KEY, "site"])
    assert _opens(bag) == 10


@pytest.mark.parametrize("storage", STORAGES, ids=["mcap", "sqlite3"])
def test_a_bag_killed_before_it_was_finalised_has_only_reindexs_entry(tmp_path, storage):
    bag = _bag(tmp_path / "bag", storage, finalise=False)
    assert not (bag / "metadata.yaml").exists()
    result = reindex(bag)
    assert set(_custom(bag)) == {REINDEX_KEY} and result["kept_custom_data"] == []
    assert result["message_count"] == 10 and _opens(bag) == 10
