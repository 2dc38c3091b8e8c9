"""Issue #11's "after the search" ratio, measured in one process: the same ``Run.timing`` phases a
campaign archives in ``/run/timing`` (what ``benchmarks.campaign_throughput`` reads back from the
archive), without the pool, the encoding and the archive around them.

The default campaign's items (``CampaignConfig(envs=N)``, sizes 30/50/100, every approach) are
run through :func:`planners.campaign_items.compute_item`, the very function a campaign worker
calls, ``--rounds`` times after a warm-up round (so no run loads compiled code: every run is
steady). Printed: the summed after-search phases over the summed search time, both denominators
(``search_s``, the search kernel: the issue's measure, see
:func:`benchmarks.campaign_throughput.after_search_ratio`; and ``search_wall_s``, the ``plan()`` call),
per round and their median, against the issue's 3x and this round's 2.5x goal; the per-size means of the
phases; the load, since the machine may be shared (the ratio is of times measured alike, in the
same process, so it moves less than the absolute figures).

    python -m benchmarks.after_search              # 200 environments per size (600 runs), 3 rounds
    python -m benchmarks.after_search --envs 100 --rounds 5
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict

import numpy as np

from planners.campaign_items import CampaignConfig, compute_item, items

from .campaign_throughput import AFTER_SEARCH, AFTER_SEARCH_TARGET, PHASES

#: This round's goal for the ratio (a margin under the issue's 3x).
GOAL = 2.5


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    cfg = CampaignConfig(envs=args.envs)
    its = items(cfg)
    for it in its[:: max(1, len(its) // 20)]:  # warm-up: load (or compile) every kernel
        compute_item(cfg, it)
    ratios: dict[str, list[float]] = {"search_wall_s": [], "search_s": []}
    per_group: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    cpu = []
    load0 = os.getloadavg()[0]
    for r in range(args.rounds):
        sums = dict.fromkeys(PHASES + ("search_s",), 0.0)
        c = time.process_time()
        for it in its:
            for run in compute_item(cfg, it):
                if "search_s" not in run.timing:  # an environment without a start and goal
                    continue
                for k in sums:
                    sums[k] += run.timing[k]
                if r == 0:
                    for k in (*PHASES, "search_s"):
                        per_group[run.config["group"]][k].append(run.timing[k])
        cpu.append(time.process_time() - c)
        after = sum(sums[k] for k in AFTER_SEARCH)
        for denom in ratios:
            ratios[denom].append(after / sums[denom])
        print(f"round {r + 1}: after search {after:.3f} s / search_wall_s {sums['search_wall_s']:.3f} s = "
              f"{ratios['search_wall_s'][-1]:.2f}x; / search_s {sums['search_s']:.3f} s = {ratios['search_s'][-1]:.2f}x"
              f"; process CPU {cpu[-1]:.2f} s")
    print(f"{len(its)} runs a round, {args.rounds} rounds, load {load0:.2f} -> {os.getloadavg()[0]:.2f} "
          f"({os.cpu_count()} cores)")
    print(f"{'group':>8} {'runs':>5} " + " ".join(f"{p.removesuffix('_s'):>12}" for p in (*PHASES, "search_s"))
          + "   (mean ms per run, round 1)")
    for g, d in per_group.items():
        print(f"{g:>8} {len(d['search_s']):>5} " + " ".join(f"{1e3 * np.mean(d[p]):12.3f}" for p in (*PHASES, "search_s")))
    for denom, vals in ratios.items():
        med = float(np.median(vals))
        verdict = f"target <= {AFTER_SEARCH_TARGET:.0f}x: {'PASS' if med <= AFTER_SEARCH_TARGET else 'MISS'}; " \
                  f"goal <= {GOAL}x: {'PASS' if med <= GOAL else 'MISS'}"
        # which denominator is the issue's: benchmarks.campaign_throughput.after_search_ratio
        verdict += "; issue #11's measure" if denom == "search_s" else "; a lesser figure than the issue's"
        print(f"after search / {denom}, median of {len(vals)} rounds: {med:.2f}x "
              f"(range {min(vals):.2f}-{max(vals):.2f}; {verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
