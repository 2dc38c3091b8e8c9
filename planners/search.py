"""``plan()``: the one entry point to every planner, and the registry that names them."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from . import search_kernel as _k
from .cost import DEFAULT_WEIGHTS, _path_risk, check_risk, check_weights, path_length, path_risk
from .errors import PlanningError
from .grid import CLASS_NAMES, Environment, cell_inside
from .search_result import SearchResult
from .trace import SearchTrace

__all__ = ["Algorithm", "ALGORITHMS", "algorithm_names", "plan", "warmup"]


@dataclass(frozen=True)
class Algorithm:
    """A registered planner: its name, kernel code, whether it is any-angle, and a source."""

    name: str
    code: int
    any_angle: bool
    description: str


ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm("a_star", _k.A_STAR, False, "8-connected A*, no corner cutting (Hart, Nilsson, Raphael 1968)"),
        Algorithm("basic_theta_star", _k.BASIC_THETA, True, "Basic Theta*: line of sight at every update (Nash et al. 2007)"),
        Algorithm("lazy_theta_star", _k.LAZY_THETA, True, "Lazy Theta*: line of sight deferred to expansion (Nash, Koenig, Tovey 2010)"),
        Algorithm("phi_star", _k.PHI_STAR, True, "Phi*: Basic Theta* with propagated angle ranges (Nash, Koenig, Likhachev 2009)"),
    )
}


_warm_s: dict[tuple[str, str], float] = {}  # (algorithm, risk) -> the seconds its warm-up took
_local = threading.local()


def _workspace(n_cells: int) -> tuple:
    """This thread's search workspace for grids of ``n_cells`` (the last two sizes are kept)."""
    cache = getattr(_local, "workspaces", None)
    if cache is None:
        cache = _local.workspaces = {}
    ws = cache.pop(n_cells, None)
    if ws is None:
        ws = _k.new_workspace(n_cells)
    cache[n_cells] = ws  # most recent last
    while len(cache) > 2:
        cache.pop(next(iter(cache)))
    return ws


def warmup(algorithm: str = "phi_star", risk: str = "node") -> float:
    """Load (or compile) the search kernel of ``algorithm`` under ``risk`` once; returns the seconds it took (0 once warm).

    :func:`plan` calls it before timing its first search, so ``runtime_s`` never
    includes numba's cache load (~0.3 s) or a first compilation (~5 s of CPU, once per
    install). Each planner and risk model has a kernel of its own
    (:data:`planners.search_kernel.SEARCHES`): a process compiles or loads only those it runs.
    """
    key = (algorithm, risk)
    if key in _warm_s:
        return 0.0
    code = ALGORITHMS[algorithm].code
    mode = _k.NODE_RISK if risk == "node" else _k.SEGMENT_RISK
    t0 = time.perf_counter()
    one = np.ones((1, 1), dtype=np.uint8)
    zero = np.zeros((1, 1))
    one.setflags(write=False)  # Environment arrays are read-only: numba types them apart
    zero.setflags(write=False)
    for traced in (False, True):
        _k.search(one, zero, 0, 0, 0, 0, 1.0, 1.0, 0.0, mode, code, traced, *_k.new_workspace(1))
    two = np.zeros((2, 2), dtype=np.int64)  # plan()'s summaries of the path it returns, as it calls them
    path_length(two)
    _path_risk(zero, two)
    _warm_s[key] = time.perf_counter() - t0
    return _warm_s[key]


def algorithm_names() -> list[str]:
    """The registered algorithm names, in registry order."""
    return list(ALGORITHMS)


def _check_cell(env: Environment, cell, what: str) -> tuple[int, int]:
    x, y = cell_inside(cell, env.width, env.height, what)
    if not env.passable[y, x]:
        raise PlanningError(f"{what}: cell ({x}, {y}) is {CLASS_NAMES[env.classes[y, x]]}, not passable")
    return x, y


def plan(
    env: Environment,
    start: tuple[int, int],
    goal: tuple[int, int],
    *,
    algorithm: str = "phi_star",
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS,
    risk: str = "node",
    trace: bool = False,
) -> SearchResult:
    """Find a path from ``start`` to ``goal`` with the named planner and the cost of Eq. 1.

    Parameters
    ----------
    env : the environment; blocked and buffer cells are impassable.
    start, goal : ``(x, y)`` cells; must be inside the map and passable.
    algorithm : one of :data:`ALGORITHMS` (``a_star``, ``basic_theta_star``,
        ``lazy_theta_star``, ``phi_star``).
    weights : ``(kg, kh, ke)`` of ``f = kg·G + kh·H + ke·E`` (paper §2.3), non-negative.
    risk : ``"node"`` (the paper) or ``"segment"`` (risk integrated along segments);
        see :mod:`planners.cost`.
    trace : also return the columnar :class:`~planners.trace.SearchTrace`.

    Returns
    -------
    SearchResult. An unreachable goal gives ``found=False`` and an empty path.

    Raises
    ------
    PlanningError : bad start/goal, weights, risk model or algorithm name.

    Examples
    --------
    >>> env = Environment.from_ascii('''
    ... ....
    ... .##.
    ... ....''')
    >>> r = plan(env, (0, 1), (3, 1), algorithm="basic_theta_star", weights=(1, 1, 0))
    >>> r.found, r.path.tolist()
    (True, [[0, 1], [0, 0], [3, 0], [3, 1]])
    """
    if not isinstance(env, Environment):
        raise PlanningError(f"env: expected a planners.Environment, got {type(env).__name__}")
    algo = ALGORITHMS.get(algorithm) if isinstance(algorithm, str) else None
    if algo is None:
        raise PlanningError(f"algorithm: unknown {algorithm!r}; known: {', '.join(ALGORITHMS)}")
    kg, kh, ke = check_weights(weights)
    risk = check_risk(risk)
    s = _check_cell(env, start, "start")
    t = _check_cell(env, goal, "goal")
    passable = env.passable.view(np.uint8)
    warmup(algo.name, risk)
    t0 = time.perf_counter()
    found, path, g_goal, expanded, los_checks, guard_rejects, ibuf, fbuf, n_ev = _k.search(
        passable, env.risk, s[0], s[1], t[0], t[1], kg, kh, ke,
        _k.NODE_RISK if risk == "node" else _k.SEGMENT_RISK, algo.code, bool(trace),
        *_workspace(passable.size),
    )
    runtime = time.perf_counter() - t0
    path = np.ascontiguousarray(path, dtype=np.int64)
    if found:
        length = path_length(path)
        cost = float(g_goal) + (ke * float(env.risk[t[1], t[0]]) if risk == "node" else 0.0)
        risk_int = path_risk(env, path)
    else:
        length, cost, risk_int = 0.0, float("inf"), 0.0
    return SearchResult(
        found=bool(found),
        path=path,
        length=length,
        cost=cost,
        risk_integral=risk_int,
        expanded=int(expanded),
        los_checks=int(los_checks),
        runtime_s=runtime,
        algorithm=algo.name,
        weights=(kg, kh, ke),
        risk=risk,
        start=s,
        goal=t,
        trace=SearchTrace.from_buffers(ibuf, fbuf, int(n_ev)) if trace else None,
        guard_rejects=int(guard_rejects),
    )
