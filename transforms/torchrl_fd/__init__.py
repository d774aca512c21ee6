"""torchrl-fd: frequency decomposition of rewards (FD-PPO / Spectral RL) for TorchRL.

Pure functions (:mod:`torchrl_fd.decomposition`), a stateless env / replay-buffer transform
(:class:`FrequencyDecomposition`) and a value estimator for TorchRL losses
(:class:`FrequencyDecompositionReturn`). Depends on torch, tensordict and torchrl only.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from torchrl_fd.decomposition import (
    WEIGHT_SCHEMES,
    decomposition_capacity,
    frequency_decompose,
    frequency_recompose,
    saturation_fraction,
    segment_weights,
)
from torchrl_fd.estimator import CRITIC_MODES, FrequencyDecompositionReturn
from torchrl_fd.transform import FrequencyDecomposition

try:
    __version__ = version("torchrl-fd")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "CRITIC_MODES",
    "WEIGHT_SCHEMES",
    "FrequencyDecomposition",
    "FrequencyDecompositionReturn",
    "__version__",
    "decomposition_capacity",
    "frequency_decompose",
    "frequency_recompose",
    "saturation_fraction",
    "segment_weights",
]
