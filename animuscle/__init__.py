"""animuscle: motion capture to physically grounded character animation.

The public API, re-exported: load a C3D trial, build the sagittal 7-segment model,
run inverse dynamics and compare predicted ground reaction forces with force plates.
"""

from . import _native

if not hasattr(_native, "basis_functions"):  # the C++ sources' folder, not the built module
    raise ImportError(
        f"animuscle's compiled module is missing: this is the source tree at {__path__[0]}; "
        "install the package (pip install .) and import it from outside the source folder")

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

# The rest of the API is imported on first use (PEP 562): the command's start-up and any
# ``import animuscle`` then pay only for what they touch (scipy.signal alone takes seconds).
_LAZY = {
    "TrialAnalysis": "analysis", "analyze_trial": "analysis",
    "COORDINATES": "skeleton", "SEGMENTS": "skeleton", "SagittalModel": "skeleton",
    "Wrench": "skeleton", "inverse_dynamics": "skeleton",
    "BSplineSolid": "spline_solid",
    "Event": "trial", "ForcePlate": "trial", "Trial": "trial", "load_trial": "trial",
    "TrialValidation": "validation", "validate_trial": "validation",
}
_SUBMODULES = ("muscles", "usik")


def __getattr__(name: str):
    import importlib

    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | set(_SUBMODULES))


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
    "usik",
    "validate_trial",
]
