"""The first-compilation note: read from numba's own cache index, before the work."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.tools.conftest import ROOT

CHECK = "from tools.compile_note import uncached_kernels; print(' '.join(uncached_kernels()))"
COMPILE_ONE = ("import numpy as np; from planners.bezier import _construct_kernel as k; "
               "k(np.zeros((2, 2), dtype=np.int64), np.zeros(0), np.zeros(1, dtype=np.int64))")


def _stdout(code: str, cache: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": cache}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env,
                          timeout=600).stdout


def _py(code: str, cache: str) -> list[str]:
    return _stdout(code, cache).split()


def test_an_empty_cache_lists_every_kernel_and_a_compiled_one_drops_out(tmp_path):
    from tools.compile_note import PLAN_KERNELS

    every = [f"{m}.{f}" for m, f in PLAN_KERNELS]
    assert _py(CHECK, str(tmp_path)) == every
    _py(COMPILE_ONE, str(tmp_path))  # numba compiles it and writes its cache index
    assert _py(CHECK, str(tmp_path)) == [k for k in every if k != "planners.bezier._construct_kernel"]


AFTER_AN_A_STAR_PLAN = """
from planners import Environment, plan
from tools.compile_note import plan_kernels, uncached_kernels
plan(Environment.random(20, 1, keep_clear=((1, 1), (18, 18))), (1, 1), (18, 18), algorithm="a_star")
print(" ".join(k for k in uncached_kernels(plan_kernels("a_star")) if "search" in k), "|",
      " ".join(k for k in uncached_kernels(plan_kernels("phi_star", "segment")) if "search" in k))
"""


def test_each_planners_search_is_cached_apart(tmp_path):
    # the eight search kernels share one cache index file (one closure's code); an A* plan
    # caches A*'s, and Phi*'s still counts as uncached (its entry is told apart by the
    # closure's values, not by the file)
    assert _stdout(AFTER_AN_A_STAR_PLAN, str(tmp_path)).split() == [
        "|", "planners.search_kernel._search_phi_star_segment"]
    from tools.compile_note import plan_kernels

    assert plan_kernels("lazy_theta_star", "segment")[0] == ("planners.search_kernel", "_search_lazy_theta_segment")


def test_the_note_is_printed_once_and_only_when_something_will_compile(monkeypatch, capsys):
    import tools.compile_note as note

    monkeypatch.setattr(note, "_noted", False)
    monkeypatch.setattr(note, "uncached_kernels", lambda kernels=None: [])
    assert note.note_first_compilation() is False and capsys.readouterr().err == ""
    monkeypatch.setattr(note, "uncached_kernels", lambda kernels=None: ["planners.search_kernel._search_phi_star_node"])
    assert note.note_first_compilation() is True
    assert note.note_first_compilation() is False
    assert capsys.readouterr().err.count("compiling the planners with numba") == 1


FIRST_RUN = """
import importlib, json, pkgutil
import planners
import tools.compile_note as note
from planners import Environment, plan
from planners.run import make_run
from planners.unknown import fly

from numba.core import event


class Compiled(event.Listener):  # every compilation numba starts (a cache load is none)
    names = []

    def on_start(self, ev):
        self.names.append(ev.data["dispatcher"].py_func.__qualname__)

    def on_end(self, ev):
        pass


note._spare_cpu = lambda: True  # whatever else the machine is doing meanwhile
start_child = note._start_child
started = []
note._start_child = lambda locks: started.append(start_child(locks, prelude=WATCH.replace("LOG", repr(CHILD_LOG)) + CHILD_EXTRA)) or started[-1]
exec(WATCH.replace("LOG", repr(PARENT_LOG)))  # the same listener here (its log written at exit: read below)
out = {"child_ok": note.prepare_plan_kernels(), "child_kind": [type(c).__name__ for c in started]}
out["compiled_by_the_parent"] = list(_compiled)
env = Environment.random(50, 7, keep_clear=((5, 5), (45, 45)))
with event.install_listener("numba:compile", Compiled()):
    make_run(env, (5, 5), (45, 45))  # what `uavplan plan` does next
out["compiled_by_the_run"] = Compiled.names
out["approach"] = {}
for module, name in note.APPROACH_KERNELS:
    st = getattr(importlib.import_module(module), name).stats
    out["approach"][f"{module}.{name}"] = [sum(st.cache_hits.values()), sum(st.cache_misses.values())]
if EVERY_PLANNER:
    for algorithm in ("a_star", "basic_theta_star", "lazy_theta_star", "phi_star"):
        for risk in ("node", "segment"):
            for trace in (False, True):
                plan(env, (5, 5), (45, 45), algorithm=algorithm, risk=risk, trace=trace)
    for trace in (False, True):
        fly(env, (5, 5), (45, 45), sensor_radius=6.0, trace=trace)  # Incremental Phi*
out["entries"] = {}
for m in pkgutil.iter_modules(planners.__path__):
    mod = importlib.import_module("planners." + m.name)
    for k, v in vars(mod).items():
        if hasattr(v, "_cache") and getattr(v, "__module__", None) == mod.__name__:
            out["entries"][f"{mod.__name__}.{k}"] = len(note._cache_entries(v))
print(json.dumps(out))
"""


#: Records every function numba compiles in this process, with its argument types (``_compiled``),
#: written as JSON to LOG at exit.
WATCH = """
import atexit, json
from numba.core import event as _event
_compiled = []
class _Watch(_event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        _compiled.append(f.__module__ + "." + f.__qualname__ + str(tuple(ev.data["args"])))
    def on_end(self, ev):
        pass
_event.register("numba:compile", _Watch())
atexit.register(lambda: open(LOG, "w").write(json.dumps(_compiled)))
"""


def _first_run(tmp_path, child_extra: str = "", every_planner: bool = True) -> tuple[dict, list[str]]:
    """FIRST_RUN on an empty cache (its child runs ``child_extra`` first): its JSON, and what the child compiled.

    ``every_planner``: then plan with every planner, risk model and trace setting, and Incremental
    Phi*, so that every search kernel is in the cache for :func:`_one_signature_each` (~20 s of
    compilation: once per suite is enough, the same code compiled by the same process)."""
    child_log = tmp_path / "child.json"
    head = (f"CHILD_LOG = {str(child_log)!r}; PARENT_LOG = {str(tmp_path / 'parent.json')!r}; WATCH = {WATCH!r}; "
            f"CHILD_EXTRA = {child_extra!r}; EVERY_PLANNER = {every_planner!r}\n")
    out = json.loads(_stdout(head + FIRST_RUN, str(tmp_path / "cache")).splitlines()[-1])
    return out, json.loads(child_log.read_text()) if child_log.exists() else []


def test_a_first_plan_compiles_each_kernel_once_shared_by_two_processes(tmp_path):
    # On an empty cache, prepare_plan_kernels shares the compilation out between this
    # process (the search, then steps from the end of the list) and a child (the
    # smoothing, validation and metrics steps from the front): no function of planners is
    # compiled by both, both do some of the approach kernels' work, and the run that
    # follows compiles nothing (a compilation there means that a step compiled other
    # argument types than a run's, or that a kernel was left out).
    # Then every planner, traced or not, and Incremental Phi*: numba's cache index of each
    # kernel and helper — written by whichever process compiled it — holds one signature
    # (a literal or an int32 argument would add a second, compiled again on a first run).
    from tools.compile_note import APPROACH_KERNELS

    out, child = _first_run(tmp_path)
    parent = out["compiled_by_the_parent"]
    assert out["child_ok"] is True
    assert out["child_kind"] == ["_Forked"]  # Linux, one thread: forked, numba already imported and set up
    assert out["compiled_by_the_run"] == []
    ours = lambda names: [n for n in names if n.startswith("planners.")]  # noqa: E731 - numba's own overloads are per process
    assert len(set(ours(parent))) == len(ours(parent)) and len(set(ours(child))) == len(ours(child))
    assert not set(ours(parent)) & set(ours(child)), set(ours(parent)) & set(ours(child))
    name = lambda names: {n.split("(")[0] for n in names}  # noqa: E731
    # the search of the first plan's planner and risk model (Phi*, node risk: one of the eight
    # kernels, once — the duplicate check above), with Phi*'s own bound update
    assert "planners.search_kernel._search_phi_star_node" in name(parent)
    assert "planners.search_kernel._update_bounds" in name(parent)
    assert "planners.bezier._construct_kernel" in name(child)
    # and the two kernels the recording calls after the run (tools.compile_note._recording_steps)
    assert {"planners.bezier._evaluate", "planners.validate._rounding_classes"} <= name(parent) | name(child)
    approach = {f"{m}.{n}" for m, n in APPROACH_KERNELS}
    assert approach <= name(parent) | name(child) and approach & name(child)
    # each approach kernel: loaded by the run (a hit) or compiled here during prepare, never compiled by the run
    assert out["approach"] and all(hits + misses >= 1 for hits, misses in out["approach"].values()), out["approach"]
    assert {k for k, (hits, misses) in out["approach"].items() if misses} == approach & name(parent)
    _one_signature_each(out)


def _one_signature_each(out: dict, every_planner: bool = True) -> None:
    compiled = {k: n for k, n in out["entries"].items() if n}
    if every_planner:
        searches = {f"planners.search_kernel._search_{a}_{r}" for a in ("a_star", "basic_theta", "lazy_theta",
                                                                         "phi_star")
                    for r in ("node", "segment")}  # one kernel per planner and risk model, each planned above
        assert searches | {"planners.search_kernel._emit", "planners.validate._push",
                           "planners.line_of_sight._walk", "planners.incremental_phi_star._relax"} <= set(compiled)
    else:  # the first plan's: its search, and the approach kernels with their callees
        assert {"planners.search_kernel._search_phi_star_node", "planners.validate._judge_kernel",
                "planners.validate._push", "planners.metrics._metrics_kernel"} <= set(compiled)
    # deliberate pairs (docs/design.md): the line-of-sight walk for transposed = False and True;
    # the heap helpers for the hot loop's int32 index beside an int64 (or literal 0) one
    pairs = {"planners.line_of_sight._walk", "planners.search_kernel._sift_up", "planners.search_kernel._sift_down"}
    assert compiled == {k: 2 if k in pairs else 1 for k in compiled}


#: The child ends itself (exit status 9, no clean-up) when it starts compiling the sampling
#: kernel: inside the lock of that kernel, after writing the construction to the cache.
DIE_COMPILING = """
import os
class _Die(_event.Listener):
    def on_start(self, ev):
        if ev.data["dispatcher"].py_func.__qualname__ == "_sample_kernel":
            os._exit(9)
    def on_end(self, ev):
        pass
_event.register("numba:compile", _Die())
"""


def test_a_child_that_dies_compiling_still_leaves_a_correct_first_run(tmp_path):
    # The child dies holding a kernel's lock: this process must not wait for it forever,
    # must compile what it left (the locks of a dead process are released), and the run
    # must find every kernel, once each, in the cache.
    from tools.compile_note import APPROACH_KERNELS

    out, child = _first_run(tmp_path, DIE_COMPILING, every_planner=False)  # the other planners: the test above
    assert out["child_ok"] is False
    assert out["compiled_by_the_run"] == []
    parent = {n.split("(")[0] for n in out["compiled_by_the_parent"]}
    left = {f"{m}.{n}" for m, n in APPROACH_KERNELS} - {"planners.bezier._construct_kernel"}
    assert left <= parent  # what the child never finished, this process compiled
    assert "planners.bezier._construct_kernel" not in parent  # the child's, loaded from the cache
    _one_signature_each(out, every_planner=False)


FORKED = """
import atexit, sys
import tools.compile_note as note
atexit.register(lambda: open(sys.argv[1], "a").write("exit handler\\n"))
child = note._start_child(sys.argv[2], prelude="print('to stdout'); import sys; sys.stderr.write('to stderr'); raise SystemExit(0)")
print(type(child).__name__, child.wait(), child.wait())
"""


def test_a_forked_child_keeps_off_the_terminal_and_out_of_the_parents_exit(tmp_path):
    # The child (forked) writes nothing to this process's streams, runs none of its exit
    # handlers, and a child whose work fails (here its prelude, even with SystemExit(0))
    # ends with status 1 instead of returning into the caller's code.
    handlers = tmp_path / "handlers.txt"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-c", FORKED, str(handlers), str(tmp_path)], capture_output=True, text=True,
                       env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout == "_Forked 1 1\n" and "to stderr" not in p.stderr
    assert handlers.read_text() == "exit handler\n"  # the parent's, once


#: Records in ``starts`` whether ``released[0]`` was set when numba started compiling
#: planners.validate._box_dist; numba's first-compile set-up is done before, so a compile
#: starts at once.
WATCH_BOX_DIST = """
from numba.core import event
import numba
released, starts = [False], []


class Watch(event.Listener):
    def on_start(self, ev):
        if ev.data["dispatcher"].py_func.__name__ == "_box_dist":
            starts.append(released[0])

    def on_end(self, ev):
        pass


event.register("numba:compile", Watch())
numba.njit(lambda x: x + 1)(1)
"""


LOCKS = """
import json, os, sys, threading, time, types, fcntl
import tools.compile_note as note
import planners.validate as v

locks = sys.argv[1]
path = note._lock_path(locks, "planners.validate", "_box_dist")
out = {"locked_before": note._locked_elsewhere(path)}
held = os.open(path, os.O_CREAT | os.O_RDWR)  # another holder (flock: per open file, so in-process too)
fcntl.flock(held, fcntl.LOCK_EX)
out["held"] = note._locked_elsewhere(path)
ran = []
sys.modules["fake_kernels"] = types.SimpleNamespace(done=types.SimpleNamespace(signatures=["x"]),
                                                    locked=types.SimpleNamespace(signatures=[]),
                                                    other=types.SimpleNamespace(signatures=[]))
other = os.open(note._lock_path(locks, "fake_kernels", "locked"), os.O_CREAT | os.O_RDWR)
fcntl.flock(other, fcntl.LOCK_EX)
note._take_steps([("fake_kernels", n, lambda n=n: ran.append(n)) for n in ("done", "locked", "other")], locks)
out["ran"] = ran  # the compiled kernel and the locked one skipped
def fails():
    raise ValueError("a broken step")
note._take_steps([("fake_kernels", "other", fails)], locks, tolerant=True)  # the parent goes on
try:
    note._take_steps([("fake_kernels", "other", fails)], locks)
    out["child_fails"] = False
except ValueError:
    out["child_fails"] = True
from numba.core import event
""" + WATCH_BOX_DIST + """with note._compile_locks(locks):
    out["guarded"] = "compile" in vars(v._box_dist)
    t = threading.Thread(target=v._box_dist, args=(0.5, 0.5, 1, 1))
    t.start()
    time.sleep(1.0)
    released[0] = True
    os.close(held)  # released: it compiles now
    t.join(120)
    out["compiled_after_release"] = starts == [True] and len(v._box_dist.signatures) == 1
import planners.compile_lock as cl
out["restored"] = cl.override is None  # the functions' own lock directory again (they stay guarded)
print(json.dumps(out))
"""


def test_a_locked_function_is_skipped_as_a_step_and_waited_for_as_a_callee(tmp_path):
    # _compile_locks: numba's compile of a planners function waits while another holder has
    # its lock, then goes on; a step whose kernel is locked (or compiled here) is skipped.
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-c", LOCKS, str(tmp_path)], capture_output=True, text=True, env=env,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.splitlines()[-1]) == {"locked_before": False, "held": True, "ran": ["other"], "guarded": True,
                                                     "compiled_after_release": True, "restored": True,
                                                     "child_fails": True}


#: numba's compile of a planners function waits for another holder of its lock in the default
#: lock directory (planners.compile_lock), in any process: no context, no first plan.
DEFAULT_LOCK = """
import fcntl, json, os, threading, time
import numba
from numba.core import event
import planners.validate as v
from planners.compile_lock import _cache_path, lock_dir, lock_path

path = lock_path(lock_dir(_cache_path(v._box_dist)), "planners.validate", "_box_dist")
held = os.open(path, os.O_CREAT | os.O_RDWR)  # another process compiling it (flock: per open file)
fcntl.flock(held, fcntl.LOCK_EX)
""" + WATCH_BOX_DIST + """t = threading.Thread(target=v._box_dist, args=(0.5, 0.5, 1, 1))
t.start()
time.sleep(1.0)
released[0] = True
os.close(held)
t.join(120)
print(json.dumps({"waited": starts == [True], "compiled": len(v._box_dist.signatures)}))
"""


def test_every_process_compiles_a_planners_function_under_its_lock(tmp_path):
    # A background compiler fills the cache while the user plans, runs a campaign or the
    # tests: two processes compiling one function into one cache could give one
    # signature's index entry the other's machine code. Here the lock is held by another
    # open file, and numba starts compiling only once it is released.
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-c", DEFAULT_LOCK], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.splitlines()[-1]) == {"waited": True, "compiled": 1}


def test_a_child_only_with_a_cpu_to_spare(monkeypatch):
    import tools.compile_note as note

    # idle CPUs measured now (or, where they cannot be read, CPUs less the 1-minute load)
    for cpus, idle, spare in ((2, 1.7, True), (2, 1.2, False), (2, 0.5, False), (1, 1.0, False), (4, 1.5, True),
                              (4, 1.2, False), (2, 4.0, True)):
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid, n=cpus: set(range(n)))
        monkeypatch.setattr(note, "_idle_cpus", lambda v=idle: v)
        monkeypatch.setattr(os, "getloadavg", lambda: pytest.fail("the load average is only the fallback"))
        assert note._spare_cpu() is spare, (cpus, idle)
    monkeypatch.setattr(note, "_idle_cpus", lambda: None)
    for cpus, load, spare in ((2, 0.3, True), (2, 0.8, False), (1, 0.0, False), (4, 2.5, True), (4, 2.8, False)):
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid, n=cpus: set(range(n)))
        monkeypatch.setattr(os, "getloadavg", lambda v=load: (v, v, v))
        assert note._spare_cpu() is spare, (cpus, load)


def test_idle_cpus_reads_the_machine_now(monkeypatch):
    import tools.compile_note as note

    if note._cpu_times() is None:
        pytest.skip("no /proc/stat")
    idle = note._idle_cpus(0.2)
    assert idle is not None and 0.0 <= idle <= os.cpu_count() + 1e-9
    # /proc/stat's first line: user nice system idle iowait irq softirq steal guest guest_nice
    assert note._parse_cpu_line("cpu  300 20 80 500 40 10 30 20 70 5\n") == (540.0, 1000.0)
    # hand-worked: 50 of 100 jiffies idle over the window on a 4-CPU machine = 2 idle CPUs
    samples = iter([(100.0, 1000.0), (150.0, 1100.0)])
    monkeypatch.setattr(note, "_cpu_times", lambda: next(samples))
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    assert note._idle_cpus(0.0) == 2.0
    samples = iter([(100.0, 1000.0), (100.0, 1000.0)])  # no time passed: cannot tell
    assert note._idle_cpus(0.0) is None


def test_without_a_spare_cpu_this_process_compiles_everything(monkeypatch):
    import planners.search
    import tools.compile_note as note

    warmed = []
    monkeypatch.setattr(note, "_noted", True)  # no note here
    monkeypatch.setattr(note, "uncached_kernels", lambda kernels=None: ["planners.validate._merge"])
    monkeypatch.setattr(note, "_spare_cpu", lambda: False)
    monkeypatch.setattr(note, "_start_child", lambda: pytest.fail("a child was started"))
    monkeypatch.setattr(planners.search, "warmup", lambda *planner: warmed.append(planner))
    assert note.prepare_plan_kernels() is False and warmed == [("phi_star", "node")]
