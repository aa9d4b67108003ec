"""rosbag2 bags in MCAP storage that survive an abrupt end of the recording process.

A bag written in one MCAP file is only readable once its summary, footer and ``metadata.yaml``
are written, i.e. after a clean close: a SIGKILL (or a crash, or a power cut) would leave an
unreadable bag. :class:`SplitBagWriter` therefore writes the bag as a sequence of *splits*
(rosbag2's own layout for ``--max-bag-duration``: several ``<bag>_<i>.mcap`` files listed in one
``metadata.yaml``):

- the open split is written inside a staging folder ``<bag>/<bag>_<i>/`` and moved into the bag
  folder only once it is closed (complete summary and footer);
- ``metadata.yaml`` is written when the bag is opened (an empty, readable bag) and rewritten
  atomically (temporary file + rename) after every closed split, listing the closed splits only.

So at any instant the bag folder holds a readable bag of everything up to the last closed split;
an abrupt end loses at most the open split (``split_period_s`` of wall time, see the recorder),
and a clean close (Ctrl-C, SIGTERM, end of run) loses nothing. A leftover staging folder is the
sign of an abrupt end; readers take the chunks it completed (often none: the writer holds a
chunk in memory until it reaches 1 MiB).

Reading (:class:`BagReader`) takes what survives worse damage too: a split truncated or damaged
by other means gives its messages up to the damage, a missing, empty or foreign split is
skipped, and a missing or damaged ``metadata.yaml`` is rebuilt from the folder's split files;
each such problem is reported as one line naming the file.

The MCAP encoding itself is rosbags' (``McapWriter``, chunked and indexed, message definitions
embedded), so every split is a plain rosbag2/MCAP file for rosbags, ``ros2 bag`` and Foxglove.
This module does not import rclpy.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import BinaryIO

import yaml
from mcap.exceptions import EndOfFile, InvalidMagic, RecordLengthLimitExceeded
from mcap.records import Channel, Header, McapRecord, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
)
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.store import Typestore

from fdwev_msgs_py.bag_types import make_fdwev_typestore

BAG_VERSION = 9
COMPRESSIONS = ("none", "zstd")


class BagError(RuntimeError):
    """A bag cannot be created, written or read; the message names the bag and the reason."""


@dataclass
class _Split:
    """One MCAP file of the bag: open (in its staging folder) or closed (in the bag folder)."""

    index: int
    name: str
    storage: McapWriter | None = None
    message_count: int = 0
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    channels: set[int] = field(default_factory=set)
    counts: dict[int, int] = field(default_factory=dict)


class SplitBagWriter:
    """A rosbag2 (version 9) MCAP bag written as splits; see the module docstring.

    Usage: ``open()``, ``add_connection()`` per topic, ``write()`` per message, ``rotate()`` to
    close the current split (the recorder does it every ``split_period_s``), ``close()`` at the end.
    """

    def __init__(self, path: str | Path, *, compression: str = "none") -> None:
        self.path = Path(path)
        if compression not in COMPRESSIONS:
            raise BagError(f"bag {self.path}: compression must be one of {list(COMPRESSIONS)}, "
                           f"got {compression!r}")
        self._compression = CompressionMode.STORAGE if compression == "zstd" else CompressionMode.NONE
        self.connections: list[Connection] = []
        self.counts: dict[int, int] = {}
        self._closed: list[_Split] = []
        self._split: _Split | None = None
        self._is_open = False

    # -- life cycle -----------------------------------------------------------------------
    def open(self) -> None:
        """Create the bag folder (it must not exist) and an empty, readable ``metadata.yaml``."""
        if self.path.exists():
            raise BagError(f"bag {self.path} exists already; the recorder never overwrites a bag: "
                           "choose a new bag_path or remove the old bag")
        try:
            self.path.mkdir(parents=True)
        except OSError as err:
            raise BagError(f"cannot create bag folder {self.path}: {err.strerror}") from err
        self._is_open = True
        self._write_metadata()
        self._start_split()

    def add_connection(
        self, topic: str, msgtype: str, msgdef: str, rihs01: str, offered_qos: list[Qos]
    ) -> Connection:
        """Register a topic (one per topic and type); its QoS profiles go to the bag for replay."""
        self._require_open()
        for conn in self.connections:
            if conn.topic == topic and conn.msgtype == msgtype:
                raise BagError(f"bag {self.path}: topic {topic} [{msgtype}] added twice")
        fmt = MessageDefinitionFormat.IDL if msgdef.startswith("=" * 80 + "\nIDL: ") else (
            MessageDefinitionFormat.MSG)
        conn = Connection(
            id=len(self.connections) + 1,
            topic=topic,
            msgtype=msgtype,
            msgdef=MessageDefinition(fmt, msgdef),
            digest=rihs01,
            msgcount=0,
            ext=ConnectionExtRosbag2(serialization_format="cdr", offered_qos_profiles=list(offered_qos)),
            owner=self,
        )
        self.connections.append(conn)
        self.counts[conn.id] = 0
        return conn

    def write(self, conn: Connection, log_time_ns: int, data: bytes | memoryview) -> None:
        """Append one serialised (CDR) message with its log time [ns]."""
        split = self._split
        if split is None or split.storage is None:
            raise BagError(f"bag {self.path} is not open for writing")
        if conn.id not in split.channels:
            self._add_channel(split, conn)
        split.storage.write(conn, log_time_ns, data)
        split.message_count += 1
        split.counts[conn.id] = split.counts.get(conn.id, 0) + 1
        split.start_ns = min(split.start_ns, log_time_ns)
        split.end_ns = max(split.end_ns, log_time_ns)
        self.counts[conn.id] += 1

    def rotate(self) -> bool:
        """Close the current split (if it holds messages), publish it in ``metadata.yaml`` and
        start the next one. Returns whether a split was closed."""
        self._require_open()
        if self._split is None or self._split.message_count == 0:
            return False
        self._finish_split()
        self._start_split()
        return True

    def close(self) -> None:
        """Close the last split and write the final ``metadata.yaml``. Idempotent."""
        if not self._is_open:
            return
        self._is_open = False
        self._finish_split()

    @property
    def is_open(self) -> bool:
        return self._is_open

    @property
    def closed_splits(self) -> int:
        return len(self._closed)

    @property
    def message_count(self) -> int:
        """Messages written, including the open split."""
        return sum(self.counts.values())

    @property
    def closed_message_count(self) -> int:
        """Messages in closed splits: what the bag keeps whatever happens to the process now."""
        return sum(s.message_count for s in self._closed)

    def topic_counts(self) -> dict[str, int]:
        """Messages written per topic (including the open split)."""
        counts: dict[str, int] = {}
        for conn in self.connections:
            counts[conn.topic] = counts.get(conn.topic, 0) + self.counts[conn.id]
        return counts

    # -- internals ------------------------------------------------------------------------
    def _require_open(self) -> None:
        if not self._is_open:
            raise BagError(f"bag {self.path} is not open")

    def _start_split(self) -> None:
        index = len(self._closed)
        name = f"{self.path.name}_{index}"
        staging = self.path / name
        staging.mkdir()
        # McapWriter names its file after the folder it is given: <staging>/<name>.mcap.
        self._split = _Split(index, name, McapWriter(staging, self._compression))

    def _add_channel(self, split: _Split, conn: Connection) -> None:
        assert split.storage is not None
        if not any(self.connections[cid - 1].msgtype == conn.msgtype for cid in split.channels):
            split.storage.add_msgtype(conn)
        split.storage.add_connection(conn, _qos_text(conn))
        split.channels.add(conn.id)

    def _finish_split(self) -> None:
        split, self._split = self._split, None
        if split is None or split.storage is None:
            return
        staging = self.path / split.name
        if split.message_count == 0:
            split.storage.abort()
            shutil.rmtree(staging, ignore_errors=True)
            self._write_metadata()
            return
        split.storage.close(BAG_VERSION, _dump_yaml(self._metadata([*self._closed, split])))
        split.storage = None
        os.replace(staging / f"{split.name}.mcap", self.path / f"{split.name}.mcap")
        staging.rmdir()
        self._closed.append(split)
        self._write_metadata()

    def _metadata(self, splits: list[_Split]) -> dict:
        """rosbag2 ``metadata.yaml`` content (version 9) for the given (closed) splits."""
        start = min((s.start_ns for s in splits), default=0)
        end = max((s.end_ns for s in splits), default=0)
        per_conn: dict[int, int] = {}
        for split in splits:
            for cid, n in split.counts.items():
                per_conn[cid] = per_conn.get(cid, 0) + n
        return {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "relative_file_paths": [f"{s.name}.mcap" for s in splits],
            "duration": {"nanoseconds": max(0, end - start)},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(s.message_count for s in splits),
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": conn.topic,
                        "type": conn.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": dump_qos_v9(_offered(conn)),
                        "type_description_hash": conn.digest,
                    },
                    "message_count": per_conn[conn.id],
                }
                for conn in self.connections
                if conn.id in per_conn
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {
                    "path": f"{s.name}.mcap",
                    "starting_time": {"nanoseconds_since_epoch": s.start_ns},
                    "duration": {"nanoseconds": max(0, s.end_ns - s.start_ns)},
                    "message_count": s.message_count,
                }
                for s in splits
            ],
            "custom_data": None,
            "ros_distro": "rosbags",
        }

    def _write_metadata(self) -> None:
        """Atomically replace ``metadata.yaml`` by one listing the closed splits."""
        text = _dump_yaml({"rosbag2_bagfile_information": self._metadata(self._closed)})
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(text + "\n", encoding="utf-8")
        os.replace(tmp, self.path / "metadata.yaml")


def _offered(conn: Connection) -> list[Qos]:
    ext = conn.ext
    assert isinstance(ext, ConnectionExtRosbag2)
    return list(ext.offered_qos_profiles)


def _qos_text(conn: Connection) -> str:
    """The channel metadata string rosbag2 stores with each MCAP channel (YAML list)."""
    return _dump_yaml(dump_qos_v9(_offered(conn)))


def _dump_yaml(data: object) -> str:
    # PyYAML's C emitter: metadata.yaml is rewritten after every split, and the pure-Python
    # emitter took a noticeable share of the recorder's time on a loaded machine.
    return yaml.dump(data, Dumper=_YAML_DUMPER, default_flow_style=False, sort_keys=False).strip()


_YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


# -- message definitions ------------------------------------------------------------------
class TypeCatalogue:
    """Message definitions for bag connections: fdwev_msgs and the ROS 2 Jazzy standard types,
    plus any other type whose ``.msg`` file is installed under ``<prefix>/share/<pkg>/msg/``."""

    def __init__(self, typestore: Typestore | None = None) -> None:
        # A new store of its own: registering more types touches no one else's.
        self.typestore = typestore if typestore is not None else make_fdwev_typestore()
        self._unknown: dict[str, str] = {}

    def definition(self, msgtype: str) -> tuple[str, str]:
        """(message definition text, RIHS01 hash) of ``pkg/msg/Name``; LookupError names why not."""
        if msgtype in self._unknown:
            raise LookupError(self._unknown[msgtype])
        if msgtype not in self.typestore.fielddefs:
            try:
                self._register_from_share(msgtype)
            except (LookupError, ValueError) as err:
                self._unknown[msgtype] = str(err)
                raise LookupError(str(err)) from err
        try:
            msgdef, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
            return msgdef, self.typestore.hash_rihs01(msgtype)
        except Exception as err:  # rosbags raises its own errors for dangling field types
            self._unknown[msgtype] = f"{msgtype}: cannot build its definition: {err}"
            raise LookupError(self._unknown[msgtype]) from err

    def _register_from_share(self, msgtype: str, depth: int = 0) -> None:
        """Register ``msgtype`` (and, recursively, its unknown field types) from installed .msg files."""
        parts = msgtype.split("/")
        if len(parts) != 3 or parts[1] != "msg":
            raise LookupError(f"{msgtype}: not a message type name (pkg/msg/Name)")
        pkg, _, name = parts
        candidates = [Path(p) / "share" / pkg / "msg" / f"{name}.msg" for p in _prefixes()]
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            raise LookupError(f"{msgtype}: no definition known and no {pkg}/msg/{name}.msg installed")
        types = get_types_from_msg(found.read_text(encoding="utf-8"), msgtype)
        self.typestore.register(types)
        if depth > 8:
            return
        for _kind, fields in types.values():
            for _fname, fdesc in fields:
                for sub in _nested_type_names(fdesc):
                    if sub not in self.typestore.fielddefs:
                        self._register_from_share(sub, depth + 1)


def _nested_type_names(fdesc: object) -> list[str]:
    """Type names referenced by a rosbags field description (nested, arrays, sequences)."""
    names: list[str] = []
    if isinstance(fdesc, tuple):
        for item in fdesc:
            if isinstance(item, str) and item.count("/") == 2:
                names.append(item)
            else:
                names.extend(_nested_type_names(item))
    return names


def _prefixes() -> list[str]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [*prefixes, sys.prefix]


# -- reading ------------------------------------------------------------------------------
@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: name, type, readable message count and the QoS profiles it was offered with."""

    topic: str
    msgtype: str
    message_count: int
    offered_qos: tuple[Qos, ...]
    #: The message definition the bag embeds for the type (ros2msg text; "" if none).
    definition: str = ""


class _ExactReads:
    """A file whose reads fail at a premature end: mcap's stream reader would return the short
    read of a truncated record as if it were whole."""

    def __init__(self, file: BinaryIO) -> None:
        self._file = file

    def read(self, size: int) -> bytes:
        data = self._file.read(size)
        if len(data) < size:
            raise EndOfFile()
        return data


@dataclass
class _SplitScan:
    """What one split file holds up to its end or its first damaged record."""

    path: Path
    topics: dict[int, BagTopic] = field(default_factory=dict)  # by channel id
    counts: dict[int, int] = field(default_factory=dict)
    readable: int = 0
    damage: str | None = None


#: The damage of a truncated split (or of a record whose length field is damaged).
RUNS_PAST_THE_END = "truncated: a record runs past the end of the file"


class _SplitDamage(Exception):
    """A split file cannot be read (further); the message says why."""


def _split_records(path: Path) -> Iterator[McapRecord]:
    """The records of one MCAP file in file order (chunks opened); ends quietly at the footer,
    raises :class:`_SplitDamage` naming what is wrong where the file stops being readable."""
    try:
        size = path.stat().st_size
        if size == 0:
            raise _SplitDamage("empty file")
        with open(path, "rb") as file:
            reader = StreamReader(_ExactReads(file), record_size_limit=size)  # type: ignore[arg-type]
            records = iter(reader.records)
            header = next(records)
            if not isinstance(header, Header) or header.profile != "ros2":
                profile = header.profile if isinstance(header, Header) else "none"
                raise _SplitDamage(f"MCAP profile {profile!r}, not a rosbag2 (ros2) file")
            yield from records
    except _SplitDamage:
        raise
    except InvalidMagic as err:
        raise _SplitDamage("not an MCAP file (no MCAP magic bytes)") from err
    except (EndOfFile, RecordLengthLimitExceeded) as err:  # the limit is the file's size
        raise _SplitDamage(RUNS_PAST_THE_END) from err
    except OSError as err:
        raise _SplitDamage(f"cannot read: {err.strerror}") from err
    except Exception as err:  # a damaged file can fail anywhere in the parser of its bytes
        raise _SplitDamage(f"damaged ({type(err).__name__}: {err})") from err


def _scan_split(path: Path) -> _SplitScan:
    scan = _SplitScan(path)
    schemas: dict[int, Schema] = {}
    try:
        for record in _split_records(path):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel) and record.message_encoding == "cdr":
                schema = schemas.get(record.schema_id)
                scan.topics[record.id] = BagTopic(
                    record.topic, schema.name if schema else "", 0,
                    _channel_qos(record.metadata.get("offered_qos_profiles", "")),
                    _schema_text(schema),
                )
            elif isinstance(record, Message):
                scan.readable += 1
                if record.channel_id in scan.topics:
                    scan.counts[record.channel_id] = scan.counts.get(record.channel_id, 0) + 1
    except _SplitDamage as err:
        scan.damage = str(err)
    return scan


def _schema_text(schema: Schema | None) -> str:
    """The .msg definition of a ros2msg schema ("" for none, another encoding or bad bytes)."""
    if schema is None or schema.encoding != "ros2msg":
        return ""
    try:
        return schema.data.decode("utf-8")
    except UnicodeDecodeError:
        return ""


def _channel_qos(text: str) -> tuple[Qos, ...]:
    try:
        return tuple(parse_qos(text))
    except (ReaderError, KeyError, TypeError):
        return ()  # a replay then publishes with its defaults


class BagReader:
    """Every readable message of a rosbag2 MCAP bag folder, split by split.

    The splits are those ``metadata.yaml`` lists, and any other ``*.mcap`` file in the folder
    (a split closed just before a crash may not be listed yet); without a readable
    ``metadata.yaml`` they are the folder's ``*.mcap`` files in split order. The split left open
    in its staging folder by an abrupt end comes last. A split that is
    missing, empty or not MCAP is skipped; a truncated or damaged one gives its messages up to
    the damage. Each such problem is one line in :attr:`warnings`. Only a bag with no readable
    message at all is a :class:`BagError`.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.warnings: list[str] = []
        if not self.path.is_dir():
            raise BagError(f"{self.path}: not a bag folder")
        self._splits: list[_SplitScan] = []
        for split in self._split_files():
            scan = _scan_split(split)
            if scan.damage is not None:
                kept = f"kept its first {scan.readable} messages" if scan.readable else "skipped"
                self.warnings.append(f"{split}: {scan.damage}; {kept}")
            if scan.readable:
                self._splits.append(scan)
        if not self._splits:
            why = "; ".join(self.warnings) or "no split files"
            raise BagError(f"{self.path}: no readable message in the bag: {why}")
        self.topics = self._merged_topics()

    def _split_files(self) -> list[Path]:
        found = sorted(self.path.glob("*.mcap"), key=_split_order)
        # The split that was open when the recorder ended abruptly, in its staging folder: the
        # chunks it completed are readable (its scan reports it as truncated).
        open_split = sorted(self.path.glob("*/*.mcap"), key=_split_order)
        meta = self.path / "metadata.yaml"
        try:
            listed = _listed_files(meta)
        except BagError as err:
            if not found and not open_split:
                raise BagError(f"{self.path}: not a rosbag2 bag: {err} and no .mcap split files") from None
            self.warnings.append(f"{err}; reading the {len(found)} .mcap file(s) in the folder")
            return found + open_split
        splits = []
        for name in listed:
            split = self.path / name
            if split.is_file():
                splits.append(split)
            else:
                self.warnings.append(f"{split}: listed in metadata.yaml but missing; skipped")
        for split in found:
            if split not in splits:
                self.warnings.append(f"{split}: not listed in metadata.yaml; read as a split")
                splits.append(split)
        return splits + open_split

    def _merged_topics(self) -> list[BagTopic]:
        """Topics over every split, in order of appearance, with their readable message counts."""
        merged: dict[tuple[str, str], BagTopic] = {}
        for scan in self._splits:
            for cid, topic in scan.topics.items():
                key = (topic.topic, topic.msgtype)
                known = merged.get(key, topic)
                merged[key] = replace(known, message_count=known.message_count + scan.counts.get(cid, 0))
        return list(merged.values())

    def messages(self, topics: Collection[str] | None = None) -> Iterator[tuple[BagTopic, int, bytes]]:
        """(topic, log time [ns], serialised message) of every readable message, split by split,
        each split in log-time order (as rosbags reads a bag), optionally of some topics only."""
        for scan in self._splits:
            batch: list[tuple[int, int, bytes]] = []
            with contextlib.suppress(_SplitDamage):  # reported by the scan; read up to it again
                for record in _split_records(scan.path):
                    if isinstance(record, Message):
                        batch.append((record.log_time, record.channel_id, record.data))
                        if len(batch) == scan.readable:
                            break
            batch.sort(key=lambda item: item[0])  # stable: write order among equal log times
            for log_time, cid, data in batch:
                topic = scan.topics.get(cid)
                if topic is not None and (topics is None or topic.topic in topics):
                    yield topic, log_time, data


def _listed_files(meta: Path) -> list[str]:
    """The split files ``metadata.yaml`` lists; BagError naming the file and what is wrong."""
    try:
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        files = info["relative_file_paths"]
    except FileNotFoundError:
        raise BagError(f"{meta}: missing") from None
    except OSError as err:
        raise BagError(f"{meta}: cannot read: {err.strerror}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise BagError(f"{meta}: not valid YAML ({type(err).__name__})") from None
    except (KeyError, TypeError):
        raise BagError(f"{meta}: no rosbag2_bagfile_information.relative_file_paths") from None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise BagError(f"{meta}: relative_file_paths is not a list of file names")
    return files


def _split_order(path: Path) -> tuple[int, str]:
    """``<bag>_<i>.mcap`` in the order of i."""
    index = path.stem.rsplit("_", 1)[-1]
    return (int(index), path.name) if index.isdigit() else (2**31, path.name)
