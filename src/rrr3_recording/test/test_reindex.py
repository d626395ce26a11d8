"""reindex: a bag whose writer was killed (no metadata.yaml, an MCAP without summary, cut inside
a record; a sqlite3 file with committed rows) becomes a standard bag again (rosbags AnyReader,
mcap's indexed reader), holding every complete record; the command line."""

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from rrr3_recording.bag_io import read_messages
from rrr3_recording.errors import ReindexError
from rrr3_recording.reindex import REINDEX_KEY, main, reindex

STORE = get_typestore(Stores.ROS2_JAZZY)
STR = STORE.types["std_msgs/msg/String"]


def _killed_bag(path: Path, storage, n=300, flush_every=50):
    """Write n messages, flushing every ``flush_every`` as the recorder does, then stop without
    close(): returns the number of messages flushed (on disk)."""
    w = Writer(path, version=9, storage_plugin=storage)
    w.open()
    conn = w.add_connection("/notes", STR.__msgtype__, typestore=STORE)
    flushed = 0
    store: Any = w.storage  # rosbags' McapWriter or Sqlite3Writer
    for k in range(n):
        w.write(conn, 1_000 + k, STORE.serialize_cdr(STR(data=f"note {k}"), STR.__msgtype__))
        if (k + 1) % flush_every == 0:
            if storage == StoragePlugin.MCAP:
                store.close_chunk()
                store.bio.flush()
            else:
                store.conn.commit()
            flushed = k + 1
    if storage == StoragePlugin.MCAP:
        store.bio.flush()  # the OS has what was written; the process "dies" here
    return flushed


def test_cut_mcap_is_reindexed_and_opens_in_both_readers(tmp_path):
    from mcap.reader import make_reader

    bag = tmp_path / "bag"
    flushed = _killed_bag(bag, StoragePlugin.MCAP, n=280)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:-7])  # and the last write was cut mid-record
    assert not (bag / "metadata.yaml").exists()
    result = reindex(bag)
    assert result["truncated"] is True and result["message_count"] == flushed == 250
    msgs = read_messages(bag)
    assert [m.data for _, m in msgs["/notes"]] == [f"note {k}" for k in range(flushed)]
    with open(mcap, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == flushed
        assert sum(1 for _ in reader.iter_messages()) == flushed
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == [mcap.name] and meta["message_count"] == flushed
    tm = meta["topics_with_message_count"][0]["topic_metadata"]
    assert tm["type_description_hash"] == STORE.hash_rihs01("std_msgs/msg/String")
    assert json.loads(meta["custom_data"][REINDEX_KEY])["truncated"] is True
    assert not list(tmp_path.glob(".*reindex*"))  # no temporary left behind


def test_sqlite3_keeps_what_was_committed(tmp_path):
    bag = tmp_path / "bag"
    flushed = _killed_bag(bag, StoragePlugin.SQLITE3, n=130)
    result = reindex(bag)
    assert result["message_count"] == flushed == 100 and result["storage"] == "sqlite3"
    assert [m.data for _, m in read_messages(bag)["/notes"]] == [
        f"note {k}" for k in range(flushed)
    ]


def test_a_finalised_bag_is_rebuilt_identically(tmp_path):
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/notes", STR.__msgtype__, typestore=STORE)
        for k in range(20):
            w.write(conn, 10 + k, STORE.serialize_cdr(STR(data=str(k)), STR.__msgtype__))
    before = read_messages(bag)
    assert reindex(bag)["truncated"] is False
    after = read_messages(bag)
    assert [(t, m.data) for t, m in after["/notes"]] == [(t, m.data) for t, m in before["/notes"]]


def test_errors_and_command_line(tmp_path, capsys):
    with pytest.raises(ReindexError, match="holds no storage file"):
        reindex(tmp_path)
    with pytest.raises(ReindexError, match="not a directory"):
        reindex(tmp_path / "nope")
    bag = tmp_path / "bag"
    _killed_bag(bag, StoragePlugin.MCAP, n=100)
    assert main(["reindex", str(bag)]) == 0
    assert json.loads(capsys.readouterr().out)["message_count"] == 100
    assert main(["reindex", str(tmp_path / "nope")]) == 1
