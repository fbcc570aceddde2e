"""Closed-loop speed: agent steps per second, one step as a ratio to rendering one frame, and an
LSP step as a ratio to an optimistic step (issue goals: a step within 4x of a render, LSP within 2x).

Small buildings: one generated apartment and one office by default: offices are larger (2 to
3 times the cells), with more frontiers at once, and an LSP step grows faster with the map
than an optimistic step does, so the apartment alone understates the ratio.

Large floors (issue 23: maps up to 60 x 120 m, 1,200 x 2,400 cells), on one core: a generated
campus floor always, and real floors where given: ``--floorplan PLAN.yaml`` (a ROS map_server
plan, imported as ``navkit scene import-floorplan`` does), ``--scene DIR`` (a scene
directory), or the environment variable ``NAVKIT_FLOORPLANS`` naming a folder of plans (its
largest plan, by cells, is used). For each: ms per optimistic step and per LSP step (with the
model's settings; with the other decision interval, every step where the model's is longer,
else every second step, ``eval --replan-every``; and with ``estimate_once``: the network runs
only for new or changed frontiers), ms per
map update, and ms per label sample (frontiers, labels and the training arrays of one saved
step, as ``navkit label`` makes them, and their share of the trial's write to a dataset) against the goals: an optimistic step at most 50 ms,
an LSP step at most twice that, a label sample at most three optimistic steps. The planners
(and the label stage's trials) take turns episode by episode, so that a drift in the machine's
speed weighs on both terms of each ratio alike.

Run: .venv/bin/python bench/bench_closedloop.py [--episodes N] [--repeats R] [--styles apartment,office]
     [--threads T] [--campus-seed S] [--large-episodes N] [--large-steps N]
     [--floorplan PLAN.yaml ...] [--scene DIR ...] [--no-small]

``--threads 1`` times one core, as each worker of ``navkit eval --workers N`` (N >= 2) runs: the
network gains most from a second thread, so LSP gains more from it than optimistic does. The
large floors always run on one torch thread; set OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 in the
environment too for one core throughout (``make bench`` does not).
"""

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from navkit.closedloop import LoopOptions, run_episode
from navkit.episode_sampling import sample_scene_episodes
from navkit.planners import LSPPlanner, OptimisticPlanner
from navkit.raycast import Renderer
from navkit.scene.generate import generate_scene_with_maps
from navkit.scene.io import load_scene, save_scene

#: The issue's goals on a large floor.
OPTIMISTIC_STEP_MS = 50.0
LSP_TO_OPTIMISTIC = 2.0
LABEL_TO_STEP = 3.0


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
    planners = {"optimistic": OptimisticPlanner(), "lsp": LSPPlanner(model, **model.planner_settings)}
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
    from navkit.model_inputs import predict_frontiers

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


class _Timed:
    """Wall time and count of calls to one method, patched on its class for one run."""

    def __init__(self, owner, name):
        self.owner, self.name, self.seconds, self.calls = owner, name, 0.0, 0
        self.original = getattr(owner, name)

    def __enter__(self):
        original, timed = self.original, self

        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                timed.seconds += time.perf_counter() - t0
                timed.calls += 1

        setattr(self.owner, self.name, wrapper)
        return self

    def __exit__(self, *exc):
        setattr(self.owner, self.name, self.original)

    @property
    def ms(self) -> float:
        return 1000 * self.seconds / max(self.calls, 1)


class LabelSampler:
    """An ``on_step`` that makes the label stage's training sample at randomly saved steps
    (:func:`navkit.stages.label.step_sample`) and times each, and :meth:`flush`, called after
    each trial, that appends the trial's samples to a dataset in ``folder`` as the stage does
    (one append for the trial) and shares the write's time among them."""

    def __init__(self, scene, folder, *, save_prob: float = 0.2, seed: int = 0, inflation_cells: int = 2,
                 min_size: int = 3):
        from navkit.dataset import create_dataset
        from navkit.labels import SceneLabeller

        self.grid = scene.gt.grid
        self.labeller = SceneLabeller(scene.gt.navigable, resolution=self.grid.resolution, seed=seed)
        self.rng = np.random.default_rng(seed)
        self.save_prob, self.inflation_cells, self.min_size = save_prob, inflation_cells, min_size
        self.path = Path(folder) / "bench-label.zarr"
        create_dataset(self.path, self.grid, scene=scene.name, scene_path="", params={}, inputs=[])
        self.seconds, self.write_seconds, self._pending = [], [], []

    def __call__(self, step, mapper, agent, setup):
        from navkit.stages.label import step_sample

        if self.rng.random() >= self.save_prob:
            return
        t0 = time.perf_counter()
        packed = step_sample(self.labeller, self.grid, mapper, agent, setup, step=step, trial=0,
                             inflation_cells=self.inflation_cells, min_frontier_size=self.min_size)
        if packed is not None:
            self._pending.append(packed)
            self.seconds.append(time.perf_counter() - t0)

    def flush(self):
        from navkit.artifacts import open_artifact
        from navkit.dataset import append_samples

        if not self._pending:
            return
        t0 = time.perf_counter()
        with open_artifact(self.path, "dataset", mode="a") as artifact:
            append_samples(artifact, self._pending)
        share = (time.perf_counter() - t0) / len(self._pending)
        self.write_seconds += [share] * len(self._pending)
        self.seconds[-len(self._pending):] = [s + share for s in self.seconds[-len(self._pending):]]
        self._pending = []


def bench_large(name: str, scene, model, model_note: str, *, episodes: int, max_steps: int, repeats: int) -> dict:
    """One large floor: ms per optimistic step, LSP step, map update and label sample."""
    from navkit.mapping import Mapper

    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    folder = tempfile.TemporaryDirectory()
    try:
        grid = scene.gt.grid
        renderer = Renderer(scene.mesh)
        chosen = sample_scene_episodes(scene.name, scene.gt.navigable, grid, scene.floor_y, n=episodes, seed=0)
        size = f"{grid.cols * grid.resolution:.0f} x {grid.rows * grid.resolution:.0f} m"
        print(f"== {name}: {size}, {grid.rows} x {grid.cols} cells, {len(scene.mesh.faces)} triangles; "
              f"{len(chosen)} episodes of at most {max_steps} steps, one torch thread")
        loop = LoopOptions(max_steps=max_steps)
        # LSP with the model's own settings (navkit tune), as ``navkit eval`` plans by default, and
        # with the other decision interval: every step where the model's is longer, else every
        # second step (eval --replan-every).
        settings = dict(model.planner_settings)
        interval = int(settings.get("replan_every", 1))
        other = {**settings, "replan_every": 1 if interval > 1 else 2}
        other_name = "lsp each" if interval > 1 else "lsp 1 in 2"
        names = ("optimistic", "lsp", other_name, "lsp once")
        best = {}
        sampler = LabelSampler(scene, folder.name)
        for repeat in range(repeats):
            # Episode by episode, every planner in turn (and, on the first run, the label stage's
            # trial): this machine's speed drifts by a fifth and more within minutes, and a
            # drift then weighs on every ratio's both terms alike.
            totals = {name: [0.0, 0, 0] for name in names}  # seconds, steps, successes
            mapping = {name: _Timed(Mapper, "update") for name in names}
            for episode in chosen:
                for planner_name, planner in zip(names, (OptimisticPlanner(), LSPPlanner(model, **settings),
                                                         LSPPlanner(model, **other),
                                                         LSPPlanner(model, estimate_once=True, **settings))):
                    with mapping[planner_name]:
                        t0 = time.perf_counter()
                        row, _ = run_episode(scene, renderer, episode, planner, loop)
                        seconds = time.perf_counter() - t0
                    total = totals[planner_name]
                    total[0] += seconds
                    total[1] += row["steps"]
                    total[2] += row["success"]
                if repeat == 0:
                    # The label stage: an optimistic trial, a sample saved at a fifth of the steps.
                    run_episode(scene, renderer, episode, OptimisticPlanner(), loop, on_step=sampler)
                    sampler.flush()
            for planner_name, (seconds, steps, successes) in totals.items():
                step_ms = 1000 * seconds / max(steps, 1)
                if planner_name not in best or step_ms < best[planner_name][0]:
                    best[planner_name] = (step_ms, steps, successes, mapping[planner_name].ms)
    finally:
        torch.set_num_threads(threads)
        folder.cleanup()
    samples = sampler.seconds
    optimistic, lsp, once = best["optimistic"][0], best["lsp"][0], best["lsp once"][0]
    alternative = best[other_name][0]
    label_ms = 1000 * float(np.mean(samples)) if samples else float("nan")
    for planner_name, (step_ms, steps, successes, mapping_ms) in best.items():
        print(f"{planner_name:>10}: {step_ms:.1f} ms/step over {steps} steps, success {successes}/{len(chosen)}; "
              f"map update {mapping_ms:.1f} ms (fastest of {repeats})")
    write_ms = 1000 * float(np.mean(sampler.write_seconds)) if samples else float("nan")
    print(f"{'label':>10}: {label_ms:.1f} ms per sample over {len(samples)} samples "
          f"(median {1000 * float(np.median(samples)) if samples else float('nan'):.1f} ms; "
          f"writing to the dataset {write_ms:.1f} ms of it)")
    verdict = lambda ok: "ok" if ok else "MISSED"  # noqa: E731
    print(f"goals: optimistic step {optimistic:.1f} ms <= {OPTIMISTIC_STEP_MS:.0f} ms "
          f"{verdict(optimistic <= OPTIMISTIC_STEP_MS)}; LSP / optimistic {lsp / optimistic:.2f}x <= "
          f"{LSP_TO_OPTIMISTIC:.0f}x {verdict(lsp <= LSP_TO_OPTIMISTIC * optimistic)} ({model_note}, "
          f"{'a decision every ' + str(interval) + ' steps' if interval > 1 else 'a decision every step'}; "
          f"{'every step' if interval > 1 else 'every second step'} {alternative / optimistic:.2f}x; estimating "
          f"once per frontier {once / optimistic:.2f}x {verdict(once <= LSP_TO_OPTIMISTIC * optimistic)}); "
          f"label sample {label_ms / optimistic:.2f} steps <= {LABEL_TO_STEP:.0f} "
          f"{verdict(label_ms <= LABEL_TO_STEP * optimistic)}")
    return {"optimistic_ms": optimistic, "lsp_ms": lsp, "lsp_once_ms": once, "label_ms": label_ms,
            "mapping_ms": best["optimistic"][3], "replan_every": interval, "lsp_other_interval_ms": alternative}


def largest_plan(folder) -> Path | None:
    """The map_server plan in ``folder`` with the most cells (by its image's size), or None."""
    import cv2

    from navkit.scene.floorplan import read_map_yaml

    best, cells = None, -1
    for path in sorted(Path(folder).glob("*.yaml")):
        try:
            image = read_map_yaml(path)["image"]
        except Exception:
            continue
        shape = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
        if shape is not None and shape.size > cells:
            best, cells = path, shape.size
    return best


def large_floors(args, folder: Path) -> list:
    """(name, scene) of every large floor to time: the campus, then the real floors given."""
    mesh, meta, gt = generate_scene_with_maps(style="campus", seed=args.campus_seed)
    floors = [(f"generated campus seed {args.campus_seed}", save_scene(folder / "campus", mesh, meta, gt))]
    plans = list(args.floorplan)
    if not plans and not args.scene:
        env = os.environ.get("NAVKIT_FLOORPLANS")
        if env and Path(env).is_dir():
            found = largest_plan(env)
            if found is not None:
                plans.append(found)
        else:
            print("no real floor: pass --floorplan PLAN.yaml or --scene DIR, or set NAVKIT_FLOORPLANS "
                  "to a folder of map_server plans; timing the generated campus floor only")
    for plan in plans:
        plan = Path(plan)
        if not plan.is_file():
            print(f"skipping floor plan {plan}: no such file")
            continue
        from navkit.stages.scene import import_floorplan

        floors.append((f"real floor {plan.stem}", import_floorplan(plan, folder / f"plan-{plan.stem}")))
    for directory in args.scene:
        if not (Path(directory) / "scene.json").is_file():
            print(f"skipping scene {directory}: not a scene directory")
            continue
        floors.append((f"scene {Path(directory).name}", Path(directory)))
    return [(name, load_scene(path)) for name, path in floors]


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
    parser.add_argument("--no-small", action="store_true", help="time only the large floors")
    parser.add_argument("--campus-seed", type=int, default=0, help="seed of the generated campus floor")
    parser.add_argument("--large-episodes", type=positive_int, default=4, help="episodes per large floor")
    parser.add_argument("--large-steps", type=positive_int, default=200, help="step limit of a large-floor episode")
    parser.add_argument("--large-repeats", type=positive_int, default=1, help="runs per planner on a large floor")
    parser.add_argument("--floorplan", action="append", default=[], help="a map_server plan (YAML) to time")
    parser.add_argument("--scene", action="append", default=[], help="a scene directory to time")
    args = parser.parse_args()
    import torch

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    print(f"torch threads: {torch.get_num_threads()}; load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")
    folder = Path(tempfile.mkdtemp())
    from navkit.model import FrontierUNet, ModelConfig, load_checkpoint, shipped_model_path

    try:
        model, _ = load_checkpoint(shipped_model_path())
        model_note = "shipped model"
    except Exception:
        model = FrontierUNet(ModelConfig()).eval()
        model_note = "untrained model of the default configuration"
    if not args.no_small:
        ratios = {style: bench_scene(style, args.episodes, model, model_note, folder, args.repeats)
                  for style in args.styles.split(",")}
        print("LSP step / optimistic step by scene: " + ", ".join(f"{s} {r:.2f}x" for s, r in ratios.items()))
    for name, scene in large_floors(args, folder):
        bench_large(name, scene, model, model_note, episodes=args.large_episodes, max_steps=args.large_steps,
                    repeats=args.large_repeats)


if __name__ == "__main__":
    main()
