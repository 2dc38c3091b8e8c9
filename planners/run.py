"""The ``Run`` record: everything one plan run produced, made by one function."""

from __future__ import annotations

import functools
import hashlib
import json
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np


from .bezier import DEFAULT_SMOOTHINGS, PLAIN_APPROACHES, Trajectory, as_smoothings
from .cost import DEFAULT_WEIGHTS, check_weights
from .grid import Environment
from .metrics import ShapeMetrics, shape_metrics
from .search import plan
from .search_result import SearchResult
from .smoothing import _smooth
from .pathwork import PathWork
from .validate import ExactValidator, Verdict

__all__ = ["ApproachRecord", "Run", "make_run", "warm_approaches", "warm_steps", "unplannable_run", "package_versions", "run_id_for", "VERDICT_KEYS"]

#: The four verdicts kept per approach, in this order: (validator, safety).
VERDICT_KEYS = (("rounding", True), ("rounding", False), ("exact", True), ("exact", False))


@dataclass(frozen=True, eq=False)
class ApproachRecord:
    """One smoothing approach applied to the run's path, with its metrics and verdicts.

    ``verdicts`` maps ``(validator, safety)`` (see :data:`VERDICT_KEYS`) to a
    :class:`planners.validate.Verdict`; all four share the trajectory's sample points.
    """

    trajectory: Trajectory
    metrics: ShapeMetrics
    verdicts: dict[tuple[str, bool], Verdict]


@dataclass(frozen=True, eq=False)
class Run:
    """One plan run: inputs, search result (with trace), every approach, versions.

    ``config`` holds free-form, JSON-ready provenance (campaign seed and index, the
    CLI arguments, ...). ``versions`` the package versions that produced the run.
    Everything but ``search.runtime_s`` and ``timing`` is deterministic. ``timing`` holds
    the wall-clock seconds of each phase (search, smoothing, rounding and exact
    validation, metrics, total) — where a campaign's time goes, read from its archive.
    """

    run_id: str
    env: Environment
    start: tuple[int, int]
    goal: tuple[int, int]
    algorithm: str
    weights: tuple[float, float, float]
    risk: str
    search: SearchResult
    approaches: tuple[ApproachRecord, ...]
    versions: dict[str, str]
    config: dict[str, Any] = field(default_factory=dict)
    timing: dict[str, float] = field(default_factory=dict)

    def approach(self, name: str) -> ApproachRecord:
        """The record of the approach labelled ``name`` (:attr:`planners.bezier.Trajectory.label`)."""
        for a in self.approaches:
            if a.trajectory.label == name:
                return a
        raise KeyError(f"run {self.run_id} has no approach {name!r}")


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    from importlib import metadata

    out = {}
    for dist in ("uavplan", "numpy", "shapely", "numba", "rerun-sdk", "mcap"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return tuple(out.items())


def package_versions() -> dict[str, str]:
    """Versions of uavplan and of the packages that shape its results (read once per process)."""
    return dict(_versions())


def run_id_for(env: Environment, start, goal, algorithm: str, weights, risk: str) -> str:
    """A deterministic id: a hash of the environment and the search inputs."""
    h = hashlib.sha1()
    h.update(env.elevation.tobytes())
    h.update(json.dumps([list(env.shape), env.altitude, env.buffer, list(start), list(goal),
                         algorithm, list(map(float, weights)), risk]).encode())
    return h.hexdigest()[:12]


def make_run(
    env: Environment,
    start: tuple[int, int],
    goal: tuple[int, int],
    *,
    algorithm: str = "phi_star",
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS,
    risk: str = "node",
    trace: bool = True,
    approaches: Sequence[str | tuple[str, str | None]] | None = None,
    run_id: str | None = None,
    config: dict[str, Any] | None = None,
) -> Run:
    """Plan, smooth with every approach, validate each four ways, and measure: one ``Run``.

    ``approaches``: labels (``"bezier4"``, ``"adaptive_corner_exact"``) or ``(approach, driver)``
    pairs; default :data:`planners.bezier.DEFAULT_SMOOTHINGS`. When no path is found the run has
    no approaches (an empty tuple), and is still a record.
    """
    clock = time.perf_counter
    t0 = clock()
    res = plan(env, start, goal, algorithm=algorithm, weights=weights, risk=risk, trace=trace)
    timing = {"search_s": res.runtime_s, "search_wall_s": clock() - t0,
              "smooth_s": 0.0, "rounding_s": 0.0, "exact_s": 0.0, "metrics_s": 0.0}
    pairs = DEFAULT_SMOOTHINGS if approaches is None else as_smoothings(approaches)
    records = _after_search(env, res.path, pairs, timing) if res.found else []
    timing["total_s"] = clock() - t0
    rid = run_id or run_id_for(env, start, goal, algorithm, weights, risk)
    return Run(
        run_id=rid,
        env=env,
        start=(int(start[0]), int(start[1])),
        goal=(int(goal[0]), int(goal[1])),
        algorithm=algorithm,
        weights=tuple(float(w) for w in weights),
        risk=risk,
        search=res,
        approaches=tuple(records),
        versions=package_versions(),
        config=dict(config or {}),
        timing=timing,
    )


def _after_search(env: Environment, path: np.ndarray, pairs: Sequence[tuple[str, str | None]],
                  timing: dict[str, float]) -> list[ApproachRecord]:
    """:func:`make_run`'s work after the search: the records of ``pairs`` (canonical) on ``path``,
    each phase's seconds added to ``timing`` (``benchmarks.after_search_ab`` times this)."""
    clock = time.perf_counter
    t = clock()
    work = PathWork(env, path)  # shared by every approach (see planners.pathwork); no ExactValidator needed
    timing["exact_s"] += clock() - t
    return _approaches(work, pairs, timing)


def _approaches(work: PathWork, pairs: Sequence[tuple[str, str | None]], timing: dict[str, float]
                ) -> list[ApproachRecord]:
    """Smooth ``work``'s path with each approach of ``pairs``, validate it four ways and measure it;
    adds each phase's seconds to ``timing`` (once, summed over the approaches).

    ``work`` is the run's :class:`~planners.pathwork.PathWork`: what two approaches share is
    built once and charged to the phase that asks for it first.
    """
    clock = time.perf_counter
    new, put = object.__new__, object.__setattr__
    if pairs is DEFAULT_SMOOTHINGS or _ALL_FIXED <= {name for name, _ in pairs}:  # the four fixed curves at once, if the path allows
        work.fixed_all(timing)
    smooth = rounding_s = exact_s = metrics_s = 0.0
    records = []
    for name, driver in pairs:
        t0 = clock()
        if name in PLAIN_APPROACHES:  # a fixed approach: its trajectory and curve in one call
            traj, curve = work._plain_curve(name)
        else:  # smooth() of a canonical pair on the run's own work, and the run's curve of it
            traj = _smooth(work, name, driver)
            curve = work._curve(traj)
        # each result of the curve is computed by the phase that asks for it first; one already made
        # is a look-up, timed with the smoothing (a clock read costs more than the look-up)
        if curve is None:  # a curve of its own, not the run's work's
            t1 = clock()
            rounding = work.rounding(traj)
            t2 = clock()
            exact = work.exact_verdicts(traj)
            t3 = clock()
            metrics = work.metrics(traj)
            t4 = clock()
            smooth += t1 - t0
            rounding_s += t2 - t1
            exact_s += t3 - t2
            metrics_s += t4 - t3
        else:
            rounding, exact, metrics = curve.rounding, curve.exact, curve.metrics
            t1 = clock()
            smooth += t1 - t0
            if rounding is None:  # judged here: both validators in one kernel call, in rounding_s
                rounding = work._judged(curve, traj).rounding
                exact = curve.exact
                t2 = clock()
                rounding_s += t2 - t1
                t1 = t2
            if metrics is None:
                metrics = work._measured(curve, traj)
                metrics_s += clock() - t1
        rec = new(ApproachRecord)  # a frozen dataclass's __init__ costs a microsecond
        # VERDICT_KEYS' order: rounding, exact; with, without
        put(rec, "__dict__", {"trajectory": traj, "metrics": metrics, "verdicts": {
            _RW: rounding[0], _RN: rounding[1], _EW: exact[0], _EN: exact[1]}})
        records.append(rec)
    timing["smooth_s"] += smooth
    timing["rounding_s"] += rounding_s
    timing["exact_s"] += exact_s
    timing["metrics_s"] += metrics_s
    return records


_RW, _RN, _EW, _EN = VERDICT_KEYS
#: The phases of a run's timing after the search.
AFTER_PHASES = ("smooth_s", "rounding_s", "exact_s", "metrics_s")
_ALL_FIXED = frozenset(PLAIN_APPROACHES)


def _warm_work() -> tuple[Environment, np.ndarray, PathWork]:
    """The tiny open map, path and :class:`PathWork` the warm-ups run on (argument types of a real run's)."""
    env = Environment(np.zeros((4, 4), dtype=np.int16), buffer=0)
    path = np.array([[0, 0], [3, 0], [3, 3]], dtype=np.int64)
    return env, path, PathWork(env, path, ExactValidator(env))


def warm_approaches() -> None:
    """Compile (or load from numba's cache) every kernel that smoothing, validation and metrics call.

    Each of :func:`warm_steps` (the kernels one at a time, which an adaptive approach's
    iterations and a path the fixed curves' one call does not take need), then
    :func:`make_run`'s own calls after the search (:func:`_approaches`, every default
    approach), on a tiny open map: the arguments have the types of a real run's, so the
    code numba caches here is the code a real run loads. ``tools.compile_note`` runs this
    before a first plan, once :func:`warm_steps` have been shared out between two processes;
    a campaign's worker before its first run (:func:`planners.campaign_items.compute_item`).
    Once a process has run it, it returns at once.
    """
    if _warmed:
        return
    for _module, _name, step in warm_steps():
        step()
    env, path, work = _warm_work()
    _approaches(work, DEFAULT_SMOOTHINGS, dict.fromkeys(AFTER_PHASES, 0.0))
    _warmed.append(True)


_warmed: list[bool] = []  # [True] once warm_approaches has run in this process


def warm_steps() -> list[tuple[str, str, Any]]:
    """The kernels :func:`warm_approaches` compiles, in steps: ``(module, function, step)``.

    Calling ``step()`` compiles (or loads) that function and those it needs first (every
    step needs the construction; the validators need the samples), through the calls
    :func:`_approaches` makes, on :func:`_warm_work`'s map, so the argument types are a real
    run's. The exact validator's three largest parts are steps of their own, called with
    the arrays ``_judge_kernel`` passes them (the same types, so the same compiled code).

    The order is the one in which ``tools.compile_note``'s child takes them while its
    parent compiles the search: the large steps first, then the small ones, so that the
    parent, once done, takes what is left from the end in small pieces. The judge kernel
    (:func:`planners.validate._judge_kernel`: sampling, both validators' classes, contacts
    and clearance) compiles once its parts are cached, and the fixed approaches' kernel
    (:func:`planners.pathwork._fixed_kernel`, which calls the construction, the judge and the
    metrics) last.
    """
    from .bezier import _NO_FRACTIONS, _NO_PIECES, _sample_kernel
    from .validate import (_BITS_N, _BITS_S, _NO_JUDGED, _RINGS, CONTACT_TOLERANCE, _clearance_of, _contact_kernel,
                           _rounding_failures, _sample_classes)

    env, path, work = _warm_work()

    def traj() -> Trajectory:
        return _smooth(work, "bezier4", None)

    def classes() -> Any:
        t = traj()
        fl, idx, k0, k1, kd = _sample_kernel(t._ctrl, t._deg, t._power, 0, 0, 0,  # type: ignore[attr-defined]
                                             _NO_FRACTIONS, _NO_PIECES)
        return _sample_classes(fl, t._ctrl.shape[0], idx.shape[0], env.classes,  # type: ignore[attr-defined]
                               k0, k1, _NO_JUDGED[3], kd)

    def failures() -> Any:  # an adaptive rounding driver's check (PathWork.failing_pieces)
        t = traj()
        return _rounding_failures(t._ctrl, t._deg, t._power, env.classes, True, True)  # type: ignore[attr-defined]

    return [
        ("planners.bezier", "_construct_kernel", traj),
        ("planners.metrics", "_metrics_kernel", lambda: work.metrics(traj())),
        ("planners.validate", "_clearance_of",
         lambda: _clearance_of(traj()._power, env.classes, _BITS_S, 0, 1, np.inf, _RINGS[1])),
        ("planners.validate", "_contact_kernel",
         lambda: _contact_kernel(traj()._power, env.classes, _BITS_S, _BITS_N, 0, 0, CONTACT_TOLERANCE)),
        ("planners.bezier", "_sample_kernel", lambda: traj().sample()),
        ("planners.validate", "_rounding_failures", failures),
        ("planners.validate", "_sample_classes", classes),
        ("planners.validate", "_judge_kernel", lambda: work.rounding(traj())),
        ("planners.pathwork", "_fixed_kernel", lambda: PathWork(env, path).fixed_all(dict.fromkeys(AFTER_PHASES, 0.0))),
    ]


def unplannable_run(env: Environment, *, algorithm: str, weights, risk: str, run_id: str,
                    config: dict[str, Any]) -> Run:
    """The record of an environment that offers no start/goal pair: no search, no path.

    Start and goal are ``(-1, -1)``; ``config["unplannable"]`` says why. Campaigns archive
    it so that such environments are counted with the ones without a path.
    """
    w = check_weights(weights)
    none = (-1, -1)
    res = SearchResult(found=False, path=np.zeros((0, 2), dtype=np.int64), length=0.0, cost=float("inf"),
                       risk_integral=0.0, expanded=0, los_checks=0, runtime_s=0.0, algorithm=algorithm,
                       weights=w, risk=risk, start=none, goal=none, trace=None)
    return Run(run_id=run_id, env=env, start=none, goal=none, algorithm=algorithm, weights=w, risk=risk,
               search=res, approaches=(), versions=package_versions(), config=dict(config), timing={})
