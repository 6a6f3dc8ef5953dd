"""Small value types every layer shares (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

Vector2 = Tuple[float, float]
Vector3 = Tuple[float, float, float]
Matrix2 = Tuple[float, float, float, float]  # row-major (a11, a12, a21, a22)


@dataclass(frozen=True)
class ReferenceSample:
    """P, Ṗ, P̈ for both joints at one time [rad, rad/s, rad/s²]."""

    position: Tuple[float, float]
    velocity: Tuple[float, float]
    acceleration: Tuple[float, float]
