"""Procedural single-floor buildings with mpcat40 semantics.

Four styles: ``apartment`` and ``office`` (small, one corridor spine; the smoke pipeline and
the tests use them), and ``home`` and ``campus`` (sized like real buildings: branched
hallways with dead ends; see :mod:`navkit.scene.generate_home` and
:mod:`navkit.scene.generate_campus`, which build on the helpers here).

An apartment or office is a rectangle of 8 to 30 m a side, tiled by axis-aligned rectangles: rooms,
corridors and hubs (an apartment's living room, an office's lobby). The tiling follows the
regularities a learned planner can exploit:

- a corridor spine leads on from the hub; an office has one or two long corridors (two are
  joined by cross corridors into a loop) lined with many similar offices; an apartment has a
  living room hub at one end, a short corridor off it lined with bedrooms and a bathroom,
  and a kitchen (and sometimes a dining room) off the living room;
- most rooms are dead ends with one door onto a corridor or hub; a few have a second door
  (a connecting door between offices, a bedroom opening onto the living room, an inner
  office reachable from both corridors), which makes loops.

Walls stand on the boundaries between rectangles of different *groups* (a corridor and the
hub it opens into share a group, so nothing separates them); they are closed boxes
``wall_thickness`` thick and ``wall_height`` tall, cut by door openings 0.8 to 1.0 m wide
with a lintel (category door) from ``door_height`` up. Floors (category floor) and the
ceiling (category ceiling) are one quad per rectangle (the ceiling's inset to the wall faces). Furniture is a set of closed boxes,
each object with its own id and a jittered mpcat40 colour, placed against walls (or, for
tables with chairs, in the open) away from doors so every room stays walkable.

A layout is drawn from ``numpy.random.default_rng([seed, attempt])``; attempts are tried in
order until :func:`validate_scene` finds no problem, so a seed always gives the same scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navkit.errors import NavkitError
from navkit.geometry import AGENT, AgentSpec
from navkit.grid import FREE
from navkit.scene.mesh import UNIT_CUBE_FACES, GroundTruthMaps, SceneMesh
from navkit.semantics import CEILING, COLOURS, DOOR, FLOOR, WALL, category_index

STYLES = ("apartment", "office", "home", "campus")
#: Suite styles that alternate two building styles (scene i gets the (i mod 2)-th).
SUITE_MIXES = {"mixed": ("apartment", "office"), "home-campus": ("home", "campus")}
SUITE_STYLES = (*SUITE_MIXES, *STYLES)
#: Allowed bounding size (metres, each side) per style, checked by validate_scene.
_FOOTPRINT = {"apartment": (8.0, 30.0), "office": (8.0, 30.0), "home": (6.0, 40.0), "campus": (15.0, 125.0)}
#: Coordinates of the layout are multiples of this (metres).
_SNAP = 0.05
_EPS = 1e-6


@dataclass(frozen=True)
class GeneratorOptions:
    """Dimensions of generated buildings (metres) and the retry budget."""

    wall_height: float = 2.6
    wall_thickness: float = 0.12
    door_height: float = 2.0
    door_width: tuple[float, float] = (0.8, 1.0)
    max_attempts: int = 40


# --------------------------------------------------------------------------- public API


def generate_scene(*, style: str = "apartment", seed: int, options: GeneratorOptions | None = None):
    """Generate one valid building.

    Parameters
    ----------
    style : {"apartment", "office", "home", "campus"}
    seed : int
        The same seed always gives the same scene.
    options : GeneratorOptions, optional

    Returns
    -------
    mesh : SceneMesh
    meta : dict
        ``style``, ``seed``, ``attempt``, ``floor_y`` (0.0), ``ceiling_height``,
        ``wall_thickness``, ``door_height``, ``size`` [W, D], ``bounds`` [min_x, min_z,
        max_x, max_z] (outer wall faces), ``rooms`` [{"id", "type", "bounds"}], ``doors`` and
        ``openings`` [{"centre": [x, z], "width", "axis", "rooms": [i, j], "kind"}] where
        ``axis`` is the world axis the opening's width runs along.
    """
    mesh, meta, _ = generate_scene_with_maps(style=style, seed=seed, options=options)
    return mesh, meta


def generate_scene_with_maps(*, style: str = "apartment", seed: int, options: GeneratorOptions | None = None):
    """As :func:`generate_scene`, also returning the ground-truth maps it validated."""
    from navkit.scene.gtmaps import compute_gt_maps

    if style not in STYLES:
        raise NavkitError(f"unknown building style {style!r}; choose one of {', '.join(STYLES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise NavkitError(f"seed must be a non-negative integer, got {seed!r}")
    options = options or GeneratorOptions()
    problems: list[str] = []
    for attempt in range(options.max_attempts):
        rng = np.random.default_rng([int(seed), attempt])
        built = _build(rng, style, options)
        if built is None:  # a mandatory piece of furniture did not fit
            problems = ["furniture did not fit"]
            continue
        mesh, meta = built
        meta.update(style=style, seed=int(seed), attempt=attempt)
        agent = AgentSpec.from_dict(meta.get("agent"))
        gt = compute_gt_maps(mesh, floor_y=meta["floor_y"], agent_radius=agent.radius, agent_height=agent.height,
                             max_climb=agent.max_climb)
        problems = validate_scene(mesh, gt, meta, agent_radius=agent.radius)
        if not problems:
            return mesh, meta, gt
    raise NavkitError(f"no valid {style} scene for seed {seed} in {options.max_attempts} attempts "
                      f"(last problems: {'; '.join(problems[:3])}); try another seed")


def validate_scene(mesh: SceneMesh, gt: GroundTruthMaps, meta: dict, *, agent_radius: float = AGENT.radius,
                   min_room_fraction: float = 0.2) -> list[str]:
    """Problems that make a generated scene unusable (an empty list when it is valid).

    Checks: the mesh holds walls, floor, ceiling and doors; the footprint is 8 to 30 m a
    side (where ``meta["style"]`` is home 6 to 40 m, campus 15 to 125 m); free space eroded
    by ``agent_radius`` forms exactly one 8-connected island; every door and opening has
    navigable cells joining its two sides; every room has navigable cells covering at least
    ``min_room_fraction`` of its interior.
    """
    from navkit.scene.gtmaps import navigable_islands

    problems = []
    categories = set(np.unique(mesh.face_category).tolist())
    for name, index in (("wall", WALL), ("floor", FLOOR), ("ceiling", CEILING), ("door", DOOR)):
        if index not in categories:
            problems.append(f"the mesh has no {name} faces")
    width, depth = meta["size"]
    lo, hi = _FOOTPRINT.get(meta.get("style"), (8.0, 30.0))
    if not (lo - _EPS <= width <= hi + _EPS and lo - _EPS <= depth <= hi + _EPS):
        problems.append(f"footprint {width:.2f} x {depth:.2f} m is outside {lo:g}-{hi:g} m")

    _, count = navigable_islands(gt.occupancy == FREE, resolution=gt.grid.resolution, agent_radius=agent_radius)
    if count != 1:
        problems.append(f"{count} navigable islands (expected 1)")

    grid, navigable = gt.grid, gt.navigable
    reach = meta["wall_thickness"] / 2 + 0.25
    for kind in ("doors", "openings"):
        for number, door in enumerate(meta.get(kind, [])):
            if not _passable(navigable, grid, door, reach):
                problems.append(f"{kind[:-1]} {number} at {door['centre']} (width {door['width']:.2f} m) "
                                "is not passable")
    inset = meta["wall_thickness"] / 2 + 0.05
    for room in meta["rooms"]:
        x0, z0, x1, z1 = room["bounds"]
        cells = _cells_in(grid, x0 + inset, z0 + inset, x1 - inset, z1 - inset)
        inside = navigable[cells]
        if inside.size == 0 or not inside.any():
            problems.append(f"room {room['id']} ({room['type']}) has no navigable cells")
        elif inside.mean() < min_room_fraction:
            problems.append(f"room {room['id']} ({room['type']}) is only {inside.mean():.0%} navigable")
    return problems


def split_sizes(count: int, split=(61, 11, 18)) -> tuple[int, int, int]:
    """``split`` scaled to ``count`` scenes by largest remainder (sums to ``count``).

    >>> split_sizes(90), split_sizes(10), split_sizes(3)
    ((61, 11, 18), (7, 1, 2), (2, 0, 1))
    """
    split = np.asarray(split, dtype=float)
    if split.shape != (3,) or (split < 0).any() or split.sum() <= 0:
        raise NavkitError(f"split must be three non-negative numbers (train, val, test), got {split.tolist()}")
    exact = split / split.sum() * count
    sizes = np.floor(exact).astype(int)
    remainder = exact - sizes
    for index in np.argsort(-remainder, kind="stable")[: count - sizes.sum()]:
        sizes[index] += 1
    return tuple(int(s) for s in sizes)


# --------------------------------------------------------------------------- validation helpers


def _cells_in(grid, x0, z0, x1, z1):
    """Index (row slice, col slice) of the cells whose centres lie in [x0, x1] x [z0, z1]."""
    res = grid.resolution
    c0 = max(0, int(np.ceil((x0 - grid.origin_x) / res - 0.5)))
    c1 = min(grid.cols, int(np.floor((x1 - grid.origin_x) / res - 0.5)) + 1)
    r0 = max(0, int(np.ceil((z0 - grid.origin_z) / res - 0.5)))
    r1 = min(grid.rows, int(np.floor((z1 - grid.origin_z) / res - 0.5)) + 1)
    return slice(r0, max(r0, r1)), slice(c0, max(c0, c1))


def _passable(navigable, grid, door, reach) -> bool:
    """Whether navigable cells join the two sides of a door, ``reach`` metres from its wall."""
    from scipy import ndimage

    (x, z), half = door["centre"], door["width"] / 2
    if door["axis"] == "x":  # the opening runs along x: the wall is at constant z
        window = navigable[_cells_in(grid, x - half, z - reach, x + half, z + reach)]
    else:
        window = navigable[_cells_in(grid, x - reach, z - half, x + reach, z + half)].T
    if window.shape[0] < 2 or not window.any():
        return False
    labels, _ = ndimage.label(window, structure=np.ones((3, 3), bool))
    return bool(np.intersect1d(labels[0][labels[0] > 0], labels[-1][labels[-1] > 0]).size)


# --------------------------------------------------------------------------- layout


@dataclass
class _Layout:
    """Rectangles [x0, z0, x1, z1] with a room type and a wall group each, plus doors."""

    width: float
    depth: float
    thickness: float
    door_width: tuple[float, float]
    rects: list = field(default_factory=list)
    types: list = field(default_factory=list)
    groups: list = field(default_factory=list)
    doors: list = field(default_factory=list)  # {"centre", "axis", "width", "rooms", "kind"}
    #: Furniture per room type (None: _FURNITURE); home and campus use their own tables.
    furniture: dict | None = None

    def add(self, x0, z0, x1, z1, kind, group=None) -> int:
        self.rects.append([_snap(x0), _snap(z0), _snap(x1), _snap(z1)])
        self.types.append(kind)
        self.groups.append(len(self.rects) if group is None else group)
        return len(self.rects) - 1

    def door(self, rng, a, b, *, width=None, kind="door", at_end=None, position=None) -> bool:
        """A door on the edge rooms ``a`` and ``b`` share; False when it does not fit.

        ``position`` in [0, 1] puts it at that fraction of the room it has along the edge
        (no random draw); otherwise it goes at an end (``at_end``) or anywhere."""
        edge = _shared_edge(self.rects[a], self.rects[b])
        if edge is None:
            return False
        axis, line, s0, s1 = edge
        margin = self.thickness / 2 + 0.15
        room = s1 - s0 - 2 * margin
        if width is None:
            width = rng.uniform(*self.door_width)
        width = min(width, room)
        if width < self.door_width[0] - _EPS:
            return False
        lo = s0 + margin + width / 2
        hi = max(lo, s1 - margin - width / 2)  # equal (up to rounding) when the door fills the edge
        if position is not None:
            centre = _snap(lo + position * (hi - lo))
            centre = min(max(centre, lo), hi)
        else:
            at_end = rng.random() < 0.5 if at_end is None else at_end
            centre = (lo if rng.random() < 0.5 else hi) if at_end else rng.uniform(lo, hi)
        point = [line, centre] if axis == "z" else [centre, line]
        self.doors.append({"centre": point, "axis": axis, "width": float(width), "rooms": [a, b], "kind": kind})
        return True


def _snap(value: float) -> float:
    return float(np.round(value / _SNAP) * _SNAP)


def _shared_edge(ra, rb):
    """(axis the edge runs along, line coordinate, start, end) of two touching rects, or None."""
    for const, along, axis in ((0, 1, "z"), (1, 0, "x")):  # const 0: an edge at constant x
        if abs(ra[const + 2] - rb[const]) < _EPS:
            line = ra[const + 2]
        elif abs(rb[const + 2] - ra[const]) < _EPS:
            line = ra[const]
        else:
            continue
        s0, s1 = max(ra[along], rb[along]), min(ra[along + 2], rb[along + 2])
        if s1 - s0 > _EPS:
            return axis, line, s0, s1
    return None


def _split(rng, start, stop, lo, hi, *, spread=0.3):
    """Cut points splitting [start, stop] into parts averaging lo..hi metres, each within
    ``1 +- spread`` of the average (so a row of offices looks alike at a small spread)."""
    length = stop - start
    n_min = max(1, int(np.ceil(length / hi - 1e-9)))
    n_max = max(1, int(np.floor(length / lo + 1e-9)))
    n = int(rng.integers(n_min, max(n_min, n_max) + 1))
    weights = rng.uniform(1 - spread, 1 + spread, n)
    cuts = start + np.cumsum(weights / weights.sum() * length)
    return [start, *[_snap(c) for c in cuts[:-1]], stop]


# The large styles (home, campus) build their hallways out of wings: a corridor with a band
# of rooms along each side. A wing is described along its own axes: u along the corridor,
# v across it.


def _axis_rect(axis: str, u0, v0, u1, v1) -> list:
    """World [x0, z0, x1, z1] of the rect [u0, u1] x [v0, v1] in a frame whose u runs along ``axis``."""
    return [u0, v0, u1, v1] if axis == "x" else [v0, u0, v1, u1]


def _pack(rng, length: float, palette) -> list:
    """Room kinds and widths filling ``length`` metres exactly.

    ``palette`` holds ``(kind, min width, max width, weight)``; kinds are drawn by weight
    with a width in their range until the next would overflow; the slack goes to one more
    room, of a kind drawn among those it fits, where stretching the rest would widen them
    by more than a fifth; then all widths are stretched to fill. Returns ``[(kind, start,
    stop)]`` with snapped cut points (empty when nothing fits).
    """
    weights = np.array([p[3] for p in palette], dtype=float)
    kinds, widths = [], []
    while True:
        kind, lo, hi, _ = palette[int(rng.choice(len(palette), p=weights / weights.sum()))]
        width = rng.uniform(lo, hi)
        if sum(widths) + width > length:
            slack = length - sum(widths)
            fits = [k for k, p in enumerate(palette) if p[1] <= slack]
            if fits and (not widths or length > 1.2 * sum(widths)):
                chosen = fits[int(rng.choice(len(fits), p=weights[fits] / weights[fits].sum()))]
                kinds.append(palette[chosen][0])
                widths.append(slack)
            break
        kinds.append(kind)
        widths.append(width)
    if not kinds:
        return []
    cuts = np.cumsum(np.array(widths) * length / sum(widths))
    edges = [0.0, *[_snap(c) for c in cuts[:-1]], length]
    return [(kind, edges[i], edges[i + 1]) for i, kind in enumerate(kinds)]


@dataclass
class _Wing:
    """A corridor from ``root`` to ``far`` along ``axis`` (far < root: it runs towards -u),
    across [c0, c1], lined by band A (v in [c0 - depth_a, c0]) and band B (v in [c1,
    c1 + depth_b]); either band may be empty. ``end_depth`` > 0 puts a room across the far
    end, otherwise the corridor runs to the end wall. ``reserved`` lists per band the u
    intervals where a connector corridor crosses the band to a branch wing."""

    axis: str
    root: float
    far: float
    c0: float
    c1: float
    depth_a: float
    depth_b: float
    end_depth: float = 0.0
    reserved: dict = field(default_factory=lambda: {"a": [], "b": []})

    @property
    def sign(self) -> int:
        return 1 if self.far > self.root else -1

    def footprint(self) -> list:
        u0, u1 = sorted((self.root, self.far))
        return _axis_rect(self.axis, u0, self.c0 - self.depth_a, u1, self.c1 + self.depth_b)

    def band(self, side: str) -> tuple[float, float]:
        return (self.c0 - self.depth_a, self.c0) if side == "a" else (self.c1, self.c1 + self.depth_b)


def _band_segments(lay: _Layout, axis: str, u0, u1, v0, v1, reserved, group) -> list:
    """Split the band [u0, u1] x [v0, v1] at the ``reserved`` u intervals, which become
    connector corridors (group ``group``) across it; returns the rest as ``(axis, u0, u1,
    v0, v1)`` segments for rooms."""
    segments, start = [], u0
    for r0, r1 in sorted(reserved):
        lay.add(*_axis_rect(axis, r0, v0, r1, v1), "corridor", group=group)
        if r0 - start > _EPS:
            segments.append((axis, start, r0, v0, v1))
        start = r1
    if u1 - start > _EPS:
        segments.append((axis, start, u1, v0, v1))
    return segments


def _add_wing(lay: _Layout, wing: _Wing, group) -> tuple[int, list, int | None]:
    """Add a wing's corridor, connectors and end room to ``lay``.

    Returns the corridor's index, the band segments left for rooms as ``(axis, u0, u1, v0,
    v1, side)`` (side "a" or "b"), and the end room's index (None without one). The end
    room is typed "end"; the caller types and doors it.
    """
    end_wall = wing.far - wing.sign * wing.end_depth
    u_lo, u_hi = sorted((wing.root, end_wall))
    corridor = lay.add(*_axis_rect(wing.axis, u_lo, wing.c0, u_hi, wing.c1), "corridor", group=group)
    segments = []
    for side in ("a", "b"):
        v0, v1 = wing.band(side)
        if v1 - v0 > _EPS:
            segments += [(*seg, side) for seg in _band_segments(lay, wing.axis, u_lo, u_hi, v0, v1,
                                                                 wing.reserved[side], group)]
    end = None
    if wing.end_depth > 0:
        e0, e1 = sorted((end_wall, wing.far))
        end = lay.add(*_axis_rect(wing.axis, e0, wing.c0 - wing.depth_a, e1, wing.c1 + wing.depth_b), "end")
    return corridor, segments, end


def _overlaps(rect, others) -> bool:
    """Whether ``rect`` overlaps any of ``others`` with positive area (touching is fine)."""
    return any(rect[0] < o[2] - _EPS and o[0] < rect[2] - _EPS and rect[1] < o[3] - _EPS and o[1] < rect[3] - _EPS
               for o in others)


def _cycles(lay: _Layout) -> int:
    """Independent cycles of the room graph (rooms joined by doors and open edges), counting
    two doors between the same rooms as a cycle: edges - nodes + components."""
    parent = list(range(len(lay.rects)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    edges = [d["rooms"] for d in lay.doors] + [o["rooms"] for o in _openings(lay)]
    for a, b in edges:
        parent[find(a)] = find(b)
    components = len({find(i) for i in range(len(parent))})
    return len(edges) - len(parent) + components


def _office_layout(rng, o: GeneratorOptions) -> _Layout:
    width = _snap(rng.uniform(16.0, 30.0))
    depth = _snap(rng.uniform(10.0, min(24.0, width)))
    lay = _Layout(width, depth, o.wall_thickness, o.door_width)
    hall_group = 0
    lobby = rng.random() < 0.6
    xs = _snap(rng.uniform(4.0, 6.5)) if lobby else 0.0
    if lobby:
        lay.add(0, 0, xs, depth, "lobby", group=hall_group)
    bands = []  # (x0, z0, x1, z1, corridor rect index or indices)
    if depth < 15.0:
        c = rng.uniform(1.6, 2.2)
        a = _snap(rng.uniform(3.5, depth - c - 3.5))
        corridor = lay.add(xs, a, width, a + c, "corridor", group=hall_group)
        bands += [(xs, 0, width, a, [corridor]), (xs, lay.rects[corridor][3], width, depth, [corridor])]
    else:
        c = rng.uniform(1.6, 2.0)
        m = rng.uniform(4.0, max(4.0, min(8.0, depth - 2 * c - 7.0)))
        a = _snap(rng.uniform(3.5, depth - 2 * c - m - 3.5))
        z1, z2 = _snap(a + c), _snap(a + c + m)
        corr1 = lay.add(xs, a, width, z1, "corridor", group=hall_group)
        corr2 = lay.add(xs, z2, width, _snap(z2 + c), "corridor", group=hall_group)
        x_end = _snap(width - c)
        lay.add(x_end, z1, width, z2, "corridor", group=hall_group)
        x_start = xs
        if not lobby or rng.random() < 0.4:
            x_start = _snap(xs + c)
            lay.add(xs, z1, x_start, z2, "corridor", group=hall_group)
        bands += [(xs, 0, width, a, [corr1]), (xs, lay.rects[corr2][3], width, depth, [corr2])]
        if m >= 7.0:
            zm = _snap((z1 + z2) / 2)
            bands += [(x_start, z1, x_end, zm, [corr1]), (x_start, zm, x_end, z2, [corr2])]
        else:
            bands.append((x_start, z1, x_end, z2, [corr1, corr2]))
    rooms = []  # (rect index, band number)
    for number, (x0, z0, x1, z1, _) in enumerate(bands):
        cuts = _split(rng, x0, x1, 3.0, 4.6, spread=0.12)
        for u0, u1 in zip(cuts[:-1], cuts[1:]):
            rooms.append((lay.add(u0, z0, u1, z1, "office"), number))
    # Room types: the biggest rooms meet, a few small ones serve, the rest are offices.
    area = np.array([_area(lay.rects[r]) for r, _ in rooms])
    order = list(np.argsort(-area, kind="stable"))
    n = len(rooms)
    n_meeting = 0 if n < 5 else (1 if n < 14 else 2)
    for k in order[:n_meeting]:
        lay.types[rooms[k][0]] = "meeting"
    rest = [k for k in order[n_meeting:]]
    rng.shuffle(rest)
    service = ["bathroom", "kitchen"] + (["bathroom"] if n >= 12 else []) + (["storage"] if n >= 6 else [])
    for k, kind in zip(rest, service):
        lay.types[rooms[k][0]] = kind
    for k, (r, number) in enumerate(rooms):
        corridors = bands[number][4]
        if len(corridors) == 2:  # an inner room between two corridors: one door, sometimes both
            first = int(rng.integers(2))
            _must(lay.door(rng, r, corridors[first]))
            if rng.random() < 0.25 and lay.types[r] in ("office", "meeting"):
                lay.door(rng, r, corridors[1 - first])
        else:
            _must(lay.door(rng, r, corridors[0]))
        if k > 0 and rooms[k - 1][1] == number and rng.random() < 0.15 and \
                lay.types[r] == "office" and lay.types[rooms[k - 1][0]] == "office":
            lay.door(rng, r, rooms[k - 1][0], kind="connecting")
    if lobby:  # rooms at the lobby's side may open onto it
        for r, _ in rooms:
            if _shared_edge(lay.rects[r], lay.rects[0]) and rng.random() < 0.3 and lay.types[r] != "bathroom":
                lay.door(rng, r, 0)
    return lay


def _apartment_layout(rng, o: GeneratorOptions) -> _Layout:
    width = _snap(rng.uniform(9.0, 16.0))
    depth = _snap(rng.uniform(8.0, min(12.0, width)))
    lay = _Layout(width, depth, o.wall_thickness, o.door_width)
    hub = 0
    p = _snap(float(np.clip(rng.uniform(0.38, 0.5) * width, 4.0, width - 5.2)))
    c = rng.uniform(1.2, 1.6)
    zc = _snap(rng.uniform(2.8, min(5.0, depth - c - 2.8)))
    zc1 = _snap(zc + c)
    end_room = rng.random() < 0.5 and width - p >= 2 * 2.6 + 2.8
    x_end = _snap(width - rng.uniform(2.8, 3.8)) if end_room else width
    # Public zone: kitchen (and maybe dining) along one side, the living room opening onto the corridor.
    k = _snap(rng.uniform(2.6, min(3.6, zc)))
    low_side = rng.random() < 0.5 or depth - k < zc1
    kz0, kz1 = (0.0, k) if low_side else (_snap(depth - k), depth)
    lz0, lz1 = (k, depth) if low_side else (0.0, _snap(depth - k))
    living = lay.add(0, lz0, p, lz1, "living_room", group=hub)
    corridor = lay.add(p, zc, x_end, zc1, "corridor", group=hub)
    if p >= 5.4 and rng.random() < 0.4:
        kx = _snap(rng.uniform(2.6, p - 2.6))
        kitchen = lay.add(0, kz0, kx, kz1, "kitchen")
        dining = lay.add(kx, kz0, p, kz1, "dining")
        _must(lay.door(rng, dining, living, width=rng.uniform(1.2, 1.8), kind="opening", at_end=False))
        _must(lay.door(rng, kitchen, dining))
        if rng.random() < 0.5:
            lay.door(rng, kitchen, living)
    else:
        kitchen = lay.add(0, kz0, p, kz1, "kitchen")
        wide = rng.random() < 0.5
        _must(lay.door(rng, kitchen, living, width=rng.uniform(1.2, 1.8) if wide else None,
                       kind="opening" if wide else "door"))
    # Private zone: rooms on both sides of the corridor, and maybe one across its end.
    rooms = []
    for z0, z1 in ((0.0, zc), (zc1, depth)):
        cuts = _split(rng, p, x_end, 2.5, 4.2)
        band = [lay.add(u0, z0, u1, z1, "bedroom") for u0, u1 in zip(cuts[:-1], cuts[1:])]
        rooms.append(band)
    flat = [r for band in rooms for r in band]
    if end_room:
        end = lay.add(x_end, 0, width, depth, "bedroom")
    area = np.array([_area(lay.rects[r]) for r in flat])
    small = [flat[i] for i in np.argsort(area, kind="stable")]
    lay.types[small[0]] = "bathroom"
    if len(flat) >= 4:
        second = "bathroom" if rng.random() < 0.5 else "bedroom"
        lay.types[small[1]] = "storage" if _area(lay.rects[small[1]]) < 9.0 else second
    bedrooms = [r for r in flat if lay.types[r] == "bedroom"]
    if len(bedrooms) >= 4:
        lay.types[bedrooms[int(rng.integers(len(bedrooms)))]] = "office"
    for band in rooms:
        for i, r in enumerate(band):
            neighbours = [band[j] for j in (i - 1, i + 1) if 0 <= j < len(band)]
            ensuite = [n for n in neighbours if lay.types[n] == "bedroom"]
            if lay.types[r] == "bathroom" and ensuite and rng.random() < 0.25:
                _must(lay.door(rng, r, ensuite[0]))
            else:
                _must(lay.door(rng, r, corridor))
        if lay.types[band[0]] in ("bedroom", "office") and rng.random() < 0.3:
            lay.door(rng, band[0], living)  # a second way in: a loop through the living room
    if end_room:
        _must(lay.door(rng, end, corridor, at_end=False))
    return lay


class _NoFit(Exception):
    """A layout step that must succeed did not (the attempt is abandoned)."""


def _must(ok: bool) -> None:
    if not ok:
        raise _NoFit


def _area(rect) -> float:
    return (rect[2] - rect[0]) * (rect[3] - rect[1])


def _transform(lay: _Layout, rng) -> None:
    """Randomly transpose and mirror the layout, then centre it on the origin (in place)."""
    transpose, flip_x, flip_z = rng.random(3) < 0.5
    w, d = lay.width, lay.depth

    def point(x, z):
        if flip_x:
            x = w - x
        if flip_z:
            z = d - z
        if transpose:
            x, z = z, x
        return x, z

    for rect in lay.rects:
        (ax, az), (bx, bz) = point(rect[0], rect[1]), point(rect[2], rect[3])
        rect[:] = [min(ax, bx), min(az, bz), max(ax, bx), max(az, bz)]
    for door in lay.doors:
        door["centre"] = list(point(*door["centre"]))
        if transpose:
            door["axis"] = "x" if door["axis"] == "z" else "z"
    if transpose:
        lay.width, lay.depth = d, w
    half_w, half_d = _snap(lay.width / 2), _snap(lay.depth / 2)
    for rect in lay.rects:
        rect[:] = [rect[0] - half_w, rect[1] - half_d, rect[2] - half_w, rect[3] - half_d]
    for door in lay.doors:
        door["centre"] = [door["centre"][0] - half_w, door["centre"][1] - half_d]


# --------------------------------------------------------------------------- geometry


class _Builder:
    """Collects boxes and quads, then makes one SceneMesh (24 vertices per box, 4 per quad)."""

    # Each face of a box (mesh.UNIT_CUBE_FACES, the same order) and its shade.
    _SHADE = np.array([0.80, 0.80, 0.55, 1.00, 0.90, 0.70])

    def __init__(self, rng):
        self.rng = rng
        self.items = []  # (lo (3,), hi (3,), faces (indices into UNIT_CUBE_FACES), category, object, colour)
        self.next_object = 0

    def new_object(self) -> int:
        self.next_object += 1
        return self.next_object - 1

    def colour(self, category: int, spread: float = 0.12) -> np.ndarray:
        base = COLOURS[category].astype(np.float64)
        return base * self.rng.uniform(1 - spread, 1 + spread / 2) + self.rng.uniform(-10, 10, 3)

    def box(self, lo, hi, category: int, obj: int, colour) -> None:
        self.items.append((lo, hi, (0, 1, 2, 3, 4, 5), category, obj, colour))

    def quad(self, x0, z0, x1, z1, y, *, up: bool, category: int, obj: int, colour) -> None:
        self.items.append(((x0, y, z0), (x1, y, z1), (3,) if up else (2,), category, obj, colour))

    def mesh(self) -> SceneMesh:
        faces_of = [np.asarray(item[2]) for item in self.items]
        n_faces = np.array([len(f) for f in faces_of])
        item_of_face = np.repeat(np.arange(len(self.items)), n_faces)
        face_kind = np.concatenate(faces_of)
        lo = np.array([item[0] for item in self.items], dtype=np.float64)[item_of_face]
        hi = np.array([item[1] for item in self.items], dtype=np.float64)[item_of_face]
        corners = lo[:, None, :] + UNIT_CUBE_FACES[face_kind] * (hi - lo)[:, None, :]  # (F, 4, 3)
        colour = np.array([item[5] for item in self.items])[item_of_face]
        colour = np.clip(colour * self._SHADE[face_kind][:, None], 0, 255)
        quad_index = np.arange(len(face_kind))[:, None] * 4
        triangles = np.concatenate([quad_index + [0, 1, 2], quad_index + [0, 2, 3]], axis=1).reshape(-1, 3)
        category = np.array([item[3] for item in self.items])[item_of_face]
        obj = np.array([item[4] for item in self.items])[item_of_face]
        return SceneMesh(
            vertices=corners.reshape(-1, 3),
            colors=np.repeat(colour, 4, axis=0).round(),
            faces=triangles,
            face_category=np.repeat(category, 2),
            face_object=np.repeat(obj, 2),
        )


def _walls(lay: _Layout, b: _Builder, o: GeneratorOptions) -> None:
    """Wall boxes on every edge between rects of different groups, cut by the doors."""
    t, h = o.wall_thickness, o.wall_height
    rects, groups = np.array(lay.rects), lay.groups
    for const, along, axis in ((0, 1, "z"), (1, 0, "x")):
        lines: dict[float, list] = {}
        for i, r in enumerate(rects):
            lines.setdefault(round(r[const], 6), []).append((r[along], r[along + 2], +1, i))
            lines.setdefault(round(r[const + 2], 6), []).append((r[along], r[along + 2], -1, i))
        for line, edges in lines.items():
            breaks = sorted({v for s0, s1, _, _ in edges for v in (s0, s1)})
            segments = []
            for s0, s1 in zip(breaks[:-1], breaks[1:]):
                mid = (s0 + s1) / 2
                side = {sign: groups[i] for e0, e1, sign, i in edges if e0 < mid < e1}
                if side.get(+1) != side.get(-1):
                    if segments and abs(segments[-1][1] - s0) < _EPS:
                        segments[-1][1] = s1
                    else:
                        segments.append([s0, s1])
            cuts = sorted((d["centre"][along] - d["width"] / 2, d["centre"][along] + d["width"] / 2)
                          for d in lay.doors if d["axis"] == axis and abs(d["centre"][const] - line) < 1e-4)
            for s0, s1 in segments:
                pieces, start = [], s0 - t / 2
                for c0, c1 in cuts:
                    if s0 < c0 and c1 < s1:
                        pieces.append((start, c0))
                        start = c1
                pieces.append((start, s1 + t / 2))
                for p0, p1 in pieces:
                    if p1 - p0 > 1e-3:
                        lo, hi = [0.0] * 3, [h] * 3
                        lo[2 * const], hi[2 * const] = line - t / 2, line + t / 2
                        lo[2 * along], hi[2 * along] = p0, p1
                        b.box(lo, hi, WALL, b.new_object(), b.colour(WALL, 0.05))
    for door in lay.doors:
        const = 0 if door["axis"] == "z" else 2
        along = 2 - const
        lo, hi = [0.0, o.door_height, 0.0], [0.0, h, 0.0]
        lo[const], hi[const] = door["centre"][const // 2] - t / 2, door["centre"][const // 2] + t / 2
        lo[along] = door["centre"][along // 2] - door["width"] / 2
        hi[along] = door["centre"][along // 2] + door["width"] / 2
        b.box(lo, hi, DOOR, b.new_object(), b.colour(DOOR))


def _openings(lay: _Layout) -> list:
    """The open edges between rects of one group (a corridor running into its hub)."""
    found = []
    for i in range(len(lay.rects)):
        for j in range(i + 1, len(lay.rects)):
            if lay.groups[i] == lay.groups[j]:
                edge = _shared_edge(lay.rects[i], lay.rects[j])
                if edge is not None:
                    axis, line, s0, s1 = edge
                    centre = [line, (s0 + s1) / 2] if axis == "z" else [(s0 + s1) / 2, line]
                    found.append({"centre": centre, "axis": axis, "width": float(s1 - s0 - lay.thickness),
                                  "rooms": [i, j], "kind": "open"})
    return found


def _layout(rng, style: str, o: GeneratorOptions) -> _Layout:
    if style == "office":
        return _office_layout(rng, o)
    if style == "apartment":
        return _apartment_layout(rng, o)
    # The large styles live in their own modules, which import the helpers here.
    if style == "home":
        from navkit.scene.generate_home import home_layout

        return home_layout(rng, o)
    from navkit.scene.generate_campus import campus_layout

    return campus_layout(rng, o)


def _build(rng, style: str, o: GeneratorOptions):
    try:
        lay = _layout(rng, style, o)
    except _NoFit:
        return None
    _transform(lay, rng)
    b = _Builder(rng)
    t, h = o.wall_thickness, o.wall_height
    for rect in lay.rects:
        b.quad(*rect, 0.0, up=True, category=FLOOR, obj=b.new_object(), colour=b.colour(FLOOR, 0.2))
    # The ceiling stops at the walls' faces: a wall's inside must not be roofed over, or an
    # upward ray from inside it (how gtmaps finds solids) would meet the ceiling first.
    openings = _openings(lay)
    ceiling, ceiling_colour = b.new_object(), b.colour(CEILING, 0.03)
    for x0, z0, x1, z1 in lay.rects:
        b.quad(x0 + t / 2, z0 + t / 2, x1 - t / 2, z1 - t / 2, h, up=False, category=CEILING, obj=ceiling,
               colour=ceiling_colour)
    for opening in openings:  # and over the open edge between a corridor and its hub
        (x, z), half = opening["centre"], opening["width"] / 2
        strip = (x - t / 2, z - half, x + t / 2, z + half) if opening["axis"] == "z" else \
            (x - half, z - t / 2, x + half, z + t / 2)
        b.quad(*strip, h, up=False, category=CEILING, obj=ceiling, colour=ceiling_colour)
    _walls(lay, b, o)
    for index in range(len(lay.rects)):
        if not _furnish(rng, lay, index, openings, b):
            return None
    x0, z0 = min(r[0] for r in lay.rects), min(r[1] for r in lay.rects)
    x1, z1 = max(r[2] for r in lay.rects), max(r[3] for r in lay.rects)
    meta = {
        "floor_y": 0.0,
        "ceiling_height": h,
        "wall_thickness": t,
        "door_height": o.door_height,
        "size": [x1 - x0, z1 - z0],
        "bounds": [x0 - t / 2, z0 - t / 2, x1 + t / 2, z1 + t / 2],
        "rooms": [{"id": i, "type": kind, "bounds": list(rect)} for i, (kind, rect) in
                  enumerate(zip(lay.types, lay.rects))],
        "doors": lay.doors,
        "openings": openings,
    }
    return b.mesh(), meta


# --------------------------------------------------------------------------- furniture
#
# An item is drawn in a local frame: u along the wall it stands against (0..w), v away from
# the wall into the room (0..d), y up. Each box is (u0, u1, v0, v1, y0, y1, category name,
# part) where boxes with the same part form one object.


def _bed(rng):
    bw, bl = rng.choice([rng.uniform(0.9, 1.1), rng.uniform(1.4, 1.8)]), rng.uniform(1.9, 2.1)
    ns = 0.45 if rng.random() < 0.7 else 0.0
    boxes = [(ns, ns + bw, 0, bl, 0, 0.5, "bed", 0), (ns, ns + bw, 0, 0.08, 0.5, 1.0, "bed", 0),
             (ns + 0.1, ns + bw - 0.1, 0.12, 0.5, 0.5, 0.62, "cushion", 1)]
    if ns:
        boxes += [(0, ns - 0.02, 0, 0.4, 0, 0.55, "chest_of_drawers", 2),
                  (ns + bw + 0.02, 2 * ns + bw, 0, 0.4, 0, 0.55, "chest_of_drawers", 3)]
    return 2 * ns + bw, bl, boxes


def _simple(category, w, d, h, y0=0.0):
    def item(rng):
        ww, dd, hh = (rng.uniform(*v) if isinstance(v, tuple) else v for v in (w, d, h))
        return ww, dd, [(0, ww, 0, dd, y0, y0 + hh, category, 0)]
    return item


def _desk(rng):
    w = rng.uniform(1.2, 1.6)
    boxes = [(0, w, 0, 0.7, 0, 0.75, "table", 0), (w / 2 - 0.25, w / 2 + 0.25, 0.8, 1.3, 0, 0.9, "chair", 1)]
    if rng.random() < 0.7:
        boxes.append((w / 2 - 0.3, w / 2 + 0.3, 0.08, 0.16, 0.75, 1.15, "tv_monitor", 2))
    return w, 1.3, boxes


def _sofa(rng):
    w = rng.uniform(1.6, 2.4)
    boxes = [(0, w, 0, 0.9, 0, 0.45, "sofa", 0), (0, w, 0, 0.22, 0.45, 0.85, "sofa", 0)]
    for k, u in enumerate(np.linspace(0.25, w - 0.65, int(rng.integers(2, 4)))):
        boxes.append((u, u + 0.4, 0.25, 0.6, 0.45, 0.6, "cushion", 1 + k))
    d = 0.9
    if rng.random() < 0.7:
        boxes.append((w / 2 - 0.5, w / 2 + 0.5, 1.45, 2.0, 0, 0.45, "table", 9))
        d = 2.0
    return w, d, boxes


def _tv_stand(rng):
    w = rng.uniform(1.0, 1.6)
    return w, 0.45, [(0, w, 0, 0.45, 0, 0.5, "cabinet", 0),
                     (0.1, w - 0.1, 0.15, 0.23, 0.5, 1.1, "tv_monitor", 1)]


def _sink(rng):
    return 0.6, 0.45, [(0, 0.6, 0, 0.45, 0, 0.85, "sink", 0), (0.05, 0.55, 0, 0.03, 1.2, 1.9, "mirror", 1)]


def _toilet(rng):
    return 0.4, 0.7, [(0, 0.4, 0, 0.7, 0, 0.45, "toilet", 0), (0, 0.4, 0, 0.2, 0, 0.8, "toilet", 0)]


def _counter(rng):
    w = rng.uniform(1.6, 3.2)
    u = rng.uniform(0.1, w - 0.6)
    return w, 0.6, [(0, w, 0, 0.6, 0, 0.9, "counter", 0), (u, u + 0.5, 0.08, 0.5, 0.85, 0.92, "sink", 1)]


def _table_set(rng, *, meeting=False, against_wall=False):
    """A table with chairs along both long sides, or (against a wall) along the free one."""
    tw = rng.uniform(1.4, 3.2) if meeting else rng.uniform(0.8, 1.8)
    td = rng.uniform(0.9, 1.2) if meeting else rng.uniform(0.8, 1.0)
    v = 0.0 if against_wall else 0.55
    boxes = [(0, tw, v, v + td, 0, 0.75, "table", 0)]
    n = max(1, int(tw / 0.6))
    for k in range(n):
        u = (k + 0.5) * tw / n
        if not against_wall:  # a row of chairs against a wall would wall in the floor between them
            boxes.append((u - 0.22, u + 0.22, 0, 0.45, 0, 0.9, "chair", 1 + k))
        boxes.append((u - 0.22, u + 0.22, v + td + 0.1, v + td + 0.55, 0, 0.9, "chair", 1 + n + k))
    return tw, v + td + 0.55, boxes


def _meeting_set(rng):
    return _table_set(rng, meeting=True)


def _wall_table_set(rng):
    return _table_set(rng, against_wall=True)


def _wall_meeting_set(rng):
    return _table_set(rng, meeting=True, against_wall=True)


def _island(rng):
    w = rng.uniform(1.2, 1.8)
    boxes = [(0, w, 0, 0.8, 0, 0.9, "counter", 0)]
    for k, u in enumerate(np.linspace(0.1, w - 0.45, max(1, int(w / 0.6)))):
        boxes.append((u, u + 0.35, 0.9, 1.25, 0, 0.65, "stool", 1 + k))
    return w, 1.25, boxes


def _storage_boxes(rng):
    n = int(rng.integers(1, 4))
    boxes, u = [], 0.0
    for k in range(n):
        w, d = rng.uniform(0.4, 0.7), rng.uniform(0.35, 0.6)
        boxes.append((u, u + w, 0, d, 0, rng.uniform(0.3, 0.8), "objects", k))
        u += w + 0.02
    return u - 0.02, max(b[3] for b in boxes), boxes


_PLANT = _simple("plant", (0.35, 0.5), (0.35, 0.5), (0.7, 1.4))
_PICTURE = _simple("picture", (0.5, 1.0), 0.03, (0.4, 0.7), y0=1.3)
_WARDROBE = _simple("cabinet", (1.0, 2.0), 0.6, 2.0)
_DRESSER = _simple("chest_of_drawers", (0.8, 1.4), 0.5, (0.8, 1.0))
_SHELF = _simple("shelving", (0.8, 1.6), 0.35, (1.6, 2.0))
_ARMCHAIR = _simple("chair", (0.7, 0.9), (0.7, 0.9), 0.8)
_FILING = _simple("cabinet", 0.45, 0.6, (1.0, 1.3))
_FRIDGE = _simple("appliances", 0.7, 0.7, 1.8)
_BATHTUB = _simple("bathtub", (1.5, 1.7), 0.75, 0.55)
_SHOWER = _simple("shower", 0.9, 0.9, 2.0)
_TOWEL = _simple("towel", 0.5, 0.04, 0.6, y0=0.9)
_SIDEBOARD = _simple("cabinet", (1.2, 1.8), 0.45, 0.85)
_FIREPLACE = _simple("fireplace", 1.4, 0.5, 1.1)
_SEATING = _simple("seating", (1.2, 1.8), 0.6, 0.45)
_WALL_TV = _simple("tv_monitor", 1.2, 0.06, 0.7, y0=1.0)
_BOARD = _simple("board_panel", 1.5, 0.03, 1.1, y0=0.9)
_RECEPTION = _simple("counter", (1.6, 2.4), 0.7, 1.1)
_CORRIDOR_CABINET = _simple("cabinet", (0.8, 1.2), 0.4, 0.9)


def _bath_or_shower(rng):
    return (_BATHTUB if rng.random() < 0.6 else _SHOWER)(rng)


#: Per room type: (item, placement, probability, how many) in placement order. Placement is
#: "wall" (backed against a wall) or "centre" (in the open); a tuple of items with a tuple of
#: placements gives alternatives tried in turn;
#: probability 1 marks an item the room must have (the attempt is abandoned when it does not
#: fit).
_FURNITURE = {
    "bedroom": [(_bed, "wall", 1.0, 1), (_WARDROBE, "wall", 0.8, 1), (_DRESSER, "wall", 0.5, 1),
                (_desk, "wall", 0.3, 1), (_PLANT, "wall", 0.3, 1), (_PICTURE, "wall", 0.5, 1)],
    "bathroom": [(_toilet, "wall", 1.0, 1), (_sink, "wall", 1.0, 1), (_bath_or_shower, "wall", 0.8, 1),
                 (_TOWEL, "wall", 0.5, 1)],
    "kitchen": [(_counter, "wall", 1.0, 1), (_counter, "wall", 0.5, 1), (_FRIDGE, "wall", 0.8, 1),
                (_island, "centre", 0.25, 1), (_table_set, "centre", 0.35, 1), (_PLANT, "wall", 0.2, 1)],
    "living_room": [(_sofa, "wall", 1.0, 1), (_tv_stand, "wall", 0.8, 1), (_table_set, "centre", 0.5, 1),
                    (_SHELF, "wall", 0.6, 1), (_ARMCHAIR, "wall", 0.6, 2), (_PLANT, "wall", 0.7, 2),
                    (_FIREPLACE, "wall", 0.15, 1), (_PICTURE, "wall", 0.6, 1)],
    "dining": [((_table_set, _wall_table_set), ("centre", "wall"), 1.0, 1), (_SIDEBOARD, "wall", 0.6, 1), (_PLANT, "wall", 0.5, 1),
               (_PICTURE, "wall", 0.5, 1)],
    "office": [(_desk, "wall", 1.0, 1), (_desk, "wall", 0.6, 2), (_SHELF, "wall", 0.6, 1),
               (_FILING, "wall", 0.6, 1), (_PLANT, "wall", 0.4, 1)],
    "meeting": [((_meeting_set, _wall_meeting_set), ("centre", "wall"), 1.0, 1), (_WALL_TV, "wall", 0.7, 1),
                (_BOARD, "wall", 0.5, 1), (_PLANT, "wall", 0.5, 1), (_SIDEBOARD, "wall", 0.3, 1)],
    "storage": [(_SHELF, "wall", 1.0, 1), (_SHELF, "wall", 0.8, 2), (_storage_boxes, "wall", 0.7, 2),
                (_FILING, "wall", 0.4, 1)],
    "corridor": [(_PICTURE, "wall", 0.4, 2), (_PLANT, "wall", 0.3, 1), (_CORRIDOR_CABINET, "wall", 0.2, 1)],
    "lobby": [(_RECEPTION, "centre", 0.7, 1), (_SEATING, "wall", 0.9, 2), (_PLANT, "wall", 0.8, 3)],
}

def _lab_bench(rng):
    """A bench (single or double sided) with equipment on top and stools along one side."""
    w, d = rng.uniform(1.8, 3.6), rng.choice([rng.uniform(0.75, 0.9), rng.uniform(1.3, 1.5)])
    boxes = [(0, w, 0, d, 0, 0.9, "table", 0)]
    for k, u in enumerate(np.linspace(0.1, w - 0.6, int(rng.integers(1, 4)))):
        boxes.append((u, u + 0.5, 0.1, min(d - 0.1, 0.55), 0.9, rng.uniform(1.1, 1.5), "objects", 1 + k))
    for k, u in enumerate(np.linspace(0.2, w - 0.55, max(1, int(w / 0.9)))):
        boxes.append((u, u + 0.35, d + 0.1, d + 0.45, 0, 0.65, "stool", 10 + k))
    return w, d + 0.45, boxes


def _lecture_seating(rng):
    """Rows of desks with chairs behind them, an aisle between rows (open at both ends)."""
    w, rows = rng.uniform(2.4, 6.0), int(rng.integers(2, 7))
    boxes, v = [], 0.0
    n = max(1, int(w / 0.6))
    for r in range(rows):
        boxes.append((0, w, v, v + 0.45, 0, 0.75, "table", 100 * r))
        for k in range(n):
            u = (k + 0.5) * w / n
            boxes.append((u - 0.22, u + 0.22, v + 0.55, v + 0.95, 0, 0.9, "chair", 100 * r + 1 + k))
        v += 1.6
    return w, v - 0.65, boxes


#: A screen: (category, depth range, height range), placed by _place_screen.
_BEDROOM_SCREEN = ("cabinet", (0.4, 0.65), (1.8, 2.1))  # a wardrobe or a tall chest
_SHELF_SCREEN = ("shelving", (0.35, 0.45), (1.7, 2.0))
_WASHER = _simple("appliances", 0.6, 0.6, 0.9)
_FUME_HOOD = _simple("cabinet", (1.2, 1.8), 0.8, 2.2)
_EQUIPMENT = _simple("objects", (0.5, 1.2), (0.5, 0.9), (0.8, 1.8))
_LECTERN = _simple("table", 0.6, 0.5, 1.1)
_NOTICE = _simple("board_panel", (0.8, 1.6), 0.03, (0.6, 1.0), y0=1.0)

#: Homes: bedrooms, living rooms and studies often have a screen (a wardrobe or shelf)
#: inside the door, so the room's far side is hidden until the agent steps round it. A
#: screen entry comes first in its list (see _furnish).
_HOME_FURNITURE = {
    **_FURNITURE,
    "bedroom": [(_BEDROOM_SCREEN, "screen", 0.8, 1), *_FURNITURE["bedroom"]],
    "living_room": [(_SHELF_SCREEN, "screen", 0.6, 1), *_FURNITURE["living_room"]],
    "office": [(_SHELF_SCREEN, "screen", 0.5, 1), (_desk, "wall", 1.0, 1), (_SHELF, "wall", 0.6, 1),
               (_FILING, "wall", 0.4, 1), (_PLANT, "wall", 0.4, 1)],
    "closet": [(_SHELF, "wall", 1.0, 1), (_SHELF, "wall", 0.7, 1), (_storage_boxes, "wall", 0.6, 1)],
    "utility": [(_WASHER, "wall", 1.0, 1), (_WASHER, "wall", 0.6, 1), (_sink, "wall", 0.4, 1),
                (_SHELF, "wall", 0.6, 1), (_storage_boxes, "wall", 0.5, 1)],
}
#: Campus floors: cluttered labs and lecture rooms, screens in offices and labs.
_CAMPUS_FURNITURE = {
    **_FURNITURE,
    "office": [(_SHELF_SCREEN, "screen", 0.4, 1), *_FURNITURE["office"]],
    "lab": [(_SHELF_SCREEN, "screen", 0.5, 1), (_lab_bench, "centre", 1.0, 1), (_lab_bench, "centre", 0.8, 3),
            (_FUME_HOOD, "wall", 0.5, 2), (_SHELF, "wall", 0.7, 2), (_EQUIPMENT, "wall", 0.7, 3),
            (_FILING, "wall", 0.5, 1), (_sink, "wall", 0.5, 1), (_storage_boxes, "wall", 0.5, 2)],
    "lecture": [(_lecture_seating, "centre", 1.0, 1), (_BOARD, "wall", 0.9, 1), (_LECTERN, "wall", 0.7, 1),
                (_WALL_TV, "wall", 0.3, 1), (_PLANT, "wall", 0.3, 2)],
    "corridor": [*_FURNITURE["corridor"], (_NOTICE, "wall", 0.4, 2), (_SEATING, "wall", 0.2, 1)],
}

#: Pieces of furniture stand at least this far apart (metres), and each stands either against
#: a wall (within _TOUCH) or at least this far from it, so every pocket of floor between
#: them has a way in wide enough for the agent and no room is cut off. (Letting pieces
#: touch would let a bed and a wardrobe meeting at a corner wall in a patch of floor.)
_MIN_GAP = 0.55
_TOUCH = 0.03
#: Floor kept clear inside each door: this deep into the room, and this much beyond its jambs.
_DOOR_CLEAR_DEPTH, _DOOR_CLEAR_SIDE = 1.1, 0.25


def _furnish(rng, lay: _Layout, index: int, openings: list, b: _Builder) -> bool:
    """Place the furniture of room ``index``; False when a must-have item does not fit."""
    t = lay.thickness
    rx0, rz0, rx1, rz1 = lay.rects[index]
    interior = (rx0 + t / 2 + 0.01, rz0 + t / 2 + 0.01, rx1 - t / 2 - 0.01, rz1 - t / 2 - 0.01)
    keep_out = []
    for door in [*lay.doors, *openings]:
        if index not in door["rooms"]:
            continue
        (x, z), half = door["centre"], door["width"] / 2 + _DOOR_CLEAR_SIDE
        depth = _DOOR_CLEAR_DEPTH if door["kind"] != "open" else 1.0
        if door["axis"] == "z":  # wall at constant x
            keep_out.append((x - depth, z - half, x + depth, z + half))
        else:
            keep_out.append((x - half, z - depth, x + half, z + depth))
    table = _FURNITURE if lay.furniture is None else lay.furniture
    entries = table.get(lay.types[index], [])
    if entries and entries[0][1] == "screen":
        # A screen goes first, so it finds the floor inside the door free; when the room's
        # must-haves then do not fit round it, the room is furnished again without it.
        mark = len(b.items), b.next_object
        if _furnish_items(rng, lay, index, entries, interior, keep_out, b):
            return True
        del b.items[mark[0]:]
        b.next_object = mark[1]
        entries = entries[1:]
    return _furnish_items(rng, lay, index, entries, interior, keep_out, b)


def _furnish_items(rng, lay: _Layout, index: int, entries, interior, keep_out, b: _Builder) -> bool:
    narrow = min(interior[2] - interior[0], interior[3] - interior[1])
    placed: list[tuple] = []
    for item, mode, probability, count in entries:
        for _ in range(count):
            if probability < 1.0 and rng.random() >= probability:
                continue
            if mode == "screen":  # in front of the room's first door (its way in from the hallway)
                door = next((d for d in lay.doors if index in d["rooms"]), None)
                if door is not None:
                    _place_screen(rng, item, interior, door, keep_out, placed, b)
                continue
            if lay.types[index] == "corridor" and item is not _PICTURE and narrow < 1.7:
                continue  # keep narrow corridors clear
            choices = [(item, mode)] if isinstance(mode, str) else list(zip(item, mode))
            tries = 100 if probability >= 1.0 else 30
            if not any(_place(rng, i, m, interior, keep_out, placed, b, tries=tries) for i, m in choices) \
                    and probability >= 1.0:
                return False
    return True


def _place(rng, item, mode, interior, keep_out, placed, b: _Builder, tries: int = 40) -> bool:
    x0, z0, x1, z1 = interior
    for _ in range(tries):
        w, d, boxes = item(rng)
        side = int(rng.integers(4))
        length, across = (x1 - x0, z1 - z0) if side < 2 else (z1 - z0, x1 - x0)
        if mode == "wall":
            if w > length or d > across - _MIN_GAP:
                continue
            v_off = 0.0
            if rng.random() < 0.35:
                p = 0.0 if rng.random() < 0.5 else length - w
            else:
                p = rng.uniform(0.0, length - w)
        else:
            clear = _MIN_GAP + 0.05
            if w > length - 2 * clear or d > across - 2 * clear:
                continue
            p, v_off = rng.uniform(clear, length - w - clear), rng.uniform(clear, across - d - clear)
        foot = _to_world(side, interior, p, 0.0, w, v_off, v_off + d)
        if any(_overlap(foot, k) for k in keep_out):
            continue
        if any(_overlap(foot, q) or _gap(foot, q) < _MIN_GAP for q in placed):
            continue
        wall_gaps = (foot[0] - x0, foot[1] - z0, x1 - foot[2], z1 - foot[3])
        if any(_TOUCH < g < _MIN_GAP for g in wall_gaps):
            continue
        placed.append(foot)
        objects = {}
        for u0, u1, v0, v1, y0, y1, name, part in boxes:
            rect = _to_world(side, interior, p, u0, u1, v_off + v0, v_off + v1)
            category = category_index(name)
            if part not in objects:
                objects[part] = (b.new_object(), b.colour(category))
            obj, colour = objects[part]
            b.box((rect[0], y0, rect[1]), (rect[2], y1, rect[3]), category, obj, colour)
        return True
    return False


#: The way round a screen, the floor it leaves behind it, and its longest length (metres).
_SCREEN_PASS, _SCREEN_BEHIND, _SCREEN_LONGEST = 0.9, 1.3, 3.6


def _place_screen(rng, spec, interior, door, keep_out, placed, b: _Builder, tries: int = 20) -> bool:
    """A tall piece parallel to ``door``'s wall, 1.05 to 1.4 m into the room, from the side
    wall nearer the door to past the door's far jamb (or, where the door is far from both
    side walls, free-standing across it): from the doorway the room's far side is hidden,
    and the way round it (at least _SCREEN_PASS wide) is at its other end (or ends).
    ``spec`` is (category name, (min, max) depth, (min, max) height)."""
    name, depth_range, height_range = spec
    x0, z0, x1, z1 = interior
    (cx, cz), half = door["centre"], door["width"] / 2
    if door["axis"] == "x":  # the door's wall runs along x
        u_lo, u_hi, along, line, v_lo, v_hi = x0, x1, cx, cz, z0, z1
    else:
        u_lo, u_hi, along, line, v_lo, v_hi = z0, z1, cz, cx, x0, x1
    from_low = abs(line - v_lo) < abs(line - v_hi)  # the door is on the wall at v_lo
    near_low = along - u_lo <= u_hi - along
    free_standing = min(along - u_lo, u_hi - along) - half > 1.2
    for _ in range(tries):
        depth, height = rng.uniform(*depth_range), rng.uniform(*height_range)
        v0, overhang = rng.uniform(1.05, 1.4), rng.uniform(0.3, 0.8)
        if free_standing:
            a, c = along - half - overhang, along + half + overhang
            passes = min(a - u_lo, u_hi - c)
        else:
            a, c = (u_lo, along + half + overhang) if near_low else (along - half - overhang, u_hi)
            passes = (u_hi - u_lo) - (c - a)
        if passes < _SCREEN_PASS or c - a > _SCREEN_LONGEST or (v_hi - v_lo) - v0 - depth < _SCREEN_BEHIND:
            continue
        va, vb = (v_lo + v0, v_lo + v0 + depth) if from_low else (v_hi - v0 - depth, v_hi - v0)
        foot = (a, va, c, vb) if door["axis"] == "x" else (va, a, vb, c)
        if any(_overlap(foot, k) for k in keep_out) or \
                any(_overlap(foot, q) or _gap(foot, q) < _MIN_GAP for q in placed):
            continue
        placed.append(foot)
        category = category_index(name)
        b.box((foot[0], 0.0, foot[1]), (foot[2], height, foot[3]), category, b.new_object(), b.colour(category))
        return True
    return False


def _to_world(side, interior, p, u0, u1, v0, v1):
    """The world rect [x0, z0, x1, z1] of local [u0, u1] x [v0, v1] against wall ``side``."""
    x0, z0, x1, z1 = interior
    if side == 0:
        xs, zs = (x0 + p + u0, x0 + p + u1), (z0 + v0, z0 + v1)
    elif side == 1:
        xs, zs = (x0 + p + u0, x0 + p + u1), (z1 - v1, z1 - v0)
    elif side == 2:
        xs, zs = (x0 + v0, x0 + v1), (z0 + p + u0, z0 + p + u1)
    else:
        xs, zs = (x1 - v1, x1 - v0), (z0 + p + u0, z0 + p + u1)
    return (min(xs), min(zs), max(xs), max(zs))


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _gap(a, b) -> float:
    """Euclidean distance between two rects (0 when they touch or overlap)."""
    dx = max(a[0] - b[2], b[0] - a[2], 0.0)
    dz = max(a[1] - b[3], b[1] - a[3], 0.0)
    return float(np.hypot(dx, dz))
