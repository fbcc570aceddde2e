"""Time frontier extraction (and one distance field) on a 480 x 480 partial map.

A random floor plan of rooms with 0.9 m doors, 5 cm cells, seen only within 3 m of a few
points along a walk, as a mapper would leave it. Prints milliseconds per call.

    python bench/bench_frontiers.py [--seed 0] [--repeat 20]
"""

import argparse
import time

import numpy as np

from navkit.frontiers import extract_frontiers
from navkit.geodesic import distance_field

SIZE = 480
RES = 0.05


def floor_plan(rng) -> np.ndarray:
    """Ground-truth occupancy (1 wall, 2 floor) of a grid of rooms with doors."""
    occ = np.full((SIZE, SIZE), 2, dtype=np.uint8)
    occ[:4], occ[-4:], occ[:, :4], occ[:, -4:] = 1, 1, 1, 1
    cuts_r = np.sort(rng.choice(np.arange(60, SIZE - 60, 20), 4, replace=False))
    cuts_c = np.sort(rng.choice(np.arange(60, SIZE - 60, 20), 4, replace=False))
    door = int(0.9 / RES)
    for r in cuts_r:
        occ[r:r + 3] = 1
        edges = np.concatenate([[0], cuts_c, [SIZE]])
        for a, b in zip(edges[:-1], edges[1:]):
            if b - a > door + 10:
                start = rng.integers(a + 5, b - door - 5)
                occ[r:r + 3, start:start + door] = 2
    for c in cuts_c:
        occ[:, c:c + 3] = 1
        edges = np.concatenate([[0], cuts_r, [SIZE]])
        for a, b in zip(edges[:-1], edges[1:]):
            if b - a > door + 10:
                start = rng.integers(a + 5, b - door - 5)
                occ[start:start + door, c:c + 3] = 2
    for _ in range(25):  # furniture
        r, c = rng.integers(10, SIZE - 30, 2)
        occ[r:r + rng.integers(6, 20), c:c + rng.integers(6, 20)] = 1
    return occ


def partial(gt, rng, views=10, radius_m=3.0) -> tuple[np.ndarray, tuple[int, int]]:
    """Keep the cells within ``radius_m`` of a few free points; the rest unknown."""
    free = np.argwhere(gt == 2)
    rows, cols = np.mgrid[:SIZE, :SIZE]
    seen = np.zeros(gt.shape, dtype=bool)
    centre = free[rng.integers(len(free))]
    for k in range(views):
        if k:
            near = free[np.abs(free - centre).max(axis=1) < 60]
            centre = near[rng.integers(len(near))]
        seen |= (rows - centre[0]) ** 2 + (cols - centre[1]) ** 2 <= (radius_m / RES) ** 2
    return np.where(seen, gt, 0).astype(np.uint8), (int(centre[0]), int(centre[1]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    occ, robot = partial(floor_plan(rng), rng)
    fs = extract_frontiers(occ, robot_cell=robot, inflation_cells=2, min_size=3)
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        fs = extract_frontiers(occ, robot_cell=robot, inflation_cells=2, min_size=3)
    per_call = (time.perf_counter() - t0) / args.repeat * 1e3
    print(f"map {SIZE}x{SIZE}: {np.mean(occ == 2):.0%} free, {np.mean(occ == 1):.0%} occupied, "
          f"{np.mean(occ == 0):.0%} unknown")
    print(f"frontiers: {len(fs.frontiers)} ({len(fs.reachable_frontiers)} reachable), "
          f"{sum(f.size for f in fs.frontiers)} cells")
    print(f"extract_frontiers: {per_call:.2f} ms per call")
    free = occ == 2
    t0 = time.perf_counter()
    for _ in range(max(1, args.repeat // 4)):
        distance_field(free, np.array([robot]), resolution=RES)
    per_field = (time.perf_counter() - t0) / max(1, args.repeat // 4) * 1e3
    print(f"distance_field (known free space): {per_field:.2f} ms per call")


if __name__ == "__main__":
    main()
