"""The work after the search, built once per path and shared by every approach of a run.

The approaches of a run smooth the same grid path, and many of them make the same curve:
``bezier4`` is the first iteration of ``adaptive`` and of ``adaptive_corner`` (whatever
its driver), which often pass at once. A :class:`PathWork` holds, for one environment and
one path:

* the environment's exact-validator geometry (one :class:`~planners.validate.ExactValidator`, made
  only if asked for: the judge kernel reads the environment's classes alone);
* every set of inserted points asked for, constructed once (:func:`planners.bezier._construct`);
* per distinct curve: its samples with both rounding verdicts and both exact verdicts (one
  compiled kernel call, :func:`planners.validate.judge`, the first time any of them is asked
  for), and its shape metrics (another), handed out as the same (immutable) objects afterwards;
* for the fixed approaches whose curves differ on the first and last segments only (bezier1 and
  bezier3, bezier2 and bezier4: :data:`_PARTNERS`), the run of pieces they share: the one judged
  second takes its partner's results for those pieces (:func:`planners.validate._judge`).

On a search's path a run makes the four fixed curves, with their verdicts and metrics, in one
kernel call (:meth:`PathWork.fixed_all`, :func:`_fixed_kernel`): the same kernels on the same
arguments, without the dispatches and the Python between them.

A curve's results depend on its pieces alone, so sharing them changes no value: a
trajectory built here is equal, field for field, to the one :func:`planners.smoothing.smooth`
builds without a ``PathWork``.
"""

from __future__ import annotations

import functools
import time
from typing import TYPE_CHECKING

import numba
import numpy as np

from .arrays import readonly
from .bezier import (_HALF, _NO_FRACTIONS, _QUARTERS, Trajectory, _Built, _built_of, _construct, _construct_kernel,
                     _samples_of, _trajectory, as_path, flat_plain_fractions)
from .cycles import cycles, split
from .frozen import frozen
from .metrics import (CONTINUITY_TOLERANCE, DEVIATION_TOLERANCE, ShapeMetrics, _metrics_kernel, _metrics_of,
                      _shape_metrics, shape_metrics)
from .validate import (CONTACT_TOLERANCE, ExactValidator, Verdict, _judge, _judge_kernel, _rounding_failures,
                       _verdicts_of, rounding_verdicts)

if TYPE_CHECKING:  # pragma: no cover
    from .grid import Environment

__all__ = ["PathWork"]

#: The fixed approaches' flat fractions (0.5 ..., or 0.25, 0.75 ...) and counts (1 ..., or 2 ...) on paths of
#: up to _ROW segments, sliced and copied for a path without zero-length segments (cheaper than from lists).
_ROW = 4096
_FRACTION_ROWS = {1: readonly(np.full(_ROW, _HALF[0])), 2: readonly(np.tile(_QUARTERS, _ROW))}
_COUNT_ROWS = {1: readonly(np.ones(_ROW, dtype=np.int64)), 2: readonly(np.full(_ROW, 2, dtype=np.int64))}


class _Curve:
    """What one distinct curve of a path has computed so far.

    ``shares``: for a fixed approach's curve, ``(partner, lo, hi)`` when its pieces ``[lo, hi)`` are
    pieces of the fixed approach ``partner``'s curve (:data:`_PARTNERS`); ``judged``: what its judge
    kernel call gave (:func:`planners.validate._judge`), for the partner to take.
    """

    __slots__ = ("built", "samples", "lengths", "rounding", "exact", "metrics", "shares", "judged")

    def __init__(self, built: _Built) -> None:
        self.built = built
        self.samples = self.lengths = None
        self.rounding: tuple[Verdict, Verdict] | None = None
        self.exact: tuple[Verdict, Verdict] | None = None
        self.metrics: ShapeMetrics | None = None
        self.shares: tuple[str, int, int] | None = None
        self.judged: tuple | None = None


#: The fixed approaches whose curves differ on the first and the last segment only (no inserted
#: points there, or the same as on the others): all their other pieces are the same, bit for bit.
_PARTNERS = {"bezier1": "bezier3", "bezier3": "bezier1", "bezier2": "bezier4", "bezier4": "bezier2"}


def _plain_rows(approach: str, nseg: int) -> tuple[np.ndarray, np.ndarray, tuple, int, int, bytes]:
    """A fixed approach's flat fractions and counts on a path of ``nseg`` segments, none of zero
    length (``1 < nseg <= _ROW``), sliced from constant rows (the same arrays as
    :func:`planners.bezier.flat_plain_fractions`', cheaper than its rule; read-only, shared by the
    runs of paths of ``nseg`` segments: :data:`_ROWS_OF`); its per-segment fractions; the run
    ``[lo, hi)`` of its pieces that its partner has too (none if ``hi <= lo``): after the corner
    piece at P1 (and, with points on the first segment, its k linear pieces), the ``k*nseg - 2k - 1``
    pieces from the first inserted point of segment 1 to the last of segment nseg-2; and the curve's
    key in :attr:`PathWork._curves` (the arrays' bytes)."""
    f = _HALF if approach in ("bezier1", "bezier3") else _QUARTERS
    k = f.size
    ends = approach in ("bezier1", "bezier2")  # no points on the first and the last segment
    w = nseg - 2 if ends else nseg
    F = _FRACTION_ROWS[k][:k * w].copy()
    C = _COUNT_ROWS[k][:nseg].copy()
    if ends:
        C[0] = C[-1] = 0
        fractions = (_NO_FRACTIONS, *(f,) * w, _NO_FRACTIONS)
    else:
        fractions = (f,) * nseg
    lo = 1 if ends else k + 1
    return readonly(F), readonly(C), fractions, lo, lo + k * nseg - 2 * k - 1, F.tobytes() + C.tobytes()


#: :func:`_plain_rows` by (approach, segments), for paths of up to _KEEP_ROWS segments (~1.5 us a curve saved).
_ROWS_OF: dict[tuple[str, int], tuple] = {}
_KEEP_ROWS = 256

#: The fixed approaches in the order :func:`_fixed_kernel` makes them: each pair's first (bezier1, bezier2)
#: before its partner (bezier3, bezier4), which takes the pieces they share from it.
FIXED_ORDER = ("bezier1", "bezier2", "bezier3", "bezier4")


def _rows(approach: str, nseg: int) -> tuple:
    """:func:`_plain_rows` of ``approach`` on ``nseg`` segments, kept in :data:`_ROWS_OF` for short paths."""
    rows = _ROWS_OF.get((approach, nseg))
    if rows is None:
        rows = _plain_rows(approach, nseg)
        if nseg <= _KEEP_ROWS:
            _ROWS_OF[approach, nseg] = rows
    return rows


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _fixed_curve(path: np.ndarray, F: np.ndarray, C: np.ndarray, classes: np.ndarray, poly: np.ndarray, lo: int,
                 hi: int, dlo: int, dfl: np.ndarray, didx: np.ndarray, dcls: np.ndarray, dex: np.ndarray, dcs: int,
                 dcn: int, dclear_s: float, dclear_n: float, eps: float, tol: float, dev_tol: float,
                 cyc: np.ndarray):
    """One fixed approach's curve constructed, judged and measured: the calls :class:`PathWork` makes
    one by one (:func:`planners.bezier._construct_kernel`, :func:`planners.validate._judge_kernel`
    with the partner's output ``dlo ...``, :func:`planners.metrics._metrics_kernel`), with arguments of
    the very types it passes them (one compiled version of each); each phase's cycles added to
    ``cyc`` (construction, judging, metrics)."""
    t0 = cycles()
    err, seg, cfl, ints, m, n = _construct_kernel(path, F, C)
    c = 6 * n
    ctrl = cfl[:c].reshape(n, 3, 2)
    power = cfl[c:2 * c].reshape(n, 3, 2)
    deg = ints[:n]
    t1 = cycles()
    jfl, idx, cls, ex, bw, bwo, cs, cn, clear_s, clear_n, run_s, run_n = _judge_kernel(
        ctrl, deg, power, classes, lo, hi, dlo, dfl, didx, dcls, dex, dcs, dcn, dclear_s, dclear_n, eps)
    t2 = cycles()
    kmax, mfl, g1, c1, g2, c2, dev, length, heading = _metrics_kernel(ctrl, deg, power, jfl[:n], poly, tol, dev_tol)
    t3 = cycles()
    cyc[0] += t1 - t0
    cyc[1] += t2 - t1
    cyc[2] += t3 - t2
    return (err, cfl, ints, n, jfl, idx, cls, ex, bw, bwo, cs, cn, clear_s, clear_n, run_s, run_n,
            kmax, mfl, g1, c1, g2, c2, dev, length, heading)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _fixed_kernel(path: np.ndarray, classes: np.ndarray, poly: np.ndarray, F1: np.ndarray, C1: np.ndarray,
                  F2: np.ndarray, C2: np.ndarray, F3: np.ndarray, C3: np.ndarray, F4: np.ndarray, C4: np.ndarray,
                  lo1: int, hi1: int, lo2: int, hi2: int, lo3: int, hi3: int, lo4: int, hi4: int, eps: float,
                  tol: float, dev_tol: float):
    """The four fixed approaches' curves (:data:`FIXED_ORDER`, flat fractions ``F*`` and counts ``C*``)
    constructed, judged and measured in one call (:func:`_fixed_curve`), and the cycles of the three
    phases summed over them. ``lo*, hi*``: the run of pieces each shares with its partner (0, 0:
    none); bezier3 and bezier4 take theirs from bezier1's and bezier2's output, as
    :meth:`PathWork._judged` hands it over."""
    cyc = np.zeros(3, dtype=np.int64)
    nfl = frozen(np.zeros(0))  # no partner's output: empty arrays of the types of one (as planners.validate._NO_JUDGED)
    nidx = frozen(np.zeros(0, dtype=np.int64))
    ncls = frozen(np.zeros((4, 0), dtype=np.uint8))
    none = np.int64(-1)
    zero = np.int64(0)
    r1 = _fixed_curve(path, F1, C1, classes, poly, lo1, hi1, none, nfl, nidx, ncls, nfl, zero, zero, np.nan, np.nan,
                      eps, tol, dev_tol, cyc)
    r2 = _fixed_curve(path, F2, C2, classes, poly, lo2, hi2, none, nfl, nidx, ncls, nfl, zero, zero, np.nan, np.nan,
                      eps, tol, dev_tol, cyc)
    d3 = lo1 if hi3 > lo3 else none
    r3 = _fixed_curve(path, F3, C3, classes, poly, lo3, hi3, d3, r1[4], r1[5], r1[6], r1[7], r1[10], r1[11], r1[14],
                      r1[15], eps, tol, dev_tol, cyc)
    d4 = lo2 if hi4 > lo4 else none
    r4 = _fixed_curve(path, F4, C4, classes, poly, lo4, hi4, d4, r2[4], r2[5], r2[6], r2[7], r2[10], r2[11], r2[14],
                      r2[15], eps, tol, dev_tol, cyc)
    return r1, r2, r3, r4, frozen(cyc)


class PathWork:
    """Smoothing, validation and metrics of one path in one environment, each done once.

    ``env`` may be ``None`` for a plain approach's curves (no validation then).
    ``exact``: a prebuilt :class:`~planners.validate.ExactValidator` of ``env`` (built on
    first need otherwise).
    """

    def __init__(self, env: "Environment | None", path: object, exact: ExactValidator | None = None) -> None:
        self.env = env
        if type(path) is np.ndarray and path.dtype == np.int64 and path.ndim == 2 and path.shape[0] \
                and path.shape[1] == 2 and path.flags.c_contiguous and not path.flags.writeable:
            self.path = path  # a search result's path: as_path and readonly would keep it as it is
        else:
            self.path = readonly(as_path(path))
        self._exact = exact
        self._source = path
        self._named: dict[object, _Built] = {}
        self._curves: dict[bytes, _Curve] = {}
        self._of_ctrl: dict[int, _Curve] = {}  # id(built.ctrl) -> curve (the curves keep them alive)
        self._poly: np.ndarray | None = None  # the path as float64, for the metrics
        self._first_steps: dict[bool, object] = {}  # an adaptive approach's iteration 0 (planners.smoothing)
        pl = self.path.tolist()  # a few dozen waypoints: lists beat numpy's per-call cost
        keep = [i for i in range(1, len(pl)) if pl[i] != pl[i - 1]]  # waypoints that repeat no other
        self._segs = [i - 1 for i in keep]  # segments and corners as lists (as arrays on demand)
        self._corners = keep[:-1]

    @functools.cached_property
    def segments(self) -> np.ndarray:
        """Indices of the path's non-zero-length segments (int64, read-only)."""
        return readonly(np.array(self._segs, dtype=np.int64))

    @functools.cached_property
    def corners(self) -> np.ndarray:
        """Indices into ``path`` of the interior waypoints of its repeat-free version (the corners; int64, read-only)."""
        return readonly(np.array(self._corners, dtype=np.int64))

    @property
    def exact(self) -> ExactValidator:
        if self._exact is None:
            self._exact = ExactValidator(self.env)
        return self._exact

    # ------------------------------------------------------------------ curves
    def build(self, F: np.ndarray, counts: np.ndarray) -> _Built:
        """The pieces for flat fractions ``F`` (``counts[s]`` on path segment ``s``), constructed once."""
        F = np.ascontiguousarray(F, dtype=np.float64)
        counts = np.ascontiguousarray(counts, dtype=np.int64)
        curve = self._curves.get(F.tobytes() + counts.tobytes())
        return curve.built if curve is not None else self._new_curve(F.copy(), counts, None)

    def _new_curve(self, F: np.ndarray, counts: np.ndarray, fractions: tuple | None, key: bytes | None = None
                   ) -> _Built:
        """Construct the curve of ``F`` (handed over: fresh, or read-only; C-contiguous float64) and
        ``counts`` (int64); ``key``: their bytes, when known."""
        if key is None:
            key = F.tobytes() + counts.tobytes()
        curve = self._curves.get(key)
        if curve is None:
            curve = self._curves[key] = _Curve(_construct(self.path, F, counts, fractions))
            self._of_ctrl[id(curve.built.ctrl)] = curve
        return curve.built

    def named(self, key: object, fractions) -> _Built:
        """:meth:`build` of ``fractions()`` (flat fractions and counts), remembered under ``key``
        (say ``("equal", 2)``) so that asking again costs a dictionary look-up."""
        built = self._named.get(key)
        if built is None:
            built = self._named[key] = self.build(*fractions())
        return built

    def plain(self, approach: str) -> _Built:
        """The pieces of a fixed approach (:data:`planners.bezier.PLAIN_APPROACHES`), constructed once:
        :func:`planners.bezier.flat_plain_fractions`' rule; on a search's path (no zero-length segment)
        sliced from constant rows instead (the same arrays, cheaper than the rule's)."""
        built = self._named.get(approach)
        if built is None:
            nseg = len(self.path) - 1
            if self._on_rows(nseg):  # no zero-length segment (a search's path): slices
                F, C, fractions, lo, hi, key = _rows(approach, nseg)
            else:  # zero-length segments, a lone segment or a very long path: the rule itself (fresh arrays)
                F, C = flat_plain_fractions(approach, self.segments, max(nseg, 0))
                fractions = key = None  # the construction's views of F
                lo = hi = 0
            built = self._named[approach] = self._new_curve(F, C, fractions, key)
            if hi > lo:
                self._of_ctrl[id(built.ctrl)].shares = (_PARTNERS[approach], lo, hi)
        return built

    def _on_rows(self, nseg: int) -> bool:
        """Whether the fixed approaches' points come from the constant rows (:func:`_rows`) on this path
        of ``nseg`` segments: a search's path, with no zero-length segment and ``1 < nseg <= _ROW``."""
        return 1 < nseg == len(self._segs) <= _ROW

    def fixed_all(self, timing: dict[str, float]) -> bool:
        """Construct, judge and measure the four fixed approaches' curves in one kernel call
        (:func:`_fixed_kernel`): the curves, samples, verdicts and metrics :meth:`plain`,
        :meth:`_judged` and :meth:`_measured` would make one call at a time, equal field for field
        (the same kernels on the same arguments). Only on a search's path (no zero-length segment,
        ``1 < n <= _ROW`` segments) in an environment, before any of the four is made; False, and
        nothing done, otherwise. Adds its seconds to ``timing``'s ``smooth_s``, ``rounding_s`` and
        ``metrics_s``: the kernel call's in the proportion of its phases' cycles (:mod:`planners.cycles`),
        then what each phase's objects cost."""
        nseg = len(self.path) - 1
        if self.env is None or not self._on_rows(nseg) or any(a in self._named for a in FIXED_ORDER):
            return False
        clock = time.perf_counter
        t0 = clock()
        rows = [_rows(a, nseg) for a in FIXED_ORDER]
        if self._poly is None:
            self._poly = self.path.astype(np.float64)
        arrays = [a for F, C, _, _, _, _ in rows for a in (F, C)]  # F1, C1, ..., F4, C4
        spans = [s for _, _, _, lo, hi, _ in rows for s in ((lo, hi) if hi > lo else (0, 0))]  # (0, 0): none shared
        *out, cyc = _fixed_kernel(self.path, self.env.classes, self._poly, *arrays, *spans, CONTACT_TOLERANCE,
                                  CONTINUITY_TOLERANCE, DEVIATION_TOLERANCE)
        t = clock()
        smooth, rounding, metrics = split(t - t0, cyc.tolist())
        for approach, (F, C, fractions, lo, hi, key), r in zip(FIXED_ORDER, rows, out):
            (err, cfl, ints, n, jfl, idx, cls, ex, bw, bwo, cs, cn, clear_s, clear_n, run_s, run_n,
             kmax, mfl, g1, c1, g2, c2, dev, length, heading) = r
            if err:  # pragma: no cover - the fixed rows are valid fractions; _construct says what is wrong
                _construct(self.path, F, C, fractions)
            built = self._named[approach] = _built_of(F, cfl, ints, n, fractions)
            curve = self._curves[key] = self._of_ctrl[id(built.ctrl)] = _Curve(built)
            curve.samples, curve.lengths = _samples_of(jfl, idx, n)
            t1 = clock()
            curve.rounding, curve.exact = _verdicts_of(curve.samples[0], cls, ex, bw, bwo, cs, cn, clear_s, clear_n)
            if hi > lo:  # as plain() and _judged() leave it, for a partner judged later (none: all four are)
                curve.shares = (_PARTNERS[approach], lo, hi)
                curve.judged = (lo, jfl, idx, cls, ex, cs, cn, run_s, run_n)
            t2 = clock()
            curve.metrics = _metrics_of(curve.lengths, kmax, mfl, g1, c1, g2, c2, dev, length, heading)
            t3 = clock()
            smooth += t1 - t
            rounding += t2 - t1
            metrics += t3 - t2
            t = t3
        timing["smooth_s"] += smooth
        timing["rounding_s"] += rounding
        timing["metrics_s"] += metrics
        return True

    def is_path(self, path: object) -> bool:
        """Whether ``path`` is this work's path (the very object it was built from, or equal to it)."""
        return path is self._source or path is self.path or np.array_equal(as_path(path), self.path)

    def _plain_curve(self, approach: str) -> tuple[Trajectory, _Curve]:
        """A fixed approach's trajectory (:meth:`plain`'s pieces, as :meth:`trajectory` makes it) and its curve."""
        built = self.plain(approach)
        curve = self._of_ctrl[id(built.ctrl)]
        return _trajectory(approach, self.path, built, 0, None, (), None, curve.samples, curve.lengths), curve

    def trajectory(self, approach: str, built: _Built, **kw) -> Trajectory:
        """A :class:`Trajectory` of this path on ``built`` (from :meth:`build`), sharing its samples."""
        curve = self._of_ctrl[id(built.ctrl)]
        if kw:
            return Trajectory._built(approach, self.path, built, samples=curve.samples, lengths=curve.lengths, **kw)
        return _trajectory(approach, self.path, built, 0, None, (), None, curve.samples, curve.lengths)  # a plain one

    def _adapted(self, approach: str, built: _Built, iterations: int, converged: bool, history: tuple,
                 driver: str) -> Trajectory:
        """:meth:`trajectory` of an adaptive approach's result, trusted (``iterations`` an int,
        ``converged`` a bool, ``history`` a tuple): its fields without the keyword call."""
        curve = self._of_ctrl[id(built.ctrl)]
        return _trajectory(approach, self.path, built, iterations, converged, history, driver, curve.samples,
                           curve.lengths)

    def _curve(self, traj: Trajectory) -> _Curve | None:
        ctrl = traj._ctrl  # type: ignore[attr-defined]
        curve = self._of_ctrl.get(id(ctrl))
        if curve is None or curve.built.ctrl is not ctrl:
            return None
        return curve

    def _judged(self, curve: _Curve, traj: Trajectory) -> _Curve:
        """``curve`` with its samples and all four verdicts (one kernel call the first time, which
        takes the results for the pieces it shares with a partner judged before)."""
        if curve.rounding is None:
            if curve.shares is None:
                curve.rounding, curve.exact = _judge(self.env.classes, traj)[:2]
            else:
                partner, lo, hi = curve.shares
                other = self._named.get(partner)
                judged = None if other is None else self._of_ctrl[id(other.ctrl)].judged
                curve.rounding, curve.exact, curve.judged = _judge(self.env.classes, traj, lo, hi, judged)
            curve.samples, curve.lengths = traj._samples, traj._lengths  # type: ignore[attr-defined]
        return curve

    # ------------------------------------------------------------- judgements
    def rounding(self, traj: Trajectory) -> tuple[Verdict, Verdict]:
        """Both rounding verdicts (with, without the safety feature) of ``traj``."""
        curve = self._curve(traj)
        if curve is None:
            return rounding_verdicts(self.env, traj)
        return self._judged(curve, traj).rounding  # type: ignore[return-value]

    def exact_verdicts(self, traj: Trajectory) -> tuple[Verdict, Verdict]:
        """Both exact verdicts (with, without the safety feature) of ``traj``."""
        curve = self._curve(traj)
        if curve is None:
            return self.exact.verdicts(traj)
        return self._judged(curve, traj).exact  # type: ignore[return-value]

    def verdict_of(self, built: _Built, validator: str, safety: bool) -> Verdict:
        """The ``(validator, safety)`` verdict of the curve ``built`` (from :meth:`build`), without a
        trajectory to ask with once the curve is judged."""
        curve = self._of_ctrl[id(built.ctrl)]
        if curve.rounding is None:
            self._judged(curve, self.trajectory("bezier4", built))  # any approach: judging reads the pieces
        pair = curve.rounding if validator == "rounding" else curve.exact
        return pair[0 if safety else 1]  # type: ignore[index]

    def failing_pieces(self, built: _Built, validator: str, safety: bool, first: bool = False) -> list[int]:
        """The pieces of the curve ``built`` on which its ``(validator, safety)`` verdict fails,
        ascending (empty: the verdict is ``ok``; only the first if ``first``): what an adaptive
        approach's driver needs. From the verdict once the curve is judged; a rounding driver's of a
        curve not judged yet from :func:`planners.validate._rounding_failures` instead (the same
        pieces, without the exact validator and the clearance: an iteration that fails is never
        judged in full, and one that passes is when its record asks)."""
        curve = self._of_ctrl[id(built.ctrl)]
        if curve.rounding is None and validator == "rounding":
            bad = _rounding_failures(built.ctrl, built.deg, built.power, self.env.classes, safety, first).tolist()
        else:
            v = self.verdict_of(built, validator, safety)
            if v.ok:
                return []
            if validator == "exact":
                bad = sorted(set(v.contact_intervals[:, 0].astype(np.int64).tolist()))
            else:  # verdict_of judged the curve: its samples' pieces
                bad = sorted(set(curve.samples[1][v.point_classes != 0].tolist()))
        return bad[:1] if first else bad

    def verdict(self, traj: Trajectory, validator: str, safety: bool) -> Verdict:
        """The ``(validator, safety)`` verdict of ``traj``."""
        pair = self.rounding(traj) if validator == "rounding" else self.exact_verdicts(traj)
        return pair[0 if safety else 1]

    def metrics(self, traj: Trajectory) -> ShapeMetrics:
        """:func:`planners.metrics.shape_metrics` of ``traj``."""
        curve = self._curve(traj)
        if curve is None:
            return shape_metrics(traj)
        return curve.metrics if curve.metrics is not None else self._measured(curve, traj)

    def _measured(self, curve: _Curve, traj: Trajectory) -> ShapeMetrics:
        """``curve``'s metrics (one kernel call), ``traj`` a trajectory of it."""
        if curve.samples is None:
            curve.samples, curve.lengths = traj._sampled(), traj.arc_lengths()
        if self._poly is None:
            self._poly = self.path.astype(np.float64)
        curve.metrics = _shape_metrics(traj, self._poly, curve.lengths)
        return curve.metrics


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
