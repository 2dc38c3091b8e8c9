"""Campaigns: archive and report from the archive alone, worker-count invariance, Dask, SIGKILL + resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
from mcap.reader import make_reader

from planners.campaign_items import CampaignConfig, items, reproduce_run
import uavlog
from uavlog import list_runs, read_runs
from uavlog.archive import encode_run
from uavlog.integrity import check_archive
from uavlog.campaign_runner import run_campaign
from uavlog.report import campaign_report, write_report

ROOT = Path(__file__).resolve().parents[2]
SMALL = dict(seed=3, sizes=(12, 16), envs=6)


def payloads(path) -> list[tuple[str, bytes]]:
    """Every message but the wall-clock ones, in file order: what 'identical runs' means."""
    with open(path, "rb") as f:
        return [(ch.topic, msg.data) for _, ch, msg in make_reader(f).iter_messages(log_time_order=False)
                if ch.topic != "/run/timing"]


@pytest.fixture(scope="module")
def small_archive(tmp_path_factory):
    path = tmp_path_factory.mktemp("campaign") / "small.mcap"
    prog = run_campaign(CampaignConfig(**SMALL), path, workers=1)
    assert prog.done == 12
    return path


def test_archive_holds_every_run_including_no_path(small_archive):
    runs = list(read_runs(small_archive))
    assert [r.run_id for r in runs] == [f"{it.group}-{it.index:05d}-phi_star" for it in items(CampaignConfig(**SMALL))]
    assert len(runs) == 12
    for r in runs:
        if r.search.found:
            assert len(r.approaches) == 7
        else:
            assert r.approaches == ()


def test_report_recomputes_from_the_archive(small_archive, tmp_path):
    runs = list(read_runs(small_archive))
    rep = campaign_report(iter(runs))
    for g, gd in rep["groups"].items():
        mine = [r for r in runs if f"{r.config['group']}, {r.algorithm}" == g]
        assert mine
        assert gd["runs"] == len(mine)
        assert gd["no_path"] == sum(not r.search.found for r in mine)
        for name, d in gd["approaches"].items():
            recs = [r.approach(name) for r in mine if r.search.found]
            for col, key in (("rounding_safety", ("rounding", True)), ("exact", ("exact", False))):
                k = sum(rec.verdicts[key].ok for rec in recs)
                assert d["success"][col]["successes"] == k and d["success"][col]["n"] == len(recs)
    paths = write_report(rep, tmp_path / "rep")
    for key in ("fig15", "fig16", "fig19"):
        assert Path(paths[key]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads(Path(paths["json"]).read_text())["runs"] == 12
    assert "| bezier4 |" in Path(paths["markdown"]).read_text()


def test_one_and_two_workers_give_identical_runs(small_archive, tmp_path):
    two = tmp_path / "two.mcap"
    run_campaign(CampaignConfig(**SMALL), two, workers=2)
    assert payloads(two) == payloads(small_archive)
    for p in (small_archive, two):  # each run's record holds the CRC its worker computed: it must be its messages'
        res = check_archive(p)
        assert res.ok and res.runs_verified == 12


def test_dask_local_cluster_gives_identical_runs(small_archive, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                                  processes=True) as cluster, distributed.Client(cluster) as client:
        path = tmp_path / "dask.mcap"
        run_campaign(CampaignConfig(**SMALL), path, scheduler=client)
    assert payloads(path) == payloads(small_archive)


def test_reproducing_one_run_alone_gives_the_archived_record(small_archive):
    runs = list(read_runs(small_archive))
    target = runs[7]
    again = reproduce_run(SMALL["seed"], target.config["index"], size=target.config["size"], trace=False)
    a, b = encode_run(target), encode_run(again)
    strip = lambda e: [(t, d) for t, _, d in e.messages if t != "/run/timing"]  # noqa: E731
    assert strip(a) == strip(b)


def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    # enough runs that the kill lands mid-campaign: a run after the search takes about a millisecond
    args = ["--seed", "5", "--sizes", "20,24", "--envs", "150", "--workers", "2", "--no-report"]
    ref = tmp_path / "ref.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-m", "tools.cli", "campaign", *args, "--out", str(ref)], check=True,
                   capture_output=True, env=env, timeout=300)
    part = tmp_path / "part.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "campaign", *args, "--out", str(part)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if part.exists() and part.stat().st_size > 0:
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        if len(list_runs(part, on_truncated="warn")) >= 10:
                            break
                except Exception:
                    pass
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    with pytest.warns(UserWarning):
        got = list_runs(part, on_truncated="warn")
    assert 10 <= len(got) < 300, len(got)
    r = subprocess.run([sys.executable, "-m", "tools.cli", "campaign", *args, "--out", str(part), "--resume"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{len(got)} resumed" in r.stdout or "resumed" in r.stdout
    assert payloads(part) == payloads(ref)
    assert not (tmp_path / "part.mcap.partial").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--algorithm", "dijkstra"], "error: --algorithms: unknown 'dijkstra'"),  # the library's argument, as a flag
        (["--sizes", "2,50"], "every size must be an int >= 3"),
        (["--envs", "0"], "error: --envs: must be at least 1"),
        (["--maps", "no-such.map"], "map: no such file"),
        (["--approaches", "bezier9"], "error: --approaches: unknown 'bezier9'"),
        (["--workers", "0"], "--workers: must be at least 1"),
    ],
)
def test_bad_options_exit_2_before_any_work(tmp_path, args, message):
    out = tmp_path / "c.mcap"
    r = subprocess.run([sys.executable, "-m", "tools.cli", "campaign", "--envs", "3", *args, "--out", str(out)],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


def test_movingai_campaign_uses_the_scenarios(tmp_path):
    path = tmp_path / "maps.mcap"
    cfg = CampaignConfig(maps=("den101d",), envs=4, buffer=0, algorithms=("a_star",), weights=(1, 1, 0))
    run_campaign(cfg, path, workers=1)
    runs = list(read_runs(path))
    assert [r.config["group"] for r in runs] == ["den101d"] * 4
    for r in runs:  # A* with length weights reproduces the scenario's octile optimum
        assert abs(r.search.length - r.config["optimal_length"]) <= 1e-4 * r.config["optimal_length"]


def test_environments_without_a_start_goal_are_recorded_not_dropped(tmp_path):
    """With a 1-cell buffer no arena scenario has a passable start and goal: each is archived as a no-path run."""
    out = tmp_path / "m.mcap"
    r = subprocess.run([sys.executable, "-m", "tools.cli", "campaign", "--maps", "arena", "--buffer", "1", "--envs", "3",
                        "--workers", "1", "--out", str(out)],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert r.returncode == 0, r.stderr
    runs = list(read_runs(out))
    assert len(runs) == 3 and not any(x.search.found for x in runs)
    assert all("no scenario has a passable start and goal with buffer 1" in x.config["unplannable"] for x in runs)
    rep = json.loads((tmp_path / "m.report" / "report.json").read_text())
    assert rep["groups"]["arena, phi_star"]["no_path"] == 3 and rep["groups"]["arena, phi_star"]["no_start_goal"] == 3


def test_resume_copies_whole_runs_byte_for_byte(small_archive, tmp_path):
    """Resuming a finished archive rewrites it from the archived bytes: same payloads, nothing recomputed."""
    import shutil

    copy = tmp_path / "again.mcap"
    shutil.copy(small_archive, copy)
    prog = run_campaign(CampaignConfig(**SMALL), copy, workers=1, resume=True)
    assert prog.resumed == prog.done == 12
    assert payloads(copy) == payloads(small_archive)


def test_workers_of_a_killed_campaign_exit_quietly(tmp_path):
    """kill -9 of the campaign process: its orphaned workers end at once, with no BrokenPipeError traceback."""
    import threading

    out = tmp_path / "k.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "campaign", "--seed", "5", "--sizes", "30,40",
                             "--envs", "500", "--workers", "2", "--no-report", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
    err = bytearray()
    # The workers inherit the pipe: it reaches EOF only once every one of them has exited.
    reader = threading.Thread(target=lambda: err.extend(proc.stderr.read()), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (out.exists() and out.stat().st_size > 200_000):
            time.sleep(0.05)  # a few dozen runs written: the workers are busy with the next items
        assert out.exists() and out.stat().st_size > 200_000, err.decode(errors="replace")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=60)
    assert not reader.is_alive(), "the orphaned workers are still running"
    text = err.decode(errors="replace")
    assert "Traceback" not in text and "BrokenPipeError" not in text, text[-2000:]


def test_the_archive_holds_approach_driver_pairs(tmp_path):
    """Format 3: the campaign record lists (approach, driver) pairs, every trajectory names its driver, and the
    labels (what reports and --where use) are the approach unless the driver is not the default."""
    cfg = CampaignConfig(seed=3, sizes=(12,), envs=1, approaches=("bezier2", "adaptive_corner_exact", "adaptive"))
    assert cfg.approaches == (("bezier2", None), ("adaptive_corner", "exact"), ("adaptive", "rounding"))
    out = tmp_path / "pairs.mcap"
    run_campaign(cfg, out, workers=1)
    assert uavlog.read_campaign(out)["config"]["approaches"] == [["bezier2", None], ["adaptive_corner", "exact"],
                                                                ["adaptive", "rounding"]]
    for run in uavlog.read_runs(out):
        if run.search.found:
            assert [(a.trajectory.approach, a.trajectory.driver, a.trajectory.label) for a in run.approaches] == [
                ("bezier2", None, "bezier2"), ("adaptive_corner", "exact", "adaptive_corner_exact"),
                ("adaptive", "rounding", "adaptive")]


def _kernel_interrupt() -> SystemError:
    """The exception Ctrl-C inside a compiled kernel was seen to raise (a one-worker campaign at
    400×400, interrupted in ``_judge_kernel``): SystemError from SystemError, three deep, from numba's
    own calls back into Python, with the KeyboardInterrupt at the bottom of the chain."""
    try:
        try:
            try:
                try:
                    raise KeyboardInterrupt
                except KeyboardInterrupt as ki:
                    raise SystemError("<function _numba_unpickle> returned a result with an exception set") from ki
            except SystemError as e1:
                raise SystemError("<function _numba_unpickle> returned a result with an exception set") from e1
        except SystemError as e2:
            raise SystemError("CPUDispatcher(<function _judge_kernel>) returned a result with an exception set") from e2
    except SystemError as e3:
        return e3


def test_interrupt_deep_in_a_kernel_is_an_interrupt_and_keeps_every_whole_run(tmp_path, monkeypatch):
    """The chain above: before, only a KeyboardInterrupt as the direct cause was seen as one, and
    this chain stopped the campaign as an error (exit 2, "campaign stopped after ...")."""
    import uavlog.campaign_runner as cr
    from planners.errors import caused_by_interrupt

    assert caused_by_interrupt(_kernel_interrupt())
    assert caused_by_interrupt(KeyboardInterrupt())
    try:  # an error raised while the interrupt was being handled: the interrupt is its context, not its cause
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise SystemError("returned a result with an exception set")
    except SystemError as implicit:
        assert implicit.__cause__ is None and caused_by_interrupt(implicit)
    assert not caused_by_interrupt(SystemError("returned a result with an exception set"))  # no interrupt in it
    looped = SystemError("a")
    looped.__context__ = SystemError("b")
    looped.__context__.__context__ = looped  # a cycle ends the walk
    assert not caused_by_interrupt(looped)

    real, calls = cr.compute_encoded, []

    def interrupted_third(config, item, view=False):
        calls.append(item)
        if len(calls) == 3:
            raise _kernel_interrupt()
        return real(config, item, view)

    monkeypatch.setattr(cr, "compute_encoded", interrupted_third)
    out = tmp_path / "c.mcap"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(CampaignConfig(seed=3, sizes=(12,), envs=5), out, workers=1)
    assert len(list(read_runs(out))) == 2  # the two runs before the interrupt, closed whole
    assert check_archive(out).ok
