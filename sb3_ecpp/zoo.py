"""Run the RL Baselines3 Zoo with DiscreteSAC registered.

    python -m sb3_ecpp.zoo train --algo discrete_sac --env sb3_ecpp/EnergyCoverage-Map1-v0 \\
        --conf-file zoo_configs/discrete_sac.yml
    python -m sb3_ecpp.zoo enjoy --algo discrete_sac --env sb3_ecpp/EnergyCoverage-Map1-v0 -f logs/

Every other argument is the Zoo's own (``python -m sb3_ecpp.zoo train --help``). The Zoo is an optional
extra: ``pip install "sb3-ecpp[zoo]"``.
"""

from __future__ import annotations

import sys
from typing import List, Optional

import sb3_ecpp  # noqa: F401  (registers the environments)
from sb3_ecpp.discrete_sac import DiscreteSAC
from sb3_ecpp.extractors import CoverageAttentionLSTMExtractor

COMMANDS = ("train", "enjoy")


def register_with_zoo() -> None:
    """Add DiscreteSAC to the Zoo's ``ALGOS`` (the Zoo's documented way to bring an external algorithm)."""
    try:
        from rl_zoo3 import exp_manager, utils
    except ImportError as error:  # pragma: no cover - depends on the optional extra
        raise SystemExit('the RL Zoo is not installed: pip install "sb3-ecpp[zoo]"') from error
    utils.ALGOS["discrete_sac"] = DiscreteSAC
    # The Zoo evaluates `policy_kwargs` strings in its experiment manager's namespace: make our extractor a name there.
    exp_manager.CoverageAttentionLSTMExtractor = CoverageAttentionLSTMExtractor  # type: ignore[attr-defined]


def main(argv: Optional[List[str]] = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        print(__doc__)
        raise SystemExit(2 if argv and argv[0] not in ("-h", "--help") else 0)
    command, rest = argv[0], argv[1:]
    register_with_zoo()
    sys.argv = [f"rl_zoo3 {command}"] + rest
    if command == "train":
        from rl_zoo3.train import train

        train()
    else:
        from rl_zoo3.enjoy import enjoy

        enjoy()


if __name__ == "__main__":
    main()
