"""A battery in metres or Wh, converted to the env's moves; the plan's summary in a user's units."""

import pytest

from sb3_ecpp.cli import main
from sb3_ecpp.units import battery_from, charge_rate_for, minutes, step_seconds


def test_a_battery_in_metres_is_the_envs_energy_in_moves_of_the_cell_size():
    battery = battery_from(2.0, battery_m=500.0)
    assert battery.env_energy(2.0) == (250.0, 10.0)  # 500 m is 250 moves of 2 m; the reserve 10 cells (20 m)
    assert battery.reserve_m == 20.0
    assert battery_from(1.0, battery_m=500.0, reserve_m=50.0).env_energy(1.0) == (500.0, 50.0)


def test_a_battery_in_wh_is_its_range_at_the_consumption():
    battery = battery_from(1.0, battery_wh=1200.0, wh_per_m=2.0, reserve_wh=40.0)
    assert (battery.range_m, battery.reserve_m) == (600.0, 20.0)
    assert battery.wh(150.0) == 300.0 and battery_from(1.0, battery_m=50.0).wh(10.0) is None


@pytest.mark.parametrize("kwargs, message", [
    (dict(battery_m=100.0, battery_wh=100.0, wh_per_m=1.0), "give the battery once"),
    (dict(battery_wh=100.0), "--battery-wh needs --wh-per-m"),
    (dict(battery_wh=100.0, wh_per_m=1.0, reserve_m=5.0), "--reserve is in metres"),
    (dict(battery_m=100.0, reserve_wh=5.0), "--reserve-wh is for a battery given as --battery-wh"),
    (dict(), "no battery given"),
    (dict(battery_m=100.0, reserve_m=100.0), r"the reserve \(100 m of driving\) must be less than the battery"),
    (dict(battery_m=0.5, reserve_m=0.0), "less than one cell"),
])
def test_a_battery_that_makes_no_sense_is_refused_naming_the_flag(kwargs, message):
    with pytest.raises(ValueError, match=message):
        battery_from(1.0, **kwargs)


def test_steps_and_charging_in_minutes():
    seconds = step_seconds(2.0, 0.5)  # a 2 m cell at 0.5 m/s
    assert seconds == 4.0 and minutes(30, seconds) == 2.0
    rate = charge_rate_for(100.0, 10.0, seconds)  # an empty battery full in 10 minutes: 150 steps of 4 s
    assert abs(rate - 100.0 / 150.0) < 1e-12


def test_plan_takes_the_battery_in_metres_and_reports_metres_wh_and_minutes(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", "map2", "--planner", "greedy", "--cell-size", "2", "--battery-wh", "240",
                 "--wh-per-m", "2", "--speed", "0.5", "--out", str(out)]) == 0
    summary = (out / "summary.txt").read_text()
    assert "(E_max 60 moves, cells of 2 m)" in summary  # 240 Wh at 2 Wh/m: 120 m, 60 moves of 2 m
    assert "battery        120 m of driving, 20 m reserve (240 Wh, 40 Wh)" in summary
    assert " Wh" in summary.split("energy used")[1].splitlines()[0]
    assert "min at 0.5 m/s" in summary
    with pytest.raises(SystemExit):
        main(["plan", "map2", "--battery", "100", "--max-energy", "50", "--out", str(tmp_path / "x")])
    assert "give the battery once" in capsys.readouterr().err
