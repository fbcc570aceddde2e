"""Pictures a paper could use (issue 26): metres on every top-down panel, each legend under the
panel it describes, doors apart from walls and chairs apart from navigable floor, labels no
smaller than 7 pt and clear of each other, the robot and only the frontiers planners use, a
depth colour bar, and a results plot whose axis shows the differences in the 80s and 90s.

Each test draws through the CLI (``main([...])``) and keeps the matplotlib figure to look at
what was drawn, on the small hand-made scene of conftest.py.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from navkit import semantics
from navkit.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def figures(monkeypatch):
    """The figures the command closes, kept open to be inspected."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    close, kept = plt.close, []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    yield kept
    for fig in kept:
        close(fig)


@pytest.fixture(scope="module")
def artifacts(room_a_views):
    """frames.zarr, maps.zarr and frontiers.zarr of four views from the middle of room A."""
    return room_a_views


def texts_of(ax):
    return [t for t in ax.texts if t.get_text().strip()]


def assert_readable(fig, texts):
    """No label under 7 pt, and no two overlapping."""
    renderer = fig.canvas.get_renderer()
    extents = [t.get_window_extent(renderer) for t in texts]
    for text in texts:
        assert text.get_fontsize() >= 7, text.get_text()
    for i, a in enumerate(extents):
        for j in range(i):
            b = extents[j]
            overlap = min(a.x1, b.x1) - max(a.x0, b.x0) > 1 and min(a.y1, b.y1) - max(a.y0, b.y0) > 1
            assert not overlap, (texts[i].get_text(), texts[j].get_text())


def assert_metric(ax):
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "z (m)"
    assert len(ax.get_xticks()) >= 2


def assert_legend_under(ax, fig, *labels):
    """The panel's own legend, below it and horizontally within its span, listing ``labels``."""
    legend = ax.get_legend()
    assert legend is not None
    renderer = fig.canvas.get_renderer()
    box, panel = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
    assert box.y1 <= panel.y0 and panel.x0 - 60 <= (box.x0 + box.x1) / 2 <= panel.x1 + 60
    names = [t.get_text() for t in legend.get_texts()]
    for label in labels:
        assert any(name.startswith(label) for name in names), (label, names)
    return names


def colour_distance(a, b):
    return float(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float)))


@pytest.mark.parametrize("rows, cols", [(20, 400), (300, 300), (400, 60)])
def test_a_legend_below_a_panel_clears_its_x_label_whatever_the_panels_shape(rows, cols):
    """A long, low floor (20 x 400 cells) makes a panel a few points high; its legend must still
    start under the x label, not on it, and not far below it on a tall panel either."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navkit.drawing import legend_below, legend_patch, metric_axes

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.imshow(np.zeros((rows, cols)), extent=(0, cols * 0.05, rows * 0.05, 0))
    metric_axes(ax)
    legend_below(ax, [legend_patch((255, 0, 0), name) for name in ("free", "occupied", "unknown", "door")], ncol=3)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    label = ax.xaxis.label.get_window_extent(renderer)
    ticks = ax.xaxis.get_tightbbox(renderer)
    legend = ax.get_legend().get_window_extent(renderer)
    points = fig.dpi / 72.0
    assert legend.y1 < label.y0 and legend.y1 < ticks.y0  # wholly under the x label and the tick labels
    assert label.y0 - legend.y1 < 12 * points  # and close under it
    plt.close(fig)


def test_region_labels_that_cannot_fit_are_left_out_rather_than_piled_up():
    """Rooms too small for their names, side by side: the first gets its name at the smallest
    size, the next, whose name would lie on the first's, none; nor does a room whose name would
    run off the panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navkit.drawing import label_regions

    fig, ax = plt.subplots(figsize=(4, 4))
    ax.set_xlim(0, 100)
    ax.set_ylim(100, 0)
    fig.canvas.draw()
    rooms = [("office", (40, 40, 42, 42)), ("storage", (42, 40, 44, 42)), ("meeting room", (90, 50, 100, 52)),
             ("a big hall", (10, 70, 60, 95))]
    placed = label_regions(ax, rooms)
    written = {t.get_text(): t for t in ax.texts}
    assert sorted(written) == ["a big hall", "office"] and len(placed) == 2
    assert written["office"].get_fontsize() == 7 and written["a big hall"].get_fontsize() == 9
    panel = ax.get_window_extent(fig.canvas.get_renderer())
    for extent in placed:
        assert panel.x0 <= extent.x0 and extent.x1 <= panel.x1
    plt.close(fig)


def test_point_labels_find_clear_spots_and_with_skip_crowded_leave_out_those_that_cannot():
    """Eleven labels at one point: the ten spots round it hold ten without overlap; the
    eleventh overlaps, so it is written where it overlaps least, or left out with skip_crowded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navkit.drawing import label_points

    for skip, expect in ((False, 11), (True, 10)):
        fig, ax = plt.subplots(figsize=(6, 6))
        ax.set_xlim(0, 10)
        ax.set_ylim(10, 0)
        fig.canvas.draw()
        placed = label_points(ax, [(f"#{i}", 5.0, 5.0) for i in range(11)], skip_crowded=skip)
        assert len(placed) == len(ax.texts) == expect
        clear = placed[:10]  # the first ten, each on its own spot
        for i, a in enumerate(clear):
            for b in clear[:i]:
                assert min(a.x1, b.x1) - max(a.x0, b.x0) <= 1 or min(a.y1, b.y1) - max(a.y0, b.y0) <= 1
        plt.close(fig)


def test_floor_figures_are_sized_to_the_floor_and_stack_wide_ones():
    import matplotlib.pyplot as plt

    from navkit.drawing import PIXELS_PER_METRE, STACKED_GAP_INCHES, floor_figure

    # A 111 x 34 m real floor: two panels one above the other, each 111 m at 15 px a metre but
    # for the largest panel, 16 inches.
    fig, axes = floor_figure(111.0, 34.0)
    width, height = fig.get_size_inches()
    assert len(axes) == 2 and axes[0].get_position().y0 > axes[1].get_position().y1  # stacked
    assert width == pytest.approx(min(111.0 * PIXELS_PER_METRE / 100.0, 16.0))
    upper, lower = axes[0].get_position(), axes[1].get_position()
    assert (upper.y0 - lower.y1) * height == pytest.approx(STACKED_GAP_INCHES)  # the gap, in inches
    assert upper.height * height == pytest.approx(width * 34.0 / 111.0)  # each panel the floor's shape
    plt.close(fig)
    # A 60 x 60 m campus floor: side by side, 9 inches (900 px) a panel.
    fig, axes = floor_figure(60.0, 60.0)
    assert tuple(fig.get_size_inches()) == pytest.approx((18.0, 9.0))
    assert axes[0].get_position().x1 < axes[1].get_position().x0
    plt.close(fig)
    # A 10 x 8 m flat: no smaller than the smallest panel, its shape kept.
    fig, _ = floor_figure(10.0, 8.0, smallest=6.0)
    assert tuple(fig.get_size_inches()) == pytest.approx((12.0, 4.8))
    plt.close(fig)
    # A 20 x 120 m wing: bounded at 10 inches tall, narrower to keep its shape.
    fig, _ = floor_figure(20.0, 120.0, panels=1)
    assert tuple(fig.get_size_inches()) == pytest.approx((3.0, 10.0))  # (10 x 20 / 120 m is under 3 inches)
    plt.close(fig)


def test_stacked_panels_close_up_to_their_legend_and_strips_are_widened(tmp_path):
    import matplotlib.pyplot as plt

    from navkit.drawing import crop, floor_figure, legend_below, legend_patch, metric_axes, save_png
    from navkit.grid import GridSpec

    kept = []
    fig, (upper, lower) = floor_figure(111.0, 34.0)
    for ax in (upper, lower):
        ax.imshow(np.zeros((34, 111)), extent=(0, 111, 34, 0))
        metric_axes(ax)
        ax.set_title("a panel")
    legend_below(upper, [legend_patch((255, 0, 0), "one row")], ncol=3)
    close, plt.close = plt.close, lambda f=None: kept.append(f)
    try:
        save_png(fig, tmp_path / "stacked.png", False)
    finally:
        plt.close = close
    renderer = fig.canvas.get_renderer()
    gap = (upper.get_tightbbox(renderer).y0 - lower.get_tightbbox(renderer).y1) / fig.dpi
    assert gap == pytest.approx(0.15, abs=0.02)  # a one-row legend leaves no 1.9-inch band
    plt.close(fig)
    # A corridor's strip, 20 x 1 m, is shown at least 0.4 as deep as wide, about its middle.
    grid = GridSpec(origin_x=0.0, origin_z=0.0, resolution=0.05, rows=400, cols=400)
    strip = np.zeros(grid.shape, bool)
    strip[190:210, 0:400] = True
    fig, ax = plt.subplots()
    crop(ax, grid, strip, margin=0.0, min_aspect=0.4)
    (x0, x1), (z1, z0) = ax.get_xlim(), ax.get_ylim()
    assert (z1 - z0) == pytest.approx(0.4 * (x1 - x0)) and (z0 + z1) / 2 == pytest.approx(10.0, abs=0.05)
    plt.close(fig)


def test_point_labels_keep_off_the_extents_they_are_given():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navkit.drawing import label_points

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.set_xlim(0, 10)
    ax.set_ylim(10, 0)
    fig.canvas.draw()
    free = label_points(ax, [("#1", 5.0, 5.0)])[0]  # right of the point, where nothing is taken
    ax.texts[0].remove()
    placed = label_points(ax, [("#1", 5.0, 5.0)], taken=[free])  # that spot taken (a marker there)
    assert len(placed) == 2 and placed[1].x1 <= free.x0 + 1  # written to the left instead
    plt.close(fig)


def test_the_palette_keeps_doors_apart_from_walls_and_chairs_apart_from_navigable():
    from navkit.drawing import DISPLAY_COLOURS, NAVIGABLE_COLOUR, OCCUPANCY_COLOURS

    names = semantics.NAMES
    assert colour_distance(DISPLAY_COLOURS[names.index("door")], DISPLAY_COLOURS[names.index("wall")]) > 150
    assert colour_distance(DISPLAY_COLOURS[names.index("chair")], NAVIGABLE_COLOUR) > 80
    for name in ("floor", "wall", "door", "chair", "table", "bed", "sofa", "cabinet"):
        assert colour_distance(DISPLAY_COLOURS[names.index(name)], NAVIGABLE_COLOUR) > 60, name
    for colour in OCCUPANCY_COLOURS:  # free, occupied and unknown
        assert colour_distance(colour, NAVIGABLE_COLOUR) > 60
    # No class reads as an unknown or free cell beside it in a semantic panel (board panel was
    # unknown's grey), and no two classes share a colour (mirror and shower nearly did).
    for index, name in enumerate(names[1:], 1):
        for colour in (OCCUPANCY_COLOURS[0], OCCUPANCY_COLOURS[2]):
            assert colour_distance(DISPLAY_COLOURS[index], colour) > 40, name
    closest = min((colour_distance(DISPLAY_COLOURS[i], DISPLAY_COLOURS[j]), names[i], names[j])
                  for i in range(1, len(names)) for j in range(i + 1, len(names)))
    assert closest[0] > 20, closest


def test_scene_picture_has_metres_legends_per_panel_and_readable_room_names(small_scene, tmp_path, figures):
    assert main(["show", str(small_scene), "-o", str(tmp_path / "scene.png")]) == 0
    fig = figures[-1]
    semantic_ax, nav_ax = fig.axes[:2]
    for ax in (semantic_ax, nav_ax):
        assert_metric(ax)
    names = assert_legend_under(semantic_ax, fig, "wall", "floor", "table")
    assert "navigable" not in names
    assert_legend_under(nav_ax, fig, "navigable", "free, not navigable", "occupied", "outside")
    rooms = texts_of(nav_ax)
    assert sorted(t.get_text() for t in rooms) == ["closet", "kitchen", "living room"]
    assert_readable(fig, rooms)
    # Cropped to the building (6.1 x 4.6 m) plus a little, not the grid's margin.
    assert np.ptp(nav_ax.get_xlim()) < 7.0


def test_map_picture_shows_the_robot_a_legend_and_only_frontiers_planners_use(artifacts, tmp_path, figures):
    from navkit.artifacts import open_artifact
    from navkit.stages.show import planner_min_frontier_size

    assert main(["show", str(artifacts / "maps.zarr"), "--frontiers", str(artifacts / "frontiers.zarr"),
                 "-o", str(tmp_path / "map.png")]) == 0
    fig = figures[-1]
    occupancy_ax, semantic_ax = fig.axes[:2]
    for ax in (occupancy_ax, semantic_ax):
        assert_metric(ax)
    names = assert_legend_under(occupancy_ax, fig, "free", "occupied", "unknown", "frontier, reachable",
                                "subgoal", "robot")
    assert not any(name.startswith("wall") for name in names)
    assert_legend_under(semantic_ax, fig, "wall")
    # The robot in the middle of room A, with its heading.
    robot = [line for line in occupancy_ax.lines if line.get_label() == "robot"]
    assert len(robot) == 1 and np.allclose(np.ravel(robot[0].get_data()), [1.5, 1.5], atol=0.01)
    # Frontiers under the planners' minimum size are left out, and the title says so.
    with open_artifact(artifacts / "frontiers.zarr", "frontiers") as fr:
        sizes, subgoals = fr.read("size"), fr.read("subgoal_xz")
    small = sizes < planner_min_frontier_size()
    drawn = occupancy_ax.collections[0].get_offsets()  # the subgoal crosses
    assert len(drawn) == int((~small).sum())
    np.testing.assert_allclose(np.asarray(drawn), subgoals[~small], atol=1e-5)
    if small.any():
        assert f"{int(small.sum())} smaller not drawn" in occupancy_ax.get_title()
    assert planner_min_frontier_size() == 3


def test_a_step_of_an_every_step_map_is_drawn_with_that_steps_pose_and_frame_count(artifacts, tmp_path, figures):
    """Four views from one spot, turning: step 0 faces -z (yaw 0) after 1 frame, the last step
    faces +x (yaw -90 degrees) after 4; the arrow is 0.7 m long along the heading."""
    from matplotlib.text import Annotation

    every = tmp_path / "every.zarr"
    assert main(["map", str(artifacts / "frames.zarr"), "--every-step", "-o", str(every)]) == 0
    for step, title, tip in ((0, "occupancy after 1 frame", (1.5, 0.8)), (1, "occupancy after 2 frames", (0.8, 1.5)),
                             (-1, "occupancy after 4 frames", (2.2, 1.5))):
        assert main(["show", str(every), "--step", str(step), "-o", str(tmp_path / f"s{step}.png")]) == 0
        occupancy_ax = figures[-1].axes[0]
        assert occupancy_ax.get_title() == title
        arrows = [t for t in occupancy_ax.texts if isinstance(t, Annotation)]
        assert len(arrows) == 1 and np.allclose(arrows[0].xy, tip, atol=0.01), (step, arrows[0].xy)


@pytest.mark.parametrize("epochs", [1, 3])
def test_training_curves_tick_whole_epochs_only(tmp_path, figures, epochs):
    from navkit.training import plot_curves

    history = [{"epoch": e, "train_loss": 1.0 / e, "val_loss": 1.2 / e, "val_ps_accuracy": 0.5, "val_ps_auc": 0.6,
                "val_rs_mae_m": 2.0, "val_re_mae_m": None} for e in range(1, epochs + 1)]
    plot_curves(history, tmp_path / "curves.png")
    for ax in figures[-1].axes:
        low, high = ax.get_xlim()
        shown = [t for t in ax.get_xticks() if low <= t <= high]
        assert shown and all(float(t).is_integer() for t in shown), (epochs, shown)
    assert (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG"


def test_training_curves_show_a_steady_auc_as_steady(tmp_path, figures):
    """AUC 0.938 then 0.9425, accuracy 0.97 to 0.99: the fraction panels span at least 0.05, so a
    change of 0.004 looks as small as it is; a wide change keeps matplotlib's own range."""
    from navkit.training import FRACTION_SPAN, plot_curves

    history = [{"epoch": e, "train_loss": 1.0, "val_loss": 1.0, "val_ps_accuracy": acc, "val_ps_auc": auc,
                "val_rs_mae_m": 2.0, "val_re_mae_m": 3.0} for e, acc, auc in ((1, 0.97, 0.938), (2, 0.99, 0.9425))]
    plot_curves(history, tmp_path / "curves.png")
    accuracy_ax, auc_ax = figures[-1].axes[1:3]
    for ax, values in ((accuracy_ax, (0.97, 0.99)), (auc_ax, (0.938, 0.9425))):
        low, high = ax.get_ylim()
        assert high - low >= FRACTION_SPAN and low <= min(values) and max(values) <= high <= 1.01
    wide = [dict(history[0], val_ps_auc=0.5), dict(history[1], val_ps_auc=0.9)]
    plot_curves(wide, tmp_path / "wide.png")
    low, high = figures[-1].axes[2].get_ylim()
    assert low < 0.5 and 0.9 < high < 0.95  # autoscaled round 0.5 to 0.9


def test_frames_picture_has_a_depth_colour_bar_and_a_semantic_legend(artifacts, tmp_path, figures):
    assert main(["show", str(artifacts / "frames.zarr"), "-o", str(tmp_path / "frames.png")]) == 0
    fig = figures[-1]
    bars = [ax for ax in fig.axes if ax.get_ylabel() == "depth (m)"]
    assert len(bars) == 1
    low, high = bars[0].get_ylim()
    assert low == 0 and 1 <= high <= 10
    # No return (depth 0) is masked, drawn white, not as the colour of 0 m; a return is not.
    depth_images = [im for ax in fig.axes for im in ax.get_images() if im.get_cmap().name.startswith("viridis")
                    and im.get_array().ndim == 2]
    assert depth_images
    for image in depth_images:
        shown = image.get_array()
        assert np.array_equal(np.ma.getmaskarray(shown), ~(np.ma.getdata(shown) > 0))
        assert tuple(image.get_cmap().get_bad()) == (1.0, 1.0, 1.0, 1.0)
    assert "no\nreturn" in bars[0].get_title(loc="left")
    legend = fig.axes[-2].get_legend()  # the last semantic frame's, beside the semantic row
    assert legend is not None and "wall" in [t.get_text() for t in legend.get_texts()]
    assert "hfov" in fig.axes[0].get_ylabel()


def test_show_index_draws_that_frame_and_is_refused_where_it_picks_nothing(artifacts, tmp_path, figures, capsys):
    from conftest import run_main

    frames = artifacts / "frames.zarr"
    assert main(["show", str(frames), "--index", "2", "-o", str(tmp_path / "one.png")]) == 0
    titles = [ax.get_title() for ax in figures[-1].axes if ax.get_title()]
    assert len(titles) == 1 and titles[0].startswith("frame 2\n")
    code, _, err = run_main(capsys, "show", frames, "--index", "4", "-o", tmp_path / "out.png")
    assert code != 0 and "4 frames" in err and "--index must be in 0..3" in err
    code, _, err = run_main(capsys, "show", artifacts / "maps.zarr", "--index", "1", "-o", tmp_path / "map.png")
    assert code != 0 and "--step" in err and "drop --index" in err
    assert not (tmp_path / "out.png").exists() and not (tmp_path / "map.png").exists()
    # --step picks a maps artifact's step: refused, not ignored, for what it picks nothing of.
    code, _, err = run_main(capsys, "show", frames, "--step", "2", "-o", tmp_path / "step.png")
    assert code != 0 and "--step picks a step of a maps artifact, and the path is a frames artifact" in err
    assert not (tmp_path / "step.png").exists()


def test_an_empty_dataset_is_said_to_hold_no_samples(tmp_path, capsys):
    from conftest import cli_error
    from test_train import write_dataset

    empty = write_dataset(tmp_path / "empty.zarr", [], num_samples=0)
    line = cli_error(capsys, "show", empty, "-o", tmp_path / "x.png")
    assert line == f"navkit: error: {empty} holds no samples; label some trials into it (navkit label)"
    line = cli_error(capsys, "show", empty, "--step", 0, "-o", tmp_path / "x.png")
    assert "--step picks a step of a maps artifact, and the path is a dataset" in line
    assert not (tmp_path / "x.png").exists()


def test_plan_picture_numbers_frontiers_readably_and_tabulates_them(artifacts, untrained_model_path, tmp_path,
                                                                   figures):
    assert main(["plan", str(artifacts / "maps.zarr"), "--goal", "4.6,3.9", "--model", str(untrained_model_path),
                 "-o", str(tmp_path / "plan.json"), "--png", str(tmp_path / "plan.png")]) == 0
    plan = json.loads((tmp_path / "plan.json").read_text())
    fig = figures[-1]
    map_ax = fig.axes[0]
    assert_metric(map_ax)
    labels = texts_of(map_ax)
    assert sorted(t.get_text() for t in labels) == sorted(f"#{f['id']}" for f in plan["frontiers"])
    assert_readable(fig, labels)
    table_ax = next(ax for ax in fig.axes if ax.tables)
    cells = table_ax.tables[0].get_celld()
    assert cells[(0, 2)].get_text().get_text() == "P_S"
    assert len({row for row, _ in cells}) == len(plan["frontiers"]) + 1


def test_results_plot_starts_its_axis_where_the_values_are(tmp_path, figures):
    from navkit.stages.report import bar_plot, y_range

    rows = json.loads((ROOT / "results" / "table1.json").read_text())
    bar_plot(rows, tmp_path / "table1.png")
    ax = figures[-1].axes[0]
    low, high = ax.get_ylim()
    lowest = min(row[f"{m}_ci"][0] for row in rows for m in ("success", "spl", "softspl"))
    assert 70 <= low < lowest and low > lowest - 10 and high > 100
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1  # beside, not on, the points
    # Low values keep the axis low, with room above 100 for a marker there (3 % of the range).
    assert y_range([{"spl": 40.0, "spl_ci": [35.0, 45.0]}]) == (30.0, 102.1)
