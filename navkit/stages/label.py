"""The label stage (the paper's Section 5.1): optimistic trials on a scene, with frontier labels
from the ground truth at randomly saved steps, appended to a ``dataset`` artifact.

Trials can also be driven by the LSP planner with a trained model (``planner="lsp"``): a
DAgger-style round. Optimistic trials rarely reach the states LSP's own choices lead to (say,
a frontier beside an unseen goal after a detour), and a model trained only on them is wrong
there; labelling along LSP's trajectories shows it those states. The dataset records the
planner and the model's sha256, so a resume or extension uses the same ones.

Deterministic for a seed: trial ``t`` always gets the same start/goal pair and the same
save draws, whatever the number of workers. The dataset records ``trials_done`` and
``num_samples`` after each finished trial, so a killed run loses at most the trials in flight
and a rerun (or a rerun with more ``--trials``) continues where it stopped.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from navkit.artifacts import check_not_an_input, describe_differences, describe_input, is_hdf5, open_artifact
from navkit.dataset import (WRITING, append_samples, create_dataset, make_packed_sample, require_growable,
                            truncate_dataset)
from navkit.errors import NavkitError
from navkit.workers import task_results
from navkit.geometry import AgentSpec
from navkit.metrics import MAX_STEPS


@dataclass(frozen=True)
class LabelOptions:
    trials: int = 10
    save_prob: float = 0.2
    seed: int = 0
    map: str = "built"  # built | oracle
    max_steps: int = MAX_STEPS
    min_frontier_size: int = 3
    #: Obstacle inflation (cells) of the frontiers' reachability and an lsp driver; None: the
    #: scene's agent radius in cells of its grid (:meth:`for_scene`; 2 for Habitat's on 5 cm).
    inflation_cells: int | None = None
    planner: str = "optimistic"  # optimistic | lsp (then ``model`` is required)
    model: str | None = None  # checkpoint driving an lsp planner (default: the shipped model)

    def __post_init__(self):
        if self.planner not in ("optimistic", "lsp"):
            raise NavkitError(f"label trials run the optimistic or the lsp planner, not {self.planner!r}")
        if self.planner == "lsp" and self.model is None:
            # As navkit eval --planner lsp: the shipped model (the dataset records its sha256).
            from navkit.model import shipped_model_path

            object.__setattr__(self, "model", str(shipped_model_path()))
        if self.planner == "optimistic" and self.model is not None:
            raise NavkitError("{model} drives lsp trials only; pass {planner} lsp or drop {model}",
                              options=["model", "planner"])
        if self.model is not None and not Path(self.model).is_file():
            raise NavkitError(f"model {self.model} does not exist; pass a checkpoint written by navkit train")

    def for_scene(self, scene) -> "LabelOptions":
        """These options with the inflation derived from ``scene`` (its agent and grid) if unset."""
        if self.inflation_cells is not None:
            return self
        spec = AgentSpec.from_scene(scene)
        return replace(self, inflation_cells=spec.inflation_cells(scene.gt.grid.resolution))

    def identity(self) -> dict:
        """Parameters that must match for a dataset to be resumed or extended: the model by its
        content (sha256), not its path. Optimistic datasets keep the identity they always had."""
        data = asdict(self)
        data.pop("trials")
        model = data.pop("model")
        if data["planner"] == "optimistic":
            data.pop("planner")
        else:
            data["model_sha256"] = describe_input(model)["sha256"]
        return data


_WORKER: dict = {}


def trial_episode(scene, trial: int, seed: int) -> dict:
    """The start/goal pair of trial ``trial``: drawn on its own seed, so trials 0..N-1 are the
    same whatever N is (a dataset can be extended with more trials)."""
    from navkit.episode_sampling import sample_scene_episodes

    gt = scene.gt
    return sample_scene_episodes(scene.name, gt.navigable, gt.grid, scene.floor_y, n=1,
                                 seed=int(np.random.SeedSequence([seed, trial]).generate_state(1)[0]))[0]


def _init_worker(scene_path: str, options: LabelOptions):
    from navkit.labels import SceneLabeller
    from navkit.raycast import Renderer
    from navkit.scene.io import load_scene

    scene = load_scene(scene_path)
    options = options.for_scene(scene)
    model = None
    if options.planner == "lsp":
        from navkit.model import load_checkpoint

        model, _ = load_checkpoint(options.model, device="cpu")
    renderer = Renderer(scene.mesh, camera_height=AgentSpec.from_scene(scene).camera_height)
    _WORKER.update(scene=scene, renderer=renderer, options=options, model=model,
                   labeller=SceneLabeller(scene.gt.navigable, resolution=scene.gt.grid.resolution, seed=options.seed))


def _trial_planner(options: LabelOptions):
    from navkit.planners import make_planner

    if options.planner == "lsp":
        # The planner as eval runs it, with the model's tuned settings (navkit tune), so the
        # trials reach the states the evaluated planner reaches.
        return make_planner("lsp", model=_WORKER["model"], inflation_cells=options.inflation_cells,
                            min_frontier_size=options.min_frontier_size, **_WORKER["model"].planner_settings)
    return make_planner("optimistic")


def step_sample(labeller, grid, mapper, agent, setup, *, step: int, trial: int, inflation_cells: int,
                min_frontier_size: int) -> dict | None:
    """The training sample of one saved closed-loop step: the frontiers of the map ``mapper``
    holds, labelled by ``labeller`` against the trial's goal, packed
    (:func:`navkit.dataset.make_packed_sample`) with the per-sample vectors; None when no
    frontier is reachable (no sample is saved then)."""
    from navkit.frontiers import extract_frontiers
    from navkit.grid import traversable_start
    from navkit.labels import beyond_known

    occupancy = mapper.occupancy
    robot = grid.world_to_cell(agent.position[0], agent.position[2])
    start = traversable_start(occupancy, robot, inflation_cells) or robot
    frontier_set = extract_frontiers(occupancy, robot_cell=start, inflation_cells=inflation_cells,
                                     min_size=min_frontier_size)
    reachable = [f for f in frontier_set.frontiers if f.reachable]
    if not reachable:
        return None
    goal_cell = grid.world_to_cell(setup.goal[0], setup.goal[2])
    labels = labeller.label(mapper.observed, frontier_set.frontiers, goal_cell,
                            beyond=beyond_known(occupancy, frontier_set.reach_mask))
    packed = make_packed_sample(occupancy=occupancy, semantic=mapper.semantic, frontier_set=frontier_set,
                                labels=labels, goal_xz=(setup.goal[0], setup.goal[2]), grid=grid)
    packed.update(robot=agent.position.astype(np.float32), goal=np.asarray(setup.goal, np.float32),
                  episode=trial, step=step, frontier_count=len(reachable),
                  frontier_positive=int(np.nansum(labels.ps)))
    return packed


def _run_trial(trial: int) -> list[dict]:
    from navkit.closedloop import InvalidEpisode, LoopOptions, run_episode

    scene, options = _WORKER["scene"], _WORKER["options"]
    episode = trial_episode(scene, trial, options.seed)
    rng = np.random.default_rng([options.seed, trial])
    samples: list[dict] = []

    def on_step(step, mapper, agent, setup):
        if rng.random() >= options.save_prob:
            return
        packed = step_sample(_WORKER["labeller"], scene.gt.grid, mapper, agent, setup, step=step, trial=trial,
                             inflation_cells=options.inflation_cells, min_frontier_size=options.min_frontier_size)
        if packed is not None:
            samples.append(packed)

    loop = LoopOptions(max_steps=options.max_steps, oracle_map=options.map == "oracle", seed=trial)
    try:
        run_episode(scene, _WORKER["renderer"], episode, _trial_planner(options), loop, on_step=on_step)
    except InvalidEpisode:
        return []
    return samples


def _create_dataset(out, scene, options: LabelOptions, *, overwrite: bool):
    from navkit.labels import SceneLabeller

    labeller = SceneLabeller(scene.gt.navigable, resolution=scene.gt.grid.resolution, seed=options.seed)
    create_dataset(out, scene.gt.grid, scene=scene.name, scene_path=str(scene.path),
                   params={**options.identity(), "labeller": labeller.attrs()},
                   inputs=[describe_input(Path(scene.path) / "scene.json")]
                   + ([describe_input(options.model)] if options.model else []),
                   overwrite=overwrite)


def label_scene(scene_path, out, options: LabelOptions, *, workers: int = 1, overwrite: bool = False,
                progress: bool = True) -> dict:
    """Label ``options.trials`` trials of one scene (driven by ``options.planner``) into the dataset at ``out``.

    An lsp driver's ``options.model`` is checked to be a model checkpoint before anything else.
    An existing ``out`` is resumed or extended when it was labelled with the same options
    (:meth:`LabelOptions.identity`) on the same scene, and replaced with ``overwrite``.
    """
    from tqdm import tqdm

    from navkit.scene.io import load_scene

    check_not_an_input(out, (scene_path, options.model), overwrite=overwrite)
    if options.model is not None:
        from navkit.model import require_checkpoint

        require_checkpoint(options.model, "model", device="cpu")
    scene = load_scene(scene_path)
    gt = scene.gt
    scene.mesh  # read now: a damaged mesh is refused before an existing dataset is replaced
    options = options.for_scene(scene)
    if not gt.navigable.any():
        raise NavkitError(f"scene {scene.name} has no navigable ground truth; regenerate its gt_maps")
    out = Path(out)
    if overwrite or not out.exists():
        _create_dataset(out, scene, options, overwrite=overwrite)

    def recorded():
        with open_artifact(out, "dataset") as existing:
            attrs = existing.attrs
        params = {k: v for k, v in attrs.get("params", {}).items() if k != "labeller"}
        return attrs, params, params == options.identity() and attrs.get("scene") == scene.name

    attrs, params, same = recorded()
    if not same and not int(attrs.get("trials_done", 0)):
        # A run that failed or was stopped before its first trial holds no work: start afresh.
        _create_dataset(out, scene, options, overwrite=True)
        attrs, params, same = recorded()
    if not same:
        differences = describe_differences({"scene": attrs.get("scene"), **params},
                                           {"scene": scene.name, **options.identity()})
        raise NavkitError(f"{out} was labelled with other settings ({differences}); "
                          "label with the ones it records, into another output, or pass {overwrite}",
                          flags=["overwrite"])
    done = int(attrs["trials_done"])
    if done >= options.trials:
        return {"samples": int(attrs["num_samples"]), "trials_done": done, "new_samples": 0}
    trials = range(done, options.trials)
    with open_artifact(out, "dataset") as existing:
        require_growable(existing)
    hdf5 = is_hdf5(out)
    if hdf5 and attrs.get(WRITING):
        raise NavkitError(f"{out} was being written when its run was killed, and an HDF5 file cannot be trusted "
                          "after that (HDF5 keeps no journal); relabel it with {overwrite}, or label into a .zarr "
                          "output, which resumes after a kill", flags=["overwrite"])
    artifact = open_artifact(out, "dataset", mode="a")
    n = int(attrs["num_samples"])
    new = 0
    bar = tqdm(total=options.trials, initial=done, desc=f"label {scene.name}", unit="trial", disable=not progress)
    # HDF5 only: each write is flagged, on disk, before it starts, and the flag cleared with the
    # commit that ends it (Artifact.set_attrs flushes), so that a kill between writes (nearly
    # always: labelling takes far longer than writing) leaves a file that resumes in place.
    writing = {WRITING: False} if hdf5 else {}
    try:
        if hdf5:
            artifact.set_attrs(**{WRITING: True})
        truncate_dataset(artifact, n)
        artifact.set_attrs(**writing)
        with task_results(_run_trial, trials, workers=workers, initializer=_init_worker,
                          initargs=(str(scene.path), options)) as results:
            for trial, samples in zip(trials, results):
                if hdf5:
                    artifact.set_attrs(**{WRITING: True})
                append_samples(artifact, samples)
                n += len(samples)
                new += len(samples)
                # Commit point: everything up to this trial is now part of the dataset.
                artifact.set_attrs(num_samples=n, trials_done=trial + 1, **writing)
                bar.update(1)
                bar.set_postfix(samples=n)
    finally:
        bar.close()
        artifact.close()
    return {"samples": n, "trials_done": options.trials, "new_samples": new}
