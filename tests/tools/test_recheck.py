"""``uavplan recheck``: the fixture disagreements from an archive, --fail-on, the result archive, the audit."""

from __future__ import annotations

import csv
import io
import json

import pytest

import uavlog
from tests.planners.disagreements import FIXTURES
from tests.uavlog.test_recheck_lib import (clean_run, expected_disagreements, fixture_run, sha256, tampered,
                                           truncated_archive)
from tools.cli import main
from uavlog.recheck import read_recheck_archive


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    d = tmp_path_factory.mktemp("recheck-cli")
    fixtures = [fixture_run(n) for n in FIXTURES] + [clean_run("tie_on_cell_corner", 0)]
    fx = uavlog.write_runs(d / "fixtures.mcap", fixtures)
    clean = uavlog.write_runs(d / "clean.mcap", [clean_run(n, k) for k, n in enumerate(FIXTURES)])
    fp = uavlog.write_runs(d / "tampered.mcap", [tampered(clean_run("touch_between_samples", 9))])
    return {"fixtures": fx, "clean": clean, "tampered": fp, "runs": fixtures}


def test_recheck_cli_json_fail_on_audit_and_untouched_source(cli, archives, tmp_path):
    src = archives["fixtures"]
    before = sha256(src)
    res_path, audit = tmp_path / "r.mcap", tmp_path / "audit.rrd"
    r = cli("recheck", str(src), "--json", "--fail-on", "false-negatives", "--audit", str(audit),
            "--result", str(res_path))
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr and f"audit recording: {audit}" in r.stderr
    out = json.loads(r.stdout)
    got = {(d["run_id"], d["safety"]): d for d in out["disagreements"]}
    expected = expected_disagreements()
    assert set(got) == set(expected)
    for key, loc in expected.items():
        d = got[key]
        assert d["outcome"] == "false_negative" and d["clearance"] == 0.0
        assert d["intervals"][0][0] == loc["piece"] and abs(d["contacts"][0][0] - loc["point"][0]) < 1e-7
    assert out["false_negatives"] == 7 and out["false_positives"] == 0 and out["runs"] == 5
    assert out["source"]["sha256"] == before == sha256(src)  # the source archive is never modified
    back = read_recheck_archive(res_path)
    assert back["metadata"]["source_sha256"] == before and back["disagreements"] == out["disagreements"]
    assert audit.stat().st_size > 0


def test_fail_on_exit_codes(archives, capsys):
    fx, clean, fp = (str(archives[k]) for k in ("fixtures", "clean", "tampered"))
    cases = [(fx, None, 0), (fx, "false-negatives", 1), (fx, "false-positives", 0), (fx, "any", 1),
             (clean, "any", 0), (fp, "false-negatives", 0), (fp, "false-positives", 1), (fp, "any", 1)]
    for path, fail_on, code in cases:
        args = ["recheck", path, "--no-result"] + (["--fail-on", fail_on] if fail_on else [])
        assert main(args) == code, (path, fail_on)
    capsys.readouterr()
    assert main(["recheck", fp, "--no-result", "--json"]) == 0
    (d,) = json.loads(capsys.readouterr().out)["disagreements"]
    assert d["outcome"] == "false_positive" and d["safety"] is True and d["contacts"] == []


def test_text_and_csv_name_every_disagreement_and_its_location(archives, capsys):
    fx = str(archives["fixtures"])
    assert main(["recheck", fx, "--no-result"]) == 0
    text = capsys.readouterr().out
    assert "disagreements: 7 (7 false negatives, 0 false positives)" in text
    assert "fixture-touch_between_samples bezier4 buffer: false negative, clearance 0.0000" in text
    assert "piece 2 t=0.5000 between samples 76 and 77, at (7.5000, 0.5000) on cell (7,1)" in text
    assert "piece 0 t=0.5000 at sample 32, at (2.5000, 5.5000) on cell (3,5)" in text
    rows = {(r["approach"], r["buffer"]): r for r in (dict(zip(["approach", "buffer", "n", "both_pass", "both_fail",
                                                                "fn", "fp"], line.split()[:7]))
                                                      for line in text.splitlines()[2:6])}
    assert rows[("bezier4", "yes")]["fn"] == "3" and rows[("bezier1", "no")]["both_pass"] == "1"
    assert main(["recheck", fx, "--no-result", "--csv"]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(table) == 7 and {r["outcome"] for r in table} == {"false_negative"}
    assert json.loads(table[0]["contact_cells"]) == [[[7, 1]]]


def test_result_defaults_next_to_the_archive_and_never_over_it(archives, tmp_path, capsys):
    src = tmp_path / "a.mcap"
    src.write_bytes(archives["clean"].read_bytes())
    assert main(["recheck", str(src)]) == 0
    # one rule for derived names: X.mcap -> X.recheck.mcap (not X.mcap.recheck.mcap)
    assert read_recheck_archive(tmp_path / "a.recheck.mcap")["summary"]["runs"] == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mcap", "a.recheck.mcap"]
    capsys.readouterr()
    for opt in ("--result", "--audit"):
        assert main(["recheck", str(src), opt, str(src)]) == 2
        assert "must not be the source archive" in capsys.readouterr().err


def test_truncated_archive_exit_3_unless_failing(archives, tmp_path, capsys):
    cut = truncated_archive(archives["runs"], tmp_path / "cut.mcap", 2)
    before = sha256(cut)
    assert main(["recheck", str(cut), "--json"]) == 3
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["runs"] == 2 and "read 2 whole run(s)" in out["truncated"]
    assert [ln for ln in captured.err.splitlines() if ln.startswith("warning:")] == [f"warning: {out['truncated']}"]
    assert read_recheck_archive(cut.with_suffix(".recheck.mcap"))["summary"]["truncated"] == out["truncated"]
    assert sha256(cut) == before
    # failures found in the whole runs still fail the check
    assert main(["recheck", str(cut), "--no-result", "--fail-on", "false-negatives"]) == 1


def _say(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("fmt", [[], ["--json"], ["--csv"]], ids=["text", "json", "csv"])
def test_recheck_summary_prints_the_stored_result_as_the_recheck_printed_it(archives, tmp_path, capsys, fmt):
    src = tmp_path / "fx.mcap"
    src.write_bytes(archives["fixtures"].read_bytes())
    live = _say(["recheck", str(src), *fmt, "--fail-on", "false-negatives"], capsys)
    stored = _say(["recheck", str(src), "--summary", *fmt, "--fail-on", "false-negatives"], capsys)
    assert live[0] == stored[0] == 1 and live[1] == stored[1] and live[1].strip()
    assert "stored; made by today's validator" in stored[2] and "runs read" not in stored[2]  # nothing re-read
    cut = truncated_archive(archives["runs"], tmp_path / "cut.mcap", 2)
    live = _say(["recheck", str(cut)], capsys)
    stored = _say(["recheck", str(cut), "--summary"], capsys)
    assert live[0] == stored[0] == 3 and live[1] == stored[1]
    assert [ln for ln in live[2].splitlines() if ln.startswith("warning:")] == \
        [ln for ln in stored[2].splitlines() if ln.startswith("warning:")] != []


def test_recheck_summary_refuses_a_result_it_cannot_vouch_for(archives, tmp_path, capsys, monkeypatch):
    src = tmp_path / "fx.mcap"
    src.write_bytes(archives["fixtures"].read_bytes())
    other = tmp_path / "clean.mcap"
    other.write_bytes(archives["clean"].read_bytes())

    def refused(argv, *words):
        code, out, err = _say(argv, capsys)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        assert err.startswith("uavplan recheck: error: --summary") and all(w in err for w in words), err

    refused(["recheck", str(src), "--summary"], "no recheck result", "run `uavplan recheck")
    assert main(["recheck", str(other)]) == 0
    capsys.readouterr()
    # the result of another archive
    refused(["recheck", str(src), "--summary", "--result", str(tmp_path / "clean.recheck.mcap")], "another archive")
    assert main(["recheck", str(src)]) == 0
    capsys.readouterr()
    # the archive changed since it was re-checked
    src.write_bytes(archives["tampered"].read_bytes())
    refused(["recheck", str(src), "--summary"], "another archive")
    src.write_bytes(archives["fixtures"].read_bytes())
    assert _say(["recheck", str(src), "--summary"], capsys)[0] == 0
    # made by another validator: today's code differs from what made the result
    import uavlog.recheck as R

    real = R.validator_fingerprint()
    monkeypatch.setattr(R, "validator_fingerprint", lambda: "0" * 16)
    refused(["recheck", str(src), "--summary"], "made by another validator", real)
    monkeypatch.setattr(R, "validator_fingerprint", lambda: real)
    # a damaged result file
    res = tmp_path / "fx.recheck.mcap"
    data = bytearray(res.read_bytes())
    data[len(data) // 3] ^= 0x04
    res.write_bytes(bytes(data))
    refused(["recheck", str(src), "--summary"], "corrupt")
    refused(["recheck", str(src), "--summary", "--no-result"], "not with --no-result")
