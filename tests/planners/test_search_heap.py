"""The search kernel's open list and trace buffers, against independent expectations.

The heap is checked against Python's ``sorted`` on the documented order ``(f, h, cell)``
(docs/design.md), with keys drawn from a few values so that ties on f and on h are the
common case; the trace's per-step room against the events real searches write.
"""

from __future__ import annotations

import functools
import math
import operator

import numpy as np
import pytest

from planners import Environment, plan
from planners import search_kernel as k
from planners.cost import path_length, path_risk, segment_risk
from planners.trace import EXPAND


def _heap_arrays(n):
    return (np.empty(n, dtype=np.int32), np.empty(n), np.empty(n), np.full(n, -1, dtype=np.int32))


@pytest.mark.parametrize("seed", range(6))
def test_heap_pops_in_f_h_cell_order_through_pushes_and_decreases(seed):
    rng = np.random.default_rng(seed)
    n_cells = int(rng.integers(1, 60))  # every remainder of the 4-ary layout, and tiny heaps
    hcell, hf, hh, pos = _heap_arrays(n_cells)
    fvals, hvals = [1.0, 1.5, 2.0, 2.5], [0.0, 0.5, 1.0]  # few values: ties everywhere
    key = {}
    n = 0
    for c in rng.permutation(n_cells):
        key[int(c)] = (fvals[rng.integers(4)], hvals[rng.integers(3)])
        k._heap_up(hcell, hf, hh, pos, n, int(c), *key[int(c)])
        n += 1
    for c in rng.choice(n_cells, size=n_cells // 2, replace=False):  # decrease-key, as the search does
        c = int(c)
        f, h = key[c]
        key[c] = (f - 0.5, h) if rng.random() < 0.5 else (f, h - 0.25)
        k._heap_up(hcell, hf, hh, pos, int(pos[c]), c, *key[c])
    assert all(hcell[pos[c]] == c for c in key)
    popped = []
    while n:
        c = int(hcell[0])
        assert (hf[0], hh[0]) == key[c]
        popped.append(c)
        n -= 1
        pos[c] = -1
        if n:
            k._heap_down(hcell, hf, hh, pos, n)
            assert all(hcell[pos[int(x)]] == x for x in hcell[:n])
    assert popped == sorted(key, key=lambda c: (*key[c], c))


def test_key_order_is_f_then_h_then_cell():
    assert k._key_less(1.0, 9.0, 9, 2.0, 0.0, 0)
    assert k._key_less(1.0, 0.5, 9, 1.0, 1.0, 0)
    assert k._key_less(1.0, 1.0, 3, 1.0, 1.0, 4)
    assert not k._key_less(1.0, 1.0, 4, 1.0, 1.0, 4)


def _random_env(n, seed, density=0.3):
    return Environment.random(n, seed, density=density, keep_clear=((1, 1), (n - 2, n - 2)))


@pytest.mark.parametrize("algorithm", ["a_star", "basic_theta_star", "lazy_theta_star", "phi_star"])
@pytest.mark.parametrize("risk", ["node", "segment"])
def test_no_step_writes_more_trace_events_than_the_room_reserved_for_it(algorithm, risk):
    """_STEP_EVENTS is a bound the kernel relies on (no bounds checks but _record's guard)."""
    most = 0
    for seed in range(8):
        env = _random_env(40, seed)
        res = plan(env, (1, 1), (38, 38), algorithm=algorithm, risk=risk, trace=True)
        steps = np.bincount(res.trace.step)
        most = max(most, int(steps.max()))
        assert res.trace.counts()["expand"] == res.expanded
        assert res.trace.counts()["los_pass"] + res.trace.counts()["los_fail"] == res.los_checks
    assert 3 <= most <= k._STEP_EVENTS


def test_trace_buffers_grow_over_many_doublings_without_changing_the_search():
    env = _random_env(120, 3, density=0.12)
    w = (1.0, 0.0, 0.0)  # no heuristic: nearly every cell is expanded
    plain = plan(env, (1, 1), (118, 118), algorithm="phi_star", weights=w)
    traced = plan(env, (1, 1), (118, 118), algorithm="phi_star", weights=w, trace=True)
    tr = traced.trace
    assert len(tr) > 8 * 1024  # the buffers start at 1024 rows
    assert traced.same_outcome(plain)
    assert tr.counts()["expand"] == plain.expanded
    assert tr.counts()["los_pass"] + tr.counts()["los_fail"] == plain.los_checks
    assert np.all(np.diff(tr.step) >= 0)
    assert tr.kind[-1] == EXPAND and tuple(tr.cell[-1]) == (118, 118)


def test_record_refuses_to_write_past_its_buffers():
    ibuf = np.zeros((1, 6), dtype=np.int64)
    fbuf = np.zeros((1, 2))
    assert k._record(ibuf, fbuf, 0, 1, EXPAND, 5, 4, 1.0, 2.0, 3) == 1
    assert ibuf[0].tolist() == [1, EXPAND, 2, 1, 1, 1]
    with pytest.raises(IndexError):
        k._record(ibuf, fbuf, 1, 1, EXPAND, 5, 4, 1.0, 2.0, 3)


def test_path_length_and_risk_sum_their_segments_in_order():
    env = Environment.random(30, 4, keep_clear=((1, 1), (28, 28)))
    res = plan(env, (1, 1), (28, 28), algorithm="a_star")
    p = res.path.tolist()
    segs = list(zip(p[:-1], p[1:]))
    length = functools.reduce(operator.add, (math.sqrt(float((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2)) for a, b in segs), 0.0)
    risk = functools.reduce(operator.add, (segment_risk(env.risk, *a, *b) for a, b in segs), 0.0)
    assert path_length(res.path) == length == res.length
    assert path_risk(env, res.path) == risk == res.risk_integral
    assert risk > 0.0  # the paper's environments have risky ground on most paths
    assert path_length(np.zeros((0, 2), np.int64)) == 0.0 == path_risk(env, np.zeros((0, 2), np.int64))
