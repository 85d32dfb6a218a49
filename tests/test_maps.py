import numpy as np
import pytest

from sb3_ecpp.envs import (
    LAYOUTS,
    GridMap,
    MapError,
    builtin_map,
    format_map,
    generate_map,
    load_map,
    parse_map,
    read_map,
    write_map,
)
from sb3_ecpp.envs.grid import UNREACHABLE, bfs_distances


@pytest.mark.parametrize("name", ["map1", "map2", "map3"])
def test_shipped_maps_match_the_spec(name):
    grid_map = builtin_map(name)
    assert grid_map.shape == (15, 15)
    assert 0.10 <= grid_map.obstacle_density <= 0.20
    assert 4 <= int(grid_map.chargers.sum()) <= 6
    assert grid_map.chargers[grid_map.base]
    # every free cell has a finite return distance
    assert (grid_map.return_distance[grid_map.free] >= 0).all()


def test_paper_example_map_uses_row_col():
    grid_map = builtin_map("paper_example")
    # the paper writes (x, y) = (col, row): obstacles (1,2), (3,3), (4,1), charger (0,0)
    assert {tuple(c) for c in np.argwhere(grid_map.obstacles)} == {(2, 1), (3, 3), (1, 4)}
    assert grid_map.charger_cells == [(0, 0)]


def test_return_distance_is_bfs_around_obstacles():
    grid_map = parse_map("B#.\n.#.\n...\n")
    expected = np.array([[0, -1, 6], [1, -1, 5], [2, 3, 4]])
    np.testing.assert_array_equal(grid_map.return_distance, expected)
    assert grid_map.shortest_path((0, 2)) == [(1, 2), (2, 2), (2, 1), (2, 0), (1, 0), (0, 0)]


def test_round_trip_text_and_file(tmp_path):
    grid_map = builtin_map("map2")
    assert parse_map(format_map(grid_map)) == grid_map
    path = tmp_path / "field.txt"
    write_map(grid_map, path)
    assert read_map(path) == grid_map
    assert load_map(str(path)) == grid_map
    assert load_map(path) == grid_map
    assert load_map(format_map(grid_map)) == grid_map
    assert load_map(grid_map) is grid_map


@pytest.mark.parametrize(
    "text, message",
    [
        ("B.x\n...\n", "bad character 'x' at line 1, column 3"),
        ("B..\n..\n", "ragged rows"),
        ("...\n...\n", "no charging station"),
        ("C..\n...\n", "no base"),
        ("B..\n..B\n", "2 bases"),
        ("B.#\n.#.\n", "free cells unreachable from the base (0, 0): (1, 2)"),
        ("", "empty map"),
    ],
)
def test_bad_map_text_names_the_problem(text, message):
    with pytest.raises(MapError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_map(text)


def test_base_must_be_a_charger():
    obstacles = np.zeros((3, 3), dtype=bool)
    chargers = np.zeros((3, 3), dtype=bool)
    chargers[2, 2] = True
    with pytest.raises(MapError, match=r"the base \(0, 0\) is not a charging station"):
        GridMap(obstacles, chargers, base=(0, 0))


def test_charger_on_obstacle_is_rejected():
    obstacles = np.zeros((3, 3), dtype=bool)
    chargers = np.zeros((3, 3), dtype=bool)
    chargers[0, 0] = chargers[1, 1] = obstacles[1, 1] = True
    with pytest.raises(MapError, match=r"charging stations on obstacle cells: \(1, 1\)"):
        GridMap(obstacles, chargers, base=(0, 0))


def test_unknown_names_and_missing_files_are_explained():
    with pytest.raises(MapError, match="neither a built-in map"):
        load_map("map9")
    with pytest.raises(MapError, match="map file not found"):
        read_map("/nonexistent/field.txt")
    with pytest.raises(MapError, match="got int"):
        load_map(3)


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("size", [5, 15, 37, 100])
def test_generator_returns_valid_connected_maps(layout, size):
    grid_map = generate_map(size, layout=layout, seed=size)
    assert grid_map.shape == (size, size)
    from_base = bfs_distances(grid_map.free, [grid_map.base])
    assert (from_base[grid_map.free] != UNREACHABLE).all()
    if layout == "path_constrained":
        rows, cols = np.nonzero(grid_map.chargers)
        assert all(r in (0, size - 1) or c in (0, size - 1) for r, c in zip(rows, cols))


def test_generator_is_seeded_and_layouts_differ():
    assert generate_map(15, seed=7) == generate_map(15, seed=7)
    assert generate_map(15, seed=7) != generate_map(15, seed=8)
    strategic = generate_map(15, n_chargers=6, layout="strategic", seed=3)
    sparse = generate_map(15, n_chargers=6, layout="sparse", seed=3)
    assert int(sparse.chargers.sum()) == 2 < int(strategic.chargers.sum())


def test_strategic_beats_random_on_worst_return_distance():
    worst = {layout: [] for layout in ("strategic", "random")}
    for seed in range(10):
        for layout in worst:
            worst[layout].append(generate_map(20, n_chargers=5, layout=layout, seed=seed).return_distance.max())
    assert np.mean(worst["strategic"]) < np.mean(worst["random"])


def test_generator_rejects_bad_arguments():
    with pytest.raises(ValueError, match="size must be at least 5"):
        generate_map(3)
    with pytest.raises(ValueError, match="unknown charger layout 'grid'"):
        generate_map(15, layout="grid")
    with pytest.raises(ValueError, match="obstacle_density"):
        generate_map(15, obstacle_density=0.9)


def test_map_files_in_utf8_with_a_bom_are_read_and_other_encodings_named(tmp_path):
    from sb3_ecpp.envs import read_map

    with_bom = tmp_path / "bom.txt"
    with_bom.write_bytes("\ufeffB..\n.#C\n".encode("utf-8"))
    assert read_map(with_bom).shape == (2, 3)
    latin = tmp_path / "latin.txt"
    latin.write_bytes("; champ \xe9t\xe9\nB..\n..C\n".encode("latin-1"))
    with pytest.raises(MapError, match=r"latin.txt is not UTF-8 text"):
        read_map(latin)


@pytest.mark.parametrize("kwargs, message", [
    (dict(obstacle_density=(0.1, float("nan"))), "obstacle_density must be finite numbers"),
    (dict(obstacle_density=(0.3, 0.1)), r"obstacle_density must lie in \[0, 0.6\) \(a range low <= high\)"),
    (dict(n_chargers=(5, 2)), r"n_chargers must be at least 1 and at most the 225 cells \(a range low <= high\)"),
    (dict(n_chargers=2.5), "n_chargers must be integers"),
    (dict(size=5.5), "size must be an integer"),
    (dict(size=1_000), "size must be at least 5 and at most 400"),
])
def test_generator_arguments_are_checked_and_named(kwargs, message):
    from sb3_ecpp.envs import generate_map

    with pytest.raises(ValueError, match=message):
        generate_map(**{"size": 15, **kwargs})


def test_a_random_env_too_large_to_generate_is_refused_at_construction():
    from sb3_ecpp.envs import EnergyCoverageEnv

    with pytest.raises(ValueError, match="at most 400"):
        EnergyCoverageEnv(map="random", map_size=1_000)
