"""The default campaign's throughput (issue targets: 3 x 1000 environments in under 2 minutes; with its report
in at most 15 s; report, diff and recheck's summary in at most 3 s each; the work after the search at most 3x
the search, summed from the archive's ``/run/timing``: :func:`after_search_ratio`).

Runs the real ``uavplan campaign`` (its report included) with the paper's defaults (or ``--envs N``)
into a temporary archive using every core, watching the peak memory of the campaign process and its
workers; then times ``uavplan report``, ``uavplan diff`` (the archive against a copy) and
``uavplan recheck --summary`` (after one ``uavplan recheck``) on that archive, each a fresh process,
and reads the per-phase wall-clock times that each run keeps in the archive (``Run.timing``) to
say where the time goes. Last, the same campaign again with one worker, the setting of the issue's
own 47x (:func:`one_worker`): its wall time says whether the machine's CPUs run side by side
unhindered, and its archive gives the ratio without a second worker beside each run.

    python -m benchmarks.campaign_throughput            # the full default campaign
    python -m benchmarks.campaign_throughput --envs 100 # a quicker look
    python -m benchmarks.campaign_throughput --slow     # also time report/diff without the summaries
    python -m benchmarks.campaign_throughput --no-one-worker  # without the one-worker campaign
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from planners.campaign_items import CampaignConfig
from uavlog import list_runs, read_runs
from uavlog.campaign_runner import default_workers

PHASES = ("search_wall_s", "smooth_s", "rounding_s", "exact_s", "metrics_s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--keep", metavar="FILE.mcap", help="keep the archive here")
    ap.add_argument("--slow", action="store_true", help="also time report and diff on the slow path (--no-summaries)")
    ap.add_argument("--no-one-worker", action="store_true",
                    help="skip the second campaign, with one worker, whose ratio is the issue's setting")
    args = ap.parse_args(argv)
    cfg = CampaignConfig(envs=args.envs)
    workers = args.workers or default_workers()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.keep) if args.keep else Path(tmp) / "campaign.mcap"
        path.unlink(missing_ok=True)  # a fresh campaign (uavplan campaign refuses to overwrite without --resume)
        camp = campaign_with_report(path, cfg, workers)
        wall = camp["campaign_s"]
        prog = argparse.Namespace(done=len(list_runs(path)))
        size = path.stat().st_size
        tools = tool_times(path, Path(tmp), slow=args.slow)
        t1 = time.perf_counter()
        per_group: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        timings = []
        n = 0
        for run in read_runs(path):
            n += 1
            timings.append(run.timing)
            for k in (*PHASES, "total_s"):
                per_group[run.config["group"]][k].append(run.timing.get(k, 0.0))
        read_s = time.perf_counter() - t1
    target = 120.0
    print(f"campaign: sizes {cfg.sizes} x {cfg.envs} envs, {prog.done} runs, {workers} workers, {os.cpu_count()} cores")
    print(f"wall time: {wall:.1f} s ({prog.done / wall:.1f} runs/s) — target < {target:.0f} s for the default: "
          f"{'PASS' if wall < target else 'MISS'}" + ("" if cfg.envs == 1000 else " (not the full campaign)"))
    print(f"archive: {size / 1e6:.1f} MB ({size / prog.done / 1e3:.1f} kB/run); reading it back: {read_s:.1f} s")
    print_issue11(camp, tools, full=cfg.envs == 1000)
    compute = sum(sum(d["total_s"]) for d in per_group.values())
    print(f"worker compute (sum over runs): {compute:.1f} s = {compute / workers:.1f} s per worker")
    print(f"{'group':>8} {'runs':>5} " + " ".join(f"{p.removesuffix('_s'):>12}" for p in PHASES) + f" {'total':>9}   (mean ms per run)")
    for g, d in per_group.items():
        print(f"{g:>8} {len(d['total_s']):>5} " + " ".join(f"{1e3 * np.mean(d[p]):12.2f}" for p in PHASES)
              + f" {1e3 * np.mean(d['total_s']):9.2f}")
    shares = {p: sum(sum(d[p]) for d in per_group.values()) / compute for p in PHASES}
    print("share of compute: " + ", ".join(f"{p.removesuffix('_s')} {100 * v:.0f} %" for p, v in shares.items())
          + f"; Run assembly: {100 * (1 - sum(shares.values())):.0f} % (archive encoding runs in the workers after this)")
    after_search_ratio(timings)
    if workers > 1 and not args.no_one_worker:
        one_worker(cfg, wall)
    return 0


def one_worker(cfg: CampaignConfig, wall: float) -> None:
    """The same campaign with one worker (``uavplan campaign --workers 1 --no-report``): its
    wall time against ``wall`` (the one with every core), and :func:`after_search_ratio` of its
    archive. Issue #11's 47x was read from a one-worker campaign's archive. With two workers
    on two CPUs that share a core, each worker's phases run beside the other's, and their wall
    clocks time that contention too; it slows the phases after the search (Python and memory-bound)
    more than the search kernel, so the ratio then rises with it. A one-worker campaign no
    slower than the one with every core is the sign of such a machine state."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "one.mcap"
        out = subprocess.run(_campaign_argv(path, cfg, 1) + ["--no-report"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        if out.returncode != 0:
            raise SystemExit(f"uavplan campaign --workers 1 failed (exit {out.returncode}): {out.stderr.strip()}")
        one = _campaign_seconds(out.stdout)
        timings = [run.timing for run in read_runs(path)]
    r = one / wall
    state = (f"below {SHARED_CORES:g}x: the CPUs are not each a core's worth now, and the figures above time their "
             "contention too" if r < SHARED_CORES else "the CPUs work as cores of their own")
    print(f"one worker (issue #11's own setting; the same campaign, no report): {one:.1f} s against {wall:.1f} s "
          f"with every core, {r:.2f}x ({state})")
    after_search_ratio(timings, label="one worker", measure="issue #11's measure in its one-worker setting")


#: One worker's campaign over every core's below this: the cores do not run side by side unhindered.
SHARED_CORES = 1.3


# ----------------------------------------------------------------- issue #11: campaign + report, summaries, memory
def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *args]


def _vmhwm(pid: int) -> int | None:
    """Peak resident set (VmHWM, kB) of a live process, from /proc."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


def _campaign_argv(path: Path, cfg: CampaignConfig, workers: int) -> list[str]:
    """``uavplan campaign`` of ``cfg``'s sizes and environments into ``path`` with ``workers`` workers."""
    return _cli("campaign", "--out", str(path), "--sizes", ",".join(map(str, cfg.sizes)), "--envs", str(cfg.envs),
                "--workers", str(workers))


def _campaign_seconds(stdout: str) -> float:
    """The campaign's own wall time, from its closing line (nan if missing)."""
    m = re.search(r"campaign archive: .* in ([0-9.]+) s", stdout)
    return float(m.group(1)) if m else float("nan")


def campaign_with_report(path: Path, cfg: CampaignConfig, workers: int) -> dict:
    """``uavplan campaign`` (the real command, its report included) timed from outside, its process tree's
    peak memory sampled from /proc every 50 ms (VmHWM: each process's own peak)."""
    argv = _campaign_argv(path, cfg, workers)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    peaks: dict[int, int] = {}
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            for pid in [proc.pid, *_children(proc.pid)]:
                hwm = _vmhwm(pid)
                if hwm is not None:
                    peaks[pid] = max(peaks.get(pid, 0), hwm)
            time.sleep(0.05)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    out, _ = proc.communicate()
    total = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the campaign process and the workers it reaped
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    done.set()
    t.join()
    if proc.returncode != 0:
        raise SystemExit(f"uavplan campaign failed (exit {proc.returncode}): {out}")
    campaign_s = _campaign_seconds(out)
    parent = peaks.pop(proc.pid, 0)
    return {"total_s": total, "campaign_s": campaign_s, "parent_kb": parent, "workers_kb": sorted(peaks.values()),
            "workers": workers, "cpu_s": cpu}


def _timed(argv: list[str]) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(argv[2:])} failed (exit {r.returncode}): {r.stderr.strip()}")
    return dt


def tool_times(path: Path, tmp: Path, *, slow: bool) -> dict:
    """Fresh-process wall times of report, diff (the archive against a copy) and recheck --summary."""
    other = tmp / "copy.mcap"
    shutil.copyfile(path, other)
    result = tmp / "campaign.recheck.mcap"
    out = {"recheck_s": _timed(_cli("recheck", str(path), "--result", str(result)))}
    out["report"] = _timed(_cli("report", str(path), "--out", str(tmp / "report")))
    out["diff"] = _timed(_cli("diff", str(path), str(other)))
    out["recheck --summary"] = _timed(_cli("recheck", str(path), "--summary", "--result", str(result)))
    if slow:
        out["report --no-summaries"] = _timed(_cli("report", str(path), "--out", str(tmp / "report2"), "--no-summaries"))
        out["diff --no-summaries"] = _timed(_cli("diff", str(path), str(other), "--no-summaries"))
    return out


def print_issue11(camp: dict, tools: dict, *, full: bool) -> None:
    note = "" if full else " (not the full campaign)"
    load = os.getloadavg()[0]
    ok = lambda v, target: "PASS" if v <= target else "MISS"  # noqa: E731
    print(f"campaign + report (uavplan campaign, fresh process): {camp['total_s']:.1f} s (campaign {camp['campaign_s']:.1f} s, "
          f"report and start-up {camp['total_s'] - camp['campaign_s']:.1f} s) — target <= 15 s: "
          f"{ok(camp['total_s'], 15.0)}{note}; load {load:.1f}")
    print(f"  its CPU time (user + sys, the campaign process and its workers): {camp['cpu_s']:.1f} s "
          "(less sensitive to other processes' load than the wall time)")
    for name in ("report", "diff", "recheck --summary"):
        print(f"{name} on that archive (fresh process): {tools[name]:.2f} s — target <= 3 s: {ok(tools[name], 3.0)}{note}")
    for name in ("report --no-summaries", "diff --no-summaries"):
        if name in tools:
            print(f"{name} (the slow path, for comparison): {tools[name]:.2f} s")
    print(f"recheck (re-validating every trajectory, which wrote the result --summary prints): {tools['recheck_s']:.1f} s")
    w = camp["workers_kb"]
    print(f"peak RSS (VmHWM): campaign process {camp['parent_kb'] / 1024:.0f} MB; {len(w)} worker(s) "
          f"{', '.join(f'{k / 1024:.0f}' for k in w)} MB; sum {(camp['parent_kb'] + sum(w)) / 1024:.0f} MB")


# ---- issue #11 "After the search": the work after the search against the search itself ----------------
AFTER_SEARCH = ("smooth_s", "rounding_s", "exact_s", "metrics_s")
AFTER_SEARCH_TARGET = 3.0
#: A run whose plan() call exceeds its search kernel by this much loaded numba's cache (each worker's first,
#: in archives of trees before planners.campaign_items.warm: 0.3-0.7 s). Not less: a run that a busy machine
#: preempted inside plan() for a few milliseconds is a run like the others, and leaving it out would favour
#: the figure (a preemption inside the phases after the search stays in).
CACHE_LOAD_S = 0.100


def after_search_ratio(timings: list[dict[str, float]], label: str = "", measure: str = "issue #11's measure") -> None:
    """Print the summed after-search phases over the summed search time, against issue #11's 3x.

    The issue's measure is over ``search_s``, the search kernel's own time (``runtime_s``): its 47x
    was read from the archive of a 180-run, one-worker campaign, and that campaign, re-run with the
    code of then (afc59c1, on this machine), gives 50-54x over ``search_s`` and 37-39x over
    ``search_wall_s`` (3.3-3.7x with each worker's cache-loading first plan). The ratio over
    ``search_wall_s``, the ``plan()`` call (its checks and result record too), is printed as well,
    a lesser figure.

    A campaign's worker loads every kernel before its first run
    (:func:`planners.campaign_items.warm`), so no run's timing holds a cache load. Archives of
    trees before it have runs that loaded numba's cache: each worker's first plan (its
    ``search_wall_s`` is a load, not a search; those are found and left out of the steady
    figures, printed then beside those of all runs) and the first run of each worker whose
    adaptive approach iterated (its phases after the search hold a 10-50 ms load, which no
    timing tells apart: they stay in)."""
    runs = [t for t in timings if "search_s" in t]
    steady = [t for t in runs if t["search_wall_s"] - t["search_s"] < CACHE_LOAD_S]
    head = f"{label}, " if label else ""
    sets = [(f"{head}all runs", runs)]
    if len(steady) < len(runs):
        sets.append((f"{head}steady ({len(runs) - len(steady)} cache-loading runs left out)", steady))
    for name, sel in sets:
        after = sum(t.get(k, 0.0) for t in sel for k in AFTER_SEARCH)
        for denom in ("search_s", "search_wall_s"):
            search = sum(t[denom] for t in sel)
            ratio = after / search if search > 0 else float("inf")
            verdict = f"target <= {AFTER_SEARCH_TARGET:.0f}x: {'PASS' if ratio <= AFTER_SEARCH_TARGET else 'MISS'}"
            if sel is runs and len(sets) > 1:  # a worker's first plan() loaded numba's cache: not a search time
                judged = "for reference only: the cache loads inflate search_wall_s"
            elif denom == "search_s":
                judged = f"{measure}, {verdict}"
            else:
                judged = f"the plan() call, a lesser figure than the issue's: {verdict}"
            print(f"after search / {denom}, {name}: {after:.3f} s / {search:.3f} s = {ratio:.2f}x ({judged})")


if __name__ == "__main__":
    raise SystemExit(main())
