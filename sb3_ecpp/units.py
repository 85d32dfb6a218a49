"""
A user's units and the env's: metres of driving, watt-hours, minutes.

The env counts energy in moves of one cell (``energy_per_move`` 1): a battery of ``E`` units drives ``E`` cells, so
``E * cell_size`` metres. These functions turn a battery given in metres of driving range, or in Wh with the
consumption in Wh per metre, into the env's ``max_energy`` and ``min_energy`` for a cell size, and the env's step
counts back into minutes at a driving speed and a charging time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple


@dataclass(frozen=True)
class Battery:
    """
    A battery in a user's units, converted to the env's.

    :param range_m: metres driven on a full charge
    :param reserve_m: metres of driving kept in reserve (the env's ``min_energy``)
    :param wh_per_m: the consumption, when the battery was given in Wh (None: metres only)
    :param moves: the env's ``(max_energy, min_energy)`` when the battery was given in moves (``--max-energy``)
    """

    range_m: float
    reserve_m: float
    wh_per_m: Optional[float] = None
    #: ``(max_energy, min_energy)`` as given in moves of one cell, kept as given (no round trip through metres)
    moves: Optional[Tuple[float, float]] = None

    def env_energy(self, cell_size: float) -> Tuple[float, float]:
        """``(max_energy, min_energy)`` of the env on cells of ``cell_size`` metres (energy 1 per move)."""
        if self.moves is not None:
            return self.moves
        return self.range_m / cell_size, self.reserve_m / cell_size

    def wh(self, metres: float) -> Optional[float]:
        """The energy of driving ``metres``, in Wh (None without a consumption)."""
        return None if self.wh_per_m is None else metres * self.wh_per_m


def battery_from(cell_size: float, battery_m: Optional[float] = None, reserve_m: Optional[float] = None,
                 battery_wh: Optional[float] = None, reserve_wh: Optional[float] = None,
                 wh_per_m: Optional[float] = None) -> Battery:
    """
    The battery a user gave, as metres of driving (``battery_m``, ``reserve_m``) or as Wh with the consumption
    (``battery_wh``, ``reserve_wh``, ``wh_per_m``). The reserve defaults to 10 cells of driving, the env's default
    ``min_energy``. Errors name the flag (``--battery``, ``--battery-wh``, ``--wh-per-m``, ``--reserve``,
    ``--reserve-wh``) at fault.
    """
    if battery_m is not None and battery_wh is not None:
        raise ValueError("give the battery once: --battery (metres of driving) or --battery-wh (with --wh-per-m)")
    if battery_wh is not None:
        if wh_per_m is None:
            raise ValueError("--battery-wh needs --wh-per-m (the Wh one metre of driving takes)")
        if reserve_m is not None:
            raise ValueError("--reserve is in metres: with --battery-wh give the reserve as --reserve-wh")
        battery_m = battery_wh / wh_per_m
        reserve_m = None if reserve_wh is None else reserve_wh / wh_per_m
    elif reserve_wh is not None:
        raise ValueError("--reserve-wh is for a battery given as --battery-wh")
    if battery_m is None:
        raise ValueError("no battery given: --battery METRES or --battery-wh WH --wh-per-m WH_PER_M")
    reserve_m = 10.0 * cell_size if reserve_m is None else reserve_m
    if not reserve_m < battery_m:
        raise ValueError(f"the reserve ({reserve_m:g} m of driving) must be less than the battery ({battery_m:g} m)")
    if battery_m < cell_size:
        raise ValueError(f"the battery drives {battery_m:g} m, less than one cell of {cell_size:g} m")
    return Battery(float(battery_m), float(reserve_m), None if wh_per_m is None else float(wh_per_m))


def step_seconds(cell_size: float, speed_m_s: float) -> float:
    """Seconds one move of one cell takes at ``speed_m_s``."""
    return cell_size / speed_m_s


def charge_rate_for(max_energy: float, charge_minutes: float, seconds_per_step: float) -> float:
    """The env's ``charge_rate`` (energy per step) that refills an empty battery in ``charge_minutes``."""
    return max_energy / max(charge_minutes * 60.0 / seconds_per_step, 1e-9)


def minutes(steps: float, seconds_per_step: float) -> float:
    """The env's mission time (moves and charging, in steps) in minutes."""
    return steps * seconds_per_step / 60.0
