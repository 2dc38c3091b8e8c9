"""Where a first plan's numba compilation goes: per kernel, numba's own passes against LLVM.

    python -m benchmarks.compile_profile           # one fresh process, empty numba cache

A fresh process (``NUMBA_CACHE_DIR`` a new temporary directory) compiles what a first
``uavplan plan`` compiles, in one process and in the order a run needs it: the search
(``planners.search.warmup``), then each step of ``planners.run.warm_steps``. numba's event
API times it: every ``numba:compile`` (one function's pipeline, its callees' nested
inside), ``numba:run_pass`` (a pass: bytecode to IR, type inference, lowering — Python
code) and ``numba:llvm_lock`` (numba holds LLVM's lock around every call into LLVM:
optimisation, code generation, linking). Each event's own time (less the events nested in
it) is charged to the step that was running, so the columns of a step add up to its
compile seconds. Also the fixed costs of a fresh process: ``import numba``, ``import
planners.run``, and numba's cache load of everything in a second fresh process.

CPU seconds (``time.process_time``), so that other work on the machine counts less; the
machine's load is printed with them. The event listeners themselves cost about 5 % more.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The measurement, run in a fresh process: prints one JSON line.
_WORKER = r'''
import collections, json, time
c0 = time.process_time()
from numba.core import event
c1 = time.process_time()
import planners.run
from planners.search import warmup
c2 = time.process_time()

stack = []  # [kind, start, nested seconds]
own = collections.defaultdict(float)  # (step, part) -> seconds
passes = collections.defaultdict(float)
functions = collections.Counter()
step_now = ["?"]


class Timer(event.Listener):
    def __init__(self, kind):
        self.kind = kind

    def on_start(self, ev):
        if self.kind == "numba:compile":
            f = ev.data["dispatcher"].py_func
            functions[f.__module__ + "." + f.__qualname__] += 1
        name = (ev.data or {}).get("name", "") if self.kind == "numba:run_pass" else ""
        stack.append([self.kind, name, time.process_time(), 0.0])

    def on_end(self, ev):
        kind, name, t0, nested = stack.pop()
        dt = time.process_time() - t0
        if stack:
            stack[-1][3] += dt
        part = {"numba:compile": "other", "numba:run_pass": "passes", "numba:llvm_lock": "llvm"}[kind]
        own[(step_now[0], part)] += dt - nested
        if kind == "numba:run_pass":
            passes[name.split(" [")[0]] += dt - nested


for kind in ("numba:compile", "numba:run_pass", "numba:llvm_lock"):
    event.register(kind, Timer(kind))
steps = [("search", warmup)] + [(name, step) for _, name, step in planners.run.warm_steps()]
rows = []
for name, step in steps:
    step_now[0] = name
    t = time.process_time()
    step()
    rows.append((name, time.process_time() - t))
print(json.dumps({"import_numba": c1 - c0, "import_planners": c2 - c1, "steps": rows,
                  "parts": {f"{s}|{p}": v for (s, p), v in own.items()}, "passes": passes,
                  "functions": len(functions), "compiles": sum(functions.values())}))
'''

_LOAD = r'''
import json, time
c0 = time.process_time()
import planners.run
from planners.search import warmup
c1 = time.process_time()
warmup(); planners.run.warm_approaches()
print(json.dumps({"load": time.process_time() - c1}))
'''


def _run(code: str, cache: str) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache,
           "PYTHONPATH": str(ROOT) + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else "")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> int:
    load = " ".join(Path("/proc/loadavg").read_text().split()[:3]) if Path("/proc/loadavg").exists() else "?"
    with tempfile.TemporaryDirectory(prefix="uavplan-numba-") as cache:
        d = _run(_WORKER, cache)
        warm = _run(_LOAD, cache)
    parts = d["parts"]
    print(f"compile CPU of a first plan, one process (load average {load})")
    print(f"{'step':<20} {'total s':>8} {'passes s':>9} {'LLVM s':>7} {'pipeline s':>11} {'outside s':>10}")
    tot = [0.0] * 5
    for name, secs in d["steps"]:
        p, ll, o = (parts.get(f"{name}|{k}", 0.0) for k in ("passes", "llvm", "other"))
        row = (secs, p, ll, o, secs - p - ll - o)
        print(f"{name:<20} {row[0]:8.2f} {row[1]:9.2f} {row[2]:7.2f} {row[3]:11.2f} {row[4]:10.2f}")
        tot = [a + b for a, b in zip(tot, row)]
    print(f"{'all':<20} {tot[0]:8.2f} {tot[1]:9.2f} {tot[2]:7.2f} {tot[3]:11.2f} {tot[4]:10.2f}")
    print("(total: the step's CPU; passes: numba's passes, Python (bytecode to IR, typing, lowering); LLVM: inside "
          "LLVM's lock (optimisation, code generation); pipeline: the rest of numba's compile calls; outside: no "
          "compilation running (numba's first-compile set-up, the step's own Python))")
    print(f"{d['compiles']} function compilations, {d['functions']} distinct functions")
    print("numba passes, own seconds: " + ", ".join(
        f"{k} {v:.2f}" for k, v in sorted(d["passes"].items(), key=lambda kv: -kv[1])[:8]))
    print(f"fixed costs of a fresh process: import numba {d['import_numba']:.2f} s, import planners.run "
          f"{d['import_planners']:.2f} s; everything loaded from the cache {warm['load']:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
