"""Say so on stderr before numba compiles the kernels (the first run after an install or a change),
and shorten that first run by compiling in two processes.

numba compiles a kernel on its first call and caches the machine code beside the
source (``cache=True``); a later process loads it in a fraction of a second. Whether the
cache holds a kernel is read from numba's cache index for it, which numba itself checks
against the source file's stamp, so an edited module counts as not cached. The note is
printed *before* the work starts, only when a kernel the command calls has no cached
code.

:func:`prepare_plan_kernels` is what ``uavplan plan`` calls before it plans. On a first run
it shares the compilation out between this process and a child, step by step: the search
(this process's), then the smoothing, validation and metrics kernels
(:data:`APPROACH_KERNELS`, in the steps of :func:`planners.run.warm_steps`, and the two the
recording calls, :func:`_recording_steps`). The child
takes the steps from the front of that list; this process, once the search is compiled,
from the end. Neither compiles what the other is compiling: while a process compiles a
kernel or helper of ``planners`` it holds an exclusive ``flock`` on that function's lock
file in a directory shared by every process compiling into this cache
(:func:`shared_locks`, :func:`_compile_locks`); the other skips a step whose
kernel is locked, and waits for a helper it needs, then loads it from the cache. numba
writes each cache file to a temporary name and renames it into place, so a reader sees a
whole file or none; a lock is released when its holder ends, however it ends, so were the
child to fail, this process compiles what is missing itself, as it would have anyway.
Last, this process runs :func:`planners.run.warm_approaches` (loads now, or a wait for the
child's last step), so the run's own timings hold no compilation. Only with a CPU to spare
(:func:`_spare_cpu`): on a busy machine one process compiles everything.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: no locks, so no child (one process compiles everything)
    fcntl = None  # type: ignore[assignment]

__all__ = ["PLAN_KERNELS", "APPROACH_KERNELS", "plan_kernels", "uncached_kernels", "note_first_compilation", "prepare_plan_kernels"]

#: The kernels a ``plan`` calls from Python (module, function), with the default planner and
#: risk model (Phi*, node risk; see :func:`plan_kernels`): the search, the Bézier
#: construction, the sampling with both validators (each judging both safety settings) in
#: one kernel, the shape metrics, the rounding check of an adaptive approach's iterations
#: (:meth:`planners.pathwork.PathWork.failing_pieces`), and the kernel that makes the four fixed
#: approaches' curves with the three before it (:meth:`planners.pathwork.PathWork.fixed_all`).
#: Their callees compile with them.
PLAN_KERNELS = (
    ("planners.search_kernel", "_search_phi_star_node"),
    ("planners.bezier", "_construct_kernel"),
    ("planners.validate", "_judge_kernel"),
    ("planners.metrics", "_metrics_kernel"),
    ("planners.validate", "_rounding_failures"),
    ("planners.pathwork", "_fixed_kernel"),
)
#: The kernels of :data:`PLAN_KERNELS` that run after the search: compiled in the child process.
APPROACH_KERNELS = PLAN_KERNELS[1:]
#: The kernels a plan's recording calls after the run (:func:`_recording_steps`).
RECORDING_KERNELS = (("planners.bezier", "_evaluate"), ("planners.validate", "_rounding_classes"))


def plan_kernels(algorithm: str = "phi_star", risk: str = "node") -> tuple[tuple[str, str], ...]:
    """:data:`PLAN_KERNELS` of a plan with ``algorithm`` under ``risk``: each pair has a search kernel of its own."""
    from planners.search import ALGORITHMS
    from planners import search_kernel as k

    key = (ALGORITHMS[algorithm].code, k.NODE_RISK if risk == "node" else k.SEGMENT_RISK)
    name = next(n for n, v in vars(k).items() if n.startswith("_search_") and v is k.SEARCHES[key])
    return (("planners.search_kernel", name),) + APPROACH_KERNELS


_noted = False


def _cache_entries(dispatcher) -> list:
    """The keys of numba's cache index that hold ``dispatcher``'s code (raises where numba's internals differ).

    numba keys each entry with hashes of the bytecode and of a closure's values (the
    searches of :func:`planners.search_kernel._make_search`, each in an index file of its
    own now, are closures).
    """
    cache = dispatcher._cache
    index = cache._cache_file._load_index()  # {} when missing or stale
    mine = cache._index_key(None, dispatcher.targetctx.codegen())[2]  # (bytecode hash, closure hash)
    return [key for key in index if key[2] == mine]


def _cached(dispatcher) -> bool | None:
    """Whether numba's cache holds code for ``dispatcher`` (None: cannot tell)."""
    try:
        if dispatcher.signatures:  # compiled or loaded in this process already
            return True
        return bool(_cache_entries(dispatcher))
    except Exception:  # a numba whose cache internals differ: say nothing rather than guess
        return None


def uncached_kernels(kernels=PLAN_KERNELS) -> list[str]:
    """The kernels of ``kernels`` that numba will compile on their first call."""
    out = []
    for module, name in kernels:
        if _cached(getattr(importlib.import_module(module), name)) is False:
            out.append(f"{module}.{name}")
    return out


def note_first_compilation(kernels=PLAN_KERNELS, stream=None) -> bool:
    """Print one line on stderr if a kernel will be compiled first; returns whether it printed."""
    global _noted
    if _noted or not uncached_kernels(kernels):
        return False
    _noted = True
    print("uavplan: compiling the planners with numba (first run after an install or a change only; "
          "about 10-20 s, longer on a busy machine) ...", file=stream or sys.stderr, flush=True)
    return True


def _start_child(locks: str, prelude: str = "", work=None, detach: bool = False):
    """A child process that compiles :data:`APPROACH_KERNELS` into numba's cache (None: not started).

    ``work``: ``(module, function, args)`` that it runs instead of :func:`_child` (the
    background compiler of :mod:`tools.first_run`); ``detach``: in a session of its own.

    Forked where that is safe (Linux, this process has one thread): the child then starts
    with numba, ``planners`` and numba's compiler set-up (:func:`_compiler_setup`) already
    loaded, ~0.8 s of CPU that a fresh interpreter spends again, and compiles the very
    source files this process does. Elsewhere a fresh interpreter that imports ``planners``
    (and this module) from where this process did, not from the working directory, so both
    compile the same source files and share their cache entries. ``locks`` is the
    directory of :func:`_compile_locks`. ``prelude``: Python the child runs first (the tests
    watch or break the child with it). The result has ``wait()``, ``kill()`` and
    ``returncode``, as a :class:`subprocess.Popen` has.
    """
    import threading

    module, function, args = work or (__name__, "_child", (locks,))
    if hasattr(os, "fork") and sys.platform.startswith("linux") and threading.active_count() == 1:
        return _fork_child(prelude, module, function, args, detach)
    import planners

    roots = list(dict.fromkeys(str(Path(m.__file__).resolve().parent.parent) for m in (planners, sys.modules[__name__])))
    code = (f"import sys; sys.path[:0] = {roots!r}\n{prelude}\n"
            f"from {module} import {function}; {function}(*{args!r})")
    try:
        return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=detach)
    except OSError:  # no process to spare: this process compiles everything, as before
        return None


def _compiler_setup() -> None:
    """numba's set-up before its first compilation (~0.3 s of CPU): the typing and target contexts' registries.

    numba does this on its first compile (:meth:`BaseContext.refresh`, which refreshes the
    typing context too); done before the fork, the child inherits it.
    """
    try:
        from numba.core.registry import cpu_target

        cpu_target.target_context.refresh()
    except Exception:  # a numba without it: each process sets itself up, as before
        pass


class _Forked:
    """A forked child's process id, with the part of :class:`subprocess.Popen` that :func:`prepare_plan_kernels` uses."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def wait(self) -> int:
        if self.returncode is None:
            _, status = os.waitpid(self.pid, 0)
            self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def kill(self) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, 9)  # SIGKILL
            except ProcessLookupError:
                pass


def _fork_child(prelude: str, module: str, function: str, args: tuple, detach: bool):
    """:func:`_start_child` by ``os.fork``: the child runs ``prelude`` and ``module.function(*args)``, then ends with ``os._exit``.

    The child leaves this process's terminal alone (its standard streams go to
    ``/dev/null``), runs none of its exit handlers (it clears them; the prelude may add its
    own, run at its end) and never returns into the caller's code: its status is 0 when it
    took its steps, 1 when a step failed (or it was interrupted).
    """
    import atexit

    _compiler_setup()
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        pid = os.fork()
    except OSError:  # no process to spare: this process compiles everything, as before
        return None
    if pid:
        return _Forked(pid)
    status = 1
    try:
        if detach:
            os.setsid()
        null = os.open(os.devnull, os.O_RDWR)
        for fd in (0, 1, 2):
            os.dup2(null, fd)
        atexit._clear()
        exec(prelude, {"__name__": "__compile_child__"})
        getattr(importlib.import_module(module), function)(*args)
        status = 0
    except BaseException:  # noqa: BLE001 - whatever happens, the child ends here, never in the caller's code
        status = 1
    finally:
        try:
            atexit._run_exitfuncs()  # the prelude's, if any
        finally:
            os._exit(status)


def _plan_steps() -> list:
    """The steps a first ``uavplan plan`` shares out: :func:`planners.run.warm_steps`, then :func:`_recording_steps`."""
    from planners.run import warm_steps

    return warm_steps() + _recording_steps()


def _recording_steps() -> list:
    """The kernels a ``plan``'s recording calls after the run (``uavlog.rerun_log``), as steps too.

    ``(module, function, step)`` as in :func:`planners.run.warm_steps`: a trajectory's dense
    polyline (:meth:`planners.bezier.Trajectory.evaluate`) and the rounding validator's
    classes (:func:`planners.validate.validate_rounding`, which the recording calls to
    re-judge a trajectory), through the same public calls, on the same tiny map. Left out,
    they were compiled by this process alone after everything else (~0.35 s of CPU, the
    child long gone); as the last steps, this process takes them first once its search is
    compiled.
    """
    import numpy as np

    from planners.run import _warm_work
    from planners.smoothing import _smooth
    from planners.validate import validate_rounding

    env, _path, work = _warm_work()

    def traj():
        return _smooth(work, "bezier4", None)

    return [
        ("planners.bezier", "_evaluate", lambda: traj().evaluate(np.full(2, 0), np.linspace(0.0, 1.0, 2))),
        ("planners.validate", "_rounding_classes", lambda: validate_rounding(env, traj())),
    ]


def _child(locks: str) -> None:
    """The child's work: the steps of :func:`_plan_steps` in their order, but those its parent holds."""
    steps = _plan_steps()
    with _compile_locks(locks):
        _take_steps(steps, locks)


def shared_locks() -> str:
    """The lock directory of every process compiling ``planners`` into this numba cache (:func:`planners.compile_lock.lock_dir`).

    The background compiler (:func:`tools.first_run.start_compiler`) holds its own lock there too
    (``compiler.lock``): one at a time.
    """
    import planners.search_kernel as k
    from planners.compile_lock import _cache_path, lock_dir

    return lock_dir(_cache_path(k._search_phi_star_node))


def _lock_path(locks: str, module: str, name: str) -> str:
    from planners.compile_lock import lock_path

    return lock_path(locks, module, name)


@contextmanager
def _compile_locks(locks: str):
    """While inside, every ``planners`` numba function compiles under its lock in directory ``locks``.

    They always compile under a lock (:mod:`planners.compile_lock`, in the directory of
    their cache, :func:`shared_locks`); inside, in ``locks`` instead (the
    same directory in every first plan; the tests' own otherwise).
    """
    import planners.compile_lock as cl

    saved = cl.override
    cl.override = locks
    try:
        yield
    finally:
        cl.override = saved


def _locked_elsewhere(path: str) -> bool:
    """Whether another process holds the lock at ``path`` now (compiling that kernel)."""
    fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def _take_steps(steps, locks: str, *, tolerant: bool = False) -> None:
    """Run each ``(module, kernel, step)`` whose kernel is neither in this process nor being compiled elsewhere.

    ``tolerant`` (the parent): a step that fails is left, for the run to compile what it
    needs and report its own error; the child fails instead (the parent then does its steps).
    """
    for module, name, step in steps:
        if getattr(importlib.import_module(module), name).signatures:
            continue
        if _locked_elsewhere(_lock_path(locks, module, name)):
            continue
        try:
            step()
        except Exception:
            if not tolerant:
                raise


def _cpu_times() -> tuple[float, float] | None:
    """(idle, total) jiffies of the whole machine from ``/proc/stat`` (None: not Linux)."""
    try:
        with open("/proc/stat") as f:
            return _parse_cpu_line(f.readline())
    except (OSError, ValueError, IndexError):
        return None


def _parse_cpu_line(line: str) -> tuple[float, float]:
    """(idle + iowait, total) of ``/proc/stat``'s first line: ``cpu user nice system idle iowait irq
    softirq steal guest guest_nice`` (guest time is already counted in user and nice)."""
    fields = [float(v) for v in line.split()[1:]]
    return fields[3] + (fields[4] if len(fields) > 4 else 0.0), sum(fields[:8])


def _idle_cpus(window: float = 0.05) -> float | None:
    """How many CPUs sat idle over the last ``window`` seconds (None: cannot tell).

    Measured now, not the 1-minute load average: right after ``pip install`` the average
    still counts the install's work on an idle machine.
    """
    import time

    a = _cpu_times()
    if a is None:
        return None
    time.sleep(window)
    b = _cpu_times()
    if b is None or b[1] <= a[1]:
        return None
    return (b[0] - a[0]) / (b[1] - a[1]) * (os.cpu_count() or 1)


def _spare_cpu() -> bool:
    """Whether the child would find idle CPU: besides this process's own, more than 1/4 of a CPU idle now.

    Without (one CPU, or a machine busy with other work) a child only competes with this
    process and costs its own start-up (~1 s of CPU): measured slower than compiling
    everything here. Where idle time cannot be read, the 1-minute load average stands in.
    """
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    idle = _idle_cpus()
    if idle is None:
        try:
            idle = cpus - os.getloadavg()[0]
        except OSError:  # no load average either: go by the CPU count
            idle = float(cpus)
    return min(idle, cpus) - 1 > 0.25


def prepare_plan_kernels(stream=None, meanwhile=None, algorithm: str = "phi_star", risk: str = "node",
                         locks: str | None = None, child: bool = True) -> bool:
    """Load the kernels a plan with ``algorithm`` under ``risk`` calls, or on a first run compile them (note on stderr, two processes).

    Returns whether a child process shared the compilation and ended well. Whatever it
    leaves uncompiled, this process compiles, as without it. ``meanwhile`` (a callable, or
    None) is other work of the command's that this process does meanwhile, on a first
    run with a child only (first, while the child starts). ``locks``: the lock directory
    (default :func:`shared_locks`, shared with a background compiler
    that may be running); ``child=False``: no child of its own, the background compiler
    shares the work (:func:`tools.first_run.first_plan`, no note: it printed its own).
    """
    from planners.cost import RISK_MODELS
    from planners.search import ALGORITHMS, warmup as _warmup

    if algorithm not in ALGORITHMS or risk not in RISK_MODELS:  # the plan will refuse them, in its own words
        algorithm, risk = "phi_star", "node"

    def warmup() -> None:
        _warmup(algorithm, risk)

    from planners.run import warm_approaches

    if child:
        note_first_compilation(plan_kernels(algorithm, risk), stream=stream)
    if fcntl is None or not uncached_kernels(APPROACH_KERNELS) or (child and not _spare_cpu()):
        warmup()
        return False
    steps = _plan_steps()  # imports every planners module a plan compiles, for _compile_locks
    if locks is None:
        locks = shared_locks()
    started = _start_child(locks) if child else None
    if child and started is None:
        warmup()
        return False
    try:
        with _compile_locks(locks):
            if meanwhile is not None and started is not None:  # while the child starts; the steps balance it out
                meanwhile()
            warmup()  # the search kernel (waits for a background compiler's, if it is compiling it)
            _take_steps(steps[::-1], locks, tolerant=True)  # from the end of the other's list
            warm_approaches()  # the other's kernels: loads, or waits for the one it is compiling
        if started is not None:
            started.wait()
    except BaseException:  # interrupted or failed: do not leave our child compiling behind us
        if started is not None:
            started.kill()
            started.wait()
        raise
    return started is not None and started.returncode == 0
