"""Shape metrics of a trajectory and an honest account of its continuity at the joints (§3.2).

The paper claims C² continuity where pieces meet on a segment (§3.2). What the
constructions actually give: joints are G1 (tangent directions agree, the joint and
its two neighbouring control points are collinear on one path segment); speeds
``|P'|`` agree only where the two pieces' control legs match (bezier1/3 midpoints,
the 0.25/0.75 joints of bezier2/4), and curvature jumps wherever a quadratic meets a
linear piece or two quadratics of different shape meet — so C1 sometimes, C2 (and G2)
in general not.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numba
import numpy as np

from .arrays import ValueEq, readonly
from .bezier import Trajectory
from .frozen import frozen

__all__ = ["ShapeMetrics", "shape_metrics", "CONTINUITY_TOLERANCE", "DEVIATION_TOLERANCE"]

#: Absolute tolerance of the continuity flags (cells, radians, ratio - 1, 1/cells).
CONTINUITY_TOLERANCE = 1e-9
#: Certified accuracy of :attr:`ShapeMetrics.max_deviation` (cells): the reported value is
#: attained by the curve and the true maximum exceeds it by at most this much.
DEVIATION_TOLERANCE = 1e-10


@dataclass(frozen=True, eq=False)
class ShapeMetrics(ValueEq):
    """Shape of one trajectory.

    Attributes
    ----------
    length : total arc length (closed form), cells.
    max_curvature : largest curvature (1/cells), exact per quadratic piece (at its
        speed minimum); ``inf`` at a cusp; 0 for a polyline.
    total_heading_change : ∫|dθ| along the curve plus the tangent jumps at the joints, radians.
    max_deviation : largest distance from the curve to the grid path polyline,
        ``max_t f(P(t))`` with ``f = min_j d_j`` and ``d_j`` the distance to path segment
        ``j``. Certified: the value is attained by the curve, and the true maximum exceeds
        it by at most :data:`DEVIATION_TOLERANCE` (1e-10 cells, plus float rounding). Found
        by best-first branch and bound over ``t``-intervals of the pieces: the sub-arc on
        ``[t0, t1]`` lies in the triangle of its own control points ``P(t0)``, the blossom
        ``P[t0, t1]`` and ``P(t1)``, and each ``d_j`` is convex, so
        ``min_j max_vertices d_j`` bounds ``f`` on the sub-arc from above (tight to O(h²)
        where one segment is nearest, O(h) where the curve crosses the bisector of two);
        the interval with the highest bound is halved until no bound exceeds the best
        ``f`` at an interval end by more than the tolerance. Linear pieces are handled the
        same way (their triangle is their chord): between two segments their distance can
        peak inside them, not only at their ends. An interval at most 1/8 wide is first
        solved in closed form where the segments that can be nearest on it have their foot
        inside them and the sub-arc on one side of their line: each distance is then
        ``|g(t)|`` for a quadratic ``g``, and the maximum of their least is at an end, a
        vertex or where two cross (``_interval_max``); the O(h) bound's ~30 halvings where
        two segments tie are so avoided, and the value found is the maximum up to rounding.
    joint_gap : per joint (piece i → i+1), ``|P_i(1) - P_{i+1}(0)|``.
    joint_tangent_jump : angle between ``P_i'(1)`` and ``P_{i+1}'(0)``, radians (nan at zero speed).
    joint_speed_ratio : ``|P_i'(1)| / |P_{i+1}'(0)|`` (1 = C1 speeds; nan at zero speed).
    joint_curvature_jump : ``|κ_{i+1}(0) - κ_i(1)|``.
    g1, c1, g2, c2 : whether every joint is position+tangent continuous (G1), also
        speed-continuous (C1), curvature-continuous (G1 and equal curvature: G2), and
        C1 with equal second derivatives (C2), within :data:`CONTINUITY_TOLERANCE`.
    """

    length: float
    max_curvature: float
    total_heading_change: float
    max_deviation: float
    joint_gap: np.ndarray
    joint_tangent_jump: np.ndarray
    joint_speed_ratio: np.ndarray
    joint_curvature_jump: np.ndarray
    g1: bool
    c1: bool
    g2: bool
    c2: bool


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _hull_bound(ax: float, ay: float, mx: float, my: float, bx: float, by: float,
                poly: np.ndarray, segs: np.ndarray, ns: int) -> tuple[float, float, float]:
    """For the triangle ``(a, m, b)``: ``f(a)``, ``f(b)`` and ``min_j max_v d_j(v)`` over its
    vertices ``v``, where ``d_j`` is the distance to segment ``j`` of ``poly`` and
    ``f = min_j d_j`` the distance to the polyline; ``j`` runs over ``segs[:ns]``, which must
    hold every segment that can attain one of the three minima (all of them, or
    :func:`_piece_bound`'s near set)."""
    k = poly.shape[0]
    fa = fb = ub = np.inf
    for q in range(ns):
        j = segs[q]
        sx, sy = poly[j, 0], poly[j, 1]
        ex, ey = poly[min(j + 1, k - 1), 0] - sx, poly[min(j + 1, k - 1), 1] - sy
        L2 = ex * ex + ey * ey
        worst = 0.0
        for v in range(3):
            px, py = (ax, ay) if v == 0 else ((mx, my) if v == 1 else (bx, by))
            u = 0.0
            if L2 > 0.0:
                u = min(max(((px - sx) * ex + (py - sy) * ey) / L2, 0.0), 1.0)
            dx, dy = px - sx - u * ex, py - sy - u * ey
            d = dx * dx + dy * dy
            worst = max(worst, d)
            if v == 0:
                fa = min(fa, d)
            elif v == 2:
                fb = min(fb, d)
        ub = min(ub, worst)
    return np.sqrt(fa), np.sqrt(fb), np.sqrt(ub)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _blossom(ctrl: np.ndarray, i: int, u: float, v: float) -> tuple[float, float]:
    """The polar form of quadratic piece ``i``: ``P[u, u] = P(u)``, and ``P(u)``, ``P[u, v]``,
    ``P(v)`` are the control points of its sub-arc on ``[u, v]`` (a linear piece's middle
    control point is its midpoint, so its ``P[u, v]`` lies on the chord)."""
    a, b, c = (1.0 - u) * (1.0 - v), (1.0 - u) * v + u * (1.0 - v), u * v
    return (a * ctrl[i, 0, 0] + b * ctrl[i, 1, 0] + c * ctrl[i, 2, 0],
            a * ctrl[i, 0, 1] + b * ctrl[i, 1, 1] + c * ctrl[i, 2, 1])


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _subarc(ctrl: np.ndarray, i: int, t0: float, t1: float, poly: np.ndarray, segs: np.ndarray,
            ns: int) -> tuple[float, float, float]:
    """:func:`_hull_bound` of the control triangle of piece ``i`` on ``[t0, t1]``."""
    ax, ay = _blossom(ctrl, i, t0, t0)
    mx, my = _blossom(ctrl, i, t0, t1)
    bx, by = _blossom(ctrl, i, t1, t1)
    return _hull_bound(ax, ay, mx, my, bx, by, poly, segs, ns)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _segments(poly: np.ndarray) -> np.ndarray:
    """Per segment of ``poly`` (one degenerate segment for a lone point): its start, vector and squared
    length (as :func:`_hull_bound` computes them), then its x range and y range (min, max each:
    :func:`_piece_bound`'s gaps, without reading the two waypoints again per piece)."""
    k = poly.shape[0]
    nseg = max(k - 1, 1)
    seg = np.empty((nseg, 9))
    for j in range(nseg):
        e = min(j + 1, k - 1)
        seg[j, 0] = poly[j, 0]
        seg[j, 1] = poly[j, 1]
        seg[j, 2] = poly[e, 0] - poly[j, 0]
        seg[j, 3] = poly[e, 1] - poly[j, 1]
        seg[j, 4] = seg[j, 2] * seg[j, 2] + seg[j, 3] * seg[j, 3]
        seg[j, 5] = min(poly[j, 0], poly[e, 0])
        seg[j, 6] = max(poly[j, 0], poly[e, 0])
        seg[j, 7] = min(poly[j, 1], poly[e, 1])
        seg[j, 8] = max(poly[j, 1], poly[e, 1])
    return seg


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _piece_bound(ctrl: np.ndarray, i: int, poly: np.ndarray, seg: np.ndarray, out: np.ndarray,
                 start: int) -> tuple[float, float, float, int, int]:
    """:func:`_subarc` of the whole piece ``i`` over every segment of ``poly`` — ``f(P(0))``,
    ``f(P(1))`` and the bound ``ub`` — and the segments that can attain a minimum of
    :func:`_hull_bound` on a sub-arc of the piece (written to ``out``; their count returned).

    A segment's gap to the piece's control-point bounding box is a lower bound of its three
    distances (less a margin for rounding): a segment whose gap exceeds the three minima found so
    far cannot attain them and is not evaluated, so the minima are those over every segment, to
    the bit. A sub-arc's control triangle lies in the piece's, so its three minima are at most
    ``ub``, and a segment farther than ``ub`` from the box attains none (with the same margin):
    the others are ``out``, in segment order. ``seg``: :func:`_segments` of ``poly``. The segments
    are visited from ``start`` on (round to it): from one near the piece, the minima are small
    early and most others' gaps exceed them (the previous piece's end's nearest, the fifth value
    returned, is this piece's start's); which segments are evaluated changes, the minima and
    ``out`` do not.
    """
    x_lo = min(ctrl[i, 0, 0], min(ctrl[i, 1, 0], ctrl[i, 2, 0]))
    x_hi = max(ctrl[i, 0, 0], max(ctrl[i, 1, 0], ctrl[i, 2, 0]))
    y_lo = min(ctrl[i, 0, 1], min(ctrl[i, 1, 1], ctrl[i, 2, 1]))
    y_hi = max(ctrl[i, 0, 1], max(ctrl[i, 1, 1], ctrl[i, 2, 1]))
    slack = 1e-12 * (1.0 + max(max(abs(x_lo), abs(x_hi)), max(abs(y_lo), abs(y_hi))))
    ax, ay = _blossom(ctrl, i, 0.0, 0.0)
    mx, my = _blossom(ctrl, i, 0.0, 1.0)
    bx, by = _blossom(ctrl, i, 1.0, 1.0)
    k = poly.shape[0]
    nseg = max(k - 1, 1)
    fa = np.inf
    fb = np.inf
    ub = np.inf
    jb = start
    m = 0
    for q in range(nseg):
        j = start + q
        if j >= nseg:
            j -= nseg
        gx = max(0.0, max(seg[j, 5] - x_hi, x_lo - seg[j, 6]) - slack)
        gy = max(0.0, max(seg[j, 7] - y_hi, y_lo - seg[j, 8]) - slack)
        g2 = gx * gx + gy * gy
        if not g2 > max(max(fa, fb), ub) * (1.0 + 1e-8):
            da = _seg_d2(ax, ay, seg, j)
            db = _seg_d2(bx, by, seg, j)
            fa = min(fa, da)
            if db < fb:
                jb = j
            fb = min(fb, db)
            ub = min(ub, max(max(da, _seg_d2(mx, my, seg, j)), db))
        # keep every segment that may be near (ub only falls: pruned again below)
        if not g2 > ub * (1.0 + 1e-8):
            out[m] = j
            m += 1
    ub = np.sqrt(ub)
    lim = ub * (1.0 + 1e-9)
    n = 0
    for q in range(m):  # the near segments, by the final ub
        j = out[q]
        gx = max(0.0, max(seg[j, 5] - x_hi, x_lo - seg[j, 6]) - slack)
        gy = max(0.0, max(seg[j, 7] - y_hi, y_lo - seg[j, 8]) - slack)
        if not gx * gx + gy * gy > lim * lim:
            out[n] = j
            n += 1
    for q in range(1, n):  # in segment order (insertion sort: a few, and no sort kernel to compile)
        j = out[q]
        r = q
        while r > 0 and out[r - 1] > j:
            out[r] = out[r - 1]
            r -= 1
        out[r] = j
    return np.sqrt(fa), np.sqrt(fb), ub, n, jb


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _seg_d2(px: float, py: float, seg: np.ndarray, j: int) -> float:
    """Squared distance from ``(px, py)`` to segment ``j`` of ``seg`` (start, vector, squared
    length), the very operations of :func:`_hull_bound`."""
    sx, sy, ex, ey, L2 = seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3], seg[j, 4]
    u = 0.0
    if L2 > 0.0:
        u = min(max(((px - sx) * ex + (py - sy) * ey) / L2, 0.0), 1.0)
    dx = px - sx - u * ex
    dy = py - sy - u * ey
    return dx * dx + dy * dy


#: :func:`_max_deviation_kernel` solves a sub-arc in closed form (:func:`_interval_max`) once its
#: ``t``-interval is at most this wide (wider ones fail its conditions more often than not).
_CLOSED_WIDTH = 0.125


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _quad_range(c0: float, c1: float, c2: float, t0: float, t1: float) -> tuple[float, float]:
    """The least and the greatest value of ``c0 + c1 t + c2 t²`` on ``[t0, t1]`` (at an end or the vertex)."""
    v0, v1 = c0 + t0 * (c1 + t0 * c2), c0 + t1 * (c1 + t1 * c2)
    lo, hi = min(v0, v1), max(v0, v1)
    if c2 != 0.0:
        tv = -c1 / (2.0 * c2)
        if t0 < tv < t1:
            vv = c0 + tv * (c1 + tv * c2)
            lo, hi = min(lo, vv), max(hi, vv)
    return lo, hi


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _quad_roots(a: float, b: float, c: float, t0: float, t1: float, out: np.ndarray, m: int) -> int:
    """Append the roots of ``a t² + b t + c`` inside ``(t0, t1)`` to ``out`` from ``m`` on (the
    cancellation-free pair ``q / a``, ``c / q``); the new count."""
    if a == 0.0:
        if b != 0.0 and t0 < -c / b < t1:
            out[m] = -c / b
            m += 1
        return m
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return m
    sq = np.sqrt(disc)
    q = -0.5 * (b + sq) if b >= 0.0 else -0.5 * (b - sq)
    for t in (q / a, c / q if q != 0.0 else q / a):
        if t0 < t < t1:
            out[m] = t
            m += 1
    return m


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _interval_max(ctrl: np.ndarray, power: np.ndarray, i: int, t0: float, t1: float, bound: float, seg: np.ndarray,
                  near: np.ndarray, nn: int, act: np.ndarray, g: np.ndarray) -> tuple[bool, float]:
    """``(True, max f)`` over piece ``i``'s sub-arc on ``[t0, t1]``, or ``(False, 0.0)`` where its
    conditions fail (the branch and bound then halves the interval as before).

    ``f`` is the distance to the polyline, ``bound`` an upper bound of it on the sub-arc (the
    interval's in the heap), ``near[:nn]`` the segments that can be nearest on the piece. A
    segment farther than ``bound`` from the sub-arc's control points' box is nowhere the nearest.
    Of the others, one whose foot stays at its start (end) on the whole interval is as far as
    the point its previous (next) segment ends (starts) at, so no nearer than that segment: left
    out, unless that segment's foot stays at its end (start), where both are the one point. Each
    remaining segment's foot must stay inside it and the sub-arc on one side of its line; then
    its distance is ``|g(t)|`` with ``g`` a quadratic (the signed distance to the line), ``f`` is
    the least of them, and its maximum is at an interval end, a vertex of one ``g`` or where two
    cross: each candidate's ``f`` is evaluated as the branch and bound evaluates it (the curve's
    point, every segment left in), so the value returned is attained (0.0 when the maximum is at
    an end: the branch and bound has the ends' values). The margins (a foot up to
    1e-13 of the segment past its end, a sign up to 1e-14 of the coordinates' size) move the
    located maximum by less than 1e-11, within :data:`DEVIATION_TOLERANCE`.
    """
    ax, ay = power[i, 0, 0], power[i, 0, 1]
    bx, by = power[i, 1, 0], power[i, 1, 1]
    cx, cy = power[i, 2, 0], power[i, 2, 1]
    scale = 1.0 + max(max(abs(ax), abs(ay)), max(abs(bx) + abs(cx), abs(by) + abs(cy)))
    qax, qay = _blossom(ctrl, i, t0, t0)
    qmx, qmy = _blossom(ctrl, i, t0, t1)
    qbx, qby = _blossom(ctrl, i, t1, t1)
    x_lo, x_hi = min(qax, min(qmx, qbx)), max(qax, max(qmx, qbx))
    y_lo, y_hi = min(qay, min(qmy, qby)), max(qay, max(qmy, qby))
    lim = bound * (1.0 + 1e-9) + 1e-12 * scale
    na = 0
    for q in range(nn):
        j = near[q]
        sx, sy, ex, ey = seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3]
        gx = max(0.0, max(min(sx, sx + ex) - x_hi, x_lo - max(sx, sx + ex)))
        gy = max(0.0, max(min(sy, sy + ey) - y_hi, y_lo - max(sy, sy + ey)))
        if not gx * gx + gy * gy > lim * lim:
            act[na] = j
            na += 1
    nseg = seg.shape[0]
    ng = 0
    state = np.zeros(na, dtype=np.int64)  # 0: its distance a quadratic's |g|; 1, 2: left out (foot at start, end)
    for q in range(na):
        j = act[q]
        sx, sy, ex, ey, L2 = seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3], seg[j, 4]
        if not L2 > 0.0:
            return False, 0.0
        # the foot's parameter times L2, a quadratic in t: its range on [t0, t1]
        ulo, uhi = _quad_range((ax - sx) * ex + (ay - sy) * ey, bx * ex + by * ey, cx * ex + cy * ey, t0, t1)
        mu = 1e-13 * L2
        if uhi <= mu and j > 0:
            state[q] = 1
            continue
        if ulo >= L2 - mu and j < nseg - 1:
            state[q] = 2
            continue
        if ulo < -mu or uhi > L2 + mu:
            return False, 0.0
        # the signed distance times |E|: c0 + c1 t + c2 t², of one sign on [t0, t1]
        c0 = ex * (ay - sy) - ey * (ax - sx)
        c1 = ex * by - ey * bx
        c2 = ex * cy - ey * cx
        vlo, vhi = _quad_range(c0, c1, c2, t0, t1)
        tiny = 1e-14 * scale * np.sqrt(L2)
        if vlo < -tiny and vhi > tiny:
            return False, 0.0
        if ng == g.shape[0]:
            return False, 0.0
        inv = (1.0 if vhi >= -vlo else -1.0) / np.sqrt(L2)
        g[ng, 0], g[ng, 1], g[ng, 2] = c0 * inv, c1 * inv, c2 * inv
        ng += 1
    for q in range(na):  # a segment left out for a neighbour left out at the same point: both are that point's distance
        if state[q] != 0:
            other = act[q] - 1 if state[q] == 1 else act[q] + 1
            for r in range(na):
                if act[r] == other and state[r] == 3 - state[q]:
                    return False, 0.0
    # inside the interval (its ends' f is in the branch and bound's best already): each g's vertex
    # (its derivative's root) and where two cross
    cand = np.empty(ng + 2 * ng * ng)
    m = np.int64(0)  # not the literal 0, which would compile a second _quad_roots
    for q in range(ng):
        m = _quad_roots(0.0, 2.0 * g[q, 2], g[q, 1], t0, t1, cand, m)
        for r in range(q + 1, ng):
            m = _quad_roots(g[q, 2] - g[r, 2], g[q, 1] - g[r, 1], g[q, 0] - g[r, 0], t0, t1, cand, m)
    best = 0.0
    for k in range(m):
        px, py = _blossom(ctrl, i, cand[k], cand[k])
        f = np.inf
        for q in range(na):
            f = min(f, _seg_d2(px, py, seg, act[q]))
        best = max(best, np.sqrt(f))
    return True, best


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _max_deviation_kernel(ctrl: np.ndarray, power: np.ndarray, poly: np.ndarray, tol: float,
                          closed_width: float) -> float:
    """``max_t dist(P(t), poly)`` over all pieces, attained and at most ``tol`` below the
    true maximum (best-first branch and bound, see :attr:`ShapeMetrics.max_deviation`).

    Halving ``[t0, t1]`` at ``tm`` evaluates the distances of the five points ``P(t0)``,
    ``P[t0, tm]``, ``P(tm)``, ``P[tm, t1]``, ``P(t1)`` to each near segment once (two
    :func:`_subarc` calls would take six, ``P(tm)`` twice): the same values, the same bounds;
    ``f(t0)`` and ``f(t1)`` are in ``best`` already (they were when the interval was made). An
    interval at most ``closed_width`` wide (:data:`_CLOSED_WIDTH`; 0: none) is first solved in
    closed form (:func:`_interval_max`); only where that fails is it halved.
    """
    best = 0.0
    n = ctrl.shape[0]
    k = poly.shape[0]
    nseg = max(k - 1, 1)
    near = np.empty((n, nseg), dtype=np.int64)  # per piece, the segments that matter on its sub-arcs
    nnear = np.empty(n, dtype=np.int64)
    heap = [(-np.inf, 0, 0.0, 0.0)]  # (-bound, piece, t0, t1); numba types the list by its first item
    heap.pop()
    seg = _segments(poly)
    jb = np.int64(0)
    ubs = np.empty(n)
    for i in range(n):  # each piece's segments visited from the one nearest the previous piece's end
        fa, fb, ubs[i], nnear[i], jb = _piece_bound(ctrl, i, poly, seg, near[i], jb)
        best = max(best, fa, fb)
    for i in range(n):  # a piece bounded by best + tol would never be halved (best only grows): not pushed
        if ubs[i] > best + tol:
            heapq.heappush(heap, (-ubs[i], i, 0.0, 1.0))
    act = np.empty(nseg, dtype=np.int64)  # _interval_max's scratch: the segments it keeps, their quadratics
    g = np.empty((4, 3))
    while heap:
        neg, i, t0, t1 = heapq.heappop(heap)
        if -neg <= best + tol:
            break  # every interval left is bounded by this one
        if t1 - t0 <= closed_width:
            ok, v = _interval_max(ctrl, power, i, t0, t1, -neg, seg, near[i], nnear[i], act, g)
            if ok:
                best = max(best, v)
                continue
        tm = 0.5 * (t0 + t1)
        if not t0 < tm < t1:
            continue  # t0, t1 adjacent floats: the sub-arc is a point up to rounding, its f counted
        ax, ay = _blossom(ctrl, i, t0, t0)
        m1x, m1y = _blossom(ctrl, i, t0, tm)
        px, py = _blossom(ctrl, i, tm, tm)
        m2x, m2y = _blossom(ctrl, i, tm, t1)
        bx, by = _blossom(ctrl, i, t1, t1)
        fm = ub1 = ub2 = np.inf
        for q in range(nnear[i]):
            j = near[i, q]
            dm = _seg_d2(px, py, seg, j)
            fm = min(fm, dm)
            ub1 = min(ub1, max(max(_seg_d2(ax, ay, seg, j), _seg_d2(m1x, m1y, seg, j)), dm))
            ub2 = min(ub2, max(max(dm, _seg_d2(m2x, m2y, seg, j)), _seg_d2(bx, by, seg, j)))
        best = max(best, np.sqrt(fm))
        ub1 = np.sqrt(ub1)
        ub2 = np.sqrt(ub2)
        if ub1 > best + tol:
            heapq.heappush(heap, (-ub1, i, t0, tm))
        if ub2 > best + tol:
            heapq.heappush(heap, (-ub2, i, tm, t1))
    return best


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _curvature(power: np.ndarray, i: int, t: float) -> float:
    """:meth:`Trajectory.curvature` of piece ``i`` at ``t`` (inf at a cusp, 0 for a point piece)."""
    bx, by, cx, cy = power[i, 1, 0], power[i, 1, 1], power[i, 2, 0], power[i, 2, 1]
    d1x, d1y = bx + 2.0 * t * cx, by + 2.0 * t * cy
    d2x, d2y = 2.0 * cx + 0.0 * t, 2.0 * cy + 0.0 * t
    speed = np.hypot(d1x, d1y)
    if speed == 0.0:
        return np.inf if (d2x != 0.0 or d2y != 0.0) else 0.0
    return abs(d1x * d2y - d1y * d2x) / speed ** 3.0


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _np_sum(a: np.ndarray, lo: int, n: int) -> float:
    """``a[lo:lo + n].sum()`` as numpy computes it for a contiguous float64 array of at most 128
    values, to the bit: the identity 0.0 plus numpy's pairwise sum (its loops_utils.h: fewer
    than 8 values in order; else eight interleaved partial sums, combined as a tree, then the
    rest in order). nan for more values (numpy halves those; :func:`_shape_metrics` then sums
    with numpy itself). Checked against ``np.sum`` by the tests."""
    if n > 128:
        return np.nan
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return 0.0 + res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        k = lo + i
        r0, r1, r2, r3 = r0 + a[k], r1 + a[k + 1], r2 + a[k + 2], r3 + a[k + 3]
        r4, r5, r6, r7 = r4 + a[k + 4], r5 + a[k + 5], r6 + a[k + 6], r7 + a[k + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return 0.0 + res


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _metrics_kernel(ctrl: np.ndarray, deg: np.ndarray, power: np.ndarray, lengths: np.ndarray, poly: np.ndarray,
                    tol: float, dev_tol: float):
    """Everything :func:`shape_metrics` reports, in one call: ``(max_curvature, floats, g1, c1,
    g2, c2, deviation, length, heading)``, ``floats`` packed as below; ``lengths`` the pieces'
    arc lengths, whose sum is the length (numpy's sum: :func:`_np_sum`)."""
    n = power.shape[0]
    m = max(n - 1, 0)
    # one array back to Python, not six (each costs about a microsecond): rows gap, tangent
    # jump, speed ratio, curvature jump (m each), then the pieces' turns (n) and the tangent
    # jumps with nan as 0 (m), summed here as numpy sums them (pairwise, :func:`_np_sum`)
    out = np.empty(5 * m + n)
    turn = out[4 * m:4 * m + n]
    tj0 = out[4 * m + n:]
    kmax = -np.inf
    for i in range(n):
        bx, by, cx, cy = power[i, 1, 0], power[i, 1, 1], power[i, 2, 0], power[i, 2, 1]
        # Curvature 2|B×C| / |B + 2Ct|³ peaks where the speed is least.
        cc = cx * cx + cy * cy
        tstar = min(max(-(bx * cx + by * cy) / (2.0 * cc), 0.0), 1.0) if cc > 0 else 0.0
        k = 0.0 if deg[i] == 1 else _curvature(power, i, tstar)
        kmax = max(kmax, k)
        # The hodograph B + 2Ct is a straight segment: the tangent turns monotonically from
        # B to B + 2C, by π exactly when that segment passes through the origin (a cusp).
        ex, ey = bx + 2.0 * cx, by + 2.0 * cy
        dot = bx * ex + by * ey
        if bx * cy - by * cx == 0.0 and dot < 0.0:
            turn[i] = np.pi
        else:
            turn[i] = math.atan2(abs(bx * ey - by * ex), dot)
    gap, tjump, ratio, kjump = out[:m], out[m:2 * m], out[2 * m:3 * m], out[3 * m:4 * m]
    g1 = c1 = g2 = c2 = True
    for i in range(m):
        j = i + 1
        gap[i] = np.hypot(ctrl[i, 2, 0] - ctrl[j, 0, 0], ctrl[i, 2, 1] - ctrl[j, 0, 1])
        v1x, v1y = power[i, 1, 0] + 2.0 * 1.0 * power[i, 2, 0], power[i, 1, 1] + 2.0 * 1.0 * power[i, 2, 1]
        v0x, v0y = power[j, 1, 0] + 2.0 * 0.0 * power[j, 2, 0], power[j, 1, 1] + 2.0 * 0.0 * power[j, 2, 1]
        sp1, sp0 = np.hypot(v1x, v1y), np.hypot(v0x, v0y)
        if sp1 == 0.0 or sp0 == 0.0:
            tjump[i] = np.nan
            tj0[i] = 0.0
        else:
            tjump[i] = tj0[i] = math.atan2(abs(v1x * v0y - v1y * v0x), v1x * v0x + v1y * v0y)
        ratio[i] = sp1 / sp0 if sp0 > 0.0 else np.nan
        kjump[i] = abs(_curvature(power, j, 0.0) - _curvature(power, i, 1.0))
        acc = np.hypot((2.0 * power[j, 2, 0] + 0.0) - (2.0 * power[i, 2, 0] + 0.0),
                       (2.0 * power[j, 2, 1] + 0.0) - (2.0 * power[i, 2, 1] + 0.0))
        if not (gap[i] <= tol and tjump[i] <= tol):
            g1 = False
        if not abs(ratio[i] - 1.0) <= tol:
            c1 = False
        if not kjump[i] <= tol:
            g2 = False
        if not acc <= tol:
            c2 = False
    c1 = g1 and c1
    g2 = g1 and g2
    c2 = c1 and c2
    dev = _max_deviation_kernel(ctrl, power, poly, dev_tol, _CLOSED_WIDTH)
    heading = _np_sum(out, 4 * m, n) + _np_sum(out, 4 * m + n, m)  # turns + tangent jumps (nan as 0)
    lens = np.empty(n)  # a copy of the (read-only) lengths, so that _np_sum compiles once, for `out`'s type
    for i in range(n):
        lens[i] = lengths[i]
    return kmax, frozen(out), g1, c1, g2, c2, dev, _np_sum(lens, np.int64(0), n), heading


def shape_metrics(traj: Trajectory) -> ShapeMetrics:
    """Length, curvature, heading change, deviation from the path and joint continuity of ``traj``.

    Computed by compiled kernels (one call); see docs/design.md for how their values relate
    to a numpy evaluation of the same formulas.
    """
    return _shape_metrics(traj, traj.path.astype(np.float64))


def _shape_metrics(traj: Trajectory, poly: np.ndarray, lengths: np.ndarray | None = None) -> ShapeMetrics:
    """:func:`shape_metrics` with ``poly``, the path as float64 (C-contiguous); ``lengths``: the
    trajectory's :meth:`~planners.bezier.Trajectory.arc_lengths`, when known."""
    if lengths is None:
        lengths = traj.arc_lengths()
    kmax, fl, g1, c1, g2, c2, dev, length, heading = _metrics_kernel(
        traj._ctrl, traj._deg, traj._power, lengths, poly,  # type: ignore[attr-defined]
        CONTINUITY_TOLERANCE, DEVIATION_TOLERANCE)  # fl comes read-only (planners.frozen)
    return _metrics_of(lengths, kmax, fl, g1, c1, g2, c2, dev, length, heading)


def _metrics_of(lengths: np.ndarray, kmax: float, fl: np.ndarray, g1: bool, c1: bool, g2: bool, c2: bool,
                dev: float, length: float, heading: float) -> ShapeMetrics:
    """The :class:`ShapeMetrics` of :func:`_metrics_kernel`'s output for a curve of arc lengths ``lengths``."""
    j = len(lengths) - 1
    if length != length or heading != heading:  # more than 128 pieces: numpy's own sums (_np_sum)
        length, heading = float(lengths.sum()), float(fl[4 * j:4 * j + j + 1].sum() + fl[5 * j + 1:].sum())
    m = object.__new__(ShapeMetrics)
    object.__setattr__(m, "__dict__", {  # a dict display: cheaper than filling the instance's own
        "length": length, "max_curvature": kmax, "total_heading_change": heading, "max_deviation": dev,
        "joint_gap": fl[:j], "joint_tangent_jump": fl[j:2 * j], "joint_speed_ratio": fl[2 * j:3 * j],
        "joint_curvature_jump": fl[3 * j:4 * j], "g1": g1, "c1": c1, "g2": g2, "c2": c2})
    return m


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
