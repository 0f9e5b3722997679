"""Crash recovery: a killed recorder's bag rewritten as a finalised one, with a mark."""
from __future__ import annotations

import fcntl
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.records import Channel, Header, Message, Metadata, Schema

from tether_hil.bag import follow
from tether_hil.bag.format import (DEFAULT_CHUNK_SIZE, EDITED_KEY, LIBRARY, MCAP_MAGIC,
                                   METADATA_FILE, ORIGINAL_SUFFIX, PROFILE, RECOVERED_RECORD,
                                   ROSBAG2_RECORD, RUN_RECORD_TOPIC, TopicSpec,
                                   parse_bound_record, quote)
from tether_hil.bag.reader import EditedBagError, find_mcap, open_mcap, read_bag
from tether_hil.bag.writer import McapOut
from tether_rig.errors import ConfigError, DamagedBagError, TetherHilError


@dataclass(frozen=True)
class RecoverReport:
    """What :func:`recover` kept and dropped; ``healthy``: nothing to do, nothing changed."""

    directory: Path
    healthy: bool
    original: Path | None  # the file as found, kept beside the rewritten one
    messages_per_topic: dict[str, int]
    last_log_time_ns: int | None
    bytes_kept: int  # of the data section, up to the last complete record
    bytes_dropped: int  # cut or corrupt tail of the data section (0 for a finalised file)
    records_dropped: tuple[str, ...] = ()  # metadata records whose bound copy was cut

    @property
    def message_count(self) -> int:
        return sum(self.messages_per_topic.values())

    def as_dict(self) -> dict[str, Any]:
        """Plain (JSON-ready) data."""
        return {'directory': str(self.directory), 'healthy': self.healthy,
                'original': None if self.original is None else str(self.original),
                'messages_per_topic': dict(self.messages_per_topic),
                'message_count': self.message_count,
                'last_log_time_ns': self.last_log_time_ns, 'bytes_kept': self.bytes_kept,
                'bytes_dropped': self.bytes_dropped,
                'records_dropped': list(self.records_dropped)}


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
    with open_mcap(path) as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ConfigError(f'{path}: not an MCAP file (bad magic)')
        scan.kept = len(MCAP_MAGIC)
        for opcode, end, records in follow.scan(stream, scan.kept, path.stat().st_size):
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
            scan.kept = end
    return scan


def _verdict(directory: Path, mcap_path: Path) -> TetherHilError | None:
    """Why the bag does not read as it is; None if it does (a recover would change nothing
    worth having)."""
    try:
        read_bag(directory)  # every chunk read: its CRC checked, its messages counted
    except TetherHilError as err:
        return err
    return None


def _check_not_recording(stream, mcap_path: Path) -> None:
    """DamagedBagError if a writer (a recorder) still holds the file; else keep it locked
    for the recover (the lock goes with ``stream``)."""
    try:
        fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise DamagedBagError(f'{mcap_path.parent}: still being recorded (a recorder holds '
                              f'{mcap_path.name}): stop the run first; its recorder finalises '
                              'the bag') from None


def _bound_names(scan: _Scan, mcap_path: Path) -> set[str]:
    run_record = {c.id for c in scan.channels.values() if c.topic == RUN_RECORD_TOPIC}
    names = set()
    for message in scan.messages:
        if message.channel_id in run_record:
            try:
                names.add(parse_bound_record(message.data, str(mcap_path))[0])
            except TetherHilError:
                continue  # an unreadable copy binds nothing
    return names


def recover(directory: str | Path) -> RecoverReport:
    """Rewrite a killed bag as a finalised one from the complete records on disk.

    A healthy bag (it reads as it is) is left untouched: the report says ``healthy``. The
    cut file is kept as ``DIR_0.mcap.orig`` (hard link, so the bag's file name always
    exists); the new file is written beside it and renamed into place, then metadata.yaml.
    Every complete chunk is kept; a cut or corrupt tail is dropped, and so is a metadata
    record whose bound copy was cut. The new file carries a ``tether_hil.recovered`` record
    saying what was kept and dropped, and (``edited``) the reader's verdict when the file
    was corrupt, not merely cut, so that ``bag check`` still fails it. ConfigError if the
    file is not an MCAP, has a profile other than ros2, holds no topic, ``metadata.yaml`` is
    not a file or ``.orig`` exists; DamagedBagError while a writer holds the file (a recorder
    still recording it) or when the bag is whole to its data end but edited (no cut to
    repair).
    """
    directory = Path(directory)
    mcap_path = find_mcap(directory)
    yaml_path = directory / METADATA_FILE
    if yaml_path.exists() and not yaml_path.is_file():
        raise ConfigError(f'{yaml_path} is not a file: move it away first')
    with open_mcap(mcap_path) as held:
        _check_not_recording(held, mcap_path)
        return _recover(directory, mcap_path)


def _recover(directory: Path, mcap_path: Path) -> RecoverReport:
    size = mcap_path.stat().st_size
    verdict = _verdict(directory, mcap_path)
    if verdict is None:
        return RecoverReport(directory=directory, healthy=True, original=None,
                             messages_per_topic={}, last_log_time_ns=None, bytes_kept=size,
                             bytes_dropped=0)
    original = mcap_path.with_name(mcap_path.name + ORIGINAL_SUFFIX)
    if original.exists():
        raise ConfigError(f'{original} exists (from an earlier recover?): move it away first')
    scan = _scan(mcap_path)
    edit = verdict.verdict if isinstance(verdict, EditedBagError) else ''
    if edit and scan.complete:  # every record whole, up to the data end: not a cut
        raise DamagedBagError(f'{mcap_path.parent}: not truncated but {edit}; bag recover '
                              'repairs a cut bag, not an edited one')
    if scan.header is None:
        raise ConfigError(f'{mcap_path}: cut before its header: nothing to recover')
    if scan.header.profile != PROFILE:
        raise ConfigError(f'{mcap_path}: MCAP profile {quote(scan.header.profile)}, expected '
                          f'{PROFILE!r} (not a rosbag2 MCAP)')
    if not scan.channels:
        raise ConfigError(f'{mcap_path}: no complete chunk with topics ({size} bytes): '
                          'the recorder was killed before it wrote any message')
    tmp = mcap_path.with_name(mcap_path.name + '.recovering')
    try:
        tmp.unlink(missing_ok=True)  # left by a recover that was itself interrupted
        out = McapOut(tmp, mcap_path.name, DEFAULT_CHUNK_SIZE)
    except OSError as err:
        raise ConfigError(f'{tmp}: cannot write the recovered file: {err.strerror}') from err
    try:
        bound = _bound_names(scan, mcap_path)
        dropped = []
        for record in scan.metadata:
            if record.name == ROSBAG2_RECORD:
                continue
            if record.name in bound:
                out.add_metadata(record.name, record.metadata, bind=False)
            else:
                dropped.append(record.name)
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
        dropped_bytes = 0 if scan.complete else size - scan.kept
        kept = {t: n for t, n in out.counts.per_topic.items() if t != RUN_RECORD_TOPIC}
        out.add_metadata(RECOVERED_RECORD, {
            'by': LIBRARY, 'messages_kept': str(sum(kept.values())),
            'bytes_dropped': str(dropped_bytes), 'records_dropped': json.dumps(dropped)}
            | ({EDITED_KEY: edit} if edit else {}))
        out.finish_mcap()
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.link(mcap_path, original)
    os.replace(out.path, mcap_path)
    out.write_metadata_yaml()
    return RecoverReport(directory=directory, healthy=False, original=original,
                         messages_per_topic={t: out.counts.per_topic.get(t, 0)
                                             for t in out.topics if t != RUN_RECORD_TOPIC},
                         last_log_time_ns=out.counts.end_ns, bytes_kept=scan.kept,
                         bytes_dropped=dropped_bytes, records_dropped=tuple(dropped))
