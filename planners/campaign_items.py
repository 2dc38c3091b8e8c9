"""Evaluation campaigns (paper §4.4–4.6): what each run of a campaign is, derived from seeds.

A campaign is a list of *items* — one environment each (a random grid of one size, or
a MovingAI scenario) — and every item is planned with every configured algorithm.
Item ``k`` of size ``N`` draws its grid and its start/goal from
``SeedSequence([campaign_seed, N, k])``, so any single run can be reproduced alone
from ``(campaign_seed, size, index)`` without the rest of the campaign.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .cost import DEFAULT_WEIGHTS, check_risk, check_weights
from .errors import PlanningError
from .grid import DEFAULT_ALTITUDE, DEFAULT_DENSITY, Environment, read_scenarios
from .run import Run, make_run, unplannable_run

__all__ = ["CampaignConfig", "CampaignItem", "items", "compute_item", "reproduce_run", "PAPER_SIZES", "PAPER_ENVS"]

PAPER_SIZES = (30, 50, 100)
PAPER_ENVS = 1000
#: Largest random grid side a campaign plans (each worker holds a few grids of ~70 B/cell).
MAX_CAMPAIGN_SIZE = 4096


@dataclass(frozen=True)
class CampaignConfig:
    """Everything that defines a campaign; JSON-ready via :meth:`to_dict`.

    ``maps`` (MovingAI map names or paths) replaces the random grids when given:
    then ``envs`` scenarios are taken from each map's ``.scen`` file, evenly spaced.
    ``approaches``: ``(approach, driver)`` pairs (labels such as ``"adaptive_corner_exact"`` are
    accepted and stored as their pairs, :func:`planners.bezier.as_smoothings`); ``None`` for
    :data:`planners.bezier.DEFAULT_SMOOTHINGS`.
    ``flight`` (``v_max, a_max, cell_size``): every run's ``config["flight"]`` carries these
    limits, from which its flights are recomputed (:func:`planners.flight.run_flights`).
    ``unknown``: fly every item into unknown terrain with each algorithm instead of planning
    it (:mod:`planners.unknown_campaign`; Incremental Phi* is then an algorithm too), the
    drone sensing ``sensor_radius`` cells around it.
    """

    seed: int = 0
    sizes: tuple[int, ...] = PAPER_SIZES
    envs: int = PAPER_ENVS
    algorithms: tuple[str, ...] = ("phi_star",)
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS
    risk: str = "node"
    density: float = DEFAULT_DENSITY
    buffer: int | None = None  # None: 1 for random grids (the paper), 0 for MovingAI maps
    altitude: int = DEFAULT_ALTITUDE
    approaches: tuple[tuple[str, str | None], ...] | None = None
    trace: bool = False
    maps: tuple[str, ...] = ()
    flight: tuple[float, float, float] | None = None
    unknown: bool = False
    sensor_radius: float = 5.0

    def __post_init__(self) -> None:
        from .bezier import as_smoothings, smoothing_label
        from .search import ALGORITHMS

        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise PlanningError(f"seed: expected a non-negative int, got {self.seed!r}", argument="seed")
        if not self.algorithms:
            raise PlanningError("algorithms: at least one is needed", argument="algorithms")
        if self.approaches is not None:
            try:
                object.__setattr__(self, "approaches", as_smoothings(self.approaches))
            except PlanningError as exc:
                raise PlanningError(str(exc), argument="approaches") from None
        labels = tuple(smoothing_label(*p) for p in self.approaches or ())
        for name, values in (("algorithms", self.algorithms), ("sizes", self.sizes), ("maps", self.maps),
                             ("approaches", labels)):
            dup = sorted({v for v in values if list(values).count(v) > 1}, key=str)
            if dup:  # run ids would repeat and every report would count those runs twice
                raise PlanningError(f"{name}: listed more than once: {', '.join(map(str, dup))}", argument=name)
        if self.approaches is not None and not self.approaches:
            raise PlanningError("approaches: at least one is needed (omit the option for all)", argument="approaches")
        for a in self.algorithms:
            if a not in ALGORITHMS and not self.unknown:  # an unknown-terrain campaign checks its own below
                raise PlanningError(f"algorithm: unknown {a!r}; known: {', '.join(ALGORITHMS)}", argument="algorithms")
        if not self.maps:
            if not self.sizes:
                raise PlanningError("sizes: at least one grid size is needed", argument="sizes")
            for n in self.sizes:
                if not isinstance(n, int) or n < 3:
                    raise PlanningError(f"sizes: every size must be an int >= 3, got {n!r}", argument="sizes")
                if n > MAX_CAMPAIGN_SIZE:
                    raise PlanningError(f"sizes: at most {MAX_CAMPAIGN_SIZE} per side, got {n}", argument="sizes")
        if not isinstance(self.envs, int) or self.envs < 1:
            raise PlanningError(f"envs: must be at least 1, got {self.envs!r}", argument="envs")
        object.__setattr__(self, "weights", check_weights(self.weights))
        check_risk(self.risk)
        if not 0.0 <= self.density <= 1.0:
            raise PlanningError(f"density: expected a fraction in [0, 1], got {self.density!r}", argument="density")
        if self.buffer is None:
            object.__setattr__(self, "buffer", 0 if self.maps else 1)
        if isinstance(self.buffer, bool) or not isinstance(self.buffer, int) or self.buffer < 0:
            raise PlanningError(f"buffer: must be non-negative, got {self.buffer!r}", argument="buffer")
        for m in self.maps:
            Environment.from_movingai(m, buffer=self.buffer)  # fail early on an unreadable map
        if self.flight is not None:
            from .flight import FlightLimits

            lim = FlightLimits(*self.flight)
            object.__setattr__(self, "flight", (lim.v_max, lim.a_max, lim.cell_size))
        if self.unknown:
            from .unknown_campaign import check_unknown_config

            check_unknown_config(self)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if not self.unknown:  # a plan campaign's record is what it was before flights existed
            del d["unknown"], d["sensor_radius"]
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = [list(x) if isinstance(x, tuple) else x for x in v]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "CampaignConfig":
        d = dict(d)
        for k in ("sizes", "algorithms", "weights", "maps", "flight"):
            if k in d and d[k] is not None:
                d[k] = tuple(d[k])
        if d.get("approaches") is not None:  # pairs; labels in the archives before format 3
            d["approaches"] = tuple(tuple(a) if isinstance(a, list) else a for a in d["approaches"])
        return cls(**d)


@dataclass(frozen=True)
class CampaignItem:
    """One environment of a campaign: ``(group, index)``; group is a size or a map name."""

    position: int
    group: str
    size: int | None
    index: int
    map: str | None = None


def items(config: CampaignConfig) -> list[CampaignItem]:
    """The campaign's items in archive order."""
    out: list[CampaignItem] = []
    if config.maps:
        for m in config.maps:
            for k in range(config.envs):
                out.append(CampaignItem(len(out), str(m), None, k, map=str(m)))
    else:
        for n in config.sizes:
            for k in range(config.envs):
                out.append(CampaignItem(len(out), f"{n}x{n}", n, k))
    return out


def _seed_sequence(config_seed: int, size: int, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(config_seed), int(size), int(index)])


def environment_for(config: CampaignConfig, item: CampaignItem) -> tuple[Environment, Any, Any, dict]:
    """The environment, start and goal of one item, and its provenance.

    Start and goal are ``None`` when the environment offers none (``prov["unplannable"]``
    says why); the campaign records such an item as a run without a path.
    """
    if item.map is not None:
        env = Environment.from_movingai(item.map, buffer=config.buffer, altitude=config.altitude)
        scens = read_scenarios(item.map)
        if not scens:
            raise PlanningError(f"map {item.map!r}: no scenarios")
        step = max(1, len(scens) // config.envs)
        first = (item.index * step) % len(scens)
        # With a safety buffer a scenario's start or goal may lie in it: take the next one that is plannable.
        for skipped in range(len(scens)):
            j = (first + skipped) % len(scens)
            sc = scens[j]
            if all(env.inside(*c) and env.passable[c[1], c[0]] for c in (sc.start, sc.goal)):
                return env, sc.start, sc.goal, {"map": item.map, "scenario": j, "skipped_scenarios": skipped,
                                                "optimal_length": sc.optimal_length}
        return env, None, None, {"map": item.map, "unplannable":
                                 f"no scenario has a passable start and goal with buffer {config.buffer}"}
    ss = _seed_sequence(config.seed, item.size, item.index)
    env_seed, pick_seed = (int(s.generate_state(1)[0]) for s in ss.spawn(2))
    env = Environment.random(item.size, env_seed, density=config.density, buffer=config.buffer, altitude=config.altitude)
    prov = {"env_seed": env_seed, "pick_seed": pick_seed}
    try:
        start, goal = env.random_start_goal(pick_seed)
    except PlanningError as exc:  # e.g. a buffer so wide that fewer than two free cells remain
        return env, None, None, {**prov, "unplannable": str(exc)}
    return env, start, goal, prov


def _run_config(config: CampaignConfig, item: CampaignItem, prov: dict) -> dict[str, Any]:
    cfg = {"campaign_seed": config.seed, "group": item.group, "size": item.size, "index": item.index, **prov}
    if config.flight is not None:
        cfg["flight"] = dict(zip(("v_max", "a_max", "cell_size"), config.flight))
    if config.unknown:
        cfg["sensor_radius"] = config.sensor_radius
    return cfg


def warm(config: CampaignConfig) -> None:
    """Load (or compile) every kernel the runs of a plan campaign ``config`` call: the search
    kernel of each algorithm under the campaign's risk model (:func:`planners.search.warmup`)
    and every kernel after the search (:func:`planners.run.warm_approaches`). Each does its
    work once a process and returns at once after that.

    :func:`compute_item` calls it first, so that no run's ``timing`` holds numba's cache
    load: not the first run's ``search_wall_s`` (``plan()`` keeps its own load out of
    ``search_s`` only), nor the phases after the search of the first run whose path takes a
    kernel the runs before it did not (an adaptive approach's first iteration loads the
    construction, judge and metrics kernels on their own, ~40 ms). A worker pays it once,
    before its first run, whichever runs it is given.
    """
    from .run import warm_approaches
    from .search import warmup

    for algorithm in config.algorithms:
        warmup(algorithm, config.risk)
    warm_approaches()


def compute_item(config: CampaignConfig, item: CampaignItem) -> list[Any]:
    """Every run of one item (one per algorithm), deterministic in (config, item).

    Plan campaigns give :class:`Run` records; ``config.unknown`` gives
    :class:`planners.unknown_campaign.FlightRun` records (deterministic but for runtimes).
    A plan campaign's first item in a process loads every kernel first (:func:`warm`).
    """
    env, start, goal, prov = environment_for(config, item)
    if config.unknown:
        from .unknown_campaign import compute_flights

        return compute_flights(config, item, env, start, goal,
                               {f"{item.group}-{item.index:05d}-{a}": _run_config(config, item, prov)
                                for a in config.algorithms})
    warm(config)
    runs = []
    for algorithm in config.algorithms:
        cfg = _run_config(config, item, prov)
        run_id = f"{item.group}-{item.index:05d}-{algorithm}"
        if start is None:  # recorded and counted as an environment without a path, not dropped
            runs.append(unplannable_run(env, algorithm=algorithm, weights=config.weights, risk=config.risk,
                                        run_id=run_id, config=cfg))
            continue
        runs.append(
            make_run(env, start, goal, algorithm=algorithm, weights=config.weights, risk=config.risk,
                     trace=config.trace, approaches=config.approaches, run_id=run_id, config=cfg)
        )
    return runs


def reproduce_run(campaign_seed: int, index: int, *, size: int | None = None, algorithm: str = "phi_star",
                  trace: bool = True, **settings: Any) -> Run:
    """One run of a random-grid campaign, alone: the same record the campaign archived.

    ``settings`` are further :class:`CampaignConfig` fields (weights, risk, density, ...)
    when the campaign did not use the defaults.
    """
    if size is None:
        raise PlanningError("size: reproducing a campaign run needs its grid size", argument="size")
    config = CampaignConfig(seed=campaign_seed, sizes=(size,), envs=index + 1, algorithms=(algorithm,), trace=trace, **settings)
    return compute_item(config, CampaignItem(0, f"{size}x{size}", size, index))[0]
