"""The after-search kernels against a git revision's: results bit for bit, and CPU per call.

Every call of ``planners.validate._judge_kernel`` (samples, the four rows of point classes, the
contact intervals and points, both clearances) and of ``planners.metrics._metrics_kernel`` (max
deviation, curvature, joint arrays, sums) on every curve of a default campaign
(``CampaignConfig(envs=N)``, sizes 30/50/100, every approach) is recorded, inputs and outputs;
the revision's kernels (its ``planners``, extracted once to a directory under the temporary
directory as the package ``planners_ref``, compiled there the first time) are called on the same
inputs and their outputs compared with this tree's: arrays by dtype, shape and bytes, floats by
their bits. A revision's judge kernel is given this tree's arguments by their names (its ``forb``
and ``sub`` rasters, which it took before 1050cc8, made from ``classes``); a
kernel that returns more than the revision's (the judge kernel's clearances of a shared run of
pieces) is compared on the revision's results, its leading ones. A judge call that takes another
curve's results for shared pieces is checked against the revision judging the curve alone.

Then both trees' kernels are timed on the captured inputs, interleaved in this process (rounds
alternate between them; CPU seconds, median of the rounds), µs per call and the ratio; the load.

    python -m benchmarks.kernel_identity --against main            # 300 environments per size
    python -m benchmarks.kernel_identity --against 99a647c --envs 50 --rounds 5
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
KERNELS = (("validate", "_judge_kernel"), ("metrics", "_metrics_kernel"))


def capture(envs: int) -> dict[str, list]:
    """Every call of this tree's kernels (:data:`KERNELS`) over the campaign: name -> [(args, result)]."""
    from planners.campaign_items import CampaignConfig, compute_item, items

    calls: dict[str, list] = {name: [] for _, name in KERNELS}
    saved = []
    for mod_name, name in KERNELS:
        mod = importlib.import_module(f"planners.{mod_name}")
        f = getattr(mod, name)
        saved.append((mod, name, f))

        def wrapped(*a, _f=f, _name=name):
            r = _f(*a)
            calls[_name].append((_copy(a), _copy(r)))
            return r

        setattr(mod, name, wrapped)
    try:
        cfg = CampaignConfig(envs=envs)
        for it in items(cfg):
            compute_item(cfg, it)
    finally:
        for mod, name, f in saved:
            setattr(mod, name, f)
    return calls


def _copy(v):
    if isinstance(v, tuple):
        return tuple(_copy(x) for x in v)
    if isinstance(v, np.ndarray):
        return np.array(v, copy=True)
    return v


def same(a, b) -> bool:
    """Equal to the bit: arrays by dtype, shape and bytes; floats by their bits; else type and value."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        return (isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b)
                and all(same(x, y) for x, y in zip(a, b)))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and a.shape == b.shape and a.tobytes() == b.tobytes())
    if isinstance(a, float) or isinstance(b, float):
        return type(a) is type(b) and struct.pack("<d", a) == struct.pack("<d", b)
    return type(a) is type(b) and a == b


#: The results' positions that ``--clearance-tol`` and ``--deviation-tol`` let differ: the judge
#: kernel's clearances (with, without the buffer, and of a shared run of pieces), the metrics
#: kernel's max deviation.
TOLERATED = {"_judge_kernel": ("clearance", (8, 9, 10, 11)), "_metrics_kernel": ("deviation", (6,))}


def same_within(name: str, a, b, tol: float, moved: list) -> bool:
    """:func:`same`, but for :data:`TOLERATED`'s floats of ``name``, within ``tol`` (absolute, or
    relative above 1); each that differs within it is counted in ``moved`` (its difference)."""
    if tol <= 0.0 or not (isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b)):
        return same(a, b)
    idx = TOLERATED[name][1]
    for k, (x, y) in enumerate(zip(a, b)):
        if k in idx and isinstance(x, float) and isinstance(y, float) and not same(x, y):
            if not abs(x - y) <= tol * max(1.0, abs(x)):
                return False
            moved.append(abs(x - y))
        elif not same(x, y):
            return False
    return True


def load_ref(rev: str):
    """The revision's ``planners`` as the package ``planners_ref`` (extracted once per commit)."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", rev], check=True, capture_output=True,
                         text=True).stdout.strip()
    base = Path(tempfile.gettempdir()) / "uavplan-kernel-identity" / sha
    if not (base / "planners_ref" / "__init__.py").exists():
        base.mkdir(parents=True, exist_ok=True)
        tar = subprocess.run(["git", "-C", str(ROOT), "archive", sha, "planners"], check=True,
                             capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=tar, check=True)
        (base / "planners").rename(base / "planners_ref")  # planners imports itself relatively only
    sys.path.insert(0, str(base))
    return {name: getattr(importlib.import_module(f"planners_ref.{m}"), name) for m, name in KERNELS}, sha


def _adapt(f, name: str):
    """``f`` called with this tree's arguments, matched by parameter name (the judge kernel's: a
    revision's ``forb`` and ``sub`` rasters, which it took before 1050cc8, are made from this
    tree's ``classes`` by :data:`planners.grid.FORBIDDEN_BITS`, as ``Environment.forbidden`` makes
    them)."""
    if name != "_judge_kernel":
        return f
    from planners.grid import FORBIDDEN_BITS
    from planners.validate import _judge_kernel

    ours = list(inspect.signature(_judge_kernel.py_func).parameters)
    theirs = list(inspect.signature(f.py_func).parameters)

    def call(*a):
        by_name = dict(zip(ours, a))
        if "forb" in theirs or "sub" in theirs:
            codes = by_name["classes"].astype(np.int64)
            for key, safety in (("forb", True), ("sub", False)):
                raster = ((FORBIDDEN_BITS[safety] >> codes) & 1).astype(np.uint8)
                raster.setflags(write=False)
                by_name[key] = raster
        missing = [p for p in theirs if p not in by_name]
        if missing:
            raise SystemExit(f"kernel_identity: the revision's {name} takes {missing}, which this tree's does not give")
        return f(*[by_name[p] for p in theirs])

    return call


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", metavar="REV", default="main", help="git revision to compare with (main)")
    ap.add_argument("--envs", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=5, help="timing rounds per tree (0: no timing)")
    ap.add_argument("--clearance-tol", type=float, default=0.0, metavar="TOL",
                    help="let the judge kernel's clearances differ by up to TOL (counted; docs/design.md names "
                         "the change that moves them)")
    ap.add_argument("--deviation-tol", type=float, default=0.0, metavar="TOL",
                    help="the same for the metrics kernel's max deviation")
    args = ap.parse_args(argv)
    tols = {"clearance": args.clearance_tol, "deviation": args.deviation_tol}
    ref, sha = load_ref(args.against)
    new = {name: getattr(importlib.import_module(f"planners.{m}"), name) for m, name in KERNELS}
    calls = capture(args.envs)
    bad = tolerated = 0
    for _, name in KERNELS:
        f = _adapt(ref[name], name)
        diff = []
        what, _ = TOLERATED[name]
        moved: list[float] = []
        for i, (a, r) in enumerate(calls[name]):
            got = f(*a)
            if not same_within(name, got, r[:len(got)] if isinstance(r, tuple) and isinstance(got, tuple) else r,
                               tols[what], moved):
                diff.append(i)
        print(f"{name}: {len(calls[name])} calls, {len(diff)} with a different result"
              + (f" (first: call {diff[0]})" if diff else "")
              + (f"; {len(moved)} {what} values within --{what}-tol {tols[what]:g}, by at most {max(moved):.3g}"
                 if moved else ""))
        bad += len(diff)
        tolerated += len(moved)
    print(f"against {args.against} ({sha[:7]}), envs={args.envs}: "
          + ("DIFFERENT" if bad else "identical" + (" but for the tolerated values" if tolerated else "")))
    if args.rounds:
        load0 = os.getloadavg()[0]
        for _, name in KERNELS:
            inputs = [a for a, _ in calls[name]]
            fs = {"ref": _adapt(ref[name], name), "this": new[name]}
            t: dict[str, list[float]] = {"ref": [], "this": []}
            for _ in range(args.rounds):
                for key, f in fs.items():
                    c = time.process_time()
                    for a in inputs:
                        f(*a)
                    t[key].append((time.process_time() - c) / len(inputs) * 1e6)
            r, h = float(np.median(t["ref"])), float(np.median(t["this"]))
            print(f"{name}: {r:.2f} µs/call at {args.against}, {h:.2f} here: {h / r:.3f}x "
                  f"(CPU, median of {args.rounds} interleaved rounds)")
        print(f"load {load0:.2f} -> {os.getloadavg()[0]:.2f}")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
