"""Optional dependencies: import one, or say which extra of the package installs it."""

from __future__ import annotations

import importlib
from types import ModuleType

#: The package's extras and what each adds (setup.cfg's ``[options.extras_require]``).
EXTRAS = {
    "fields": ("shapely", "pyproj"),
    "tour": ("elkai", "pyvrp"),
    "tune": ("optuna",),
}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra that installs it."""


def require(module: str, extra: str, needed_for: str) -> ModuleType:
    """
    ``import module``, or a :class:`MissingExtraError` saying ``needed_for`` needs it and how to install it.

    :param module: the module to import (``"shapely.geometry"``)
    :param extra: the extra of sb3-ecpp that installs it (a key of :data:`EXTRAS`)
    :param needed_for: what needs it, for the message ("reading a GeoJSON field")
    """
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise MissingExtraError(f"{needed_for} needs {module.split('.')[0]}, which is not installed: "
                                f"pip install \"sb3-ecpp[{extra}]\"") from error
