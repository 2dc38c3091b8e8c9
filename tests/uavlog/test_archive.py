"""MCAP archives: self-description, message counts, lossless round trip, determinism, campaigns."""

from __future__ import annotations

import json
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

import uavlog
from uavlog import schema as S
from uavlog.archive import run_messages

from .conftest import fixed_run, random_run, unreachable_run


def write(path: Path, *runs, campaign=None) -> Path:
    with uavlog.ArchiveWriter(path, campaign=campaign) as w:
        for r in runs:
            w.write_run(r)
    return path


def expected_counts(run) -> Counter:
    n_trace = 0
    if run.search.trace is not None:
        n_trace = max(1, -(-len(run.search.trace) // S.TRACE_EVENTS_PER_MESSAGE))
    n_app = len(run.approaches)
    # format 6: one /samples set per distinct sample array among the verdicts' points (bit for bit)
    n_samples = len({v.points.tobytes() for a in run.approaches for v in a.verdicts.values()})
    return Counter({
        S.TOPIC_SAMPLES: n_samples,
        S.TOPIC_CONFIG: 1, S.TOPIC_ENVIRONMENT: 1, S.TOPIC_SEARCH_RESULT: 1, S.TOPIC_SEARCH_TRACE: n_trace,
        S.TOPIC_TRAJECTORY: n_app, S.TOPIC_METRICS: n_app,
        S.TOPIC_VERDICT: sum(len(a.verdicts) for a in run.approaches), S.TOPIC_TIMING: 1, S.TOPIC_END: 1,
    }) - Counter()  # drop zero counts


def test_every_channel_has_a_registered_versioned_json_schema(tmp_path, run50):
    p = write(tmp_path / "a.mcap", run50)
    with open(p, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        assert {c.topic for c in summary.channels.values()} == set(S.TOPICS)
        for ch in summary.channels.values():
            assert ch.schema_id != 0, ch.topic
            sc = summary.schemas[ch.schema_id]
            assert sc.name == S.schema_name(ch.topic) and sc.name.endswith(
                ".v2" if ch.topic in (S.TOPIC_TRAJECTORY, S.TOPIC_VERDICT) else ".v1")
            assert sc.encoding == "jsonschema" and ch.message_encoding == "json"
            doc = json.loads(sc.data)
            assert doc["$schema"].startswith("https://json-schema.org/") and "run_id" in doc["required"]
        header = reader.get_header()
        assert header.library.startswith("uavlog/format-6") and S.FORMAT_VERSION == 6
        assert {ch.metadata["format_version"] for ch in summary.channels.values()} == {"6"}
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        metas = list(reader.iter_metadata())
    assert [m.name for m in metas] == ["run"]
    md = metas[0].metadata
    assert md["run_id"] == run50.run_id and md["algorithm"] == "phi_star"
    assert json.loads(md["versions"]) == run50.versions and "mcap" in run50.versions
    assert json.loads(md["environment"])["altitude"] == run50.env.altitude
    assert md["format_version"] == str(S.FORMAT_VERSION) and md["run_index"] == "0"
    assert md["message_count"] == str(sum(expected_counts(run50).values()))
    assert set(md) >= {"messages_crc32", "crc32"}


def test_message_counts_per_topic_and_clock(tmp_path, run50):
    p = write(tmp_path / "a.mcap", run50)
    counts, times = Counter(), {}
    with open(p, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            counts[ch.topic] += 1
            body = json.loads(msg.data)
            assert next(iter(body)) == "run_id" and body["run_id"] == run50.run_id
            assert msg.log_time == msg.publish_time
            times.setdefault(ch.topic, []).append(msg.log_time)
    assert counts == expected_counts(run50)
    lay = uavlog.step_layout(run50)
    assert times[S.TOPIC_CONFIG] == [S.clock_ns(0, 0)] == [S.CLOCK_EPOCH_NS]
    assert times[S.TOPIC_SEARCH_RESULT] == [S.clock_ns(0, lay.found_step)]
    assert times[S.TOPIC_TRAJECTORY] == [S.clock_ns(0, a.final) for a in lay.approaches]
    assert times[S.TOPIC_END] == [S.clock_ns(0, lay.last_step)]


def test_round_trip_is_exact(tmp_path, run50):
    p = write(tmp_path / "a.mcap", run50)
    (back,) = list(uavlog.read_runs(p))
    assert uavlog.run_differences(run50, back) == []
    # the records' own equality agrees where they define one
    assert back.env == run50.env and back.search == run50.search
    for a, b in zip(run50.approaches, back.approaches):
        assert a.trajectory == b.trajectory
    assert uavlog.runs_equal(uavlog.read_run(p, run50.run_id), run50)


def test_equality_helper_fails_on_a_changed_run(tmp_path, run50):
    p = write(tmp_path / "a.mcap", run50)
    (back,) = uavlog.read_runs(p)
    arr = back.approaches[0].verdicts[("exact", True)].points.copy()
    arr[0, 0] = arr[0, 0] + 1e-12
    import dataclasses

    v2 = dataclasses.replace(back.approaches[0].verdicts[("exact", True)], points=arr)
    changed = dict(back.approaches[0].verdicts)
    changed[("exact", True)] = v2
    rec = dataclasses.replace(back.approaches[0], verdicts=changed)
    other = dataclasses.replace(back, approaches=(rec,) + back.approaches[1:])
    diffs = uavlog.run_differences(run50, other)
    assert len(diffs) == 1 and "verdicts" in diffs[0] and "points" in diffs[0]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(
    n=st.sampled_from([12, 20, 33]),
    seed=st.integers(0, 10_000),
    algorithm=st.sampled_from(["a_star", "basic_theta_star", "lazy_theta_star", "phi_star"]),
    trace=st.booleans(),
    risk=st.sampled_from(["node", "segment"]),
)
def test_property_round_trip_over_seeds_sizes_algorithms(tmp_path, n, seed, algorithm, trace, risk):
    run = random_run(n, seed, algorithm, trace, risk)
    p = write(tmp_path / f"p{n}-{seed}-{algorithm}-{trace}-{risk}.mcap", run)
    (back,) = list(uavlog.read_runs(p))
    assert uavlog.run_differences(run, back) == []


def test_unfound_and_untraced_runs_round_trip(tmp_path):
    lost = unreachable_run()
    assert not lost.search.found and lost.approaches == ()
    plain = fixed_run(30, 5, "lazy_theta_star", False)
    assert plain.search.trace is None
    p = write(tmp_path / "b.mcap", lost, plain)
    back = list(uavlog.read_runs(p))
    assert [uavlog.run_differences(a, b) for a, b in zip((lost, plain), back)] == [[], []]


def payloads(path: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with open(path, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append((msg.log_time, msg.sequence, msg.data))
    return out


def test_same_seed_gives_identical_messages_except_wall_clock(tmp_path):
    # Two independent recordings of the same seed (fresh make_run calls, not a cached run).
    from planners.grid import Environment
    from planners.run import make_run

    def once(name):
        env = Environment.random(40, 21, keep_clear=((5, 5), (35, 35)))
        return write(tmp_path / name, make_run(env, (5, 5), (35, 35), config={"seed": 21}))

    a, b = payloads(once("a.mcap")), payloads(once("b.mcap"))
    assert a.keys() == b.keys() == set(S.TOPICS)
    for topic in S.TOPICS:
        if topic != S.TOPIC_TIMING:
            assert a[topic] == b[topic], topic
    # the wall clock lives in /run/timing only
    assert "runtime_s" not in a[S.TOPIC_SEARCH_RESULT][0][2].decode()


def test_campaign_archive_lists_and_reads_runs_one_at_a_time(tmp_path):
    runs = [fixed_run(30, s) for s in (1, 2, 4)]
    p = write(tmp_path / "c.mcap", *runs, campaign={"name": "demo", "seeds": [1, 2, 4], "when": None})
    assert uavlog.list_runs(p) == [r.run_id for r in runs]
    assert uavlog.read_campaign(p) == {"name": "demo", "seeds": [1, 2, 4], "when": None}
    middle = uavlog.read_run(p, runs[1].run_id)
    assert uavlog.runs_equal(middle, runs[1])
    with pytest.raises(uavlog.RunNotFound, match="nope"):
        uavlog.read_run(p, "nope")
    # each run's messages sit in their own time window and are tagged with its id
    with open(p, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            idx = S.CLOCK.position(msg.log_time)[0]
            assert json.loads(msg.data)["run_id"] == runs[idx].run_id
    back = list(uavlog.read_runs(p))
    assert all(uavlog.runs_equal(a, b) for a, b in zip(runs, back)) and len(back) == 3


def test_unarchivable_config_is_refused_before_writing(tmp_path, run50):
    import dataclasses

    bad = dataclasses.replace(run50, config={"oops": {1, 2}})
    p = tmp_path / "d.mcap"
    with uavlog.ArchiveWriter(p) as w:
        w.write_run(run50)
        with pytest.raises(uavlog.ArchiveError, match="cannot archive"):
            w.write_run(bad)
        w.write_run(run50)
    assert uavlog.list_runs(p) == [run50.run_id, run50.run_id]
    assert len(list(uavlog.read_runs(p))) == 2


def test_every_message_is_encodable_as_listed(run50):
    msgs = run_messages(run50)
    assert [t for t, _, _ in msgs][-1] == S.TOPIC_END
    steps = [s for _, s, _ in msgs]
    assert steps == sorted(steps), "messages are written in step order"


@pytest.mark.skipif(shutil.which("rerun") is None, reason="the rerun CLI (from rerun-sdk) is not on PATH")
def test_rerun_mcap_info_accepts_the_archive(tmp_path):
    p = write(tmp_path / "e.mcap", fixed_run(30, 1), fixed_run(30, 2))
    for cmd in (["rerun", "mcap", "info", str(p)], ["rerun", "mcap", "check", str(p)]):
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        for topic in S.TOPICS:
            assert topic in out.stdout
    info = subprocess.run(["rerun", "mcap", "info", str(p)], capture_output=True, text=True, timeout=60).stdout
    assert "uavplan.Trajectory.v2" in info and "jsonschema / json" in info and "zstd" in info


def test_long_traces_are_split_into_parts(tmp_path, run50, monkeypatch):
    monkeypatch.setattr(S, "TRACE_EVENTS_PER_MESSAGE", 100)
    p = write(tmp_path / "parts.mcap", run50)
    with open(p, "rb") as f:
        parts = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=[S.TOPIC_SEARCH_TRACE])]
    n = len(run50.search.trace)
    assert len(parts) == -(-n // 100) > 1 and sum(x["n_events"] for x in parts) == n
    assert [x["first_event"] for x in parts] == list(range(0, n, 100))
    assert uavlog.runs_equal(next(uavlog.read_runs(p)), run50)
