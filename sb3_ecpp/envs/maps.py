"""Reading and writing maps in a human-editable text format, and the maps shipped with the package.

The format has one line per grid row and one character per cell::

    .  free cell
    #  obstacle
    C  charging station
    B  base charging station (where the robot starts; exactly one)

Blank lines and lines starting with ``;`` are ignored (comments).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import Dict, List, Union

import numpy as np

from sb3_ecpp.envs.grid import MAX_SIZE, GridMap, MapError

FREE, OBSTACLE, CHARGER, BASE = ".", "#", "C", "B"
_VALID = {FREE, OBSTACLE, CHARGER, BASE}

#: Names of the maps shipped as package data.
BUILTIN_MAPS: Dict[str, str] = {
    "map1": "map1.txt",
    "map2": "map2.txt",
    "map3": "map3.txt",
    "paper_example": "paper_example.txt",
}

MapLike = Union[GridMap, str, os.PathLike]


def parse_map(text: str, name: str = "") -> GridMap:
    """
    Parse map text into a :class:`GridMap`.

    :param text: The map, one row per line (see the module docstring for the characters).
    :param name: Name given to the map (used in error messages).
    :return: The validated map.
    :raises MapError: on a bad character, ragged rows, no or several base chargers,
        or free cells unreachable from the base.
    """
    where = f" in map {name!r}" if name else ""
    if not isinstance(text, str):
        hint = ": decode it first (text.decode())" if isinstance(text, (bytes, bytearray)) else ""
        raise MapError(f"map text must be a str, got {type(text).__name__}{where}{hint}")
    rows: List[str] = []
    line_numbers: List[int] = []
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith(";"):
            continue
        rows.append(line)
        line_numbers.append(line_no)
    if not rows:
        raise MapError(f"empty map{where}: no grid rows found")
    width = len(rows[0])
    if len(rows) > MAX_SIZE or max(len(row) for row in rows) > MAX_SIZE:
        raise MapError(f"the map{where} is {len(rows)} x {max(len(row) for row in rows)} cells, above the limit of "
                       f"{MAX_SIZE} a side")
    for row, line_no in zip(rows, line_numbers):
        for col, char in enumerate(row):
            if char not in _VALID:
                raise MapError(
                    f"bad character {char!r} at line {line_no}, column {col + 1}{where}; "
                    f"allowed: '.' free, '#' obstacle, 'C' charger, 'B' base"
                )
        if len(row) != width:
            raise MapError(
                f"ragged rows{where}: line {line_no} has {len(row)} cells, the first row has {width}"
            )
    grid = np.array([list(row) for row in rows])
    bases = [tuple(map(int, rc)) for rc in np.argwhere(grid == BASE)]
    if not bases:
        if not (grid == CHARGER).any():
            raise MapError(f"the map has no charging station{where} (mark one 'B' as the base)")
        raise MapError(f"the map has no base{where}: mark the starting charger with 'B'")
    if len(bases) > 1:
        raise MapError(f"the map has {len(bases)} bases{where} at {bases}; exactly one 'B' is allowed")
    try:
        return GridMap(
            obstacles=grid == OBSTACLE,
            chargers=(grid == CHARGER) | (grid == BASE),
            base=bases[0],
            name=name,
        )
    except MapError as error:
        raise MapError(f"{error}{where}") from None


def format_map(grid_map: GridMap) -> str:
    """Write a map in the text format (the inverse of :func:`parse_map`)."""
    chars = np.full(grid_map.shape, FREE)
    chars[grid_map.obstacles] = OBSTACLE
    chars[grid_map.chargers] = CHARGER
    chars[grid_map.base] = BASE
    return "\n".join("".join(row) for row in chars) + "\n"


def read_map(path: Union[str, os.PathLike]) -> GridMap:
    """Read a map file (UTF-8, with or without a byte-order mark); the map is named after the file."""
    path = Path(path)
    if not path.is_file():
        raise MapError(f"map file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise MapError(f"map file {path} is not UTF-8 text (byte {error.start}: {error.reason})") from None
    return parse_map(text, name=path.stem)


def write_map(grid_map: GridMap, path: Union[str, os.PathLike]) -> None:
    """Write a map file in the text format."""
    Path(path).write_text(format_map(grid_map))


def builtin_map(name: str) -> GridMap:
    """
    One of the maps shipped with the package.

    :param name: ``"map1"``, ``"map2"``, ``"map3"`` (the paper's Figure 2 settings, 15x15)
        or ``"paper_example"`` (the 5x5 grid of the paper's worked example).
    """
    key = name.lower()
    if key not in BUILTIN_MAPS:
        raise MapError(f"unknown map name {name!r}; built-in maps: {', '.join(BUILTIN_MAPS)}")
    text = resources.files("sb3_ecpp.envs").joinpath("data", BUILTIN_MAPS[key]).read_text()
    return parse_map(text, name=key)


def load_map(spec: MapLike) -> GridMap:
    """
    Turn anything a user may pass as a map into a :class:`GridMap`.

    :param spec: a ``GridMap``; a built-in name (``"map1"``); a path to a map file;
        or map text (anything containing a newline, e.g. ``"B..#\\n....\\n"``).
    """
    if isinstance(spec, GridMap):
        return spec
    if isinstance(spec, os.PathLike):
        return read_map(spec)
    if not isinstance(spec, str):
        raise MapError(f"a map must be a GridMap, a built-in name, a path or map text, got {type(spec).__name__}")
    if "\n" in spec:
        return parse_map(spec)
    if spec.lower() in BUILTIN_MAPS:
        return builtin_map(spec)
    if os.path.exists(spec):
        return read_map(spec)
    raise MapError(
        f"{spec!r} is neither a built-in map ({', '.join(BUILTIN_MAPS)}) nor an existing map file"
    )
