"""Recordings on disk: find them, list their topics, read one topic's raw messages in blocks.

A recording is a rosbag2 folder (``metadata.yaml`` and its storage files),
or a single ``.mcap`` or ``.db3`` file; a folder without ``metadata.yaml``
holds many recordings (``find_recordings``).

Reading yields ``Block`` objects: log times (ns, int64) and the raw CDR
bytes of each message, in file order.  Two readers:

* MCAP (``McapScan``): a linear scan of the file's records by the MCAP
  specification (no index or summary needed, so a truncated file is read up
  to its last complete chunk).  A chunk that holds only equal-length message
  records (the usual ``joint_states`` stream) is split into messages by one
  numpy reshape, with no per-message Python work; any other chunk is walked
  record by record.  Messages of one chunk are ordered by log time, as
  rosbags' own reader orders them.
* SQLite3 (``.db3``): rosbags' rosbag2 reader.

A read that cannot go on (truncated file, bad chunk checksum, corrupted
database) ends the blocks early and sets ``stopped`` to a one-line reason
that says where (file and byte offset or message count).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import yaml

MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")   # channel id, sequence, log time, publish time
_RECORD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, crc
BLOCK = 131072                        # largest block, messages
MIN_BLOCK = 1024                      # smaller chunk contents are gathered up to this


class RecordingError(ValueError):
    """A recording that cannot be opened at all (not found, not a bag, unreadable)."""


@dataclass
class Block:
    """Raw messages of one topic: log times (ns) and CDR bytes.

    ``rows`` is a (k, L) uint8 array when every message has L bytes (a view
    of the decompressed chunk), else ``items`` is a list of bytes.
    """

    log_ns: np.ndarray
    rows: np.ndarray | None = None
    items: list | None = None

    def __len__(self) -> int:
        return int(self.log_ns.shape[0])


@dataclass
class Recording:
    """One recording: its name (as given) and storage files in order."""

    path: Path
    files: list[Path]
    storage: str   # "mcap" | "sqlite3"
    stopped: str | None = None
    _topics: dict | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return str(self.path)

    def topics(self) -> dict[str, str]:
        """{topic: message type} over all files."""
        if self._topics is None:
            found: dict[str, str] = {}
            for path in self.files:
                found.update(_mcap_topics(path) if self.storage == "mcap" else _sqlite_topics(path))
            self._topics = found
        return self._topics

    def blocks(self, topic: str, size: int = BLOCK) -> Iterator[Block]:
        """Blocks of ``topic``'s messages, file after file; sets ``stopped`` on a broken file."""
        for path in self.files:
            reader = McapScan(path) if self.storage == "mcap" else SqliteRead(path)
            yield from reader.blocks(topic, size)
            if reader.stopped:
                self.stopped = reader.stopped
                return

    def first_message(self, topic: str) -> bytes | None:
        """The first message of ``topic`` (e.g. robot_description), or None."""
        for block in self.blocks(topic, 1):
            if len(block):
                return bytes(block.rows[0]) if block.rows is not None else block.items[0]
        return None


# ------------------------------------------------------------------ finding
def _storage_of(path: Path) -> str:
    return {".mcap": "mcap", ".db3": "sqlite3"}.get(path.suffix.lower(), "")


def _bag_folder(path: Path) -> Recording:
    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        info = meta["rosbag2_bagfile_information"]
        files = [path / f for f in info.get("relative_file_paths") or []]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        raise RecordingError(f"{path}: metadata.yaml is not a rosbag2 metadata file") from None
    files = [f for f in files if f.is_file()] or sorted(
        f for f in path.iterdir() if _storage_of(f))
    if not files:
        raise RecordingError(f"{path}: no .mcap or .db3 storage file in the bag folder")
    kinds = {_storage_of(f) for f in files}
    if len(kinds) != 1 or "" in kinds:
        raise RecordingError(f"{path}: storage files of unknown or mixed formats")
    return Recording(path, files, kinds.pop())


def find_recordings(arguments: list[str]) -> list[Recording]:
    """The recordings named on the command line (folders of recordings expanded, sorted)."""
    found: list[Recording] = []
    for arg in arguments:
        path = Path(arg)
        if path.is_file():
            kind = _storage_of(path)
            if not kind:
                raise RecordingError(f"{arg}: not a recording (expected a rosbag2 folder, "
                                     ".mcap or .db3)")
            found.append(Recording(path, [path], kind))
        elif (path / "metadata.yaml").is_file():
            found.append(_bag_folder(path))
        elif path.is_dir():
            inner = []
            for root, dirs, files in os.walk(path):
                root_path = Path(root)
                if "metadata.yaml" in files:
                    inner.append(_bag_folder(root_path))
                    dirs[:] = []
                    continue
                dirs.sort()
                inner.extend(Recording(root_path / f, [root_path / f], _storage_of(Path(f)))
                             for f in sorted(files) if _storage_of(Path(f)))
            if not inner:
                raise RecordingError(f"{arg}: no recordings in this folder")
            found.extend(sorted(inner, key=lambda r: str(r.path)))
        else:
            raise RecordingError(f"{arg}: no such file or folder")
    return found


# --------------------------------------------------------------------- MCAP
def _string(buf, at: int) -> tuple[str, int]:
    (length,) = _U32.unpack_from(buf, at)
    end = at + 4 + length
    if end > len(buf):
        raise struct.error("string past the record")
    return bytes(buf[at + 4:end]).decode("utf-8", "replace"), end


class McapScan:
    """Linear reader of one MCAP file (module doc)."""

    def __init__(self, path: Path):
        self.path = path
        self.size = path.stat().st_size
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str]] = {}   # id: (topic, message type)
        self.stopped: str | None = None

    def _stop(self, at: int, why: str) -> None:
        self.stopped = f"{self.path}: {why} at byte {at} of {self.size}; read up to there"

    def _meta(self, op: int, body) -> None:
        if op == OP_SCHEMA:
            (sid,) = _U16.unpack_from(body, 0)
            self.schemas[sid] = _string(body, 2)[0]
        elif op == OP_CHANNEL:
            cid, sid = struct.unpack_from("<HH", body, 0)
            topic, _ = _string(body, 4)
            self.channels[cid] = (topic, self.schemas.get(sid, ""))

    def records(self, open_chunks: bool) -> Iterator[tuple[int, int, memoryview]]:
        """(offset, op, body) of each top-level record (chunks decompressed into their
        records when ``open_chunks``); stops at DataEnd/Footer or a broken record."""
        with open(self.path, "rb") as handle:
            data = handle.read(8)
            if data != MAGIC:
                raise RecordingError(f"{self.path}: not an MCAP file (bad magic)")
            at = 8
            while True:
                head = handle.read(9)
                if not head:
                    self._stop(at, "file ends without the MCAP footer")
                    return
                if len(head) < 9:
                    self._stop(at, "truncated record")
                    return
                op, length = _RECORD.unpack(head)
                if op in (OP_DATA_END, OP_FOOTER):
                    return
                if op == OP_CHUNK and not open_chunks:
                    handle.seek(length, 1)
                    if at + 9 + length > self.size:
                        self._stop(at, "truncated chunk")
                        return
                    yield at, op, memoryview(b"")
                    at += 9 + length
                    continue
                if at + 9 + length > self.size:
                    self._stop(at, "truncated chunk" if op == OP_CHUNK else "truncated record")
                    return
                body = handle.read(length)
                if len(body) < length:
                    self._stop(at, "truncated chunk" if op == OP_CHUNK else "truncated record")
                    return
                yield at, op, memoryview(body)
                at += 9 + length

    def _chunk_records(self, at: int, body: memoryview) -> memoryview | None:
        from rosbags.rosbag2.storage_mcap import decompress
        try:
            _start, _end, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
            compression, pos = _string(body, 28)
            (length,) = _U64.unpack_from(body, pos)
            compressed = bytes(body[pos + 8:pos + 8 + length])
            return memoryview(decompress(compressed, compression, size, crc))
        except Exception as exc:   # rosbags' ReaderError, zstd/lz4 errors, struct.error
            self._stop(at, f"unreadable chunk ({exc})")
            return None

    def topics(self) -> dict[str, str]:
        for at, op, body in self.records(open_chunks=False):
            try:
                self._meta(op, body)
            except struct.error:
                self._stop(at, "malformed record")
                break
        if not self.channels:   # channels written inside chunks
            self.stopped = None
            for at, op, body in self.records(open_chunks=True):
                if op == OP_CHUNK:
                    records = self._chunk_records(at, body)
                    if records is None:
                        break
                    try:
                        for _, inner_op, inner in _walk(records):
                            if inner_op in (OP_SCHEMA, OP_CHANNEL):
                                self._meta(inner_op, inner)
                    except (CorruptChunk, struct.error) as exc:
                        self._stop(at, f"corrupted chunk ({exc})")
                        break
                    if self.channels:
                        break
                else:
                    self._meta(op, body)
        return {topic: kind for topic, kind in self.channels.values()}

    def blocks(self, topic: str, size: int = BLOCK) -> Iterator[Block]:
        pending: list[Block] = []
        count = 0
        for at, op, body in self.records(open_chunks=True):
            if op == OP_CHUNK:
                records = self._chunk_records(at, body)
                if records is None:
                    break
                try:
                    block = self._chunk_block(records, topic)
                except (CorruptChunk, struct.error) as exc:
                    self._stop(at, f"corrupted chunk ({exc})")
                    break
            elif op == OP_MESSAGE:
                block = self._walk_block(body, topic, top_level=True)
            else:
                try:
                    self._meta(op, body)
                except struct.error:
                    self._stop(at, "malformed record")
                    break
                continue
            if block is None or not len(block):
                continue
            if not pending and MIN_BLOCK <= len(block) <= size:
                yield block   # a chunk's messages as they are: views, no copy
                continue
            pending.append(block)
            count += len(block)
            if count >= min(size, MIN_BLOCK):
                yield from _split(merge(pending), size)
                pending, count = [], 0
        if pending:
            yield from _split(merge(pending), size)

    def _wanted(self, topic: str) -> set[int]:
        return {cid for cid, (name, _) in self.channels.items() if name == topic}

    def _chunk_block(self, records: memoryview, topic: str) -> Block | None:
        at = 0   # schema and channel records that open a chunk (rosbags' writer puts them there)
        while at + 9 <= len(records) and records[at] != OP_MESSAGE:
            op, length = _RECORD.unpack_from(records, at)
            self._meta(op, records[at + 9:at + 9 + length])
            at += 9 + length
        records = records[at:]
        wanted = self._wanted(topic)
        total = len(records)
        if wanted and total >= 9 and records[0] == OP_MESSAGE:
            (length,) = _U64.unpack_from(records, 1)
            stride = 9 + length
            if length >= 22 and total % stride == 0:
                arr = np.frombuffer(records, np.uint8).reshape(-1, stride)
                lengths = arr[:, 1:9].copy().view("<u8")[:, 0]
                if (arr[:, 0] == OP_MESSAGE).all() and (lengths == length).all():
                    channel = arr[:, 9:11].copy().view("<u2")[:, 0]
                    keep = np.isin(channel, list(wanted))
                    rows = arr[keep]
                    log_ns = rows[:, 15:23].copy().view("<i8")[:, 0]
                    order = np.argsort(log_ns, kind="stable")
                    if not np.array_equal(order, np.arange(order.size)):
                        rows, log_ns = rows[order], log_ns[order]
                    return Block(log_ns, rows=rows[:, 31:])
        return self._walk_block(records, topic, top_level=False)

    def _walk_block(self, records, topic: str, top_level: bool) -> Block:
        times, items = [], []
        source = [(0, OP_MESSAGE, records)] if top_level else _walk(records)
        for _, op, body in source:
            if op == OP_MESSAGE:
                cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(body, 0)
                if self.channels.get(cid, ("",))[0] == topic:
                    times.append(log_time)
                    items.append(bytes(body[22:]))
            elif op in (OP_SCHEMA, OP_CHANNEL):
                self._meta(op, body)
        log_ns = np.array(times, dtype=np.int64)
        order = np.argsort(log_ns, kind="stable")
        return Block(log_ns[order], items=[items[i] for i in order])


class CorruptChunk(ValueError):
    """A chunk's records do not parse (a record other than schema/channel/message, or overrun)."""


def _walk(records: memoryview) -> Iterator[tuple[int, int, memoryview]]:
    at, total = 0, len(records)
    while at < total:
        if at + 9 > total:
            raise CorruptChunk(f"record header cut at byte {at} of the chunk")
        op, length = _RECORD.unpack_from(records, at)
        end = at + 9 + length
        if op not in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE) or end > total:
            raise CorruptChunk(f"invalid record (op 0x{op:02x}, {length} bytes) at byte {at} "
                               "of the chunk")
        if op == OP_MESSAGE and length < 22:
            raise CorruptChunk(f"message record of {length} bytes at byte {at} of the chunk")
        yield at, op, records[at + 9:end]
        at = end


def merge(blocks: list[Block]) -> Block:
    """One block from several (rows kept as an array when all have the same width)."""
    if len(blocks) == 1:
        return blocks[0]
    log_ns = np.concatenate([b.log_ns for b in blocks])
    widths = {b.rows.shape[1] for b in blocks if b.rows is not None}
    if all(b.rows is not None for b in blocks) and len(widths) == 1:
        return Block(log_ns, rows=np.concatenate([b.rows for b in blocks]))
    items: list = []
    for b in blocks:
        items.extend([bytes(r) for r in b.rows] if b.rows is not None else b.items)
    return Block(log_ns, items=items)


def _split(block: Block, size: int) -> Iterator[Block]:
    for start in range(0, len(block), size):
        stop = start + size
        yield Block(block.log_ns[start:stop],
                    rows=None if block.rows is None else block.rows[start:stop],
                    items=None if block.items is None else block.items[start:stop])


def _mcap_topics(path: Path) -> dict[str, str]:
    return McapScan(path).topics()


# ------------------------------------------------------------------ SQLite3
class SqliteRead:
    """rosbags' reader on one ``.db3`` file."""

    def __init__(self, path: Path):
        self.path = path
        self.stopped: str | None = None

    def blocks(self, topic: str, size: int = BLOCK) -> Iterator[Block]:
        from rosbags.rosbag2 import Reader
        count = 0
        times: list[int] = []
        items: list[bytes] = []
        try:
            with Reader(self.path) as reader:
                connections = [c for c in reader.connections if c.topic == topic]
                if not connections:
                    return
                for _, log_time, raw in reader.messages(connections=connections):
                    times.append(log_time)
                    items.append(bytes(raw))
                    if len(items) >= size:
                        count += len(items)
                        yield Block(np.array(times, dtype=np.int64), items=items)
                        times, items = [], []
        except Exception as exc:   # sqlite3/apsw errors, rosbags ReaderError
            count += len(items)
            self.stopped = (f"{self.path}: unreadable after {count} messages of {topic} "
                            f"({type(exc).__name__}: {exc}); read up to there")
        if items:
            yield Block(np.array(times, dtype=np.int64), items=items)


def _sqlite_topics(path: Path) -> dict[str, str]:
    from rosbags.rosbag2 import Reader
    try:
        with Reader(path) as reader:
            return {c.topic: c.msgtype for c in reader.connections}
    except Exception as exc:
        raise RecordingError(f"{path}: cannot open as a rosbag2 SQLite3 file "
                             f"({type(exc).__name__}: {exc})") from None
