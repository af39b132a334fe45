"""Muscles on the skeleton: muscle sets, musculotendon paths and moment arms, muscle force,
static optimisation and EMG envelopes (DESIGN §4.4).

On the 7-segment skeleton (the default set of nine muscles per leg, scaled to the subject)::

    muscles = default_muscle_set(model)                     # model: a SagittalModel
    geo = path_geometry(muscles, sagittal_body_kinematics(model, q), qd)
    force = muscle_set_force(muscles, geo)                  # rigid tendon; tendon="compliant"
    so = static_optimization(geo.moment_arm, tau, force.active_force_per_activation)

Geometry of an OpenSim model (read with :func:`animuscle.io.osim.read_osim`)::

    model = read_osim("gait10dof18musc.osim")
    chain = KinematicChain.from_osim(model)          # q columns: chain.coordinates
    muscles = muscle_set_from_osim(model)
    geo = path_geometry(muscles, body_kinematics(chain, q), qdot)

Shapes: ``geo.length`` (n_frames, n_muscles) m, ``geo.moment_arm`` (n_frames, n_muscles, n_coords)
m/rad, ``geo.lengthening_velocity`` (n_frames, n_muscles) m/s; activations (n_frames, n_muscles).
EMG envelopes: :mod:`animuscle.muscles.emg`.
"""

from . import emg
from .chain import BodyKinematics, KinematicChain, body_kinematics
from .emg import DEFAULT_MUSCLES, emg_envelopes, linear_envelope, timing_agreement
from .force import MuscleForces, muscle_force, muscle_set_curves, muscle_set_force
from .model import (
    SPECIFIC_TENSION,
    ConditionalRange,
    MovingLocation,
    MusclePath,
    MuscleSet,
    PathPoint,
    muscle_set_from_osim,
)
from .paths import PathGeometry, crossed_coordinates, path_geometry, path_points
from .sagittal import default_muscle_set, sagittal_body_kinematics
from .static_optimization import (
    CRITERIA,
    KKTResiduals,
    StaticOptimizationResult,
    kkt_residuals,
    static_optimization,
)

__all__ = [
    "CRITERIA",
    "DEFAULT_MUSCLES",
    "SPECIFIC_TENSION",
    "BodyKinematics",
    "ConditionalRange",
    "KKTResiduals",
    "KinematicChain",
    "MovingLocation",
    "MuscleForces",
    "MusclePath",
    "MuscleSet",
    "PathGeometry",
    "PathPoint",
    "StaticOptimizationResult",
    "body_kinematics",
    "crossed_coordinates",
    "default_muscle_set",
    "emg",
    "emg_envelopes",
    "kkt_residuals",
    "linear_envelope",
    "muscle_force",
    "muscle_set_curves",
    "muscle_set_force",
    "muscle_set_from_osim",
    "path_geometry",
    "path_points",
    "sagittal_body_kinematics",
    "static_optimization",
    "timing_agreement",
]
