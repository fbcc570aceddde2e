"""Training throughput and inference latency of the frontier U-Net.

Usage: python bench/bench_train.py [--samples 48] [--batch-size 8] [--workers 0] [--base 16] [--depth 3]

1. Writes a synthetic dataset artifact (Zarr, as the label stage writes one) of ``--samples`` 480 x 480
   maps (24 x 24 m at 5 cm: a known rectangle of rooms inside unknown space, frontier cells
   along its edge with labels) to a temporary folder.
2. Training: runs the real data path (lazy reads, padding collate, encoding, masked loss, Adam)
   for one pass over the dataset, and reports samples per second (the first batch, which pays
   for warm-up, is excluded).
3. Inference: ``predict_frontiers`` on one 400 x 400 map (a 20 x 20 m scene) with 12
   frontiers; median of 10 runs in milliseconds.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage

from navkit.artifacts import open_artifact
from navkit.grid import GridSpec
from navkit.model import FrontierUNet, ModelConfig, select_device
from navkit.model_inputs import predict_frontiers
from navkit.semantics import NUM_CLASSES
from navkit.dataset import FrontierDataset, append_samples, create_dataset, pack_sample
from navkit.training import data_loader, masked_loss


def synthetic_map(rng, rows, cols):
    """Occupancy, semantic, goal map, labels and masks of one plausible partial map."""
    occupancy = np.zeros((rows, cols), np.uint8)
    r0, c0 = rng.integers(rows // 8, rows // 3, 2)
    r1, c1 = rng.integers(2 * rows // 3, rows - rows // 8, 2)
    occupancy[r0:r1, c0:c1] = 2
    for _ in range(6):  # interior walls with door gaps
        if rng.random() < 0.5:
            r = rng.integers(r0, r1)
            occupancy[r:r + 3, c0:c1] = 1
            gap = rng.integers(c0, max(c0 + 1, c1 - 20))
            occupancy[r:r + 3, gap:gap + 18] = 2
        else:
            c = rng.integers(c0, c1)
            occupancy[r0:r1, c:c + 3] = 1
            gap = rng.integers(r0, max(r0 + 1, r1 - 20))
            occupancy[gap:gap + 18, c:c + 3] = 2
    semantic = np.where(occupancy == 1, 1, np.where(occupancy == 2, 2, 0)).astype(np.uint8)
    semantic[(occupancy == 2) & (rng.random((rows, cols)) < 0.01)] = rng.integers(3, NUM_CLASSES)
    unknown = occupancy == 0
    frontier = (occupancy == 2) & ndimage.binary_dilation(unknown, np.ones((3, 3), bool))
    ids, count = ndimage.label(frontier, np.ones((3, 3), bool))
    success = rng.random(count + 1) < 0.4
    goal_map = np.zeros((2, rows, cols), np.float32)
    goal_map[:, frontier] = rng.normal(0, 5, size=(2, int(frontier.sum())))
    ps = np.where(frontier, success[ids], False)
    return {
        "occupancy": occupancy, "semantic": semantic, "goal_map": goal_map,
        "label_ps": ps.astype(np.float32), "label_rs": np.where(ps, 8.0, 0.0).astype(np.float32),
        "label_re": np.where(frontier & ~ps, 5.0, 0.0).astype(np.float32),
        "mask_ps": frontier, "mask_rs": ps, "mask_re": frontier & ~ps,
    }


def write_synthetic_dataset(path, n, rows, cols, seed=0):
    """The samples written as the label stage writes them (schema 2, labels on frontier cells)."""
    rng = np.random.default_rng(seed)
    create_dataset(path, GridSpec(0.0, 0.0, 0.05, rows, cols), scene="synthetic", scene_path="", params={}, inputs=[])
    with open_artifact(path, "dataset", mode="a") as artifact:
        for i in range(n):
            sample = synthetic_map(rng, rows, cols)
            append_samples(artifact, [{**pack_sample(sample), "robot": np.zeros(3), "goal": np.zeros(3), "episode": i,
                                       "step": 0, "frontier_count": 1, "frontier_positive": int(sample["mask_rs"].any())}])
        artifact.set_attrs(num_samples=n, trials_done=n)
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=48)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--workers", type=int, default=0)
    parser.add_argument("--base", type=int, default=ModelConfig().base_channels)
    parser.add_argument("--depth", type=int, default=ModelConfig().depth)
    parser.add_argument("--downsample", type=int, default=ModelConfig().downsample)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    config = ModelConfig(base_channels=args.base, depth=args.depth, downsample=args.downsample)
    device = select_device()
    print(f"device {device}, torch threads {torch.get_num_threads()}, config {config}")
    with tempfile.TemporaryDirectory() as tmp:
        path = write_synthetic_dataset(Path(tmp) / "bench.zarr", args.samples, 480, 480)
        dataset = FrontierDataset([path])
        torch.manual_seed(0)
        model = FrontierUNet(config).to(device, memory_format=torch.channels_last)  # as navkit train runs it
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
        loader = data_loader(dataset, batch_size=args.batch_size, workers=args.workers, config=config, shuffle=True,
                         generator=torch.Generator().manual_seed(0))
        model.train()
        seen, start, cpu_start = 0, None, None
        read_time = 0.0
        tick = time.perf_counter()
        for batch in loader:
            read_time += time.perf_counter() - tick if start is not None else 0.0
            output = model(batch["inputs"].to(device))
            loss, _ = masked_loss(output, batch["targets"].to(device), batch["masks"].to(device),
                                  distance_scale=config.distance_scale)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if device.type == "cuda":
                torch.cuda.synchronize()
            if start is None:
                start, cpu_start = time.perf_counter(), time.process_time()  # exclude the warm-up batch
            else:
                seen += len(batch["inputs"])
            tick = time.perf_counter()
        elapsed = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
        print(f"training: {seen / elapsed:.1f} samples/s on 480 x 480 maps (batch {args.batch_size}, "
              f"workers {args.workers}; {read_time / elapsed:.0%} of the time waiting for data)")
        print(f"  -> {30000 / (seen / elapsed) / 60:.1f} min per epoch of 30 000 samples; "
              f"{cpu / seen * 1e3:.0f} ms of this process's CPU time per sample (workers' not counted)")
        print(f"  load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (other processes slow the wall figures)")

    rng = np.random.default_rng(1)
    sample = synthetic_map(rng, 400, 400)
    ids, count = ndimage.label(sample["mask_ps"], np.ones((3, 3), bool))
    keep = np.arange(1, min(count, 12) + 1)
    id_map = np.where(np.isin(ids, keep), ids, 0)
    model.eval()
    times = []
    for _ in range(11):
        t = time.perf_counter()
        predict_frontiers(model, sample["occupancy"], sample["semantic"], sample["goal_map"], id_map, keep)
        times.append((time.perf_counter() - t) * 1e3)
    print(f"inference: {statistics.median(times[1:]):.1f} ms for one 400 x 400 map with {len(keep)} frontiers "
          f"(median of 10)")


if __name__ == "__main__":
    main()
