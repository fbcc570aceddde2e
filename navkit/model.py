"""The frontier-property U-Net: P_S, R_S and R_E for every frontier of a partial map.

Inputs (docs/design.md section 4), at the 5 cm map resolution: occupancy (0 unknown, 1 occupied,
2 free), semantic (mpcat40 indices) and a 2-channel goal map holding, on each frontier's cells,
the goal's offset (metres, x then z) from that frontier's subgoal point, 0 elsewhere.

Working resolution. A 480 x 480-cell map is far too large for CPU training at 5 cm, so the
network works on cells ``downsample`` times coarser (default 4: 20 cm cells). The encoder
of :func:`encode_inputs` makes, for each coarse cell,

- occupancy channels 0..2: the fraction of its fine cells that are unknown / occupied / free;
- semantic channels 3..43: the fraction of its fine cells of each mpcat40 class;
- goal channels 44..45: the mean goal offset over its fine *frontier* cells (0 where it has
  none), divided by ``goal_scale`` metres so the values are O(1).

Maps whose size is not a multiple of ``downsample`` are padded (bottom and right) with unknown,
void cells first, so every fine cell ``(r, c)`` lies in coarse cell ``(r // f, c // f)``.
The U-Net itself is fully convolutional and pads its input (as unknown) to a multiple of
``2 ** depth`` internally and crops the output back, so it runs on the whole map, whatever its
size: there is no crop, and every frontier, wherever it lies, gets a prediction.

Defaults (``ModelConfig()``): downsample 4, base width 16, depth 3 (0.49 M parameters; the
bottleneck sees about 14 m of map). They were chosen for CPU training on two cores: one
forward and backward pass of a 480 x 480 map costs about 50 ms of one core
(``bench/bench_train.py``); depth 4 costs 40 % more for a wider view.

Outputs per coarse cell: a P_S logit, and R_S, R_E as distance / ``distance_scale``.
:func:`predict_frontiers` applies the sigmoid, clamps distances at 0, converts them to metres
and averages each frontier's per-cell predictions over its fine cells (each fine cell takes
its coarse cell's prediction, so a frontier's value is the mean weighted by how many of its
cells fall in each coarse cell).

Checkpoints are plain data (dicts, lists, numbers, strings, tensors) loaded with
``torch.load(..., weights_only=True)``; the layout is in ``docs/artifacts.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from navkit import __version__
from navkit.artifacts import atomic_path
from navkit.errors import NavkitError
from navkit.grid import RESOLUTION, mask_window
from navkit.semantics import NUM_CLASSES

OCCUPANCY_CLASSES = 3
GOAL_CHANNELS = 2
INPUT_CHANNELS = OCCUPANCY_CLASSES + NUM_CLASSES + GOAL_CHANNELS
OUTPUT_CHANNELS = 3  # P_S logit, R_S / scale, R_E / scale

CHECKPOINT_FORMAT = "navkit.frontier_unet"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class ModelConfig:
    """Architecture and input scaling of a :class:`FrontierUNet`, stored in its checkpoint.

    Attributes
    ----------
    in_channels : int
        Input channels: 3 occupancy + ``NUM_CLASSES`` semantic + 2 goal = 46.
    base_channels : int
        Width of the first level; level ``i`` has ``base_channels * 2 ** i`` channels.
    depth : int
        Number of 2x poolings in the encoder.
    downsample : int
        Fine cells per coarse cell side (4: 5 cm -> 20 cm).
    resolution : float
        Map resolution (metres per fine cell) the model was trained for.
    distance_scale : float
        Metres per unit of the R_S / R_E outputs.
    goal_scale : float
        Metres per unit of the goal-map inputs.
    """

    in_channels: int = INPUT_CHANNELS
    base_channels: int = 16
    depth: int = 3
    downsample: int = 4
    resolution: float = RESOLUTION
    distance_scale: float = 10.0
    goal_scale: float = 10.0

    def __post_init__(self):
        if self.in_channels != INPUT_CHANNELS:
            raise NavkitError(f"in_channels must be {INPUT_CHANNELS} (3 occupancy + {NUM_CLASSES} semantic + 2 goal), "
                              f"got {self.in_channels}")
        for name in ("base_channels", "downsample"):
            if int(getattr(self, name)) < 1:
                raise NavkitError(f"{name} must be >= 1, got {getattr(self, name)}")
        if int(self.depth) < 0:
            raise NavkitError(f"depth must be >= 0, got {self.depth}")
        for name in ("resolution", "distance_scale", "goal_scale"):
            if not float(getattr(self, name)) > 0:
                raise NavkitError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def input_multiple(self) -> int:
        """Fine-cell multiple that needs no internal padding: ``downsample * 2 ** depth``."""
        return self.downsample * 2 ** self.depth

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "ModelConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise NavkitError(f"model config has unknown fields {sorted(unknown)}; "
                              "the checkpoint was written by a newer navkit")
        return cls(**data)


# --------------------------------------------------------------------------- network


class _DoubleConv(nn.Sequential):
    def __init__(self, c_in: int, c_out: int):
        super().__init__(
            nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
            nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        )


@dataclass(frozen=True)
class Calibration:
    """Platt scaling of a frontier's P_S: ``sigmoid(scale * logit(p) + bias)``.

    The network's P_S comes from a per-cell BCE on heavily imbalanced labels (about 5 % of
    frontiers lead to the goal) and reads low: a frontier it gives 0.3 leads to the goal about
    twice as often. The expected-cost search takes P_S as a probability, so the trainer fits
    these two numbers on the validation frontiers (:func:`fit_calibration`) and the planner
    applies them. The identity (scale 1, bias 0) leaves predictions unchanged.
    """

    scale: float = 1.0
    bias: float = 0.0
    frontiers: int = 0
    nll_before: float | None = None
    nll_after: float | None = None

    def apply(self, ps) -> np.ndarray:
        ps = np.asarray(ps, dtype=np.float64)
        if self.scale == 1.0 and self.bias == 0.0:
            return ps
        return _sigmoid(self.scale * _logit(ps) + self.bias)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data) -> "Calibration":
        if not data:
            return cls()
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in dict(data).items() if k in known})


def _logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-6, 1 - 1e-6)
    return np.log(p) - np.log1p(-p)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))  # overflow-free


def _bernoulli_nll(q: np.ndarray, labels: np.ndarray) -> float:
    q = np.clip(q, 1e-9, 1 - 1e-9)
    return float(-np.mean(labels * np.log(q) + (1 - labels) * np.log1p(-q)))


def fit_calibration(ps, labels) -> Calibration:
    """Platt scaling fitted by maximum likelihood: the ``scale`` and ``bias`` minimising the
    mean Bernoulli negative log-likelihood of ``labels`` (0/1) under
    ``sigmoid(scale * logit(ps) + bias)``. With fewer than 2 positives or negatives there is
    nothing to fit and the identity is returned."""
    from scipy.optimize import minimize

    ps = np.asarray(ps, dtype=np.float64).reshape(-1)
    labels = (np.asarray(labels, dtype=np.float64).reshape(-1) > 0.5).astype(np.float64)
    if ps.shape != labels.shape:
        raise NavkitError(f"ps and labels must have the same length, got {ps.size} and {labels.size}")
    positives = int(labels.sum())
    if positives < 2 or labels.size - positives < 2:
        return Calibration(frontiers=int(labels.size))
    z = _logit(ps)

    def objective(params):
        a, b = params
        q = _sigmoid(a * z + b)
        residual = q - labels  # d NLL / d (a z + b)
        return _bernoulli_nll(q, labels), np.array([np.mean(residual * z), np.mean(residual)])

    result = minimize(objective, np.array([1.0, 0.0]), jac=True, method="L-BFGS-B",
                      bounds=[(1e-3, 100.0), (-50.0, 50.0)])
    a, b = (float(v) for v in result.x)
    return Calibration(scale=a, bias=b, frontiers=int(labels.size), nll_before=_bernoulli_nll(ps, labels),
                       nll_after=_bernoulli_nll(_sigmoid(a * z + b), labels))


class FrontierUNet(nn.Module):
    """A plain U-Net on the coarse input of :func:`encode_inputs`.

    ``forward(x)`` takes (B, 46, h, w) for any h, w and returns (B, 3, h, w): P_S logit,
    R_S / distance_scale, R_E / distance_scale.
    """

    def __init__(self, config: ModelConfig | None = None):
        super().__init__()
        self.config = config or ModelConfig()
        widths = [self.config.base_channels * 2 ** i for i in range(self.config.depth + 1)]
        self.inc = _DoubleConv(self.config.in_channels, widths[0])
        self.down = nn.ModuleList(_DoubleConv(widths[i], widths[i + 1]) for i in range(self.config.depth))
        self.up = nn.ModuleList(nn.ConvTranspose2d(widths[i + 1], widths[i], 2, stride=2)
                                for i in reversed(range(self.config.depth)))
        self.dec = nn.ModuleList(_DoubleConv(2 * widths[i], widths[i]) for i in reversed(range(self.config.depth)))
        self.head = nn.Conv2d(widths[0], OUTPUT_CHANNELS, 1)
        #: P_S calibration applied by :func:`predict_frontiers` (not a trained parameter).
        self.calibration = Calibration()
        #: Grid symmetries :func:`predict_frontiers` averages the network over (1, 4 or 8; see
        #: :func:`symmetric_forward`); an inference setting, like the calibration.
        self.symmetries = 1

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        multiple = 2 ** self.config.depth
        ph, pw = (-h) % multiple, (-w) % multiple
        if ph or pw:
            # Pad as unknown space (the unknown one-hot channel = 1), not as "nothing".
            x = F.pad(x, (0, pw, 0, ph))
            x[:, 0, h:, :] = 1.0
            x[:, 0, :, w:] = 1.0
        skips = [self.inc(x)]
        for block in self.down:
            skips.append(block(F.max_pool2d(skips[-1], 2)))
        y = skips.pop()
        for up, block in zip(self.up, self.dec):
            y = block(torch.cat([skips.pop(), up(y)], dim=1))
        return self.head(y)[..., :h, :w]


#: How many symmetries of the square grid :func:`symmetric_forward` may average over: the
#: identity; the identity and the three flips; those and their transposes.
SYMMETRY_COUNTS = (1, 4, 8)


def check_symmetries(symmetries) -> int:
    """``symmetries`` as an int, or a NavkitError when it is not one of :data:`SYMMETRY_COUNTS`."""
    if symmetries not in SYMMETRY_COUNTS:
        raise NavkitError(f"symmetries must be one of {', '.join(map(str, SYMMETRY_COUNTS))}, got {symmetries}")
    return int(symmetries)


def transform_input(x: torch.Tensor, k: int) -> torch.Tensor:
    """Network input ``x`` (B, 46, h, w) under grid symmetry ``k`` (0..7), as
    :func:`navkit.stages.train.dihedral` moves a sample: bit 4 transposes (swaps x and z), bit 2 flips
    the rows (z -> -z), bit 1 flips the columns (x -> -x). The two goal channels hold a world
    offset (x, z) and are swapped and negated to match; the others move with their cells."""
    if k & 4:
        x = x.transpose(-1, -2)
    if k & 2:
        x = x.flip(-2)
    if k & 1:
        x = x.flip(-1)
    if k:
        goal = x[:, -GOAL_CHANNELS:]
        if k & 4:
            goal = goal.flip(1)  # (dx, dz) -> (dz, dx)
        sign = torch.tensor([-1.0 if k & 1 else 1.0, -1.0 if k & 2 else 1.0], dtype=x.dtype, device=x.device)
        x = torch.cat([x[:, :-GOAL_CHANNELS], goal * sign.view(1, 2, 1, 1)], dim=1)
    return x


def untransform_output(y: torch.Tensor, k: int) -> torch.Tensor:
    """Per-cell output ``y`` (B, 3, h', w') of a transformed input moved back to the input's
    cells: the inverse of :func:`transform_input`'s cell moves (the outputs are scalars)."""
    if k & 1:
        y = y.flip(-1)
    if k & 2:
        y = y.flip(-2)
    if k & 4:
        y = y.transpose(-1, -2)
    return y


def symmetric_forward(network: nn.Module, x: torch.Tensor, symmetries: int = 1) -> torch.Tensor:
    """The network's output averaged over ``symmetries`` grid symmetries of its input
    (test-time augmentation): 1 is the plain network; 4 the identity and the three flips; 8
    also their transposes. Each output is moved back to the input's cells before the mean
    (of the P_S logit and of the two distances). The model was trained on all eight
    (``train --augment``), so each is a fair view of the same map; their mean is a small
    ensemble (on the paper configuration's validation frontiers it lowers the P_S NLL by
    about 5 %). Costs ``symmetries`` forward passes."""
    if check_symmetries(symmetries) == 1:
        return network(x)
    total = None
    for k in range(symmetries):
        y = untransform_output(network(transform_input(x, k).contiguous(memory_format=torch.channels_last)), k)
        total = y if total is None else total + y
    return total / symmetries


def _tensor_state(tensors) -> list:
    """Changes whenever one of ``tensors`` is modified in place (an optimiser step,
    ``load_state_dict``) or given new storage (``.to(device)``)."""
    return [(t._version, t.data_ptr()) for t in tensors]


def inference_model(model: FrontierUNet) -> FrontierUNet:
    """An eval-mode copy of ``model`` with every BatchNorm folded into the convolution before it,
    its weights stored channels-last (feed it channels-last inputs for speed; any layout works).

    Its outputs equal ``model.eval()``'s up to float rounding (about 1e-6), for fewer
    operations a step; :func:`predict_frontiers` uses it. The copy is cached on ``model`` and
    rebuilt when its weights change in place or move (so training and prediction can
    interleave); a parameter replaced by a new object is not noticed. The P_S calibration stays
    on ``model`` (it may change without the weights), so the copy keeps the identity.
    """
    cached = model.__dict__.get("_inference")
    if cached is not None and _tensor_state(cached[0]) == cached[1]:
        return cached[2]
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    with torch.no_grad(), torch.random.fork_rng(devices=[]):  # building it draws no random numbers
        fused = FrontierUNet(model.config).to(next(model.parameters()).device)
        fused.load_state_dict(model.state_dict())
        fused.eval()
        for block in fused.modules():
            if isinstance(block, _DoubleConv):
                for conv, bn in ((0, 1), (3, 4)):
                    block[conv] = fuse_conv_bn_eval(block[conv], block[bn])
                    block[bn] = nn.Identity()
    # Channels-last (NHWC) runs the CPU convolutions about a fifth faster here; same arithmetic.
    fused = fused.to(memory_format=torch.channels_last)
    for p in fused.parameters():
        p.requires_grad_(False)
    tensors = [*model.parameters(), *model.buffers()]
    # Kept outside the module registry: not a submodule, not in state_dict or .modules().
    model.__dict__["_inference"] = (tensors, _tensor_state(tensors), fused)
    return fused


def select_device(preferred: str | None = None) -> torch.device:
    """``preferred`` if given, else CUDA when available, else the CPU."""
    if preferred:
        return torch.device(preferred)
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


# --------------------------------------------------------------------------- inputs
#
# The encoders run in numpy (in the DataLoader's collate during training) and touch each fine cell
# once: class fractions by one bincount a map over (coarse cell, class) codes, the goal and
# label means by weighted bincounts over the sparse frontier cells only. A dense one-hot
# (B, 41, R, C) tensor would be ~40 times the work.


def coarse_shape(shape, downsample: int) -> tuple[int, int]:
    """Coarse grid shape covering a fine ``(R, C)`` grid: ``(ceil(R / f), ceil(C / f))``."""
    rows, cols = shape[-2:]
    return math.ceil(rows / downsample), math.ceil(cols / downsample)


@functools.lru_cache(maxsize=8)
def _coarse_index(rows: int, cols: int, factor: int) -> np.ndarray:
    """(R, C) int64: flat index of each fine cell's coarse cell in an (Rc, Cc) grid."""
    _, cc = coarse_shape((rows, cols), factor)
    index = (np.arange(rows) // factor)[:, None] * cc + (np.arange(cols) // factor)[None, :]
    index.setflags(write=False)
    return index


@functools.lru_cache(maxsize=8)
def _padding_cells(rows: int, cols: int, factor: int) -> np.ndarray:
    """(Rc, Cc) int64: fine cells of each coarse cell that lie beyond the map (padding)."""
    rc, cc = coarse_shape((rows, cols), factor)
    real = np.bincount(_coarse_index(rows, cols, factor).ravel(), minlength=rc * cc)
    padding = factor * factor - real.reshape(rc, cc)
    padding.setflags(write=False)
    return padding


def _class_fractions(values: np.ndarray, classes: int, factor: int, name: str) -> np.ndarray:
    """(B, R, C) class indices -> (B, Rc, Cc, classes) float32 share of each class per coarse
    cell, channels last (the layout the network runs in).

    Cells of the padding (beyond R, C) count as class 0 (unknown / void).
    """
    b, rows, cols = values.shape
    if values.size and (values.min() < 0 or values.max() >= classes):
        raise NavkitError(f"{name} values must lie in [0, {classes}), found {int(values.min())}..{int(values.max())}")
    rc, cc = coarse_shape((rows, cols), factor)
    index, padding = _coarse_index(rows, cols, factor), _padding_cells(rows, cols, factor)
    out = np.empty((b, rc, cc, classes), np.float32)
    # One map at a time: a batch's int64 codes and counts (about 70 MB for 8 maps of 500 x 600
    # cells) would be fresh pages on every call, which made this several times slower.
    for k in range(b):
        # Cell-major codes (coarse cell, class): the counts come out channels last directly.
        codes = index * classes + values[k]
        counts = np.bincount(codes.ravel(), minlength=rc * cc * classes).reshape(rc, cc, classes)
        counts[..., 0] += padding
        out[k] = counts
    out /= np.float32(factor * factor)
    return out


def _masked_means(values: np.ndarray, mask: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean of (B, V, R, C) ``values`` over each coarse cell's masked fine cells, and the count.

    Returns (B, V, Rc, Cc) float32 means (0 where no cell is masked) and (B, Rc, Cc) counts.
    """
    b, v, rows, cols = values.shape
    rc, cc = coarse_shape((rows, cols), factor)
    batch, r, c = np.nonzero(mask)
    cell = (batch * rc + r // factor) * cc + c // factor
    count = np.bincount(cell, minlength=b * rc * cc)
    means = np.zeros((b, v, rc * cc), np.float32)
    for k in range(v):
        total = np.bincount(cell, weights=values[batch, k, r, c], minlength=b * rc * cc)
        means[:, k] = (total / np.maximum(count, 1)).reshape(b, rc * cc)
    return means.reshape(b, v, rc, cc), count.reshape(b, rc, cc)


def encode_inputs(occupancy, semantic, goal_map, *, config: ModelConfig | None = None,
                  frontier_mask=None, device=None, encoder: "IncrementalEncoder | None" = None,
                  pad_multiple: int = 1) -> torch.Tensor:
    """Encode maps as the network's coarse input (see the module docstring).

    Parameters
    ----------
    occupancy, semantic : (B, R, C) or (R, C) uint8 array_like
    goal_map : (B, 2, R, C) or (2, R, C) float array_like, metres
    config : ModelConfig, optional
        Supplies ``downsample`` and ``goal_scale`` (defaults: ``ModelConfig()``).
    frontier_mask : (B, R, C) or (R, C) bool array_like, optional
        Frontier cells; the goal channels average over them. Default: cells where the goal map
        is non-zero.
    device : torch.device, optional
    encoder : IncrementalEncoder, optional
        Counts the class fractions of one map (B = 1) from the last map it saw, recounting
        only where this one differs (same result).
    pad_multiple : int
        Pad the coarse grid (bottom and right) to a multiple of this, as
        :meth:`FrontierUNet.forward` would (``2 ** depth`` saves it the copy).

    Returns
    -------
    (B, 46, ceil(R / f), ceil(C / f)) float32 tensor (rounded up to ``pad_multiple``), stored
    channels last (``torch.channels_last``; ``.contiguous()`` for the NCHW layout).
    """
    config = config or ModelConfig()
    occupancy, semantic = np.asarray(occupancy), np.asarray(semantic)
    goal_map = np.asarray(goal_map, dtype=np.float32)
    single = occupancy.ndim == 2
    if single:
        occupancy, semantic, goal_map = occupancy[None], semantic[None], goal_map[None]
    if occupancy.ndim != 3 or semantic.shape != occupancy.shape:
        raise NavkitError(f"occupancy and semantic must both be (B, R, C) or (R, C), got {occupancy.shape[int(single):]} "
                          f"and {semantic.shape[int(single):]}")
    b, rows, cols = occupancy.shape
    if goal_map.shape != (b, GOAL_CHANNELS, rows, cols):
        raise NavkitError(f"goal_map must have shape {(b, GOAL_CHANNELS, rows, cols)[int(single):]}, "
                          f"got {goal_map.shape[int(single):]}")
    if frontier_mask is None:
        frontier_mask = (goal_map != 0).any(axis=1)
    else:
        frontier_mask = np.asarray(frontier_mask, dtype=bool)
        if single:
            frontier_mask = frontier_mask[None]
        if frontier_mask.shape != occupancy.shape:
            raise NavkitError(f"frontier_mask must match occupancy's shape, got {frontier_mask.shape}")
    f = config.downsample
    fractions = _class_fractions if encoder is None else encoder.fractions
    occ = fractions(occupancy, OCCUPANCY_CLASSES, f, "occupancy")
    sem = fractions(semantic, NUM_CLASSES, f, "semantic")
    goal, _ = _masked_means(goal_map, frontier_mask, f)
    goal /= np.float32(config.goal_scale)
    rc, cc = occ.shape[1:3]
    # One channels-last buffer, already padded as FrontierUNet.forward pads (unknown = 1 in
    # channel 0, 0 elsewhere): the network then neither copies nor pads it again.
    x = np.zeros((b, rc + (-rc) % pad_multiple, cc + (-cc) % pad_multiple, INPUT_CHANNELS), np.float32)
    x[:, :rc, :cc, :OCCUPANCY_CLASSES] = occ
    x[:, :rc, :cc, OCCUPANCY_CLASSES:OCCUPANCY_CLASSES + NUM_CLASSES] = sem
    x[:, :rc, :cc, OCCUPANCY_CLASSES + NUM_CLASSES:] = goal.transpose(0, 2, 3, 1)
    x[:, rc:, :, 0] = 1.0
    x[:, :, cc:, 0] = 1.0
    return torch.from_numpy(x).permute(0, 3, 1, 2).to(device or "cpu")


class IncrementalEncoder:
    """Class fractions for :func:`encode_inputs` over a sequence of maps of one episode,
    recounted only where the map changed.

    A coarse cell's occupancy and class fractions depend only on its own fine cells, so after a
    step only the coarse cells over the bounding box of the changed fine cells are recounted
    (with the same arithmetic: the input is identical to a fresh :func:`encode_inputs`). One
    map (B = 1) at a time; a map of another shape or ``downsample`` starts afresh.
    """

    def __init__(self):
        self.clear()

    def clear(self) -> None:
        self._state: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}  # name -> (last values, fractions, factor)

    def fractions(self, values: np.ndarray, classes: int, factor: int, name: str) -> np.ndarray:
        """:func:`_class_fractions` of (1, R, C) ``values``, from the last call with this ``name``."""
        if values.shape[0] != 1:
            raise NavkitError(f"an IncrementalEncoder encodes one map at a time, got a batch of {values.shape[0]}")
        values = values[0]
        last = self._state.get(name)
        if last is None or last[0].shape != values.shape or last[2] != factor:
            fractions = _class_fractions(values[None], classes, factor, name)[0]
            self._state[name] = (values.copy(), fractions, factor)
            return fractions[None]
        previous, fractions, _ = last
        window = mask_window(values != previous)
        if window is not None:
            # Whole coarse cells: from the coarse row/col of the first change to that of the last.
            r0, c0 = window[0].start // factor, window[1].start // factor
            r1, c1 = (window[0].stop - 1) // factor + 1, (window[1].stop - 1) // factor + 1
            block = values[r0 * factor:r1 * factor, c0 * factor:c1 * factor]
            fractions[r0:r1, c0:c1] = _class_fractions(block[None], classes, factor, name)[0]
            previous[r0 * factor:r1 * factor, c0 * factor:c1 * factor] = block
        return fractions[None]


def downsample_labels(label, mask, factor: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Labels at the coarse resolution: the mean label of a coarse cell's masked fine cells.

    ``label`` (float) and ``mask`` (bool) are (B, R, C) arrays or CPU tensors; the fine grid
    is taken as padded with unmasked cells to a multiple of ``factor``. The coarse mask is
    true where any fine cell is masked; the coarse label is 0 where it is not.
    """
    label, mask = np.asarray(label, dtype=np.float32), np.asarray(mask, dtype=bool)
    means, count = _masked_means(label[:, None], mask, factor)
    return torch.from_numpy(means[:, 0]), torch.from_numpy(count > 0)


# --------------------------------------------------------------------------- prediction


def frontier_means(per_cell: np.ndarray, frontier_id_map, frontier_ids, downsample: int) -> np.ndarray:
    """Mean of coarse per-cell values over each frontier's fine cells.

    Parameters
    ----------
    per_cell : (V, Rc, Cc) array
        Values on the coarse grid.
    frontier_id_map : (R, C) int array
        Frontier id of each fine cell (0 = none).
    frontier_ids : (K,) ints
        The frontiers wanted, in output order.

    Returns
    -------
    (V, K) float64 array.
    """
    id_map = np.asarray(frontier_id_map)
    ids = np.asarray(frontier_ids, dtype=np.int64).reshape(-1)
    rows, cols = np.nonzero(id_map > 0)
    cell_ids = id_map[rows, cols].astype(np.int64)
    lookup = np.full(max(int(cell_ids.max(initial=0)), int(ids.max(initial=0))) + 1, -1, dtype=np.int64)
    lookup[ids] = np.arange(len(ids))
    slot = lookup[cell_ids]
    keep = slot >= 0
    slot, rows, cols = slot[keep], rows[keep], cols[keep]
    counts = np.bincount(slot, minlength=len(ids))
    if np.any(counts == 0):
        missing = ids[counts == 0][:5].tolist()
        raise NavkitError(f"frontier ids {missing} have no cells in frontier_id_map; pass the id map and ids of "
                          "one FrontierSet")
    values = np.asarray(per_cell, dtype=np.float64)[:, rows // downsample, cols // downsample]
    sums = np.stack([np.bincount(slot, weights=v, minlength=len(ids)) for v in values])
    return sums / counts[None, :]


def predict_frontiers(model: FrontierUNet, occupancy, semantic, goal_map, frontier_id_map, frontier_ids,
                      *, resolution: float | None = None, encoder: IncrementalEncoder | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P_S, R_S and R_E (metres) of every frontier in ``frontier_ids``, in that order.

    Parameters
    ----------
    model : FrontierUNet
    occupancy, semantic : (R, C) uint8
    goal_map : (2, R, C) float, metres
    frontier_id_map : (R, C) int
        Frontier id per cell (0 = none), e.g. ``FrontierSet.id_map``.
    frontier_ids : (K,) ints
    resolution : float, optional
        The map's resolution; checked against the one the model was trained for.
    encoder : IncrementalEncoder, optional
        Kept across the steps of one episode, it recounts the input only where the map
        changed (same input, less work).

    Returns
    -------
    ps, rs, re : (K,) float64 arrays; ps in [0, 1] (after the model's :class:`Calibration`), rs and re >= 0
        metres.
    """
    config = model.config
    if resolution is not None and not math.isclose(resolution, config.resolution, rel_tol=1e-6):
        raise NavkitError(f"the map has {resolution} m cells but the model was trained on {config.resolution} m "
                          "cells; build maps at the model's resolution")
    id_map = np.asarray(frontier_id_map)
    if id_map.shape != np.shape(occupancy):
        raise NavkitError(f"frontier_id_map shape {id_map.shape} must match occupancy {np.shape(occupancy)}")
    ids = np.asarray(frontier_ids, dtype=np.int64).reshape(-1)
    if ids.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    device = next(model.parameters()).device
    x = encode_inputs(occupancy, semantic, goal_map, config=config, frontier_mask=id_map > 0, device=device,
                      encoder=encoder, pad_multiple=2 ** config.depth)
    network = inference_model(model)
    with torch.inference_mode():
        out = symmetric_forward(network, x.contiguous(memory_format=torch.channels_last),  # already so: no copy
                                model.symmetries)[0]
    per_cell = torch.stack([torch.sigmoid(out[0]), out[1].clamp(min=0) * config.distance_scale,
                            out[2].clamp(min=0) * config.distance_scale]).cpu().numpy()
    ps, rs, re = frontier_means(per_cell, id_map, ids, config.downsample)
    return model.calibration.apply(ps), rs, re


# --------------------------------------------------------------------------- checkpoints


def save_checkpoint(path, model: FrontierUNet, *, config: ModelConfig | None = None, training: dict | None = None,
                    datasets=(), metrics: dict | None = None, optimizer_state: dict | None = None,
                    scheduler_state: dict | None = None, epoch: int = 0, overwrite: bool = True) -> Path:
    """Write a checkpoint of plain data atomically (see ``docs/artifacts.md``).

    ``config`` defaults to ``model.config``; ``training`` holds the training parameters,
    ``datasets`` the dataset paths seen, ``metrics`` the per-epoch history.
    """
    config = config or model.config
    payload = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "navkit_version": __version__,
        "config": config.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "training": dict(training or {}),
        "datasets": [str(p) for p in datasets],
        "metrics": dict(metrics or {}),
        "optimizer_state": optimizer_state,
        "scheduler_state": scheduler_state,
        "epoch": int(epoch),
        "calibration": model.calibration.to_dict(),
        "symmetries": int(model.symmetries),
    }
    path = Path(path)
    with atomic_path(path, overwrite=overwrite) as tmp:
        torch.save(payload, tmp)
    return path


def load_checkpoint(path, *, device=None) -> tuple[FrontierUNet, dict]:
    """Load a checkpoint written by :func:`save_checkpoint` (``weights_only=True``: no code runs).

    Returns the model (on ``device``, default :func:`select_device`, in eval mode) and a dict
    with ``config`` (a :class:`ModelConfig`), ``training``, ``datasets``, ``metrics``,
    ``optimizer_state``, ``scheduler_state``, ``epoch`` and ``navkit_version``.
    """
    path = Path(path)
    if not path.is_file():
        raise NavkitError(f"{path} does not exist; train a model first (navkit train)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types (UnpicklingError, RuntimeError, EOFError) for bad files
        raise NavkitError(f"{path} is not a navkit model checkpoint (torch cannot load it: {exc.__class__.__name__}); "
                          "pass a .pt file written by navkit train") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise NavkitError(f"{path} is not a navkit model checkpoint (a torch file of another kind); "
                          "pass a .pt file written by navkit train")
    if payload.get("format_version", 0) > CHECKPOINT_VERSION:
        raise NavkitError(f"{path} has checkpoint version {payload.get('format_version')}, newer than this navkit "
                          f"reads ({CHECKPOINT_VERSION}); upgrade navkit")
    try:
        config = ModelConfig.from_dict(payload["config"])
        model = FrontierUNet(config)
        model.load_state_dict(payload["state_dict"])
        model.calibration = Calibration.from_dict(payload.get("calibration"))
        model.symmetries = int(payload.get("symmetries", 1))  # older checkpoints: the plain network
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise NavkitError(f"{path} is not a complete navkit model checkpoint (its weights or settings do not "
                          f"fit the U-Net: {exc.__class__.__name__}); pass a .pt file written by navkit train") from None
    if model.symmetries not in SYMMETRY_COUNTS:
        raise NavkitError(f"{path} averages over {model.symmetries} grid symmetries, which is not one of "
                          f"{', '.join(map(str, SYMMETRY_COUNTS))}; refit it with navkit calibrate --symmetries 8")
    model.to(select_device() if device is None else torch.device(device))
    model.eval()
    info = {key: payload.get(key) for key in ("training", "datasets", "metrics", "optimizer_state",
                                              "scheduler_state", "epoch", "navkit_version", "provenance",
                                              "calibration")}
    info["config"] = config
    return model, info


def checkpoint_info(path) -> dict:
    """A checkpoint's configuration, training parameters, datasets and metrics as plain data
    (for ``navkit inspect model.pt``); weights and optimizer state are left out."""
    model, info = load_checkpoint(path, device="cpu")
    parameters = sum(p.numel() for p in model.parameters())
    return {"navkit_version": info["navkit_version"], "epoch": info["epoch"], "config": info["config"].to_dict(),
            "parameters": int(parameters), "training": info["training"], "datasets": info["datasets"],
            "metrics": info["metrics"], "provenance": info.get("provenance"),
            "calibration": model.calibration.to_dict(), "symmetries": int(model.symmetries)}


#: The model shipped with navkit (trained by the benchmark pipeline; see README "Results").
SHIPPED_MODEL = Path(__file__).resolve().parent / "data" / "model.pt"


def shipped_model_path() -> Path:
    """Path of the shipped model, or a NavkitError saying how to get a model when it is absent."""
    if not SHIPPED_MODEL.is_file():
        raise NavkitError("this navkit has no shipped model; train one (navkit train) and pass --model model.pt")
    return SHIPPED_MODEL
