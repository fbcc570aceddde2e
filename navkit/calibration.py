"""P_S calibration: Platt scaling of the network's success probability, fitted on validation
frontiers by maximum likelihood, and the reliability table that shows what it changed.

A model carries its :class:`Calibration` (saved in its checkpoint); the trainer fits it after
its last epoch and the calibrate stage refits it (:mod:`navkit.stages.calibrate`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from navkit.errors import NavkitError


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


def calibration_report(frontiers: dict, calibration: Calibration) -> dict:
    """The fitted calibration with the validation reliability before and after it: per P_S
    bin (0-0.1, ..., 0.9-1), the frontiers, mean predicted P_S and observed success rate."""
    raw = np.asarray(frontiers["ps"], dtype=float)
    labels = np.asarray(frontiers["ps_label"], dtype=float) > 0.5
    report = calibration.to_dict()
    for name, scores in (("raw", raw), ("calibrated", calibration.apply(raw))):
        bins = np.minimum((scores * 10).astype(int), 9)
        report[f"reliability_{name}"] = [
            {"bin": [b / 10, (b + 1) / 10], "frontiers": int((bins == b).sum()),
             "mean_ps": float(scores[bins == b].mean()), "success_rate": float(labels[bins == b].mean())}
            for b in range(10) if (bins == b).any()]
    return report


def calibrate(model, loader, *, device=None) -> dict:
    """Fit ``model.calibration`` (of a :class:`~navkit.model.FrontierUNet`) on ``loader``'s
    frontiers (Platt scaling, :func:`fit_calibration`) and return :func:`calibration_report`."""
    from navkit.training import validate

    frontiers: dict = {}
    validate(model, loader, device=device, frontiers=frontiers)  # raw P_S: validate ignores the calibration
    model.calibration = fit_calibration(frontiers["ps"], frontiers["ps_label"])
    return calibration_report(frontiers, model.calibration)
