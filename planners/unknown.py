"""Flying into unknown terrain: the freespace assumption, sensing, and the fly-replan loop.

The drone starts knowing nothing (or a seeded fraction of the map); unseen cells are
assumed open ground. After every move it senses every cell whose centre lies within
Euclidean distance ``sensor_radius`` of its position and learns their true elevations;
the known map's classes, risk and buffer are derived from the known elevations alone
(the buffer from the blocked cells known so far), exactly as :class:`Environment`
derives them. It follows its current plan in moves of at most one cell length and
replans whenever sensing made a cell impassable that the known map had as passable
(the freespace protocol of D* Lite and Incremental Phi*); every algorithm gets that
same trigger. It stops at the goal, when its knowledge proves the goal unreachable,
or after ``max_moves`` moves. docs/unknown.md has the protocol and the guarantees.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from . import search_kernel as _k
from .cost import DEFAULT_WEIGHTS, check_risk, check_weights, path_length
from .errors import PlanningError
from .grid import Environment, as_rng
from .incremental_phi_star import IncrementalPhiStar
from .incremental_phi_star import warmup as _warmup_incremental
from .search import ALGORITHMS, _check_cell, _workspace, warmup
from .trace import SearchTrace

__all__ = ["INCREMENTAL", "FLIGHT_ALGORITHMS", "STOPS", "KnownMap", "Replan", "Flight", "fly",
           "min_sensor_radius", "knowledge_at_replans", "sensor_disc", "sensor_window", "check_flight_algorithm"]

INCREMENTAL = "incremental_phi_star"
#: Every algorithm :func:`fly` takes: Incremental Phi*, and every planner repeated from scratch.
FLIGHT_ALGORITHMS = (INCREMENTAL, *ALGORITHMS)
#: Why a flight ended.
STOPS = ("goal", "unreachable", "move_limit")


def min_sensor_radius(buffer: int) -> float:
    """The smallest sensor radius that senses, before a move, every cell the move can touch.

    A move of length <= 1 from ``p`` touches only cells whose centre is within
    Chebyshev 1/2 of the move, and such a cell is buffer only through a blocked cell
    within Chebyshev ``buffer`` of it: all lie within ``1 + √2·(buffer + 1/2)`` of ``p``.
    With at least this radius every flown segment is free on the true map.
    """
    return 1.0 + math.sqrt(2.0) * (int(buffer) + 0.5)


def check_flight_algorithm(algorithm) -> str:
    if algorithm not in FLIGHT_ALGORITHMS:
        raise PlanningError(f"algorithm: unknown {algorithm!r}; known: {', '.join(FLIGHT_ALGORITHMS)}", argument="algorithm")
    return algorithm


class KnownMap:
    """What the drone knows: the true elevation of sensed cells, open ground elsewhere.

    ``passable`` (uint8, read-only to the planners) and ``risk`` are kept equal to those
    of ``Environment(known_elevation, altitude, buffer)``, updated cell by cell.
    """

    def __init__(self, env: Environment, initial: np.ndarray | None = None) -> None:
        self.env = env
        h, w = env.shape
        self.known = np.zeros((h, w), dtype=bool)
        self.elevation = np.zeros((h, w), dtype=np.int16)
        self._passable = np.ones((h, w), dtype=np.uint8)
        self._risk = np.zeros((h, w))
        self.passable = self._passable.view()
        self.passable.setflags(write=False)  # the kernels are compiled for read-only arrays
        self.risk = self._risk.view()
        self.risk.setflags(write=False)
        if initial is not None:
            self.learn(initial)

    def learn(self, mask: np.ndarray) -> np.ndarray:
        """Learn the cells of ``mask``; returns the cells (m×2 ``(x, y)``) that became impassable."""
        ys, xs = np.nonzero(mask & ~self.known)
        return self._learn(ys, xs)

    def sense(self, position: np.ndarray, radius: float) -> np.ndarray:
        """Learn every cell within ``radius`` of ``position``; returns the cells that became impassable."""
        (y0, x0), disc = sensor_window(self.env.shape, position, radius)
        ys, xs = np.nonzero(disc & ~self.known[y0:y0 + disc.shape[0], x0:x0 + disc.shape[1]])
        return self._learn(ys + y0, xs + x0)

    def _learn(self, ys: np.ndarray, xs: np.ndarray) -> np.ndarray:
        if not len(ys):
            return np.zeros((0, 2), dtype=np.int64)
        env = self.env
        self.known[ys, xs] = True
        self.elevation[ys, xs] = env.elevation[ys, xs]
        self._risk[ys, xs] = env.risk[ys, xs]
        hit = env.elevation[ys, xs] >= env.altitude
        b = env.buffer
        h, w = env.shape
        changed = []
        for x, y in zip(xs[hit].tolist(), ys[hit].tolist()):
            y0, y1, x0, x1 = max(y - b, 0), min(y + b + 1, h), max(x - b, 0), min(x + b + 1, w)
            win = self._passable[y0:y1, x0:x1]
            if win.any():
                cy, cx = np.nonzero(win)
                changed.extend(zip((cx + x0).tolist(), (cy + y0).tolist()))
                win[:] = 0
        return np.array(changed, dtype=np.int64).reshape(-1, 2)

    def environment(self) -> Environment:
        """The known map as an :class:`Environment` (for display and from-scratch comparisons)."""
        e = self.env
        return Environment(self.elevation.copy(), altitude=e.altitude, buffer=e.buffer,
                           source={"kind": "known", "of": e.source})


def sensor_window(shape: tuple[int, int], position: np.ndarray, radius: float) -> tuple[tuple[int, int], np.ndarray]:
    """``((y0, x0), disc)``: the cells whose centre lies within Euclidean ``radius`` of ``position``,
    as a mask over the map window whose corner cell is ``(x0, y0)``."""
    h, w = shape
    px, py = float(position[0]), float(position[1])
    x0, x1 = max(int(math.floor(px - radius)), 0), min(int(math.ceil(px + radius)), w - 1)
    y0, y1 = max(int(math.floor(py - radius)), 0), min(int(math.ceil(py + radius)), h - 1)
    ys, xs = np.mgrid[y0:max(y1, y0 - 1) + 1, x0:max(x1, x0 - 1) + 1]
    return (y0, x0), (xs - px) ** 2 + (ys - py) ** 2 <= radius * radius


def sensor_disc(shape: tuple[int, int], position: np.ndarray, radius: float) -> np.ndarray:
    """Mask of the cells whose centre lies within Euclidean ``radius`` of ``position``."""
    (y0, x0), disc = sensor_window(shape, position, radius)
    mask = np.zeros(shape, dtype=bool)
    mask[y0:y0 + disc.shape[0], x0:x0 + disc.shape[1]] = disc
    return mask


@dataclass(frozen=True, eq=False)
class Replan:
    """One search of a flight (the first plan is replan 0).

    ``tick``: the move after which it ran (0: before the first move); ``start``: the
    cell planned from; ``path``: k×2 int64 cells from ``start`` to the goal (empty when
    not found); ``changed``: the cells that became impassable since the previous
    search (m×2 int64, ``(x, y)``; for replan 0 those known before it);
    ``invalidated``: cells Incremental Phi* cleared (0 for searches from scratch);
    ``runtime_s``: the search's wall-clock time (the only non-deterministic field).
    """

    tick: int
    start: tuple[int, int]
    found: bool
    path: np.ndarray
    length: float
    expanded: int
    los_checks: int
    invalidated: int
    runtime_s: float
    changed: np.ndarray
    trace: SearchTrace | None = None

    def same_outcome(self, other: "Replan") -> bool:
        """Equal in everything but the wall-clock runtime."""
        return (
            (self.tick, self.start, self.found, self.length, self.expanded, self.los_checks, self.invalidated)
            == (other.tick, other.start, other.found, other.length, other.expanded, other.los_checks, other.invalidated)
            and np.array_equal(self.path, other.path)
            and np.array_equal(self.changed, other.changed)
            and ((self.trace is None and other.trace is None)
                 or (self.trace is not None and other.trace is not None and self.trace == other.trace))
        )


@dataclass(frozen=True, eq=False)
class Flight:
    """What :func:`fly` returns.

    Attributes
    ----------
    reached : whether the drone arrived at the goal.
    stop : why it stopped, one of :data:`STOPS`.
    flown_path : k×2 float64, the drone's position after each move (row 0: the start),
        in cells; consecutive rows are at most 1 apart.
    flown_length : Euclidean length of ``flown_path``.
    replans : number of searches after the first plan (``len(searches) - 1``).
    searches : every :class:`Replan`, the first plan included.
    planning_s : total search time (the sum of ``searches[i].runtime_s``).
    initial_known : bool mask of the cells known before the first sensing.
    algorithm, sensor_radius, weights, risk, start, goal, max_moves : the arguments.
    """

    reached: bool
    stop: str
    flown_path: np.ndarray
    flown_length: float
    searches: tuple[Replan, ...]
    planning_s: float
    initial_known: np.ndarray
    algorithm: str
    sensor_radius: float
    weights: tuple[float, float, float]
    risk: str
    start: tuple[int, int]
    goal: tuple[int, int]
    max_moves: int

    @property
    def replans(self) -> int:
        return max(len(self.searches) - 1, 0)

    @property
    def expanded(self) -> np.ndarray:
        """Expansions of each search (int64)."""
        return np.array([r.expanded for r in self.searches], dtype=np.int64)

    @property
    def runtimes_s(self) -> np.ndarray:
        """Wall-clock seconds of each search (float64)."""
        return np.array([r.runtime_s for r in self.searches], dtype=np.float64)

    def same_outcome(self, other: "Flight") -> bool:
        """Equal in everything but the wall-clock runtimes."""
        return (
            (self.reached, self.stop, self.flown_length, self.algorithm, self.sensor_radius, self.weights,
             self.risk, self.start, self.goal, self.max_moves)
            == (other.reached, other.stop, other.flown_length, other.algorithm, other.sensor_radius, other.weights,
                other.risk, other.start, other.goal, other.max_moves)
            and np.array_equal(self.flown_path, other.flown_path)
            and np.array_equal(self.initial_known, other.initial_known)
            and len(self.searches) == len(other.searches)
            and all(a.same_outcome(b) for a, b in zip(self.searches, other.searches))
        )

    def summary(self) -> dict:
        """A JSON-ready summary."""
        return {
            "reached": self.reached,
            "stop": self.stop,
            "algorithm": self.algorithm,
            "start": list(self.start),
            "goal": list(self.goal),
            "sensor_radius": self.sensor_radius,
            "replans": self.replans,
            "planning_s": self.planning_s,
            "flown_length": self.flown_length,
            "moves": int(len(self.flown_path) - 1),
            "expanded": self.expanded.tolist(),
            "runtimes_s": self.runtimes_s.tolist(),
            "flown_path": self.flown_path.tolist(),
        }


class _ScratchPlanner:
    """A registered planner repeated from scratch on the known map (the baselines)."""

    def __init__(self, algorithm: str, weights, risk: str, goal: tuple[int, int]) -> None:
        self.code = ALGORITHMS[algorithm].code
        self.weights = weights
        self.risk_mode = _k.NODE_RISK if risk == "node" else _k.SEGMENT_RISK
        self.goal = goal

    def plan(self, known: KnownMap, start, changed, trace: bool):
        kg, kh, ke = self.weights
        ws = _workspace(known.passable.size)
        t0 = time.perf_counter()
        found, path, _g, expanded, los, _guard, ibuf, fbuf, n_ev = _k.search(
            known.passable, known.risk, start[0], start[1], self.goal[0], self.goal[1], kg, kh, ke,
            self.risk_mode, self.code, trace, *ws)
        dt = time.perf_counter() - t0
        return bool(found), np.ascontiguousarray(path, dtype=np.int64), int(expanded), int(los), 0, dt, ibuf, fbuf, n_ev


class _IncrementalPlanner:
    def __init__(self, shape, weights, goal) -> None:
        self.ips = IncrementalPhiStar(shape, goal, weights)

    def plan(self, known: KnownMap, start, changed, trace: bool):
        t0 = time.perf_counter()
        found, path, _g, expanded, los, _guard, invalidated, _rej, ibuf, fbuf, n_ev = self.ips.plan(
            known.passable, known.risk, start, changed, trace=trace)
        dt = time.perf_counter() - t0
        return bool(found), np.ascontiguousarray(path, dtype=np.int64), int(expanded), int(los), int(invalidated), dt, ibuf, fbuf, n_ev


def initial_knowledge(env: Environment, known_fraction: float, seed) -> np.ndarray:
    """The cells known before the flight: each with probability ``known_fraction``, drawn from ``seed``."""
    try:
        frac = float(known_fraction)
    except (TypeError, ValueError):
        raise PlanningError(f"known_fraction: expected a fraction in [0, 1], got {known_fraction!r}", argument="known_fraction") from None
    if not 0.0 <= frac <= 1.0:
        raise PlanningError(f"known_fraction: expected a fraction in [0, 1], got {known_fraction!r}", argument="known_fraction")
    if frac == 0.0:
        return np.zeros(env.shape, dtype=bool)
    if seed is None:
        raise PlanningError("seed: a known_fraction above 0 draws the known cells and needs an explicit seed", argument="seed")
    return as_rng(seed).random(env.shape) < frac


def fly(
    env: Environment,
    start: tuple[int, int],
    goal: tuple[int, int],
    *,
    algorithm: str = INCREMENTAL,
    sensor_radius: float = 5.0,
    known_fraction: float = 0.0,
    seed: int | np.random.Generator | None = None,
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS,
    risk: str = "node",
    max_moves: int | None = None,
    trace: bool = False,
) -> Flight:
    """Fly from ``start`` to ``goal`` over ``env``, knowing only what the sensor has seen.

    Parameters
    ----------
    env : the true map; the drone learns it cell by cell.
    start, goal : ``(x, y)`` cells; ``start`` must be passable on the true map, ``goal``
        inside it (an impassable goal is learned, and ends the flight as unreachable).
    algorithm : ``incremental_phi_star`` or any registered planner (repeated from scratch).
    sensor_radius : in cells; at least :func:`min_sensor_radius` of the buffer.
    known_fraction, seed : each cell is known before the flight with this probability,
        drawn from ``seed`` (required when the fraction is above 0).
    weights, risk : the cost of Eq. 1, as for :func:`planners.plan`; Incremental Phi*
        supports the ``node`` risk model only.
    max_moves : stop after this many moves (default ``8·width·height``).
    trace : keep each search's columnar trace.

    Raises
    ------
    PlanningError : bad arguments (including a sensor radius too small to keep moves safe).
    """
    if not isinstance(env, Environment):
        raise PlanningError(f"env: expected a planners.Environment, got {type(env).__name__}", argument="env")
    algorithm = check_flight_algorithm(algorithm)
    kg, kh, ke = weights = check_weights(weights)
    risk = check_risk(risk)
    if algorithm == INCREMENTAL and risk != "node":
        raise PlanningError("risk: incremental_phi_star supports the node risk model only", argument="risk")
    try:
        r = float(sensor_radius)
    except (TypeError, ValueError):
        raise PlanningError(f"sensor_radius: expected a number, got {sensor_radius!r}", argument="sensor_radius") from None
    r_min = min_sensor_radius(env.buffer)
    if not math.isfinite(r) or r < r_min:
        raise PlanningError(f"sensor_radius: must be at least {r_min:.3f} cells with a {env.buffer}-cell buffer "
                            f"(so every cell a move can touch is sensed first), got {sensor_radius!r}", argument="sensor_radius")
    s = _check_cell(env, start, "start")
    try:
        gx, gy = (int(v) for v in goal)
        if (gx, gy) != tuple(goal):
            raise ValueError
    except (TypeError, ValueError):
        raise PlanningError(f"goal: expected an (x, y) pair of integers, got {goal!r}", argument="goal") from None
    if not env.inside(gx, gy):
        raise PlanningError(f"goal: cell ({gx}, {gy}) is outside the {env.width}x{env.height} map", argument="goal")
    t = (gx, gy)
    if max_moves is None:
        max_moves = 8 * env.width * env.height
    if isinstance(max_moves, bool) or not isinstance(max_moves, (int, np.integer)) or max_moves < 0:
        raise PlanningError(f"max_moves: expected a non-negative int, got {max_moves!r}", argument="max_moves")
    initial = initial_knowledge(env, known_fraction, seed)

    warmup("phi_star" if algorithm == INCREMENTAL else algorithm, risk)  # the scratch planner's search kernel
    if algorithm == INCREMENTAL:
        _warmup_incremental()
    known = KnownMap(env)
    pending = [known.learn(initial)]
    planner = (_IncrementalPlanner(env.shape, weights, t) if algorithm == INCREMENTAL
               else _ScratchPlanner(algorithm, weights, risk, t))
    pos = np.array(s, dtype=np.float64)
    flown = [pos.copy()]
    searches: list[Replan] = []
    plan_cells = np.zeros((0, 2), dtype=np.int64)  # the waypoints still ahead, the next first
    stop = "move_limit"
    first = True
    while True:
        pending.append(known.sense(pos, r))
        changed = np.concatenate(pending)
        pending = []
        if pos[0] == t[0] and pos[1] == t[1]:
            stop = "goal"
            break
        if first or len(changed):
            cell = (int(math.floor(pos[0] + 0.5)), int(math.floor(pos[1] + 0.5)))
            if not known.passable[t[1], t[0]]:
                searches.append(Replan(len(flown) - 1, cell, False, np.zeros((0, 2), dtype=np.int64), 0.0, 0, 0, 0,
                                       0.0, changed, None))
                stop = "unreachable"
                break
            found, path, expanded, los, inval, dt, ibuf, fbuf, n_ev = planner.plan(known, cell, changed, trace)
            searches.append(Replan(len(flown) - 1, cell, found, path, path_length(path) if found else 0.0,
                                   expanded, los, inval, dt, changed,
                                   SearchTrace.from_buffers(ibuf, fbuf, int(n_ev)) if trace else None))
            first = False
            if not found:
                stop = "unreachable"
                break
            # from a point between cells, the first move goes to the centre of the cell planned from
            plan_cells = path if (pos[0], pos[1]) != (float(cell[0]), float(cell[1])) else path[1:]
            seg_from = pos.copy()
            seg_i = 0
        if len(flown) - 1 >= max_moves:
            break
        nxt = plan_cells[0].astype(np.float64)
        n_steps = max(int(math.ceil(math.hypot(*(nxt - seg_from)))), 1)
        seg_i += 1
        pos = nxt.copy() if seg_i >= n_steps else seg_from + (nxt - seg_from) * (seg_i / n_steps)
        if seg_i >= n_steps:
            plan_cells = plan_cells[1:]
            seg_from = pos.copy()
            seg_i = 0
        flown.append(pos.copy())
    flown_path = np.array(flown, dtype=np.float64).reshape(-1, 2)
    d = np.diff(flown_path, axis=0)
    return Flight(
        reached=stop == "goal",
        stop=stop,
        flown_path=flown_path,
        flown_length=float(np.sum(np.hypot(d[:, 0], d[:, 1]))),
        searches=tuple(searches),
        planning_s=float(sum(x.runtime_s for x in searches)),
        initial_known=initial,
        algorithm=algorithm,
        sensor_radius=r,
        weights=(kg, kh, ke),
        risk=risk,
        start=s,
        goal=t,
        max_moves=int(max_moves),
    )


def knowledge_at_replans(env: Environment, flight: Flight) -> Iterator[tuple[Replan, KnownMap]]:
    """Each search of ``flight`` with the drone's knowledge when it ran (replayed from the flown path).

    The knowledge is a function of the true map, the initial mask, the sensor radius
    and the positions, so it is rebuilt, not stored.
    """
    known = KnownMap(env, flight.initial_known)
    tick = -1
    for rp in flight.searches:
        while tick < rp.tick:
            tick += 1
            known.sense(flight.flown_path[tick], flight.sensor_radius)
        yield rp, known
