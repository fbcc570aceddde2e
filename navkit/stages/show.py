"""The show stage (``navkit show``): draw a scene, frames, maps (+ frontiers) or a dataset sample as a PNG.

:func:`show` picks the picture by the artifact's kind. The pictures follow the conventions of
:mod:`navkit.drawing`: axes in metres, each panel cropped to what it shows with its legend
under it, the floor-plan palette, and labels placed where they fit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit.artifacts import check_output, open_artifact, read_json
from navkit.drawing import (DISPLAY_COLOURS, DOOR, NAVIGABLE_COLOUR, UNKNOWN_COLOUR, crop, display_colourize,
                            draw_frontiers, draw_robot, figure, floor_figure, frontier_overlay, grid_extent,
                            label_points, label_regions, legend_below, legend_patch, metric_axes,
                            occupancy_handles, occupancy_image, region_metres, save_png, semantic_handles,
                            semantic_legend)
from navkit.errors import NavkitError


# --------------------------------------------------------------------------- scenes


def _room_label(name: str) -> str:
    return str(name).replace("_", " ")


def show_scene(path, out, *, overwrite=False):
    from navkit.scene.io import load_scene

    scene = load_scene(path)
    gt = scene.gt
    grid = gt.grid
    extent = grid_extent(grid)
    inside = gt.occupancy != 0
    fig, axes = floor_figure(*region_metres(grid, inside, margin=0.3), smallest=6.0)
    semantic_ax, nav_ax = axes
    image = display_colourize(gt.semantic)
    image[~inside] = 255
    semantic_ax.imshow(image, extent=extent, interpolation="nearest")
    semantic_ax.set_title(f"{scene.name}: semantic classes, top-down", fontsize=10)
    nav = occupancy_image(gt.occupancy)
    nav[gt.navigable] = NAVIGABLE_COLOUR
    nav[gt.semantic == DOOR] = DISPLAY_COLOURS[DOOR]
    nav_ax.imshow(nav, extent=extent, interpolation="nearest")
    nav_ax.set_title("occupancy, navigable floor and rooms", fontsize=10)
    for ax in axes:
        metric_axes(ax)
        crop(ax, grid, inside, margin=0.3)
    from navkit.scene.stats import layout_section

    # Rooms from the generator's metadata or a floor plan's labels (an MP3D import has none).
    _, layout = layout_section(scene.meta)
    rooms = [room for room in (layout["rooms"] if layout else []) if room.get("bounds")]
    fig.canvas.draw()  # final limits and layout before the labels measure themselves
    label_regions(nav_ax, [(_room_label(room["type"]), room["bounds"]) for room in rooms])
    semantic_legend(semantic_ax, gt.semantic)
    legend_below(nav_ax, occupancy_handles(navigable=True, doors=bool((gt.semantic == DOOR).any())), ncol=3)
    save_png(fig, out, overwrite)


# --------------------------------------------------------------------------- frames


def show_frames(artifact, out, *, index=None, overwrite=False, max_frames=8):
    """Frame ``index``, or ``max_frames`` frames spread over the run when it is None."""
    from navkit.geometry import quat_to_yaw

    n = artifact["depth"].shape[0]
    if n == 0:
        raise NavkitError(f"{artifact.path} holds no frames; render some poses into it (navkit render)")
    if index is None:
        picks = np.unique(np.linspace(0, n - 1, min(n, max_frames)).astype(int))
    elif 0 <= index < n:
        picks = np.array([index])
    else:
        raise NavkitError(f"{artifact.path} has {n} frames; {{index}} must be in 0..{n - 1}", options=["index"])
    poses = np.asarray(artifact.read("pose"))
    depths = [np.asarray(artifact["depth"][i]) for i in picks]
    finite = np.concatenate([d[np.isfinite(d) & (d > 0)] for d in depths]) if depths else np.zeros(0)
    top = float(np.clip(np.ceil(np.percentile(finite, 99)) if finite.size else 10.0, 1.0, 10.0))
    fig, axes = figure(len(picks), 3, size=2.2 if len(picks) > 1 else 3.2)  # one frame at its own size
    fig.subplots_adjust(wspace=0.05, hspace=0.12)
    import matplotlib

    # Depth 0 is no return (nothing within the range): white, not the colour of 0 m, which a
    # corridor's far end beyond 10 m would otherwise read as.
    depth_colours = matplotlib.colormaps["viridis"].with_extremes(bad="white")
    semantic_frames = []
    for j, i in enumerate(picks):
        axes[0, j].imshow(np.asarray(artifact["rgb"][i]))
        x, z = poses[i, 0], poses[i, 2]
        yaw = round(float(np.degrees(quat_to_yaw(poses[i, 3:7])))) + 0  # + 0: no "-0"
        axes[0, j].set_title(f"frame {i}\nx {x:.1f}, z {z:.1f} m, yaw {yaw}°", fontsize=8)
        no_return = ~(np.isfinite(depths[j]) & (depths[j] > 0))
        depth_image = axes[1, j].imshow(np.ma.masked_array(depths[j], no_return), cmap=depth_colours, vmin=0,
                                        vmax=top)
        semantic = np.asarray(artifact["semantic"][i])
        semantic_frames.append(semantic)
        axes[2, j].imshow(display_colourize(semantic), interpolation="nearest")
    intrinsics = artifact.attrs.get("intrinsics") or {}
    view = (f"rgb ({intrinsics['width']} x {intrinsics['height']} px, {intrinsics['hfov_deg']:.0f}° hfov)"
            if {"width", "height", "hfov_deg"} <= set(intrinsics) else "rgb")
    for row, name in enumerate((view, "depth", "semantic")):
        axes[row, 0].set_ylabel(name, fontsize=8)
    last = axes[1, -1].get_position()
    inches = fig.get_size_inches()[0]
    colour_axes = fig.add_axes([last.x1 + 0.08 / inches, last.y0, 0.12 / inches, last.height])  # in inches
    # The scale stops at the 99th percentile; an arrow on the bar says that farther returns exist.
    bar = fig.colorbar(depth_image, cax=colour_axes, extend="max" if finite.size and finite.max() > top else "neither")
    bar.set_label("depth (m)", fontsize=8, labelpad=8)
    from navkit.geometry import MAX_DEPTH

    bar.ax.set_title(f"white: no\nreturn within\n{MAX_DEPTH:g} m", fontsize=7, loc="left")
    bar.ax.tick_params(labelsize=7)
    handles = semantic_handles(*semantic_frames)
    if handles:
        axes[2, -1].legend(handles=handles, loc="center left", bbox_to_anchor=(1.05, 0.5), fontsize=7,
                           frameon=False, ncol=1 + len(handles) // 9, handlelength=1.0)
    save_png(fig, out, overwrite)


# --------------------------------------------------------------------------- maps and frontiers


def planner_min_frontier_size() -> int:
    """The smallest frontier (cells) the LSP planner considers; smaller ones are not drawn."""
    import inspect

    from navkit.planners import LSPPlanner

    return int(inspect.signature(LSPPlanner).parameters["min_frontier_size"].default)


def show_maps(artifact, out, *, frontiers_path=None, step=-1, overwrite=False):
    from matplotlib.lines import Line2D

    from navkit.geometry import quat_to_yaw
    from navkit.stages.map import load_map

    state, attrs = load_map(artifact.path, step=step)
    grid = state.grid
    poses = np.asarray(artifact.read("pose"))
    poses = poses[:step % len(poses) + 1]  # the frames mapped by this step (load_map checked it)
    robot = (float(poses[-1, 0]), float(poses[-1, 2]))
    # (subgoals lie on observed cells, so the robot and those cells bound what the panels show)
    fig, axes = floor_figure(*region_metres(grid, state.observed, points=[robot]))
    occupancy_ax, semantic_ax = axes
    extent = grid_extent(grid)
    occupancy_ax.imshow(occupancy_image(state.occupancy), extent=extent, interpolation="nearest")
    sem = display_colourize(state.semantic)
    sem[~state.observed] = UNKNOWN_COLOUR
    semantic_ax.imshow(sem, extent=extent, interpolation="nearest")
    semantic_ax.set_title("semantic classes (grey unknown)", fontsize=10)
    yaw = quat_to_yaw(poses[-1, 3:7])
    handles = occupancy_handles()
    moved = len(poses) > 1 and np.ptp(poses[:, [0, 2]], axis=0).max() > 0.05
    for ax in axes:
        if moved:
            ax.plot(poses[:, 0], poses[:, 2], "-", color="tab:orange", lw=1.5, zorder=3)
    if moved:
        handles.append(Line2D([], [], color="tab:orange", lw=1.5, label="path"))
    title = f"occupancy after {len(poses)} frame{'s' if len(poses) > 1 else ''}"
    points = [robot]
    if frontiers_path is not None:
        with open_artifact(frontiers_path, "frontiers") as fr:
            ids = fr.read("frontier_id")
            sizes = fr.read("size")
            reachable = fr.read("reachable").astype(bool)
            id_map = fr.read("id_map")
            subgoals = fr.read("subgoal_xz")
            robot = tuple(fr.attrs.get("robot_xz") or robot)
        if id_map.shape != grid.shape:
            raise NavkitError(f"{frontiers_path} was found on a map of {id_map.shape[0]} x {id_map.shape[1]} cells, "
                              f"{artifact.path} is {grid.rows} x {grid.cols}; pass the frontiers of this map "
                              f"(navkit frontiers {artifact.path} -o FRONTIERS)")
        # Frontiers of another map of this size, or of another step of this one, hold cells
        # that are no frontier here (free cells next to unknown ones): drawn, they would cross
        # free or unknown space.
        from navkit.frontiers import frontier_mask

        cells = id_map > 0
        stray = int(np.count_nonzero(cells & ~frontier_mask(state.occupancy)))
        if stray:
            at_step, step_option = ("", "") if step == -1 else (f" at step {step}", f" --step {step}")
            raise NavkitError(f"{frontiers_path} was not found on this map: {stray} of its {int(cells.sum())} cells "
                              f"are no frontier of {artifact.path}{at_step}; pass the frontiers of this map and step "
                              f"(navkit frontiers {artifact.path}{step_option} -o FRONTIERS)")
        min_size = planner_min_frontier_size()
        shown = sizes >= min_size
        id_map = np.where(np.isin(id_map, ids[shown]), id_map, 0)
        draw_frontiers(occupancy_ax, id_map, grid, reachable_ids=ids[shown & reachable])
        occupancy_ax.scatter(subgoals[shown, 0], subgoals[shown, 1], marker="X", c="tab:red", s=45,
                             edgecolors="white", linewidths=0.6, zorder=4)
        handles += [legend_patch((31, 119, 180), f"frontier, reachable ({int((shown & reachable).sum())})"),
                    legend_patch((148, 103, 189), f"frontier, unreachable ({int((shown & ~reachable).sum())})"),
                    Line2D([], [], marker="X", color="tab:red", mec="white", ls="", ms=8, label="subgoal")]
        title = (f"occupancy and frontiers of {min_size}+ cells (as the planners\nuse them"
                 + (f"; {int((~shown).sum())} smaller not drawn)" if (~shown).any() else ")"))
        points += [tuple(p) for p in subgoals[shown]]
    handles.append(draw_robot(occupancy_ax, *robot, yaw=yaw))
    draw_robot(semantic_ax, *robot, yaw=yaw)
    occupancy_ax.set_title(title, fontsize=10)
    for ax in axes:
        metric_axes(ax)
        crop(ax, grid, state.observed, points=points)
    legend_below(occupancy_ax, handles, ncol=3)
    semantic_legend(semantic_ax, np.where(state.observed, state.semantic, 0),
                    unlabelled=state.observed & (state.semantic == 0))
    save_png(fig, out, overwrite)


# --------------------------------------------------------------------------- dataset samples


#: The least depth / width (or width / depth) of a sample's panels, so that labels fit beside a corridor.
SAMPLE_MIN_ASPECT = 0.4


def show_dataset(artifact, out, *, index=None, overwrite=False):
    from matplotlib.lines import Line2D
    from scipy import ndimage

    from navkit.dataset import DatasetReader
    from navkit.grid import GridSpec

    reader = DatasetReader(artifact)
    n = len(reader)
    if n == 0:
        raise NavkitError(f"{artifact.path} holds no samples; label some trials into it (navkit label)")
    index = 0 if index is None else index
    if not 0 <= index < n:
        raise NavkitError(f"{artifact.path} has {n} samples; {{index}} must be in 0..{n - 1}",
                          options=["index"])
    grid = GridSpec.from_attrs(artifact.attrs["grid"])
    sample = reader.sample(index)
    occupancy, semantic = sample["occupancy"], sample["semantic"]
    ps, rs, re, mask = sample["label_ps"], sample["label_rs"], sample["label_re"], sample["mask_ps"]
    robot = np.asarray(artifact["robot"][index])
    goal = np.asarray(artifact["goal"][index])
    ends = [(robot[0], robot[2]), (goal[0], goal[2])]
    # (widened to at least 0.4 as deep as wide: a corridor's strip leaves its labels no room)
    fig, axes = floor_figure(*region_metres(grid, occupancy != 0, points=ends, min_aspect=SAMPLE_MIN_ASPECT),
                             smallest=7.0)
    occupancy_ax, semantic_ax = axes
    extent = grid_extent(grid)
    occupancy_ax.imshow(occupancy_image(occupancy), extent=extent, interpolation="nearest")
    labels, count = ndimage.label(mask, structure=np.ones((3, 3)))
    colours = {k: ("tab:red" if ps[labels == k].mean() > 0.5 else "tab:blue") for k in range(1, count + 1)}
    occupancy_ax.imshow(frontier_overlay(labels, colours), extent=extent, interpolation="nearest", zorder=2)
    occupancy_ax.set_title(f"sample {index}: frontier labels", fontsize=10)
    sem = display_colourize(semantic)
    sem[occupancy == 0] = UNKNOWN_COLOUR
    semantic_ax.imshow(sem, extent=extent, interpolation="nearest")
    semantic_ax.set_title("semantic classes (grey unknown)", fontsize=10)
    markers = []
    for ax in axes:
        markers.append(ax.plot(goal[0], goal[2], "*", color="gold", mec="black", ms=14, zorder=7)[0])
        markers.append(draw_robot(ax, robot[0], robot[2]))
        metric_axes(ax)
        crop(ax, grid, occupancy != 0, points=ends, min_aspect=SAMPLE_MIN_ASPECT)
    fig.canvas.draw()
    texts = []
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    boxes = ndimage.find_objects(labels)  # each frontier's cells looked up in its own box, not the whole map
    for k in sorted(range(1, count + 1), key=lambda k: -int(sizes[k])):  # the largest first
        rr, cc = np.nonzero(labels[boxes[k - 1]] == k)
        r0, c0 = rr[len(rr) // 2] + boxes[k - 1][0].start, cc[len(cc) // 2] + boxes[k - 1][1].start
        text = f"R_S {rs[r0, c0]:.1f} m" if ps[r0, c0] > 0.5 else f"R_E {re[r0, c0]:.1f} m"
        texts.append((text, *grid.cell_centre(r0, c0)))
    # A label that finds no clear spot is left out (its frontier's colour still says P_S), so
    # that those written can be read; the title counts the ones left out.
    renderer = fig.canvas.get_renderer()
    taken = [marker.get_window_extent(renderer) for marker in markers[:2]]  # no label on the goal or robot
    written = len(label_points(occupancy_ax, texts, size=8, skip_crowded=True, taken=taken)) - len(taken)
    if written < len(texts):
        occupancy_ax.set_title(f"sample {index}: frontier labels ({len(texts) - written} of {len(texts)} "
                               "not written: no room)", fontsize=10)
    handles = occupancy_handles() + [
        legend_patch((214, 39, 40), "frontier, P_S = 1 (label R_S)"),
        legend_patch((31, 119, 180), "frontier, P_S = 0 (label R_E)"),
        Line2D([], [], marker="o", color="tab:green", mec="black", ls="", ms=8, label="robot"),
        Line2D([], [], marker="*", color="gold", mec="black", ls="", ms=12, label="goal")]
    legend_below(occupancy_ax, handles, ncol=2)
    semantic_legend(semantic_ax, np.where(occupancy != 0, semantic, 0), unlabelled=(occupancy != 0) & (semantic == 0))
    save_png(fig, out, overwrite)


def show(path, out, *, index=None, frontiers=None, step=-1, overwrite=False):
    """Draw the artifact at ``path`` into the PNG ``out`` according to its kind.

    ``index`` picks a dataset sample (default 0) or one frame (default: frames spread over the
    run); it is refused for the kinds it does not apply to, rather than ignored.
    """
    path = Path(path)
    check_output(out, overwrite, suffixes=(".png",), what="a picture")  # before drawing it
    if path.is_dir() and (path / "scene.json").exists():
        _refuse_index(index, "a scene")
        _refuse_step(step, "a scene")
        _refuse_frontiers(frontiers, "a scene")
        return show_scene(path, out, overwrite=overwrite)
    other = _drawn_elsewhere(path)
    if other:
        raise NavkitError(f"navkit show draws scenes, frames, maps and datasets; {path} is {other}")
    with open_artifact(path) as artifact:
        kind = artifact.kind
        if kind in ("frames", "dataset"):
            what = "a frames artifact" if kind == "frames" else "a dataset"
            _refuse_frontiers(frontiers, what)
            _refuse_step(step, what)
        if kind == "frames":
            return show_frames(artifact, out, index=index, overwrite=overwrite)
        if kind == "maps":
            _refuse_index(index, "a maps artifact, whose step {step} picks", ("step",))
            return show_maps(artifact, out, frontiers_path=frontiers, step=step, overwrite=overwrite)
        if kind == "dataset":
            return show_dataset(artifact, out, index=index, overwrite=overwrite)
    if kind == "frontiers":
        raise NavkitError(f"{path} holds frontiers, drawn on their map: navkit show MAPS --frontiers {path} -o "
                          f"{out}")
    if kind == "scene_maps":
        raise NavkitError(f"{path} is a scene's ground-truth maps, drawn with the scene: navkit show {path.parent} "
                          f"-o {out}")
    raise NavkitError(f"navkit show draws scenes, frames, maps and datasets; {path} is a {kind!r} artifact")


def _refuse_frontiers(frontiers, what):
    if frontiers is not None:
        raise NavkitError(f"{{frontiers}} are drawn on the maps they were found on, and the path is {what}: drop "
                          "{frontiers}, or show the maps (navkit show MAPS --frontiers FRONTIERS)", options=["frontiers"])


def _refuse_step(step, what):
    if step != -1:
        raise NavkitError(f"{{step}} picks a step of a maps artifact, and the path is {what}: drop {{step}} (a frame "
                          "or a sample is picked with {index})", options=["step", "index"])


def _refuse_index(index, what, options=()):
    if index is not None:
        raise NavkitError(f"{{index}} picks a dataset sample or a frame, and the path is {what}: drop {{index}}",
                          options=["index", *options])


def _drawn_elsewhere(path: Path) -> str | None:
    """What ``path`` is, and which command draws or describes it, when it is a navkit output
    that is not an artifact ``show`` draws: an eval results folder, a model, a plan."""
    if path.is_dir() and (path / "run.json").is_file() and not (path / "summary.json").is_file():
        return (f"an unfinished eval run (rerun the navkit eval that wrote it to finish it; navkit inspect {path} "
                "says how far it got)")
    if path.is_dir() and ((path / "run.json").is_file() or (path / "summary.json").is_file()):
        return (f"an eval results folder (navkit report {path} -o DIR draws its table and plot; navkit inspect "
                f"{path} prints its summary)")
    if path.is_file() and path.suffix == ".pt":
        return f"a model checkpoint (navkit inspect {path} describes it)"
    from navkit.scene.io import is_scene_folder

    if path.is_dir() and is_scene_folder(path):
        return f"a folder of scenes (navkit show {path}/SCENE draws one; navkit scene stats {path} compares them)"
    if path.is_file() and path.name.endswith((".json", ".json.gz")):
        try:
            data = read_json(path)
        except NavkitError:
            data = None
        if isinstance(data, dict) and "episodes" in data:
            return (f"an episodes file (navkit inspect {path} describes it; navkit eval draws each episode it runs "
                    "in RUN/episodes/)")
        if isinstance(data, dict) and {"planner", "spl"} <= set(data):
            return (f"an eval summary (navkit report {path.parent} -o DIR draws its table and plot; navkit eval "
                    f"drew each episode in {path.parent / 'episodes'}/)")
        return f"a JSON file (navkit inspect {path} prints it; a plan is drawn by navkit plan --png)"
    return None
