"""Planning time of the exact subset DP against brute force and branch and bound.

Usage: python bench/bench_expected_cost.py [--max-k 16] [--bb-budget 30] [--p-high 0.1]

Each K uses the same random instances for every method (subgoals at uniform points in a
20 m square, Euclidean D, P_S uniform in [0, p_high]: small P is the case where branch and
bound prunes little). Brute force runs up to K = 9; branch and bound runs while its total
time stays within --bb-budget seconds. Prints median milliseconds per plan and the ratios.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from navkit.expected_cost import best_ordering, branch_and_bound_ordering, brute_force_ordering

BRUTE_FORCE_MAX_K = 9


def instance(rng, k, p_high):
    points = rng.uniform(0, 20, size=(k + 1, 2))
    distance = np.linalg.norm(points[:, None] - points[None], axis=-1)
    return (distance[0, 1:], distance[1:, 1:], rng.uniform(0, p_high, k), rng.uniform(1, 30, k),
            rng.uniform(1, 30, k))


def timed(function, problem):
    start = time.perf_counter()
    cost, _ = function(*problem)
    return (time.perf_counter() - start) * 1e3, cost


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-k", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--bb-budget", type=float, default=30.0, help="seconds for branch and bound in all")
    parser.add_argument("--p-high", type=float, default=0.1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    bb_spent = 0.0
    bb_on = True
    print(f"P_S ~ U[0, {args.p_high}], median of {args.repeats} instances, milliseconds per plan")
    print(f"{'K':>3} {'DP ms':>10} {'brute ms':>12} {'B&B ms':>12} {'brute/DP':>10} {'B&B/DP':>10}")
    for k in range(2, args.max_k + 1):
        problems = [instance(rng, k, args.p_high) for _ in range(args.repeats)]
        dp = [timed(best_ordering, p) for p in problems]
        dp_ms = statistics.median(t for t, _ in dp)
        brute_ms = bb_ms = None
        if k <= BRUTE_FORCE_MAX_K:
            brute = [timed(brute_force_ordering, p) for p in problems]
            assert all(abs(b[1] - d[1]) <= 1e-9 * max(1.0, d[1]) for b, d in zip(brute, dp)), "DP != brute force"
            brute_ms = statistics.median(t for t, _ in brute)
        if bb_on:
            bb = [timed(branch_and_bound_ordering, p) for p in problems]
            assert all(abs(b[1] - d[1]) <= 1e-9 * max(1.0, d[1]) for b, d in zip(bb, dp)), "DP != B&B"
            bb_ms = statistics.median(t for t, _ in bb)
            bb_spent += sum(t for t, _ in bb) / 1e3
            # The next K costs roughly K times more; stop before the budget runs out.
            bb_on = bb_spent * (k + 1) < args.bb_budget

        def cell(value, width, fmt="{:.3f}"):
            return f"{fmt.format(value) if value is not None else '-':>{width}}"

        print(f"{k:>3} {cell(dp_ms, 10)} {cell(brute_ms, 12)} {cell(bb_ms, 12)} "
              f"{cell(brute_ms / dp_ms if brute_ms else None, 10, '{:.1f}')} "
              f"{cell(bb_ms / dp_ms if bb_ms else None, 10, '{:.1f}')}")


if __name__ == "__main__":
    main()
