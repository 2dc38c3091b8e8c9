"""``uavplan plan``: plan, smooth, validate and record one run."""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
from pathlib import Path

from .first_run import first_plan
from .errors import UsageError
from .flight_opts import (add_flight_arguments, check_flight_options, flight_cells, flight_header, flight_note,
                          flight_outputs, geotiff_environment, with_flight)
from .live import check_live_options, port_number, serve_until_interrupted, start_stream
from .paths import check_output_dir

COMMAND = "plan"
HELP = "plan one run (default: seeded random 50x50, (5,5) to (45,45))"

DEFAULT_SIZE = 50
#: Largest random grid side the CLI plans (~70 bytes per cell: 4096² cells is ~1.1 GiB).
MAX_SIZE = 4096
DEFAULT_SEED = 7
#: The ``config`` entry of a run whose kernels ran as Python (a first run, :mod:`tools.first_run`): its
#: results are those of the compiled kernels, its timings are not.
PYTHON_KERNELS = ("kernels", "python")


def parse_cell(text: str, what: str) -> tuple[int, int]:
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"{what}: expected X,Y integers, got {text!r}") from None
    return x, y


def weights_text() -> str:
    """The default cost weights as the options write them: ``0.6,1,1.8``."""
    from planners.cost import DEFAULT_WEIGHTS

    return ",".join(f"{w:g}" for w in DEFAULT_WEIGHTS)


def parse_weights(text: str) -> tuple[float, float, float]:
    try:
        w = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--weights: expected KG,KH,KE numbers, got {text!r}") from None
    if len(w) != 3:
        raise UsageError(f"--weights: expected three numbers KG,KH,KE, got {text!r}")
    return w  # type: ignore[return-value]


def add_environment_arguments(p: argparse.ArgumentParser) -> None:
    from planners.grid import DEFAULT_ALTITUDE, DEFAULT_DENSITY

    g = p.add_argument_group("environment")
    g.add_argument("--map", metavar="FILE", help="a MovingAI .map file (or a built-in map name: arena, den101d, Berlin_0_256, random512-20-0)")
    g.add_argument("--scenario", type=int, default=None, metavar="K",
                   help="with --map: plan scenario K (0-based line) of the map's .scen file (default 0, the first)")
    g.add_argument("--size", type=int, default=None, help=f"random grid side (default {DEFAULT_SIZE})")
    g.add_argument("--seed", type=int, default=None, help=f"random grid seed (default {DEFAULT_SEED})")
    g.add_argument("--density", type=float, default=None,
                   help=f"obstacle density of random grids (default {DEFAULT_DENSITY}; not with --map)")
    g.add_argument("--buffer", type=int, default=None, help="safety buffer width in cells (default 1 for random grids, 0 for maps)")
    g.add_argument("--altitude", type=int, default=DEFAULT_ALTITUDE, help=f"drone altitude (default {DEFAULT_ALTITUDE})")



def add_ends_arguments(p: argparse.ArgumentParser) -> None:
    """``--start``, ``--goal`` and ``--clear-ends``, shared by the commands that plan between two cells."""
    p.add_argument("--start", metavar="X,Y", help="start cell (default 5,5 on random grids, the scenario's on --map)")
    p.add_argument("--goal", metavar="X,Y", help="goal cell (default N-5,N-5 on random grids, the scenario's on --map)")
    p.add_argument("--clear-ends", action=argparse.BooleanOptionalAction, default=None,
                   help="alter the random grid: force open ground at the start and goal and within --buffer cells "
                        "of them (reported in the output and the record). Default: on for the default ends (the paper's "
                        "fixed corners, which every seed must let a run use); off for --start/--goal, which are refused "
                        "on a blocked or buffer cell")

def add_search_arguments(p: argparse.ArgumentParser) -> None:
    from planners.search import algorithm_names

    g = p.add_argument_group("search")
    g.add_argument("--algorithm", default="phi_star", help=f"one of {', '.join(algorithm_names())} (default phi_star)")
    g.add_argument("--weights", type=parse_weights, default=None, metavar="KG,KH,KE",
                   help=f"cost weights f = KG*G + KH*H + KE*E (default {weights_text()})")
    g.add_argument("--risk", default="node", help="risk model: node (the paper) or segment (default node)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_environment_arguments(p)
    add_search_arguments(p)
    add_ends_arguments(p)
    p.add_argument("--campaign-seed", type=int, default=None, metavar="S", help="reproduce run --index I of a campaign with seed S")
    p.add_argument("--index", type=int, default=None, metavar="I", help="with --campaign-seed: the run index")
    p.add_argument("--campaign-size", type=int, default=None, metavar="N", help="with --campaign-seed: the grid size of that run")
    p.add_argument("--no-trace", action="store_true", help="do not record the search trace")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    add_flight_arguments(p)
    r = p.add_argument_group("recording")
    r.add_argument("--out", default="runs", metavar="DIR",
                   help="the directory to write <run-id>.rrd and <run-id>.mcap in (default runs/); "
                        "plan writes two files, so --out names a directory, never a file")
    r.add_argument("--no-record", action="store_true", help="write nothing")
    r.add_argument("--no-view", action="store_true",
                   help="leave the archive's view layer out (the Foxglove-schema channels that Foxglove and "
                        "`rerun RUN.mcap` show; docs/recording.md)")
    r.add_argument("--spawn", action="store_true", help="also stream to a spawned Rerun viewer")
    r.add_argument("--connect", metavar="URL", default=None, help="also stream to a running viewer (rerun+http://127.0.0.1:9876/proxy)")
    r.add_argument("--serve", action="store_true", help="also serve the recording for a viewer on 127.0.0.1 until Ctrl-C")
    r.add_argument("--port", type=port_number, default=9876, help="port for --spawn / --serve (default 9876)")


def random_grid_size(args: argparse.Namespace) -> tuple[int, int]:
    """The side and seed of the random grid the options describe (``--size``, ``--seed``), checked."""
    size = DEFAULT_SIZE if args.size is None else args.size
    seed = DEFAULT_SEED if args.seed is None else args.seed
    if size < 3:
        raise UsageError(f"--size: must be at least 3, got {size}")
    if size > MAX_SIZE:
        raise UsageError(f"--size: at most {MAX_SIZE} (a grid of {size}x{size} cells would need "
                         f"~{size * size * 70 / 2**30:.0f} GiB to plan), got {size}")
    if seed < 0:
        raise UsageError(f"--seed: must be a non-negative integer, got {seed}")
    return size, seed


def map_environment(args: argparse.Namespace):
    """The MovingAI map of ``--map`` and its start and goal: ``--start/--goal``, else scenario ``--scenario``."""
    from planners import Environment, PlanningError
    from planners.grid import read_scenarios

    if args.size is not None or args.seed is not None:
        raise UsageError("--map cannot be combined with --size/--seed")
    if args.density is not None:
        raise UsageError("--density sets the obstacles of random grids; a --map is planned as it is")
    if args.clear_ends:
        raise UsageError("--clear-ends alters random grids (--size/--seed) only, not --map")
    env = Environment.from_movingai(args.map, buffer=0 if args.buffer is None else args.buffer, altitude=args.altitude)
    if args.start or args.goal:
        if args.scenario is not None:
            raise UsageError("--scenario gives the start and goal: not with --start/--goal")
        if not (args.start and args.goal):
            raise UsageError("--start and --goal go together")
        return env, parse_cell(args.start, "--start"), parse_cell(args.goal, "--goal")
    try:
        scenarios = read_scenarios(args.map)
    except PlanningError:
        raise UsageError(f"--map {args.map}: no .scen file beside it to take a start and goal from; "
                         "give --start X,Y --goal X,Y") from None
    k = 0 if args.scenario is None else args.scenario
    if not 0 <= k < len(scenarios):
        raise UsageError(f"--scenario: {args.map} has scenarios 0..{len(scenarios) - 1}, got {k}")
    return env, scenarios[k].start, scenarios[k].goal



def environment_from_args(args: argparse.Namespace):
    """The environment and the ends the options describe: ``(env, start, goal, config)``.

    A ``--map`` with ``--start/--goal`` or a scenario; or a random grid (``--size/--seed``)
    that is the seed's own unless ``--clear-ends`` (on for the default ends) alters it;
    ``config`` records what was chosen (``size``, ``seed``, ``clear_ends``).
    """
    from planners import Environment
    from planners.grid import DEFAULT_DENSITY

    if getattr(args, "geotiff", None) is not None:
        if args.map or args.size is not None or args.seed is not None or args.density is not None or args.clear_ends:
            raise UsageError("--geotiff is the terrain: not with --map/--size/--seed/--density/--clear-ends")
        env = geotiff_environment(args)
        if bool(args.start) != bool(args.goal):
            raise UsageError("--start and --goal go together")
        if args.start:
            return env, parse_cell(args.start, "--start"), parse_cell(args.goal, "--goal"), {"geotiff": str(args.geotiff)}
        start, goal = env.random_start_goal(0)  # a raster has no scenarios: a seeded pair, as documented
        return env, start, goal, {"geotiff": str(args.geotiff)}
    if args.map:
        env, start, goal = map_environment(args)
        return env, start, goal, {"map": args.map}
    size, seed = random_grid_size(args)
    start = parse_cell(args.start, "--start") if args.start else (5, 5)
    goal = parse_cell(args.goal, "--goal") if args.goal else (size - 5, size - 5)
    if bool(args.start) != bool(args.goal):
        raise UsageError("--start and --goal go together")
    # The default ends are the paper's fixed corners, planned on every seed's grid, so they are
    # kept clear; ends the user names are planned on the grid the seed gives unless asked.
    clear = not args.start if args.clear_ends is None else args.clear_ends
    # an end outside the grid is left for plan() to refuse, in its own words
    keep = tuple(c for c in (start, goal) if 0 <= c[0] < size and 0 <= c[1] < size) if clear else ()
    env = Environment.random(size, seed, density=DEFAULT_DENSITY if args.density is None else args.density,
                             altitude=args.altitude, buffer=1 if args.buffer is None else args.buffer,
                             keep_clear=keep)
    return env, start, goal, {"size": size, "seed": seed, "clear_ends": clear}

def run(args: argparse.Namespace) -> int:
    from planners.run import make_run

    check_live_options(args)
    check_flight_options(args)
    if not args.no_record:
        check_output_dir(args.out, "--out")
    if (args.campaign_seed is None) != (args.index is None):
        raise UsageError("--campaign-seed and --index go together")
    if args.scenario is not None and not args.map:
        raise UsageError("--scenario picks a line of a map's .scen file: it needs --map")
    weights = {} if args.weights is None else {"weights": args.weights}
    config = {"command": "plan"}
    if args.campaign_seed is not None:
        from planners.campaign_items import reproduce_run

        if args.map or args.size is not None or args.seed is not None or args.start or args.goal:
            raise UsageError("--campaign-seed reproduces a campaign run: it takes --campaign-size and the campaign's "
                             "options (--algorithm, --weights, --risk, --density, --buffer, --altitude), "
                             "not --map/--size/--seed/--start/--goal")
        if args.clear_ends:
            raise UsageError("--clear-ends: a campaign's maps are never altered, so its runs are reproduced without it")
        if args.index < 0:
            raise UsageError(f"--index: must be non-negative, got {args.index}")
        if args.campaign_size is None:
            raise UsageError("--campaign-seed: give the grid size of the run too (--campaign-size N)")
        density = {} if args.density is None else {"density": args.density}

        def compute(python: bool):
            run_ = reproduce_run(args.campaign_seed, args.index, size=args.campaign_size, algorithm=args.algorithm,
                                 trace=not args.no_trace, risk=args.risk, buffer=args.buffer, altitude=args.altitude,
                                 **weights, **density)
            if python:
                run_.config[PYTHON_KERNELS[0]] = PYTHON_KERNELS[1]
            return run_
    else:
        env, start, goal, env_config = environment_from_args(args)
        config.update(env_config)

        def compute(python: bool):
            return make_run(env, start, goal, algorithm=args.algorithm, risk=args.risk, trace=not args.no_trace,
                            config={**config, **dict([PYTHON_KERNELS] if python else [])}, **weights)
    return first_plan(compute, lambda run_: _finish(args, run_), algorithm=args.algorithm, risk=args.risk,
                      meanwhile=_recording_imports(args))


def _recording_imports(args: argparse.Namespace):
    """What a first run imports while the compile child finishes: the recording modules (rerun), if it records."""
    if args.no_record:
        return None
    return lambda: importlib.import_module("uavlog.record")


def _finish(args: argparse.Namespace, run_) -> int:
    from tools.summary import run_summary

    run_ = with_flight(run_, args)
    written: dict[str, str] = {}
    if not args.no_record:
        from uavlog import record_run

        rrd, mcap = record_run(run_, Path(args.out), view=not args.no_view)
        written = {"rrd": str(rrd), "mcap": str(mcap)}
    live = start_stream(run_, args) if (args.spawn or args.connect or args.serve) else None
    summary = run_summary(run_)
    summary["written"] = written
    flight_outputs(run_, args, summary)
    if args.json:
        json.dump(summary, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(format_summary(summary, color=sys.stdout.isatty() and not os.environ.get("NO_COLOR")))
    sys.stdout.flush()
    if live is not None:
        if args.serve:
            serve_until_interrupted([live], live.url)
        else:
            live.close()
    return 0


def _fmt(v: float) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"


def _python_note(s: dict) -> str:
    return " (the kernels' Python code: a first run)" if s.get("kernels") == "python" else ""


def format_summary(s: dict, *, color: bool = False) -> str:
    """The plan summary; ``color`` puts each approach's palette colour (a swatch) before its name (for terminals)."""
    from uavlog.palette import ansi_swatch

    r = s["search"]
    head = f"run {s['run_id']}: {s['algorithm']} on {s['environment']}, {tuple(s['start'])} -> {tuple(s['goal'])}"
    if r["found"]:
        lines = [head, f"  found: {r['found']}   length: {_fmt(r['length'])}   cost: {_fmt(r['cost'])}   "
                       f"waypoints: {r['waypoints']}   expanded: {r['expanded']}   runtime: {r['runtime_s'] * 1000:.2f} ms"
                       + _python_note(s)]
    else:
        lines = [head, f"  no path: {s['no_path_reason']}",
                 f"  expanded: {r['expanded']}   runtime: {r['runtime_s'] * 1000:.2f} ms" + _python_note(s)]
    if s["cleared"]:
        cells = ", ".join(str(tuple(c)) for c in s["cleared"])
        lines.insert(1, f"  map altered: open ground forced at {cells} and around them "
                        f"(clear-ends; --no-clear-ends plans the seed's own map)")
    if s["approaches"]:
        pad = "   " if color else ""
        lines.append(f"  {pad}{'approach':<30} {'round+buf':>9}  {'round':>5}  {'exact+buf':>9}  {'exact':>5}  {'length':>7}  {'max-curv':>8}  {'clear+buf':>9}" + flight_header(s))
        for a in s["approaches"]:
            v = a["verdicts"]
            yes = lambda k: "pass" if v[k] else "FAIL"  # noqa: E731
            it = f" ({a['iterations']} it{'' if a['converged'] else ', not converged'})" if a["converged"] is not None else ""
            swatch = f"{ansi_swatch(a['approach'])} " if color else ""
            lines.append(
                f"  {swatch}{a['approach'] + it:<30} {yes('rounding+safety'):>9}  {yes('rounding'):>5}  "
                f"{yes('exact+safety'):>9}  {yes('exact'):>5}  {_fmt(a['length']):>7}  {_fmt(a['max_curvature']):>8}  "
                f"{_fmt(a['clearance_safety']):>9}" + flight_cells(a)
            )
    if s["approaches"]:
        lines.append("  clear+buf: exact clearance with the safety buffer, the distance from the curve to the nearest "
                     "blocked or buffer square (0 = touching; --json has both clearances)")
        lines += flight_note(s)
    for kind, path in s.get("written", {}).items():
        lines.append(f"  wrote {path}")
    if "rrd" in s.get("written", {}):
        lines.append(f"  open it with: rerun {s['written']['rrd']}")
    return "\n".join(lines) + "\n"
