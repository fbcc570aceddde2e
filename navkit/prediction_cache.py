"""The U-Net's frontier estimates on a large map, computed on a crop around the frontiers and
kept from step to step while still what a whole-map pass would give (:class:`FrontierPredictionCache`),
or, with ``once``, while each frontier's cells stay the same.
"""

from __future__ import annotations

import cv2
import numpy as np

from navkit.grid import block_any, mask_window


#: Maps of more cells than this (larger than any generated apartment or office) have their
#: frontiers' estimates computed on crops and kept between steps (FrontierPredictionCache).
CROP_CELLS = 400_000


def receptive_radius(config) -> int:
    """Coarse cells around a cell of :class:`navkit.model.FrontierUNet`'s output within which
    its input can matter: each level ``l`` of the encoder (two 3 x 3 convolutions at stride
    ``2 ** l``) and of the decoder adds ``2 ** (l + 1)``, and the pooling and up-sampling
    steps less than ``2 ** depth`` in all: ``7 * 2 ** depth - 4`` (52 at depth 3, where a
    gradient probe finds 51)."""
    return 7 * 2 ** int(config.depth) - 4


def receptive_crop(cells, shape, config) -> tuple[slice, slice]:
    """The window of a map of ``shape`` on which :class:`navkit.model.FrontierUNet` gives at
    ``cells`` (int (N, 2) rows and columns, N >= 1) what a whole-map pass gives: their bounding
    box grown by :func:`receptive_radius` in map cells, its corners on multiples of the network's
    total stride (``downsample * 2 ** depth`` map cells, so the pooling grid stays the same) or
    on the map's own edge."""
    cells = np.asarray(cells)
    margin = receptive_radius(config) * int(config.downsample)
    stride = int(config.downsample) * 2 ** int(config.depth)
    rows, cols = int(shape[0]), int(shape[1])
    r0 = max(int(cells[:, 0].min()) - margin, 0) // stride * stride
    c0 = max(int(cells[:, 1].min()) - margin, 0) // stride * stride
    r1 = min(-(-(int(cells[:, 0].max()) + 1 + margin) // stride) * stride, rows)
    c1 = min(-(-(int(cells[:, 1].max()) + 1 + margin) // stride) * stride, cols)
    return slice(r0, r1), slice(c0, c1)


class FrontierPredictionCache:
    """The network's estimates of frontiers, computed on a crop of the map and kept between
    steps while still what a whole-map pass would give.

    The U-Net is fully convolutional: its output at a coarse cell depends only on the input
    within :func:`receptive_radius` of it, and only on the cell's position modulo the
    network's total stride (``downsample * 2 ** depth`` map cells). So a crop holding every
    cell of the wanted frontiers and that radius around them (the radius in map cells, the
    crop's corners on multiples of the stride or on the map's own edge) gives the same
    estimates as the whole map, and an estimate stays valid while no input within that radius
    of its frontier changes: the occupancy, the semantics, the frontier cells and the goal
    channels (a reachable frontier's cells carry goal minus its subgoal, so they change with
    the frontier). Each step the network runs once, on the crop around the frontiers that are
    new or near a change; on a large map that is a fraction of it. ``predicted`` and ``reused``
    count estimates of each kind, ``cells`` the map cells the network saw.

    ``once``: estimate each frontier once and keep the estimate while its cells stay the same,
    however the map around it fills in, as the field's LSP planners set a subgoal's properties
    once (the network then runs only on the crop around new or changed frontiers, and not at
    all on a step that has none). The estimates are no longer what a whole-map pass would give
    but what one gave when the frontier appeared; :class:`navkit.planners.LSPPlanner`'s
    ``estimate_once``.
    """

    def __init__(self, *, once: bool = False):
        self.once = bool(once)
        self.clear()

    def clear(self) -> None:
        self.values: dict[bytes, tuple[float, float, float]] = {}
        self.previous = None  # (occupancy, semantic, frontier mask, goal, {key: cells}) of the last call
        self.shape, self.goal = None, None  # of the last call
        self.predicted = 0
        self.reused = 0
        self.cells = 0

    @staticmethod
    def key(frontier) -> bytes:
        return np.ascontiguousarray(frontier.cells, dtype=np.int32).tobytes()

    def predict(self, model, context, frontiers, goal_map, frontier_set, ids, *, encoder=None):
        """Estimates of ``frontiers`` as :func:`navkit.model_inputs.predict_frontiers` gives them on
        the whole map. ``encoder``: an :class:`navkit.model_inputs.IncrementalEncoder` kept over the
        episode, whose whole-map class fractions (recounted where the map changed) the crops
        are cut from instead of being counted afresh."""
        from navkit.model_inputs import predict_frontiers

        config = model.config
        occupancy, semantic = context.occupancy, context.semantic
        mask = frontier_set.id_map > 0
        goal = tuple(float(v) for v in context.goal_xz)
        keys = [self.key(f) for f in frontiers]
        cells_of = {key: np.asarray(f.cells) for key, f in zip(keys, frontiers)}
        ds = int(config.downsample)
        radius = receptive_radius(config)
        previous = self.previous
        if self.shape != occupancy.shape or self.goal != goal:
            self.values = {}
            dirty = None
        elif self.once:
            dirty = None
        else:
            changed = (occupancy != previous[0]) | (semantic != previous[1]) | (mask != previous[2])
            # Goal channels appear, vanish or change with the reachable frontiers that do.
            for key in set(keys).symmetric_difference(previous[4]):
                cells = cells_of.get(key, previous[4].get(key))
                changed[cells[:, 0], cells[:, 1]] = True
            dirty = None
            window = mask_window(changed)
            if window is not None:
                # Coarse cells whose output a change can reach: the changes' coarse cells grown
                # by the receptive radius (on their bounding box, grown as far).
                (r0, r1), (c0, c1) = (window[0].start // ds, -(-window[0].stop // ds)), \
                    (window[1].start // ds, -(-window[1].stop // ds))
                crows, ccols = -(-occupancy.shape[0] // ds), -(-occupancy.shape[1] // ds)
                R0, C0 = max(r0 - radius, 0), max(c0 - radius, 0)
                R1, C1 = min(r1 + radius, crows), min(c1 + radius, ccols)
                block = changed[R0 * ds:R1 * ds, C0 * ds:C1 * ds]
                coarse = block_any(block, ds)
                side = 2 * radius + 1
                grown = cv2.dilate(coarse.view(np.uint8), np.ones((side, side), np.uint8),
                                   borderType=cv2.BORDER_CONSTANT, borderValue=0).view(bool)
                dirty = (R0, C0, grown)
        need = []
        for i, key in enumerate(keys):
            if key not in self.values:
                need.append(i)
                continue
            if dirty is not None:
                R0, C0, grown = dirty
                rows = cells_of[key][:, 0] // ds - R0
                cols = cells_of[key][:, 1] // ds - C0
                inside = (rows >= 0) & (rows < grown.shape[0]) & (cols >= 0) & (cols < grown.shape[1])
                if grown[rows[inside], cols[inside]].any():
                    need.append(i)
        if need:
            cells = np.concatenate([cells_of[keys[i]] for i in need])
            crop = receptive_crop(cells, occupancy.shape, config)
            (r0, r1), (c0, c1) = (crop[0].start, crop[0].stop), (crop[1].start, crop[1].stop)
            cut = None if encoder is None else _CroppedFractions(encoder, occupancy, semantic, crop)
            ps, rs, re = predict_frontiers(model, occupancy[crop], semantic[crop], goal_map[:, crop[0], crop[1]],
                                           frontier_set.id_map[crop], [ids[i] for i in need],
                                           resolution=context.grid.resolution, encoder=cut)
            for j, i in enumerate(need):
                self.values[keys[i]] = (float(ps[j]), float(rs[j]), float(re[j]))
            self.cells += (r1 - r0) * (c1 - c0)
        self.predicted += len(need)
        self.reused += len(keys) - len(need)
        self.values = {key: self.values[key] for key in keys}
        self.shape, self.goal = occupancy.shape, goal
        # (With ``once`` only the shape and the goal of the last call matter.)
        self.previous = None if self.once else (occupancy.copy(), semantic.copy(), mask, goal, cells_of)
        out = np.array([self.values[key] for key in keys], dtype=np.float64).reshape(-1, 3)
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()


class _CroppedFractions:
    """Stands in for an IncrementalEncoder in :func:`navkit.model_inputs.encode_inputs` of a crop: the
    crop's class fractions cut from the whole map's, which ``encoder`` keeps up to date (a coarse
    cell counts its own map cells only, and the crop's corners lie on coarse cells, or its end
    on the map's, so the cut equals a count of the crop)."""

    def __init__(self, encoder, occupancy, semantic, crop):
        self.encoder, self.maps, self.crop = encoder, {"occupancy": occupancy, "semantic": semantic}, crop

    def fractions(self, values, classes, factor, name):
        whole = self.encoder.fractions(self.maps[name][None], classes, factor, name)
        rows, cols = self.crop
        return whole[:, rows.start // factor:-(-rows.stop // factor), cols.start // factor:-(-cols.stop // factor)]

