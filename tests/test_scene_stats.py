"""``navkit scene stats``: areas, rooms and doors, and geodesic/Euclidean ratios, checked against
values worked out by hand (navkit/scene/stats.py, docs/scenes.md)."""

import json
import math

import numpy as np
import pytest
from meshes import box_room_quads, quads_mesh

from navkit.cli.main import main
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec
from navkit.scene.io import save_scene
from navkit.scene.mesh import GroundTruthMaps
from navkit.scene.stats import (format_table, layout_stats, pair_distances, region_areas, sample_pairs, scene_stats,
                                summarise)
from navkit.stages.scene import collect_stats

RES = 0.05
CELL = RES * RES


def _maps(occupancy, navigable, *, origin=(0.0, 0.0)):
    occupancy = np.asarray(occupancy, dtype=np.uint8)
    grid = GridSpec(origin[0], origin[1], RES, *occupancy.shape)
    return GroundTruthMaps(grid=grid, occupancy=occupancy, semantic=np.zeros_like(occupancy),
                           navigable=np.asarray(navigable, dtype=bool))


def _save(path, gt, meta):
    """Save hand-made maps as a scene (the mesh only has to be a valid mesh: stats read the maps)."""
    return save_scene(path, quads_mesh(box_room_quads()), {"floor_y": 0.0, **meta}, gt)


def _walled_room():
    """A 2.65 x 1.85 m room of free cells (53 x 37) inside a one-cell wall ring inside one cell of
    unknown margin, with a 5 x 5-cell table; navigable = free cells two cells clear of any obstacle."""
    occupancy = np.full((41, 57), UNKNOWN, np.uint8)
    occupancy[1:-1, 1:-1] = OCCUPIED
    occupancy[2:-2, 2:-2] = FREE
    occupancy[10:15, 20:25] = OCCUPIED
    navigable = np.zeros(occupancy.shape, bool)
    navigable[4:-4, 4:-4] = True
    navigable[8:17, 18:27] = False
    return occupancy, navigable


def _l_corridor():
    """An L of navigable cells: a 1 m wide arm along the top rows and one down the right columns
    of a 10 x 10 m grid, meeting in the top-right corner; the inner corner is the point
    (row 20, col 180) in cell-edge coordinates."""
    navigable = np.zeros((200, 200), bool)
    navigable[:20, :] = True
    navigable[:, 180:] = True
    return navigable


# --------------------------------------------------------------------------- areas and size


def test_free_area_navigable_area_and_footprint_of_a_hand_made_scene(tmp_path):
    occupancy, navigable = _walled_room()
    _save(tmp_path / "room", _maps(occupancy, navigable), {"name": "room"})
    stats = scene_stats(tmp_path / "room", pairs=20, seed=0)
    assert stats["free_area_m2"] == pytest.approx((53 * 37 - 25) * CELL)
    assert stats["navigable_area_m2"] == pytest.approx((49 * 33 - 81) * CELL)
    # The known cells (wall ring and floor) span 55 x 39 cells; the unknown margin is outside.
    assert (stats["width_m"], stats["depth_m"]) == pytest.approx((55 * RES, 39 * RES))
    # Room metadata absent: no room numbers, and no crash.
    assert stats["metadata"] is None and stats["rooms"] is None and stats["hallway_share"] is None
    assert stats["pairs"] == 20


# --------------------------------------------------------------------------- geodesic / Euclidean


def test_l_corridor_ratio_matches_the_path_round_the_inner_corner():
    navigable = _l_corridor()
    start, goal = (10, 10), (190, 190)
    geo, euc = pair_distances(navigable, start, np.array([goal, (10, 170)]), resolution=RES)
    # Cell centres sit at +0.5 in edge coordinates; the shortest path bends at the corner (20, 180).
    analytic = (math.hypot(20 - 10.5, 180 - 10.5) + math.hypot(190.5 - 180, 190.5 - 20)) * RES
    assert euc[0] == pytest.approx(math.hypot(180, 180) * RES)
    # navkit/geodesic.py's bound: 0.35 cells above the truth plus about 1 % of the path round obstacles.
    assert analytic - 0.05 * RES <= geo[0] <= analytic + 0.35 * RES + 0.01 * analytic
    ratio, expected = geo[0] / euc[0], analytic / euc[0]
    assert ratio == pytest.approx(expected, rel=0.012) and ratio == pytest.approx(1.338, abs=0.01)
    # Along one arm the path is straight: ratio 1 within the point-source excess.
    assert euc[1] == pytest.approx(8.0) and 8.0 - 0.05 * RES <= geo[1] <= 8.0 + 0.35 * RES


def test_sampled_pairs_are_deterministic_far_enough_apart_and_never_shorter_than_straight():
    navigable = _l_corridor()
    geo, euc = sample_pairs(navigable, resolution=RES, pairs=101, seed=3, starts=7)
    assert len(geo) == len(euc) == 101
    assert (euc >= 1.0).all() and np.isfinite(geo).all()
    assert (geo >= euc - 0.05 * RES).all()
    # Round the L's one convex corner c, a blocked pair p, q sees it at an angle of at least 90
    # degrees, so (|pc| + |cq|) / |pq| <= sqrt(2); plus the fast-marching error at 1 m.
    assert (geo / euc).max() <= math.sqrt(2) + 0.04
    again = sample_pairs(navigable, resolution=RES, pairs=101, seed=3, starts=7)
    other = sample_pairs(navigable, resolution=RES, pairs=101, seed=4, starts=7)
    assert np.array_equal(geo, again[0]) and not np.array_equal(geo, other[0])


def test_pairs_sample_only_the_largest_island_joined_through_edges():
    navigable = np.zeros((60, 130), bool)
    navigable[5:55, 5:65] = True  # 2.5 x 3 m: the largest island
    navigable[5:25, 80:125] = True  # a smaller island: pairs across would be unreachable
    geo, euc = sample_pairs(navigable, resolution=RES, pairs=200, seed=0)
    assert len(geo) == 200 and np.isfinite(geo).all() and (geo / euc).max() < 1.02
    # An island too small for a pair 1 m apart gives no pairs, not an error.
    tiny = np.zeros((30, 30), bool)
    tiny[5:15, 5:15] = True
    assert len(sample_pairs(tiny, resolution=RES, pairs=10)[0]) == 0


# --------------------------------------------------------------------------- rooms and doors


#: A generator-style section: living room hub, corridor, three rooms, a wide opening and an
#: open edge (corridor into the hub, no wall: not a door).
GENERATED_SECTION = {
    "rooms": [
        {"id": 0, "type": "living_room", "bounds": [0.0, 0.0, 4.0, 5.0]},  # 20 m²
        {"id": 1, "type": "corridor", "bounds": [4.0, 2.0, 10.0, 3.5]},  # 9 m²
        {"id": 2, "type": "bedroom", "bounds": [4.0, 0.0, 8.0, 2.0]},  # 8 m²
        {"id": 3, "type": "bathroom", "bounds": [8.0, 0.0, 10.0, 2.0]},  # 4 m²
        {"id": 4, "type": "kitchen", "bounds": [0.0, 5.0, 4.0, 8.0]},  # 12 m²
    ],
    "doors": [
        {"centre": [6.0, 2.0], "width": 0.9, "axis": "x", "rooms": [2, 1], "kind": "door"},
        {"centre": [9.0, 2.0], "width": 0.8, "axis": "x", "rooms": [3, 1], "kind": "door"},
        {"centre": [4.0, 1.0], "width": 0.9, "axis": "z", "rooms": [2, 0], "kind": "door"},
        {"centre": [2.0, 5.0], "width": 1.5, "axis": "x", "rooms": [4, 0], "kind": "opening"},
    ],
    "openings": [{"centre": [4.0, 2.75], "width": 1.4, "axis": "z", "rooms": [0, 1], "kind": "open"}],
}


def test_rooms_doors_and_one_door_share_of_a_generator_section():
    stats = layout_stats(GENERATED_SECTION)
    # The living room counts as a room, the corridor as hallway; the wide opening is a door, the
    # open edge is not.
    assert (stats["rooms"], stats["hallways"], stats["doors"]) == (4, 1, 4)
    # Doors per room: living 2 (bedroom, kitchen), bedroom 2, bathroom 1, kitchen 1.
    assert stats["one_door_share"] == pytest.approx(2 / 4)
    # Areas from bounds: hallway 9 m² of 53 m² in all; rooms 44 m² / 4.
    assert stats["hallway_area_m2"] == pytest.approx(9.0)
    assert stats["hallway_share"] == pytest.approx(9.0 / 53.0)
    assert stats["room_area_m2"] == pytest.approx(11.0)
    assert layout_stats(GENERATED_SECTION, free_area=36.0)["hallway_share"] == pytest.approx(0.25)


def test_rooms_and_doors_of_an_importer_section_with_areas_and_string_ids():
    section = {
        "rooms": [
            {"id": "h1", "type": "hallway", "bounds": [0, 0, 30, 3], "area": 80.0},
            {"id": "h2", "type": "hallway", "bounds": [0, 3, 3, 20], "area": 40.0},
            {"id": "r1", "type": "room", "bounds": [3, 3, 8, 8], "area": 24.0},
            {"id": "r2", "type": "room", "bounds": [8, 3, 13, 8], "area": 20.0},
            {"id": "r3", "type": "room", "bounds": [3, 8, 8, 13], "area": 16.0},
            {"id": "r4", "type": "room", "bounds": [8, 8, 8.5, 9], "area": 0.5},  # a sliver: no room
        ],
        # A door may touch several regions (a door cell between a hallway corner and two rooms).
        "doors": [
            {"id": 0, "centre": [5, 3], "width": 1.0, "rooms": ["r1", "h1"]},
            {"id": 1, "centre": [10, 3], "width": 1.0, "rooms": ["r2", "h1"]},
            {"id": 2, "centre": [8, 5], "width": 1.0, "rooms": ["r1", "r2"]},
            {"id": 3, "centre": [3, 10], "width": 1.0, "rooms": ["r3", "h2", "h2"]},
            {"id": 4, "centre": [8, 8.5], "width": 0.9, "rooms": ["r4", "r2"]},
        ],
    }
    stats = layout_stats(section, free_area=200.0)
    assert (stats["rooms"], stats["hallways"], stats["small_regions"], stats["doors"]) == (3, 2, 1, 5)
    assert stats["one_door_share"] == pytest.approx(1 / 3)  # r3 only; r1 has two, r2 three
    assert stats["hallway_share"] == pytest.approx(120.0 / 200.0)
    assert stats["room_area_m2"] == pytest.approx(20.0)
    assert layout_stats(None) == dict.fromkeys(stats)


def test_hallway_share_counts_the_free_cells_inside_the_hallway_bounds(tmp_path):
    # 2 x 4 m of free cells; the hallway rectangle holds its left 1 x 4 m (20 x 80 cells); a 10 x
    # 10-cell cupboard stands in the room, so free area = 8 m² - 0.25 m².
    occupancy = np.full((84, 44), OCCUPIED, np.uint8)
    occupancy[2:82, 2:42] = FREE
    occupancy[40:50, 30:40] = OCCUPIED
    origin = (-0.1, -0.1)  # so that the free cells span x 0..2, z 0..4
    gt = _maps(occupancy, occupancy == FREE, origin=origin)
    section = {"rooms": [{"id": 0, "type": "hallway", "bounds": [0.0, 0.0, 1.0, 4.0]},
                         {"id": 1, "type": "office", "bounds": [1.0, 0.0, 2.0, 4.0]}],
               "doors": [{"rooms": [0, 1], "kind": "door"}]}
    assert region_areas(section["rooms"], gt=gt) == pytest.approx([4.0, 3.75])
    _save(tmp_path / "hall", gt, {"name": "hall", **section})  # the generator's keys go to its section
    stats = scene_stats(tmp_path / "hall", pairs=10)
    assert stats["metadata"] == "generator"
    assert stats["free_area_m2"] == pytest.approx(7.75)
    assert stats["hallway_share"] == pytest.approx(4.0 / 7.75, abs=1e-4)  # scene_stats rounds to 4 decimals
    assert (stats["rooms"], stats["doors"], stats["one_door_share"]) == (1, 1, 1.0)


def test_generated_apartment_rooms_tile_its_free_space():
    from navkit.scene.generate import generate_scene_with_maps

    _, meta, gt = generate_scene_with_maps(style="apartment", seed=0)
    free_area = np.count_nonzero(gt.occupancy == FREE) * CELL
    areas = region_areas(meta["rooms"], gt=gt)
    # Every free cell lies in one room rectangle (walls run on the rectangles' edges), so the
    # rooms' free areas add up to the free area, but for cells centred on a shared edge.
    assert areas.sum() == pytest.approx(free_area, rel=0.01)
    stats = layout_stats(meta, gt=gt, free_area=free_area)
    assert stats["rooms"] == sum(room["type"] != "corridor" for room in meta["rooms"])
    assert stats["doors"] == len(meta["doors"]) and 0 < stats["hallway_share"] < 0.5


# --------------------------------------------------------------------------- sets, table, CLI


def _suite(tmp_path):
    occupancy, navigable = _walled_room()
    suite = tmp_path / "suite"
    suite.mkdir()
    section = {"rooms": [{"id": 0, "type": "corridor", "area": 1.0}, {"id": 1, "type": "office", "area": 3.0}],
               "doors": [{"rooms": [0, 1]}]}
    _save(suite / "gen", _maps(occupancy, navigable), {"name": "gen", **section})
    _save(suite / "mp3d", _maps(occupancy, navigable),
          {"name": "mp3d", "source": "mp3d", "import": {"scan": "fake", "level": 0}})
    return suite


def test_summary_and_table_show_dashes_for_a_scene_without_metadata(tmp_path):
    report = collect_stats([_suite(tmp_path)], pairs=15, seed=1)
    assert [row["name"] for row in report["scenes"]] == ["gen", "mp3d"]
    summary = report["summary"]
    assert summary["scenes"] == 2 and summary["rooms"]["count"] == 1 and summary["rooms"]["median"] == 1
    assert summary["free_area_m2"]["median"] == pytest.approx((53 * 37 - 25) * CELL)
    lines = format_table(report).splitlines()
    mp3d = next(line for line in lines if line.startswith("mp3d"))
    gen = next(line for line in lines if line.startswith("gen"))

    def cell(line, column):  # numbers are right-aligned under their headers
        end = lines[0].index(column) + len(column)
        return line[:end].split()[-1]

    assert [cell(mp3d, c) for c in ("rooms", "doors", "1-door", "hall")] == ["-"] * 4
    assert [cell(gen, c) for c in ("rooms", "doors", "1-door")] == ["1", "1", "100%"]
    assert cell(mp3d, "free m2") == f"{(53 * 37 - 25) * CELL:.0f}"
    assert [line.split()[0] for line in lines[-5:-1]] == ["median", "min", "max", "mean"]


def test_summarise_handles_missing_values():
    summary = summarise([{"ratio_mean": 1.2}, {"ratio_mean": None}, {"ratio_mean": 1.4, "rooms": 7}])
    assert summary["ratio_mean"] == {"count": 2, "median": 1.3, "min": 1.2, "max": 1.4, "mean": 1.3}
    assert summary["rooms"]["median"] == 7 and summary["doors"]["median"] is None


def test_cli_json_for_a_suite_folder_and_a_scene(tmp_path, capsys):
    suite = _suite(tmp_path)
    assert main(["scene", "stats", str(suite), str(suite / "gen"), "--json", "--pairs", "12", "--seed", "5"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["params"]["pairs"] == 12 and document["params"]["seed"] == 5
    assert [row["name"] for row in document["scenes"]] == ["gen", "mp3d"]  # the scene named twice counts once
    gen, mp3d = document["scenes"]
    assert gen["hallway_share"] == pytest.approx(1.0 / ((53 * 37 - 25) * CELL), abs=1e-4)
    assert mp3d["rooms"] is None and mp3d["doors"] is None and mp3d["metadata"] is None
    assert gen["pairs"] == mp3d["pairs"] == 12 and gen["ratio_mean"] >= 0.99
    assert document["summary"]["navigation_complexity"]["max"] >= gen["navigation_complexity"]


def test_cli_text_and_errors(tmp_path, capsys):
    suite = _suite(tmp_path)
    assert main(["scene", "stats", str(suite / "mp3d"), "--pairs", "5"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:3] == ["scene", "free", "m2"] and "mp3d" in out
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["scene", "stats", str(empty)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("navkit: error:") and "folder of scenes" in err[0]
    assert main(["scene", "stats", str(suite), "--pairs", "0"]) == 2
