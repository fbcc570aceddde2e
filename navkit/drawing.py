"""Drawing grids, maps and legends in metres with matplotlib (the primitives of ``navkit show``,
``navkit plan --png`` and the eval stage's episode pictures).

Every top-down panel has axes in metres (world x to the right, z down the page, as the grid
stores it: :func:`grid_extent`, :func:`metric_axes`) and is cropped to what it shows
(:func:`crop`); each panel's legend sits under that panel (:func:`legend_below`). The semantic
palette is mpcat40's (:data:`navkit.semantics.COLOURS`) except three classes, so a top-down
picture reads like a floor plan: walls dark, floor light and doors gold
(:data:`DISPLAY_COLOURS`); navigable floor is light blue, apart from every class colour a map
shows. Labels (room names, frontier values) are placed where they fit, turned or smaller
rather than on top of each other (:func:`label_regions`, :func:`label_points`).
"""

from __future__ import annotations

import numpy as np

from navkit import semantics
from navkit.artifacts import atomic_path

#: Occupancy cells: unknown, occupied, free.
OCCUPANCY_COLOURS = np.array([[200, 200, 200], [40, 40, 40], [255, 255, 255]], np.uint8)
OCCUPANCY_NAMES = ("unknown", "occupied", "free")
NAVIGABLE_COLOUR = np.array([140, 190, 235], np.uint8)
UNKNOWN_COLOUR = OCCUPANCY_COLOURS[0]
WALL, FLOOR, DOOR = (semantics.NAMES.index(name) for name in ("wall", "floor", "door"))
#: The palette of semantic pictures: mpcat40's, with walls dark, floor light, doors gold and two
#: classes moved off colours they shared.
DISPLAY_COLOURS = semantics.COLOURS.copy()
DISPLAY_COLOURS[WALL] = (70, 70, 70)
DISPLAY_COLOURS[FLOOR] = (238, 234, 222)
DISPLAY_COLOURS[DOOR] = (255, 200, 0)
# mpcat40's board panel is the grey of unknown cells, and its mirror nearly its shower's colour.
DISPLAY_COLOURS[semantics.NAMES.index("board_panel")] = (0, 128, 128)
DISPLAY_COLOURS[semantics.NAMES.index("mirror")] = (64, 224, 208)
FRONTIER_COLOURS = {"reachable": "tab:blue", "unreachable": "tab:purple"}
LABEL_SIZES = (9, 8, 7)  # points; nothing smaller is drawn


# --------------------------------------------------------------------------- figures and panels


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(ncols, nrows=1, size=4.0, *, ticks=False, height=None):
    """A figure of ``nrows`` x ``ncols`` panels, ``size`` inches wide (``height`` tall); no ticks unless ``ticks``."""
    plt = pyplot()
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, (height or size) * nrows), squeeze=False)
    if not ticks:
        for ax in axes.flat:
            ax.set_xticks([])
            ax.set_yticks([])
    return fig, axes


#: Pixels a metre (at :func:`save_png`'s 100 dpi) that :func:`floor_figure` aims a panel at.
PIXELS_PER_METRE = 15.0
#: Inches left between stacked panels of :func:`floor_figure`: the upper one's legend (up to six
#: rows) and the lower one's title.
STACKED_GAP_INCHES = 1.9


def _widened(xs, zs, min_aspect):
    """The ranges ``xs`` and ``zs`` with the shorter widened about its centre to ``min_aspect``
    times the longer."""
    (x0, x1), (z0, z1) = xs, zs
    width, height = x1 - x0, z1 - z0
    if height < min_aspect * width:
        middle, half = (z0 + z1) / 2, min_aspect * width / 2
        z0, z1 = middle - half, middle + half
    elif width < min_aspect * height:
        middle, half = (x0 + x1) / 2, min_aspect * height / 2
        x0, x1 = middle - half, middle + half
    return (x0, x1), (z0, z1)


def panel_limits(grid, mask, *, points=(), margin=1.0, min_aspect=None):
    """``((x0, x1), (z0, z1))``, metres: the cells of ``mask`` and the finite ``points`` (x-z
    pairs) plus ``margin`` each side, within the grid; with ``min_aspect`` the shorter side
    widened about its centre to at least that times the longer (past the grid's edge if need
    be: the panel's shape is what matters). None when there is neither a cell nor a point."""
    rows, cols = np.nonzero(mask)
    finite = [p for p in points if np.isfinite(p[0]) and np.isfinite(p[1])]
    xs, zs = [p[0] for p in finite], [p[1] for p in finite]
    if rows.size:
        xs += [grid.origin_x + (cols.min() + 0.5) * grid.resolution, grid.origin_x + (cols.max() + 0.5) * grid.resolution]
        zs += [grid.origin_z + (rows.min() + 0.5) * grid.resolution, grid.origin_z + (rows.max() + 0.5) * grid.resolution]
    if not xs:
        return None
    lo_x, hi_x, hi_z, lo_z = grid_extent(grid)
    x_range = (max(lo_x, min(xs) - margin), min(hi_x, max(xs) + margin))
    z_range = (max(lo_z, min(zs) - margin), min(hi_z, max(zs) + margin))
    return _widened(x_range, z_range, min_aspect) if min_aspect else (x_range, z_range)


def region_metres(grid, mask, *, points=(), margin=1.0, min_aspect=None) -> tuple[float, float]:
    """Width (x) and height (z) in metres of what :func:`crop` limits a panel to
    (:func:`panel_limits`); the whole grid's where there is nothing to crop to."""
    limits = panel_limits(grid, mask, points=points, margin=margin, min_aspect=min_aspect)
    if limits is None:
        return grid.cols * grid.resolution, grid.rows * grid.resolution
    (x0, x1), (z0, z1) = limits
    return x1 - x0, z1 - z0


def panel_inches(width_m, height_m, *, pixels_per_metre=PIXELS_PER_METRE, smallest=5.5, largest=16.0,
                 narrowest=3.0) -> tuple[float, float]:
    """Width and height (inches, at 100 dpi) of a panel of a region ``width_m`` x ``height_m``
    metres: ``pixels_per_metre`` to the metre, ``smallest`` to ``largest`` inches wide, at most
    10 inches tall (a tall region's panel narrower, down to ``narrowest``), at least 2."""
    aspect = max(height_m, 1e-6) / max(width_m, 1e-6)
    width = float(np.clip(width_m * pixels_per_metre / 100.0, smallest, largest))
    height = width * aspect
    if height > 10.0:  # a tall, narrow floor: bound the height, not the width
        height, width = 10.0, max(10.0 / aspect, narrowest)
    return width, max(height, 2.0)


def floor_figure(width_m, height_m, *, panels=2, smallest=5.5, largest=16.0):
    """A figure of ``panels`` top-down panels of a region ``width_m`` x ``height_m`` metres, each
    about :data:`PIXELS_PER_METRE` to the metre, so that a 100 m floor is not drawn a few
    hundred pixels wide nor a flat a screen wide: a panel ``smallest`` to ``largest`` inches wide
    (side by side, to three quarters of ``largest``), at most 10 inches tall (a tall floor's
    panel narrower), at least 2. Two panels stand side by side, or one above the other,
    :data:`STACKED_GAP_INCHES` apart, when the region is more than 1.6 times wider than tall.
    Returns the figure and its panels, in order."""
    plt = pyplot()
    stacked = panels == 2 and height_m < width_m / 1.6
    width, height = panel_inches(width_m, height_m, smallest=smallest, largest=largest if stacked else largest * 0.75)
    if stacked:
        # hspace is a fraction of a panel's height, and the panels fill top - bottom of the figure.
        top, bottom = 0.95, 0.05
        fig, axes = plt.subplots(2, 1, figsize=(width, (2 * height + STACKED_GAP_INCHES) / (top - bottom)))
        fig.subplots_adjust(top=top, bottom=bottom, hspace=STACKED_GAP_INCHES / height)
        fig.navkit_stacked = tuple(np.ravel(axes))  # save_png closes the gap to what the legend needs
    else:
        fig, axes = plt.subplots(1, panels, figsize=(width * panels, height), squeeze=False)
        fig.subplots_adjust(wspace=0.25)
    return fig, list(np.ravel(axes))


def _close_stacked_gap(fig, *, pad_inches=0.15):
    """Move the lower of :func:`floor_figure`'s stacked panels up to ``pad_inches`` under the
    upper one's legend: the gap was sized for the largest legend, and most are one or two rows."""
    upper, lower = fig.navkit_stacked
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    spare = upper.get_tightbbox(renderer).y0 - lower.get_tightbbox(renderer).y1 - pad_inches * fig.dpi
    if spare > 0:
        position = lower.get_position()
        lower.set_position([position.x0, position.y0 + spare / fig.bbox.height, position.width, position.height])


def save_png(fig, out, overwrite):
    """Write ``fig`` to the PNG ``out`` (atomically, at 100 dpi) and close it."""
    plt = pyplot()
    if getattr(fig, "navkit_stacked", None):
        _close_stacked_gap(fig)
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


def crop(ax, grid, mask, *, points=(), margin=1.0, min_aspect=None):
    """Limit a top-down panel to the cells of ``mask`` (and ``points``, x-z pairs) plus ``margin``
    metres; with ``min_aspect``, widened about its centre to at least that height / width (or
    width / height), so that a corridor's strip leaves room for labels beside it
    (:func:`panel_limits`)."""
    limits = panel_limits(grid, mask, points=points, margin=margin, min_aspect=min_aspect)
    if limits is None:
        return
    (x0, x1), (z0, z1) = limits
    ax.set_xlim(x0, x1)
    ax.set_ylim(z1, z0)  # z grows down the page


#: How far under its axes (points) :func:`legend_below` puts a legend: past the tick labels and
#: the x label of :func:`metric_axes` (about 30 points), whatever the panel's height. A fraction
#: of the axes' height, as before, put it on the x label of a long, low floor's panel.
LEGEND_DROP_POINTS = 30


def legend_below(ax, handles, *, ncol=3, title=None):
    """The panel's legend, under its x axis label."""
    if handles:
        from matplotlib.transforms import offset_copy

        below = offset_copy(ax.transAxes, fig=ax.figure, y=-LEGEND_DROP_POINTS, units="points")
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=below, ncol=ncol,
                  fontsize=8, frameon=False, title=title, title_fontsize=8, handlelength=1.2, columnspacing=1.0)


def legend_patch(colour, label):
    """A legend entry: a swatch of ``colour`` (RGB 0..255, or 0..1) named ``label``."""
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
    return [legend_patch(DISPLAY_COLOURS[i], semantics.NAMES[i].replace("_", " ")) for i in present]


def semantic_legend(ax, semantic: np.ndarray, *, max_entries=24, unlabelled=None):
    """The semantic classes of ``semantic`` as a legend under ``ax`` (the panel that shows them);
    ``unlabelled`` (a mask) adds an entry for seen cells without a class, where it holds any."""
    handles = semantic_handles(semantic, max_entries=max_entries)
    if unlabelled is not None and np.any(unlabelled):
        handles.append(legend_patch(DISPLAY_COLOURS[0], "seen, no class"))
    legend_below(ax, handles, ncol=4)


def occupancy_image(occupancy):
    """RGB of an occupancy grid (unknown, occupied, free) in :data:`OCCUPANCY_COLOURS`."""
    return OCCUPANCY_COLOURS[np.clip(occupancy, 0, 2)]


def occupancy_handles(*, navigable=False, doors=False):
    """Legend patches of an occupancy panel (with ``navigable``: of a scene's ground truth)."""
    if not navigable:
        return [legend_patch(OCCUPANCY_COLOURS[2], "free"), legend_patch(OCCUPANCY_COLOURS[1], "occupied"),
                legend_patch(OCCUPANCY_COLOURS[0], "unknown")]
    return ([legend_patch(NAVIGABLE_COLOUR, "navigable"), legend_patch(OCCUPANCY_COLOURS[2], "free, not navigable"),
             legend_patch(OCCUPANCY_COLOURS[1], "occupied")]
            + ([legend_patch(DISPLAY_COLOURS[DOOR], "door")] if doors else [])
            + [legend_patch(OCCUPANCY_COLOURS[0], "outside")])


# --------------------------------------------------------------------------- labels that fit


def _overlaps(a, b, pad=2.0) -> bool:
    return not (a.x1 + pad < b.x0 or b.x1 + pad < a.x0 or a.y1 + pad < b.y0 or b.y1 + pad < a.y0)


def _inside(ext, box) -> bool:
    return ext.x0 >= box.x0 and ext.x1 <= box.x1 and ext.y0 >= box.y0 and ext.y1 <= box.y1


def label_regions(ax, items, *, taken=()):
    """Write each ``(text, (x0, z0, x1, z1))`` at the middle of its rectangle, at the largest of
    :data:`LABEL_SIZES`, level or turned upright, that fits inside the rectangle and clear of
    the labels already written; where none does, the smallest level one if it stays on the panel
    clear of the others, else none (on a large floor small rooms go unnamed rather than names
    piling on one another). Call once the panel's limits are final. Returns the display extents
    of ``taken`` and of the labels written."""
    from matplotlib.transforms import Bbox

    renderer = ax.figure.canvas.get_renderer()
    placed = list(taken)
    panel = ax.get_window_extent(renderer)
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
            if not _inside(chosen, panel) or any(_overlaps(chosen, other) for other in placed):
                label.remove()
                continue
        placed.append(chosen)
    return placed


def _overlap_area(a, b) -> float:
    return max(0.0, min(a.x1, b.x1) - max(a.x0, b.x0)) * max(0.0, min(a.y1, b.y1) - max(a.y0, b.y0))


def label_points(ax, items, *, size=LABEL_SIZES[0], taken=(), skip_crowded=False):
    """Write each ``(text, x, z)`` beside its point, joined to it by a short line: right, left,
    above, below or diagonally, the first spot that overlaps no label already written (else the
    one that overlaps least, or with ``skip_crowded`` none: the label is left out). Call once the
    panel's limits are final. Returns the extents of ``taken`` and of the labels written."""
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
        cost, label, ext, (dx, dy) = best
        if skip_crowded and cost > 0:
            label.remove()
            continue
        if max(abs(dx), abs(dy)) > 7:  # a label set off diagonally or far: join it to its point
            corner = ax.transData.inverted().transform([np.clip(ax.transData.transform([x, z])[0], ext.x0, ext.x1),
                                                        np.clip(ax.transData.transform([x, z])[1], ext.y0, ext.y1)])
            ax.plot([x, corner[0]], [z, corner[1]], "-", color="0.3", lw=0.6, zorder=5)
        placed.append(ext)
    return placed


def draw_robot(ax, x, z, yaw=None, *, label="robot"):
    """The robot as a green disc, with an arrow along its heading when ``yaw`` is known."""
    handle = ax.plot(x, z, "o", color="tab:green", ms=9, mec="black", mew=0.8, zorder=7, label=label)[0]
    if yaw is not None:
        from navkit.geometry import heading_vector

        dx, _, dz = 0.7 * heading_vector(yaw)
        ax.annotate("", (x + dx, z + dz), (x, z), zorder=7,
                    arrowprops=dict(arrowstyle="-|>", color="tab:green", lw=2, mutation_scale=14))
    return handle


# --------------------------------------------------------------------------- frontiers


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
