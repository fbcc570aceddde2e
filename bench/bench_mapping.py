"""Mapper cost per update against rendering, and map accuracy over a walk in an apartment.

A 200-step walk through ``generate_scene(style="apartment", seed=0)``: step forward 0.25 m
when the navigable grid allows it, else turn 30 degrees (also now and then at random), one
256 x 256 frame per step. Prints ms per ``Mapper.update`` and per ``OracleMapper.update``
against ms of rendering one frame (goal: update within 1.5x of a render), and the share of
the built map's observed cells that agree with ``compute_gt_maps`` (goal >= 97%).

    python bench/bench_mapping.py [--steps 200] [--seed 0]
"""

import argparse
import time

import numpy as np

from navkit.geometry import FORWARD_STEP, TURN_ANGLE, heading_vector, yaw_to_quat
from navkit.grid import FREE, OCCUPIED
from navkit.mapping import Mapper, OracleMapper
from navkit.raycast import Renderer
from navkit.scene.generate import generate_scene
from navkit.scene.gtmaps import compute_gt_maps


def walk(gt, steps, rng):
    """Poses of a wander over navigable cells: forward when possible, else turn."""
    cells = np.argwhere(gt.navigable)
    row, col = cells[rng.integers(len(cells))]
    x, z = gt.grid.cell_centre(row, col)
    position, yaw = np.array([x, 0.0, z]), float(rng.uniform(-np.pi, np.pi))
    positions, yaws = [], []
    turn = TURN_ANGLE
    for _ in range(steps):
        positions.append(position.copy())
        yaws.append(yaw)
        ahead = position + FORWARD_STEP * heading_vector(yaw)
        r, c = gt.grid.world_to_cell(ahead[0], ahead[2])
        if gt.grid.contains(r, c) and gt.navigable[r, c] and rng.random() > 0.1:
            position = ahead
        else:
            if rng.random() < 0.2:
                turn = -turn
            yaw += turn
    return np.array(positions), np.array([yaw_to_quat(t) for t in yaws])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    mesh, meta = generate_scene(style="apartment", seed=args.seed)
    gt = compute_gt_maps(mesh, floor_y=meta["floor_y"])
    positions, rotations = walk(gt, args.steps, np.random.default_rng(args.seed))
    renderer = Renderer(mesh)

    renderer.render(positions[:1], rotations[:1])  # warm-up
    single = []
    for i in range(min(30, args.steps)):
        t = time.perf_counter()
        renderer.render(positions[i : i + 1], rotations[i : i + 1])
        single.append(time.perf_counter() - t)
    t = time.perf_counter()
    frames = renderer.render(positions, rotations)
    batched = (time.perf_counter() - t) / args.steps

    mapper = Mapper(gt.grid, floor_y=meta["floor_y"])
    oracle = OracleMapper(gt, floor_y=meta["floor_y"])
    built_s, oracle_s = [], []
    for i in range(args.steps):
        t = time.perf_counter()
        mapper.update(frames["depth"][i], frames["semantic"][i], positions[i], rotations[i])
        built_s.append(time.perf_counter() - t)
        t = time.perf_counter()
        oracle.update(frames["depth"][i], None, positions[i], rotations[i])
        oracle_s.append(time.perf_counter() - t)

    render_ms = 1e3 * float(np.median(single))
    built_ms = 1e3 * float(np.median(built_s))
    print(f"apartment seed {args.seed}: grid {gt.grid.rows}x{gt.grid.cols}, {args.steps} steps, "
          f"{len(np.unique(positions, axis=0))} distinct positions")
    print(f"render one frame:     {render_ms:6.2f} ms (median of single calls; {1e3 * batched:.2f} ms/frame batched)")
    print(f"Mapper.update:        {built_ms:6.2f} ms (median) -> {built_ms / render_ms:.2f}x a render (goal <= 1.5x)")
    print(f"OracleMapper.update:  {1e3 * float(np.median(oracle_s)):6.2f} ms (median)")

    observed = mapper.observed
    right = mapper.occupancy[observed] == gt.occupancy[observed]
    seen_gt = gt.occupancy != 0
    print(f"observed cells: {observed.sum()} ({observed[seen_gt].mean():.1%} of the scene's mapped cells)")
    print(f"occupancy agreement on observed cells: {right.mean():.2%} (goal >= 97%)")
    for value, name in ((OCCUPIED, "occupied"), (FREE, "free")):
        mask = observed & (mapper.occupancy == value)
        print(f"  built {name:8s}: {mask.sum():6d} cells, {(gt.occupancy[mask] == value).mean():.2%} right")
    labelled = mapper.semantic != 0
    print(f"semantic agreement on labelled cells: {(mapper.semantic[labelled] == gt.semantic[labelled]).mean():.2%}")
    same = np.array_equal(oracle.observed, observed & seen_gt)
    exact = np.array_equal(oracle.occupancy[oracle.observed], gt.occupancy[oracle.observed])
    print(f"oracle: observes the built map's cells (where gt has geometry): {same}; equals gt there: {exact}")


if __name__ == "__main__":
    main()
