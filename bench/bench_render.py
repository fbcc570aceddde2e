"""Renderer throughput and its overhead over a bare Open3D cast of the same rays.

Builds the apartment of ``generate_scene(style="apartment", seed=0)``, draws poses on its
navigable cells, renders them in batches and times, batch by batch, ``Renderer.render``
against ``RaycastingScene.cast_rays`` over the same rays precomputed as a tensor. The two are
interleaved so load from elsewhere on the machine hits both alike; figures are the medians
over several passes.

    python bench/bench_render.py [--frames 200] [--batch 25] [--passes 3]
"""

import argparse
import time

import numpy as np
import open3d as o3d

from navkit.geometry import yaw_to_quat
from navkit.raycast import Renderer


def apartment():
    """Mesh and navigable cells of the seed-0 apartment, or a synthetic stand-in."""
    try:
        from navkit.scene.generate import generate_scene
        from navkit.scene.gtmaps import compute_gt_maps
    except ImportError as error:
        raise SystemExit(f"navkit.scene.generate is not importable ({error}); nothing to benchmark") from None
    mesh, meta = generate_scene(style="apartment", seed=0)
    gt = compute_gt_maps(mesh, floor_y=meta["floor_y"])
    return mesh, gt


def poses_on(gt, count, rng):
    cells = np.argwhere(gt.navigable)
    pick = cells[rng.integers(len(cells), size=count)]
    x, z = gt.grid.cell_centre(pick[:, 0], pick[:, 1])
    positions = np.stack([x, np.zeros(count), z], axis=1)
    rotations = np.stack([yaw_to_quat(t) for t in rng.uniform(-np.pi, np.pi, count)])
    return positions, rotations


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--batch", type=int, default=25)
    parser.add_argument("--passes", type=int, default=5)
    args = parser.parse_args()

    t0 = time.perf_counter()
    mesh, gt = apartment()
    print(f"scene: {len(mesh.faces)} triangles, built in {time.perf_counter() - t0:.1f} s")
    rng = np.random.default_rng(0)
    positions, rotations = poses_on(gt, args.frames, rng)
    batches = [slice(i, i + args.batch) for i in range(0, args.frames, args.batch)]
    for threads in (0, 1):
        renderer = Renderer(mesh, threads=threads)
        ray_tensors = [o3d.core.Tensor.from_numpy(renderer.rays(positions[b], rotations[b])) for b in batches]
        renderer.render(positions[batches[0]], rotations[batches[0]])  # warm-up
        # Per batch, the fastest of the passes (the least disturbed by other load).
        render_s = np.full(len(batches), np.inf)
        bare_s = np.full(len(batches), np.inf)
        for _ in range(args.passes):
            for k, (b, rays) in enumerate(zip(batches, ray_tensors)):
                t = time.perf_counter()
                renderer.scene.cast_rays(rays, nthreads=threads)
                bare_s[k] = min(bare_s[k], time.perf_counter() - t)
                t = time.perf_counter()
                renderer.render(positions[b], rotations[b])
                render_s[k] = min(render_s[k], time.perf_counter() - t)
        render_total, bare_total = render_s.sum(), bare_s.sum()
        h, w = renderer.intrinsics.height, renderer.intrinsics.width
        label = "all cores" if threads == 0 else "1 thread"
        print(f"{args.frames} frames of {w}x{h}, batches of {args.batch}, best of {args.passes} passes, {label}:")
        print(f"  render():   {args.frames / render_total:7.1f} frames/s  ({1e3 * render_total / args.frames:.2f} ms/frame)")
        print(f"  bare cast:  {args.frames / bare_total:7.1f} frames/s  ({1e3 * bare_total / args.frames:.2f} ms/frame)")
        print(f"  overhead:   {render_total / bare_total:.3f}x (goal <= 1.15x)")

    t = time.perf_counter()
    for i in range(20):
        renderer.render(positions[i : i + 1], rotations[i : i + 1])
    print(f"single-frame render() calls: {1e3 * (time.perf_counter() - t) / 20:.2f} ms/frame")


if __name__ == "__main__":
    main()
