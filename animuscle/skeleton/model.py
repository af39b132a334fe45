"""The sagittal 7-segment human model: an immutable description and its kinematics.

Frame and signs (DESIGN 3): x forward (direction of progression), y up, z to the
subject's right; angles are positive about +z, i.e. counter-clockwise seen from the
subject's right. Generalised coordinates, q (9,):

==  =======================  ==========================================================
0   ``pelvis_x``             m, mid-hip joint centre along x
1   ``pelvis_y``             m, mid-hip joint centre along y
2   ``pelvis_pitch``         rad, HAT angle: 0 upright, + leaning backwards
3   ``hip_flexion_r``        rad, thigh relative to HAT, + flexion (thigh forward)
4   ``knee_flexion_r``       rad, shank relative to thigh, + flexion (shank backward)
5   ``ankle_dorsiflexion_r`` rad, foot relative to shank, + dorsiflexion (toes up);
                             0 when the foot's heel-toe line is perpendicular to the shank
6-8 the same three for the left side
==  =======================  ==========================================================

Segments (7,): ``hat`` (head-arms-trunk with pelvis), ``thigh_r``, ``shank_r``,
``foot_r``, ``thigh_l``, ``shank_l``, ``foot_l``. Each segment frame has its origin at
the segment's proximal joint (the HAT's at the mid-hip point) and is rotated by the
segment's absolute angle phi; at phi = 0 the HAT points up (+y), thigh and shank point
down (-y) and the foot's heel-toe line points forward (+x). Absolute angles are
linear in q: phi = ANGLE_MAP @ q.

Joints are fixed points of their parents (``SagittalModel.joint``) unless the model lists
them as :class:`MovingJoint`: a joint point p(q_k) in the parent's frame that moves with a
coordinate q_k (OpenSim's knee, whose translation follows the knee angle). With R the
parent's rotation, ω and α its angular velocity and acceleration, and p' = dp/dq_k,
p'' = d²p/dq_k², the segment's origin is o = o_parent + R p with

    v = v_parent + ω z × R p + R p' q̇_k,
    a = a_parent + α z × R p − ω² R p + 2 ω z × (R p' q̇_k) + R (p'' q̇_k² + p' q̈_k),

and :func:`animuscle.skeleton.inverse_dynamics` adds the joint force's work along the path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import _native
from ..errors import ModelError

__all__ = [
    "ANGLE_MAP",
    "COORDINATES",
    "GRAVITY",
    "PARENT",
    "SEGMENTS",
    "MovingJoint",
    "SagittalModel",
    "SegmentKinematics",
    "points_on_segment",
    "segment_kinematics",
]

SEGMENTS = ("hat", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")
COORDINATES = (
    "pelvis_x", "pelvis_y", "pelvis_pitch",
    "hip_flexion_r", "knee_flexion_r", "ankle_dorsiflexion_r",
    "hip_flexion_l", "knee_flexion_l", "ankle_dorsiflexion_l",
)
PARENT = np.array([-1, 0, 1, 2, 0, 4, 5], dtype=np.int64)
PARENT.flags.writeable = False
GRAVITY = 9.81  # m/s², standard value; acts along -y

# ANGLE_MAP[i, k] = d phi_i / d q_k. Knee flexion turns the shank clockwise (-z).
ANGLE_MAP = np.zeros((7, 9))
ANGLE_MAP[:, 2] = 1.0
for _side, _col in ((0, 3), (1, 6)):
    _thigh, _shank, _foot = 1 + 3 * _side, 2 + 3 * _side, 3 + 3 * _side
    ANGLE_MAP[[_thigh, _shank, _foot], _col] = 1.0
    ANGLE_MAP[[_shank, _foot], _col + 1] = -1.0
    ANGLE_MAP[_foot, _col + 2] = 1.0
ANGLE_MAP.flags.writeable = False

# Coordinate k (an angle, k >= 2) turns the segments below it about the origin of
# segment JOINT_SEGMENT[k] (its joint).
JOINT_SEGMENT = np.array([0, 0, 0, 1, 2, 3, 4, 5, 6], dtype=np.int64)
JOINT_SEGMENT.flags.writeable = False


def frozen_array(a, shape: tuple[int, ...], where: str) -> np.ndarray:
    """``a`` as a read-only float64 array of ``shape``, or :class:`ModelError` naming ``where``
    (e.g. ``"SagittalModel.mass"``) when its shape is another or a value is not finite: the
    check every immutable model runs on its array fields."""
    a = np.array(a, dtype=np.float64)
    if a.shape != shape:
        raise ModelError(f"{where} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{where} must be finite")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class MovingJoint:
    """A segment's proximal joint that translates in its parent's frame with one coordinate:

        p(q) = offset + Σ_a axes[a] · f_a(θ),   θ = scale · q[coordinate],

    so p' = dp/dq = scale · Σ_a axes[a] f_a'(θ) and p'' = d²p/dq² = scale² · Σ_a axes[a] f_a''(θ)
    (see the module docstring for how they enter the kinematics).

    segment : name in :data:`SEGMENTS` (not ``"hat"``), the segment whose frame origin moves.
    coordinate : name in :data:`COORDINATES`, the coordinate q_k that moves it.
    offset : (2,) m, the constant part of p, in the parent segment's frame.
    axes : (m, 2), unit-free directions in the parent segment's frame, one per function.
    functions : (m,) scalar functions of θ in m, each with ``value_and_derivatives(θ)``
        returning (f, f', f''), e.g. those of :mod:`animuscle.muscles.functions`.
    scale : θ per unit of q_k (e.g. −1 where the functions take OpenSim's knee angle, which is
        minus the knee flexion).
    """

    segment: str
    coordinate: str
    offset: np.ndarray
    axes: np.ndarray
    functions: tuple
    scale: float = 1.0

    def __post_init__(self):
        where = f"MovingJoint of {self.segment!r}"
        if self.segment not in SEGMENTS[1:]:
            raise ModelError(f"{where}: segment must be one of {SEGMENTS[1:]}")
        if self.coordinate not in COORDINATES:
            raise ModelError(f"{where}: coordinate {self.coordinate!r} is not one of {COORDINATES}")
        functions = tuple(self.functions)
        object.__setattr__(self, "functions", functions)
        object.__setattr__(self, "offset", frozen_array(self.offset, (2,), f"{where}.offset"))
        object.__setattr__(self, "axes", frozen_array(self.axes, (len(functions), 2), f"{where}.axes"))
        for f in functions:
            if not callable(getattr(f, "value_and_derivatives", None)):
                raise ModelError(f"{where}: {type(f).__name__} has no value_and_derivatives(x) "
                                 "(value, first and second derivative)")
        if not (np.isfinite(self.scale) and self.scale != 0):
            raise ModelError(f"{where}: scale must be finite and non-zero, got {self.scale}")
        object.__setattr__(self, "scale", float(self.scale))

    def path(self, q) -> np.ndarray:
        """p, p', p'' at coordinate values ``q`` (n,): (n, 3, 2), m, m per unit of q, m per
        unit of q squared, in the parent's frame."""
        theta = self.scale * np.asarray(q, dtype=np.float64)
        out = np.zeros((theta.size, 3, 2))
        out[:, 0] = self.offset
        for f, axis in zip(self.functions, self.axes, strict=True):
            value, slope, curvature = f.value_and_derivatives(theta)
            out += np.stack([value, self.scale * slope, self.scale**2 * curvature], 1)[..., None] * axis
        return out


@dataclass(frozen=True, eq=False)
class SagittalModel:
    """What the body is: segment inertial parameters and geometry (no state).

    Attributes
    ----------
    mass : (7,) kg, per segment in SEGMENTS order.
    inertia : (7,) kg·m², moment of inertia about each centre of mass (about z).
    com : (7, 2) m, centre of mass in the segment frame.
    joint : (7, 2) m, each segment's proximal joint (its frame origin) in the parent's
        frame; the HAT's entry is unused (its origin is (pelvis_x, pelvis_y)). For a segment
        in ``moving_joints`` it is the joint at a reference pose, which what needs one fixed
        geometry reads (segment lengths, drawing); the kinematics and dynamics use p(q).
    length : (7,) m, segment lengths (HAT: hip to shoulder; foot: heel to toe).
    heel, toe : (2, 2) m, heel and toe (metatarsal head) contact points in the foot
        frame, rows right and left.
    table : name of the anthropometric table the parameters come from.
    gravity : m/s², along -y.
    moving_joints : :class:`MovingJoint` descriptions, at most one per segment; empty (the
        default, and every model built from markers): every joint fixed at ``joint``.
    """

    mass: np.ndarray
    inertia: np.ndarray
    com: np.ndarray
    joint: np.ndarray
    length: np.ndarray
    heel: np.ndarray
    toe: np.ndarray
    table: str = "custom"
    gravity: float = GRAVITY
    moving_joints: Sequence[MovingJoint] = ()

    def __post_init__(self):
        for name, shape in (("mass", (7,)), ("inertia", (7,)), ("com", (7, 2)),
                            ("joint", (7, 2)), ("length", (7,)), ("heel", (2, 2)),
                            ("toe", (2, 2))):
            object.__setattr__(self, name, frozen_array(getattr(self, name), shape, f"SagittalModel.{name}"))
        if np.any(self.mass <= 0) or np.any(self.inertia <= 0):
            raise ModelError("segment masses and inertias must be positive")
        moving = tuple(self.moving_joints)
        if not all(isinstance(m, MovingJoint) for m in moving):
            raise ModelError("SagittalModel.moving_joints must hold MovingJoint descriptions")
        segments = [m.segment for m in moving]
        if len(set(segments)) != len(segments):
            raise ModelError(f"SagittalModel.moving_joints: more than one for a segment in {segments}")
        object.__setattr__(self, "moving_joints", moving)

    @property
    def body_mass(self) -> float:
        """Total mass, kg."""
        return float(self.mass.sum())

    def inverse_dynamics(self, q, qd, qdd, external=None) -> np.ndarray:
        """Generalised forces for all frames; see :func:`animuscle.skeleton.inverse_dynamics`."""
        from .dynamics import inverse_dynamics

        return inverse_dynamics(self, q, qd, qdd, external)


def _perp(v):
    """Rotate (..., 2) vectors by +90°: z × v."""
    return np.stack([-v[..., 1], v[..., 0]], -1)


@dataclass(frozen=True)
class SegmentKinematics:
    """Positions, velocities and accelerations of every segment, all frames.

    angle, omega, alpha : (n, 7) rad, rad/s, rad/s² absolute segment angles.
    origin, origin_vel, origin_acc : (n, 7, 2) m, m/s, m/s² frame origins (proximal joints).
    com, com_vel, com_acc : (n, 7, 2) m, m/s, m/s² centres of mass.
    rotation : (n, 7, 2, 2) segment-to-world rotations, [[cos, -sin], [sin, cos]] of angle.
    """

    angle: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    origin: np.ndarray
    origin_vel: np.ndarray
    origin_acc: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    rotation: np.ndarray


def _check_state(name, a, n=None) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != 9:
        raise ModelError(f"{name} must have shape (n_frames, 9), got {np.shape(a)}")
    if n is not None and a.shape[0] != n:
        raise ModelError(f"{name} has {a.shape[0]} frames, q has {n}")
    return a


def _moving_points(rot, omega, alpha, local):
    """World offset, velocity and acceleration of body-fixed offsets local (..., 2).

    The same rigid-body formulas as the native kernel's (r = R local, v = omega z × r,
    a = alpha z × r - omega² r), for points the kernel does not compute.
    """
    local = np.asarray(local)
    lx, ly = local[..., 0, None], local[..., 1, None]  # (..., 1): against rot's last axis
    r = rot[..., 0] * lx + rot[..., 1] * ly  # rot @ local, without einsum's overhead
    v = omega[..., None] * _perp(r)
    a = alpha[..., None] * _perp(r) - (omega**2)[..., None] * r
    return r, v, a


def _joint_paths(model: SagittalModel, q) -> dict:
    """The native kernels' moving-joint arguments for q (n, 9): ``{}`` for a model without
    moving joints, else ``joint_coordinate`` (7,) int64 (-1 for a fixed joint) and
    ``joint_path`` (n, 7, 3, 2), each moving joint's :meth:`MovingJoint.path` at its
    coordinate's values."""
    if not model.moving_joints:
        return {}
    coordinate = np.full(len(SEGMENTS), -1, dtype=np.int64)
    path = np.zeros((q.shape[0], len(SEGMENTS), 3, 2))
    for m in model.moving_joints:  # a loop over joints; each evaluates all frames at once
        i, k = SEGMENTS.index(m.segment), COORDINATES.index(m.coordinate)
        coordinate[i] = k
        path[:, i] = m.path(q[:, k])
        bad = np.flatnonzero(~np.all(np.isfinite(path[:, i]), axis=(1, 2)))
        if bad.size:
            raise ModelError(f"MovingJoint of {m.segment!r}: its path is not finite at frame {bad[0]} "
                             f"({m.coordinate} = {q[bad[0], k]:g})")
    return {"joint_coordinate": coordinate, "joint_path": path}


def segment_kinematics(model: SagittalModel, q, qd=None, qdd=None) -> SegmentKinematics:
    """Forward kinematics of all segments for all frames.

    q, qd, qdd : (n, 9) or (9,) generalised positions (m, rad), velocities and
    accelerations (qd and qdd default to zero); a single (9,) state is one frame.

    Computed in the native module (one pass over the frames, GIL released), with the
    same forward recursion as :func:`animuscle.skeleton.inverse_dynamics`.
    """
    q = _check_state("q", q)
    n = q.shape[0]
    qd = np.zeros_like(q) if qd is None else _check_state("qd", qd, n)
    qdd = np.zeros_like(q) if qdd is None else _check_state("qdd", qdd, n)
    for name, a in (("q", q), ("qd", qd), ("qdd", qdd)):
        if not np.all(np.isfinite(a)):  # the kernel's vectorised sin/cos assume finite angles
            raise ModelError(f"{name} has non-finite values")
    return SegmentKinematics(*_native.planar_kinematics(
        PARENT, JOINT_SEGMENT, ANGLE_MAP, model.com, model.joint, q, qd, qdd,
        **_joint_paths(model, q)))


def points_on_segment(kin: SegmentKinematics, segment: int, local) -> tuple[np.ndarray, ...]:
    """World position, velocity and acceleration (n, 2) of a point fixed in a segment.

    local : (2,) or (n, 2) m, the point in the segment frame.
    """
    r, v, a = _moving_points(kin.rotation[:, segment], kin.omega[:, segment],
                             kin.alpha[:, segment], np.asarray(local, dtype=np.float64))
    return (kin.origin[:, segment] + r, kin.origin_vel[:, segment] + v,
            kin.origin_acc[:, segment] + a)
