"""Say so on stderr before numba compiles the kernels (the first run after an install or a change),
and shorten that first run by compiling in two processes.

numba compiles a kernel on its first call and caches the machine code beside the
source (``cache=True``); a later process loads it in a fraction of a second. Whether the
cache holds a kernel is read from numba's cache index for it, which numba itself checks
against the source file's stamp, so an edited module counts as not cached. The note is
printed *before* the work starts, only when a kernel the command calls has no cached
code.

:func:`prepare_plan_kernels` is what ``uavplan plan`` calls before it plans: on a first
run it starts a child process that compiles the
smoothing, validation and metrics kernels (:data:`APPROACH_KERNELS`, through
:func:`planners.run.warm_approaches`) and writes them to numba's cache — while this
process compiles the search, then waits for the child, so the run that follows loads
everything from the cache. numba writes each cache file to a temporary name and renames
it into place, so a reader sees a whole file or none; were the child to fail, the parent
compiles what is missing itself, as it would have anyway. Only with a CPU to spare
(:func:`_spare_cpu`): on a busy machine one process compiles everything.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

__all__ = ["PLAN_KERNELS", "APPROACH_KERNELS", "uncached_kernels", "note_first_compilation", "prepare_plan_kernels"]

#: The kernels a ``plan`` calls from Python (module, function): the search, the Bézier
#: construction, the sampling with both validators (each judging both safety settings) in
#: one kernel, and the shape metrics. Their callees compile with them.
PLAN_KERNELS = (
    ("planners.search_kernel", "search"),
    ("planners.bezier", "_construct_kernel"),
    ("planners.validate", "_judge_kernel"),
    ("planners.metrics", "_metrics_kernel"),
)
#: The kernels of :data:`PLAN_KERNELS` that run after the search: compiled in the child process.
APPROACH_KERNELS = PLAN_KERNELS[1:]

_noted = False


def _cached(dispatcher) -> bool | None:
    """Whether numba's cache holds code for ``dispatcher`` (None: cannot tell)."""
    try:
        if dispatcher.signatures:  # compiled or loaded in this process already
            return True
        index = dispatcher._cache._cache_file._load_index()  # {} when missing or stale
    except Exception:  # a numba whose cache internals differ: say nothing rather than guess
        return None
    return bool(index)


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


def _start_child() -> subprocess.Popen | None:
    """A child process that compiles :data:`APPROACH_KERNELS` into numba's cache (None: not started).

    It imports ``planners`` from where this process did (not from the working directory),
    so both compile the same source files and share their cache entries.
    """
    import planners

    root = str(Path(planners.__file__).resolve().parent.parent)
    code = f"import sys; sys.path.insert(0, {root!r}); from planners.run import warm_approaches; warm_approaches()"
    try:
        return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:  # no process to spare: this process compiles everything, as before
        return None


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


def prepare_plan_kernels(stream=None) -> bool:
    """Load the kernels a plan calls, or on a first run compile them (note on stderr, two processes).

    Returns whether a child process compiled the approach kernels. Whatever it leaves
    uncompiled, the plan compiles on its first call, as without it.
    """
    from planners.search import warmup

    note_first_compilation(stream=stream)
    child = _start_child() if uncached_kernels(APPROACH_KERNELS) and _spare_cpu() else None
    if child is None:
        warmup()
        return False
    try:
        warmup()  # the search kernel, compiled (or loaded) here meanwhile
        child.wait()
    except BaseException:  # interrupted or failed: do not leave it compiling behind us
        child.kill()
        child.wait()
        raise
    return child.returncode == 0
