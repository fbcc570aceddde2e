import itertools

import numpy as np
import pytest

from navkit.errors import NavkitError
from navkit.expected_cost import (
    MAX_EXACT_FRONTIERS,
    best_ordering,
    branch_and_bound_ordering,
    brute_force_ordering,
    ordering_cost,
    select_frontiers,
)


def random_instance(rng, k, *, p_high=1.0):
    """Subgoals at random points; D is Euclidean between them (robot = point 0)."""
    points = rng.uniform(0, 20, size=(k + 1, 2))
    distance = np.linalg.norm(points[:, None] - points[None], axis=-1)
    ps = rng.uniform(0, p_high, size=k)
    rs = rng.uniform(1, 30, size=k)
    re = rng.uniform(1, 30, size=k)
    return distance[0, 1:], distance[1:, 1:], ps, rs, re


def nested_cost(d_robot, d_frontier, ps, rs, re, ordering):
    """The paper's Eq. 1 written out recursively from the outside in (independent of the module)."""
    def rest(position):
        if position == len(ordering):
            return 0.0
        a = ordering[position]
        travel = d_robot[a] if position == 0 else d_frontier[ordering[position - 1], a]
        return travel + ps[a] * rs[a] + (1 - ps[a]) * (re[a] + rest(position + 1))
    return rest(0)


def test_hand_computed_two_frontiers():
    d_robot = np.array([1.0, 4.0])
    d_frontier = np.array([[0.0, 3.0], [3.0, 0.0]])
    ps, rs, re = np.array([0.2, 0.9]), np.array([5.0, 5.0]), np.array([2.0, 2.0])
    # (0, 1): 1 + 0.2*5 + 0.8*(2 + 3 + 0.9*5 + 0.1*2) = 9.76
    # (1, 0): 4 + 0.9*5 + 0.1*(2 + 3 + 0.2*5 + 0.8*2) = 9.26
    assert ordering_cost(d_robot, d_frontier, ps, rs, re, (0, 1)) == pytest.approx(9.76)
    assert ordering_cost(d_robot, d_frontier, ps, rs, re, (1, 0)) == pytest.approx(9.26)
    cost, ordering = best_ordering(d_robot, d_frontier, ps, rs, re)
    assert ordering == (1, 0)
    assert cost == pytest.approx(9.26)


def test_single_frontier_is_trivial():
    cost, ordering = best_ordering([2.5], [[0.0]], [0.3], [10.0], [4.0])
    assert ordering == (0,)
    assert cost == pytest.approx(2.5 + 0.3 * 10 + 0.7 * 4)


def test_no_frontiers_costs_nothing():
    assert best_ordering(np.zeros(0), np.zeros((0, 0)), [], [], []) == (0.0, ())


@pytest.mark.parametrize("k", range(2, 9))
def test_dp_matches_brute_force(k):
    rng = np.random.default_rng(100 + k)
    for _ in range(3 if k < 8 else 1):
        instance = random_instance(rng, k)
        cost, ordering = best_ordering(*instance)
        # Brute force by the independent nested formula over every permutation.
        costs = {perm: nested_cost(*instance, perm) for perm in itertools.permutations(range(k))}
        minimum = min(costs.values())
        assert cost == pytest.approx(minimum, rel=1e-12)
        assert sorted(ordering) == list(range(k))
        assert costs[ordering] == pytest.approx(minimum, rel=1e-12)


def test_references_agree_when_every_success_probability_is_small():
    # The hard case for branch and bound: nearly every subgoal fails, so most of each
    # ordering's cost lies in its suffix.
    rng = np.random.default_rng(7)
    instance = random_instance(rng, 7, p_high=0.05)
    cost, ordering = best_ordering(*instance)
    brute_cost, brute_order = brute_force_ordering(*instance)
    bb_cost, bb_order = branch_and_bound_ordering(*instance)
    assert cost == pytest.approx(brute_cost, rel=1e-12)
    assert bb_cost == pytest.approx(brute_cost, rel=1e-12)
    assert nested_cost(*instance, ordering) == pytest.approx(brute_cost, rel=1e-12)
    assert nested_cost(*instance, bb_order) == pytest.approx(brute_cost, rel=1e-12)


def test_all_failures_cost_continues_to_the_end():
    # With P = 0 everywhere the cost is the full tour: every D and every R_E, no R_S.
    d_robot = np.array([1.0, 2.0, 3.0])
    d_frontier = np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0]], dtype=float)
    ps = np.zeros(3)
    rs = np.full(3, 100.0)
    re = np.array([1.0, 2.0, 3.0])
    cost, ordering = best_ordering(d_robot, d_frontier, ps, rs, re)
    assert ordering == (0, 1, 2)
    assert cost == pytest.approx(1 + 1 + 1 + (1 + 2 + 3))


def test_certain_success_ignores_what_comes_after_even_unreachable():
    # P = 1 at subgoal 0: the rest is never paid, even if it cannot be reached (inf).
    d_robot = np.array([1.0, np.inf])
    d_frontier = np.array([[0.0, np.inf], [np.inf, 0.0]])
    cost, ordering = best_ordering(d_robot, d_frontier, [1.0, 0.5], [3.0, 1.0], [2.0, 2.0])
    assert ordering[0] == 0
    assert cost == pytest.approx(4.0)


def test_dp_handles_the_documented_limit():
    rng = np.random.default_rng(3)
    instance = random_instance(rng, MAX_EXACT_FRONTIERS)
    cost, ordering = best_ordering(*instance)
    assert sorted(ordering) == list(range(MAX_EXACT_FRONTIERS))
    assert nested_cost(*instance, ordering) == pytest.approx(cost, rel=1e-9)
    # A greedy ordering can never beat the optimum.
    greedy = tuple(np.argsort(instance[0] + instance[2] * instance[3] + (1 - instance[2]) * instance[4]))
    assert cost <= nested_cost(*instance, greedy) + 1e-9


def test_validation():
    with pytest.raises(NavkitError, match="shape"):
        best_ordering([1.0, 2.0], np.zeros((3, 3)), [0.1, 0.2], [1, 1], [1, 1])
    with pytest.raises(NavkitError, match="NaN"):
        best_ordering([1.0, np.nan], np.zeros((2, 2)), [0.1, 0.2], [1, 1], [1, 1])
    with pytest.raises(NavkitError, match="NaN"):
        best_ordering([1.0, 1.0], np.zeros((2, 2)), [0.1, np.nan], [1, 1], [1, 1])
    with pytest.raises(NavkitError, match=r"\[0, 1\]"):
        best_ordering([1.0, 1.0], np.zeros((2, 2)), [0.1, 1.5], [1, 1], [1, 1])
    with pytest.raises(NavkitError, match="select_frontiers"):
        k = MAX_EXACT_FRONTIERS + 1
        best_ordering(np.ones(k), np.ones((k, k)), np.full(k, 0.5), np.ones(k), np.ones(k))


def test_select_frontiers_ranks_by_cost_per_success_probability():
    d_robot = np.array([1.0, 10.0, 2.0, np.inf, 3.0, 1.0])
    ps = np.array([0.5, 0.5, 0.25, 1.0, 0.0, 0.0])
    rs = np.array([2.0, 2.0, 2.0, 0.0, 0.0, 0.0])
    re = np.array([2.0, 2.0, 20.0, 0.0, 1.0, 5.0])
    # single costs 3, 12, 17.5, inf, 4, 6; over P_S: 6, 24, 70, inf (unreachable), inf, inf
    assert select_frontiers(d_robot, ps, rs, re, limit=3).tolist() == [0, 1, 2]
    # Among the infinite ratios the cheaper single cost goes first: 4 (4), 5 (6), then 3 (inf).
    assert select_frontiers(d_robot, ps, rs, re, limit=5).tolist() == [0, 1, 2, 4, 5]
    assert select_frontiers(d_robot, ps, rs, re, limit=10).tolist() == [0, 1, 2, 3, 4, 5]


def test_select_frontiers_keeps_the_frontier_the_exact_search_starts_with_among_dead_ends():
    """Ten pockets behind the robot that almost surely fail (P_S 0.01, R_E ~0) and one frontier 12 m away
    that leads to the goal: the exact search over all eleven starts with the far frontier, so the
    selection must keep it, which a ranking by single-frontier cost alone would not."""
    rng = np.random.default_rng(3)
    k = 11
    # The robot at the origin; the pockets behind it (x < -1), the good frontier ahead.
    points = np.concatenate([np.column_stack([rng.uniform(-3, -1, k - 1), rng.uniform(-2, 2, k - 1)]),
                             [[12.0, 0.0]]])
    d_robot = np.linalg.norm(points, axis=1)
    between = np.linalg.norm(points[:, None] - points[None], axis=2)
    ps = np.concatenate([np.full(k - 1, 0.01), [0.95]])
    rs = np.concatenate([np.full(k - 1, 15.0), [3.0]])
    re = np.concatenate([rng.uniform(0.0, 0.3, k - 1), [20.0]])
    _, order = best_ordering(d_robot, between, ps, rs, re)
    assert order[0] == k - 1
    kept = select_frontiers(d_robot, ps, rs, re, limit=4)
    assert k - 1 in kept.tolist()
    single = d_robot + ps * rs + (1 - ps) * re
    assert k - 1 not in np.argsort(single)[:4]  # the old rule would have dropped it
    with pytest.raises(NavkitError):
        select_frontiers(d_robot, ps, rs, re, limit=0)
