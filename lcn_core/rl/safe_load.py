"""Reading policy and checkpoint files without running code from them.

``torch.load(weights_only=True)`` unpickles tensors and plain containers only; what our files hold
beyond that is allow-listed here, by name: the simulator's frozen configuration dataclasses and
NumPy arrays (numeric dtypes); :mod:`lcn_core.sim`'s configuration types are every one of its
frozen dataclasses a trainer saves. A file from a shared registry or data folder (a Ray set-up) that
names anything else is refused, never executed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcn_core.sim.config import SwimmerConfig
from lcn_core.sim.motion import Distribution, LegMotion, MotionEnsemble, MotionModel
from lcn_core.sim.noise import NoiseSpec
from lcn_core.sim.params import Body, Circle, Pose, SwimmerParams
from lcn_core.sim.rewards import RewardSpec
from lcn_core.sim.targets import FixedTarget, RandomTargets, TargetCycle

NUMERIC_DTYPES = [
    np.dtypes.BoolDType,
    np.dtypes.Int8DType,
    np.dtypes.UInt8DType,
    np.dtypes.Int16DType,
    np.dtypes.Int32DType,
    np.dtypes.UInt32DType,
    np.dtypes.Int64DType,
    np.dtypes.UInt64DType,
    np.dtypes.Float32DType,
    np.dtypes.Float64DType,
]
ALLOWED = [
    SwimmerConfig,
    RewardSpec,
    NoiseSpec,
    MotionModel,
    MotionEnsemble,
    LegMotion,
    Distribution,
    RandomTargets,
    FixedTarget,
    TargetCycle,
    SwimmerParams,
    Circle,
    Body,
    Pose,
    np._core.multiarray._reconstruct,
    np.ndarray,
    np.dtype,
    *NUMERIC_DTYPES,
    bytes,  # random-number generator states
]


def load_trusted_structure(path: str | Path) -> Any:
    """``torch.load`` with only the allow-listed globals (raises on anything else)."""
    with torch.serialization.safe_globals(ALLOWED):
        return torch.load(path, map_location="cpu", weights_only=True)
