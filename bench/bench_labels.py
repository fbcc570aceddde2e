"""Time frontier labelling (navkit.labels) on generated buildings and a 480 x 480 synthetic map.

Partial maps: the union of line-of-sight views (4 m, rays stopped by occupied cells) from a
few random navigable points; frontiers from navkit.frontiers; a random far navigable goal.
Prints, per map kind: scene set-up time (skeleton + graph), per-frontier R_E time (median,
p95, max; each frontier labelled on its own), per-sample time (all frontiers, make_sample
included), TSP node counts and the tour / MST ratio of heuristic tours. Times are CPU
seconds of this process (``time.process_time``: steadier than wall time on a shared machine;
everything here is single-threaded).

    .venv/bin/python bench/bench_labels.py [--samples 20] [--seeds 0 1 2]
"""

import argparse
import time

import numpy as np

from navkit.frontiers import extract_frontiers
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec
from navkit.dataset import make_sample
from navkit.labels import SceneLabeller


def visible(occupancy, cell, radius_cells, rays=720):
    """Cells seen from ``cell`` within the radius, rays stopping at (and seeing) obstacles."""
    seen = np.zeros(occupancy.shape, dtype=bool)
    angles = np.linspace(0, 2 * np.pi, rays, endpoint=False)
    steps = np.arange(0, radius_cells, 0.5)
    r = cell[0] + 0.5 + np.outer(np.sin(angles), steps)
    c = cell[1] + 0.5 + np.outer(np.cos(angles), steps)
    ri = np.clip(r.astype(int), 0, occupancy.shape[0] - 1)
    ci = np.clip(c.astype(int), 0, occupancy.shape[1] - 1)
    blocked = (occupancy[ri, ci] == OCCUPIED) | (occupancy[ri, ci] == UNKNOWN)
    # Each ray sees up to and including its first blocked sample.
    first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), steps.size - 1)
    keep = np.arange(steps.size)[None, :] <= first[:, None]
    seen[ri[keep], ci[keep]] = True
    return seen


def synthetic_building(rows=480, cols=480, seed=0):
    """A grid of rooms (walls 3 cells, doors 18 cells) with some furniture blocks."""
    rng = np.random.default_rng(seed)
    occ = np.full((rows, cols), FREE, np.uint8)
    occ[:3], occ[-3:], occ[:, :3], occ[:, -3:] = OCCUPIED, OCCUPIED, OCCUPIED, OCCUPIED
    cuts_r = np.sort(rng.choice(np.arange(60, rows - 60, 10), 4, replace=False))
    cuts_c = np.sort(rng.choice(np.arange(60, cols - 60, 10), 4, replace=False))
    for r in cuts_r:
        occ[r:r + 3] = OCCUPIED
    for c in cuts_c:
        occ[:, c:c + 3] = OCCUPIED
    edges_r, edges_c = np.r_[3, cuts_r + 3, rows - 3], np.r_[3, cuts_c + 3, cols - 3]
    for i in range(len(edges_r) - 1):
        for j in range(len(edges_c) - 1):
            r0, r1, c0, c1 = edges_r[i], edges_r[i + 1] - 3, edges_c[j], edges_c[j + 1] - 3
            if j + 1 < len(edges_c) - 1:            # door east
                d = rng.integers(r0 + 5, max(r0 + 6, r1 - 23))
                occ[d:d + 18, c1:c1 + 3] = FREE
            if i + 1 < len(edges_r) - 1:            # door south
                d = rng.integers(c0 + 5, max(c0 + 6, c1 - 23))
                occ[r1:r1 + 3, d:d + 18] = FREE
            for _ in range(2):                       # furniture
                h, w = rng.integers(8, 20, 2)
                rr = rng.integers(r0 + 10, max(r0 + 11, r1 - h - 10))
                cc = rng.integers(c0 + 10, max(c0 + 11, c1 - w - 10))
                occ[rr:rr + h, cc:cc + w] = OCCUPIED
    from scipy import ndimage
    free = occ == FREE
    navigable = free & ~ndimage.binary_dilation(occ == OCCUPIED, iterations=2)
    labels, _ = ndimage.label(navigable)
    navigable = labels == np.argmax(np.bincount(labels.ravel())[1:]) + 1
    grid = GridSpec(0.0, 0.0, 0.05, rows, cols)
    return occ, navigable, np.full((rows, cols), 2, np.uint8), grid


def generated(seed, style):
    from navkit.scene.generate import generate_scene_with_maps
    _, _, gt = generate_scene_with_maps(style=style, seed=seed)
    return gt.occupancy, gt.navigable, gt.semantic, gt.grid


def bench_map(name, occupancy, navigable, semantic, grid, *, samples, rng, goal_seen=False):
    """``goal_seen``: put the goal in the observed part, so every frontier needs an R_E over
    the (large) rest of the building: the worst case for R_E."""
    t = time.process_time()
    labeller = SceneLabeller(navigable, resolution=grid.resolution)
    setup = time.process_time() - t
    nav_cells = np.argwhere(navigable)
    per_re, per_rs, per_sample, nodes, ratios, n_frontiers, capped = [], [], [], [], [], [], 0
    for _ in range(samples):
        views = nav_cells[rng.choice(len(nav_cells), int(rng.integers(1, 4)))]
        observed = np.zeros(occupancy.shape, bool)
        for v in views:
            observed |= visible(occupancy, v, 80)
        partial = np.where(observed, occupancy, UNKNOWN).astype(np.uint8)
        robot = tuple(views[0])
        fs = extract_frontiers(partial, robot_cell=robot)
        far = nav_cells[np.linalg.norm(nav_cells - views[0], axis=1) > 60]
        unknown_goal = far[observed[far[:, 0], far[:, 1]] == goal_seen]
        if goal_seen:
            unknown_goal = nav_cells[observed[nav_cells[:, 0], nav_cells[:, 1]]]
        if len(unknown_goal) == 0:
            continue
        goal = unknown_goal[rng.integers(len(unknown_goal))]
        t = time.process_time()
        labels = labeller.label(observed, fs.frontiers, goal)
        gx, gz = grid.cell_centre(*goal)
        make_sample(occupancy=partial, semantic=np.where(observed, semantic, 0), frontier_set=fs,
                    labels=labels, goal_xz=(gx, gz), grid=grid)
        per_sample.append(time.process_time() - t)
        n_frontiers.append(int(np.isfinite(labels.ps).sum()))
        for f in fs.reachable_frontiers:
            t = time.process_time()
            one = labeller.label(observed, [f], goal)
            dt = time.process_time() - t
            (per_re if one.ps[0] == 0 else per_rs).append(dt)
            if one.tsp_nodes[0]:
                nodes.append(int(one.tsp_nodes[0]))
                capped += bool(one.tsp_capped[0])
                if not one.tsp_exact[0]:
                    ratios.append(float(one.tour_to_mst[0]))
    ms = lambda a, q: 1e3 * float(np.percentile(a, q)) if len(a) else float("nan")  # noqa: E731
    print(f"{name}: grid {occupancy.shape}, skeleton {int(labeller.skeleton.sum())} px, "
          f"set-up {1e3 * setup:.0f} ms")
    print(f"  samples {len(per_sample)}, labelled frontiers/sample median {np.median(n_frontiers):.0f}; "
          f"per sample median {ms(per_sample, 50):.1f} ms, p95 {ms(per_sample, 95):.1f} ms")
    print(f"  R_E per frontier (n={len(per_re)}): median {ms(per_re, 50):.1f} ms, p95 {ms(per_re, 95):.1f} ms, "
          f"max {ms(per_re, 100):.1f} ms")
    print(f"  R_S per frontier (n={len(per_rs)}): median {ms(per_rs, 50):.1f} ms, p95 {ms(per_rs, 95):.1f} ms")
    if nodes:
        print(f"  TSP nodes median {np.median(nodes):.0f}, max {max(nodes)}, capped {capped}/{len(nodes)}; "
              f"heuristic tours {len(ratios)}, tour/MST median "
              f"{np.median(ratios) if ratios else float('nan'):.3f} max {max(ratios) if ratios else float('nan'):.3f}")
    return per_re


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=15)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    for seed in args.seeds:
        for style in ("apartment", "office"):
            bench_map(f"{style} seed {seed}", *generated(seed, style), samples=args.samples, rng=rng)
    synthetic = synthetic_building()
    bench_map("synthetic 480x480", *synthetic, samples=args.samples, rng=rng)
    print("worst case for R_E: the goal in the observed part, every frontier explores")
    bench_map("apartment seed 0, goal seen", *generated(0, "apartment"), samples=args.samples, rng=rng,
              goal_seen=True)
    bench_map("synthetic 480x480, goal seen", *synthetic, samples=args.samples, rng=rng, goal_seen=True)


if __name__ == "__main__":
    main()
