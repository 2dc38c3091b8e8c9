"""smooth(): a grid path to a Trajectory by one of the approaches, adaptive ones included (§4.3, §4.6).

``adaptive`` is the paper's algorithm (§4.6, Fig. 17–18): start from bezier4 and, while
the driving validator (the rounding one with the safety feature, §4.4) fails, put one
more equally spaced point on *every* segment (2 points at 0.25/0.75 → 3 at
0.25/0.5/0.75 → 4 at 0.2/…/0.8 → ``k`` at ``j/(k+1)``), up to ``max_iterations``.
Note that the step 2 → 3 points leaves the curve's shape unchanged (the corner pieces
still end at 0.25/0.75; only the straight part gets split), so the paper's first
iteration can only change a verdict through the different sample points.

``adaptive_corner`` (our variant) tightens only the corners whose curve fails. Every
interior waypoint ``Pi`` (a *corner*) has a level ``s_i ≥ 0`` (all 0 initially).
*Tightening corner i* raises ``s_i`` by one, which moves the corner piece's two end
points towards ``Pi``: the last point of segment ``i-1`` to ``1 - g(s_i)`` and the
first point of segment ``i`` to ``g(s_i)``, with ``g(s) = 1/(s+4)`` — the sequence of
distinct corner fractions of the global scheme (0.25, 0.2, 1/6, 1/7, …). A segment
carries exactly two inserted points, ``[g(s_start), 1 - g(s_end)]`` (the path's end
points borrow the level of their only neighbouring corner). So level 0 is exactly
bezier4, and with every corner at level ``s`` the curve has the shape of ``adaptive``
at iteration ``s+1`` (``adaptive`` splits the straight parts into more linear pieces,
hence other sample points). A corner *fails* when the driving validator (``rounding``
or ``exact``, with ``safety``) flags a sample point (rounding) or a contact interval
(exact) on its quadratic piece. Failures on linear pieces cannot be repaired by
tightening (they lie on the grid path itself); when nothing tightenable fails, the
iteration stops with ``converged=False``.

Both adaptive approaches stop early, unconverged, on a path without corners (nothing
to tighten). ``iterations`` counts tightening rounds; ``history`` holds one
:class:`AdaptiveStep` per round, the initial bezier4 (iteration 0) included.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .arrays import readonly
from .bezier import (PLAIN_APPROACHES, AdaptiveStep, Trajectory, as_path, check_smoothing, equal_fractions,
                     repeat_fractions)
from .errors import PlanningError
from .pathwork import PathWork
from .validate import ExactValidator

if TYPE_CHECKING:  # pragma: no cover
    from .grid import Environment

__all__ = ["DEFAULT_MAX_ITERATIONS", "smooth", "corner_fraction"]

DEFAULT_MAX_ITERATIONS = 8


def corner_fraction(level):
    """``g(s) = 1/(s+4)``: distance (as a fraction of the segment) of a level-``s`` corner's end points.

    ``level``: an int, or an int array (then an array of the fractions).
    """
    if isinstance(level, np.ndarray):
        return 1.0 / (level + 4)
    return 1.0 / (int(level) + 4)


def smooth(
    path: object,
    approach: str,
    *,
    env: "Environment | None" = None,
    exact: ExactValidator | None = None,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    driver: str | None = None,
    safety: bool = True,
    work: PathWork | None = None,
) -> Trajectory:
    """Smooth a grid path into a piecewise Bézier trajectory (paper §3.2, §4.3, §4.6).

    Parameters
    ----------
    path : k×2 integer ``(x, y)`` waypoints, start first, ``k ≥ 1``.
    approach : one of :data:`planners.bezier.APPROACHES` (``bezier1`` … ``bezier4``, ``adaptive``,
        ``adaptive_corner``).
    env : the environment; required by ``adaptive`` and ``adaptive_corner``.
    exact : a prebuilt :class:`~planners.validate.ExactValidator` for ``env``, reused by
        the exact driver (built on demand otherwise).
    max_iterations : adaptive approaches: the most tightening rounds (≥ 0).
    driver : adaptive approaches: the driving validator, ``"rounding"`` (the paper's, the
        default) or ``"exact"`` (:data:`planners.bezier.DRIVERS`); plain approaches take none.
        The trajectory records it (``driver``, and ``label``: ``adaptive_corner_exact`` for
        ``("adaptive_corner", "exact")``).
    safety : adaptive approaches: drive with the safety feature (default, as the paper).
    work : a :class:`~planners.pathwork.PathWork` of this path (and ``env``) shared by several
        calls, so that curves, samples and verdicts several approaches have in common are
        computed once; the result is the same with or without it.

    Returns
    -------
    Trajectory

    Raises
    ------
    PlanningError
        Unknown approach or driver, a driver for a plain approach, a malformed or empty
        path, an adaptive approach without ``env``, or ``exact`` built for another environment.

    Examples
    --------
    >>> traj = smooth([[0, 0], [4, 0], [4, 4]], "bezier1")
    >>> [p.tolist() for p in traj.pieces]
    [[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]]
    """
    approach, driver = check_smoothing(approach, driver)
    if work is not None:
        if not work.is_path(path):
            raise PlanningError("work: the PathWork was built for another path")
        if env is None:
            env = work.env
        elif work.env is not env:
            raise PlanningError("work: the PathWork was built for another environment")
    if approach in PLAIN_APPROACHES:
        return _smooth(work if work is not None else PathWork(env, path), approach, None)
    if env is None:
        raise PlanningError(f"env: approach {approach!r} validates as it goes and needs the environment (env=...)")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 0:
        raise PlanningError(f"max_iterations: expected a non-negative int, got {max_iterations!r}")
    if exact is not None and exact.env is not env:
        raise PlanningError("exact: the ExactValidator was built for another environment")
    if work is None:
        work = PathWork(env, path, exact)
    elif exact is not None and work.exact is not exact:
        raise PlanningError("exact: the PathWork holds another ExactValidator")
    return _smooth(work, approach, driver, bool(safety), int(max_iterations))


def _smooth(work: PathWork, approach: str, driver: str | None, safety: bool = True,
            max_iterations: int = DEFAULT_MAX_ITERATIONS) -> Trajectory:
    """:func:`smooth` of ``work``'s path, unchecked: a canonical ``(approach, driver)`` pair
    (:func:`planners.bezier.check_smoothing`), and ``work`` with an environment for an adaptive one."""
    if approach in PLAIN_APPROACHES:
        return work._plain_curve(approach)[0]
    if approach == "adaptive":
        return _adaptive(work, driver, safety, max_iterations)  # type: ignore[arg-type]
    return _adaptive_corner(work, driver, safety, max_iterations)  # type: ignore[arg-type]


_NONE = readonly(np.zeros(0, dtype=np.int64))


def _adaptive(work: PathWork, driver: str, safety: bool, max_iterations: int) -> Trajectory:
    # iteration 0 is bezier4 (2 equal points, 0.25 and 0.75, on every segment): its very pieces
    built = work.plain("bezier4")
    ok = not work.failing_pieces(built, driver, safety, first=True)  # the driver's verdict, and no more of it
    history = [_first_step(work, ok)]
    it = 0
    while not ok and it < max_iterations and work._corners:
        it += 1
        built = work.named(("equal", 2 + it), lambda: _equal_fractions(work, 2 + it))
        ok = not work.failing_pieces(built, driver, safety, first=True)
        history.append(_step(it, built, work.corners, ok))
    return work._adapted("adaptive", built, it, bool(ok), tuple(history), driver)


def _first_step(work: PathWork, ok: bool) -> AdaptiveStep:
    """Iteration 0 of an adaptive approach, bezier4 with the driver's verdict ``ok``: one (immutable)
    object per run and verdict, shared by the adaptive approaches whose bezier4 step it is."""
    step = work._first_steps.get(ok)
    if step is None:
        step = work._first_steps[ok] = _step(0, work.plain("bezier4"), _NONE, ok)
    return step


def _step(iteration: int, built, tightened: np.ndarray, ok: bool) -> AdaptiveStep:
    """:class:`AdaptiveStep` of trusted parts (``built`` from :meth:`PathWork.build`, ``tightened``
    read-only int64), without ``__post_init__``: a plain function, cheaper than a class method; its
    pieces are ``built``'s, taken when first asked for (:class:`planners.bezier._LazyPieces`)."""
    step = object.__new__(AdaptiveStep)
    object.__setattr__(step, "__dict__", {"iteration": iteration, "_b": built, "fractions": built.fractions,
                                          "tightened": tightened, "ok": bool(ok)})
    return step


def _equal_fractions(work: PathWork, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat fractions and counts of ``k`` equally spaced points on every non-zero segment."""
    counts = np.zeros(max(len(work.path) - 1, 0), dtype=np.int64)
    counts[work.segments] = k
    return repeat_fractions(equal_fractions(k), len(work.segments)), counts


def _failing_corners(bad_pieces: list[int], corner_of_piece: np.ndarray) -> list[int]:
    """The corners (sorted path indices) of the quadratic pieces among ``bad_pieces`` (the pieces a
    verdict fails on: :meth:`PathWork.failing_pieces`)."""
    corner = corner_of_piece.tolist()
    return sorted({corner[i] for i in bad_pieces} - {-1})


def _corner_fractions(work: PathWork, level: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Flat fractions and counts of ``adaptive_corner`` with corner ``j`` at ``level[j]``: every
    non-zero segment gets ``[g(lo), 1 - g(hi)]``, its start and end corners' levels (the path's
    ends borrow their one neighbour's)."""
    counts = [0] * max(len(work.path) - 1, 0)
    if not level:
        return np.zeros(0), np.array(counts, dtype=np.int64)
    for s in work._segs:
        counts[s] = 2
    lv = [level[0], *level, level[-1]]  # segment j lies between corners j-1 and j
    F = []
    for lo, hi in zip(lv[:-1], lv[1:]):
        F += (corner_fraction(lo), 1.0 - corner_fraction(hi))
    return np.array(F, dtype=np.float64), np.array(counts, dtype=np.int64)


def _adaptive_corner(work: PathWork, driver: str, safety: bool, max_iterations: int) -> Trajectory:
    # level 0 everywhere is bezier4 (g(0) = 0.25, 1 - g(0) = 0.75 on every segment) when there are corners
    if work._corners:
        built = work.plain("bezier4")
        bad = work.failing_pieces(built, driver, safety)
        history = [_first_step(work, not bad)]
    else:
        built = work.named(("corner", ()), lambda: _corner_fractions(work, []))
        bad = work.failing_pieces(built, driver, safety)
        history = [_step(0, built, _NONE, not bad)]
    it = 0
    if bad and max_iterations:  # tighten the failing corners, round by round
        at = {c: j for j, c in enumerate(work._corners)}  # path index of a corner -> its index in ``level``
        level = [0] * len(at)
        while bad and it < max_iterations:
            failing = _failing_corners(bad, built.corners)
            if not failing:
                break
            for c in failing:
                level[at[c]] += 1
            it += 1
            built = work.named(("corner", tuple(level)), lambda: _corner_fractions(work, level))
            bad = work.failing_pieces(built, driver, safety)
            history.append(_step(it, built, readonly(np.array(failing, dtype=np.int64)), not bad))
    return work._adapted("adaptive_corner", built, it, not bad, tuple(history), driver)
