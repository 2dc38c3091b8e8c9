"""Phi*'s angle bounds (direction vectors, cross products) against the published angle sums.

The oracle is Phi* written out in Python with the published bookkeeping — bounds as
angles, accumulated as ``lb(t) + θ`` — evaluated in 50-digit arithmetic (mpmath), where
the ties that double precision rounds either way (a bound exactly on a neighbour's
direction, a sum exactly 0) come out as ties. The kernel must find the same path after
the same expansions and line-of-sight checks.
"""

from __future__ import annotations

import heapq
import math

import mpmath
import numpy as np
import pytest

from planners import Environment, plan
from planners.incremental_phi_star import IncrementalPhiStar
from planners.line_of_sight import los_kernel

mpmath.mp.dps = 50
_EPS = mpmath.mpf(10) ** -40  # real differences here are ≥ 1e-12; smaller ones are ties
_D8 = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)]


def _angle(p2, r, t2):
    tx, ty = t2[0] - p2[0], t2[1] - p2[1]
    return mpmath.atan2(r[0] * ty - r[1] * tx, r[0] * tx + r[1] * ty)


def _le(a, b):
    return a <= b + _EPS


def reference_phi_star(passable: np.ndarray, start, goal, kg, kh):
    """Phi* (node risk, ke = 0) as published, angles in high precision: (path, expanded, los_checks)."""
    h, w = passable.shape
    inf = mpmath.inf
    g = {start: 0.0}
    parent = {start: start}
    closed = set()
    lb, ub = {}, {}

    def hv(c):
        return math.sqrt(float((goal[0] - c[0]) ** 2 + (goal[1] - c[1]) ** 2))

    def free(c):
        return 0 <= c[0] < w and 0 <= c[1] < h and passable[c[1], c[0]] != 0

    heap = [(kh * hv(start), hv(start), start[1] * w + start[0], start)]
    key = {start: heap[0][:3]}
    expanded = los = 0
    while heap:
        item = heapq.heappop(heap)
        s = item[3]
        if s in closed or key.get(s) != item[:3]:
            continue
        expanded += 1
        closed.add(s)
        if s == goal:
            path = [s]
            while path[-1] != start:
                path.append(parent[path[-1]])
            return path[::-1], expanded, los
        p = parent[s]
        p2, r = (2 * p[0], 2 * p[1]), (2 * (s[0] - p[0]), 2 * (s[1] - p[1]))
        lo, hi = -inf, inf
        if s != start:
            dps = (s[0] - p[0]) ** 2 + (s[1] - p[1]) ** 2
            for dx, dy in _D8:  # forbidden squares wholly on one side: their nearest corner
                b = (s[0] + dx, s[1] + dy)
                if free(b):
                    continue
                angs = [_angle(p2, r, (2 * b[0] + cx, 2 * b[1] + cy)) for cx in (-1, 1) for cy in (-1, 1)]
                sides = [r[0] * (2 * b[1] + cy - p2[1]) - r[1] * (2 * b[0] + cx - p2[0]) for cx in (-1, 1) for cy in (-1, 1)]
                if all(c < 0 for c in sides):
                    lo = max(lo, max(angs))
                if all(c > 0 for c in sides):
                    hi = min(hi, min(angs))
            for dx, dy in _D8:
                t = (s[0] + dx, s[1] + dy)
                if not free(t):
                    continue
                same = t in closed and parent[t] == p and t != start
                nearer = (t[0] - p[0]) ** 2 + (t[1] - p[1]) ** 2 < dps and t != p and not same
                th = _angle(p2, r, (2 * t[0], 2 * t[1]))
                if same:
                    if lb[t] + th <= _EPS and lb[t] + th > lo + _EPS:
                        lo = lb[t] + th
                    if ub[t] + th >= -_EPS and ub[t] + th < hi - _EPS:
                        hi = ub[t] + th
                if nearer:
                    if th < -_EPS and th > lo + _EPS:
                        lo = th
                    if th > _EPS and th < hi - _EPS:
                        hi = th
        lb[s], ub[s] = lo, hi
        for dx, dy in _D8:
            t = (s[0] + dx, s[1] + dy)
            if not free(t) or t in closed:
                continue
            if dx and dy and not (free((s[0] + dx, s[1])) and free((s[0], s[1] + dy))):
                continue
            g1 = g[s] + (kg * 1.0 if not (dx and dy) else kg * math.sqrt(2.0))
            cand, new_g = s, g1
            gt = g.get(t, math.inf)
            if s != start:
                g2 = g[p] + kg * math.sqrt(float(t[0] - p[0]) ** 2 + float(t[1] - p[1]) ** 2)
                if g2 >= gt and g1 >= gt:
                    continue
                th = _angle(p2, r, (2 * t[0], 2 * t[1]))
                if _le(lo, th) and _le(th, hi):
                    los += 1
                    if los_kernel(passable, p[0], p[1], t[0], t[1]):
                        cand, new_g = p, g2
            if new_g < gt:
                g[t] = new_g
                parent[t] = cand
                k = (new_g + kh * hv(t), hv(t), t[1] * w + t[0])
                key[t] = k
                heapq.heappush(heap, (*k, t))
    return None, expanded, los


def _cases():
    rng = np.random.default_rng(2024)
    out = []
    while len(out) < 14:
        n = int(rng.integers(14, 34))
        env = Environment.random(n, int(rng.integers(1 << 30)), density=float(rng.choice([0.12, 0.25])),
                                 buffer=int(rng.integers(0, 2)))
        try:
            s, g = env.random_start_goal(int(rng.integers(1 << 30)))
        except Exception:
            continue
        out.append((env, s, g))
    # the peers' 50×50 grid: its start holds the sum-exactly-0 tie at (6, 5) and the
    # bound-on-a-neighbour tie that double-precision sums decided the other way
    b = np.random.RandomState(0).rand(50, 50) < 0.2
    b[5, 5] = b[45, 45] = False
    out.append((Environment(np.where(b, 100, 0).astype(np.int16), altitude=60, buffer=0), (5, 5), (45, 45)))
    return out


@pytest.mark.parametrize("case", range(15))
def test_phi_star_bounds_match_the_published_sums_in_exact_arithmetic(case):
    env, s, g = _cases()[case]
    ref_path, ref_expanded, ref_los = reference_phi_star(env.passable.view(np.uint8), s, g, 1.0, 1.0)
    res = plan(env, s, g, algorithm="phi_star", weights=(1.0, 1.0, 0.0))
    assert res.found == (ref_path is not None)
    if ref_path is not None:
        assert [tuple(c) for c in res.path.tolist()] == ref_path
    assert (res.expanded, res.los_checks) == (ref_expanded, ref_los)


def test_incremental_phi_star_first_search_is_phi_stars_search_backwards():
    """A fresh Incremental Phi* search is Phi* from the goal: same bounds, same path reversed."""
    for env, s, g in _cases()[:6]:
        pas = env.passable.view(np.uint8)
        ref_path, ref_expanded, ref_los = reference_phi_star(pas, g, s, 1.0, 1.0)
        ips = IncrementalPhiStar(pas.shape, g, (1.0, 1.0, 0.0))
        found, path, _g, expanded, los, *_ = ips.plan(pas, env.risk, s)
        assert found == (ref_path is not None)
        if found:
            assert [tuple(c) for c in path.tolist()] == ref_path[::-1]
            assert (expanded, los) == (ref_expanded, ref_los)



def _ray_angle(r, v):
    """The angle of direction ``v`` from the ray ``r``, in (-π, π], to 50 digits."""
    return mpmath.atan2(r[0] * v[1] - r[1] * v[0], r[0] * v[0] + r[1] * v[1])


def test_the_path2_range_test_on_vectors_is_the_test_on_angles():
    """_in_range (cross products, windings) against exact angles and against the kernel's keys.

    A bound is the angle of its vector from the ray plus 2π per winding; stored lower
    bounds are <= 0 and upper ones >= 0 (what UpdateBounds keeps). The directions are
    drawn so that the ties come up: t on the ray and at the half turn, bounds parallel
    to t (equal angles) and on the ray, wrapped bounds.
    """
    from planners.search_kernel import _NO_BOUND, _bound_key, _in_range, _pseudo_angle

    rng = np.random.default_rng(11)

    def vec(m=7):
        while True:
            v = (int(rng.integers(-m, m + 1)), int(rng.integers(-m, m + 1)))
            if v != (0, 0):
                return v

    checked = {"in": 0, "out": 0, "tie": 0}
    for _ in range(6000):
        r = vec()
        r = (2 * r[0], 2 * r[1])  # doubled coordinates, as the kernel's rays
        kind = rng.integers(4)
        k = int(rng.integers(1, 4))
        t = [vec(), (k * r[0], k * r[1]), (-k * r[0], -k * r[1]), vec()][kind]

        def bound(lower):
            if rng.random() < 0.15:
                return _NO_BOUND, (0, 0)
            pick = rng.integers(4)
            v = [vec(), (k * t[0], k * t[1]), (r[0], r[1]), vec()][pick]  # free, parallel to t, on the ray
            ang = _ray_angle(r, v)
            if rng.random() < 0.2:  # wrapped past the half turn
                return (-1 if lower else 1), v
            if (lower and ang > 0) or (not lower and ang < 0):
                v = (-v[0], -v[1])  # the other half: a stored bound of winding 0
                ang = _ray_angle(r, v)
                if (lower and ang > 0) or (not lower and ang < 0):  # the half turn: no winding-0 lower bound
                    return (-1 if lower else 1), v
            return 0, v

        lw, lv = bound(True)
        uw, uv = bound(False)
        got = _in_range(lw, lv[0], lv[1], uw, uv[0], uv[1], r[0], r[1], t[0], t[1])
        th = _ray_angle(r, t)
        lo = -mpmath.inf if lw == _NO_BOUND else _ray_angle(r, lv) + 2 * mpmath.pi * lw
        hi = mpmath.inf if uw == _NO_BOUND else _ray_angle(r, uv) + 2 * mpmath.pi * uw
        exact = _le(lo, th) and _le(th, hi)
        ct, dt = r[0] * t[1] - r[1] * t[0], r[0] * t[0] + r[1] * t[1]
        lbk = -math.inf if lw == _NO_BOUND else _bound_key(lv[0], lv[1], lw, r[0], r[1])
        ubk = math.inf if uw == _NO_BOUND else _bound_key(uv[0], uv[1], uw, r[0], r[1])
        keys = lbk <= _pseudo_angle(ct, dt) <= ubk
        assert got == exact == keys, (r, t, lw, lv, uw, uv)
        checked["in" if got else "out"] += 1
        checked["tie"] += bool(abs(th - lo) < _EPS or abs(th - hi) < _EPS)
    assert min(checked.values()) > 300, checked
