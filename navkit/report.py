"""The results table of the benchmark (the paper's Table 1) from eval summaries."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit.artifacts import atomic_path, read_json, write_json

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


def _row_name(summary: dict) -> str:
    if summary.get("truth"):  # lsp-truth with some estimates from the model: "LSP, true P_S"
        star = "*" if summary["map"] == "oracle" else ""
        return f"LSP{star}, true {'/'.join(HEAD_NAMES.get(h, h) for h in summary['truth'])}"
    return ROW_NAMES.get((summary["planner"], summary["map"]), summary["planner"])


def table_rows(summaries: list[dict]) -> list[dict]:
    rows = []
    for summary in summaries:
        row = {"planner": summary["planner"], "map": summary["map"], "name": _row_name(summary),
               "episodes": summary["num_valid"], "invalid": summary["num_invalid"]}
        if summary.get("truth"):
            row["truth"] = list(summary["truth"])
        for metric in ("success", "spl", "softspl"):
            entry = summary.get(metric) or {}
            row[metric] = entry.get("mean")
            row[f"{metric}_ci"] = [entry.get("ci_low"), entry.get("ci_high")]
        rows.append(row)
    order = list(ROW_NAMES.values())
    rows.sort(key=lambda r: order.index(r["name"]) if r["name"] in order else len(order))
    return rows


def _cell(value, ci=None):
    if value is None:
        return "-"
    if ci and ci[0] is not None:
        return f"{value:.1f} [{ci[0]:.1f}, {ci[1]:.1f}]"
    return f"{value:.1f}"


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
    lines.append("Values in percent with 95% bootstrap intervals. '*' rows use the oracle map.")
    if model_note:
        lines.append(model_note)
    return "\n".join(lines) + "\n"


def bar_plot(rows: list[dict], out, *, overwrite=False):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = ("success", "spl", "softspl")
    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / max(1, len(rows))
    x = np.arange(len(metrics))
    for i, row in enumerate(rows):
        values = [row[m] or 0.0 for m in metrics]
        low = [max(0.0, (row[m] or 0.0) - (row[f"{m}_ci"][0] or 0.0)) for m in metrics]
        high = [max(0.0, (row[f"{m}_ci"][1] or 0.0) - (row[m] or 0.0)) for m in metrics]
        ax.bar(x + i * width, values, width, yerr=[low, high], capsize=3, label=f"{row['name']} (n={row['episodes']})")
    ax.set_xticks(x + width * (len(rows) - 1) / 2)
    ax.set_xticklabels(["Success", "SPL", "SoftSPL"])
    ax.set_ylabel("percent")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("navkit PointNav benchmark (95% bootstrap intervals)")
    with atomic_path(out, overwrite=overwrite) as tmp:
        fig.savefig(tmp, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)


def write_report(summary_paths, out_dir, *, model=None, overwrite=False) -> list[dict]:
    summaries = [read_json(p) for p in summary_paths]
    rows = table_rows(summaries)
    out_dir = Path(out_dir)
    note = ""
    if model is not None and Path(model).exists():
        from navkit.model import checkpoint_info

        info = checkpoint_info(model)
        samples = (info.get("metrics") or {}).get("train_samples", "?")
        averaged = (f"; each prediction averaged over {info['symmetries']} grid symmetries"
                    if info.get("symmetries", 1) > 1 else "")
        note = f"Model: {model} (trained on {samples} samples for {info.get('epoch')} epochs{averaged})."
    write_json(out_dir / "table1.json", rows, overwrite=overwrite)
    with atomic_path(out_dir / "table1.md", overwrite=overwrite) as tmp:
        tmp.write_text(markdown(rows, model_note=note))
    bar_plot(rows, out_dir / "table1.png", overwrite=overwrite)
    return rows
