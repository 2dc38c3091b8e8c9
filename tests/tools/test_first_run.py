"""A first ``uavplan plan`` on the kernels' Python code while numba compiles them (``tools.first_run``)."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time

import pytest

from tests.tools.conftest import ROOT


def _campaign_runs(python: bool, algorithm: str, risk: str, envs: int = 2):
    from planners.campaign_items import CampaignConfig, compute_item, items
    from tools.first_run import interpreted

    cfg = CampaignConfig(envs=envs, algorithms=(algorithm,), risk=risk, trace=True)
    with interpreted() if python else contextlib.nullcontext():
        return [run for it in items(cfg) for run in compute_item(cfg, it)]


@pytest.mark.parametrize("algorithm", ["a_star", "basic_theta_star", "lazy_theta_star", "phi_star"])
@pytest.mark.parametrize("risk", ["node", "segment"])
def test_the_python_kernels_give_the_compiled_results(algorithm, risk):
    # Traced runs of 30x30, 50x50 and 100x100 campaign maps, every approach: the Python run
    # and the compiled one agree field by field (arrays byte for byte, floats bit for bit:
    # search, trace, trajectories and their samples, metrics, the four verdicts) and in
    # every archive message but /run/timing. numpy's arcsinh and arctan2 differ from the libm
    # functions numba calls in ~8 % of inputs; kernels spelled with them failed here.
    from benchmarks.after_search_ab import difference, encoded_difference

    compiled = _campaign_runs(False, algorithm, risk)
    python = _campaign_runs(True, algorithm, risk)
    assert len(compiled) == 6 and all(r.search.found for r in compiled)
    assert difference(compiled, python) is None
    assert encoded_difference(compiled, python, "planners") is None


def test_inside_interpreted_every_kernel_is_python_and_left_as_it_was():
    from numba.core.dispatcher import Dispatcher

    import planners.search_kernel as k
    from tools.first_run import interpreted

    before = dict(k.SEARCHES)
    with interpreted():
        assert not any(isinstance(v, Dispatcher) for v in k.SEARCHES.values())
        assert not isinstance(k._reset_workspace, Dispatcher)
        assert k._search_phi_star_node.__wrapped__ is before[k.PHI_STAR, k.NODE_RISK].py_func
    assert k.SEARCHES == before and isinstance(k._reset_workspace, Dispatcher)


#: On an empty cache: a traced plan, its recording's two kernels and the campaign items of
#: every planner, under interpreted(); prints what numba compiled (or loaded) meanwhile.
NOTHING_COMPILED = """
import json
import numpy as np
from numba.core import event
import planners
from planners import Environment
from planners.run import make_run
from planners.validate import validate_rounding
from tools.first_run import interpreted
from tools.compile_note import uncached_kernels, PLAN_KERNELS

started = []
class Watch(event.Listener):
    def on_start(self, ev):
        started.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
with event.install_listener("numba:compile", Watch()), interpreted():
    run = make_run(Environment.random(50, 7, keep_clear=((5, 5), (45, 45))), (5, 5), (45, 45), trace=True)
    for a in run.approaches:
        a.trajectory.evaluate(np.zeros(3, dtype=np.int64), np.linspace(0.0, 1.0, 3))
        validate_rounding(run.env, a.trajectory)
print(json.dumps({"compiled": started, "uncached": uncached_kernels(PLAN_KERNELS), "found": run.search.found,
                  "approaches": len(run.approaches)}))
"""


def test_a_python_run_compiles_and_loads_nothing(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", NOTHING_COMPILED], capture_output=True, text=True, check=True,
                         env=env, timeout=300).stdout
    res = json.loads(out.splitlines()[-1])
    assert res["found"] and res["approaches"] == 7
    assert res["compiled"] == []
    from tools.compile_note import PLAN_KERNELS

    assert res["uncached"] == [f"{m}.{f}" for m, f in PLAN_KERNELS]  # the cache is as empty as before


def test_a_plan_over_budget_is_made_again_on_compiled_kernels(monkeypatch, capsys):
    # The Python search is cut short right before it cleans its workspace (where a timer
    # could stop it): the compiled run that follows must be the run of a clean process,
    # so the dirty workspace must not be reused.
    import planners.search_kernel as k
    import tools.first_run as fr
    from benchmarks.after_search_ab import difference
    from planners import Environment
    from planners.run import make_run

    env = Environment.random(60, 3, keep_clear=((2, 2), (57, 57)))

    def compute(python):
        return make_run(env, (2, 2), (57, 57), trace=True, config={"python": python})

    reference = compute(False)

    @contextlib.contextmanager
    def budget(seconds):
        def stop(*args):
            raise fr._OverBudget
        saved = k._reset_workspace
        k._reset_workspace = stop  # the Python search's callee (interpreted() bound it to Python)
        try:
            yield
        finally:
            k._reset_workspace = saved

    monkeypatch.setattr(fr, "_budget", budget)
    monkeypatch.setattr(fr._note, "uncached_kernels", lambda kernels=None: ["as on a first run"])
    monkeypatch.setattr(fr, "start_compiler", lambda *a: None)
    shared = []
    monkeypatch.setattr(fr._note, "prepare_plan_kernels", lambda **kw: shared.append(kw))
    run = fr.first_plan(compute, lambda r: r)
    assert run.config == {"python": False}  # made again, compiled
    assert shared and shared[0]["child"] is False  # waiting for the compiler's work, sharing it
    assert difference(reference, run) is None
    assert "over 3 s in Python (a large plan): waiting for numba" in capsys.readouterr().err
    assert difference(reference, compute(False)) is None


def _compiler_lock(env: dict) -> str:
    code = "from tools.first_run import compiler_lock, shared_locks; print(compiler_lock(shared_locks()))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env,
                          timeout=120).stdout.strip()


def test_a_first_plan_runs_python_and_the_next_finds_the_cache_full(tmp_path):
    # uavplan plan on an empty cache: the run is Python's, says so, and starts the
    # background compiler; once that is done, the next plan loads every kernel (no note)
    # and its archive is the first one's, message for message, but the timings and the
    # record of the kernels that ran.
    from mcap.reader import make_reader

    def read_messages(path):
        with open(path, "rb") as f:
            return [(ch.topic, m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages()]

    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("UAVPLAN_FIRST_RUN", None)

    def plan(out):
        return subprocess.run([sys.executable, "-m", "tools.cli", "plan", "--out", str(out), "--json"],
                              capture_output=True, text=True, env=env, timeout=300)

    first = plan(tmp_path / "a")
    assert first.returncode == 0, first.stderr
    assert "runs the kernels' Python code" in first.stderr
    s1 = json.loads(first.stdout)
    assert s1["kernels"] == "python"
    from tools.compile_note import _locked_elsewhere

    lock = _compiler_lock(env)  # the compiler's, for this cache: polled from here
    deadline = time.monotonic() + 240
    while _locked_elsewhere(lock):
        assert time.monotonic() < deadline, "the background compiler did not finish"
        time.sleep(0.2)
    second = plan(tmp_path / "b")
    assert second.returncode == 0, second.stderr
    assert second.stderr == ""
    s2 = json.loads(second.stdout)
    assert s2["kernels"] == "compiled"
    a, b = (list(read_messages(json.loads(p.stdout)["written"]["mcap"])) for p in (first, second))
    assert [m[0] for m in a] == [m[0] for m in b]
    differ = {m[0] for m, n in zip(a, b) if m[2] != n[2]}
    assert differ == {"/run/timing", "/run/config"}, differ
    (c1,), (c2,) = ([json.loads(m[2]) for m in msgs if m[0] == "/run/config"] for msgs in (a, b))
    assert c1["config"].pop("kernels") == "python" and "kernels" not in c2["config"] and c1 == c2


def test_a_python_run_that_fails_is_made_again_compiled_and_a_bad_input_is_refused(monkeypatch, capsys):
    import tools.first_run as fr
    from planners import Environment, PlanningError
    from planners.run import make_run

    monkeypatch.setattr(fr._note, "uncached_kernels", lambda kernels=None: ["as on a first run"])
    monkeypatch.setattr(fr, "start_compiler", lambda *a: None)
    monkeypatch.setattr(fr._note, "prepare_plan_kernels", lambda **kw: None)
    env = Environment.random(30, 1, keep_clear=((2, 2), (27, 27)))

    def compute(python):
        if python:
            raise ZeroDivisionError("float division by zero")  # where Python's float and numba's would part
        return make_run(env, (2, 2), (27, 27))

    assert fr.first_plan(compute, lambda r: r).search.found
    assert "the Python run failed (ZeroDivisionError: float division by zero): waiting" in capsys.readouterr().err
    with pytest.raises(PlanningError):  # the input's fault: no second try
        fr.first_plan(lambda python: make_run(env, (2, 2), (99, 99)), lambda r: r)
