"""The report stage: the results table of the benchmark (the paper's Table 1) from eval summaries."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit.artifacts import atomic_path, check_output, describe_input, first_repeated, read_json, write_json
from navkit.errors import counted

#: The paper's Table 1 (Success / SPL / SoftSPL in percent; None where not published).
PAPER_ROWS = [
    {"method": "ANS", "success": 59.3, "spl": 49.6, "softspl": None},
    {"method": "DD-PPO", "success": 89.0, "spl": 80.0, "softspl": None},
    {"method": "Optimistic", "success": 75.9, "spl": 60.1, "softspl": 64.2},
    {"method": "LSP-UNet", "success": 82.0, "spl": 60.5, "softspl": 63.4},
    {"method": "Optimistic*", "success": 87.5, "spl": 70.5, "softspl": 72.7},
    {"method": "LSP-UNet*", "success": 88.2, "spl": 74.7, "softspl": 77.0},
]

ROW_NAMES = {("optimistic", "built"): "Optimistic", ("lsp", "built"): "LSP-UNet",
             ("optimistic", "oracle"): "Optimistic*", ("lsp", "oracle"): "LSP-UNet*",
             ("known", "known"): "Known map (upper bound)",
             ("lsp-truth", "built"): "LSP, true P_S/R_S/R_E", ("lsp-truth", "oracle"): "LSP*, true P_S/R_S/R_E"}


HEAD_NAMES = {"ps": "P_S", "rs": "R_S", "re": "R_E"}

#: The LSP planner's optional bounds, P_S shift and decision interval (eval --max-detour,
#: --fallback-after, --max-re, --ps-bias, --replan-every), by their summary key, and how a row's
#: name says each; :attr:`navkit.stages.eval.EvalConfig.BOUNDS` is these keys.
BOUND_LABELS = {"max_detour": "detour bound {:g}", "fallback_after": "optimistic after {:g}x",
                "max_re": "R_E capped at {:g} m", "ps_bias": "P_S logit {:+g}",
                "replan_every": "a decision every {:g} steps"}


def describe_settings(settings: dict) -> str:
    """Planner settings (some of :data:`BOUND_LABELS`, in the mapping's order) as a phrase,
    ``"P_S logit +3, detour bound 1"``; "" for none."""
    return ", ".join(BOUND_LABELS[key].format(value) for key, value in settings.items())


def tuned_settings(summary: dict) -> str:
    """The settings an lsp run took from its model (``from_model``), as :func:`describe_settings`
    phrases them, or "" for none."""
    return describe_settings({key: summary[key] for key in summary.get("from_model") or ()})


def robustness_suffix(summary: dict) -> str:
    """``", P_S noise SIGMA, detour bound ALPHA, optimistic after Bx, R_E capped at Mm, P_S logit +B,
    estimated once per frontier"`` for the options a run had (eval --ps-noise, --max-detour,
    --fallback-after, --max-re, --ps-bias, --estimate-once), "" for none: the printed summary
    and the table's rows name runs so. The settings an lsp run took from its model (``from_model``:
    ``navkit tune`` chose them, they are part of the model) are not named."""
    suffix = f", P_S noise {summary['ps_noise']:g}" if summary.get("ps_noise") else ""
    tuned = set(summary.get("from_model") or ())
    for key, label in BOUND_LABELS.items():
        if summary.get(key) is not None and key not in tuned:
            suffix += ", " + label.format(summary[key])
    if summary.get("estimate_once"):
        suffix += ", estimated once per frontier"
    return suffix


def _row_name(summary: dict) -> str:
    if summary.get("name"):  # eval --name
        return summary["name"]
    noise = robustness_suffix(summary)
    if summary.get("truth"):  # lsp-truth with some estimates from the model: "LSP, true P_S"
        star = "*" if summary["map"] == "oracle" else ""
        return f"LSP{star}, true {'/'.join(HEAD_NAMES.get(h, h) for h in summary['truth'])}{noise}"
    return ROW_NAMES.get((summary["planner"], summary["map"]), summary["planner"]) + noise


def table_rows(summaries: list[dict], *, in_order: bool = False) -> list[dict]:
    """One row per summary, in the table's order of planners (:func:`in_table_order`;
    ``in_order``: the summaries'). A row whose run took settings from its model is named
    plainly (``LSP-UNet``) when every LSP row in the table took the same ones (the table's note
    names them, :func:`tuned_note`); where rows took different ones, or some none, each name
    says its own."""
    per_row = _tuned_per_row(summaries)
    rows = []
    for summary in summaries:
        name = _row_name(summary)
        if per_row and tuned_settings(summary) and not summary.get("name"):
            name += f", tuned: {tuned_settings(summary)}"
        row = {"planner": summary["planner"], "map": summary["map"], "name": name,
               "episodes": summary["num_valid"], "invalid": summary["num_invalid"]}
        if summary.get("truth"):
            row["truth"] = list(summary["truth"])
        if summary.get("ps_noise"):
            row["ps_noise"] = summary["ps_noise"]
        for option in BOUND_LABELS:
            if summary.get(option) is not None:
                row[option] = summary[option]
        if summary.get("from_model"):
            row["from_model"] = list(summary["from_model"])
        if summary.get("estimate_once"):
            row["estimate_once"] = True
        for key in ("episodes_file", "episodes_sha256"):
            if summary.get(key):
                row[key] = summary[key]
        for metric in ("success", "spl", "softspl"):
            entry = summary.get(metric) or {}
            row[metric] = entry.get("mean")
            row[f"{metric}_ci"] = [entry.get("ci_low"), entry.get("ci_high")]
        rows.append(row)
    return rows if in_order else in_table_order(rows)


def in_table_order(rows: list[dict]) -> list[dict]:
    """``rows`` in the table's order of planners (:data:`ROW_NAMES`), the others after them as given."""
    order = list(ROW_NAMES.values())
    return sorted(rows, key=lambda r: order.index(r["name"]) if r["name"] in order else len(order))


def _cell(value, ci=None):
    if value is None:
        return "-"
    if ci and ci[0] is not None:
        return f"{value:.1f} [{ci[0]:.1f}, {ci[1]:.1f}]"
    return f"{value:.1f}"


#: The line under every table; what follows it in table1.md is the table's note.
LEGEND = "Values in percent with 95% bootstrap intervals. '*' rows use the oracle map."


def markdown(rows: list[dict], *, model_note: str = "") -> str:
    paper = {r["method"]: r for r in PAPER_ROWS}
    lines = ["| Method | Map | Episodes | Success | SPL | SoftSPL | Paper (Success / SPL / SoftSPL) |",
             "|---|---|---:|---|---|---|---|"]
    for row in rows:
        ref = paper.get(row["name"])
        ref_text = " / ".join(_cell(ref[m]) for m in ("success", "spl", "softspl")) if ref else "-"
        lines.append(f"| {row['name']} | {row['map']} | {row['episodes']} | {_cell(row['success'], row['success_ci'])} "
                     f"| {_cell(row['spl'], row['spl_ci'])} | {_cell(row['softspl'], row['softspl_ci'])} | {ref_text} |")
    for name in ("ANS", "DD-PPO"):
        ref = paper[name]
        lines.append(f"| {name} (published) | - | - | - | - | - | {_cell(ref['success'])} / {_cell(ref['spl'])} / - |")
    lines.append("")
    lines.append(LEGEND)
    if model_note:
        lines.append(model_note)
    return "\n".join(lines) + "\n"


def y_range(rows: list[dict], metrics=("success", "spl", "softspl"), *, step=5.0) -> tuple[float, float]:
    """The percent range a plot of ``rows`` needs: from the lowest interval end (or mean) less a
    margin, rounded down to ``step``, to 100 and room for a marker there. Starting at 0 when
    every value lies in the 80s and 90s would flatten the differences the table is about.

    >>> y_range([{"spl": 86.7, "spl_ci": [84.7, 88.6], "success": 100.0, "success_ci": [100.0, 100.0]}])
    (80.0, 101.0)
    >>> y_range([{"spl": 48.3, "spl_ci": [20.2, 70.0], "success": 100.0}])
    (15.0, 102.5)

    A range that reaches 0 gets the same room below it, so that a marker at 0 is not cut in half:

    >>> y_range([{"spl": 0.0, "success": 0.0}])
    (-3.0, 103.0)
    """
    lows = [v for row in rows for m in metrics
            for v in ((row.get(f"{m}_ci") or [None])[0], row.get(m)) if v is not None]
    low = max(0.0, float(np.floor((min(lows) - 1.0) / step) * step)) if lows else 0.0
    # Room above 100 for a marker there: 1 point, or 3 % of the range where it is wider.
    room = max(1.0, round(0.03 * (100.0 - low), 1))
    return (-room if low == 0.0 else low), 100.0 + room


def bar_plot(rows: list[dict], out, *, overwrite=False):
    """Success, SPL and SoftSPL of each row as a point with its 95 % interval. Points, not bars,
    so the axis can start where the values do (:func:`y_range`) without bars that mislead."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MultipleLocator

    from navkit.drawing import save_png

    metrics = ("success", "spl", "softspl")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    width = 0.8 / max(1, len(rows))
    x = np.arange(len(metrics))
    markers = "osD^vP*X"
    for i, row in enumerate(rows):
        xs, values, low, high = [], [], [], []
        for k, metric in enumerate(metrics):
            value = row.get(metric)
            if value is None:
                continue
            ci = row.get(f"{metric}_ci") or [None, None]
            xs.append(x[k] - 0.4 + width * (i + 0.5))
            values.append(value)
            low.append(max(0.0, value - (ci[0] if ci[0] is not None else value)))
            high.append(max(0.0, (ci[1] if ci[1] is not None else value) - value))
        ax.errorbar(xs, values, yerr=[low, high], fmt=markers[i % len(markers)], ms=6, capsize=3, lw=1.2,
                    color=f"C{i % 10}", label=f"{row['name']} (n={row['episodes']})")
    ax.set_xticks(x)
    ax.set_xticklabels(["Success", "SPL", "SoftSPL"], fontsize=10)
    for edge in x[:-1] + 0.5:
        ax.axvline(edge, color="0.85", lw=0.8)
    ax.set_xlim(-0.5, len(metrics) - 0.5)
    low, high = y_range(rows)
    ax.set_ylim(low, high)
    ax.yaxis.set_major_locator(MultipleLocator(5 if high - low <= 40 else 10))
    ax.yaxis.set_minor_locator(MultipleLocator(1 if high - low <= 40 else 5))
    ax.grid(axis="y", which="major", color="0.85", lw=0.8)
    ax.grid(axis="y", which="minor", color="0.94", lw=0.5)
    ax.set_axisbelow(True)
    ax.set_ylabel("percent" + (f" (axis from {low:.0f})" if low > 0 else ""), fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title("navkit PointNav benchmark: mean and 95% bootstrap interval", fontsize=11)
    save_png(fig, out, overwrite)


def _check_model_of_runs(model, own, used, summary_paths) -> None:
    """Refuse ``model`` (of sha256 ``own``, None when it is no file) for the table's note when
    the runs record their models (``used``: :func:`_recorded_input` of each summary) and none
    of them is it: the note would describe a checkpoint that made none of the rows. A table may
    hold rows of several models (the demo's own and the shipped one)."""
    from navkit.errors import NavkitError

    if own is None:
        return
    recorded_by = {}  # sha256 -> (path as recorded, run folder)
    for path, (recorded, sha) in zip(summary_paths, used):
        if sha:
            recorded_by.setdefault(sha, (recorded, _summary_file(path).parent))
    if recorded_by and own not in recorded_by:
        recorded, folder = next(iter(recorded_by.values()))
        raise NavkitError(f"{model} made none of these rows (the run in {folder} used {recorded}); pass the model "
                          "the LSP rows used to {model}, or leave it out", options=["model"])


def _other_models(own, used, names) -> str:
    """The note's sentence on rows (``names``) whose runs record (``used``, as
    :func:`_check_model_of_runs` takes it) another model than the one of sha256 ``own``, e.g.
    " Rows 'LSP-UNet, fine-tuned' and 'LSP-UNet*, fine-tuned' used ft.pt.", or "" when none did."""
    others: dict = {}  # recorded path -> row names
    for (recorded, sha), name in zip(used, names):
        if sha and sha != own:
            others.setdefault(str(recorded), []).append(name)
    return "".join(f" {'Row' if len(rows) == 1 else 'Rows'} {_quoted(rows)} used {recorded}."
                   for recorded, rows in others.items())


def _quoted(names) -> str:
    """Row names as a sentence lists them, each quoted (a name may hold commas): 'A', 'B' and 'C'."""
    quoted = [f"'{name}'" for name in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " and " + quoted[-1]


def run_episodes(path) -> dict:
    """The episodes file the eval run of summary ``path`` was made on, as the run.json beside it
    records it: ``{"episodes_file": path as given to eval, "episodes_sha256": its hash}``, or {}
    for a run that records none."""
    recorded, sha = _recorded_input(path, "episodes")
    return {"episodes_file": str(recorded), "episodes_sha256": str(sha)} if sha else {}


def _recorded_input(path, option) -> tuple:
    """(the path given as ``option``, its sha256) as the run.json beside summary ``path``
    records them, or (None, None) for a run that records none."""
    run_file = _summary_file(path).parent / "run.json"
    run = read_json(run_file) if run_file.is_file() else None
    recorded = (run.get("config") or {}).get(option) if isinstance(run, dict) else None
    for entry in (run.get("inputs") or ()) if recorded else ():
        if isinstance(entry, dict) and entry.get("path") == recorded and entry.get("sha256"):
            return recorded, entry["sha256"]
    return None, None


def mixed_episodes(rows: list[dict]) -> str | None:
    """A warning when the table's rows were run on different episode files (by their hash, where
    the runs record it), naming the rows of each, or on one file but not the same number of its
    episodes (``--limit``); None when they share them. Their figures then
    measure different episodes, and a difference between rows is not the planners' alone."""
    groups: dict[str, list[dict]] = {}
    for row in rows:
        if row.get("episodes_sha256"):
            groups.setdefault(row["episodes_sha256"], []).append(row)
    if len(groups) < 2:
        counts = {row["name"]: int(row.get("episodes") or 0) + int(row.get("invalid") or 0) for row in rows}
        if len(set(counts.values())) > 1:
            listed = ", ".join(f"{name} {count}" for name, count in counts.items())
            return (f"the rows cover different numbers of episodes ({listed}); their figures measure different "
                    "episodes, so run every row on the same ones (the same --episodes and --limit)")
        return None
    parts = [f"{members[0].get('episodes_file', '?')} ({', '.join(r['name'] for r in members)})"
             for members in groups.values()]
    return (f"the rows were run on {len(groups)} different episode files: {'; '.join(parts)}; their figures "
            "measure different episodes, so compare rows run on one file (navkit compare pairs the episodes "
            "two runs share)")


def _summary_file(path) -> Path:
    """A summary.json, or the one in the results folder ``path``."""
    path = Path(path)
    return path / "summary.json" if path.is_dir() else path


def _read_summary(path) -> dict:
    """The eval summary at ``path`` (a summary.json, or a results folder holding one), refused
    with what to pass when it is not one or holds no valid episode."""
    from navkit.errors import NavkitError

    path = Path(path)
    file = _summary_file(path)
    if file.suffix == ".pt":
        raise NavkitError(f"{path} is a model checkpoint; pass it with --model, and the eval runs' folders (or "
                          "their summary.json) as the arguments")
    from navkit.stages.eval import unfinished_run

    stopped = unfinished_run(file.parent)
    if stopped is not None:  # a run stopped before its last episode: its summary is missing or old
        raise NavkitError(f"{file.parent} is an unfinished eval run ({stopped[0]} of {stopped[1]} episodes); rerun "
                          "its navkit eval, which resumes it, then report it")
    if path.is_dir() and not file.exists():
        raise NavkitError(f"{path} holds no summary.json; pass the results folder of a navkit eval run")
    summary = read_json(file)
    if not isinstance(summary, dict) or not {"planner", "map", "num_valid", "spl"} <= set(summary):
        raise NavkitError(f"{file} is not an eval summary; pass the results folder (or its summary.json) of a "
                          "navkit eval run")
    if not summary["num_valid"]:
        raise NavkitError(f"{file} holds no valid episode ({summary.get('num_invalid', 0)} invalid; see its "
                          "'invalid' reasons); fix the episodes or --scenes-dir and rerun that eval first")
    return summary


def _tuned_per_row(summaries: list[dict]) -> bool:
    """Whether the LSP rows took other settings from their models (navkit tune), or some none:
    then each tuned row's name says its own, as one note cannot."""
    distinct = {tuned_settings(s) for s in summaries} - {""}
    untuned = any(s.get("planner") == "lsp" and not tuned_settings(s) for s in summaries)
    return len(distinct) > 1 or bool(distinct and untuned)


def tuned_note(summaries: list[dict]) -> str:
    """The table's sentence on settings the LSP rows took from their model (navkit tune), or "".
    Where the rows differ (:func:`_tuned_per_row`) a tuned row's name says its settings, except
    a row named by ``eval --name``, whose settings the note names instead."""
    distinct = sorted({tuned_settings(s) for s in summaries} - {""})
    if not distinct:
        return ""
    if not _tuned_per_row(summaries):
        return f"LSP rows plan with their model's tuned settings (navkit tune): {distinct[0]}."
    marked = any(tuned_settings(s) and not s.get("name") for s in summaries)
    named: dict = {}  # settings -> the named rows that took them
    for summary in summaries:
        if tuned_settings(summary) and summary.get("name"):
            named.setdefault(tuned_settings(summary), []).append(summary["name"])
    sentences = ["Rows marked 'tuned' plan with their model's tuned settings (navkit tune), named in the row."] \
        if marked else []
    for settings, rows in named.items():
        sentences.append(f"{'Row' if len(rows) == 1 else 'Rows'} {_quoted(rows)} "
                         f"{'plans' if len(rows) == 1 else 'plan'} with {'its' if len(rows) == 1 else 'their'} "
                         f"model's tuned settings (navkit tune): {settings}.")
    return " ".join(sentences)


def write_report(summary_paths, out_dir, *, model=None, overwrite=False, add=False, names=None,
                 replaced=None) -> list[dict]:
    """Write table1.json, table1.md and table1.png to ``out_dir`` from the eval summaries at
    ``summary_paths`` (each a summary.json, or a results folder holding one); return the rows.
    ``model``: the checkpoint the LSP rows used, described in the table's note.

    ``names``: a row name for each summary, in order, instead of the one made from its run.
    ``add``: add the rows to the table already in ``out_dir`` (from an earlier report) instead
    of writing a new one: a row of the same name is replaced where it stands (``replaced``, when
    given, is called with the old row and the new), the others follow the table's rows, and the
    table's note stays unless ``model`` gives a new one."""
    from navkit.errors import BadArgument, NavkitError

    summaries = [_read_summary(p) for p in summary_paths]
    twice = first_repeated(_summary_file(p) for p in summary_paths)
    if twice is not None:
        raise NavkitError(f"{twice.resolve()} is given twice; give each run once")
    if names is not None:
        names = list(names)
        if len(names) != len(summaries):
            raise BadArgument(f"give one name per summary ({len(summaries)} summaries, {len(names)} names)", "names")
        if not all(str(name).strip() for name in names):
            raise BadArgument("a row name must not be empty", "names")
        for summary, name in zip(summaries, names):
            summary["name"] = name
    for summary, path in zip(summaries, summary_paths):
        summary.update(run_episodes(path))
    rows = table_rows(summaries, in_order=True)
    named = [row["name"] for row in rows]
    clash = sorted({name for name in named if named.count(name) > 1})
    if clash:
        runs = [str(_summary_file(p).parent) for p, name in zip(summary_paths, named) if name == clash[0]]
        fix = "give each row its own name (eval --name, or one report --name per run)"
        if names is not None:
            raise BadArgument(f"two runs make rows named {clash[0]!r}, which --add could not tell apart; {fix}", "names")
        listed = f"{', '.join(runs[:-1])} and {runs[-1]}"
        raise NavkitError(f"the runs {listed} would {'both' if len(runs) == 2 else 'all'} make the row {clash[0]!r}, "
                          f"which --add could not tell apart; {fix}")
    rows = in_table_order(rows)
    if model is not None:
        own = describe_input(model).get("sha256") if Path(model).is_file() else None
        used = [_recorded_input(path, "model") for path in summary_paths]  # (path, sha256) a run
        _check_model_of_runs(model, own, used, summary_paths)
    out_dir = Path(out_dir)
    if not add:  # before anything is read further or written (--add rewrites the table it extends)
        for name in ("table1.json", "table1.md", "table1.png"):
            check_output(out_dir / name, overwrite)
    tuned = tuned_note(summaries)
    note = tuned
    if add:
        if not (out_dir / "table1.json").is_file() or not (out_dir / "table1.md").is_file():
            raise NavkitError(f"{out_dir} holds no table to add to (table1.json and table1.md); "
                              "run navkit report without --add first")
        kept = read_json(out_dir / "table1.json")
        new = {row["name"]: row for row in rows}
        if replaced is not None:
            for row in kept:
                if row["name"] in new:
                    replaced(row, new[row["name"]])
        rows = [new.pop(row["name"], row) for row in kept] + [row for row in rows if row["name"] in new]
        lines = (out_dir / "table1.md").read_text().rstrip("\n").splitlines()
        after = [i for i, line in enumerate(lines) if line == LEGEND]
        note = "\n".join(lines[after[-1] + 1:]) if after else ""
        overwrite = True
    if model is not None and Path(model).exists():
        from navkit.model import checkpoint_info

        info = checkpoint_info(model)
        samples = (info.get("metrics") or {}).get("train_samples", "?")
        averaged = (f"; each prediction averaged over {info['symmetries']} grid symmetries"
                    if info.get("symmetries", 1) > 1 else "")
        epochs = counted(info["epoch"], "epoch") if isinstance(info.get("epoch"), int) else f"{info.get('epoch')} epochs"
        init = ((info.get("training") or {}).get("init") or {}).get("path")
        how = f"fine-tuned from {init} on" if init else "trained on"
        note = (f"Model: {model} ({how} {samples} samples for {epochs}{averaged})."
                + _other_models(own, used, named) + (" " + tuned if tuned else ""))
    write_json(out_dir / "table1.json", rows, overwrite=overwrite)
    with atomic_path(out_dir / "table1.md", overwrite=overwrite) as tmp:
        tmp.write_text(markdown(rows, model_note=note))
    bar_plot(rows, out_dir / "table1.png", overwrite=overwrite)
    return rows
