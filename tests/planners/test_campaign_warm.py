"""A campaign worker loads every kernel before its first run (planners.campaign_items.warm), so
that no run's timing holds numba's cache load."""

from __future__ import annotations

import json
import subprocess
import sys

# A fresh process (this one may have loaded every kernel already): the signatures of every numba
# dispatcher of planners after the first item, then after each later one. In the default campaign's
# 30x30 items the adaptive approaches first iterate at 95 (then 168, 230): a worker that had loaded
# only the fixed curves' one kernel loaded the construction, judge and metrics kernels on their own
# in the first such run it was given, 10-50 ms inside that run's phases after the search.
_CHILD = r"""
import json, sys
import numba
import planners.campaign_items as ci
from planners.campaign_items import CampaignConfig, compute_item, items

def signatures():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("planners"):
            for k, v in vars(mod).items():
                if isinstance(v, numba.core.registry.CPUDispatcher):
                    out[f"{name}.{k}"] = len(v.signatures)
    return out

at_first_run = []  # the signatures as the first run begins: loaded before it, not inside its timing
make_run = ci.make_run
def watched(*args, **kwargs):
    if not at_first_run:
        at_first_run.append(signatures())
    return make_run(*args, **kwargs)
ci.make_run = watched

cfg = CampaignConfig(envs=240, sizes=(30,))
its = items(cfg)
compute_item(cfg, its[0])
first = signatures()
late, iterating = {}, []
for it in its[1:]:
    runs = compute_item(cfg, it)
    now = signatures()
    late.update({k: [first.get(k, 0), v] for k, v in now.items() if v != first.get(k, 0) and k not in late})
    if any(a.trajectory.iterations for r in runs for a in r.approaches):
        iterating.append(it.index)
print(json.dumps({"first": first, "at_first_run": at_first_run[0], "late": late, "iterating": iterating}))
"""


def test_no_kernel_is_loaded_after_a_workers_first_item():
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout)
    assert got["iterating"][:3] == [95, 168, 230]  # runs that need the kernels one at a time came late
    assert got["late"] == {}  # no dispatcher gained a signature after the first item
    for kernel in ("planners.bezier._construct_kernel", "planners.validate._judge_kernel",
                   "planners.metrics._metrics_kernel", "planners.validate._rounding_failures",
                   "planners.pathwork._fixed_kernel", "planners.search_kernel._search_phi_star_node"):
        assert got["first"].get(kernel) == 1, (kernel, got["first"].get(kernel))  # loaded, once
    assert got["at_first_run"] == got["first"]  # all of it before the first run began
