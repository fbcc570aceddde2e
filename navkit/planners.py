"""High-level planners: one small protocol, three implementations (docs/design.md section 4).

Each step the closed loop hands a planner a :class:`PlanningContext` (the current map, the
robot and the goal) and gets back a :class:`Decision`: the point the local planner should
head for, whether unknown space may be crossed on the way, and what was chosen and why.

- :class:`OptimisticPlanner`: unknown space counts as free; head straight for the goal along
  the shortest such path (the frontier it crosses is recorded as the subgoal).
- :class:`LSPPlanner`: Learning over Subgoals; the U-Net estimates P_S, R_S, R_E of every
  reachable frontier and the exact expected-cost programme picks the frontier to visit.
- :class:`KnownMapPlanner`: plans on the full ground-truth map, the upper bound a reader
  compares with.
- :class:`TruthLSPPlanner` (``lsp-truth``): LSP with ground-truth frontier properties, a
  diagnostic of how much of LSP's cost is the network's.

Planners are constructed with explicit parameters (never a CLI object) and chosen by name in
:func:`make_planner`. LSP's known-space distances are :mod:`navkit.frontier_distances`'s, its
network estimates on large maps :mod:`navkit.prediction_cache`'s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from navkit.errors import NavkitError
from navkit.frontier_distances import (FIELD_FACTOR, FrontierFieldCache, coarse_passable, frontier_distances,
                                       near_value, robot_distances, window_connected)
from navkit.geometry import AGENT, AgentSpec
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec, known_traversable, nearest_cell
from navkit.prediction_cache import CROP_CELLS, FrontierPredictionCache


@dataclass
class PlanningContext:
    """What a planner sees at one step."""

    occupancy: np.ndarray
    semantic: np.ndarray
    grid: GridSpec
    position: np.ndarray
    yaw: float
    goal_xz: tuple[float, float]
    step: int = 0


@dataclass
class Decision:
    """A planner's choice for one step."""

    target_xz: tuple[float, float]
    unknown_is_free: bool
    subgoal_xz: tuple[float, float] | None = None
    reason: str = ""
    occupancy: np.ndarray | None = None  # plan on this map instead of the built one (known-map oracle)
    info: dict = field(default_factory=dict)


class Planner(Protocol):
    name: str

    def reset(self, *, gt=None, agent: AgentSpec | None = None) -> None: ...

    def plan(self, context: PlanningContext) -> Decision: ...


class OptimisticPlanner:
    """Treat unknown space as free and go for the goal (the paper's baseline)."""

    name = "optimistic"

    def reset(self, *, gt=None, agent=None) -> None:
        pass

    def plan(self, context: PlanningContext) -> Decision:
        return Decision(target_xz=tuple(context.goal_xz), unknown_is_free=True, reason="optimistic")


class KnownMapPlanner:
    """Shortest path on the full ground-truth map (an upper bound, not a navigation method)."""

    name = "known"

    def __init__(self):
        self._occupancy = None

    def reset(self, *, gt=None, agent=None) -> None:
        if gt is None:
            raise NavkitError("the known-map planner needs the scene's ground-truth maps")
        # The true occupancy (no geometry counts as an obstacle): the local planner inflates it by
        # the agent radius itself, as it does the built map.
        self._occupancy = np.where(gt.occupancy == FREE, FREE, OCCUPIED).astype(np.uint8)

    def plan(self, context: PlanningContext) -> Decision:
        return Decision(target_xz=tuple(context.goal_xz), unknown_is_free=False, reason="known map",
                        occupancy=self._occupancy)


def _check_lsp_inflation(inflation_cells: int) -> int:
    if inflation_cells < 1:
        # The frontier-to-frontier fields march at half resolution, where an obstacle band
        # of fewer than 3 cells opens even along a straight wall (coarse_passable).
        raise NavkitError(f"the lsp planner needs inflation_cells >= 1, got {inflation_cells}")
    return int(inflation_cells)


#: Metres added to the detour bound of :class:`LSPPlanner` (``max_detour``), so that near
#: the goal, where every route is short, frontiers a few cells apart are not told apart.
DETOUR_SLACK_M = 1.0


class PSNoise:
    """A wrong P_S, for robustness studies: each frontier's P_S is moved in logit space by
    ``sigma`` times a smooth unit-variance Gaussian field over the floor, read at the
    frontier's subgoal cell. The field (correlation length ``length`` m) is drawn once an
    episode, seeded by the goal and where the robot first weighs frontiers, so the same
    episode gets the same field and a region is consistently over- or under-rated, as
    a network's errors are, instead of flickering from one step to the next. P_S is clipped
    to [0.01, 0.99] before the shift: a true P_S of 0 or 1 can then be made wrong.

    A true P_S of 1 (0.99, logit 4.6) reads below one half where the field is below -4.6 /
    ``sigma``: almost nowhere for ``sigma`` 1, on 1 % of the floor for 2, on 6 % for 3.
    """

    CLIP = 0.01

    def __init__(self, sigma: float, *, length: float = 5.0, seed: int = 0):
        if not sigma >= 0 or not length > 0:
            raise NavkitError(f"P_S noise needs sigma >= 0 and length > 0, got {sigma} and {length}")
        self.sigma, self.length, self.seed = float(sigma), float(length), int(seed)
        self._coefficients = None  # the episode's field (spline coefficients), drawn when first read

    def reset(self) -> None:
        self._coefficients = None

    def _draw(self, context: "PlanningContext") -> None:
        import zlib

        grid = context.grid
        key = f"{self.seed} {context.position[0]:.2f} {context.position[2]:.2f} {context.goal_xz[0]:.2f} " \
              f"{context.goal_xz[1]:.2f}"
        rng = np.random.default_rng(zlib.crc32(key.encode()))
        x0, z0 = grid.cell_centre(0, 0)
        x1, z1 = grid.cell_centre(grid.shape[0] - 1, grid.shape[1] - 1)
        self._origin = np.array([min(x0, x1), min(z0, z1)]) - 2 * self.length
        n = np.ceil((np.abs([x1 - x0, z1 - z0]) + 4 * self.length) / self.length).astype(int) + 1
        # Cubic-spline interpolation of white noise has less than unit variance: measure it on
        # a fine sample of the lattice's interior and scale to one.
        from scipy import ndimage

        self._coefficients = ndimage.spline_filter(rng.standard_normal(n), order=3)
        u = np.stack(np.meshgrid(*(np.linspace(2, m - 3, 8 * (m - 5) + 1) for m in n), indexing="ij")).reshape(2, -1)
        self._scale = 1.0 / float(np.std(ndimage.map_coordinates(self._coefficients, u, order=3, prefilter=False)))

    def field(self, context: "PlanningContext", xz) -> np.ndarray:
        """The field's values at world points ``xz`` (K, 2) of this episode."""
        from scipy import ndimage

        if self._coefficients is None:
            self._draw(context)
        u = ((np.asarray(xz, float) - self._origin) / self.length).T
        return self._scale * ndimage.map_coordinates(self._coefficients, u, order=3, prefilter=False, mode="nearest")

    def apply(self, ps, frontiers, context: "PlanningContext") -> np.ndarray:
        """``ps`` of ``frontiers`` with the noise added."""
        cells = np.array([f.subgoal_cell for f in frontiers])
        xz = np.stack(context.grid.cell_centre(cells[:, 0], cells[:, 1]), axis=1)
        return shift_logit(ps, self.sigma * self.field(context, xz))


#: :class:`LSPPlanner`'s ``ps_bias`` clips P_S to [BIAS_CLIP, 1 - BIAS_CLIP] before the shift:
#: finite logits, and every P_S of a network moves by the whole shift unless it lies within
#: 1e-6 of 0 or 1.
BIAS_CLIP = 1e-6


def shift_logit(ps, shift, *, clip: float = PSNoise.CLIP) -> np.ndarray:
    """``ps`` with ``shift`` (a number, or one per P_S) added to their logits, clipped to
    [``clip``, 1 - ``clip``] first so that a P_S of 0 or 1 moves too."""
    p = np.clip(np.asarray(ps, float), clip, 1 - clip)
    return 1.0 / (1.0 + np.exp(-(np.log(p / (1 - p)) + np.asarray(shift, float))))


class TravelBudget:
    """How far the robot has gone, against ``factor`` times the straight line from where it
    first planned to the goal (:class:`LSPPlanner`'s ``fallback_after``). :meth:`spent` is
    called once a decision with that decision's context; positions between two calls add their
    straight-line step, so the distance is the path's when called every step."""

    def __init__(self, factor: float):
        self.factor = float(factor)
        self.reset()

    def reset(self) -> None:
        self.budget = None
        self.travelled = 0.0
        self._last = None

    def spent(self, context: PlanningContext) -> bool:
        here = np.array([context.position[0], context.position[2]], float)
        if self._last is None:
            self.budget = self.factor * float(np.hypot(*(here - np.asarray(context.goal_xz, float))))
        else:
            self.travelled += float(np.hypot(*(here - self._last)))
        self._last = here
        return self.travelled > self.budget


class LSPPlanner:
    """Learning over Subgoals with the frontier-property U-Net.

    Every step: when the goal is reachable through known free space, go to it. Otherwise
    extract the reachable frontiers, predict P_S, R_S, R_E for each with the model, compute
    known-space distances robot->frontier and frontier->frontier, and head for the first
    frontier of the ordering with the least expected cost (:func:`navkit.expected_cost.best_ordering`).
    R_S is never taken below the straight-line distance from the frontier to the goal
    (:func:`straight_line_to_goal`). With more than ``max_frontiers`` (default 14) frontiers,
    the most promising are kept by :func:`navkit.expected_cost.select_frontiers` (least
    single-frontier expected cost D + P_S R_S + (1 - P_S) R_E per unit of P_S) and the decision
    says so (``truncated``). 14 keeps the exact programme at about 5.5 ms a step; up to 16 is
    allowed.

    ``ps_noise`` > 0 makes the P_S estimates wrong on purpose (:class:`PSNoise`, correlation
    length ``ps_noise_length`` m): how much a miscalibrated P_S costs.

    ``max_detour`` (None: off) bounds what a wrong estimate can cost one decision: LSP heads
    only for a frontier whose optimistic route, the known-space distance to it plus the
    straight line on to the goal, is at most ``1 + max_detour`` times the shortest such route
    over the frontiers (plus :data:`DETOUR_SLACK_M`). The best ordering is searched among
    those that start with such a frontier (the others may still come later in it), so with
    right estimates LSP keeps any choice within the bound, and with wrong ones it cannot
    head off further than that from where optimism would go.

    ``fallback_after`` (None: off) bounds a run of wrong decisions, which a bound per decision
    cannot: once the robot has travelled ``fallback_after`` times the straight-line distance
    from where it first planned to the goal, LSP plans as :class:`OptimisticPlanner` does for
    the rest of the episode (each such decision's ``info["fallback"]`` is ``"budget"``, so an
    episode's ``fallbacks`` count them). Optimism explores until it gets there; by then the
    episode's SPL is at most d0 over the budget, so a budget costs little where LSP is right
    and turns a wandering run into a late success.

    ``max_re`` (None: off) caps each frontier's R_E at that many metres. R_E is the cost of a
    frontier that fails: a tour of every room beyond it and back. On large floors a dead-end
    wing's tour runs to hundreds of metres and the network misses it by as much, and in
    (1 - P_S) R_E such an estimate turns a small P_S error into a frontier ruled out (a good one
    read at P_S 0.2) or a detour kept (a bad one read at 0.5). The robot replans every step and
    turns back long before it has toured a wing, so a cap bounds what one wrong estimate
    weighs. With true estimates (P_S 0 or 1) a cap changes nothing while some frontier leads to
    the goal: that frontier comes first in the best ordering whatever the others' R_E.

    ``ps_bias`` (None: off) adds that much to each P_S's logit (P_S clipped to
    [:data:`BIAS_CLIP`, 1 - BIAS_CLIP] first), after the model's calibration and any noise: a prior
    towards optimism where positive. A calibration fitted to pooled frontiers is not what a
    decision needs: a failed frontier costs the replanning robot less than its R_E, a tour of
    every room beyond it, and the cost of wrongly ruling out the goal's frontier is a long
    detour. As the bias grows, LSP approaches the optimistic choice (every P_S near 1: the
    least D + R_S).

    ``estimate_once`` (default off) has the network estimate each frontier once and keeps the
    estimate while the frontier's cells stay the same, however the map around it fills in, as
    the field's LSP planners set a subgoal's properties once (:class:`FrontierPredictionCache`
    ``once``). The network's decoder then runs only for new or changed frontiers, and not at
    all on a step that has none; an estimate is what the network said when its frontier last
    changed, not what it would say of the map now.

    ``replan_every`` (default 1: every step, as the paper's planner) makes a new decision on
    one step in that many: on the steps between, a frontier decision is kept (its target, as
    the local planner was given it) and nothing is estimated, marched or searched, so such a
    step costs what an optimistic step costs; what the robot saw reaches the decision up to
    ``replan_every - 1`` steps later. Goal and fallback decisions are never kept. ``held``
    counts the steps a decision was kept.

    The obstacle inflation of its reachability and known-space distances is ``inflation_cells``
    where given, else the robot's radius in cells of the map's grid (the ``agent`` of
    :meth:`reset`, Habitat's by default: 2 cells on 5 cm cells).
    """

    name = "lsp"

    def __init__(self, model, *, inflation_cells: int | None = None, min_frontier_size: int = 3,
                 max_frontiers: int = 14, ps_noise: float = 0.0, ps_noise_length: float = 5.0,
                 max_detour: float | None = None, fallback_after: float | None = None,
                 max_re: float | None = None, ps_bias: float | None = None, estimate_once: bool = False,
                 replan_every: float | None = None):
        from navkit.expected_cost import MAX_EXACT_FRONTIERS

        if not 1 <= max_frontiers <= MAX_EXACT_FRONTIERS:
            raise NavkitError(f"max_frontiers must lie in 1..{MAX_EXACT_FRONTIERS} (the exact search's limit), "
                              f"got {max_frontiers}")
        if inflation_cells is not None:
            _check_lsp_inflation(inflation_cells)
        self.model = model
        #: The inflation given (None: derived from :attr:`agent` and the grid, :meth:`inflation_for`).
        self.inflation_cells = inflation_cells
        self.agent = AGENT
        self.min_frontier_size = min_frontier_size
        self.max_frontiers = max_frontiers
        self.noise = PSNoise(ps_noise, length=ps_noise_length) if ps_noise > 0 else None
        if max_detour is not None and not max_detour >= 0:
            raise NavkitError(f"max_detour must be >= 0 (or None: no bound), got {max_detour}")
        self.max_detour = max_detour
        if fallback_after is not None and not fallback_after >= 1:
            raise NavkitError(f"fallback_after must be >= 1 (no path is shorter than the straight line), "
                              f"got {fallback_after}")
        self.fallback_after = fallback_after
        self._travel = TravelBudget(fallback_after) if fallback_after is not None else None
        if max_re is not None and not max_re >= 0:
            raise NavkitError(f"max_re must be >= 0 metres (or None: no cap), got {max_re}")
        self.max_re = max_re
        if ps_bias is not None and not np.isfinite(ps_bias):
            raise NavkitError(f"ps_bias must be a finite logit shift (or None: none), got {ps_bias}")
        self.ps_bias = ps_bias
        replan_every = 1 if replan_every is None else replan_every
        if isinstance(replan_every, bool) or not (float(replan_every) >= 1 and float(replan_every).is_integer()):
            raise NavkitError(f"replan_every must be a whole number of steps, at least 1, got {replan_every}")
        self.replan_every = int(replan_every)
        self._kept = None  # (step, decision) of the last frontier decision, while replan_every > 1
        self.held = 0
        self.fallbacks = 0
        self.fields = FrontierFieldCache()
        self.estimate_once = bool(estimate_once)
        self.predictions = FrontierPredictionCache(once=self.estimate_once)
        from navkit.model_inputs import IncrementalEncoder

        self.encoder = IncrementalEncoder()

    def inflation_for(self, resolution: float) -> int:
        """Obstacle inflation (cells) on a grid of ``resolution``: the one given, else the agent's."""
        if self.inflation_cells is not None:
            return int(self.inflation_cells)
        return _check_lsp_inflation(self.agent.inflation_cells(resolution))

    def reset(self, *, gt=None, agent=None) -> None:
        if agent is not None:
            self.agent = agent
        self.fallbacks = 0
        self._kept = None
        self.held = 0
        self.fields.clear()
        self.encoder.clear()
        self.predictions.clear()
        if self.noise is not None:
            self.noise.reset()
        if self._travel is not None:
            self._travel.reset()

    def predict(self, context: PlanningContext, frontiers, goal_map, frontier_set, ids):
        """P_S, R_S, R_E of ``frontiers`` (ids ``ids`` in ``frontier_set.id_map``): the
        network's estimates. On a map of more than :data:`CROP_CELLS` cells they are kept from
        step to step while the input within the network's reach of a frontier stays the same,
        and the others come from the network's encoder brought up to date where the map changed
        and its decoder run at their cells (:class:`FrontierPredictionCache`): the same estimates
        as a whole-map pass for a fraction of the work. With ``estimate_once``, on any map,
        only the frontiers that are new or whose cells changed are estimated."""
        from navkit.model_inputs import predict_frontiers

        if self.estimate_once or context.occupancy.size > CROP_CELLS:
            return self.predictions.predict(self.model, context, frontiers, goal_map, frontier_set, ids,
                                            encoder=self.encoder)
        return predict_frontiers(self.model, context.occupancy, context.semantic, goal_map, frontier_set.id_map,
                                 ids, resolution=context.grid.resolution, encoder=self.encoder)

    def estimate(self, context: PlanningContext, *, report: bool = False) -> dict:
        """LSP's estimates of one state: its reachable frontiers, their P_S, R_S, R_E, the
        known-space distances (:mod:`navkit.frontier_distances`) and the ordering of least
        expected cost; everything one high-level decision uses (``mode`` says which kind:
        ``goal``, ``frontier``, or ``none`` / ``nan`` for the optimistic fallback).

        ``report``: also what ``navkit plan`` shows and a decision does not need, each
        frontier's Q and, when the goal is reachable through known space, its distance."""
        from navkit.expected_cost import best_ordering, select_frontiers
        from navkit.frontiers import extract_frontiers
        from navkit.geodesic import distance_field
        from navkit.model_inputs import goal_offset_map

        grid = context.grid
        occupancy = context.occupancy
        res = grid.resolution
        robot = grid.world_to_cell(context.position[0], context.position[2])
        goal_cell = grid.world_to_cell(*context.goal_xz)
        inflation = self.inflation_for(res)
        traversable = known_traversable(occupancy, inflation)
        start = nearest_cell(traversable, robot) or (int(robot[0]), int(robot[1]))
        reach = traversable | _cell_mask(occupancy.shape, start)
        # The goal is reachable when a cell near it is connected to the robot: exactly where the
        # robot's field would be finite there, so the field (a fine one, the dearest a step
        # could march) is marched only for a report of the distance.
        if window_connected(reach, start, goal_cell, radius=2):
            if not report:
                return {"mode": "goal"}
            robot_field = distance_field(reach, np.array([start]), resolution=res)
            return {"mode": "goal", "goal_distance": near_value(robot_field, goal_cell, radius=2)}
        frontier_set = extract_frontiers(occupancy, robot_cell=start, inflation_cells=inflation,
                                         min_size=self.min_frontier_size)
        frontiers = [f for f in frontier_set.frontiers if f.reachable]
        if not frontiers:
            return {"mode": "none", "frontier_set": frontier_set}
        # Known-space distances: one field from the robot ...
        passable = traversable | (frontier_set.id_map > 0)
        # (Frontier cells are passable, so the coarse grid is the same for any subset of them.)
        coarse, coarse_cells = coarse_passable(passable, frontiers, FIELD_FACTOR)
        robot_to = robot_distances(frontiers, passable, start, resolution=res, factor=FIELD_FACTOR,
                                   coarse=(coarse, coarse_cells))
        # The same goal channels the training samples were built with.
        goal_map = goal_offset_map(frontiers, context.goal_xz, grid)
        ids = [f.id for f in frontiers]
        ps, rs, re = self.predict(context, frontiers, goal_map, frontier_set, ids)
        if not (np.all(np.isfinite(ps)) and np.all(np.isfinite(rs)) and np.all(np.isfinite(re))):
            return {"mode": "nan", "frontier_set": frontier_set}
        if self.noise is not None:
            ps = self.noise.apply(ps, frontiers, context)
        if self.ps_bias is not None:
            ps = shift_logit(ps, self.ps_bias, clip=BIAS_CLIP)
        if self.max_re is not None:
            re = np.minimum(re, self.max_re)
        # No path from a frontier to the goal is shorter than the straight line: the network's
        # R_S is raised to that bound where it reads less (it often does close to the goal).
        straight = straight_line_to_goal(frontiers, context.goal_xz, grid)
        rs = np.maximum(rs, straight)
        # Unreachable-in-known-space pairs (should not happen for reachable frontiers) get a large finite cost.
        big = 1e6
        robot_to = np.where(np.isfinite(robot_to), robot_to, big)
        keep = np.arange(len(frontiers))
        truncated = False
        if len(frontiers) > self.max_frontiers:
            keep = np.asarray(select_frontiers(robot_to, ps, rs, re, limit=self.max_frontiers))
            truncated = True
        # ... and one field per kept frontier, for the frontier-to-frontier distances.
        between = np.full((len(frontiers), len(frontiers)), big)
        kept_between = frontier_distances([frontiers[i] for i in keep], passable, resolution=res, factor=FIELD_FACTOR,
                                          cache=self.fields, coarse=(coarse, [coarse_cells[i] for i in keep]))
        between[np.ix_(keep, keep)] = np.where(np.isfinite(kept_between), kept_between, big)
        first = robot_to[keep]
        if self.max_detour is not None:
            # The robot's distance enters the expected cost only for the first frontier of an
            # ordering, so making it prohibitive outside the bound searches exactly the
            # orderings that start inside it.
            route = robot_to[keep] + straight[keep]
            inside = route <= (1.0 + self.max_detour) * route.min() + DETOUR_SLACK_M
            first = np.where(inside, first, first + big)
        cost, order = best_ordering(first, between[np.ix_(keep, keep)], ps[keep], rs[keep], re[keep])
        ordering = [int(keep[i]) for i in order]
        # Q of each frontier: the best expected cost among orderings that start with it.
        q = np.full(len(frontiers), np.nan)
        for local, index in enumerate(keep if report else []):
            rest = [k for k in range(len(keep)) if k != local]
            if rest:
                sub_cost, _ = best_ordering(between[np.ix_(keep, keep)][local, rest],
                                            between[np.ix_(keep[rest], keep[rest])], ps[keep][rest], rs[keep][rest],
                                            re[keep][rest])
            else:
                sub_cost = 0.0
            q[index] = robot_to[index] + ps[index] * rs[index] + (1 - ps[index]) * (re[index] + sub_cost)
        return {"mode": "frontier", "frontier_set": frontier_set, "frontiers": frontiers, "ps": ps, "rs": rs,
                "re": re, "q": q, "robot_to": robot_to, "between": between, "cost": float(cost), "ordering": ordering,
                "truncated": truncated, "kept": keep.tolist()}

    def plan(self, context: PlanningContext) -> Decision:
        started = time.perf_counter()
        if self._travel is not None and self._travel.spent(context):
            return Decision(tuple(context.goal_xz), unknown_is_free=True, reason="travel budget spent; optimistic",
                            info={"planning_ms": 1000 * (time.perf_counter() - started), "fallback": "budget"})
        kept = self._kept
        if kept is not None and 0 < context.step - kept[0] < self.replan_every and self._still_frontier(kept[1], context):
            self.held += 1
            decision = kept[1]
            return Decision(decision.target_xz, unknown_is_free=decision.unknown_is_free,
                            subgoal_xz=decision.subgoal_xz, reason=f"{decision.reason}, kept from step {kept[0]}",
                            info={"planning_ms": 1000 * (time.perf_counter() - started), "held": True})
        self._kept = None  # decided afresh: only a frontier decision below is kept
        result = self.estimate(context)
        ms = 1000 * (time.perf_counter() - started)
        mode = result["mode"]
        if mode == "goal":
            return Decision(tuple(context.goal_xz), unknown_is_free=False, reason="goal reachable in known space",
                            info={"planning_ms": ms})
        if mode in ("none", "nan"):
            # Documented fallback: with no usable frontier prediction, behave optimistically.
            self.fallbacks += 1
            return Decision(tuple(context.goal_xz), unknown_is_free=True,
                            reason="no reachable frontier" if mode == "none" else "NaN prediction; optimistic fallback",
                            info={"planning_ms": ms, "fallback": mode})
        chosen = result["frontiers"][result["ordering"][0]]
        cell, unknown_is_free = self.target_cell(result)
        x, z = context.grid.cell_centre(*cell)
        decision = Decision((float(x), float(z)), unknown_is_free=unknown_is_free, subgoal_xz=(float(x), float(z)),
                            reason="least expected cost",
                            info={"planning_ms": ms, "expected_cost": result["cost"],
                                  "frontiers": len(result["frontiers"]), "truncated": result["truncated"],
                                  "entry": tuple(cell) != tuple(chosen.subgoal_cell)})
        if self.replan_every > 1:
            self._kept = (context.step, decision)
        return decision

    @staticmethod
    def _still_frontier(decision: Decision, context: PlanningContext) -> bool:
        """Whether a kept decision's target still borders unknown space on the map (is not
        occupied, and it or a cell of its 8 neighbours is unknown): once the robot has seen
        the space beyond it, the decision is made again at once."""
        r, c = context.grid.world_to_cell(*decision.target_xz)
        occupancy = context.occupancy
        if not (0 <= r < occupancy.shape[0] and 0 <= c < occupancy.shape[1]) or occupancy[r, c] == OCCUPIED:
            return False
        return bool((occupancy[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] == UNKNOWN).any())

    def target_cell(self, result: dict) -> tuple[tuple[int, int], bool]:
        """Where to head for the chosen frontier of ``result`` (:meth:`estimate`, mode
        ``frontier``), and whether the local planner may cross unknown cells on the way.

        Its subgoal cell, through known free space; where no path over cell edges through known
        free cells gets to the subgoal (a long frontier reached at one end only), the cell of
        the frontier nearest it that such a path gets to (:func:`navkit.frontiers.entry_cell`).
        A frontier no such path gets to (it is reached over a cell or two of unknown space:
        reachability may step over them) is headed for with unknown space allowed.
        """
        from navkit.frontiers import entry_cell

        chosen = result["frontiers"][result["ordering"][0]]
        cell = entry_cell(chosen, result["frontier_set"].free_mask)
        if cell is None:
            return tuple(chosen.subgoal_cell), True
        return cell, False


#: The frontier properties LSP estimates, as :class:`TruthLSPPlanner` names them.
TRUTH_HEADS = ("ps", "rs", "re")


def check_truth(truth, *, has_model: bool) -> tuple[str, ...]:
    """The estimates ``truth`` names, in :data:`TRUTH_HEADS` order, or a NavkitError when it names
    none, one that is not an estimate, or leaves some to a model there is not."""
    unknown = [head for head in truth if head not in TRUTH_HEADS]
    if unknown or not truth:
        raise NavkitError(f"truth must name some of {', '.join(TRUTH_HEADS)}, got {', '.join(truth) or 'none'}")
    truth = tuple(head for head in TRUTH_HEADS if head in truth)
    if not has_model and truth != TRUTH_HEADS:
        raise NavkitError(f"the lsp-truth planner takes {', '.join(h for h in TRUTH_HEADS if h not in truth)} "
                          "from a model when not all are true: pass {model} model.pt", options=["model"])
    return truth


class TruthLSPPlanner(LSPPlanner):
    """LSP with the labeller's ground-truth P_S, R_S and R_E (:mod:`navkit.labels`) in place of
    the network: how well the planner does with perfect estimates. A diagnostic that separates
    the planner's share of LSP's cost from the model's, not a navigation method (it reads the
    ground-truth map, as the labels do).

    ``truth`` names the properties taken from the labeller (default all of :data:`TRUTH_HEADS`);
    the others come from ``model``, which is then required. That says which of the network's
    estimates costs LSP the most. A true R_S exists only for a frontier whose true P_S is 1 and
    a true R_E only where it is 0; where the true one is missing the model's is used.
    """

    name = "lsp-truth"

    def __init__(self, *, model=None, truth=TRUTH_HEADS, **options):
        truth = check_truth(tuple(truth), has_model=model is not None)
        super().__init__(model=model, **options)
        self.truth = truth
        self._gt = None  # the scene the labeller was built for (built once per scene)
        self._labeller = None

    def reset(self, *, gt=None, agent=None) -> None:
        from navkit.labels import SceneLabeller

        if gt is None:
            raise NavkitError("the lsp-truth planner needs the scene's ground-truth maps")
        super().reset(gt=gt, agent=agent)
        if self._gt is not gt:
            self._gt = gt
            self._labeller = SceneLabeller(gt.navigable, resolution=gt.grid.resolution)

    def predict(self, context, frontiers, goal_map, frontier_set, ids):
        from navkit.labels import beyond_known

        goal_cell = tuple(int(v) for v in context.grid.world_to_cell(*context.goal_xz))
        labels = self._labeller.label(context.occupancy != 0, frontiers, goal_cell, only_reachable=False,
                                      beyond=beyond_known(context.occupancy, frontier_set.reach_mask))
        if len(self.truth) == len(TRUTH_HEADS):
            # R_S exists only where P_S = 1 and R_E only where P_S = 0; the other is never weighed.
            return labels.ps.copy(), np.nan_to_num(labels.rs), np.nan_to_num(labels.re)
        estimates = dict(zip(TRUTH_HEADS, super().predict(context, frontiers, goal_map, frontier_set, ids)))
        true = {"ps": labels.ps, "rs": labels.rs, "re": labels.re}
        for head in self.truth:
            estimates[head] = np.where(np.isfinite(true[head]), true[head], estimates[head])
        return estimates["ps"], estimates["rs"], estimates["re"]


def straight_line_to_goal(frontiers, goal_xz, grid: GridSpec) -> np.ndarray:
    """(K,) metres from each frontier's nearest cell centre to the goal in a straight line, less
    half a cell (the labels' fast-marching error): a lower bound on R_S."""
    out = np.empty(len(frontiers))
    for k, frontier in enumerate(frontiers):
        cells = np.asarray(frontier.cells)
        x, z = grid.cell_centre(cells[:, 0], cells[:, 1])
        out[k] = np.hypot(x - goal_xz[0], z - goal_xz[1]).min()
    return np.maximum(out - 0.5 * grid.resolution, 0.0)



def _cell_mask(shape, cell) -> np.ndarray:
    mask = np.zeros(shape, bool)
    mask[cell] = True
    return mask


PLANNERS = ("optimistic", "lsp", "known", "lsp-truth")


def make_planner(name: str, *, model=None, **options) -> Planner:
    """Build the planner called ``name`` (one of :data:`PLANNERS`)."""
    if name == "optimistic":
        return OptimisticPlanner()
    if name == "known":
        return KnownMapPlanner()
    if name == "lsp":
        if model is None:
            raise NavkitError("the lsp planner needs a model: pass {model} model.pt", options=["model"])
        return LSPPlanner(model, **options)
    if name == "lsp-truth":
        return TruthLSPPlanner(model=model, **options)
    raise NavkitError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")


__all__ = ["PlanningContext", "Decision", "Planner", "OptimisticPlanner", "LSPPlanner", "TruthLSPPlanner", "TRUTH_HEADS",
           "PSNoise", "TravelBudget",
           "KnownMapPlanner",
           "make_planner", "PLANNERS"]
