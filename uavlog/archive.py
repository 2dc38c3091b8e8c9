"""MCAP archives of ``Run`` records: a writer for one or many runs, and streaming readers.

Layout (``docs/recording.md`` has the full story): every topic of :data:`uavlog.schema.TOPICS`
is one channel with a registered, versioned JSON schema; messages are JSON objects whose
first key is ``run_id``; timestamps come from :func:`uavlog.schema.clock_ns`, never the
wall clock. After a run's ``/run/end`` message the writer closes the chunk and writes a
``run`` metadata record, so a run on disk is whole once its metadata follows it.

Examples
--------
>>> with ArchiveWriter("campaign.mcap", campaign={"seed": 7}) as w:   # doctest: +SKIP
...     for run in runs:
...         w.write_run(run)
>>> for run in read_runs("campaign.mcap"):                            # doctest: +SKIP
...     print(run.run_id, run.search.found)
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import signal
import threading
import warnings
import zlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, ChunkIndex, Header, Message, Metadata, MetadataIndex, Schema
from mcap.writer import CompressionType, Writer

from . import schema as S
from .codec import SAMPLES_TAG, CodecError, IdentityMemo, decode, encode, encode_array, encode_dataclass, shared_values
from .errors import ArchiveError, CorruptArchive, TruncatedArchive, TruncatedArchiveWarning
from .foxglove_view import VIEW_ENCODING, is_view_topic
from .foxglove_view import stamp as stamp_view
from .integrity import (
    RUN_COUNT, RUN_CRC, RUN_POSITION_FIELDS, ArchiveWalk, Msg, RunEnded, RunVerified, channel_format, check_channel,
    check_schema, header_format, message_run_id, open_archive, run_record_mismatch, seal, unseal, verify_open,
)
from .mcapfile import (
    MAGIC, Malformed, RecordWalker, Short, chunk_records, parse_records, read_record_at, read_tail, verify_data_crc,
)
from .runbuild import RunBuilder as _RunBuilder
from .runbuild import decode_messages, message_body
from .steps import step_layout
from .summaries import SUMMARY_FIELD, RunFacts, SummaryError, parse_summary, summary_text

__all__ = ["ArchiveWriter", "RunNotFound", "read_runs", "read_run", "list_runs", "read_campaign", "write_runs",
           "read_run_facts"]

_RUN_FIELDS = ("run_id", "env", "start", "goal", "algorithm", "weights", "risk", "search", "approaches",
               "versions", "config", "timing")
_APPROACH_FIELDS = ("trajectory", "metrics", "verdicts")
_SEARCH_SEPARATE = ("trace", "runtime_s")
_ON_TRUNCATED = ("raise", "warn")


class RunNotFound(ArchiveError, KeyError):
    """The archive holds no run with the requested id."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0]) if self.args else ""


_JSON = json.JSONEncoder(separators=(",", ":"), ensure_ascii=False, allow_nan=False)
_JSON_ASCII = json.JSONEncoder(separators=(",", ":"), allow_nan=False)  # the ``run`` record's values


def _dumps(body: dict[str, Any]) -> bytes:
    return _JSON.encode(body).encode("utf-8")


_ARRAY_ORDER = ["dtype", "shape", "data"]


def _array_json(obj: Any) -> bytes | None:
    """The JSON text of an array object as :func:`_dumps` would write it, without scanning its base64 for
    characters to escape (there are none); ``None`` if ``obj`` is not an array object of that exact form."""
    if type(obj) is not dict or list(obj) != _ARRAY_ORDER:
        return None
    name, shape, data = obj["dtype"], obj["shape"], obj["data"]
    if type(name) is not str or not name.isalnum() or not name.isascii() or type(data) is not str \
            or type(shape) is not list or not all(type(n) is int for n in shape):
        return None
    return b'{"dtype":"%s","shape":[%s],"data":"%s"}' % (name.encode(), ",".join(map(str, shape)).encode(),
                                                         data.encode("ascii"))


#: Top-level fields whose value (a verdict's, a metrics' dataclass object) is often shared by a run's messages:
#: written once per run and the text reused.
_SHARED_FIELDS = {S.TOPIC_VERDICT: "verdict", S.TOPIC_METRICS: "metrics"}


def _dumps_message(topic: str, body: dict[str, Any], shared: IdentityMemo) -> bytes:
    """``_dumps(body)``, byte for byte, built in parts: an array field is written without a scan of its base64,
    and the shared field of a verdict or metrics message (one object for every approach with that curve, see
    :func:`uavlog.codec.shared_values`) is written once per run (``shared``: object -> its text)."""
    key = _SHARED_FIELDS.get(topic)
    parts: list[bytes] = []
    plain: dict[str, Any] = {}
    for k, v in body.items():
        raw = None
        if k == key:
            raw = shared.get(v)
            if raw is None:
                raw = shared.keep(v, _dumps(v))
        elif type(v) is dict and "data" in v:
            raw = _array_json(v)
        if raw is None:
            plain[k] = v
            continue
        if plain:
            parts.append(_dumps(plain)[1:-1])
            plain = {}
        parts.append(_dumps(k) + b":" + raw)  # "key":value
    if not parts:
        return _dumps(body)
    if plain:
        parts.append(_dumps(plain)[1:-1])
    return b"{" + b",".join(parts) + b"}"


def _library() -> str:
    from importlib import metadata

    try:
        v = metadata.version("mcap")
    except metadata.PackageNotFoundError:  # pragma: no cover
        v = "?"
    return f"uavlog/format-{S.FORMAT_VERSION} mcap-python/{v}"


# =============================================================================== writing
def run_messages(run: Any) -> list[tuple[str, int, dict[str, Any]]]:
    """The ``(topic, step, body)`` messages a run is archived as, in write order (``/run/end`` last).

    Encoding happens here, before anything is written, so a value that cannot be archived
    raises :class:`ArchiveError` without leaving half a run in the file.
    """
    try:
        with shared_values():  # the approaches share curves' verdicts, metrics and pieces: each encoded once
            return _run_messages(run)
    except CodecError as exc:
        raise ArchiveError(f"run {getattr(run, 'run_id', '?')}: {exc}") from None


def _extra(obj: Any, known: Iterable[str]) -> dict[str, Any]:
    known = set(known)
    return {f.name: encode(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init and f.name not in known}


def _run_messages(run: Any) -> list[tuple[str, int, dict[str, Any]]]:
    rid = run.run_id
    if not isinstance(rid, str) or not rid:
        raise ArchiveError(f"run_id must be a non-empty string, got {rid!r}")
    lay = step_layout(run)
    if lay.last_step * S.STEP_NS >= S.RUN_NS:
        raise ArchiveError(f"run {rid}: {lay.last_step + 1} steps exceed the clock's {S.RUN_NS // S.STEP_NS} per run")
    out: list[tuple[str, int, dict[str, Any]]] = []
    cfg = {
        "run_id": rid,
        "start": encode(run.start),
        "goal": encode(run.goal),
        "algorithm": run.algorithm,
        "weights": encode(run.weights),
        "risk": run.risk,
        "config": encode(run.config),
        "versions": encode(run.versions),
        "approaches": [a.trajectory.label for a in run.approaches],
    }
    extra = _extra(run, _RUN_FIELDS)
    if extra:
        cfg["extra"] = extra
    out.append((S.TOPIC_CONFIG, 0, cfg))
    env = run.env
    out.append((S.TOPIC_ENVIRONMENT, 0, {"run_id": rid, **{f.name: encode(getattr(env, f.name))
                                                            for f in dataclasses.fields(env) if f.init}}))
    res = run.search
    tr = res.trace
    if tr is not None:
        cols = [f.name for f in dataclasses.fields(tr)]
        n = len(tr)
        starts = range(0, max(n, 1), S.TRACE_EVENTS_PER_MESSAGE)
        for part, a in enumerate(starts):
            b = min(a + S.TRACE_EVENTS_PER_MESSAGE, n)
            body = {"run_id": rid, "part": part, "first_event": a, "n_events": b - a,
                    "columns": {c: encode_array(getattr(tr, c)[a:b]) for c in cols}}
            out.append((S.TOPIC_SEARCH_TRACE, int(tr.step[a]) if n else 0, body))
    sr = {"run_id": rid}
    for f in dataclasses.fields(res):
        if f.init and f.name not in _SEARCH_SEPARATE:
            sr[f.name] = encode(getattr(res, f.name))
    sr["has_trace"] = tr is not None
    out.append((S.TOPIC_SEARCH_RESULT, lay.found_step, sr))
    samples = _SampleSets(rid)
    encoded_verdicts = IdentityMemo()  # a verdict object shared by approaches: encoded once
    for i, (rec, steps) in enumerate(zip(run.approaches, lay.approaches)):
        name = rec.trajectory.label
        verdicts = []
        for key, verdict in rec.verdicts.items():
            if not (isinstance(key, tuple) and len(key) == 2 and isinstance(key[0], str) and isinstance(key[1], bool)):
                raise ArchiveError(f"run {rid}: verdict key {key!r} is not a (validator, safety) pair")
            enc = encoded_verdicts.get(verdict)
            if enc is None:
                ref = samples.ref(verdict.points, out, steps.final)  # format 6: the points once per distinct curve
                enc = encoded_verdicts.keep(verdict, encode_dataclass(verdict, {"points": ref}))
            verdicts.append((S.TOPIC_VERDICT, steps.final, {
                "run_id": rid, "index": i, "approach": name, "validator": key[0], "safety": key[1],
                "verdict": enc}))
        body = {"run_id": rid, "index": i, "approach": name, "driver": rec.trajectory.driver,
                "trajectory": encode(rec.trajectory)}
        extra = _extra(rec, _APPROACH_FIELDS)
        if extra:
            body["extra"] = extra
        out.append((S.TOPIC_TRAJECTORY, steps.final, body))
        out.append((S.TOPIC_METRICS, steps.final,
                    {"run_id": rid, "index": i, "approach": name, "metrics": encode(rec.metrics)}))
        out += verdicts
    out.append((S.TOPIC_TIMING, lay.last_step, {"run_id": rid, "search_runtime_s": encode(res.runtime_s),
                                                "timing": encode(run.timing)}))
    counts: dict[str, int] = {}
    for topic, _, _ in out:
        counts[topic] = counts.get(topic, 0) + 1
    out.append((S.TOPIC_END, lay.last_step, {"run_id": rid, "counts": counts}))
    return out


class _SampleSets:
    """A run's sample sets (format 6): each distinct verdict ``points`` array once, as a ``/samples`` message,
    referred to by number (``{"$samples": k}``) from every verdict whose points it is, bit for bit."""

    def __init__(self, run_id: str) -> None:
        self.run_id = run_id
        self.by_id = IdentityMemo()  # points -> its reference: one object
        self.by_bytes: dict[tuple[str, tuple[int, ...], bytes], dict[str, int]] = {}  # equal arrays of other objects

    def ref(self, points: Any, out: list, step: int) -> dict[str, int]:
        """The reference to ``points`` (a Verdict's m x 2 float64 array), appending its ``/samples`` message to
        ``out`` (at ``step``) when the run has no equal set yet."""
        hit = self.by_id.get(points)
        if hit is not None:
            return hit
        key = (points.dtype.str, points.shape, points.tobytes())
        ref = self.by_bytes.get(key)
        if ref is None:
            k = len(self.by_bytes)
            ref = self.by_bytes[key] = {SAMPLES_TAG: k}
            out.append((S.TOPIC_SAMPLES, step, {"run_id": self.run_id, "set": k, "points": encode_array(points)}))
        return self.by_id.keep(points, ref)


def _run_metadata(run: Any) -> dict[str, str]:
    """The ``run`` record's description of a run (the writer adds its index and integrity fields)."""
    j = lambda v: _JSON_ASCII.encode(encode(v))  # noqa: E731  (json.dumps(..., separators=(",", ":"), allow_nan=False))
    return {
        "run_id": run.run_id,
        "algorithm": run.algorithm,
        "risk": run.risk,
        "start": j(list(run.start)),
        "goal": j(list(run.goal)),
        "weights": j(list(run.weights)),
        "environment": j(run.env.to_dict()),
        "found": j(bool(run.search.found)),
        "approaches": j([a.trajectory.label for a in run.approaches]),
        "config": j(run.config),
        "versions": j(run.versions),
        SUMMARY_FIELD: summary_text(run),  # format 5: what report and diff read instead of the run (uavlog.summaries)
    }


@dataclasses.dataclass(frozen=True)
class EncodedRun:
    """A run already encoded for the archive: its messages as ``(topic, step, bytes)``.

    Encoding is the costly part of archiving; campaign workers encode their runs so that
    the one writing process only appends bytes. The timestamps, which depend on the
    run's position in the archive, are added at write time.
    """

    run_id: str
    messages: tuple[tuple[str, int, bytes], ...]
    metadata: dict[str, str]  # the run's description in its ``run`` record (no index or integrity fields)
    summary: dict[str, Any]
    #: the CRC32 of the messages' payloads in order (the ``run`` record's ``messages_crc32``), computed where the
    #: run was encoded so the writing process need not; ``None``: the writer computes it (a run with a view layer,
    #: whose messages the writer stamps with their log time, or one read back from an archive)
    crc: int | None = None


def encode_run(run: Any, *, view: bool = False) -> EncodedRun:
    """Encode a ``Run`` for :meth:`ArchiveWriter.write_run` (raises ArchiveError if it cannot be).

    ``view``: add the run's view layer (:mod:`uavlog.foxglove_view`), written before its
    ``/run/end`` marker, which counts its messages too.
    """
    msgs = run_messages(run)
    meta = _run_metadata(run)
    summary = {
        "found": bool(run.search.found),
        "rounding_safety": {a.trajectory.label: bool(a.verdicts[("rounding", True)].ok) for a in run.approaches},
    }
    shared = IdentityMemo()
    out = [(t, step, _dumps_message(t, body, shared)) for t, step, body in msgs[:-1]]
    end_topic, end_step, end = msgs[-1]
    if view:
        from .foxglove_view import view_messages

        extra = view_messages(run)
        for topic, _, _ in extra:
            end["counts"][topic] = end["counts"].get(topic, 0) + 1
        out += extra
    out.append((end_topic, end_step, _dumps(end)))
    crc = None
    if not view:
        crc = 0
        for _, _, data in out:
            crc = zlib.crc32(data, crc)
    return EncodedRun(run.run_id, tuple(out), meta, summary, crc)


@contextlib.contextmanager
def interrupts_deferred():
    """Hold Ctrl-C (SIGINT) back until the block ends, then raise it as usual.

    A record group (a run's chunk and its metadata, the summary) is written whole or not at
    all; an interrupt that lands inside one would otherwise leave a truncated file where a
    closed one can be had a few milliseconds later. Only the main thread can swap the
    handler; elsewhere (and when SIGINT is not handled by Python) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):  # SIG_IGN / SIG_DFL: nothing would be raised anyway
        yield
        return
    pending: list = []
    signal.signal(signal.SIGINT, lambda signum, frame: pending.append((signum, frame)))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if pending:
            previous(*pending[0])  # the default handler raises KeyboardInterrupt here


class McapWriter:
    """How uavplan writes every MCAP file, in one place (a context manager).

    zstd chunks and the data-section CRC; metadata records sealed (:func:`uavlog.integrity.seal`);
    and a writer interrupted inside a group of records (Ctrl-C, a full disk) is cut back, on
    :meth:`close`, to the end of the last whole group (:meth:`mark_whole`), so the file is
    truncated — readable up to there — never corrupt. :class:`ArchiveWriter` (runs) and the
    recheck result archive (:func:`uavlog.recheck.write_recheck_archive`) are written by it.
    """

    def __init__(self, path: str | os.PathLike, *, library: str, chunk_size: int = 4 * 1024 * 1024) -> None:
        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD,
                              enable_data_crcs=True)
        self._writer.start(profile="", library=library)
        self._closed = False
        self._whole = 0  # file offset where the last whole record group (header, campaign, run) ends
        self._broken = False  # an exception interrupted a group: close() cuts back to `_whole`

    def register_channel(self, topic: str, *, schema_name: str, schema_encoding: str, schema: bytes,
                         message_encoding: str, metadata: dict[str, str]) -> int:
        """Register ``topic`` with its schema; returns the channel id."""
        sid = self._writer.register_schema(schema_name, schema_encoding, schema)
        return self._writer.register_channel(topic, message_encoding, sid, metadata)

    def add_message(self, channel: int, log_time: int, data: bytes, sequence: int) -> None:
        self._writer.add_message(channel, log_time=log_time, data=data, publish_time=log_time, sequence=sequence)

    def add_metadata(self, name: str, fields: dict[str, str]) -> None:
        """A metadata record, sealed."""
        self._writer.add_metadata(name, seal(name, fields))

    def mark_whole(self) -> None:
        """Everything written so far is a whole group: hand it to the OS and remember where it ends."""
        self._file.flush()
        self._whole = self._file.tell()

    def interrupted(self) -> None:
        """Say that a group was interrupted: :meth:`close` cuts the file back to the last whole one."""
        self._broken = True

    def _end_chunk(self) -> None:
        flush = getattr(self._writer, "flush", None)
        if flush is not None:  # mcap >= 1.6
            flush()
        else:  # pragma: no cover - older mcap: the same steps through the private method
            self._writer._Writer__finalize_chunk()  # type: ignore[attr-defined]
            self._file.flush()

    def flush(self) -> None:
        """Hand everything written so far to the OS."""
        self._file.flush()

    def close(self) -> None:
        """Write the summary and close the file (idempotent).

        After an interrupted group, or if writing the summary itself is interrupted, the file
        is cut back to the end of the last whole group instead (a truncated file).
        """
        if self._closed:
            return
        self._closed = True
        with interrupts_deferred():
            self._close()

    def _close(self) -> None:
        try:
            if not self._broken:
                try:
                    self._writer.finish()
                    return
                except BaseException:
                    self._broken = True
                    raise
        finally:
            if self._broken:
                self._file.flush()
                self._file.truncate(self._whole)
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ArchiveWriter(McapWriter):
    """Write one or many runs to an MCAP archive (a context manager).

    Parameters
    ----------
    path : the ``.mcap`` file to create (overwritten).
    campaign : optional JSON-ready description of the campaign, stored as a ``campaign``
        metadata record (each value JSON-encoded).
    chunk_size : uncompressed bytes per zstd chunk; a run always ends its chunk.
    view : write each ``Run``'s view layer beside its lossless channels (Foxglove schemas,
        :mod:`uavlog.foxglove_view`); an :class:`EncodedRun` carries what it was encoded with.

    Examples
    --------
    >>> with ArchiveWriter("run.mcap") as w:   # doctest: +SKIP
    ...     w.write_run(run)
    """

    def __init__(self, path: str | os.PathLike, *, campaign: dict[str, Any] | None = None,
                 chunk_size: int = 4 * 1024 * 1024, view: bool = False) -> None:
        super().__init__(path, library=_library(), chunk_size=chunk_size)
        self.view = bool(view)
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}  # the view layer's schemas, shared by its channels
        self._sequence: dict[int, int] = {}
        self._runs = 0
        if campaign is not None:
            try:
                meta = {str(k): json.dumps(encode(v), separators=(",", ":"), allow_nan=False) for k, v in campaign.items()}
            except CodecError as exc:
                self.close()
                raise ArchiveError(f"campaign metadata: {exc}") from None
            self.add_metadata(S.METADATA_CAMPAIGN, meta)
        self.mark_whole()

    @property
    def runs_written(self) -> int:
        return self._runs

    def _channel(self, topic: str) -> int:
        ch = self._channels.get(topic)
        if ch is None:
            if is_view_topic(topic):
                from .foxglove_view import view_schema

                name, data = view_schema(topic)
                sid = self._schema_ids.get(name)
                if sid is None:
                    sid = self._schema_ids[name] = self._writer.register_schema(name, VIEW_ENCODING, data)
                encoding = VIEW_ENCODING
            else:
                sid = self._writer.register_schema(
                    S.schema_name(topic), S.SCHEMA_ENCODING, _dumps(S.json_schema(topic)))
                encoding = S.MESSAGE_ENCODING
            ch = self._writer.register_channel(topic, encoding, sid, {"format_version": str(S.FORMAT_VERSION)})
            self._channels[topic] = ch
            self._sequence[ch] = 0
        return ch

    def write_run(self, run: Any) -> int:
        """Append one ``Run`` (or an :class:`EncodedRun` made by :func:`encode_run`); returns its index.

        On return the run's chunk and its ``run`` metadata record have been handed to the
        OS, so a writer killed later leaves this run readable.
        """
        if self._closed or self._broken:
            raise ArchiveError(f"{self.path}: the archive writer is {'closed' if self._closed else 'interrupted'}")
        enc = run if isinstance(run, EncodedRun) else encode_run(run, view=self.view)
        prefix = b'{"run_id":' + json.dumps(enc.run_id, ensure_ascii=False).encode("utf-8") + b","
        if not enc.messages or not all(data.startswith(prefix) for t, _, data in enc.messages if not is_view_topic(t)):
            raise ArchiveError(f"run {enc.run_id}: its encoded messages are not all tagged with its run_id")
        index = self._runs
        with interrupts_deferred():  # a Ctrl-C waits for the run to be whole (milliseconds)
            self._write_encoded(enc, index)
            self._runs += 1
        return index

    def _write_encoded(self, enc: "EncodedRun", index: int) -> None:
        try:
            crc = 0
            given = enc.crc  # computed by the encoder when no message is stamped here (see EncodedRun.crc)
            if given is not None and any(is_view_topic(t) for t, _, _ in enc.messages):
                given = None
            add = self._writer.add_message
            sequence = self._sequence
            for topic, step, data in enc.messages:
                t_ns = S.clock_ns(index, step)
                if is_view_topic(topic):
                    data = stamp_view(topic, data, t_ns)
                ch = self._channel(topic)
                seq = sequence[ch]
                sequence[ch] = seq + 1
                add(ch, log_time=t_ns, data=data, publish_time=t_ns, sequence=seq)
                if given is None:
                    crc = zlib.crc32(data, crc)
            if given is not None:
                crc = given
            self._end_chunk()  # the run's messages reach the file before its metadata
            described = {k: v for k, v in enc.metadata.items() if k != "run_id" and k not in RUN_POSITION_FIELDS}
            self.add_metadata(S.METADATA_RUN, {
                "run_id": enc.run_id, "run_index": str(index), "format_version": str(S.FORMAT_VERSION), **described,
                RUN_COUNT: str(len(enc.messages)), RUN_CRC: f"{crc:08x}"})
            self.mark_whole()
        except BaseException:
            # Interrupted inside the run (Ctrl-C, a full disk, a bad message): its records are
            # partial, so close() cuts the file back to the last whole run and leaves it
            # truncated (readable up to there, resumable), never corrupt.
            self.interrupted()
            raise

    def __enter__(self) -> "ArchiveWriter":
        return self


def write_runs(path: str | os.PathLike, runs: Iterable[Any], *, campaign: dict[str, Any] | None = None,
               view: bool = False) -> Path:
    """Write ``runs`` to a new archive at ``path`` (``view``: with their view layer); returns the path."""
    with ArchiveWriter(path, campaign=campaign, view=view) as w:
        for run in runs:
            w.write_run(run)
    return Path(path)


# =============================================================================== reading
#: The bytes every MCAP file starts with.
MCAP_MAGIC = MAGIC


def _scan(path: str, *, on_truncated: str, only: str | None = None, ids_only: bool = False,
          encoded: bool = False, preverify: bool = True) -> Iterator[Any]:
    """Stream the archive in file order, yielding each whole run (or only its id).

    Before anything is yielded every record before the cut is verified
    (:func:`uavlog.integrity.verify_open`); the pass that reads the runs checks them again
    as it goes. ``preverify=False`` leaves that to the one pass, for a caller that uses
    nothing before it has it all. ``only``: skip (without decoding) every message not of
    that run, stop after it. ``encoded``: yield :class:`EncodedRun` records (the message
    bytes as archived, no decoding into a ``Run``), each once its ``run`` metadata record
    has been read (``only`` does not apply).
    """
    _check_mode(on_truncated)
    f, size = open_archive(path)
    builder: _RunBuilder | None = None
    raw: list[tuple[str, int, bytes]] = []
    summ: dict[str, Any] = {}
    whole: list[str] = []
    last_whole_end = 0
    with f:
        walk = ArchiveWalk(path, f, size, data_crc=not (preverify and verify_open(f, size, path)))
        for ev in walk:
            if isinstance(ev, Msg):
                if ids_only or (only is not None and ev.run_id != only):
                    continue
                if encoded:
                    if not raw:
                        summ = {"found": False, "rounding_safety": {}}
                    raw.append((ev.topic, ev.step, ev.data))
                    if ev.topic in (S.TOPIC_SEARCH_RESULT, S.TOPIC_VERDICT, S.TOPIC_FLIGHT):
                        _summarise(summ, ev.topic, _body(path, ev))
                    continue
                if builder is None:
                    builder = _RunBuilder(path, ev.run_id, ev.run_index)
                if not is_view_topic(ev.topic):  # the view layer is checked by the walk, never read back
                    builder.add(ev.topic, _body(path, ev))
            elif isinstance(ev, RunEnded):
                if encoded:
                    continue
                if ids_only:
                    whole.append(ev.run_id)
                    last_whole_end = ev.end
                    yield ev.run_id
                    continue
                if builder is None:  # another run than ``only``
                    continue
                run, builder = builder.build(), None
                whole.append(ev.run_id)
                last_whole_end = ev.end
                yield run
                if only is not None:
                    return
            elif isinstance(ev, RunVerified) and encoded:
                whole.append(ev.run_id)
                last_whole_end = ev.end
                yield EncodedRun(ev.run_id, tuple(raw), ev.metadata, summ)
                raw = []
    if walk.cut is None:
        return
    # The file ended before its footer: a killed writer. Everything yielded is whole.
    lost = walk.current or (walk.ended if encoded else None)  # decoded, a run is whole at its end marker
    lost_index = lost.index if lost else walk.ended.index + 1 if walk.ended else walk.next_index
    if lost:
        what = f"run {lost.run_id} (index {lost_index}; had {lost.describe()})"
    elif walk.data_end:
        what = "no run (only the summary section after the data is cut)"
    else:
        what = f"the run at index {lost_index} if one was being written (its id did not survive)"
    after = f"after run {whole[-1]}" if whole else "before any whole run"
    lost_bytes = size - max(last_whole_end, 8)
    exc = TruncatedArchive(
        f"{path}: truncated archive ({size} bytes, no MCAP footer): read {len(whole)} whole run(s); "
        f"lost {what} — {lost_bytes} byte(s) {after} are unusable",
        path=path, runs_read=len(whole), last_run_id=whole[-1] if whole else None,
        lost_run_id=lost.run_id if lost else None, lost_run_index=lost_index, lost_bytes=lost_bytes, size=size,
    )
    exc.run_ids = list(whole)  # type: ignore[attr-defined]
    if on_truncated == "raise":
        raise exc
    warnings.warn(TruncatedArchiveWarning(exc), stacklevel=3)


def _body(path: str, ev: Msg) -> dict[str, Any]:
    """A message's JSON object (ArchiveError naming the run and chunk if it is not one)."""
    return message_body(path, ev.run_id, ev.topic, ev.offset, ev.data)


def _summarise(summ: dict[str, Any], topic: str, body: dict[str, Any]) -> None:
    """What a campaign's progress line counts, from an archived run's messages (see ``encode_run``)."""
    if topic == S.TOPIC_SEARCH_RESULT:
        summ["found"] = bool(body.get("found"))
    elif topic == S.TOPIC_FLIGHT:  # a flight counts as found when it reached the goal
        summ["found"] = body.get("reached") is True
    elif body.get("validator") == "rounding" and body.get("safety") is True:
        summ["rounding_safety"][body.get("approach")] = bool(body["verdict"]["fields"]["ok"])


def iter_encoded_runs(path: str | os.PathLike, *, on_truncated: str = "raise") -> Iterator[EncodedRun]:
    """The whole runs of an archive as :class:`EncodedRun` records, without decoding them.

    What a resumed campaign copies into its new archive: the same message bytes, in
    order, one run in memory at a time (truncation handled as :func:`read_runs` does).
    Each run is yielded once its ``run`` record has been read and matches its messages.
    """
    yield from _scan(os.fspath(path), on_truncated=on_truncated, encoded=True)


def read_runs(path: str | os.PathLike, *, on_truncated: str = "raise") -> Iterator[Any]:
    """Iterate over the archive's runs in order, streaming (one run in memory at a time).

    Before the first run is yielded, every record before the cut is verified: the summary
    and data-section CRCs of a complete archive, or (a truncated or format-1 archive) every
    chunk CRC and every run against its ``run`` record; a damaged archive yields nothing.

    Parameters
    ----------
    path : an archive written by :class:`ArchiveWriter`.
    on_truncated : ``"raise"`` (default): after the last whole run of a truncated archive,
        raise :class:`TruncatedArchive`; ``"warn"``: issue a :class:`TruncatedArchiveWarning`
        (its ``.error`` is the exception) and stop.

    Raises
    ------
    CorruptArchive : a record does not verify (a CRC, a length, a run's ``run`` record that
        disagrees with its messages, ...); the message names the run and the byte offset.
    ArchiveError : not an MCAP file, empty, not a uavplan archive, an unsupported schema
        or format version.
    TruncatedArchive : see ``on_truncated``.
    """
    _check_mode(on_truncated)
    return _scan(os.fspath(path), on_truncated=on_truncated)


@dataclasses.dataclass(frozen=True)
class _Summary:
    runs: list[tuple[int, dict[str, str]]]  # each ``run`` record's offset and fields (seal verified), in order
    chunks: list[ChunkIndex]
    channels: dict[int, Channel]
    version: int | None


def _summary(path: str) -> _Summary | None:
    """The run records and chunk index from a complete archive's summary (CRC verified); ``None`` without one.

    Reads the summary and the metadata records it indexes, no chunk.
    """
    f, size = open_archive(path)
    with f:
        tail = read_tail(f, size, path)
        if tail is None or not tail.summary_start:
            return None
        f.seek(tail.summary_start)
        try:
            records = [r for _, r in parse_records(f.read(tail.footer_offset - tail.summary_start), _SUMMARY_RECORDS,
                                                   base=tail.summary_start)]
            header = read_record_at(f, size, 8, Opcode.HEADER)
        except Malformed as exc:
            raise CorruptArchive(path, f"summary: {exc}", offset=tail.summary_start, kind="summary") from None
        schemas = {r.id: r for r in records if isinstance(r, Schema)}
        channels = {r.id: r for r in records if isinstance(r, Channel)}
        version = header_format(path, header)
        for sc in schemas.values():
            check_schema(path, sc)
        for ch in channels.values():
            check_channel(path, ch, schemas)
            version = channel_format(path, tail.summary_start, ch, version)
        runs: list[tuple[int, dict[str, str]]] = []
        for mi in (r for r in records if isinstance(r, MetadataIndex) and r.name == S.METADATA_RUN):
            try:
                md = read_record_at(f, size, mi.offset, Opcode.METADATA, mi.length)
            except Malformed as exc:
                raise CorruptArchive(path, f"the summary's metadata index: {exc}", offset=mi.offset,
                                     kind="index") from None
            fields = unseal(path, mi.offset, md, version)
            if md.name != mi.name or fields.get("run_index") != str(len(runs)) or "run_id" not in fields:
                raise CorruptArchive(path, f"the summary's metadata index entry {len(runs)} points at a {md.name!r} "
                                           f"record with run_index {fields.get('run_index')!r}", offset=mi.offset,
                                     kind="index")
            runs.append((mi.offset, fields))
        return _Summary(runs, [r for r in records if isinstance(r, ChunkIndex)], channels, version)


_SUMMARY_RECORDS = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX,
                    Opcode.METADATA_INDEX, Opcode.SUMMARY_OFFSET}


def _check_mode(on_truncated: str) -> None:
    if on_truncated not in _ON_TRUNCATED:
        raise ValueError(f"on_truncated: expected one of {_ON_TRUNCATED}, got {on_truncated!r}")


def list_runs(path: str | os.PathLike, *, on_truncated: str = "raise") -> list[str]:
    """The ids of the archive's whole runs, in order, without decoding them.

    A complete archive is answered from its summary (its CRC and every ``run`` record's
    seal verified; no chunk is read); a truncated one is scanned, and ``on_truncated``
    applies as in :func:`read_runs` (the exception's ``run_ids`` lists the whole runs).
    """
    _check_mode(on_truncated)
    path = os.fspath(path)
    summary = _summary(path)
    if summary is not None:
        return [fields["run_id"] for _, fields in summary.runs]
    return list(_scan(path, on_truncated=on_truncated, ids_only=True, preverify=False))


def read_run_facts(path: str | os.PathLike) -> list[RunFacts] | None:
    """Every run's :class:`uavlog.summaries.RunFacts` from its ``run`` record's summary (format 5), in order.

    ``None`` when the archive cannot be answered this way: a truncated archive (no summary
    section), one of format 1-4, or any run without a summary; the caller then reads the
    runs (:func:`read_runs`, the slow path). Before answering, the data-section CRC is
    checked over every byte (no decompression) and every ``run`` record's seal, so a
    damaged archive is refused here as :func:`read_runs` refuses it (:class:`CorruptArchive`).
    """
    path = os.fspath(path)
    summary = _summary(path)
    if summary is None or (summary.version or 0) < 5:
        return None
    if any(SUMMARY_FIELD not in fields for _, fields in summary.runs):
        return None
    f, size = open_archive(path)
    with f:
        tail = read_tail(f, size, path)
        if tail is None or not verify_data_crc(f, tail, path):
            return None
    out = []
    for offset, fields in summary.runs:
        try:
            out.append(parse_summary(fields["run_id"], fields[SUMMARY_FIELD]))
        except SummaryError as exc:
            raise CorruptArchive(path, f"its `run` record's summary is not readable: {exc}", offset=offset,
                                 kind="run", run_id=fields["run_id"], run_index=int(fields["run_index"])) from None
    return out


def with_summary(enc: EncodedRun, path: str = "") -> EncodedRun:
    """``enc`` with a summary in its ``run`` record: as read, or (a run of a format-1-4 archive, say
    one a resumed campaign copies) made from its messages, decoded."""
    if SUMMARY_FIELD in enc.metadata or not any(t == S.TOPIC_CONFIG for t, _, _ in enc.messages):
        return enc  # summarised already, or not a plan run (a flight has none)
    run = decode_messages(path, enc.run_id, 0, [(t, data) for t, _, data in enc.messages])
    return dataclasses.replace(enc, metadata={**enc.metadata, SUMMARY_FIELD: summary_text(run)})


def read_run(path: str | os.PathLike, run_id: str, *, on_truncated: str = "raise") -> Any:
    """The run ``run_id`` of an archive (the first, if the id occurs more than once).

    With a summary only that run's chunks are read (its time window, see
    :func:`uavlog.schema.clock_ns`), each chunk's CRC and the run's messages against its
    ``run`` record verified; otherwise the file is streamed as :func:`read_runs` does,
    skipping other runs' messages undecoded.

    Raises
    ------
    RunNotFound : no whole run with that id.
    """
    _check_mode(on_truncated)
    path = os.fspath(path)
    summary = _summary(path)
    if summary is None:
        for run in _scan(path, on_truncated=on_truncated, only=run_id):
            return run
        raise RunNotFound(f"{path}: no whole run {run_id!r}")
    found = next(((off, r) for off, r in summary.runs if r["run_id"] == run_id), None)
    if found is None:
        raise RunNotFound(f"{path}: no run {run_id!r}; the archive holds {len(summary.runs)} run(s)")
    offset, meta = found
    idx = int(meta["run_index"])
    lo, hi = S.clock_of(summary.version).window(idx)
    b = _RunBuilder(path, run_id, idx)
    count, crc = 0, 0
    f, size = open_archive(path)
    with f:
        for ci in sorted(summary.chunks, key=lambda c: c.chunk_start_offset):
            if ci.message_end_time < lo or ci.message_start_time >= hi:
                continue
            at = ci.chunk_start_offset
            try:
                records = chunk_records(read_record_at(f, size, at, Opcode.CHUNK, ci.chunk_length))
            except Malformed as exc:
                raise CorruptArchive(path, f"chunk: {exc}", offset=at, kind="chunk", run_id=run_id,
                                     run_index=idx) from None
            for _, rec in records:
                if not isinstance(rec, Message) or not lo <= rec.log_time < hi:
                    continue
                ch = summary.channels.get(rec.channel_id)
                if ch is not None and is_view_topic(ch.topic):  # part of the run's count and CRC, not of the Run
                    count += 1
                    crc = zlib.crc32(rec.data, crc)
                    continue
                if ch is None or message_run_id(rec.data) != run_id:
                    raise CorruptArchive(path, "a message of its time window is "
                                               f"{'on an unregistered channel' if ch is None else 'of another run'}",
                                         offset=at, kind="run", run_id=run_id, run_index=idx)
                count += 1
                crc = zlib.crc32(rec.data, crc)
                b.add(ch.topic, _body(path, Msg(at, 0, ch.topic, run_id, idx, 0, rec.data)))
    bad = run_record_mismatch(meta, run_id, idx, count, crc, summary.version)
    if bad:
        raise CorruptArchive(path, f"its `run` metadata record {bad}", offset=offset, kind="run", run_id=run_id,
                             run_index=idx)
    return b.build()


def read_campaign(path: str | os.PathLike) -> dict[str, Any] | None:
    """The ``campaign`` metadata of an archive (decoded, its seal verified), or ``None`` if it has none."""
    path = os.fspath(path)
    f, size = open_archive(path)
    version = None
    with f:
        try:
            for offset, rec in RecordWalker(f, size, path, expand=False, data_crc=False):
                if isinstance(rec, Header):
                    version = header_format(path, rec)
                elif isinstance(rec, Metadata) and rec.name == S.METADATA_CAMPAIGN:
                    fields = unseal(path, offset, rec, version)
                    try:
                        return {k: decode(json.loads(v)) for k, v in fields.items()}
                    except (ValueError, CodecError) as exc:
                        raise ArchiveError(f"{path}: cannot read campaign metadata: {exc}") from None
                elif isinstance(rec, Chunk):  # the campaign record precedes every chunk
                    break
        except Short:
            return None
    return None
