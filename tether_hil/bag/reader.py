"""Reading finalised bags: refusals, integrity (CRCs, bound records), the summary.

Every failure is one :class:`~tether_rig.errors.ConfigError` (not a bag of this project:
the tools exit 2) or :class:`~tether_rig.errors.DamagedBagError` (cut, corrupt or edited:
exit 1) whose message names the file.
"""
from __future__ import annotations

import os
import re
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, NamedTuple, Optional

import yaml
from mcap.opcode import Opcode
from mcap.reader import make_reader

from tether_hil.bag import format as fmt  # fmt.VERSION: looked up when reading
from tether_hil.bag.format import (
    LAW_RECORD, MCAP_MAGIC, MESSAGE_ENCODING, METADATA_FILE, NS_PER_S, PACKAGE,
    PARAMETERS_RECORD, PLATFORM_RECORD, PROFILE, PROFILE_RECORD, RECOVERED_RECORD,
    ROSBAG2_RECORD, RUN_RECORD_TOPIC, SCHEMA_ENCODING, STORAGE_IDENTIFIER, VERSION_RECORD,
    decode_json_record, parse_bound_record, quote, shorten)
from tether_rig.errors import ConfigError, DamagedBagError
from tether_rig.sections import rig_namespace

_FOOTER_LENGTH = 1 + 8 + 8 + 8 + 4  # opcode, length, summary start, offsets start, crc
_DATA_END_LENGTH = 1 + 8 + 4  # opcode, length, data section crc
_CRC_BLOCK = 1 << 20  # [bytes] read at a time to check a CRC
MAX_METADATA_YAML = 16 << 20  # [bytes] a rosbag2 metadata.yaml is a few kB

Progress = Callable[[int, int], None]  # (done, total)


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
    """A finalised bag read into memory; messages in log-time order.

    ``topics`` and ``messages`` leave out the writer's own run-record channel (its
    messages are the bound copies of ``metadata``, checked when the bag is read).
    """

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
        if record is None:
            return {}
        sections = decode_json_record(record, PARAMETERS_RECORD, str(self.directory))
        for node, values in sections.items():
            if not isinstance(values, dict):
                raise DamagedBagError(f'{self.directory}: metadata record {PARAMETERS_RECORD}: '
                                      f'{quote(node)} is {quote(values)}, not a JSON object '
                                      'of parameter values')
        return sections

    @property
    def law(self) -> dict[str, Any] | None:
        """The law summary; None if the recorder never derived it."""
        record = self.metadata.get(LAW_RECORD)
        return None if record is None else decode_json_record(record, LAW_RECORD,
                                                              str(self.directory))

    @property
    def platform(self) -> dict[str, Any] | None:
        """The platform the bag was made on (:mod:`~tether_hil.bag.platform`); None for a
        bag from before the record."""
        record = self.metadata.get(PLATFORM_RECORD)
        return None if record is None else decode_json_record(record, PLATFORM_RECORD,
                                                              str(self.directory))

    @property
    def profile(self) -> dict[str, Any] | None:
        """The stored tension profile the commands follow; None for a law's run."""
        record = self.metadata.get(PROFILE_RECORD)
        return None if record is None else decode_json_record(record, PROFILE_RECORD,
                                                              str(self.directory))

    @property
    def recovered(self) -> dict[str, str] | None:
        """The mark :func:`recover` leaves (what it kept and dropped); None if never."""
        return self.metadata.get(RECOVERED_RECORD)

    def on(self, topic: str) -> list[BagMessage]:
        """The messages of one topic; ConfigError if the bag lacks it."""
        if topic not in self.topics:
            raise ConfigError(f'bag {self.directory} has no topic {topic}; it has '
                              f'{", ".join(sorted(self.topics)) or "none"}')
        return [m for m in self.messages if m.topic == topic]


def find_mcap(directory: Path) -> Path:
    if not directory.is_dir():
        raise ConfigError(f'{directory} is not a directory (a bag is a directory)')
    files = sorted(p for p in directory.glob('*.mcap') if p.is_file())
    if not files:
        raise ConfigError(f'{directory}: no .mcap file: not a bag')
    if len(files) > 1:
        raise ConfigError(f'{directory}: several .mcap files '
                          f'({shorten(", ".join(p.name for p in files))}); split bags are not '
                          'supported')
    return files[0]


def open_mcap(path: Path):
    """``path`` opened for reading; ConfigError (one line) if the system refuses."""
    try:
        return open(path, 'rb')
    except OSError as err:
        raise ConfigError(f'{path}: cannot read it: {err.strerror}') from err


def read_metadata_yaml(directory: Path) -> dict[str, Any]:
    path = directory / METADATA_FILE
    if not path.is_file():
        raise ConfigError(f'{directory}: no {METADATA_FILE} file: not a rosbag2 bag')
    if path.stat().st_size > MAX_METADATA_YAML:
        raise DamagedBagError(f'{path}: {path.stat().st_size} bytes, more than a rosbag2 '
                              f'{METADATA_FILE} ({MAX_METADATA_YAML} bytes at most)')
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ConfigError(f'{path}: cannot read it: {err.strerror}') from err
    except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as err:
        raise DamagedBagError(f'{path}: not YAML: {shorten(str(err))}') from err
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise DamagedBagError(f'{path}: no rosbag2_bagfile_information mapping')
    if info.get('storage_identifier') != STORAGE_IDENTIFIER:
        raise ConfigError(f'{path}: storage {quote(info.get("storage_identifier"))}, expected '
                          f'{STORAGE_IDENTIFIER!r}')
    return info


def _check_version(record: Mapping[str, str] | None, where: str) -> None:
    if record is None:
        raise ConfigError(f'{where}: no {VERSION_RECORD} metadata: not written by {PACKAGE}')
    package, version = record.get('package'), record.get('version', '')
    if package != PACKAGE:
        raise ConfigError(f'{where}: written by {quote(package)}, not {PACKAGE}')

    def key(text: str) -> tuple[int, ...]:
        match = re.match(r'^(\d+)\.(\d+)\.(\d+)', text)
        if not match:
            raise ConfigError(f'{where}: {PACKAGE} version {quote(text)} is not X.Y.Z')
        major, minor, _ = (int(g) for g in match.groups())
        return (major, minor) if major == 0 else (major,)

    if key(version) != key(fmt.VERSION):
        raise ConfigError(f'{where}: written by {PACKAGE} {shorten(version, 40)}, which this '
                          f'{PACKAGE} {fmt.VERSION} cannot read (incompatible version)')


def damaged(path: Path, detail: str) -> DamagedBagError:
    """The error for a bag that :func:`recover` can repair (``path`` is its MCAP file)."""
    return DamagedBagError(f'{path.parent}: truncated: run tether-hil bag recover '
                           f'{path.parent} ({path.name}: {detail})')


class EditedBagError(DamagedBagError):
    """A bag changed after it was written, or corrupt (not merely cut): see :func:`edited`;
    ``verdict`` is the message without the file."""

    def __init__(self, path: Path, detail: str) -> None:
        self.verdict = f'edited or corrupt: {detail}'
        super().__init__(f'{path}: {self.verdict}')


def edited(path: Path, detail: str) -> EditedBagError:
    """The error for a bag changed after it was written (``path``: its MCAP file, or the
    metadata.yaml)."""
    return EditedBagError(path, detail)


def _crc(stream, start: int, end: int) -> int:
    stream.seek(start)
    crc, left = 0, end - start
    while left > 0:
        block = stream.read(min(_CRC_BLOCK, left))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc


def check_mcap_ends(stream, path: Path) -> None:
    """Head magic (else not an MCAP file), footer and tail magic (else truncated)."""
    size = os.fstat(stream.fileno()).st_size
    stream.seek(0)
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise ConfigError(f'{path}: not an MCAP file (bad magic)')
    tail_length = _FOOTER_LENGTH + len(MCAP_MAGIC)
    if size < 2 * len(MCAP_MAGIC) + tail_length:
        raise damaged(path, f'{size} bytes, no footer; was the recorder killed?')
    stream.seek(size - tail_length)
    tail = stream.read(tail_length)
    if tail[-len(MCAP_MAGIC):] != MCAP_MAGIC or tail[0] != Opcode.FOOTER \
            or struct.unpack_from('<Q', tail, 1)[0] != _FOOTER_LENGTH - 9:
        raise damaged(path, 'no footer; was the recorder killed?')


def check_crcs(stream, path: Path) -> None:
    """The CRCs of the summary and of the data section (else edited or corrupt)."""
    size = os.fstat(stream.fileno()).st_size
    tail_length = _FOOTER_LENGTH + len(MCAP_MAGIC)
    stream.seek(size - tail_length)
    tail = stream.read(tail_length)
    summary_start, _, summary_crc = struct.unpack_from('<QQI', tail, 9)
    footer_at = size - tail_length
    if not len(MCAP_MAGIC) + _DATA_END_LENGTH <= summary_start <= footer_at:
        raise edited(path, f'the footer points its summary at byte {summary_start} of {size}')
    if summary_crc and _crc(stream, summary_start, size - len(MCAP_MAGIC) - 4) != summary_crc:
        raise edited(path, 'the summary section does not match its CRC')
    data_end_at = summary_start - _DATA_END_LENGTH
    stream.seek(data_end_at)
    data_end = stream.read(_DATA_END_LENGTH)
    if data_end[0] != Opcode.DATA_END or struct.unpack_from('<Q', data_end, 1)[0] != 4:
        raise edited(path, 'no data-end record before the summary')
    (data_crc,) = struct.unpack_from('<I', data_end, 9)
    if data_crc == 0:
        raise edited(path, 'the data section has no CRC (not written by this tether_hil)')
    if _crc(stream, 0, data_end_at) != data_crc:
        raise edited(path, 'the data section does not match its CRC (a byte changed after '
                           'the bag was written)')


@dataclass(frozen=True)
class Opened:
    info: dict[str, Any]  # metadata.yaml's rosbag2_bagfile_information
    metadata: dict[str, dict[str, str]]
    topics: dict[str, BagTopic]
    start_ns: int | None
    end_ns: int | None
    message_count: int  # without the run-record channel
    channel_counts: dict[int, tuple[str, int]]  # channel id -> (topic, Statistics count)


def _verify_bound(reader, metadata: Mapping[str, Mapping[str, str]], path: Path) -> None:
    """Each metadata record (but rosbag2) equals its copy on the run-record channel."""
    bound: dict[str, dict[str, str]] = {}
    for _, _, message in reader.iter_messages(topics=[RUN_RECORD_TOPIC]):
        name, record = parse_bound_record(message.data, str(path))
        if name in bound:
            raise edited(path, f'metadata record {quote(name)} is bound twice')
        bound[name] = record
    if not bound:
        raise edited(path, f'no {RUN_RECORD_TOPIC} messages bind its metadata records')
    for name, record in metadata.items():
        if name == ROSBAG2_RECORD:
            continue
        if name not in bound:
            raise edited(path, f'metadata record {quote(name)} was added after writing')
        if record != bound[name]:
            keys = sorted(k for k in set(record) | set(bound[name])
                          if record.get(k) != bound[name].get(k))
            raise edited(path, f'metadata record {name} differs from the copy written with '
                               f'the messages (in {quote(", ".join(keys))})')
    for name in bound:
        if name not in metadata:
            raise edited(path, f'metadata record {quote(name)} was deleted')


def _verify_metadata_yaml(info: Mapping[str, Any], record: Optional[Mapping[str, str]],
                          directory: Path) -> None:
    """metadata.yaml says what the MCAP's rosbag2 record (written with it) says."""
    text = None if record is None else record.get('serialized_metadata')
    if text is None:
        raise edited(directory / METADATA_FILE, f'the MCAP has no {ROSBAG2_RECORD} record '
                                                'to compare it with')
    try:
        same = yaml.safe_load(text) == info
    except (yaml.YAMLError, RecursionError):
        same = False
    if not same:
        raise edited(directory / METADATA_FILE, f'it differs from the MCAP\'s '
                                                f'{ROSBAG2_RECORD} record')


def open_bag(directory: Path, stream, mcap_path: Path) -> tuple[Opened, Any]:
    info = read_metadata_yaml(directory)
    files = info.get('relative_file_paths')
    if not isinstance(files, list) or mcap_path.name not in [
            Path(str(p)).name for p in files]:
        raise DamagedBagError(f'{directory}/{METADATA_FILE} does not list {mcap_path.name}')
    check_mcap_ends(stream, mcap_path)
    stream.seek(0)
    try:
        reader = make_reader(stream, validate_crcs=True)
        header = reader.get_header()
        if header.profile != PROFILE:
            raise ConfigError(f'{mcap_path}: MCAP profile {quote(header.profile)}, expected '
                              f'{PROFILE!r} (not a rosbag2 MCAP)')
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise damaged(mcap_path, 'no summary statistics')
        metadata: dict[str, dict[str, str]] = {}
        for record in reader.iter_metadata():
            if record.name in metadata:
                raise edited(mcap_path, f'metadata record {quote(record.name)} appears twice')
            metadata[record.name] = dict(record.metadata)
        _check_version(metadata.get(VERSION_RECORD), str(directory))
        check_crcs(stream, mcap_path)
        _verify_bound(reader, metadata, mcap_path)
    except (ConfigError, DamagedBagError):
        raise
    except Exception as err:  # the CRCs held: a writer's bug or a forged file, not a cut
        raise edited(mcap_path, f'unreadable: {type(err).__name__}: '
                                f'{shorten(str(err))}') from err
    stats = summary.statistics
    count = info.get('message_count')
    if count != stats.message_count:
        # A recorder killed before its final metadata.yaml leaves an earlier, smaller count;
        # no writer leaves a larger one (or a count that is not a number).
        cut = isinstance(count, int) and not isinstance(count, bool) and \
            count < stats.message_count
        raise (damaged if cut else edited)(
            mcap_path, f'{METADATA_FILE} says {quote(count)} messages, the MCAP holds '
                       f'{stats.message_count}')
    _verify_metadata_yaml(info, metadata.get(ROSBAG2_RECORD), directory)
    channel_counts = {c.id: (c.topic, stats.channel_message_counts.get(c.id, 0))
                      for c in summary.channels.values()}
    _verify_topic_counts(info, channel_counts, directory)
    topics = {}
    for channel in summary.channels.values():
        if channel.schema_id not in summary.schemas:
            raise edited(mcap_path, f'topic {quote(channel.topic)} has no schema')
        schema = summary.schemas[channel.schema_id]
        if channel.message_encoding != MESSAGE_ENCODING or schema.encoding != SCHEMA_ENCODING:
            raise ConfigError(f'{mcap_path}: topic {quote(channel.topic)} has encoding '
                              f'{quote(channel.message_encoding)}/{quote(schema.encoding)}, '
                              f'expected {MESSAGE_ENCODING}/{SCHEMA_ENCODING}')
        if channel.topic == RUN_RECORD_TOPIC:
            continue
        try:
            definition = schema.data.decode()
        except UnicodeDecodeError as err:
            raise edited(mcap_path, f'the schema of {quote(channel.topic)} is not UTF-8') \
                from err
        topics[channel.topic] = BagTopic(
            name=channel.topic, type_name=schema.name, definition=definition,
            qos_yaml=channel.metadata.get('offered_qos_profiles', ''),
            type_hash=channel.metadata.get('topic_type_hash', ''),
            message_count=stats.channel_message_counts.get(channel.id, 0))
    count = sum(t.message_count for t in topics.values())
    return Opened(info=info, metadata=metadata, topics=topics,
                  start_ns=stats.message_start_time if count else None,
                  end_ns=stats.message_end_time if count else None,
                  message_count=count, channel_counts=channel_counts), reader


def _verify_topic_counts(info: Mapping[str, Any], channel_counts: Mapping[int, tuple[str, int]],
                         directory: Path) -> None:
    """metadata.yaml's count of each topic is the Statistics record's."""
    by_topic = {topic: n for topic, n in channel_counts.values()}
    entries = info.get('topics_with_message_count')
    differ = []
    for entry in entries if isinstance(entries, list) else []:
        meta = entry.get('topic_metadata') if isinstance(entry, dict) else None
        name = meta.get('name') if isinstance(meta, dict) else None
        if name in by_topic and entry.get('message_count') != by_topic[name]:
            differ.append(f'it counts {quote(entry.get("message_count"))} messages on {name}, '
                          f'the MCAP\'s Statistics record {by_topic[name]}')
    if differ:
        raise edited(directory / METADATA_FILE, shorten('; '.join(differ)))


def _verify_channel_counts(opened: Opened, read: Mapping[int, int], path: Path) -> None:
    """The messages read on each channel are as many as the Statistics record counts (an
    edit that moves a message to another channel, or drops it, leaves the summary as it was)."""
    differ = []
    for channel_id in sorted(set(opened.channel_counts) | set(read)):
        topic, counted = opened.channel_counts.get(channel_id, (f'channel {channel_id}', 0))
        if read.get(channel_id, 0) != counted:
            differ.append(f'the chunks hold {read.get(channel_id, 0)} messages on {topic}, '
                          f'the Statistics record counts {counted}')
    if differ:
        raise edited(path, shorten('; '.join(differ)))


def read_bag(directory: str | Path, progress: Optional[Progress] = None) -> Bag:
    """Read a finalised bag; ConfigError or DamagedBagError (with what to do) if not one.

    Refused: not a directory, no metadata.yaml, no .mcap, not an MCAP file, a profile other
    than ros2, no or an incompatible tether_hil version (ConfigError); a truncated (killed)
    bag, a CRC that does not hold, a metadata record that differs from its bound copy
    (DamagedBagError). ``progress(done, total)`` is called as messages are read.
    """
    directory = Path(directory)
    mcap_path = find_mcap(directory)
    with open_mcap(mcap_path) as stream:
        opened, reader = open_bag(directory, stream, mcap_path)
        messages = []
        read: dict[int, int] = {}  # channel id -> messages read
        try:
            for _, channel, message in reader.iter_messages(log_time_order=True):
                read[channel.id] = read.get(channel.id, 0) + 1
                if channel.topic == RUN_RECORD_TOPIC:
                    continue
                messages.append(BagMessage(channel.topic, message.log_time,
                                           message.publish_time, message.data))
                if progress is not None and len(messages) % 10_000 == 0:
                    progress(len(messages), opened.message_count)
        except Exception as err:  # as in open_bag
            raise edited(mcap_path, f'unreadable: {type(err).__name__}: '
                                    f'{shorten(str(err))}') from err
    _verify_channel_counts(opened, read, mcap_path)
    if progress is not None:
        progress(opened.message_count, opened.message_count)
    return Bag(directory=directory, metadata=opened.metadata, topics=opened.topics,
               messages=messages, start_ns=opened.start_ns, end_ns=opened.end_ns)


def topic_messages(directory: str | Path, topic: str) -> list[BagMessage]:
    """The messages on ``topic`` (fully qualified) of a finalised bag, in log-time order,
    without reading the others (errors as :func:`read_bag`'s on opening)."""
    directory = Path(directory)
    mcap_path = find_mcap(directory)
    with open_mcap(mcap_path) as stream:
        _, reader = open_bag(directory, stream, mcap_path)
        try:
            return [BagMessage(channel.topic, message.log_time, message.publish_time,
                               message.data)
                    for _, channel, message in reader.iter_messages(topics=[topic],
                                                                    log_time_order=True)]
        except Exception as err:  # as in open_bag
            raise edited(mcap_path, f'unreadable: {type(err).__name__}: '
                                    f'{shorten(str(err))}') from err


def info(directory: str | Path) -> dict[str, Any]:
    """Summary for ``tether-hil bag info``, from the MCAP summary and the bound records.

    Keys: path, version, message_count, start_ns, end_ns, duration_s, topics (name ->
    type and count), parameters (node -> values), law (summary or None), profile (what
    the stored profile the commands follow is, without its tensions; None: the law's
    commands), recovered (the mark of :func:`recover`, or None), platform (the machine the
    bag was made on, :mod:`~tether_hil.bag.platform`; None: not recorded).
    """
    directory = Path(directory)
    mcap_path = find_mcap(directory)
    with open_mcap(mcap_path) as stream:
        opened, _ = open_bag(directory, stream, mcap_path)
    bag = Bag(directory=directory, metadata=opened.metadata, topics=opened.topics,
              messages=[], start_ns=opened.start_ns, end_ns=opened.end_ns)
    return {
        'path': str(directory),
        'version': bag.version,
        'message_count': opened.message_count,
        'start_ns': bag.start_ns,
        'end_ns': bag.end_ns,
        'duration_s': 0.0 if bag.start_ns is None else (bag.end_ns - bag.start_ns) / NS_PER_S,
        'topics': {t.name: {'type': t.type_name, 'count': t.message_count}
                   for t in sorted(bag.topics.values(), key=lambda t: t.name)},
        'parameters': bag.parameters,
        'law': bag.law,
        'profile': None if bag.profile is None else {
            k: v for k, v in bag.profile.items() if k != 'tensions_N'},
        'recovered': bag.recovered,
        'platform': bag.platform,
        'namespace': rig_namespace(bag.topics),
    }
