"""The muscle set: an immutable description of musculotendon units and their paths.

A :class:`MuscleSet` holds, per muscle (arrays of shape (n_muscles,), SI units):

==========================  =========  ==========================================================
``names``                   —          tuple of n_muscles names (as in the source model)
``f_max``                   N          maximum isometric force F_max
``optimal_fibre_length``    m          l_opt, fibre length at which active force peaks
``tendon_slack_length``     m          l_ts, tendon length at which tendon force starts
``pennation_at_optimum``    rad        α_opt, pennation angle at l_opt
``v_max``                   l_opt/s    maximum contraction velocity, in optimal fibre lengths per s
``pcsa``                    m²         physiological cross-sectional area, F_max / σ
``curve_family``            —          name of the force-curve family (``"Millard2012"``,
                                       ``"Thelen2003"``, …), used by the force module
``curve_parameters``        —          per muscle, a read-only mapping of that family's parameters
``paths``                   —          per muscle, a :class:`MusclePath` (origin … insertion)
==========================  =========  ==========================================================

σ is the specific tension used to turn F_max into a PCSA (default 0.61 MPa = 61 N/cm², the value
Arnold et al. 2010, Ann Biomed Eng 38:269–279, used for the lower-limb muscles of Delp's model);
OpenSim models carry no PCSA of their own. ``pcsa`` matters only to criteria that weight forces by
area (Σ (f/PCSA)²); with one σ for every muscle it is proportional to F_max.

A path is a sequence of :class:`PathPoint`, each fixed in a segment (body) frame, optionally present
only while a coordinate lies in a range (OpenSim's ConditionalPathPoint) or moving in its segment frame
as functions of coordinates (OpenSim's MovingPathPoint). Segment and coordinate names refer to the
kinematic model the set is used with (for an OpenSim model: its body and coordinate names).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..errors import ModelError, PathError
from ..skeleton.model import frozen_array
from .functions import CoordinateFunction

__all__ = [
    "SPECIFIC_TENSION",
    "ConditionalRange",
    "MovingLocation",
    "MusclePath",
    "MuscleSet",
    "PathPoint",
    "muscle_set_from_osim",
]

SPECIFIC_TENSION = 0.61e6  # Pa; Arnold et al. 2010 (61 N/cm²)

# A conditional point is active for lower - tol <= q <= upper + tol (OpenSim's ConditionalPathPoint).
CONDITIONAL_TOLERANCE = 1e-5


@dataclass(frozen=True)
class ConditionalRange:
    """The point exists while ``lower - 1e-5 <= q[coordinate] <= upper + 1e-5`` (rad or m),
    the test and tolerance of OpenSim's ``ConditionalPathPoint::isActive``."""

    coordinate: str
    lower: float
    upper: float

    def __post_init__(self):
        if not (np.isfinite(self.lower) and np.isfinite(self.upper) and self.lower <= self.upper):
            raise ModelError(f"conditional range of {self.coordinate!r} must be finite and ordered, "
                             f"got [{self.lower}, {self.upper}]")


@dataclass(frozen=True)
class MovingLocation:
    """A point's location in its segment frame as functions of coordinates (m):
    (x, y, z) = (fx(q[cx]), fy(q[cy]), fz(q[cz])); ``coordinates`` = (cx, cy, cz)."""

    coordinates: tuple[str, str, str]
    functions: tuple[CoordinateFunction, CoordinateFunction, CoordinateFunction]

    def __post_init__(self):
        if len(self.coordinates) != 3 or len(self.functions) != 3:
            raise ModelError("MovingLocation needs three coordinates and three functions (x, y, z)")


@dataclass(frozen=True, eq=False)
class PathPoint:
    """A path point: ``name``, the ``segment`` (body) it is fixed in, its ``location`` (3,) m in that
    segment's frame (for a moving point, its location at the default pose, for information only),
    and optionally a ``conditional`` range, a ``moving`` location, or both (a moving point present
    only over a range: OpenSim has no such point; the default set's knee-compensated via points
    are, see :mod:`animuscle.muscles.sagittal`)."""

    name: str
    segment: str
    location: np.ndarray
    conditional: ConditionalRange | None = None
    moving: MovingLocation | None = None

    def __post_init__(self):
        loc = np.array(self.location, dtype=np.float64).reshape(-1)
        if loc.shape != (3,) or not np.all(np.isfinite(loc)):
            raise ModelError(f"path point {self.name!r}: location must be 3 finite numbers")
        loc.flags.writeable = False
        object.__setattr__(self, "location", loc)


@dataclass(frozen=True)
class MusclePath:
    """A muscle's path, origin first and insertion last (at least two points)."""

    points: tuple[PathPoint, ...]

    def __post_init__(self):
        object.__setattr__(self, "points", tuple(self.points))
        if len(self.points) < 2:
            raise PathError("a muscle path needs at least two points (origin and insertion)")

    @property
    def segments(self) -> tuple[str, ...]:
        """The segments the points are fixed in, in path order (repeats included)."""
        return tuple(p.segment for p in self.points)


@dataclass(frozen=True, eq=False)
class MuscleSet:
    """An immutable set of musculotendon units (see the module docstring for fields and units)."""

    names: tuple[str, ...]
    f_max: np.ndarray
    optimal_fibre_length: np.ndarray
    tendon_slack_length: np.ndarray
    pennation_at_optimum: np.ndarray
    v_max: np.ndarray
    pcsa: np.ndarray
    curve_family: str
    curve_parameters: tuple[Mapping, ...]
    paths: tuple[MusclePath, ...]

    def __post_init__(self):
        names = tuple(str(n) for n in self.names)
        n = len(names)
        if n == 0:
            raise ModelError("a MuscleSet needs at least one muscle")
        if len(set(names)) != n:
            dup = sorted({m for m in names if names.count(m) > 1})
            raise ModelError(f"MuscleSet: muscle names must be unique, repeated: {', '.join(dup)}")
        object.__setattr__(self, "names", names)
        for field_name in ("f_max", "optimal_fibre_length", "tendon_slack_length",
                           "pennation_at_optimum", "v_max", "pcsa"):
            a = frozen_array(np.ravel(getattr(self, field_name)), (n,), f"MuscleSet.{field_name}")
            object.__setattr__(self, field_name, a)
        for field_name in ("f_max", "optimal_fibre_length", "v_max", "pcsa"):
            bad = np.flatnonzero(getattr(self, field_name) <= 0)
            if bad.size:
                raise ModelError(f"MuscleSet.{field_name} must be positive; muscle {names[bad[0]]!r} "
                                 f"has {getattr(self, field_name)[bad[0]]}")
        if np.any(self.tendon_slack_length < 0):
            raise ModelError("MuscleSet.tendon_slack_length must be non-negative")
        if np.any((self.pennation_at_optimum < 0) | (self.pennation_at_optimum >= np.pi / 2)):
            raise ModelError("MuscleSet.pennation_at_optimum must lie in [0, π/2) rad")
        params = tuple(MappingProxyType(dict(p)) for p in self.curve_parameters)
        paths = tuple(self.paths)
        if len(params) != n or len(paths) != n:
            raise ModelError(f"MuscleSet: {n} muscles but {len(params)} curve-parameter mappings "
                             f"and {len(paths)} paths")
        object.__setattr__(self, "curve_parameters", params)
        object.__setattr__(self, "paths", paths)

    @property
    def n_muscles(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the muscle called ``name`` (ModelError if absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ModelError(f"no muscle {name!r} in the set ({', '.join(self.names)})") from None


def muscle_set_from_osim(model, *, muscles: Sequence[str] | None = None,
                         specific_tension: float = SPECIFIC_TENSION) -> MuscleSet:
    """The :class:`MuscleSet` of an OpenSim model read by :func:`animuscle.io.osim.read_osim`.

    ``muscles`` selects muscles by name (default: every muscle whose ``appliesForce`` is true, in the
    model's order). v_max is OpenSim's ``max_contraction_velocity`` (already in l_opt/s); PCSA =
    F_max / ``specific_tension`` (Pa). The curve family is the muscle class without its suffix
    (``Millard2012EquilibriumMuscle`` → ``"Millard2012"``, ``Thelen2003Muscle`` → ``"Thelen2003"``);
    its parameters are the muscle's curve elements (Millard: ``{"ActiveForceLengthCurve":
    {"minimum_value": 0.0}, …}``, only the properties the file states; absent ones take OpenSim's
    defaults in the force module) merged with its scalar properties (Thelen: ``FmaxTendonStrain``,
    ``KshapeActive``, …, and every class's ``activation_time_constant`` etc.).
    A set must hold one curve family; mixing classes raises :class:`ModelError`.
    """
    if not (np.isfinite(specific_tension) and specific_tension > 0):
        raise ModelError(f"specific tension must be positive, got {specific_tension}")
    if muscles is None:
        chosen = [m for m in model.muscles if m.applies_force]
    else:
        by_name = {m.name: m for m in model.muscles}
        missing = [n for n in muscles if n not in by_name]
        if missing:
            raise ModelError(f"{model.file}: no muscle {', '.join(map(repr, missing))} in the model")
        chosen = [by_name[n] for n in muscles]
    if not chosen:
        raise ModelError(f"{model.file}: the model has no muscle that applies force")
    families = {_family(m.muscle_class) for m in chosen}
    if len(families) != 1:
        raise ModelError(f"{model.file}: muscles of several classes ({', '.join(sorted(families))}); "
                         "select muscles of one class")
    f_max = np.array([m.max_isometric_force for m in chosen])
    return MuscleSet(
        names=tuple(m.name for m in chosen),
        f_max=f_max,
        optimal_fibre_length=[m.optimal_fiber_length for m in chosen],
        tendon_slack_length=[m.tendon_slack_length for m in chosen],
        pennation_at_optimum=[m.pennation_angle_at_optimal for m in chosen],
        v_max=[m.max_contraction_velocity for m in chosen],
        pcsa=f_max / specific_tension,
        curve_family=families.pop(),
        curve_parameters=tuple({**m.properties, **m.curves} for m in chosen),
        paths=tuple(MusclePath(m.path) for m in chosen),
    )


def _family(muscle_class: str) -> str:
    for suffix in ("EquilibriumMuscle", "AccelerationMuscle", "Muscle"):
        if muscle_class.endswith(suffix) and len(muscle_class) > len(suffix):
            return muscle_class[: -len(suffix)]
    return muscle_class
