"""benchmarks.after_search_ab's run comparison: it must see any change in a run but its wall clocks."""

from __future__ import annotations

import dataclasses

import numpy as np

from benchmarks.after_search_ab import difference, encoded_difference
from planners.campaign_items import CampaignConfig, reproduce_run


def _run():
    return reproduce_run(CampaignConfig().seed, 3, size=30)


def test_the_same_run_twice_is_equal_but_for_its_clocks():
    a, b = _run(), _run()
    assert a.timing.keys() == b.timing.keys()  # the clocks themselves differ and are not compared
    assert difference(a, b) is None


def test_a_changed_verdict_bit_is_found_and_named():
    a = _run()
    rec = a.approaches[2]
    key = ("exact", True)
    v = rec.verdicts[key]
    bumped = dataclasses.replace(v, clearance=float(np.nextafter(v.clearance, np.inf)))
    changed = dataclasses.replace(rec, verdicts={**rec.verdicts, key: bumped})
    b = dataclasses.replace(a, approaches=(*a.approaches[:2], changed, *a.approaches[3:]))
    d = difference(a, b)
    assert d is not None and "approaches[2].verdicts[('exact', True)].clearance" in d
    assert encoded_difference([a], [_run()], "planners") is None  # the archive messages but /run/timing
    d = encoded_difference([a], [b], "planners")
    assert d is not None and "differs" in d


def test_signed_zeros_differ_nans_do_not_and_flags_count():
    assert difference(0.0, -0.0) is not None
    assert difference(float("nan"), float("nan")) is None
    x = np.arange(3.0)
    y = x.copy()
    x.setflags(write=False)
    assert difference(x, y) is not None and "writeable" in difference(x, y)
    y.setflags(write=False)
    assert difference(x, y) is None
    assert difference(x, y.astype(np.float32)) is not None
    assert difference((x,), (x, x)) is not None


def test_a_clearance_tolerance_lets_clearances_alone_differ_and_counts_them(monkeypatch):
    import benchmarks.after_search_ab as ab

    a = _run()
    rec = a.approaches[2]
    key = ("exact", True)
    v = rec.verdicts[key]

    def with_verdict(**kw):
        changed = dataclasses.replace(rec, verdicts={**rec.verdicts, key: dataclasses.replace(v, **kw)})
        return dataclasses.replace(a, approaches=(*a.approaches[:2], changed, *a.approaches[3:]))

    monkeypatch.setattr(ab, "_CLEARANCE_TOL", [1e-12])
    monkeypatch.setattr(ab, "_CLEARANCE_DIFFS", [0, 0.0])
    assert difference(a, with_verdict(clearance=v.clearance + 5e-13)) is None
    assert ab._CLEARANCE_DIFFS[0] == 1 and 4e-13 < ab._CLEARANCE_DIFFS[1] < 6e-13
    d = difference(a, with_verdict(clearance=v.clearance + 1e-9))  # beyond the tolerance
    assert d is not None and d.endswith(".clearance: " + f"{v.clearance!r} != {v.clearance + 1e-9!r}")
    d = difference(a, with_verdict(ok=not v.ok))  # any other field still bit for bit
    assert d is not None and "verdicts[('exact', True)].ok" in d
    # no other float may differ under the tolerance
    m = dataclasses.replace(rec.metrics, length=float(np.nextafter(rec.metrics.length, np.inf)))
    b = dataclasses.replace(a, approaches=(*a.approaches[:2], dataclasses.replace(rec, metrics=m), *a.approaches[3:]))
    assert "metrics.length" in difference(a, b)


def test_kernel_identity_tolerates_only_the_named_values():
    from benchmarks.kernel_identity import same_within

    judge = (np.zeros(3), 1, 2.0, 0.0, 0, 0, 0, 0, 0.5, 0.7, float("nan"), float("nan"))
    moved: list = []
    near = judge[:8] + (0.5 + 1e-14,) + judge[9:]
    assert same_within("_judge_kernel", judge, near, 1e-12, moved) and len(moved) == 1
    assert not same_within("_judge_kernel", judge, near, 0.0, [])  # no tolerance: bit for bit
    assert not same_within("_judge_kernel", judge, judge[:8] + (0.5 + 1e-9,) + judge[9:], 1e-12, [])
    assert not same_within("_judge_kernel", judge, judge[:2] + (2.0 + 1e-14,) + judge[3:], 1e-12, [])  # not a clearance
    metrics = (1.0, np.ones(2), True, True, False, False, 0.25, 3.0, 1.5)
    assert same_within("_metrics_kernel", metrics, metrics[:6] + (0.25 + 5e-11,) + metrics[7:], 1e-10, moved)
    assert not same_within("_metrics_kernel", metrics, metrics[:7] + (3.0 + 1e-15 * 4,) + metrics[8:], 1e-10, [])
