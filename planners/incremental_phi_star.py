"""Incremental Phi*: Phi* that keeps its search tree between replans (numba kernel + state).

After Nash, Koenig, Likhachev, "Incremental Phi*: Incremental Any-Angle Path Planning
on Grids", IJCAI 2009, adapted to our cell-centre geometry the way our Phi* is
(``planners/search_kernel.py``: nearest-corner angle bounds, exact line-of-sight
guard on every path-2 update); docs/unknown.md says what was adapted and why.

The search runs backwards, from the goal (the root of the tree) to the drone's cell
(the target), as D* Lite does: the drone moves, the goal does not, so the tree stays
rooted where it stays valid and only the heuristic (the distance to the drone)
changes between replans. Besides ``parent`` (the any-angle parent), every reached cell
keeps ``local``, the neighbour whose expansion last lowered its g (Incremental Phi*'s
local parent); parent(s) is always an ancestor of s in the local tree, so clearing a
local subtree removes every cell whose path depended on a removed cell.

A replan, given the cells that became impassable since the last one:

1. clears the local subtree of every reached cell that became impassable or touches
   one (8-neighbourhood: its bounds, or the diagonal step it was reached by, may be
   stale);
2. re-seeds the cleared cells from their closed, still-valid neighbours (the
   original's UpdateVertex from the fringe);
3. continues the best-first search (``f = g + kh·H + ke·E``, ties on ``(f, h, index)``
   as in every kernel) until the target is closed; the open list is re-keyed lazily for
   the new target with D* Lite's key modifier (a stored key is a lower bound; a popped
   cell whose key is out of date is re-keyed instead of expanded);
4. checks every segment of the extracted path by exact line of sight on the current
   map; a segment that fails (a kept cell whose any-angle segment crosses a newly
   blocked cell none of its local ancestors touches) clears that cell's subtree and
   the search continues. So every returned path is valid on the map it was given.

Only the ``node`` risk model is supported: there g is a length, so a cell's risk
changing (a sensed elevation) never changes a kept g, only the open list's order,
which step 3 re-keys (risk only grows under the freespace assumption, so stored keys
stay lower bounds). Under the freespace assumption cells only ever become
impassable, which is the only change this kernel handles (as the original).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .errors import PlanningError
from .line_of_sight import los_kernel
from .search_kernel import _DX, _DY
from .search_kernel import (_K_EXPAND, _K_LOS_FAIL, _K_LOS_PASS, _K_PARENT, _K_PUSH, _K_UPDATE, _NO_BOUND, _angle_key, _emit,
                            _sift_down, _sift_up, _update_bounds, stored_bounds)

__all__ = ["IncrementalPhiStar", "new_state", "replan"]

_SQRT2 = math.sqrt(2.0)


def new_state(n_cells: int) -> tuple:
    """Per-cell arrays of a fresh search: ``(g, fkey, hkey, parent, local, closed, pos, heap, bnd, wnd, mark, nh, km)``.

    ``bnd``/``wnd``: Phi*'s angle bounds as directions and windings (see
    :func:`planners.search_kernel._update_bounds`), none to start with.

    ``nh`` holds the open list's size and the previous target ``(x, y)``; ``km`` (one
    float) D* Lite's key modifier, the heuristic weight times the distance the target
    has moved since the first search.
    """
    return (
        np.full(n_cells, np.inf), np.full(n_cells, np.inf), np.full(n_cells, np.inf),
        np.full(n_cells, -1, dtype=np.int32), np.full(n_cells, -1, dtype=np.int32),
        np.zeros(n_cells, dtype=np.bool_), np.full(n_cells, -1, dtype=np.int32),
        np.empty(n_cells, dtype=np.int32), np.zeros((n_cells, 4), dtype=np.int32),
        np.full((n_cells, 2), _NO_BOUND, dtype=np.int16),
        np.zeros(n_cells, dtype=np.bool_), np.zeros(3, dtype=np.int64), np.zeros(1),
    )


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _heap_remove(heap, pos, nh, c, fkey, hkey):
    i = pos[c]
    n = nh[0] - 1
    nh[0] = n
    pos[c] = -1
    if i == n:
        return
    last = heap[n]
    heap[i] = last
    pos[last] = i
    _sift_up(heap, pos, i, fkey, hkey)
    _sift_down(heap, pos, pos[last], n, fkey, hkey)


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _clear_subtree(v, root, w, h, g, fkey, parent, local, closed, pos, heap, bnd, wnd, mark, nh, hkey, stack, cleared, n_cleared):
    """Reset ``v`` and every cell below it in the local tree; appends them to ``cleared``."""
    if g[v] == np.inf or v == root:
        return n_cleared
    top = 0
    stack[top] = v
    top += 1
    g[v] = np.inf  # marks "on the stack" so a cell is pushed once
    while top > 0:
        top -= 1
        u = stack[top]
        ux = u % w
        uy = u // w
        for k in range(8):
            nx = ux + _DX[k]
            ny = uy + _DY[k]
            if nx < 0 or ny < 0 or nx >= w or ny >= h:
                continue
            t = ny * w + nx
            if local[t] == u and g[t] != np.inf:
                g[t] = np.inf
                stack[top] = t
                top += 1
        if pos[u] >= 0:
            _heap_remove(heap, pos, nh, u, fkey, hkey)
        fkey[u] = np.inf
        parent[u] = -1
        local[u] = -1
        closed[u] = False
        wnd[u, 0] = _NO_BOUND
        wnd[u, 1] = _NO_BOUND
        if not mark[u]:
            mark[u] = True
            cleared[n_cleared] = u
            n_cleared += 1
    return n_cleared


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def _relax(s, k, root, passable, risk, w, tx, ty, kg, kh, ke, km, g, fkey, hkey, parent, local, pos, heap, lbk, ubk, nh,
           counts, trace, ibuf, fbuf, n_ev, step):
    """Phi*'s UpdateVertex(s, s + direction k): path 2 inside the angle range and in sight, else path 1.

    ``lbk``/``ubk``: the bounds of ``s`` as keys relative to its ray parent(s)→s.
    """
    sxx = s % w
    syy = s // w
    nx = sxx + _DX[k]
    ny = syy + _DY[k]
    t = ny * w + nx
    g1 = g[s] + (kg if k < 4 else kg * _SQRT2)
    cand = s
    new_g = g1
    if s != root:
        ps = parent[s]
        psx = ps % w
        psy = ps // w
        ddx = float(nx - psx)
        ddy = float(ny - psy)
        g2 = g[ps] + kg * math.sqrt(ddx * ddx + ddy * ddy)
        if g2 >= g[t] and g1 >= g[t]:
            return ibuf, fbuf, n_ev
        th = _angle_key(2 * psx, 2 * psy, 2 * (sxx - psx), 2 * (syy - psy), 2 * nx, 2 * ny)
        if lbk <= th and th <= ubk:
            counts[0] += 1
            ok = los_kernel(passable, psx, psy, nx, ny)
            if trace:
                ibuf, fbuf, n_ev = _emit(ibuf, fbuf, n_ev, step, _K_LOS_PASS if ok else _K_LOS_FAIL, t, np.int64(ps), np.nan,
                                         np.nan, w)
            if ok:
                cand = ps
                new_g = g2
            else:
                counts[1] += 1
    if new_g < g[t]:
        hx = float(tx - nx)
        hy = float(ty - ny)
        hv = math.sqrt(hx * hx + hy * hy)
        g[t] = new_g
        parent[t] = cand
        local[t] = s
        hkey[t] = hv
        fkey[t] = new_g + kh * hv + ke * risk[ny, nx] + km
        if pos[t] < 0:
            n = nh[0]
            heap[n] = t
            pos[t] = n
            nh[0] = n + 1
            _sift_up(heap, pos, n, fkey, hkey)
            kind = _K_PUSH
        else:
            _sift_up(heap, pos, pos[t], fkey, hkey)
            kind = _K_UPDATE
        if trace:
            ibuf, fbuf, n_ev = _emit(ibuf, fbuf, n_ev, step, kind, t, np.int64(cand), new_g, fkey[t] - km, w)
            ibuf, fbuf, n_ev = _emit(ibuf, fbuf, n_ev, step, _K_PARENT, t, np.int64(cand), new_g, fkey[t] - km, w)
    return ibuf, fbuf, n_ev


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _step_ok(flat, s, k, w, h):
    """Whether the neighbour step from ``s`` in direction ``k`` is inside and free (no corner cutting)."""
    sx = s % w
    sy = s // w
    nx = sx + _DX[k]
    ny = sy + _DY[k]
    if nx < 0 or ny < 0 or nx >= w or ny >= h:
        return False
    if flat[ny * w + nx] == 0:
        return False
    if k >= 4 and (flat[sy * w + nx] == 0 or flat[ny * w + sx] == 0):
        return False
    return True


@njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)
def replan(passable, risk, rx, ry, tx, ty, kg, kh, ke, fresh, changed, trace,
           g, fkey, hkey, parent, local, closed, pos, heap, bnd, wnd, mark, nh, kmv):
    """Search (``fresh``) or repair the tree rooted at the goal ``(rx, ry)`` toward the target ``(tx, ty)``.

    ``changed`` (m×2 int64, ``(x, y)``) lists the cells that became impassable since the
    previous call (ignored when ``fresh``). Returns ``(found, path (k×2 int64, target
    first, goal last), g_target, expanded, los_checks, guard_rejects, invalidated,
    path_rejects, ibuf, fbuf, n_events)``; ``invalidated`` counts the cells cleared,
    ``path_rejects`` the extracted segments the final line-of-sight check refused.
    """
    h, w = passable.shape
    n_cells = h * w
    root = ry * w + rx
    target = ty * w + tx
    flat = passable.ravel()
    counts = np.zeros(2, dtype=np.int64)  # los checks, guard rejects
    cap = 1024 if trace else 1
    ibuf = np.empty((cap, 6), dtype=np.int64)
    fbuf = np.empty((cap, 2), dtype=np.float64)
    n_ev = np.int64(0)
    expanded = np.int64(0)  # int64 scalars, not literals: one compilation of _relax, _clear_subtree, _emit
    invalidated = 0
    path_rejects = 0
    stack = np.empty(n_cells, dtype=np.int32)
    cleared = np.empty(n_cells, dtype=np.int32)
    n_cleared = np.int64(0)

    if fresh:
        hx = float(tx - rx)
        hy = float(ty - ry)
        g[root] = 0.0
        parent[root] = root
        local[root] = -1
        hkey[root] = math.sqrt(hx * hx + hy * hy)
        fkey[root] = kh * hkey[root] + ke * risk[ry, rx]
        heap[0] = root
        pos[root] = 0
        nh[0] = 1
        kmv[0] = 0.0
        if trace:
            ibuf, fbuf, n_ev = _emit(ibuf, fbuf, n_ev, np.int64(0), _K_PUSH, root, root, 0.0, fkey[root], w)
            ibuf, fbuf, n_ev = _emit(ibuf, fbuf, n_ev, np.int64(0), _K_PARENT, root, root, 0.0, fkey[root], w)
    else:
        # 1. clear the local subtrees that may depend on the changed cells
        for i in range(changed.shape[0]):
            cx = changed[i, 0]
            cy = changed[i, 1]
            for dy in range(-1, 2):
                for dx in range(-1, 2):
                    x = cx + dx
                    y = cy + dy
                    if 0 <= x < w and 0 <= y < h:
                        n_cleared = _clear_subtree(y * w + x, root, w, h, g, fkey, parent, local, closed, pos, heap,
                                                   bnd, wnd, mark, nh, hkey, stack, cleared, n_cleared)
        # 3 (first half). the target moved: keys stored before are lower bounds of the new ones
        # by the triangle inequality once km grows by the distance moved (D* Lite's km);
        # a popped cell whose key is out of date is re-keyed and sifted instead of expanded
        hx = float(tx - nh[1])
        hy = float(ty - nh[2])
        kmv[0] += kh * math.sqrt(hx * hx + hy * hy)
    nh[1] = tx
    nh[2] = ty
    km = kmv[0]

    while True:
        # 2. re-seed every cleared, passable cell from its closed neighbours
        for i in range(n_cleared):
            v = cleared[i]
            mark[v] = False
            if flat[v] == 0:
                continue
            for k in range(8):
                if not _step_ok(flat, v, k, w, h):
                    continue
                u = v + _DX[k] + _DY[k] * w
                if not closed[u]:
                    continue
                lbk, ubk = stored_bounds(u, parent, bnd, wnd, w)
                # k ^ 2 is the opposite direction (the step u -> v) in the _DX/_DY order
                ibuf, fbuf, n_ev = _relax(u, k ^ 2, root, passable, risk, w, tx, ty, kg, kh, ke, km, g, fkey, hkey, parent,
                                          local, pos, heap, lbk, ubk, nh, counts, trace, ibuf, fbuf, n_ev, expanded)
        invalidated += n_cleared
        n_cleared = np.int64(0)

        # 3. best-first search until the target is closed
        while not closed[target] and nh[0] > 0:
            s = heap[0]
            hx = float(tx - s % w)
            hy = float(ty - s // w)
            hv = math.sqrt(hx * hx + hy * hy)
            fv = g[s] + kh * hv + ke * risk[s // w, s % w] + km
            if fv > fkey[s] or (fv == fkey[s] and hv > hkey[s]):
                fkey[s] = fv
                hkey[s] = hv
                _sift_down(heap, pos, 0, nh[0], fkey, hkey)
                continue
            n = nh[0] - 1
            nh[0] = n
            pos[s] = -1
            if n > 0:
                heap[0] = heap[n]
                pos[heap[0]] = 0
                _sift_down(heap, pos, 0, n, fkey, hkey)
            expanded += 1
            closed[s] = True
            if trace:
                ibuf, fbuf, n_ev = _emit(ibuf, fbuf, n_ev, expanded, _K_EXPAND, np.int64(s), np.int64(parent[s]), g[s],
                                         fkey[s] - km, w)
            if s == target:
                break
            lbk, ubk, _ = _update_bounds(s, root, parent, closed, bnd, wnd, flat, w, h)
            for k in range(8):
                if not _step_ok(flat, s, k, w, h):
                    continue
                t = s + _DX[k] + _DY[k] * w
                if closed[t]:
                    continue
                ibuf, fbuf, n_ev = _relax(np.int64(s), k, root, passable, risk, w, tx, ty, kg, kh, ke, km, g, fkey, hkey, parent,
                                          local, pos, heap, lbk, ubk, nh, counts, trace, ibuf, fbuf, n_ev, expanded)
        if not closed[target]:
            break
        # 4. the exact guard: every segment of the path, on this map
        c = target
        bad = -1
        while c != root:
            p = parent[c]
            if not los_kernel(passable, c % w, c // w, p % w, p // w):
                bad = c
                break
            c = p
        if bad < 0:
            break
        path_rejects += 1
        n_cleared = _clear_subtree(bad, root, w, h, g, fkey, parent, local, closed, pos, heap, bnd, wnd, mark, nh,
                                   hkey, stack, cleared, n_cleared)

    found = closed[target]
    if found:
        k = 1
        c = target
        while c != root:
            c = parent[c]
            k += 1
        path = np.empty((k, 2), dtype=np.int64)
        c = target
        for i in range(k):
            path[i, 0] = c % w
            path[i, 1] = c // w
            c = parent[c]
        g_t = g[target]
    else:
        path = np.empty((0, 2), dtype=np.int64)
        g_t = np.inf
    return found, path, g_t, expanded, counts[0], counts[1], invalidated, path_rejects, ibuf, fbuf, n_ev


class IncrementalPhiStar:
    """The persistent search of one flight: the goal, the map size and the tree kept between replans.

    Parameters
    ----------
    shape : ``(height, width)`` of the map.
    goal : ``(x, y)``, the root of the (backward) search tree.
    weights : ``(kg, kh, ke)`` of Eq. 1 (node risk model).

    Examples
    --------
    >>> import numpy as np
    >>> free = np.ones((3, 4), dtype=np.uint8); free.setflags(write=False)
    >>> zero = np.zeros((3, 4)); zero.setflags(write=False)
    >>> ips = IncrementalPhiStar((3, 4), (3, 1), (1.0, 1.0, 0.0))
    >>> ips.plan(free, zero, (0, 1))[1].tolist()
    [[0, 1], [3, 1]]
    """

    def __init__(self, shape: tuple[int, int], goal: tuple[int, int], weights: tuple[float, float, float]) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self.goal = (int(goal[0]), int(goal[1]))
        self.weights = tuple(float(v) for v in weights)
        self._state = new_state(self.shape[0] * self.shape[1])
        self._fresh = True

    def plan(self, passable: np.ndarray, risk: np.ndarray, target: tuple[int, int],
             changed: np.ndarray | None = None, *, trace: bool = False) -> tuple:
        """One search (the first call) or repair (later calls) toward ``target``; see :func:`replan` for the tuple.

        ``changed``: the cells that became impassable since the previous call.
        """
        if passable.shape != self.shape or risk.shape != self.shape:
            raise PlanningError(f"passable/risk: expected shape {self.shape}, got {passable.shape} and {risk.shape}")
        ch = np.zeros((0, 2), dtype=np.int64) if changed is None else np.ascontiguousarray(changed, dtype=np.int64).reshape(-1, 2)
        kg, kh, ke = self.weights
        out = replan(passable, risk, self.goal[0], self.goal[1], int(target[0]), int(target[1]), kg, kh, ke,
                     self._fresh, ch, bool(trace), *self._state)
        self._fresh = False
        return out


_warm = False


def warmup() -> None:
    """Load (or compile) the kernel once, so no replan's runtime includes numba's cache load."""
    global _warm
    if _warm:
        return
    one = np.ones((1, 2), dtype=np.uint8)
    zero = np.zeros((1, 2))
    one.setflags(write=False)
    zero.setflags(write=False)
    for traced in (False, True):
        ips = IncrementalPhiStar((1, 2), (1, 0), (1.0, 1.0, 0.0))
        ips.plan(one, zero, (0, 0), trace=traced)
        ips.plan(one, zero, (0, 0), np.zeros((1, 2), dtype=np.int64), trace=traced)
    _warm = True


from .compile_lock import guard as _guard  # noqa: E402 - after every kernel of the module

_guard(globals())
