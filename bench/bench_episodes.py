"""Time PointNav episode sampling on a synthetic apartment-sized navigable grid (5 cm cells)."""

import time

import numpy as np

from navkit.episode_sampling import sample_episodes
from navkit.grid import GridSpec


def apartment(rows=300, cols=400):
    """A 15 x 20 m floor cut into a 3 x 4 grid of rooms joined by 1 m doors."""
    nav = np.zeros((rows, cols), bool)
    room_r, room_c = rows // 3, cols // 4
    for i in range(3):
        for j in range(4):
            nav[i * room_r + 3:(i + 1) * room_r - 3, j * room_c + 3:(j + 1) * room_c - 3] = True
            if j < 3:  # door east
                mid = i * room_r + room_r // 2
                nav[mid - 10:mid + 10, (j + 1) * room_c - 3:(j + 1) * room_c + 3] = True
            if i < 2 and j % 2 == 0:  # door south, every other column
                mid = j * room_c + room_c // 2
                nav[(i + 1) * room_r - 3:(i + 1) * room_r + 3, mid - 10:mid + 10] = True
    return nav, GridSpec(0.0, 0.0, 0.05, rows, cols)


if __name__ == "__main__":
    nav, grid = apartment()
    for n in (10, 100):
        t0 = time.perf_counter()
        episodes = sample_episodes([("apartment", nav, grid, 0.0)], n_per_scene=n, seed=0)
        dt = time.perf_counter() - t0
        geo = np.array([ep["info"]["geodesic_distance"] for ep in episodes])
        diff = {k: sum(ep["info"]["difficulty"] == k for ep in episodes) for k in ("easy", "medium", "hard")}
        print(f"{n} episodes on a {grid.rows}x{grid.cols} grid: {dt:.2f} s ({1e3 * dt / n:.0f} ms/episode); "
              f"geodesic median {np.median(geo):.1f} m, max {geo.max():.1f} m; {diff}")
    from navkit.simulator import ACTIONS, Agent

    x, z = grid.cell_centre(50, 50)
    agent = Agent(nav, grid, [x, 0.0, z], 0.3)
    actions = np.random.default_rng(0).choice(ACTIONS[1:], 20000, p=[0.6, 0.2, 0.2])
    t0 = time.perf_counter()
    collisions = sum(agent.step(action) for action in actions)
    dt = time.perf_counter() - t0
    print(f"agent: {1e6 * dt / len(actions):.1f} us per step over {len(actions)} random steps ({collisions} collisions)")
