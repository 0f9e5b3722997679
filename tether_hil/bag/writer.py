"""Writing bags: one MCAP file with rosbag2's conventions, and its metadata.yaml."""
from __future__ import annotations

import fcntl
import math
import os
import shutil
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from mcap.writer import CompressionType, Writer

from tether_hil.bag.format import (
    DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL_S, INT64_MAX, LIBRARY, MESSAGE_ENCODING,
    METADATA_FILE, PROFILE, ROSBAG2_RECORD, RUN_RECORD_TOPIC, SCHEMA_ENCODING, VERSION_RECORD,
    Counts, TopicSpec, bagfile_information, bound_record, check_metadata, dump_yaml,
    run_record_topic, version_metadata)
from tether_rig.errors import ConfigError


def _write_text_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as out:
        out.write(text)
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, path)


class McapOut:
    """One MCAP file being written with rosbag2's conventions, and its metadata.yaml.

    The data section's CRC is written (and the chunks' CRCs, as mcap always does), so the
    reader can tell an edited byte from a healthy file. The file is locked (``flock``,
    exclusive) while it is written, so ``bag recover`` refuses a bag still being recorded.
    """

    def __init__(self, path: Path, file_name: str, chunk_size: int) -> None:
        """Write ``path``; metadata name it ``file_name`` (recover renames it into place)."""
        self.directory = path.parent
        self.file_name = file_name
        self.path = path
        self.topics: dict[str, TopicSpec] = {}
        self.counts = Counts()
        self._stream = open(self.path, 'xb')
        # held until the file is closed: bag recover refuses a file being written
        fcntl.flock(self._stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD, enable_data_crcs=True)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, tuple[int, str]] = {}  # type -> (schema id, definition)
        self._channels: dict[str, int] = {}
        self._unbound: list[tuple[str, dict[str, str]]] = []  # records awaiting their copy

    def add_metadata(self, name: str, record: Mapping[str, str], bind: bool = True) -> None:
        """Write a metadata record and (``bind``) its copy on the run-record channel.

        The copy is logged at the latest log time so far, or, before the first message, at
        that message's (the bag's time range stays that of its messages).
        """
        self._writer.add_metadata(name, dict(record))
        if bind:
            self._unbound.append((name, dict(record)))
            if self.counts.total:
                self._bind(self.counts.end_ns)

    def _bind(self, log_time_ns: int) -> None:
        if RUN_RECORD_TOPIC not in self.topics:
            self.add_topic(run_record_topic())
        unbound, self._unbound = self._unbound, []
        for name, record in unbound:
            self.write(RUN_RECORD_TOPIC, bound_record(name, record), log_time_ns, log_time_ns)

    def add_topic(self, spec: TopicSpec) -> None:
        if spec.name in self.topics:
            raise ConfigError(f'topic {spec.name} is already in the bag')
        if spec.type_name in self._schemas:
            schema_id, definition = self._schemas[spec.type_name]
            if definition != spec.definition:
                raise ConfigError(f'topic {spec.name}: type {spec.type_name} was registered '
                                  'with a different definition')
        else:
            schema_id = self._writer.register_schema(spec.type_name, SCHEMA_ENCODING,
                                                     spec.definition.encode())
            self._schemas[spec.type_name] = (schema_id, spec.definition)
        self._channels[spec.name] = self._writer.register_channel(
            spec.name, MESSAGE_ENCODING, schema_id,
            {'offered_qos_profiles': spec.qos_yaml, 'topic_type_hash': spec.type_hash})
        self.topics[spec.name] = spec

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self._unbound and topic != RUN_RECORD_TOPIC:
            self._bind(log_time_ns)
        self._writer.add_message(self._channels[topic], log_time_ns, data, publish_time_ns)
        self.counts.add(topic, log_time_ns)

    def end_chunk(self) -> None:
        """Close the open chunk (with its message indexes) and flush the file.

        ``Writer.flush()`` (public in the pinned mcap 1.6) does both. A chunk without
        messages stays open: the schema and channel records it holds go out with the first
        message's chunk.
        """
        self._writer.flush()

    def information(self) -> dict[str, Any]:
        return bagfile_information(self.file_name, list(self.topics.values()), self.counts)

    def write_metadata_yaml(self) -> None:
        _write_text_atomically(self.directory / METADATA_FILE,
                               dump_yaml({'rosbag2_bagfile_information': self.information()}))

    def finish_mcap(self) -> None:
        """The rosbag2 record with the final counts, summary and footer; closes the file."""
        if self._unbound:
            self._bind(0)  # a bag without messages
        self._writer.add_metadata(ROSBAG2_RECORD,
                                  {'serialized_metadata': dump_yaml(self.information())})
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()


def _is_bag_file(path: Path) -> bool:
    return path.is_file() and (path.name in (METADATA_FILE, METADATA_FILE + '.tmp')
                               or '.mcap' in path.name)


class BagWriter:
    """Write a rosbag2 (MCAP) bag of raw CDR messages.

    Parameters
    ----------
    directory : str or Path
        The bag directory; created. An existing non-empty one is refused unless
        ``overwrite``, and even then only if it holds nothing but a bag's files.
    topics : list of TopicSpec
        Topics known at open; more can be added with :meth:`add_topic`.
    metadata : dict
        MCAP metadata records written at open, name -> {str: str} (e.g.
        :data:`PARAMETERS_RECORD` from :func:`parameters_metadata`). ``rosbag2`` and
        ``tether_hil.version`` are the writer's own. Each record (and each one added later)
        is also written as a message on :data:`RUN_RECORD_TOPIC`.
    overwrite : bool
        Replace an existing bag in ``directory``.
    chunk_size : int
        Uncompressed chunk size [bytes] at which a chunk is closed.
    flush_interval_s : float
        Wall-clock time [s] after which :meth:`write` or :meth:`flush_if_due` close the
        open chunk and flush the file: the most a killed writer loses.
    """

    def __init__(self, directory: str | Path, topics: Sequence[TopicSpec], *,
                 metadata: Mapping[str, Mapping[str, str]], overwrite: bool = False,
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S) -> None:
        if chunk_size <= 0:
            raise ConfigError(f'chunk_size = {chunk_size!r}: must be > 0')
        if not (math.isfinite(flush_interval_s) and flush_interval_s > 0.0):
            raise ConfigError(f'flush_interval_s = {flush_interval_s!r}: must be > 0')
        check_metadata(metadata)
        _check_topics(topics)
        self.directory = Path(directory)
        _prepare_directory(self.directory, overwrite)
        self._flush_interval_s = flush_interval_s
        name = f'{self.directory.name}_0.mcap'
        self._out = McapOut(self.directory / name, name, chunk_size)
        for spec in topics:
            self._out.add_topic(spec)
        self._out.add_metadata(VERSION_RECORD, version_metadata())
        for record_name, record in metadata.items():
            self._out.add_metadata(record_name, record)
        self._unflushed = 0
        self._last_flush = time.monotonic()
        self._closed = False
        self._out.end_chunk()
        self._out.write_metadata_yaml()

    @property
    def path(self) -> Path:
        """The MCAP file."""
        return self._out.path

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic (the run-record channel left out)."""
        return {name: self._out.counts.per_topic.get(name, 0) for name in self._out.topics
                if name != RUN_RECORD_TOPIC}

    def add_topic(self, spec: TopicSpec) -> None:
        """Register a topic discovered after open (metadata.yaml is rewritten)."""
        self._check_open()
        if spec.name == RUN_RECORD_TOPIC:
            raise ConfigError(f'topic {RUN_RECORD_TOPIC} is the bag writer\'s own')
        self._out.add_topic(spec)
        self._out.write_metadata_yaml()

    def add_metadata(self, name: str, record: Mapping[str, str]) -> None:
        """Write an MCAP metadata record now (MCAP allows them anywhere in the file)."""
        self._check_open()
        check_metadata({name: record})
        self._out.add_metadata(name, record)
        self._out.end_chunk()

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized message.

        Parameters
        ----------
        topic : str
            A registered topic name.
        data : bytes
            The CDR bytes.
        log_time_ns : int
            Receive time [ns] (rosbag2's recv_timestamp).
        publish_time_ns : int, optional
            Send time [ns] (rosbag2's send_timestamp); ``log_time_ns`` when not given.
        """
        self._check_open()
        if topic not in self._out.topics or topic == RUN_RECORD_TOPIC:
            raise ConfigError(f'topic {topic!r} is not in the bag; known: '
                              f'{", ".join(sorted(self.message_counts)) or "none"}')
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        for what, value in (('log_time_ns', log_time_ns), ('publish_time_ns', publish)):
            if isinstance(value, bool) or not isinstance(value, int) \
                    or not 0 <= value <= INT64_MAX:
                raise ConfigError(f'{what} = {value!r}: must be an integer in [0, 2^63)')
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise ConfigError(f'data for {topic}: expected bytes, got {type(data).__name__}')
        self._out.write(topic, bytes(data), log_time_ns, publish)
        self._unflushed += 1
        self.flush_if_due()

    def flush_if_due(self) -> None:
        """Close the open chunk and flush the file if flush_interval_s has passed."""
        self._check_open()
        now = time.monotonic()
        if self._unflushed and now - self._last_flush >= self._flush_interval_s:
            self._out.end_chunk()
            self._unflushed = 0
            self._last_flush = now

    def close(self) -> None:
        """Finalise: rosbag2 record, summary, footer, metadata.yaml. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._out.finish_mcap()
        self._out.write_metadata_yaml()

    def _check_open(self) -> None:
        if self._closed:
            raise ConfigError(f'bag {self.directory} is closed')

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _check_topics(topics: Sequence[TopicSpec]) -> None:
    names = [t.name for t in topics]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f'topics given twice: {", ".join(twice)}')
    if RUN_RECORD_TOPIC in names:
        raise ConfigError(f'topic {RUN_RECORD_TOPIC} is the bag writer\'s own')
    definitions: dict[str, str] = {}
    for t in topics:
        if definitions.setdefault(t.type_name, t.definition) != t.definition:
            raise ConfigError(f'type {t.type_name} is given with two different definitions')


def check_target(directory: Path, overwrite: bool) -> None:
    """ConfigError unless a bag may be written to ``directory`` (checked, nothing touched)."""
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f'bag path {directory} exists and is not a directory')
    if directory.is_dir() and any(directory.iterdir()):
        if not overwrite:
            raise ConfigError(f'bag directory {directory} exists and is not empty; '
                              'pass --overwrite to replace it (the recorder: its '
                              'overwrite parameter), or choose another path')
        foreign = sorted(p.name for p in directory.iterdir() if not _is_bag_file(p))
        if foreign:
            raise ConfigError(f'refusing to overwrite {directory}: it holds files that are '
                              f'not part of a bag ({", ".join(foreign)})')


def _prepare_directory(directory: Path, overwrite: bool) -> None:
    check_target(directory, overwrite)
    if directory.is_dir() and any(directory.iterdir()):
        shutil.rmtree(directory)
    directory.mkdir(parents=True, exist_ok=True)
