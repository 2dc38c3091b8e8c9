"""The modified cost of paper Eq. 1, ``f = kg·G + kh·H + ke·E``, and its two risk models.

``node`` (the paper as written, default): ``g(s) = kg·(Euclidean length from the start
along parents)`` and ``f(s) = g(s) + kh·H(s) + ke·E(s)`` with ``E(s)`` the risk of the
node's own cell. The objective of a found path — its ``cost`` — is ``f(goal) =
kg·length + ke·E(goal)``; parent choice minimises length, elevation steers only the
open-list order.

``segment``: every segment pays for the cells it flies over, ``c(a, b) = kg·|ab| +
ke·∫_a^b risk ds`` (length inside each cell × that cell's risk), accumulated into
``g``; ``f(s) = g(s) + kh·H(s)`` and ``cost = g(goal)``. A line-of-sight shortcut thus
pays for the risky cells it crosses, and can cost more than the path it cuts (the
planners weigh the two: see :mod:`planners.search_kernel`).

``H`` is the Euclidean distance to the goal. Cell risk (docs/design.md): 0 free,
``e/altitude`` safe, ``1 + e/altitude`` risky.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .errors import PlanningError

__all__ = ["RISK_MODELS", "DEFAULT_WEIGHTS", "check_weights", "check_risk", "segment_risk", "path_cost", "path_length", "path_risk"]

RISK_MODELS = ("node", "segment")
DEFAULT_WEIGHTS = (0.6, 1.0, 1.8)


def check_weights(weights) -> tuple[float, float, float]:
    """``(kg, kh, ke)`` as floats; raises PlanningError unless three finite, non-negative numbers."""
    try:
        w = tuple(float(v) for v in weights)
    except (TypeError, ValueError):
        raise PlanningError(f"weights: expected three numbers (kg, kh, ke), got {weights!r}") from None
    if len(w) != 3:
        raise PlanningError(f"weights: expected three numbers (kg, kh, ke), got {len(w)}: {weights!r}")
    for name, v in zip(("kg", "kh", "ke"), w):
        if not math.isfinite(v) or v < 0:
            raise PlanningError(f"weights: {name} must be finite and non-negative, got {v!r}")
    if w[0] == 0 and w[1] == 0:
        raise PlanningError("weights: kg and kh cannot both be zero (the search would have no direction)")
    return w  # type: ignore[return-value]


def check_risk(risk) -> str:
    if risk not in RISK_MODELS:
        raise PlanningError(f"risk: unknown risk model {risk!r}; known: {', '.join(RISK_MODELS)}")
    return risk


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def segment_risk(risk: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> float:
    """∫ cell risk ds along the segment between centres (length inside each cell × its risk).

    Cell boundaries lie on half-integers; the segment crosses the ``j``-th vertical
    boundary at ``t = (j + 0.5)/|dx|`` and the ``j``-th horizontal one at ``(j + 0.5)/|dy|``.
    Merging the two sequences gives the pieces; each piece lies in the cell of its
    midpoint. Boundaries have measure zero, so corner passes need no special case.
    """
    dx = x1 - x0
    dy = y1 - y0
    adx = abs(dx)
    ady = abs(dy)
    length = math.sqrt(dx * dx + dy * dy)
    if length == 0.0:
        return 0.0
    total = 0.0
    t_prev = 0.0
    i = 0
    j = 0
    while True:
        tx = (i + 0.5) / adx if i < adx else 2.0
        ty = (j + 0.5) / ady if j < ady else 2.0
        t_next = tx if tx < ty else ty
        if t_next > 1.0:
            t_next = 1.0
        if t_next > t_prev:
            tm = 0.5 * (t_prev + t_next)
            cx = int(math.floor(x0 + tm * dx + 0.5))
            cy = int(math.floor(y0 + tm * dy + 0.5))
            total += (t_next - t_prev) * risk[cy, cx]
        if t_next >= 1.0:
            break
        if tx <= ty:
            i += 1
        if ty <= tx:
            j += 1
        t_prev = t_next
    return total * length


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _path_length(path) -> float:
    total = 0.0
    for k in range(1, path.shape[0]):
        total += math.sqrt(float((path[k, 0] - path[k - 1, 0]) ** 2 + (path[k, 1] - path[k - 1, 1]) ** 2))
    return total


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _path_risk(risk, path) -> float:
    total = 0.0
    for k in range(1, path.shape[0]):
        total += segment_risk(risk, path[k - 1, 0], path[k - 1, 1], path[k, 0], path[k, 1])
    return total


def path_length(path: np.ndarray) -> float:
    """Euclidean length of a k×2 waypoint array (summed in order, as the kernels do)."""
    return float(_path_length(np.ascontiguousarray(path)))


def path_risk(env, path: np.ndarray) -> float:
    """∫ cell risk ds along the whole path (the segments' integrals summed in order)."""
    return float(_path_risk(env.risk, np.ascontiguousarray(path)))


def path_cost(env, path: np.ndarray, weights=DEFAULT_WEIGHTS, risk: str = "node") -> float:
    """The objective of ``path`` under the cost model (see module docstring); inf for no path."""
    kg, kh, ke = check_weights(weights)
    check_risk(risk)
    if len(path) == 0:
        return math.inf
    if risk == "node":
        gx, gy = int(path[-1, 0]), int(path[-1, 1])
        return kg * path_length(path) + ke * float(env.risk[gy, gx])
    g = 0.0
    for a, b in zip(path[:-1], path[1:]):
        d = math.sqrt(float((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2))
        g += kg * d + ke * segment_risk(env.risk, int(a[0]), int(a[1]), int(b[0]), int(b[1]))
    return g


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
