"""Procedural homes: 100 to 350 m², 8 to 20 rooms, an L, T or U footprint.

A home is a *public bar* with one or two *wings* off its back (in the layout's own frame,
before :func:`navkit.scene.generate._transform` turns and mirrors it):

- the public bar (x from 0 to its length, z from 0 to 7-9.5 m) holds the living room,
  kitchen, maybe a dining room, a study, a utility room, a bathroom and closets. A hall runs
  along its back; the rooms below the hall open onto it, and the rooms at the bar's ends,
  full depth, open onto the hall's end (or onto the room between them and the hall). Where
  the hall is no wider than a wing's corridor it runs through to the front as an entry hall;
- each wing is a corridor leaving the hall, lined by bedrooms, bathrooms and closets and
  maybe closed by a room across its end: a dead-end branch. One wing at an end of the bar
  makes an L, one in the middle a T, one at each end a U (with a courtyard between). A U's
  wings may have rooms on their outer side only, so that two wings fit the area limit; the
  shape is drawn first (:data:`SHAPES`) and kept while sizes are redrawn, so homes come in
  those proportions (before, a U was redrawn as a fresh shape whenever it did not fit, and
  only about one home in eight was a U).

Bedrooms, bathrooms and closets have one door. The room graph is a tree plus at most one
loop: an open-plan kitchen (no wall between it and the living room) that keeps its own door
onto the hall, or a second door between two public rooms. Bedrooms, living rooms and
studies often hide their far side behind a wardrobe or shelf inside the door.
"""

from __future__ import annotations

from navkit.scene.generate import (
    _HOME_FURNITURE,
    GeneratorOptions,
    _add_wing,
    _area,
    _axis_rect,
    _cycles,
    _Layout,
    _NoFit,
    _pack,
    _shared_edge,
    _snap,
    _Wing,
)

#: Floor area (m², the sum of the rooms' rectangles) and room count (hallways included).
HOME_AREA = (100.0, 350.0)
HOME_ROOMS = (8, 20)
#: Room types that always have exactly one door.
ONE_DOOR = ("bedroom", "bathroom", "closet")
_PUBLIC = ("living_room", "kitchen", "dining", "office", "utility")
_HALL = 0  # the hallways' wall group: a hall and its wings' corridors open into each other
_WING_ROOMS = [("bedroom", 2.9, 4.2, 0.55), ("bathroom", 1.9, 2.6, 0.25), ("closet", 1.3, 1.8, 0.2)]
_FRONT_ROOMS = [("big", 3.8, 6.0, 0.5), ("mid", 2.6, 3.8, 0.3), ("small", 1.4, 2.2, 0.2)]
#: Footprint shapes and how often each is drawn.
SHAPES = {"L": 0.3, "T": 0.2, "U": 0.5}
#: Length of a wing's corridor (m).
WING_LENGTH = (8.0, 16.0)


def home_layout(rng, o: GeneratorOptions) -> _Layout:
    """A home's rooms, hallways and doors (in its own frame); raises _NoFit when no draw of
    the plan fits the area, room and loop limits."""
    for _ in range(4):
        # The shape is drawn first and kept while its sizes are redrawn, so that shapes come
        # in the proportions of SHAPES and not in those of how easily each fits the limits.
        shape = tuple(SHAPES)[int(rng.choice(len(SHAPES), p=list(SHAPES.values())))]
        for _ in range(60):
            lay = _try_home(rng, o, shape)
            if lay is not None:
                return lay
    raise _NoFit


def _wing_shape(rng, x0: float, c: float, *, single: bool) -> dict:
    depth_a = _snap(rng.uniform(3.2, 4.6))
    depth_b = 0.0 if single else _snap(rng.uniform(3.2, 4.6))
    return {"x0": x0, "a": depth_a, "b": depth_b, "c": c, "length": _snap(rng.uniform(*WING_LENGTH)),
            "end": _snap(rng.uniform(3.0, 4.2)) if rng.random() < 0.6 else 0.0}


def _width(w: dict) -> float:
    return w["a"] + w["c"] + w["b"]


def _try_home(rng, o: GeneratorOptions, shape: str) -> _Layout | None:
    c = _snap(rng.uniform(1.3, 1.6))
    depth = _snap(rng.uniform(7.0, 10.0))
    if shape == "L":
        wing = _wing_shape(rng, 0.0, c, single=rng.random() < 0.15)
        if wing["b"] == 0.0:  # one band: the corridor runs along the outer wall (band A is outside)
            wing["a"], wing["b"] = 0.0, wing["a"]
        wings = [wing]
        ha = wing["a"]
        hb = _snap(ha + c + rng.uniform(2.6, 8.0))
        length = _snap(max(hb + rng.uniform(3.0, 6.5), _width(wing) + rng.uniform(2.5, 5.0)))
        if length - hb < 2.6:
            hb = length
    elif shape == "T":
        ha = _snap(rng.uniform(3.0, 6.5))
        corridor_x0 = _snap(ha + (0.0 if rng.random() < 0.5 else rng.uniform(2.6, 5.0)))
        wing = _wing_shape(rng, 0.0, c, single=False)
        wing["x0"] = _snap(corridor_x0 - wing["a"])
        if wing["x0"] < 2.0:
            return None
        wings = [wing]
        hb = _snap(corridor_x0 + c + (0.0 if rng.random() < 0.5 else rng.uniform(2.6, 5.0)))
        length = _snap(max(hb + rng.uniform(3.0, 6.5), wing["x0"] + _width(wing) + rng.uniform(2.0, 4.0)))
    else:
        # A wing may have rooms on its outer side only (the corridor runs along the courtyard).
        first = _wing_shape(rng, 0.0, c, single=rng.random() < 0.5)
        second = _wing_shape(rng, 0.0, c, single=rng.random() < 0.5)
        if second["b"] == 0.0:
            second["a"], second["b"] = 0.0, second["a"]
        second["x0"] = _snap(_width(first) + rng.uniform(3.0, 7.0))  # the courtyard between them
        wings = [first, second]
        ha, hb = first["a"], second["x0"] + second["a"] + c
        length = _snap(second["x0"] + _width(second))
    area = length * depth + sum(_width(w) * w["length"] for w in wings)
    if not HOME_AREA[0] <= area <= HOME_AREA[1]:
        return None

    far = max(w["length"] for w in wings) + depth
    lay = _Layout(length, far, o.wall_thickness, o.door_width, furniture=_HOME_FURNITURE)
    foyer = hb - ha < 2.6  # the hall is a wing corridor's width: it runs through to the front
    hall = lay.add(ha, 0.0 if foyer else depth - c, hb, depth, "corridor", group=_HALL)
    # The public bar: rooms along the front below the hall, and full-depth rooms at both ends.
    slots = []  # (rect index, index of the room it opens onto)
    if not foyer:
        for _, u0, u1 in _pack(rng, hb - ha, _FRONT_ROOMS):
            slots.append((lay.add(ha + u0, 0.0, ha + u1, depth - c, "public"), hall))
    for lo, hi, inner_at_hi in ((0.0, ha, True), (hb, length, False)):
        if hi - lo < 1e-6:
            continue  # the hall runs to the bar's end wall
        if hi - lo < 1.3:
            return None  # too narrow for a room: it would leave a hole
        cuts = [lo, hi] if hi - lo < 5.6 else [lo, _snap(hi - rng.uniform(2.8, 4.0)) if inner_at_hi else
                                               _snap(lo + rng.uniform(2.8, 4.0)), hi]
        parts = [lay.add(u0, 0.0, u1, depth, "public") for u0, u1 in zip(cuts[:-1], cuts[1:])]
        if inner_at_hi:
            parts.reverse()  # parts[0] is the one beside the hall
        slots.append((parts[0], hall))
        slots.extend((part, parts[k]) for k, part in enumerate(parts[1:]))
    _type_public(rng, lay, slots)
    # The wings.
    wing_rooms = []
    for w in wings:
        wing = _Wing("z", depth, depth + w["length"], w["x0"] + w["a"], w["x0"] + w["a"] + c, w["a"], w["b"],
                     end_depth=w["end"])
        corridor, segments, end = _add_wing(lay, wing, _HALL)
        for axis, u0, u1, v0, v1, _ in segments:
            for kind, s0, s1 in _pack(rng, u1 - u0, _WING_ROOMS):
                room = lay.add(*_axis_rect(axis, u0 + s0, v0, u0 + s1, v1), kind)
                wing_rooms.append(room)
                if not lay.door(rng, room, corridor):
                    return None
        if end is not None:
            lay.types[end] = "bedroom" if _area(lay.rects[end]) >= 9.0 else "bathroom"
            wing_rooms.append(end)
            if not lay.door(rng, end, corridor, at_end=False):
                return None
    _ensure_private_rooms(lay, wing_rooms)
    # Doors of the public bar, open plan, and at most one loop.
    if not _public_doors(rng, lay, slots, hall):
        return None
    rooms = len(lay.rects)
    if not (HOME_ROOMS[0] <= rooms <= HOME_ROOMS[1]) or _cycles(lay) > 1:
        return None
    return lay


def _type_public(rng, lay: _Layout, slots) -> None:
    """Types of the public bar's rooms: the biggest is the living room, a kitchen beside it
    (or the next biggest), maybe a dining room beside either, then by size a study, utility
    room, bathroom or closet. A room another opens through is never a one-door type."""
    rooms = [r for r, _ in slots]
    through = {parent for _, parent in slots}
    area = {r: _area(lay.rects[r]) for r in rooms}
    by_size = sorted(rooms, key=lambda r: -area[r])
    living = by_size[0]
    lay.types[living] = "living_room"

    def beside(r):
        return [q for q in rooms if q != r and lay.types[q] == "public" and _shared_edge(lay.rects[r], lay.rects[q])]

    kitchen = [q for q in beside(living) if area[q] >= 6.0] or [q for q in by_size if lay.types[q] == "public"]
    if kitchen:
        lay.types[kitchen[0]] = "kitchen"
        near = [q for q in beside(living) + beside(kitchen[0]) if area[q] >= 8.0]
        if near and rng.random() < 0.7:
            lay.types[near[0]] = "dining"
    for r in by_size:
        if lay.types[r] != "public":
            continue
        if area[r] >= 11.0:
            kind = "office" if r in through or rng.random() < 0.5 else "bedroom"
        elif area[r] >= 4.5:
            kind = "utility" if r in through or rng.random() < 0.5 else "bathroom"
        else:
            kind = "utility" if r in through else "closet"
        lay.types[r] = kind


def _ensure_private_rooms(lay: _Layout, wing_rooms: list) -> None:
    """At least two bedrooms and a bathroom: retype wing rooms if the draw gave too few."""
    if "bathroom" not in lay.types:
        candidates = sorted((i for i in wing_rooms if lay.types[i] == "bedroom"), key=lambda i: _area(lay.rects[i]))
        if candidates:
            lay.types[candidates[0]] = "bathroom"
    while lay.types.count("bedroom") < 2:
        candidates = sorted((i for i in wing_rooms if lay.types[i] != "bedroom" and _area(lay.rects[i]) >= 6.0),
                            key=lambda i: -_area(lay.rects[i]))
        if not candidates or (lay.types[candidates[0]] == "bathroom" and lay.types.count("bathroom") == 1):
            break
        lay.types[candidates[0]] = "bedroom"


def _public_doors(rng, lay: _Layout, slots, hall: int) -> bool:
    """Doors of the public rooms (each onto the room it opens onto), an open-plan kitchen in
    some homes, and in some a second door between public rooms (the one loop)."""
    parent = dict(slots)
    living = lay.types.index("living_room")
    kitchen = lay.types.index("kitchen") if "kitchen" in lay.types else None
    open_plan = kitchen is not None and _shared_edge(lay.rects[living], lay.rects[kitchen]) is not None \
        and rng.random() < 0.45
    # Either one of the two opens onto the other (the open edge replaces that door), or both
    # open onto other rooms: then the kitchen keeps its own door only to make the one loop.
    joined = open_plan and (parent[kitchen] == living or parent[living] == kitchen)
    if open_plan:
        lay.groups[kitchen] = lay.groups[living]  # no wall between them: an open edge
    loop = open_plan and not joined and rng.random() < 0.4
    for room, onto in slots:
        if joined and {room, onto} == {living, kitchen}:
            continue
        if open_plan and not joined and room == kitchen and not loop:
            continue  # reached through the living room
        wide = lay.types[room] == "living_room" and onto == hall and rng.random() < 0.5
        width = rng.uniform(1.2, 1.8) if wide else None
        if not lay.door(rng, room, onto, width=width, kind="opening" if wide else "door"):
            return False
    if not loop and rng.random() < 0.35:
        public = [r for r, _ in slots]
        pairs = [(a, b) for k, a in enumerate(public) for b in [*public[k + 1:], hall]
                 if {lay.types[a], lay.types[b]} <= {*_PUBLIC, "corridor"} and
                 _shared_edge(lay.rects[a], lay.rects[b]) and lay.groups[a] != lay.groups[b] and
                 not any(set(d["rooms"]) == {a, b} for d in lay.doors)]
        if pairs:
            a, b = pairs[int(rng.integers(len(pairs)))]
            lay.door(rng, a, b)
    return True

