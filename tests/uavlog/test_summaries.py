"""Per-run summaries (archive format 5): the fast path answers as the slow path does, damage and lies are caught."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import ChunkIndex, Metadata, MetadataIndex

import uavlog
import uavlog.archive as archive_mod
from planners.campaign_items import CampaignConfig
from uavlog import schema as S
from uavlog.archive import read_run_facts, read_runs
from uavlog.campaign_runner import run_campaign
from uavlog.diff import approach_table, diff_archives
from uavlog.integrity import check_archive
from uavlog.mcapfile import Malformed, _parse_exact
from uavlog.report import campaign_report
from uavlog.summaries import RunFacts, parse_summary, run_facts, summary_text
from tests.uavlog.conftest import fixed_run, unreachable_run
from tools.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"


def _json(obj) -> str:
    return json.dumps(obj, sort_keys=True, allow_nan=True)


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    """Two campaigns on the same environments (two risk weights), two sizes and two algorithms,
    and a written archive that also holds a run without a path."""
    d = tmp_path_factory.mktemp("summaries")
    common = dict(seed=5, sizes=(12, 16), envs=4, algorithms=("phi_star", "a_star"),
                  approaches=("bezier1", "bezier4", "adaptive_corner_exact"))
    a, b = d / "a.mcap", d / "b.mcap"
    run_campaign(CampaignConfig(**common), a, workers=1)
    run_campaign(CampaignConfig(**common, weights=(0.6, 1.0, 6.0)), b, workers=1)  # paths (and verdicts) change
    mixed = uavlog.write_runs(d / "mixed.mcap", [fixed_run(20, 1, "a_star", False), unreachable_run(),
                                                 fixed_run(20, 2, "phi_star", False)])
    return d, a, b, mixed


def test_the_fast_path_reads_every_run_and_aggregates_as_the_slow_path(campaigns):
    _, a, b, mixed = campaigns
    for path in (a, b, mixed):
        facts = read_run_facts(path)
        runs = list(read_runs(path))
        assert facts is not None and [f.run_id for f in facts] == [r.run_id for r in runs]
        assert facts == [run_facts(r) for r in runs]  # field by field, rows included
        assert _json(campaign_report(facts)) == _json(campaign_report(runs))
        for by_group in (False, True):
            assert _json(approach_table(facts, by_group=by_group)) == _json(approach_table(runs, by_group=by_group))
    assert any(not f.found for f in read_run_facts(mixed))
    fast = diff_archives(read_run_facts(a), read_run_facts(b)).to_dict()
    slow = diff_archives(read_runs(a), read_runs(b)).to_dict()
    assert fast["matched_runs"] == 16 and fast["flips"] and _json(fast) == _json(slow)  # the weights change some verdicts


def test_a_summary_round_trips_non_finite_numbers_exactly():
    rows = ({"run_id": "r", "group": "g", "algorithm": "a_star", "risk": "node", "approach": "bezier1",
             "length": 3.0000000000000004, "max_curvature": math.inf, "heading_change": -0.0,
             "max_deviation": math.nan, "clearance_safety": -math.inf, "clearance": 0.1, "iterations": 3,
             "converged": None, "rounding_safety": True, "rounding": False, "exact_safety": True, "exact": False},)
    f = RunFacts("r", "g", "a_star", "node", True, False, 12, math.nan, "k", rows)
    back = parse_summary("r", summary_text(f))
    assert summary_text(back) == summary_text(f)
    row = back.rows[0]
    assert row["length"] == 3.0000000000000004 and row["max_curvature"] == math.inf and math.isnan(row["max_deviation"])
    assert math.copysign(1, row["heading_change"]) == -1 and row["clearance_safety"] == -math.inf
    assert list(row) == list(rows[0]) and row["converged"] is None and math.isnan(back.length)


def test_tools_give_the_same_output_either_way(campaigns, tmp_path, capsys):
    _, a, b, _ = campaigns
    outs = []
    for flag in ([], ["--no-summaries"]):
        assert main(["report", str(a), "--json", "--out", str(tmp_path / f"r{len(outs)}"), *flag]) == 0
        rep = capsys.readouterr().out
        assert main(["report", str(a), "--out", str(tmp_path / f"m{len(outs)}"), *flag]) == 0
        md = capsys.readouterr().out
        assert main(["diff", str(a), "--by-group", *flag]) == 0
        table = capsys.readouterr().out
        assert main(["diff", str(a), str(b), *flag]) == 0
        ab = capsys.readouterr().out
        outs.append((rep, md, table, ab))
    assert outs[0] == outs[1]
    assert (tmp_path / "r0" / "report.md").read_bytes() == (tmp_path / "r1" / "report.md").read_bytes()


def test_old_formats_take_the_slow_path_and_still_report(tmp_path, capsys):
    for fmt in ("format1", "format2", "format3"):
        src = DATA / fmt / "campaign.mcap"
        assert read_run_facts(src) is None  # no summaries before format 5
        assert main(["report", str(src), "--json", "--out", str(tmp_path / fmt)]) == 0
        rep = json.loads(capsys.readouterr().out)
        assert rep["runs"] == len(uavlog.list_runs(src)) == 3
        assert _json(rep["groups"]) == _json(json.loads(json.dumps(campaign_report(read_runs(src))["groups"])))


def test_a_truncated_archive_takes_the_slow_path(campaigns, tmp_path):
    _, a, _, _ = campaigns
    data = a.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert read_run_facts(cut) is None


def _summary_span(path: Path, run: int) -> tuple[int, int]:
    """Byte range of run ``run``'s summary field value in the file."""
    data = path.read_bytes()
    rid = uavlog.list_runs(path)[run]
    meta = [f for f in read_run_facts(path) if f.run_id == rid][0]
    text = summary_text(meta).encode()
    at = data.index(text)
    assert data.count(text) == 1
    return at, at + len(text)


@pytest.mark.parametrize("where", ["a verdict", "a digit"])
def test_a_flipped_byte_in_a_summary_is_refused_by_check_and_the_tools(campaigns, tmp_path, capsys, where):
    _, a, _, _ = campaigns
    lo, hi = _summary_span(a, 3)
    data = bytearray(a.read_bytes())
    text = bytes(data[lo:hi])
    at = lo + (text.index(b"true") if where == "a verdict" else next(i for i, c in enumerate(text) if 49 <= c <= 56))
    data[at] ^= 0x01 if where == "a digit" else 0x20  # true -> True (not JSON), or one digit off by one
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    res = check_archive(bad)
    rid = uavlog.list_runs(a)[3]
    assert not res.ok and any(p.run_id == rid and "seal" in p.message for p in res.problems)
    for cmd in (["report", str(bad), "--out", str(tmp_path / "rep")], ["diff", str(bad)], ["diff", str(a), str(bad)]):
        assert main(cmd) == 2
        out, err = capsys.readouterr()
        assert out == "" and f"{bad}: corrupt archive: " in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "rep").exists()


def test_a_summary_that_disagrees_with_its_run_is_caught_by_check(campaigns, tmp_path, monkeypatch, capsys):
    """A writer that lies (sealed correctly): report answers from the summary, check finds the lie."""
    _, a, _, _ = campaigns
    runs = list(read_runs(a))
    victim = next(r for r in runs if r.search.found)
    honest = archive_mod.summary_text

    def lying(run):
        text = honest(run)
        if run.run_id != victim.run_id:
            return text
        d = json.loads(text)
        d["approaches"][0][9] = not d["approaches"][0][9]  # the first approach's rounding_safety verdict flipped
        return json.dumps(d, separators=(",", ":"))

    monkeypatch.setattr(archive_mod, "summary_text", lying)
    liar = uavlog.write_runs(tmp_path / "liar.mcap", runs)
    monkeypatch.setattr(archive_mod, "summary_text", honest)
    # the seal and every CRC hold: the readers take the file, and the fast path reads the lie
    assert [r.run_id for r in read_runs(liar)] == [r.run_id for r in runs]
    fast = campaign_report(read_run_facts(liar))
    assert _json(fast) != _json(campaign_report(runs))
    # so the tools read the summaries by default, and --no-summaries the runs (the slow path's answer is the truth)
    said = {}
    for flag in ([], ["--no-summaries"]):
        assert main(["report", str(liar), "--json", "--out", str(tmp_path / f"rep{len(said)}"), *flag]) == 0
        rep = capsys.readouterr().out
        assert main(["diff", str(liar), "--json", *flag]) == 0
        said[bool(flag)] = (json.loads(rep)["groups"], json.loads(capsys.readouterr().out))
    truth = json.loads(json.dumps(campaign_report(runs)["groups"]))
    assert said[True][0] == truth != said[False][0] and said[True][1] != said[False][1]
    res = check_archive(liar)
    assert [(p.kind, p.run_id) for p in res.problems] == [("summary", victim.run_id)]
    assert f"approach {victim.approaches[0].trajectory.label!r}" in res.problems[0].message
    assert main(["check", str(liar)]) == 2
    assert "disagrees with its run" in capsys.readouterr().out
    assert check_archive(a).ok


def test_check_requires_a_summary_of_every_plan_run_of_format_5(campaigns, tmp_path, monkeypatch):
    _, a, _, _ = campaigns
    runs = list(read_runs(a))[:2]
    real = archive_mod._run_metadata

    def without(run):
        meta = real(run)
        if run.run_id == runs[1].run_id:
            del meta["summary"]
        return meta

    monkeypatch.setattr(archive_mod, "_run_metadata", without)
    p = uavlog.write_runs(tmp_path / "half.mcap", runs)
    monkeypatch.setattr(archive_mod, "_run_metadata", real)
    res = check_archive(p)
    assert [(p.kind, p.run_id) for p in res.problems] == [("summary", runs[1].run_id)]
    assert read_run_facts(p) is None  # not every run has one: the slow path


def test_resuming_an_older_archive_gives_its_runs_summaries(tmp_path):
    src = DATA / "format3" / "campaign.mcap"
    cfg = CampaignConfig.from_dict(uavlog.read_campaign(src)["config"])
    dst = tmp_path / "resumed.mcap"
    data = src.read_bytes()
    offs = [off for off, _ in archive_mod._summary(str(src)).runs]
    dst.write_bytes(data[: offs[1] + 1 + (offs[2] - offs[1]) // 2])  # runs 0 and 1 whole, cut inside run 2
    run_campaign(cfg, dst, workers=1, resume=True)
    res = check_archive(dst)
    assert res.ok and res.format_version == S.FORMAT_VERSION and res.runs_verified == 3
    facts = read_run_facts(dst)
    assert facts == [run_facts(r) for r in read_runs(dst)]
    assert [f.run_id for f in facts] == uavlog.list_runs(src)


def _stream_parse(opcode: int, body: bytes):
    """The mcap package's own parser (what _parse_exact did before it parsed these records directly)."""
    from mcap.data_stream import RecordBuilder

    from uavlog.mcapfile import _Exact, _Incomplete

    cls = {Opcode.METADATA: Metadata, Opcode.METADATA_INDEX: MetadataIndex, Opcode.CHUNK_INDEX: ChunkIndex}[opcode]
    try:
        stream = ReadDataStream(_Exact(body))
        rec = cls.read(stream)
    except (_Incomplete, UnicodeDecodeError, ValueError, Exception):
        return None
    if stream.count != len(body):
        return None
    out = RecordBuilder()
    rec.write(out)
    return rec if out.end()[9:] == body else None


def test_direct_record_parsers_agree_with_the_stream_parser(campaigns):
    """On every Metadata, MetadataIndex and ChunkIndex body of an archive, and on 3000 damaged ones (seeded)."""
    _, a, _, _ = campaigns
    data = a.read_bytes()
    bodies = []
    pos = 8
    while pos + 9 <= len(data):
        op, n = int(data[pos]), int.from_bytes(data[pos + 1:pos + 9], "little")
        if op in (Opcode.METADATA, Opcode.METADATA_INDEX, Opcode.CHUNK_INDEX):
            bodies.append((op, data[pos + 9:pos + 9 + n]))
        if op == Opcode.FOOTER:
            break
        pos += 9 + n
    assert {op for op, _ in bodies} == {Opcode.METADATA, Opcode.METADATA_INDEX, Opcode.CHUNK_INDEX}
    rng = random.Random(20240611)
    cases = list(bodies)
    for _ in range(3000):
        op, body = rng.choice(bodies)
        b = bytearray(body)
        kind = rng.randrange(3)
        if kind == 0 and b:
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        elif kind == 1:
            del b[rng.randrange(len(b) + 1):]
        else:
            i = rng.randrange(min(len(b), 24) + 1)  # a length field: near the start
            b[i:i + 1] = bytes([rng.randrange(256)])
        cases.append((op, bytes(b)))
    refused = 0
    for op, body in cases:
        want = _stream_parse(op, body)
        try:
            got = _parse_exact(op, body)
        except Malformed:
            got = None
        refused += got is None
        assert got == want, (op, body[:40])
    assert 100 < refused < len(cases) - len(bodies)  # both outcomes were exercised


def test_checks_light_decode_gives_the_facts_of_the_rebuilt_run(campaigns, tmp_path):
    """check compares summaries with RunBuilder.facts_view (no Trajectory, no arrays but the raster):
    it must give exactly the facts of the fully rebuilt run, traced and view-layer runs included."""
    from uavlog.integrity import ArchiveWalk, Msg, RunVerified, open_archive
    from uavlog.runbuild import RunBuilder, message_body

    _, a, b, mixed = campaigns
    extra = uavlog.write_runs(tmp_path / "traced.mcap", [fixed_run(20, 3, "phi_star", True), unreachable_run()],
                              view=True)
    seen = 0
    for path in (a, b, mixed, extra):
        full = {r.run_id: run_facts(r) for r in read_runs(path)}
        f, size = open_archive(str(path))
        with f:
            builder = None
            for ev in ArchiveWalk(str(path), f, size):
                if isinstance(ev, Msg):
                    if builder is None:
                        builder = RunBuilder(str(path), ev.run_id, ev.run_index)
                    if not ev.topic.startswith("/view/"):
                        builder.add(ev.topic, message_body(str(path), ev.run_id, ev.topic, ev.offset, ev.data))
                elif isinstance(ev, RunVerified):
                    assert run_facts(builder.facts_view()) == full[ev.run_id]
                    seen += 1
                    builder = None
    assert seen == 16 + 16 + 3 + 2
