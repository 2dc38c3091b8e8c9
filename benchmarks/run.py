"""The benchmark suite: ours against pathplanning and python-motion-planning, one command.

    python -m benchmarks.run            # full run (~5-10 min on 2 cores), writes docs/benchmarks.md
    python -m benchmarks.run --quick    # smoke run (< 60 s), prints only
    python -m benchmarks.run --out FILE --json FILE

Sections: (1) the peers' random grids (100×100 and 50×50, 20 % blocked), all
planners interleaved in one process; (2) the paper's default environments, ours
only, with the paper's weights; (3) MovingAI maps, a few hundred scenarios each,
ours vs pathplanning (python-motion-planning on a handful), and our A* against
each scenario's octile optimum; (4) peak memory of one 512×512 plan; (5) first-call
overhead in fresh processes, and the cold start (the first ``uavplan plan`` on an empty
numba cache, then warm); (6) the recording path (Rerun + MCAP). Then the targets,
printed as pass/miss. The campaign's figures (campaign + report, the work after the
search, report/diff/recheck summary times, peak RSS) come from
``python -m benchmarks.campaign_throughput``. Progress goes to stderr, results to stdout.
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from . import fresh
from .cases import PAPER_WEIGHTS, Case, movingai_cases, paper_env, peer_case
from .contenders import OUR_ALGORITHMS, OUR_ANY_ANGLE, available_peers, ours
from .harness import Measurement, check_path, measure
from .report import Table, fmt_mib, fmt_ms, fmt_ratio, machine_info

ROOT = fresh.ROOT
#: Paper Table 1 (Sensors 2021, 100×100, other machine), ms.
PAPER_TABLE1_MS = {"basic_theta_star": 194.0, "lazy_theta_star": 60.0, "phi_star": 61.0}
#: The earlier measurement on this machine (100×100 peer grid), ms.
PRIOR_MS = {"pathplanning/theta_star": 3.1, "pathplanning/lazy_theta_star": 2.9,
            "python-motion-planning/ThetaStar": 560.0, "python-motion-planning/LazyThetaStar": 310.0}
MAPS = ("arena", "den101d", "Berlin_0_256", "random512-20-0")
#: The issue's speed target: every planner at most this fraction of pathplanning's theta_star time.
PEER_TARGET = 0.8
#: Peak RSS of the traced 512×512 Phi* plan (the memory section's case) at afc59c1, before issue #11's work.
MEMORY_BEFORE_KIB = 219868
FAMILY_OF_OURS = {"theta": "basic_theta_star", "lazy": "lazy_theta_star", "astar": "a_star", "phi": "phi_star"}


def log(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


class Suite:
    def __init__(self, quick: bool):
        self.quick = quick
        self.tables: list[tuple[str, Table]] = []  # (section, table)
        self.data: dict = {"quick": quick}
        self.fast_peers, self.slow_peers, self.peer_notes = available_peers()
        self.invalid_ours: list[str] = []
        self.invalid_peers: dict[str, list[str]] = {}

    def table(self, section: str, t: Table) -> None:
        self.tables.append((section, t))
        print(t.text() + "\n", flush=True)

    # ------------------------------------------------------------------ helpers
    def _note_invalid(self, case: Case, res: dict[str, Measurement]) -> None:
        for name, m in res.items():
            if m.valid is False:
                what = f"{case.name}: {len(m.bad_segments)} bad segment(s), first {m.bad_segments[0]}"
                if m.contender.is_ours:
                    self.invalid_ours.append(f"{name} on {what}")
                else:
                    self.invalid_peers.setdefault(name, []).append(what)

    # ------------------------------------------------------- 1. the peers' grids
    def peer_grids(self) -> None:
        fast_reps, slow_reps = (9, 3) if self.quick else (41, 11)
        mine = [ours(a) for a in OUR_ALGORITHMS]
        cons = mine + self.fast_peers + self.slow_peers
        self.data["peer_grids"] = {}
        for n in (100, 50):
            case = peer_case(n)
            log(f"peer grid {n}x{n}: {len(cons)} planners, {fast_reps}/{slow_reps} interleaved reps")
            reps = {c.name: (slow_reps if c in self.slow_peers else fast_reps) for c in cons}
            res = measure(case, cons, reps)
            self._note_invalid(case, res)
            lengths = [m.length for m in res.values() if m.length is not None]
            shortest = min(lengths) if lengths else None
            t = Table(
                f"{n}×{n} random grid, {case.meta['blocked_fraction'] * 100:.1f} % blocked "
                f"(`{case.meta['grid']}`), start {case.start}, goal {case.goal}, weights (1, 1, 0)",
                ["planner", "median ms", "min ms", "max ms", "n", "× ours", "kernel ms", "length", "Δ shortest",
                 "expanded", "waypoints", "free (exact LOS)"],
            )
            for c in cons:
                m = res[c.name]
                if m.error and not m.times_s:
                    t.add(c.name, "error", "", "", "", "", "", "", "", "", "", m.error[:60])
                    continue
                ref = res.get(f"ours/{FAMILY_OF_OURS[c.family]}")
                ratio = None if c.is_ours or ref is None else m.median_s / ref.median_s
                t.add(c.name, fmt_ms(m.median_s), fmt_ms(m.min_s), fmt_ms(m.max_s), len(m.times_s),
                      fmt_ratio(ratio), fmt_ms(m.kernel_median_s),
                      f"{m.length:.3f}" if m.length is not None else "not found",
                      f"{(m.length / shortest - 1) * 100:+.2f} %" if m.length is not None and shortest else "—",
                      m.expanded if m.expanded is not None else "—", m.waypoints, _valid_str(m))
            t.notes.append("× ours: this peer's median over our planner of the same family (Theta* → basic_theta_star, "
                           "Lazy Theta* → lazy_theta_star). kernel ms: the library's own timing of its search core "
                           "(ours: `runtime_s`; pathplanning: `native_search_s`).")
            t.notes.append("expanded: ours counts the goal's expansion, pathplanning does not (+1 for the same search), "
                           "python-motion-planning reports its CLOSED set.")
            if n == 100:
                t.notes.append("Earlier measurement on this machine (separate runs, not interleaved): " + ", ".join(
                    f"{k} ≈{v:g} ms" for k, v in PRIOR_MS.items()) + "; paper Table 1 (other machine): " + ", ".join(
                    f"{k} {v:g} ms" for k, v in PAPER_TABLE1_MS.items()) + ".")
            for note in self.peer_notes:
                t.notes.append(note)
            self.table("peers", t)
            self.data["peer_grids"][n] = {name: _mdict(m) for name, m in res.items()}
        if self.slow_peers:
            self.conventions()

    def conventions(self) -> None:
        """python-motion-planning's line-of-sight test against ours, segment by segment."""
        from .conventions import pmp_line_of_sight_agreement

        n = 600 if self.quick else 3000
        log(f"line-of-sight conventions: {3 * n} random segments")
        d = pmp_line_of_sight_agreement(segments=n)
        loose = pmp_line_of_sight_agreement(segments=n, strict_collision=False)
        self.data["los_agreement"] = d
        self.data["los_agreement_loose"] = loose
        t = Table("Line of sight: python-motion-planning's `Grid.in_collision` vs our exact test "
                  "(random 40×40 grids at 5/20/40 % blocked, segments spanning ≤ 8 cells per axis)",
                  ["peer test", "segments", "agree", "peer: free, ours: blocked (unsafe)",
                   "peer: blocked, ours: free (conservative)", "first disagreement"])
        for r in (d, loose):
            ex = r["conservative_example"] or r["unsafe_example"]
            t.add(f"python-motion-planning (strict_collision={r['strict_collision']})", r["segments"], r["agree"],
                  r["unsafe"], r["conservative"], f"{tuple(ex[0])}→{tuple(ex[1])} at {ex[2]:.0%}" if ex else "—")
        t.notes.append("Its Bresenham walk checks both side cells of every diagonal step, a superset of the cells "
                       "the segment touches: it never passes a blocked square but refuses some free segments — "
                       "hence its slightly longer paths. strict_collision=False (not its default, not used by the "
                       "planners above) skips those side cells, and plain Bresenham then passes blocked squares.")
        self.table("peers", t)

    # ------------------------------------------------- 2. the paper's environments
    def paper(self) -> None:
        seeds = range(2) if self.quick else range(10)
        reps = 5 if self.quick else 15
        mine = [ours(a, PAPER_WEIGHTS) for a in OUR_ALGORITHMS]
        t = Table(
            f"Paper default environments: `Environment.random(N, seed)` seeds {seeds.start}..{seeds.stop - 1}, "
            "keep_clear start (5, 5) and goal (N-5, N-5), buffer 1, weights (0.6, 1, 1.8), risk `node` — ours only",
            ["N", "algorithm", "found", "median ms", "min ms", "max ms", "length", "expanded", "free", "paper Table 1 ms"],
        )
        self.data["paper"] = {}
        for n in (50, 100):
            log(f"paper environments {n}x{n}: {len(seeds)} seeds × {len(mine)} planners × {reps} reps")
            per: dict[str, list[Measurement]] = {c.algorithm: [] for c in mine}
            for seed in seeds:
                env, s, g = paper_env(n, seed)
                case = Case(f"paper {n} seed {seed}", ~env.passable, s, g, meta={"env": env})
                res = measure(case, mine, reps)
                self._note_invalid(case, res)
                for c in mine:
                    per[c.algorithm].append(res[c.name])
            for algo, ms in per.items():
                found = [m for m in ms if m.found]
                med = [m.median_s for m in found] or [float("nan")]
                t.add(n, algo, f"{len(found)}/{len(ms)}", fmt_ms(statistics.median(med)), fmt_ms(min(med)),
                      fmt_ms(max(med)),
                      f"{statistics.median([m.length for m in found]):.2f}" if found else "—",
                      f"{statistics.median([m.expanded for m in ms]):.0f}",
                      "yes" if all(m.valid for m in found) else "NO",
                      f"{PAPER_TABLE1_MS[algo]:g}" if n == 100 and algo in PAPER_TABLE1_MS else "—")
                self.data["paper"][f"{n}/{algo}"] = [_mdict(m) for m in ms]
        t.notes.append("Times: median over the seeds with a path of each seed's median; min/max over those seeds. "
                       "Lengths over the same runs. "
                       "Paper Table 1 is the paper's own implementation on another machine (100×100), for scale only.")
        self.table("paper", t)

    # ------------------------------------------------------------- 3. MovingAI
    def movingai(self) -> None:
        count = 12 if self.quick else 200
        reps = 1 if self.quick else 3
        mine = [ours(a) for a in OUR_ALGORITHMS]
        cons = mine + self.fast_peers
        ref_name = "pathplanning/theta_star"
        have_ref = any(c.name == ref_name for c in cons)
        t = Table(
            f"MovingAI maps, ~{count} scenarios each (every k-th line of the .scen), buffer 0, weights (1, 1, 0), "
            f"{reps} interleaved rep(s) per scenario",
            ["map", "planner", "scen.", "found", "median ms", "p90 ms", "total s", "median t / pp θ*",
             "median len / pp θ*", "max len / pp θ*", "not free"],
        )
        opt = Table("Our A* against the scenarios' octile optimum (MovingAI, no corner cutting)",
                    ["map", "scenarios", "A* = optimum", "max |Δ|", "max rel. Δ", "any-angle ≤ optimum"])
        self.data["movingai"] = {}
        for mp in MAPS:
            blocked, cases = movingai_cases(mp, count)
            log(f"MovingAI {mp}: {len(cases)} scenarios × {len(cons)} planners × {reps} reps")
            rows: dict[str, list[Measurement]] = {c.name: [] for c in cons}
            refs: list[Measurement | None] = []
            for i, case in enumerate(cases):
                res = measure(case, cons, reps, warmup=(i == 0))
                self._note_invalid(case, res)
                for c in cons:
                    rows[c.name].append(res[c.name])
                refs.append(res.get(ref_name))
            h, w = blocked.shape
            for c in cons:
                ms = rows[c.name]
                found = sum(m.found for m in ms)
                med = [m.median_s for m in ms]
                tr, lr = [], []
                if have_ref:
                    for m, r in zip(ms, refs):
                        if r is not None and r.times_s and m.times_s:
                            tr.append(m.median_s / r.median_s)
                        if r is not None and r.length and m.length is not None:
                            lr.append(m.length / r.length)
                bad = sum(m.valid is False for m in ms)
                t.add(f"{mp} ({w}×{h})", c.name, len(ms), found, fmt_ms(statistics.median(med)),
                      fmt_ms(float(np.percentile(med, 90))), f"{sum(med):.2f}",
                      f"{statistics.median(tr):.2f}" if tr else "—",
                      f"{statistics.median(lr):.4f}" if lr else "—", f"{max(lr):.4f}" if lr else "—", bad)
                self.data["movingai"].setdefault(mp, {})[c.name] = {
                    "median_s": med, "length": [m.length for m in ms], "valid": [m.valid for m in ms],
                    "time_ratio_to_pp_theta": tr, "length_ratio_to_pp_theta": lr,
                }
            # A* against the octile optimum; the scen files print ~6 significant digits.
            a = rows["ours/a_star"]
            diffs = [abs(m.length - cs.optimal_length) for m, cs in zip(a, cases) if m.length is not None]
            rel = [d / max(cs.optimal_length, 1e-9) for d, cs in zip(diffs, cases)]
            ok = sum(1 for m, cs in zip(a, cases)
                     if m.length is not None and abs(m.length - cs.optimal_length) <= 1e-5 * cs.optimal_length + 1e-5)
            aa = sum(1 for algo in OUR_ANY_ANGLE for m, cs in zip(rows[f"ours/{algo}"], cases)
                     if m.length is not None and m.length <= cs.optimal_length * (1 + 1e-5) + 1e-5)
            n_aa = sum(1 for algo in OUR_ANY_ANGLE for m in rows[f"ours/{algo}"] if m.length is not None)
            opt.add(mp, len(cases), f"{ok}/{len(cases)}", f"{max(diffs):.2e}" if diffs else "—",
                    f"{max(rel):.1e}" if rel else "—", f"{aa}/{n_aa}")
        t.notes.append("median t / pp θ*: per scenario, this planner's median time over pathplanning theta_star's, "
                       "then the median over scenarios (the 512×512 target uses it).")
        opt.notes.append("A* = optimum: |length − optimum| ≤ 1e-5·optimum (+1e-5): the .scen files print about six "
                         "significant digits. Any-angle paths can only be shorter than the 8-connected optimum.")
        self.table("movingai", t)
        self.table("movingai", opt)
        self.fixed_cost()
        if self.slow_peers:
            self.movingai_slow()

    def fixed_cost(self) -> None:
        """Per-call cost independent of the search: start and goal adjacent on the 512×512 map."""
        blocked, cases = movingai_cases("random512-20-0", 1)
        free = ~blocked
        ys, xs = np.nonzero(free[:, :-1] & free[:, 1:])
        s, g = (int(xs[0]), int(ys[0])), (int(xs[0]) + 1, int(ys[0]))
        case = Case("random512-20-0 adjacent", blocked, s, g)
        cons = [ours(a) for a in OUR_ALGORITHMS] + self.fast_peers
        res = measure(case, cons, 9 if self.quick else 31)
        t = Table(f"Fixed per-call cost on the 512×512 map: start {s}, goal {g} (adjacent, 2 expansions)",
                  ["planner", "median ms", "min ms", "kernel ms"])
        for c in cons:
            m = res[c.name]
            t.add(c.name, fmt_ms(m.median_s), fmt_ms(m.min_s), fmt_ms(m.kernel_median_s))
        t.notes.append("What every plan on this map pays before searching: allocating and initialising the "
                       "per-cell arrays (ours: 7 arrays, 49 B/cell; Phi* 2 more) and the wrappers' own work.")
        self.data["fixed_cost"] = {name: _mdict(m) for name, m in res.items()}
        self.table("movingai", t)

    def movingai_slow(self) -> None:
        """python-motion-planning on a handful of scenarios (it is ~100× slower)."""
        maps = ("arena",) if self.quick else MAPS
        mine = [ours(a) for a in OUR_ANY_ANGLE]
        cons = mine + self.fast_peers + self.slow_peers
        t = Table("python-motion-planning on a handful of MovingAI scenarios (1 rep each, interleaved with ours)",
                  ["scenario", "optimum", "planner", "ms", "× ours", "length", "len / ours", "free (exact LOS)"])
        self.data["movingai_slow"] = []
        for mp in maps:
            _, cases = movingai_cases(mp, 1000)
            picks = [cases[int(len(cases) * q)] for q in ((0.5,) if self.quick else (0.25, 0.5, 0.75))]
            for case in picks:
                log(f"python-motion-planning on {case.name}")
                res = measure(case, cons, {c.name: 1 for c in cons}, warmup=False)
                self._note_invalid(case, res)
                for c in self.slow_peers:
                    m = res[c.name]
                    ref = res[f"ours/{FAMILY_OF_OURS[c.family]}"]
                    t.add(case.name, f"{case.optimal_length:.2f}", c.name, fmt_ms(m.median_s),
                          fmt_ratio(m.median_s / ref.median_s) if ref.times_s else "—",
                          f"{m.length:.3f}" if m.length is not None else "not found",
                          f"{m.length / ref.length:.4f}" if m.length and ref.length else "—", _valid_str(m))
                    self.data["movingai_slow"].append({"case": case.name, "planner": c.name, **_mdict(m)})
        self.table("movingai", t)

    # -------------------------------------------------------------- 4. memory
    def memory(self) -> None:
        log("memory: fresh process per plan")
        rows = fresh.memory(quick=self.quick)
        self.data["memory"] = rows
        sc = next((r["scenario"] for r in rows if "scenario" in r), None)
        t = Table(
            "Peak resident memory of one 512×512 plan (random512-20-0, its longest scenario"
            + (f" {tuple(sc['start'])}→{tuple(sc['goal'])}, optimum {sc['optimal_length']:.1f}" if sc else "")
            + "), fresh process each",
            ["planner", "trace", "baseline RSS MiB", "peak RSS MiB", "Δ MiB", "tracemalloc peak MiB", "trace events",
             "trace MiB"],
        )
        for r in rows:
            name = f"{r['library']}/{r['algorithm']}"
            if "error" in r:
                t.add(name, "yes" if r["trace"] else "no", "error", r["error"][:60], "", "", "", "")
                continue
            peak = r["peak_rss_kib"] if r.get("hwm_reset") else r["maxrss_after_kib"]
            t.add(name, "yes" if r["trace"] else "no", fmt_mib(r["baseline_rss_kib"]), fmt_mib(peak),
                  fmt_mib(peak - r["baseline_rss_kib"]), fmt_mib(r["tracemalloc_peak_bytes"], unit="b"),
                  r.get("trace_events", "—"), fmt_mib(r["trace_bytes"], unit="b") if "trace_bytes" in r else "—")
        t.notes.append("Baseline: RSS after imports, map load and one tiny plan (kernel loaded). Peak: VmHWM after "
                       "resetting it (/proc/self/clear_refs) right before the plan. tracemalloc (a second plan) sees "
                       "Python/numpy allocations, not the allocations inside compiled code.")
        self.table("memory", t)

    # ---------------------------------------------------------- 5. first call
    def first_call(self) -> None:
        log("first-call overhead: fresh processes (ours: cold numba cache, then warm)")
        d = fresh.first_call(quick=self.quick)
        self.data["first_call"] = d
        t = Table(
            "First-call overhead, fresh processes on the 100×100 grid (run 1: empty numba cache; run 2: cache filled)",
            ["library", "run", "import s", "first plan s", "warm plan ms", "first-call overhead s",
             "other planners' first-call overhead ms", "process wall s"],
        )
        for lib in ("ours", "pathplanning", "python-motion-planning"):
            for i, r in enumerate(d.get(lib, [])):
                if "error" in r:
                    t.add(lib, i + 1, "error", r["error"][:60], "", "", "", "")
                    continue
                calls = list(r["calls"].items())
                first_name, first = calls[0]
                rest = [max(0.0, c["first_s"] - c["warm_s"]) for _, c in calls[1:]]
                t.add(lib, i + 1, f"{r['import_s']:.3f}", f"{first['first_s']:.3f} ({first_name})",
                      fmt_ms(first["warm_s"]), f"{first['first_s'] - first['warm_s']:.3f}",
                      f"max {max(rest) * 1e3:.1f}" if rest else "—", f"{r['process_wall_s']:.2f}")
        t.notes.append(f"Bare interpreter start-up: {d['python_startup_s']:.3f} s (included in process wall). "
                       "Each of our planners (and risk models) has a compiled search of its own: a process's first plan "
                       "with another one loads its kernel (milliseconds, cache filled) or compiles it (seconds, empty cache).")
        self.table("first_call", t)

    # ---------------------------------------------------------- 5b. cold start
    def cold_start(self) -> None:
        log("cold start: the first `uavplan plan` on an empty numba cache, then warm (fresh processes)")
        d = fresh.cold_start(rounds=1 if self.quick else 3)
        self.data["cold_start"] = d
        hidden = ", ".join(d.get("hidden") or [])
        heads = ["round", "first `uavplan plan` (Python, compiling behind)", "cache full after",
                 "warm `uavplan plan`", "warm `plan --no-record`", "warm import + first `plan()`",
                 "first plan waiting for numba"]
        keys = ("cli_cold", "background_s", "cli_warm", "cli_warm_no_record", "library_warm", "cli_cold_compiled")
        if hidden:
            heads += [f"with {hidden}: warm `uavplan plan`", "`plan --no-record`", "import + first `plan()`"]
            keys += ("cli_warm_venv", "cli_warm_no_record_venv", "library_warm_venv")
        t = Table("Cold and warm start, fresh processes (each round on a new empty numba cache)", heads)

        def cell(v):
            if not isinstance(v, dict):
                return "-" if v is None else f"{v:.1f} s"
            return v.get("error", "")[:40] or f"{v['wall_s']:.2f} s ({v['cpu_s']:.2f} s CPU)"

        for i, r in enumerate(d["rounds"]):
            t.add(i + 1, *(cell(r.get(k)) for k in keys))
        t.notes.append(f"Load average before / after: {d['load']} / {d['load_after']}. The first plan runs the "
                       "kernels' Python code (tools.first_run) while a background process compiles them into the "
                       "cache; its CPU is not in the first plan's (the process is not the plan's child once the "
                       "plan has ended). 'cache full after': from the first plan's start until that process is "
                       "done; the warm runs follow it. 'first plan waiting for numba': UAVPLAN_FIRST_RUN=compile "
                       "on another empty cache, as a plan over the Python budget does; its CPU includes the child "
                       "that compiles the approach kernels beside the search (only when a CPU is spare).")
        if hidden:
            t.notes.append(f"Every process runs as in a README install (`pip install -e \".[test]\"`), which has no "
                           f"{hidden}: this venv holds it for the bench extra (python-motion-planning needs it), and "
                           "numba imports it at its first compile or cache load (its BLAS check) when it is "
                           "installed, though uavplan needs none of it; a `sitecustomize` first on PYTHONPATH makes "
                           f"importing it fail in those processes and their children "
                           f"(`benchmarks.fresh.readme_hidden`). The last three columns are the warm runs again "
                           f"with this venv's {hidden}.")
        self.table("cold_start", t)

    # ------------------------------------------------------------ 6. recording
    def recording(self) -> None:
        log("recording path (fresh process)")
        d = fresh.recording(quick=self.quick)
        self.data["recording"] = d
        t = Table("Recording path: a traced run recorded to Rerun (.rrd) + MCAP, against planning it untraced",
                  ["config", "plan untraced ms", "plan traced ms", "trace events", "make_run s (search / rest)",
                   "record_run s (rrd / mcap)", ".rrd MiB", ".mcap MiB", "record ÷ untraced plan"])
        if not d.get("available"):
            t.add("not available", "", "", "", "", "", "", "", "")
            t.notes.append(f"not available: {d.get('reason') or d.get('error', 'unknown')} — uavlog.record_run / "
                           "planners.run.make_run missing or failing when this run was made.")
        for r in d.get("rows", []):
            if "error" in r:
                t.add(r["config"], fmt_ms(r.get("plan_untraced_s")), fmt_ms(r.get("plan_traced_s")), "",
                      r["error"][:70], "", "", "", "")
                continue
            search = r.get("make_run_timing", {}).get("search_wall_s")
            rest = r["make_run_s"] - search if search is not None else None
            split = (f" ({r['rrd_s']:.2f} / {r['mcap_s']:.2f})" if "rrd_s" in r and "mcap_s" in r else "")
            t.add(r["config"], fmt_ms(r["plan_untraced_s"]), fmt_ms(r["plan_traced_s"]), r["trace_events"],
                  f"{r['make_run_s']:.2f}" + (f" ({search:.3f} / {rest:.2f})" if search is not None else ""),
                  f"{r['record_s']:.2f}{split}", fmt_mib(r["rrd_bytes"], unit="b"), fmt_mib(r["mcap_bytes"], unit="b"),
                  fmt_ratio(r["record_s"] / r["plan_untraced_s"]))
        t.notes.append("make_run = plan with trace + smoothing (every approach) + both validators + metrics; "
                       "rest = everything after the search. record_run writes both files; the split re-times "
                       "uavlog's save_rrd and ArchiveWriter separately.")
        if d.get("import_uavlog_s") is not None:
            t.notes.append(f"import uavlog: {d['import_uavlog_s']:.2f} s (not included above).")
        self.table("recording", t)

    # ------------------------------------------------------------- targets
    def targets(self) -> Table:
        t = Table("Targets (pass/miss; not unit tests)", ["target", "measured", "threshold", "result"])
        g = self.data.get("peer_grids", {}).get(100, {})
        pp = g.get("pathplanning/theta_star")
        pmp = [g[k] for k in ("python-motion-planning/ThetaStar", "python-motion-planning/LazyThetaStar") if k in g]
        pp_len = [g[k]["length"] for k in ("pathplanning/theta_star", "pathplanning/lazy_theta_star")
                  if k in g and g[k]["length"] is not None]
        res = []
        for algo in OUR_ANY_ANGLE:
            m = g.get(f"ours/{algo}")
            if m is None:
                continue
            if pp:
                r = m["median_s"] / pp["median_s"]
                res.append((f"100×100 {algo}: median ≤ {PEER_TARGET:.1f}× pathplanning theta_star",
                            f"{fmt_ms(m['median_s'])} vs {fmt_ms(pp['median_s'])} ms ({r:.2f}×)",
                            f"≤ {PEER_TARGET:.2f}×", r <= PEER_TARGET))
            else:
                res.append((f"100×100 {algo}: median ≤ {PEER_TARGET:.1f}× pathplanning theta_star", "pathplanning missing",
                            "", None))
            if pmp:
                best = min(p["median_s"] for p in pmp)
                sp = best / m["median_s"]
                res.append((f"100×100 {algo}: ≥ 50× faster than python-motion-planning (its faster planner)",
                            f"{sp:.0f}×", "≥ 50×", sp >= 50))
            if pp_len and m["length"] is not None:
                lr = m["length"] / min(pp_len)
                res.append((f"100×100 {algo}: length within 1 % of pathplanning's shorter path",
                            f"{m['length']:.3f} vs {min(pp_len):.3f} ({(lr - 1) * 100:+.2f} %)", "≤ +1 %", lr <= 1.01))
        mv = self.data.get("movingai", {}).get("random512-20-0", {})
        for algo in OUR_ANY_ANGLE:
            tr = mv.get(f"ours/{algo}", {}).get("time_ratio_to_pp_theta")
            if tr:
                med = statistics.median(tr)
                res.append((f"512×512 MovingAI {algo}: median over {len(tr)} scenarios of t / pp theta_star",
                            f"{med:.2f}×", f"≤ {PEER_TARGET:.2f}×", med <= PEER_TARGET))
        if "cold_start" in self.data:
            res.extend(fresh.cold_start_targets(self.data["cold_start"]))
        mem = [r for r in self.data.get("memory", []) if r.get("algorithm") == "phi_star" and r.get("trace")
               and r.get("library") == "ours" and "error" not in r]
        if mem:
            peak = mem[0]["peak_rss_kib"] if mem[0].get("hwm_reset") else mem[0]["maxrss_after_kib"]
            res.append(("peak RSS of one traced 512×512 Phi* plan: flat or lower than before this round",
                        f"{fmt_mib(peak)} MiB", f"≤ {fmt_mib(MEMORY_BEFORE_KIB)} MiB (afc59c1)",
                        peak <= MEMORY_BEFORE_KIB))
        res.append(("never an invalid path (ours, every case of this run)",
                    f"{len(self.invalid_ours)} invalid", "0", not self.invalid_ours))
        for name, measured, thr, ok in res:
            t.add(name, measured, thr, "n/a" if ok is None else "PASS" if ok else "MISS")
        self.data["targets"] = [{"target": a, "measured": b, "threshold": c, "pass": d} for a, b, c, d in res]
        for s in self.invalid_ours[:10]:
            t.notes.append(f"invalid: {s}")
        return t


def _valid_str(m: Measurement) -> str:
    if m.valid is None:
        return "—"
    if m.valid:
        return "yes"
    return f"NO: {len(m.bad_segments)} segment(s) blocked, e.g. {m.bad_segments[0]}"


def _mdict(m: Measurement) -> dict:
    return {
        "median_s": m.median_s, "min_s": m.min_s, "max_s": m.max_s, "times_s": m.times_s,
        "kernel_median_s": m.kernel_median_s, "found": m.found, "length": m.length, "expanded": m.expanded,
        "waypoints": m.waypoints, "valid": m.valid, "bad_segments": [list(map(list, b)) if isinstance(b, tuple) else b
                                                                    for b in m.bad_segments],
        "deterministic": m.deterministic, "error": m.error,
        "path": m.outcome.path.tolist() if m.outcome is not None and m.outcome.found else None,
    }


SECTIONS = {
    "peers": "Peers on their random grids",
    "paper": "The paper's default environments (ours only)",
    "movingai": "MovingAI maps",
    "memory": "Memory",
    "first_call": "First-call overhead",
    "cold_start": "Cold start",
    "recording": "Recording path",
}


def write_page(path: Path, suite: Suite, machine: dict, targets: Table, elapsed: float, argv: list[str]) -> None:
    from .page import render

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(suite, machine, targets, elapsed, argv, SECTIONS))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fast smoke run (< 60 s); does not write the results page")
    ap.add_argument("--out", type=Path, default=None,
                    help="results page to write (default: docs/benchmarks.md for a full run, none for --quick)")
    ap.add_argument("--json", type=Path, default=None, help="also dump the raw measurements as JSON")
    ap.add_argument("--only", default=None,
                    help="comma-separated sections to run: " + ",".join(SECTIONS) + " (default: all)")
    a = ap.parse_args(argv)
    argv_used = sys.argv[1:] if argv is None else list(argv)
    only = set(a.only.split(",")) if a.only else set(SECTIONS)
    unknown = only - set(SECTIONS)
    if unknown:
        ap.error(f"unknown section(s): {', '.join(sorted(unknown))}")
    t_start = time.perf_counter()
    machine = machine_info(ROOT)
    print("Machine: " + "; ".join(f"{k} {v}" for k, v in machine.items()) + "\n", flush=True)
    suite = Suite(a.quick)
    # Import everything and compile/load the kernels now, then freeze the heap so that the
    # collections between timed rounds are cheap (see harness).
    warm = peer_case(50)
    measure(warm, [ours(x) for x in OUR_ALGORITHMS] + suite.fast_peers + suite.slow_peers, 0, check=False)
    check_path(warm, np.array([warm.start, warm.start]))
    gc.collect()
    gc.freeze()
    steps = [("peers", suite.peer_grids), ("paper", suite.paper), ("movingai", suite.movingai),
             ("memory", suite.memory), ("first_call", suite.first_call), ("cold_start", suite.cold_start),
             ("recording", suite.recording)]
    for key, fn in steps:
        if key in only:
            fn()
    targets = suite.targets()
    print(targets.text() + "\n")
    elapsed = time.perf_counter() - t_start
    print(f"Total wall time: {elapsed:.0f} s")
    out = a.out if a.out is not None else (None if a.quick else ROOT / "docs" / "benchmarks.md")
    if out is not None:
        write_page(out, suite, machine, targets, elapsed, argv_used)
        log(f"wrote {out}")
    if a.json is not None:
        suite.data["machine"] = machine
        a.json.write_text(json.dumps(suite.data, indent=1, default=_json_default))
        log(f"wrote {a.json}")
    return 0


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


if __name__ == "__main__":
    sys.exit(main())
