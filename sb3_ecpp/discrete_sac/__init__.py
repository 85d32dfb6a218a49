from sb3_ecpp.discrete_sac.demonstrations import Demonstrations
from sb3_ecpp.discrete_sac.discrete_sac import DiscreteSAC
from sb3_ecpp.discrete_sac.policies import CnnPolicy, DiscreteSACPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "Demonstrations", "DiscreteSAC", "DiscreteSACPolicy", "MlpPolicy", "MultiInputPolicy"]
