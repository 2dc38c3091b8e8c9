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

A curve's results depend on its pieces alone, so sharing them changes no value: a
trajectory built here is equal, field for field, to the one :func:`planners.smoothing.smooth`
builds without a ``PathWork``.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from .arrays import readonly
from .bezier import (_HALF, _NO_FRACTIONS, _QUARTERS, Trajectory, _Built, _construct, _trajectory, as_path,
                     flat_plain_fractions)
from .metrics import ShapeMetrics, _shape_metrics, shape_metrics
from .validate import ExactValidator, Verdict, _judge, _rounding_failures, rounding_verdicts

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
            if 1 < nseg == len(self._segs) and nseg <= _ROW:  # no zero-length segment (a search's path): slices
                rows = _ROWS_OF.get((approach, nseg))
                if rows is None:
                    rows = _plain_rows(approach, nseg)
                    if nseg <= _KEEP_ROWS:
                        _ROWS_OF[approach, nseg] = rows
                F, C, fractions, lo, hi, key = rows
            else:  # zero-length segments, a lone segment or a very long path: the rule itself (fresh arrays)
                F, C = flat_plain_fractions(approach, self.segments, max(nseg, 0))
                fractions = key = None  # the construction's views of F
                lo = hi = 0
            built = self._named[approach] = self._new_curve(F, C, fractions, key)
            if hi > lo:
                self._of_ctrl[id(built.ctrl)].shares = (_PARTNERS[approach], lo, hi)
        return built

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
            else:
                piece = self._judged(curve, self.trajectory("bezier4", built)).samples[1]
                bad = sorted(set(piece[v.point_classes != 0].tolist()))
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
