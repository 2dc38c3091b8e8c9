"""The after-search kernels against a git revision's: results bit for bit, and CPU per call.

Every call of ``planners.validate._judge_kernel`` (samples, the four rows of point classes, the
contact intervals and points, both clearances) and of ``planners.metrics._metrics_kernel`` (max
deviation, curvature, joint arrays, sums) on every curve of a default campaign
(``CampaignConfig(envs=N)``, sizes 30/50/100, every approach) is recorded, inputs and outputs;
the revision's kernels (its ``planners``, extracted once to a directory under the temporary
directory as the package ``planners_ref``, compiled there the first time) are called on the same
inputs and their outputs compared with this tree's: arrays by dtype, shape and bytes, floats by
their bits. A judge kernel given more rasters here than the revision's takes is given the
revision's leading ones and the tolerance (new per-environment arrays go before the tolerance); a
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
    """``f`` called with this tree's arguments (see the module docstring for the judge kernel's)."""
    if name != "_judge_kernel":
        return f
    n = len(inspect.signature(f.py_func).parameters)
    return lambda *a: f(*a[:n - 1], a[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", metavar="REV", default="main", help="git revision to compare with (main)")
    ap.add_argument("--envs", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=5, help="timing rounds per tree (0: no timing)")
    args = ap.parse_args(argv)
    ref, sha = load_ref(args.against)
    new = {name: getattr(importlib.import_module(f"planners.{m}"), name) for m, name in KERNELS}
    calls = capture(args.envs)
    bad = 0
    for _, name in KERNELS:
        f = _adapt(ref[name], name)
        diff = []
        for i, (a, r) in enumerate(calls[name]):
            got = f(*a)
            if not same(got, r[:len(got)] if isinstance(r, tuple) and isinstance(got, tuple) else r):
                diff.append(i)
        print(f"{name}: {len(calls[name])} calls, {len(diff)} with a different result"
              + (f" (first: call {diff[0]})" if diff else ""))
        bad += len(diff)
    print(f"against {args.against} ({sha[:7]}), envs={args.envs}: " + ("identical" if bad == 0 else "DIFFERENT"))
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
