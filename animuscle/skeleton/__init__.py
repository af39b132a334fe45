"""The sagittal 7-segment skeleton: model, kinematics from markers, inverse dynamics, contact."""

from .dynamics import Wrench, centre_of_mass, inverse_dynamics
from .model import COORDINATES, SEGMENTS, MovingJoint, SagittalModel, SegmentKinematics, segment_kinematics

__all__ = [
    "COORDINATES",
    "SEGMENTS",
    "MovingJoint",
    "SagittalModel",
    "SegmentKinematics",
    "Wrench",
    "centre_of_mass",
    "inverse_dynamics",
    "segment_kinematics",
]
