"""P_S calibration: Platt scaling of the network's success probability, fitted on validation
frontiers by maximum likelihood, and the reliability table that shows what it changed.

A model carries its :class:`Calibration` (saved in its checkpoint); the trainer fits it after
its last epoch and the calibrate stage refits it (:mod:`navkit.stages.calibrate`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from navkit.errors import NavkitError

#: The box :func:`fit_calibration` searches: a fitted ``scale`` or ``bias`` on its edge (see
#: :meth:`Calibration.at_bound`) is a degenerate fit, not a maximum of the likelihood.
SCALE_BOUNDS = (1e-3, 100.0)
BIAS_BOUNDS = (-50.0, 50.0)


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

    def at_bound(self) -> list[str]:
        """The parameters (``"scale"``, ``"bias"``) that lie on the edge of the box
        :func:`fit_calibration` searches (:data:`SCALE_BOUNDS`, :data:`BIAS_BOUNDS`): the fit
        stopped there, where the likelihood still rose beyond it. The identity is inside."""
        return [name for name, value, bounds in (("scale", self.scale, SCALE_BOUNDS), ("bias", self.bias, BIAS_BOUNDS))
                if any(math.isclose(value, bound, rel_tol=1e-9, abs_tol=1e-12) for bound in bounds)]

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
    if constant_scores(ps):
        # Every score the same: the likelihood depends on scale * z + bias alone, so any point
        # of a line maximises it and the search would stop wherever it met the line. Keep the
        # scale at 1 and fit the bias to the frontiers' success rate.
        rate = positives / labels.size
        bias = float(np.clip(math.log(rate / (1 - rate)) - z[0], *BIAS_BOUNDS))
        return Calibration(bias=bias, frontiers=int(labels.size), nll_before=_bernoulli_nll(ps, labels),
                           nll_after=_bernoulli_nll(_sigmoid(z + bias), labels))

    def objective(params):
        a, b = params
        q = _sigmoid(a * z + b)
        residual = q - labels  # d NLL / d (a z + b)
        return _bernoulli_nll(q, labels), np.array([np.mean(residual * z), np.mean(residual)])

    result = minimize(objective, np.array([1.0, 0.0]), jac=True, method="L-BFGS-B",
                      bounds=[SCALE_BOUNDS, BIAS_BOUNDS])
    a, b = (float(v) for v in result.x)
    return Calibration(scale=a, bias=b, frontiers=int(labels.size), nll_before=_bernoulli_nll(ps, labels),
                       nll_after=_bernoulli_nll(_sigmoid(a * z + b), labels))


def separated(ps, labels) -> bool:
    """Whether one threshold on ``ps`` puts every positive of ``labels`` on one side and every
    negative on the other (ties on the threshold allowed, not every score on it): then no
    finite Platt scale maximises the likelihood, which rises as the scale grows (or, the wrong
    way round, falls below 0), and :func:`fit_calibration` stops wherever its search does
    (on :data:`SCALE_BOUNDS`, or short of it once the likelihood is flat). Scores all equal
    (after the clipping of the logit) separate nothing: they leave the scale undetermined."""
    z = _logit(np.asarray(ps, dtype=np.float64).reshape(-1))
    labels = np.asarray(labels, dtype=np.float64).reshape(-1) > 0.5
    positive, negative = z[labels], z[~labels]
    if not positive.size or not negative.size or z.min() == z.max():
        return False
    return bool(negative.max() <= positive.min() or positive.max() <= negative.min())


def constant_scores(ps) -> bool:
    """Whether every score of ``ps`` is the same after the clipping of the logit (at least two
    of them): P_S then tells no frontier from another, and :func:`fit_calibration` can fit only
    the bias, to their success rate."""
    z = _logit(np.asarray(ps, dtype=np.float64).reshape(-1))
    return bool(z.size > 1 and z.min() == z.max())


def calibration_report(frontiers: dict, calibration: Calibration) -> dict:
    """The calibration fitted on ``frontiers`` with the validation reliability before and after
    it: per P_S bin (0-0.1, ..., 0.9-1), the frontiers, mean predicted P_S and observed success
    rate. Also ``at_bound`` (:meth:`Calibration.at_bound`: the parameters on the edge of the
    fit's box), ``separated`` (a fitted calibration whose frontiers P_S separates perfectly,
    :func:`separated`) and ``constant`` (a fitted calibration of frontiers whose P_S is all the
    same, :func:`constant_scores`): each makes the fit degenerate, :func:`degenerate_fit_warning`."""
    raw = np.asarray(frontiers["ps"], dtype=float)
    labels = np.asarray(frontiers["ps_label"], dtype=float) > 0.5
    report = calibration.to_dict()
    report["at_bound"] = calibration.at_bound()
    report["separated"] = calibration.nll_before is not None and separated(raw, labels)
    report["constant"] = calibration.nll_before is not None and constant_scores(raw)
    for name, scores in (("raw", raw), ("calibrated", calibration.apply(raw))):
        bins = np.minimum((scores * 10).astype(int), 9)
        report[f"reliability_{name}"] = [
            {"bin": [b / 10, (b + 1) / 10], "frontiers": int((bins == b).sum()),
             "mean_ps": float(scores[bins == b].mean()), "success_rate": float(labels[bins == b].mean())}
            for b in range(10) if (bins == b).any()]
    return report


def degenerate_fit_warning(report: dict, *, keep=None) -> str | None:
    """The warning (to follow ``navkit: warning: ``) for the :func:`calibration_report`
    ``report`` of a degenerate fit (``at_bound``, ``separated`` or ``constant``), or None for a
    sound one. ``keep``: the checkpoint left as it was before the fit, offered instead of it."""
    names = list(report.get("at_bound") or ())
    frontiers = report.get("frontiers", 0)
    if report.get("constant"):
        return (f"the model's P_S is the same on all {frontiers} frontiers the calibration was fitted on: it "
                "tells none from another, so only the bias was fitted (to their success rate); train the model "
                "further" + (f", or keep using {keep}, left as it was" if keep else " before planning with it"))
    if not names and not report.get("separated"):
        return None
    if names:
        head = (f"the P_S calibration fitted on {frontiers} frontiers reached the bound of its "
                + " and ".join(f"{name} ({report[name]:g})" for name in names))
    else:
        head = f"the P_S calibration fitted on {frontiers} frontiers is degenerate"
    flat = "scale" in names and report["scale"] < 1.0  # its lower bound: P_S' hardly depends on P_S
    if report.get("separated"):
        # At the lower bound of the scale, the positives are the frontiers of lowest P_S.
        why = ("P_S separates their successes from their failures perfectly"
               + (" but the wrong way round" if flat else "") + ", so no finite scale fits them best")
    else:
        why = "the likelihood still rose beyond it"
    effect = "nearly a constant" if flat else "close to a step from 0 to 1"
    advice = ("calibrate on more validation samples (navkit label more trials)"
              + (f", or keep using {keep}, left as it was" if keep else " before planning with this model"))
    return f"{head}: {why}, and P_S' is {effect}, not a probability; {advice}"


def calibrate(model, loader, *, device=None, progress: bool = False, desc: str = "calibrate") -> dict:
    """Fit ``model.calibration`` (of a :class:`~navkit.model.FrontierUNet`) on ``loader``'s
    frontiers (Platt scaling, :func:`fit_calibration`) and return :func:`calibration_report`.
    ``progress`` draws a tqdm bar (labelled ``desc``) over the batches on stderr; off by default,
    as the trainer calls this inside its own run (the calibrate stage turns it on)."""
    from tqdm import tqdm

    from navkit.training import validate

    frontiers: dict = {}
    batches = tqdm(loader, desc=desc, unit="batch", disable=not progress)
    validate(model, batches, device=device, frontiers=frontiers)  # raw P_S: validate ignores the calibration
    model.calibration = fit_calibration(frontiers["ps"], frontiers["ps_label"])
    return calibration_report(frontiers, model.calibration)
