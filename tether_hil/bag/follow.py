"""One scanner of an MCAP file's top-level records, for a file that may be cut or still
growing: ``bag recover`` reads a killed recorder's file up to its first cut or corrupt
record, and ``tether-hil run`` follows its recorder's file as it grows."""
from __future__ import annotations

import struct
from io import BytesIO
from typing import BinaryIO, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

RECORD_HEAD = 1 + 8  # opcode and length of a top-level record [bytes]
_READERS = {Opcode.HEADER: Header, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel,
            Opcode.METADATA: Metadata, Opcode.DATA_END: DataEnd, Opcode.FOOTER: Footer}


def parse(opcode: int, body: bytes) -> list:
    """The records of one top-level record (a chunk's, CRC checked); [] for other kinds."""
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.CHUNK:
        return breakup_chunk(Chunk.read(stream), validate_crc=True)
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    return [_READERS[opcode].read(stream)] if opcode in _READERS else []


def scan(stream: BinaryIO, offset: int, size: int) -> Iterator[tuple[int, int, list]]:
    """(opcode, end offset, records) of each whole record from ``offset`` on, up to ``size``
    bytes of file: it stops at the end, before a record longer than what is left (cut, not
    all written yet, or a corrupt length) and before one that does not parse."""
    stream.seek(offset)
    while True:
        head = stream.read(RECORD_HEAD)
        if len(head) < RECORD_HEAD:
            return
        opcode, length = head[0], struct.unpack_from('<Q', head, 1)[0]
        if length > size - offset - RECORD_HEAD:
            return
        try:
            records = parse(opcode, stream.read(length))
        except Exception:  # noqa: BLE001 (any failure to parse is a corrupt record)
            return
        offset += RECORD_HEAD + length
        yield opcode, offset, records
