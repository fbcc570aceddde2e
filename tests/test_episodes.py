import gzip
import json

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from navkit.episode_sampling import ratio_keep_probability, sample_episodes
from navkit.pointnav import (EPISODE_KEYS, difficulty, read_episodes, resolve_scene, start_yaw, validate_episode,
                             write_episodes)
from navkit.errors import NavkitError
from navkit.geodesic import geodesic_distance
from navkit.grid import GridSpec
from visibility import brute_force_distance

RES = 0.1
FLOOR_Y = 0.35


def two_rooms():
    """Rooms A (3 x 3 m) and B (3.5 x 3.5 m) joined by an L-shaped corridor, plus an island."""
    nav = np.zeros((60, 100), bool)
    nav[5:35, 5:35] = True      # room A
    nav[20:56, 60:96] = True    # room B
    nav[8:13, 35:76] = True     # corridor along the top...
    nav[13:20, 70:76] = True    # ...turning down into B
    nav[44:56, 10:25] = True    # a separate island (1.2 x 1.5 m), not connected
    grid = GridSpec(-2.0, 1.0, RES, 60, 100)
    return nav, grid


def main_island_mask(nav):
    labels, _ = ndimage.label(nav)
    return labels == labels[10, 10]


def episode_cells(episode, grid):
    sx, _, sz = episode["start_position"]
    gx, _, gz = episode["goals"][0]["position"]
    start = tuple(int(v) for v in grid.world_to_cell(sx, sz))
    goal = tuple(int(v) for v in grid.world_to_cell(gx, gz))
    return start, goal


def dijkstra_8(nav, start, resolution):
    """Shortest 8-connected path lengths, no corner cutting (an upper bound on the geodesic)."""
    rows, cols = nav.shape
    cells = np.argwhere(nav)
    src, dst, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        nb = cells + (dr, dc)
        ok = (nb[:, 0] < rows) & (nb[:, 1] >= 0) & (nb[:, 1] < cols)
        a, b = cells[ok], nb[ok]
        keep = nav[b[:, 0], b[:, 1]]
        if dr and dc:  # both cells the diagonal brushes must be free
            keep &= nav[a[:, 0] + dr, a[:, 1]] & nav[a[:, 0], a[:, 1] + dc]
        src.append(a[keep] @ (cols, 1)); dst.append(b[keep] @ (cols, 1))
        w.append(np.full(keep.sum(), np.hypot(dr, dc) * resolution))
    src, dst, w = map(np.concatenate, (src, dst, w))
    graph = coo_matrix((w, (src, dst)), shape=(nav.size, nav.size)).tocsr()
    return dijkstra(graph, directed=False, indices=start[0] * cols + start[1]).reshape(nav.shape)


@pytest.fixture(scope="module")
def sampled():
    nav, grid = two_rooms()
    return nav, grid, sample_episodes([("two_rooms", nav, grid, FLOOR_Y)], n_per_scene=40, seed=7)


def test_sampled_episodes_on_main_island_within_bounds(sampled):
    nav, grid, episodes = sampled
    main = main_island_mask(nav)
    assert len(episodes) == 40
    assert [ep["episode_id"] for ep in episodes] == [str(i) for i in range(40)]
    for ep in episodes:
        assert validate_episode(ep) is None
        assert set(ep) == set(EPISODE_KEYS)
        start, goal = episode_cells(ep, grid)
        assert main[start] and main[goal]
        d = ep["info"]["geodesic_distance"]
        assert 1.0 <= d <= 30.0
        assert ep["info"]["difficulty"] == difficulty(d)
        assert ep["start_position"][1] == FLOOR_Y and ep["goals"][0]["position"][1] == FLOOR_Y
        # Positions are cell centres.
        np.testing.assert_allclose(grid.cell_centre(*start), (ep["start_position"][0], ep["start_position"][2]))
        q = ep["start_rotation"]
        assert q[0] == 0.0 and q[2] == 0.0 and np.hypot(q[1], q[3]) == pytest.approx(1.0)
        assert ep["goals"][0]["radius"] == 0.2
        assert ep["shortest_paths"] is None and ep["start_room"] is None


def test_recorded_geodesic_matches_independent_computation(sampled):
    nav, grid, episodes = sampled
    for ep in episodes[:12]:
        start, goal = episode_cells(ep, grid)
        recorded = ep["info"]["geodesic_distance"]
        # The exact shortest path, from a brute-force visibility graph whose edges pass the
        # agent's own motion test (tests/visibility.py), the other way round.
        exact = brute_force_distance(nav, grid, (ep["goals"][0]["position"][0], ep["goals"][0]["position"][2]),
                                     (ep["start_position"][0], ep["start_position"][2]))
        assert recorded == pytest.approx(exact, abs=1e-4)
        # Bounds: never shorter than the straight line, never longer than the 8-connected grid
        # path (at most 8 % long) nor than fast marching (a few per cent long) marched from the goal.
        euclid = RES * np.hypot(start[0] - goal[0], start[1] - goal[1])
        upper = dijkstra_8(nav, start, RES)[goal]
        assert euclid - 1e-9 <= recorded <= upper + 1e-9
        assert recorded <= geodesic_distance(nav, start, goal, resolution=RES) + 0.05 * RES


def test_ratio_rule_mostly_rejects_straight_episodes(sampled):
    nav, grid, episodes = sampled

    def straight_fraction(eps):
        ratios = []
        for ep in eps:
            start, goal = episode_cells(ep, grid)
            euclid = RES * np.hypot(start[0] - goal[0], start[1] - goal[1])
            ratios.append(ep["info"]["geodesic_distance"] / euclid)
        return np.mean(np.array(ratios) < 1.1)

    unfiltered = sample_episodes([("two_rooms", nav, grid, FLOOR_Y)], n_per_scene=80, seed=7, ratio_threshold=0.0)
    # Without the rule about half the pairs share a room and run straight (measured 0.45 to
    # 0.68 over seeds); with it few do (measured 0.03 to 0.05): kept with p <= 0.29 each.
    assert straight_fraction(unfiltered) > 0.3
    assert straight_fraction(episodes) < 0.15
    assert straight_fraction(episodes) < straight_fraction(unfiltered) / 3


def test_ratio_keep_probability_is_habitats():
    assert ratio_keep_probability(1.0) == pytest.approx(20 * 0.02 ** 2)
    assert ratio_keep_probability(1.099) == pytest.approx(20 * 0.119 ** 2)
    assert ratio_keep_probability(1.1) == 1.0
    assert ratio_keep_probability(1.7) == 1.0


def test_difficulty_thresholds():
    assert [difficulty(d) for d in (1.0, 5.99, 6.0, 7.99, 8.0, 29.0)] == \
        ["easy", "easy", "medium", "medium", "hard", "hard"]


def test_sampling_is_deterministic_and_per_scene(sampled):
    nav, grid, episodes = sampled
    again = sample_episodes([("two_rooms", nav, grid, FLOOR_Y)], n_per_scene=40, seed=7)
    assert again == episodes
    other = sample_episodes([("two_rooms", nav, grid, FLOOR_Y)], n_per_scene=5, seed=8)
    assert [ep["start_position"] for ep in other] != [ep["start_position"] for ep in episodes[:5]]
    # A scene's episodes do not depend on the scenes before it (ids continue, content same).
    both = sample_episodes([("other", nav, grid, 0.0), ("two_rooms", nav, grid, FLOOR_Y)], n_per_scene=5, seed=7)
    alone = sample_episodes([("two_rooms", nav, grid, FLOOR_Y)], n_per_scene=5, seed=7)
    assert [ep["episode_id"] for ep in both] == [str(i) for i in range(10)]
    strip = lambda eps: [{k: v for k, v in ep.items() if k != "episode_id"} for ep in eps]  # noqa: E731
    assert strip(both[5:]) == strip(alone)


def test_impossible_scene_raises():
    nav = np.zeros((10, 10), bool)
    nav[2:6, 2:6] = True  # 0.4 m room: no pair 1 m apart
    with pytest.raises(NavkitError, match="only 0 of 2 episodes"):
        sample_episodes([("tiny", nav, GridSpec(0, 0, RES, 10, 10), 0.0)], n_per_scene=2, seed=0)


def test_round_trip_with_habitats_keys(tmp_path, sampled):
    _, _, episodes = sampled
    path = tmp_path / "episodes.json.gz"
    write_episodes(path, episodes)
    with gzip.open(path, "rt") as handle:
        raw = json.load(handle)
    assert list(raw) == ["episodes"]
    assert all(list(ep) == list(EPISODE_KEYS) for ep in raw["episodes"])
    assert set(raw["episodes"][0]["info"]) == {"geodesic_distance", "difficulty"}
    assert set(raw["episodes"][0]["goals"][0]) == {"position", "radius"}
    assert read_episodes(path) == episodes
    with pytest.raises(NavkitError, match="already exists"):
        write_episodes(path, episodes)
    write_episodes(path, episodes[:3], overwrite=True)
    assert len(read_episodes(path)) == 3


HABITAT_EPISODE = {
    "episode_id": "12",
    "scene_id": "mp3d/17DRP5sb8fy/17DRP5sb8fy.glb",
    "start_position": [-3.2, 0.072447, 1.5],
    "start_rotation": [0, 0.7071, 0, 0.7071],
    "info": {"geodesic_distance": 6.1, "difficulty": "medium"},
    "goals": [{"position": [1.1, 0.072447, -2.0], "radius": None}],
    "shortest_paths": None,
    "start_room": None,
}


def test_hand_written_habitat_episode(tmp_path):
    path = tmp_path / "habitat.json.gz"
    with gzip.open(path, "wt") as handle:
        json.dump({"episodes": [HABITAT_EPISODE]}, handle)
    (episode,) = read_episodes(path)
    assert validate_episode(episode) is None
    assert start_yaw(episode) == pytest.approx(np.pi / 2, abs=1e-4)


def test_bad_episodes_are_named(tmp_path):
    broken = {k: v for k, v in HABITAT_EPISODE.items() if k != "goals"}
    path = tmp_path / "bad.json.gz"
    with gzip.open(path, "wt") as handle:
        json.dump({"episodes": [HABITAT_EPISODE, broken]}, handle)
    with pytest.raises(NavkitError, match=r"episode 1 \(id '12'\): missing key 'goals'"):
        read_episodes(path)
    episodes = read_episodes(path, validate=False)
    assert [validate_episode(ep) for ep in episodes] == [None, "missing key 'goals'"]
    assert "unit quaternion" in validate_episode({**HABITAT_EPISODE, "start_rotation": [0, 1, 0, 1]})
    assert "start_position" in validate_episode({**HABITAT_EPISODE, "start_position": [0, float("nan"), 0]})
    assert "radius" in validate_episode({**HABITAT_EPISODE, "goals": [{"position": [0, 0, 0], "radius": -1}]})
    assert "difficulty" in validate_episode({**HABITAT_EPISODE, "info": {"difficulty": "extreme"}})
    assert "episode_id" in validate_episode({**HABITAT_EPISODE, "episode_id": 12})


def test_malformed_files(tmp_path):
    garbage = tmp_path / "garbage.json.gz"
    garbage.write_bytes(b"not gzip at all")
    with pytest.raises(NavkitError):
        read_episodes(garbage)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps([1, 2, 3]))
    with pytest.raises(NavkitError, match="'episodes' list"):
        read_episodes(wrong)
    with pytest.raises(NavkitError):
        read_episodes(tmp_path / "missing.json.gz")


def test_resolve_scene(tmp_path):
    (tmp_path / "apartment_0003").mkdir()
    (tmp_path / "17DRP5sb8fy").mkdir()
    (tmp_path / "Adrian").mkdir()
    assert resolve_scene("apartment_0003", tmp_path) == tmp_path / "apartment_0003"
    assert resolve_scene("mp3d/17DRP5sb8fy/17DRP5sb8fy.glb", tmp_path) == tmp_path / "17DRP5sb8fy"
    assert resolve_scene("data/scene_datasets/gibson/Adrian.glb", tmp_path) == tmp_path / "Adrian"
    # A glb whose stem differs from its folder maps to the folder.
    assert resolve_scene("mp3d/17DRP5sb8fy/mesh.glb", tmp_path) == tmp_path / "17DRP5sb8fy"
    with pytest.raises(NavkitError, match="not found"):
        resolve_scene("nowhere", tmp_path)
    with pytest.raises(NavkitError, match=r"'\.\.'"):
        resolve_scene("../apartment_0003", tmp_path)


@pytest.mark.parametrize("option,value", [("--max-geodesic", "inf"), ("--max-geodesic", "nan"),
                                          ("--min-geodesic", "nan")])
def test_geodesic_bounds_must_be_finite_distances(small_scene, tmp_path, capsys, option, value):
    from conftest import run_main

    code, _, err = run_main(capsys, "episodes", small_scene, "-n", "1", option, value, "-o", tmp_path / "e.json.gz")
    assert code == 2 and f"Invalid value for {option!r}: {value!r} is not a finite number." in err
    assert not (tmp_path / "e.json.gz").exists()


def test_episodes_command_shows_its_progress(small_scene, tmp_path, capsys):
    # A bar over the episodes drawn, ending at all of them; the summary line still goes to stdout.
    from conftest import run_main

    code, out, err = run_main(capsys, "episodes", small_scene, "-n", "7", "-o", tmp_path / "e.json.gz")
    assert code == 0
    assert "episodes: 100%" in err and "7/7" in err
    assert "7/7" not in out
    with gzip.open(tmp_path / "e.json.gz", "rt") as f:
        assert len(json.load(f)["episodes"]) == 7


def test_an_existing_episodes_file_is_refused_before_any_sampling(small_scene, tmp_path, capsys, monkeypatch):
    from conftest import run_main

    out = tmp_path / "e.json.gz"
    assert run_main(capsys, "episodes", small_scene, "-n", "2", "-o", out)[0] == 0
    before = out.read_bytes()

    def no_sampling(*args, **kwargs):
        raise AssertionError("sampled before refusing the output")

    monkeypatch.setattr("navkit.episode_sampling.sample_scene_episodes", no_sampling)
    code, _, err = run_main(capsys, "episodes", small_scene, "-n", "2", "-o", out)
    assert code == 1 and "already exists; pass --overwrite" in err
    assert out.read_bytes() == before

