"""Measurements that need a fresh process: first-call overhead, cold start, peak memory, recording.

The driver functions (``first_call``, ``memory``, ``recording``) start
``python -m benchmarks.fresh WORKER ...`` once per measurement and read one JSON
line from its stdout; a worker that fails reports its error instead of stopping the suite.

``cold_start`` measures issue #11's two figures as a user meets them: the first
``uavplan plan`` after install (the real CLI default, recording, in a fresh process on
an empty numba cache) against :data:`COLD_TARGET_S`, and a warm ``import planners`` plus
first ``plan()`` (a fresh process, the cache filled) against :data:`WARM_TARGET_S`, each
as in a README install (without the bench extra's scipy, which numba imports when it is
installed: :func:`readme_hidden`), the warm ones also as this venv has it;
``python -m benchmarks.fresh coldstart`` prints them as PASS/MISS lines
(:func:`cold_start_targets`), with CPU time (user + sys, the compile child included)
beside the wall time, since the machine may be shared.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["first_call", "cold_start", "cold_start_targets", "COLD_TARGET_S", "WARM_TARGET_S", "memory", "recording",
           "ROOT"]

ROOT = Path(__file__).resolve().parent.parent
_T0 = time.perf_counter()


# ============================================================== driver side
def _spawn(args: list[str], *, env_extra: dict[str, str] | None = None, timeout: float = 600) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(env_extra or {})
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "benchmarks.fresh", *args], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    wall = time.perf_counter() - t0
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
        return {"error": f"exit {p.returncode}: {' | '.join(tail)}", "process_wall_s": wall}
    out = json.loads(lines[-1])
    out["process_wall_s"] = wall
    return out


def first_call(*, quick: bool = False) -> dict:
    """Import and first-plan costs in fresh processes: ours twice on one empty numba cache
    (run 1 compiles and fills it, run 2 loads it), the peers once each cold, once warm.

    The cache goes to a temporary ``NUMBA_CACHE_DIR`` so "cold" really is cold and the
    project's own ``__pycache__`` is not touched.
    """
    out: dict = {"python_startup_s": _python_startup()}
    libs = ["ours"] if quick else ["ours", "pathplanning", "python-motion-planning"]
    for lib in libs:
        with tempfile.TemporaryDirectory(prefix="uavplan-numba-") as cache:
            runs = [_spawn(["firstcall", lib], env_extra={"NUMBA_CACHE_DIR": cache}) for _ in range(2)]
        out[lib] = runs
    return out


#: Issue #11: the first ``uavplan plan`` after install, and a warm import plus first plan (seconds).
COLD_TARGET_S = 8.0
WARM_TARGET_S = 1.0

#: A warm import plus first plan, as a user's script does it; prints its in-process seconds.
_LIBRARY_FIRST_PLAN = (
    "import json, time; t0 = time.perf_counter()\n"
    "from planners import Environment, plan\n"
    "t1 = time.perf_counter(); env = Environment.random(50, 7, keep_clear=((5, 5), (45, 45)))\n"
    "r = plan(env, (5, 5), (45, 45)); t2 = time.perf_counter()\n"
    "print(json.dumps({'import_s': t1 - t0, 'first_plan_s': t2 - t1, 'found': bool(r.found)}))\n"
)


def _installed_closure(dist: str, extras: tuple[str, ...]) -> set[str] | None:
    """The distributions (normalised names) that ``pip install dist[extras]`` brings, from the installed
    metadata (markers evaluated here); None without ``packaging``."""
    import importlib.metadata as md
    import re

    try:
        from packaging.requirements import Requirement
    except ImportError:  # pragma: no cover - packaging comes with pip's toolchain nearly everywhere
        return None

    def norm(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    seen: set[tuple[str, tuple[str, ...]]] = set()  # (distribution, extras) taken
    todo = [(dist, extras)]
    while todo:
        name, ex = todo.pop()
        key = norm(name)
        if (key, ex) in seen:
            continue
        seen.add((key, ex))
        try:
            reqs = md.distribution(name).requires or []
        except md.PackageNotFoundError:
            continue
        for line in reqs:
            r = Requirement(line)
            if r.marker is None or any(r.marker.evaluate({"extra": e}) for e in (ex or ("",))):
                todo.append((r.name, tuple(sorted(r.extras))))
    return {k for k, _ in seen}


#: Packages a uavplan process imports when they are installed although it needs none of them:
#: numba's first compile or cache load imports scipy for its BLAS check (~0.2 s of a warm start).
#: This venv may hold it for the bench extra (python-motion-planning needs it); a README install
#: (``pip install -e ".[test]"``) has none.
OPTIONAL_IMPORTS = ("scipy",)


def readme_hidden() -> tuple[str, ...]:
    """Those of :data:`OPTIONAL_IMPORTS` that this venv holds but a README install would not: the
    ones :func:`cold_start` hides from its processes (an empty tuple when the README's own extras
    bring them)."""
    import importlib.util

    closure = _installed_closure("uavplan", ("test",))
    return tuple(m for m in OPTIONAL_IMPORTS
                 if importlib.util.find_spec(m) is not None and (closure is None or m not in closure))


def _hiding(modules: tuple[str, ...], into: str) -> dict[str, str]:
    """Env for a fresh process (and its children) in which importing ``modules`` fails as if they
    were not installed: a ``sitecustomize`` in ``into``, first on ``PYTHONPATH``."""
    if not modules:
        return {}
    Path(into, "sitecustomize.py").write_text(
        "# benchmarks.fresh: as a README install, which lacks these (an import of them fails)\n"
        "import sys\n" + "".join(f"sys.modules.setdefault({m!r}, None)\n" for m in modules))
    return {"PYTHONPATH": into}


def _child_env(env_extra: dict[str, str]) -> dict[str, str]:
    """This process's environment with ``env_extra``, the project's root on ``PYTHONPATH`` (after
    a ``PYTHONPATH`` of ``env_extra``'s, before this process's)."""
    env = dict(os.environ)
    env_extra = dict(env_extra)
    first = [env_extra.pop("PYTHONPATH")] if env_extra.get("PYTHONPATH") else []
    env["PYTHONPATH"] = os.pathsep.join(first + [str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.update(env_extra)
    return env


def _timed(argv: list[str], env_extra: dict[str, str], timeout: float = 600) -> dict:
    """Run ``argv`` in a fresh process: wall seconds, CPU seconds (user + sys, its children included), exit code.
    A ``PYTHONPATH`` in ``env_extra`` goes first, before the project's root."""
    import resource

    env = _child_env(env_extra)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = {"wall_s": wall, "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
           "exit": p.returncode}
    if p.returncode != 0:
        out["error"] = " | ".join((p.stderr or p.stdout).strip().splitlines()[-3:])
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if lines:
        out.update(json.loads(lines[-1]))
    return out


def cold_start(*, rounds: int = 1) -> dict:
    """Issue #11's figures, ``rounds`` times each on a new empty numba cache (temporary ``NUMBA_CACHE_DIR``).

    Per round: ``uavplan plan`` (the CLI default: random 50×50, Phi*, traced, recorded) on
    the empty cache — the first run after install; the same again (warm); ``uavplan plan
    --no-record`` (warm); and a warm ``import planners`` + first ``plan()`` in a script.
    Every process runs as in a README install: without :func:`readme_hidden`'s packages
    (``out["hidden"]``). The three warm ones are timed again as this venv has it (``*_venv``:
    with them, when some are hidden).
    """
    cli = [sys.executable, "-m", "tools.cli", "plan"]
    hidden = readme_hidden()
    out: dict = {"load": _load(), "rounds": [], "hidden": list(hidden)}
    for _ in range(rounds):
        with tempfile.TemporaryDirectory(prefix="uavplan-numba-") as cache, \
                tempfile.TemporaryDirectory(prefix="uavplan-numba-") as cache2, \
                tempfile.TemporaryDirectory(prefix="uavplan-runs-") as runs, \
                tempfile.TemporaryDirectory(prefix="uavplan-site-") as site:
            venv = {"NUMBA_CACHE_DIR": cache, "UAVPLAN_FIRST_RUN": ""}
            env = {**venv, **_hiding(hidden, site)}
            r = {"cli_cold": _timed(cli + ["--out", runs], env)}
            r["background_s"] = _background_done(env, r["cli_cold"])
            for key, argv in (("cli_warm", cli + ["--out", runs]), ("cli_warm_no_record", cli + ["--no-record"]),
                              ("library_warm", [sys.executable, "-c", _LIBRARY_FIRST_PLAN])):
                r[key] = _timed(argv, env)
                if hidden:  # right after it, so both see the machine alike
                    r[key + "_venv"] = _timed(argv, venv)
            # the same first plan waiting for numba (no Python run): what a plan over tools.first_run's budget costs
            r["cli_cold_compiled"] = _timed(cli + ["--out", runs], {**env, "NUMBA_CACHE_DIR": cache2,
                                                                    "UAVPLAN_FIRST_RUN": "compile"})
            out["rounds"].append(r)
    out["load_after"] = _load()
    return out


_COMPILER_LOCK = "from tools.first_run import compiler_lock, shared_locks; print(compiler_lock(shared_locks()))"


def _background_done(env_extra: dict[str, str], first: dict, timeout: float = 600) -> float | None:
    """Seconds from the start of the first plan (``first``, :func:`_timed`'s) until its background compiler is done.

    The compiler's lock file is found once (a process with the plan's cache), then its lock
    polled from here: no process started per poll beside the compiler being timed.
    """
    from tools.compile_note import _locked_elsewhere

    env = _child_env(env_extra)
    t0 = time.perf_counter() - first.get("wall_s", 0.0)
    lock = subprocess.run([sys.executable, "-c", _COMPILER_LOCK], env=env, capture_output=True, text=True,
                          check=True).stdout.strip()
    while time.perf_counter() - t0 < timeout:
        if not _locked_elsewhere(lock):
            return time.perf_counter() - t0
        time.sleep(0.1)
    return None


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def cold_start_targets(d: dict) -> list[tuple[str, str, str, bool | None]]:
    """``(target, measured, threshold, pass)`` rows of :func:`cold_start`'s result (medians over its rounds)."""
    import statistics

    rows = []
    hidden = d.get("hidden") or []
    venv = f"the same with this venv's {', '.join(hidden)} (the bench extra's; numba imports it)"
    for key, what, limit in (
        ("cli_cold", "first `uavplan plan` after install (empty numba cache, CLI default, recording; "
                     "the kernels' Python code while numba compiles in the background)", COLD_TARGET_S),
        ("cli_cold_compiled", "the same, waiting for numba (`UAVPLAN_FIRST_RUN=compile`; a plan over the Python budget)",
         None),
        ("library_warm", "warm `import planners` + first `plan()` (fresh process, cache filled)", WARM_TARGET_S),
        ("library_warm_venv", f"  {venv}", None),
        ("cli_warm", "warm `uavplan plan` (fresh process, cache filled, recording)", WARM_TARGET_S),
        ("cli_warm_venv", f"  {venv}", None),
        ("cli_warm_no_record", "warm `uavplan plan --no-record` (fresh process, cache filled)", WARM_TARGET_S),
        ("cli_warm_no_record_venv", f"  {venv}", None),
    ):
        if key not in d["rounds"][0]:  # the *_venv rows: only when some package was hidden
            continue
        ms = [r[key] for r in d["rounds"]]
        bad = [m["error"] for m in ms if "error" in m]
        if bad:
            rows.append((what, f"error: {bad[0][:80]}", "-" if limit is None else f"≤ {limit:g} s", None))
            continue
        wall = statistics.median(m["wall_s"] for m in ms)
        cpu = statistics.median(m["cpu_s"] for m in ms)
        rows.append((what, f"{wall:.2f} s wall, {cpu:.2f} s CPU (median of {len(ms)})",
                     "-" if limit is None else f"≤ {limit:g} s", None if limit is None else wall <= limit))
        if key == "cli_cold":
            bg = [r.get("background_s") for r in d["rounds"]]
            done = [b for b in bg if b is not None]
            rows.append(("  its background compiler, from the plan's start until numba's cache holds every kernel",
                         f"{statistics.median(done):.1f} s wall (median of {len(done)})" if done else "not measured",
                         "-", None))
    return rows


def _python_startup() -> float:
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        ts.append(time.perf_counter() - t0)
    return min(ts)


def memory(*, quick: bool = False) -> list[dict]:
    """Peak RSS of one plan of the longest random512-20-0 scenario, traced and untraced."""
    jobs = [("ours", "phi_star", False), ("ours", "phi_star", True)]
    if not quick:
        jobs = [("ours", a, t) for a in ("a_star", "basic_theta_star", "lazy_theta_star", "phi_star")
                for t in (False, True)] + [("pathplanning", "theta_star", False)]
    res = []
    for lib, algo, trace in jobs:
        r = _spawn(["memory", lib, algo, "1" if trace else "0"])
        r.update({"library": lib, "algorithm": algo, "trace": trace})
        res.append(r)
    return res


def recording(*, quick: bool = False) -> dict:
    """Time and size to record a traced run (Rerun + MCAP) against planning it untraced."""
    return _spawn(["recording", "1" if quick else "0"], timeout=900)


# ============================================================== worker side
def _status_kib(field: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_peak() -> bool:
    """Reset the kernel's peak-RSS mark (VmHWM) of this process: Linux ``clear_refs`` 5."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _peer_case_100():
    from benchmarks.cases import peer_case

    return peer_case(100)


def _worker_firstcall(lib: str) -> dict:
    t0 = time.perf_counter()
    import numpy as np  # noqa: F401

    t_numpy = time.perf_counter() - t0
    out: dict = {"import_numpy_s": t_numpy}
    from benchmarks.cases import COMPARE_WEIGHTS

    if lib == "ours":
        t0 = time.perf_counter()
        import planners
        from planners import plan

        out["import_s"] = time.perf_counter() - t0
        case = _peer_case_100()
        env = planners.Environment(np.where(case.blocked, 100, 0).astype(np.int16), altitude=60, buffer=0)
        calls = {}
        for algo in ("a_star", "basic_theta_star", "lazy_theta_star", "phi_star"):
            for trace in (False, True):
                ts = []
                for _ in range(3):
                    t0 = time.perf_counter()
                    plan(env, case.start, case.goal, algorithm=algo, weights=COMPARE_WEIGHTS, trace=trace)
                    ts.append(time.perf_counter() - t0)
                calls[f"{algo}{'+trace' if trace else ''}"] = {"first_s": ts[0], "warm_s": min(ts[1:])}
        out["calls"] = calls
    else:
        from benchmarks.contenders import pathplanning, python_motion_planning

        t0 = time.perf_counter()
        if lib == "pathplanning":
            importlib.import_module("pathplanning")
            cons = [pathplanning("theta_star"), pathplanning("lazy_theta_star")]
        else:
            importlib.import_module("python_motion_planning")
            cons = [python_motion_planning("ThetaStar"), python_motion_planning("LazyThetaStar")]
        out["import_s"] = time.perf_counter() - t0
        case = _peer_case_100()
        calls = {}
        for c in cons:
            fn = c.prepare(case)
            ts = []
            for _ in range(3):
                t0 = time.perf_counter()
                fn()
                ts.append(time.perf_counter() - t0)
            calls[c.algorithm] = {"first_s": ts[0], "warm_s": min(ts[1:])}
        out["calls"] = calls
    out["in_process_s"] = time.perf_counter() - _T0
    return out


def _longest_512():
    from planners.grid import read_scenarios

    sc = max(read_scenarios("random512-20-0"), key=lambda s: s.optimal_length)
    return sc


def _worker_memory(lib: str, algo: str, trace: bool) -> dict:
    import gc
    import resource
    import tracemalloc

    import numpy as np

    from benchmarks.cases import COMPARE_WEIGHTS

    sc = _longest_512()
    out: dict = {"scenario": {"start": sc.start, "goal": sc.goal, "optimal_length": sc.optimal_length}}
    if lib == "ours":
        from planners import Environment, plan

        env = Environment.from_movingai("random512-20-0", buffer=0)
        tiny = Environment(np.zeros((8, 8), dtype=np.int16), buffer=0)

        def run():
            return plan(env, sc.start, sc.goal, algorithm=algo, weights=COMPARE_WEIGHTS, trace=trace)

        plan(tiny, (0, 0), (7, 7), algorithm=algo, weights=COMPARE_WEIGHTS, trace=trace)  # load the kernel
    else:
        from benchmarks.cases import Case
        from benchmarks.contenders import pathplanning
        from planners import Environment

        env = Environment.from_movingai("random512-20-0", buffer=0)
        blocked = ~env.passable
        fn = pathplanning(algo).prepare(Case("m", blocked, sc.start, sc.goal))
        tiny = pathplanning(algo).prepare(Case("t", np.zeros((8, 8), bool), (0, 0), (7, 7)))
        tiny()

        def run():
            return fn()

    gc.collect()
    base = _status_kib("VmRSS")
    maxrss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    reset = _reset_peak()
    r = run()
    peak = _status_kib("VmHWM") if reset else None
    maxrss_after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    out.update({
        "baseline_rss_kib": base,
        "peak_rss_kib": peak,
        "hwm_reset": reset,
        "maxrss_before_kib": maxrss_before,
        "maxrss_after_kib": maxrss_after,
    })
    del r
    gc.collect()
    tracemalloc.start()
    r = run()
    _, tm_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out["tracemalloc_peak_bytes"] = tm_peak
    if lib == "ours":
        out["expanded"] = int(r.expanded)
        out["found"] = bool(r.found)
        if r.trace is not None:
            tr = r.trace
            out["trace_events"] = len(tr)
            out["trace_bytes"] = int(sum(getattr(tr, k).nbytes for k in ("step", "kind", "cell", "parent", "g", "f")))
    return out


def _worker_recording(quick: bool) -> dict:
    import statistics

    from benchmarks.cases import PAPER_WEIGHTS, paper_env
    from planners import plan

    out: dict = {"available": False}
    try:
        t0 = time.perf_counter()
        import uavlog

        record_run = uavlog.record_run
        from planners.run import make_run

        out["import_uavlog_s"] = time.perf_counter() - t0
    except Exception as exc:
        out["reason"] = f"{type(exc).__name__}: {exc}"
        return out
    configs = [("paper 100x100 seed 0", *paper_env(100, 0), "phi_star", PAPER_WEIGHTS)]
    if not quick:
        from planners import Environment

        sc = _longest_512()
        configs.append(("random512-20-0 longest", Environment.from_movingai("random512-20-0", buffer=0),
                        sc.start, sc.goal, "phi_star", (1.0, 1.0, 0.0)))
    rows = []
    for name, env, s, g, algo, w in configs:
        reps = 1 if name.startswith("random512") else 3  # one 512 recording takes about a minute
        row: dict = {"config": name, "algorithm": algo, "weights": w}
        try:
            plan(env, s, g, algorithm=algo, weights=w)
            plan(env, s, g, algorithm=algo, weights=w, trace=True)
            ts = []
            for _ in range(5):
                t0 = time.perf_counter()
                plan(env, s, g, algorithm=algo, weights=w)
                ts.append(time.perf_counter() - t0)
            row["plan_untraced_s"] = statistics.median(ts)
            ts = []
            for _ in range(5):
                t0 = time.perf_counter()
                res = plan(env, s, g, algorithm=algo, weights=w, trace=True)
                ts.append(time.perf_counter() - t0)
            row["plan_traced_s"] = statistics.median(ts)
            row["trace_events"] = len(res.trace) if res.trace is not None else 0
            t0 = time.perf_counter()
            run = make_run(env, s, g, algorithm=algo, weights=w, trace=True)
            row["make_run_first_s"] = time.perf_counter() - t0  # may compile smoothing/validator kernels
            t0 = time.perf_counter()
            run = make_run(env, s, g, algorithm=algo, weights=w, trace=True)
            row["make_run_s"] = time.perf_counter() - t0
            row["make_run_timing"] = dict(run.timing)
            rec, sizes = [], None
            for _ in range(reps):
                with tempfile.TemporaryDirectory(prefix="uavplan-rec-") as d:
                    t0 = time.perf_counter()
                    rrd, mcap = record_run(run, d)
                    rec.append(time.perf_counter() - t0)
                    sizes = {"rrd_bytes": Path(rrd).stat().st_size, "mcap_bytes": Path(mcap).stat().st_size}
            row["record_s"] = statistics.median(rec)
            row.update(sizes or {})
            row.update(_split_record(run))
        except Exception as exc:
            row["error"] = f"{type(exc).__name__}: {exc}"
        rows.append(row)
    out["available"] = any("error" not in r for r in rows)
    if not out["available"]:
        out["reason"] = "; ".join(r["error"] for r in rows)
    out["rows"] = rows
    return out


def _split_record(run) -> dict:
    """The two halves of ``record_run`` timed apart, when uavlog exposes them (else nothing)."""
    try:
        from uavlog.record import ArchiveWriter, save_rrd
    except ImportError:
        return {}
    out = {}
    with tempfile.TemporaryDirectory(prefix="uavplan-rec-") as d:
        try:
            t0 = time.perf_counter()
            save_rrd(run, Path(d) / "run.rrd")
            out["rrd_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            with ArchiveWriter(Path(d) / "run.mcap") as w:
                w.write_run(run)
            out["mcap_s"] = time.perf_counter() - t0
        except Exception as exc:  # the split is a bonus; record_run's total stands
            out["split_error"] = f"{type(exc).__name__}: {exc}"
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.fresh", description=__doc__)
    ap.add_argument("worker", choices=["coldstart", "firstcall", "memory", "recording"],
                    help="coldstart: measure and print issue #11's figures (the others are workers)")
    ap.add_argument("args", nargs="*")
    a = ap.parse_args(argv)
    if a.worker == "coldstart":
        d = cold_start(rounds=int(a.args[0]) if a.args else 1)
        for name, measured, limit, ok in cold_start_targets(d):
            print(f"{'n/a' if ok is None else 'PASS' if ok else 'MISS'}  {name}: {measured} (target {limit})")
        print(f"load average before / after: {d['load']} / {d['load_after']}")
        return 0
    if a.worker == "firstcall":
        out = _worker_firstcall(a.args[0])
    elif a.worker == "memory":
        out = _worker_memory(a.args[0], a.args[1], a.args[2] == "1")
    else:
        out = _worker_recording(a.args[0] == "1")
    print(json.dumps(out, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
