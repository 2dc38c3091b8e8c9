"""Archive format 6: tuples of arrays packed as one `$arrays` blob, verdict points stored once per run as
`/samples` sets and referred to by `{"$samples": k}`; both decode to exactly the runs format 5 gave."""

from __future__ import annotations

import base64
import dataclasses
import json
import zlib

import numpy as np
import pytest

import uavlog
from planners.grid import Environment
from planners.run import make_run
from uavlog import schema as S
from uavlog.archive import ArchiveWriter, EncodedRun, encode_run, iter_encoded_runs
from uavlog.codec import CodecError, decode, encode
from uavlog.integrity import check_archive


def _json_round_trip(v):
    return decode(json.loads(json.dumps(encode(v), allow_nan=False)))


# ------------------------------------------------------------------------- $arrays
def test_a_tuple_of_arrays_is_one_blob_spelled_as_documented():
    """Hand-worked: two float64 arrays become their shapes and their bytes one after the other, in base64."""
    t = (np.array([[1.0, 2.0]]), np.array([0.5]))
    raw = np.float64(1.0).tobytes() + np.float64(2.0).tobytes() + np.float64(0.5).tobytes()
    assert encode(t) == {"$arrays": {"dtype": "float64", "shapes": [[1, 2], [1]],
                                     "data": base64.b64encode(raw).decode()}}
    assert encode((np.array([1, 258], dtype=np.int32),)) == {
        "$arrays": {"dtype": "int32", "shapes": [[2]], "data": base64.b64encode(b"\1\0\0\0\2\1\0\0").decode()}}


@pytest.mark.parametrize("dtype", ["float64", "float32", "int64", "int32", "uint8", "bool", ">f8", ">i4"])
def test_packed_tuples_round_trip_bit_exact_with_dtype_shape_and_flags(dtype):
    rng = np.random.default_rng(6)
    shapes = [(3, 2), (0,), (), (2, 0), (1,), (4, 1, 2)]
    t = tuple(np.asarray(rng.normal(size=s) * 100).astype(dtype) for s in shapes)
    t = t + (np.asfortranarray((rng.normal(size=(3, 4)) * 9).astype(dtype)),)  # not C-contiguous: C order stored
    assert "$arrays" in encode(t)
    back = _json_round_trip(t)
    assert type(back) is tuple and len(back) == len(t)
    for a, b in zip(t, back):
        assert b.dtype == a.dtype.newbyteorder("=") and b.dtype.isnative and b.shape == a.shape
        assert np.ascontiguousarray(a.astype(b.dtype)).tobytes() == b.tobytes()
        assert not b.flags.writeable and b.flags.c_contiguous and b.flags.aligned


def test_nan_payloads_and_negative_zero_survive_packing():
    odd_nan = np.frombuffer(np.uint64(0xFFF8000000000001).tobytes(), dtype=np.float64)
    t = (np.array([-0.0, np.inf]), odd_nan.copy())
    back = _json_round_trip(t)
    assert b"".join(a.tobytes() for a in back) == b"".join(a.tobytes() for a in t)


@pytest.mark.parametrize("value", [
    (),  # empty: nothing to pack
    (np.zeros(2), np.zeros(2, dtype=np.float32)),  # two dtypes
    (np.zeros(2), 1.0),  # not all arrays
    (np.zeros(2).view(np.matrix),),  # a subclass keeps the element-wise form
    ((np.zeros(2),),),  # a tuple holding a tuple: only the inner one packs
])
def test_other_tuples_keep_the_tuple_form_and_round_trip(value):
    enc = encode(value)
    assert set(enc) == {"$tuple"}
    back = _json_round_trip(value)
    assert type(back) is tuple and len(back) == len(value)
    assert uavlog.runs_equal(back, tuple(np.asarray(v) if isinstance(v, np.ndarray) else v for v in value))


def test_lists_of_arrays_stay_lists():
    back = _json_round_trip([np.ones(2), np.ones(3)])
    assert type(back) is list and [a.shape for a in back] == [(2,), (3,)]


@pytest.mark.parametrize("bad", [
    {"$arrays": {"dtype": "float64", "shapes": [[2]], "data": base64.b64encode(b"\0" * 8).decode()}},  # short
    {"$arrays": {"dtype": "float64", "shapes": [[1]], "data": base64.b64encode(b"\0" * 16).decode()}},  # long
    {"$arrays": {"dtype": "float64", "shapes": [], "data": ""}},
    {"$arrays": {"dtype": "float64", "shapes": [[-1]], "data": ""}},
    {"$arrays": {"dtype": "float64", "shapes": [[1.5]], "data": ""}},
    {"$arrays": {"dtype": "object", "shapes": [[0]], "data": ""}},
    {"$arrays": {"dtype": "float64", "shapes": [[1]], "data": "!!"}},
    {"$arrays": {"dtype": "float64", "shapes": [[0]]}},
    {"$arrays": [1, 2]},
])
def test_malformed_packed_arrays_raise(bad):
    with pytest.raises(CodecError):
        decode(bad)


# ------------------------------------------------------------------------- $samples
def test_the_codec_refuses_a_samples_reference_and_decodes_a_dataclass_with_fields_given():
    """Only a run's reader resolves a reference (a verdict's points): decode() alone refuses one anywhere."""
    for bad in ({"$samples": 0}, [{"$samples": 1}], {"$tuple": [{"$samples": 0}]}):
        with pytest.raises(CodecError, match="only a verdict's points"):
            decode(bad)
    from uavlog.codec import decode_dataclass, encode_dataclass

    from planners.validate import Verdict

    v = Verdict("rounding", True, True, np.ones((3, 2)), np.zeros(3, np.uint8), float("nan"), np.zeros((0, 2)),
                np.zeros((0, 3)))
    obj = json.loads(json.dumps(encode_dataclass(v, {"points": {"$samples": 4}})))
    assert obj["fields"]["points"] == {"$samples": 4}
    pts = np.arange(6.0).reshape(3, 2)
    back = decode_dataclass(obj, {"points": pts})
    assert type(back) is Verdict and back.points.tobytes() == pts.tobytes() and back.ok is True
    with pytest.raises(CodecError):
        decode(obj)
    with pytest.raises(CodecError, match="expected a \\$dataclass object"):
        decode_dataclass({"fields": {}})


# ------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def run30():
    env = Environment.random(30, 5, keep_clear=((2, 2), (27, 27)))
    return make_run(env, (2, 2), (27, 27), trace=False)


def _bodies(enc: EncodedRun) -> list[tuple[str, int, dict]]:
    return [(t, s, json.loads(d)) for t, s, d in enc.messages]


def test_each_distinct_curve_is_stored_once_and_every_verdict_refers_to_its_own(run30):
    enc = encode_run(run30)
    msgs = _bodies(enc)
    sets = [b for t, _, b in msgs if t == S.TOPIC_SAMPLES]
    assert [b["set"] for b in sets] == list(range(len(sets)))
    distinct = {v.points.tobytes() for a in run30.approaches for v in a.verdicts.values()}
    assert len(sets) == len(distinct) < len(run30.approaches)  # bezier4 is every adaptive approach's first curve
    stored = [base64.b64decode(b["points"]["data"]) for b in sets]
    for t, _, b in msgs:
        if t == S.TOPIC_VERDICT:
            k = b["verdict"]["fields"]["points"]["$samples"]
            rec = run30.approaches[b["index"]]
            assert stored[k] == rec.verdicts[(b["validator"], b["safety"])].points.tobytes()
    # a set comes before the trajectory of the first approach that uses it, at that approach's step
    lay = uavlog.step_layout(run30)
    order = [(t, s, b.get("set", b.get("index"))) for t, s, b in msgs]
    for k in range(len(sets)):
        first = min(b["index"] for t, _, b in msgs if t == S.TOPIC_VERDICT
                    and b["verdict"]["fields"]["points"]["$samples"] == k)
        at = order.index((S.TOPIC_SAMPLES, lay.approaches[first].final, k))
        assert order.index((S.TOPIC_TRAJECTORY, lay.approaches[first].final, first)) > at
    assert json.loads(enc.messages[-1][2])["counts"][S.TOPIC_SAMPLES] == len(sets)


def test_equal_points_in_separate_arrays_share_a_set_and_read_back_the_same(run30, tmp_path):
    """A run rebuilt from an archive has separate (equal) arrays: it encodes to the same bytes as the original."""
    p = uavlog.write_runs(tmp_path / "a.mcap", [run30])
    (back,) = uavlog.read_runs(p)
    assert uavlog.runs_equal(back, run30)
    copies = dataclasses.replace(run30, approaches=tuple(
        dataclasses.replace(a, verdicts={k: dataclasses.replace(v, points=v.points.copy()) for k, v in
                                         a.verdicts.items()}) for a in run30.approaches))
    assert encode_run(copies).messages == encode_run(run30).messages == encode_run(back).messages
    for a in back.approaches:
        for v in a.verdicts.values():
            assert not v.points.flags.writeable and v.points.dtype == np.float64 and v.points.shape[1] == 2


def test_the_encoder_computes_the_run_crc_the_writer_records(run30, tmp_path):
    enc = encode_run(run30)
    crc = 0
    for _, _, d in enc.messages:
        crc = zlib.crc32(d, crc)
    assert enc.crc == crc
    assert encode_run(run30, view=True).crc is None  # the writer stamps view messages: it computes the CRC
    p = tmp_path / "c.mcap"
    with ArchiveWriter(p) as w:
        w.write_run(enc)
        w.write_run(dataclasses.replace(encode_run(run30), crc=None))
        w.write_run(encode_run(run30, view=True))
    res = check_archive(p)
    assert res.ok and res.runs_verified == 3
    got = [e.metadata for e in iter_encoded_runs(p)]
    assert len(got) == 3


def _tampered(run, edit) -> EncodedRun:
    """``run`` encoded, ``edit(topic, body)`` applied to each message body (the writer then CRCs the result, so
    only the references can be wrong)."""
    enc = encode_run(run)
    msgs = []
    for t, s, d in enc.messages:
        body = json.loads(d)
        edit(t, body)
        msgs.append((t, s, json.dumps(body, separators=(",", ":")).encode()))
    return dataclasses.replace(enc, messages=tuple(msgs), crc=None)


def _first_verdict(edit_fields):
    done = []

    def edit(t, body):
        if t == S.TOPIC_VERDICT and not done:
            edit_fields(body["verdict"]["fields"])
            done.append(1)
    return edit


@pytest.mark.parametrize("edit, says", [
    (_first_verdict(lambda f: f.update(points={"$samples": 99})),
     "refers to sample set 99, which the run does not have"),
    (_first_verdict(lambda f: f.update(points={"$samples": "0"})), "refers to sample set '0'"),
    (_first_verdict(lambda f: f.update(points={"$samples": 0, "x": 1})), "refers to sample set"),
    (_first_verdict(lambda f: f["point_classes"].update(
        shape=[f["point_classes"]["shape"][0] - 1],
        data=base64.b64encode(base64.b64decode(f["point_classes"]["data"])[:-1]).decode())),
     "a mismatched reference"),
    (lambda t, b: b.update(set=1) if t == S.TOPIC_SAMPLES and b["set"] == 0 else None, "numbered 1, expected set 0"),
    (_first_verdict(lambda f: f.update(contacts={"$samples": 0})), "where none may be"),
    (lambda t, b: b["points"].update(dtype="float32") if t == S.TOPIC_SAMPLES else None, "not an m x 2 float64"),
])
def test_a_bad_sample_reference_is_a_clear_error_never_a_wrong_run(run30, tmp_path, edit, says):
    p = tmp_path / "bad.mcap"
    with ArchiveWriter(p) as w:
        w.write_run(_tampered(run30, edit))
    for read in (lambda: list(uavlog.read_runs(p)), lambda: uavlog.read_run(p, run30.run_id)):
        with pytest.raises(uavlog.ArchiveError, match=says):
            read()
    res = check_archive(p)  # the light decode `check` makes (summary cross-check) verifies the references too
    assert not res.ok and len(res.problems) == 1 and says.split(",")[0] in res.problems[0].message
    assert res.problems[0].run_id == run30.run_id


def test_format6_messages_validate_against_their_schemas(run30, tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    p = uavlog.write_runs(tmp_path / "a.mcap", [run30])
    from mcap.reader import make_reader

    with open(p, "rb") as f:
        reader = make_reader(f)
        seen = set()
        for sc, ch, msg in reader.iter_messages(log_time_order=False):
            jsonschema.validate(json.loads(msg.data), json.loads(sc.data))
            seen.add(ch.topic)
    assert S.TOPIC_SAMPLES in seen and S.TOPIC_VERDICT in seen
    verdict = json.loads(json.dumps(S.json_schema(S.TOPIC_VERDICT)))
    bad = next(json.loads(d) for t, _, d in encode_run(run30).messages if t == S.TOPIC_VERDICT)
    bad["verdict"]["fields"]["points"] = {"$samples": -1}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, verdict)


def test_messages_written_in_parts_are_the_bytes_json_dumps_writes(run30):
    """The encoder writes array fields and shared verdict/metrics text in parts: the result must be what
    json.dumps gives for the whole body (the format is that JSON), including keys that need escaping."""
    from uavlog.archive import _dumps_message, run_messages
    from uavlog.codec import IdentityMemo

    dumps = lambda b: json.dumps(b, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()  # noqa
    shared = IdentityMemo()
    msgs = run_messages(run30)
    assert {t for t, _, _ in msgs} >= {S.TOPIC_SAMPLES, S.TOPIC_ENVIRONMENT, S.TOPIC_VERDICT, S.TOPIC_METRICS}
    for t, _, body in msgs:
        assert _dumps_message(t, body, shared) == dumps(body), t
    arr = encode(np.arange(6.0).reshape(3, 2))
    odd = {"run_id": "é\"\n", "a\"b": arr, "x": [1.5, None], "y": arr, "verdict": {"k": arr}, "z": "ü"}
    for topic in (S.TOPIC_VERDICT, S.TOPIC_SAMPLES):
        assert _dumps_message(topic, odd, IdentityMemo()) == dumps(odd)
    not_quite = {"run_id": "r", "points": {"shape": [1], "dtype": "float64", "data": "AAAAAAAAAAA="}}  # key order
    assert _dumps_message(S.TOPIC_SAMPLES, not_quite, IdentityMemo()) == dumps(not_quite)
    assert _dumps_message(S.TOPIC_SAMPLES, {"run_id": "r"}, IdentityMemo()) == dumps({"run_id": "r"})


def test_resuming_a_format5_campaign_keeps_its_runs_bytes_and_reads_back(tmp_path):
    """A campaign resumed from a format-5 archive copies its whole runs' message bytes (arrays spelled out, no
    /samples) into the format-6 archive, where they read as before beside the runs computed in format 6."""
    from pathlib import Path

    from planners.campaign_items import CampaignConfig
    from uavlog.campaign_runner import run_campaign

    data = Path(__file__).resolve().parents[1] / "data" / "format5"
    src = data / "campaign.mcap"
    want = json.loads((data / "campaign.expected.json").read_text())
    before = list(uavlog.read_runs(src))
    ends = [e for e in iter_encoded_runs(src)]
    part = tmp_path / "part.mcap"
    raw = src.read_bytes()
    from tests.uavlog.test_integrity import _metadata_offsets

    metas = _metadata_offsets(src)
    part.write_bytes(raw[: (metas[1] + metas[2]) // 2])  # killed while writing run 2
    cfg = CampaignConfig.from_dict(want["campaign"]["config"])
    prog = run_campaign(cfg, part, workers=1, resume=True)
    assert prog.resumed == 2 and prog.done == 4
    res = check_archive(part)
    assert res.ok and res.format_version == S.FORMAT_VERSION == 6 and res.runs_verified == 4
    got = list(iter_encoded_runs(part))
    assert [e.messages for e in got[:2]] == [e.messages for e in ends[:2]]  # format-5 bytes, copied
    assert not any(t == S.TOPIC_SAMPLES for e in got[:2] for t, _, _ in e.messages)
    assert any(t == S.TOPIC_SAMPLES for e in got[2:] for t, _, _ in e.messages)  # computed now: format 6
    after = list(uavlog.read_runs(part))
    assert all(uavlog.runs_equal(a, b) for a, b in zip(after[:2], before[:2]))
    # the other two are computed by this code (whose planners may differ from the fixture's writer's)
    from planners.campaign_items import compute_item, items

    fresh = [encode_run(r) for it in items(cfg)[2:] for r in compute_item(cfg, it)]
    strip = lambda e: [(t, d) for t, _, d in e.messages if t != S.TOPIC_TIMING]  # noqa: E731
    assert [strip(e) for e in got[2:]] == [strip(e) for e in fresh]
    assert [r.run_id for r in after] == [w["run_id"] for w in want["runs"]]
