"""The tune stage: choose a model's LSP planner settings on validation episodes, closed loop,
and write them into the checkpoint (``navkit tune``; docs/design.md section 5).

A model's least-NLL P_S calibration is not the one a decision needs: the two errors of a P_S do
not cost a replanning robot the same (docs/results.md, "A P_S bias towards optimism"). So the
settings that bear on decisions (the P_S logit shift, the R_E cap, the detour bound, the travel
budget: :data:`navkit.model.PLANNER_SETTINGS`) are chosen where they act, by SPL on episodes
that are not the test split. Every candidate is a plain ``navkit eval --planner lsp`` run in its
own folder under ``work``, so an interrupted tune resumes where it stopped and a rerun with a
wider grid reuses the candidates it already ran (the runs are of the model file's content: tuning
a model in place, ``-o`` its own path, changes the file, and a rerun then runs every candidate
again).
"""

from __future__ import annotations

import itertools
import sys
from datetime import datetime, timezone
from pathlib import Path

import torch

from navkit import __version__
from navkit.artifacts import atomic_path, check_not_an_input, check_output, describe_input
from navkit.closedloop import MAX_STEPS
from navkit.errors import BadArgument, NavkitError, counted
from navkit.geometry import AGENT
from navkit.model import PLANNER_SETTINGS, check_planner_settings, require_checkpoint
from navkit.stages.eval import NO_SETTING, run_eval
from navkit.stages.report import describe_settings

#: The grid ``tune_checkpoint`` searches when given none: the P_S logit shift alone.
DEFAULT_GRID = {"ps_bias": (0.0, 1.0, 2.0, 3.0, 4.0)}


def candidates(grid: dict) -> list[dict]:
    """Every combination of ``grid``'s values (a mapping of some of :data:`PLANNER_SETTINGS` to
    sequences of numbers or ``"none"``), in the order given, the last setting varying fastest;
    each candidate names every setting (``"none"`` for those the grid leaves out).

    >>> candidates({"ps_bias": (2, 3), "max_re": ("none", 20)})[1]
    {'ps_bias': 2.0, 'max_re': 20.0, 'max_detour': 'none', 'fallback_after': 'none', 'replan_every': 'none'}
    """
    for key, values in grid.items():
        if key not in PLANNER_SETTINGS:
            raise BadArgument(f"{key} is not a planner setting; name some of {', '.join(PLANNER_SETTINGS)}", "grid")
        if not values:
            raise BadArgument(f"{key} has no values to try; give at least one number, or none", key)
    for key, values in grid.items():  # every value checked as a checkpoint's are, before any run
        for value in values:
            if value != NO_SETTING:
                try:
                    check_planner_settings({key: value if isinstance(value, str) else float(value)})
                except BadArgument as exc:
                    raise BadArgument(f"{exc}; give numbers, or none", key) from None
    varied = list(grid)  # the product runs in the grid's order
    axes = [tuple(dict.fromkeys(NO_SETTING if v == NO_SETTING else float(v) for v in grid[key])) for key in varied]
    return [{key: dict(zip(varied, values)).get(key, NO_SETTING) for key in PLANNER_SETTINGS}
            for values in itertools.product(*axes)]


def choose(rows: list[dict]) -> int:
    """The index of the row with the highest ``spl``, the first of equals (the grid lists the
    simpler settings first where its user wants them preferred).

    >>> choose([{"spl": 80.0}, {"spl": 84.5}, {"spl": 84.5}])
    1
    """
    return max(range(len(rows)), key=lambda i: (rows[i]["spl"], -i))


def describe(settings: dict) -> str:
    """A candidate as a row name: ``"P_S logit +3, R_E capped at 20 m"``, or ``"none"``."""
    return describe_settings({key: value for key, value in settings.items() if value != NO_SETTING}) or "none"


#: Settings added after the first four: named in a candidate's folder only when set, so that a
#: rerun of an earlier tune finds the candidates it already ran.
_NAMED_WHEN_SET = ("replan_every",)


def _folder(settings: dict) -> str:
    """The candidate's folder name; values in full (``repr``), so two candidates never share one."""
    return "_".join(f"{key}-{value if value == NO_SETTING else repr(float(value))}" for key, value in settings.items()
                    if not (key in _NAMED_WHEN_SET and value == NO_SETTING))


def tune_checkpoint(model, *, scenes_dir, episodes, output, grid: dict | None = None, work=None, oracle_map=False,
                    limit=None, max_steps=MAX_STEPS, turn_angle=AGENT.turn_angle_deg, workers=1, overwrite=False,
                    progress=True) -> dict:
    """Evaluate the lsp planner with ``model`` on ``episodes`` once per candidate of ``grid``
    (:func:`candidates`; default :data:`DEFAULT_GRID`), each run kept in its own folder under
    ``work`` (default: ``output`` with the suffix ``.tune``; reruns resume), choose the candidate
    with the highest mean SPL (the first of equals), and write the checkpoint with
    those settings (``planner``) and how they were chosen (``planner_tuning``) to ``output``.
    ``turn_angle``: degrees per turn in the candidates' runs (eval's ``turn_angle``); the record
    names it when it is not the default 30, so tune at the angle the model will be evaluated at.

    Tune on validation episodes, never the test split the model is reported on. Returns the
    ``planner_tuning`` record: every candidate's settings, success and SPL, and the choice. A
    rerun into an existing ``output`` (another file than ``model``) whose record comes out as
    before keeps its ``tuned_at`` and so writes the same bytes: eval runs with it resume."""
    model = Path(model)
    require_checkpoint(model, "model", device="cpu")
    out = Path(output)
    if out.resolve() != model.resolve():
        check_output(out, overwrite, suffixes=(".pt",), what="a model checkpoint", inputs=(scenes_dir, episodes))
    elif not overwrite:
        raise NavkitError(f"{{output}} {out} is the model itself; pass {{overwrite}} to rewrite it in place",
                          options=["output"], flags=["overwrite"])
    work = Path(work) if work is not None else out.with_suffix(".tune")
    check_not_an_input(work, (scenes_dir, episodes, model))  # the candidates' runs are written under it
    trials = candidates(DEFAULT_GRID if grid is None else grid)
    from navkit.pointnav import read_episodes

    read_episodes(episodes, validate=False)  # a file of no episodes is refused before any candidate runs
    if progress:
        print(f"tuning {model} over {counted(len(trials), 'candidate')} on {episodes}", file=sys.stderr, flush=True)
    rows, invalid = [], []
    for number, settings in enumerate(trials, 1):
        if progress:
            print(f"candidate {number}/{len(trials)}: {describe(settings)}", flush=True)
        summary = run_eval("lsp", scenes_dir=scenes_dir, episodes=episodes, output=work / _folder(settings),
                           model=model, oracle_map=oracle_map, limit=limit, max_steps=max_steps, workers=workers,
                           turn_angle=turn_angle, replace_stale=True, progress=progress, **settings)
        if not summary.get("num_valid"):
            raise NavkitError(f"no episode of {episodes} was valid for the lsp planner (reasons in "
                              f"{work / _folder(settings) / 'summary.json'}); check {{scenes_dir}} or pass other "
                              "validation episodes", options=["scenes_dir"])
        if number == 1:  # which episodes are invalid depends on the scenes, not on the settings
            from navkit.stages.eval import format_invalid

            invalid = format_invalid(summary, scenes_dir)
        rows.append({"settings": {k: v for k, v in settings.items() if v != NO_SETTING},
                     "success": summary["success"]["mean"], "spl": summary["spl"]["mean"],
                     "spl_ci": [summary["spl"]["ci_low"], summary["spl"]["ci_high"]],
                     "episodes": summary["num_valid"], "run": str(work / _folder(settings))})
    best = choose(rows)
    record = {"criterion": "mean SPL", "map": "oracle" if oracle_map else "built",
              "episodes": describe_input(episodes), "scenes_dir": str(scenes_dir), "limit": limit,
              "max_steps": int(max_steps), "candidates": rows, "chosen": dict(rows[best]["settings"]),
              "chosen_spl": rows[best]["spl"], "navkit_version": __version__,
              "tuned_at": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    if invalid:  # left out of every candidate's mean: the choice was made on fewer episodes
        record["invalid"] = invalid
    if float(turn_angle) != AGENT.turn_angle_deg:  # (a record without it: 30 degrees, as before the option)
        record["turn_angle"] = float(turn_angle)
    if not any(row["spl"] > 0 for row in rows):
        record["warning"] = (f"every candidate scored SPL 0 on {episodes}, so the choice (the first) means nothing; "
                             "tune with more max_steps or other validation episodes")
    if out.is_file() and out.resolve() != model.resolve():
        # A rerun that chose as before keeps the earlier time stamp, so that it writes the same
        # bytes and eval runs that recorded the output's sha256 resume instead of starting over.
        earlier = _tuning_of(out)
        if earlier is not None and _without_time(earlier) == _without_time(record):
            record["tuned_at"] = earlier["tuned_at"]
    payload = torch.load(model, map_location="cpu", weights_only=True)
    payload["planner"] = dict(rows[best]["settings"])
    payload["planner_tuning"] = record
    with atomic_path(out, overwrite=True) as tmp:
        torch.save(payload, tmp)
    require_checkpoint(out, "output", device="cpu")  # reads back as every stage will read it
    return record


def _tuning_of(path) -> dict | None:
    """The ``planner_tuning`` record of the checkpoint at ``path``, or None (none, or no checkpoint)."""
    try:
        record = torch.load(path, map_location="cpu", weights_only=True).get("planner_tuning")
    except Exception:  # not a checkpoint: it is replaced, as --overwrite asked
        return None
    return record if isinstance(record, dict) and "tuned_at" in record else None


def _without_time(record: dict) -> dict:
    return {key: value for key, value in record.items() if key != "tuned_at"}


def format_tuning(record: dict) -> list[str]:
    """The printed table of a :func:`tune_checkpoint` record, the chosen row marked ``*``."""
    names = [describe(row["settings"]) for row in record["candidates"]]
    width = max(len("settings"), *map(len, names)) + 2
    lines = [f"{'':2}{'settings':<{width}}{'success %':>10}{'SPL':>7}{'95% CI':>16}"]
    for name, row in zip(names, record["candidates"]):
        mark = "* " if row["settings"] == record["chosen"] else "  "
        interval = "[{:.1f}, {:.1f}]".format(*row["spl_ci"])
        lines.append(f"{mark}{name:<{width}}{row['success']:>10.1f}{row['spl']:>7.1f}{interval:>16}")
    return lines
