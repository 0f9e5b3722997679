"""rosbag2-compatible MCAP bags of the rig: writer, reader, crash recovery and summary.

Pure Python (no ROS client library): the caller hands in CDR bytes, type names and ros2msg
definitions.

A bag is a directory ``DIR`` holding ``metadata.yaml`` and ``DIR_0.mcap``, laid out as
rosbag2 Jazzy writes them: metadata version 9, storage ``mcap``, MCAP profile ``ros2``,
schemas ``ros2msg``, messages ``cdr``, channel metadata ``offered_qos_profiles`` (a YAML
string) and ``topic_type_hash``, an MCAP metadata record ``rosbag2`` holding the YAML of the
bag's metadata, statistics, chunk, message and metadata indexes. Besides ``rosbag2`` the
MCAP carries these metadata records (string to string maps):

======================== =====================================================================
record                   content
======================== =====================================================================
``tether_hil.version``   ``package``, ``version``: who wrote the bag (written by the writer)
``tether_hil.parameters`` node name -> JSON object of that node's parameters
``tether_hil.law``       law summary key -> JSON value (:meth:`TensionLaw.summary`)
======================== =====================================================================

Crash safety: chunks are small and the writer closes the open chunk and flushes the file
every ``flush_interval_s`` (wall clock), so a SIGKILL loses at most that much data plus the
chunk being written. ``metadata.yaml`` is written at open (zero counts) and again at close;
a killed bag is made readable again by :func:`recover`. There is no fsync: data handed to
the kernel survives a killed process, not a power cut.

Versions: a bag is readable when its ``tether_hil.version`` has the reader's major version
(and, while the major version is 0, the reader's minor version).
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import struct
import time
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer

from tether_hil import __version__

PACKAGE = 'tether_hil'
VERSION = __version__
LIBRARY = f'{PACKAGE} {VERSION}'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
STORAGE_IDENTIFIER = 'mcap'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
METADATA_FILE = 'metadata.yaml'
ORIGINAL_SUFFIX = '.orig'  # recover keeps the cut file as DIR_0.mcap.orig

ROSBAG2_RECORD = 'rosbag2'
VERSION_RECORD = 'tether_hil.version'
PARAMETERS_RECORD = 'tether_hil.parameters'
LAW_RECORD = 'tether_hil.law'
WRITER_RECORDS = (ROSBAG2_RECORD, VERSION_RECORD)  # the writer makes these itself

DEFAULT_CHUNK_SIZE = 128 * 1024  # [bytes] uncompressed
DEFAULT_FLUSH_INTERVAL_S = 0.5  # [s] wall clock
INT64_MAX = 2 ** 63 - 1
INFINITE_NS = INT64_MAX  # rmw's infinite duration, as rosbag2 writes it
NS_PER_S = 1_000_000_000
MCAP_MAGIC = b'\x89MCAP0\r\n'
_FOOTER_LENGTH = 1 + 8 + 8 + 8 + 4  # opcode, length, summary start, offsets start, crc

_TYPE_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$')
QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
QOS_CHOICES = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic',
                   'unknown', 'best_available'),
}


# --- topics and QoS --------------------------------------------------------------------

@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile, in rosbag2's (metadata version 9) vocabulary.

    Durations are in nanoseconds; :data:`INFINITE_NS` is rmw's "infinite".
    """

    reliability: str
    durability: str
    history: str
    depth: int
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for key, choices in QOS_CHOICES.items():
            if getattr(self, key) not in choices:
                raise ValueError(f'QoS {key} = {getattr(self, key)!r}: must be one of '
                                 f'{", ".join(choices)}')
        for key in ('depth', 'deadline_ns', 'lifespan_ns', 'liveliness_lease_duration_ns'):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f'QoS {key} = {value!r}: must be an integer >= 0')

    def as_dict(self) -> dict[str, Any]:
        def duration(ns: int) -> dict[str, int]:
            return {'sec': ns // NS_PER_S, 'nsec': ns % NS_PER_S}

        return {'history': self.history, 'depth': self.depth,
                'reliability': self.reliability, 'durability': self.durability,
                'deadline': duration(self.deadline_ns), 'lifespan': duration(self.lifespan_ns),
                'liveliness': self.liveliness,
                'liveliness_lease_duration': duration(self.liveliness_lease_duration_ns),
                'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions}


def qos_yaml(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` YAML text of ``profiles``, as rosbag2 writes it."""
    return _dump_yaml([p.as_dict() for p in profiles]).strip()


def parse_qos_yaml(text: str, where: str) -> list[dict[str, Any]]:
    """The profiles of an ``offered_qos_profiles`` YAML text; ValueError if malformed."""
    try:
        profiles = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f'{where}: offered_qos_profiles is not YAML: {err}') from err
    if not isinstance(profiles, list):
        raise ValueError(f'{where}: offered_qos_profiles must be a YAML list of profiles')
    for i, profile in enumerate(profiles):
        missing = [k for k in QOS_KEYS if not isinstance(profile, dict) or k not in profile]
        if missing:
            raise ValueError(f'{where}: offered QoS profile {i} lacks {", ".join(missing)}')
    return profiles


@dataclass(frozen=True)
class TopicSpec:
    """A topic to record.

    Parameters
    ----------
    name : str
        Fully qualified topic name, e.g. ``/tether/state``.
    type_name : str
        ``pkg/msg/Name``.
    definition : str
        ros2msg schema text with nested definitions (rosbag2's MCAP schema data).
    qos_yaml : str
        The offered QoS profiles as rosbag2's YAML text (see :func:`qos_yaml`).
    type_hash : str
        The type's RIHS01 hash (``RIHS01_...``); '' when unknown, which rosbag2 accepts.
    """

    name: str
    type_name: str
    definition: str
    qos_yaml: str
    type_hash: str = ''

    def __post_init__(self) -> None:
        if not self.name.startswith('/') or self.name.endswith('/') or '//' in self.name:
            raise ValueError(f'topic {self.name!r}: needs a fully qualified name like '
                             '/tether/state')
        if not _TYPE_NAME.match(self.type_name):
            raise ValueError(f'topic {self.name}: type {self.type_name!r} is not pkg/msg/Name')
        if not self.definition.strip():
            raise ValueError(f'topic {self.name}: empty message definition')
        parse_qos_yaml(self.qos_yaml, f'topic {self.name}')
        if self.type_hash and not self.type_hash.startswith('RIHS01_'):
            raise ValueError(f'topic {self.name}: type hash {self.type_hash!r} is not RIHS01_')


# --- metadata records -------------------------------------------------------------------

def parameters_metadata(sections: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """The ``tether_hil.parameters`` record: node name -> JSON of its parameters."""
    return {node: json.dumps(dict(values), sort_keys=True, allow_nan=False)
            for node, values in sections.items()}


def law_metadata(summary: Mapping[str, Any]) -> dict[str, str]:
    """The ``tether_hil.law`` record: each summary key -> its JSON value."""
    return {key: json.dumps(value, allow_nan=False) for key, value in summary.items()}


def _version_metadata() -> dict[str, str]:
    return {'package': PACKAGE, 'version': VERSION}


def _decode_json_record(record: Mapping[str, str], name: str) -> dict[str, Any]:
    try:
        return {key: json.loads(value) for key, value in record.items()}
    except json.JSONDecodeError as err:
        raise ValueError(f'metadata record {name}: a value is not JSON: {err}') from err


def _check_metadata(metadata: Mapping[str, Mapping[str, str]]) -> None:
    for name, record in metadata.items():
        if name in WRITER_RECORDS:
            raise ValueError(f'metadata record {name!r} is written by the bag writer itself')
        if not isinstance(record, Mapping) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in record.items()):
            raise ValueError(f'metadata record {name!r}: must map strings to strings')


# --- rosbag2 metadata -------------------------------------------------------------------

def _dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


@dataclass
class _Counts:
    """Messages written so far: per topic, and the log-time range [ns]."""

    per_topic: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def add(self, topic: str, log_time_ns: int) -> None:
        self.per_topic[topic] = self.per_topic.get(topic, 0) + 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns,
                                                                      log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    @property
    def total(self) -> int:
        return sum(self.per_topic.values())


def _bagfile_information(file_name: str, topics: Sequence[TopicSpec],
                         counts: _Counts) -> dict[str, Any]:
    """rosbag2's BagMetadata (version 9) as plain data."""
    start = INT64_MAX if counts.start_ns is None else counts.start_ns
    duration = 0 if counts.start_ns is None else counts.end_ns - counts.start_ns
    total = counts.total
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type_name,
                                'serialization_format': MESSAGE_ENCODING,
                                'offered_qos_profiles': parse_qos_yaml(t.qos_yaml, t.name),
                                'type_description_hash': t.type_hash},
             'message_count': counts.per_topic.get(t.name, 0)}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': total}],
        'custom_data': None,
        'ros_distro': ROS_DISTRO,
    }


def _write_text_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as out:
        out.write(text)
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, path)


# --- writing ----------------------------------------------------------------------------

class _McapOut:
    """One MCAP file being written with rosbag2's conventions, and its metadata.yaml."""

    def __init__(self, path: Path, file_name: str, chunk_size: int) -> None:
        """Write ``path``; metadata name it ``file_name`` (recover renames it into place)."""
        self.directory = path.parent
        self.file_name = file_name
        self.path = path
        self.topics: dict[str, TopicSpec] = {}
        self.counts = _Counts()
        self._stream = open(self.path, 'xb')
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, tuple[int, str]] = {}  # type -> (schema id, definition)
        self._channels: dict[str, int] = {}

    def add_metadata(self, name: str, record: Mapping[str, str]) -> None:
        self._writer.add_metadata(name, dict(record))

    def add_topic(self, spec: TopicSpec) -> None:
        if spec.name in self.topics:
            raise ValueError(f'topic {spec.name} is already in the bag')
        if spec.type_name in self._schemas:
            schema_id, definition = self._schemas[spec.type_name]
            if definition != spec.definition:
                raise ValueError(f'topic {spec.name}: type {spec.type_name} was registered '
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
        return _bagfile_information(self.file_name, list(self.topics.values()), self.counts)

    def write_metadata_yaml(self) -> None:
        _write_text_atomically(self.directory / METADATA_FILE,
                               _dump_yaml({'rosbag2_bagfile_information': self.information()}))

    def finish_mcap(self) -> None:
        """The rosbag2 record with the final counts, summary and footer; closes the file."""
        self._writer.add_metadata(ROSBAG2_RECORD,
                                  {'serialized_metadata': _dump_yaml(self.information())})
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
        ``tether_hil.version`` are the writer's own.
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
            raise ValueError(f'chunk_size = {chunk_size!r}: must be > 0')
        if not (math.isfinite(flush_interval_s) and flush_interval_s > 0.0):
            raise ValueError(f'flush_interval_s = {flush_interval_s!r}: must be > 0')
        _check_metadata(metadata)
        _check_topics(topics)
        self.directory = Path(directory)
        _prepare_directory(self.directory, overwrite)
        self._flush_interval_s = flush_interval_s
        name = f'{self.directory.name}_0.mcap'
        self._out = _McapOut(self.directory / name, name, chunk_size)
        self._out.add_metadata(VERSION_RECORD, _version_metadata())
        for record_name, record in metadata.items():
            self._out.add_metadata(record_name, record)
        for spec in topics:
            self._out.add_topic(spec)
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
        """Messages written so far, per topic."""
        return {name: self._out.counts.per_topic.get(name, 0) for name in self._out.topics}

    def add_topic(self, spec: TopicSpec) -> None:
        """Register a topic discovered after open (metadata.yaml is rewritten)."""
        self._check_open()
        self._out.add_topic(spec)
        self._out.write_metadata_yaml()

    def add_metadata(self, name: str, record: Mapping[str, str]) -> None:
        """Write an MCAP metadata record now (MCAP allows them anywhere in the file)."""
        self._check_open()
        _check_metadata({name: record})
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
        if topic not in self._out.topics:
            raise ValueError(f'topic {topic!r} is not in the bag; known: '
                             f'{", ".join(sorted(self._out.topics)) or "none"}')
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        for what, value in (('log_time_ns', log_time_ns), ('publish_time_ns', publish)):
            if isinstance(value, bool) or not isinstance(value, int) \
                    or not 0 <= value <= INT64_MAX:
                raise ValueError(f'{what} = {value!r}: must be an integer in [0, 2^63)')
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise ValueError(f'data for {topic}: expected bytes, got {type(data).__name__}')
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
            raise ValueError(f'bag {self.directory} is closed')

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _check_topics(topics: Sequence[TopicSpec]) -> None:
    names = [t.name for t in topics]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f'topics given twice: {", ".join(twice)}')
    definitions: dict[str, str] = {}
    for t in topics:
        if definitions.setdefault(t.type_name, t.definition) != t.definition:
            raise ValueError(f'type {t.type_name} is given with two different definitions')


def check_target(directory: Path, overwrite: bool) -> None:
    """ValueError unless a bag may be written to ``directory`` (checked, nothing touched)."""
    if directory.exists() and not directory.is_dir():
        raise ValueError(f'bag path {directory} exists and is not a directory')
    if directory.is_dir() and any(directory.iterdir()):
        if not overwrite:
            raise ValueError(f'bag directory {directory} exists and is not empty; '
                             'choose another path or allow overwriting it')
        foreign = sorted(p.name for p in directory.iterdir() if not _is_bag_file(p))
        if foreign:
            raise ValueError(f'refusing to overwrite {directory}: it holds files that are '
                             f'not part of a bag ({", ".join(foreign)})')


def _prepare_directory(directory: Path, overwrite: bool) -> None:
    check_target(directory, overwrite)
    if directory.is_dir() and any(directory.iterdir()):
        shutil.rmtree(directory)
    directory.mkdir(parents=True, exist_ok=True)


# --- reading ----------------------------------------------------------------------------

class BagMessage(NamedTuple):
    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass(frozen=True)
class BagTopic:
    name: str
    type_name: str
    definition: str
    qos_yaml: str
    type_hash: str
    message_count: int


@dataclass(frozen=True)
class Bag:
    """A finalised bag read into memory; messages in log-time order."""

    directory: Path
    metadata: dict[str, dict[str, str]]  # MCAP metadata records by name
    topics: dict[str, BagTopic]
    messages: list[BagMessage]
    start_ns: int | None  # first log time, None for an empty bag
    end_ns: int | None  # last log time

    @property
    def version(self) -> str:
        return self.metadata[VERSION_RECORD]['version']

    @property
    def parameters(self) -> dict[str, dict[str, Any]]:
        """node name -> parameters; {} if the recorder never got them."""
        record = self.metadata.get(PARAMETERS_RECORD)
        return {} if record is None else _decode_json_record(record, PARAMETERS_RECORD)

    @property
    def law(self) -> dict[str, Any] | None:
        """The law summary; None if the recorder never derived it."""
        record = self.metadata.get(LAW_RECORD)
        return None if record is None else _decode_json_record(record, LAW_RECORD)

    def on(self, topic: str) -> list[BagMessage]:
        """The messages of one topic; ValueError if the bag lacks it."""
        if topic not in self.topics:
            raise ValueError(f'bag {self.directory} has no topic {topic}; it has '
                             f'{", ".join(sorted(self.topics)) or "none"}')
        return [m for m in self.messages if m.topic == topic]


def _find_mcap(directory: Path) -> Path:
    if not directory.is_dir():
        raise ValueError(f'{directory} is not a directory (a bag is a directory)')
    files = sorted(p for p in directory.glob('*.mcap') if p.is_file())
    if not files:
        raise ValueError(f'{directory}: no .mcap file: not a bag')
    if len(files) > 1:
        raise ValueError(f'{directory}: several .mcap files ({", ".join(p.name for p in files)})'
                         '; split bags are not supported')
    return files[0]


def _read_metadata_yaml(directory: Path) -> dict[str, Any]:
    path = directory / METADATA_FILE
    if not path.is_file():
        raise ValueError(f'{directory}: no {METADATA_FILE}: not a rosbag2 bag')
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f'{path}: YAML syntax error: {err}') from err
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise ValueError(f'{path}: no rosbag2_bagfile_information mapping')
    if info.get('storage_identifier') != STORAGE_IDENTIFIER:
        raise ValueError(f'{path}: storage {info.get("storage_identifier")!r}, expected '
                         f'{STORAGE_IDENTIFIER!r}')
    return info


def _check_version(record: Mapping[str, str] | None, where: str) -> None:
    if record is None:
        raise ValueError(f'{where}: no {VERSION_RECORD} metadata: not written by {PACKAGE}')
    package, version = record.get('package'), record.get('version', '')
    if package != PACKAGE:
        raise ValueError(f'{where}: written by {package!r}, not {PACKAGE}')

    def key(text: str) -> tuple[int, ...]:
        match = re.match(r'^(\d+)\.(\d+)\.(\d+)', text)
        if not match:
            raise ValueError(f'{where}: {PACKAGE} version {text!r} is not X.Y.Z')
        major, minor, _ = (int(g) for g in match.groups())
        return (major, minor) if major == 0 else (major,)

    if key(version) != key(VERSION):
        raise ValueError(f'{where}: written by {PACKAGE} {version}, which this {PACKAGE} '
                         f'{VERSION} cannot read (incompatible version)')


def _damaged(path: Path, detail: str) -> ValueError:
    """The error for a bag that :func:`recover` can repair (``path`` is its MCAP file)."""
    return ValueError(f'{path.parent}: truncated: run tether-hil bag recover {path.parent} '
                      f'({path.name}: {detail})')


def _check_mcap_ends(stream, path: Path) -> None:
    """Head magic (else not an MCAP file) and footer + tail magic (else truncated)."""
    size = os.fstat(stream.fileno()).st_size
    stream.seek(0)
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise ValueError(f'{path}: not an MCAP file (bad magic)')
    tail_length = _FOOTER_LENGTH + len(MCAP_MAGIC)
    if size < 2 * len(MCAP_MAGIC) + tail_length:
        raise _damaged(path, f'{size} bytes, no footer; was the recorder killed?')
    stream.seek(size - tail_length)
    tail = stream.read(tail_length)
    if tail[-len(MCAP_MAGIC):] != MCAP_MAGIC or tail[0] != Opcode.FOOTER \
            or struct.unpack_from('<Q', tail, 1)[0] != _FOOTER_LENGTH - 9:
        raise _damaged(path, 'no footer; was the recorder killed?')


@dataclass(frozen=True)
class _Opened:
    info: dict[str, Any]  # metadata.yaml's rosbag2_bagfile_information
    metadata: dict[str, dict[str, str]]
    topics: dict[str, BagTopic]
    start_ns: int | None
    end_ns: int | None


def _open_bag(directory: Path, stream, mcap_path: Path) -> tuple[_Opened, Any]:
    info = _read_metadata_yaml(directory)
    if mcap_path.name not in [Path(p).name for p in info.get('relative_file_paths') or []]:
        raise ValueError(f'{directory}/{METADATA_FILE} does not list {mcap_path.name}')
    _check_mcap_ends(stream, mcap_path)
    stream.seek(0)
    reader = make_reader(stream)
    try:
        header = reader.get_header()
        if header.profile != PROFILE:
            raise ValueError(f'{mcap_path}: MCAP profile {header.profile!r}, expected '
                             f'{PROFILE!r} (not a rosbag2 MCAP)')
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise _damaged(mcap_path, 'no summary statistics')
        metadata: dict[str, dict[str, str]] = {}
        for record in reader.iter_metadata():
            if record.name in metadata:
                raise ValueError(f'{mcap_path}: metadata record {record.name} appears twice')
            metadata[record.name] = dict(record.metadata)
    except McapError as err:
        raise _damaged(mcap_path, f'unreadable: {err}') from err
    _check_version(metadata.get(VERSION_RECORD), str(directory))
    stats = summary.statistics
    if stats.message_count != info.get('message_count'):
        raise _damaged(mcap_path, f'{METADATA_FILE} says {info.get("message_count")} '
                                  f'messages, the MCAP holds {stats.message_count}')
    topics = {}
    for channel in summary.channels.values():
        if channel.schema_id not in summary.schemas:
            raise ValueError(f'{mcap_path}: topic {channel.topic} has no schema')
        schema = summary.schemas[channel.schema_id]
        if channel.message_encoding != MESSAGE_ENCODING or schema.encoding != SCHEMA_ENCODING:
            raise ValueError(f'{mcap_path}: topic {channel.topic} has encoding '
                             f'{channel.message_encoding}/{schema.encoding}, expected '
                             f'{MESSAGE_ENCODING}/{SCHEMA_ENCODING}')
        topics[channel.topic] = BagTopic(
            name=channel.topic, type_name=schema.name, definition=schema.data.decode(),
            qos_yaml=channel.metadata.get('offered_qos_profiles', ''),
            type_hash=channel.metadata.get('topic_type_hash', ''),
            message_count=stats.channel_message_counts.get(channel.id, 0))
    empty = stats.message_count == 0
    return _Opened(info=info, metadata=metadata, topics=topics,
                   start_ns=None if empty else stats.message_start_time,
                   end_ns=None if empty else stats.message_end_time), reader


def read_bag(directory: str | Path) -> Bag:
    """Read a finalised bag; ValueError (with what to do) if it is not one.

    Refused: not a directory, no metadata.yaml, no .mcap, not an MCAP file, a profile other
    than ros2, no or an incompatible tether_hil version, a truncated (killed) bag.
    """
    directory = Path(directory)
    mcap_path = _find_mcap(directory)
    with open(mcap_path, 'rb') as stream:
        opened, reader = _open_bag(directory, stream, mcap_path)
        try:
            messages = [BagMessage(channel.topic, message.log_time, message.publish_time,
                                   message.data)
                        for _, channel, message in reader.iter_messages(log_time_order=True)]
        except McapError as err:
            raise _damaged(mcap_path, f'unreadable: {err}') from err
    return Bag(directory=directory, metadata=opened.metadata, topics=opened.topics,
               messages=messages, start_ns=opened.start_ns, end_ns=opened.end_ns)


def info(directory: str | Path) -> dict[str, Any]:
    """Summary for ``tether-hil bag info``, from the MCAP summary (no message is read).

    Keys: path, version, message_count, start_ns, end_ns, duration_s, topics (name ->
    type and count), parameters (node -> values), law (summary or None).
    """
    directory = Path(directory)
    mcap_path = _find_mcap(directory)
    with open(mcap_path, 'rb') as stream:
        opened, _ = _open_bag(directory, stream, mcap_path)
    bag = Bag(directory=directory, metadata=opened.metadata, topics=opened.topics,
              messages=[], start_ns=opened.start_ns, end_ns=opened.end_ns)
    return {
        'path': str(directory),
        'version': bag.version,
        'message_count': sum(t.message_count for t in bag.topics.values()),
        'start_ns': bag.start_ns,
        'end_ns': bag.end_ns,
        'duration_s': 0.0 if bag.start_ns is None else (bag.end_ns - bag.start_ns) / NS_PER_S,
        'topics': {t.name: {'type': t.type_name, 'count': t.message_count}
                   for t in sorted(bag.topics.values(), key=lambda t: t.name)},
        'parameters': bag.parameters,
        'law': bag.law,
    }


# --- recovery ---------------------------------------------------------------------------

@dataclass(frozen=True)
class RecoverReport:
    """What :func:`recover` kept and dropped."""

    directory: Path
    original: Path  # the file as found, kept beside the rewritten one
    messages_per_topic: dict[str, int]
    last_log_time_ns: int | None
    bytes_kept: int  # of the data section, up to the last complete record
    bytes_dropped: int  # cut or corrupt tail of the data section (0 for a finalised file)

    @property
    def message_count(self) -> int:
        return sum(self.messages_per_topic.values())


@dataclass
class _Scan:
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    messages: list[Message] = field(default_factory=list)
    kept: int = 0  # end offset of the last complete record
    complete: bool = False  # reached DataEnd or Footer


def _scan(path: Path) -> _Scan:
    """Records of the data section up to the first cut or corrupt one."""
    scan = _Scan()
    with open(path, 'rb') as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ValueError(f'{path}: not an MCAP file (bad magic)')
        scan.kept = len(MCAP_MAGIC)
        while True:
            head = stream.read(9)
            if len(head) < 9:
                break
            opcode, length = head[0], struct.unpack_from('<Q', head, 1)[0]
            body = stream.read(length)
            if len(body) < length:
                break
            try:
                records = _parse(opcode, body)
            except (McapError, ValueError, struct.error, UnicodeDecodeError):
                break  # a corrupt record: keep what came before it
            if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                scan.complete = True
                break
            for record in records:
                if isinstance(record, Header):
                    scan.header = record
                elif isinstance(record, Schema):
                    scan.schemas[record.id] = record
                elif isinstance(record, Channel):
                    scan.channels[record.id] = record
                elif isinstance(record, Metadata):
                    scan.metadata.append(record)
                elif isinstance(record, Message):
                    scan.messages.append(record)
            scan.kept = stream.tell()
    return scan


def _parse(opcode: int, body: bytes) -> list:
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.CHUNK:
        return breakup_chunk(Chunk.read(stream), validate_crc=True)
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    readers = {Opcode.HEADER: Header, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel,
               Opcode.METADATA: Metadata, Opcode.DATA_END: DataEnd, Opcode.FOOTER: Footer}
    return [readers[opcode].read(stream)] if opcode in readers else []


def recover(directory: str | Path) -> RecoverReport:
    """Rewrite a killed (or any) bag as a finalised one from the complete records on disk.

    The cut file is kept as ``DIR_0.mcap.orig`` (hard link, so the bag's file name always
    exists); the new file is written beside it and renamed into place, then metadata.yaml.
    Every complete chunk is kept; a cut or corrupt tail is dropped. ValueError if the file
    is not an MCAP, has a profile other than ros2, holds no topic, or ``.orig`` exists.
    """
    directory = Path(directory)
    mcap_path = _find_mcap(directory)
    original = mcap_path.with_name(mcap_path.name + ORIGINAL_SUFFIX)
    if original.exists():
        raise ValueError(f'{original} exists (from an earlier recover?): move it away first')
    size = mcap_path.stat().st_size
    scan = _scan(mcap_path)
    if scan.header is None:
        raise ValueError(f'{mcap_path}: cut before its header: nothing to recover')
    if scan.header.profile != PROFILE:
        raise ValueError(f'{mcap_path}: MCAP profile {scan.header.profile!r}, expected '
                         f'{PROFILE!r} (not a rosbag2 MCAP)')
    if not scan.channels:
        raise ValueError(f'{mcap_path}: no complete chunk with topics ({size} bytes): '
                         'the recorder was killed before it wrote any message')
    tmp = mcap_path.with_name(mcap_path.name + '.recovering')
    tmp.unlink(missing_ok=True)  # left by a recover that was itself interrupted
    out = _McapOut(tmp, mcap_path.name, DEFAULT_CHUNK_SIZE)
    for record in scan.metadata:
        if record.name != ROSBAG2_RECORD:
            out.add_metadata(record.name, record.metadata)
    topic_of = {}
    for channel in sorted(scan.channels.values(), key=lambda c: c.id):
        schema = scan.schemas[channel.schema_id]
        out.add_topic(TopicSpec(name=channel.topic, type_name=schema.name,
                                definition=schema.data.decode(),
                                qos_yaml=channel.metadata.get('offered_qos_profiles', ''),
                                type_hash=channel.metadata.get('topic_type_hash', '')))
        topic_of[channel.id] = channel.topic
    for message in scan.messages:
        out.write(topic_of[message.channel_id], message.data, message.log_time,
                  message.publish_time)
    out.finish_mcap()
    os.link(mcap_path, original)
    os.replace(out.path, mcap_path)
    out.write_metadata_yaml()
    return RecoverReport(directory=directory, original=original,
                         messages_per_topic={t: out.counts.per_topic.get(t, 0)
                                             for t in out.topics},
                         last_log_time_ns=out.counts.end_ns, bytes_kept=scan.kept,
                         bytes_dropped=0 if scan.complete else size - scan.kept)
