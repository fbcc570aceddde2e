"""Time exact start-goal distances (navkit.shortest_path) on a large floor: 1200 x 2400 cells of
generated office floors tiled 4 x 6 and joined by corridors, and episode sampling on it.

    python bench/bench_shortest_path.py
"""

import time

import numpy as np

from navkit.grid import largest_component
from navkit.episode_sampling import sample_episodes
from navkit.geodesic import distance_field
from navkit.grid import GridSpec
from navkit.scene.generate import generate_scene_with_maps
from navkit.shortest_path import ShortestPaths

TILE = (300, 400)


def large_floor(rows=1200, cols=2400, seeds=(2, 3, 4, 5)):
    """Office floors (their navigable maps, cropped to 15 x 20 m) tiled over the grid, a corridor
    along every tile row and column joining them; the largest island."""
    navs = [generate_scene_with_maps(style="office", seed=seed)[2].navigable for seed in seeds]
    nav = np.zeros((rows, cols), bool)
    for k, (i, j) in enumerate((i, j) for i in range(rows // TILE[0]) for j in range(cols // TILE[1])):
        tile = navs[k % len(navs)][:TILE[0], :TILE[1]]
        nav[i * TILE[0]:i * TILE[0] + tile.shape[0], j * TILE[1]:j * TILE[1] + tile.shape[1]] = tile
    for i in range(rows // TILE[0]):
        nav[i * TILE[0] + 140:i * TILE[0] + 150, 20:cols - 20] = True
    for j in range(cols // TILE[1]):
        nav[20:rows - 20, j * TILE[1] + 200:j * TILE[1] + 210] = True
    return largest_component(nav), GridSpec(0.0, 0.0, 0.05, rows, cols)


if __name__ == "__main__":
    nav, grid = large_floor()
    t0 = time.process_time()
    paths = ShortestPaths(nav, grid)
    print(f"{grid.rows} x {grid.cols} cells, {nav.sum()} navigable, {len(paths.corners)} reflex corners "
          f"found in {time.process_time() - t0:.2f} s")
    rng = np.random.default_rng(0)
    cells = np.argwhere(nav)
    guided, plain, fields = [], [], []
    while len(guided) < 15:
        start, goal = cells[rng.integers(len(cells), size=2)]
        t0 = time.process_time()
        field = distance_field(nav, goal[None], resolution=grid.resolution, max_distance=33.0)
        fields.append(time.process_time() - t0)
        if not field[tuple(start)] <= 30.0:
            continue
        a, b = grid.cell_centre(*start), grid.cell_centre(*goal)
        t0 = time.process_time()
        exact = paths.distance(a, b, field=field)
        guided.append(time.process_time() - t0)
        t0 = time.process_time()
        assert abs(paths.distance(a, b) - exact) < 1e-9
        plain.append(time.process_time() - t0)
    print(f"15 queries of at most 30 m: guided by the field {np.mean(guided):.3f} s mean, {np.max(guided):.3f} s max; "
          f"straight-line heuristic only {np.mean(plain):.3f} s mean, {np.max(plain):.3f} s max; "
          f"the fast-marching field {np.mean(fields):.2f} s")
    t0 = time.process_time()
    episodes = sample_episodes([("large", nav, grid, 0.0)], n_per_scene=20, seed=0)
    print(f"20 episodes sampled in {time.process_time() - t0:.1f} s (CPU)")
