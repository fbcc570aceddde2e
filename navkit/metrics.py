"""PointNav metrics, with habitat-lab's definitions (docs/design.md section 4).

For one episode: ``d0`` is the geodesic start-goal distance, ``L`` the summed Euclidean
length of the steps the agent actually took, ``d`` the geodesic distance to the goal left
at the end. Both geodesics are exact shortest paths through the navigable cells
(:mod:`navkit.shortest_path`), as Habitat's are on its navmesh: a distance field's few per
cent of excess in ``d0`` would lift every SPL by as much.

- Success = 1 if the agent called ``STOP`` and ``d < success_distance`` (0.2 m), else 0.
  Ending within reach without calling ``STOP`` (e.g. on the step limit) is no success.
- SPL = Success * d0 / max(d0, L).
- SoftSPL = max(0, 1 - d / d0) * d0 / max(d0, L). It does not need ``STOP``: an agent that
  got half way and ran out of steps scores on it.

:func:`summarize` averages them over episodes, in percent, with 95 % percentile-bootstrap
confidence intervals (:data:`BOOTSTRAP_RESAMPLES` resamples of the valid episodes, seeded,
so the same rows always give the same interval).
"""

from __future__ import annotations

import math

import numpy as np

from navkit.errors import NavkitError

SUCCESS_DISTANCE = 0.2
#: Habitat's PointNav step limit (eval's and label's ``--max-steps`` default).
MAX_STEPS = 500
METRICS = ("success", "spl", "softspl")
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0


def episode_metrics(*, called_stop: bool, d0: float, path_length: float, d_final: float,
                    success_distance: float = SUCCESS_DISTANCE) -> dict:
    """Success, SPL and SoftSPL of one episode (floats in [0, 1]).

    Parameters
    ----------
    called_stop : bool
        Whether the episode ended with the agent's ``STOP``.
    d0 : float
        Geodesic start-goal distance, metres (> 0).
    path_length : float
        Summed length of the steps taken, metres (>= 0).
    d_final : float
        Geodesic distance from the final position to the goal, metres (``inf`` allowed: the
        agent ended where the goal cannot be reached, which scores 0 on everything).
    success_distance : float
        Success radius, metres.

    Returns
    -------
    dict with ``success``, ``spl``, ``softspl``.

    Examples
    --------
    >>> episode_metrics(called_stop=True, d0=4.0, path_length=5.0, d_final=0.1)
    {'success': 1.0, 'spl': 0.8, 'softspl': 0.78}
    """
    for name, value in (("d0", d0), ("path_length", path_length)):
        if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)):
            raise NavkitError(f"{name} must be a finite number of metres, got {value!r}")
    if d0 <= 0:
        raise NavkitError(f"d0 must be positive (start and goal coincide?), got {d0}; drop the episode")
    if path_length < 0:
        raise NavkitError(f"path_length cannot be negative, got {path_length}")
    if d_final is None or math.isnan(d_final) or d_final < 0:
        raise NavkitError(f"d_final must be a non-negative distance in metres (inf allowed), got {d_final!r}")
    d0, path_length, d_final = float(d0), float(path_length), float(d_final)
    success = 1.0 if (bool(called_stop) and d_final < success_distance) else 0.0
    efficiency = d0 / max(d0, path_length)
    soft_success = max(0.0, 1.0 - d_final / d0)
    return {"success": success, "spl": success * efficiency, "softspl": soft_success * efficiency}


def is_valid(row: dict) -> bool:
    """Whether an episode row counts: not marked invalid, and every metric present and finite."""
    if row.get("valid", True) is False:
        return False
    for name in METRICS:
        value = row.get(name)
        if value is None:
            return False
        try:
            if not math.isfinite(float(value)):
                return False
        except (TypeError, ValueError):
            return False
    return True


def bootstrap_ci(values, *, confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """Percentile-bootstrap interval of the mean of ``values`` (same units as the values).

    Deterministic for a seed. One value gives the degenerate interval (v, v).

    Examples
    --------
    >>> bootstrap_ci([1.0, 1.0, 1.0])
    (1.0, 1.0)
    """
    values = np.asarray(values, dtype=float).ravel()
    if values.size == 0:
        raise NavkitError("cannot compute a confidence interval of no values")
    if not 0 < confidence < 1:
        raise NavkitError(f"confidence must lie in (0, 1), got {confidence}")
    n = values.size
    rng = np.random.default_rng(seed)
    means = np.empty(resamples)
    # Chunks keep the (chunk, n) index array small for thousands of episodes.
    chunk = max(1, 2_000_000 // n)
    for start in range(0, resamples, chunk):
        stop = min(resamples, start + chunk)
        means[start:stop] = values[rng.integers(0, n, size=(stop - start, n))].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    # Quantiles of sample means can miss the mean itself only by rounding; clamp so the
    # interval always holds it.
    mean = float(values.mean())
    return float(min(low, mean)), float(max(high, mean))


def summarize(rows, *, confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
              seed: int = BOOTSTRAP_SEED) -> dict:
    """Mean Success / SPL / SoftSPL over episodes, in percent, with bootstrap intervals.

    Parameters
    ----------
    rows : iterable of dict
        One per episode, holding ``success``, ``spl`` and ``softspl`` in [0, 1]. A row with
        ``valid`` false, or a metric missing or not finite, is an invalid episode: counted,
        left out of the means and intervals.

    Returns
    -------
    dict
        ``num_episodes``, ``num_valid``, ``num_invalid``, ``confidence``, ``ci_method``, and for
        each of ``success``, ``spl``, ``softspl`` a dict ``{"mean", "ci_low", "ci_high"}`` in
        percent (``None`` when no episode is valid).

    Examples
    --------
    >>> s = summarize([{"success": 1.0, "spl": 0.5, "softspl": 0.5}, {"valid": False}])
    >>> s["num_valid"], s["num_invalid"], s["spl"]["mean"]
    (1, 1, 50.0)
    """
    rows = list(rows)
    valid = [row for row in rows if is_valid(row)]
    summary = {
        "num_episodes": len(rows),
        "num_valid": len(valid),
        "num_invalid": len(rows) - len(valid),
        "confidence": confidence,
        "ci_method": f"percentile bootstrap over valid episodes, {resamples} resamples, seed {seed}",
    }
    for name in METRICS:
        if not valid:
            summary[name] = {"mean": None, "ci_low": None, "ci_high": None}
            continue
        values = 100.0 * np.array([float(row[name]) for row in valid])
        low, high = bootstrap_ci(values, confidence=confidence, resamples=resamples, seed=seed)
        summary[name] = {"mean": float(values.mean()), "ci_low": low, "ci_high": high}
    return summary
