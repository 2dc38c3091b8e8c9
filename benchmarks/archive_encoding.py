"""What archiving a campaign run costs: encoding in a worker, pickling, the parent's write, reading back.

Computes the default campaign's first ``--envs`` environments per size (seeded, so the same runs every
time), then measures, round-robin in this one process (medians per size), this tree's ``uavlog`` and,
with ``--against REV``, the ``uavlog`` of a git revision (extracted to a temporary directory and
imported as another package, so both encoders judge the same runs under the same load):

* ``encode``: ``encode_run`` per run, ms, and the encoded payload bytes per run;
* ``pickle``: pickling and unpickling the ``EncodedRun`` (what crosses the pool's pipe), ms;
* ``parent``: ``ArchiveWriter.write_run`` of an ``EncodedRun`` (what the campaign's parent process
  does per run), ms, measured over a whole archive of the runs;
* ``read``: ``read_runs`` over that archive, ms per run, and its size.

CPU seconds (``time.process_time``) are used throughout, so other processes' load counts less.

    python -m benchmarks.archive_encoding                      # this tree only
    python -m benchmarks.archive_encoding --against 0d4c3eb    # this tree against format 5
"""

from __future__ import annotations

import argparse
import importlib
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from planners.campaign_items import CampaignConfig, compute_item, items

ROOT = Path(__file__).resolve().parents[1]


def load_package(rev: str, tmp: Path, package: str):
    """The package ``package`` (``uavlog``, ``planners``) of git revision ``rev``, extracted under ``tmp``
    and imported as ``<package>_<rev>``."""
    name = f"{package}_" + "".join(c if c.isalnum() else "_" for c in rev)
    dest = tmp / f"old_{package}"
    dest.mkdir()
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev, package], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=tar, check=True)
    (dest / package).rename(dest / name)
    sys.path.insert(0, str(dest))
    return importlib.import_module(name)


def load_uavlog(rev: str, tmp: Path):
    """The ``uavlog`` package of git revision ``rev``, importable as ``uavlog_<rev>``: its archive module, its name."""
    pkg = load_package(rev, tmp, "uavlog")
    return importlib.import_module(f"{pkg.__name__}.archive"), pkg.__name__


def runs_of(envs: int) -> dict[str, list]:
    cfg = CampaignConfig(envs=envs)
    by: dict[str, list] = {}
    for it in items(cfg):
        for r in compute_item(cfg, it):
            by.setdefault(r.config["group"], []).append(r)
    return by


def cpu() -> float:
    return time.process_time()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=40, help="environments per size (default 40)")
    ap.add_argument("--rounds", type=int, default=3, help="round-robin rounds (default 3)")
    ap.add_argument("--against", metavar="REV", help="also measure the uavlog of this git revision")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        import uavlog.archive as new

        libs = {"this tree": new}
        if args.against:
            old, _ = load_uavlog(args.against, tmp)
            libs = {args.against: old, "this tree": new}
        by = runs_of(args.envs)
        every = [r for rs in by.values() for r in rs]
        enc_ms = {(lib, g): [] for lib in libs for g in by}
        pkl_ms = {(lib, g): [] for lib in libs for g in by}
        size = {}
        write_ms = {lib: [] for lib in libs}
        read_ms = {lib: [] for lib in libs}
        file_size = {}
        for _ in range(args.rounds):
            for g, rs in by.items():
                for r in rs:
                    for lib, mod in libs.items():
                        t = cpu()
                        e = mod.encode_run(r)
                        enc_ms[lib, g].append(1e3 * (cpu() - t))
                        size[lib, g, r.run_id] = sum(len(d) for _, _, d in e.messages)
                        t = cpu()
                        pickle.loads(pickle.dumps(e, protocol=pickle.HIGHEST_PROTOCOL))
                        pkl_ms[lib, g].append(1e3 * (cpu() - t))
            for lib, mod in libs.items():
                encoded = [mod.encode_run(r) for r in every]
                path = tmp / f"{len(file_size)}.mcap"
                with mod.ArchiveWriter(path) as w:
                    t = cpu()
                    for e in encoded:
                        w.write_run(e)
                    write_ms[lib].append(1e3 * (cpu() - t) / len(encoded))
                file_size[lib] = path.stat().st_size
                t = cpu()
                n = sum(1 for _ in mod.read_runs(path))
                read_ms[lib].append(1e3 * (cpu() - t) / n)
                path.unlink()
        print(f"{len(every)} runs ({args.envs} envs per size), {args.rounds} rounds, CPU ms (process_time); "
              f"load {os.getloadavg()[0]:.2f}")
        print(f"{'':>10} {'group':>8} {'encode ms':>10} {'kB/run':>8} {'pickle ms':>10}")
        for g in by:
            for lib in libs:
                kb = np.mean([v for (l2, g2, _), v in size.items() if l2 == lib and g2 == g]) / 1e3
                print(f"{lib:>10} {g:>8} {np.median(enc_ms[lib, g]):10.2f} {kb:8.1f} {np.median(pkl_ms[lib, g]):10.2f}")
        for lib in libs:
            print(f"{lib:>10} parent write_run {np.median(write_ms[lib]):.2f} ms/run; read_runs "
                  f"{np.median(read_ms[lib]):.2f} ms/run; archive {file_size[lib] / 1e3 / len(every):.1f} kB/run")
        if args.against:
            a, b = args.against, "this tree"
            for g in by:
                print(f"ratio this/{a} {g}: encode {np.median(enc_ms[b, g]) / np.median(enc_ms[a, g]):.2f}x")
            print(f"ratio this/{a}: parent {np.median(write_ms[b]) / np.median(write_ms[a]):.2f}x, read "
                  f"{np.median(read_ms[b]) / np.median(read_ms[a]):.2f}x, size {file_size[b] / file_size[a]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
