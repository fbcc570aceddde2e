"""Commands over navigation: episodes, eval, plan."""

import click

from navkit.cli.options import XZ, FiniteFloat, Setting, check_model, output_opt, overwrite_opt, seed_opt, workers_opt
from navkit.geometry import AGENT
from navkit.metrics import MAX_STEPS


@click.command("episodes")
@click.argument("scenes", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@click.option("-n", "--num", "num", type=click.IntRange(min=1), default=10, show_default=True,
              help="Episodes per scene.")
@click.option("--split", type=click.Choice(["train", "val", "test"]), default=None,
              help="With a suite folder: take the scenes its <split>.txt lists.")
@click.option("--min-geodesic", type=FiniteFloat(min=0.1), default=1.0, show_default=True,
              help="Shortest start-goal geodesic distance (m).")
@click.option("--max-geodesic", type=FiniteFloat(min=0.1), default=30.0, show_default=True,
              help="Longest start-goal geodesic distance (m).")
@click.option("--scene-id-form", type=click.Choice(["name", "habitat"]), default="name", show_default=True,
              help="scene_id as the scene directory's name, or as the path of its mesh.glb relative to the "
                   "scenes folder (SCENE/mesh.glb), which habitat-lab loads; navkit eval reads both.")
@click.option("--scenes-dir", type=click.Path(exists=True, file_okay=False), default=None,
              help="The folder navkit eval will resolve the episodes under: scene ids are written as paths under it "
                   "(real/10-0), so one file can mix the scenes of several suites it holds. [default: ids are the "
                   "scenes' names, and the scenes must lie in one folder]")
@seed_opt
@output_opt("Episodes file (Habitat PointNav-v1, .json.gz).")
@overwrite_opt
def episodes_command(scenes, num, split, min_geodesic, max_geodesic, scene_id_form, scenes_dir, seed, output,
                     overwrite):
    """Sample PointNav episodes the way Habitat's generator does (PointNav-v1 format).

    The scene_id written is the scene directory's name (or, with --scene-id-form habitat, the
    path of its mesh.glb under the scenes folder), so the folder holding the scenes is the
    --scenes-dir that resolves it in `navkit eval` (and habitat-lab's dataset scenes_dir).
    Either form samples the same episodes. With --scenes-dir, the ids are paths under that folder,
    and one file can draw on several suites (a scene's episodes are the same as in a file of its
    own suite).

    \b
    Example:
      navkit episodes scenes/ --split test -n 20 --seed 0 -o test.json.gz
      navkit episodes suites/real suites/generated --split val -n 4 --scenes-dir suites -o val-mixed.json.gz
    """
    from navkit.cli.options import run_stage
    from navkit.stages.episodes import generate_episodes

    written = run_stage(generate_episodes, scenes, output, num=num, split=split, min_geodesic=min_geodesic,
                        max_geodesic=max_geodesic, scene_id_form=scene_id_form, scenes_dir=scenes_dir, seed=seed,
                        overwrite=overwrite)
    n, m = written["episodes"], written["scenes"]
    click.echo(f"wrote {n} episode{'s' if n != 1 else ''} over {m} scene{'s' if m != 1 else ''} to {output}")


@click.command("eval")
@click.option("--planner", type=click.Choice(["optimistic", "lsp", "known", "lsp-truth"]), required=True,
              help="optimistic: unknown is free; lsp: Learning over Subgoals; known: the ground-truth map; "
                   "lsp-truth: LSP with ground-truth frontier properties (a diagnostic).")
@click.option("--oracle-map", is_flag=True, help="Map with ground-truth occupancy on observed cells (the paper's *).")
@click.option("--model", type=click.Path(exists=True, dir_okay=False), default=None, callback=check_model,
              help="LSP model checkpoint (default: the model shipped with navkit).")
@click.option("--true", "truth", type=click.Choice(["ps", "rs", "re"]), multiple=True,
              help="lsp-truth only: take just this estimate from the labeller (repeat for more) and the others "
                   "from --model, to see which of the model's estimates costs LSP most (default: all three true).")
@click.option("--scenes-dir", type=click.Path(exists=True, file_okay=False), required=True,
              help="Folder holding the scene directories the episodes name.")
@click.option("--episodes", "episodes_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="Habitat PointNav-v1 episodes (.json or .json.gz).")
@click.option("--limit", type=click.IntRange(min=1), default=None, help="Evaluate only the first K episodes.")
@click.option("--max-steps", type=click.IntRange(min=1), default=MAX_STEPS, show_default=True, help="Step limit.")
@click.option("--depth-noise", type=FiniteFloat(min=0.0), default=0.0, show_default=True,
              help="Gaussian depth noise sigma (m), for robustness studies.")
@click.option("--ps-noise", type=FiniteFloat(min=0.0), default=0.0, show_default=True, metavar="SIGMA",
              help="lsp and lsp-truth only: shift each frontier's P_S in logit space by SIGMA times a smooth "
                   "random field (5 m correlation, one per episode), to see what a miscalibrated P_S costs.")
@click.option("--max-detour", type=Setting(0.0), default=None, metavar="ALPHA",
              help="lsp and lsp-truth only: head only for frontiers whose optimistic route (known distance plus "
                   "straight line to the goal) is within 1 + ALPHA of the shortest one, bounding what a wrong "
                   "estimate costs a decision. [default: no bound; "
                   "for lsp, the model's tuned setting (navkit tune) if it has one; 'none' for none]")
@click.option("--fallback-after", type=Setting(1.0), default=None, metavar="B",
              help="lsp and lsp-truth only: once the robot has travelled B times the straight-line distance to "
                   "the goal, plan optimistically for the rest of the episode, bounding what a run of wrong "
                   "estimates costs. [default: never; "
                   "for lsp, the model's tuned setting (navkit tune) if it has one; 'none' for none]")
@click.option("--max-re", type=Setting(0.0), default=None, metavar="METRES",
              help="lsp and lsp-truth only: cap each frontier's R_E (the cost of exploring it when it fails) at "
                   "METRES, so that a far-off estimate of a dead-end wing cannot rule out a frontier on its own. "
                   "[default: no cap; "
                   "for lsp, the model's tuned setting (navkit tune) if it has one; 'none' for none]")
@click.option("--ps-bias", type=Setting(), default=None, metavar="LOGIT",
              help="lsp and lsp-truth only: add LOGIT to each frontier's P_S logit after the model's calibration: "
                   "a prior towards optimism where positive (a failed frontier costs a replanning robot less "
                   "than its R_E). [default: none; "
                   "for lsp, the model's tuned setting (navkit tune) if it has one; 'none' for none]")
@click.option("--replan-every", type=Setting(1.0, whole=True), default=None, metavar="N",
              help="lsp and lsp-truth only: make a new decision on one step in N and keep a frontier decision on "
                   "the steps between while its target still borders unknown space: a cheaper step, what the "
                   "robot saw reaching the decision up to N - 1 steps later. [default: every step; "
                   "for lsp, the model's tuned setting (navkit tune) if it has one; 'none' for every step]")
@click.option("--estimate-once", is_flag=True,
              help="lsp only: estimate each frontier once and keep the estimate while its cells stay the same, as "
                   "the field's LSP planners do, instead of running the network on every step: a faster step, "
                   "but each estimate is that of when its frontier last changed, which costs SPL (docs/results.md).")
@click.option("--initial-scan/--no-initial-scan", default=True, show_default=True,
              help="Turn in place through a full circle before planning (turns add steps, not path length).")
@click.option("--turn-angle", type=FiniteFloat(min=0.0, max=180.0, min_open=True), default=AGENT.turn_angle_deg,
              show_default=True, metavar="DEG",
              help="Degrees per TURN_LEFT / TURN_RIGHT: 30 as the paper's agent, 10 as habitat-lab's PointNav.")
@click.option("--video", is_flag=True, help="Also write an MP4 (or GIF) of the egocentric view beside the map.")
@click.option("--name", default=None,
              help="This run's row name in `navkit report`'s table. [default: from the planner and map]")
@workers_opt
@output_opt("Results folder (resumes when it holds a run of the same configuration, model and episodes).")
@overwrite_opt
@click.option("--replace-stale", is_flag=True,
              help="Start over when the folder holds another run (other settings, or a model / episodes file "
                   "changed since), instead of refusing; a run of the same ones still resumes, and one past a lower "
                   "--limit keeps its first episodes.")
def eval_command(planner, oracle_map, model, truth, scenes_dir, episodes_path, limit, max_steps, depth_noise,
                 ps_noise, max_detour, fallback_after, max_re, ps_bias, replan_every, estimate_once, initial_scan,
                 turn_angle, video,
                 name, workers, output, overwrite, replace_stale):
    """Evaluate a planner on PointNav episodes: Success, SPL and SoftSPL with 95% intervals.

    \b
    Example:
      navkit eval --planner optimistic --oracle-map --scenes-dir scenes \\
          --episodes test.json.gz -o results/optimistic-oracle --workers 2
      navkit eval --planner lsp-truth --true ps --model model.pt --scenes-dir scenes \\
          --episodes test.json.gz -o results/lsp-true-ps
    """
    from pathlib import Path

    from navkit.cli.options import run_stage
    from navkit.errors import NavkitError
    from navkit.stages.eval import format_invalid, format_summary, run_eval

    summary = run_stage(run_eval, planner, scenes_dir=scenes_dir, episodes=episodes_path, output=output, model=model,
                        truth=truth, oracle_map=oracle_map, limit=limit, max_steps=max_steps, depth_noise=depth_noise,
                        initial_scan=initial_scan, turn_angle=turn_angle, video=video, name=name, workers=workers,
                        overwrite=overwrite, replace_stale=replace_stale, ps_noise=ps_noise,
                        max_detour=max_detour, fallback_after=fallback_after, max_re=max_re,
                        ps_bias=ps_bias, replan_every=replan_every, estimate_once=estimate_once)
    click.echo(format_summary(summary))
    for line in format_invalid(summary, scenes_dir, cli=True):
        click.echo(f"navkit: warning: {line}", err=True)
    seen = summary.get("seen_scenes") or []
    if seen:
        names = ", ".join(seen[:6]) + (", ..." if len(seen) > 6 else "")
        click.echo(f"navkit: warning: the model's training or validation datasets are named after {len(seen)} of "
                   f"these scenes ({names}): it has probably seen them, so its scores there do not measure "
                   "transfer (navkit inspect MODEL --json lists its datasets)", err=True)
    if summary.get("tuned_turn_angle") is not None:
        click.echo(f"navkit: warning: the model's planner settings were tuned at {summary['tuned_turn_angle']:g} degree "
                   f"turns and this run turns {summary['turn_angle']:g}; tune at this angle (navkit tune "
                   f"--turn-angle {summary['turn_angle']:g}) or evaluate at that one", err=True)
    if summary["num_invalid"] and not summary["num_valid"]:
        raise NavkitError(f"no episode was valid ({summary['num_invalid']} invalid, reasons above and in "
                          f"{Path(output) / 'summary.json'}); fix the episodes or --scenes-dir and rerun with "
                          "--overwrite")


@click.command("plan")
@click.argument("maps", type=click.Path(exists=True))
@click.option("--goal", type=XZ(), required=True,
              help="Goal position x,z (m) on the map's grid; a goal off it is refused (navkit inspect shows the grid).")
@click.option("--robot", type=XZ(), default=None, help="Robot position x,z (default: the last pose in the maps).")
@click.option("--model", type=click.Path(exists=True, dir_okay=False), default=None, callback=check_model,
              help="Model checkpoint (default: the model shipped with navkit).")
@click.option("--step", type=int, default=-1, show_default=True, help="Step of an --every-step maps artifact.")
@output_opt("Plan JSON to write.", required=False)
@click.option("--png", type=click.Path(dir_okay=False), default=None, help="Also draw the plan on the map.")
@overwrite_opt
def plan_command(maps, goal, robot, model, step, output, png, overwrite):
    """One LSP decision: every frontier's P_S, R_S, R_E and expected cost Q, and the choice.

    \b
    Example:
      navkit plan maps.zarr --goal 3.0,-4.5 --model model.pt -o plan.json --png plan.png
    """
    from navkit.cli.options import run_stage
    from navkit.stages.plan import plan_on_maps

    plan = run_stage(plan_on_maps, maps, goal=goal, robot=robot, model=model, step=step, output=output, png=png,
                     overwrite=overwrite)
    click.echo(plan["summary"])
    for path in (output, png):
        if path is not None:
            click.echo(f"wrote {path}")


@click.command("report")
@click.argument("summaries", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=True))
@click.option("--model", type=click.Path(), default=None, help="Model checkpoint the LSP rows used (for the note).")
@click.option("--name", "names", multiple=True,
              help="Row name for each summary, in order (repeat it); default: made from the run.")
@click.option("--add", is_flag=True,
              help="Add the rows to the table already in the output folder (a row of the same name is replaced).")
@output_opt("Folder for table1.json, table1.md and table1.png.")
@overwrite_opt
def report_command(summaries, model, names, add, output, overwrite):
    """Collect eval summaries into the results table (Markdown, JSON) and a plot of each row's
    metrics with their intervals.

    \b
    Example:
      navkit report results/*/summary.json -o results/
      navkit report runs/lsp-ft --name "LSP-UNet, fine-tuned" --add -o results/
    """
    from navkit.cli.options import run_stage
    from navkit.stages.report import markdown, mixed_episodes, write_report

    def replaced(old, new):
        click.echo(f"navkit: warning: --add replaced the table's row {old['name']!r} ({old['episodes']} valid "
                   f"episodes) with this run's ({new['episodes']})", err=True)

    rows = run_stage(write_report, summaries, output, model=model, overwrite=overwrite, add=add,
                     names=list(names) if names else None, replaced=replaced)
    click.echo(markdown(rows))
    warning = mixed_episodes(rows)
    if warning:
        click.echo(f"navkit: warning: {warning}", err=True)


@click.command("compare")
@click.argument("runs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--group", default=None, metavar="REGEX",
              help="Also split the figures by group: the first capture group of REGEX in each episode's scene_id "
                   "(the whole match without one), e.g. '(home|campus)', '^([^/]+)/' for the suites of a mixed file, "
                   "'(.*)' for each scene.")
@click.option("--margin", type=FiniteFloat(min=0.0, max=1.0, max_open=True), default=0.01, show_default=True,
              help="An episode counts as ahead or behind when its SPL differs by more than this (0.01: one point).")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
@click.option("--png", type=click.Path(dir_okay=False), default=None,
              help="Also draw each run's SPL against the first run's, episode by episode (one panel a run).")
@overwrite_opt
def compare_command(runs, group, margin, as_json, png, overwrite):
    """Compare eval runs with the first, episode by episode: paired differences of Success and
    SPL (and SoftSPL, with --json) with 95% bootstrap intervals, and the episodes each run is
    ahead and behind in.

    Pairing leaves out what the runs share (how hard each episode is), so the interval of a
    difference is much narrower than the two runs' own intervals suggest. Episodes are matched
    by scene_id and episode_id; those missing or invalid in any run are left out (a warning
    says how many).

    \b
    Example:
      navkit compare results/optimistic-oracle results/lsp-oracle --group '(home|campus)' --png paired.png
    """
    from navkit.artifacts import strict_json
    from navkit.cli.options import run_stage
    from navkit.stages.compare import compare_runs, format_comparison

    result = run_stage(compare_runs, runs, group=group, margin=margin, png=png, overwrite=overwrite)
    for line in result["warnings"]:
        click.echo(f"navkit: warning: {line}", err=True)
    if as_json:
        click.echo(strict_json(result, indent=2))
    else:
        for line in format_comparison(result):
            click.echo(line)
    if png is not None:
        click.echo(f"wrote {png}", err=as_json)  # (stdout stays pure JSON)
