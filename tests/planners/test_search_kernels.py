"""One compiled search per planner and risk model (``search_kernel.SEARCHES``): the same results as the one kernel they replaced."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from planners import Environment, plan
from planners import search_kernel as k
from planners.search import ALGORITHMS

#: Per (planner, risk model): a hash of 48 searches' results — 12 seeded 40×40 maps, with the
#: default weights on odd seeds and (1, 1, 0) on even ones, traced and untraced: found, path,
#: cost and length (hex), expansions, line-of-sight checks, guard rejects, and every column of
#: the trace. Recorded at 99a647c, where one kernel served every planner and model (its
#: ``algo`` and ``risk_mode`` were run-time arguments).
RECORDED = {
    ("a_star", "node"): "282507618854242b",
    ("a_star", "segment"): "33599f4c1069f457",
    ("basic_theta_star", "node"): "f03df3f4f0788e72",
    ("basic_theta_star", "segment"): "9b037ad01896543e",
    ("lazy_theta_star", "node"): "d02a689c4ded9eef",
    ("lazy_theta_star", "segment"): "fc8c7333354daf99",
    ("phi_star", "node"): "1d010f7142574336",
    ("phi_star", "segment"): "9d31feada15b21f7",
}


def _digest(algorithm: str, risk: str) -> str:
    h = hashlib.sha256()
    for seed in range(12):
        env = Environment.random(40, seed, keep_clear=((2, 3), (36, 35)))
        weights = (0.6, 1.0, 1.8) if seed % 2 else (1.0, 1.0, 0.0)
        for trace in (False, True):
            r = plan(env, (2, 3), (36, 35), algorithm=algorithm, risk=risk, trace=trace, weights=weights)
            h.update(repr((r.found, r.path.tolist(), r.cost.hex() if r.found else "", r.length.hex(), r.expanded,
                           r.los_checks, r.guard_rejects)).encode())
            if trace:
                for name in ("step", "kind", "cell", "parent", "g", "f"):
                    h.update(np.ascontiguousarray(getattr(r.trace, name)).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("algorithm,risk", sorted(RECORDED))
def test_each_planner_and_risk_model_gives_the_results_of_the_one_kernel_it_replaced(algorithm, risk):
    assert _digest(algorithm, risk) == RECORDED[algorithm, risk]


def test_each_pair_has_a_kernel_of_its_own():
    # eight distinct kernels, and search() runs the one of its (algo, risk_mode)
    assert set(k.SEARCHES) == {(a.code, m) for a in ALGORITHMS.values() for m in (k.NODE_RISK, k.SEGMENT_RISK)}
    assert len({id(v) for v in k.SEARCHES.values()}) == 8
    for (algo, mode), kernel in k.SEARCHES.items():
        consts = dict(zip(kernel.py_func.__code__.co_freevars, (c.cell_contents for c in kernel.py_func.__closure__)))
        assert consts == {"algo": algo, "risk_mode": mode}  # the kernel's constants are those of its key


COMPILED_BY_AN_A_STAR_PLAN = """
import json
from numba.core import event
from planners import Environment, plan
names = []
class Watch(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        names.append(f.__module__ + "." + f.__qualname__)
    def on_end(self, ev):
        pass
with event.install_listener("numba:compile", Watch()):
    plan(Environment.random(20, 1, keep_clear=((1, 1), (18, 18))), (1, 1), (18, 18), algorithm="a_star", trace=True)
print(json.dumps(names))
"""


def test_a_plan_compiles_only_its_own_planners_code(tmp_path):
    # On an empty cache an A* plan under node risk compiles its kernel, once, and none of
    # the any-angle planners' code: numba pruned the branches of the other planners
    # (a body that read the planner from a run-time value would compile them all again).
    import json
    import os
    import subprocess
    import sys

    from tests.tools.conftest import ROOT

    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", COMPILED_BY_AN_A_STAR_PLAN], capture_output=True, text=True,
                         check=True, env=env, timeout=600).stdout
    names = json.loads(out.splitlines()[-1])
    assert names.count("planners.search_kernel._search_a_star_node") == 1
    assert "planners.search_kernel._heap_down" in names  # the shared code is compiled with it
    assert not {"planners.search_kernel._update_bounds", "planners.search_kernel._in_range",
                "planners.line_of_sight.los_kernel"} & set(names)


#: Compile (or load) the searches named in sys.argv[1:], plan with each, and print each
#: kernel's compiled names: its symbol and the name of its environment (numba's Python
#: objects for the machine code), with the plan's result.
NAMES_OF_LOADED = """
import json, sys
from planners import Environment, plan
from planners import search_kernel as k
from planners.search import ALGORITHMS
env = Environment.random(30, 3, keep_clear=((2, 2), (27, 27)))
out = {}
for algorithm in sys.argv[1:]:
    r = plan(env, (2, 2), (27, 27), algorithm=algorithm, trace=True)
    d = k.SEARCHES[ALGORITHMS[algorithm].code, k.NODE_RISK]
    (cres,) = d.overloads.values()
    out[algorithm] = [cres.fndesc.mangled_name, cres.environment.env_name, r.found, r.path.tolist(), r.cost.hex()]
print(json.dumps(out))
"""


def test_searches_compiled_by_different_processes_load_together(tmp_path):
    # The eight searches are closures of one function. Each process numbers the functions
    # it compiles from 1, and numba names a function's symbol and its environment after its
    # qualified name and that number: named alike, Phi* compiled by one `uavplan plan` and
    # A* by the next reached the cache under the same names, and a process that loaded both
    # ran A* with Phi*'s environment (it failed with "NRT_adapt_ndarray_to_python: 'descr'
    # is NULL" where their constants differed; a wrong dtype could have been read silently).
    # Compiled apart, loaded together: distinct names, and the plans of this process.
    import json
    import os
    import subprocess
    import sys

    from tests.tools.conftest import ROOT

    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run(*algorithms):
        out = subprocess.run([sys.executable, "-c", NAMES_OF_LOADED, *algorithms], capture_output=True, text=True,
                             check=True, env=env, timeout=600).stdout
        return json.loads(out.splitlines()[-1])

    run("phi_star")
    run("a_star")
    loaded = run("phi_star", "a_star")
    assert loaded["phi_star"][0] != loaded["a_star"][0]  # symbols
    assert loaded["phi_star"][1] != loaded["a_star"][1]  # environments
    env30 = Environment.random(30, 3, keep_clear=((2, 2), (27, 27)))  # the plans of this process, as NAMES_OF_LOADED's
    for algorithm, v in loaded.items():
        r = plan(env30, (2, 2), (27, 27), algorithm=algorithm, trace=True)
        assert v[2:] == [r.found, r.path.tolist(), r.cost.hex()] and r.found
