"""Archive integrity: one flipped byte anywhere is an error that names it, or changes nothing; format 1 still reads."""

from __future__ import annotations

import base64
import hashlib
import importlib.util
import json
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Metadata

import uavlog
from planners.grid import Environment
from planners.run import make_run
from uavlog import schema as S
from uavlog.archive import encode_run, iter_encoded_runs
from uavlog.integrity import RUN_POSITION_FIELDS, check_archive, seal, unseal, verify_archive
from uavlog.mcapfile import MAGIC, RecordWalker, Short, read_tail

from .conftest import unreachable_run

DATA = Path(__file__).resolve().parents[1] / "data" / "format1"


def _fixture_digest():
    """``run_digest`` of the script that made the format-5 fixture's expected values (tests/data/format5)."""
    spec = importlib.util.spec_from_file_location("make_expected_f5", DATA.parent / "format5" / "make_expected.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.run_digest


run_digest = _fixture_digest()


def _tiny(seed: int):
    env = Environment.random(10, seed, keep_clear=((1, 1), (8, 8)))
    return make_run(env, (1, 1), (8, 8), algorithm="a_star", approaches=("bezier1",), run_id=f"tiny-{seed}")


@pytest.fixture(scope="module")
def tiny_archive(tmp_path_factory):
    """Three traced runs (one without a path), every topic present, and a campaign record."""
    path = tmp_path_factory.mktemp("integrity") / "tiny.mcap"
    uavlog.write_runs(path, [_tiny(1), unreachable_run(), _tiny(2)], campaign={"seed": 1, "note": "tiny"})
    return path


def sample_offsets(data: bytes, path: Path) -> dict[int, str]:
    """Offsets to flip, each with the record type it falls in: for the first record of a type every byte
    of its opcode and length, and every content byte of a small record or 32 of a big one (chunk data,
    schemas); for the second its opcode, length and 4 content bytes; for the others one byte of the
    opcode and one of the content; and both magics."""
    complete = data.endswith(MAGIC)
    records = []
    with open(path, "rb") as f:
        try:
            for off, rec in RecordWalker(f, len(data), str(path), expand=False):
                records.append((off, rec))
        except Short:  # a killed writer's file
            pass
    ends = [off for off, _ in records[1:]] + [len(data) - 8 if complete else len(data)]
    out: dict[int, str] = {}
    seen: Counter = Counter()
    for (off, rec), end in zip(records, ends):
        label = f"Metadata:{rec.name}" if isinstance(rec, Metadata) else type(rec).__name__
        seen[label] += 1
        content = range(off + 9, end)
        if seen[label] == 1:
            picks = list(range(off, off + 9))
            picks += list(content) if len(content) <= 32 else \
                list(content[:12]) + [content[i * len(content) // 16] for i in range(16)] + list(content[-4:])
        elif seen[label] == 2:
            picks = [off, off + 1, off + 8, *content[:: max(1, len(content) // 4)]]
        else:
            picks = [off, content[len(content) // 2]]
        out.update({o: label for o in picks})
    out.update({o: "opening magic" for o in range(8)})
    if complete:
        out.update({o: "closing magic" for o in range(len(data) - 8, len(data))})
    return out


def outcome(path: Path):
    """What the readers make of a file: ("error", class, kind) or ("read", runs, encoded runs, how it ended)."""
    got = []
    try:
        for run in uavlog.read_runs(path):
            got.append(run)
        end = None
    except uavlog.TruncatedArchive as exc:
        end = ("truncated", exc.runs_read, exc.lost_run_id, exc.lost_run_index, exc.lost_bytes)
    except uavlog.ArchiveError as exc:
        assert str(exc).startswith(f"{path}: ") and len(str(exc)) > len(str(path)) + 10
        assert got == [], "a damaged archive yields nothing: it is verified before the first run"
        return ("error", type(exc).__name__, getattr(exc, "kind", None))
    try:
        encoded = [(e.run_id, e.messages, e.metadata) for e in iter_encoded_runs(path, on_truncated="warn")]
    except uavlog.ArchiveError as exc:
        return ("error", type(exc).__name__, getattr(exc, "kind", None))
    return ("read", got, encoded, end)


def same(a, b) -> bool:
    return a[0] == b[0] == "read" and a[2:] == b[2:] and len(a[1]) == len(b[1]) and \
        all(uavlog.runs_equal(x, y) for x, y in zip(a[1], b[1]))


@pytest.mark.parametrize("variant", ["complete", "killed writer"])
def test_a_flipped_byte_anywhere_is_named_or_harmless(tiny_archive, tmp_path, variant, deadline):
    data = tiny_archive.read_bytes()
    if variant == "killed writer":  # the data section only: what a writer killed after its last run leaves
        with open(tiny_archive, "rb") as f:
            data = data[: read_tail(f, len(data), str(tiny_archive)).data_end_offset]
    q = tmp_path / "flipped.mcap"  # one path for every flip, so that messages and reports compare
    q.write_bytes(data)
    clean, clean_check = outcome(q), check_archive(q).to_dict()
    assert clean[0] == "read" and len(clean[1]) == 3 and clean_check["problems"] == []
    assert clean_check["runs_verified"] == 3 and (clean[3] is None) == (variant == "complete")
    offsets = sample_offsets(data, q)
    reads, checks, per_record = Counter(), Counter(), Counter()
    for off, label in offsets.items():
        for mask in (0x01, 0xFF):
            d = bytearray(data)
            d[off] ^= mask
            q.write_bytes(bytes(d))
            got = outcome(q)
            if got[0] == "error":
                reads[got[1:]] += 1
                per_record[label] += 1
            else:
                assert same(got, clean), (variant, label, off, mask, got[0], got[3])
                reads["identical"] += 1
            try:
                res = check_archive(q)
            except uavlog.ArchiveError as exc:  # not MCAP any more (the opening magic)
                assert label == "opening magic" and "not an MCAP archive" in str(exc)
                checks["refused"] += 1
                continue
            if res.problems:
                assert all(p.message.startswith(f"{q}: ") for p in res.problems)
                checks[tuple(sorted({p.kind for p in res.problems}))] += 1
            else:
                assert res.to_dict() == clean_check, (variant, label, off, mask)
                checks["identical"] += 1
            if got[0] == "error":
                assert res.problems or label == "opening magic", (variant, label, off, mask, got)
    print(f"\n{variant}: {len(offsets)} offsets x 2 masks over {len(set(offsets.values()))} record types; "
          f"read_runs/iter_encoded_runs: {dict(reads)}; check: {dict(checks)}")
    # every kind of record was hit, and a flip in each was caught at least once
    labels = set(offsets.values())
    assert {"Header", "Metadata:campaign", "Metadata:run", "Chunk", "MessageIndex", "opening magic"} <= labels
    if variant == "complete":
        assert {"DataEnd", "Schema", "Channel", "Statistics", "ChunkIndex", "MetadataIndex", "SummaryOffset",
                "Footer", "closing magic"} <= labels
    assert all(per_record[label] for label in labels), sorted(labels - set(per_record))


# ------------------------------------------------------------------------- format 1 (the archives main wrote)
def _digest(messages) -> str:
    h = hashlib.sha256()
    for topic, data in messages:
        h.update(topic.encode() + b"\0" + data + b"\0")
    return h.hexdigest()


#: How formats 1 and 2 named each label's (approach, driver) pair (their approach names).
OLD_LABELS = {"bezier1": ("bezier1", None), "bezier4": ("bezier4", None), "adaptive": ("adaptive", "rounding"),
              "adaptive_corner": ("adaptive_corner", "rounding"), "adaptive_corner_exact": ("adaptive_corner", "exact")}


def _as_written_now(topic: str, data: bytes) -> bytes:
    """An archived format-1/2 message as format 3 writes it, spelled out by hand: dataclasses under their
    present paths (AdaptiveStep moved to planners.bezier), the search result with guard_rejects (0: the
    field came later), and every trajectory with its driver (the
    message body names it after the label, the Trajectory fields after the history), its approach
    the approach of the pair; compacted like the writer's JSON."""
    def up(v):
        if isinstance(v, dict):
            v = {k: up(x) for k, x in v.items()}
            if v.get("$dataclass") == "planners.smoothing.AdaptiveStep":
                v["$dataclass"] = "planners.bezier.AdaptiveStep"
            if v.get("$dataclass") == "planners.bezier.Trajectory":
                f = v["fields"]
                f["approach"], f["driver"] = OLD_LABELS[f["approach"]]
            return v
        return [up(x) for x in v] if isinstance(v, list) else v

    body = json.loads(data)
    if topic == S.TOPIC_SEARCH_RESULT and "guard_rejects" not in body:  # a later field; older runs read 0
        body = {**{k: v for k, v in body.items() if k != "has_trace"}, "guard_rejects": 0, "has_trace": body["has_trace"]}
    if topic == S.TOPIC_TRAJECTORY:
        body = {**{k: body[k] for k in ("run_id", "index", "approach")}, "driver": OLD_LABELS[body["approach"]][1],
                **{k: v for k, v in body.items() if k not in ("run_id", "index", "approach")}}
    return json.dumps(up(body), separators=(",", ":"), allow_nan=False).encode()


def _b64_bytes(arr: dict) -> bytes:
    return base64.b64decode(arr["data"])


def _is_array(v) -> bool:
    return isinstance(v, dict) and set(v) == {"dtype", "shape", "data"}


def _as_format6(messages: list[tuple[str, bytes]]) -> list[tuple[str, bytes]]:
    """A run's format-3..5 messages as format 6 writes them, spelled out by hand: every tuple of arrays of
    one dtype packed into one `$arrays` blob, each distinct verdict `points` array moved into a `/samples`
    set (numbered in order of first use, written before the `/trajectory` of the approach that first uses
    it) and replaced by `{"$samples": k}`, and the end marker counting the `/samples` messages."""
    def pack(v):
        if isinstance(v, dict):
            if set(v) == {"$tuple"} and v["$tuple"] and all(_is_array(x) for x in v["$tuple"]) \
                    and len({x["dtype"] for x in v["$tuple"]}) == 1:
                items = v["$tuple"]
                return {"$arrays": {"dtype": items[0]["dtype"], "shapes": [x["shape"] for x in items],
                                    "data": base64.b64encode(b"".join(_b64_bytes(x) for x in items)).decode()}}
            return {k: pack(x) for k, x in v.items()}
        return [pack(x) for x in v] if isinstance(v, list) else v

    dumps = lambda b: json.dumps(b, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()  # noqa: E731
    sets: list[tuple[str, list, bytes]] = []
    out, pending, held = [], [], None  # the approach's /samples messages go before its /trajectory
    for topic, data in messages:
        body = pack(json.loads(data))
        if topic == S.TOPIC_VERDICT:
            pts = body["verdict"]["fields"]["points"]
            key = (pts["dtype"], pts["shape"], _b64_bytes(pts))
            if key not in sets:
                sets.append(key)
                pending.append((S.TOPIC_SAMPLES, dumps({"run_id": body["run_id"], "set": len(sets) - 1,
                                                        "points": pts})))
            body["verdict"]["fields"]["points"] = {"$samples": sets.index(key)}
        elif topic == S.TOPIC_END and sets:
            counts = body["counts"]
            keys = list(counts)
            at = keys.index(S.TOPIC_TRAJECTORY)
            body["counts"] = {**{k: counts[k] for k in keys[:at]}, S.TOPIC_SAMPLES: len(sets),
                              **{k: counts[k] for k in keys[at:]}}
        if topic == S.TOPIC_TRAJECTORY or topic == S.TOPIC_TIMING:  # a new approach (or none): flush the last
            if held is not None:
                out += pending + held
                pending, held = [], None
        if topic in (S.TOPIC_TRAJECTORY, S.TOPIC_METRICS, S.TOPIC_VERDICT):
            held = (held or []) + [(topic, dumps(body))]
        else:
            out.append((topic, dumps(body)))
    assert held is None and not pending
    return out


@pytest.mark.parametrize("fmt", [1, 2, 3, 5])
def test_old_archives_read_as_their_writer_read_them(fmt):
    """The fixtures written by the format-1, 2, 3 and 5 code read to the same runs, as that code's reader
    read them; re-encoding a run gives back the archived messages, up to what later formats changed,
    spelled out by hand (format 3's payloads were format 5's: only the clock, which lives outside the
    payloads, changed; format 6 packs tuples of arrays and stores the verdicts' points once, see
    :func:`_as_format6`)."""
    data = DATA.parent / f"format{fmt}"
    path = data / "campaign.mcap"
    want = json.loads((data / "campaign.expected.json").read_text())
    runs = list(uavlog.read_runs(path))
    assert [r.run_id for r in runs] == [w["run_id"] for w in want["runs"]]
    encoded = list(iter_encoded_runs(path))
    for run, enc, w in zip(runs, encoded, want["runs"]):
        archived = [(t, d) for t, _, d in enc.messages]
        assert len(archived) == w["messages"] and _digest(archived) == w["messages_sha256"], run.run_id
        meta = {k: v for k, v in w["metadata"].items() if k not in ("run_index", "format_version")}
        assert enc.metadata == meta
        again = [(t, d) for t, _, d in encode_run(run).messages]
        assert again == _as_format6([(t, _as_written_now(t, d)) for t, d in archived] if fmt < 3 else archived), \
            run.run_id
        if "run_sha256" in w:  # format 5 on: the whole decoded run, as that format's reader decoded it
            assert run_digest(run) == w["run_sha256"], run.run_id
        assert run.search.found == w["found"] and run.search.length == w["path_length"]
        assert {a.trajectory.label: a.verdicts[("rounding", True)].ok for a in run.approaches} == w["rounding_safety"]
        assert [(a.trajectory.approach, a.trajectory.driver) for a in run.approaches] == [
            OLD_LABELS[a] for a in w["rounding_safety"]]  # the pairs of formats 1/2's names are format 3's labels
        for key in ("exact_safety", "iterations"):
            if key in w:
                got = {a.trajectory.label: (a.verdicts[("exact", True)].ok if key == "exact_safety"
                                            else a.trajectory.iterations) for a in run.approaches}
                assert got == w[key], (run.run_id, key)
        assert uavlog.runs_equal(uavlog.read_run(path, run.run_id), run)
    assert uavlog.list_runs(path) == [w["run_id"] for w in want["runs"]]
    assert json.loads(json.dumps(uavlog.read_campaign(path), default=list)) == want["campaign"]
    from uavlog.campaign_runner import read_campaign_config

    archived = want["campaign"]["config"]["approaches"]
    pairs = tuple(OLD_LABELS[a] for a in archived) if fmt < 3 else tuple(tuple(p) for p in archived)
    assert read_campaign_config(path).approaches == pairs
    res = check_archive(path)
    assert res.ok and res.format_version == fmt and res.complete and res.runs_verified == len(want["runs"])
    assert res.truncated is None
    with open(path, "rb") as f:  # formats 1-3 keep their clock: 1970, 1 µs a step, 1000 s a run; later ones 2021
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    if fmt <= 3:
        assert max(times) < 3 * 10**12 and S.clock_of(fmt).ns(2, 7) == 2 * 10**12 + 7 * 10**3
    else:
        assert min(times) == S.CLOCK_EPOCH_NS and max(times) < S.clock_ns(len(want["runs"]), 0)
    assert bool(res.notes) == (fmt == 1) and (fmt != 1 or "format 1" in res.notes[0])


def _metadata_offsets(path: Path) -> list[int]:
    data = path.read_bytes()
    with open(path, "rb") as f:
        try:
            return [off for off, rec in RecordWalker(f, len(data), str(path), expand=False)
                    if isinstance(rec, Metadata) and rec.name == S.METADATA_RUN]
        except Short:
            raise AssertionError("walk the complete file") from None


def flip_run_id_and_cut(src: Path, dst: Path, run: int, cut_in: int) -> str:
    """A copy of ``src`` with one byte of run ``run``'s id flipped in its ``run`` record, cut in the middle
    of run ``cut_in``'s chunk (a killed writer): the issue's scenario. Returns the flipped run's id."""
    data = bytearray(src.read_bytes())
    metas = _metadata_offsets(src)
    rid = uavlog.list_runs(src)[run]
    at = data.index(rid.encode(), metas[run])
    data[at + len(rid) - 1] ^= 0x01  # stays ASCII: only a run-level check can tell
    dst.write_bytes(bytes(data[: (metas[cut_in - 1] + metas[cut_in]) // 2]))
    return rid


@pytest.mark.parametrize("archive", ["format 1", "format 2"])
def test_a_flipped_run_id_is_refused_not_dropped(tmp_path, tiny_archive, archive):
    """The issue: a flipped byte of a run id in its metadata made the reader drop that run without a word."""
    src = DATA / "campaign.mcap" if archive == "format 1" else tiny_archive
    q = tmp_path / "flipped.mcap"
    rid = flip_run_id_and_cut(src, q, run=1, cut_in=2)
    for read in (lambda: list(uavlog.read_runs(q)), lambda: list(iter_encoded_runs(q)),
                 lambda: uavlog.list_runs(q), lambda: verify_archive(q)):
        with pytest.raises(uavlog.CorruptArchive) as ei:
            read()
        e = ei.value
        assert e.run_id == rid and e.offset == _metadata_offsets(src)[1] and f"run {rid} (index 1)" in str(e)
        assert f"(byte {e.offset})" in str(e) and e.kind == ("metadata" if archive == "format 2" else "run")
    res = check_archive(q)
    assert [p.run_id for p in res.problems] == [rid] and res.runs_verified == 1 and res.truncated


def test_resume_copies_a_format1_archive_into_the_current_format(tmp_path):
    from planners.campaign_items import CampaignConfig
    from uavlog.campaign_runner import run_campaign

    src = DATA / "campaign.mcap"
    part = tmp_path / "part.mcap"
    metas = _metadata_offsets(src)
    part.write_bytes(src.read_bytes()[: (metas[1] + metas[2]) // 2])  # killed while writing run 2
    cfg = CampaignConfig.from_dict(json.loads((DATA / "campaign.expected.json").read_text())["campaign"]["config"])
    prog = run_campaign(cfg, part, workers=1, resume=True)
    assert prog.resumed == 2 and prog.done == 3
    res = check_archive(part)
    assert res.ok and res.format_version == S.FORMAT_VERSION and res.runs_verified == 3
    strip = lambda p: [(e.run_id, [(t, d) for t, _, d in e.messages if t != S.TOPIC_TIMING])  # noqa: E731
                       for e in iter_encoded_runs(p)]
    got, old = strip(part), strip(src)
    assert got[:2] == old[:2]  # the two copied runs byte for byte
    # the third is computed by this code (whose metrics may differ from the fixture's writer)
    from planners.campaign_items import compute_item, items
    from uavlog.archive import encode_run

    fresh = [encode_run(r) for r in compute_item(cfg, items(cfg)[2])]
    assert got[2:] == [(e.run_id, [(t, d) for t, _, d in e.messages if t != S.TOPIC_TIMING]) for e in fresh]


# ------------------------------------------------------------------------- seals and the writer
def test_a_seal_covers_the_name_every_key_and_every_value():
    md = lambda name, fields: Metadata(name=name, metadata=fields)  # noqa: E731
    sealed = seal("run", {"run_id": "a", "found": "true"})
    assert unseal("p", 9, md("run", sealed), 2) == {"run_id": "a", "found": "true"}
    assert seal("run", {"found": "true", "run_id": "a"}) == sealed  # canonical: field order does not matter
    for name, fields in (("ruo", sealed), ("run", {**sealed, "found": "false"}),
                         ("run", {k.replace("found", "fount"): v for k, v in sealed.items()}),
                         ("run", {**sealed, "extra": "1"}), ("run", {**sealed, "crc32": "00000000"})):
        with pytest.raises(uavlog.CorruptArchive, match="does not match its seal") as ei:
            unseal("p", 9, md(name, fields), 2)
        assert ei.value.kind == "metadata" and ei.value.offset == 9
    with pytest.raises(uavlog.CorruptArchive, match="no crc32 seal"):
        unseal("p", 9, md("run", {"run_id": "a"}), 2)
    assert unseal("p", 9, md("run", {"run_id": "a"}), 1) == {"run_id": "a"}  # format 1 had none


def test_the_writer_refuses_an_encoded_run_whose_messages_name_another_run(tmp_path):
    import dataclasses

    enc = encode_run(_tiny(1))
    with uavlog.ArchiveWriter(tmp_path / "w.mcap") as w:
        with pytest.raises(uavlog.ArchiveError, match="not all tagged with its run_id"):
            w.write_run(dataclasses.replace(enc, run_id="tiny-9"))
        w.write_run(enc)
    assert uavlog.list_runs(tmp_path / "w.mcap") == ["tiny-1"]


def test_a_damaged_summary_or_chunk_is_refused_by_the_indexed_readers(tiny_archive, tmp_path):
    data = tiny_archive.read_bytes()
    with open(tiny_archive, "rb") as f:
        tail = read_tail(f, len(data), str(tiny_archive))
    q = tmp_path / "s.mcap"
    d = bytearray(data)
    d[tail.summary_offset_start - 40] ^= 0x01  # inside the metadata index
    q.write_bytes(bytes(d))
    with pytest.raises(uavlog.CorruptArchive, match="summary CRC mismatch"):
        uavlog.list_runs(q)
    with pytest.raises(uavlog.CorruptArchive, match="summary CRC mismatch"):
        uavlog.read_run(q, "tiny-2")
    metas = _metadata_offsets(tiny_archive)
    d = bytearray(data)
    d[(metas[1] + metas[2]) // 2] ^= 0x01  # inside run 2's chunk
    q.write_bytes(bytes(d))
    assert uavlog.list_runs(q) == ["tiny-1", unreachable_run().run_id, "tiny-2"]  # the summary is whole
    assert uavlog.runs_equal(uavlog.read_run(q, "tiny-1"), uavlog.read_run(tiny_archive, "tiny-1"))
    with pytest.raises(uavlog.CorruptArchive) as ei:
        uavlog.read_run(q, "tiny-2")
    assert ei.value.run_id == "tiny-2" and ei.value.kind == "chunk"


def test_check_reports_every_problem_and_goes_on(tiny_archive, tmp_path):
    data = bytearray(tiny_archive.read_bytes())
    metas = _metadata_offsets(tiny_archive)
    data[(metas[0] + metas[1]) // 2] ^= 0x01  # run 1's chunk (run 0's holds the channel definitions)
    at = data.index(b"tiny-2", metas[2])
    data[at] ^= 0x01  # run 2's record: its run id
    q = tmp_path / "two.mcap"
    q.write_bytes(bytes(data))
    res = check_archive(q)
    assert [(p.kind, p.run_id) for p in res.problems] == [("chunk", None), ("metadata", "tiny-2"), ("data-crc", None)]
    assert res.run_ids == ["tiny-1"] and res.complete  # run 0 verified, and the walk went on past run 1
    assert all(f"(byte {p.offset})" in p.message for p in res.problems)
    assert "corrupt archive: run index 1: chunk: CRC mismatch" in res.problems[0].message
