"""Archive integrity: sealed metadata, every run checked against its ``run`` record, and ``check_archive``.

MCAP's CRCs cover a chunk's records (chunk CRC), the data section (``DataEnd``) and the
summary (footer), but no Metadata record on its own, and a truncated file has neither
``DataEnd`` nor a footer. So, from archive format 2 on, the writer

* seals every metadata record with ``crc32``: the CRC32 of its canonical content (the
  record's name and its other fields, :func:`seal`), so a damaged name, key or value is
  found without the data-section CRC;
* gives every ``run`` record the number of its run's messages and the CRC32 of their
  payloads in file order (``message_count``, ``messages_crc32``).

:class:`ArchiveWalk` reads an archive record by record (strictly, through
:mod:`uavlog.mcapfile`) and cross-checks every run: its messages are contiguous, carry one
run id and the next run index, end with ``/run/end`` whose counts match, and are followed
by exactly one ``run`` record whose id, index, count and CRC match them. Format-1
archives (no seals, counts or data CRC) get every check their content allows. A mismatch
is a :class:`uavlog.errors.CorruptArchive` naming the run and the byte offset; nothing is
dropped silently.

:func:`verify_archive` raises the first problem (cheaply for a complete format-2 file:
its summary and data-section CRCs cover every byte); :func:`check_archive` (``uavplan
check``) collects them all.
"""

from __future__ import annotations

import json
import os
import re
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, BinaryIO, NamedTuple

from mcap.records import Channel, Chunk, DataEnd, Header, Message, Metadata, Schema

from . import schema as S
from .errors import ArchiveError, CorruptArchive
from .foxglove_view import VIEW_ENCODING, VIEW_SCHEMAS, is_view_topic, view_schema_name
from .mcapfile import MAGIC, RecordWalker, Reporter, Short, read_tail, verify_data_crc
from .runbuild import RunBuilder, message_body
from .summaries import SUMMARY_FIELD, summary_mismatch

__all__ = ["READABLE_FORMATS", "seal", "unseal", "ArchiveWalk", "verify_archive", "check_archive", "ArchiveCheck",
           "Problem", "run_record_mismatch", "message_run_id", "header_format", "check_schema", "check_channel"]

#: Archive format versions this reader understands.
READABLE_FORMATS = tuple(range(1, S.FORMAT_VERSION + 1))
#: The metadata field that seals a record (format 2).
SEAL = "crc32"
#: ``run`` record fields that describe its place and integrity rather than the run.
RUN_COUNT, RUN_CRC = "message_count", "messages_crc32"
RUN_POSITION_FIELDS = ("run_index", "format_version", RUN_COUNT, RUN_CRC, SEAL)

#: Every schema version up to the current one reads (Trajectory v1 named the (approach, driver) pair by
#: its label; planners.bezier.Trajectory reads it as the pair).
_SUPPORTED = {base: set(range(1, version + 1)) for base, version in S.ALL_SCHEMAS.values()}
_TOPIC_OF_BASE = {base: topic for topic, (base, _) in S.ALL_SCHEMAS.items()}
#: What an end marker counts: a run's topics, or a flight's (a campaign in unknown terrain).
_COUNTED = (*S.TOPICS, *S.FLIGHT_TOPICS)
_LIBRARY = re.compile(r"uavlog/format-(\d+)(?: |$)")
_RID_PREFIX = b'{"run_id":"'


def _raise(exc: ArchiveError) -> None:
    raise exc


# ------------------------------------------------------------------------- seals
def _seal_of(name: str, fields: dict[str, str]) -> str:
    canon = json.dumps([name, sorted((k, v) for k, v in fields.items() if k != SEAL)],
                       separators=(",", ":"), ensure_ascii=False)
    return f"{zlib.crc32(canon.encode('utf-8')):08x}"


def seal(name: str, fields: dict[str, str]) -> dict[str, str]:
    """``fields`` with ``crc32``: the CRC of the record's name and every other field, canonical (sorted) JSON."""
    return {**{k: v for k, v in fields.items() if k != SEAL}, SEAL: _seal_of(name, fields)}


def unseal(path: str, offset: int, md: Metadata, version: int | None, run_id: str | None = None,
           run_index: int | None = None) -> dict[str, str]:
    """A metadata record's fields without the seal, the seal verified (required from format 2 on)."""
    fields = dict(md.metadata)
    stored = fields.pop(SEAL, None)
    if stored is None:
        if version is not None and version >= 2:
            raise CorruptArchive(path, f"the {md.name!r} metadata record has no {SEAL} seal (format {version} archives "
                                       f"seal every metadata record)", offset=offset, kind="metadata", run_id=run_id,
                                 run_index=run_index)
        return fields
    want = _seal_of(md.name, fields)
    if stored != want:
        raise CorruptArchive(path, f"the {md.name!r} metadata record does not match its seal (stored {stored!r}, "
                                   f"computed {want!r}): a name, key or value is damaged",
                             offset=offset, kind="metadata", run_id=run_id, run_index=run_index)
    return fields


def run_record_mismatch(fields: dict[str, str], run_id: str, run_index: int, count: int, crc: int,
                        version: int | None) -> str | None:
    """What a (seal-verified) ``run`` record gets wrong about the run read before it, or ``None``."""
    fv = fields.get("format_version")
    if fv is None or not fv.isdigit() or int(fv) not in READABLE_FORMATS:
        return f"has format_version {fv!r}"
    if version is not None and int(fv) != version:
        return f"has format_version {fv}, the archive is format {version}"
    if fields.get("run_id") != run_id:
        return f"names run {fields.get('run_id')!r}, but the messages before it are of run {run_id!r}"
    if fields.get("run_index") != str(run_index):
        return f"has run_index {fields.get('run_index')!r}, the messages before it index {run_index}"
    if int(fv) >= 2 or RUN_COUNT in fields or RUN_CRC in fields:
        if fields.get(RUN_COUNT) != str(count):
            return f"counts {fields.get(RUN_COUNT)!r} messages, the run has {count}"
        if fields.get(RUN_CRC) != f"{crc:08x}":
            return f"has {RUN_CRC} {fields.get(RUN_CRC)!r}, the run's messages give {crc:08x}"
    return None


def message_run_id(data: bytes) -> str | None:
    """The run id a message payload starts with (``{"run_id":"…",``), read without decoding the rest."""
    if not data.startswith(_RID_PREFIX):
        return None
    try:  # the first kilobyte holds any sensible id (a character cut at its end lies past the id)
        return json.decoder.scanstring(data[:1024].decode("utf-8", "replace"), len(_RID_PREFIX))[0]
    except ValueError:
        try:
            return json.decoder.scanstring(data.decode("utf-8"), len(_RID_PREFIX))[0]
        except ValueError:  # UnicodeDecodeError included
            return None


# ------------------------------------------------------------------------- format checks
def header_format(path: str, header: Header) -> int | None:
    """The archive format a header's library names (``uavlog/format-N``), ``None`` for another writer."""
    m = _LIBRARY.match(header.library)
    if m is None:
        return None
    version = int(m.group(1))
    if version not in READABLE_FORMATS:
        raise ArchiveError(f"{path}: archive format {version}; this uavlog reads formats "
                           f"{', '.join(map(str, READABLE_FORMATS))} — the archive was written by a newer uavplan")
    return version


def check_schema(path: str, rec: Schema) -> None:
    if rec.name in VIEW_SCHEMAS:  # the view layer (uavlog.foxglove_view): Foxglove's schemas, never read back
        if rec.encoding != VIEW_ENCODING:
            raise ArchiveError(f"{path}: schema {rec.name!r} has encoding {rec.encoding!r}, expected {VIEW_ENCODING!r}")
        return
    parsed = S.parse_schema_name(rec.name)
    if parsed is None or not rec.name.startswith(S.SCHEMA_PREFIX) or parsed[0] not in _SUPPORTED:
        raise ArchiveError(f"{path}: not a uavplan archive: unknown schema {rec.name!r} (encoding {rec.encoding!r})")
    base, version = parsed
    if version not in _SUPPORTED[base]:
        raise ArchiveError(
            f"{path}: schema {rec.name!r} has version {version}; this uavlog reads {base} version(s) "
            f"{sorted(_SUPPORTED[base])} — the archive was written by a different uavplan"
        )
    if rec.encoding != S.SCHEMA_ENCODING:
        raise ArchiveError(f"{path}: schema {rec.name!r} has encoding {rec.encoding!r}, expected {S.SCHEMA_ENCODING!r}")


def check_channel(path: str, ch: Channel, schemas: dict[int, Schema]) -> None:
    if is_view_topic(ch.topic):
        sc = schemas.get(ch.schema_id)
        if sc is None or sc.name != view_schema_name(ch.topic) or ch.message_encoding != VIEW_ENCODING:
            raise ArchiveError(f"{path}: view channel {ch.topic!r} carries "
                               f"{'no registered schema' if sc is None else repr(sc.name)} in "
                               f"{ch.message_encoding!r}, expected {view_schema_name(ch.topic)!r} in {VIEW_ENCODING!r}")
        check_schema(path, sc)
        return
    if ch.topic not in S.ALL_SCHEMAS:
        raise ArchiveError(f"{path}: not a uavplan archive: unknown topic {ch.topic!r}")
    sc = schemas.get(ch.schema_id)
    if sc is None:
        raise ArchiveError(f"{path}: channel {ch.topic!r} has no registered schema (schema id {ch.schema_id})")
    check_schema(path, sc)
    base = S.parse_schema_name(sc.name)[0]  # type: ignore[index]
    if _TOPIC_OF_BASE.get(base) != ch.topic:
        raise ArchiveError(f"{path}: channel {ch.topic!r} carries schema {sc.name!r}, expected {S.schema_name(ch.topic)!r}")
    if ch.message_encoding != S.MESSAGE_ENCODING:
        raise ArchiveError(f"{path}: channel {ch.topic!r} has message encoding {ch.message_encoding!r}, expected 'json'")


def channel_format(path: str, offset: int, ch: Channel, version: int | None) -> int:
    """The format version a (checked) channel's metadata declares, consistent with ``version``."""
    fv = ch.metadata.get("format_version", "")
    if not fv.isdigit() or int(fv) not in READABLE_FORMATS:
        raise CorruptArchive(path, f"channel {ch.topic!r} has format_version {fv!r}", offset=offset, kind="metadata")
    if version is not None and int(fv) != version:
        raise CorruptArchive(path, f"channel {ch.topic!r} says format {fv}, the archive's header format {version}",
                             offset=offset, kind="metadata")
    return int(fv)


# ------------------------------------------------------------------------- the walk
class Msg(NamedTuple):
    """A message, accepted into its run: ``offset`` is its chunk's, ``end`` the byte after that chunk."""

    offset: int
    end: int
    topic: str
    run_id: str
    run_index: int
    step: int
    data: bytes


class RunEnded(NamedTuple):
    """A run's ``/run/end`` arrived and its counts match its messages (its ``run`` record follows)."""

    run_id: str
    run_index: int
    end: int


class RunVerified(NamedTuple):
    """A run's ``run`` record arrived and matches its messages; ``metadata`` without position fields."""

    run_id: str
    run_index: int
    metadata: dict[str, str]
    offset: int
    end: int


class CampaignRecord(NamedTuple):
    fields: dict[str, str]


@dataclass
class _Run:
    run_id: str
    index: int
    offset: int
    count: int = 0
    crc: int = 0
    topics: Counter = field(default_factory=Counter)

    def describe(self) -> str:
        have = [f"{self.topics[t]} {t}" for t in _COUNTED if self.topics[t]]
        return ", ".join(have) if have else "nothing"


class ArchiveWalk:
    """One pass over an archive: yields :class:`Msg`, :class:`RunEnded`, :class:`RunVerified` and
    :class:`CampaignRecord` events, after checking each (see the module docstring).

    ``report`` receives every problem (default: raise it). At a cut (a truncated file)
    iteration stops and ``cut`` holds the offset; the run whose messages were arriving is
    ``current``, a run that ended without its ``run`` record is ``ended``.
    """

    def __init__(self, path: str, f: BinaryIO, size: int, *, report: Reporter = _raise, data_crc: bool = True) -> None:
        self.path, self.size = path, size
        self.report = report
        self.records = RecordWalker(f, size, path, report=report, data_crc=data_crc, context=self._context)
        self.version: int | None = None
        self.cut: int | None = None
        self.current: _Run | None = None
        self.ended: _Run | None = None
        self.next_index = 0
        self.verified: list[str] = []
        self.data_end = False
        self._lost = False  # messages were lost to a reported problem since the last `run` record
        self._blind = False  # a message's channel was lost with a damaged chunk
        self._library: str | None = None  # a header library that names no format (reported at the first channel)
        self._schemas: dict[int, Schema] = {}
        self._topics: dict[int, str] = {}

    def _context(self, in_chunk: bool) -> tuple[str | None, int] | None:
        run = self.current or self.ended
        if run is not None:
            return run.run_id, run.index
        chunk = self.records.last_chunk
        return (None, S.clock_of(self.version).position(chunk.message_start_time)[0]) \
            if in_chunk and chunk is not None else None

    @property
    def complete(self) -> bool:
        return self.records.complete

    def _problem(self, offset: int | None, what: str, kind: str = "run", run: _Run | None = None) -> None:
        self.report(CorruptArchive(self.path, what, offset=offset, kind=kind, run_id=run.run_id if run else None,
                                   run_index=run.index if run else None))

    def _unseal(self, offset: int, md: Metadata, run: _Run | None = None) -> dict[str, str] | None:
        try:
            return unseal(self.path, offset, md, self.version, run.run_id if run else None, run.index if run else None)
        except CorruptArchive as exc:
            self.report(exc)
            return None

    def __iter__(self) -> Iterator[Any]:
        try:
            for offset, rec in self.records:
                if isinstance(rec, Message):
                    yield from self._message(offset, rec)
                elif isinstance(rec, Metadata):
                    yield from self._metadata(offset, rec)
                elif isinstance(rec, Chunk):
                    if not self.records.chunk_ok:
                        self._lost = True  # reported by the record walker
                    elif not rec.uncompressed_crc and (self.version or 0) >= 2:
                        self._problem(offset, f"a chunk without a CRC in a format-{self.version} archive", "chunk")
                elif isinstance(rec, DataEnd):
                    self._data_end(offset, rec)
                elif self.records.data_crc_stored is not None:
                    continue  # the summary: checked against the data section by the record walker
                elif isinstance(rec, Schema):
                    if not self._format(check_schema, self.path, rec):
                        return
                    self._schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    if not self._format(check_channel, self.path, rec, self._schemas):
                        return
                    self._topics[rec.id] = rec.topic
                    try:
                        self.version = channel_format(self.path, offset, rec, self.version)
                    except CorruptArchive as exc:
                        self.report(exc)
                    if self._library is not None:  # a uavplan archive, its header says otherwise
                        self._problem(8, f"the header's library {self._library!r} names no archive format; its "
                                         f"channels say format {self.version}", "metadata")
                        self._library = None
                elif isinstance(rec, Header):
                    try:
                        self.version = header_format(self.path, rec)
                    except ArchiveError as exc:
                        self.report(exc)
                        return
                    self._library = rec.library if self.version is None else None
        except Short as cut:
            self.cut = cut.offset

    def _format(self, check, *args: Any) -> bool:
        """Run a format check (foreign schema, unknown version...); on failure report it: the walk stops."""
        try:
            check(*args)
        except ArchiveError as exc:
            self.report(exc)
            return False
        return True

    def _message(self, offset: int, rec: Message) -> Iterator[Any]:
        if self._lost:
            return
        topic = self._topics.get(rec.channel_id)
        if topic is None:
            if self.records.lossless:
                self._lose(offset, f"a message on unregistered channel {rec.channel_id}")
            elif not self._blind:  # the channel was defined in a chunk that did not verify (reported)
                self._problem(offset, f"channel {rec.channel_id} is defined in no readable chunk: the runs from "
                                      f"here on cannot be checked", "chunk")
            self._blind = self._lost = True
            return
        if is_view_topic(topic):  # Protobuf, no run id of its own: it belongs to the run it is written in
            if self.current is None:
                self._lose(offset, f"a {topic} view message outside a run (before its run's first message)")
                return
            rid = self.current.run_id
        else:
            rid = message_run_id(rec.data)
        if rid is None:
            self._lose(offset, f"a {topic} message that does not start with its run_id")
            return
        idx, step = S.clock_of(self.version).position(rec.log_time)
        if self.ended is not None:
            self._problem(offset, f"no `run` metadata record after its end marker; the next message is of run {rid}",
                          run=self.ended)
            self.next_index, self.ended = self.ended.index + 1, None
        run = self.current
        if run is None:
            run = self.current = _Run(rid, idx, offset)
            if idx != self.next_index:
                self._problem(offset, f"its messages have run index {idx}, the next index is {self.next_index}",
                              run=run)
        elif (rid, idx) != (run.run_id, run.index):
            self._lose(offset, f"a message of run {rid} (index {idx}) before its end marker")
            return
        run.count += 1
        run.crc = zlib.crc32(rec.data, run.crc)
        run.topics[topic] += 1
        yield Msg(offset, self.records.end, topic, rid, idx, step, rec.data)
        if topic == S.TOPIC_END:
            bad = self._end_counts(rec.data, run)
            if bad:
                self._lose(offset, bad)
                return
            self.current, self.ended = None, run
            yield RunEnded(rid, idx, self.records.end)

    def _lose(self, offset: int, what: str) -> None:
        """Report a problem that loses messages: the run checks wait for the next ``run`` record."""
        self._problem(offset, what, run=self.current)
        self._lost = True

    @staticmethod
    def _end_counts(data: bytes, run: _Run) -> str | None:
        try:
            counts = json.loads(data).get("counts")
        except (ValueError, AttributeError):
            counts = None
        if not isinstance(counts, dict):
            return "its end marker has no message counts"
        for topic in dict.fromkeys([*_COUNTED, *counts, *run.topics]):  # the view topics too
            if topic != S.TOPIC_END and counts.get(topic, 0) != run.topics[topic]:
                return f"its end marker lists {counts.get(topic, 0)} {topic} message(s), {run.topics[topic]} arrived"
        return None

    def _metadata(self, offset: int, md: Metadata) -> Iterator[Any]:
        end = self.records.end
        if md.name == S.METADATA_CAMPAIGN:
            if self.next_index or self.current or self.ended:
                self._problem(offset, "a campaign metadata record after the first run", "metadata")
            fields = self._unseal(offset, md)
            if fields is not None:
                yield CampaignRecord(fields)
            return
        if md.name != S.METADATA_RUN:
            if self.version is None:
                self.report(ArchiveError(f"{self.path}: not a uavplan archive: metadata record {md.name!r}"))
            else:
                self._problem(offset, f"an unknown metadata record {md.name!r}", "metadata")
            return
        if self._lost:  # the run before this record lost messages (reported): start afresh after it
            ri = md.metadata.get("run_index", "")
            self.next_index = int(ri) + 1 if ri.isdigit() else self.next_index + 1
            self.current = self.ended = None
            self._lost = False
            return
        run, self.ended = self.ended, None
        if run is None:
            if self.current is not None:
                self._problem(offset, f"its `run` metadata record (run_id {md.metadata.get('run_id')!r}) arrives "
                                      f"before its end marker", run=self.current)
                self.next_index, self.current = self.current.index + 1, None
            else:
                self._problem(offset, f"a `run` metadata record (run_id {md.metadata.get('run_id')!r}) that follows "
                                      f"no whole run", "metadata")
            return
        self.next_index = run.index + 1
        fields = self._unseal(offset, md, run)
        if fields is None:
            return
        bad = run_record_mismatch(fields, run.run_id, run.index, run.count, run.crc, self.version)
        if bad:
            self._problem(offset, f"its `run` metadata record {bad}", run=run)
            return
        self.verified.append(run.run_id)
        yield RunVerified(run.run_id, run.index, {k: v for k, v in fields.items() if k not in RUN_POSITION_FIELDS},
                        offset, end)

    def _data_end(self, offset: int, rec: DataEnd) -> None:
        self.data_end = True
        if self.current is not None and not self._lost:
            self._problem(offset, f"no end marker: its messages stop at DataEnd (had {self.current.describe()})",
                          run=self.current)
        if self.ended is not None:
            self._problem(offset, "no `run` metadata record before DataEnd", run=self.ended)
        self.current = self.ended = None
        self._lost = False
        if not rec.data_section_crc and (self.version or 0) >= 2:
            self._problem(offset, f"DataEnd has no data-section CRC in a format-{self.version} archive", "data-crc")


# ------------------------------------------------------------------------- verify / check
def open_archive(path: str) -> tuple[BinaryIO, int]:
    """The file opened for reading and its size; ArchiveError if it cannot be, or is empty or not MCAP."""
    try:
        size = os.path.getsize(path)
        f = open(path, "rb")
    except OSError as exc:
        raise ArchiveError(f"{path}: cannot open: {exc.strerror or exc}") from None
    magic = f.read(len(MAGIC))
    problem = None
    if size == 0:
        problem = "empty file (0 bytes), not an MCAP archive"
    elif magic != MAGIC[: len(magic)]:
        problem = "not an MCAP archive (bad magic bytes)"
    elif len(magic) < len(MAGIC):
        problem = f"not an MCAP archive ({size} bytes, too short for the MCAP magic)"
    if problem:
        f.close()
        raise ArchiveError(f"{path}: {problem}")
    return f, size


def verify_open(f: BinaryIO, size: int, path: str) -> bool:
    """Raise the first problem of the records before the cut; ``True`` if the data-section CRC covered them.

    A complete file with a data-section CRC is verified by its summary and data CRCs (one
    pass of CRC32, no decompression); any other file (truncated, or format 1) by a full
    :class:`ArchiveWalk`.
    """
    tail = read_tail(f, size, path)
    if tail is not None and verify_data_crc(f, tail, path):
        return True
    for _ in ArchiveWalk(path, f, size):
        pass
    return False


def verify_archive(path: str | os.PathLike) -> None:
    """Raise :class:`CorruptArchive` (or another ArchiveError) if a record before the cut does not verify.

    A truncated archive is not an error here: its whole runs are checked.
    """
    path = os.fspath(path)
    f, size = open_archive(path)
    with f:
        verify_open(f, size, path)


@dataclass(frozen=True)
class Problem:
    """One problem :func:`check_archive` found."""

    kind: str
    offset: int | None
    run_id: str | None
    message: str


@dataclass
class ArchiveCheck:
    """What :func:`check_archive` found: every problem, the runs verified, the truncation if any."""

    path: str
    size: int
    format_version: int | None = None
    complete: bool = False
    runs_verified: int = 0
    run_ids: list[str] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    truncated: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "size": self.size, "format_version": self.format_version, "complete": self.complete,
                "runs_verified": self.runs_verified, "run_ids": self.run_ids,
                "problems": [p.__dict__ for p in self.problems], "truncated": self.truncated, "notes": self.notes}


class _SummaryCheck:
    """Cross-checks each verified run's stored summary (format 5) against the run's messages, decoded
    (:meth:`uavlog.runbuild.RunBuilder.facts_view`: the figures a summary holds, without the trace,
    the view layer or the arrays it does not need)."""

    _SKIP = (S.TOPIC_SEARCH_TRACE, S.TOPIC_TIMING)

    def __init__(self, path: str, report: Reporter) -> None:
        self.path, self.report = path, report
        self.msgs: list[Msg] = []

    def see(self, ev: Any, version: int | None) -> None:
        if isinstance(ev, Msg):
            if self.msgs and self.msgs[0].run_id != ev.run_id:
                self.msgs = []
            if ev.topic not in self._SKIP and not is_view_topic(ev.topic):
                self.msgs.append(ev)
        elif isinstance(ev, RunVerified):
            msgs, self.msgs = [m for m in self.msgs if m.run_id == ev.run_id], []
            plan = any(m.topic == S.TOPIC_CONFIG for m in msgs)  # a flight has no summary
            if not plan or (version or 0) < 5 and SUMMARY_FIELD not in ev.metadata:
                return
            try:
                b = RunBuilder(self.path, ev.run_id, ev.run_index)
                for m in msgs:
                    b.add(m.topic, message_body(self.path, m.run_id, m.topic, m.offset, m.data))
                view = b.facts_view()
            except ArchiveError as exc:
                self.report(CorruptArchive(self.path, f"its messages do not decode: {exc}", offset=ev.offset,
                                           kind="run", run_id=ev.run_id, run_index=ev.run_index))
                return
            bad = summary_mismatch(ev.metadata.get(SUMMARY_FIELD), view)
            if bad:
                self.report(CorruptArchive(self.path, f"its `run` metadata record {bad}", offset=ev.offset,
                                           kind="summary", run_id=ev.run_id, run_index=ev.run_index))


def check_archive(path: str | os.PathLike) -> ArchiveCheck:
    """Verify every CRC, record and run of an archive, collecting every problem (``uavplan check``).

    Beyond what the readers refuse, this goes on after a problem where the file's
    structure allows (a damaged chunk, a run whose record disagrees) to report the rest.
    Each run of a format-5 archive has its stored summary (:mod:`uavlog.summaries`)
    compared with the one its decoded messages give; a difference is a problem (kind
    ``summary``), since ``report`` and ``diff`` answer from the summaries.
    """
    path = os.fspath(path)
    f, size = open_archive(path)
    res = ArchiveCheck(path, size)

    def report(exc: ArchiveError) -> None:
        res.problems.append(Problem(getattr(exc, "kind", "format"), getattr(exc, "offset", None),
                                    getattr(exc, "run_id", None), str(exc)))

    with f:
        walk = ArchiveWalk(path, f, size, report=report)
        summaries = _SummaryCheck(path, report)
        for ev in walk:
            summaries.see(ev, walk.version)
    res.format_version = walk.version
    res.complete = walk.complete
    res.run_ids = walk.verified
    res.runs_verified = len(walk.verified)
    if walk.cut is not None:
        lost = walk.current or walk.ended
        what = (f"run {lost.run_id} (index {lost.index}; had {lost.describe()}"
                f"{'' if walk.current else ', its `run` record cut'})") if lost else \
            "no run (only the summary section is cut)" if walk.data_end else "no run that had begun"
        res.truncated = (f"{path}: truncated archive ({size} bytes, no MCAP footer; cut at byte {walk.cut}): "
                         f"{res.runs_verified} whole run(s) before the cut; lost {what}")
    if walk.version == 1:
        res.notes.append("format 1 archive: no data-section CRC and no per-run message CRCs; runs were checked by "
                         "id, index and message counts, chunks by their CRCs")
    return res
