"""The bag format: constants, topic and QoS records, metadata records, rosbag2 metadata.

Everything here is plain data shared by the writer, the reader and recovery.
"""
from __future__ import annotations

import json
import re
import struct
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import yaml

from tether_hil import __version__
from tether_rig.errors import (QUOTE_LIMIT, ConfigError, DamagedBagError,  # noqa: F401
                               quote, shorten)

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
PLATFORM_RECORD = 'tether_hil.platform'  # the machine that made it (bag/platform.py)
PROFILE_RECORD = 'tether_hil.profile'  # the commands are a stored profile (optimal)
RECOVERED_RECORD = 'tether_hil.recovered'  # written by recover: the bag was repaired
EDITED_KEY = 'edited'  # in the recovered record: the verdict on the bag it was made from
WRITER_RECORDS = (ROSBAG2_RECORD, VERSION_RECORD)  # the writer makes these itself

# Each metadata record but rosbag2 is also written, as JSON, in a message on this channel:
# inside the compressed, CRC-checked chunks, so an edit of the record shows.
RUN_RECORD_TOPIC = '/tether_hil/run_record'
RUN_RECORD_TYPE = 'std_msgs/msg/String'
RUN_RECORD_DEFINITION = 'string data\n'

DEFAULT_CHUNK_SIZE = 128 * 1024  # [bytes] uncompressed
DEFAULT_FLUSH_INTERVAL_S = 0.5  # [s] wall clock
INT64_MAX = 2 ** 63 - 1
INFINITE_NS = INT64_MAX  # rmw's infinite duration, as rosbag2 writes it
NS_PER_S = 1_000_000_000
MCAP_MAGIC = b'\x89MCAP0\r\n'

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
                raise ConfigError(f'QoS {key} = {quote(getattr(self, key))}: must be one of '
                                  f'{", ".join(choices)}')
        for key in ('depth', 'deadline_ns', 'lifespan_ns', 'liveliness_lease_duration_ns'):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f'QoS {key} = {quote(value)}: must be an integer >= 0')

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
    return dump_yaml([p.as_dict() for p in profiles]).strip()


def parse_qos_yaml(text: str, where: str) -> list[dict[str, Any]]:
    """The profiles of an ``offered_qos_profiles`` YAML text; ConfigError if malformed."""
    try:
        profiles = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f'{where}: offered_qos_profiles is not YAML: '
                          f'{shorten(str(err))}') from err
    if not isinstance(profiles, list):
        raise ConfigError(f'{where}: offered_qos_profiles must be a YAML list of profiles')
    for i, profile in enumerate(profiles):
        missing = [k for k in QOS_KEYS if not isinstance(profile, dict) or k not in profile]
        if missing:
            raise ConfigError(f'{where}: offered QoS profile {i} lacks {", ".join(missing)}')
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
            raise ConfigError(f'topic {quote(self.name)}: needs a fully qualified name like '
                              '/tether/state')
        if not _TYPE_NAME.match(self.type_name):
            raise ConfigError(f'topic {quote(self.name)}: type {quote(self.type_name)} is not '
                              'pkg/msg/Name')
        if not self.definition.strip():
            raise ConfigError(f'topic {quote(self.name)}: empty message definition')
        parse_qos_yaml(self.qos_yaml, f'topic {quote(self.name)}')
        if self.type_hash and not self.type_hash.startswith('RIHS01_'):
            raise ConfigError(f'topic {quote(self.name)}: type hash {quote(self.type_hash)} '
                              'is not RIHS01_')


def run_record_topic() -> TopicSpec:
    """The channel that binds the metadata records to the messages."""
    return TopicSpec(RUN_RECORD_TOPIC, RUN_RECORD_TYPE, RUN_RECORD_DEFINITION,
                     qos_yaml([QosProfile('reliable', 'transient_local', 'keep_last', 1)]))


# --- metadata records -------------------------------------------------------------------

def parameters_metadata(sections: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """The ``tether_hil.parameters`` record: node name -> JSON of its parameters."""
    return {node: json.dumps(dict(values), sort_keys=True, allow_nan=False)
            for node, values in sections.items()}


def law_metadata(summary: Mapping[str, Any]) -> dict[str, str]:
    """The ``tether_hil.law`` record: each summary key -> its JSON value."""
    return {key: json.dumps(value, allow_nan=False) for key, value in summary.items()}


def version_metadata() -> dict[str, str]:
    return {'package': PACKAGE, 'version': VERSION}


def decode_json_record(record: Mapping[str, str], name: str, where: str) -> dict[str, Any]:
    """Each value of a metadata record, JSON-decoded; DamagedBagError naming the bag."""
    try:
        return {key: json.loads(value) for key, value in record.items()}
    except (json.JSONDecodeError, RecursionError) as err:
        raise DamagedBagError(f'{where}: metadata record {name}: a value is not JSON: '
                              f'{shorten(str(err))}') from err


def check_metadata(metadata: Mapping[str, Mapping[str, str]]) -> None:
    for name, record in metadata.items():
        if name in WRITER_RECORDS:
            raise ConfigError(f'metadata record {name!r} is written by the bag writer itself')
        if not isinstance(record, Mapping) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in record.items()):
            raise ConfigError(f'metadata record {name!r}: must map strings to strings')


# --- the bound copies of the metadata records --------------------------------------------

def bound_record(name: str, record: Mapping[str, str]) -> bytes:
    """The CDR bytes of the ``std_msgs/String`` that binds metadata record ``name``."""
    text = json.dumps({'record': name, 'metadata': dict(record)}, sort_keys=True).encode()
    return b'\x00\x01\x00\x00' + struct.pack('<I', len(text) + 1) + text + b'\x00'


def parse_bound_record(data: bytes, where: str) -> tuple[str, dict[str, str]]:
    """(name, record) of one bound copy; DamagedBagError if it is not one."""
    try:
        (size,) = struct.unpack_from('<I', data, 4)
        if data[:4] != b'\x00\x01\x00\x00' or size < 1 or len(data) < 8 + size \
                or data[8 + size - 1] != 0:
            raise ValueError('not a little-endian CDR string')
        doc = json.loads(data[8:8 + size - 1].decode())
        name, record = doc['record'], doc['metadata']
        if not isinstance(name, str) or not isinstance(record, dict) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in record.items()):
            raise ValueError('not a record name and a map of strings')
    except (ValueError, KeyError, TypeError, struct.error, RecursionError) as err:
        raise DamagedBagError(f'{where}: a message on {RUN_RECORD_TOPIC} is not a bound '
                              f'record: {shorten(str(err))}') from err
    return name, record


# --- rosbag2 metadata -------------------------------------------------------------------

def dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


@dataclass
class Counts:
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


def bagfile_information(file_name: str, topics: Sequence[TopicSpec],
                        counts: Counts) -> dict[str, Any]:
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
