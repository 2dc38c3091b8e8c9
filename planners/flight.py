"""Time-optimal speed profiles along a smoothed trajectory under speed and acceleration limits.

The paper's case for smoothing is flight (§1: a fast UAV "does not have the possibility
to turn at an acute angle"; a smooth trajectory is "created by parametrizing the time of
the curve"). :func:`time_parametrize` turns a geometric :class:`~planners.bezier.Trajectory`
into a :class:`TimedTrajectory`: the fastest motion along the curve, from rest to rest,
with ``|v| <= v_max`` and total acceleration ``sqrt(a_t² + (v² κ)²) <= a_max``.

Method (after Bobrow, Dubowsky & Gibson, *Time-optimal control of robotic manipulators
along specified paths*, IJRR 1985, and Pham & Pham, *A new approach to time-optimal path
parameterization based on reachability analysis* (TOPP-RA), IEEE T-RO 2018): the path
is cut into arc-length intervals ``[s_k, s_{k+1}]`` (equal parameter steps of each piece,
at most ``step`` metres long); the state is ``u = v²``; each interval has one constant
tangential acceleration ``a_k = (u_{k+1} - u_k) / (2 Δs_k)``, so ``u`` is linear in ``s``
on it. A forward pass (the largest ``u_{k+1}`` reachable from ``u_k``) and a backward
pass (the largest ``u_k`` that can still brake to ``u_{k+1}``) give the greatest
profile below every constraint — TOPP-RA's controllable/reachable sets, which for this
one-dimensional constraint are intervals ``[0, u]`` solved in closed form.

Guarantee (every point of the curve, not only the grid): on interval ``k`` the motion
is ``s̈ = a_k``, so the acceleration is ``a_k T + ṡ² κ N`` and its norm squared is
``a_k² + u(s)² κ(s)²``. ``u`` is linear on the interval, hence ``u(s) <= max(u_k, u_{k+1})``,
and ``κ(s) <= κ̄_k``, a certified bound: a quadratic piece ``P(t) = A + B t + C t²`` has
``κ(t) = 2|B×C| / |B + 2Ct|³``, whose maximum on a parameter sub-interval is at the point
nearest ``t* = -B·C / (2 C·C)`` (``|B + 2Ct|²`` is a convex quadratic), evaluated in closed
form. Each interval imposes ``a_k² + (max(u_k, u_{k+1}) κ̄_k)² <= a_max²`` and every node
``u_k <= v_max²``, so both limits hold everywhere (``v²`` linear between nodes). The
limits are tightened by a relative 1e-9 so that floating-point rounding cannot cross
them. A joint of two pieces is a node whose two intervals carry the two pieces' bounds,
so the G1-only joints of bezier2/bezier4 (curvature jumps) respect both sides; a joint
where the tangent turns (G0) and a cusp inside a piece are forced stops (``u = 0``).

Units are SI. Cell ``(x, y)`` of the grid is the point ``(x · cell_size, y · cell_size)``
metres (the origin is the centre of cell (0, 0)); time in seconds.

Energy proxy (docs/flight.md): ``E = ∫ |a|² dt`` in m²/s³, split into a tangential
part ``∫ a_t² dt`` (speeding up and braking) and a turning part ``∫ (v² κ)² dt =
∫ v² ψ̇² dt`` (ψ the heading) that charges heading change, as the paper argues (§1: energy
is "also consumed during the change in direction (heading)"). Each interval is
integrated exactly for ``a_t`` and by the midpoint rule for the turning part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from .arrays import readonly
from .bezier import Trajectory, _arc_lengths
from .errors import PlanningError

__all__ = ["FlightLimits", "TimedTrajectory", "time_parametrize", "run_flights", "chosen_approach", "DEFAULT_STEP_CELLS"]

#: Longest arc-length interval of the profile grid, in cells (0.1 m on 1 m cells).
DEFAULT_STEP_CELLS = 0.1
# Relative tightening of the limits so that rounding in the closed-form passes never crosses them.
_MARGIN = 1e-9
# A tangent turning by more than this at a joint (radians) is a corner: the drone stops there.
_CORNER_RAD = 1e-6


def _positive(value: Any, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PlanningError(f"{what}: expected a positive number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(v) or v <= 0.0:
        raise PlanningError(f"{what}: expected a positive finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class FlightLimits:
    """The flight limits a profile obeys: speed ``v_max`` (m/s), acceleration ``a_max`` (m/s²), cell size (m)."""

    v_max: float
    a_max: float
    cell_size: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "v_max", _positive(self.v_max, "v_max"))
        object.__setattr__(self, "a_max", _positive(self.a_max, "a_max"))
        object.__setattr__(self, "cell_size", _positive(self.cell_size, "cell_size"))

    def to_dict(self) -> dict[str, float]:
        return {"v_max": self.v_max, "a_max": self.a_max, "cell_size": self.cell_size}


@dataclass(frozen=True, eq=False)
class TimedTrajectory:
    """A trajectory with its time-optimal speed profile (see the module docstring).

    Arrays are per profile node, in order along the curve: ``t`` (s), ``s`` (arc length, m),
    ``x, y`` (m), ``vx, vy`` (m/s), ``ax, ay`` (m/s²), and ``piece``/``param`` locating the
    node on the trajectory. The tangential acceleration is constant between nodes; a node's
    ``ax, ay`` use the interval after it (the last node: the one before).
    """

    trajectory: Trajectory
    limits: FlightLimits
    t: np.ndarray
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    piece: np.ndarray
    param: np.ndarray
    energy: float
    energy_turning: float

    @property
    def duration(self) -> float:
        """Flight time in seconds, rest to rest."""
        return float(self.t[-1])

    @property
    def length(self) -> float:
        """Arc length in metres."""
        return float(self.s[-1])

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.vx, self.vy)

    @property
    def acceleration(self) -> np.ndarray:
        return np.hypot(self.ax, self.ay)

    @property
    def peak_speed(self) -> float:
        return float(self.speed.max())

    @property
    def peak_acceleration(self) -> float:
        return float(self.acceleration.max())

    def columns(self) -> dict[str, np.ndarray]:
        """The sampled state, in the export's column order ``t,x,y,vx,vy,ax,ay``."""
        return {"t": self.t, "x": self.x, "y": self.y, "vx": self.vx, "vy": self.vy, "ax": self.ax, "ay": self.ay}

    def summary(self) -> dict[str, float]:
        """JSON-ready figures: duration, peaks, length and energy proxy, with the limits."""
        return {
            "duration_s": self.duration,
            "length_m": self.length,
            "peak_speed": self.peak_speed,
            "peak_acceleration": self.peak_acceleration,
            "energy": self.energy,
            "energy_turning": self.energy_turning,
            **self.limits.to_dict(),
        }


# ------------------------------------------------------------------------ the profile grid
def _sub_power(power: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Power coefficients of each piece restricted to ``[t0, t1]`` and reparametrised on [0, 1]."""
    A, B, C = power[:, 0], power[:, 1], power[:, 2]
    h = (t1 - t0)[:, None]
    a0 = t0[:, None]
    out = np.empty_like(power)
    out[:, 0] = A + B * a0 + C * a0 * a0
    out[:, 1] = (B + 2.0 * C * a0) * h
    out[:, 2] = C * h * h
    return out


def _curvature_bound(power: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """The maximum curvature of each piece on ``[t0, t1]``, in closed form (module docstring)."""
    B, C = power[:, 1], power[:, 2]
    cross = np.abs(B[:, 0] * C[:, 1] - B[:, 1] * C[:, 0])
    cc = np.sum(C * C, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tstar = np.where(cc > 0.0, -np.sum(B * C, axis=1) / (2.0 * np.where(cc > 0.0, cc, 1.0)), t0)
    tn = np.clip(tstar, t0, t1)
    d = B + 2.0 * C * tn[:, None]
    speed = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(cross > 0.0, 2.0 * cross / speed**3, 0.0)
    return k * (1.0 + _MARGIN)


def _grid(traj: Trajectory, power: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Profile nodes as (piece, parameter, forced stop) arrays, joints and ends included once."""
    lengths = _arc_lengths(power, traj.degrees)
    pieces, params, stops = [], [], []
    prev_tangent = None
    for i in range(traj.n_pieces):
        if not lengths[i] > 0.0:
            continue  # a point piece adds no motion
        B, C = power[i, 1], power[i, 2]
        breaks = [0.0, 1.0]
        cc = float(C @ C)
        if cc > 0.0:  # a cusp (speed zero inside the piece): the curve folds back, the drone stops
            ts = -float(B @ C) / (2.0 * cc)
            if 0.0 < ts < 1.0 and np.hypot(*(B + 2.0 * C * ts)) <= 1e-12 * max(np.hypot(*B), np.hypot(*C)):
                breaks = [0.0, ts, 1.0]
        tt = []
        for a, b in zip(breaks[:-1], breaks[1:]):
            # at least two intervals between forced stops, so a stop-to-stop stretch can accelerate and brake
            n = max(2, int(math.ceil(lengths[i] * (b - a) / step - 1e-9)))
            tt.append(np.linspace(a, b, n + 1)[:-1])
        tt.append(np.array([1.0]))
        t = np.concatenate(tt)
        stop = np.zeros(len(t), dtype=bool)
        if len(breaks) == 3:
            stop[np.searchsorted(t, breaks[1])] = True
        start_tangent = _tangent(B, C, 0.0, forward=True)
        if prev_tangent is None:
            keep = slice(0, None)
        else:  # the joint node is the previous piece's last one; a turn of the tangent there is a corner
            keep = slice(1, None)
            cosang = float(np.clip(prev_tangent @ start_tangent, -1.0, 1.0))
            if math.acos(cosang) > _CORNER_RAD:
                stops[-1][-1] = True
        pieces.append(np.full(len(t), i)[keep])
        params.append(t[keep])
        stops.append(stop[keep])
        prev_tangent = _tangent(B, C, 1.0, forward=False)
    if not pieces:
        return np.array([0, 0]), np.array([0.0, 1.0]), np.array([True, True])
    piece = np.concatenate(pieces).astype(np.int64)
    param = np.concatenate(params)
    stop = np.concatenate(stops)
    stop[0] = stop[-1] = True  # rest to rest
    return piece, param, stop


def _tangent(B: np.ndarray, C: np.ndarray, t: float, *, forward: bool) -> np.ndarray:
    """Unit tangent at parameter ``t`` (at a zero of the speed: the direction the curve leaves/arrives in)."""
    d = B + 2.0 * C * t
    n = math.hypot(d[0], d[1])
    if n <= 1e-12 * max(math.hypot(*B), math.hypot(*C), 1e-300):
        d = C if forward else -C
        n = math.hypot(d[0], d[1])
    return d / n


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _reach(u: float, ds: float, kappa: float, a: float) -> float:
    """Largest ``u'`` with ``((u' - u) / (2 ds))² + (u' κ)² <= a²`` (reachable from ``u``; also braking to ``u``)."""
    if kappa > 0.0:
        u = min(u, a / kappa)
    if ds <= 0.0:  # no distance to change speed over
        return u
    alpha = 1.0 / (4.0 * ds * ds)
    k2 = kappa * kappa
    disc = a * a * (alpha + k2) - alpha * k2 * u * u
    if disc < 0.0:
        disc = 0.0
    return (alpha * u + math.sqrt(disc)) / (alpha + k2)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def _passes(ds: np.ndarray, kbar: np.ndarray, ulim: np.ndarray, a: float) -> np.ndarray:
    """The forward-backward passes on ``u = v²`` (module docstring); ``ulim`` caps each node."""
    n = ulim.shape[0]
    u = ulim.copy()
    for k in range(n - 1):
        r = _reach(u[k], ds[k], kbar[k], a)
        if r < u[k + 1]:
            u[k + 1] = r
    for k in range(n - 2, -1, -1):
        r = _reach(u[k + 1], ds[k], kbar[k], a)
        if r < u[k]:
            u[k] = r
    return u


def time_parametrize(traj: Trajectory, v_max: float, a_max: float, *, cell_size: float,
                     step: float | None = None) -> TimedTrajectory:
    """The time-optimal rest-to-rest speed profile of ``traj`` under speed and acceleration limits.

    Parameters
    ----------
    traj : a smoothed trajectory, in cells.
    v_max : speed limit, m/s (``|v| <= v_max`` everywhere).
    a_max : acceleration limit, m/s² (``sqrt(a_t² + (v² κ)²) <= a_max`` at every point of the curve).
    cell_size : metres per cell.
    step : longest arc-length interval of the profile grid, metres (default 0.1 cell).

    Returns
    -------
    TimedTrajectory : nodes ``t, s, x, y, vx, vy, ax, ay``, the duration, peaks and energy proxy.

    Raises
    ------
    PlanningError : a limit or the cell size is not a positive finite number, or ``traj`` is not a Trajectory.

    Examples
    --------
    >>> from planners.smoothing import smooth
    >>> tt = time_parametrize(smooth([(0, 0), (10, 0)], "bezier1"), 5.0, 2.0, cell_size=1.0)
    >>> round(tt.duration, 6)  # triangle: 2 * sqrt(L / a) with L = 10 m, a = 2 m/s²
    4.472136
    """
    if not isinstance(traj, Trajectory):
        raise PlanningError(f"trajectory: expected a planners.bezier.Trajectory, got {type(traj).__name__}")
    limits = FlightLimits(v_max, a_max, cell_size)
    cs = limits.cell_size
    step_m = DEFAULT_STEP_CELLS * cs if step is None else _positive(step, "step")
    power = traj.coefficients * cs
    piece, param, stop = _grid(traj, power, step_m)
    n = len(piece)
    pw = power[piece]
    # intervals between consecutive nodes: a joint's interval belongs to the later piece (t from 0)
    ip = piece[1:]
    t0 = np.where(piece[:-1] == ip, param[:-1], 0.0)
    t1 = param[1:]
    sub = _sub_power(power[ip], t0, t1)
    ds = _arc_lengths(sub, traj.degrees[ip])
    kbar = _curvature_bound(power[ip], t0, t1)
    a_eff = limits.a_max * (1.0 - _MARGIN)
    ulim = np.full(n, (limits.v_max * (1.0 - _MARGIN)) ** 2)
    with np.errstate(divide="ignore"):
        kcap = np.where(kbar > 0.0, a_eff / kbar, np.inf)
    ulim[:-1] = np.minimum(ulim[:-1], kcap)
    ulim[1:] = np.minimum(ulim[1:], kcap)
    ulim[stop] = 0.0
    if n >= 2 and ds.sum() > 0.0:
        u = _passes(np.ascontiguousarray(ds), np.ascontiguousarray(kbar), ulim, a_eff)
    else:
        u = np.zeros(n)
    u = np.maximum(u, 0.0)
    v = np.sqrt(u)
    vsum = v[:-1] + v[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(ds > 0.0, 2.0 * ds / vsum, 0.0)
    if not np.all(np.isfinite(dt)):  # pragma: no cover - excluded by the grid (two intervals between stops)
        raise PlanningError("trajectory: the profile has a stretch with no admissible speed")
    t = np.concatenate([[0.0], np.cumsum(dt)])
    s = np.concatenate([[0.0], np.cumsum(ds)])
    with np.errstate(divide="ignore", invalid="ignore"):
        at = np.where(ds > 0.0, (u[1:] - u[:-1]) / (2.0 * ds), 0.0)
    a_node = np.concatenate([at, at[-1:]]) if n >= 2 else np.zeros(n)
    # node geometry: a joint node is read on the later piece (start of its interval)
    npiece = np.concatenate([ip, piece[-1:]]) if n >= 2 else piece
    nparam = np.concatenate([t0, param[-1:]]) if n >= 2 else param
    B, C = power[npiece, 1], power[npiece, 2]
    d1 = B + 2.0 * C * nparam[:, None]
    d2 = 2.0 * C
    sp = np.hypot(d1[:, 0], d1[:, 1])
    moving = sp > 0.0
    T = np.zeros_like(d1)
    T[moving] = d1[moving] / sp[moving, None]
    normal = np.zeros_like(d1)
    d2t = np.sum(d2 * T, axis=1)
    normal[moving] = (d2[moving] - d2t[moving, None] * T[moving]) / (sp[moving, None] ** 2)
    pos = traj.evaluate(piece, param) * cs
    vel = v[:, None] * T
    acc = a_node[:, None] * T + u[:, None] * normal
    # energy proxy: a_t² exactly per interval, the turning part (v² κ)² by the midpoint rule
    if n >= 2:
        dm = sub[:, 1] + sub[:, 2] * 1.0  # derivative of the sub-piece at its mid parameter 0.5
        crossm = np.abs(sub[:, 1, 0] * sub[:, 2, 1] - sub[:, 1, 1] * sub[:, 2, 0])
        spm = np.hypot(dm[:, 0], dm[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            kmid = np.where(crossm > 0.0, 2.0 * crossm / spm**3, 0.0)
        umid = 0.5 * (u[:-1] + u[1:])
        e_turn = float(np.sum((umid * kmid) ** 2 * dt))
        e_tan = float(np.sum(at * at * dt))
    else:
        e_turn = e_tan = 0.0
    return TimedTrajectory(
        trajectory=traj, limits=limits, t=readonly(t), s=readonly(s), x=readonly(pos[:, 0]), y=readonly(pos[:, 1]),
        vx=readonly(vel[:, 0]), vy=readonly(vel[:, 1]), ax=readonly(acc[:, 0]), ay=readonly(acc[:, 1]),
        piece=readonly(piece), param=readonly(param), energy=e_tan + e_turn, energy_turning=e_turn,
    )


def run_flights(run: Any, limits: FlightLimits | dict[str, float] | None = None) -> dict[str, TimedTrajectory]:
    """Every approach of a :class:`~planners.run.Run` time-parametrised: ``{approach: TimedTrajectory}``.

    ``limits`` default to the run's ``config["flight"]`` (``{"v_max", "a_max", "cell_size"}``);
    a run without either has no flights (``{}``). The profile is a function of the
    trajectory and the limits alone, so archives store only the limits.
    """
    if limits is None:
        limits = run.config.get("flight")
        if limits is None:
            return {}
    if isinstance(limits, dict):
        limits = FlightLimits(**limits)
    return {rec.trajectory.label: time_parametrize(rec.trajectory, limits.v_max, limits.a_max,
                                                      cell_size=limits.cell_size)
            for rec in run.approaches}


def chosen_approach(run: Any, flights: dict[str, TimedTrajectory]) -> str | None:
    """The approach to fly: the fastest whose curve the exact validator passes with the safety buffer
    (the fastest of all when none passes); ``None`` without flights."""
    if not flights:
        return None
    ok = [rec.trajectory.label for rec in run.approaches if rec.verdicts[("exact", True)].ok]
    pool = [a for a in flights if a in ok] or list(flights)
    return min(pool, key=lambda a: (flights[a].duration, a))


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
