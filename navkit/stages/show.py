"""Pictures of artifacts (``navkit show``): scenes, frames, maps (+ frontiers), dataset samples.

Every top-down panel has axes in metres (world x to the right, z down the page, as the grid
stores it) and is cropped to what it shows; each panel's legend sits under that panel. The
semantic palette is mpcat40's (:data:`navkit.semantics.COLOURS`) except three classes, so a
top-down picture reads like a floor plan: walls dark, floor light and doors gold
(:data:`DISPLAY_COLOURS`); navigable floor is light blue, apart from every class colour a map
shows. Labels (room names, frontier values) are placed where they fit, turned or smaller
rather than on top of each other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit import semantics
from navkit.artifacts import atomic_path, check_output, open_artifact
from navkit.errors import NavkitError

#: Occupancy cells: unknown, occupied, free.
OCCUPANCY_COLOURS = np.array([[200, 200, 200], [40, 40, 40], [255, 255, 255]], np.uint8)
OCCUPANCY_NAMES = ("unknown", "occupied", "free")
NAVIGABLE_COLOUR = np.array([140, 190, 235], np.uint8)
UNKNOWN_COLOUR = OCCUPANCY_COLOURS[0]
WALL, FLOOR, DOOR = (semantics.NAMES.index(name) for name in ("wall", "floor", "door"))
#: The palette of semantic pictures: mpcat40's, with walls dark, floor light and doors gold.
DISPLAY_COLOURS = semantics.COLOURS.copy()
DISPLAY_COLOURS[WALL] = (70, 70, 70)
DISPLAY_COLOURS[FLOOR] = (238, 234, 222)
DISPLAY_COLOURS[DOOR] = (255, 200, 0)
FRONTIER_COLOURS = {"reachable": "tab:blue", "unreachable": "tab:purple"}
LABEL_SIZES = (9, 8, 7)  # points; nothing smaller is drawn


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure(ncols, nrows=1, size=4.0, *, ticks=False, height=None):
    plt = _pyplot()
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, (height or size) * nrows), squeeze=False)
    if not ticks:
        for ax in axes.flat:
            ax.set_xticks([])
            ax.set_yticks([])
    return fig, axes


def _save(fig, out, overwrite):
    plt = _pyplot()
    with atomic_path(out, overwrite=overwrite) as tmp:
        fig.savefig(tmp, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)


def grid_extent(grid):
    """imshow extent so axes read world x (right) and z (down the page)."""
    return (grid.origin_x, grid.origin_x + grid.cols * grid.resolution,
            grid.origin_z + grid.rows * grid.resolution, grid.origin_z)


def metric_axes(ax):
    """Axes in metres on a top-down panel drawn with :func:`grid_extent`."""
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("z (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_aspect("equal")


def crop(ax, grid, mask, *, points=(), margin=1.0):
    """Limit a top-down panel to the cells of ``mask`` (and ``points``, x-z pairs) plus ``margin`` metres."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0 and not len(points):
        return
    xs, zs = list(grid.cell_centre(rows, cols)) if rows.size else ([], [])
    xs = np.concatenate([np.asarray(xs, float), [p[0] for p in points]])
    zs = np.concatenate([np.asarray(zs, float), [p[1] for p in points]])
    lo_x, hi_x = grid_extent(grid)[:2]
    hi_z, lo_z = grid_extent(grid)[2:]
    ax.set_xlim(max(lo_x, xs.min() - margin), min(hi_x, xs.max() + margin))
    ax.set_ylim(min(hi_z, zs.max() + margin), max(lo_z, zs.min() - margin))  # z grows down the page


def legend_below(ax, handles, *, ncol=3, title=None):
    """The panel's legend, under its x axis label."""
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=ncol, fontsize=8,
                  frameon=False, title=title, title_fontsize=8, handlelength=1.2, columnspacing=1.0)


def _patch(colour, label):
    from matplotlib.patches import Patch

    colour = np.asarray(colour, float)
    return Patch(facecolor=colour / 255.0 if colour.max() > 1 else colour, edgecolor="0.5", linewidth=0.5,
                 label=label)


def display_colourize(semantic: np.ndarray) -> np.ndarray:
    """RGB of a semantic map in :data:`DISPLAY_COLOURS`."""
    return DISPLAY_COLOURS[np.minimum(semantic, semantics.NUM_CLASSES - 1)]


def semantic_handles(*semantic: np.ndarray, max_entries=24) -> list:
    """Legend patches of the classes present (void left out), in class order."""
    present = sorted(set().union(*(np.unique(s).tolist() for s in semantic)) - {0})[:max_entries]
    return [_patch(DISPLAY_COLOURS[i], semantics.NAMES[i].replace("_", " ")) for i in present]


def semantic_legend(ax, semantic: np.ndarray, *, max_entries=24, unlabelled=None):
    """The semantic classes of ``semantic`` as a legend under ``ax`` (the panel that shows them);
    ``unlabelled`` (a mask) adds an entry for seen cells without a class, where it holds any."""
    handles = semantic_handles(semantic, max_entries=max_entries)
    if unlabelled is not None and np.any(unlabelled):
        handles.append(_patch(DISPLAY_COLOURS[0], "seen, no class"))
    legend_below(ax, handles, ncol=4)


def occupancy_image(occupancy):
    return OCCUPANCY_COLOURS[np.clip(occupancy, 0, 2)]


def occupancy_handles(*, navigable=False, doors=False):
    """Legend patches of an occupancy panel (with ``navigable``: of a scene's ground truth)."""
    if not navigable:
        return [_patch(OCCUPANCY_COLOURS[2], "free"), _patch(OCCUPANCY_COLOURS[1], "occupied"),
                _patch(OCCUPANCY_COLOURS[0], "unknown")]
    return ([_patch(NAVIGABLE_COLOUR, "navigable"), _patch(OCCUPANCY_COLOURS[2], "free, not navigable"),
             _patch(OCCUPANCY_COLOURS[1], "occupied")] + ([_patch(DISPLAY_COLOURS[DOOR], "door")] if doors else [])
            + [_patch(OCCUPANCY_COLOURS[0], "outside")])


# --------------------------------------------------------------------------- labels that fit


def _overlaps(a, b, pad=2.0) -> bool:
    return not (a.x1 + pad < b.x0 or b.x1 + pad < a.x0 or a.y1 + pad < b.y0 or b.y1 + pad < a.y0)


def _inside(ext, box) -> bool:
    return ext.x0 >= box.x0 and ext.x1 <= box.x1 and ext.y0 >= box.y0 and ext.y1 <= box.y1


def label_regions(ax, items, *, taken=()):
    """Write each ``(text, (x0, z0, x1, z1))`` at the middle of its rectangle, at the largest of
    :data:`LABEL_SIZES`, level or turned upright, that fits inside the rectangle and clear of
    the labels already written; where none does, the smallest level one. Call once the panel's
    limits are final. Returns the labels' display extents."""
    from matplotlib.transforms import Bbox

    renderer = ax.figure.canvas.get_renderer()
    placed = list(taken)
    style = dict(ha="center", va="center", color="black", clip_on=True,
                 bbox=dict(facecolor="white", alpha=0.75, lw=0, pad=1.0))
    for text, (x0, z0, x1, z1) in items:
        corners = ax.transData.transform([[x0, z0], [x1, z1]])
        box = Bbox.from_extents(corners[:, 0].min(), corners[:, 1].min(), corners[:, 0].max(), corners[:, 1].max())
        chosen = None
        for size in LABEL_SIZES:
            for rotation in (0, 90):
                label = ax.text((x0 + x1) / 2, (z0 + z1) / 2, text, fontsize=size, rotation=rotation, **style)
                ext = label.get_window_extent(renderer)
                if _inside(ext, box) and not any(_overlaps(ext, other) for other in placed):
                    chosen = ext
                    break
                label.remove()
            if chosen is not None:
                break
        if chosen is None:
            label = ax.text((x0 + x1) / 2, (z0 + z1) / 2, text, fontsize=LABEL_SIZES[-1], **style)
            chosen = label.get_window_extent(renderer)
        placed.append(chosen)
    return placed


def _overlap_area(a, b) -> float:
    return max(0.0, min(a.x1, b.x1) - max(a.x0, b.x0)) * max(0.0, min(a.y1, b.y1) - max(a.y0, b.y0))


def label_points(ax, items, *, size=LABEL_SIZES[0], taken=()):
    """Write each ``(text, x, z)`` beside its point, joined to it by a short line: right, left,
    above, below or diagonally, the first spot that overlaps no label already written (else the
    one that overlaps least). Call once the panel's limits are final. Returns the extents."""
    from matplotlib.transforms import ScaledTranslation

    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    placed = list(taken)
    panel = ax.get_window_extent(renderer)
    spots = [((6, 0), "left", "center"), ((-6, 0), "right", "center"), ((0, 7), "center", "bottom"),
             ((0, -7), "center", "top"), ((12, 10), "left", "bottom"), ((-12, -10), "right", "top"),
             ((12, -10), "left", "top"), ((-12, 10), "right", "bottom"), ((0, 20), "center", "bottom"),
             ((0, -20), "center", "top")]
    for text, x, z in items:
        best = None
        for (dx, dy), ha, va in spots:
            shift = ax.transData + ScaledTranslation(dx / 72, dy / 72, fig.dpi_scale_trans)
            label = ax.text(x, z, text, transform=shift, ha=ha, va=va, fontsize=size, clip_on=True, zorder=6,
                            bbox=dict(facecolor="white", alpha=0.8, lw=0, pad=0.8))
            ext = label.get_window_extent(renderer)
            cost = sum(_overlap_area(ext, other) for other in placed if _overlaps(ext, other, pad=1.0))
            if not _inside(ext, panel):  # cut off by the panel's edge
                cost += ext.width * ext.height
            if best is None or cost < best[0]:
                if best is not None:
                    best[1].remove()
                best = (cost, label, ext, (dx, dy))
            else:
                label.remove()
            if cost == 0:
                break
        _, _, ext, (dx, dy) = best
        if max(abs(dx), abs(dy)) > 7:  # a label set off diagonally or far: join it to its point
            corner = ax.transData.inverted().transform([np.clip(ax.transData.transform([x, z])[0], ext.x0, ext.x1),
                                                        np.clip(ax.transData.transform([x, z])[1], ext.y0, ext.y1)])
            ax.plot([x, corner[0]], [z, corner[1]], "-", color="0.3", lw=0.6, zorder=5)
        placed.append(ext)
    return placed


def draw_robot(ax, x, z, yaw=None, *, label="robot"):
    """The robot as a green disc, with an arrow along its heading when ``yaw`` is known."""
    handle = ax.plot(x, z, "o", color="tab:green", ms=9, mec="black", mew=0.8, zorder=5, label=label)[0]
    if yaw is not None:
        from navkit.geometry import heading_vector

        dx, _, dz = 0.7 * heading_vector(yaw)
        ax.annotate("", (x + dx, z + dz), (x, z), zorder=5,
                    arrowprops=dict(arrowstyle="-|>", color="tab:green", lw=2, mutation_scale=14))
    return handle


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
    rows, cols = np.nonzero(inside)
    aspect = (np.ptp(rows) + 1) / (np.ptp(cols) + 1) if rows.size else 1.0
    fig, axes = _figure(2, size=6.0, height=float(np.clip(6.0 * aspect, 3.0, 9.0)), ticks=True)
    fig.subplots_adjust(wspace=0.25)
    semantic_ax, nav_ax = axes[0]
    image = display_colourize(gt.semantic)
    image[~inside] = 255
    semantic_ax.imshow(image, extent=extent, interpolation="nearest")
    semantic_ax.set_title(f"{scene.name}: semantic classes, top-down", fontsize=10)
    nav = occupancy_image(gt.occupancy)
    nav[gt.navigable] = NAVIGABLE_COLOUR
    nav[gt.semantic == DOOR] = DISPLAY_COLOURS[DOOR]
    nav_ax.imshow(nav, extent=extent, interpolation="nearest")
    nav_ax.set_title("occupancy, navigable floor and rooms", fontsize=10)
    for ax in axes[0]:
        metric_axes(ax)
        crop(ax, grid, inside, margin=0.3)
    rooms = scene.meta.get("generator", {}).get("rooms", [])
    fig.canvas.draw()  # final limits and layout before the labels measure themselves
    label_regions(nav_ax, [(_room_label(room["type"]), room["bounds"]) for room in rooms])
    semantic_legend(semantic_ax, gt.semantic)
    legend_below(nav_ax, occupancy_handles(navigable=True, doors=bool((gt.semantic == DOOR).any())), ncol=3)
    _save(fig, out, overwrite)


# --------------------------------------------------------------------------- frames


def show_frames(artifact, out, *, overwrite=False, max_frames=8):
    from navkit.geometry import quat_to_yaw

    n = artifact["depth"].shape[0]
    picks = np.unique(np.linspace(0, n - 1, min(n, max_frames)).astype(int))
    poses = np.asarray(artifact.read("pose"))
    depths = [np.asarray(artifact["depth"][i]) for i in picks]
    finite = np.concatenate([d[np.isfinite(d) & (d > 0)] for d in depths]) if depths else np.zeros(0)
    top = float(np.clip(np.ceil(np.percentile(finite, 99)) if finite.size else 10.0, 1.0, 10.0))
    fig, axes = _figure(len(picks), 3, size=2.2)
    fig.subplots_adjust(wspace=0.05, hspace=0.12)
    semantic_frames = []
    for j, i in enumerate(picks):
        axes[0, j].imshow(np.asarray(artifact["rgb"][i]))
        x, z = poses[i, 0], poses[i, 2]
        yaw = round(float(np.degrees(quat_to_yaw(poses[i, 3:7])))) + 0  # + 0: no "-0"
        axes[0, j].set_title(f"frame {i}\nx {x:.1f}, z {z:.1f} m, yaw {yaw}°", fontsize=8)
        depth_image = axes[1, j].imshow(depths[j], cmap="viridis", vmin=0, vmax=top)
        semantic = np.asarray(artifact["semantic"][i])
        semantic_frames.append(semantic)
        axes[2, j].imshow(display_colourize(semantic), interpolation="nearest")
    intrinsics = artifact.attrs.get("intrinsics") or {}
    view = (f"rgb ({intrinsics['width']} x {intrinsics['height']} px, {intrinsics['hfov_deg']:.0f}° hfov)"
            if {"width", "height", "hfov_deg"} <= set(intrinsics) else "rgb")
    for row, name in enumerate((view, "depth", "semantic")):
        axes[row, 0].set_ylabel(name, fontsize=8)
    last = axes[1, -1].get_position()
    colour_axes = fig.add_axes([last.x1 + 0.008, last.y0, 0.01, last.height])
    bar = fig.colorbar(depth_image, cax=colour_axes)
    bar.set_label("depth (m)", fontsize=8, labelpad=8)
    bar.ax.tick_params(labelsize=7)
    handles = semantic_handles(*semantic_frames)
    if handles:
        axes[2, -1].legend(handles=handles, loc="center left", bbox_to_anchor=(1.05, 0.5), fontsize=7,
                           frameon=False, ncol=1 + len(handles) // 9, handlelength=1.0)
    _save(fig, out, overwrite)


# --------------------------------------------------------------------------- maps and frontiers


def planner_min_frontier_size() -> int:
    """The smallest frontier (cells) the LSP planner considers; smaller ones are not drawn."""
    import inspect

    from navkit.planners import LSPPlanner

    return int(inspect.signature(LSPPlanner).parameters["min_frontier_size"].default)


def frontier_overlay(id_map, colours: dict) -> np.ndarray:
    """RGBA image with the cells of frontier ``i`` in ``colours[i]`` (any matplotlib colour), else clear."""
    from matplotlib.colors import to_rgba

    overlay = np.zeros(id_map.shape + (4,), float)
    for frontier_id, colour in colours.items():
        overlay[id_map == frontier_id] = to_rgba(colour)
    return overlay


def draw_frontiers(ax, id_map, grid, reachable_ids=None, values=None, cmap="coolwarm"):
    """Overlay frontier cells; coloured by ``values`` (per id, 0..1) when given, else by
    reachability (:data:`FRONTIER_COLOURS`)."""
    import matplotlib

    ids = [int(i) for i in np.unique(id_map) if i != 0]
    if values is not None:
        colormap = matplotlib.colormaps[cmap]
        colours = {i: colormap(float(values[i])) for i in ids if i in values and np.isfinite(values[i])}
    else:
        reachable = set(ids) if reachable_ids is None else set(reachable_ids)
        colours = {i: FRONTIER_COLOURS["reachable" if i in reachable else "unreachable"] for i in ids}
    ax.imshow(frontier_overlay(id_map, colours), extent=grid_extent(grid), interpolation="nearest", zorder=2)


def show_maps(artifact, out, *, frontiers_path=None, step=-1, overwrite=False):
    from matplotlib.lines import Line2D

    from navkit.geometry import quat_to_yaw
    from navkit.stages.map import load_map

    state, attrs = load_map(artifact.path, step=step)
    grid = state.grid
    fig, axes = _figure(2, size=5.5, ticks=True)
    fig.subplots_adjust(wspace=0.25)
    occupancy_ax, semantic_ax = axes[0]
    extent = grid_extent(grid)
    occupancy_ax.imshow(occupancy_image(state.occupancy), extent=extent, interpolation="nearest")
    sem = display_colourize(state.semantic)
    sem[~state.observed] = UNKNOWN_COLOUR
    semantic_ax.imshow(sem, extent=extent, interpolation="nearest")
    semantic_ax.set_title("semantic classes (grey unknown)", fontsize=10)
    poses = np.asarray(artifact.read("pose"))
    robot = (float(poses[-1, 0]), float(poses[-1, 2]))
    yaw = quat_to_yaw(poses[-1, 3:7])
    handles = occupancy_handles()
    moved = len(poses) > 1 and np.ptp(poses[:, [0, 2]], axis=0).max() > 0.05
    for ax in axes[0]:
        if moved:
            ax.plot(poses[:, 0], poses[:, 2], "-", color="tab:orange", lw=1.5, zorder=3)
    if moved:
        handles.append(Line2D([], [], color="tab:orange", lw=1.5, label="path"))
    title = f"occupancy after {len(poses)} frames"
    points = [robot]
    if frontiers_path is not None:
        with open_artifact(frontiers_path, "frontiers") as fr:
            ids = fr.read("frontier_id")
            sizes = fr.read("size")
            reachable = fr.read("reachable").astype(bool)
            id_map = fr.read("id_map")
            subgoals = fr.read("subgoal_xz")
            robot = tuple(fr.attrs.get("robot_xz") or robot)
        min_size = planner_min_frontier_size()
        shown = sizes >= min_size
        id_map = np.where(np.isin(id_map, ids[shown]), id_map, 0)
        draw_frontiers(occupancy_ax, id_map, grid, reachable_ids=ids[shown & reachable])
        occupancy_ax.scatter(subgoals[shown, 0], subgoals[shown, 1], marker="X", c="tab:red", s=45,
                             edgecolors="white", linewidths=0.6, zorder=4)
        handles += [_patch((31, 119, 180), f"frontier, reachable ({int((shown & reachable).sum())})"),
                    _patch((148, 103, 189), f"frontier, unreachable ({int((shown & ~reachable).sum())})"),
                    Line2D([], [], marker="X", color="tab:red", mec="white", ls="", ms=8, label="subgoal")]
        title = (f"occupancy and frontiers of {min_size}+ cells (as the planners\nuse them"
                 + (f"; {int((~shown).sum())} smaller not drawn)" if (~shown).any() else ")"))
        points += [tuple(p) for p in subgoals[shown]]
    handles.append(draw_robot(occupancy_ax, *robot, yaw=yaw))
    draw_robot(semantic_ax, *robot, yaw=yaw)
    occupancy_ax.set_title(title, fontsize=10)
    for ax in axes[0]:
        metric_axes(ax)
        crop(ax, grid, state.observed, points=points)
    legend_below(occupancy_ax, handles, ncol=3)
    semantic_legend(semantic_ax, np.where(state.observed, state.semantic, 0),
                    unlabelled=state.observed & (state.semantic == 0))
    _save(fig, out, overwrite)


# --------------------------------------------------------------------------- dataset samples


def show_dataset(artifact, out, *, index=0, overwrite=False):
    from matplotlib.lines import Line2D
    from scipy import ndimage

    from navkit.grid import GridSpec

    n = int(artifact.attrs.get("num_samples", artifact["occupancy"].shape[0]))
    if not 0 <= index < n:
        raise NavkitError(f"{artifact.path} has {n} samples; --index must be in 0..{n - 1}")
    grid = GridSpec.from_attrs(artifact.attrs["grid"])
    occupancy = np.asarray(artifact["occupancy"][index])
    semantic = np.asarray(artifact["semantic"][index])
    ps = np.asarray(artifact["label_ps"][index])
    rs = np.asarray(artifact["label_rs"][index])
    re = np.asarray(artifact["label_re"][index])
    mask = np.asarray(artifact["mask_ps"][index])
    robot = np.asarray(artifact["robot"][index])
    goal = np.asarray(artifact["goal"][index])
    fig, axes = _figure(2, size=5.5, ticks=True)
    fig.subplots_adjust(wspace=0.25)
    occupancy_ax, semantic_ax = axes[0]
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
    for ax in axes[0]:
        ax.plot(goal[0], goal[2], "*", color="gold", mec="black", ms=14, zorder=5)
        draw_robot(ax, robot[0], robot[2])
        metric_axes(ax)
        crop(ax, grid, occupancy != 0, points=[(robot[0], robot[2]), (goal[0], goal[2])])
    fig.canvas.draw()
    texts = []
    for k in range(1, count + 1):
        rr, cc = np.nonzero(labels == k)
        r0, c0 = rr[len(rr) // 2], cc[len(cc) // 2]
        text = f"R_S {rs[r0, c0]:.1f} m" if ps[r0, c0] > 0.5 else f"R_E {re[r0, c0]:.1f} m"
        texts.append((text, *grid.cell_centre(r0, c0)))
    label_points(occupancy_ax, texts, size=8)
    handles = occupancy_handles() + [
        _patch((214, 39, 40), "frontier, P_S = 1 (label R_S)"), _patch((31, 119, 180), "frontier, P_S = 0 (label R_E)"),
        Line2D([], [], marker="o", color="tab:green", mec="black", ls="", ms=8, label="robot"),
        Line2D([], [], marker="*", color="gold", mec="black", ls="", ms=12, label="goal")]
    legend_below(occupancy_ax, handles, ncol=2)
    semantic_legend(semantic_ax, np.where(occupancy != 0, semantic, 0), unlabelled=(occupancy != 0) & (semantic == 0))
    _save(fig, out, overwrite)


def show(path, out, *, index=0, frontiers=None, step=-1, overwrite=False):
    """Draw the artifact at ``path`` into the PNG ``out`` according to its kind."""
    path = Path(path)
    check_output(out, overwrite)  # refuse an existing picture before drawing it
    if path.is_dir() and (path / "scene.json").exists():
        return show_scene(path, out, overwrite=overwrite)
    with open_artifact(path) as artifact:
        kind = artifact.kind
        if kind == "frames":
            return show_frames(artifact, out, overwrite=overwrite)
        if kind == "maps":
            return show_maps(artifact, out, frontiers_path=frontiers, step=step, overwrite=overwrite)
        if kind == "dataset":
            return show_dataset(artifact, out, index=index, overwrite=overwrite)
    raise NavkitError(f"navkit show draws scenes, frames, maps and datasets; {path} is a {kind!r} artifact")
