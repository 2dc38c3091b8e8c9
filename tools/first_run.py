"""A first ``uavplan plan`` without waiting for numba: the kernels' Python source plans it, numba compiles meanwhile.

numba compiles the kernels a plan calls on their first call, ~15 s of CPU once per install
or change (:mod:`tools.compile_note`), ~9 s of wall on two cores. The same kernels are plain
Python functions too (numba keeps each one's source as ``py_func``), and on a small map their
Python runs a whole plan in well under a second: the default 50×50 run's search takes
~50 ms there against ~1 ms compiled, its smoothing, validation and metrics ~0.3 s. So a
first plan whose kernels are not cached runs them as Python (:func:`interpreted`), with the
same results bit for bit (``tests/tools/test_first_run.py`` compares runs of both against
each other, field by field), while a compiler process of its own fills numba's cache for
the next runs (:func:`start_compiler`). A plan that the Python has not finished after
:data:`BUDGET_S` (a large map) stops there and waits for the compiled kernels instead, as
without this module, taking its share of the compilation beside the background compiler
(:func:`tools.compile_note.prepare_plan_kernels` with ``child=False``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import warnings

from . import compile_note as _note
from .compile_note import shared_locks

__all__ = ["interpreted", "first_plan", "start_compiler", "compiler_running", "compiler_lock", "shared_locks", "BUDGET_S", "MODE_VARIABLE"]

#: Seconds of Python a first plan may take before it waits for the compiled kernels instead.
#: A plan over budget ends about that much later than one that waited from the start
#: (measured: a 1000×1000 grid, 16.6 s against 12.7 s): the compiler, at work meanwhile, is
#: niced and compiles the search first, which the plan then waits for. Planned in Python,
#: random grids of 100-400 cells a side took 2.4-4.8 s in all, recording included.
BUDGET_S = 3.0
#: ``UAVPLAN_FIRST_RUN=compile`` makes a first plan wait for numba, as before this module.
MODE_VARIABLE = "UAVPLAN_FIRST_RUN"


def _planners_modules() -> list:
    return [m for n, m in list(sys.modules.items()) if m is not None and (n == "planners" or n.startswith("planners."))]


class _Boundary(threading.local):
    depth = 0


_boundary = _Boundary()


def _box(value):
    """``value`` as numba hands a kernel's result to Python: numpy scalars as ``float``, ``int``, ``bool``; tuples element-wise."""
    import numpy as np

    if isinstance(value, tuple):
        return tuple(_box(v) for v in value)
    if isinstance(value, np.generic) and not isinstance(value, np.void):
        return value.item()
    return value


def _as_python(py_func):
    """``py_func`` (a kernel's source) called as numba calls the kernel from Python: its result boxed (:func:`_box`).

    Only at the boundary: a call from another kernel's Python (depth > 0) gets the numpy
    scalars, which keep numba's arithmetic (``error_model="numpy"``: a float division by
    zero is inf, not ZeroDivisionError) where a Python float would not.
    """

    def call(*args):
        outer = _boundary.depth == 0
        _boundary.depth += 1
        try:
            out = py_func(*args)
        finally:
            _boundary.depth -= 1
        return _box(out) if outer else out

    call.__wrapped__ = py_func
    call.__name__ = py_func.__name__
    call.__qualname__ = py_func.__qualname__
    return call


@contextlib.contextmanager
def interpreted():
    """While inside, every numba function of ``planners`` runs as its Python source; nothing is compiled or loaded.

    Each module-level name (or value of a module-level dict, as
    :data:`planners.search_kernel.SEARCHES`) bound to a numba dispatcher of ``planners``
    is rebound to :func:`_as_python` of its ``py_func``; the kernels' own calls resolve
    through the same module globals, so they run as Python too. On leaving, the
    dispatchers are bound again, and what a run cut short may have left is dropped: the
    search's per-thread workspace (which the kernel clears only at its end) and the
    warm-up marks (:func:`planners.search.warmup`) set by Python runs, which would keep the
    compiled kernel from being warmed up before it is timed. numpy's floating-point
    warnings are off inside, as numba's kernels raise none.
    """
    from numba.core.dispatcher import Dispatcher

    import planners.search as search

    swapped = []  # (mapping, key, dispatcher)
    wrappers: dict[int, object] = {}

    def python(d):
        w = wrappers.get(id(d))
        if w is None:
            w = wrappers[id(d)] = _as_python(d.py_func)
        return w

    for mod in _planners_modules():
        g = vars(mod)
        for key, value in list(g.items()):
            if isinstance(value, Dispatcher):
                swapped.append((g, key, value))
            elif isinstance(value, dict) and not key.startswith("__"):
                swapped += [(value, k, v) for k, v in list(value.items()) if isinstance(v, Dispatcher)]
    warm = dict(search._warm_s)
    for mapping, key, d in swapped:
        mapping[key] = python(d)
    try:
        import numpy as np

        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            yield
    finally:
        for mapping, key, d in swapped:
            mapping[key] = d
        search._warm_s.clear()
        search._warm_s.update(warm)
        vars(search._local).pop("workspaces", None)


class _OverBudget(BaseException):
    """Raised into the Python run when its budget is spent (a BaseException: no ``except Exception`` keeps it)."""


@contextlib.contextmanager
def _budget(seconds: float):
    """Raise :class:`_OverBudget` into this (main) thread after ``seconds`` of wall time inside."""

    def expire(signum, frame):
        raise _OverBudget

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def compiler_lock(locks: str) -> str:
    """The file whose lock a background compiler holds while it runs (poll it with :func:`tools.compile_note._locked_elsewhere`)."""
    return os.path.join(locks, "compiler.lock")


def compiler_running(locks: str) -> bool:
    """Whether a background compiler (:func:`start_compiler`) holds this cache's compiler lock now."""
    return _note._locked_elsewhere(compiler_lock(locks))


def _compiler(locks: str, algorithm: str, risk: str) -> None:
    """The background compiler's work: every kernel a plan with ``algorithm`` under ``risk`` calls, into numba's cache.

    The search first (a plan over budget waits for it first), then the steps of
    :func:`tools.compile_note._plan_steps` from the front, under the per-function locks
    (a plan sharing the work takes them from the end), last whatever is left. At a lower
    priority (``nice`` 10): the plan in the foreground comes first. Only one at a time:
    it returns at once when another holds the compiler lock.
    """
    import fcntl

    fd = os.open(compiler_lock(locks), os.O_CREAT | os.O_RDWR, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return
    try:
        os.nice(10)
    except OSError:
        pass
    from planners.run import warm_approaches
    from planners.search import warmup

    steps = _note._plan_steps()
    with _note._compile_locks(locks):
        warmup(algorithm, risk)
        _note._take_steps(steps, locks)
        warm_approaches()
        for _module, _name, step in steps:  # the recording's two, had another process left them
            step()


def start_compiler(locks: str, algorithm: str, risk: str):
    """Start the background compiler (:func:`_compiler`) in a process of its own session; None if one runs or none can start.

    Its own session: Ctrl-C in the terminal, or the terminal closing, leaves it compiling
    (the plan that started it kills it when interrupted itself). Forked where that is safe
    (see :func:`tools.compile_note._start_child`); its standard streams go to
    ``/dev/null``. Nobody waits for it: it ends when the cache is full.
    """
    if compiler_running(locks):
        return None
    return _note._start_child(locks, work=("tools.first_run", "_compiler", (locks, algorithm, risk)), detach=True)


def _can_interpret() -> bool:
    return (os.environ.get(MODE_VARIABLE, "") != "compile" and _note.fcntl is not None and hasattr(signal, "setitimer")
            and threading.current_thread() is threading.main_thread())


def first_plan(compute, finish, *, algorithm: str = "phi_star", risk: str = "node", meanwhile=None, stream=None):
    """``finish(compute(python))``, on compiled kernels when numba's cache holds them; on a first run, as the module says.

    ``compute(python)`` makes the run (``python``: the kernels run as Python, for the run's
    record to say so); ``finish(run)`` records and prints it, with the same kernels.
    ``meanwhile`` as in :func:`tools.compile_note.prepare_plan_kernels`. Where a Python
    run is not possible (``UAVPLAN_FIRST_RUN=compile``, no ``flock`` or timer, not the
    main thread) or every kernel is cached, the plan waits for numba as before.
    """
    from planners.cost import RISK_MODELS
    from planners.search import ALGORITHMS

    stream = stream or sys.stderr
    known = algorithm in ALGORITHMS and risk in RISK_MODELS  # else the plan refuses them, in its own words
    kernels = _note.plan_kernels(algorithm, risk) if known else _note.PLAN_KERNELS
    if not known or not _can_interpret() or not _note.uncached_kernels(kernels + _note.RECORDING_KERNELS):
        _note.prepare_plan_kernels(stream=stream, meanwhile=meanwhile, algorithm=algorithm, risk=risk)
        return finish(compute(False))
    locks = shared_locks()
    compiler = start_compiler(locks, algorithm, risk)
    behind = ("numba compiles them for the next runs, in the background (about 15 s of CPU)"
              if compiler is not None or compiler_running(locks) else
              "numba's compiler could not be started (the next plan tries again)")
    print(f"uavplan: first run after an install or a change: this plan runs the kernels' Python code (the same "
          f"results, slower) while {behind} ...", file=stream, flush=True)
    from planners.errors import PlanningError

    why = None
    try:
        with interpreted():
            try:
                with _budget(BUDGET_S):
                    run = compute(True)
            except _OverBudget:
                why = f"over {BUDGET_S:g} s in Python (a large plan)"
            except PlanningError:  # the input's fault: said as a compiled plan would say it
                raise
            except Exception as exc:  # noqa: BLE001 - Python's arithmetic where numba's differs: the compiled run decides
                why = f"the Python run failed ({type(exc).__name__}: {exc})"
            if why is None:
                return finish(run)
    except BaseException as exc:
        if compiler is not None and not isinstance(exc, Exception):  # interrupted: stop it too
            compiler.kill()
        raise
    print(f"uavplan: {why}: waiting for numba's compiled kernels instead, sharing the compilation ...",
          file=stream, flush=True)
    _note.prepare_plan_kernels(stream=stream, algorithm=algorithm, risk=risk, locks=locks, child=False)
    return finish(compute(False))
