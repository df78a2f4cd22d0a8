"""Mechanism models: kinematics and dynamics, no controllers."""

from .arm import TwoLinkArm
from .fivebar import FiveBar

__all__ = ["FiveBar", "TwoLinkArm"]
