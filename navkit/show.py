"""Pictures of artifacts (``navkit show``): scenes, frames, maps (+ frontiers), dataset samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit import semantics
from navkit.artifacts import atomic_path, check_output, open_artifact
from navkit.errors import NavkitError

OCCUPANCY_COLOURS = np.array([[200, 200, 200], [40, 40, 40], [255, 255, 255]], np.uint8)


def _figure(ncols, nrows=1, size=4.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, size * nrows), squeeze=False)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    return fig, axes


def _save(fig, out, overwrite):
    import matplotlib.pyplot as plt

    with atomic_path(out, overwrite=overwrite) as tmp:
        fig.savefig(tmp, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)


def grid_extent(grid):
    """imshow extent so axes read world x (right) and z (down the page)."""
    return (grid.origin_x, grid.origin_x + grid.cols * grid.resolution,
            grid.origin_z + grid.rows * grid.resolution, grid.origin_z)


def semantic_legend(ax, semantic: np.ndarray, *, max_entries=24):
    from matplotlib.patches import Patch

    present = [int(i) for i in np.unique(semantic) if i != 0][:max_entries]
    handles = [Patch(color=semantics.COLOURS[i] / 255.0, label=semantics.NAMES[i]) for i in present]
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)


def occupancy_image(occupancy):
    return OCCUPANCY_COLOURS[np.clip(occupancy, 0, 2)]


def show_scene(path, out, *, overwrite=False):
    from navkit.scene.io import load_scene

    scene = load_scene(path)
    gt = scene.gt
    fig, axes = _figure(2, size=5)
    extent = grid_extent(gt.grid)
    image = semantics.colourize(gt.semantic)
    image[gt.occupancy == 0] = 255
    axes[0, 0].imshow(image, extent=extent, interpolation="nearest")
    axes[0, 0].set_title(f"{scene.name}: semantic (top-down)")
    semantic_legend(axes[0, 1], gt.semantic)
    nav = occupancy_image(gt.occupancy)
    nav[gt.navigable] = [150, 220, 150]
    axes[0, 1].imshow(nav, extent=extent, interpolation="nearest")
    axes[0, 1].set_title("occupancy (navigable in green)")
    for room in scene.meta.get("generator", {}).get("rooms", []):
        x0, z0, x1, z1 = room["bounds"]
        axes[0, 1].text((x0 + x1) / 2, (z0 + z1) / 2, room["type"], fontsize=6, ha="center", va="center")
    _save(fig, out, overwrite)


def show_frames(artifact, out, *, overwrite=False, max_frames=8):
    n = artifact["depth"].shape[0]
    picks = np.unique(np.linspace(0, n - 1, min(n, max_frames)).astype(int))
    fig, axes = _figure(len(picks), 3, size=2.2)
    for j, i in enumerate(picks):
        axes[0, j].imshow(np.asarray(artifact["rgb"][i]))
        axes[0, j].set_title(f"frame {i}", fontsize=8)
        axes[1, j].imshow(np.asarray(artifact["depth"][i]), cmap="viridis", vmin=0, vmax=10)
        axes[2, j].imshow(semantics.colourize(np.asarray(artifact["semantic"][i])), interpolation="nearest")
    axes[0, 0].set_ylabel("rgb")
    axes[1, 0].set_ylabel("depth 0-10 m")
    axes[2, 0].set_ylabel("semantic")
    _save(fig, out, overwrite)


def draw_frontiers(ax, id_map, grid, reachable_ids=None, values=None, cmap="coolwarm"):
    """Overlay frontier cells; coloured by ``values`` (per id) when given."""
    rows, cols = np.nonzero(id_map)
    if rows.size == 0:
        return
    x, z = grid.cell_centre(rows, cols)
    ids = id_map[rows, cols]
    if values is not None:
        colours = np.array([values.get(int(i), np.nan) for i in ids])
        ax.scatter(x, z, c=colours, cmap=cmap, vmin=0, vmax=1, s=2, marker="s")
    else:
        reachable = np.isin(ids, list(reachable_ids)) if reachable_ids is not None else np.ones(ids.size, bool)
        ax.scatter(x[reachable], z[reachable], c="tab:blue", s=2, marker="s")
        ax.scatter(x[~reachable], z[~reachable], c="tab:gray", s=2, marker="s")


def show_maps(artifact, out, *, frontiers_path=None, step=-1, overwrite=False):
    from navkit.maps import load_map

    state, attrs = load_map(artifact.path, step=step)
    fig, axes = _figure(2, size=5)
    extent = grid_extent(state.grid)
    axes[0, 0].imshow(occupancy_image(state.occupancy), extent=extent, interpolation="nearest")
    axes[0, 0].set_title("occupancy (grey unknown, black occupied, white free)", fontsize=8)
    sem = semantics.colourize(state.semantic)
    sem[~state.observed] = 230
    axes[0, 1].imshow(sem, extent=extent, interpolation="nearest")
    axes[0, 1].set_title("semantic", fontsize=8)
    semantic_legend(axes[0, 1], state.semantic)
    poses = np.asarray(artifact.read("pose"))
    for ax in axes[0]:
        ax.plot(poses[:, 0], poses[:, 2], "-", color="tab:orange", lw=1)
    if frontiers_path is not None:
        with open_artifact(frontiers_path, "frontiers") as fr:
            ids = fr.read("frontier_id")
            reachable = set(ids[fr.read("reachable")].tolist())
            draw_frontiers(axes[0, 0], fr.read("id_map"), state.grid, reachable_ids=reachable)
            xz = fr.read("subgoal_xz")
            axes[0, 0].scatter(xz[:, 0], xz[:, 1], marker="x", c="tab:red", s=20)
    _save(fig, out, overwrite)


def show_dataset(artifact, out, *, index=0, overwrite=False):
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
    fig, axes = _figure(2, size=5)
    extent = grid_extent(grid)
    axes[0, 0].imshow(occupancy_image(occupancy), extent=extent, interpolation="nearest")
    axes[0, 0].set_title(f"sample {index}: frontiers by P_S (red 1, blue 0)", fontsize=8)
    rows, cols = np.nonzero(mask)
    x, z = grid.cell_centre(rows, cols)
    axes[0, 0].scatter(x, z, c=ps[rows, cols], cmap="coolwarm", vmin=0, vmax=1, s=3, marker="s")
    from scipy import ndimage

    labels, count = ndimage.label(mask, structure=np.ones((3, 3)))
    for k in range(1, count + 1):
        rr, cc = np.nonzero(labels == k)
        r0, c0 = rr[len(rr) // 2], cc[len(cc) // 2]
        text = f"R_S {rs[r0, c0]:.1f}" if ps[r0, c0] > 0.5 else f"R_E {re[r0, c0]:.1f}"
        tx, tz = grid.cell_centre(r0, c0)
        axes[0, 0].text(tx, tz, text, fontsize=6, color="black",
                        bbox=dict(facecolor="white", alpha=0.7, lw=0, pad=0.5))
    for ax in axes[0]:
        ax.plot(robot[0], robot[2], "o", color="tab:green", ms=6, label="robot")
        ax.plot(goal[0], goal[2], "*", color="tab:red", ms=10, label="goal")
    axes[0, 0].legend(loc="lower right", fontsize=7)
    axes[0, 1].imshow(semantics.colourize(semantic), extent=extent, interpolation="nearest")
    axes[0, 1].set_title("semantic", fontsize=8)
    semantic_legend(axes[0, 1], semantic)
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
