"""JSON-ready summaries of runs, shared by the commands that print them."""

from __future__ import annotations

from uavlog.codec import strict_json


def environment_label(env) -> str:
    src = env.source
    h, w = env.shape
    if src.get("kind") == "random":
        return f"random {w}x{h} seed {src.get('seed')}"
    if src.get("kind") == "movingai":
        return f"map {src.get('map')} ({w}x{h})"
    return f"{src.get('kind', 'array')} {w}x{h}"


def no_path_reason(env, start, goal) -> str:
    """Why a search found no path, as far as the map tells."""
    from planners.connectivity import reachable_cells

    reach = reachable_cells(env.passable, tuple(start))
    if not reach[goal[1], goal[0]]:
        n = int(reach.sum())
        return (f"the goal is not in the start's connected component of passable cells "
                f"(the start reaches {n} cell{'' if n == 1 else 's'}, under the octile rule)")
    return "the start and goal are connected, yet the search found no path"


def run_summary(run) -> dict:
    """Everything a person wants from one run, as strict JSON types (non-finite floats → None)."""
    from uavlog.rows import approach_rows

    search = run.search.summary()
    out = {
        "run_id": run.run_id,
        "algorithm": run.algorithm,
        "environment": environment_label(run.env),
        # cells a random grid was cleared around after its draw (Environment.random's keep_clear)
        "cleared": [list(c) for c in run.env.source.get("keep_clear", [])],
        "start": list(run.start),
        "goal": list(run.goal),
        "weights": list(run.weights),
        "risk": run.risk,
        "search": search,
        # "python" when the kernels ran as Python (a first run, tools.first_run): the timings are Python's
        "kernels": run.config.get("kernels", "compiled"),
        "no_path_reason": None if run.search.found else no_path_reason(run.env, run.start, run.goal),
        "approaches": [],
    }
    labels = {"rounding_safety": "rounding+safety", "rounding": "rounding", "exact_safety": "exact+safety", "exact": "exact"}
    for rec, row in zip(run.approaches, approach_rows(run)):
        out["approaches"].append({
            "approach": row["approach"],
            "verdicts": {label: row[col] for col, label in labels.items()},
            **{k: row[k] for k in ("length", "max_curvature", "heading_change", "max_deviation",
                                   "clearance_safety", "clearance")},
            "iterations": row["iterations"],
            "converged": row["converged"],
            "samples": int(len(rec.verdicts[("rounding", True)].points)),
        })
    return strict_json(out)
