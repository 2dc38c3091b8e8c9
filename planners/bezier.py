"""Piecewise linear/quadratic Bézier trajectories and the paper's four constructions (§3, §4.3).

A :class:`Trajectory` is a chain of Bézier pieces of degree 1 or 2 (paper Eq. 6–7),
consecutive pieces sharing end points. It is built from a grid path ``P0 … Pn`` and
a set of *inserted points* per path segment (positions ``0 < f < 1`` along it):

* linear pieces join consecutive inserted points of one segment;
* the corner at every interior waypoint ``Pi`` is the quadratic piece
  ``(last point of segment i-1) →(Pi)→ (first point of segment i)``;
* a first/last segment with inserted points starts/ends with the linear piece
  ``P0 → first point`` / ``last point → Pn``; a first/last segment without any
  (``bezier1``/``bezier2``) lets the corner piece start at ``P0``/end at ``Pn``.

Degenerate paths (see :func:`construct`): consecutive repeated waypoints are dropped
(their zero-length segments record no inserted points); a single remaining point gives
one degenerate linear piece ``P0 → P0``; a single segment gives the one linear piece
``P0 → P1`` whatever the approach (there is no corner, so nothing is inserted);
collinear waypoints give straight (degenerate) quadratic corner pieces.

Sampling (:meth:`Trajectory.sample`, the points both validators judge): piece ``i``
of arc length ``L_i`` is cut into ``n_i = max(2, ceil(L_i / SAMPLE_SPACING))``
equal steps in ``t`` (``SAMPLE_SPACING = 0.1`` cell); the trajectory's samples are
``(0, t=0)`` followed, piece after piece, by ``t = 1/n_i, 2/n_i, …, 1``. A shared
end point is therefore sampled once and attributed to the earlier piece (``t = 1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .arrays import ValueEq, readonly
from .errors import PlanningError
from .frozen import frozen
from .grid import integral

__all__ = [
    "APPROACHES",
    "AdaptiveStep",
    "PLAIN_APPROACHES",
    "ADAPTIVE_APPROACHES",
    "DRIVERS",
    "DEFAULT_DRIVER",
    "DEFAULT_SMOOTHINGS",
    "SMOOTHING_LABELS",
    "check_smoothing",
    "smoothing_label",
    "parse_smoothing",
    "as_smoothings",
    "SAMPLE_SPACING",
    "Trajectory",
    "as_path",
    "construct",
    "plain_fractions",
    "path_fractions",
    "equal_fractions",
    "quadratic_arc_length",
]

#: The smoothing approaches, in the order campaigns report them.
APPROACHES: tuple[str, ...] = ("bezier1", "bezier2", "bezier3", "bezier4", "adaptive", "adaptive_corner")
#: The paper's four fixed constructions (§4.3).
PLAIN_APPROACHES: tuple[str, ...] = APPROACHES[:4]
#: The approaches that validate as they go, driven by one of :data:`DRIVERS`.
ADAPTIVE_APPROACHES: tuple[str, ...] = APPROACHES[4:]
#: The validators an adaptive approach can be driven by; the first is the default (the paper's).
DRIVERS: tuple[str, ...] = ("rounding", "exact")
DEFAULT_DRIVER = DRIVERS[0]
#: The (approach, driver) pairs a run smooths with by default, in the order campaigns report them:
#: every approach with its default driver, and adaptive_corner driven by the exact validator.
DEFAULT_SMOOTHINGS: tuple[tuple[str, str | None], ...] = (
    *((a, None) for a in PLAIN_APPROACHES), ("adaptive", DEFAULT_DRIVER), ("adaptive_corner", DEFAULT_DRIVER),
    ("adaptive_corner", "exact"))


def check_smoothing(approach: str, driver: str | None = None) -> tuple[str, str | None]:
    """The canonical ``(approach, driver)`` pair: ``driver`` ``None`` means the approach's default
    (:data:`DEFAULT_DRIVER` for an adaptive approach, none for a plain one). PlanningError for an
    unknown approach or driver, or a driver given to a plain approach (it validates nothing).

    >>> check_smoothing("adaptive"), check_smoothing("bezier2")
    (('adaptive', 'rounding'), ('bezier2', None))
    """
    if approach not in APPROACHES:
        hint = ""
        if isinstance(approach, str) and approach in _LEGACY_LABELS:
            hint = f" ({approach!r} is a label: approach {_LEGACY_LABELS[approach][0]!r}, driver {_LEGACY_LABELS[approach][1]!r})"
        raise PlanningError(f"approach: unknown {approach!r}; known approaches: {', '.join(APPROACHES)}{hint}")
    if approach in PLAIN_APPROACHES:
        if driver is not None:
            raise PlanningError(f"driver: approach {approach!r} is not adaptive and takes no driver, got {driver!r}")
        return approach, None
    if driver is None:
        return approach, DEFAULT_DRIVER
    if driver not in DRIVERS:
        raise PlanningError(f"driver: unknown {driver!r}; known drivers: {', '.join(DRIVERS)}")
    return approach, driver


def smoothing_label(approach: str, driver: str | None = None) -> str:
    """The name reports, charts and ``--where`` use for a pair: the approach when the driver is its
    default, else ``approach_driver``.

    >>> smoothing_label("adaptive_corner", "exact"), smoothing_label("adaptive_corner", "rounding")
    ('adaptive_corner_exact', 'adaptive_corner')
    """
    approach, driver = check_smoothing(approach, driver)
    return approach if driver in (None, DEFAULT_DRIVER) else f"{approach}_{driver}"


def parse_smoothing(label: str) -> tuple[str, str | None]:
    """The pair a label names (the inverse of :func:`smoothing_label`); PlanningError if none.

    >>> parse_smoothing("adaptive_corner_exact"), parse_smoothing("bezier4")
    (('adaptive_corner', 'exact'), ('bezier4', None))
    """
    if isinstance(label, str):
        if label in APPROACHES:
            return check_smoothing(label)
        for a in ADAPTIVE_APPROACHES:
            for d in DRIVERS[1:]:
                if label == f"{a}_{d}":
                    return a, d
    known = ", ".join(smoothing_label(*p) for p in DEFAULT_SMOOTHINGS)
    raise PlanningError(f"approach: unknown {label!r}; known: {known} (or any approach_driver of an adaptive approach)")


def as_smoothings(items: "object") -> tuple[tuple[str, str | None], ...]:
    """Canonical ``(approach, driver)`` pairs of ``items``, each a label (:func:`parse_smoothing`) or a
    pair (:func:`check_smoothing`); PlanningError for anything else.

    >>> as_smoothings(["bezier1", "adaptive_corner_exact", ("adaptive", None)])
    (('bezier1', None), ('adaptive_corner', 'exact'), ('adaptive', 'rounding'))
    """
    out = []
    for it in items:  # type: ignore[attr-defined]
        if isinstance(it, str):
            out.append(parse_smoothing(it))
        elif isinstance(it, (tuple, list)) and len(it) == 2:
            out.append(check_smoothing(*it))
        else:
            raise PlanningError(f"approach: expected a label or an (approach, driver) pair, got {it!r}")
    return tuple(out)


#: Labels that archives before format 3 stored as approach names.
_LEGACY_LABELS = {"adaptive_corner_exact": ("adaptive_corner", "exact")}
#: The labels of :data:`DEFAULT_SMOOTHINGS`, in order.
SMOOTHING_LABELS: tuple[str, ...] = tuple(smoothing_label(*p) for p in DEFAULT_SMOOTHINGS)
#: Target distance (cells) between consecutive sample points, see the module docstring.
SAMPLE_SPACING = 0.1
# a = 4|C|² at most this times c = |B|²: |C| <= 1e-5 |B|, a nearly straight piece measured by its chord
_NEARLY_STRAIGHT = 4e-10
# Tolerates float noise in L/spacing (0.3/0.1 = 2.9999999999999996) so equal lengths give equal counts.
_CEIL_SLACK = 1e-9


# ----------------------------------------------------------------------------- helpers
def as_path(path: object) -> np.ndarray:
    """A grid path as a k×2 int64 array (k ≥ 1); raises PlanningError when malformed."""
    try:
        arr = np.asarray(path)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise PlanningError(f"path: cannot convert to an array ({exc})") from None
    if arr.size == 0:
        raise PlanningError("path: empty (0 waypoints); an unfound path cannot be smoothed")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise PlanningError(f"path: expected a k×2 array of (x, y) waypoints, got shape {arr.shape}")
    if not integral(arr):
        raise PlanningError(f"path: waypoints must be integer cell centres, got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.int64)


def equal_fractions(k: int) -> np.ndarray:
    """The paper's ``k`` equally spaced points on a segment (§4.6).

    ``k = 1`` → ``[0.5]``; ``k = 2`` → ``[0.25, 0.75]`` (bezier2/4); ``k ≥ 3`` →
    ``j/(k+1)``, ``j = 1..k`` (3 → 0.25/0.5/0.75, 4 → 0.2/0.4/0.6/0.8, …).
    """
    if k <= 0:
        return np.zeros(0, dtype=np.float64)
    if k == 1:
        return np.array([0.5])
    if k == 2:
        return np.array([0.25, 0.75])
    return np.arange(1, k + 1, dtype=np.float64) / (k + 1)


def plain_fractions(approach: str, n_segments: int) -> tuple[np.ndarray, ...]:
    """Inserted-point fractions of a fixed approach for a path of ``n_segments`` segments (§4.3).

    bezier1: 0.5 on every segment but the first and last; bezier2: 0.25/0.75 likewise;
    bezier3: 0.5 on every segment; bezier4: 0.25/0.75 on every segment. For a path with
    repeated waypoints use :func:`path_fractions` (first/last among the non-zero segments).
    """
    if approach not in PLAIN_APPROACHES:
        raise PlanningError(f"approach: {approach!r} is not one of {', '.join(PLAIN_APPROACHES)}")
    n = max(int(n_segments), 0)
    return _per_segment(*flat_plain_fractions(approach, np.arange(n), n))


def path_fractions(approach: str, path: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`plain_fractions` laid over the non-zero-length segments of ``path`` (others empty)."""
    path = np.asarray(path)
    n = max(len(path) - 1, 0)
    if len(path) < 2:
        return tuple(np.zeros(0, dtype=np.float64) for _ in range(n))
    segs = np.flatnonzero(np.any(path[1:] != path[:-1], axis=1))
    return _per_segment(*flat_plain_fractions(approach, segs, n))


def flat_plain_fractions(approach: str, segments: np.ndarray, n_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """The one rule of :func:`plain_fractions`, flat: over the non-zero segments ``segments``
    (indices among ``n_segments``), the fractions in segment order and each segment's count."""
    f = _HALF if approach in ("bezier1", "bezier3") else _QUARTERS  # equal_fractions(1), (2)
    counts = np.zeros(n_segments, dtype=np.int64)
    counts[segments] = f.size
    with_points = len(segments)
    if approach in ("bezier1", "bezier2") and with_points:  # none on the first and the last
        counts[segments[0]] = counts[segments[-1]] = 0
        with_points = max(with_points - 2, 0)
    return repeat_fractions(f, with_points), counts


_HALF = readonly(equal_fractions(1))
_QUARTERS = readonly(equal_fractions(2))


def repeat_fractions(f: np.ndarray, n: int) -> np.ndarray:
    """``np.tile(f, n)`` for a short ``f`` (without np.tile's generality, which costs microseconds)."""
    out = np.empty((n, f.size))
    out[:] = f
    return out.reshape(-1)


def _per_segment(F: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, ...]:
    """Flat fractions ``F`` split into one (fresh) array per segment by ``counts``."""
    ends = np.cumsum(counts)
    return tuple(F[e - c:e].copy() for e, c in zip(ends.tolist(), counts.tolist()))


def construct(
    path: np.ndarray, fractions: tuple[np.ndarray, ...]
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...], np.ndarray]:
    """Build the pieces of the module docstring from a path and per-segment fractions.

    Parameters
    ----------
    path : k×2 int64 waypoints (:func:`as_path`).
    fractions : one float array per segment of ``path`` (``k - 1`` of them), values in
        ``(0, 1)`` strictly increasing. Those of zero-length segments are ignored.
        Interior segments (not first or last among the non-degenerate ones) need at least one.

    Returns
    -------
    pieces : tuple of (d+1)×2 float64 arrays.
    fractions : the normalised fractions actually used (empty on zero-length segments and
        on a lone segment, which gets the single linear piece ``P0 → P1``).
    corner_of_piece : int64 per piece, the index into ``path`` of the waypoint a
        quadratic piece turns at, ``-1`` for linear pieces.
    """
    path = np.asarray(path, dtype=np.int64)
    k = len(path)
    if len(fractions) != max(k - 1, 0):
        raise PlanningError(f"fractions: expected {max(k - 1, 0)} arrays (one per segment), got {len(fractions)}")
    fr = [np.asarray(f, dtype=np.float64).reshape(-1) for f in fractions]
    counts = np.array([f.size for f in fr], dtype=np.int64)
    F = np.concatenate(fr) if fr else np.zeros(0)
    built = _construct(np.ascontiguousarray(path), F, counts)
    return built.pieces, built.fractions, built.corners


class _Built:
    """What :func:`_construct` makes: :func:`construct`'s three results and the arrays a
    :class:`Trajectory` keeps (``ctrl``, ``deg``, ``power``).

    ``pieces`` (a view per piece) are made on first use: making them costs about a tenth of a
    microsecond a piece, and a campaign needs none of them — it archives them from
    :meth:`packed`, the same values.
    """

    __slots__ = ("_pieces", "_fl", "fractions", "corners", "ctrl", "deg", "power")

    def __init__(self, fl: np.ndarray, fractions: tuple[np.ndarray, ...], corners: np.ndarray, ctrl: np.ndarray,
                 deg: np.ndarray, power: np.ndarray) -> None:
        self._pieces: tuple[np.ndarray, ...] | None = None
        self._fl = fl  # the construction kernel's floats (ctrl, power, ends), read-only
        self.fractions, self.corners, self.ctrl, self.deg, self.power = fractions, corners, ctrl, deg, power

    @property
    def pieces(self) -> tuple[np.ndarray, ...]:
        """(d+1)×2 read-only control points per piece (views, made once)."""
        if self._pieces is None:
            n = self.deg.shape[0]
            ctrl, ends = self.ctrl, self._fl[12 * n:].reshape(n, 2, 2)
            # a quadratic piece is its control points, a linear one its two ends: indexing a row
            # costs a third of slicing the stations
            self._pieces = tuple([ctrl[i] if d == 2 else ends[i] for i, d in enumerate(self.deg.tolist())])
        return self._pieces

    def packed(self) -> tuple[list[list[int]], np.ndarray]:
        """The pieces' shapes and their values one piece after the other, without making the pieces:
        a quadratic piece's ``ctrl`` row, a linear one's first and last (its ends, the same floats)."""
        n = self.deg.shape[0]
        keep = np.ones((n, 3, 2), dtype=bool)
        keep[self.deg == 1, 1] = False
        return [[d + 1, 2] for d in self.deg.tolist()], self.ctrl[keep]


class _LazyPieces:
    """``pieces`` of a record made from a :class:`_Built` (kept as ``_b``, trusted) without them:
    taken from it on first use, so that they are made only if someone looks (the archive does
    not: :meth:`_unmade_pieces`)."""

    def __getattr__(self, name: str):  # only for what the instance lacks
        if name == "pieces":
            b = self.__dict__.get("_b")
            if b is not None:
                pieces = self.__dict__["pieces"] = b.pieces
                return pieces
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _unmade_pieces(self) -> "_Built | None":
        """The construction whose :meth:`_Built.packed` gives this record's pieces, while it has not made them."""
        d = self.__dict__
        return None if "pieces" in d else d.get("_b")


_NO_FRACTIONS = readonly(np.zeros(0, dtype=np.float64))
#: No pieces' samples (an empty int64 array, read-only), as :func:`_sample_kernel` takes none to copy.
_NO_PIECES = readonly(np.zeros(0, dtype=np.int64))


def _construct(path: np.ndarray, F: np.ndarray, counts: np.ndarray, fractions: tuple | None = None) -> _Built:
    """:func:`construct` of a C-contiguous int64 path and flat fractions (``counts[s]`` for segment ``s``).

    ``F`` becomes the (read-only) base of the used fractions: the caller hands it over (it may be
    read-only already: :func:`planners.pathwork._plain_rows`' are shared). ``fractions``: the
    per-segment fractions the construction uses, when the caller knows them already (a plain
    approach's rule: the same values as the views of ``F`` made here otherwise). The kernel takes
    ``F`` and ``counts`` read-only, whoever made them: one compiled version.
    """
    F.setflags(write=False)
    if counts.flags.writeable:  # perhaps the caller's own array: a read-only view of it
        counts = counts.view()
        counts.setflags(write=False)
    err, seg, fl, ints, m, n = _construct_kernel(path, F, counts)
    if err:
        if err == 1:
            o = int(counts[:seg].sum())
            raise PlanningError(f"fractions: segment {seg} needs strictly increasing values in (0, 1), "
                                f"got {F[o:o + counts[seg]].tolist()}")
        raise PlanningError(f"fractions: interior segment {seg} needs at least one inserted point")
    return _built_of(F, fl, ints, n, fractions)


def _built_of(F: np.ndarray, fl: np.ndarray, ints: np.ndarray, n: int, fractions: tuple | None) -> _Built:
    """The :class:`_Built` of :func:`_construct_kernel`'s output ``fl``, ``ints`` (``n`` pieces, read-only:
    :mod:`planners.frozen`) for flat fractions ``F``; ``fractions`` per segment when known, else views of ``F``."""
    c = 6 * n
    if fractions is None:  # views of F (read-only)
        r = ints[2 * n:].tolist()
        k = len(r) // 2
        fractions = tuple([F[a:b] if a < b else _NO_FRACTIONS for a, b in zip(r[:k], r[k:])])
    return _Built(fl, fractions, ints[n:2 * n], fl[:c].reshape(n, 3, 2), ints[:n], fl[c:2 * c].reshape(n, 3, 2))


def quadratic_arc_length(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> float:
    """Closed-form length of the quadratic Bézier ``p0 →(p1)→ p2``.

    With ``P'(t) = B + 2Ct`` (``B = 2(p1-p0)``, ``C = p0-2p1+p2``) the speed is
    ``sqrt(a t² + b t + c)``, ``a = 4C·C``, ``b = 4B·C``, ``c = B·B``; its integral is
    ``(2at+b)√Q/(4a) + D/(8a^{3/2}) asinh((2at+b)/√D)`` with ``D = 4ac - b²`` (= 16 (B×C)²).
    Collinear control points (D = 0): the chord lengths either side of the turning point
    ``t0 = -b/(2a)`` when it lies inside (0, 1), else the chord ``|B + C|`` (``√a ∫|t - t0|``
    would cancel catastrophically when ``C`` is rounding noise and ``t0`` huge). A nearly
    straight piece, ``|C| <= 1e-5 |B|``, is its chord ``|B + C|``: the general formula loses
    ~1e-16 |B|/|C| of relative precision to cancellation, the chord is short of the arc by
    a relative ~(|C|/|B|)² (≤ 1e-10 here), and such a piece cannot turn back (that needs ``|B| <= 2|C|``).
    """
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    p2 = np.asarray(p2, dtype=np.float64)
    B = 2.0 * (p1 - p0)
    C = p0 - 2.0 * p1 + p2
    a = 4.0 * float(C @ C)
    b = 4.0 * float(B @ C)
    c = float(B @ B)
    if a <= 1e-300:
        return math.sqrt(c)
    if a <= _NEARLY_STRAIGHT * c:
        return math.hypot(*(B + C))
    cross = float(B[0] * C[1] - B[1] * C[0])
    D = 16.0 * cross * cross
    sa = math.sqrt(a)
    if D <= 1e-24 * (a * c + a * a):
        return float(_collinear_length(B[None], C[None], np.array([-b / (2.0 * a)]))[0])
    sd = math.sqrt(D)

    def F(t: float) -> float:
        q = max(a * t * t + b * t + c, 0.0)
        u = 2.0 * a * t + b
        return u * math.sqrt(q) / (4.0 * a) + D / (8.0 * a * sa) * math.asinh(u / sd)

    return F(1.0) - F(0.0)


# -------------------------------------------------------------------------- Trajectory
@dataclass(frozen=True, eq=False)
class AdaptiveStep(_LazyPieces, ValueEq):
    """One iteration of an adaptive approach.

    Attributes
    ----------
    iteration : 0 for the initial bezier4, then 1, 2, …
    pieces, fractions : the trajectory of this iteration (see :class:`Trajectory`).
    tightened : int64 indices into ``path`` of the corners tightened to make this
        iteration (all corners for ``adaptive``; empty for iteration 0).
    ok : the driving validator's verdict on this iteration's trajectory.
    """

    iteration: int
    pieces: tuple[np.ndarray, ...]
    fractions: tuple[np.ndarray, ...]
    tightened: np.ndarray
    ok: bool

    def __post_init__(self) -> None:
        object.__setattr__(self, "tightened", readonly(np.asarray(self.tightened, dtype=np.int64).reshape(-1)))
        object.__setattr__(self, "iteration", int(self.iteration))
        object.__setattr__(self, "ok", bool(self.ok))
        object.__setattr__(self, "pieces", tuple(np.asarray(p, dtype=np.float64) for p in self.pieces))
        object.__setattr__(self, "fractions", tuple(np.asarray(f, dtype=np.float64) for f in self.fractions))


@dataclass(frozen=True, eq=False)
class Trajectory(_LazyPieces, ValueEq):
    """A smoothed trajectory: consecutive linear/quadratic Bézier pieces (paper §3.2).

    Attributes
    ----------
    approach : one of :data:`APPROACHES` (``"bezier1"`` … ``"bezier4"``, ``"adaptive"``,
        ``"adaptive_corner"``).
    path : k×2 int64, the grid path smoothed (as given, repeats included).
    pieces : (d+1)×2 float64 control points per piece, ``d ∈ {1, 2}``.
    fractions : per path segment, the positions in (0, 1) of the points inserted on it.
    iterations : adaptive approaches: tightening iterations used (0 = bezier4 passed).
    converged : adaptive approaches: whether the driving validator passed; ``None`` otherwise.
    history : adaptive approaches: one :class:`AdaptiveStep` per
        iteration, the initial bezier4 included.
    driver : adaptive approaches: the validator that drove the iterations (one of
        :data:`DRIVERS`, default :data:`DEFAULT_DRIVER`); ``None`` for a plain approach.
        :attr:`label` names the pair. A trajectory whose ``approach`` is a label of the
        archives before format 3 (``adaptive_corner_exact``) and that has no driver is read
        as its pair.

    Curve helpers take a piece index array and a parameter array (broadcast together):
    :meth:`evaluate` (Eq. 6–7), :meth:`derivative` (Eq. 8–9), :meth:`curvature`;
    :meth:`arc_lengths` and :attr:`length` are closed-form (:func:`quadratic_arc_length`).
    Sampling is described in the module docstring.
    """

    approach: str
    path: np.ndarray
    pieces: tuple[np.ndarray, ...]
    fractions: tuple[np.ndarray, ...]
    iterations: int = 0
    converged: bool | None = None
    history: tuple[AdaptiveStep, ...] = ()
    driver: str | None = None

    def __post_init__(self) -> None:
        if self.driver is None and self.approach in _LEGACY_LABELS:
            approach, driver = _LEGACY_LABELS[self.approach]
            object.__setattr__(self, "approach", approach)
            object.__setattr__(self, "driver", driver)
        elif self.driver is None and self.approach in ADAPTIVE_APPROACHES:
            object.__setattr__(self, "driver", DEFAULT_DRIVER)
        path = np.ascontiguousarray(np.asarray(self.path, dtype=np.int64).reshape(-1, 2))
        pieces = []
        for i, p in enumerate(self.pieces):
            a = np.ascontiguousarray(np.asarray(p, dtype=np.float64))
            if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] not in (2, 3):
                raise PlanningError(f"pieces: piece {i} must be a 2×2 or 3×2 control-point array, got shape {a.shape}")
            pieces.append(readonly(a))
        if not pieces:
            raise PlanningError("pieces: a trajectory needs at least one piece")
        fractions = tuple(readonly(np.ascontiguousarray(np.asarray(f, dtype=np.float64).reshape(-1))) for f in self.fractions)
        object.__setattr__(self, "path", readonly(path))
        object.__setattr__(self, "pieces", tuple(pieces))
        object.__setattr__(self, "fractions", fractions)
        object.__setattr__(self, "iterations", int(self.iterations))
        if self.converged is not None:
            object.__setattr__(self, "converged", bool(self.converged))
        object.__setattr__(self, "history", tuple(self.history))
        n = len(pieces)
        ctrl = np.empty((n, 3, 2), dtype=np.float64)
        deg = np.empty(n, dtype=np.int64)
        power = np.zeros((n, 3, 2), dtype=np.float64)
        for i, p in enumerate(pieces):
            deg[i] = len(p) - 1
            if deg[i] == 1:
                ctrl[i, 0], ctrl[i, 1], ctrl[i, 2] = p[0], 0.5 * (p[0] + p[1]), p[1]
                power[i, 0], power[i, 1] = p[0], p[1] - p[0]
            else:
                ctrl[i] = p
                power[i, 0], power[i, 1], power[i, 2] = p[0], 2.0 * (p[1] - p[0]), p[0] - 2.0 * p[1] + p[2]
        object.__setattr__(self, "_ctrl", readonly(ctrl))
        object.__setattr__(self, "_deg", readonly(deg))
        object.__setattr__(self, "_power", readonly(power))
        object.__setattr__(self, "_samples", None)
        object.__setattr__(self, "_lengths", None)

    @classmethod
    def _built(cls, approach: str, path: np.ndarray, built: "_Built", *, iterations: int = 0,
               converged: bool | None = None, history: tuple = (), driver: str | None = None,
               samples: tuple | None = None, lengths: np.ndarray | None = None) -> "Trajectory":
        """A trajectory from :func:`_construct`'s output, trusted: no conversions or checks
        (``approach``/``driver`` canonical, ``path`` a read-only k×2 int64 array; ``samples`` and
        ``lengths``, when given, what :meth:`_adopt_samples` kept for the same pieces); ``pieces``
        taken from ``built`` when first asked for (:class:`_LazyPieces`)."""
        return _trajectory(approach, path, built, int(iterations), None if converged is None else bool(converged),
                           tuple(history), driver, samples, lengths)

    # ------------------------------------------------------------------ basics
    @property
    def label(self) -> str:
        """The name of the (approach, driver) pair, as reports and archives show it (:func:`smoothing_label`)."""
        return self.approach if self.driver in (None, DEFAULT_DRIVER) else f"{self.approach}_{self.driver}"

    @property
    def n_pieces(self) -> int:
        return len(self._deg)  # type: ignore[attr-defined]

    @property
    def degrees(self) -> np.ndarray:
        """int64 degree (1 or 2) of every piece."""
        return self._deg  # type: ignore[attr-defined]

    @property
    def coefficients(self) -> np.ndarray:
        """n×3×2 power-basis coefficients ``(A, B, C)``: ``P(t) = A + B t + C t²``."""
        return self._power  # type: ignore[attr-defined]

    @property
    def start(self) -> np.ndarray:
        return self.pieces[0][0]

    @property
    def end(self) -> np.ndarray:
        return self.pieces[-1][-1]


    # -------------------------------------------------------------- curve math
    def _args(self, piece: object, t: object) -> tuple[np.ndarray, np.ndarray]:
        i = np.asarray(piece, dtype=np.int64)
        tt = np.asarray(t, dtype=np.float64)
        i, tt = np.broadcast_arrays(i, tt)
        if i.size and (i.min() < 0 or i.max() >= self.n_pieces):
            raise IndexError(f"piece index out of range 0..{self.n_pieces - 1}")
        return i, tt

    def evaluate(self, piece: object, t: object) -> np.ndarray:
        """Points ``P_piece(t)`` (Eq. 6 for linear, Eq. 7 in Bernstein form for quadratic pieces); shape (..., 2).

        The Bernstein form returns the end control points exactly at ``t = 0`` and ``t = 1``.
        """
        i, t = self._args(piece, t)
        out = _evaluate(self._ctrl, self._deg, np.ascontiguousarray(i.ravel()),  # type: ignore[attr-defined]
                        np.ascontiguousarray(t.ravel()))
        return out.reshape(i.shape + (2,))

    def derivative(self, piece: object, t: object, order: int = 1) -> np.ndarray:
        """``dP/dt`` (Eq. 8, order 1) or ``d²P/dt²`` (Eq. 9, order 2); shape (..., 2)."""
        i, t = self._args(piece, t)
        k = self._power[i]  # type: ignore[attr-defined]
        if order == 1:
            return k[..., 1, :] + 2.0 * t[..., None] * k[..., 2, :]
        if order == 2:
            return 2.0 * k[..., 2, :] + 0.0 * t[..., None]
        if order >= 3:
            return np.zeros(t.shape + (2,))
        raise ValueError(f"order must be 1, 2 or more, got {order}")

    def curvature(self, piece: object, t: object) -> np.ndarray:
        """Unsigned curvature ``|x'y'' - y'x''| / |P'|³``.

        At zero speed: ``inf`` at a quadratic cusp (control points folded back on
        themselves), ``0`` for a degenerate point piece.
        """
        d1 = self.derivative(piece, t, 1)
        d2 = self.derivative(piece, t, 2)
        cross = np.abs(d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0])
        speed = np.hypot(d1[..., 0], d1[..., 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            k = cross / speed**3
        zero = speed == 0.0
        if np.any(zero):
            k = np.where(zero, np.where(np.any(d2 != 0.0, axis=-1), np.inf, 0.0), k)
        return k

    def arc_lengths(self) -> np.ndarray:
        """float64 closed-form arc length of every piece (read-only, cached)."""
        if self._lengths is None:  # type: ignore[attr-defined]
            self._sampled()
        return self._lengths  # type: ignore[attr-defined]

    @property
    def length(self) -> float:
        """Total arc length in cells."""
        return float(self.arc_lengths().sum())

    # --------------------------------------------------------------- sampling
    def _sampled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cached = self._samples  # type: ignore[attr-defined]
        if cached is None:
            fl, idx = _sample_kernel(self._ctrl, self._deg, self._power, 0, 0, 0, _NO_FRACTIONS, _NO_PIECES)[:2]  # type: ignore[attr-defined]
            fl.setflags(write=False)
            idx.setflags(write=False)
            self._adopt_samples(fl, idx)
            cached = self._samples  # type: ignore[attr-defined]
        return cached

    def _adopt_samples(self, fl: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Keep :func:`_sample_kernel`'s output ``(fl, idx)``, read-only (the caller's to make so), as
        the samples unless sampled already (then the same values); the sample points."""
        d = self.__dict__
        if d["_samples"] is None:
            d["_samples"], d["_lengths"] = _samples_of(fl, idx, len(self._deg))  # type: ignore[attr-defined]
        return d["_samples"][0]

    def sample(self) -> np.ndarray:
        """m×2 float64 sample points (read-only; rule in the module docstring)."""
        return self._sampled()[0]

    def sample_params(self) -> tuple[np.ndarray, np.ndarray]:
        """(piece index int64, t float64) of every sample point, in sample order."""
        s = self._sampled()
        return s[1], s[2]


def _samples_of(fl: np.ndarray, idx: np.ndarray, n: int) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """A trajectory's samples ``(points, piece, t)`` and arc lengths from :func:`_sample_kernel`'s output
    ``(fl, idx)`` for ``n`` pieces (views: read-only if those are)."""
    m = len(idx)
    return (fl[n:n + 2 * m].reshape(m, 2), idx, fl[n + 2 * m:]), fl[:n]


def _trajectory(approach: str, path: np.ndarray, built: "_Built", iterations: int, converged: bool | None,
                history: tuple, driver: str | None, samples: tuple | None, lengths: np.ndarray | None) -> Trajectory:
    """:meth:`Trajectory._built` of values already of their types (``iterations`` an int, ``converged``
    None or a bool, ``history`` a tuple), positionally: the one place a trusted trajectory's fields
    are laid out (its ``__dict__`` a dict display, cheaper than filling the instance's own)."""
    t = object.__new__(Trajectory)
    object.__setattr__(t, "__dict__", {
        "approach": approach, "path": path, "_b": built, "fractions": built.fractions, "iterations": iterations,
        "converged": converged, "history": history, "driver": driver, "_ctrl": built.ctrl, "_deg": built.deg,
        "_power": built.power, "_samples": samples, "_lengths": lengths})
    return t


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _point(ctrl: np.ndarray, deg: np.ndarray, i: int, u: float) -> tuple[float, float]:
    """``P_i(u)``: Eq. 6 for a linear piece, Eq. 7 in Bernstein form for a quadratic one."""
    s = 1.0 - u
    if deg[i] == 1:
        return s * ctrl[i, 0, 0] + u * ctrl[i, 2, 0], s * ctrl[i, 0, 1] + u * ctrl[i, 2, 1]
    return (s * s * ctrl[i, 0, 0] + 2.0 * s * u * ctrl[i, 1, 0] + u * u * ctrl[i, 2, 0],
            s * s * ctrl[i, 0, 1] + 2.0 * s * u * ctrl[i, 1, 1] + u * u * ctrl[i, 2, 1])


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _evaluate(ctrl: np.ndarray, deg: np.ndarray, idx: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.empty((idx.shape[0], 2))
    for k in range(idx.shape[0]):
        out[k, 0], out[k, 1] = _point(ctrl, deg, idx[k], t[k])
    return out


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _arc_length(power: np.ndarray, deg: np.ndarray, i: int) -> float:
    """:func:`quadratic_arc_length` of piece ``i`` from its power coefficients (same formulas and cases)."""
    bx, by, cx, cy = power[i, 1, 0], power[i, 1, 1], power[i, 2, 0], power[i, 2, 1]
    a = 4.0 * (cx * cx + cy * cy)
    b = 4.0 * (bx * cx + by * cy)
    c = bx * bx + by * by
    if deg[i] != 2:
        return np.sqrt(c)
    if a <= _NEARLY_STRAIGHT * c:
        return np.hypot(bx + cx, by + cy)
    if not a > 1e-300:
        return np.sqrt(c)
    cross = bx * cy - by * cx
    D = 16.0 * cross * cross
    if D <= 1e-24 * (a * c + a * a):  # collinear: chords either side of the turning point t0
        t0 = -b / (2.0 * a)
        inside = 0.0 < t0 < 1.0
        tt = t0 if inside else 1.0
        first = np.hypot(bx * tt + cx * tt * tt, by * tt + cy * tt * tt)
        if not inside:
            return first + 0.0
        return first + np.hypot(bx * (1.0 - tt) + cx * (1.0 - tt * tt), by * (1.0 - tt) + cy * (1.0 - tt * tt))
    sa = np.sqrt(a)
    sd = np.sqrt(D)
    res = 0.0
    for t in (1.0, 0.0):
        q = max(a * t * t + b * t + c, 0.0)
        u = 2.0 * a * t + b
        F = u * np.sqrt(q) / (4.0 * a) + D / (8.0 * a * sa) * math.asinh(u / sd)
        res = F if t == 1.0 else res - F
    return res


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _arc_lengths(power: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """:func:`_arc_length` of every piece."""
    out = np.empty(power.shape[0])
    for i in range(power.shape[0]):
        out[i] = _arc_length(power, deg, i)
    return out


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _sample_kernel(ctrl: np.ndarray, deg: np.ndarray, power: np.ndarray, lo: int, hi: int, dlo: int,
                   dfl: np.ndarray, didx: np.ndarray):
    """Arc lengths of the ``n`` pieces and the ``m`` samples of the module docstring:
    ``(floats, piece, k0, k1, kd)``, ``floats`` packing the lengths, the points (m×2) and their ``t``.

    Pieces ``[lo, hi)`` (none if the range is empty; never piece 0) are pieces ``[dlo, dlo + hi - lo)``
    of another curve, ``(dfl, didx)`` this kernel's output for it: their lengths and samples are
    copied, not computed — a piece's length and samples are its own, so the values are the same.
    ``[k0, k1)`` are their samples here, from the other curve's sample ``kd`` on.
    """
    n = ctrl.shape[0]
    dn = dfl.shape[0] - 3 * didx.shape[0]  # the other curve's pieces
    steps = np.empty(n, dtype=np.int64)
    m = 1
    out = np.empty(n)
    k0 = k1 = 1
    for i in range(n):
        out[i] = dfl[dlo + i - lo] if lo <= i < hi else _arc_length(power, deg, i)
        steps[i] = max(2, int(np.ceil(out[i] / SAMPLE_SPACING - _CEIL_SLACK)))
        m += steps[i]
        if i < lo:
            k0 += steps[i]
        if i < hi:
            k1 += steps[i]
    kd = 1
    if lo < hi:
        while didx[kd] < dlo:
            kd += 1
    else:
        k1 = k0
    fl = np.empty(n + 3 * m)
    for i in range(n):
        fl[i] = out[i]
    idx = np.empty(m, dtype=np.int64)
    p, tt = n, n + 2 * m  # point k at fl[p + 2k], its t at fl[tt + k]; the other curve's likewise
    dm = didx.shape[0]
    dp, dt = dn + 2 * (kd - k0), dn + 2 * dm + kd - k0  # sample k here is the other's k + kd - k0
    idx[0] = 0
    fl[tt] = 0.0
    fl[p], fl[p + 1] = _point(ctrl, deg, np.int64(0), 0.0)
    k = 1
    for i in range(n):
        shared = lo <= i < hi
        for j in range(1, steps[i] + 1):
            idx[k] = i
            if shared:
                fl[tt + k] = dfl[dt + k]
                fl[p + 2 * k], fl[p + 2 * k + 1] = dfl[dp + 2 * k], dfl[dp + 2 * k + 1]
            else:
                u = j / steps[i]
                fl[tt + k] = u
                fl[p + 2 * k], fl[p + 2 * k + 1] = _point(ctrl, deg, i, u)
            k += 1
    return fl, idx, k0, k1, kd


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _construct_kernel(path: np.ndarray, F: np.ndarray, counts: np.ndarray):
    """:func:`construct` on flat fractions ``F`` (``counts[s]`` of them for path segment ``s``).

    Returns ``(error, segment, floats, ints, m, n)``: ``error`` 1 for bad fractions on
    ``segment``, 2 for an interior segment without any, else 0; ``m`` stations (the path's
    kept waypoints and the inserted points) make ``n`` pieces; ``floats`` packs ``ctrl`` and
    ``power`` (n×3×2 each, as :class:`Trajectory` keeps them) and every piece's two ends
    (n×2×2): a quadratic piece's control points are its ``ctrl`` row, a linear piece's its
    ends. ``ints`` packs the pieces' degrees, their corners (the path index a piece turns at,
    -1 if linear), then per path segment ``s`` the range ``[lo_s, hi_s)`` of ``F`` it uses
    (all lows, then all highs; empty when unused: a zero-length segment, a lone segment).
    Two arrays, because handing an array back to Python costs about a microsecond each.
    """
    k = path.shape[0]
    nf = F.shape[0]
    used = np.zeros(nf, dtype=np.int64)
    off = np.empty(k, dtype=np.int64)
    o = 0
    for s in range(k - 1):
        off[s] = o
        o += counts[s]
    off[k - 1] = o
    for s in range(k - 1):
        for f in range(off[s], off[s] + counts[s]):
            v = F[f]
            if not (0.0 < v < 1.0) or (f > off[s] and not F[f - 1] < v):
                return 1, s, frozen(np.empty(0)), frozen(np.empty(0, np.int64)), 0, 0
    keep = np.empty(k, dtype=np.int64)
    nk = 0
    for i in range(k):
        if i == 0 or path[i, 0] != path[i - 1, 0] or path[i, 1] != path[i - 1, 1]:
            keep[nk] = i
            nk += 1
    nseg = nk - 1
    if nk <= 2:
        st = np.empty((2, 2))
        for d in range(2):
            st[0, d] = path[keep[0], d]
            st[1, d] = path[keep[nk - 1], d]
        nst = 2
        starts = np.zeros(1, dtype=np.int64)
        degs = np.zeros(1, dtype=np.int64)
        degs[0] = 1
        corners = np.zeros(1, dtype=np.int64)
        corners[0] = -1
    else:
        nq = 0
        for j in range(nseg):
            s = keep[j + 1] - 1
            if counts[s] == 0 and 0 < j < nseg - 1:
                return 2, s, frozen(np.empty(0)), frozen(np.empty(0, np.int64)), 0, 0
            nq += counts[s]
        # Stations in order: P0, the points of segment 0, the control point P1, ..., Pn.
        st = np.empty((nq + nseg + 1, 2))
        is_ctrl = np.zeros(nq + nseg + 1, dtype=np.int64)
        wp = np.zeros(nq + nseg + 1, dtype=np.int64)  # the path index of a control station
        st[0, 0], st[0, 1] = path[keep[0], 0], path[keep[0], 1]
        nst = 1
        for j in range(nseg):
            s = keep[j + 1] - 1
            ax, ay = float(path[keep[j], 0]), float(path[keep[j], 1])
            bx, by = float(path[keep[j + 1], 0]), float(path[keep[j + 1], 1])
            for f in range(off[s], off[s] + counts[s]):
                used[f] = 1
                st[nst, 0] = ax + F[f] * (bx - ax)
                st[nst, 1] = ay + F[f] * (by - ay)
                nst += 1
            st[nst, 0], st[nst, 1] = bx, by
            if j < nseg - 1:
                is_ctrl[nst] = 1
                wp[nst] = keep[j + 1]
            nst += 1
        npc = 0
        for e in range(nst):
            if not is_ctrl[e]:
                npc += 1
        npc -= 1
        starts = np.empty(npc, dtype=np.int64)
        degs = np.empty(npc, dtype=np.int64)
        corners = np.empty(npc, dtype=np.int64)
        i = 0
        e = 0
        while e < nst - 1:
            d = 2 if is_ctrl[e + 1] else 1
            starts[i] = e
            degs[i] = d
            corners[i] = wp[e + 1] if d == 2 else -1
            i += 1
            e += d
    n = starts.shape[0]
    out = np.zeros(16 * n)
    w0, e0 = 6 * n, 12 * n  # ctrl[i, j, d] at 6i + 2j + d, power likewise at w0, ends[i, j, d] at e0 + 4i + 2j + d
    for i in range(n):
        a = starts[i]
        for d in range(2):
            c, w, x = 6 * i + d, w0 + 6 * i + d, e0 + 4 * i + d
            p0 = st[a, d]
            if degs[i] == 1:
                p1 = st[a + 1, d]
                out[c], out[c + 2], out[c + 4] = p0, 0.5 * (p0 + p1), p1
                out[w], out[w + 2] = p0, p1 - p0
                out[x], out[x + 2] = p0, p1
            else:
                p1, p2 = st[a + 1, d], st[a + 2, d]
                out[c], out[c + 2], out[c + 4] = p0, p1, p2
                out[w], out[w + 2], out[w + 4] = p0, 2.0 * (p1 - p0), p0 - 2.0 * p1 + p2
                out[x], out[x + 2] = p0, p2
    ints = np.empty(2 * n + 2 * (k - 1), dtype=np.int64)
    for i in range(n):
        ints[i], ints[n + i] = degs[i], corners[i]
    for s in range(k - 1):  # a segment's fractions are used all or none
        ints[2 * n + s] = off[s]
        ints[2 * n + k - 1 + s] = off[s] + counts[s] if counts[s] and used[off[s]] else off[s]
    return 0, -1, frozen(out), frozen(ints), nst, n


def _collinear_length(B: np.ndarray, C: np.ndarray, t0: np.ndarray) -> np.ndarray:
    """Length of collinear quadratics ``A + Bt + Ct²`` on [0, 1]: chords either side of the turning point ``t0``."""
    inside = (t0 > 0.0) & (t0 < 1.0)
    tt = np.where(inside, t0, 1.0)[:, None]
    first = np.hypot(*(B * tt + C * tt * tt).T)  # |P(t0) - P(0)|, or the whole chord |B + C|
    second = np.hypot(*(B * (1.0 - tt) + C * (1.0 - tt * tt)).T)  # |P(1) - P(t0)|, 0 without a turn
    return first + np.where(inside, second, 0.0)


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
