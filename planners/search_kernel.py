"""The compiled search: one best-first loop, four update rules (A*, Basic/Lazy Theta*, Phi*).

One implementation serves traced and untraced runs: every trace write sits behind
``if trace:`` and the buffers are 1-row dummies when it is off, so recording never
changes the search and leaving it off costs a predictable branch. The buffers are only
ever replaced (grown) outside the loop over the steps (see :func:`_record`).

Sources: Nash, Koenig, Tovey, "Lazy Theta*: Any-Angle Path Planning and Path Length
Analysis in 3D", AAAI 2010 (Basic Theta*: path-1/path-2 ``UpdateVertex``; Lazy Theta*:
``SetVertex`` at expansion); Nash, Koenig, Likhachev, "Incremental Phi*: Incremental
Any-Angle Path Planning on Grids", IJCAI 2009 (angle ranges, ``UpdateBounds``).

Under segment risk (:mod:`planners.cost`) a shortcut pays for the risky cells it
crosses, so it can cost more than the path it cuts: the triangle inequality that the
published rules rely on ("take path 2 whenever it is visible") fails. There, every
update keeps the cheaper of path 1 and path 2 (Basic Theta*, Phi*, and Lazy Theta*'s
assumed path 2 at push time); Lazy Theta*'s repair also weighs path 2 through its closed
neighbours' parents, and a repaired node whose key is no longer the smallest goes back
into the open list instead of being expanded. Under node risk (the paper, default) the
published rules are followed as written.

Nodes are cell centres (docs/design.md). The open list is an indexed 4-ary heap whose
entries carry their keys, ordered lexicographically on ``(f, h, cell index)``: equal
``f`` prefers the node nearer the goal, then the smaller ``y·width + x`` — a strict
total order, so the same input gives the same path on every machine (IEEE arithmetic,
no fastmath) whatever the heap's layout.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .cost import segment_risk
from .line_of_sight import los_kernel
from .trace import EXPAND, LOS_FAIL, LOS_PASS, PARENT, PUSH, UPDATE

A_STAR, BASIC_THETA, LAZY_THETA, PHI_STAR = 0, 1, 2, 3
NODE_RISK, SEGMENT_RISK = 0, 1

_DX = np.array([1, 0, -1, 0, 1, -1, -1, 1], dtype=np.int64)
_DY = np.array([0, 1, 0, -1, 1, 1, -1, -1], dtype=np.int64)
#: The index of the lowest set bit of a byte (8 for none): walks a neighbour bitmask in k order.
_LOW_BIT = np.array([8] + [(m & -m).bit_length() - 1 for m in range(1, 256)], dtype=np.int64)


# ----------------------------------------------------------------------------- heap
@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _less(a, b, fkey, hkey):
    fa = fkey[a]
    fb = fkey[b]
    if fa != fb:
        return fa < fb
    ha = hkey[a]
    hb = hkey[b]
    if ha != hb:
        return ha < hb
    return a < b


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _sift_up(heap, pos, i, fkey, hkey):
    node = heap[i]
    while i > 0:
        p = (i - 1) >> 1
        other = heap[p]
        if _less(node, other, fkey, hkey):
            heap[i] = other
            pos[other] = i
            i = p
        else:
            break
    heap[i] = node
    pos[node] = i


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _sift_down(heap, pos, i, n, fkey, hkey):
    node = heap[i]
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and _less(heap[c + 1], heap[c], fkey, hkey):
            c += 1
        child = heap[c]
        if _less(child, node, fkey, hkey):
            heap[i] = child
            pos[child] = i
            i = c
        else:
            break
    heap[i] = node
    pos[node] = i


# ------------------------------------------------------------- the search's heap
# A 4-ary heap whose entries carry their keys: position i holds cell ``hcell[i]`` with
# ``(hf[i], hh[i])`` = (f, h), so a comparison reads the heap's own contiguous arrays
# instead of two per-cell arrays at scattered cells, and the four children of i
# (4i+1 .. 4i+4) are adjacent. Entries are ordered on (f, h, cell) — a strict total
# order, so the pops (and every search result) are those of any other correct heap.
# Cells reach these helpers as int64 (np.int64 around an int32 array element), so that
# each compiles once (see _K_PUSH below).
@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _key_less(fa, ha, a, fb, hb, b):
    """Whether entry ``(fa, ha, a)`` comes before ``(fb, hb, b)``: on f, then h, then the cell."""
    if fa != fb:
        return fa < fb
    if ha != hb:
        return ha < hb
    return a < b


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _entry_less(hcell, hf, hh, i, j):
    """Whether the heap's entry at position ``i`` comes before the one at ``j``."""
    ui = np.uint64(i)
    uj = np.uint64(j)
    return _key_less(hf[ui], hh[ui], np.int64(hcell[ui]), hf[uj], hh[uj], np.int64(hcell[uj]))


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _heap_put(hcell, hf, hh, pos, i, c, f, hv):
    ui = np.uint64(i)
    hcell[ui] = c
    hf[ui] = f
    hh[ui] = hv
    pos[np.uint64(c)] = i


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _heap_up(hcell, hf, hh, pos, i, c, f, hv):
    """Place cell ``c`` with key ``(f, hv)`` at position ``i`` (a hole) and move it up."""
    while i > 0:
        p = (i - 1) >> 2
        up = np.uint64(p)
        if not _key_less(f, hv, c, hf[up], hh[up], np.int64(hcell[up])):
            break
        _heap_put(hcell, hf, hh, pos, i, np.int64(hcell[up]), hf[up], hh[up])
        i = p
    _heap_put(hcell, hf, hh, pos, i, c, f, hv)


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _heap_down(hcell, hf, hh, pos, n):
    """Fill the hole at the root of a heap of ``n`` entries with its entry ``n`` (the old last one)."""
    c = np.int64(hcell[n])
    f = hf[n]
    hv = hh[n]
    i = np.int64(0)
    while True:
        b = 4 * i + 1
        if b >= n:
            break
        if b + 4 <= n:  # four children: the least of two pairs' least (the order is strict: one least)
            b1 = b + 1 if _entry_less(hcell, hf, hh, b + 1, b) else b
            b2 = b + 3 if _entry_less(hcell, hf, hh, b + 3, b + 2) else b + 2
            b = b2 if _entry_less(hcell, hf, hh, b2, b1) else b1
        else:
            for j in range(b + 1, n):
                if _entry_less(hcell, hf, hh, j, b):
                    b = j
        ub = np.uint64(b)
        if not _key_less(hf[ub], hh[ub], np.int64(hcell[ub]), f, hv, c):
            break
        _heap_put(hcell, hf, hh, pos, i, np.int64(hcell[ub]), hf[ub], hh[ub])
        i = b
    _heap_put(hcell, hf, hh, pos, i, c, f, hv)


# ---------------------------------------------------------------------------- trace
#: The most events one step of :func:`search` writes: Lazy Theta*'s check of the
#: assumed parent (1), its repair's checks through up to 8 closed neighbours' parents (8)
#: and the new parent (1); the expansion (1); per neighbour (8) a line-of-sight check
#: and a push or update with its parent (3).
_STEP_EVENTS = 1 + 8 + 1 + 1 + 8 * 3

# numba compiles a called function once per distinct argument types, and types a global
# int as a literal of its value: _record and _emit get int64 scalars only, so that one
# compilation serves every call site — the event kinds below, and np.int64(...) around a
# cell that is an int32 array element (heap, parent) or a literal.
_K_PUSH, _K_UPDATE, _K_EXPAND, _K_PARENT, _K_LOS_PASS, _K_LOS_FAIL = (
    np.int64(k) for k in (PUSH, UPDATE, EXPAND, PARENT, LOS_PASS, LOS_FAIL))


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _trace_room(ibuf, fbuf, n, need):
    """The buffers holding rows ``0..n-1``, grown (doubled) until ``need`` more rows fit."""
    cap = ibuf.shape[0]
    if n + need <= cap:
        return ibuf, fbuf
    while cap < n + need:
        cap *= 2
    nb_i = np.empty((cap, 6), dtype=np.int64)
    nb_f = np.empty((cap, 2), dtype=np.float64)
    # an element loop: a slice assignment would make numba compile the formatting of
    # its shape-mismatch error (seconds, on the first run)
    for r in range(n):
        for c in range(6):
            nb_i[r, c] = ibuf[r, c]
        nb_f[r, 0] = fbuf[r, 0]
        nb_f[r, 1] = fbuf[r, 1]
    return nb_i, nb_f


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _record(ibuf, fbuf, n, step, kind, cell, par, g, f, w):
    """Write event ``n`` into buffers that have room for it (:func:`_trace_room`); returns ``n + 1``.

    The search makes room before a step and writes the step's events through this,
    which never replaces the buffers: reassigning them inside the search's loop (as
    :func:`_emit` would, at every event) costs the untraced search about a third of its
    time in numba's reference counting of the loop's buffer variables.
    """
    if n >= ibuf.shape[0]:
        raise IndexError("search trace: event buffer overrun")
    ibuf[n, 0] = step
    ibuf[n, 1] = kind
    ibuf[n, 2] = cell % w
    ibuf[n, 3] = cell // w
    if par >= 0:
        ibuf[n, 4] = par % w
        ibuf[n, 5] = par // w
    else:
        ibuf[n, 4] = -1
        ibuf[n, 5] = -1
    fbuf[n, 0] = g
    fbuf[n, 1] = f
    return n + 1


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _emit(ibuf, fbuf, n, step, kind, cell, par, g, f, w):
    """Append event ``n``, growing the buffers if full; returns ``(ibuf, fbuf, n + 1)``."""
    ibuf, fbuf = _trace_room(ibuf, fbuf, n, np.int64(1))
    return ibuf, fbuf, _record(ibuf, fbuf, n, step, kind, cell, par, g, f, w)


# ------------------------------------------------------------------------ neighbours
@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _can_step(flat, w, h, s, k, nx, ny):
    """Whether ``(nx, ny)``, neighbour ``k`` of cell ``s``, is inside the map and passable."""
    return 0 <= nx < w and 0 <= ny < h and flat[s + _DX[k] + _DY[k] * w] != 0


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _cuts_corner(flat, w, s, k):
    """Whether neighbour step ``k`` from cell ``s`` is a diagonal past a blocked side cell."""
    return k >= 4 and (flat[s + _DX[k]] == 0 or flat[s + _DY[k] * w] == 0)


# ----------------------------------------------------------------------------- cost
@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _edge_cost(risk, risk_mode, ax, ay, bx, by, kg, ke):
    ddx = float(bx - ax)
    ddy = float(by - ay)
    c = kg * math.sqrt(ddx * ddx + ddy * ddy)
    if risk_mode == SEGMENT_RISK:
        c += ke * segment_risk(risk, ax, ay, bx, by)
    return c


#: Under segment risk path 1 replaces a visible path 2 only when cheaper by more than
#: this fraction: collinear paths 1 and 2 cost the same in exact arithmetic, and
#: rounding must not trade the straight segment for an extra waypoint.
_REL_TIE = 1e-9


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _clearly_less(a, b):
    return a < b - _REL_TIE * b


#: Winding of a cell that has no bound on that side (Phi*: lb = -inf or ub = +inf).
_NO_BOUND = -32768


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _pseudo_angle(c, d):
    """A strictly increasing stand-in for ``atan2(c, d)``, in (-2, 2] (2 is the half turn).

    ``c`` and ``d`` are the integer cross and dot products of a direction with the ray it
    is measured from. Each quadrant is one exact integer ratio and one correctly rounded
    division, so equal directions get equal values and distinct ones (the small integer
    vectors of a grid) keep their order: no atan2, no rounding in the comparisons.
    """
    if c >= 0:
        if d >= 0:
            return c / (c + d)
        return 1.0 - d / (c - d)
    if d >= 0:
        return c / (d - c)
    return -1.0 + d / (-c - d)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _angle_key(px2, py2, rx, ry, tx2, ty2):
    """The pseudo-angle at p from the ray p→s (direction ``(rx, ry)``) to the ray p→t.

    ``p`` and ``t`` are given in doubled coordinates (so square corners are integers).
    """
    tx = tx2 - px2
    ty = ty2 - py2
    return _pseudo_angle(rx * ty - ry * tx, rx * tx + ry * ty)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _side(c, d):
    """The sign of the angle in (-π, π] with cross ``c`` and dot ``d``: -1, 0 (along the ray) or +1."""
    if c > 0 or (c == 0 and d < 0):
        return 1
    if c < 0:
        return -1
    return 0


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _bound_key(bx, by, wind, rx, ry):
    """A stored bound ``(bx, by)`` with its winding as a key relative to the ray ``(rx, ry)``."""
    return 4.0 * wind + _pseudo_angle(rx * by - ry * bx, rx * bx + ry * by)


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def stored_bounds(s, parent, bnd, wnd, w):
    """``(lb, ub)`` of an expanded cell as keys relative to its own ray parent(s)→s (±inf: none)."""
    lbk = -math.inf
    ubk = math.inf
    p = parent[s]
    rx = 2 * (s % w - p % w)
    ry = 2 * (s // w - p // w)
    if wnd[s, 0] != _NO_BOUND:
        lbk = _bound_key(bnd[s, 0], bnd[s, 1], wnd[s, 0], rx, ry)
    if wnd[s, 1] != _NO_BOUND:
        ubk = _bound_key(bnd[s, 2], bnd[s, 3], wnd[s, 1], rx, ry)
    return lbk, ubk


# ---------------------------------------------------------------------------- Phi*
@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _update_bounds(s, start, parent, closed, bnd, wnd, flat, w, h):
    """Phi*'s UpdateBounds(s), with forbidden squares adjacent to the centre ``s``.

    Angles are measured at p = parent(s) from the ray p→s. The published bounds are
    angles and accumulate through a closed neighbour t of the same parent as
    ``lb(t) + θ(s, p, t)``; here each bound is kept as what that sum denotes, an
    absolute direction from p — ``bnd[s] = (lb dx, lb dy, ub dx, ub dy)`` in doubled
    coordinates — with its winding ``wnd[s]`` (how many half-turn wraps the sum made,
    so that a bound swept past ±π behaves as the real-valued sum does). Compared
    through :func:`_pseudo_angle`: cross and dot products, no atan2.

    Returns ``(lb, ub, opened)``: the bounds as keys relative to p→s (±inf: no bound),
    and a bitmask of the neighbours the expansion may update (bit k: neighbour k is
    inside the map, passable, not closed, and no diagonal past a blocked side square).
    """
    us = np.uint64(s)  # unsigned indices (cells are never negative): no wraparound arithmetic
    wnd[us, 0] = _NO_BOUND
    wnd[us, 1] = _NO_BOUND
    lbk = -math.inf
    ubk = math.inf
    sx = s % w
    sy = s // w
    interior = 0 < sx < w - 1 and 0 < sy < h - 1  # all eight neighbours inside the map
    # blocked: bit k set where neighbour k is forbidden or outside the map
    blocked = 0
    if interior:
        for k in range(8):
            blocked |= (flat[np.uint64(s + _DX[k] + _DY[k] * w)] == 0) << k
    else:
        for k in range(8):
            bx = sx + _DX[k]
            by = sy + _DY[k]
            if not (0 <= bx < w and 0 <= by < h) or flat[np.uint64(s + _DX[k] + _DY[k] * w)] == 0:
                blocked |= 1 << k
    # the diagonal steps that would cut a blocked side square's corner (bits 4..7)
    cut = ((((blocked | (blocked >> 1)) & 1) << 4) | ((((blocked >> 1) | (blocked >> 2)) & 1) << 5)
           | ((((blocked >> 2) | (blocked >> 3)) & 1) << 6) | (((blocked | (blocked >> 3)) & 1) << 7))
    if s == start:
        opened = 0
        for k in range(8):
            if (blocked >> k) & 1 == 0 and not closed[np.uint64(s + _DX[k] + _DY[k] * w)]:
                opened |= 1 << k
        return lbk, ubk, opened & ~cut
    p = parent[us]
    ppx = p % w
    ppy = p // w
    px2 = 2 * ppx
    py2 = 2 * ppy
    rx = 2 * sx - px2
    ry = 2 * sy - py2
    dps = (sx - ppx) ** 2 + (sy - ppy) ** 2
    reach = abs(rx) + abs(ry)
    us = np.uint64(s)
    opened = 0  # bit k: neighbour k is passable and not closed (filled below)
    free = ~blocked & 255
    has_n = False
    has_p = False
    bnx = np.int64(0)
    bny = np.int64(0)
    bpx = np.int64(0)
    bpy = np.int64(0)
    while blocked != 0:
        k = _LOW_BIT[blocked]
        blocked &= blocked - 1
        cx = 2 * (sx + _DX[k]) - px2
        cy = 2 * (sy + _DY[k]) - py2
        base = rx * cy - ry * cx
        vy_n = cy + 1 if cx > 0 else (cy - 1 if cx < 0 or cy > 0 else cy + 1)
        vx_n = cx - 1 if vy_n > 0 else cx + 1
        vy_p = cy - 1 if cx > 0 else (cy + 1 if cx < 0 or cy < 0 else cy - 1)
        vx_p = cx + 1 if vy_p > 0 else cx - 1
        take_n = (base < -reach) & ((not has_n) | (bnx * vy_n - bny * vx_n > 0))
        take_p = (base > reach) & ((not has_p) | (bpx * vy_p - bpy * vx_p < 0))
        bnx = vx_n if take_n else bnx
        bny = vy_n if take_n else bny
        bpx = vx_p if take_p else bpx
        bpy = vy_p if take_p else bpy
        has_n = has_n | take_n
        has_p = has_p | take_p
    if has_n:
        lbk = _bound_key(bnx, bny, 0, rx, ry)
        bnd[us, 0] = bnx
        bnd[us, 1] = bny
        wnd[us, 0] = 0
    if has_p:
        ubk = _bound_key(bpx, bpy, 0, rx, ry)
        bnd[us, 2] = bpx
        bnd[us, 3] = bpy
        wnd[us, 1] = 0
    # The passable neighbours t that bound s: "same" (closed, with the parent p, not the
    # start: its bounds carry over) and "nearer" (|p→t| < |p→s|, not p, not same: its
    # direction bounds s). Inside the map they are classified as bitmasks without
    # branches (which neighbours are closed, or share the parent, is as good as random
    # to a branch predictor), then visited in k order.
    m_same = 0
    m_near = 0
    m_closed = 0
    ustart = np.uint64(start)
    up = np.uint64(p)
    for k in range(8):
        # a neighbour outside the map (not free) reads s's own entries instead; the
        # masks below drop whatever they give
        ut = us + np.uint64(_DX[k] + _DY[k] * w) if (free >> k) & 1 else us
        cl = closed[ut]
        sm = cl & (parent[ut] == p) & (ut != ustart)
        nr = ((sx + _DX[k] - ppx) ** 2 + (sy + _DY[k] - ppy) ** 2 < dps) & (ut != up) & (not sm)
        m_closed |= cl << k
        m_same |= sm << k
        m_near |= nr << k
    m_same &= free
    m_near &= free
    opened = free & ~m_closed
    m = m_same | m_near
    while m != 0:
        k = _LOW_BIT[np.uint64(m)]
        m &= m - 1
        same = (m_same >> k) & 1 != 0
        nx = sx + _DX[k]
        ny = sy + _DY[k]
        ut = us + np.uint64(_DX[k] + _DY[k] * w)
        tx = 2 * nx - px2  # the ray p→t
        ty = 2 * ny - py2
        th_c = rx * ty - ry * tx
        th_d = rx * tx + ry * ty
        # Keys (a division each) are computed only for candidates that can move a bound.
        # A lower bound lies in (-π, 0] from the ray and an upper one in [0, π]; within a
        # side, the cross product with the bound so far orders winding-0 directions as
        # their keys do (the keys of distinct grid directions never round together), so
        # a candidate that is not strictly beyond it is skipped: its key could not pass
        # the strict comparison below. (An upper bound at the half turn is opposite a
        # candidate on the ray: cross 0, dot < 0; that pair is keyed.)
        th_side = 0
        if same:
            # t's bounds, measured from p→t, seen from p→s: the published lb(t) + θ. The
            # ray p→t is within a quarter turn of p→s, so the sum wraps past ±π exactly
            # when the bound changes side the "wrong" way round. (t is closed: no path-2
            # test of this expansion asks for its own angle.)
            th_side = _side(th_c, th_d)
        # Each candidate for the lower (j = 0) or the upper (j = 1) bound: for a same t
        # its own bounds, for a nearer t its direction.
        for j in range(2):
            uj = np.uint64(j)
            if same:
                wt = np.int64(wnd[ut, uj])
                if wt == _NO_BOUND:
                    continue
                bx = np.int64(bnd[ut, 2 * uj])
                by = np.int64(bnd[ut, 2 * uj + 1])
                c = rx * by - ry * bx
                d = rx * bx + ry * by
                side_s = _side(c, d)
                # the wrap: t on one side of p→s, the bound on the other side of p→s but on
                # t's side of p→t (the side of the bound from p→t is needed only then)
                if th_side * side_s < 0 and _side(tx * by - ty * bx, tx * bx + ty * by) == th_side:
                    wt += th_side
                # v = 4 wt + (a key in (-2, 2]): its sign and its order against a bound
                # of another winding follow from wt alone
                if j == 0 and (wt > 0 or (wt == 0 and side_s > 0) or (wt < 0 and lbk > -2.0)):
                    continue  # v > 0, or v <= -2 < lbk
                if j == 1 and (wt < 0 or (wt == 0 and c < 0) or (wt > 0 and ubk < 2.0)):
                    continue  # v < 0, or v >= 2 > ubk
            else:  # nearer: a neighbour nearer p bounds the ray at its own direction
                if (th_c >= 0) if j == 0 else (th_c <= 0):
                    continue
                wt = np.int64(0)
                bx = tx
                by = ty
                c = th_c
                d = th_d
            if wt == 0 and wnd[us, uj] == 0:  # a bound so far of winding 0: compare the vectors
                cr = np.int64(bnd[us, 2 * uj]) * by - np.int64(bnd[us, 2 * uj + 1]) * bx
                if j == 0 and cr <= 0:
                    continue
                if j == 1 and (cr > 0 or (cr == 0 and bnd[us, 2 * uj] * bx + bnd[us, 2 * uj + 1] * by > 0)):
                    continue
            v = 4.0 * wt + _pseudo_angle(c, d)
            if (v <= 0.0 and v > lbk) if j == 0 else (v >= 0.0 and v < ubk):
                if j == 0:
                    lbk = v
                else:
                    ubk = v
                bnd[us, 2 * uj] = bx
                bnd[us, 2 * uj + 1] = by
                wnd[us, uj] = wt
    return lbk, ubk, opened & ~cut


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _in_range(lw, lx, ly, uw, ux, uy, rx, ry, tx, ty):
    """Phi*'s path-2 test ``lb <= θ(t) <= ub``, decided on the bounds' vectors and windings.

    ``(lx, ly)``/``(ux, uy)`` with windings ``lw``/``uw`` are the bounds as
    :func:`_update_bounds` stores them (winding ``_NO_BOUND``: none), ``(rx, ry)`` the
    ray p→s and ``(tx, ty)`` the ray p→t, all in doubled coordinates from p. The answer
    is that of the keys, ``_bound_key`` of each bound against ``_pseudo_angle`` of t,
    without their divisions. A lower bound is stored only with a key <= 0, so w <= 0,
    and an upper one with a key >= 0, so w >= 0; a key lies in 4w + (-2, 2] and t's in
    (-2, 2], so a nonzero w passes t alone. With w = 0 a lower bound lies in (-π, 0]
    from the ray and an upper one in [0, π]: a t on the other side passes, and on the
    same side the cross product orders the two directions as their keys (distinct grid
    directions never share a key, parallel ones do). The one opposite pair, an upper
    bound on the ray and t at the half turn, has cross 0 and dot < 0.
    """
    ct = rx * ty - ry * tx
    if lw == 0 and ct < 0 and lx * ty - ly * tx < 0:
        return False  # t clockwise of the lower bound
    if uw == 0 and (ct > 0 or (ct == 0 and rx * tx + ry * ty < 0)):
        cu = ux * ty - uy * tx
        if cu > 0 or (cu == 0 and ux * tx + uy * ty < 0):
            return False  # t counter-clockwise of the upper bound
    return True


# ----------------------------------------------------------------------- the search
def new_workspace(n_cells: int) -> tuple:
    """Per-cell work arrays for :func:`search`, in the clean state it expects and leaves.

    ``(g, parent, closed, pos, hcell, hf, hh, bnd, wnd, touched)``: per cell its g, parent,
    closed flag and heap position (-1: none); the heap's entries (cell, f, h; see
    :func:`_heap_up`); ``bnd``/``wnd``: Phi*'s bounds, see :func:`_update_bounds`. A
    search resets only the cells it touched before returning, so reusing a workspace
    across searches on grids of one size saves allocating and filling ~60 bytes per
    cell each time. Plain numpy: called from Python only, it has nothing for numba to compile.
    """
    return (
        np.full(n_cells, np.inf), np.full(n_cells, -1, dtype=np.int32), np.zeros(n_cells, dtype=np.bool_),
        np.full(n_cells, -1, dtype=np.int32), np.empty(n_cells, dtype=np.int32), np.empty(n_cells),
        np.empty(n_cells), np.empty((n_cells, 4), dtype=np.int32), np.empty((n_cells, 2), dtype=np.int16),
        np.empty(n_cells, dtype=np.int32),
    )


# ------------------------------------------------------------------ search helpers
@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _best_closed_neighbour(s, flat, risk, risk_mode, w, h, kg, ke, step_straight, step_diagonal, g, closed, nbrs):
    """Lazy Theta*'s repair of ``s``, path 1: the closed neighbour with the cheapest step to ``s``.

    Returns ``(g via it, it, number of closed neighbours)``; the closed neighbours —
    corner-cutting diagonals included — are left in ``nbrs`` for :func:`_repair_via_parents`.
    """
    best = np.inf
    best_t = -1
    sxx = s % w
    syy = s // w
    n_nb = 0
    for k in range(8):
        nx = sxx + _DX[k]
        ny = syy + _DY[k]
        if not _can_step(flat, w, h, s, k, nx, ny):
            continue
        t = ny * w + nx
        if not closed[t]:
            continue
        nbrs[n_nb] = t
        n_nb += 1
        if _cuts_corner(flat, w, s, k):
            continue
        if risk_mode == NODE_RISK:
            v = g[t] + (step_straight if k < 4 else step_diagonal)
        else:
            v = g[t] + _edge_cost(risk, risk_mode, nx, ny, sxx, syy, kg, ke)
        if v < best:
            best = v
            best_t = t
    return best, best_t, n_nb


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _repair_via_parents(s, p, best, best_t, passable, risk, risk_mode, w, kg, ke, g, parent, nbrs, n_nb,
                        los_checks, trace, step, ibuf, fbuf, n_ev):
    """Lazy Theta*'s repair of ``s`` under segment risk, path 2 through a closed neighbour's parent.

    Without the triangle inequality one step from the best closed neighbour can cost
    far more than path 2 through a closed neighbour's parent: weigh those too (each
    parent once, a line of sight only where it would win). Returns ``(best, best_t,
    los_checks, n_ev)``; events go into the room :func:`search` reserved.
    """
    sxx = s % w
    syy = s // w
    for i in range(n_nb):
        q = parent[nbrs[i]]
        if q == nbrs[i] or q == p:
            continue
        seen = False
        for j in range(i):
            seen = seen or parent[nbrs[j]] == q
        if seen:
            continue
        qx = q % w
        qy = q // w
        v = g[q] + _edge_cost(risk, risk_mode, qx, qy, sxx, syy, kg, ke)
        if _clearly_less(best, v):
            continue
        los_checks += 1
        ok = los_kernel(passable, qx, qy, sxx, syy)
        if trace:
            n_ev = _record(ibuf, fbuf, n_ev, step, _K_LOS_PASS if ok else _K_LOS_FAIL,
                           np.int64(s), np.int64(q), np.nan, np.nan, w)
        if ok:
            best = v
            best_t = q
    return best, best_t, los_checks, n_ev


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _extract_path(parent, start, goal, w):
    """The k×2 ``(x, y)`` path from ``start`` to ``goal`` along the parent pointers."""
    k = 1
    c = goal
    while c != start:
        c = parent[c]
        k += 1
    path = np.empty((k, 2), dtype=np.int64)
    c = goal
    for i in range(k - 1, -1, -1):
        path[i, 0] = c % w
        path[i, 1] = c // w
        c = parent[c]
    return path


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _reset_workspace(touched, n_touched, g, parent, closed, pos):
    """Leave the workspace clean: only the touched cells changed (bnd, wnd and the heap need no reset)."""
    for i in range(n_touched):
        c = touched[i]
        g[c] = np.inf
        parent[c] = -1
        closed[c] = False
        pos[c] = -1


# ----------------------------------------------------------------------- the search
def _make_search(algo, risk_mode, name):
    """The compiled search of planner ``algo`` under ``risk_mode``: see :func:`search`.

    ``algo`` and ``risk_mode`` are constants of the kernel (closure variables), so numba
    prunes the branches of the other planners and risk model before it types the body
    (its dead-branch pruning, also in the ``inline="always"`` helpers once inlined): a
    first plan compiles only the code its planner runs, ~5 s of CPU for Phi* under node
    risk against ~7 s for the one kernel of every planner and model this replaces, and the
    results are the same, bit for bit (the branches pruned are those the constants never
    take). ``name`` is the kernel's own (its module global's), see below.
    """

    def search(passable, risk, sx, sy, gx, gy, kg, kh, ke, trace,
               g, parent, closed, pos, hcell, hf, hh, bnd, wnd, touched):
        h, w = passable.shape
        start = sy * w + sx
        goal = gy * w + gx
        nbrs = np.empty(8, dtype=np.int64)
        flat = passable.ravel()
        n_touched = 0
        # The node-risk term of f, ke·E(t), is +0.0 when ke = 0 (risk is finite): skip reading E then.
        node_risk = risk_mode == NODE_RISK and ke != 0.0
        step_straight = kg * 1.0
        step_diagonal = kg * math.sqrt(2.0)
        cap = 1024 if trace else 1
        ibuf = np.empty((cap, 6), dtype=np.int64)
        fbuf = np.empty((cap, 2), dtype=np.float64)
        n_ev = np.int64(0)
        n_heap = 0
        opened = 0  # Phi*: the open neighbours of the node being expanded (bit k)
        lw = uw = np.int64(_NO_BOUND)  # and its bounds: windings and vectors
        lx = ly = ux = uy = rx2 = ry2 = np.int64(0)
        expanded = 0
        los_checks = 0
        guard_rejects = 0
        found = False

        # start
        touched[n_touched] = start
        n_touched += 1
        g[start] = 0.0
        parent[start] = start
        hs = math.sqrt(float((gx - sx) ** 2 + (gy - sy) ** 2))
        fs = kh * hs + (ke * risk[sy, sx] if risk_mode == NODE_RISK else 0.0)
        hcell[0] = start
        hf[0] = fs
        hh[0] = hs
        pos[start] = 0
        n_heap = 1
        if trace:
            n_ev = _record(ibuf, fbuf, n_ev, np.int64(0), _K_PUSH, np.int64(start), np.int64(start), 0.0, fs, w)
            n_ev = _record(ibuf, fbuf, n_ev, np.int64(0), _K_PARENT, np.int64(start), np.int64(start), 0.0, fs, w)

        while n_heap > 0 and not found:
            # The trace buffers are replaced (grown) only out here, never inside the steps' loop:
            # numba counts references to a loop's reassigned arrays at every iteration, which
            # would cost the untraced search about a third of its time.
            if trace:
                ibuf, fbuf = _trace_room(ibuf, fbuf, n_ev, np.int64(_STEP_EVENTS))
            while n_heap > 0:
                if trace and n_ev + _STEP_EVENTS > ibuf.shape[0]:
                    break  # a step might not fit: grow the buffers
                s = hcell[0]
                fs = hf[0]  # the popped key
                hs = hh[0]
                n_heap -= 1
                pos[s] = -1
                if n_heap > 0:
                    _heap_down(hcell, hf, hh, pos, n_heap)
                expanded += 1
                step = expanded

                if algo == LAZY_THETA and parent[s] != s:
                    # SetVertex: confirm the assumed line of sight, else repair from closed neighbours.
                    p = parent[s]
                    los_checks += 1
                    ok = los_kernel(passable, p % w, p // w, s % w, s // w)
                    if trace:
                        n_ev = _record(ibuf, fbuf, n_ev, step, _K_LOS_PASS if ok else _K_LOS_FAIL,
                                       np.int64(s), np.int64(p), np.nan, np.nan, w)
                    if not ok:
                        # SetVertex's repair: the best closed neighbour, or (segment risk) its parent
                        best, best_t, n_nb = _best_closed_neighbour(
                            s, flat, risk, risk_mode, w, h, kg, ke, step_straight, step_diagonal, g, closed, nbrs)
                        if risk_mode == SEGMENT_RISK:
                            best, best_t, los_checks, n_ev = _repair_via_parents(
                                s, p, best, best_t, passable, risk, risk_mode, w, kg, ke, g, parent, nbrs, n_nb,
                                los_checks, trace, step, ibuf, fbuf, n_ev)
                        g[s] = best
                        parent[s] = best_t
                        fs = best + kh * hs + (ke * risk[s // w, s % w] if risk_mode == NODE_RISK else 0.0)
                        if trace:
                            n_ev = _record(ibuf, fbuf, n_ev, step, _K_PARENT, np.int64(s), np.int64(best_t), g[s], fs, w)
                        if (risk_mode == SEGMENT_RISK and n_heap > 0
                                and _key_less(hf[0], hh[0], np.int64(hcell[0]), fs, hs, np.int64(s))):
                            # The repaired g can be far above the assumed one; expanding s anyway
                            # would close it before open nodes that offer it a cheaper parent,
                            # for good. Back into the open list, its parent now confirmed.
                            _heap_up(hcell, hf, hh, pos, n_heap, np.int64(s), fs, hs)
                            n_heap += 1
                            expanded -= 1  # popped, not expanded
                            continue

                closed[s] = True
                if trace:
                    n_ev = _record(ibuf, fbuf, n_ev, step, _K_EXPAND, np.int64(s), np.int64(parent[s]), g[s], fs, w)
                if s == goal:
                    found = True
                    break
                sxx = s % w
                syy = s // w
                ps = parent[s]
                psx = ps % w
                psy = ps // w
                if algo == PHI_STAR:
                    lbk, ubk, opened = _update_bounds(s, start, parent, closed, bnd, wnd, flat, w, h)
                    # The path-2 tests below compare directions with the bounds as vectors (doubled
                    # coordinates from the parent) and windings, not keys: see _in_range.
                    us = np.uint64(s)
                    lw = np.int64(wnd[us, 0])
                    uw = np.int64(wnd[us, 1])
                    lx = np.int64(bnd[us, 0])
                    ly = np.int64(bnd[us, 1])
                    ux = np.int64(bnd[us, 2])
                    uy = np.int64(bnd[us, 3])
                    rx2 = 2 * (sxx - psx)  # the ray parent(s)→s
                    ry2 = 2 * (syy - psy)
                gs = g[s]  # neither s nor its parent (both closed) is updated below
                gps = g[ps]
                interior = 0 < sxx < w - 1 and 0 < syy < h - 1  # all eight neighbours inside the map
                for k in range(8):
                    nx = sxx + _DX[k]
                    ny = syy + _DY[k]
                    # _can_step, not closed, not _cuts_corner, written out: numba's IR-level inlining
                    # of the helper costs this loop 20-25 % (measured), so the hot loop keeps it inline
                    t = s + _DX[k] + _DY[k] * w
                    ut = np.uint64(t)
                    if algo == PHI_STAR:  # UpdateBounds has classified the neighbours
                        if (opened >> k) & 1 == 0:
                            continue
                    else:
                        if not interior and (nx < 0 or ny < 0 or nx >= w or ny >= h):
                            continue
                        if flat[ut] == 0 or closed[ut]:
                            continue
                        if k >= 4 and (flat[np.uint64(s + _DX[k])] == 0 or flat[np.uint64(s + _DY[k] * w)] == 0):
                            continue
                    gt = g[ut]
                    if gt == np.inf:
                        # first visit: remember the cell for the reset
                        touched[n_touched] = t
                        n_touched += 1

                    # Choose the parent: path 2 (the parent of s) or path 1 (s itself). A line of
                    # sight is checked only when the outcome can depend on it — when path 2 or
                    # path 1 would improve g(t); otherwise neither branch updates t (the same
                    # result as checking first, with fewer checks).
                    if algo == LAZY_THETA:  # path 2 assumed; SetVertex checks it at expansion
                        cand = ps
                        new_g = gps + _edge_cost(risk, risk_mode, psx, psy, nx, ny, kg, ke)
                        if risk_mode == SEGMENT_RISK and ps != s:  # path 1 may be cheaper (see below)
                            g1 = gs + _edge_cost(risk, risk_mode, sxx, syy, nx, ny, kg, ke)
                            if _clearly_less(g1, new_g):
                                cand = s
                                new_g = g1
                        try_path2 = False
                    else:
                        if risk_mode == NODE_RISK:  # a neighbour step costs kg or kg·√2
                            g1 = gs + (step_straight if k < 4 else step_diagonal)
                        else:
                            g1 = gs + _edge_cost(risk, risk_mode, sxx, syy, nx, ny, kg, ke)
                        cand = s
                        new_g = g1
                        try_path2 = (algo == BASIC_THETA and ps != s) or (algo == PHI_STAR and s != start)
                    if try_path2 and algo == PHI_STAR:
                        # Phi*: path 2 only within the angle range. Tested first: outside it t can
                        # only take path 1, whose test (g1 < g(t)) needs no g2.
                        try_path2 = _in_range(lw, lx, ly, uw, ux, uy, rx2, ry2, 2 * (nx - psx), 2 * (ny - psy))
                    g2 = np.inf  # read only where path 2 is tried, which sets it first
                    if try_path2:
                        g2 = gps + _edge_cost(risk, risk_mode, psx, psy, nx, ny, kg, ke)
                        if g2 >= gt and g1 >= gt:
                            continue
                        if risk_mode == SEGMENT_RISK and _clearly_less(g1, g2):
                            # The published rule takes path 2 whenever it is visible, which is
                            # right only under the triangle inequality; integrated risk breaks
                            # it (a shortcut over risky cells), so keep the cheaper path.
                            try_path2 = False
                    if try_path2:
                        # count, check, record: as at the other two line-of-sight sites, written out,
                        # since a helper taking the trace buffers measured 11-18 % slower (untraced)
                        los_checks += 1
                        ok = los_kernel(passable, psx, psy, nx, ny)
                        if trace:
                            n_ev = _record(ibuf, fbuf, n_ev, step, _K_LOS_PASS if ok else _K_LOS_FAIL,
                                           np.int64(t), np.int64(ps), np.nan, np.nan, w)
                        if ok:
                            cand = ps
                            new_g = g2
                        elif algo == PHI_STAR:
                            guard_rejects += 1
                    if new_g < gt:
                        g[ut] = new_g
                        parent[ut] = cand
                        i = pos[ut]
                        if i < 0:  # not open: first visit (an unvisited cell's g is inf), H is fixed per cell
                            ht = math.sqrt(float((gx - nx) ** 2 + (gy - ny) ** 2))
                            i = n_heap
                            n_heap += 1
                            kind = _K_PUSH
                        else:
                            ht = hh[i]
                            kind = _K_UPDATE
                        ft = new_g + kh * ht + (ke * risk[ny, nx] if node_risk else 0.0)
                        _heap_up(hcell, hf, hh, pos, i, t, ft, ht)
                        if trace:
                            n_ev = _record(ibuf, fbuf, n_ev, step, kind, np.int64(t), np.int64(cand), new_g, ft, w)
                            n_ev = _record(ibuf, fbuf, n_ev, step, _K_PARENT, np.int64(t), np.int64(cand), new_g, ft, w)

        if found:
            path = _extract_path(parent, start, goal, w)
            g_goal = g[goal]
        else:
            path = np.empty((0, 2), dtype=np.int64)
            g_goal = np.inf
        _reset_workspace(touched, n_touched, g, parent, closed, pos)
        return found, path, g_goal, expanded, los_checks, guard_rejects, ibuf, fbuf, n_ev

    # A name of its own per kernel: numba names a compiled function's environment (the
    # Python objects its machine code uses, e.g. the dtypes of the arrays it returns) after
    # the function's qualified name and a counter of the compiling process. Eight closures
    # named alike, compiled by different processes (one `uavplan plan` per planner), could
    # reach the cache under one environment name; a process that then loaded two of them
    # gave the second the first's environment ("NRT_adapt_ndarray_to_python: 'descr' is
    # NULL" on Phi* then A*, tests/planners/test_search_kernels.py).
    search.__name__ = search.__qualname__ = name
    return njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)(search)


# The compiled searches, one per (planner, risk model): module globals, so that
# tools.compile_note finds them (it guards every planners kernel it finds in a module).
_search_a_star_node = _make_search(A_STAR, NODE_RISK, "_search_a_star_node")
_search_a_star_segment = _make_search(A_STAR, SEGMENT_RISK, "_search_a_star_segment")
_search_basic_theta_node = _make_search(BASIC_THETA, NODE_RISK, "_search_basic_theta_node")
_search_basic_theta_segment = _make_search(BASIC_THETA, SEGMENT_RISK, "_search_basic_theta_segment")
_search_lazy_theta_node = _make_search(LAZY_THETA, NODE_RISK, "_search_lazy_theta_node")
_search_lazy_theta_segment = _make_search(LAZY_THETA, SEGMENT_RISK, "_search_lazy_theta_segment")
_search_phi_star_node = _make_search(PHI_STAR, NODE_RISK, "_search_phi_star_node")
_search_phi_star_segment = _make_search(PHI_STAR, SEGMENT_RISK, "_search_phi_star_segment")

#: The compiled search of each ``(planner code, risk model)``.
SEARCHES = {
    (A_STAR, NODE_RISK): _search_a_star_node,
    (A_STAR, SEGMENT_RISK): _search_a_star_segment,
    (BASIC_THETA, NODE_RISK): _search_basic_theta_node,
    (BASIC_THETA, SEGMENT_RISK): _search_basic_theta_segment,
    (LAZY_THETA, NODE_RISK): _search_lazy_theta_node,
    (LAZY_THETA, SEGMENT_RISK): _search_lazy_theta_segment,
    (PHI_STAR, NODE_RISK): _search_phi_star_node,
    (PHI_STAR, SEGMENT_RISK): _search_phi_star_segment,
}


def search(passable, risk, sx, sy, gx, gy, kg, kh, ke, risk_mode, algo, trace,
           g, parent, closed, pos, hcell, hf, hh, bnd, wnd, touched):
    """Best-first search from (sx, sy) to (gx, gy) on cell centres, planner ``algo`` under ``risk_mode``.

    The per-cell arrays come from :func:`new_workspace` (clean) and are clean again on
    return. Returns ``(found, path (k×2 int64), g_goal, expanded, los_checks,
    guard_rejects, ibuf, fbuf, n_events)``; ``guard_rejects`` counts Phi* path-2
    candidates admitted by the angle range but refused by the exact line-of-sight guard.
    Runs the compiled search of :data:`SEARCHES` for ``(algo, risk_mode)``.
    """
    return SEARCHES[algo, risk_mode](passable, risk, sx, sy, gx, gy, kg, kh, ke, trace,
                                     g, parent, closed, pos, hcell, hf, hh, bnd, wnd, touched)


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
