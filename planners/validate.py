"""Trajectory validators: the paper's rounding check (§4.4–4.5) and an exact one.

Both judge the same sample points (:meth:`planners.bezier.Trajectory.sample`), so their
verdicts compare point by point (:func:`planners.compare.compare`).

Geometry (docs/design.md): cell ``(x, y)`` is the closed square ``[x±0.5] × [y±0.5]``;
cells outside the map are forbidden; touching a forbidden square counts. The forbidden
cells are blocked ∪ buffer with the safety feature, blocked only without it.

* :func:`validate_rounding` — each sample is rounded (``np.rint``, half to even) to a
  cell and judged by that cell's class; the trajectory passes iff every sample does.
* :class:`ExactValidator` — each piece is intersected *analytically* with the closed
  forbidden squares near it and with the four closed half-planes outside the map: a
  piece is split where ``x'(t)`` or ``y'(t)`` vanishes, so that on each part both
  coordinates are monotone; the part's preimage of a column strip ``[x-½, x+½]`` is
  one ``t``-interval (a quadratic equation), and within it the preimage of the row
  strip is one sub-interval — the exact contact interval with that square. Only the
  cells the part actually crosses are visited (O(length) per piece). A collision
  between two sample points is therefore always caught. Floating point is handled
  conservatively: squares are inflated by :data:`CONTACT_TOLERANCE` (1e-9 cell), so a
  true touch is never missed, and a curve passing within ~1e-9 of a square may be
  reported as touching it. The clearance of a free curve is exact too: per monotone
  part, the nearby forbidden squares' distances come from the part's ends (which
  include where an edge is nearest) and the cubic ``(P(t) - corner)·P'(t) = 0``.
  shapely serves the prepared forbidden region and a flattened cross-check.

A consequence of the closed-square geometry: the rounded cell of a point always
contains it (``|p - rint(p)| ≤ ½``), so whenever the rounding validator fails a sample
the exact one fails it too — the rounding validator has no false positives, only false
negatives (ties at cell borders, and collisions between samples).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numba
import numpy as np
import shapely

from .arrays import ValueEq, readonly
from .bezier import _CEIL_SLACK, SAMPLE_SPACING, Trajectory, _arc_length, _point, _sample_kernel
from .grid import BLOCKED, BUFFER, CLASS_NAMES, FORBIDDEN_BITS, Environment
from .frozen import frozen

__all__ = [
    "POINT_CLASSES",
    "OK",
    "BUFFER_HIT",
    "BLOCKED_HIT",
    "OUTSIDE",
    "CONTACT_TOLERANCE",
    "CLEARANCE_TOLERANCE",
    "Verdict",
    "validate_rounding",
    "ExactValidator",
    "validate_exact",
]

#: Per-point classes; ``Verdict.point_classes`` holds indices into this tuple.
POINT_CLASSES = ("ok", "buffer", "blocked", "outside")
OK, BUFFER_HIT, BLOCKED_HIT, OUTSIDE = 0, 1, 2, 3
#: Inflation of every forbidden square / half-plane in the exact test (cells).
CONTACT_TOLERANCE = 1e-9
#: Chord error bound of the flattening used by the shapely cross-check of the clearance (cells).
CLEARANCE_TOLERANCE = 1e-4
#: :data:`planners.grid.FORBIDDEN_BITS` with and without the safety feature, as the kernels take them
#: (int64 values: a literal would compile second versions of the callees).
_BITS_S, _BITS_N = np.int64(FORBIDDEN_BITS[True]), np.int64(FORBIDDEN_BITS[False])
#: A clearance above this many CONTACT_TOLERANCEs proves that a curve has no contact, so the judge
#: kernel does not look for any: a contact is a point within CONTACT_TOLERANCE of a forbidden square
#: in the max norm (the squares are inflated), so within sqrt(2) of it in the Euclidean one, and the
#: clearance is exact up to rounding (~1e-14 cells): 4 leaves a margin far above both.
_CONTACT_FREE = 4.0
#: The clearance's first bound (:func:`_clearance_of`'s ``rings``), without and with the safety feature: the
#: squares within two cells of the parts' ends. With the buffer, which the search's paths hug (a median
#: clearance of ~0.05 cells on the default campaign), they give a small bound at once and prune the
#: search; without it the blocked squares lie behind the buffer, a cell or more away, and the rings
#: cost more than they save (the clearance without the buffer 12 % faster without them): none.
_RINGS = (np.int64(0), np.int64(2))

_NAN = float("nan")
_EMPTY2 = np.zeros((0, 2), dtype=np.float64)
_EMPTY3 = np.zeros((0, 3), dtype=np.float64)
for _a in (_EMPTY2, _EMPTY3):
    _a.setflags(write=False)


@dataclass(frozen=True, eq=False)
class Verdict(ValueEq):
    """A validator's judgement of one trajectory.

    Attributes
    ----------
    validator : ``"rounding"`` or ``"exact"``.
    safety : whether buffer cells were forbidden.
    ok : the trajectory verdict (exact: the whole continuous curve is free).
    points : m×2 float64, the trajectory's sample points.
    point_classes : uint8 per point, index into :data:`POINT_CLASSES` (rounding: class of
        the rounded cell; exact: the point's true class, blocked before buffer before outside).
    clearance : exact: minimum distance from the curve to the forbidden region (outside of
        the map included), computed exactly (:meth:`ExactValidator.clearance`); 0.0 iff
        in contact. Rounding: nan.
    contacts : exact: c×2 float64, the curve point at the middle of each contact interval;
        rounding: shape (0, 2).
    contact_intervals : exact: c×3 float64 rows ``(piece, t_start, t_end)``, merged per
        piece, where the curve is inside or on the forbidden region; rounding: (0, 3).
    """

    validator: str
    safety: bool
    ok: bool
    points: np.ndarray
    point_classes: np.ndarray
    clearance: float
    contacts: np.ndarray
    contact_intervals: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "safety", bool(self.safety))
        object.__setattr__(self, "ok", bool(self.ok))
        object.__setattr__(self, "clearance", float(self.clearance))
        object.__setattr__(self, "points", readonly(np.asarray(self.points, dtype=np.float64).reshape(-1, 2)))
        object.__setattr__(self, "point_classes", readonly(np.asarray(self.point_classes, dtype=np.uint8).reshape(-1)))
        object.__setattr__(self, "contacts", readonly(np.asarray(self.contacts, dtype=np.float64).reshape(-1, 2)))
        object.__setattr__(
            self, "contact_intervals", readonly(np.asarray(self.contact_intervals, dtype=np.float64).reshape(-1, 3))
        )

    @property
    def failing(self) -> np.ndarray:
        """int64 indices of the sample points whose class is not ``ok``."""
        return np.flatnonzero(self.point_classes != OK)


def _verdict(validator: str, safety: bool, ok: bool, points: np.ndarray, point_classes: np.ndarray,
             clearance: float, contacts: np.ndarray, contact_intervals: np.ndarray, new=object.__new__,
             put=object.__setattr__) -> Verdict:
    """A verdict from kernel output, trusted: read-only arrays of the right dtypes and shapes (no
    ``__post_init__``; a plain function, since a class method's call costs as much as the object;
    its ``__dict__`` a dict display, cheaper than filling the instance's own)."""
    v = new(Verdict)
    put(v, "__dict__", {"validator": validator, "safety": safety, "ok": ok, "points": points,
                        "point_classes": point_classes, "clearance": clearance, "contacts": contacts,
                        "contact_intervals": contact_intervals})
    return v


# ------------------------------------------------------------------------ rounding
@numba.njit(cache=True, no_cfunc_wrapper=True)
def _cell_pair(x: int, y: int, classes: np.ndarray):
    """Class of cell ``(x, y)`` as a sample in it is judged: (with, without the safety feature)."""
    h, w = classes.shape
    if x < 0 or x >= w or y < 0 or y >= h:
        return OUTSIDE, OUTSIDE
    c = classes[y, x]
    if c == BLOCKED:
        return BLOCKED_HIT, BLOCKED_HIT
    if c == BUFFER:
        return BUFFER_HIT, OK
    return OK, OK


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _rounding_classes(pts: np.ndarray, classes: np.ndarray):
    """Class of each sample's rounded cell (half to even), row 0 with the safety feature, row 1
    without, and the number of samples each fails."""
    out = np.zeros((2, pts.shape[0]), dtype=np.uint8)  # rows: with, without the safety feature
    bad_with = bad_without = 0
    for i in range(pts.shape[0]):
        a, b = _cell_pair(int(np.rint(pts[i, 0])), int(np.rint(pts[i, 1])), classes)
        out[0, i], out[1, i] = a, b
        bad_with += a != OK
        bad_without += b != OK
    return out, bad_with, bad_without


def rounding_verdicts(env: Environment, traj: Trajectory) -> tuple[Verdict, Verdict]:
    """:func:`validate_rounding` with and without the safety feature, in one pass: (with, without)."""
    pts = traj.sample()
    cls, bad_with, bad_without = _rounding_classes(pts, env.classes)
    cls.setflags(write=False)
    return (_verdict("rounding", True, bad_with == 0, pts, cls[0], _NAN, _EMPTY2, _EMPTY3),
            _verdict("rounding", False, bad_without == 0, pts, cls[1], _NAN, _EMPTY2, _EMPTY3))


def validate_rounding(env: Environment, traj: Trajectory, *, safety: bool = True) -> Verdict:
    """The paper's validator (§4.4, §4.5): judge each sample by its rounded cell.

    A sample ``(x, y)`` is rounded to ``(rint(x), rint(y))`` (round half to even) and
    classed ``outside`` off the map, ``blocked`` on a blocked cell, ``buffer`` on a
    buffer cell when ``safety`` (``ok`` without it), else ``ok``. The trajectory passes
    iff every sample is ``ok``. ``clearance`` is nan; there are no contacts.
    """
    return rounding_verdicts(env, traj)[0 if safety else 1]


# --------------------------------------------------------------------------- exact
@numba.njit(cache=True, no_cfunc_wrapper=True)
def _f(c0: float, c1: float, c2: float, t: float) -> float:
    return c0 + t * (c1 + t * c2)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _root(c0: float, c1: float, c2: float, v: float, lo: float, hi: float) -> float:
    """The root of c0 + c1 t + c2 t² = v in [lo, hi] on a monotone part (clamped)."""
    d = c0 - v
    if c2 == 0.0:
        t = -d / c1
    else:
        disc = c1 * c1 - 4.0 * c2 * d
        if disc < 0.0:
            disc = 0.0
        sq = np.sqrt(disc)
        q = -0.5 * (c1 + sq) if c1 >= 0.0 else -0.5 * (c1 - sq)
        r1 = q / c2
        r2 = d / q if q != 0.0 else r1
        e1 = max(lo - r1, r1 - hi, 0.0)
        e2 = max(lo - r2, r2 - hi, 0.0)
        t = r1 if e1 <= e2 else r2
    if t < lo:
        t = lo
    if t > hi:
        t = hi
    return t


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _preimage(c0: float, c1: float, c2: float, lo: float, hi: float, a: float, b: float):
    """``{t ∈ [lo, hi] : a ≤ f(t) ≤ b}`` for f monotone on [lo, hi]: (nonempty, t_start, t_end)."""
    flo = _f(c0, c1, c2, lo)
    fhi = _f(c0, c1, c2, hi)
    if flo <= fhi:
        if a > fhi or b < flo:
            return False, 0.0, 0.0
        ts = lo if a <= flo else _root(c0, c1, c2, a, lo, hi)
        te = hi if b >= fhi else _root(c0, c1, c2, b, lo, hi)
    else:
        if a > flo or b < fhi:
            return False, 0.0, 0.0
        ts = lo if b >= flo else _root(c0, c1, c2, b, lo, hi)
        te = hi if a <= fhi else _root(c0, c1, c2, a, lo, hi)
    if ts > te:
        ts = te = 0.5 * (ts + te)
    return True, ts, te


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _push(buf: np.ndarray, n: int, p: float, a: float, b: float) -> np.ndarray:
    if n >= buf.shape[0]:
        nb = np.empty((buf.shape[0] * 2, 3))
        for r in range(n):  # not nb[:n] = buf[:n]: numba would compile its shape-error message
            nb[r, 0] = buf[r, 0]
            nb[r, 1] = buf[r, 1]
            nb[r, 2] = buf[r, 2]
        buf = nb
    buf[n, 0] = p
    buf[n, 1] = a
    buf[n, 2] = b
    return buf


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _monotone_splits(bx, by, cx, cy, splits):
    """Sorted ``t`` in [0, 1] splitting a quadratic ``a + b t + c t²`` where x' or y' is zero.

    On each part both coordinates are monotone, so its bounding box is that of its ends.
    ``splits`` is a 4-slot scratch array; the result is a view of it.
    """
    ns = 0
    splits[ns] = 0.0
    ns += 1
    if cx != 0.0:
        tv = -bx / (2.0 * cx)
        if 0.0 < tv < 1.0:
            splits[ns] = tv
            ns += 1
    if cy != 0.0:
        tv = -by / (2.0 * cy)
        if 0.0 < tv < 1.0:
            splits[ns] = tv
            ns += 1
    splits[ns] = 1.0
    ns += 1
    if ns == 4 and splits[2] < splits[1]:  # only the two inner values can be out of order
        splits[1], splits[2] = splits[2], splits[1]
    return splits[:ns]


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _columns(x0: float, x1: float, pad: float, w: int):
    """The map columns whose strip ``[col-½-pad, col+½+pad]`` meets the x-range of ``x0``..``x1``."""
    c_lo = max(0, int(np.ceil(min(x0, x1) - 0.5 - pad)))
    c_hi = min(w - 1, int(np.floor(max(x0, x1) + 0.5 + pad)))
    return c_lo, c_hi


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _column_rows(ax, ay, bx, by, cx, cy, s0, s1, col, pad, h):
    """A monotone part's visit of column ``col`` (strip padded by ``pad``).

    Returns ``(met, t_a, t_b, r_lo, r_hi)``: the t-interval of the part inside the
    column strip, and the map rows whose padded squares its y-range there meets.
    """
    ok, ta, tb = _preimage(ax, bx, cx, s0, s1, col - 0.5 - pad, col + 0.5 + pad)
    if not ok:
        return False, ta, tb, 0, -1
    ya, yb = _f(ay, by, cy, ta), _f(ay, by, cy, tb)
    r_lo = max(0, int(np.ceil(min(ya, yb) - 0.5 - pad)))
    r_hi = min(h - 1, int(np.floor(max(ya, yb) + 0.5 + pad)))
    return True, ta, tb, r_lo, r_hi


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _contact_kernel(power: np.ndarray, cells: np.ndarray, bits: int, sub_bits: int, lo: int, hi: int, eps: float):
    """Raw (piece, t_start, t_end) contact intervals of the pieces outside ``[lo, hi)`` (all of them
    for an empty range) with the forbidden region — the cells whose value ``c`` has bit ``c`` of
    ``bits`` set (``cells`` an environment's classes and :data:`planners.grid.FORBIDDEN_BITS`, or
    a 0/1 raster and ``2``) — and, in the same pass, with the region of ``sub_bits`` ⊆ it (each in
    the order a pass over that region alone would find them): ``(raw, raw_sub)``.
    A piece's intervals are its own: the judge kernel copies those of pieces another curve shares."""
    h, w = cells.shape
    buf = np.empty((16, 3))
    bsub = np.empty((16, 3))
    n = np.int64(0)  # not the literal 0, which would compile a second _push
    m = np.int64(0)
    # outside the map: four closed half-planes, x ≤ lo, x ≥ hi, y ≤ lo, y ≥ hi
    out_lo = (-np.inf, w - 0.5 - eps, -np.inf, h - 0.5 - eps)
    out_hi = (-0.5 + eps, np.inf, -0.5 + eps, np.inf)
    splits = np.empty(4)
    for p in range(power.shape[0]):
        if lo <= p < hi:
            continue
        ax, ay = power[p, 0, 0], power[p, 0, 1]
        bx, by = power[p, 1, 0], power[p, 1, 1]
        cx, cy = power[p, 2, 0], power[p, 2, 1]
        sp = _monotone_splits(bx, by, cx, cy, splits)
        ns = sp.shape[0]
        for k in range(ns - 1):
            s0, s1 = sp[k], sp[k + 1]
            if s1 < s0:
                continue
            # A part whose box, padded by eps, stays inside the map's and meets no forbidden square
            # has no contact: the walk below would visit only squares of that box (its columns'
            # rows lie in the box's rows) and the half-planes beyond it. Skipped: the same intervals.
            xa, xb = _f(ax, bx, cx, s0), _f(ax, bx, cx, s1)
            ya, yb = _f(ay, by, cy, s0), _f(ay, by, cy, s1)
            if (min(xa, xb) > -0.5 + eps and max(xa, xb) < w - 0.5 - eps and min(ya, yb) > -0.5 + eps
                    and max(ya, yb) < h - 0.5 - eps):
                q_lo, q_hi = _columns(xa, xb, eps, w)
                r_lo, r_hi = _columns(ya, yb, eps, h)
                near = False
                for col in range(q_lo, q_hi + 1):
                    for row in range(r_lo, r_hi + 1):
                        if (bits >> cells[row, col]) & 1:
                            near = True
                            break
                    if near:
                        break
                if not near:
                    continue
            for j in range(4):
                if j < 2:
                    ok, ta, tb = _preimage(ax, bx, cx, s0, s1, out_lo[j], out_hi[j])
                else:
                    ok, ta, tb = _preimage(ay, by, cy, s0, s1, out_lo[j], out_hi[j])
                if ok:
                    buf = _push(buf, n, p, ta, tb)
                    n += 1
                    bsub = _push(bsub, m, p, ta, tb)
                    m += 1
            c_lo, c_hi = _columns(_f(ax, bx, cx, s0), _f(ax, bx, cx, s1), eps, w)
            for col in range(c_lo, c_hi + 1):
                ok, ta, tb, r_lo, r_hi = _column_rows(ax, ay, bx, by, cx, cy, s0, s1, col, eps, h)
                for row in range(r_lo, r_hi + 1):
                    c = cells[row, col]
                    if (bits >> c) & 1:
                        ok2, tc, td = _preimage(ay, by, cy, ta, tb, row - 0.5 - eps, row + 0.5 + eps)
                        if ok2:
                            buf = _push(buf, n, p, tc, td)
                            n += 1
                            if (sub_bits >> c) & 1:
                                bsub = _push(bsub, m, p, tc, td)
                                m += 1
    return buf[:n], bsub[:m]


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _merge(raw: np.ndarray) -> np.ndarray:
    """Merge overlapping intervals of the same piece (input in any order)."""
    n = raw.shape[0]
    out = np.empty((n, 3))
    if n == 0:
        return out
    # by piece, then t_start (insertion sort: few intervals, and no sort kernel to compile;
    # intervals with equal piece and start merge the same in either order)
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = i
        while k > 0 and (raw[order[k - 1], 0] > raw[i, 0] or
                         (raw[order[k - 1], 0] == raw[i, 0] and raw[order[k - 1], 1] > raw[i, 1])):
            order[k] = order[k - 1]
            k -= 1
        order[k] = i
    m = 0
    for i in order:
        p, a, b = raw[i, 0], raw[i, 1], raw[i, 2]
        if m > 0 and out[m - 1, 0] == p and a <= out[m - 1, 2]:
            if b > out[m - 1, 2]:
                out[m - 1, 2] = b
        else:
            out[m, 0] = p
            out[m, 1] = a
            out[m, 2] = b
            m += 1
    return out[:m]


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _true_class(px: float, py: float, classes: np.ndarray):
    """True class of the point ``(px, py)``: (with, without the safety feature), blocked / buffer
    / outside / ok by the closed squares it lies on (buffer only counts with safety).

    Membership ``x - ½ ≤ px ≤ x + ½`` is tested against the exactly representable
    half-integers, so a point on a border is judged without rounding error.
    """
    h, w = classes.shape
    # the one or two columns (rows) whose closed strip holds px (py): floor(px + ½) and,
    # on a border, the one before it (x + ½ is exact for |x| < 2**52)
    fx, fy = int(np.floor(px + 0.5)), int(np.floor(py + 0.5))
    blk = False
    buf = False
    outside = False
    for cy in range(fy - 1, fy + 1):
        if not (cy - 0.5 <= py <= cy + 0.5):
            continue
        for cx in range(fx - 1, fx + 1):
            if not (cx - 0.5 <= px <= cx + 0.5):
                continue
            if cx < 0 or cx >= w or cy < 0 or cy >= h:
                outside = True
            else:
                c = classes[cy, cx]
                if c == BLOCKED:
                    blk = True
                elif c == BUFFER:
                    buf = True
    if blk:
        return BLOCKED_HIT, BLOCKED_HIT
    if buf:
        return BUFFER_HIT, (OUTSIDE if outside else OK)
    if outside:
        return OUTSIDE, OUTSIDE
    return OK, OK


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _true_classes(pts: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """:func:`_true_class` of each point, row 0 with the safety feature, row 1 without."""
    out = np.zeros((2, pts.shape[0]), dtype=np.uint8)  # rows: with, without the safety feature
    for i in range(pts.shape[0]):
        out[0, i], out[1, i] = _true_class(pts[i, 0], pts[i, 1], classes)
    return out


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _sample_cell(px: float, py: float, classes: np.ndarray, lx: float, ly: float, la: int, lb: int):
    """The rounding classes, with and without the safety feature, of the sample ``(px, py)``:
    ``(a, b, border, lx, ly, la, lb)``. ``(lx, ly)`` is the last cell the samples were strictly
    inside and ``la, lb`` its classes: a sample strictly inside it again is that cell's, with no
    look-up; one strictly inside another cell is that cell's (which becomes the last); one on a
    border (or a half-integer tie) is :func:`_cell_pair` of the rounded cell, ``border`` True (its
    true class is not its cell's: :func:`_true_class`). The one rule of :func:`_sample_classes` and
    :func:`_rounding_failures`."""
    if lx - 0.5 < px < lx + 0.5 and ly - 0.5 < py < ly + 0.5:  # strictly inside that cell again
        return la, lb, False, lx, ly, la, lb
    fx, fy = np.floor(px + 0.5), np.floor(py + 0.5)
    if fx - 0.5 < px < fx + 0.5 and fy - 0.5 < py < fy + 0.5:
        a, b = _cell_pair(int(fx), int(fy), classes)
        return a, b, False, fx, fy, a, b
    a, b = _cell_pair(int(np.rint(px)), int(np.rint(py)), classes)
    return a, b, True, lx, ly, la, lb


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _sample_classes(fl: np.ndarray, p: int, m: int, classes: np.ndarray, k0: int, k1: int, dcls: np.ndarray,
                    kd: int):
    """Both validators' classes of the ``m`` points at ``fl[p + 2k], fl[p + 2k + 1]``: rows rounding
    with, without the safety feature, exact (true classes) with, without; and the number of
    points the rounding validator fails with and without it, and those the exact one fails
    (whose true class is not ``ok``: each proves a contact). Points ``[k0, k1)`` (none for an
    empty range) are another curve's from its point ``kd`` on, ``dcls`` its classes: copied.

    A point strictly inside one cell's square (the common case) lies in that square alone
    and rounds to it, so both validators judge it by that cell: one look-up, reused while the
    points that follow stay strictly inside the same square. Points on a border (or a
    half-integer tie) take :func:`_cell_pair` of the rounded cell and :func:`_true_class`.
    """
    out = np.empty((4, m), dtype=np.uint8)
    bad_with = bad_without = hit_with = hit_without = 0
    lx = ly = np.inf  # the cell of the last point strictly inside one (samples 0.1 apart: ~10 a cell)
    la = lb = np.int64(OK)  # not the literal OK, which would compile a second _sample_cell
    for k in range(m):
        if k0 <= k < k1:
            j = k + kd - k0
            a, b, c, d = dcls[0, j], dcls[1, j], dcls[2, j], dcls[3, j]
        else:
            px, py = fl[p + 2 * k], fl[p + 2 * k + 1]
            a, b, border, lx, ly, la, lb = _sample_cell(px, py, classes, lx, ly, la, lb)
            c, d = _true_class(px, py, classes) if border else (a, b)
        out[0, k], out[1, k], out[2, k], out[3, k] = a, b, c, d
        bad_with += a != OK
        bad_without += b != OK
        hit_with += c != OK
        hit_without += d != OK
    return out, bad_with, bad_without, hit_with, hit_without


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _rounding_failures(ctrl: np.ndarray, deg: np.ndarray, power: np.ndarray, classes: np.ndarray, safety: bool,
                       first: bool) -> np.ndarray:
    """The pieces on which the rounding validator fails a sample, with the safety feature or
    without, ascending and each once (only the first such piece if ``first``): what an adaptive
    approach's driver asks of a curve it has not judged yet, without the exact validator, the
    clearance or the samples kept. Empty: the rounding verdict is ``ok``.

    The samples are :func:`planners.bezier._sample_kernel`'s, made by the same expressions (so the
    same points), and each is judged as :func:`_sample_classes` judges it (:func:`_sample_cell`);
    a piece's remaining samples are skipped once one fails, and everything after the first
    failure if ``first``."""
    n = ctrl.shape[0]
    out = np.empty(n, dtype=np.int64)
    r = 0
    # the curve's first point (piece 0 at t = 0), then t = 1/steps ... 1 of every piece
    px, py = _point(ctrl, deg, np.int64(0), 0.0)
    a, b, _, lx, ly, la, lb = _sample_cell(px, py, classes, np.inf, np.inf, np.int64(OK), np.int64(OK))
    if (a if safety else b) != OK:
        out[0] = 0
        r = 1
        if first:
            return frozen(out[:r])
    for i in range(n):
        if r and out[r - 1] == i:  # piece 0, failing at its first point already
            continue
        steps = max(2, int(np.ceil(_arc_length(power, deg, i) / SAMPLE_SPACING - _CEIL_SLACK)))
        for j in range(1, steps + 1):
            px, py = _point(ctrl, deg, i, j / steps)
            a, b, _, lx, ly, la, lb = _sample_cell(px, py, classes, lx, ly, la, lb)
            if (a if safety else b) != OK:
                out[r] = i
                r += 1
                if first:
                    return frozen(out[:r])
                break
    return frozen(out[:r])


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _splice(iv: np.ndarray, dex: np.ndarray, start: int, count: int, lo: int, hi: int, dlo: int) -> np.ndarray:
    """Merged intervals ``iv`` of the pieces outside ``[lo, hi)`` with, in piece order, those of
    pieces ``[dlo, dlo + hi - lo)`` among the ``count`` rows of another curve's at ``dex[start:]``
    (its judge kernel's ``floats``), renumbered as pieces ``[lo, hi)``."""
    out = np.empty((iv.shape[0] + count, 3))
    r = 0
    for q in range(iv.shape[0]):
        if iv[q, 0] < lo:
            out[r, 0], out[r, 1], out[r, 2] = iv[q, 0], iv[q, 1], iv[q, 2]
            r += 1
    for q in range(count):
        e = start + 3 * q
        if dlo <= dex[e] < dlo + hi - lo:
            out[r, 0], out[r, 1], out[r, 2] = dex[e] + (lo - dlo), dex[e + 1], dex[e + 2]
            r += 1
    for q in range(iv.shape[0]):
        if iv[q, 0] >= hi:
            out[r, 0], out[r, 1], out[r, 2] = iv[q, 0], iv[q, 1], iv[q, 2]
            r += 1
    return out[:r]


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _judge_kernel(ctrl: np.ndarray, deg: np.ndarray, power: np.ndarray, classes: np.ndarray, lo: int, hi: int,
                  dlo: int, dfl: np.ndarray, didx: np.ndarray, dcls: np.ndarray, dex: np.ndarray, dcs: int, dcn: int,
                  dclear_s: float, dclear_n: float, eps: float):
    """A curve's samples and all four verdicts' arrays in one call: the rounding and the exact
    validator, each with the safety feature and without (the forbidden classes of
    :data:`planners.grid.FORBIDDEN_BITS`, read from ``classes``: no raster per setting to make).

    Returns ``(samples, piece, classes, floats, bad_with, bad_without, c_with, c_without,
    clear_with, clear_without, run_with, run_without)``: ``samples`` and ``piece`` as
    :func:`planners.bezier._sample_kernel` gives them; ``classes`` the four rows of
    :func:`_sample_classes` (rounding with, without, exact with, without); ``bad_*`` the points
    the rounding validator fails; ``floats`` packing the merged contact intervals (c_with×3,
    then c_without×3) and their middle points (c_with×2, c_without×2); a clearance is 0.0 when
    in contact; ``run_*`` the clearance of pieces ``[lo, hi)`` alone (nan if not measured).
    The contacts are looked for only when a setting may have some: a sample on a forbidden
    square, or a clearance of at most ``_CONTACT_FREE * eps`` (above it there are none to find,
    so the results are those of always looking); a sample on the region makes that clearance 0.0
    without measuring it.

    Pieces ``[lo, hi)`` may be another curve's ``[dlo, dlo + hi - lo)`` (``dlo`` -1: none),
    judged before by this kernel (its samples ``dfl``, pieces ``didx``, classes ``dcls``,
    floats ``dex`` with ``dcs``, ``dcn`` contacts, runs ``dclear_*``): their samples, classes
    and contacts are copied and their run's clearance reused (measured here if it was not),
    each a piece's own, so the results are those of judging this curve alone. Without one,
    the clearance is measured on the run first and on the other pieces after it (the same
    minimum, :func:`_clearance_of`), for a curve that will share the run to take.
    """
    n = ctrl.shape[0]
    zero = np.int64(0)  # not the literal 0, which would compile second versions of the callees
    rings_s, rings_n = _RINGS[1], _RINGS[0]  # the first bound's reach: with, without the safety feature
    c_lo, c_hi = (lo, hi) if dlo >= 0 else (zero, zero)  # the pieces copied
    fl, idx, k0, k1, kd = _sample_kernel(ctrl, deg, power, c_lo, c_hi, dlo, dfl, didx)
    cls, bad_with, bad_without, hit_s, hit_n = _sample_classes(fl, n, idx.shape[0], classes, k0, k1, dcls, kd)
    # Which settings can have contacts: a sample on a forbidden square (its true class) proves one,
    # and then the clearance is 0.0, not measured; else the clearance decides (_CONTACT_FREE): the
    # contact kernel runs only when a setting may have some, and then as ever (both settings).
    run_s, run_n = (dclear_s, dclear_n) if dlo >= 0 else (np.nan, np.nan)
    clear_s = clear_n = 0.0
    if hit_s == 0:
        if run_s != run_s:
            run_s = _clearance_of(power, classes, _BITS_S, lo, hi, np.inf, rings_s)
        clear_s = _clearance_of(power, classes, _BITS_S, hi, n,
                                _clearance_of(power, classes, _BITS_S, zero, lo, run_s, rings_s), rings_s)
    if hit_n == 0:
        if run_n != run_n:
            run_n = _clearance_of(power, classes, _BITS_N, lo, hi, np.inf, rings_n)
        clear_n = _clearance_of(power, classes, _BITS_N, hi, n,
                                _clearance_of(power, classes, _BITS_N, zero, lo, run_n, rings_n), rings_n)
    cs = cn = zero
    out = np.empty(0)
    if hit_s or hit_n or clear_s <= _CONTACT_FREE * eps or clear_n <= _CONTACT_FREE * eps:
        raw_s, raw_n = _contact_kernel(power, classes, _BITS_S, _BITS_N, c_lo, c_hi, eps)
        iv_s, iv_n = _merge(raw_s), _merge(raw_n)
        if c_lo < c_hi:
            iv_s = _splice(iv_s, dex, zero, dcs, lo, hi, dlo)
            iv_n = _splice(iv_n, dex, 3 * dcs, dcn, lo, hi, dlo)
        cs, cn = iv_s.shape[0], iv_n.shape[0]
        out = np.empty(5 * (cs + cn))
        for r in range(cs + cn):
            iv, q = (iv_s, r) if r < cs else (iv_n, r - cs)
            out[3 * r], out[3 * r + 1], out[3 * r + 2] = iv[q, 0], iv[q, 1], iv[q, 2]
            k = 3 * (cs + cn) + 2 * r
            out[k], out[k + 1] = _point(ctrl, deg, int(iv[q, 0]), 0.5 * (iv[q, 1] + iv[q, 2]))
    # a clearance is 0.0 in contact; a sample on the region without a contact cannot be (the contact
    # kernel finds every point of the closed region), but would be measured rather than trusted
    if cs:
        clear_s = 0.0
    elif hit_s:  # pragma: no cover - see above
        clear_s = _clearance_of(power, classes, _BITS_S, zero, n, np.inf, rings_s)
    if cn:
        clear_n = 0.0
    elif hit_n:  # pragma: no cover - see above
        clear_n = _clearance_of(power, classes, _BITS_N, zero, n, np.inf, rings_n)
    return frozen(fl), frozen(idx), frozen(cls), frozen(out), bad_with, bad_without, cs, cn, clear_s, clear_n, run_s, run_n


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _cubic_val(c3: float, c2: float, c1: float, c0: float, t: float) -> float:
    return ((c3 * t + c2) * t + c1) * t + c0


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _cubic_roots(c3: float, c2: float, c1: float, c0: float, lo: float, hi: float, out: np.ndarray) -> int:
    """Roots in [lo, hi] of c3 t³ + c2 t² + c1 t + c0 (c3 ≥ 0): the critical points split [lo, hi]
    into monotone parts, and a part with a sign change holds one root, found by Newton's method
    kept inside the shrinking bracket (bisection when a step would leave it): 4–6 evaluations
    where bisection to 1e-13 took ~43 (the corner distances were 60 % of the clearance's time)."""
    brk = np.empty(4)
    nb = 0
    brk[nb] = lo
    nb += 1
    # Critical points 3c3 t² + 2c2 t + c1 = 0 split [lo, hi] into monotone parts.
    qa, qb, qc = 3.0 * c3, 2.0 * c2, c1
    if qa != 0.0:
        disc = qb * qb - 4.0 * qa * qc
        if disc > 0.0:
            sq = np.sqrt(disc)
            r1 = (-qb - sq) / (2.0 * qa)
            r2 = (-qb + sq) / (2.0 * qa)
            if lo < r1 < hi:
                brk[nb] = r1
                nb += 1
            if lo < r2 < hi:
                brk[nb] = r2
                nb += 1
    elif qb != 0.0:
        r = -qc / qb
        if lo < r < hi:
            brk[nb] = r
            nb += 1
    brk[nb] = hi
    nb += 1
    n = 0
    for k in range(nb - 1):
        u, v = brk[k], brk[k + 1]
        fu, fv = _cubic_val(c3, c2, c1, c0, u), _cubic_val(c3, c2, c1, c0, v)
        if fu == 0.0:
            out[n] = u
            n += 1
            continue
        if fu * fv > 0.0:
            continue
        # safeguarded Newton: the cubic is monotone on [u, v] with a sign change, so a Newton step
        # that leaves the bracket is replaced by bisection; the distance is stationary at the root,
        # so t to ~1e-13 is plenty (the bracket shrinks around it either way)
        t = u - fu * (v - u) / (fv - fu) if fv != fu else 0.5 * (u + v)
        for _ in range(64):
            ft = _cubic_val(c3, c2, c1, c0, t)
            if ft == 0.0:
                break
            if (ft < 0.0) == (fu < 0.0):
                u, fu = t, ft
            else:
                v = t
            d = (3.0 * c3 * t + 2.0 * c2) * t + c1
            tn = t - ft / d if d != 0.0 else 0.5 * (u + v)
            if not u < tn < v:
                tn = 0.5 * (u + v)
            if abs(tn - t) < 1e-14 or v - u < 1e-13:
                t = tn
                break
            t = tn
        out[n] = t
        n += 1
    return n


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _box_dist(px: float, py: float, col: int, row: int) -> float:
    dx = abs(px - col) - 0.5
    dy = abs(py - row) - 0.5
    if dx < 0.0:
        dx = 0.0
    if dy < 0.0:
        dy = 0.0
    return np.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _segment_box_dist(x0: float, y0: float, x1: float, y1: float, col: int, row: int) -> float:
    """Distance from the segment ``(x0, y0)–(x1, y1)`` to the closed square of ``(col, row)``:
    0 if they meet (slab test), else attained at an end of the segment or a corner of the square.
    Only a bound of the clearance search (compared with a 1e-9 margin), so squared distances and
    one square root, not a correctly rounded ``hypot`` per corner."""
    dx, dy = x1 - x0, y1 - y0
    lo, hi = 0.0, 1.0
    meets = True
    for p0, d, a, b in ((x0, dx, col - 0.5, col + 0.5), (y0, dy, row - 0.5, row + 0.5)):
        if d == 0.0:
            if p0 < a or p0 > b:
                meets = False
        else:
            ta, tb = (a - p0) / d, (b - p0) / d
            if ta > tb:
                ta, tb = tb, ta
            lo, hi = max(lo, ta), min(hi, tb)
    if meets and lo <= hi:
        return 0.0
    best = np.inf
    for px, py in ((x0, y0), (x1, y1)):
        ex = max(abs(px - col) - 0.5, 0.0)
        ey = max(abs(py - row) - 0.5, 0.0)
        best = min(best, ex * ex + ey * ey)
    L2 = dx * dx + dy * dy
    for kx in (col - 0.5, col + 0.5):
        for ky in (row - 0.5, row + 0.5):
            u = 0.0
            if L2 > 0.0:
                u = min(max(((kx - x0) * dx + (ky - y0) * dy) / L2, 0.0), 1.0)
            ex, ey = x0 + u * dx - kx, y0 + u * dy - ky
            best = min(best, ex * ex + ey * ey)
    return np.sqrt(best)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _part_square_dist(ax, ay, bx, by, cx, cy, s0, s1, col, row, roots) -> float:
    """Exact distance from the monotone part P([s0, s1]) to the closed square of (col, row).

    The minimum of t ↦ d(P(t), S) sits at s0, s1 (which include the points where x' or
    y' vanish, i.e. where an edge is nearest) or where (P(t) - k)·P'(t) = 0 for a
    corner k of S (a cubic in t).
    """
    best = _box_dist(_f(ax, bx, cx, s0), _f(ay, by, cy, s0), col, row)
    d = _box_dist(_f(ax, bx, cx, s1), _f(ay, by, cy, s1), col, row)
    if d < best:
        best = d
    c3 = 2.0 * (cx * cx + cy * cy)
    c2 = 3.0 * (bx * cx + by * cy)
    bb = bx * bx + by * by
    # A corner on the far side of the square from the whole part is never the nearest: a point
    # with x ≥ col + ½ is nearer to (col + ½, ky) than to (col - ½, ky) (likewise in y), so the
    # part's minimum over those corners' distances is not below the near corners' one.
    xa, xb = _f(ax, bx, cx, s0), _f(ax, bx, cx, s1)
    ya, yb = _f(ay, by, cy, s0), _f(ay, by, cy, s1)
    k_lo = 1 if min(xa, xb) >= col + 0.5 else 0  # kx: col - ½ (0), col + ½ (1)
    k_hi = 0 if max(xa, xb) <= col - 0.5 else 1
    l_lo = 1 if min(ya, yb) >= row + 0.5 else 0
    l_hi = 0 if max(ya, yb) <= row - 0.5 else 1
    for i in range(k_lo, k_hi + 1):
        kx = col - 0.5 + i
        for l in range(l_lo, l_hi + 1):
            ky = row - 0.5 + l
            dx, dy = ax - kx, ay - ky
            c1 = bb + 2.0 * (dx * cx + dy * cy)
            c0 = dx * bx + dy * by
            n = _cubic_roots(c3, c2, c1, c0, s0, s1, roots)
            for i in range(n):
                t = roots[i]
                d = _box_dist(_f(ax, bx, cx, t), _f(ay, by, cy, t), col, row)
                if d < best:
                    best = d
    return best


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _clearance_kernel(power: np.ndarray, forb: np.ndarray) -> float:
    """Exact minimum distance from all pieces to the forbidden squares (a 0/1 raster) and the map's outside."""
    return _clearance_of(power, forb, np.int64(2), np.int64(0), power.shape[0], np.inf, np.int64(2))


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _clearance_of(power: np.ndarray, cells: np.ndarray, bits: int, lo: int, hi: int, best: float,
                  rings: int) -> float:
    """:func:`_clearance_kernel` of the pieces ``[lo, hi)``, or ``best`` if less (0.0 if not positive);
    the forbidden squares those of the cells whose value ``c`` has bit ``c`` of ``bits`` set
    (classes and :data:`planners.grid.FORBIDDEN_BITS`, or a 0/1 raster and ``2``: :func:`_contact_kernel`).

    The clearance is the least of values each of which is one monotone part's own (its
    distance to a square or to the outside); the pruning only skips values above the least
    so far, so ``best`` (an upper bound found on other pieces) changes the work, not the
    minimum: ``_clearance_of(.., b, c, _clearance_of(.., a, b, inf))`` is ``_clearance_of(.., a,
    c, inf)`` for ``a ≤ b ≤ c`` — so the judge kernel can take a run of pieces another curve shares
    (and has measured) first, and the rest after it. A ``best`` of nan is no bound (as ``inf``):
    compared with it, the search's radius would never reach it.

    ``rings`` (0, 1 or 2): the first bound's reach, in cells around the parts' ends (below). It prunes
    where forbidden squares hug the curve, as the buffer does (:data:`_RINGS`); it changes the work,
    not the minimum.
    """
    if best != best:
        best = np.inf
    if best <= 0.0:
        return 0.0
    if hi <= lo:
        return best
    h, w = cells.shape
    roots = np.empty(3)
    splits = np.empty(4)
    parts = np.empty(((hi - lo) * 3, 3))
    quarter = np.empty((5, 2))
    npart = 0
    for p in range(lo, hi):
        ax, ay = power[p, 0, 0], power[p, 0, 1]
        bx, by = power[p, 1, 0], power[p, 1, 1]
        cx, cy = power[p, 2, 0], power[p, 2, 1]
        sp = _monotone_splits(bx, by, cx, cy, splits)
        ns = sp.shape[0]
        for k in range(ns - 1):
            parts[npart, 0] = p
            parts[npart, 1] = sp[k]
            parts[npart, 2] = sp[k + 1]
            npart += 1
            # the outside of the map: extremes of monotone coordinates are at the ends
            for t in (sp[k], sp[k + 1]):
                x, y = _f(ax, bx, cx, t), _f(ay, by, cy, t)
                d = min(min(x + 0.5, w - 0.5 - x), min(y + 0.5, h - 0.5 - y))
                if d < best:
                    best = d
    if best <= 0.0:
        return 0.0
    # A first bound: the distances of the part ends (each part's start, and the last part's
    # end: the others are the next part's start, up to rounding) to the forbidden squares
    # within one cell of them, or two when none within one is nearer than 1 (``rings`` 2; 1: one
    # cell only; 0: no first bound). These are values the exact search below computes too, so
    # the minimum is the same; the bound only prunes that search.
    for k in range(1, rings + 1):  # within one cell; within two if that found nothing nearer than 1
        if k == 2 and best <= 1.0:
            break
        for q in range(npart + 1):
            p = int(parts[min(q, npart - 1), 0])
            t = parts[q, 1] if q < npart else parts[npart - 1, 2]
            x = _f(power[p, 0, 0], power[p, 1, 0], power[p, 2, 0], t)
            y = _f(power[p, 0, 1], power[p, 1, 1], power[p, 2, 1], t)
            c0, r0 = int(np.floor(x + 0.5)), int(np.floor(y + 0.5))
            for row in range(max(r0 - k, 0), min(r0 + k + 1, h)):
                for col in range(max(c0 - k, 0), min(c0 + k + 1, w)):
                    if (bits >> cells[row, col]) & 1:
                        d = _box_dist(x, y, col, row)
                        if d < best:
                            best = d
    if best <= 0.0:
        return 0.0
    for q in range(npart):
        p = int(parts[q, 0])
        s0, s1 = parts[q, 1], parts[q, 2]
        ax, ay = power[p, 0, 0], power[p, 0, 1]
        bx, by = power[p, 1, 0], power[p, 1, 1]
        cx, cy = power[p, 2, 0], power[p, 2, 1]
        x0, x1 = _f(ax, bx, cx, s0), _f(ax, bx, cx, s1)
        y0, y1 = _f(ay, by, cy, s0), _f(ay, by, cy, s1)
        xmin, xmax = min(x0, x1), max(x0, x1)
        ymin, ymax = min(y0, y1), max(y0, y1)
        # max |P(t) - chord(t)| = |C| h²/4 (a bound: no need of hypot's last bit)
        sag = 0.25 * np.sqrt(cx * cx + cy * cy) * (s1 - s0) * (s1 - s0)
        if sag > 0.0:  # the quarters of a curved part, each within sag/16 of its own chord (the last
            for m in range(5):  # point may miss s1 by a rounding, far inside the margins)
                t = s0 + 0.25 * m * (s1 - s0)
                quarter[m, 0] = _f(ax, bx, cx, t)
                quarter[m, 1] = _f(ay, by, cy, t)
        r = min(2.0, best)
        while True:
            # squares within Chebyshev distance r of the part (a superset of the Euclidean r-ball)
            c_lo, c_hi = _columns(x0, x1, r, w)
            r_lo, r_hi = _columns(y0, y1, r, h)  # the rows of the box: those of every column's visit
            for col in range(c_lo, c_hi + 1):
                for row in range(r_lo, r_hi + 1):
                    if not (bits >> cells[row, col]) & 1:
                        continue
                    gx = max(0.0, max((col - 0.5) - xmax, xmin - (col + 0.5)))
                    gy = max(0.0, max((row - 0.5) - ymax, ymin - (row + 0.5)))
                    if gx * gx + gy * gy >= best * best:
                        continue
                    # the part lies within `sag` of its chord: a square that far beyond best from
                    # the chord is skipped (the margin dwarfs rounding, so the minimum is the same)
                    if _segment_box_dist(x0, y0, x1, y1, col, row) - sag > best + 1e-9:
                        continue
                    if sag > 0.0:  # the same test for the quarters: a tighter bound where the part bends
                        # (skipped when every quarter is beyond thr; a quarter whose box is beyond it needs no
                        # distance, and the first within it settles it: the same decision as their minimum's)
                        thr = best + 1e-9 + 0.0625 * sag
                        near = False
                        for m in range(4):
                            qx0, qy0, qx1, qy1 = quarter[m, 0], quarter[m, 1], quarter[m + 1, 0], quarter[m + 1, 1]
                            qx = max(0.0, max((col - 0.5) - max(qx0, qx1), min(qx0, qx1) - (col + 0.5)))
                            qy = max(0.0, max((row - 0.5) - max(qy0, qy1), min(qy0, qy1) - (row + 0.5)))
                            if qx * qx + qy * qy > thr * thr:
                                continue
                            if _segment_box_dist(qx0, qy0, qx1, qy1, col, row) <= thr:
                                near = True
                                break
                        if not near:
                            continue
                    d = _part_square_dist(ax, ay, bx, by, cx, cy, s0, s1, col, row, roots)
                    if d < best:
                        best = d
                        if best <= 0.0:
                            return 0.0
            if best <= r:
                break
            r = min(2.0 * r, best)
    return best


def _flatten(traj: Trajectory, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Polyline vertices and per-piece offsets: linear pieces exact, quadratics with chord error ≤ tol."""
    coef = traj.coefficients
    cnorm = np.hypot(coef[:, 2, 0], coef[:, 2, 1])
    # Chord error of P = A + Bt + Ct² over a t-step h is |C| h² / 4.
    steps = np.where(traj.degrees == 2, np.ceil(np.sqrt(cnorm / (4.0 * tol))), 1.0).astype(np.int64)
    steps = np.maximum(steps, 1)
    idx = np.repeat(np.arange(traj.n_pieces), steps + 1)
    offs = np.concatenate([[0], np.cumsum(steps + 1)])
    j = np.arange(offs[-1]) - np.repeat(offs[:-1], steps + 1)
    t = j / np.repeat(steps, steps + 1)
    return traj.evaluate(idx, t), idx


class ExactValidator:
    """Exact validation of trajectories against one environment (built once, reused).

    Holds, per safety setting and built lazily on first use: the forbidden raster (what
    the numba kernels read), the shapely union of the closed forbidden squares plus the
    ring of outside cells (prepared; :meth:`region`, for cross-checks and drawing), and
    an STRtree of row-run rectangles of that region (:meth:`clearance_flattened`).

    Examples
    --------
    >>> from planners.grid import Environment
    >>> from planners.smoothing import smooth
    >>> env = Environment.from_ascii("....\\n.#..\\n....")
    >>> ExactValidator(env).validate(smooth([[0, 0], [3, 0]], "bezier4")).ok
    True
    """

    def __init__(self, env: Environment) -> None:
        self.env = env
        self._forb: dict[bool, np.ndarray] = {}
        self._tree: dict[bool, tuple[shapely.STRtree, np.ndarray]] = {}
        self._region: dict[bool, shapely.Geometry] = {}
        self._last: tuple[Trajectory, tuple[Verdict, Verdict]] | None = None

    def forbidden(self, *, safety: bool) -> np.ndarray:
        """uint8 raster [y, x] of forbidden cells (1) for this safety setting."""
        safety = bool(safety)
        if safety not in self._forb:
            # a fresh bool mask: its bytes are the 0/1 raster (a view, not astype's copy)
            self._forb[safety] = readonly(self.env.forbidden(safety=safety).view(np.uint8))
        return self._forb[safety]

    def _boxes(self, safety: bool) -> np.ndarray:
        """Row-run rectangles covering the forbidden cells and the ring of outside cells."""
        f = np.pad(self.forbidden(safety=safety).astype(bool), 1, constant_values=True)
        d = np.diff(np.pad(f, ((0, 0), (1, 1))).astype(np.int8), axis=1)
        rs, cs = np.nonzero(d == 1)
        re, ce = np.nonzero(d == -1)
        # cells (col-1, row-1) in map coordinates; runs [cs, ce) along x
        x0 = cs - 1 - 0.5
        x1 = ce - 1 - 0.5
        y = rs - 1
        return shapely.box(x0, y - 0.5, x1, y + 0.5)

    def region(self, *, safety: bool) -> shapely.Geometry:
        """Prepared union of the closed forbidden squares and the outside ring (shapely)."""
        safety = bool(safety)
        if safety not in self._region:
            g = shapely.union_all(self._boxes(safety))
            shapely.prepare(g)
            self._region[safety] = g
        return self._region[safety]

    def _strtree(self, safety: bool) -> shapely.STRtree:
        safety = bool(safety)
        if safety not in self._tree:
            boxes = self._boxes(safety)
            self._tree[safety] = (shapely.STRtree(boxes), boxes)
        return self._tree[safety][0]

    def contact_intervals(self, traj: Trajectory, *, safety: bool = True) -> np.ndarray:
        """c×3 ``(piece, t_start, t_end)`` where the curve meets the closed forbidden region."""
        raw = _contact_kernel(traj.coefficients, self.env.classes, _BITS_S, _BITS_N, 0, 0, CONTACT_TOLERANCE)
        return _merge(raw[0 if safety else 1])

    def clearance(self, traj: Trajectory, *, safety: bool = True) -> float:
        """Exact minimum distance from the curve to the forbidden squares and the map's outside.

        Per monotone part of every piece, the forbidden squares within a growing
        Chebyshev radius are visited and their exact distance to the curve computed
        (end points, and the cubic (P(t) - corner)·P'(t) = 0 for the corners); 0.0 when
        the curve meets the region.
        """
        return float(_clearance_of(traj.coefficients, self.env.classes, FORBIDDEN_BITS[bool(safety)], 0,
                                   traj.n_pieces, np.inf, _RINGS[bool(safety)]))

    def clearance_flattened(self, traj: Trajectory, *, safety: bool = True) -> float:
        """Cross-check of :meth:`clearance` with shapely: distance from the curve flattened
        within CLEARANCE_TOLERANCE to the forbidden boxes (an STRtree); within that tolerance
        of the exact value."""
        pts, idx = _flatten(traj, CLEARANCE_TOLERANCE)
        lines = shapely.linestrings(pts, indices=idx)
        _, dist = self._strtree(safety).query_nearest(lines, return_distance=True, all_matches=False)
        return float(dist.min()) if len(dist) else float("inf")

    def verdicts(self, traj: Trajectory) -> tuple[Verdict, Verdict]:
        """The exact verdicts of ``traj`` with and without the safety feature, from one kernel call."""
        return judge(self, traj)[1]

    def validate(self, traj: Trajectory, *, safety: bool = True) -> Verdict:
        """Exact verdict, true point classes, clearance and contacts of ``traj`` (see module docstring).

        Both settings are judged in one pass and kept for the last trajectory, so asking for
        the other setting of the same trajectory next costs nothing.
        """
        last = self._last
        if last is None or last[0] is not traj:
            last = self._last = (traj, self.verdicts(traj))
        return last[1][0 if safety else 1]


def judge(ev: ExactValidator, traj: Trajectory) -> tuple[tuple[Verdict, Verdict], tuple[Verdict, Verdict]]:
    """Both rounding verdicts and both exact verdicts of ``traj`` in ``ev``'s environment, each pair
    (with, without the safety feature), from one kernel call (:func:`_judge_kernel`), which also
    samples the trajectory (kept by it, unless it was sampled before: the same values)."""
    return _judge(ev.env.classes, traj)[:2]


#: What :func:`_judge` hands the judge kernel for "no other curve's pieces": empty arrays of the
#: types a judged curve's are (read-only), so that both calls run the same compiled code.
_NO_JUDGED = (-1, _EMPTY2.reshape(-1), np.zeros(0, dtype=np.int64), np.zeros((4, 0), dtype=np.uint8),
              _EMPTY2.reshape(-1), 0, 0, _NAN, _NAN)
for _a in _NO_JUDGED[1:5]:
    _a.setflags(write=False)


def _judge(classes: np.ndarray, traj: Trajectory, lo: int = 0, hi: int = 0, judged: tuple | None = None
           ) -> tuple[tuple[Verdict, Verdict], tuple[Verdict, Verdict], tuple]:
    """:func:`judge` of ``traj`` in the environment of ``classes`` (its
    :attr:`~planners.grid.Environment.classes`: all the kernel reads of it, so no :class:`ExactValidator`
    is needed) and what its kernel call gave, ``(lo, samples, pieces, classes, floats, c_with,
    c_without, run_with, run_without)``: pieces ``[lo, hi)`` are those of another curve's
    ``judged`` (such a tuple, its ``lo`` where they start there), whose results for them are
    taken (:func:`_judge_kernel`); without it, the clearance of ``[lo, hi)`` is measured apart,
    for a curve that shares them to take."""
    fl, idx, cls, ex, bad_with, bad_without, cs, cn, clear_s, clear_n, run_s, run_n = _judge_kernel(
        traj._ctrl, traj._deg, traj._power, classes, lo, hi,  # type: ignore[attr-defined]
        *(judged if judged is not None else _NO_JUDGED), CONTACT_TOLERANCE)
    # fl, idx, cls and ex come read-only (planners.frozen): what a curve sharing pieces with this one takes, as _NO_JUDGED
    rounding, exact = _verdicts_of(traj._adopt_samples(fl, idx), cls, ex, bad_with, bad_without, cs, cn, clear_s,
                                   clear_n)
    return rounding, exact, (lo, fl, idx, cls, ex, cs, cn, run_s, run_n)


def _verdicts_of(pts: np.ndarray, cls: np.ndarray, ex: np.ndarray, bad_with: int, bad_without: int, cs: int, cn: int,
                 clear_s: float, clear_n: float) -> tuple[tuple[Verdict, Verdict], tuple[Verdict, Verdict]]:
    """The four verdicts, ``(rounding with, without), (exact with, without)``, of :func:`_judge_kernel`'s
    output (read-only), ``pts`` the sample points."""
    r_with, r_without, e_with, e_without = cls[0], cls[1], cls[2], cls[3]  # half the cost of unpacking the rows
    rounding = (_verdict("rounding", True, bad_with == 0, pts, r_with, _NAN, _EMPTY2, _EMPTY3),
                _verdict("rounding", False, bad_without == 0, pts, r_without, _NAN, _EMPTY2, _EMPTY3))
    # floats: the contact intervals (cs×3, then cn×3), then their middle points (cs×2, cn×2)
    if cs == 0:
        e_s = _verdict("exact", True, True, pts, e_with, _free(clear_s), _EMPTY2, _EMPTY3)
    else:
        m = 3 * (cs + cn)
        e_s = _verdict("exact", True, False, pts, e_with, 0.0, ex[m:m + 2 * cs].reshape(cs, 2),
                       ex[:3 * cs].reshape(cs, 3))
    if cn == 0:
        e_n = _verdict("exact", False, True, pts, e_without, _free(clear_n), _EMPTY2, _EMPTY3)
    else:
        m = 3 * (cs + cn)
        e_n = _verdict("exact", False, False, pts, e_without, 0.0, ex[m + 2 * cs:].reshape(cn, 2),
                       ex[3 * cs:m].reshape(cn, 3))
    return rounding, (e_s, e_n)


def _free(clear: float) -> float:
    """The clearance of a curve without contacts: positive (a touch within CONTACT_TOLERANCE is no contact)."""
    if clear <= 0.0:  # pragma: no cover - only within CONTACT_TOLERANCE of a square
        return CONTACT_TOLERANCE
    return clear


# A few recently used validators, so validate_exact() does not rebuild the geometry
# on every call. Keyed by id(env) and checked by identity (Environment is unhashable).
_CACHE: "OrderedDict[int, ExactValidator]" = OrderedDict()
_CACHE_SIZE = 4


def validate_exact(env: Environment, traj: Trajectory, *, safety: bool = True) -> Verdict:
    """Exact verdict of ``traj`` in ``env`` through a small cache of :class:`ExactValidator`.

    Prefer building one ``ExactValidator(env)`` and calling ``.validate`` in loops.
    """
    key = id(env)
    v = _CACHE.get(key)
    if v is None or v.env is not env:
        v = ExactValidator(env)
        _CACHE[key] = v
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return v.validate(traj, safety=safety)


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
