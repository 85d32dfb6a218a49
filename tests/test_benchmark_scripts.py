"""Bad arguments to the benchmark scripts are refused before any work starts, naming the flag."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.mark.parametrize("arguments, message", [
    (["--maps", "map1", "no_such_map"], "--maps no_such_map: 'no_such_map' is neither a built-in map"),
    (["--maps", "map1", "--timesteps", "0"], "--timesteps must be a whole number >= 1, got 0"),
    (["--train-freq", "-1"], "--train-freq must be a whole number >= 1, got -1"),
])
def test_paper_system_refuses_bad_arguments(arguments, message):
    result = subprocess.run([sys.executable, "paper_system.py", *arguments], cwd=BENCHMARKS, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert not (BENCHMARKS / "runs" / "paper_system" / "no_such_map_paper_tf1_seed0").exists()


@pytest.mark.parametrize("script", ["her_bitflipping.py", "masked_identity.py"])
def test_entropy_sweeps_refuse_a_ratio_that_is_neither_a_number_nor_a_schedule(script):
    result = subprocess.run([sys.executable, script, "--ratios", "0.1", "lin_0.5_x"], cwd=BENCHMARKS,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "--ratios: 'lin_0.5_x' is neither a number nor lin_START_END_FRACTION" in result.stderr
    assert "Traceback" not in result.stderr
