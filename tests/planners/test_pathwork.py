"""The work after the search, built once per path (issue #11): the same values, computed once.

Oracles: a numpy reference of the shape metrics (the formulas the compiled kernel replaced,
evaluated with numpy's own ufuncs), brute-force versions of the
clearance and max-deviation searches without their pruning, a per-point rounding oracle,
and runs smoothed without any sharing.
"""

from __future__ import annotations

import heapq
import math
import struct
import subprocess
import sys

import numpy as np
import pytest

from planners.bezier import DEFAULT_SMOOTHINGS, Trajectory
from planners.campaign_items import CampaignConfig, environment_for, items
from planners.grid import BLOCKED, BUFFER, Environment
from planners.metrics import (CONTINUITY_TOLERANCE, _max_deviation_kernel, _piece_bound, _segments, _subarc,
                              shape_metrics)
from planners.pathwork import PathWork
from planners.run import make_run
from planners.search import plan
from planners.smoothing import smooth
from planners.validate import (BLOCKED_HIT, BUFFER_HIT, OK, OUTSIDE, ExactValidator, _box_dist, _clearance_kernel,
                               _clearance_of, _monotone_splits, _part_square_dist, _true_classes, validate_rounding)


def _campaign_paths(envs: int = 4):
    cfg = CampaignConfig(envs=envs)
    out = []
    for it in items(cfg):
        env, start, goal, _ = environment_for(cfg, it)
        if start is None:
            continue
        res = plan(env, start, goal)
        if res.found:
            out.append((env, res.path))
    return out


PATHS = _campaign_paths()


# ------------------------------------------------------------------ sharing changes nothing
@pytest.mark.parametrize("k", range(len(PATHS)))
def test_shared_work_gives_what_each_approach_gives_alone(k):
    env, path = PATHS[k]
    work = PathWork(env, path, ExactValidator(env))
    for approach, driver in DEFAULT_SMOOTHINGS:
        shared = smooth(path, approach, env=env, driver=driver, work=work)
        alone = smooth(np.array(path), approach, env=env, driver=driver)  # a copy: no identity shortcut
        assert shared == alone
        assert shared.history == alone.history
        ev = ExactValidator(env)
        for safety in (True, False):
            assert work.verdict(shared, "rounding", safety) == validate_rounding(env, alone, safety=safety)
            assert work.verdict(shared, "exact", safety) == ev.validate(alone, safety=safety)
        assert work.metrics(shared) == shape_metrics(alone)


def test_a_curve_several_approaches_make_is_judged_once():
    env, path = PATHS[0]
    work = PathWork(env, path)
    b4 = smooth(path, "bezier4", env=env, work=work)
    ad = smooth(path, "adaptive", env=env, work=work)
    assert ad.history[0].pieces == b4.pieces  # adaptive starts from bezier4
    first = smooth(path, "adaptive_corner", env=env, work=work).history[0]
    assert all(np.array_equal(a, b) for a, b in zip(first.pieces, b4.pieces))
    assert work.rounding(b4) is work.rounding(smooth(path, "bezier4", env=env, work=work))
    assert work.exact_verdicts(b4)[0] is work.exact_verdicts(ad)[0] or ad.pieces is not b4.pieces
    assert len(work._curves) <= 4 + ad.iterations + 2 * len(work.corners)


def test_work_refuses_another_path_or_environment():
    from planners.errors import PlanningError

    env, path = PATHS[0]
    work = PathWork(env, path)
    with pytest.raises(PlanningError, match="another path"):
        smooth(path[:-1], "bezier1", work=work)
    with pytest.raises(PlanningError, match="another environment"):
        smooth(path, "adaptive", env=Environment.from_ascii("...\n..."), work=work)


def test_make_run_keeps_every_verdict_and_metric_of_the_unshared_pipeline():
    env, path = PATHS[1]
    run = make_run(env, tuple(map(int, path[0])), tuple(map(int, path[-1])), trace=False)
    ev = ExactValidator(env)
    for rec in run.approaches:
        traj = smooth(np.array(path), rec.trajectory.approach, env=env, driver=rec.trajectory.driver)
        assert rec.trajectory == traj
        assert rec.metrics == shape_metrics(traj)
        for (validator, safety), v in rec.verdicts.items():
            want = validate_rounding(env, traj, safety=safety) if validator == "rounding" else \
                ev.validate(traj, safety=safety)
            assert v == want


# ------------------------------------------------------------------ the two settings at once
def _rounding_oracle(env: Environment, pts: np.ndarray, safety: bool) -> np.ndarray:
    out = []
    for x, y in pts:
        c, r = int(np.rint(x)), int(np.rint(y))
        if not env.inside(c, r):
            out.append(OUTSIDE)
        elif env.classes[r, c] == BLOCKED:
            out.append(BLOCKED_HIT)
        elif env.classes[r, c] == BUFFER and safety:
            out.append(BUFFER_HIT)
        else:
            out.append(OK)
    return np.array(out, dtype=np.uint8)


@pytest.mark.parametrize("k", range(0, len(PATHS), 3))
def test_rounding_both_settings_against_a_per_point_oracle(k):
    env, path = PATHS[k]
    for approach in ("bezier1", "bezier4"):
        traj = smooth(path, approach)
        for safety in (True, False):
            v = validate_rounding(env, traj, safety=safety)
            want = _rounding_oracle(env, traj.sample(), safety)
            assert np.array_equal(v.point_classes, want) and v.ok == (not want.any())


def test_true_classes_on_borders_and_corners():
    """Points on cell borders and corners (x + ½ integral) lie in two or four closed squares."""
    env = Environment.from_ascii("....\n.#..\n....", buffer=1)  # (1, 1) blocked, the rest of the map its buffer but (3, *)
    pts = np.array([[0.5, 0.5], [1.5, 1.5], [0.5, 0.0], [2.5, 1.0], [3.0, 1.0], [2.49, 2.5], [-0.5, -0.5],
                    [-0.6, 0.0], [1.0, 0.5], [0.0, 0.0], [2.5, 2.5], [1.5, 2.6]])
    got = _true_classes(pts, env.classes)
    for safety, row in ((True, got[0]), (False, got[1])):
        for (x, y), cls in zip(pts, row):
            hit = set()
            for r in range(-1, 4):
                for c in range(-1, 4):
                    if c - 0.5 <= x <= c + 0.5 and r - 0.5 <= y <= r + 0.5:
                        hit.add("out" if not env.inside(c, r) else int(env.classes[r, c]))
            want = (BLOCKED_HIT if BLOCKED in hit else BUFFER_HIT if (BUFFER in hit and safety)
                    else OUTSIDE if "out" in hit else OK)
            assert cls == want, (x, y, safety)


def _true_class_oracle(env: Environment, x: float, y: float, safety: bool) -> int:
    """The true class by brute force: every closed square that holds the point."""
    hit = set()
    for r in range(int(math.floor(y)) - 1, int(math.floor(y)) + 3):
        for c in range(int(math.floor(x)) - 1, int(math.floor(x)) + 3):
            if c - 0.5 <= x <= c + 0.5 and r - 0.5 <= y <= r + 0.5:
                hit.add("out" if not env.inside(c, r) else int(env.classes[r, c]))
    return (BLOCKED_HIT if BLOCKED in hit else BUFFER_HIT if (BUFFER in hit and safety)
            else OUTSIDE if "out" in hit else OK)


def test_one_pass_gives_both_validators_classes_on_borders_ties_and_inside():
    """The judge kernel's classes (one look-up for a point strictly inside a square, the full
    rules on a border) against the per-point rounding oracle and the brute-force true class:
    points inside cells, on cell borders and corners (x + ½ integral, where rint ties to even
    and two or four squares hold the point), off the map, next to blocked and buffer cells.
    Treating a border point as inside its floor(x + ½) cell, or rounding half up, fails it."""
    from planners.validate import _NO_JUDGED, _sample_classes

    env = Environment.from_ascii("#....\n.....\n..#..\n.....", buffer=1)
    rng = np.random.default_rng(5)
    inside = rng.uniform(-1.0, 5.0, size=(300, 2))
    halves = np.arange(-1.5, 6.0, 0.5)
    grid = np.array([(x, y) for x in halves for y in halves])  # borders, corners, centres, ties
    mixed = np.column_stack([rng.choice(halves, 200), rng.uniform(-1.0, 5.0, 200)])
    pts = np.concatenate([inside, grid, mixed, mixed[:, ::-1]])
    fl = np.concatenate([rng.random(3), pts.ravel()])
    cls, bad_with, bad_without, hit_with, hit_without = _sample_classes(fl, 3, len(pts), env.classes, 0, 0,
                                                                        _NO_JUDGED[3], 0)
    for safety, row in ((True, 0), (False, 1)):
        want = _rounding_oracle(env, pts, safety)
        assert np.array_equal(cls[row], want), safety
        assert (bad_with, bad_without)[row] == int(np.count_nonzero(want))
        truth = np.array([_true_class_oracle(env, x, y, safety) for x, y in pts], dtype=np.uint8)
        assert np.array_equal(cls[2 + row], truth), safety
        assert (hit_with, hit_without)[row] == int(np.count_nonzero(truth))  # what proves a contact
    assert len(grid) > 200 and np.any(cls[0] != cls[2])  # the borders did make the validators differ


# ------------------------------------------------------------------ pruned searches, brute force
def _clearance_brute(power: np.ndarray, forb: np.ndarray) -> float:
    """min over every monotone part and every forbidden square (and the outside) of the exact distance."""
    h, w = forb.shape
    best = math.inf
    roots, splits = np.empty(3), np.empty(4)
    rows, cols = np.nonzero(forb)
    for p in range(power.shape[0]):
        (ax, ay), (bx, by), (cx, cy) = power[p]
        sp = _monotone_splits(bx, by, cx, cy, splits).copy()
        for s0, s1 in zip(sp[:-1], sp[1:]):
            for t in (s0, s1):
                x, y = ax + t * (bx + t * cx), ay + t * (by + t * cy)
                best = min(best, x + 0.5, w - 0.5 - x, y + 0.5, h - 0.5 - y)
            for r, c in zip(rows.tolist(), cols.tolist()):
                best = min(best, _part_square_dist(ax, ay, bx, by, cx, cy, s0, s1, c, r, roots))
    return max(best, 0.0)


@pytest.mark.parametrize("k", range(0, len(PATHS), 2))
def test_clearance_is_the_minimum_over_every_square(k):
    env, path = PATHS[k]
    ev = ExactValidator(env)
    for approach in ("bezier1", "bezier2", "bezier3", "bezier4"):
        traj = smooth(path, approach)
        for safety in (True, False):
            if not ev.validate(traj, safety=safety).ok:
                continue
            forb = ev.forbidden(safety=safety)
            assert _clearance_kernel(traj.coefficients, forb) == _clearance_brute(traj.coefficients, forb)


def _max_deviation_brute(ctrl: np.ndarray, poly: np.ndarray, tol: float) -> float:
    """The branch and bound of :func:`planners.metrics._max_deviation_kernel` with every segment at every step."""
    nseg = max(len(poly) - 1, 1)
    every = np.arange(nseg)
    best, heap = 0.0, []
    for i in range(ctrl.shape[0]):
        fa, fb, ub = _subarc(ctrl, i, 0.0, 1.0, poly, every, nseg)
        best = max(best, fa, fb)
        heapq.heappush(heap, (-ub, i, 0.0, 1.0))
    while heap:
        neg, i, t0, t1 = heapq.heappop(heap)
        if -neg <= best + tol:
            break
        tm = 0.5 * (t0 + t1)
        if not t0 < tm < t1:
            continue
        for lo, hi in ((t0, tm), (tm, t1)):
            fa, fb, ub = _subarc(ctrl, i, lo, hi, poly, every, nseg)
            best = max(best, fa, fb)
            if ub > best + tol:
                heapq.heappush(heap, (-ub, i, lo, hi))
    return best


@pytest.mark.parametrize("k", range(0, len(PATHS), 2))
def test_max_deviation_looks_at_the_segments_that_matter(k):
    env, path = PATHS[k]
    for approach in ("bezier1", "bezier2", "bezier4"):
        traj = smooth(path, approach)
        poly = traj.path.astype(np.float64)
        # the branch and bound alone (no interval solved in closed form): the same as over every segment
        assert _max_deviation_kernel(traj._ctrl, traj._power, poly, 1e-10, 0.0) == \
            _max_deviation_brute(traj._ctrl, poly, 1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_piece_bound_is_the_bound_over_every_segment_and_keeps_what_sub_arcs_need(seed):
    rng = np.random.default_rng(seed)
    poly = np.cumsum(rng.integers(-3, 4, (12, 2)), axis=0).astype(np.float64)
    ctrl = np.empty((8, 3, 2))
    for i in range(8):  # pieces near the polyline, far from most of its segments; small ones, whose
        a = poly[rng.integers(0, 12)] + rng.normal(0, 1.5, 2)  # box is about as far as their points
        ctrl[i] = a + rng.normal(0, 2.0 if i % 2 else 0.05, (3, 2))
    nseg = len(poly) - 1
    every = np.arange(nseg)
    near = np.empty(nseg, dtype=np.int64)
    seg = _segments(poly)
    assert np.array_equal(seg[:, :4], np.column_stack([poly[:-1], np.diff(poly, axis=0)]))
    assert np.array_equal(seg[:, 4], seg[:, 2] ** 2 + seg[:, 3] ** 2)
    assert np.array_equal(seg[:, 5:], np.column_stack([np.minimum(poly[:-1, 0], poly[1:, 0]), np.maximum(
        poly[:-1, 0], poly[1:, 0]), np.minimum(poly[:-1, 1], poly[1:, 1]), np.maximum(poly[:-1, 1], poly[1:, 1])]))
    for i in range(8):
        first = None
        for start in range(nseg):  # whichever segment the visit starts from: the same bound and near set
            fa, fb, ub, m, jb = _piece_bound(ctrl, i, poly, seg, near, start)
            assert (fa, fb, ub) == _subarc(ctrl, i, 0.0, 1.0, poly, every, nseg)
            assert m >= 1 and np.all(np.diff(near[:m]) > 0)
            assert fb == min(_subarc(ctrl, i, 1.0, 1.0, poly, np.array([j]), 1)[1] for j in range(nseg))
            assert fb == _subarc(ctrl, i, 1.0, 1.0, poly, np.array([jb]), 1)[1]  # jb: a segment nearest P(1)
            if first is None:
                first = near[:m].copy()
            assert np.array_equal(near[:m], first), start
        for t0, t1 in rng.random((20, 2)):
            lo, hi = min(t0, t1), max(t0, t1)
            assert _subarc(ctrl, i, lo, hi, poly, near[:m].copy(), m) == _subarc(ctrl, i, lo, hi, poly, every, nseg)


def _random_curve(rng, lo: float, hi: float) -> np.ndarray:
    """Power coefficients of three joined, sharply bent quadratic pieces around a point in [lo, hi]²."""
    ctrl = rng.uniform(lo, hi, 2) + rng.normal(0.0, 2.0, (3, 3, 2))
    ctrl[1:, 0] = ctrl[:-1, 2]
    coef = np.stack([ctrl[:, 0], 2.0 * (ctrl[:, 1] - ctrl[:, 0]), ctrl[:, 0] - 2.0 * ctrl[:, 1] + ctrl[:, 2]], axis=1)
    return np.ascontiguousarray(coef)


def test_clearance_of_bent_pieces_near_squares_is_the_minimum_over_every_square():
    # sharply bent quadratic pieces among dense squares: the pruning by the quarters' chords
    # (and by the chord) is tested where the curve's sag is large
    # (a bound that ignored the quarters' sag fails on 7 of these curves)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(4000):
        forb = (rng.random((14, 14)) < 0.15).astype(np.uint8)
        coef = _random_curve(rng, 5.5, 8.5)
        got = _clearance_kernel(coef, forb)
        if got > 0.0:  # free: the exact minimum (a curve in contact has 0.0, from the contact walk's side)
            assert got == _clearance_brute(coef, forb)
            checked += 1
    assert checked > 400
    # sparse squares, most farther than 2 cells from the curve: the search widens in rounds
    far = 0
    for _ in range(200):
        forb = (rng.random((30, 30)) < 0.01).astype(np.uint8)
        coef = _random_curve(rng, 12.0, 18.0)
        got = _clearance_kernel(coef, forb)
        if got > 0.0:
            assert got == _clearance_brute(coef, forb)
            far += got > 2.0
    assert far > 50



def test_clearance_with_a_nan_bound_is_the_clearance_without_one():
    """A nan bound (a run whose clearance was not measured) is no bound: the search ends with the
    clearance. Without that, its radius, min(2, nan), never reaches the bound: it looped for ever,
    so the check runs in a child process with a time limit (a hang fails it)."""
    code = ("import math, numpy as np\n"
            "from planners.validate import _clearance_of\n"
            "forb = np.zeros((8, 8), dtype=np.uint8); forb[3, 3] = 1\n"
            "coef = np.array([[[1.0, 1.0], [5.0, 0.5], [0.0, 0.0]]])\n"
            "a = _clearance_of(coef, forb, 2, 0, 1, math.nan, 2); b = _clearance_of(coef, forb, 2, 0, 1, math.inf, 2)\n"
            "print(a == b and 0.0 < a < 3.0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "True", out.stderr[-2000:]


def test_clearance_taken_in_runs_of_pieces_is_the_clearance_of_all():
    # the judge kernel measures a run of pieces another curve shares first, the rest after it with
    # that run's value as the bound: the minimum must be the one-pass value, bit for bit, wherever
    # the run lies (a bound that pruned a nearer square, or a run measured twice short, fails it)
    rng = np.random.default_rng(11)
    split = 0
    for _ in range(600):
        forb = (rng.random((16, 16)) < 0.12).astype(np.uint8)
        coef = np.concatenate([_random_curve(rng, 5.0, 11.0) for _ in range(2)])
        whole = _clearance_kernel(coef, forb)
        for (lo, hi), rings in zip(((0, 6), (1, 5), (2, 4), (3, 3), (0, 1), (5, 6)), (2, 0, 1, 2, 0, 2)):
            # bits 2: the raster's 1s are forbidden; rings: the first bound's reach (the work, not the minimum)
            run = _clearance_of(coef, forb, 2, lo, hi, math.inf, rings)
            got = _clearance_of(coef, forb, 2, hi, 6, _clearance_of(coef, forb, 2, 0, lo, run, rings), rings)
            assert struct.pack("<d", got) == struct.pack("<d", whole), (lo, hi, rings)
            split += 0.0 < got < run
    assert split > 50  # the other pieces were nearer than the run: the bound did not end the search


def _dense_paths():
    """Zigzag paths across dense maps (contacts on the first, the last and the middle segments,
    or none), each with an ExactValidator: where partners' shared pieces matter."""
    rng = np.random.default_rng(3)
    out = []
    for k in range(40):
        size = int(rng.integers(12, 30))
        elev = np.where(rng.random((size, size)) < (0.02 if k % 4 == 0 else 0.12), 100, 0).astype(np.int16)
        env = Environment(elev, buffer=int(k % 2))
        pts = [rng.integers(0, size, 2)]
        while len(pts) < 3 + k % 8:
            q = rng.integers(0, size, 2)
            if not np.array_equal(q, pts[-1]):
                pts.append(q)
        out.append((env, np.array(pts, dtype=np.int64)))
    return out


def _kernel_bits(kept: tuple) -> tuple:
    """What a judge kernel call gave (:func:`planners.validate._judge`'s third result) but its ``lo``, to compare."""
    return tuple(v.tobytes() if isinstance(v, np.ndarray) else struct.pack("<d", v) if isinstance(v, float) else v
                 for v in kept[1:7])


@pytest.mark.parametrize("order", [("bezier1", "bezier2", "bezier3", "bezier4"),
                                   ("bezier4", "bezier3", "bezier2", "bezier1")])
def test_partners_take_the_pieces_they_share_bit_for_bit(order):
    # bezier1/bezier3 and bezier2/bezier4 share all pieces but those at the path's ends: the one
    # judged second copies its partner's samples, classes and contacts of those pieces and reuses
    # their clearance; every array and number must be what judging it alone gives
    from planners.validate import _judge

    seen = {"taken": 0, "contact inside": 0, "contact outside only": 0, "free": 0}
    for env, path in _dense_paths() + PATHS:
        work = PathWork(env, path, ExactValidator(env))
        for approach in order:
            traj = work.trajectory(approach, work.plain(approach))
            curve = work._judged(work._curve(traj), traj)
            alone = smooth(np.array(path), approach)
            rounding, exact, kept = _judge(env.classes, alone)
            assert curve.rounding == rounding and curve.exact == exact, approach
            for mine, theirs in zip(curve.rounding + curve.exact, rounding + exact):
                assert struct.pack("<d", mine.clearance) == struct.pack("<d", theirs.clearance)
            if curve.shares is None:
                continue
            assert _kernel_bits(curve.judged) == _kernel_bits(kept), approach
            partner = work._named.get(curve.shares[0])
            if partner is None or work._of_ctrl[id(partner.ctrl)].judged is None:
                continue  # judged first: nothing to take
            seen["taken"] += 1
            _, lo, hi = curve.shares
            inside = [iv for v in exact for iv in v.contact_intervals[:, 0].tolist() if lo <= iv < hi]
            key = "contact inside" if inside else "free" if exact[1].ok else "contact outside only"
            seen[key] += 1
    assert min(seen.values()) >= 5, seen


# ------------------------------------------------------------------ compiled metrics vs numpy
def _angle(u, v):
    return np.arctan2(np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]), np.sum(u * v, axis=-1))


def _numpy_reference(traj: Trajectory) -> dict:
    """The shape metrics as numpy evaluated them before the kernel (same formulas, numpy's ufuncs)."""
    n = traj.n_pieces
    B, C = traj.coefficients[:, 1], traj.coefficients[:, 2]
    cc = np.sum(C * C, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        tstar = np.where(cc > 0, np.clip(-np.sum(B * C, axis=1) / (2.0 * cc), 0.0, 1.0), 0.0)
    kmax = np.where(traj.degrees == 1, 0.0, traj.curvature(np.arange(n), tstar))
    turn = _angle(B, B + 2.0 * C)
    bxc = B[:, 0] * C[:, 1] - B[:, 1] * C[:, 0]
    turn = np.where((bxc == 0.0) & (np.sum(B * (B + 2.0 * C), axis=1) < 0.0), math.pi, turn)
    i = np.arange(n - 1)
    v1, v0 = traj.derivative(i, 1.0), traj.derivative(i + 1, 0.0)
    sp1, sp0 = np.hypot(*v1.T), np.hypot(*v0.T)
    tjump = np.where((sp1 == 0.0) | (sp0 == 0.0), np.nan, _angle(v1, v0))
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(sp0 > 0.0, sp1 / np.where(sp0 > 0, sp0, 1.0), np.nan)
    k0, k1 = traj.curvature(i + 1, 0.0), traj.curvature(i, 1.0)
    return {"length": float(sum(_lengths_reference(traj))), "max_curvature": float(kmax.max()),
            "total_heading_change": float(turn.sum() + np.nansum(tjump)),
            "joint_gap": np.hypot(*(traj.evaluate(i, 1.0) - traj.evaluate(i + 1, 0.0)).T),
            "joint_tangent_jump": tjump, "joint_speed_ratio": ratio, "joint_curvature_jump": np.abs(k0 - k1),
            "curvature_scale": np.maximum(np.abs(k0), np.abs(k1))}


def _lengths_reference(traj: Trajectory) -> list[float]:
    from planners.bezier import quadratic_arc_length

    return [quadratic_arc_length(*p) if len(p) == 3 else float(np.hypot(*(p[1] - p[0]))) for p in traj.pieces]


#: The documented agreement of the compiled metrics with numpy's ufuncs (docs/design.md, metrics).
ULPS = 4


def _ulps(a, b, scale=None) -> float:
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    s = np.maximum(np.abs(a), np.abs(b)) if scale is None else np.atleast_1d(scale)
    return float(np.max(np.where(same, 0.0, np.abs(a - b) / np.spacing(np.maximum(s, 1e-300))), initial=0.0))


@pytest.mark.parametrize("k", range(len(PATHS)))
def test_compiled_metrics_agree_with_numpy_within_the_documented_ulps(k):
    env, path = PATHS[k]
    for approach, driver in DEFAULT_SMOOTHINGS:
        traj = smooth(path, approach, env=env, driver=driver)
        m, ref = shape_metrics(traj), _numpy_reference(traj)
        assert _ulps(m.length, traj.length) == 0.0
        for name in ("length", "max_curvature", "total_heading_change"):
            assert _ulps(getattr(m, name), ref[name]) <= ULPS, name
        for name in ("joint_gap", "joint_tangent_jump", "joint_speed_ratio"):
            assert _ulps(getattr(m, name), ref[name]) <= ULPS, name
        # a difference of two curvatures: its error is that of the curvatures, not of the difference
        assert _ulps(m.joint_curvature_jump, ref["joint_curvature_jump"], ref["curvature_scale"]) <= ULPS
        tol = CONTINUITY_TOLERANCE
        assert m.g1 == bool(np.all(ref["joint_gap"] <= tol) and np.all(np.nan_to_num(ref["joint_tangent_jump"], nan=np.inf) <= tol))


def test_the_kernels_sum_as_numpy_sums():
    """_np_sum is numpy's pairwise summation to the bit (the metrics' length must equal
    ``Trajectory.length``, a numpy sum): every length up to its 128 (blocks of 8, the rest in
    order), values over 20 orders of magnitude, at an offset into a larger array; nan beyond,
    where the metrics take numpy's own sums. Summing in order, or in blocks of 4, fails it."""
    from planners.metrics import _np_sum

    rng = np.random.default_rng(11)
    for n in range(129):
        a = rng.random(n) * 10.0 ** rng.integers(-10, 10, n)
        b = np.concatenate([rng.random(3), a, rng.random(2)])
        assert np.float64(_np_sum(b, 3, n)).tobytes() == np.float64(a.sum()).tobytes(), n
    assert math.isnan(_np_sum(rng.random(140), 3, 129))


def test_metrics_of_a_curve_of_more_than_128_pieces_sum_as_numpy():
    """Past the kernel's 128 values the metrics take numpy's sums: length and heading still equal
    the numpy evaluation to the bit (a zigzag of 80 corners: bezier4 has 241 pieces)."""
    path = np.array([[i, (i % 2) * 3] for i in range(81)], dtype=np.int64)
    traj = smooth(path, "bezier4")
    assert traj.n_pieces > 128
    m = shape_metrics(traj)
    assert m.length == traj.length
    ref = _numpy_reference(traj)
    assert _ulps(m.total_heading_change, ref["total_heading_change"]) <= ULPS
    assert not math.isnan(m.total_heading_change)


def test_work_finds_the_segments_and_corners_of_paths_with_repeated_waypoints():
    """PathWork's non-zero segments and corners, against a hand-worked path: repeats at the
    start, inside and at the end, one corner straight (collinear), and a lone point."""
    path = np.array([[0, 0], [0, 0], [2, 0], [2, 0], [2, 0], [2, 3], [4, 3], [6, 3], [6, 3]])
    work = PathWork(None, path)
    assert work.segments.tolist() == [1, 4, 5, 6]  # (0,0)->(2,0), (2,0)->(2,3), ->(4,3), ->(6,3)
    assert work.corners.tolist() == [2, 5, 6]  # (2,0) first reached at 2, (2,3) at 5, (4,3) at 6
    assert work.segments.dtype == work.corners.dtype == np.int64
    lone = PathWork(None, [[1, 1], [1, 1]])
    assert lone.segments.tolist() == [] and lone.corners.tolist() == []


# ------------------------------------------------------------------ the plain layouts, the ranges
_PLAIN_PATHS = [
    [[0, 0], [0, 0], [2, 0], [2, 0], [2, 0], [2, 3], [4, 3], [6, 3], [6, 3]],  # repeats at the ends and inside
    [[0, 0], [3, 0]],  # a lone segment: one linear piece, no fractions used
    [[0, 0], [3, 0], [3, 0]],  # a lone segment and a repeat
    [[0, 0], [3, 0], [3, 4]],  # two segments: bezier1/2 insert nothing
    [[0, 0], [3, 0], [3, 4], [7, 4]],  # three: bezier1/2 only on the middle one
    [[2, 2]],  # a lone point
] + [p.tolist() for _, p in PATHS]


@pytest.mark.parametrize("path", _PLAIN_PATHS)
@pytest.mark.parametrize("approach", ["bezier1", "bezier2", "bezier3", "bezier4"])
def test_plain_layouts_follow_flat_plain_fractions(path, approach):
    """PathWork.plain lays out a fixed approach's points with lists; the oracle is the rule of
    planners.bezier.flat_plain_fractions built through the generic construction (fractions as
    views of F, from the kernel's segment ranges): the same curve, the same arrays."""
    from planners.bezier import _construct, flat_plain_fractions

    work = PathWork(None, path)
    built = work.plain(approach)
    F, counts = flat_plain_fractions(approach, work.segments, max(len(work.path) - 1, 0))
    assert work.build(F, counts) is built  # the same flat fractions and counts, to the byte: one curve
    want = _construct(work.path, F.copy(), counts)
    assert len(built.pieces) == len(want.pieces)
    assert all(a.shape == b.shape and np.array_equal(a, b) and not a.flags.writeable
               for a, b in zip(built.pieces, want.pieces))
    assert len(built.fractions) == len(want.fractions) == max(len(path) - 1, 0)
    for a, b in zip(built.fractions, want.fractions):
        assert a.dtype == np.float64 and a.shape == b.shape and np.array_equal(a, b) and not a.flags.writeable
    for name in ("corners", "ctrl", "deg", "power"):
        assert np.array_equal(getattr(built, name), getattr(want, name))


def test_construction_uses_the_fractions_of_non_zero_segments_only():
    """Hand-worked: points on a zero-length segment are ignored, and a lone segment uses none."""
    from planners.bezier import _construct

    path = np.array([[0, 0], [2, 0], [2, 0], [2, 2], [5, 2]], dtype=np.int64)
    built = _construct(path, np.array([0.25, 0.75, 0.5, 0.5, 0.5]), np.array([2, 1, 1, 1], dtype=np.int64))
    assert [f.tolist() for f in built.fractions] == [[0.25, 0.75], [], [0.5], [0.5]]
    assert [p.tolist() for p in built.pieces] == [
        [[0.0, 0.0], [0.5, 0.0]], [[0.5, 0.0], [1.5, 0.0]], [[1.5, 0.0], [2.0, 0.0], [2.0, 1.0]],
        [[2.0, 1.0], [2.0, 2.0], [3.5, 2.0]], [[3.5, 2.0], [5.0, 2.0]]]
    assert built.corners.tolist() == [-1, -1, 1, 3, -1] and built.deg.tolist() == [1, 1, 2, 2, 1]
    lone = _construct(np.array([[0, 0], [3, 0], [3, 0]], dtype=np.int64), np.array([0.25, 0.75, 0.5]),
                      np.array([2, 1], dtype=np.int64))
    assert [f.tolist() for f in lone.fractions] == [[], []]
    assert [p.tolist() for p in lone.pieces] == [[[0.0, 0.0], [3.0, 0.0]]]


def test_adaptive_approaches_share_iteration_zero_only_when_it_is_the_same():
    """A run whose bezier4 passes the rounding validator but not the exact one (found in the default
    campaign): the rounding-driven approaches share one iteration-0 step, the exact-driven one has its
    own, failed, step; each equals the step smoothing alone makes."""
    from planners.campaign_items import reproduce_run

    run = reproduce_run(CampaignConfig().seed, 17, size=100)
    b4 = run.approach("bezier4")
    assert b4.verdicts[("rounding", True)].ok and not b4.verdicts[("exact", True)].ok
    ad, ac, ace = (run.approach(n).trajectory for n in ("adaptive", "adaptive_corner", "adaptive_corner_exact"))
    assert ad.history[0] is ac.history[0] and ad.history[0].ok
    assert ace.history[0] is not ad.history[0] and not ace.history[0].ok
    for traj in (ad, ac, ace):
        alone = smooth(np.array(run.search.path), traj.approach, env=run.env, driver=traj.driver)
        assert traj.history == alone.history
        assert traj.history[0].pieces is b4.trajectory.pieces and traj.history[0].tightened.tolist() == []


def test_samples_verdicts_and_metrics_arrays_are_read_only_however_they_were_made():
    """The samples (points, pieces, parameters, arc lengths) reach a trajectory two ways — sampled
    on their own, or adopted from the judge kernel's output — and both must leave them read-only,
    as every verdict's and metrics' array and the construction's (control points, degrees,
    coefficients, corners, pieces): the kernels hand most of them back read-only, without a
    ``setflags`` in Python (:mod:`planners.frozen`)."""
    env = Environment.from_ascii("......\n.#....\n....#.\n......")
    path = [[0, 0], [5, 0], [5, 3], [0, 3]]
    alone = smooth(path, "bezier2")
    work = PathWork(env, path)
    judged = smooth(path, "bezier2", work=work)
    verdicts = work.rounding(judged) + work.exact_verdicts(judged)
    arrays = [alone.sample(), *alone.sample_params(), alone.arc_lengths(),
              judged.sample(), *judged.sample_params(), judged.arc_lengths()]
    for v in verdicts:
        arrays += [v.points, v.point_classes, v.contacts, v.contact_intervals]
    m = work.metrics(judged)
    arrays += [m.joint_gap, m.joint_tangent_jump, m.joint_speed_ratio, m.joint_curvature_jump]
    for t in (alone, judged):  # the construction's arrays (the kernel hands them back read-only: planners.frozen)
        arrays += [t.coefficients, t._deg, t._ctrl, t._b.corners, *t.pieces]
    assert np.array_equal(alone.sample(), judged.sample())
    assert all(not a.flags.writeable for a in arrays)
    with pytest.raises(ValueError):
        judged.sample()[0, 0] = 1.0


def _random_pieces(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` joined quadratic pieces with random control points (ctrl, power), in a 12-cell box."""
    pts = rng.uniform(0.0, 12.0, size=(2 * n + 1, 2))
    ctrl = np.stack([pts[0:-1:2], pts[1::2], pts[2::2]], axis=1)
    power = np.stack([ctrl[:, 0], 2.0 * (ctrl[:, 1] - ctrl[:, 0]), ctrl[:, 0] - 2.0 * ctrl[:, 1] + ctrl[:, 2]], axis=1)
    return np.ascontiguousarray(ctrl), np.ascontiguousarray(power)


@pytest.mark.parametrize("seed", range(6))
def test_max_deviation_solved_in_closed_form_is_the_maximum(seed):
    """Intervals of the branch and bound solved in closed form (_interval_max) must give the
    maximum distance to the polyline: against the branch and bound alone run to 1e-13 (its value
    attained, within 1e-13 of the maximum), never below it by more than the tolerance and never
    above it beyond rounding, on random curves against random polylines (feet past segment ends,
    curves crossing lines and on the outer side of corners: every condition the closed form
    checks) and on the smoothed paths of random maps."""
    from planners.metrics import DEVIATION_TOLERANCE, _CLOSED_WIDTH

    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(60):
        ctrl, power = _random_pieces(rng, int(rng.integers(1, 6)))
        poly = rng.uniform(0.0, 12.0, size=(int(rng.integers(2, 8)), 2))
        if rng.random() < 0.3:
            poly = np.round(poly)  # integral corners, as grid paths have
        cases.append((ctrl, power, poly))
    for env, path in PATHS[seed::6]:
        for approach in ("bezier1", "bezier2", "bezier3", "bezier4"):
            traj = smooth(path, approach)
            cases.append((traj._ctrl, traj._power, traj.path.astype(np.float64)))
    closed_used = 0
    for ctrl, power, poly in cases:
        got = _max_deviation_kernel(ctrl, power, poly, DEVIATION_TOLERANCE, _CLOSED_WIDTH)
        plain = _max_deviation_kernel(ctrl, power, poly, DEVIATION_TOLERANCE, 0.0)
        oracle = _max_deviation_kernel(ctrl, power, poly, 1e-13, 0.0)
        assert oracle - DEVIATION_TOLERANCE <= got <= oracle + 1e-12, (got, oracle)
        closed_used += got != plain
    assert closed_used >= 8  # the closed form decided some of them (their values differ from the halving's)


# ------------------------------------------------------------------ the adaptive drivers' light check
def _light_cases():
    """Curves of campaign paths (every fixed approach, equal points 3-6, corner levels) and of an
    axis-aligned path whose samples fall on cell borders (ties), next to blocked and buffer cells."""
    from planners.smoothing import _corner_fractions, _equal_fractions

    border = Environment.from_ascii("#.......\n........\n..#.....\n.....#..\n........", buffer=1)
    cases = [(border, np.array([[1, 1], [7, 1], [7, 4], [0, 4]], dtype=np.int64))] + PATHS
    out = []
    for env, path in cases:
        work = PathWork(env, path)
        built = [work.plain(a) for a in ("bezier1", "bezier2", "bezier3", "bezier4")]
        built += [work.build(*_equal_fractions(work, k)) for k in range(3, 7)]
        if work._corners:
            built.append(work.build(*_corner_fractions(work, [j % 3 for j in range(len(work._corners))])))
        out += [(env, work, b) for b in built]
    return out


def test_the_drivers_light_rounding_check_fails_the_pieces_the_rounding_verdict_fails():
    """:func:`planners.validate._rounding_failures` (an adaptive rounding driver's check of a curve
    it has not judged) against the per-point rounding oracle on the curve's own samples: the same
    failing pieces, with and without the safety feature, and their first alone with ``first``;
    and the verdict ``PathWork.failing_pieces`` gives once the curve is judged agrees. Sampling
    other points, rounding a tie half up, or stopping at the first failing piece without ``first``
    fails it."""
    from planners.validate import _rounding_failures

    several = ties = 0
    for env, work, built in _light_cases():
        traj = work.trajectory("bezier4", built)
        pts = traj.sample()
        piece, _ = traj.sample_params()
        ties += int(np.count_nonzero(np.any(np.abs(pts - np.floor(pts) - 0.5) == 0.0, axis=1)))
        for safety in (True, False):
            want = sorted(set(piece[_rounding_oracle(env, pts, safety) != OK].tolist()))
            got = _rounding_failures(built.ctrl, built.deg, built.power, env.classes, safety, False)
            assert got.tolist() == want and not got.flags.writeable
            assert _rounding_failures(built.ctrl, built.deg, built.power, env.classes, safety, True).tolist() == want[:1]
            assert work.failing_pieces(built, "rounding", safety) == want  # light: not judged yet
            several += len(want) > 1
    for env, work, built in _light_cases():  # judged first: the pieces from the verdict
        traj = work.trajectory("bezier4", built)
        for safety in (True, False):
            v = work.verdict_of(built, "rounding", safety)
            assert work.failing_pieces(built, "rounding", safety) == sorted(set(
                traj.sample_params()[0][v.point_classes != OK].tolist()))
            assert (work.failing_pieces(built, "rounding", safety) == []) == v.ok
            iv = work.verdict_of(built, "exact", safety).contact_intervals
            assert work.failing_pieces(built, "exact", safety) == sorted(set(iv[:, 0].astype(int).tolist()))
    assert several >= 8 and ties > 100, (several, ties)  # curves failing on several pieces, and samples on borders
    # a tie that decides: the first point (4.5, 1) rounds to even, (4, 1), a buffer cell; half up it
    # would be (5, 1), open, as every other sample of the piece
    from planners.bezier import _NO_FRACTIONS, _NO_PIECES, _sample_kernel

    env = Environment.from_ascii("...#....\n........\n........", buffer=1)
    ctrl = np.array([[[4.5, 1.0], [5.25, 1.0], [6.0, 1.0]]])
    power = np.array([[[4.5, 1.0], [1.5, 0.0], [0.0, 0.0]]])
    deg = np.array([1], dtype=np.int64)
    for a in (ctrl, power, deg):
        a.setflags(write=False)
    fl, idx = _sample_kernel(ctrl, deg, power, 0, 0, 0, _NO_FRACTIONS, _NO_PIECES)[:2]
    pts = fl[1:1 + 2 * len(idx)].reshape(-1, 2)
    assert _rounding_oracle(env, pts, True).tolist() == [BUFFER_HIT] + [OK] * (len(pts) - 1)
    assert _rounding_failures(ctrl, deg, power, env.classes, True, False).tolist() == [0]
    assert _rounding_failures(ctrl, deg, power, env.classes, False, False).tolist() == []


# ------------------------------------------------------------------ the fixed approaches in one call
def _repeat_first(path: np.ndarray) -> np.ndarray:
    return np.concatenate([path[:1], path])  # a zero-length first segment


@pytest.mark.parametrize("k", range(len(PATHS)))
def test_the_fixed_curves_made_in_one_call_are_those_made_one_by_one(k, monkeypatch):
    """:meth:`PathWork.fixed_all` (one kernel call for the four fixed curves, bezier3 and bezier4 taking
    the pieces they share from bezier1 and bezier2 inside it) against the same curves made one call at
    a time by another ``PathWork`` and against the unshared validators and metrics: equal field for
    field. Handing a partner the wrong run of pieces, or another curve's output, fails it."""
    import planners.pathwork as pw
    from planners.pathwork import FIXED_ORDER
    from planners.run import AFTER_PHASES

    env, path = PATHS[k]
    calls = []
    real = pw._fixed_kernel
    monkeypatch.setattr(pw, "_fixed_kernel", lambda *a: calls.append(len(a)) or real(*a))
    timing = dict.fromkeys(AFTER_PHASES, 0.0)
    fused, alone, ev = PathWork(env, path), PathWork(env, path), ExactValidator(env)
    assert fused.fixed_all(timing) and len(calls) == 1
    assert not fused.fixed_all(timing) and len(calls) == 1  # made already: nothing done
    assert all(timing[p] > 0.0 for p in ("smooth_s", "rounding_s", "metrics_s")) and timing["exact_s"] == 0.0
    for a in FIXED_ORDER:
        t = smooth(path, a, work=fused)
        one = smooth(path, a, work=alone)
        assert t == one == smooth(np.array(path), a)
        for safety in (True, False):
            assert fused.verdict(t, "rounding", safety) == alone.verdict(one, "rounding", safety) \
                == validate_rounding(env, t, safety=safety)
            assert fused.verdict(t, "exact", safety) == alone.verdict(one, "exact", safety) \
                == ev.validate(t, safety=safety)
        assert fused.metrics(t) == alone.metrics(one) == shape_metrics(t)
    assert len(calls) == 1  # asking again made nothing


def test_make_run_makes_the_fixed_curves_in_one_call_where_the_path_allows(monkeypatch):
    """A search's path: one :func:`planners.pathwork._fixed_kernel` call a run; a path with a
    zero-length segment, a single segment, no environment, or a run without all four fixed approaches:
    none (each curve made alone), and the same records as the unshared pipeline either way."""
    import planners.pathwork as pw
    from planners.run import AFTER_PHASES, _after_search

    calls = []
    real = pw._fixed_kernel
    monkeypatch.setattr(pw, "_fixed_kernel", lambda *a: calls.append(1) or real(*a))
    env, path = PATHS[2]
    run = make_run(env, tuple(map(int, path[0])), tuple(map(int, path[-1])), trace=False)
    assert len(calls) == 1 and len(run.approaches) == len(DEFAULT_SMOOTHINGS)
    open_env = Environment.from_ascii("......\n......\n......")
    for p, want in ((_repeat_first(path), 0), (np.array([[0, 0], [5, 2]]), 0), (path, 1)):
        e = env if len(p) > 2 else open_env
        calls.clear()
        recs = _after_search(e, p, DEFAULT_SMOOTHINGS, dict.fromkeys(AFTER_PHASES, 0.0))
        assert len(calls) == want
        for (approach, driver), rec in zip(DEFAULT_SMOOTHINGS, recs):
            traj = smooth(np.array(p), approach, env=e, driver=driver)
            assert rec.trajectory == traj and rec.metrics == shape_metrics(traj)
            assert rec.verdicts[("rounding", True)] == validate_rounding(e, traj, safety=True)
    calls.clear()
    assert not PathWork(None, path).fixed_all(dict.fromkeys(AFTER_PHASES, 0.0))
    _after_search(env, path, DEFAULT_SMOOTHINGS[1:], dict.fromkeys(AFTER_PHASES, 0.0))  # bezier1 not asked for
    assert calls == []


def test_a_kernels_cycles_share_out_its_seconds():
    """:func:`planners.cycles.split` by hand, and the compiled counter advancing over work."""
    import numba

    from planners.cycles import cycles, split

    assert split(1.0, [1, 3, 0]) == [0.25, 0.75, 0.0]
    assert split(2.0, [-5, 1, 1]) == [0.0, 1.0, 1.0]  # a counter that jumped back: nothing for that phase
    assert split(2.0, [0, 0, 0]) == [2.0, 0.0, 0.0]  # no counter: the first phase has it all

    @numba.njit
    def spin(n):
        t0 = cycles()
        s = 0.0
        for i in range(n):
            s += np.sqrt(i + s)
        return cycles() - t0, s

    assert spin(100_000)[0] > spin(10)[0] > 0
    assert cycles() > 0  # Python: perf_counter_ns
