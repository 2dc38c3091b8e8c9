"""Strict reading of the MCAP records of a uavplan archive, with byte offsets and every check MCAP allows.

The ``mcap`` package's readers are lenient by design: they skip unknown records, accept a
length that disagrees with a record's content, never check the summary CRC, and check the
data-section CRC only when streaming (after every message has been handed out). An
archive is read through this module instead:

* every record's opcode must be one the writer produces, in the place it produces it
  (the header first; chunks, their message indexes and metadata in the data section;
  indexes, statistics and summary offsets after ``DataEnd``; the footer, then the closing
  magic and nothing after it);
* every record's content must fill its length exactly, so a damaged length field is found
  where it is, not as a misleading "truncated" further on: a record that runs past the end
  of the file is a cut (:class:`Short`) only if its content really is incomplete;
* chunks: the compression, the uncompressed size (against the zstd frame's), the CRC of
  the uncompressed records, the records themselves (strictly), the header's time range,
  and the message index records after the chunk, entry by entry;
* the data-section CRC (``DataEnd``) and the summary CRC (footer), and the summary's
  statistics, chunk indexes, metadata indexes and summary offsets against what the data
  section holds.

A problem is reported as a :class:`uavlog.errors.CorruptArchive` through the walker's
``report`` callback: by default it is raised; ``uavplan check`` collects them instead
and the walk goes on where the file's structure allows (after a bad chunk, say).
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, BinaryIO

import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message, MessageIndex, Metadata,
    MetadataIndex, Schema, Statistics, SummaryOffset,
)

from .errors import ArchiveError, CorruptArchive

__all__ = ["MAGIC", "Short", "Malformed", "RecordWalker", "Tail", "read_tail", "verify_data_crc", "read_record_at",
           "parse_records", "chunk_records", "Reporter"]

#: The bytes every MCAP file starts and ends with.
MAGIC = b"\x89MCAP0\r\n"
#: Uncompressed chunks larger than this are refused (the mcap package's own record limit).
MAX_CHUNK_BYTES = 4 << 30
_FOOTER_SIZE = 9 + 20
_DATA_END_SIZE = 9 + 4

_PARSERS: dict[int, Callable[[ReadDataStream], Any]] = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read, Opcode.MESSAGE_INDEX: MessageIndex.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.ATTACHMENT_INDEX: AttachmentIndex.read,
    Opcode.STATISTICS: Statistics.read, Opcode.METADATA: Metadata.read, Opcode.METADATA_INDEX: MetadataIndex.read,
    Opcode.SUMMARY_OFFSET: SummaryOffset.read, Opcode.DATA_END: DataEnd.read,
}
_DATA_SECTION = {Opcode.HEADER, Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.METADATA, Opcode.DATA_END}
_SUMMARY_SECTION = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX,
                    Opcode.METADATA_INDEX, Opcode.SUMMARY_OFFSET, Opcode.FOOTER}
_IN_CHUNK = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE}
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time

Reporter = Callable[[ArchiveError], None]


def _raise(exc: ArchiveError) -> None:
    raise exc


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.title().replace("_", "")
    except ValueError:
        return f"0x{opcode:02x}"


class Short(Exception):
    """The file ends inside the record that starts at ``offset`` (or exactly before it)."""

    def __init__(self, offset: int) -> None:
        super().__init__(offset)
        self.offset = offset


class _Incomplete(Exception):
    """A record's content needs more bytes than there are."""


class _Stop(Exception):
    """A collected problem the walk cannot go past."""


class _Exact(io.BytesIO):
    """A byte buffer whose reads return exactly what was asked for, or raise :class:`_Incomplete`."""

    def __init__(self, data: bytes) -> None:
        super().__init__(data)
        self._size = len(data)

    def read(self, n: int | None = -1) -> bytes:  # type: ignore[override]
        if n is not None and n > self._size - self.tell():
            raise _Incomplete()
        return super().read(n)


def _parse(opcode: int, body: bytes) -> tuple[Any, int]:
    """The record of ``opcode`` (not a Message) parsed from ``body``, and the bytes its content used."""
    stream = ReadDataStream(_Exact(body))
    rec = _PARSERS[opcode](stream)
    return rec, stream.count


class Malformed(Exception):
    """A record's bytes are not one well-formed record (the message says how)."""


def _message_index(body: bytes) -> MessageIndex:
    """A MessageIndex record (the most frequent after messages), parsed without a stream."""
    if len(body) < 6:
        raise Malformed(f"its length says {len(body)} bytes, under the 6 of its header")
    channel_id, n = struct.unpack_from("<HI", body)
    if n != len(body) - 6 or n % 16:
        raise Malformed(f"its entries take {n} bytes of the {len(body) - 6} after its header")
    values = struct.unpack_from(f"<{n // 8}Q", body, 6)
    return MessageIndex(channel_id, list(zip(values[::2], values[1::2])))


class _Fields:
    """Reads MCAP primitives from a record body, exactly: a read past the end or a bad string is Malformed."""

    __slots__ = ("body", "pos", "end")

    def __init__(self, body: bytes, pos: int = 0, end: int | None = None) -> None:
        self.body, self.pos, self.end = body, pos, len(body) if end is None else end

    def take(self, fmt: struct.Struct) -> tuple:
        if self.pos + fmt.size > self.end:
            raise Malformed(f"its content runs past its length ({len(self.body)} bytes)")
        v = fmt.unpack_from(self.body, self.pos)
        self.pos += fmt.size
        return v

    def string(self) -> str:
        (n,) = self.take(_U32)
        if self.pos + n > self.end:
            raise Malformed(f"its content runs past its length ({len(self.body)} bytes)")
        try:
            v = self.body[self.pos:self.pos + n].decode("utf-8")
        except UnicodeDecodeError:
            raise Malformed("malformed content (UnicodeDecodeError)") from None
        self.pos += n
        return v

    def sub(self) -> "_Fields":
        """The map that follows (its u32 byte length first), as a reader of exactly those bytes."""
        (n,) = self.take(_U32)
        if self.pos + n > self.end:
            raise Malformed(f"its content runs past its length ({len(self.body)} bytes)")
        inner = _Fields(self.body, self.pos, self.pos + n)
        self.pos += n
        return inner

    def done(self) -> None:
        if self.pos != self.end:
            raise Malformed("a length inside it disagrees with its content")


_U32, _U64, _U16U64 = struct.Struct("<I"), struct.Struct("<Q"), struct.Struct("<HQ")
_U64X2, _U64X4 = struct.Struct("<2Q"), struct.Struct("<4Q")


def _metadata(body: bytes) -> Metadata:
    """A Metadata record (one per run: read by every summary), parsed directly, as strictly as the stream parser."""
    r = _Fields(body)
    name = r.string()
    m = r.sub()
    fields: dict[str, str] = {}
    pos, end, unpack = m.pos, m.end, _U32.unpack_from
    try:  # the map's strings, in one tight loop: every length within the map, the map consumed exactly
        while pos < end:
            if pos + 4 > end:
                raise Malformed(f"its content runs past its length ({len(body)} bytes)")
            (n,) = unpack(body, pos)
            pos += 4
            if pos + n + 4 > end:
                raise Malformed(f"its content runs past its length ({len(body)} bytes)")
            k = body[pos:pos + n].decode("utf-8")
            pos += n
            (n,) = unpack(body, pos)
            pos += 4
            if pos + n > end:
                raise Malformed(f"its content runs past its length ({len(body)} bytes)")
            if k in fields:  # the stream parser would keep one, and its write-back differ
                raise Malformed("a length inside it disagrees with its content")
            fields[k] = body[pos:pos + n].decode("utf-8")
            pos += n
    except UnicodeDecodeError:
        raise Malformed("malformed content (UnicodeDecodeError)") from None
    r.done()
    return Metadata(name=name, metadata=fields)


def _metadata_index(body: bytes) -> MetadataIndex:
    r = _Fields(body)
    offset, length = r.take(_U64X2)
    name = r.string()
    r.done()
    return MetadataIndex(offset=offset, length=length, name=name)


def _chunk_index(body: bytes) -> ChunkIndex:
    r = _Fields(body)
    start, end, chunk_start, chunk_length = r.take(_U64X4)
    m, offsets = r.sub(), {}
    while m.pos < m.end:
        ch, off = m.take(_U16U64)
        if ch in offsets:
            raise Malformed("a length inside it disagrees with its content")
        offsets[ch] = off
    (index_length,) = r.take(_U64)
    compression = r.string()
    compressed, uncompressed = r.take(_U64X2)
    r.done()
    return ChunkIndex(message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
                      chunk_length=chunk_length, message_index_offsets=offsets, message_index_length=index_length,
                      compression=compression, compressed_size=compressed, uncompressed_size=uncompressed)


_DIRECT: dict[int, Callable[[bytes], Any]] = {
    Opcode.METADATA: _metadata, Opcode.METADATA_INDEX: _metadata_index, Opcode.CHUNK_INDEX: _chunk_index,
}


def _parse_exact(opcode: int, body: bytes) -> Any:
    """``body`` as exactly one record of ``opcode``; :class:`Malformed` (with the reason) otherwise."""
    if opcode == Opcode.MESSAGE_INDEX:
        return _message_index(body)
    direct = _DIRECT.get(opcode)
    if direct is not None:  # the records a summary has one of per run
        return direct(body)
    try:
        rec, used = _parse(opcode, body)
    except _Incomplete:
        raise Malformed(f"its content runs past its length ({len(body)} bytes)") from None
    except (UnicodeDecodeError, ValueError, struct.error) as exc:
        raise Malformed(f"malformed content ({type(exc).__name__})") from None
    if used != len(body):
        raise Malformed(f"its length says {len(body)} bytes but its content is {used}")
    if opcode != Opcode.CHUNK:  # no inner length may be off either: write it back and compare
        out = RecordBuilder()
        rec.write(out)
        if out.end()[9:] != body:
            raise Malformed("a length inside it disagrees with its content")
    return rec


def parse_records(data: bytes, allowed: set[int], *, base: int = 0) -> Iterator[tuple[int, Any]]:
    """The records packed in ``data`` (a chunk's records, a summary section) as ``(offset, record)``.

    Raises :class:`Malformed` (message: what and where, ``base`` added to offsets).
    """
    pos, n = 0, len(data)
    while pos < n:
        if n - pos < 9:
            raise Malformed(f"{n - pos} stray bytes at byte {base + pos}")
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode not in allowed:
            raise Malformed(f"unexpected record type {_name(opcode)} at byte {base + pos}")
        start, end = pos + 9, pos + 9 + length
        if end > n:
            raise Malformed(f"{_name(opcode)} record at byte {base + pos} runs past the end ({length} bytes)")
        if opcode == Opcode.MESSAGE:  # the bulk of a chunk: parsed here, without a stream per record
            if length < 22:
                raise Malformed(f"Message record at byte {base + pos} is {length} bytes, under its 22-byte header")
            channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(data, start)
            rec = Message(channel_id=channel_id, log_time=log_time, data=data[start + 22: end],
                          publish_time=publish_time, sequence=sequence)
        else:
            try:
                rec = _parse_exact(opcode, data[start:end])
            except Malformed as exc:
                raise Malformed(f"{_name(opcode)} record at byte {base + pos}: {exc}") from None
        yield pos, rec
        pos = end


def chunk_records(chunk: Chunk) -> list[tuple[int, Any]]:
    """A chunk's records ``(offset in the uncompressed data, record)``, its size and CRC checked.

    Raises :class:`Malformed` with the reason.
    """
    size = chunk.uncompressed_size
    if chunk.compression == "zstd":
        try:
            declared = zstandard.frame_content_size(chunk.data)
        except zstandard.ZstdError as exc:
            raise Malformed(f"zstd: {exc}") from None
        if declared not in (size, -1):
            raise Malformed(f"its zstd frame holds {declared} bytes, the chunk header says {size}")
        if size > MAX_CHUNK_BYTES:
            raise Malformed(f"uncompressed size {size} is beyond the {MAX_CHUNK_BYTES} byte limit")
        try:
            data = zstandard.decompress(chunk.data, max_output_size=size)
        except zstandard.ZstdError as exc:
            raise Malformed(f"zstd: {exc}") from None
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise Malformed(f"unknown compression {chunk.compression!r}")
    if len(data) != size:
        raise Malformed(f"{len(data)} bytes uncompressed, the chunk header says {size}")
    if chunk.uncompressed_crc:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise Malformed(f"CRC mismatch (stored {chunk.uncompressed_crc:08x}, computed {crc:08x})")
    return list(parse_records(data, _IN_CHUNK))


def read_record_at(f: BinaryIO, size: int, offset: int, opcode: int, length: int | None = None) -> Any:
    """The record of ``opcode`` at ``offset`` (``length``: its total size, if an index says so)."""
    if offset < 8 or offset + 9 > size:
        raise Malformed(f"offset {offset} is outside the file")
    f.seek(offset)
    op, body_len = struct.unpack("<BQ", f.read(9))
    if op != opcode:
        raise Malformed(f"byte {offset} holds a {_name(op)} record, not a {_name(opcode)}")
    if length is not None and body_len + 9 != length:
        raise Malformed(f"the record at byte {offset} is {body_len + 9} bytes, its index says {length}")
    if body_len > size - offset - 9:
        raise Malformed(f"the record at byte {offset} runs past the end of the file")
    return _parse_exact(opcode, f.read(body_len))


# ------------------------------------------------------------------------- the tail
@dataclass(frozen=True)
class Tail:
    """Where a complete file's sections are, read from its end (its summary CRC already verified)."""

    footer_offset: int
    summary_start: int  # 0: no summary
    summary_offset_start: int
    data_end_offset: int
    data_crc: int  # as stored in DataEnd (0: the writer computed none)


def read_tail(f: BinaryIO, size: int, path: str) -> Tail | None:
    """The footer, summary CRC and ``DataEnd`` of a file that ends with the MCAP magic, else ``None``.

    Only the summary and the last records are read: no chunk, so this is cheap. Raises
    :class:`CorruptArchive` if they do not verify.
    """
    if size < 8 + _DATA_END_SIZE + _FOOTER_SIZE + 8:
        return None
    f.seek(size - 8)
    if f.read(8) != MAGIC:
        return None
    foff = size - 8 - _FOOTER_SIZE
    f.seek(foff)
    raw = f.read(_FOOTER_SIZE)
    opcode, length, ss, sos, scrc = struct.unpack("<BQQQI", raw)
    if opcode != Opcode.FOOTER or length != 20:
        raise CorruptArchive(path, "no footer record before the closing magic", offset=foff, kind="footer")
    if not (ss == 0 or 8 + _DATA_END_SIZE <= ss <= foff) or not (sos == 0 or ss <= sos <= foff):
        raise CorruptArchive(path, f"the footer's summary offsets ({ss}, {sos}) lie outside the file", offset=foff,
                             kind="footer")
    end = ss or foff
    if scrc:
        f.seek(end)
        crc = zlib.crc32(raw[:25], zlib.crc32(f.read(foff - end)))  # the summary, then the footer up to its CRC
        if crc != scrc:
            raise CorruptArchive(path, f"summary CRC mismatch (stored {scrc:08x}, computed {crc:08x}; footer at byte "
                                       f"{foff})", offset=ss or foff, kind="summary")
    de = end - _DATA_END_SIZE
    f.seek(de)
    op, ln, dcrc = struct.unpack("<BQI", f.read(_DATA_END_SIZE))
    if op != Opcode.DATA_END or ln != 4:
        raise CorruptArchive(path, "no DataEnd record before the summary", offset=de, kind="footer")
    return Tail(foff, ss, sos, de, dcrc)


def verify_data_crc(f: BinaryIO, tail: Tail, path: str) -> bool:
    """Check the data-section CRC of ``DataEnd`` over every byte before it; ``False`` if it has none.

    Raises :class:`CorruptArchive` on a mismatch.
    """
    if not tail.data_crc:
        return False
    f.seek(0)
    crc, left = 0, tail.data_end_offset
    while left:
        block = f.read(min(left, 1 << 22))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    if crc != tail.data_crc:
        raise CorruptArchive(path, f"data-section CRC mismatch (stored {tail.data_crc:08x}, computed {crc:08x} over "
                                   f"the bytes before DataEnd): some record before the summary is damaged",
                             offset=tail.data_end_offset, kind="data-crc")
    return True


# ------------------------------------------------------------------------- the walk
@dataclass
class _Seen:
    """What the data section held, for checking the summary against it."""

    chunks: dict[int, list[Any]] = field(default_factory=dict)  # offset -> [chunk, length, index offsets, index bytes]
    metadata: list[tuple[int, int, str]] = field(default_factory=list)  # offset, length, name
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: dict[int, int] = field(default_factory=dict)  # channel id -> count
    first_time: int | None = None
    last_time: int = 0


class RecordWalker:
    """Iterate the records of an MCAP file in order as ``(offset, record)``, checking everything.

    Chunks are expanded (``expand=True``): the chunk record is followed by its records,
    each yielded with the chunk's offset (a chunk that does not verify is reported and
    yields nothing more). ``data_crc=False`` skips computing the data-section CRC (when
    the caller has verified it already). At a cut the iteration raises :class:`Short`;
    ``complete`` is true once the closing magic has been read, and ``data_crc_stored``
    holds the CRC of ``DataEnd`` once it has been read (0: the writer computed none).
    ``context(in_chunk)`` names the run (id or ``None``, index) a problem in the data section
    concerns; ``in_chunk``: the problem is with the last chunk (``last_chunk``).
    """

    def __init__(self, f: BinaryIO, size: int, path: str, *, report: Reporter = _raise, expand: bool = True,
                 data_crc: bool = True, context: Callable[[bool], tuple[str | None, int] | None] | None = None
                 ) -> None:
        self.f, self.size, self.path = f, size, path
        self.context = context  # the run a problem in the data section concerns, if the caller knows
        self.report = report
        self.expand = expand
        self._want_crc = data_crc
        self.complete = False
        self.data_crc_stored: int | None = None
        self.pos = 0  # the offset of the record being read
        self.end = 0  # the offset after it (for a chunk's records: after the chunk)
        self._seen = _Seen()
        self._index: dict[int, list[tuple[int, int]]] | None = None  # the last chunk's expected message indexes
        self._chunk_at = -1
        self.last_chunk: Chunk | None = None
        self.chunk_ok = True  # whether the last chunk verified (its records were yielded)
        self.lossless = True  # every chunk so far verified (else the statistics cannot be checked)

    def _problem(self, offset: int, what: str, kind: str = "structure", *, fatal: bool = False) -> None:
        run = self.context(self._chunk_at == offset) if self.context is not None and self.data_crc_stored is None \
            else None
        self.report(CorruptArchive(self.path, what, offset=offset, kind=kind, run_id=run[0] if run else None,
                                   run_index=run[1] if run else None))
        if fatal:
            raise _Stop()

    def __iter__(self) -> Iterator[tuple[int, Any]]:
        try:
            yield from self._walk()
        except _Stop:
            return

    def _walk(self) -> Iterator[tuple[int, Any]]:
        f, size = self.f, self.size
        f.seek(0)
        magic = f.read(8)
        if magic != MAGIC:
            if len(magic) < 8 and MAGIC.startswith(magic):
                raise Short(0)
            self._problem(0, "bad MCAP magic at the start of the file", "magic", fatal=True)
        crc = zlib.crc32(magic) if self._want_crc else None
        pos, prev = 8, None
        summary: list[tuple[int, Any, int]] = []  # offset, record, total length
        summary_crc = 0
        while True:
            self.pos = pos
            if size - pos < 9:
                raise Short(pos)
            head = f.read(9)
            opcode, length = struct.unpack("<BQ", head)
            name = _name(opcode)
            if opcode not in _PARSERS:  # unknown, or one uavplan's writer never puts outside a chunk
                self._problem(pos, f"unexpected record type {name}", fatal=True)
            if length > size - pos - 9:
                self._cut_or_corrupt(pos, opcode, length)
            body = f.read(length)
            self.end = pos + 9 + length
            try:
                rec = _parse_exact(opcode, body)
            except Malformed as exc:
                self._problem(pos, f"{name} record: {exc}", fatal=True)
            self._placement(pos, opcode, prev)
            if opcode == Opcode.DATA_END:
                self.data_crc_stored = rec.data_section_crc
                if crc is not None and rec.data_section_crc and rec.data_section_crc != crc:
                    self._problem(pos, f"data-section CRC mismatch (stored {rec.data_section_crc:08x}, computed "
                                       f"{crc:08x}): some record before it is damaged", "data-crc")
                crc = None
            elif crc is not None:
                crc = zlib.crc32(body, zlib.crc32(head, crc))
            elif self.data_crc_stored is not None and opcode != Opcode.FOOTER:
                summary_crc = zlib.crc32(body, zlib.crc32(head, summary_crc))
                summary.append((pos, rec, 9 + length))
            if opcode != Opcode.MESSAGE_INDEX:
                self._close_index(pos)
            if opcode == Opcode.CHUNK:
                inner = self._chunk(pos, rec, 9 + length)
                yield pos, rec
                for inner_rec in inner:
                    yield pos, inner_rec
                prev = opcode
                pos += 9 + length
                continue
            yield pos, rec
            if opcode == Opcode.MESSAGE_INDEX:
                self._message_index(pos, rec)
            elif opcode == Opcode.METADATA:
                self._seen.metadata.append((pos, 9 + length, rec.name))
            elif opcode == Opcode.FOOTER:
                self._footer(pos, rec, head + body, summary_crc, summary)
                self._closing_magic(pos + 9 + length)
                return
            pos += 9 + length
            prev = opcode

    def _placement(self, pos: int, opcode: int, prev: int | None) -> None:
        name = _name(opcode)
        if prev is None and opcode != Opcode.HEADER:
            self._problem(pos, f"the file starts with a {name} record, not a Header", fatal=True)
        if opcode == Opcode.HEADER and prev is not None:
            self._problem(pos, "a second Header record", fatal=True)
        if self.data_crc_stored is None and opcode not in _DATA_SECTION:
            self._problem(pos, f"a {name} record in the data section (before DataEnd)", fatal=True)
        if self.data_crc_stored is not None and opcode not in _SUMMARY_SECTION:
            self._problem(pos, f"a {name} record after DataEnd", fatal=True)
        if opcode == Opcode.MESSAGE_INDEX and prev not in (Opcode.CHUNK, Opcode.MESSAGE_INDEX):
            self._problem(pos, "a MessageIndex record that follows no chunk", fatal=True)

    def _cut_or_corrupt(self, pos: int, opcode: int, length: int) -> None:
        """A record claims more bytes than the file has left: a cut, unless its content is complete."""
        rest = self.f.read(self.size - pos - 9)
        try:
            _, used = _parse(opcode, rest)
        except (_Incomplete, UnicodeDecodeError, ValueError, struct.error):
            raise Short(pos) from None
        self._problem(pos, f"{_name(opcode)} record: its length says {length} bytes but its content is {used}",
                      fatal=True)

    def _chunk(self, pos: int, chunk: Chunk, total: int) -> list[Any]:
        """The chunk's records (``[]`` without ``expand``, or when it does not verify: ``chunk_ok`` false)."""
        self._seen.chunks[pos] = [chunk, total, {}, 0]
        self._chunk_at = pos
        self.last_chunk = chunk
        self.chunk_ok = True
        if not self.expand:
            return []
        try:
            records = chunk_records(chunk)
        except Malformed as exc:
            self.chunk_ok = self.lossless = False
            self._problem(pos, f"chunk: {exc}", "chunk")
            return []
        index: dict[int, list[tuple[int, int]]] = {}
        seen = self._seen
        for off, rec in records:
            if isinstance(rec, Message):
                index.setdefault(rec.channel_id, []).append((rec.log_time, off))
                seen.messages[rec.channel_id] = seen.messages.get(rec.channel_id, 0) + 1
            elif isinstance(rec, Schema):
                seen.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                seen.channels[rec.id] = rec
        times = [t for entries in index.values() for t, _ in entries]
        if times:
            lo, hi = min(times), max(times)
            if (lo, hi) != (chunk.message_start_time, chunk.message_end_time):
                self._problem(pos, f"chunk: its header's time range {chunk.message_start_time}..{chunk.message_end_time}"
                                   f" is not its messages' {lo}..{hi}", "index")
            seen.first_time = lo if seen.first_time is None else min(seen.first_time, lo)
            seen.last_time = max(seen.last_time, hi)
        self._index = index
        return [rec for _, rec in records]

    def _message_index(self, pos: int, rec: MessageIndex) -> None:
        entry = self._seen.chunks[self._chunk_at]
        entry[2][rec.channel_id] = pos
        entry[3] += 9 + 2 + 4 + 16 * len(rec.records)
        if self._index is None:  # the chunk was not expanded (or did not verify)
            return
        want = self._index.pop(rec.channel_id, None)
        if want != rec.records:
            what = "lists messages of a channel the chunk does not hold" if want is None else \
                f"lists {len(rec.records)} entries that are not the chunk's {len(want)} messages"
            self._problem(pos, f"message index of channel {rec.channel_id} (chunk at byte {self._chunk_at}) {what}",
                          "index")

    def _close_index(self, pos: int) -> None:
        if self._index:
            self._problem(pos, f"chunk at byte {self._chunk_at}: no message index for channel(s) {sorted(self._index)}",
                          "index")
        self._index = None

    def _footer(self, pos: int, footer: Footer, raw: bytes, crc: int, summary: list[tuple[int, Any, int]]) -> None:
        start = summary[0][0] if summary else 0
        if footer.summary_start != start:
            self._problem(pos, f"the footer says the summary starts at byte {footer.summary_start}, it starts at "
                               f"byte {start}", "summary")
        offsets = [o for o, rec, _ in summary if isinstance(rec, SummaryOffset)]
        if footer.summary_offset_start != (offsets[0] if offsets else 0):
            self._problem(pos, f"the footer says the summary offsets start at byte {footer.summary_offset_start}, "
                               f"they start at byte {offsets[0] if offsets else 0}", "summary")
        if footer.summary_crc:
            crc = zlib.crc32(raw[:25], crc)
            if crc != footer.summary_crc:
                self._problem(pos, f"summary CRC mismatch (stored {footer.summary_crc:08x}, computed {crc:08x})",
                              "summary")
        if self.expand:
            self._check_summary(summary, start or pos)

    def _closing_magic(self, pos: int) -> None:
        if self.size - pos < 8:
            raise Short(pos)
        self.f.seek(pos)
        if self.f.read(8) != MAGIC:
            self._problem(pos, "bad closing MCAP magic", "magic", fatal=True)
        if self.size > pos + 8:
            self._problem(pos + 8, f"{self.size - pos - 8} bytes after the closing magic", fatal=True)
        self.complete = True

    def _check_summary(self, summary: list[tuple[int, Any, int]], at: int) -> None:
        """The summary's indexes, statistics and offsets against what the data section held."""
        seen = self._seen
        chunk_index: dict[int, tuple[int, ChunkIndex]] = {}
        meta_index: list[tuple[int, int, str]] = []
        groups: dict[int, list[int]] = {}
        for off, rec, total in summary:
            span = groups.setdefault(_opcode(rec), [off, off + total])
            span[0], span[1] = min(span[0], off), max(span[1], off + total)
            if isinstance(rec, (Schema, Channel)):
                mine = (seen.schemas if isinstance(rec, Schema) else seen.channels).get(rec.id)
                if mine != rec and (mine is not None or self.lossless):  # else: in a chunk that did not verify
                    what = f"schema {rec.id} ({rec.name!r})" if isinstance(rec, Schema) else \
                        f"channel {rec.id} ({rec.topic!r})"
                    self._problem(off, f"summary {what} differs from the data section's", "index")
            elif isinstance(rec, Statistics) and self.lossless:
                have = Statistics(
                    attachment_count=0, channel_count=len(seen.channels), channel_message_counts=seen.messages,
                    chunk_count=len(seen.chunks), message_count=sum(seen.messages.values()),
                    message_end_time=seen.last_time, message_start_time=seen.first_time or 0,
                    metadata_count=len(seen.metadata), schema_count=len(seen.schemas))
                if rec != have:
                    self._problem(off, "the summary's statistics do not count what the data section holds", "index")
            elif isinstance(rec, ChunkIndex):
                chunk_index[rec.chunk_start_offset] = (off, rec)
            elif isinstance(rec, MetadataIndex):
                meta_index.append((rec.offset, rec.length, rec.name))
            elif isinstance(rec, SummaryOffset) and rec.group_length:
                if groups.get(rec.group_opcode) != [rec.group_start, rec.group_start + rec.group_length]:
                    self._problem(off, f"the summary offset of the {_name(rec.group_opcode)} records "
                                       f"({rec.group_start}+{rec.group_length}) does not match them", "index")
        if meta_index != seen.metadata:
            self._problem(at, f"the summary's {len(meta_index)} metadata index entries are not the data section's "
                              f"{len(seen.metadata)} metadata records", "index")
        if sorted(chunk_index) != sorted(seen.chunks):
            self._problem(at, f"the summary's {len(chunk_index)} chunk index entries are not the data section's "
                              f"{len(seen.chunks)} chunks", "index")
            return
        for start, (off, ci) in chunk_index.items():
            chunk, total, offsets, index_bytes = seen.chunks[start]
            have = ChunkIndex(
                chunk_length=total, chunk_start_offset=start, compression=chunk.compression,
                compressed_size=len(chunk.data), message_end_time=chunk.message_end_time,
                message_index_length=index_bytes, message_index_offsets=offsets,
                message_start_time=chunk.message_start_time, uncompressed_size=chunk.uncompressed_size)
            if ci != have:
                self._problem(off, f"the summary's index entry of the chunk at byte {start} does not describe it",
                              "index")


_OPCODE_OF = {Schema: Opcode.SCHEMA, Channel: Opcode.CHANNEL, Statistics: Opcode.STATISTICS,
              ChunkIndex: Opcode.CHUNK_INDEX, AttachmentIndex: Opcode.ATTACHMENT_INDEX,
              MetadataIndex: Opcode.METADATA_INDEX, SummaryOffset: Opcode.SUMMARY_OFFSET}


def _opcode(rec: Any) -> int:
    return _OPCODE_OF[type(rec)]
