"""The rounding validator (§4.4–4.5), the exact one (against a brute-force oracle), and compare()."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.bezier import Trajectory
from planners.compare import compare
from planners.errors import PlanningError
from planners.grid import Environment
from planners.smoothing import smooth
from planners.validate import (
    POINT_CLASSES,
    ExactValidator,
    Verdict,
    validate_exact,
    validate_rounding,
)

from .disagreements import FIXTURES

OK, BUF, BLK, OUT = (POINT_CLASSES.index(n) for n in ("ok", "buffer", "blocked", "outside"))


def _traj(*pieces) -> Trajectory:
    """A hand-made trajectory from control-point lists (path = rounded end points)."""
    ps = tuple(np.array(p, dtype=float) for p in pieces)
    ends = np.array([ps[0][0], ps[-1][-1]]).round().astype(np.int64)
    return Trajectory("bezier1", ends, ps, ((),))


def _at(x: float, y: float) -> Trajectory:
    """A degenerate trajectory whose every sample is the point (x, y)."""
    return _traj([[x, y], [x, y]])


ART_3x3 = """
...
.#.
..."""


# ------------------------------------------------------------------------- rounding
@pytest.mark.parametrize(
    "x,y,cls",
    [
        (1.4, 1.0, BLK),   # rounds to (1,1)
        (1.0, 0.6, BLK),   # rounds to (1,1)
        (1.5, 0.0, OK),    # rint(1.5) = 2 → (2,0)
        (0.5, 0.5, OK),    # rint → (0,0) although the point is the blocked cell's corner
        (0.5, 1.5, OK),    # rint → (0,2), open, although the point is the blocked cell's corner
        (2.5, 0.0, OK),    # rint(2.5) = 2: still on the map
        (2.6, 0.0, OUT),
        (-0.5, 0.0, OK),   # rint(-0.5) = -0 → 0
        (-0.6, 2.0, OUT),
    ],
)
def test_rounding_point_classes(x, y, cls):
    env = Environment.from_ascii(ART_3x3)
    v = validate_rounding(env, _at(x, y))
    assert v.validator == "rounding" and v.safety is True
    assert np.all(v.point_classes == cls)
    assert v.ok == (cls == OK)
    assert math.isnan(v.clearance) and v.contacts.shape == (0, 2) and v.contact_intervals.shape == (0, 3)
    # the rule is Python's round (half to even)
    assert (round(x), round(y)) == tuple(np.rint([x, y]).astype(int))


def test_rounding_buffer_only_counts_with_safety():
    env = Environment.from_ascii(".....\n.....\n..#..\n.....\n.....", buffer=1)
    t = _at(1.2, 1.1)  # cell (1,1): buffer
    assert validate_rounding(env, t, safety=True).point_classes[0] == BUF
    assert not validate_rounding(env, t, safety=True).ok
    assert validate_rounding(env, t, safety=False).ok
    assert validate_rounding(env, _at(2, 2), safety=False).point_classes[0] == BLK


def test_rounding_judges_every_sample():
    env = Environment.from_ascii(ART_3x3)
    t = _traj([[0, 0], [2, 0]], [[2, 0], [2, 2]])
    v = validate_rounding(env, t)
    np.testing.assert_array_equal(v.points, t.sample())
    assert v.ok and v.point_classes.dtype == np.uint8
    t2 = _traj([[0, 0], [2, 2]])
    v2 = validate_rounding(env, t2)
    assert not v2.ok
    np.testing.assert_array_equal(v2.failing, np.flatnonzero(np.all(np.rint(t2.sample()) == 1, axis=1)))


# ---------------------------------------------------------------- exact, by hand
def test_exact_true_classes_of_points():
    env = Environment.from_ascii(".....\n.....\n..#..\n.....\n.....", buffer=1)
    ev = ExactValidator(env)
    cases = {
        (2.0, 2.0): (BLK, BLK),
        (1.5, 1.5): (BLK, BLK),     # corner of the blocked square
        (1.2, 1.1): (BUF, OK),      # buffer square only
        (0.5, 0.5): (BUF, OK),      # corner of buffer (1,1), also of free (0,0)
        (0.3, 0.2): (OK, OK),
        (-0.5, 2.0): (OUT, OUT),    # on the map's edge
        (4.5, 4.5): (OUT, OUT),
        (-0.5, 1.0): (OUT, OUT),
        (0.5, 1.0): (BUF, OK),      # edge between free (0,1) and buffer (1,1)
        (1.5, 2.0): (BLK, BLK),     # edge between buffer (1,2) and blocked (2,2): blocked wins
    }
    for (x, y), (with_s, without_s) in cases.items():
        assert ev.validate(_at(x, y), safety=True).point_classes[0] == with_s, (x, y)
        assert ev.validate(_at(x, y), safety=False).point_classes[0] == without_s, (x, y)


def test_exact_quadratic_tangent_to_an_edge():
    # y(t) = 2t(1-t) peaks at 0.5 at t = 1/2, touching the top edge y = 0.5 of blocked (1,1)
    env = Environment.from_ascii(ART_3x3)
    v = ExactValidator(env).validate(_traj([[0, 0], [1, 1], [2, 0]]))
    assert not v.ok and v.clearance == 0.0
    assert v.contact_intervals.shape == (1, 3)
    piece, a, b = v.contact_intervals[0]
    assert piece == 0 and a <= 0.5 <= b and b - a < 1e-3
    np.testing.assert_allclose(v.contacts[0], [1.0, 0.5], atol=1e-9)


@pytest.mark.parametrize("gap", [5e-4, 1e-6, 1e-7])
def test_exact_near_miss_is_free_with_the_right_clearance(gap):
    env = Environment.from_ascii(ART_3x3)
    v = ExactValidator(env).validate(_traj([[0, 0], [1, 1 - 2 * gap], [2, 0]]))
    assert v.ok and v.contact_intervals.shape == (0, 3)
    assert v.clearance == pytest.approx(gap, rel=1e-6)


def test_exact_is_conservative_within_the_contact_tolerance():
    # documented: a curve within CONTACT_TOLERANCE (1e-9 cell) of a square counts as touching it
    env = Environment.from_ascii(ART_3x3)
    gap = 1e-10
    v = ExactValidator(env).validate(_traj([[0, 0], [1, 1 - 2 * gap], [2, 0]]))
    assert not v.ok and v.clearance == 0.0
    assert v.contact_intervals.shape == (1, 3)


@pytest.mark.parametrize("dist,touches", [(1.2e-9, True), (1.4e-9, True), (5e-9, False), (1e-6, False)])
def test_exact_diagonal_near_miss_of_a_corner_within_the_inflated_square(dist, touches):
    """A line past the corner (1.5, 1.5) of blocked (1, 1) at Euclidean distance ``dist``, along the
    other diagonal: its nearest point is ``dist/sqrt(2)`` from the corner in x and in y, so within
    the square inflated by CONTACT_TOLERANCE (1e-9) for ``dist`` < sqrt(2)e-9 although more than
    1e-9 from the square. The judge looks for contacts only when the clearance is small
    (validate._CONTACT_FREE): skipping them for clearances above 1e-9 would call these free."""
    env = Environment.from_ascii(ART_3x3, buffer=0)
    d = dist / math.sqrt(2.0)
    t = _traj([[0.6 + d, 2.4 + d], [2.4 + d, 0.6 + d]])
    ev = ExactValidator(env)
    raw = ev.contact_intervals(t)  # the contact kernel alone, always run
    assert (len(raw) > 0) == touches
    for v in ev.verdicts(t):
        assert v.ok is (not touches)
        np.testing.assert_array_equal(v.contact_intervals, raw)
        if touches:
            assert v.clearance == 0.0
        else:
            assert v.clearance == pytest.approx(dist, rel=1e-6)


@pytest.mark.parametrize("gap,touches", [(0.5e-9, True), (0.9e-9, True), (2e-9, False), (1e-3, False)])
def test_exact_contact_within_the_tolerance_of_each_side_and_of_the_map_edge(gap, touches):
    """Segments parallel to each side of blocked (1, 1), ``gap`` outside it, and to each edge of the
    map, ``gap`` inside it: within CONTACT_TOLERANCE (1e-9) they touch (the squares and the outside
    are inflated by it), beyond it they do not. The contact walk skips a part whose box, padded by
    the tolerance, meets no forbidden square and stays inside the map's: these boxes lie just
    within or just beyond that padding, so a skip one ulp too eager, or a walk one too lax, fails."""
    env = Environment.from_ascii(ART_3x3, buffer=0)
    ev = ExactValidator(env)
    lo, hi = 0.5, 1.5  # the blocked square's sides; the map's edges are at -0.5 and 2.5
    near_square = {"left": [[lo - gap, 0.8], [lo - gap, 1.2]], "right": [[hi + gap, 0.8], [hi + gap, 1.2]],
                   "below": [[0.8, lo - gap], [1.2, lo - gap]], "above": [[0.8, hi + gap], [1.2, hi + gap]]}
    near_edge = {"west": [[-0.5 + gap, 0.0], [-0.5 + gap, 0.2]], "east": [[2.5 - gap, 0.0], [2.5 - gap, 0.2]],
                 "south": [[0.0, -0.5 + gap], [0.2, -0.5 + gap]], "north": [[0.0, 2.5 - gap], [0.2, 2.5 - gap]]}
    for name, seg in {**near_square, **near_edge}.items():
        t = _traj(seg)
        raw = ev.contact_intervals(t)
        assert (len(raw) > 0) == touches, (name, gap)
        if touches:
            np.testing.assert_allclose(raw, [[0, 0, 1]], atol=1e-12)
        for v in ev.verdicts(t):
            assert v.ok is (not touches), (name, gap)
    # With the safety feature a buffer square is forbidden too, without it only the blocked one: a
    # segment beside buffer square (2, 3), a cell from blocked (3, 3), touches with it alone. The
    # skip must read the region with the buffer (the walk records the blocked one alongside).
    env = Environment.from_ascii("\n".join(["......."] * 3 + ["...#..."] + ["......."] * 3), buffer=1)
    ev = ExactValidator(env)
    t = _traj([[1.5 - gap, 2.8], [1.5 - gap, 3.2]])
    assert (len(ev.contact_intervals(t, safety=True)) > 0) == touches, gap
    assert len(ev.contact_intervals(t, safety=False)) == 0
    with_s, without_s = ev.verdicts(t)
    assert with_s.ok is (not touches) and without_s.ok and without_s.clearance == pytest.approx(1.0 + gap)


def test_exact_line_through_a_corner_only():
    # y = x/3 passes exactly through (1.5, 0.5), the corner of blocked (1,1)
    env = Environment.from_ascii("....\n.#..\n....")
    t = _traj([[0, 0], [3, 1]])
    e = ExactValidator(env).validate(t)
    assert not e.ok
    piece, a, b = e.contact_intervals[0]
    assert piece == 0 and a <= 0.5 <= b and b - a < 1e-6
    r = validate_rounding(env, t)
    assert r.ok  # the sample at t = 1/2 is (1.5, 0.5) and rounds to (2, 0)
    c = compare(r, e)
    assert c.outcome == "false_negative"
    i = int(np.flatnonzero(np.all(t.sample() == [1.5, 0.5], axis=1))[0])
    assert c.missed.tolist() == [i] and c.disagreements.tolist() == [i]
    assert c.confusion[OK, BLK] == 1 and c.confusion.sum() == len(t.sample())


def test_exact_outside_the_map():
    env = Environment.from_ascii(ART_3x3)
    ev = ExactValidator(env)
    along_edge = ev.validate(_traj([[0, -0.5], [2, -0.5]]))
    assert not along_edge.ok and np.all(along_edge.point_classes == OUT)
    np.testing.assert_allclose(along_edge.contact_intervals, [[0, 0, 1]], atol=1e-8)
    assert validate_rounding(env, _traj([[0, -0.5], [2, -0.5]])).ok  # rint(-0.5) = 0
    leaving = ev.validate(_traj([[0, 0], [0, 4]]))
    np.testing.assert_allclose(leaving.contact_intervals, [[0, 2.5 / 4, 1]], atol=1e-8)
    far = ev.validate(_traj([[-5, -5], [-4, -5]]))
    assert not far.ok and np.all(far.point_classes == OUT)


def test_exact_open_map_and_clearance():
    env = Environment.from_ascii("\n".join(["......"] * 5))
    v = ExactValidator(env).validate(smooth([[1, 1], [4, 1], [4, 3]], "bezier4"))
    assert v.ok and v.clearance == pytest.approx(1.5)  # y = 1 is 1.5 from the top edge y = -0.5
    assert v.points.shape[1] == 2 and np.all(v.point_classes == OK)


def test_validate_exact_caches_and_agrees():
    env = Environment.from_ascii(ART_3x3)
    t = _traj([[0, 0], [2, 2]])
    a = validate_exact(env, t, safety=True)
    b = validate_exact(env, t, safety=True)
    assert a == b and a == ExactValidator(env).validate(t, safety=True)
    assert not a.ok


def test_verdict_equality_is_nan_aware():
    env = Environment.from_ascii(ART_3x3)
    t = smooth([[0, 0], [2, 0], [2, 2]], "bezier3")
    assert validate_rounding(env, t) == validate_rounding(env, t)
    assert validate_rounding(env, t) != validate_rounding(env, t, safety=False)
    assert validate_rounding(env, t) != ExactValidator(env).validate(t)


# ---------------------------------------------------- exact vs a brute-force oracle
def _bernstein(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    n = len(ctrl) - 1
    return sum(math.comb(n, i) * (t[:, None] ** i) * ((1 - t[:, None]) ** (n - i)) * ctrl[i] for i in range(n + 1))


def _distance_to_forbidden(env: Environment, safety: bool, pts: np.ndarray) -> np.ndarray:
    """Euclidean distance of each point to the union of closed forbidden squares and the outside."""
    ys, xs = np.nonzero(env.forbidden(safety=safety))
    d = np.full(len(pts), np.inf)
    if len(xs):
        dx = np.maximum(np.abs(pts[:, None, 0] - xs[None]) - 0.5, 0.0)
        dy = np.maximum(np.abs(pts[:, None, 1] - ys[None]) - 0.5, 0.0)
        d = np.min(np.hypot(dx, dy), axis=1)
    w, h = env.width, env.height
    inner = np.minimum.reduce([pts[:, 0] + 0.5, w - 0.5 - pts[:, 0], pts[:, 1] + 0.5, h - 0.5 - pts[:, 1]])
    return np.minimum(d, np.maximum(inner, 0.0))


def _on_forbidden(env: Environment, safety: bool, pts: np.ndarray) -> np.ndarray:
    """Whether each point lies on a closed forbidden square or outside (exact half-integer comparisons)."""
    ys, xs = np.nonzero(env.forbidden(safety=safety))
    px, py = pts[:, None, 0], pts[:, None, 1]
    on = np.any((xs - 0.5 <= px) & (px <= xs + 0.5) & (ys - 0.5 <= py) & (py <= ys + 0.5), axis=1)
    out = (pts[:, 0] <= -0.5) | (pts[:, 0] >= env.width - 0.5) | (pts[:, 1] <= -0.5) | (pts[:, 1] >= env.height - 0.5)
    return on | out


N_ORACLE = 20_000


@st.composite
def grid_and_trajectory(draw):
    w, h = draw(st.integers(2, 6)), draw(st.integers(2, 6))
    mask = np.array(draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h))).reshape(h, w)
    env = Environment(np.where(mask, 100, 0), buffer=draw(st.integers(0, 1)))
    q = draw(st.sampled_from([2, 4, 8]))
    cx = st.integers(-q, w * q).map(lambda v: v / q)
    cy = st.integers(-q, h * q).map(lambda v: v / q)
    cur = (draw(cx), draw(cy))
    pieces = []
    for _ in range(draw(st.integers(1, 3))):
        deg = draw(st.sampled_from([1, 2, 2]))
        ctrl = [cur] + [(draw(cx), draw(cy)) for _ in range(deg)]
        pieces.append(ctrl)
        cur = ctrl[-1]
    return env, _traj(*pieces)


@settings(max_examples=250, deadline=None)
@given(grid_and_trajectory(), st.booleans())
def test_exact_against_dense_sampling_oracle(case, safety):
    env, traj = case
    v = ExactValidator(env).validate(traj, safety=safety)
    t = np.linspace(0.0, 1.0, N_ORACLE + 1)
    oracle_min = np.inf
    max_step = 0.0
    for i, ctrl in enumerate(traj.pieces):
        pts = _bernstein(ctrl, t)
        d = _distance_to_forbidden(env, safety, pts)
        oracle_min = min(oracle_min, float(d.min()))
        max_step = max(max_step, float(np.max(np.hypot(*np.diff(pts, axis=0).T))))
        # every sampled collision lies inside an exact contact interval of that piece
        hits = t[d == 0.0]
        iv = v.contact_intervals[v.contact_intervals[:, 0] == i]
        if hits.size:
            covered = np.any((iv[None, :, 1] - 1e-9 <= hits[:, None]) & (hits[:, None] <= iv[None, :, 2] + 1e-9), axis=1)
            assert covered.all(), (i, hits[~covered][:5], iv)
    # every exact contact is real: its points lie on (within float noise of) the region
    for piece, a, b in v.contact_intervals:
        ts = np.array([a, 0.5 * (a + b), b])
        d = _distance_to_forbidden(env, safety, _bernstein(traj.pieces[int(piece)], ts))
        assert np.all(d <= 1e-6), (piece, a, b, d)
    # the exact verdict never passes what the oracle fails; it may fail a mere touch the oracle misses
    if oracle_min == 0.0:
        assert not v.ok
    if v.ok:
        assert oracle_min - max_step - 1e-9 <= v.clearance <= oracle_min + 1e-12
    else:
        assert v.clearance == 0.0 and oracle_min <= max_step + 1e-6
    # true point classes agree with the independent distance test
    np.testing.assert_array_equal(v.point_classes != OK, _on_forbidden(env, safety, traj.sample()))


@settings(max_examples=150, deadline=None)
@given(grid_and_trajectory(), st.booleans())
def test_rounding_has_no_false_positives(case, safety):
    env, traj = case
    r = validate_rounding(env, traj, safety=safety)
    e = ExactValidator(env).validate(traj, safety=safety)
    c = compare(r, e)
    assert c.outcome != "false_positive"
    assert c.spurious.size == 0
    # a failing rounded cell contains its point, so the point's true class fails too
    assert np.all(e.point_classes[r.point_classes != OK] != OK)
    # and the same holds for single points on cell borders (ties)
    for p in r.points[:: max(1, len(r.points) // 5)]:
        q = np.round(p * 2) / 2
        pr, pe = validate_rounding(env, _at(*q), safety=safety), ExactValidator(env).validate(_at(*q), safety=safety)
        assert pr.ok or not pe.ok  # rounding may pass a touching point, but never fails a free one


@settings(max_examples=150, deadline=None)
@given(grid_and_trajectory(), st.booleans())
def test_exact_agrees_with_shapely(case, safety):
    env, traj = case
    ev = ExactValidator(env)
    v = ev.validate(traj, safety=safety)
    region = ev.region(safety=safety)
    if np.all(traj.degrees == 1):
        line = shapely.LineString(np.concatenate([traj.pieces[0][:1]] + [p[1:] for p in traj.pieces]))
        if traj.length > 0:
            assert shapely.intersects(region, line) == (not v.ok)
    if v.ok:
        t = np.linspace(0, 1, 4001)
        dense = np.concatenate([_bernstein(p, t) for p in traj.pieces])
        d = shapely.distance(region, shapely.LineString(dense))
        assert abs(d - v.clearance) < 1e-5
        assert abs(ev.clearance_flattened(traj, safety=safety) - v.clearance) < 2e-4


def test_catches_a_collision_between_samples():
    # a straight piece through a blocked square's corner, 0.01 cell long inside it
    env = Environment.from_ascii(ART_3x3)
    # y = 0.34x is inside [0.5,1.5]² for x ∈ [0.5/0.34, 1.5], i.e. t = x/2 ∈ [25/34, 3/4];
    # the piece has 22 sample steps (t = 16/22, 17/22 straddle it)
    t = _traj([[0.0, 0.0], [2.0, 0.68]])
    assert len(t.sample()) == 23
    assert _distance_to_forbidden(env, True, t.sample()).min() > 0  # no sample in it
    assert validate_rounding(env, t).ok
    e = ExactValidator(env).validate(t)
    assert not e.ok
    np.testing.assert_allclose(e.contact_intervals, [[0, 25 / 34, 3 / 4]], atol=1e-8)


# ------------------------------------------------------------- named disagreements
@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_disagreement_fixtures(name):
    env, traj, rounding, exact, loc = FIXTURES[name]()
    ev = ExactValidator(env)
    for safety in (True, False):
        r, e = validate_rounding(env, traj, safety=safety), ev.validate(traj, safety=safety)
        assert r.ok == rounding[safety] and e.ok == exact[safety], safety
        c = compare(r, e)
        want = {(True, False): "false_negative", (True, True): "agree_pass"}[(rounding[safety], exact[safety])]
        assert c.outcome == want
        if want == "false_negative":
            rows = e.contact_intervals[e.contact_intervals[:, 0] == loc["piece"]]
            assert len(rows) == 1
            _, a, b = rows[0]
            assert a == pytest.approx(loc["t_start"], abs=1e-4) and b == pytest.approx(loc["t_end"], abs=1e-4)
            np.testing.assert_allclose(e.contacts[0], loc["point"], atol=1e-4)
            np.testing.assert_array_equal(c.contact_intervals, e.contact_intervals)
            on = _on_forbidden(env, safety, traj.sample())
            if name.startswith("tie"):
                assert on.sum() == 1 and c.missed.tolist() == [int(np.flatnonzero(on)[0])]
                np.testing.assert_array_equal(traj.sample()[c.missed[0]], loc["point"])
            else:
                assert not on.any() and c.missed.size == 0  # strictly between samples


def test_compare_rejects_mismatched_verdicts():
    env = Environment.from_ascii(ART_3x3)
    t1, t2 = _traj([[0, 0], [2, 0]]), _traj([[0, 0], [0, 2]])
    ev = ExactValidator(env)
    with pytest.raises(PlanningError, match="different sample points"):
        compare(validate_rounding(env, t1), ev.validate(t2))
    with pytest.raises(PlanningError, match="safety"):
        compare(validate_rounding(env, t1, safety=True), ev.validate(t1, safety=False))
    with pytest.raises(PlanningError, match="expected"):
        compare(ev.validate(t1), validate_rounding(env, t1))


def test_compare_agree_outcomes():
    env = Environment.from_ascii(ART_3x3)
    ev = ExactValidator(env)
    free, hit = _traj([[0, 0], [2, 0]]), _traj([[0, 0], [2, 2]])
    assert compare(validate_rounding(env, free), ev.validate(free)).outcome == "agree_pass"
    c = compare(validate_rounding(env, hit), ev.validate(hit))
    assert c.outcome == "agree_fail" and c.contact_intervals.shape == (0, 3)
    assert isinstance(ev.validate(free), Verdict)


def test_monotone_splits_are_the_sorted_turning_points():
    # Oracle: the t in (0, 1) where x' = b_x + 2 c_x t or y' vanishes, with 0 and 1, sorted by Python.
    from planners.validate import _monotone_splits

    rng = np.random.default_rng(11)
    seen_both_orders = set()
    for _ in range(400):
        bx, by, cx, cy = rng.normal(size=4)
        if rng.random() < 0.1:
            cx = 0.0
        want = [0.0, 1.0]
        turns = [-b / (2.0 * c) for b, c in ((bx, cx), (by, cy)) if c != 0.0]
        want += [t for t in turns if 0.0 < t < 1.0]
        if len(want) == 4:
            seen_both_orders.add(want[2] < want[3])
        got = _monotone_splits(bx, by, cx, cy, np.empty(4))
        assert got.tolist() == sorted(want)
    assert seen_both_orders == {True, False}  # both turning points inside, in either order


def test_cubic_roots_find_every_root_in_the_interval_on_random_and_near_double_cubics():
    """The exact clearance's corner distances rest on _cubic_roots (safeguarded Newton on monotone
    brackets): every real root in [lo, hi] found — against the roots a cubic was built from (two
    of them 1e-6..1e-2 apart: a near-tangent corner), or numpy's companion-matrix roots of random
    cubics — and every root found is one (its residual at rounding level)."""
    from planners.validate import _cubic_roots

    rng = np.random.default_rng(7)
    out = np.empty(3)
    checked = 0
    for k in range(3000):
        if k % 3 == 0:  # (t - r)(t - r - d)(t - s), scaled
            r, d, s = rng.uniform(0.05, 0.9), 10.0 ** rng.uniform(-6, -2), rng.uniform(-3, 3)
            c = rng.uniform(0.1, 10.0) * np.poly([r, r + d, s])
            known, tol = [z for z in (r, r + d, s) if 1e-6 < z < 1 - 1e-6], 1e-8
        else:
            c = rng.normal(size=4) * 10.0 ** rng.uniform(-2, 2, size=4)
            c[0] = abs(c[0])
            z = np.roots(c)
            known, tol = [w.real for w in z if abs(w.imag) < 1e-12 and 1e-6 < w.real < 1 - 1e-6], 1e-7
            if len(known) > 1 and np.min(np.diff(sorted(known))) < 1e-3:
                continue  # numpy's own roots are not accurate enough to judge by
        n = _cubic_roots(c[0], c[1], c[2], c[3], 0.0, 1.0, out)
        got = list(out[:n])
        for w in known:
            assert got and min(abs(g - w) for g in got) < tol, (c, known, got)
            checked += 1
        scale = abs(c[0]) + abs(c[1]) + abs(c[2]) + abs(c[3])
        for g in got:
            assert 0.0 <= g <= 1.0
            assert abs(((c[0] * g + c[1]) * g + c[2]) * g + c[3]) <= 1e-11 * scale, (c, g)
    assert checked > 1500


@pytest.mark.parametrize("safety", [True, False])
def test_the_kernels_forbidden_bits_are_environment_forbidden(safety):
    """The validator kernels read an environment's classes through FORBIDDEN_BITS instead of its
    forbidden raster: every class code must be forbidden exactly when Environment.forbidden says so,
    and a curve's exact verdicts must equal those against that raster (the 0/1 raster path)."""
    from planners.grid import CLASS_NAMES, FORBIDDEN_BITS
    from planners.validate import _clearance_kernel, _clearance_of

    rng = np.random.default_rng(3)
    elev = np.where(rng.random((24, 31)) < 0.03, rng.integers(1, 101, size=(24, 31)), 0)
    env = Environment(elev, altitude=60, buffer=1)
    codes = np.unique(env.classes)
    assert len(codes) == len(CLASS_NAMES)  # every class occurs, so the mask below checks them all
    bits = FORBIDDEN_BITS[safety]
    np.testing.assert_array_equal((bits >> env.classes.astype(np.int64)) & 1, env.forbidden(safety=safety))
    raster = ExactValidator(env).forbidden(safety=safety)
    positive = 0
    for _ in range(40):
        traj = smooth(np.column_stack([rng.integers(0, 31, 3), rng.integers(0, 24, 3)]), "bezier2")
        got = _clearance_of(traj.coefficients, env.classes, bits, 0, traj.n_pieces, math.inf, 2)
        assert got == _clearance_kernel(traj.coefficients, raster)
        for rings in (0, 1):  # the first bound's reach changes the work, not the minimum (_RINGS)
            assert struct.pack("<d", _clearance_of(traj.coefficients, env.classes, bits, 0, traj.n_pieces, math.inf,
                                                   rings)) == struct.pack("<d", got)
        positive += got > 0
    assert positive >= 5  # free curves, whose clearance is a distance to the nearest forbidden square
