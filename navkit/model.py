"""The frontier-property U-Net and its checkpoints: P_S, R_S and R_E for every cell of a
partial map's coarse grid (docs/design.md section 4).

The network's input is made by :func:`navkit.model_inputs.encode_inputs` (class fractions and
goal offsets on cells ``downsample`` times coarser than the 5 cm map), and its per-cell output is
read per frontier by :func:`navkit.model_inputs.predict_frontiers`. The U-Net itself is fully
convolutional and pads its input (as unknown) to a multiple of ``2 ** depth`` internally and
crops the output back, so it runs on the whole map, whatever its size: there is no crop, and
every frontier, wherever it lies, gets a prediction.

Defaults (``ModelConfig()``): downsample 4, base width 16, depth 3 (0.49 M parameters; the
bottleneck sees about 14 m of map). They were chosen for CPU training on two cores: one
forward and backward pass of a 480 x 480 map costs about 50 ms of one core
(``bench/bench_train.py``); depth 4 costs 40 % more for a wider view.

Outputs per coarse cell: a P_S logit, and R_S, R_E as distance / ``distance_scale``. A model
carries two inference settings beside its weights: its P_S :class:`~navkit.calibration.Calibration`
and the grid symmetries its predictions are averaged over (:func:`symmetric_forward`). It may
also carry the LSP planner's settings chosen for it on validation episodes (``navkit tune``:
:data:`PLANNER_SETTINGS`), which ``navkit eval --planner lsp``, ``navkit plan`` and ``navkit label
--planner lsp`` take (eval unless told otherwise); training and recalibrating drop them, as they were chosen for other estimates.

Checkpoints are plain data (dicts, lists, numbers, strings, tensors) loaded with
``torch.load(..., weights_only=True)``; the layout is in ``docs/artifacts.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn
from torch.nn import functional as F

from navkit import __version__
from navkit.artifacts import atomic_path
from navkit.calibration import Calibration
from navkit.errors import BadArgument, NavkitError
from navkit.grid import RESOLUTION
from navkit.model_inputs import GOAL_CHANNELS, INPUT_CHANNELS
from navkit.semantics import NUM_CLASSES

OUTPUT_CHANNELS = 3  # P_S logit, R_S / scale, R_E / scale


#: The LSP planner settings a checkpoint may carry (``navkit tune``), with the least value each
#: takes: the P_S logit shift, the R_E cap (m), the detour bound, the travel budget and the
#: steps per decision of :class:`navkit.planners.LSPPlanner`.
PLANNER_SETTINGS = {"ps_bias": None, "max_re": 0.0, "max_detour": 0.0, "fallback_after": 1.0, "replan_every": 1.0}
#: Those of :data:`PLANNER_SETTINGS` that count steps: whole numbers only.
WHOLE_SETTINGS = ("replan_every",)

CHECKPOINT_FORMAT = "navkit.frontier_unet"
CHECKPOINT_VERSION = 1


#: The most trained parameters a :class:`ModelConfig` may have: 100 times the default U-Net's
#: 0.49 M, about 200 MB of weights (``train --depth 12`` would ask for billions).
MAX_PARAMETERS = 50_000_000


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
        if self.parameter_count > MAX_PARAMETERS:  # before the network is built, or memory runs out
            raise NavkitError(f"a U-Net of depth {self.depth} and width {self.base_channels} has "
                              f"{self.parameter_count / 1e6:,.0f} M parameters, over navkit's limit of "
                              f"{MAX_PARAMETERS // 1_000_000} M (the default has 0.49 M); choose a smaller depth or width (train --depth, --width)")

    @property
    def parameter_count(self) -> int:
        """The trained parameters of a :class:`FrontierUNet` of this configuration, counted from
        its layers without building it (3x3 convolutions and batch norm in each double
        convolution, 2x2 transposed convolutions up, a 1x1 head)."""
        def double(c_in, c_out):
            return 9 * c_in * c_out + 9 * c_out * c_out + 4 * c_out

        widths = [int(self.base_channels) * 2 ** i for i in range(int(self.depth) + 1)]
        total = double(self.in_channels, widths[0]) + widths[0] * OUTPUT_CHANNELS + OUTPUT_CHANNELS
        for small, large in zip(widths, widths[1:]):
            total += double(small, large) + 4 * large * small + small + double(2 * small, small)
        return total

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



class FrontierUNet(nn.Module):
    """A plain U-Net on the coarse input of :func:`navkit.model_inputs.encode_inputs`.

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
        #: P_S calibration applied by :func:`~navkit.model_inputs.predict_frontiers` (not a trained parameter).
        self.calibration = Calibration()
        #: Grid symmetries :func:`~navkit.model_inputs.predict_frontiers` averages the network over (1, 4 or 8; see
        #: :func:`symmetric_forward`); an inference setting, like the calibration.
        self.symmetries = 1
        #: The LSP planner's settings chosen for this model on validation episodes by ``navkit tune``
        #: (some of :data:`PLANNER_SETTINGS`; empty: the planner's defaults), and how they were chosen.
        self.planner_settings: dict = {}
        self.planner_tuning: dict | None = None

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


def check_planner_settings(settings) -> dict:
    """``settings`` (a mapping of some of :data:`PLANNER_SETTINGS` to numbers) as a plain dict of
    floats, or a :class:`~navkit.errors.BadArgument` naming what is wrong."""
    if not isinstance(settings, dict):
        raise BadArgument(f"must be a mapping of planner settings, got {type(settings).__name__}", "planner")
    checked = {}
    for key, value in settings.items():
        if key not in PLANNER_SETTINGS:
            raise BadArgument(f"{key} is not a planner setting; name some of {', '.join(PLANNER_SETTINGS)}", "planner")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value or abs(value) == float("inf"):
            raise BadArgument(f"{key} must be a finite number, got {value!r}", "planner")
        least = PLANNER_SETTINGS[key]
        if least is not None and value < least:
            raise BadArgument(f"{key} must be at least {least:g}, got {value:g}", "planner")
        if key in WHOLE_SETTINGS and not float(value).is_integer():
            raise BadArgument(f"{key} must be a whole number of steps, got {value:g}", "planner")
        checked[key] = float(value)
    return checked


def check_symmetries(symmetries) -> int:
    """``symmetries`` as an int, or a NavkitError when it is not one of :data:`SYMMETRY_COUNTS`."""
    if symmetries not in SYMMETRY_COUNTS:
        raise NavkitError(f"symmetries must be one of {', '.join(map(str, SYMMETRY_COUNTS))}, got {symmetries}")
    return int(symmetries)


def transform_input(x: torch.Tensor, k: int) -> torch.Tensor:
    """Network input ``x`` (B, 46, h, w) under grid symmetry ``k`` (0..7), as
    :func:`navkit.training.dihedral` moves a sample: bit 4 transposes (swaps x and z), bit 2 flips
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
    operations a step; :func:`~navkit.model_inputs.predict_frontiers` uses it. The copy is cached on ``model`` and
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


def select_device(preferred=None) -> torch.device:
    """``preferred`` (a torch device or its name: ``cpu``, ``cuda``, ``cuda:1``) if given and not
    ``auto``, else CUDA when available, else the CPU. A CUDA device this machine lacks is refused.

    >>> select_device("cpu"), select_device("auto").type in ("cpu", "cuda")
    (device(type='cpu'), True)
    """
    if preferred is None or (isinstance(preferred, str) and preferred == "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(preferred)
    except (RuntimeError, TypeError):
        raise BadArgument(f"{{device}} {preferred!r} is not a torch device; use auto, cpu, cuda or cuda:N",
                          "device", options=["device"]) from None
    if device.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if (device.index or 0) >= count:
            raise BadArgument(f"{{device}} {preferred} is not available here (torch sees {count} CUDA "
                              f"GPU{'s' if count != 1 else ''}); use {{device}} auto or cpu", "device", options=["device"])
    return device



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
        "planner": check_planner_settings(model.planner_settings),
        "planner_tuning": model.planner_tuning,
    }
    path = Path(path)
    with atomic_path(path, overwrite=overwrite) as tmp:
        torch.save(payload, tmp)
    return path


def non_finite_tensors(model) -> list[str]:
    """The names of ``model``'s floating-point weights and buffers that hold NaN or inf."""
    return [name for name, value in model.state_dict().items()
            if value.is_floating_point() and not bool(torch.isfinite(value).all())]


def load_checkpoint(path, *, device=None) -> tuple[FrontierUNet, dict]:
    """Load a checkpoint written by :func:`save_checkpoint` (``weights_only=True``: no code runs).

    Returns the model (on ``device``, default :func:`select_device`, in eval mode) and a dict
    with ``config`` (a :class:`ModelConfig`), ``training``, ``datasets``, ``metrics``,
    ``optimizer_state``, ``scheduler_state``, ``epoch`` and ``navkit_version``.
    """
    path = Path(path)
    if path.is_dir():
        raise NavkitError(f"{path} is a folder, not a model checkpoint; pass the .pt file navkit train wrote")
    if not path.is_file():
        raise NavkitError(f"{path} does not exist; train a model first (navkit train)")
    try:
        import warnings

        with warnings.catch_warnings():  # torch warns of a plain pickle before refusing it: the error says it
            warnings.simplefilter("ignore", UserWarning)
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
        model.planner_settings = check_planner_settings(payload.get("planner") or {})
        model.planner_tuning = payload.get("planner_tuning")
    except BadArgument as exc:
        raise NavkitError(f"{path} carries planner settings navkit cannot use ({exc}); delete its 'planner' entry "
                          "or tune the model it was made from again (navkit tune)") from None
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise NavkitError(f"{path} is not a complete navkit model checkpoint (its weights or settings do not "
                          f"fit the U-Net: {exc.__class__.__name__}); pass a .pt file written by navkit train") from None
    damaged = non_finite_tensors(model)
    if damaged:  # every prediction would be NaN: LSP would plan on garbage, validate report nonsense
        raise NavkitError(f"{path} holds weights that are not finite (NaN or inf, in {len(damaged)} tensors such as "
                          f"{damaged[0]}): its training diverged; train it again with a lower --lr")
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


def unfinished_training(info: dict) -> tuple[int, int] | None:
    """``(epoch, epochs)`` of a checkpoint whose training stopped before its last epoch (a
    killed or interrupted ``navkit train``: the checkpoint of each finished epoch is kept, and
    the P_S calibration is fitted only after the last); None for a finished one.

    >>> unfinished_training({"epoch": 1, "training": {"epochs": 4}})
    (1, 4)
    >>> unfinished_training({"epoch": 4, "training": {"epochs": 4}}) is None
    True
    """
    if (info.get("metrics") or {}).get("calibration"):  # calibrated since (navkit calibrate): meant for use
        return None
    epochs, epoch = (info.get("training") or {}).get("epochs"), info.get("epoch")
    if isinstance(epochs, int) and isinstance(epoch, int) and epoch < epochs:
        return epoch, epochs
    return None


def finish_training_hint(info: dict) -> str:
    """How to finish the training run of an unfinished checkpoint (:func:`unfinished_training`):
    a fine-tune (``train --init``) resumes with ``--resume`` in place of ``--init``."""
    if (info.get("training") or {}).get("init"):
        return "rerun its navkit train command with --resume in place of --init"
    return "rerun its navkit train command with --resume"


def checkpoint_info(path) -> dict:
    """A checkpoint's configuration, training parameters, datasets and metrics as plain data
    (for ``navkit inspect model.pt``); weights and optimizer state are left out."""
    model, info = load_checkpoint(path, device="cpu")
    parameters = sum(p.numel() for p in model.parameters())
    return {"navkit_version": info["navkit_version"], "epoch": info["epoch"], "config": info["config"].to_dict(),
            "parameters": int(parameters), "training": info["training"], "datasets": info["datasets"],
            "metrics": info["metrics"], "provenance": info.get("provenance"),
            "calibration": model.calibration.to_dict(), "symmetries": int(model.symmetries),
            "planner": dict(model.planner_settings), "planner_tuning": model.planner_tuning}


#: The model shipped with navkit (the benchmark pipeline's, fine-tuned on real and generated floors; README "Results").
SHIPPED_MODEL = Path(__file__).resolve().parent / "data" / "model.pt"


def shipped_model_path() -> Path:
    """Path of the shipped model, or a NavkitError saying how to get a model when it is absent."""
    if not SHIPPED_MODEL.is_file():
        raise NavkitError("this navkit has no shipped model; train one (navkit train) and pass {model} model.pt",
                          options=["model"])
    return SHIPPED_MODEL


def require_checkpoint(path, argument: str, *, device=None) -> tuple[FrontierUNet, dict]:
    """:func:`load_checkpoint` for the stage argument ``argument``: a file that is not a readable
    navkit model checkpoint is refused with a message that names the argument first
    (``init model.txt is not a navkit model checkpoint ...``; the CLI shows ``--init``)."""
    try:
        return load_checkpoint(path, device=device)
    except NavkitError as exc:
        raise NavkitError("{" + argument + "} " + str(exc), options=[argument]) from None
