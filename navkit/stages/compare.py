"""The compare stage: eval runs side by side, episode by episode (``navkit compare``).

Two planners run on one episodes file differ less in their means than the intervals of
those means suggest: most of an SPL interval's width is how hard the episodes are, which both
runs share. Pairing removes it. For each run against the first (the base) this gives, over
the episodes valid in every run, the mean difference of Success, SPL and SoftSPL with a
percentile-bootstrap interval of the paired differences (episodes resampled, seeded as
:func:`navkit.metrics.bootstrap_ci`), and how many episodes it is ahead and behind in (SPL
higher or lower by more than a margin). A regular expression over the ``scene_id`` splits the
same figures by group: homes and campus floors, the suites of a mixed file, or each scene.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from navkit.errors import BadArgument, NavkitError
from navkit.metrics import METRICS, bootstrap_ci, is_valid

#: Rows that match no group of ``--group`` are counted under this label.
OTHER_GROUP = "(other)"


def scene_name(scene_id) -> str:
    """An episode's ``scene_id`` in the name form: the habitat form's ``/mesh.glb`` dropped, so
    that runs of the two forms of one episodes file (``navkit episodes --scene-id-form``) pair.

    >>> scene_name("real/10-0/mesh.glb"), scene_name("real/10-0")
    ('real/10-0', 'real/10-0')
    """
    from navkit.scene.io import MESH_GLB

    text = str(scene_id)
    return text[: -len(MESH_GLB) - 1] if text.endswith(f"/{MESH_GLB}") else text


def load_run(path) -> dict:
    """An eval run (its ``-o`` folder, or the ``summary.json`` / ``episodes.jsonl`` in it):
    ``{"path", "rows", "repeated", "episodes_sha256", "num_episodes"}``: ``rows`` keyed by
    ``(scene_id, episode_id)`` (the scene_id in the name form, :func:`scene_name`; of an episode written twice, the last row), ``repeated`` how
    many rows repeated an earlier one, the sha256 of the episodes file it ran and how many
    episodes the run covers (None when its run.json does not say)."""
    from navkit.artifacts import read_json
    from navkit.stages.eval import read_rows

    path = Path(path)
    folder = path.parent if path.is_file() else path
    if path.suffix == ".pt":
        raise NavkitError(f"{path} is a model checkpoint, not an eval run; pass the folders navkit eval -o wrote")
    if not (folder / "episodes.jsonl").is_file():
        raise NavkitError(f"{path} is not an eval run (no episodes.jsonl in {folder}); pass the folder "
                          "navkit eval -o wrote")
    listed = read_rows(folder / "episodes.jsonl")
    rows = {(scene_name(row.get("scene_id")), str(row.get("episode_id"))): row for row in listed}
    episodes_sha = planned = None
    if (folder / "run.json").is_file():
        run = read_json(folder / "run.json")
        inputs = run.get("inputs") or []
        episodes_sha = inputs[0].get("sha256") if inputs and isinstance(inputs[0], dict) else None
        planned = run.get("num_episodes")
    return {"path": folder, "rows": rows, "repeated": len(listed) - len(rows), "episodes_sha256": episodes_sha,
            "num_episodes": planned}


def paired(base: list[dict], other: list[dict], *, margin: float) -> dict:
    """Paired figures of ``other`` against ``base`` (rows of the same episodes, in order): both
    runs' means and the differences' means with bootstrap intervals, in percent, and the
    episodes where ``other``'s SPL is above / below ``base``'s by more than ``margin``
    (a fraction: 0.01 is one point)."""
    out = {"episodes": len(base), "base": {}, "run": {}, "delta": {}}
    for name in METRICS:
        a = 100.0 * np.array([float(row[name]) for row in base])
        b = 100.0 * np.array([float(row[name]) for row in other])
        low, high = bootstrap_ci(b - a)
        out["base"][name], out["run"][name] = float(a.mean()), float(b.mean())
        out["delta"][name] = {"mean": float((b - a).mean()), "ci_low": low, "ci_high": high}
    spl = np.array([float(o["spl"]) - float(b["spl"]) for b, o in zip(base, other)])
    out["ahead"], out["behind"] = int((spl > margin).sum()), int((spl < -margin).sum())
    return out


def group_of(scene_id: str, pattern: re.Pattern) -> str:
    """The group ``pattern`` gives ``scene_id``: its first capture group (the whole match
    without groups), :data:`OTHER_GROUP` when it does not match."""
    match = pattern.search(scene_id)
    label = None if match is None else match.group(1) if pattern.groups else match.group(0)
    return label or OTHER_GROUP  # also for an optional group that took part in no match


def group_order(labels) -> list[str]:
    """The distinct group ``labels``, sorted, :data:`OTHER_GROUP` last."""
    return sorted(set(labels), key=lambda label: (label == OTHER_GROUP, label))


def compare_runs(paths, *, group: str | None = None, margin: float = 0.01, png=None, overwrite: bool = False) -> dict:
    """Compare eval runs ``paths[1:]`` with ``paths[0]`` on the episodes valid in all of them;
    with ``png``, also draw each run's SPL against the base's, episode by episode
    (:func:`scatter_plot`).

    Returns
    -------
    dict
        ``runs`` (each run's folder), ``episodes`` (how many were paired), ``margin``, ``group``,
        ``comparisons`` (for each run after the first: ``run``, ``all`` (:func:`paired`) and,
        with ``group``, ``groups``: group label -> :func:`paired`, sorted, :data:`OTHER_GROUP`
        last), and ``warnings`` (episodes left out or written twice, runs of other episodes
        files).

    Raises
    ------
    NavkitError
        A path that is no eval run, no episode valid in every run, or an episode that starts
        at another distance from its goal in two runs (other episodes under the same ids).
    BadArgument
        Fewer than two runs, ``group`` not a regular expression, or ``margin`` outside [0, 1).
    """
    from navkit.artifacts import check_output, first_repeated

    paths = list(paths)
    if len(paths) < 2:
        raise BadArgument("give at least two eval runs: the base first, then the runs to compare with it", "runs")
    if png is not None:  # before any run is read
        check_output(png, overwrite, suffixes=(".png",), what="a picture")
    if not 0 <= margin < 1:  # NaN too
        raise BadArgument(f"must be at least 0 and below 1, SPL being a fraction (0.01: one point), got {margin}",
                          "margin")
    pattern = None
    if group is not None:
        try:
            pattern = re.compile(group)
        except re.error as exc:
            raise BadArgument(f"is not a regular expression ({exc})", "group") from None
    runs = [load_run(path) for path in paths]
    names = [str(run["path"]) for run in runs]
    twice = first_repeated(run["path"] for run in runs)
    if twice is not None:  # its differences would all read 0
        raise NavkitError(f"{twice} is given twice; give each run once")
    warnings = []
    if len({run["episodes_sha256"] for run in runs if run["episodes_sha256"]}) > 1:
        warnings.append("the runs ran different episodes files; episodes are paired by scene_id and episode_id")
    for run, name in zip(runs, names):
        if run["num_episodes"] is not None and len(run["rows"]) < run["num_episodes"]:
            warnings.append(f"{name} is unfinished ({len(run['rows'])} of {run['num_episodes']} episodes); "
                            "rerun its navkit eval to finish it")
        if run["repeated"]:
            warnings.append(f"{name}: {_count(run['repeated'], 'row')} repeating an earlier episode; "
                            "the last row of each is used")
    keys = [key for key in runs[0]["rows"] if all(key in run["rows"] for run in runs[1:])]
    for run, name in zip(runs, names):
        extra = len(run["rows"]) - len(keys)
        if extra:
            warnings.append(f"{name}: {_count(extra, 'episode')} that another run lacks, left out")
    invalid = {key for key in keys if not all(is_valid(run["rows"][key]) for run in runs)}
    if invalid:
        warnings.append(f"{_count(len(invalid), 'episode')} invalid in some run, left out")
        keys = [key for key in keys if key not in invalid]
    if not keys:
        raise NavkitError("the runs share no episode valid in all of them; compare runs of one episodes file "
                          "(navkit eval --episodes)")
    for run, name in zip(runs[1:], names[1:]):
        moved = [key for key in keys if _d0_differs(runs[0]["rows"][key], run["rows"][key])]
        if moved:
            raise NavkitError(f"{names[0]} and {name} ran other episodes under the same ids (the start-goal "
                              f"distance differs in {_count(len(moved), 'episode')}, first {moved[0][0]} "
                              f"#{moved[0][1]}); compare runs of one episodes file")
    labels = [group_of(key[0], pattern) for key in keys] if pattern else None
    if labels is not None and set(labels) == {OTHER_GROUP}:
        warnings.append(f"--group {group!r} matches no scene_id of the paired episodes (the first: "
                        f"{keys[0][0]!r}); every episode is in {OTHER_GROUP}")
    comparisons = []
    base = runs[0]["rows"]
    for run, name in zip(runs[1:], names[1:]):
        entry = {"run": name, "all": paired([base[k] for k in keys], [run["rows"][k] for k in keys], margin=margin)}
        if labels is not None:
            entry["groups"] = {}
            for label in group_order(labels):
                chosen = [k for k, lab in zip(keys, labels) if lab == label]
                entry["groups"][label] = paired([base[k] for k in chosen], [run["rows"][k] for k in chosen],
                                                margin=margin)
        comparisons.append(entry)
    if png is not None:
        scatter_plot(names, [[run["rows"][k] for k in keys] for run in runs], labels, comparisons, png,
                     overwrite=overwrite)
    return {"runs": names, "episodes": len(keys), "margin": margin, "group": group, "comparisons": comparisons,
            "warnings": warnings}


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _d0_differs(a: dict, b: dict) -> bool:
    """Whether two rows of one key record start-goal distances that differ (beyond rounding)."""
    try:
        return abs(float(a["d0"]) - float(b["d0"])) > 1e-3
    except (KeyError, TypeError, ValueError):
        return False


def short_names(names) -> list[str]:
    """Each run's folder name where those are distinct, else the paths as given."""
    last = [Path(name).name for name in names]
    return last if len(set(last)) == len(last) else list(names)


def scatter_plot(names, rows, labels, comparisons, out, *, overwrite: bool = False) -> None:
    """One panel per compared run: each episode's SPL under it (y) against the base's (x),
    coloured by group; above the diagonal it is ahead. ``rows``: each run's rows of the paired
    episodes, in one order; ``labels``: their groups, or None."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navkit.drawing import save_png

    panels = len(rows) - 1
    # At most three panels a row: six runs side by side made a picture 27 inches wide.
    ncols = min(panels, 3)
    nrows = -(-panels // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols + 1.5, 4.6 * nrows + 0.4), squeeze=False)
    for ax in axes.flat[panels:]:
        ax.set_visible(False)
    base = 100.0 * np.array([float(row["spl"]) for row in rows[0]])
    groups = group_order(labels) if labels else [None]
    short = short_names(names)
    for ax, run_rows, name, entry in zip(axes.flat, rows[1:], short[1:], comparisons):
        values = 100.0 * np.array([float(row["spl"]) for row in run_rows])
        ax.plot([0, 100], [0, 100], color="0.6", lw=0.8, zorder=1)
        for i, label in enumerate(groups):
            chosen = np.ones(len(base), bool) if label is None else np.array([lab == label for lab in labels])
            ax.scatter(base[chosen], values[chosen], s=14, alpha=0.6, color=f"C{i % 10}", label=label, zorder=2)
        delta = entry["all"]["delta"]["spl"]
        ax.set_title(f"{name}\ndSPL {_signed(delta)}, ahead {entry['all']['ahead']}, "
                     f"behind {entry['all']['behind']}", fontsize=9)
        ax.set_xlim(-2, 102)
        ax.set_ylim(-2, 102)
        ax.set_aspect("equal")
        ax.set_xlabel(f"SPL, {short[0]}", fontsize=9)
        ax.set_ylabel("SPL, this run", fontsize=9)
        ax.grid(color="0.92", lw=0.6)
        if labels:
            ax.legend(fontsize=8, loc="lower right", frameon=False)
    fig.suptitle(f"Episode by episode ({len(base)} episodes): above the diagonal, the run is ahead", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.45 / fig.get_size_inches()[1]), h_pad=2.0)  # room for the title above
    save_png(fig, out, overwrite)


def _signed(entry: dict) -> str:
    return f"{entry['mean']:+.1f} [{entry['ci_low']:+.1f}, {entry['ci_high']:+.1f}]"


def format_comparison(result: dict) -> list[str]:
    """The lines ``navkit compare`` prints: a table per group (all episodes first), each run's
    means and its differences from the base in Success and SPL (all three in the JSON)."""
    margin = 100 * result["margin"]
    lines = [f"{result['episodes']} episodes valid in every run, paired against {result['runs'][0]}:",
             f"differences with 95% bootstrap intervals; ahead / behind: SPL more than "
             f"{_count(int(margin), 'point') if margin == int(margin) else f'{margin:g} points'} above / below"]
    first = result["comparisons"][0]
    sections = [("all episodes", first["all"], "all")]
    sections += [(f"group {label}", figures, label) for label, figures in first.get("groups", {}).items()]
    names = short_names(result["runs"])  # the folders' names where those tell the runs apart
    width = max(len(name) for name in names)
    for title, figures, key in sections:
        base = figures["base"]
        lines += ["", f"{title} ({_count(figures['episodes'], 'episode')})",
                  f"  {'run':{width}s}  Success    SPL  SoftSPL  {'dSuccess':20s}  {'dSPL':20s}  ahead  behind",
                  f"  {names[0]:{width}s}  {base['success']:7.1f}  {base['spl']:5.1f}  "
                  f"{base['softspl']:7.1f}  (base)"]
        for name, entry in zip(names[1:], result["comparisons"]):
            figures = entry["all"] if key == "all" else entry["groups"][key]
            run, delta = figures["run"], figures["delta"]
            lines.append(f"  {name:{width}s}  {run['success']:7.1f}  {run['spl']:5.1f}  "
                         f"{run['softspl']:7.1f}  {_signed(delta['success']):20s}  {_signed(delta['spl']):20s}  "
                         f"{figures['ahead']:5d}  {figures['behind']:6d}")
    return lines
