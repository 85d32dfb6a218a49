from sb3_ecpp.discrete_sac.demonstrations import Demonstrations
from sb3_ecpp.discrete_sac.discrete_sac import PAPER_HYPERPARAMETERS, DiscreteSAC
from sb3_ecpp.discrete_sac.policies import CnnPolicy, CoveragePolicy, DiscreteSACPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["PAPER_HYPERPARAMETERS", "CnnPolicy", "CoveragePolicy", "Demonstrations", "DiscreteSAC", "DiscreteSACPolicy", "MlpPolicy", "MultiInputPolicy"]
