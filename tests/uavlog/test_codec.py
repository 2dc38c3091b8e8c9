"""The lossless JSON codec and the deep equality the round-trip tests rely on."""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavlog.codec import CodecError, decode, encode, trust_module
from uavlog.equality import run_differences, runs_equal


@dataclass(frozen=True, eq=False)
class Box:
    name: str
    values: np.ndarray
    extra: tuple = ()
    derived: int = field(init=False, default=0)

    def __post_init__(self):
        object.__setattr__(self, "derived", len(self.values))


def roundtrip(v):
    text = json.dumps(encode(v), allow_nan=False)  # valid strict JSON, no NaN literals
    return decode(json.loads(text))


NEG_NAN = struct.unpack("<d", struct.pack("<Q", 0xFFF8000000000001))[0]


@pytest.mark.parametrize(
    "value",
    [
        None, True, 0, -(2**70), "é", 1.0, -0.0, 5e-324, float("inf"), float("-inf"), float("nan"), NEG_NAN,
        [1, (2, 3.5), {"a": None}], (), {"$weird": 1, "k": [1]}, {"dtype": 1, "shape": 2, "data": 3},
        {(1, True): "tuple key", 3: "int key"}, b"\x00\xff", np.float64(0.1), np.int32(-7), np.bool_(True),
        np.float32(1.1),
    ],
)
def test_scalars_and_containers_round_trip_bit_exact(value):
    back = roundtrip(value)
    assert runs_equal(value, back), run_differences(value, back)


@pytest.mark.parametrize("dtype", ["float64", "float32", "int64", "int32", "int16", "uint8", "bool"])
@pytest.mark.parametrize("shape", [(0, 2), (3,), (2, 3, 2), ()])
def test_arrays_round_trip(dtype, shape):
    rng = np.random.default_rng(1)
    a = (rng.normal(size=shape) * 100).astype(dtype)
    back = roundtrip(a)
    assert back.dtype == a.dtype and back.shape == a.shape and back.tobytes() == a.tobytes()


def test_big_endian_arrays_keep_their_values():
    a = np.arange(5, dtype=">f8") / 3
    back = roundtrip(a)
    assert np.array_equal(back, a) and back.dtype == np.dtype("float64")


def test_nan_payloads_survive_in_arrays_and_scalars():
    a = np.array([NEG_NAN, float("nan"), 1.0])
    assert roundtrip(a).tobytes() == a.tobytes()
    assert struct.pack("<d", roundtrip(NEG_NAN)) == struct.pack("<d", NEG_NAN)


def test_dataclasses_round_trip_when_trusted():
    trust_module(__name__)
    b = Box("x", np.arange(3.0), (np.zeros(2, dtype=np.uint8), 1))
    back = roundtrip(b)
    assert type(back) is Box and runs_equal(b, back)


def test_untrusted_module_is_refused():
    obj = {"$dataclass": "os.PathLike", "fields": {}}
    with pytest.raises(CodecError, match="not trusted"):
        decode(obj)


@pytest.mark.parametrize("bad", [{1, 2}, object(), np.array(["a"]), np.array([1 + 2j])])
def test_unencodable_values_raise(bad):
    with pytest.raises(CodecError):
        encode(bad)


@pytest.mark.parametrize(
    "bad",
    [
        {"dtype": "float64", "shape": [3], "data": "AAAA"},  # wrong byte count
        {"dtype": "object", "shape": [1], "data": ""},
        {"$float": "bogus"},
        {"$nope": 1},
        {"$tuple": 3},
    ],
)
def test_malformed_json_values_raise(bad):
    with pytest.raises(CodecError):
        decode(bad)


def test_equality_catches_every_kind_of_difference():
    a = {"x": (1.0, np.arange(3)), "y": [Box("b", np.ones(2))]}
    assert runs_equal(a, roundtrip_trusted(a))
    assert not runs_equal(0.0, -0.0)
    assert not runs_equal((1,), [1])
    assert not runs_equal(1, 1.0)
    assert not runs_equal(np.float64(1), 1.0)
    assert not runs_equal(np.arange(3), np.arange(3.0))
    assert not runs_equal(np.zeros((2, 1)), np.zeros((1, 2)))
    b = {"x": (1.0, np.array([0, 1, 3])), "y": [Box("b", np.ones(2))]}
    diffs = run_differences(a, b)
    assert diffs and "['x'][1]" in diffs[0] and "first at (2,)" in diffs[0]


def roundtrip_trusted(v):
    trust_module(__name__)
    return roundtrip(v)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.tuples(inner, inner)
    | st.dictionaries(st.text(max_size=4), inner, max_size=4),
    max_leaves=20,
)


@settings(max_examples=60, deadline=None)
@given(json_values)
def test_property_any_nested_value_round_trips(value):
    back = roundtrip(value)
    assert runs_equal(value, back), run_differences(value, back)
    if isinstance(value, float) and math.isnan(value):
        assert math.isnan(back)


def test_a_moved_dataclass_decodes_under_its_old_path(monkeypatch):
    """Archives name AdaptiveStep by its old path planners.smoothing.AdaptiveStep: it decodes to the class in
    planners.bezier through MOVED_CLASSES, not through a name planners.smoothing happens to import."""
    import planners.smoothing
    from planners.bezier import AdaptiveStep

    from uavlog.codec import decode, encode

    monkeypatch.delattr(planners.smoothing, "AdaptiveStep")
    step = AdaptiveStep(1, (np.zeros((2, 2)),), (np.array([0.25, 0.75]),), np.array([3]), True)
    obj = encode(step)
    assert obj["$dataclass"] == "planners.bezier.AdaptiveStep"
    assert decode({**obj, "$dataclass": "planners.smoothing.AdaptiveStep"}) == step


def test_unmade_pieces_are_archived_as_made_ones_without_making_them():
    # a run's trajectories and adaptive steps take their pieces from the construction when first
    # asked for; the archive packs them from its arrays instead: the same JSON as the pieces made,
    # and they stay unmade (packing a linear piece's middle control point, or its rows in another
    # order, would change the bytes)
    from planners.grid import Environment
    from planners.run import make_run
    from uavlog.codec import shared_values

    env = Environment.from_ascii("......\n.##...\n...#..\n......\n.#....", buffer=0)
    run = make_run(env, (0, 0), (5, 4), trace=False)
    records = [a.trajectory for a in run.approaches] + [s for a in run.approaches for s in a.trajectory.history]
    assert len(records) > 7 and all("pieces" not in r.__dict__ for r in records)
    assert {len(p) for p in records[3]._b.pieces} == {2, 3}  # bezier4: linear and quadratic pieces
    with shared_values():
        lazy = [json.dumps(encode(r)) for r in records]
    assert all("pieces" not in r.__dict__ for r in records)
    made = [r.pieces for r in records]
    assert all("pieces" in r.__dict__ for r in records)
    assert lazy == [json.dumps(encode(r)) for r in records]
    for r, pieces in zip(records, made):
        cls = type(r)
        fresh = cls(**{f: getattr(r, f) for f in cls.__dataclass_fields__})  # made by the constructor
        assert json.dumps(encode(fresh)) == json.dumps(encode(r))
        assert all(not p.flags.writeable for p in pieces)
