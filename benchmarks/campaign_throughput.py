"""The default campaign's throughput (issue target: 3 x 1000 environments in under 2 minutes).

Runs ``uavplan campaign`` with the paper's defaults (or ``--envs N``) into a temporary
archive using every core, then reads the per-phase wall-clock times that each run
keeps in the archive (``Run.timing``) to say where the time goes.

    python -m benchmarks.campaign_throughput            # the full default campaign
    python -m benchmarks.campaign_throughput --envs 100 # a quicker look
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from planners.campaign_items import CampaignConfig
from uavlog import read_runs
from uavlog.campaign_runner import default_workers, run_campaign

PHASES = ("search_wall_s", "smooth_s", "rounding_s", "exact_s", "metrics_s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--keep", metavar="FILE.mcap", help="keep the archive here")
    args = ap.parse_args(argv)
    cfg = CampaignConfig(envs=args.envs)
    workers = args.workers or default_workers()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.keep) if args.keep else Path(tmp) / "campaign.mcap"
        t0 = time.perf_counter()
        prog = run_campaign(cfg, path, workers=workers)
        wall = time.perf_counter() - t0
        size = path.stat().st_size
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
    print(f"archive: {size / 1e6:.1f} MB ({size / prog.done / 1e3:.1f} kB/run); writer (this process): {prog.write_s:.1f} s; "
          f"reading it back: {read_s:.1f} s")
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
    return 0


# ---- issue #11 "After the search": the work after the search against the search itself ----------------
AFTER_SEARCH = ("smooth_s", "rounding_s", "exact_s", "metrics_s")
AFTER_SEARCH_TARGET = 3.0
#: A run whose plan() call exceeds its search kernel by this much loaded numba's cache (each worker's first).
CACHE_LOAD_S = 0.010


def after_search_ratio(timings: list[dict[str, float]]) -> None:
    """Print the summed after-search phases over the summed search time, against issue #11's 3x:
    over the search kernel (``search_s``) and over the ``plan()`` call (``search_wall_s``), for
    every run and for the runs that did not load compiled code (whose times are not steady)."""
    runs = [t for t in timings if "search_s" in t]
    steady = [t for t in runs if t["search_wall_s"] - t["search_s"] < CACHE_LOAD_S]
    for name, sel in (("all runs", runs), (f"steady ({len(runs) - len(steady)} cache-loading runs left out)", steady)):
        after = sum(t.get(k, 0.0) for t in sel for k in AFTER_SEARCH)
        for denom in ("search_s", "search_wall_s"):
            search = sum(t[denom] for t in sel)
            ratio = after / search if search > 0 else float("inf")
            verdict = "PASS" if ratio <= AFTER_SEARCH_TARGET else "MISS"
            print(f"after search / {denom}, {name}: {after:.3f} s / {search:.3f} s = {ratio:.2f}x "
                  f"(target <= {AFTER_SEARCH_TARGET:.0f}x): {verdict}")


if __name__ == "__main__":
    raise SystemExit(main())
