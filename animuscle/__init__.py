"""animuscle: motion capture to physically grounded character animation.

The public API, re-exported: load a C3D trial, build the sagittal 7-segment model,
run inverse dynamics and compare predicted ground reaction forces with force plates.
"""

from . import _native

if not hasattr(_native, "basis_functions"):  # the C++ sources' folder, not the built module
    raise ImportError(
        f"animuscle's compiled module is missing: this is the source tree at {__path__[0]}; "
        "install the package (pip install .) and import it from outside the source folder")

from . import muscles
from .analysis import TrialAnalysis, analyze_trial
from .errors import (
    AnimuscleError,
    C3DError,
    ForcePlateError,
    FrameRangeError,
    GapError,
    MarkerSetError,
    ModelError,
    OsimError,
    OutputError,
    PathError,
    StorageError,
    SubjectError,
)
from .skeleton import COORDINATES, SEGMENTS, SagittalModel, Wrench, inverse_dynamics
from .spline_solid import BSplineSolid
from .trial import Event, ForcePlate, Trial, load_trial
from .validation import TrialValidation, validate_trial

__version__ = "0.1.0"

__all__ = [
    "COORDINATES",
    "SEGMENTS",
    "AnimuscleError",
    "BSplineSolid",
    "C3DError",
    "Event",
    "ForcePlate",
    "ForcePlateError",
    "FrameRangeError",
    "GapError",
    "MarkerSetError",
    "ModelError",
    "OsimError",
    "OutputError",
    "PathError",
    "SagittalModel",
    "StorageError",
    "SubjectError",
    "Trial",
    "TrialAnalysis",
    "TrialValidation",
    "Wrench",
    "__version__",
    "analyze_trial",
    "inverse_dynamics",
    "load_trial",
    "muscles",
    "validate_trial",
]
