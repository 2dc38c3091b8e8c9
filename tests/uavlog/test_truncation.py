"""Damaged input: truncated archives keep their whole runs; garbage gets a clear ArchiveError, never a hang."""

from __future__ import annotations

import io
import json
import os
import warnings

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

import uavlog
from uavlog import schema as S

from .conftest import fixed_run


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A 3-run archive and the byte offsets at which each run is whole on disk."""
    runs = [fixed_run(30, s) for s in (1, 2, 4)]
    p = tmp_path_factory.mktemp("trunc") / "c.mcap"
    ends = []
    with uavlog.ArchiveWriter(p) as w:
        for r in runs:
            w.write_run(r)
            ends.append(os.path.getsize(p))  # the run's chunk and metadata are flushed
    return p, runs, ends


def cut(src, dst, n):
    dst.write_bytes(src.read_bytes()[:n])
    return dst


def whole_before(ends, n):
    return sum(1 for e in ends if e <= n)


def test_cut_offsets_yield_every_whole_run_then_raise(campaign, tmp_path, deadline):
    p, runs, ends = campaign
    size = os.path.getsize(p)
    offsets = sorted({9, 40, 200, ends[0] - 1, ends[0], ends[0] + 7, (ends[0] + ends[1]) // 2, ends[1],
                      ends[2] - 3, ends[2], size - 1})
    for n in offsets:
        q = cut(p, tmp_path / f"cut{n}.mcap", n)
        got = []
        with pytest.raises(uavlog.TruncatedArchive) as ei:
            for r in uavlog.read_runs(q):
                got.append(r)
        k = len(got)
        # Every run whose chunk is fully on disk is yielded; the metadata after it may be cut.
        assert whole_before(ends, n) <= k <= whole_before(ends, n) + 1, n
        assert all(uavlog.runs_equal(a, b) for a, b in zip(runs, got))
        e = ei.value
        assert isinstance(e, uavlog.ArchiveError)
        assert e.runs_read == k and e.size == n and e.lost_run_index == k and 0 <= e.lost_bytes <= n
        msg = str(e)
        assert "truncated" in msg and str(q) in msg and f"read {k} whole run" in msg
        if k:
            assert e.last_run_id == runs[k - 1].run_id and runs[k - 1].run_id in msg
        assert e.run_ids == [r.run_id for r in runs[:k]]
        if n > ends[2]:  # only the summary section is cut: nothing lost but the index
            assert k == 3 and e.lost_run_id is None and "no run" in msg


def test_warn_mode_stops_quietly_with_a_warning(campaign, tmp_path, deadline):
    p, runs, ends = campaign
    q = cut(p, tmp_path / "w.mcap", (ends[1] + ends[2]) // 2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = list(uavlog.read_runs(q, on_truncated="warn"))
    assert len(got) == 2
    (w,) = [c for c in caught if issubclass(c.category, uavlog.TruncatedArchiveWarning)]
    assert isinstance(w.message.error, uavlog.TruncatedArchive) and w.message.error.runs_read == 2
    assert "index 2" in str(w.message)


def test_list_and_read_one_run_of_a_truncated_archive(campaign, tmp_path, deadline):
    p, runs, ends = campaign
    q = cut(p, tmp_path / "l.mcap", ends[1] + 10)
    with pytest.raises(uavlog.TruncatedArchive) as ei:
        uavlog.list_runs(q)
    assert ei.value.run_ids == [runs[0].run_id, runs[1].run_id]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert uavlog.list_runs(q, on_truncated="warn") == [runs[0].run_id, runs[1].run_id]
    assert uavlog.runs_equal(uavlog.read_run(q, runs[1].run_id), runs[1])
    with pytest.raises(uavlog.TruncatedArchive):
        uavlog.read_run(q, runs[2].run_id)


def test_killed_writer_mid_run_names_the_lost_run(tmp_path, deadline):
    """A run bigger than one chunk leaves its first chunks behind when the writer dies."""
    big = fixed_run(30, 1)
    p = tmp_path / "k.mcap"
    w = uavlog.ArchiveWriter(p, chunk_size=4096)
    w.write_run(fixed_run(30, 2))
    first = os.path.getsize(p)
    w.write_run(big)
    w._file.close()  # killed: no summary, no footer
    data = p.read_bytes()
    q = cut(p, tmp_path / "k2.mcap", first + (len(data) - first) // 2)
    with pytest.raises(uavlog.TruncatedArchive) as ei:
        list(uavlog.read_runs(q))
    e = ei.value
    assert e.runs_read == 1 and e.lost_run_id == big.run_id and big.run_id in str(e)


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", "empty file"),
        (b"\x89MCA", "too short"),
        (b"\x89MCAX", "bad magic"),
        (b"hello, this is not an MCAP file at all", "bad magic"),
        (bytes(range(256)) * 20, "bad magic"),
        (b"\x89MCAP0\r\n" + b"\xff" * 64, "corrupt|truncated"),
    ],
)
def test_garbage_gets_a_clear_archive_error(tmp_path, content, match, deadline):
    p = tmp_path / "g.mcap"
    p.write_bytes(content)
    for call in (lambda: list(uavlog.read_runs(p)), lambda: uavlog.list_runs(p), lambda: uavlog.read_run(p, "x")):
        with pytest.raises(uavlog.ArchiveError, match=match):
            call()


def test_missing_file_is_an_archive_error(tmp_path):
    with pytest.raises(uavlog.ArchiveError, match="cannot open"):
        list(uavlog.read_runs(tmp_path / "nope.mcap"))


def test_flipped_byte_in_a_chunk_is_detected(campaign, tmp_path, deadline):
    p, runs, ends = campaign
    data = bytearray(p.read_bytes())
    data[ends[0] + 200] ^= 0xFF  # inside the second run's chunk
    q = tmp_path / "flip.mcap"
    q.write_bytes(bytes(data))
    got = []
    with pytest.raises(uavlog.ArchiveError):
        for r in uavlog.read_runs(q):
            got.append(r)
    assert len(got) <= 1


def _foreign(path, schema_name, topic="/chatter", encoding="jsonschema"):
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(schema_name, encoding, b"{}")
        ch = w.register_channel(topic, "json", sid)
        w.add_message(ch, log_time=0, data=json.dumps({"run_id": "r"}).encode(), publish_time=0)
        w.finish()
    return path


def test_foreign_mcap_is_not_a_uavplan_archive(tmp_path, deadline):
    p = _foreign(tmp_path / "f.mcap", "std_msgs/String", encoding="ros2msg")
    with pytest.raises(uavlog.ArchiveError, match="not a uavplan archive"):
        list(uavlog.read_runs(p))
    with pytest.raises(uavlog.ArchiveError, match="not a uavplan archive"):
        uavlog.list_runs(p)


def test_unknown_schema_version_is_refused(tmp_path, deadline):
    p = _foreign(tmp_path / "v.mcap", "uavplan.Trajectory.v99", topic=S.TOPIC_TRAJECTORY)
    with pytest.raises(uavlog.ArchiveError, match="version 99"):
        list(uavlog.read_runs(p))


def test_plain_mcap_reader_still_reads_a_truncated_archive(campaign, tmp_path):
    """Other tools can recover the whole chunks too (no custom framing)."""
    p, runs, ends = campaign
    q = cut(p, tmp_path / "m.mcap", ends[1] + 5)
    from mcap.stream_reader import StreamReader

    topics = []
    with pytest.raises(Exception):
        for rec in StreamReader(io.BytesIO(q.read_bytes())).records:
            if type(rec).__name__ == "Message":
                topics.append(rec.channel_id)
    assert len(topics) >= 2 * (len(S.TOPICS) - 1)
    with open(q, "rb") as f:
        assert make_reader(f) is not None


def test_one_run_is_read_without_touching_the_others(campaign, tmp_path, deadline):
    """Damage run 0's chunk: listing and reading run 2 by id still work (summary + time window)."""
    p, runs, ends = campaign
    data = bytearray(p.read_bytes())
    data[ends[0] // 2] ^= 0xFF
    q = tmp_path / "sel.mcap"
    q.write_bytes(bytes(data))
    assert uavlog.list_runs(q) == [r.run_id for r in runs]
    assert uavlog.runs_equal(uavlog.read_run(q, runs[2].run_id), runs[2])
    with pytest.raises(uavlog.ArchiveError):
        list(uavlog.read_runs(q))


@pytest.mark.parametrize("where", ["messages", "metadata", "summary"])
def test_an_interrupted_writer_leaves_a_truncated_archive_not_a_corrupt_one(tmp_path, campaign, monkeypatch, where):
    """Ctrl-C inside write_run (or inside close's summary) cuts the file back to the last whole run.

    Before, the interrupted run's partial chunk was followed by the summary, and every reader
    (and campaign --resume) refused the file as corrupt.
    """
    from uavlog.archive import ArchiveWriter

    _, runs, ends = campaign
    p = tmp_path / "i.mcap"
    w = ArchiveWriter(p)
    w.write_run(runs[0])
    w.write_run(runs[1])

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    target = {"messages": "add_message", "metadata": "add_metadata", "summary": "finish"}[where]
    if where == "messages":  # half of the run's messages are out when the interrupt comes
        real, calls = w._writer.add_message, []

        def half(*a, **k):
            calls.append(1)
            if len(calls) > 20:
                raise KeyboardInterrupt
            return real(*a, **k)
        monkeypatch.setattr(w._writer, target, half)
    else:
        monkeypatch.setattr(w._writer, target, interrupt)
    with pytest.raises(KeyboardInterrupt):
        if where == "summary":
            w.write_run(runs[2])
            w.close()
        else:
            w.write_run(runs[2])
    w.close()
    kept = 3 if where == "summary" else 2
    assert os.path.getsize(p) == ends[kept - 1]  # exactly the bytes of the whole runs
    res = uavlog.check_archive(p)
    assert res.problems == [] and res.runs_verified == kept and not res.complete
    with pytest.raises(uavlog.TruncatedArchive):
        got = []
        for r in uavlog.read_runs(p):
            got.append(r)
    assert [r.run_id for r in got] == [r.run_id for r in runs[:kept]]


@pytest.mark.parametrize("where", ["messages", "metadata", "summary"])
def test_a_real_ctrl_c_inside_a_run_waits_for_it_to_be_whole(tmp_path, campaign, monkeypatch, where):
    """A SIGINT delivered while a run's records (or the summary) are being written is held back
    until the group is whole, then raised: the archive closes whole, with that run in it.

    Before, the same signal cut the run back and left a truncated file (campaign's Ctrl-C
    then said "keeps every whole run" over an archive without its footer).
    """
    import signal as _signal

    from uavlog.archive import ArchiveWriter

    _, runs, ends = campaign
    p = tmp_path / "s.mcap"
    w = ArchiveWriter(p)
    w.write_run(runs[0])
    w.write_run(runs[1])
    target = {"messages": "add_message", "metadata": "add_metadata", "summary": "finish"}[where]
    real, calls = getattr(w._writer, target), []

    def with_a_signal(*a, **k):  # the user presses Ctrl-C while this record is being written
        calls.append(1)
        if len(calls) == (21 if where == "messages" else 1):
            os.kill(os.getpid(), _signal.SIGINT)
        return real(*a, **k)

    monkeypatch.setattr(w._writer, target, with_a_signal)
    with pytest.raises(KeyboardInterrupt):
        w.write_run(runs[2])
        w.close()
    w.close()
    assert _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler  # the handler is restored
    res = uavlog.check_archive(p)
    assert res.problems == [] and res.complete and res.runs_verified == 3
    assert [r.run_id for r in uavlog.read_runs(p)] == [r.run_id for r in runs]
