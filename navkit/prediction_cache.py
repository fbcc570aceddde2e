"""The U-Net's frontier estimates on a large map, kept from step to step while still what a
whole-map pass would give (:class:`FrontierPredictionCache`), or, with ``once``, while each
frontier's cells stay the same; and the network run for them incrementally
(:class:`IncrementalUNet`: its encoder brought up to date where the map changed, its decoder
evaluated at the frontiers' cells only).
"""

from __future__ import annotations

import cv2
import numpy as np

from navkit.grid import block_any, mask_window


#: Maps of more cells than this (larger than any generated apartment or office) have their
#: frontiers' estimates kept between steps and computed incrementally (FrontierPredictionCache).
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


# --------------------------------------------------------------------------- incremental U-Net

Box = tuple  # (r0, r1, c0, c1): rows r0..r1-1 and columns c0..c1-1 of one level's grid


def _grow(box: Box, margin: int, shape) -> Box:
    r0, r1, c0, c1 = box
    return max(r0 - margin, 0), min(r1 + margin, shape[0]), max(c0 - margin, 0), min(c1 + margin, shape[1])


def _coarser(box: Box, factor: int) -> Box:
    """The cells of a ``factor`` times coarser grid that hold any cell of ``box``."""
    r0, r1, c0, c1 = box
    return r0 // factor, -(-r1 // factor), c0 // factor, -(-c1 // factor)


def _cut(tensor, box: Box):
    r0, r1, c0, c1 = box
    return tensor[..., r0:r1, c0:c1]


def _unpadded(conv, x, box: Box, shape):
    """A 3 x 3 convolution (padding 1 in the network) of ``x``, the map on ``box`` of a grid of
    ``shape``, padded with zeros only where the box meets the grid's edge, as the whole pass
    is: the whole pass's output on the box it returns with it, ``box`` shrunk by one cell from
    every side but those."""
    import torch.nn.functional as F

    top, bottom, left, right = box[0] == 0, box[1] == shape[0], box[2] == 0, box[3] == shape[1]
    pad = (int(left), int(right), int(top), int(bottom))
    out = F.conv2d(F.pad(x, pad) if any(pad) else x, conv.weight, conv.bias)
    return out, (box[0] + 1 - top, box[1] - 1 + bottom, box[2] + 1 - left, box[3] - 1 + right)


class IncrementalUNet:
    """A :class:`navkit.model.FrontierUNet`'s encoder kept over a whole map and brought up to date
    where its input changed, and its decoder evaluated only where the wanted outputs need it:
    the outputs of a whole-map pass, for a fraction of its work when the map changes little
    from one step to the next (a robot's view) and few outputs are wanted (frontier cells).

    The encoder's level ``l`` (a double 3 x 3 convolution on the level's grid, ``2 ** l``
    coarse cells a side, after a 2 x 2 max pooling for ``l`` > 0) is stored for the whole
    (padded) coarse grid. A change of its input within box B changes its output within B grown
    by 2 cells only, which :meth:`update` recomputes from the input within B grown by 4 (the
    grid's own edge zero-padded, as the whole pass pads it); the next level's input changes
    within that box halved. :meth:`decode_cells` runs the decoder from the stored levels on
    the wanted cells' bounding box only: each level's two convolutions give a box from their
    input on it grown by 2 cells, and the coarser level (a 2 x 2 transposed convolution of
    stride 2 gives each cell from its parent alone) must then give that grown box, halved.

    ``network`` is an inference copy (:func:`navkit.model.inference_model`: each double
    convolution a convolution, an identity, a ReLU, a convolution, an identity, a ReLU);
    inputs are what :func:`navkit.model_inputs.encode_inputs` gives, padded to a multiple of
    ``2 ** depth``. ``cells`` is the area the last call's convolutions covered, in coarse cells
    summed over the levels (a level-``l`` cell counts ``4 ** l``): a whole encoder pass
    covers ``depth + 1`` times the grid.
    """

    def __init__(self, network):
        self.network = network
        self.depth = len(network.down)
        self.x = None
        self.levels: list = []
        self.cells = 0

    def start(self, x) -> None:
        """Run the whole encoder on ``x`` (1, C, H, W), H and W multiples of ``2 ** depth``."""
        import torch.nn.functional as F

        if x.shape[-2] % 2 ** self.depth or x.shape[-1] % 2 ** self.depth:
            raise ValueError(f"the input's grid {tuple(x.shape[-2:])} must be a multiple of {2 ** self.depth}")
        self.x = x.clone()
        self.levels = [self.network.inc(self.x)]
        for block in self.network.down:
            self.levels.append(block(F.max_pool2d(self.levels[-1], 2)))
        self.cells = (self.depth + 1) * x.shape[-2] * x.shape[-1]

    def update(self, box: Box, values) -> None:
        """The input changed to ``values`` (1, C, r1 - r0, c1 - c0) on ``box`` of the coarse grid:
        bring every encoder level up to date."""
        import torch.nn.functional as F

        r0, r1, c0, c1 = box
        self.x[..., r0:r1, c0:c1] = values
        blocks = [self.network.inc, *self.network.down]
        self.cells = 0
        for level, block in enumerate(blocks):
            shape = self.levels[level].shape[-2:]
            window, out = _grow(box, 4, shape), _grow(box, 2, shape)
            if level == 0:
                source = _cut(self.x, window)
            else:
                # The level's input over the window: the finer level pooled (its box, doubled).
                source = F.max_pool2d(_cut(self.levels[level - 1], tuple(2 * v for v in window)), 2)
            y = block(source)
            (w0, _, v0, _), (o0, o1, p0, p1) = window, out
            self.levels[level][..., o0:o1, p0:p1] = y[..., o0 - w0:o1 - w0, p0 - v0:p1 - v0]
            self.cells += (window[1] - window[0]) * (window[3] - window[2]) * 4 ** level
            box = _coarser(out, 2)

    def decode_cells(self, cells):
        """The network's output at ``cells`` (N, 2; repeats allowed) of the coarse grid, as
        (N, 3). Each decoder level runs on the box it must give (the cells' bounding box on the
        finest level) from its input on that box grown by 2, the two convolutions unpadded
        except along the grid's edges; the coarser level must then give that grown box, halved."""
        import torch

        net = self.network
        depth = self.depth
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        shapes = [tuple(level.shape[-2:]) for level in self.levels]
        boxes = [(int(cells[:, 0].min()), int(cells[:, 0].max()) + 1, int(cells[:, 1].min()), int(cells[:, 1].max()) + 1)]
        for level in range(depth):
            boxes.append(_coarser(_grow(boxes[level], 2, shapes[level]), 2))
        y = _cut(self.levels[depth], boxes[depth])
        self.cells = 0
        for level, up, block in zip(reversed(range(depth)), net.up, net.dec):
            box, shape, upper = boxes[level], shapes[level], boxes[level + 1]
            source = _grow(box, 2, shape)
            upsampled = up(y)[..., source[0] - 2 * upper[0]:source[1] - 2 * upper[0],
                              source[2] - 2 * upper[2]:source[3] - 2 * upper[2]]
            x = torch.cat([_cut(self.levels[level], source), upsampled], dim=1)
            x, middle = _unpadded(block[0], x, source, shape)
            y, given = _unpadded(block[3], torch.relu(x), middle, shape)
            # It gives at least the box (more where the box lies a cell or two from the grid's edge).
            y = torch.relu(y[..., box[0] - given[0]:box[1] - given[0], box[2] - given[2]:box[3] - given[2]])
            self.cells += (source[1] - source[0]) * (source[3] - source[2]) * 4 ** level
        out = net.head(y)[0]
        return out[:, cells[:, 0] - boxes[0][0], cells[:, 1] - boxes[0][2]].T

class FrontierPredictionCache:
    """The network's estimates of frontiers, kept between steps while still what a whole-map pass
    would give, and computed for the others by an :class:`IncrementalUNet` kept over the episode.

    The U-Net is fully convolutional: its output at a coarse cell depends only on the input
    within :func:`receptive_radius` of it. So an estimate stays valid while no input within that
    radius of its frontier changes: the occupancy, the semantics, the frontier cells and the
    goal channels (a reachable frontier's cells carry goal minus its subgoal, so they change
    with the frontier). Each step the encoder is brought up to date over the changed cells and
    the decoder runs at the cells of the frontiers that are new or near a change; on a large
    map that is a small part of a whole pass (the first step of an episode runs the whole
    encoder). ``predicted`` and ``reused`` count estimates of each kind, ``cells`` the map area
    the network's layers covered (:attr:`IncrementalUNet.cells`, in map cells).

    A model that averages over grid symmetries (``symmetries`` > 1) runs on a crop instead: every
    cell of the wanted frontiers and the receptive radius around them, the crop's corners on
    multiples of the network's total stride (``downsample * 2 ** depth`` map cells) or on the
    map's own edge, which gives the same estimates as the whole map (:func:`receptive_crop`).

    ``once``: estimate each frontier once and keep the estimate while its cells stay the same,
    however the map around it fills in, as the field's LSP planners set a subgoal's properties
    once (the decoder then runs only for new or changed frontiers, and not at all on a step
    that has none). The estimates are no longer what a whole-map pass would give but what one
    gave when the frontier appeared; :class:`navkit.planners.LSPPlanner`'s ``estimate_once``.
    """

    def __init__(self, *, once: bool = False):
        self.once = bool(once)
        self.clear()

    def clear(self) -> None:
        self.values: dict[bytes, tuple[float, float, float]] = {}
        self.previous = None  # (occupancy, semantic, frontier mask, goal, {key: cells}) of the last call
        self.unet: IncrementalUNet | None = None  # the episode's encoder state (exact mode)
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
        from navkit.model import inference_model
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
        window = None  # the changed map cells' bounding box (same episode)
        if self.shape != occupancy.shape or self.goal != goal:
            self.unet = None
            self.values = {}
            dirty = None
        else:
            changed = (occupancy != previous[0]) | (semantic != previous[1]) | (mask != previous[2])
            # Goal channels appear, vanish or change with the reachable frontiers that do.
            for key in set(keys).symmetric_difference(previous[4]):
                cells = cells_of.get(key, previous[4].get(key))
                changed[cells[:, 0], cells[:, 1]] = True
            dirty = None
            window = mask_window(changed)
            if window is not None and not self.once:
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
        if model.symmetries != 1:
            self.unet = None  # the receptive crops below (the encoder state holds one plain pass)
        elif self.unet is None or self.unet.network is not inference_model(model):
            self._start(model, context, goal_map, mask, encoder)  # a new episode, goal or set of weights
        elif window is not None:
            self._update_encoder(model, context, goal_map, mask, window, encoder)
        if need and self.unet is not None:
            estimates = self._decode(model, [cells_of[keys[i]] for i in need])
            for i, values in zip(need, estimates):
                self.values[keys[i]] = values
        elif need:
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
        self.previous = (occupancy.copy(), semantic.copy(), mask, goal, cells_of)
        out = np.array([self.values[key] for key in keys], dtype=np.float64).reshape(-1, 3)
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()

    def _start(self, model, context, goal_map, mask, encoder) -> None:
        """The whole map's encoder levels (:class:`IncrementalUNet`), once an episode."""
        import torch

        from navkit.model import inference_model
        from navkit.model_inputs import check_resolution, encode_inputs

        config = model.config
        check_resolution(model, context.grid.resolution)
        self.unet = IncrementalUNet(inference_model(model))
        x = encode_inputs(context.occupancy, context.semantic, goal_map, config=config, frontier_mask=mask,
                          device=_device(model), encoder=encoder, pad_multiple=2 ** int(config.depth))
        with torch.inference_mode():
            self.unet.start(x)
        self.cells += self.unet.cells * int(config.downsample) ** 2

    def _update_encoder(self, model, context, goal_map, mask, window, encoder) -> None:
        """Bring the encoder up to date where the input changed: the coarse cells over
        ``window`` (map cells), encoded from the map as a whole-map pass encodes them."""
        import torch

        from navkit.model_inputs import encode_inputs

        ds = int(model.config.downsample)
        rows, cols = context.occupancy.shape
        box = _coarser((window[0].start, window[0].stop, window[1].start, window[1].stop), ds)
        crop = (slice(box[0] * ds, min(box[1] * ds, rows)), slice(box[2] * ds, min(box[3] * ds, cols)))
        cut = None if encoder is None else _CroppedFractions(encoder, context.occupancy, context.semantic, crop)
        values = encode_inputs(context.occupancy[crop], context.semantic[crop], goal_map[:, crop[0], crop[1]],
                               config=model.config, frontier_mask=mask[crop], device=_device(model), encoder=cut)
        with torch.inference_mode():
            self.unet.update(box, values)
        self.cells += self.unet.cells * ds * ds

    def _decode(self, model, cell_sets) -> list[tuple[float, float, float]]:
        """Estimates of the frontiers of ``cell_sets`` (their map cells): the decoder evaluated
        at their coarse cells only (:meth:`IncrementalUNet.decode_cells`), each frontier's
        value the mean over its map cells of their coarse cells' (as
        :func:`navkit.model_inputs.frontier_means` reads a whole output)."""
        import torch

        from navkit.model_inputs import output_values

        ds = int(model.config.downsample)
        coarse = [cells // ds for cells in cell_sets]
        # Frontiers far apart are decoded apart: each group's box is about the decoder's reach
        # (2 (2 ** depth - 1) coarse cells) wider than its frontiers' bounding box.
        reach = 2 * (2 ** self.unet.depth - 1)
        boxes = [[int(c[:, 0].min()) - reach, int(c[:, 0].max()) + 1 + reach,
                  int(c[:, 1].min()) - reach, int(c[:, 1].max()) + 1 + reach] for c in coarse]
        out = [None] * len(cell_sets)
        for _, members in _merge_boxes(boxes):
            with torch.inference_mode():
                y = self.unet.decode_cells(np.concatenate([coarse[i] for i in members]))
            self.cells += self.unet.cells * ds * ds
            values = output_values(model, y.T).astype(np.float64)
            counts = np.array([len(coarse[i]) for i in members])
            means = np.add.reduceat(values, np.cumsum(counts) - counts, axis=1) / counts
            ps = model.calibration.apply(means[0])
            for j, i in enumerate(members):
                out[i] = (float(ps[j]), float(means[1][j]), float(means[2][j]))
        return out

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



def _device(model):
    return next(model.parameters()).device


def _merge_boxes(boxes) -> list[tuple[list[int], list[int]]]:
    """``boxes`` ([r0, r1, c0, c1] each) grouped where one box round two groups has no more
    cells than their two boxes: (box, indices of its members) per group."""
    groups = [(list(box), [i]) for i, box in enumerate(boxes)]

    def area(b):
        return (b[1] - b[0]) * (b[3] - b[2])

    merged = True
    while merged:
        merged = False
        for a in range(len(groups)):
            for b in range(a + 1, len(groups)):
                (p, pm), (q, qm) = groups[a], groups[b]
                union = [min(p[0], q[0]), max(p[1], q[1]), min(p[2], q[2]), max(p[3], q[3])]
                if area(union) <= area(p) + area(q):
                    groups[a] = (union, pm + qm)
                    del groups[b]
                    merged = True
                    break
            if merged:
                break
    return groups
