"""
The paper's features extractor (conv 5x5 -> multi-head self-attention -> conv 5x5 -> max-pool -> LSTM), and
``CoveragePolicy``, DiscreteSAC's policy with it: this module registers that alias with DiscreteSAC (the
algorithm knows nothing of coverage grids), so ``DiscreteSAC("CoveragePolicy", env)`` works after ``import
sb3_ecpp`` or ``import sb3_ecpp.extractors``.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Type, Union

import gymnasium as gym
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_ecpp.discrete_sac import DiscreteSAC, DiscreteSACPolicy

ATTENTION_MODES = ("full", "pooled")


class SpatialSelfAttention(nn.Module):
    """
    Multi-head self-attention over the cells of a feature map, with a learned positional encoding
    (so a cell knows where it is) and a residual connection.

    :param channels: Feature channels (the embedding size of a cell)
    :param n_cells: Number of cells (height * width)
    :param n_heads: Attention heads
    """

    def __init__(self, channels: int, n_cells: int, n_heads: int):
        super().__init__()
        if channels % n_heads != 0:
            raise ValueError(f"conv_channels={channels} must be divisible by n_heads={n_heads}")
        self.position = nn.Parameter(th.zeros(1, n_cells, channels))
        nn.init.normal_(self.position, std=0.02)
        self.attention = nn.MultiheadAttention(channels, n_heads, batch_first=True)
        self.norm = nn.LayerNorm(channels)

    def forward(self, features: th.Tensor) -> th.Tensor:
        batch, channels, height, width = features.shape
        cells = features.flatten(2).transpose(1, 2)  # (batch, cells, channels)
        query = self.norm(cells + self.position)
        attended, _ = self.attention(query, query, query, need_weights=False)
        return (cells + attended).transpose(1, 2).reshape(batch, channels, height, width)


class CoverageAttentionLSTMExtractor(BaseFeaturesExtractor):
    """
    The features extractor of Wu et al. (RACS '25, section 4.1) for channels-first grid observations.

    Each of the last ``history`` frames goes through conv ``kernel_size`` (C -> ``conv_channels``, stride 1,
    size kept) -> ReLU -> multi-head self-attention over the cells (``n_heads`` heads, learned positional
    encoding, residual) -> conv ``kernel_size`` (``conv_channels`` -> ``conv_channels``) -> ReLU -> 2x2
    max-pool -> flatten; an LSTM with ``lstm_hidden`` units then runs over the frames, oldest first, and its
    last output is the features (``features_dim = lstm_hidden``). With ``history=1`` the LSTM sees one step, from a
    zero state, so its recurrent weights are frozen (they would never receive a gradient).

    ``attention="pooled"`` is the faster variant for CPUs: the 2x2 max-pool moves before the attention,
    which then runs over a quarter of the cells (49 instead of 225 on 15x15, about 20x fewer attention
    scores); the flattened size is the same.

    Weights keep PyTorch's default initialisation (as SB3's own extractors do), except the positional
    encoding, drawn from a zero-mean normal (std 0.02) -- the paper's "zero-mean normal" initialisation
    is stated for the whole network without a scale, so we do not guess one.

    :param observation_space: ``Box`` of shape (history * frame_channels, H, W)
    :param history: Number of stacked frames (by ``FrameHistory`` or ``VecFrameStack``); inferred from
        ``frame_channels`` when only that is given
    :param frame_channels: Channels of one frame (4 in ``"paper"`` mode, 5 in ``"energy"`` mode);
        default: all channels divided by ``history``
    :param conv_channels: Output channels of both convolutions (paper: 16)
    :param kernel_size: Convolution kernel size (paper: 5)
    :param n_heads: Attention heads (paper: 4)
    :param lstm_hidden: LSTM hidden units, also the features dimension (paper: 128)
    :param attention: ``"full"`` (paper, every cell) or ``"pooled"`` (faster)
    :param features_dim: SB3's name for the output size; sets ``lstm_hidden``
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        history: Optional[int] = None,
        frame_channels: Optional[int] = None,
        conv_channels: int = 16,
        kernel_size: int = 5,
        n_heads: int = 4,
        lstm_hidden: int = 128,
        attention: str = "full",
        features_dim: Optional[int] = None,
    ):
        if features_dim is not None:  # SB3's name for the output size: the LSTM's hidden units here
            if lstm_hidden not in (128, features_dim):
                raise ValueError(f"features_dim={features_dim} and lstm_hidden={lstm_hidden} name the same size; "
                                 "give one of them")
            lstm_hidden = int(features_dim)
        if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 3:
            raise ValueError(
                f"CoverageAttentionLSTMExtractor needs a channels-first (C, H, W) Box observation, got {observation_space}"
            )
        if attention not in ATTENTION_MODES:
            raise ValueError(f"attention must be one of {ATTENTION_MODES}, got {attention!r}")
        channels, height, width = observation_space.shape
        if history is None:
            history = channels // frame_channels if frame_channels else 1
        if frame_channels is None:
            frame_channels = channels // history
        if history < 1 or frame_channels * history != channels:
            raise ValueError(
                f"observation has {channels} channels, which is not history={history} frames of "
                f"frame_channels={frame_channels} channels"
            )
        if height < 2 or width < 2:
            raise ValueError(f"the grid must be at least 2x2 for the 2x2 max-pool, got {height}x{width}")
        super().__init__(observation_space, features_dim=lstm_hidden)
        self.history = history
        self.frame_channels = frame_channels
        self.attention_mode = attention
        padding = kernel_size // 2
        self.conv1 = nn.Sequential(nn.Conv2d(frame_channels, conv_channels, kernel_size, 1, padding), nn.ReLU())
        self.conv2 = nn.Sequential(nn.Conv2d(conv_channels, conv_channels, kernel_size, 1, padding), nn.ReLU())
        self.pool = nn.MaxPool2d(2)
        pooled_cells = (height // 2) * (width // 2)
        attended_cells = height * width if attention == "full" else pooled_cells
        self.attention = SpatialSelfAttention(conv_channels, attended_cells, n_heads)
        self.lstm = nn.LSTM(conv_channels * pooled_cells, lstm_hidden, batch_first=True)
        if history == 1:
            # one step from a zero state: the recurrent weights multiply zeros and never get a gradient
            self.lstm.weight_hh_l0.requires_grad_(False)

    def frame_features(self, frames: th.Tensor) -> th.Tensor:
        """Spatial features of single frames: (N, frame_channels, H, W) -> (N, conv_channels * H/2 * W/2)."""
        features = self.conv1(frames)
        if self.attention_mode == "full":
            features = self.pool(self.conv2(self.attention(features)))
        else:
            features = self.conv2(self.attention(self.pool(features)))
        return features.flatten(1)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        expected = self._observation_space.shape
        if tuple(observations.shape[1:]) != tuple(expected):
            raise ValueError(f"expected observations of shape (batch, {', '.join(map(str, expected))}), "
                             f"got {tuple(observations.shape)}")
        batch, _, height, width = observations.shape
        frames = observations.reshape(batch * self.history, self.frame_channels, height, width)
        sequence = self.frame_features(frames).reshape(batch, self.history, -1)
        output, _ = self.lstm(sequence)
        return output[:, -1]


class CoveragePolicy(DiscreteSACPolicy):
    """
    DiscreteSAC policy with the paper's conv + attention + conv + LSTM extractor
    (:class:`CoverageAttentionLSTMExtractor`) for the coverage env's planes, which are already
    in [0, 1]: SB3's NatureCNN needs images of at least 36x36 and cannot read a 15x15 field.
    See :class:`DiscreteSACPolicy` for the parameters.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Space,
        action_space: gym.spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: Optional[Union[List[int], Dict[str, List[int]]]] = None,
        activation_fn: Type[nn.Module] = nn.ReLU,
        features_extractor_class: Type[BaseFeaturesExtractor] = CoverageAttentionLSTMExtractor,
        features_extractor_kwargs: Optional[Dict[str, Any]] = None,
        normalize_images: bool = False,
        optimizer_class: Type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: Optional[Dict[str, Any]] = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_layer_norm: bool = False,
    ):
        super().__init__(
            observation_space, action_space, lr_schedule, net_arch, activation_fn, features_extractor_class,
            features_extractor_kwargs, normalize_images, optimizer_class, optimizer_kwargs, n_critics,
            share_features_extractor, critic_layer_norm,
        )


DiscreteSAC.policy_aliases["CoveragePolicy"] = CoveragePolicy
