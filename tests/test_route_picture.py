"""route.png: a route drawn on its field in metres, with its stops, a scale, and an inset on large fields."""

import numpy as np
import pytest

from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.route_picture import INSET_FROM, _nice_length, plot_route
from sb3_ecpp.routes import Route


@pytest.mark.parametrize("span, length", [(63.0, 10.0), (190.0, 20.0), (0.9, 0.1), (3000.0, 500.0), (50.0, 10.0)])
def test_the_scale_bar_is_a_round_length_of_about_a_fifth(span, length):
    assert _nice_length(span) == pytest.approx(length)


def _lawnmower(grid_map, max_moves):
    """A route sweeping the free cells row by row (not a plan: a long walk to draw), recharged every 100 moves."""
    rows, cols = grid_map.shape
    cells = [(r, c if r % 2 == 0 else cols - 1 - c) for r in range(rows) for c in range(cols)]
    cells = [cell for cell in cells if grid_map.free[cell]][:max_moves]
    events = ["start"] + ["recharge" if i % 100 == 0 else "move" for i in range(1, len(cells) - 1)] + ["end"]
    return Route(cells=cells, energies=[0.0] * len(cells), events=events, info={}, planning_seconds=0.0,
                 grid_shape=grid_map.shape, recharged=[e == "recharge" for e in events])


def test_a_map_without_geodata_is_drawn_in_metres_of_the_grid(tmp_path):
    grid_map = EnergyCoverageEnv(map="map1").grid_map
    figure = plot_route(_lawnmower(grid_map, 300), grid_map, str(tmp_path / "route.png"), cell_size=2.0,
                        title="t", legend=["battery"])
    axes = figure.axes[0]
    assert (tmp_path / "route.png").read_bytes()[:4] == b"\x89PNG"
    assert "metres" in axes.get_xlabel() and axes.get_title() == "t\nbattery"
    assert axes.get_xlim()[1] >= 2.0 * grid_map.shape[1]  # 2 m cells: the axes are in metres, not cells
    assert not axes.child_axes  # a small route needs no inset
    labels = [text.get_text() for text in axes.get_legend().get_texts()]
    assert labels[0] == "charger" and labels[1].startswith("recharge stop (") and labels[2] == "start"


def test_a_large_route_gets_a_zoomed_inset(tmp_path):
    grid_map = generate_map(160, n_chargers=4, seed=1)
    route = _lawnmower(grid_map, INSET_FROM + 500)
    figure = plot_route(route, grid_map, str(tmp_path / "route.png"))
    assert len(figure.axes[0].child_axes) == 1


def test_the_example_fields_picture_is_on_its_outline_with_a_north_arrow(tmp_path):
    from sb3_ecpp.fields import example_field_path, read_field

    field = read_field(example_field_path())
    route = _lawnmower(field.grid_map, 500)
    figure = plot_route(route, field.grid_map, str(tmp_path / "route.png"), 1.0, field)
    axes = figure.axes[0]
    assert "south-west corner" in axes.get_xlabel()
    assert any(text.get_text() == "N" for text in axes.texts)
    width = field.boundary.bounds[2] - field.boundary.bounds[0]
    assert axes.get_xlim()[1] == pytest.approx(1.06 * width)
    assert len(axes.patches) >= 2  # the outline and at least one obstacle
    assert np.isfinite(axes.get_ylim()).all()
