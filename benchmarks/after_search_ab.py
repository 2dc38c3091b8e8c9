"""The work after the search, this tree against a git revision: same runs, and what they cost.

The ``planners`` package of ``--against REV`` is extracted to a temporary directory and imported
as another package (``planners_<rev>``), so both trees compute the same default-campaign items
(``CampaignConfig(envs=N)``, sizes 30/50/100, every approach) in this one process:

* **identity**: every run of both trees is compared field by field, recursively — the search
  result, every approach's trajectory (pieces, fractions, iterations, converged flag, history
  steps, driver, and its samples with their pieces and parameters), metrics, the four verdicts —
  arrays by dtype, shape, bytes and read-only flag, floats bit for bit; only ``timing`` and
  ``search.runtime_s`` (wall clocks) are skipped; and every archive message of the two runs
  (``uavlog.archive.encode_run``) byte for byte, but ``/run/timing``. The first difference is
  printed and the script exits 1.
* **cost**, round-robin per item (the order alternating every round), both on the same items:
  (a) the summed after-search ``Run.timing`` phases over ``search_wall_s`` (what
  ``benchmarks.after_search`` and the archive's ``/run/timing`` give), per tree;
  (b) the CPU seconds (``time.process_time``) of the after-search work alone —
  ``make_run``'s own ``_after_search`` on the run's path (a ``PathWork`` and every approach on it;
  for trees before it, their loop of ``_approach``) — per run, and the ratio this tree / REV.

    python -m benchmarks.after_search_ab --against main --envs 100 --rounds 5
    python -m benchmarks.after_search_ab --against 99a647c --envs 300 --rounds 0   # identity only
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from .archive_encoding import load_package

AFTER = ("smooth_s", "rounding_s", "exact_s", "metrics_s")


def _same_float(a: float, b: float) -> bool:
    return (a == b and math.copysign(1.0, a) == math.copysign(1.0, b)) or (a != a and b != b)


#: ``--clearance-tol``: the exact validator's clearances may differ by this much (absolute, or relative
#: above 1 cell), counted in ``_CLEARANCE_DIFFS``; 0 (the default): bit for bit, like every other float.
_CLEARANCE_TOL = [0.0]
_CLEARANCE_DIFFS = [0, 0.0]  # how many differed, the largest difference
#: ``--deviation-tol``: the same for the metrics' ``max_deviation``.
_DEVIATION_TOL = [0.0]
_DEVIATION_DIFFS = [0, 0.0]


def difference(a, b, where: str = "run", skip=("timing",)) -> str | None:
    """Where ``a`` and ``b`` (objects of the two trees) first differ, or None when they are equal."""
    if type(a).__qualname__ != type(b).__qualname__:
        return f"{where}: type {type(a).__qualname__} != {type(b).__qualname__}"
    if isinstance(a, np.ndarray):
        if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
            return f"{where}: arrays differ ({a.dtype}{a.shape} vs {b.dtype}{b.shape})"
        if a.flags.writeable != b.flags.writeable:
            return f"{where}: writeable {a.flags.writeable} != {b.flags.writeable}"
        return None
    if isinstance(a, float):
        if _same_float(a, b):
            return None
        for field, tol, diffs in ((".clearance", _CLEARANCE_TOL, _CLEARANCE_DIFFS),
                                  (".max_deviation", _DEVIATION_TOL, _DEVIATION_DIFFS)):
            if tol[0] > 0.0 and where.endswith(field) and abs(a - b) <= tol[0] * max(1.0, abs(a)):
                diffs[0] += 1
                diffs[1] = max(diffs[1], abs(a - b))
                return None
        return f"{where}: {a!r} != {b!r}"
    if isinstance(a, (tuple, list)):
        if len(a) != len(b):
            return f"{where}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = difference(x, y, f"{where}[{i}]")
            if d:
                return d
        return None
    if isinstance(a, dict):
        if list(a) != list(b):
            return f"{where}: keys {list(a)} != {list(b)}"
        for k in a:
            d = difference(a[k], b[k], f"{where}[{k!r}]")
            if d:
                return d
        return None
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            if f.name in skip:
                continue
            d = difference(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}",
                           skip=("runtime_s",) if f.name == "search" else ())
            if d:
                return d
        if type(a).__qualname__ == "Trajectory":  # the samples the verdicts were judged on
            for what in ("sample", "sample_params", "arc_lengths"):
                d = difference(getattr(a, what)(), getattr(b, what)(), f"{where}.{what}()")
                if d:
                    return d
        return None
    if type(a).__name__ == "Environment":
        return difference(a.elevation, b.elevation, f"{where}.elevation") or \
            (None if (a.altitude, a.buffer) == (b.altitude, b.buffer) else f"{where}: altitude/buffer")
    return None if a == b else f"{where}: {a!r} != {b!r}"


def encoded_difference(a: list, b: list, old_name: str) -> str | None:
    """Where the archive messages of runs ``a`` (tree ``old_name``) and ``b`` first differ, but for
    ``/run/timing`` (wall clocks): this tree's ``uavlog.archive.encode_run`` of both, the old tree's
    dataclass names read as this tree's."""
    from uavlog.archive import encode_run

    prefix = old_name.encode() + b"."
    for ra, rb in zip(a, b):
        ma, mb = encode_run(ra).messages, encode_run(rb).messages
        if [m[:2] for m in ma] != [m[:2] for m in mb]:
            return f"run {rb.run_id}: other messages"
        for (topic, step, da), (_, _, db) in zip(ma, mb):
            if topic != "/run/timing" and da.replace(prefix, b"planners.") != db:
                return f"run {rb.run_id}: message {topic} (step {step}) differs"
    return None


def after_cpu(mod, env, path) -> float:
    """CPU seconds of ``make_run``'s work after the search on ``path``, with tree ``mod``'s code."""
    run = mod.run
    timing = dict.fromkeys(AFTER, 0.0)
    c = time.process_time()
    if hasattr(run, "_after_search"):  # make_run's own code for it
        run._after_search(env, path, run.DEFAULT_SMOOTHINGS, timing)
    else:  # before it had a function of its own: make_run's loop
        work = run.PathWork(env, path, run.ExactValidator(env))
        for name, driver in run.DEFAULT_SMOOTHINGS:
            run._approach(work, name, driver, timing)
    return time.process_time() - c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", metavar="REV", default="main")
    ap.add_argument("--envs", type=int, default=100, help="environments per size (default 100: 300 runs)")
    ap.add_argument("--rounds", type=int, default=3, help="timed rounds after the identity check (0: none)")
    ap.add_argument("--clearance-tol", type=float, default=0.0, metavar="TOL",
                    help="let exact clearances differ by up to TOL cells (relative above 1 cell), counted; "
                         "the archive messages are then not compared (they hold the clearances)")
    ap.add_argument("--deviation-tol", type=float, default=0.0, metavar="TOL",
                    help="the same for the metrics' max_deviation")
    args = ap.parse_args(argv)
    _CLEARANCE_TOL[0] = args.clearance_tol
    _DEVIATION_TOL[0] = args.deviation_tol
    tolerant = args.clearance_tol > 0 or args.deviation_tol > 0
    import planners
    import planners.campaign_items
    import planners.run

    with tempfile.TemporaryDirectory() as tmp:
        old = load_package(args.against, Path(tmp), "planners")
        importlib.import_module(old.__name__ + ".campaign_items")
        importlib.import_module(old.__name__ + ".run")
        trees = {args.against: old, "this tree": planners}
        cfg = {k: m.campaign_items.CampaignConfig(envs=args.envs) for k, m in trees.items()}
        its = planners.campaign_items.items(cfg["this tree"])
        # identity (this also compiles or loads every kernel of both trees)
        inputs = []  # (item, env per tree, path) of the runs with a path
        n_runs = n_appr = 0
        for it in its:
            runs = {k: m.campaign_items.compute_item(cfg[k], it) for k, m in trees.items()}
            a, b = runs[args.against], runs["this tree"]
            d = difference(a, b, f"item {it.group}-{it.index}") or \
                (None if tolerant else encoded_difference(a, b, old.__name__))
            if d:
                print(f"DIFFERENT: {d}")
                return 1
            n_runs += len(b)
            for ra, rb in zip(a, b):
                n_appr += len(rb.approaches)
                if rb.search.found:
                    inputs.append((it, ra.env, rb.env, rb.search.path))
        if tolerant:
            print(f"identity: {n_runs} runs, {n_appr} approaches of {len(its)} items equal field by field but "
                  f"{_CLEARANCE_DIFFS[0]} clearances, which differ by at most {_CLEARANCE_DIFFS[1]:.3g} cells "
                  f"(--clearance-tol {args.clearance_tol:g}), and {_DEVIATION_DIFFS[0]} max deviations, by at most "
                  f"{_DEVIATION_DIFFS[1]:.3g} cells (--deviation-tol {args.deviation_tol:g}); archive messages not "
                  f"compared")
        else:
            print(f"identity: {n_runs} runs, {n_appr} approaches of {len(its)} items equal field by field, and their "
                  f"archive messages byte for byte but /run/timing ({args.against} against this tree)")
        if args.rounds == 0:
            return 0
        load0 = os.getloadavg()[0]
        phases = {k: [] for k in trees}
        cpu = {k: [] for k in trees}
        names = list(trees)
        for r in range(args.rounds):
            sums = {k: dict.fromkeys((*AFTER, "search_wall_s"), 0.0) for k in trees}
            c = dict.fromkeys(trees, 0.0)
            for j, (it, env_a, env_b, path) in enumerate(inputs):
                order = names if (r + j) % 2 == 0 else names[::-1]
                for k in order:
                    c[k] += after_cpu(trees[k], env_a if k == args.against else env_b, path)
            for it in its:
                order = names if r % 2 == 0 else names[::-1]
                for k in order:
                    for run in trees[k].campaign_items.compute_item(cfg[k], it):
                        if "search_wall_s" in run.timing:
                            for p in sums[k]:
                                sums[k][p] += run.timing[p]
            for k in trees:
                cpu[k].append(c[k] / len(inputs) * 1e3)
                phases[k].append((sum(sums[k][p] for p in AFTER) / len(inputs) * 1e3,
                                  sums[k]["search_wall_s"] / len(inputs) * 1e3))
            print(f"round {r + 1}: after-search CPU ms/run " +
                  ", ".join(f"{k} {cpu[k][-1]:.4f}" for k in trees) +
                  f"; ratio {cpu['this tree'][-1] / cpu[args.against][-1]:.3f}")
        print(f"{len(inputs)} runs with a path a round, {args.rounds} rounds, load {load0:.2f} -> "
              f"{os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
        for k in trees:
            aft = float(np.median([p[0] for p in phases[k]]))
            wall = float(np.median([p[1] for p in phases[k]]))
            print(f"{k:>12}: after-search CPU {np.median(cpu[k]):.4f} ms/run (median); /run/timing phases "
                  f"{aft:.4f} ms/run over search_wall {wall:.4f} ms/run = {aft / wall:.2f}x (medians)")
        ratios = [b / a for a, b in zip(cpu[args.against], cpu["this tree"])]
        print(f"after-search CPU, this tree / {args.against}: median {np.median(ratios):.3f} "
              f"(range {min(ratios):.3f}-{max(ratios):.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
