"""Exact line of sight between cell centres under the closed-square rule.

A segment between two cell centres is free iff it meets no *closed* forbidden
square: touching a forbidden edge or corner blocks, and cells outside the map are
forbidden (docs/design.md, Geometry). The test walks the columns (or rows) the segment
spans and, in each, every cell whose closed square the segment's slab meets — a
supercover with corner touches included — in integer arithmetic, so nothing is
sampled and nothing is missed. :func:`cells_touched` is the same set computed
directly per column (doubled coordinates), kept as the readable reference. Bresenham, by contrast,
lets (0,0)→(5,2) pass a blocked (1,1).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import PlanningError

__all__ = ["los_kernel", "line_of_sight", "cells_touched"]


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _blocked(passable, major: int, minor: int, transposed: bool) -> bool:
    if transposed:
        return passable[major, minor] == 0
    return passable[minor, major] == 0


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _walk(passable, a0: int, b0: int, da: int, db: int, sb: int, transposed: bool) -> bool:
    """Supercover walk along the major axis ``a`` (``da >= db >= 0``; ``sb`` = ±1 the minor direction).

    Between major columns ``a0+k`` and ``a0+k+1`` the segment crosses the boundary at
    minor offset ``Y_k = db(2k+1)/(2da)``; the row holding it is ``floor(Y_k + 1/2) =
    (db(2k+1) + da) // (2da)``, kept incrementally as quotient and remainder (one
    division per segment, none per column). A zero remainder means the crossing lies
    on a cell corner, which touches the row below as well.
    """
    two_da = 2 * da
    num = db + da
    q = num // two_da
    rem = num - q * two_da
    left_row = 0
    left_tie = False
    for c in range(da + 1):
        if c < da:
            right_row = q
            right_tie = rem == 0
        else:
            right_row = db
            right_tie = False
        lo = left_row - 1 if left_tie else left_row
        for r in range(lo, right_row + 1):
            if _blocked(passable, a0 + c, b0 + sb * r, transposed):
                return False
        left_row = right_row
        left_tie = right_tie
        rem += 2 * db
        if rem >= two_da:
            rem -= two_da
            q += 1
    return True


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def los_kernel(passable: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> bool:
    """True iff the segment between centres (x0,y0)-(x1,y1) touches only passable cells.

    ``passable`` is a 2-D uint8/bool array indexed ``[y, x]``; cells outside it are
    forbidden. The segment stays within the bounding box of its end points, so only
    those need a bounds check.
    """
    h, w = passable.shape
    if x0 < 0 or x1 < 0 or y0 < 0 or y1 < 0 or x0 >= w or x1 >= w or y0 >= h or y1 >= h:
        return False
    dx = x1 - x0
    dy = y1 - y0
    # transposed is passed as the constant False or True: numba compiles _walk for each (one of the three
    # deliberate pairs of specialisations, docs/design.md), and the walk's inner test folds —
    # a run-time flag there costs the line-of-sight test ~10 % (measured).
    if abs(dx) >= abs(dy):
        if dx < 0:
            x0, y0, dx, dy = x1, y1, -dx, -dy
        if dx == 0:
            return passable[y0, x0] != 0
        return _walk(passable, x0, y0, dx, abs(dy), 1 if dy >= 0 else -1, False)
    if dy < 0:
        x0, y0, dx, dy = x1, y1, -dx, -dy
    return _walk(passable, y0, x0, dy, abs(dx), 1 if dx >= 0 else -1, True)


def cells_touched(a: tuple[int, int], b: tuple[int, int]) -> list[tuple[int, int]]:
    """Every cell whose closed square the segment between centres ``a`` and ``b`` meets.

    The same cell set that :func:`los_kernel` visits, computed differently — directly per
    column from the segment's extent in doubled coordinates, not incrementally — in
    plain Python, as an independent reference for inspection and tests.
    """
    (x0, y0), (x1, y1) = (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))
    out: list[tuple[int, int]] = []
    dx, dy = x1 - x0, y1 - y0
    if dx == 0 and dy == 0:
        return [(x0, y0)]
    swap = abs(dx) < abs(dy)
    if swap:
        x0, y0, x1, y1, dx, dy = y0, x0, y1, x1, dy, dx
    if dx < 0:
        x0, x1, y0, y1, dx, dy = x1, x0, y1, y0, -dx, -dy
    den = 2 * dx
    for x in range(x0, x1 + 1):
        a2 = 2 * x - 1 if x > x0 else 2 * x0
        b2 = 2 * x + 1 if x < x1 else 2 * x1
        na = 2 * y0 * dx + dy * (a2 - 2 * x0)
        nb = 2 * y0 * dx + dy * (b2 - 2 * x0)
        lo, hi = min(na, nb), max(na, nb)
        for y in range(-((den - 2 * lo) // (2 * den)), (2 * hi + den) // (2 * den) + 1):
            out.append((y, x) if swap else (x, y))
    return out


def line_of_sight(env, a: tuple[int, int], b: tuple[int, int], *, safety: bool = True) -> bool:
    """Exact line of sight between the centres of cells ``a`` and ``b`` in ``env``.

    With ``safety`` (the planner's view) blocked and buffer cells are forbidden,
    without it only blocked cells.
    """
    try:
        x0, y0, x1, y1 = (int(v) for v in (*a, *b))
    except (TypeError, ValueError):
        raise PlanningError(f"line_of_sight: expected two (x, y) integer cells, got {a!r}, {b!r}") from None
    free = ~env.forbidden(safety=safety)
    return bool(los_kernel(free.view(np.uint8), x0, y0, x1, y1))


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
