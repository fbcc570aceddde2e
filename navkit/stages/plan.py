"""The plan stage: one LSP decision on a saved map, written as JSON (and drawn as PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit.artifacts import check_output, write_json
from navkit.errors import BadArgument, NavkitError


def goal_on_map(state, goal_xz, *, argument="goal") -> None:
    """Refuse a goal off the map's grid. The grid is the scene's (the whole building and a margin)
    or, without a scene, every pose plus the sensor range: a goal off it lies where the map, and
    the network's goal channels, cannot hold it, so no plan on this map can mean anything.
    The error names the parameter ``argument`` as its field."""
    grid = state.grid
    x0, z0 = grid.origin_x, grid.origin_z
    x1, z1 = x0 + grid.cols * grid.resolution, z0 + grid.rows * grid.resolution
    gx, gz = goal_xz
    beyond = float(np.hypot(max(x0 - gx, 0.0, gx - x1), max(z0 - gz, 0.0, gz - z1)))
    if beyond > 0:
        how_far = f"{beyond:.1f} m beyond its edge" if beyond >= 0.05 else "at or just beyond its far edge"
        raise NavkitError(f"{{{argument}}} {gx:.2f},{gz:.2f} is off the map, {how_far} (the map "
                          f"covers x {x0:.2f} to {x1:.2f}, z {z0:.2f} to {z1:.2f} m); give a goal on the map",
                          options=[argument])


def plan_on_maps(maps, *, goal, robot=None, model=None, step=-1, output=None, png=None, overwrite=False) -> dict:
    """One LSP decision at step ``step`` of the maps artifact ``maps``: the robot at ``robot``
    (x, z; default the artifact's last pose) heading for ``goal`` (x, z), with the model
    checkpoint ``model`` (default: the model shipped with navkit) and the planner settings it
    carries (``navkit tune``; all but the travel budget, which spans an episode). Writes the plan as JSON to
    ``output`` and draws it to ``png``, at least one of which is needed; returns the plan."""
    from navkit.model import load_checkpoint, shipped_model_path
    from navkit.planners import LSPPlanner, PlanningContext
    from navkit.stages.map import load_map, robot_cell_on_map

    if output is None and png is None:
        raise BadArgument("give {output} plan.json and/or {png} plan.png", "output", options=["output", "png"])
    if model is None:
        model = shipped_model_path()
    _check_outputs(maps, model, output, png, overwrite)
    state, attrs = load_map(maps, step=step)
    if robot is None:
        if attrs.get("last_pose") is None:
            raise NavkitError(f"{maps} has no robot pose; pass {{robot}} x,z", options=["robot"])
        robot = (attrs["last_pose"][0], attrs["last_pose"][2])
    robot_cell_on_map(state, robot)
    goal_on_map(state, goal)
    network, _ = load_checkpoint(model)
    # The model's tuned settings that bear on one decision (a travel budget and a decision
    # interval span an episode).
    settings = {key: value for key, value in network.planner_settings.items()
                if key not in ("fallback_after", "replan_every")}
    planner = LSPPlanner(network, **settings)
    planner.reset(agent=state.agent)  # inflate by the map's robot, as eval does by the scene's
    position = np.array([robot[0], attrs.get("floor_y", 0.0), robot[1]])
    context = PlanningContext(state.occupancy, state.semantic, state.grid, position, 0.0, tuple(goal))
    result = planner.estimate(context, report=True)
    plan = {"kind": "plan", "maps": str(maps), "step": int(step), "model": str(model), "robot_xz": list(robot),
            "goal_xz": list(goal), "mode": result["mode"], "settings": settings, "frontiers": []}
    if result["mode"] == "goal":
        plan["summary"] = f"goal reachable through known space ({result['goal_distance']:.2f} m): go to the goal"
    elif result["mode"] in ("none", "nan"):
        plan["summary"] = ("no reachable frontier: fall back to the optimistic planner" if result["mode"] == "none"
                           else "the model predicted NaN: fall back to the optimistic planner")
    else:
        for i, f in enumerate(result["frontiers"]):
            x, z = state.grid.cell_centre(*f.subgoal_cell)
            plan["frontiers"].append({"id": int(f.id), "size": int(f.size), "subgoal_xz": [float(x), float(z)],
                                      "ps": float(result["ps"][i]), "rs": float(result["rs"][i]),
                                      "re": float(result["re"][i]), "distance": float(result["robot_to"][i]),
                                      "q": None if np.isnan(result["q"][i]) else float(result["q"][i]),
                                      "considered": i in result["kept"]})
        ordering = [int(result["frontiers"][i].id) for i in result["ordering"]]
        cell, through_unknown = planner.target_cell(result)
        x, z = state.grid.cell_centre(*cell)
        plan.update(chosen=ordering[0], ordering=ordering, expected_cost=result["cost"],
                    target_xz=[float(x), float(z)], target_through_unknown=through_unknown,
                    truncated=result["truncated"],
                    # Known-space distances between frontiers (rows/columns in "frontiers" order, metres).
                    frontier_distances=np.round(result["between"], 4).tolist())
        note = f" (kept {len(result['kept'])} of {len(result['frontiers'])} frontiers)" if result["truncated"] else ""
        plan["summary"] = (f"{len(result['frontiers'])} frontiers; chosen frontier {ordering[0]}, expected cost "
                           f"{result['cost']:.2f} m{note}")
    if output is not None:
        write_json(output, plan, overwrite=overwrite)
    if png is not None:
        draw_plan(state, plan, png, overwrite=overwrite)
    return plan


def _check_outputs(maps, model, output, png, overwrite) -> None:
    """Both outputs checked before either is written: their names, that neither exists (unless
    ``overwrite``), that they are two files, and that neither is an input."""
    def same(a, b):
        return Path(a).resolve() == Path(b).resolve()

    if output is not None and png is not None and same(output, png):
        raise BadArgument(f"names the same file as {{png}} ({output}); give the plan and its picture two names",
                          "output", options=["png"])
    for name, path in (("output", output), ("png", png)):
        if path is None:
            continue
        for what, given in (("the maps", maps), ("the model", model)):
            if same(path, given):
                raise BadArgument(f"is {what} the plan reads ({path}); write the plan elsewhere", name)
    if output is not None:
        check_output(output, overwrite, suffixes=(".json", ".json.gz"), what="a plan")
    if png is not None:
        check_output(png, overwrite, suffixes=(".png",), what="a picture")


#: The least depth / width (or width / depth) of the plan's map, so that the subgoals' numbers
#: fit beside a corridor's strip.
PLAN_MIN_ASPECT = 0.4


def draw_plan(state, plan, out, *, overwrite=False):
    """The decision on the map (subgoals numbered and coloured by P_S, the chosen one ringed)
    beside a table of every frontier's estimates and expected cost Q."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from navkit.drawing import (PIXELS_PER_METRE, crop, draw_robot, grid_extent, label_points, legend_below,
                                metric_axes, occupancy_handles, occupancy_image, panel_inches, region_metres,
                                save_png)

    frontiers = sorted(plan["frontiers"], key=lambda f: f["id"])
    points = [tuple(plan["robot_xz"]), tuple(plan["goal_xz"])] + [tuple(f["subgoal_xz"]) for f in frontiers]
    # The map at about 1.5 PIXELS_PER_METRE (7 to 16 inches wide: its subgoals are numbered), the
    # table as tall as its rows need: a fixed 12 x 6 inches drew a large floor's map small beside
    # a table of 50 rows.
    map_width, map_height = panel_inches(*region_metres(state.grid, state.observed, points=points,
                                                        min_aspect=PLAN_MIN_ASPECT),
                                         pixels_per_metre=1.5 * PIXELS_PER_METRE, smallest=7.0, narrowest=4.0)
    height = max(map_height + 1.5, 0.26 * (len(frontiers) + 1) + 1.5, 5.0)
    fig, (ax, table_ax) = plt.subplots(1, 2, figsize=(map_width + 5.5, height),
                                       gridspec_kw={"width_ratios": [map_width, 5.5]})
    ax.imshow(occupancy_image(state.occupancy), extent=grid_extent(state.grid), interpolation="nearest")
    colormap = matplotlib.colormaps["coolwarm"]
    if frontiers:
        xz = np.array([f["subgoal_xz"] for f in frontiers])
        dots = ax.scatter(xz[:, 0], xz[:, 1], c=[f["ps"] for f in frontiers], cmap=colormap, vmin=0, vmax=1, s=70,
                          edgecolors="black", linewidths=0.6, zorder=4)
        # (no taller than the map, in a panel as tall as the table)
        bar = fig.colorbar(dots, ax=ax, fraction=0.04, pad=0.02, shrink=min(1.0, (map_height + 0.5) / height))
        bar.set_label("P_S of the frontier's subgoal", fontsize=8)
        bar.ax.tick_params(labelsize=7)
    chosen = next((f for f in frontiers if f["id"] == plan.get("chosen")), None)
    markers = []  # the labels keep off these
    if chosen is not None:
        markers.append(ax.scatter(*chosen["subgoal_xz"], s=260, facecolors="none", edgecolors="black", linewidths=2,
                                  zorder=7))
    if plan.get("target_xz") is not None:
        markers.append(ax.plot(*plan["target_xz"], "x", color="black", ms=9, mew=2, zorder=7)[0])
    markers.append(draw_robot(ax, *plan["robot_xz"]))
    markers.append(ax.plot(*plan["goal_xz"], "*", color="gold", mec="black", ms=16, zorder=7)[0])
    metric_axes(ax)
    crop(ax, state.grid, state.observed, points=points, min_aspect=PLAN_MIN_ASPECT)
    ax.set_title("one LSP decision", fontsize=10)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    taken = [marker.get_window_extent(renderer) for marker in markers]  # labels beside the markers, not on them
    label_points(ax, [(f"#{f['id']}", *f["subgoal_xz"]) for f in frontiers], size=9, taken=taken)
    handles = occupancy_handles() + [
        Line2D([], [], marker="o", color="tab:green", mec="black", ls="", ms=8, label="robot"),
        Line2D([], [], marker="*", color="gold", mec="black", ls="", ms=12, label="goal"),
        Line2D([], [], marker="o", color="white", mec="black", mew=2, ls="", ms=12, label="chosen frontier"),
        Line2D([], [], marker="x", color="black", mew=2, ls="", ms=8, label="heads for")]
    legend_below(ax, handles, ncol=4)
    table_ax.axis("off")
    table_ax.set_title(plan["summary"], fontsize=10, wrap=True)
    if frontiers:
        def metres(value):
            return "-" if value is None else f"{value:.1f}"

        rows = [[f"#{f['id']}", str(f["size"]), f"{f['ps']:.2f}", metres(f["rs"]), metres(f["re"]),
                 metres(f["distance"]), metres(f["q"])] for f in frontiers]
        table = table_ax.table(cellText=rows, colLabels=["frontier", "cells", "P_S", "R_S (m)", "R_E (m)",
                                                         "robot to (m)", "Q (m)"],
                               loc="upper center", cellLoc="center")
        table.auto_set_font_size(False)
        table.set_fontsize(9)
        table.auto_set_column_width(list(range(7)))
        table.scale(1.0, 1.35)
        for row, f in enumerate(frontiers, start=1):
            for col in range(7):
                cell = table[row, col]
                if f["id"] == plan.get("chosen"):
                    cell.set_text_props(fontweight="bold")
                    cell.set_facecolor("#fff3c4")
                elif not f["considered"]:
                    cell.get_text().set_color("0.55")
        notes = ["Q: expected cost of going first to the frontier (m); bold: chosen."]
        if any(not f["considered"] for f in frontiers):
            notes.append("Grey: not among the frontiers the search kept.")
        fig.canvas.draw()
        below = table_ax.transAxes.inverted().transform(table.get_window_extent(fig.canvas.get_renderer()))[0, 1]
        table_ax.text(0.5, below - 0.03, "\n".join(notes), transform=table_ax.transAxes, ha="center", va="top",
                      fontsize=8)
    save_png(fig, out, overwrite)
