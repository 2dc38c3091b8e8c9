"""Every registered planner over the catalogue, against independent oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners import Environment, PlanningError, algorithm_names, line_of_sight, plan
from planners.cost import path_cost, path_length, path_risk
from planners.trace import EVENT_KINDS

from .catalogue import CATALOGUE, grid_optimum_segment_risk, reachable_bfs

ALGOS = algorithm_names()
WEIGHTS = [(0.6, 1.0, 1.8), (1.0, 1.0, 0.0)]


def test_registry_lists_the_four_planners():
    assert ALGOS == ["a_star", "basic_theta_star", "lazy_theta_star", "phi_star"]


def check_result(env, res, start, goal, weights, risk):
    if not res.found:
        assert res.path.shape == (0, 2) and res.length == 0.0 and math.isinf(res.cost)
        return
    path = res.path
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(goal)
    for a, b in zip(path[:-1], path[1:]):
        assert tuple(a) != tuple(b)
        assert line_of_sight(env, tuple(a), tuple(b)), f"segment {a}->{b} is not free"
    assert res.length == pytest.approx(path_length(path), rel=1e-12, abs=1e-12)
    assert res.cost == pytest.approx(path_cost(env, path, weights, risk), rel=1e-9, abs=1e-12)
    assert res.risk_integral == pytest.approx(path_risk(env, path), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("case", CATALOGUE, ids=lambda c: c.name)
@pytest.mark.parametrize("algorithm", ALGOS)
@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize("risk", ["node", "segment"])
def test_catalogue(case, algorithm, weights, risk):
    env, start, goal = case.build()
    res = plan(env, start, goal, algorithm=algorithm, weights=weights, risk=risk)
    assert reachable_bfs(env, start, goal) == case.reachable
    assert res.found == case.reachable
    check_result(env, res, start, goal, weights, risk)
    if case.name == "start_is_goal":
        assert res.path.tolist() == [list(start)] and res.expanded == 1
    if case.name in ("corridor_1xN", "open_field", "adjacent_goal") and algorithm != "a_star":
        assert len(res.path) == 2  # one straight segment


@pytest.mark.parametrize("algorithm", ALGOS)
def test_random_grids_found_iff_reachable(algorithm):
    for seed in range(40):
        env = Environment.random(20, seed=seed, density=0.25)
        start, goal = env.random_start_goal(seed)
        res = plan(env, start, goal, algorithm=algorithm)
        assert res.found == reachable_bfs(env, start, goal), seed
        check_result(env, res, start, goal, (0.6, 1.0, 1.8), "node")
        res = plan(env, start, goal, algorithm=algorithm, weights=(1, 1, 0), risk="segment")
        check_result(env, res, start, goal, (1, 1, 0), "segment")


def test_any_angle_not_longer_than_a_star_with_length_weights():
    # Theta* variants may be longer than A* in rare cases, but on open ground they are shorter.
    env = Environment(np.zeros((30, 30), dtype=int), buffer=0)
    a = plan(env, (0, 0), (29, 17), algorithm="a_star", weights=(1, 1, 0))
    for algorithm in ALGOS[1:]:
        r = plan(env, (0, 0), (29, 17), algorithm=algorithm, weights=(1, 1, 0))
        assert r.length == pytest.approx(math.hypot(29, 17))
        assert r.length < a.length


def risky_column():
    """21×21 open grid with a risky column (elevation 55, risk 1 + 55/60) at x = 10, y = 2..20.

    The gap is y = 0..1. Worked by hand, under segment risk with weights (1, 1, 50):
    crossing the column costs at least 50·(1 + 55/60) ≈ 96 extra, so an optimal path
    uses the gap. The best 8-connected path from (2, 18) to (18, 18) runs octilely to
    the gap cell (10, 1) and back down: 2·(8√2 + 9) ≈ 40.63 (A*'s cost). No free path
    is shorter than the Euclidean one around the column's top corners (9.5, 1.5) and
    (10.5, 1.5): 2·√(7.5² + 16.5²) + 1 = 37.25.
    """
    elev = np.zeros((21, 21), dtype=int)
    elev[2:21, 10] = 55
    return Environment(elev, altitude=60, buffer=1), (2, 18), (18, 18)


@pytest.mark.parametrize("algorithm", ALGOS)
def test_segment_risk_detours_through_the_gap_instead_of_crossing_risky_cells(algorithm):
    # Basic and Lazy Theta* took path 2 whenever it was visible, so they flew straight
    # through the column (cost 111.83, 2.8× A*'s): integrated risk breaks the triangle
    # inequality that rule assumes.
    env, start, goal = risky_column()
    weights = (1.0, 1.0, 50.0)
    res = plan(env, start, goal, algorithm=algorithm, weights=weights, risk="segment")
    check_result(env, res, start, goal, weights, "segment")
    a_star_cost = 2 * (8 * math.sqrt(2) + 9)
    assert res.risk_integral == pytest.approx(0.0, abs=1e-9), res.path.tolist()  # no length inside a risky square
    assert 2 * math.hypot(7.5, 16.5) + 1 - 1e-9 <= res.cost <= 1.02 * a_star_cost, res.path.tolist()
    if algorithm == "a_star":
        assert res.cost == pytest.approx(a_star_cost, rel=1e-12)


def test_segment_risk_any_angle_cost_stays_near_the_grid_optimum():
    # Target: on seeded random grids every any-angle planner's cost is at most 1.02× the
    # 8-connected optimum in at least 98 % of them, and never above 1.10×. Before the
    # min-rule, Basic and Lazy Theta* exceeded 1.05× on about a third of such grids.
    weights = (1.0, 1.0, 5.0)
    ratios = {a: [] for a in ALGOS}
    for seed in range(40):
        env = Environment.random(50, seed=seed)
        start, goal = env.random_start_goal(seed)
        best = grid_optimum_segment_risk(env, start, goal, weights)
        if math.isinf(best):
            continue
        for algorithm in ALGOS:
            res = plan(env, start, goal, algorithm=algorithm, weights=weights, risk="segment")
            ratios[algorithm].append(res.cost / best)
    assert len(ratios["a_star"]) >= 35
    # A* is optimal among 8-connected paths (kh·H never exceeds the remaining cost when kg = kh = 1)
    assert np.allclose(ratios["a_star"], 1.0, rtol=1e-9, atol=0)
    for algorithm in ALGOS[1:]:
        r = np.array(ratios[algorithm])
        assert (r > 1.02).mean() <= 0.02 and r.max() <= 1.10, (algorithm, r.round(3).tolist())


@pytest.mark.parametrize("algorithm", ALGOS)
def test_segment_risk_lazy_theta_star_does_not_return_a_goal_repaired_through_a_risky_cell(algorithm):
    # x→, y↓; start (2, 1) is safe (44: risk 11/15), (2, 0) risky (57: 1 + 19/20), '#' blocked.
    #   . . r .
    #   . # S #
    #   . # . r
    #   . . . r
    # Worked by hand, weights (1, 1, 5): up through (2, 0) to the goal (1, 0) costs
    # (1 + 5·(11/15 + 39/20)/2) + (1 + 5·(39/20)/2) = 13.583; the detour round the left,
    # 8 unit steps paying only the start's half cell, costs 8 + 5·(11/15)/2 = 9.833, and
    # nothing shorter is free. Lazy Theta* popped the goal on its assumed shortcut from the
    # start (through the blocked (1, 1): g 4.0), repaired it through (2, 0) and returned
    # 13.583; the repaired goal must go back into the open list instead.
    elev = np.array([[0, 0, 57, 0], [0, 100, 44, 86], [0, 63, 0, 59], [0, 0, 0, 51]])
    env = Environment(elev, buffer=0)
    weights = (1.0, 1.0, 5.0)
    res = plan(env, (2, 1), (1, 0), algorithm=algorithm, weights=weights, risk="segment", trace=True)
    check_result(env, res, (2, 1), (1, 0), weights, "segment")
    assert res.cost == pytest.approx(8 + 5 * (11 / 15) / 2, rel=1e-12), res.path.tolist()
    assert res.trace.counts()["expand"] == res.expanded


def test_segment_risk_lazy_theta_star_repair_weighs_path_2_through_a_closed_neighbours_parent():
    # x→, y↓; (1, 0) blocked, (2, 1) safe (39: risk 0.65); start S (1, 2), goal G (2, 0).
    #   . # G
    #   . . s
    #   . S .
    # Worked by hand, weights (1, 1, 5): G is pushed only from (2, 1), whose parent is
    # (1, 1) (path 1, 1 + 1 + 5·0.65/2 = 3.625, beats path 2 from S, √2·(1 + 5·0.65/2)
    # = 3.712), so Lazy Theta* assumes parent (1, 1) for G. At G's expansion that line of
    # sight fails (it touches (1, 0)'s corner). One step from the closed neighbour (2, 1)
    # gives 3.625 + 1 + 5·0.65/2 = 6.25; path 2 through the parent of G's closed diagonal
    # neighbour (1, 1) is the segment S→G, free, crossing (2, 1) for a quarter of its
    # length: √5·(1 + 5·0.65/4) = 4.053 — the best centre-to-centre path there is.
    elev = np.array([[0, 100, 0], [0, 0, 39], [0, 0, 0]])
    env = Environment(elev, buffer=0)
    weights = (1.0, 1.0, 5.0)
    res = plan(env, (1, 2), (2, 0), algorithm="lazy_theta_star", weights=weights, risk="segment")
    check_result(env, res, (1, 2), (2, 0), weights, "segment")
    assert res.path.tolist() == [[1, 2], [2, 0]]
    assert res.cost == pytest.approx(math.sqrt(5) * (1 + 5 * 0.65 / 4), rel=1e-12)


@pytest.mark.parametrize("algorithm", ALGOS)
def test_determinism_and_trace_does_not_change_result(algorithm):
    a = Environment.random(60, seed=11)
    b = Environment.random(60, seed=11)
    assert a == b and np.array_equal(a.classes, b.classes)
    assert Environment.random(60, seed=12) != a
    start, goal = a.random_start_goal(5)
    assert (start, goal) == b.random_start_goal(5)
    r1 = plan(a, start, goal, algorithm=algorithm)
    r2 = plan(b, start, goal, algorithm=algorithm, trace=True)
    assert r1.same_outcome(r2)
    assert r1.trace is None and r2.trace is not None


@pytest.mark.parametrize("algorithm", ["a_star", "basic_theta_star", "phi_star"])
def test_a_long_trace_survives_the_buffer_growth(algorithm):
    # The kernel's trace buffers start at 1024 events and double when full (an element-wise
    # copy). Thousands of events here: the first one, and every path cell's expansion, must
    # come through the copies intact — its g is the path's own length to it (kg = 1, no risk).
    env = Environment.random(100, seed=4, keep_clear=((2, 2), (97, 97)))
    res = plan(env, (2, 2), (97, 97), algorithm=algorithm, weights=(1.0, 1.0, 0.0), trace=True)
    tr = res.trace
    assert res.found and len(tr) > 4 * 1024
    assert (tr.step[0], EVENT_KINDS[tr.kind[0]], tuple(tr.cell[0]), tuple(tr.parent[0]), tr.g[0]) == (
        0, "push", (2, 2), (2, 2), 0.0)
    assert tr.f[0] == math.hypot(95, 95)
    counts = tr.counts()
    assert counts["expand"] == res.expanded and counts["los_pass"] + counts["los_fail"] == res.los_checks
    expanded_g = {tuple(c): g for c, g, k in zip(tr.cell, tr.g, tr.kind) if EVENT_KINDS[k] == "expand"}
    for i in range(len(res.path)):
        assert expanded_g[tuple(res.path[i])] == pytest.approx(path_length(res.path[: i + 1]), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("algorithm", ALGOS)
def test_trace_is_consistent(algorithm):
    env = Environment.random(40, seed=3, keep_clear=((2, 2), (37, 37)))
    res = plan(env, (2, 2), (37, 37), algorithm=algorithm, trace=True)
    tr = res.trace
    counts = tr.counts()
    assert set(counts) == set(EVENT_KINDS)
    assert counts["expand"] == res.expanded
    assert counts["los_pass"] + counts["los_fail"] == res.los_checks
    assert np.all(np.diff(tr.step) >= 0)
    # every expanded cell was pushed before, and is expanded once
    exp = tr.cell[tr.kind == 2]
    assert len({tuple(c) for c in exp}) == len(exp)
    pushed = {tuple(c) for c in tr.cell[tr.kind == 0]}
    assert all(tuple(c) in pushed for c in exp)
    # the last parent event of each path node names its path predecessor
    last_parent = {}
    for c, p, k in zip(tr.cell, tr.parent, tr.kind):
        if k == 3:
            last_parent[tuple(c)] = tuple(p)
    for a, b in zip(res.path[:-1], res.path[1:]):
        assert last_parent[tuple(b)] == tuple(a)
    opened, closed = tr.open_closed_sizes()
    assert closed[-1] == res.expanded and np.all(opened >= 0)


@pytest.mark.parametrize("risk", ["node", "segment"])
def test_guard_rejects_are_phi_stars_refused_line_of_sight_checks(risk):
    # Phi* checks a line of sight only for a path 2 its angle range admits, so every
    # refused check in its trace is the guard rejecting one; the other planners have
    # refused checks too, but no guard.
    b = np.random.default_rng(3).random((30, 30)) < 0.25
    b[2, 2] = b[27, 27] = False
    env = Environment(np.where(b, 100, 0).astype(np.int16), altitude=60, buffer=0)
    for algorithm in ALGOS:
        res = plan(env, (2, 2), (27, 27), algorithm=algorithm, weights=(1.0, 1.0, 0.5), risk=risk, trace=True)
        refused = res.trace.counts()["los_fail"]
        if algorithm == "phi_star":
            assert res.guard_rejects == refused > 0
        else:
            assert res.guard_rejects == 0
            assert algorithm == "a_star" or refused > 0


def test_lazy_theta_star_makes_fewer_line_of_sight_checks():
    env = Environment.random(100, seed=1, keep_clear=((5, 5), (95, 95)))
    basic = plan(env, (5, 5), (95, 95), algorithm="basic_theta_star")
    lazy = plan(env, (5, 5), (95, 95), algorithm="lazy_theta_star")
    assert lazy.los_checks < basic.los_checks / 2


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"start": (-1, 0)}, "start: cell (-1, 0) is outside"),
        ({"goal": (9, 3)}, "goal: cell (9, 3) is outside"),
        ({"start": (2, 1)}, "start: cell (2, 1) is blocked"),
        ({"start": (1, 1)}, "start: cell (1, 1) is buffer"),
        ({"start": (0.5, 1)}, "start: expected an (x, y) pair of integers"),
        ({"algorithm": "dijkstra"}, "algorithm: unknown 'dijkstra'; known: a_star, basic_theta_star, lazy_theta_star, phi_star"),
        ({"weights": (0.6, -1, 1.8)}, "weights: kh must be finite and non-negative"),
        ({"weights": (0.6, 1)}, "weights: expected three numbers"),
        ({"risk": "edge"}, "risk: unknown risk model 'edge'; known: node, segment"),
    ],
)
def test_bad_input_names_the_problem(kwargs, message):
    elev = np.zeros((5, 9), dtype=int)
    elev[1, 2] = 100
    env = Environment(elev, buffer=1)
    args = {"start": (0, 4), "goal": (8, 4), "algorithm": "phi_star"}
    args.update(kwargs)
    with pytest.raises(PlanningError, match=None) as exc:
        plan(env, args.pop("start"), args.pop("goal"), **args)
    assert message in str(exc.value)
    assert isinstance(exc.value, ValueError)


@pytest.mark.parametrize(
    "elevation, message",
    [
        (np.zeros(5, dtype=int), "expected a 2-D array"),
        (np.zeros((3, 3)) + 0.5, "expected integer values"),
        (np.full((3, 3), 101), "values must lie in 0..100"),
    ],
)
def test_bad_environment(elevation, message):
    with pytest.raises(PlanningError) as exc:
        Environment(elevation)
    assert message in str(exc.value)


def test_environment_classes_follow_the_paper():
    elev = np.array([[0, 1, 49, 50, 59, 60, 100, 0, 0, 0, 0]])
    env = Environment(elev, buffer=1)
    assert env.classes.tolist() == [[0, 1, 1, 2, 4, 3, 3, 4, 0, 0, 0]]
    assert env.risk[0, 1] == pytest.approx(1 / 60) and env.risk[0, 3] == pytest.approx(1 + 50 / 60)
    starts = [env.random_start_goal(s, min_distance=0) for s in range(30)]
    for s, g in starts:
        for c in (s, g):
            assert env.classes[c[1], c[0]] == 0
