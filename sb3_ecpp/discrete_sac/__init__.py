from sb3_ecpp.discrete_sac.discrete_sac import PAPER_HYPERPARAMETERS, DiscreteSAC
from sb3_ecpp.discrete_sac.policies import CnnPolicy, DiscreteSACPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["PAPER_HYPERPARAMETERS", "CnnPolicy", "DiscreteSAC", "DiscreteSACPolicy", "MlpPolicy", "MultiInputPolicy"]
