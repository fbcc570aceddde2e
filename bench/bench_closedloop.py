"""Closed-loop speed: agent steps per second, one step as a ratio to rendering one frame, and an
LSP step as a ratio to an optimistic step (issue goals: a step within 4x of a render, LSP within 2x).

One generated apartment and one office by default: offices are larger (2 to 3 times the
cells), with more frontiers at once, and an LSP step grows faster with the map than an
optimistic step does, so the apartment alone understates the ratio.

Run: .venv/bin/python bench/bench_closedloop.py [--episodes N] [--repeats R] [--styles apartment,office] [--threads T]

``--threads 1`` times one core, as each worker of ``navkit eval --workers N`` (N >= 2) runs: the
network gains most from a second thread, so LSP gains more from it than optimistic does.
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from navkit.closedloop import LoopOptions, run_episode
from navkit.episodes import sample_scene_episodes
from navkit.planners import LSPPlanner, OptimisticPlanner
from navkit.render import Renderer
from navkit.scene.generate import generate_scene_with_maps
from navkit.scene.io import load_scene, save_scene


def bench_scene(style: str, n_episodes: int, model, model_note: str, folder: Path, repeats: int = 3) -> float:
    """Time optimistic and LSP on ``n_episodes`` of one generated scene; return LSP / optimistic."""
    mesh, meta, gt = generate_scene_with_maps(style=style, seed=0)
    save_scene(folder / style, mesh, meta, gt)
    scene = load_scene(folder / style)
    renderer = Renderer(scene.mesh)
    episodes = sample_scene_episodes(scene.name, scene.gt.navigable, scene.gt.grid, scene.floor_y,
                                     n=n_episodes, seed=0)
    grid = scene.gt.grid
    print(f"== {style} ({grid.rows} x {grid.cols} cells)")
    position = np.asarray(episodes[0]["start_position"])[None]
    rotation = np.asarray(episodes[0]["start_rotation"])[None]
    renderer.render(position, rotation)
    t0 = time.perf_counter()
    for _ in range(30):
        renderer.render(position, rotation)
    render_ms = 1000 * (time.perf_counter() - t0) / 30
    print(f"render one 256x256 frame: {render_ms:.1f} ms")
    planners = {"optimistic": OptimisticPlanner(), "lsp": LSPPlanner(model)}
    fastest = {}  # name -> (seconds, steps, successes, mean planning ms) of its fastest run
    # Each planner runs ``repeats`` times, alternating, and the fastest run counts (as timeit
    # does): the loop is deterministic, so the runs differ only by the machine's noise, which
    # on a shared 2-core VM moves a single run by 10 % or more.
    for _ in range(repeats):
        for name, planner in planners.items():
            steps = 0
            seconds = 0.0
            successes = 0
            planning = []
            for episode in episodes:
                t0 = time.perf_counter()
                row, record = run_episode(scene, renderer, episode, planner, LoopOptions())
                seconds += time.perf_counter() - t0
                steps += row["steps"]
                successes += row["success"]
                planning += record.planning_ms
            if name not in fastest or seconds < fastest[name][0]:
                fastest[name] = (seconds, steps, successes, np.mean(planning))
    results = {}
    for name, planner in planners.items():
        seconds, steps, successes, planning_ms = fastest[name]
        step_ms = 1000 * seconds / max(steps, 1)
        results[name] = step_ms
        print(f"{name:>10}: {steps} steps over {len(episodes)} episodes, {1000 / step_ms:.1f} steps/s, "
              f"{step_ms:.1f} ms/step = {step_ms / render_ms:.2f}x a render (goal <= 4x); success {successes}/{len(episodes)}"
              f" (fastest of {repeats} runs)")
        print(f"{'':>10}  planning and local planner: {planning_ms:.1f} ms/step")
        if name == "lsp":
            fields = planner.fields
            print(f"{'':>10}  frontier fields marched {fields.marched // repeats}, "
                  f"reused from earlier steps {fields.reused // repeats} (per run)")
    occupancy = np.zeros(grid.shape, np.uint8)
    from navkit.model import predict_frontiers

    ids = np.zeros(grid.shape, np.int32)
    ids[grid.rows // 2, grid.cols // 2] = 1
    goal = np.zeros((2, *grid.shape), np.float32)
    predict_frontiers(model, occupancy, occupancy, goal, ids, [1])
    t0 = time.perf_counter()
    for _ in range(10):
        predict_frontiers(model, occupancy, occupancy, goal, ids, [1])
    print(f"network inference on this map: {100 * (time.perf_counter() - t0):.1f} ms")
    ratio = results["lsp"] / results["optimistic"]
    print(f"LSP step / optimistic step: {ratio:.2f}x (goal <= 2x; {model_note})")
    return ratio


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=positive_int, default=4, help="episodes per scene")
    parser.add_argument("--repeats", type=positive_int, default=3, help="runs per planner; the fastest counts")
    parser.add_argument("--styles", default="apartment,office",
                        help="comma-separated scene styles, one generated scene each")
    parser.add_argument("--threads", type=positive_int, default=None,
                        help="torch CPU threads (default: torch's choice); 1 times one core, as an eval worker runs")
    args = parser.parse_args()
    import torch

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    print(f"torch threads: {torch.get_num_threads()}")
    folder = Path(tempfile.mkdtemp())
    from navkit.model import FrontierUNet, ModelConfig, load_checkpoint, shipped_model_path

    try:
        model, _ = load_checkpoint(shipped_model_path())
        model_note = "shipped model"
    except Exception:
        model = FrontierUNet(ModelConfig()).eval()
        model_note = "untrained model of the default configuration"
    ratios = {style: bench_scene(style, args.episodes, model, model_note, folder, args.repeats)
              for style in args.styles.split(",")}
    print("LSP step / optimistic step by scene: " + ", ".join(f"{s} {r:.2f}x" for s, r in ratios.items()))


if __name__ == "__main__":
    main()
