"""The mpcat40 category table: the one source of truth for semantic indices and colours.

Index 0 is ``void`` (nothing / unlabelled), 1..40 are the mpcat40 categories, as in
Matterport3D's ``mpcat40.tsv``. Semantic grids and images store these indices as uint8.
"""

import numpy as np

#: (index, name, hex colour) for every mpcat40 category, index order.
MPCAT40 = (
    (0, "void", "#ffffff"),
    (1, "wall", "#aec7e8"),
    (2, "floor", "#708090"),
    (3, "chair", "#98df8a"),
    (4, "door", "#c5b0d5"),
    (5, "table", "#ff7f0e"),
    (6, "picture", "#d62728"),
    (7, "cabinet", "#1f77b4"),
    (8, "cushion", "#bcbd22"),
    (9, "window", "#ff9896"),
    (10, "sofa", "#2ca02c"),
    (11, "bed", "#e377c2"),
    (12, "curtain", "#de9ed6"),
    (13, "chest_of_drawers", "#9467bd"),
    (14, "plant", "#8ca252"),
    (15, "sink", "#843c39"),
    (16, "stairs", "#9edae5"),
    (17, "ceiling", "#9c9ede"),
    (18, "toilet", "#e7969c"),
    (19, "stool", "#637939"),
    (20, "towel", "#8c564b"),
    (21, "mirror", "#dbdb8d"),
    (22, "tv_monitor", "#d6616b"),
    (23, "shower", "#cedb9c"),
    (24, "column", "#e7ba52"),
    (25, "bathtub", "#393b79"),
    (26, "counter", "#a55194"),
    (27, "fireplace", "#ad494a"),
    (28, "lighting", "#b5cf6b"),
    (29, "beam", "#5254a3"),
    (30, "railing", "#bd9e39"),
    (31, "shelving", "#c49c94"),
    (32, "blinds", "#f7b6d2"),
    (33, "gym_equipment", "#6b6ecf"),
    (34, "seating", "#ffbb78"),
    (35, "board_panel", "#c7c7c7"),
    (36, "furniture", "#8c6d31"),
    (37, "appliances", "#e7cb94"),
    (38, "clothes", "#ce6dbd"),
    (39, "objects", "#17becf"),
    (40, "misc", "#7f7f7f"),
)

#: Number of semantic classes including void: the semantic one-hot width.
NUM_CLASSES = len(MPCAT40)
NAMES = tuple(name for _, name, _ in MPCAT40)
INDEX = {name: index for index, name, _ in MPCAT40}

VOID = INDEX["void"]
WALL = INDEX["wall"]
FLOOR = INDEX["floor"]
DOOR = INDEX["door"]
CEILING = INDEX["ceiling"]


def _hex_to_rgb(colour: str) -> tuple[int, int, int]:
    return tuple(int(colour[i : i + 2], 16) for i in (1, 3, 5))


#: (NUM_CLASSES, 3) uint8 RGB colour of each category.
COLOURS = np.array([_hex_to_rgb(c) for _, _, c in MPCAT40], dtype=np.uint8)


def category_index(name: str) -> int:
    """Return the mpcat40 index of ``name``; raise ``KeyError`` naming the valid choices."""
    try:
        return INDEX[name]
    except KeyError:
        raise KeyError(f"unknown mpcat40 category {name!r}; valid names: {', '.join(NAMES)}") from None


def colourize(semantic: np.ndarray) -> np.ndarray:
    """Map a uint8 array of mpcat40 indices to RGB (values above 40 shown as misc)."""
    return COLOURS[np.minimum(semantic, NUM_CLASSES - 1)]
