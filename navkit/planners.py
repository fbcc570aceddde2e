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
:func:`make_planner`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.geometry import AGENT, AgentSpec
from navkit.grid import FREE, OCCUPIED, GridSpec, block_any, known_traversable, mask_window, nearest_cell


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

    The obstacle inflation of its reachability and known-space distances is ``inflation_cells``
    where given, else the robot's radius in cells of the map's grid (the ``agent`` of
    :meth:`reset`, Habitat's by default: 2 cells on 5 cm cells).
    """

    name = "lsp"

    def __init__(self, model, *, inflation_cells: int | None = None, min_frontier_size: int = 3,
                 max_frontiers: int = 14):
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
        self.fallbacks = 0
        self.fields = FrontierFieldCache()
        self.predictions = FrontierPredictionCache()
        from navkit.model import IncrementalEncoder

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
        self.fields.clear()
        self.encoder.clear()
        self.predictions.clear()

    def predict(self, context: PlanningContext, frontiers, goal_map, frontier_set, ids):
        """P_S, R_S, R_E of ``frontiers`` (ids ``ids`` in ``frontier_set.id_map``): the
        network's estimates. On a map of more than :data:`CROP_CELLS` cells the network runs
        on a crop around the frontiers, and only for those whose input changed
        (:class:`FrontierPredictionCache`): the same estimates for a fraction of the work."""
        from navkit.model import predict_frontiers

        if context.occupancy.size > CROP_CELLS:
            return self.predictions.predict(self.model, context, frontiers, goal_map, frontier_set, ids,
                                            encoder=self.encoder)
        return predict_frontiers(self.model, context.occupancy, context.semantic, goal_map, frontier_set.id_map,
                                 ids, resolution=context.grid.resolution, encoder=self.encoder)

    def evaluate(self, context: PlanningContext, *, report: bool = False) -> dict:
        """Everything one high-level decision uses: frontiers, predictions, distances, ordering.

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
        if _window_connected(reach, start, goal_cell, radius=2):
            if not report:
                return {"mode": "goal"}
            robot_field = distance_field(reach, np.array([start]), resolution=res)
            return {"mode": "goal", "goal_distance": _near_value(robot_field, goal_cell, radius=2)}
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
        # No path from a frontier to the goal is shorter than the straight line: the network's
        # R_S is raised to that bound where it reads less (it often does close to the goal).
        rs = np.maximum(rs, straight_line_to_goal(frontiers, context.goal_xz, grid))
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
        cost, order = best_ordering(robot_to[keep], between[np.ix_(keep, keep)], ps[keep], rs[keep], re[keep])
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
        result = self.evaluate(context)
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
        return Decision((float(x), float(z)), unknown_is_free=unknown_is_free, subgoal_xz=(float(x), float(z)),
                        reason="least expected cost",
                        info={"planning_ms": ms, "expected_cost": result["cost"], "frontiers": len(result["frontiers"]),
                              "truncated": result["truncated"], "entry": tuple(cell) != tuple(chosen.subgoal_cell)})

    def target_cell(self, result: dict) -> tuple[tuple[int, int], bool]:
        """Where to head for the chosen frontier of ``result`` (:meth:`evaluate`, mode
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
                          "from a model when not all are true: pass --model model.pt")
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


#: How many times coarser than the map the LSP planner's distance fields march (coarse_passable).
FIELD_FACTOR = 2


def coarse_passable(passable: np.ndarray, frontiers, factor: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """The grid the frontier-to-frontier fields march on, ``factor`` times coarser, and each
    frontier's coarse cells.

    A coarse cell is passable when any of its fine cells is (and every frontier's coarse cells
    are). So two fine cells that share an edge fall in coarse cells that are equal or share an
    edge, and whatever is connected on the fine grid stays connected on the coarse one: a
    one-cell-wide passage (a door seen through a gap, a frontier reached past a corner) keeps
    its finite distance. Requiring all fine cells, the earlier rule, cut about one frontier pair
    in seven of an office episode off (distance 1e6 in the planner's programme).

    The price is the opposite error where the non-passable band between two passable cells is
    thin. A straight axis-aligned wall holds: a band of at least ``2 factor - 1`` cells holds a
    whole line of coarse cells, and the planner's inflation gives every occupied cell a band
    of ``2 inflation + 1`` (5 by default). But the coarse grid can cross a gap that the
    inflation seals with a thinner band (a hole narrower than the robot), a thin sloped wall,
    or a one- or two-cell strip of unknown cells; a distance through one reads short. On the
    frontier pairs of an office episode that cost at most 0.72 m (1st percentile 0.41 m short,
    99th 0.08 m long, against fine fields). The robot is unaffected: the local planner moves
    on the fine grid, so such an error can mislead a choice but never opens a path.
    """
    rows, cols = passable.shape
    pad_r, pad_c = (-rows) % factor, (-cols) % factor
    padded = np.pad(passable, ((0, pad_r), (0, pad_c)), constant_values=False)
    # OR of the factor^2 strided views: a reduction over the reshaped block axes is ten
    # times slower (numpy reduces non-contiguous axes element by element).
    coarse = padded[::factor, ::factor].copy()
    for dr in range(factor):
        for dc in range(factor):
            if dr or dc:
                coarse |= padded[dr::factor, dc::factor]
    width = coarse.shape[1]
    coarse_cells = []
    for f in frontiers:
        cells = np.asarray(f.cells) // factor
        # Distinct cells in row-major order (np.unique over flat indices: much faster than axis=0).
        coarse_cells.append(np.stack(np.divmod(np.unique(cells[:, 0] * width + cells[:, 1]), width), axis=1))
    for cells in coarse_cells:
        coarse[cells[:, 0], cells[:, 1]] = True
    return coarse, coarse_cells


def robot_distances(frontiers, passable: np.ndarray, robot_cell, *, resolution: float, factor: int = FIELD_FACTOR,
                    coarse: tuple | None = None) -> np.ndarray:
    """(K,) known-space travel distances (metres) from the robot's cell to each frontier's
    nearest cell: one field, marched on the same coarse grid as :func:`frontier_distances`
    (the robot's coarse cell counts as passable), so both terms of the expected cost carry the
    same error of about a coarse cell, for a quarter of the fine field's cost. ``coarse``:
    :func:`coarse_passable`'s result for these arguments, when the caller has it already."""
    from navkit.geodesic import distance_field

    coarse, coarse_cells = coarse or coarse_passable(passable, frontiers, factor)
    robot = (int(robot_cell[0]) // factor, int(robot_cell[1]) // factor)
    if not coarse[robot]:
        coarse = coarse.copy()  # the caller's grid stays as it is
        coarse[robot] = True
    field = distance_field(coarse, np.array([robot]), resolution=resolution * factor)
    return _per_frontier_min(coarse_cells)(field)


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
    """

    def __init__(self):
        self.clear()

    def clear(self) -> None:
        self.values: dict[bytes, tuple[float, float, float]] = {}
        self.previous = None  # (occupancy, semantic, frontier mask, goal, {key: cells}) of the last call
        self.predicted = 0
        self.reused = 0
        self.cells = 0

    @staticmethod
    def key(frontier) -> bytes:
        return np.ascontiguousarray(frontier.cells, dtype=np.int32).tobytes()

    def predict(self, model, context, frontiers, goal_map, frontier_set, ids, *, encoder=None):
        """Estimates of ``frontiers`` as :func:`navkit.model.predict_frontiers` gives them on
        the whole map. ``encoder``: an :class:`navkit.model.IncrementalEncoder` kept over the
        episode, whose whole-map class fractions (recounted where the map changed) the crops
        are cut from instead of being counted afresh."""
        from navkit.model import predict_frontiers

        config = model.config
        occupancy, semantic = context.occupancy, context.semantic
        mask = frontier_set.id_map > 0
        goal = tuple(float(v) for v in context.goal_xz)
        keys = [self.key(f) for f in frontiers]
        cells_of = {key: np.asarray(f.cells) for key, f in zip(keys, frontiers)}
        ds, stride = int(config.downsample), int(config.downsample) * 2 ** int(config.depth)
        radius = receptive_radius(config)
        previous = self.previous
        if previous is None or previous[0].shape != occupancy.shape or previous[3] != goal:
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
            margin = radius * ds
            rows, cols = occupancy.shape
            r0 = max(int(cells[:, 0].min()) - margin, 0) // stride * stride
            c0 = max(int(cells[:, 1].min()) - margin, 0) // stride * stride
            r1 = min(-(-(int(cells[:, 0].max()) + 1 + margin) // stride) * stride, rows)
            c1 = min(-(-(int(cells[:, 1].max()) + 1 + margin) // stride) * stride, cols)
            crop = (slice(r0, r1), slice(c0, c1))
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
        self.previous = (occupancy.copy(), semantic.copy(), mask, goal, cells_of)
        out = np.array([self.values[key] for key in keys], dtype=np.float64).reshape(-1, 3)
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()


class _CroppedFractions:
    """Stands in for an IncrementalEncoder in :func:`navkit.model.encode_inputs` of a crop: the
    crop's class fractions cut from the whole map's, which ``encoder`` keeps up to date (a coarse
    cell counts its own map cells only, and the crop's corners lie on coarse cells, or its end
    on the map's, so the cut equals a count of the crop)."""

    def __init__(self, encoder, occupancy, semantic, crop):
        self.encoder, self.maps, self.crop = encoder, {"occupancy": occupancy, "semantic": semantic}, crop

    def fractions(self, values, classes, factor, name):
        whole = self.encoder.fractions(self.maps[name][None], classes, factor, name)
        rows, cols = self.crop
        return whole[:, rows.start // factor:-(-rows.stop // factor), cols.start // factor:-(-cols.stop // factor)]


class FrontierFieldCache:
    """Distance fields of frontiers, kept from step to step and reused where still exact.

    Fast marching is causal: a cell's value depends only on cells of smaller value. So when the
    grid changes between two steps, a field marched from frontier i keeps every value below
    ``m_i``, the least old value within two cells of a changed cell (the reach of the
    second-order stencil); and a new path that uses a changed cell is at least ``m_i`` long. A distance from i to frontier j read off the old
    field is therefore exact whenever it is below ``m_i`` (and i's cells are the same). The
    planner looks up each pair in either direction and marches a fresh field only for the
    frontiers it still needs; fields of frontiers away from what the robot just saw survive.
    """

    def __init__(self):
        self.entries: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}  # key -> (field, grid it was marched on)
        self.marched = 0
        self.reused = 0

    def clear(self) -> None:
        self.entries.clear()

    @staticmethod
    def key(cells: np.ndarray) -> bytes:
        return np.ascontiguousarray(cells, dtype=np.int32).tobytes()


def _near_changes(old: np.ndarray, new: np.ndarray) -> tuple | None:
    """Cells within two of a cell that differs between grids ``old`` and ``new`` (the reach of
    fast marching's second-order stencil), as (window, mask within it); None when none differs.
    The dilation runs on the changes' bounding box only (two cells wider): changes are local."""
    changed = old != new
    window = mask_window(changed, margin=2)
    if window is None:
        return None
    return window, ndimage.binary_dilation(changed[window], structure=np.ones((5, 5), bool))


def frontier_distances(frontiers, passable: np.ndarray, *, resolution: float, factor: int = FIELD_FACTOR,
                       cache: FrontierFieldCache | None = None, coarse: tuple | None = None) -> np.ndarray:
    """(K, K) known-space travel distances (metres) between frontiers: from each frontier's cells
    to the nearest cell of every other, one multi-source field per frontier.

    The fields march on a grid ``factor`` times coarser (:func:`coarse_passable`: what is
    connected stays connected; straight walls hold while obstacles are inflated by at least
    ``factor - 1`` cells, but thin seals can be crossed); this costs about a coarse cell of
    accuracy (on an office episode's pairs, 0.4 m shorter to 0.1 m longer than fine fields,
    1st to 99th percentile, at most 0.72 m short) and is
    ``factor ** 2`` times cheaper, which keeps an LSP step near twice an optimistic one. Travel distance between
    two cell sets is symmetric, so K - 1 fields suffice. With a ``cache``
    (:class:`FrontierFieldCache`) fields of earlier steps are reused where exact: every entry
    then equals what a fresh field from one of the two frontiers gives (the fields agree with
    each other to about a coarse cell, so the direction used may differ from the uncached call).
    ``coarse``: :func:`coarse_passable`'s result for these arguments, when the caller has it.
    """
    from navkit.geodesic import FieldMarcher

    k = len(frontiers)
    out = np.zeros((k, k))
    if k < 2:
        return out
    coarse, coarse_cells = coarse or coarse_passable(passable, frontiers, factor)
    nearest = _per_frontier_min(coarse_cells)
    done = np.eye(k, dtype=bool)
    fields: dict[int, np.ndarray] = {}
    if cache is not None:
        keys = [cache.key(cells) for cells in coarse_cells]
        limits: dict[int, tuple[np.ndarray, float]] = {}
        near_changes: dict[int, tuple | None] = {}  # per grid (fields of one step share it)
        for i, key in enumerate(keys):
            entry = cache.entries.get(key)
            if entry is None or entry[1].shape != coarse.shape:
                continue
            field, grid = entry
            if id(grid) not in near_changes:
                near_changes[id(grid)] = _near_changes(grid, coarse)
            near = near_changes[id(grid)]
            limits[i] = (field, np.inf if near is None else float(field[near[0]][near[1]].min()))
        for i, (field, limit) in limits.items():
            values = nearest(field)
            for j in np.flatnonzero(~done[i] & (values < limit)):
                out[i, j] = out[j, i] = values[j]
                done[i, j] = done[j, i] = True
    # March the frontier with the most missing pairs first (a greedy vertex cover of them):
    # when the missing pairs all touch one frontier, that is one field, not one per partner.
    marcher = None  # built on the first field this step needs: the grid's share of each field, once
    while not done.all():
        i = int(np.argmax((~done).sum(axis=1)))
        if marcher is None:
            marcher = FieldMarcher(coarse, resolution=resolution * factor)
        field = marcher.field(coarse_cells[i])
        fields[i] = field
        values = nearest(field)
        for j in np.flatnonzero(~done[i]):
            out[i, j] = out[j, i] = values[j]
        done[i, :] = done[:, i] = True
    if cache is not None:
        cache.marched += len(fields)
        cache.reused += (k - 1) - min(len(fields), k - 1)
        # Keep this step's fields (fresh ones, and reused ones for what they still hold exactly:
        # a reused field stays valid against its own grid, so it is kept with that grid).
        kept = {keys[i]: (field, coarse) for i, field in fields.items()}
        for i, key in enumerate(keys):
            if key not in kept and key in cache.entries:
                kept[key] = cache.entries[key]
        cache.entries = kept
    return out


def _per_frontier_min(cell_sets):
    """A function of a field giving, in one pass, its least value over each of ``cell_sets``
    ((n_i, 2) arrays of (row, col), none empty)."""
    cells = np.concatenate(cell_sets)
    starts = np.cumsum([0] + [len(c) for c in cell_sets[:-1]])
    rows, cols = cells[:, 0], cells[:, 1]
    return lambda field: np.minimum.reduceat(field[rows, cols], starts)


def _near_value(field: np.ndarray, cell, *, radius: int) -> float:
    """Smallest finite value of ``field`` within ``radius`` cells of ``cell`` (inf if none or off the grid)."""
    window = field[_window(cell, radius)]
    return float(window.min()) if window.size else float("inf")


def _window(cell, radius: int) -> tuple[slice, slice]:
    """The cells within ``radius`` of ``cell``, clipped to the grid (empty when all lie off it;
    both ends are clipped at 0 so that a far off-grid cell never wraps round)."""
    row, col = int(cell[0]), int(cell[1])
    return (slice(max(0, row - radius), max(0, row + radius + 1)),
            slice(max(0, col - radius), max(0, col + radius + 1)))


def _window_connected(mask: np.ndarray, cell, target, *, radius: int) -> bool:
    """Whether a cell of ``mask`` within ``radius`` cells of ``target`` is 4-connected to ``cell``
    through ``mask``: exactly where :func:`navkit.geodesic.distance_field` from ``cell`` is finite
    in that window, since fast marching passes the front through cell edges only."""
    window = _window(target, radius)
    if not mask[window].any():
        return False
    labels, _ = ndimage.label(mask)  # 4-connectivity
    own = labels[int(cell[0]), int(cell[1])]
    return bool(own) and bool(np.any(labels[window] == own))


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
            raise NavkitError("the lsp planner needs a model: pass --model model.pt")
        return LSPPlanner(model, **options)
    if name == "lsp-truth":
        return TruthLSPPlanner(model=model, **options)
    raise NavkitError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")


__all__ = ["PlanningContext", "Decision", "Planner", "OptimisticPlanner", "LSPPlanner", "TruthLSPPlanner", "TRUTH_HEADS",
           "KnownMapPlanner",
           "make_planner", "PLANNERS"]
