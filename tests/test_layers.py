"""Dependencies point down: the envs and planners need no torch, and the algorithm knows nothing of the layers above."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_ecpp"


@pytest.mark.parametrize("module", ["sb3_ecpp.envs", "sb3_ecpp.planners", "sb3_ecpp"])
def test_the_world_and_the_planners_import_without_torch(module):
    code = f"import sys, {module}; assert 'torch' not in sys.modules, sorted(m for m in sys.modules if 'torch' in m)[:3]"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_registered_envs_need_only_the_envs_module():
    code = "import gymnasium as gym, sb3_ecpp.envs; gym.make('sb3_ecpp/EnergyCoverage-Map2-v0').reset(seed=0)"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_algorithm_imports_nothing_above_it():
    above = ("sb3_ecpp.planners", "sb3_ecpp.envs", "sb3_ecpp.training", "sb3_ecpp.cli", "sb3_ecpp.evaluation",
             "sb3_ecpp.tuning", "sb3_ecpp.extractors", "sb3_ecpp.recipe", "sb3_ecpp.comparison")
    for path in (PACKAGE / "discrete_sac").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert not name.startswith(above), f"{path.name} imports {name}"


def test_the_planes_and_the_energy_rules_have_one_home():
    """Nothing outside envs/world.py spells a plane index or repeats the energy parameters' check."""
    import re

    for path in PACKAGE.rglob("*.py"):
        if path.name == "world.py":
            continue
        text = path.read_text()
        assert not re.search(r"\b_?obs\[[0-9]\]", text), f"{path.relative_to(PACKAGE)} indexes a plane by number"
        assert "must be > 0, got {max_energy}" not in text, f"{path.relative_to(PACKAGE)} repeats the energy check"
