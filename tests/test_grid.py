"""Grid operations every stage shares (navkit.grid), against brute force on small grids."""

from collections import deque

import numpy as np
import pytest

from navkit.grid import edge_components


def flood_fill_labels(mask):
    """Edge-connected components by breadth-first search, numbered in raster order of each
    component's first cell."""
    rows, cols = mask.shape
    labels = np.zeros(mask.shape, np.int64)
    count = 0
    for r in range(rows):
        for c in range(cols):
            if mask[r, c] and not labels[r, c]:
                count += 1
                labels[r, c] = count
                queue = deque([(r, c)])
                while queue:
                    a, b = queue.popleft()
                    for da, db in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                        y, x = a + da, b + db
                        if 0 <= y < rows and 0 <= x < cols and mask[y, x] and not labels[y, x]:
                            labels[y, x] = count
                            queue.append((y, x))
    return labels, count


@pytest.mark.parametrize("seed", range(4))
def test_edge_components_are_a_flood_fill_in_raster_order(seed):
    rng = np.random.default_rng(seed)
    for _ in range(25):
        shape = tuple(int(v) for v in rng.integers(1, 40, 2))
        mask = rng.random(shape) < rng.uniform(0.2, 0.8)
        labels, count = edge_components(mask)
        want, want_count = flood_fill_labels(mask)
        assert count == want_count
        np.testing.assert_array_equal(labels, want)


def test_edge_components_of_a_window_and_of_nothing():
    mask = np.zeros((6, 8), bool)
    mask[1:3, 1:3] = True
    mask[3, 3] = True      # touches the block at a corner only: a component of its own
    labels, count = edge_components(mask[:, 1:])   # a view that is not contiguous
    assert count == 2 and labels[0 + 1, 0] == 1 and labels[3, 2] == 2
    labels, count = edge_components(np.zeros((0, 5), bool))
    assert count == 0 and labels.shape == (0, 5)
    with pytest.raises(ValueError, match="2-D"):
        edge_components(np.ones(4, bool))


@pytest.mark.parametrize("seed", range(6))
def test_traversable_start_is_the_nearest_traversable_cell(seed):
    # Brute force: a cell is traversable when it is known free and no occupied cell lies within
    # the disk of the inflation radius; the start is the robot's cell when that holds, else the
    # nearest (Euclidean) such cell, on every cell of random maps, borders included.
    from navkit.grid import FREE, OCCUPIED, traversable_start

    rng = np.random.default_rng(seed)
    occ = rng.choice(np.array([0, 1, 2], np.uint8), size=(9, 11), p=[0.2, 0.1, 0.7])
    radius = int(rng.integers(0, 3))
    occupied = np.argwhere(occ == OCCUPIED)
    ok = np.zeros(occ.shape, bool)
    for r, c in np.ndindex(occ.shape):
        far = ((occupied - (r, c)) ** 2).sum(axis=1) > radius * radius if len(occupied) else np.ones(0, bool)
        ok[r, c] = occ[r, c] == FREE and bool(far.all())
    cells = np.argwhere(ok)
    for r, c in np.ndindex(occ.shape):
        got = traversable_start(occ, (r, c), radius)
        if ok[r, c]:
            assert got == (r, c)
        else:
            d = ((cells - (r, c)) ** 2).sum(axis=1)
            assert got is not None and d[cells.tolist().index(list(got))] == d.min()
    assert traversable_start(np.full((3, 3), OCCUPIED, np.uint8), (1, 1), 1) is None
