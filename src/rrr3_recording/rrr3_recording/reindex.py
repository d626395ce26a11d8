"""``reindex``: rebuild a bag's ``metadata.yaml`` from whatever its storage file holds, like
``ros2 bag reindex`` (which this ROS-from-PyPI install lacks), e.g. after a recorder was killed.

    ros2 run rrr3_recording reindex BAG [--storage mcap|sqlite3]

What it reads:

* MCAP: the mcap library's stream reader, record by record from the start, stopping at the first
  record the file does not hold whole (a kill -9 cut it): every complete chunk's schemas,
  channels (with their ``offered_qos_profiles``) and messages (log time, CDR bytes);
* sqlite3: the tables (topics, message_definitions, messages) of what was committed (an
  interrupted transaction is rolled back by sqlite itself).

What it writes: the same records through rosbags' writer, metadata format version 9, into a
temporary bag next to the original, then moved into place: the storage file keeps its name (now
with a summary and footer, which rosbags' AnyReader and mcap's indexed reader need) and
``metadata.yaml`` is what ``ros2 bag record`` would have written for those messages. Message
bytes and timestamps are unchanged; a topic's type hash is the stored one (sqlite3), else
rosbags' RIHS01 computation from the stored message definition. ``custom_data`` gains
``rrr3_reindex`` (JSON: messages recovered, bytes of the file read, whether it was cut) and keeps
every other entry the bag had, which reindex cannot rebuild from the messages (the recorder's live
coverage, ``rrr3_recorder.coverage``): from the bag's ``metadata.yaml`` when there is a readable
one, else from the copy a finalised bag holds in its storage file (the MCAP ``rosbag2`` metadata
record, the sqlite3 ``metadata`` table; what ``rm metadata.yaml`` leaves). A bag cut before it
was finalised holds neither: its custom_data is ``rrr3_reindex`` alone.

Pure file I/O, no ROS (the executable's parameter handling comes from rrr3_common.entry_point).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .bag_io import ROSBAG2_VERSION
from .errors import ReindexError

__all__ = ["reindex", "recover_mcap", "recover_sqlite3", "kept_custom_data", "REINDEX_KEY",
           "main"]

#: custom_data key written by reindex (JSON).
REINDEX_KEY = "rrr3_reindex"

#: (topic, msgtype, serialization format, message definition text, definition encoding,
#:  rihs01 or '', offered QoS profiles (rosbags Qos list))
Channel = tuple[str, str, str, str, str, str, list]


def _rihs01(msgtype: str, text: str, encoding: str) -> str:
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    types = get_types_from_msg(text, msgtype) if encoding == "ros2msg" else get_types_from_idl(text)
    store.register(types)
    return store.hash_rihs01(msgtype)


def recover_mcap(
    path: str | Path,
) -> tuple[dict[int, Channel], list[tuple[int, int, bytes]], dict[str, Any]]:
    """Complete records of an MCAP file, however it ends.

    Returns (channels: id -> Channel, messages: [(channel id, log time ns, data)] in file order,
    info: bytes_read, file_size, truncated (bool), error (str or None), serialized_metadata (the
    metadata.yaml text a finalised rosbag2 MCAP file holds in its ``rosbag2`` metadata record,
    or None))."""
    from mcap.records import Channel as McapChannel
    from mcap.records import Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2.metadata import parse_qos

    path = Path(path)
    size = path.stat().st_size
    schemas: dict[int, Any] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[int, int, bytes]] = []
    info: dict[str, Any] = {"file_size": size, "truncated": False, "error": None,
                            "serialized_metadata": None}
    with open(path, "rb") as fh:
        reader = StreamReader(fh, record_size_limit=size + 1)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, McapChannel):
                    sch = schemas.get(rec.schema_id)
                    if sch is None:
                        raise ReindexError(
                            f"{path}: channel {rec.topic!r} names an unknown schema {rec.schema_id}"
                        )
                    qos_text = rec.metadata.get("offered_qos_profiles", "")
                    channels[rec.id] = (
                        rec.topic,
                        sch.name,
                        rec.message_encoding,
                        sch.data.decode(),
                        sch.encoding,
                        "",
                        parse_qos(qos_text) if qos_text else [],
                    )
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    messages.append((rec.channel_id, rec.log_time, bytes(rec.data)))
                elif isinstance(rec, Metadata) and rec.name == "rosbag2":
                    info["serialized_metadata"] = rec.metadata.get("serialized_metadata")
        except ReindexError:
            raise
        except Exception as exc:  # noqa: BLE001 - any decoding error marks the end of what is whole
            info["truncated"] = True
            info["error"] = f"{type(exc).__name__}: {exc}"
        info["bytes_read"] = fh.tell() if not info["truncated"] else None
    return channels, messages, info


def recover_sqlite3(
    path: str | Path,
) -> tuple[dict[int, Channel], Iterator[tuple[int, int, bytes]], dict[str, Any]]:
    """Topics and committed messages of a rosbag2 sqlite3 file (schema 3 or 4)."""
    path = Path(path)
    con = sqlite3.connect(str(path))  # rolls back a hot journal of an interrupted transaction
    try:
        cols = {row[1] for row in con.execute("PRAGMA table_info(topics)")}
        has_hash = "type_description_hash" in cols
        defs: dict[str, tuple[str, str]] = {}
        if con.execute(
            "SELECT name FROM sqlite_master WHERE name='message_definitions'"
        ).fetchone():
            for typ, enc, text in con.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            ):
                defs[typ] = (text, enc)
        from rosbags.rosbag2.metadata import parse_qos

        channels: dict[int, Channel] = {}
        query = (
            "SELECT id, name, type, serialization_format, offered_qos_profiles"
            + (", type_description_hash" if has_hash else "")
            + " FROM topics"
        )
        for row in con.execute(query):
            tid, name, typ, fmt, qos = row[:5]
            text, enc = defs.get(typ, ("", "ros2msg"))
            channels[tid] = (
                name,
                typ,
                fmt,
                text,
                enc,
                row[5] if has_hash else "",
                parse_qos(qos) if qos else [],
            )
        messages = con.execute(
            "SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id"
        ).fetchall()
        serialized = None
        if con.execute("SELECT name FROM sqlite_master WHERE name='metadata'").fetchone():
            row = con.execute("SELECT metadata FROM metadata ORDER BY rowid DESC").fetchone()
            serialized = row[0] if row else None
    except sqlite3.DatabaseError as exc:
        raise ReindexError(f"{path}: cannot read the sqlite3 tables: {exc}") from exc
    finally:
        con.close()
    return (
        channels,
        iter((t, ts, bytes(d)) for t, ts, d in messages),
        {"file_size": path.stat().st_size, "truncated": False, "error": None,
         "serialized_metadata": serialized},
    )


def _custom_data_of(text: str) -> dict[str, str] | None:
    """custom_data of a metadata.yaml text, or of the storage file's copy (the same mapping
    without the ``rosbag2_bagfile_information`` level); None: unreadable, or none in it."""
    import yaml

    try:
        doc = yaml.safe_load(text)
        info = doc.get("rosbag2_bagfile_information", doc)
        custom = info.get("custom_data")
    except (yaml.YAMLError, TypeError, AttributeError):
        return None
    if not isinstance(custom, dict):
        return None
    return {str(k): str(v) for k, v in custom.items()}


def kept_custom_data(bag: Path, serialized_metadata: str | None) -> dict[str, str]:
    """The custom_data entries reindex keeps (module docstring): those of ``bag``'s
    metadata.yaml when readable, else those of the storage file's ``serialized_metadata``;
    never ``REINDEX_KEY`` (written anew). {} when there are none."""
    custom = None
    meta = bag / "metadata.yaml"
    if meta.is_file():
        try:
            custom = _custom_data_of(meta.read_text())
        except (OSError, UnicodeDecodeError):
            custom = None
    if custom is None and serialized_metadata:
        custom = _custom_data_of(serialized_metadata)
    return {k: v for k, v in (custom or {}).items() if k != REINDEX_KEY}


def _storage_file(bag: Path, storage: str | None) -> tuple[Path, str]:
    found = {"mcap": sorted(bag.glob("*.mcap")), "sqlite3": sorted(bag.glob("*.db3"))}
    kinds = [storage] if storage else [k for k, v in found.items() if v]
    if storage and storage not in found:
        raise ReindexError(f"reindex: storage {storage!r} is not one of {sorted(found)}")
    if not kinds or not found[kinds[0]]:
        raise ReindexError(f"reindex: {bag} holds no storage file (*.mcap or *.db3)")
    if len(kinds) > 1:
        raise ReindexError(f"reindex: {bag} holds both MCAP and sqlite3 files; give --storage")
    files = found[kinds[0]]
    if len(files) > 1:
        raise ReindexError(
            f"reindex: {bag} holds {len(files)} {kinds[0]} files ({[f.name for f in files]}); "
            "a split bag is not supported"
        )
    return files[0], kinds[0]


def reindex(bag: str | Path, storage: str | None = None) -> dict[str, Any]:
    """Rebuild ``bag``'s metadata.yaml (and an MCAP file's summary) from its storage file.

    Returns {storage, file, message_count, topics: {topic: count}, truncated, error, start_ns,
    end_ns, kept_custom_data: [the custom_data keys kept]}. Raises ReindexError when the bag has
    no (or several, or an unreadable) storage file.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    bag = Path(bag).absolute()
    if not bag.is_dir():
        raise ReindexError(f"reindex: {bag} is not a directory")
    file, kind = _storage_file(bag, storage)
    channels, messages, info = recover_mcap(file) if kind == "mcap" else recover_sqlite3(file)
    kept = kept_custom_data(bag, info.get("serialized_metadata"))
    work = bag.parent / f".{bag.name}.reindex"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    tmp_bag = work / file.stem  # rosbags names its file <dir>.<ext>: the original name
    counts: dict[str, int] = {}
    start, end = None, None
    try:
        writer = Writer(
            tmp_bag, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin[kind.upper()]
        )
        writer.open()
        conns = {}
        fallback = None
        for cid, (topic, typ, fmt, text, enc, rihs01, qos) in sorted(channels.items()):
            if text:
                conns[cid] = writer.add_connection(
                    topic,
                    typ,
                    msgdef=text,
                    rihs01=rihs01 or _rihs01(typ, text, enc),
                    serialization_format=fmt,
                    offered_qos_profiles=qos,
                )
            else:  # no stored definition: Jazzy's types and the installed rrr3_msgs
                from .bag_io import fallback_typestore

                fallback = fallback or fallback_typestore()
                conns[cid] = writer.add_connection(
                    topic,
                    typ,
                    typestore=fallback,
                    serialization_format=fmt,
                    offered_qos_profiles=qos,
                )
        for cid, ts, data in messages:
            conn = conns.get(cid)
            if conn is None:
                continue
            writer.write(conn, ts, data)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            start = ts if start is None else min(start, ts)
            end = ts if end is None else max(end, ts)
        result = {
            "storage": kind,
            "file": file.name,
            "message_count": sum(counts.values()),
            "topics": counts,
            "truncated": bool(info["truncated"]),
            "error": info["error"],
            "start_ns": start,
            "end_ns": end,
            "kept_custom_data": sorted(kept),
        }
        for key, value in kept.items():
            writer.set_custom_data(key, value)
        writer.set_custom_data(
            REINDEX_KEY,
            json.dumps(
                {
                    "messages": result["message_count"],
                    "truncated": result["truncated"],
                    "file_size": info["file_size"],
                    "error": info["error"],
                },
                separators=(",", ":"),
            ),
        )
        writer.close()
    except (WriterError, OSError, ValueError, KeyError) as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise ReindexError(f"reindex: cannot rebuild {bag}: {exc}") from exc
    new_file = tmp_bag / file.name
    os.replace(new_file, file)
    for extra in bag.glob(file.name + "-*"):  # sqlite3 -journal / -wal / -shm of the old file
        extra.unlink()
    os.replace(tmp_bag / "metadata.yaml", bag / "metadata.yaml")
    shutil.rmtree(work, ignore_errors=True)
    return result


def _smoke(folder: str, _logger) -> str:
    """Write a tiny MCAP bag, cut its end (as a kill -9 would), reindex it, check the count."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    bag = Path(folder) / "bag"
    w = Writer(bag, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
    w.open()
    Str = store.types["std_msgs/msg/String"]
    conn = w.add_connection("/smoke", Str.__msgtype__, typestore=store)
    for k in range(10):
        w.write(conn, k + 1, store.serialize_cdr(Str(data=f"m{k}"), Str.__msgtype__))
    w.close()
    mcap = next(bag.glob("*.mcap"))
    (bag / "metadata.yaml").unlink()
    with open(mcap, "r+b") as fh:  # drop the summary and footer
        fh.truncate(mcap.stat().st_size - 40)
    result = reindex(bag)
    if result["message_count"] != 10:
        raise ReindexError(f"smoke: recovered {result['message_count']} of 10 messages")
    return f"a cut 10-message MCAP bag reindexed: {result['message_count']} messages"


def _job(_ros: dict, own: list[str], logger) -> int:
    from rrr3_common.entry_point import EXIT_FAILED

    parser = argparse.ArgumentParser(
        prog="reindex",
        description="rebuild a bag's metadata.yaml "
        "(and an MCAP file's summary) from its storage file",
    )
    parser.add_argument("bag", type=Path, help="rosbag2 bag directory")
    parser.add_argument(
        "--storage",
        choices=("mcap", "sqlite3"),
        default=None,
        help="storage plugin (default: from the file found)",
    )
    args = parser.parse_args(own)
    try:
        result = reindex(args.bag, args.storage)
    except ReindexError as exc:
        logger.error(str(exc))
        return EXIT_FAILED
    cut = " (the file was cut: " + str(result["error"]) + ")" if result["truncated"] else ""
    logger.info(
        f"reindexed {args.bag}: {result['message_count']} messages on {len(result['topics'])} "
        f"topics{cut}"
    )
    print(json.dumps(result, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point (executables contract: config/reindex.yaml, smoke_test; exit 0, 1 on an
    error, 2 for a bad or unknown ROS parameter)."""
    from rrr3_common.entry_point import run_batch
    from rrr3_common.params import load_node_settings

    return run_batch(
        "reindex",
        load_node_settings("rrr3_recording", "reindex"),
        sys.argv if argv is None else argv,
        _job,
        smoke_job=_smoke,
        job_errors=(ReindexError,),
    )


if __name__ == "__main__":
    sys.exit(main())
