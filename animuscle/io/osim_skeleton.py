"""An OpenSim model with sagittal coordinates as the project's SagittalModel, and inverse dynamics
of an OpenSim motion (IK ``.mot``) with its external loads (ExternalLoads XML + GRF ``.mot``).

What the conversion expects (gait10dof18musc is the reference case): a floating root joint from
ground to the pelvis with a rotation about z and translations along x and y; two legs of three
one-coordinate joints (hip, knee, ankle), each rotating about z; bodies welded below the ankle
(talus, calcaneus, toes) form the foot; every other body attached to the pelvis (the torso) joins
the HAT. Joint frames may be offset but not rotated out of the sagittal plane. Anything else is an
:class:`animuscle.errors.OsimError` naming the file and the joint or axis.

Mapping (DESIGN 3; OpenSim's ground frame is the project's: x forward, y up, z right):

=====================  =====================  ======================================================
animuscle              OpenSim (gait models)  sign
=====================  =====================  ======================================================
pelvis_x, pelvis_y     pelvis_tx, pelvis_ty   +, the pelvis frame's origin (not the mid-hip point)
pelvis_pitch           pelvis_tilt            +, about +z
hip_flexion_*          hip_flexion_*          +
knee_flexion_*         knee_angle_*           − (OpenSim's knee angle is negative in flexion)
ankle_dorsiflexion_*   ankle_angle_*          +, 0 in OpenSim's default pose (not the shank ⟂ foot
                                              rule of the marker pipeline)
=====================  =====================  ======================================================

The sign is found from the joint's axis and its linear coordinate function, not from the names.
Each segment's frame is the OpenSim body frame of its proximal joint's child frame; the joint
positions, centres of mass and inertias of lumped bodies follow from the model.

What the SagittalModel cannot carry, and how it is treated:

- **Upper body.** The HAT is one rigid segment: the torso is held at the lumbar angle given in
  ``pose`` (default: the coordinate's default value). Because the skeleton is a tree, the hip, knee
  and ankle moments depend only on the segments distal to each joint and are exact regardless;
  the pelvis residuals (``pelvis_*``) are those of a rigid HAT and differ from OpenSim's, whose
  torso moves with the motion's lumbar angle, and no lumbar moment is computed.
- **Coordinate-driven joint translations** of a leg joint (the knee's translation as a function
  of the knee angle in the Delp/gait models, about 1 cm over the walk's knee range) are carried:
  each becomes a :class:`animuscle.skeleton.model.MovingJoint` whose path p(q) in the parent
  segment's frame is the joint's parent-frame offset plus its translation axes (turned into the
  parent body's frame) times their functions of the OpenSim coordinate, θ = sign·q. The
  skeleton then moves the joint point with θ, carries its relative velocity and acceleration
  into the distal segments (R p' θ̇; 2 ω × R p' θ̇ + R (p'' θ̇² + p' θ̈)) and adds the joint
  force's work along the translation, F_joint · R p', to θ's generalised force. On OpenSim's
  example walk this agrees with OpenSim's ID tool to about 1e-10 of each hip, knee and ankle
  moment's peak (``tests/test_opensim_id.py`` asserts 1e-6); freezing the translation at knee
  angle 0 instead left the hip off by 15-16 % of its peak, the knee by 6-7 % and the ankle by
  3-3.5 %. A leg joint's translation driven by a coordinate other than its own is refused. The
  model's ``joint`` row of a moving joint holds its point at ``pose`` (for segment lengths and
  drawing).

Generalised forces keep :mod:`animuscle.skeleton.dynamics`' meaning (the force or moment an
actuator on the coordinate must supply); in OpenSim's coordinates they are tau_osim = sign·tau,
which is what OpenSim's InverseDynamicsTool reports.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..errors import OsimError, StorageError
from ..muscles.functions import LinearFunction
from ..skeleton.dynamics import Wrench, inverse_dynamics
from ..skeleton.model import COORDINATES, SEGMENTS, MovingJoint, SagittalModel
from .opensim_storage import ExternalLoad, Storage, coordinate_values
from .osim import GROUND, OsimJoint, OsimModel

__all__ = [
    "SagittalImport",
    "external_wrenches",
    "inverse_dynamics_of_motion",
    "motion_coordinates",
    "motion_derivatives",
    "opensim_generalized_forces",
    "sagittal_model_from_osim",
]

# Winter's HAT centre of mass, as a fraction of its length from the hip (DESIGN 4.2): an OpenSim
# model has no shoulder point, so the HAT's length (used only for drawing) is estimated from it.
_HAT_COM_FRACTION = 0.626
_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class SagittalImport:
    """A SagittalModel made from an OpenSim model, with how its coordinates map.

    model : the :class:`SagittalModel` (gravity from the .osim).
    osim_coordinates : (9,) the OpenSim coordinate behind each of
        :data:`animuscle.skeleton.model.COORDINATES`.
    sign : (9,) q = sign · q_osim (1 or -1); generalised forces map the same way.
    segment_bodies : (7,) the OpenSim bodies lumped into each segment of
        :data:`animuscle.skeleton.model.SEGMENTS`.
    pose : the OpenSim coordinate values (rad, m) at which what the model cannot vary was
        evaluated: the held coordinates (and the moving joints' reference points,
        ``model.joint``).
    held : OpenSim coordinates the model holds fixed (e.g. ``lumbar_extension``).
    moving_joints : the OpenSim joints whose coordinate-driven translations the model carries
        as :class:`animuscle.skeleton.model.MovingJoint` (e.g. ``("knee_r", "knee_l")``).
    rotational : the model's rotational coordinates (rad; converted from degrees on reading).
    file : the .osim file.
    """

    model: SagittalModel
    osim_coordinates: tuple[str, ...]
    sign: np.ndarray
    segment_bodies: tuple[tuple[str, ...], ...]
    pose: Mapping[str, float]
    held: tuple[str, ...]
    moving_joints: tuple[str, ...]
    rotational: frozenset[str]
    file: str = ""


def _rotation_z(r3, where, file):
    """The angle of a 3×3 frame rotation that turns about z only; otherwise not sagittal."""
    if not (np.allclose(r3[2], [0, 0, 1], atol=1e-9) and np.allclose(r3[:, 2], [0, 0, 1], atol=1e-9)):
        raise OsimError(f"{file}: {where} is rotated out of the sagittal plane; "
                        "the sagittal importer supports rotations about z only")
    return float(np.arctan2(r3[1, 0], r3[0, 0]))


def _rot2(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


class _Converter:
    def __init__(self, osim: OsimModel, pose: Mapping[str, float]):
        self.osim, self.file = osim, osim.file
        names = set(osim.coordinate_names)
        unknown = sorted(set(pose) - names)
        if unknown:
            raise OsimError(f"{self.file}: pose names coordinates the model lacks: {', '.join(unknown)}")
        self.pose = {c.name: float(pose.get(c.name, c.default_value)) for c in osim.coordinates}
        self.children: dict[str, list[OsimJoint]] = {}
        for j in osim.joints:
            self.children.setdefault(j.parent_body, []).append(j)

    def fail(self, what):
        raise OsimError(f"{self.file}: {what}")

    def transform(self, joint: OsimJoint, free: str | None = None):
        """The joint at ``pose`` in the plane.

        Returns (angle, joint, m_origin, rate, driven): ``angle`` rad of the child body frame
        relative to the parent's; ``joint`` (2,) m, the child frame M's origin (the joint centre)
        in the parent body's frame; ``m_origin`` (2,) m, M's origin in the child body's frame;
        ``rate`` = d(angle)/d(free) (each rotation about ±z driven by ``free`` must be a
        LinearFunction of slope ±1, so rate is ±1; 0 without ``free``); ``driven``: the
        coordinate-driven translations [(coordinate, direction (2,) in the parent body's frame,
        function)], whose values at ``pose`` are in ``joint``: the joint point is
        ``joint`` + Σ direction · (function(θ) − function(θ_pose)).
        """
        where = f"joint {joint.name!r}"
        f_angle = _rotation_z(joint.parent_frame.rotation, f"{where} parent frame", self.file)
        m_angle = _rotation_z(joint.child_frame.rotation, f"{where} child frame", self.file)
        angle, rate, p, driven = 0.0, 0.0, np.zeros(2), []
        rotation = np.eye(3)
        for axis in joint.transform:
            value = float(axis.function.value(self.pose.get(axis.coordinate, 0.0)))
            if axis.kind == "translation":
                # OpenSim's translations are along axes of the parent frame F; along z: lateral
                if axis.coordinate is not None:
                    driven.append((axis.coordinate, _rot2(f_angle) @ axis.axis[:2], axis.function))
                p = p + value * axis.axis[:2]
                continue
            if axis.coordinate is None and value == 0.0:
                continue
            a = rotation @ axis.axis
            if abs(abs(a[2]) - 1.0) > 1e-9:
                self.fail(f"{where}, axis {axis.name!r} turns about {np.round(a, 6).tolist()}: "
                          "not sagittal (the sagittal importer needs rotations about z)")
            if axis.coordinate is not None and axis.coordinate == free:
                fn = axis.function
                if not (isinstance(fn, LinearFunction) and abs(abs(fn.slope) - 1) < _TOL
                        and abs(fn.intercept) < _TOL):
                    self.fail(f"{where}, axis {axis.name!r}: the angle must be ±{free} "
                              f"(a LinearFunction of slope ±1), got {type(fn).__name__}")
                rate += np.sign(a[2]) * fn.slope
            elif axis.coordinate is not None and free is not None:
                self.fail(f"{where}, axis {axis.name!r}: driven by {axis.coordinate!r}, "
                          f"expected {free!r}")
            angle += np.sign(a[2]) * value
            rotation = rotation @ _axis_rotation(axis.axis, value)
        centre = joint.parent_frame.translation[:2] + _rot2(f_angle) @ p
        return f_angle + angle - m_angle, centre, joint.child_frame.translation[:2], rate, driven


def _axis_rotation(axis, angle):
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def sagittal_model_from_osim(osim: OsimModel, *, pose: Mapping[str, float] | None = None) -> SagittalImport:
    """Convert an OpenSim model with sagittal coordinates into a :class:`SagittalImport`.

    pose : OpenSim coordinate values (rad, m) for what the SagittalModel holds fixed: the
        coordinates of bodies lumped into the HAT (``lumbar_extension``) or the foot. Missing
        names take the coordinate's ``default_value``. Leg joints whose translations follow
        their own coordinate (the knee) become moving joints (see the module docstring); their
        ``model.joint`` rows are their points at ``pose``.

    Segment parameters: mass is the sum over lumped bodies; the centre of mass their
    mass-weighted mean (x, y in the segment frame); the inertia about z about that centre by the
    parallel-axis theorem (Izz of each body; z offsets and products of inertia do not enter
    planar rotation about z).
    """
    conv = _Converter(osim, pose or {})
    file = osim.file
    roots = [j for j in osim.joints if j.parent_body == GROUND]
    if len(roots) != 1:
        conv.fail(f"expected one joint from ground to the pelvis, found {len(roots)}")
    root = roots[0]
    pelvis = root.child_body
    q_names: list[str | None] = [None] * 9
    sign = np.ones(9)

    # root: rotation about z and translations along x, y, each driven by its own coordinate
    for axis in root.transform:
        where = f"joint {root.name!r}, axis {axis.name!r}"
        if axis.coordinate is None:
            if float(axis.function.value(0.0)) != 0.0 and axis.kind == "rotation":
                conv.fail(f"{where}: a constant rotation of the root is not supported")
            continue
        fn = axis.function
        if not (isinstance(fn, LinearFunction) and abs(abs(fn.slope) - 1) < _TOL
                and abs(fn.intercept) < _TOL):
            conv.fail(f"{where}: must be ±{axis.coordinate} (a LinearFunction of slope ±1)")
        a = axis.axis
        if axis.kind == "rotation":
            if abs(abs(a[2]) - 1) > 1e-9:
                conv.fail(f"{where}: coordinate {axis.coordinate!r} turns about {a.tolist()}: "
                          "not sagittal")
            k = 2
        else:
            k = int(np.argmax(np.abs(a)))
            if k == 2 or abs(abs(a[k]) - 1) > 1e-9:
                conv.fail(f"{where}: coordinate {axis.coordinate!r} translates along {a.tolist()}: "
                          "not sagittal (x or y needed)")
        q_names[k], sign[k] = axis.coordinate, float(np.sign(a[k]) * fn.slope)
    for k in range(3):
        if q_names[k] is None:
            conv.fail(f"joint {root.name!r} lacks the coordinate for {COORDINATES[k]}")
    for frame, name in ((root.parent_frame, "parent"), (root.child_frame, "child")):
        if np.any(np.abs(frame.translation[:2]) > _TOL) or abs(
                _rotation_z(frame.rotation, f"joint {root.name!r} {name} frame", file)) > _TOL:
            conv.fail(f"joint {root.name!r}: an offset {name} frame on the root is not supported")

    # legs: chains of three coordinate joints from the pelvis; everything else joins the HAT
    legs, hat_parts = {}, [(pelvis, 0.0, np.zeros(2))]
    held, moving, moving_names = [], [], []
    for joint in conv.children.get(pelvis, []):
        chain = _chain(conv, joint)
        if chain is not None:
            side = "r" if joint.parent_frame.translation[2] > 0 else "l"
            if side in legs:
                conv.fail(f"two legs on the {'right' if side == 'r' else 'left'} side "
                          f"({legs[side][0].name!r}, {joint.name!r}); z > 0 is the right side")
            legs[side] = chain
        else:
            held += _lump(conv, joint, 0.0, np.zeros(2), hat_parts)
    if set(legs) != {"r", "l"}:
        conv.fail("expected two legs (hip, knee and ankle joints, each with one rotational "
                  f"coordinate about z) from {pelvis!r}; found {sorted(legs) or 'none'}")

    mass, com, inertia = np.zeros(7), np.zeros((7, 2)), np.zeros(7)
    joint_pos, bodies = np.zeros((7, 2)), [()] * 7
    heel, toe, length = np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(7)
    mass[0], com[0], inertia[0] = _composite(osim, hat_parts)
    bodies[0] = tuple(b for b, _, _ in hat_parts)
    for s, side in enumerate("rl"):
        chain = legs[side]
        parent_shift = np.zeros(2)  # the pelvis frame is the HAT's
        for i, joint in enumerate(chain):
            seg, col = 1 + 3 * s + i, 3 + 3 * s + i
            name = joint.coordinates[0]
            angle, centre, m_origin, rate, driven = conv.transform(joint, name)
            if abs(angle - rate * conv.pose[name]) > 1e-12:
                conv.fail(f"joint {joint.name!r}: its frames are rotated about z; a constant "
                          "angle between a leg joint's frames is not supported")
            # segment frame: the child body's axes, origin at the joint centre (M's origin);
            # the parent's points are shifted by the parent's own joint centre
            joint_pos[seg] = centre - parent_shift
            q_names[col] = name
            # thigh and foot turn with +q, the shank with -knee flexion (ANGLE_MAP)
            sign[col] = rate * (-1.0 if i == 1 else 1.0)
            if driven:
                others = sorted({c for c, _, _ in driven} - {name})
                if others:
                    conv.fail(f"joint {joint.name!r}: a translation driven by {', '.join(others)}; "
                              f"a leg joint's translations may follow its own coordinate {name!r} only")
                theta = conv.pose[name]
                offset = joint_pos[seg] - sum(d * float(f.value(theta)) for _, d, f in driven)
                moving.append((seg, col, offset, driven))
                moving_names.append(joint.name)
            parts = [(joint.child_body, 0.0, np.zeros(2))]
            if i == 2:
                for child in conv.children.get(joint.child_body, []):
                    held += _lump(conv, child, 0.0, np.zeros(2), parts)
            parts = [(b, a, o - m_origin) for b, a, o in parts]
            mass[seg], com[seg], inertia[seg] = _composite(osim, parts)
            bodies[seg] = tuple(b for b, _, _ in parts)
            parent_shift = m_origin
            if i == 2:
                origins = [o for _, _, o in parts]
                heel[s] = origins[1] if len(origins) > 1 else origins[0]
                toe[s] = origins[-1]
        # a segment's length: to its distal joint (thigh, shank); heel to toe (foot)
        length[1 + 3 * s] = np.linalg.norm(joint_pos[2 + 3 * s])
        length[2 + 3 * s] = np.linalg.norm(joint_pos[3 + 3 * s])
        length[3 + 3 * s] = max(np.linalg.norm(toe[s] - heel[s]), 1e-3)
    length[0] = np.linalg.norm(com[0]) / _HAT_COM_FRACTION
    if np.any(~np.isfinite(sign)) or np.any(np.abs(np.abs(sign) - 1) > 1e-9):
        conv.fail("a leg coordinate does not turn its segment one-to-one")
    # θ_osim = sign·q: the functions' argument per unit of the model's coordinate is sign
    moving = [MovingJoint(SEGMENTS[seg], COORDINATES[col], offset, [d for _, d, _ in driven],
                          tuple(f for _, _, f in driven), scale=sign[col])
              for seg, col, offset, driven in moving]
    g = np.asarray(osim.gravity, dtype=np.float64)
    if abs(g[0]) > _TOL or abs(g[2]) > _TOL or g[1] >= 0:
        conv.fail(f"gravity {g.tolist()} is not along -y")
    model = SagittalModel(mass=mass, inertia=inertia, com=com, joint=joint_pos, length=length,
                          heel=heel, toe=toe, table=f"osim:{osim.name}", gravity=-float(g[1]),
                          moving_joints=tuple(moving))
    held_names = tuple(dict.fromkeys(held))
    rotational = frozenset(c.name for c in osim.coordinates if c.motion_type == "rotational")
    s_ro = np.array(sign)
    s_ro.flags.writeable = False
    return SagittalImport(model, tuple(q_names), s_ro, tuple(bodies), MappingProxyType(dict(conv.pose)),
                          held_names, tuple(moving_names), rotational, file)


def _chain(conv: _Converter, hip: OsimJoint):
    """[hip, knee, ankle] if ``hip`` starts three one-coordinate joints in a row, else None."""
    chain, joint = [], hip
    while joint is not None and len(joint.coordinates) == 1 and len(chain) < 3:
        chain.append(joint)
        nxt = [j for j in conv.children.get(joint.child_body, []) if j.coordinates]
        if len(chain) < 3 and len(nxt) != 1:
            return None
        joint = nxt[0] if len(chain) < 3 else None
    if len(chain) != 3:
        return None
    below = conv.children.get(chain[2].child_body, [])
    if any(_has_coordinates(conv, j) for j in below):
        return None
    return chain


def _has_coordinates(conv, joint):
    return bool(joint.coordinates) or any(_has_coordinates(conv, j)
                                          for j in conv.children.get(joint.child_body, []))


def _lump(conv: _Converter, joint: OsimJoint, base_angle, base_origin, parts):
    """Add the subtree of ``joint`` at ``pose`` to ``parts`` [(body, angle, origin)] (the body
    frame's angle and origin in the segment's frame); returns the coordinates so held."""
    if len(joint.coordinates) > 1:
        conv.fail(f"joint {joint.name!r} has {len(joint.coordinates)} coordinates; "
                  "a joint lumped into a segment may have at most one")
    free = joint.coordinates[0] if joint.coordinates else None
    angle, centre, m_origin, _, _ = conv.transform(joint, free)
    a = base_angle + angle
    o = base_origin + _rot2(base_angle) @ (centre - _rot2(angle) @ m_origin)
    parts.append((joint.child_body, a, o))
    held = list(joint.coordinates)
    for child in conv.children.get(joint.child_body, []):
        held += _lump(conv, child, a, o, parts)
    return held


def _composite(osim: OsimModel, parts):
    """Mass (kg), centre of mass (2,) m and Izz (kg·m²) about it of bodies [(name, angle, origin)]."""
    m, c, izz = [], [], []
    for name, angle, origin in parts:
        body = osim.body(name)
        m.append(body.mass)
        c.append(origin + _rot2(angle) @ body.mass_center[:2])
        izz.append(body.inertia[2, 2])
    m, c = np.array(m), np.array(c)
    total = m.sum()
    centre = (m[:, None] * c).sum(0) / total
    inertia = float(np.sum(izz) + np.sum(m * np.sum((c - centre) ** 2, axis=1)))
    return total, centre, inertia


def motion_coordinates(imp: SagittalImport, motion: Storage, *, correct_degrees: bool = False) -> np.ndarray:
    """The model's coordinates q (n, 9) (m, rad, animuscle's signs) from an OpenSim motion.

    Rotational columns are converted from degrees when the file says ``inDegrees=yes``; a file
    labelled radians whose angles exceed 2π is a :class:`StorageError` unless
    ``correct_degrees`` (see :func:`animuscle.io.opensim_storage.coordinate_values`). A column
    the model needs that the file lacks is a :class:`StorageError` naming the file and column.
    """
    q = coordinate_values(motion, imp.osim_coordinates, rotational=imp.rotational,
                          correct_degrees=correct_degrees)
    return q * imp.sign


def motion_derivatives(time, q):
    """q, q̇, q̈ (n, k) at ``time`` (n,) s from the natural quintic spline through the samples.

    This is the spline OpenSim's InverseDynamicsTool differentiates (``GCVSplineSet`` of degree
    5 with zero error variance, i.e. interpolating, with natural end conditions: third and
    fourth derivatives zero at both ends). No filtering: low-pass the motion first if wanted.
    """
    from scipy.interpolate import make_interp_spline

    time, q = np.asarray(time, dtype=np.float64), np.asarray(q, dtype=np.float64)
    if time.ndim != 1 or q.shape[0] != time.size or time.size < 6:
        raise StorageError(f"motion_derivatives needs time (n,) and q (n, k) with n >= 6, "
                           f"got {time.shape} and {q.shape}")
    if np.any(np.diff(time) <= 0):
        raise StorageError("motion_derivatives: time must be strictly increasing")
    zero = np.zeros(q.shape[1:])
    spline = make_interp_spline(time, q, k=5, bc_type=([(3, zero), (4, zero)], [(3, zero), (4, zero)]),
                                axis=0)
    return spline(time), spline(time, 1), spline(time, 2)


def external_wrenches(imp: SagittalImport, loads: Sequence[ExternalLoad], time) -> dict[str, Wrench]:
    """External loads at ``time`` (n,) s as Wrenches on the model's segments.

    Each load is interpolated with the natural cubic spline through its samples (as OpenSim's
    ExternalForce does: GCVSpline of degree 3, zero error variance) and put on the segment that
    lumps its body. The sagittal wrench of a 3-D force F at point p with torque T is exact for
    rotations about z: force (F_x, F_y), point (p_x, p_y), moment T_z. Several loads on one segment
    are summed as one wrench at the segment's world origin (0, 0) with moment Σ (p × F)_z + T_z.

    Raises :class:`StorageError` for a load expressed in a frame other than ground, without a
    point, on a body the model lacks, or not covering ``time`` (one sample of slack each end).
    """
    from scipy.interpolate import make_interp_spline

    time = np.asarray(time, dtype=np.float64)
    segment_of = {b: SEGMENTS[k] for k, bodies in enumerate(imp.segment_bodies) for b in bodies}
    per_segment: dict[str, list] = {}
    for load in loads:
        where = f"ExternalForce {load.name!r}"
        if load.force_expressed_in != GROUND or load.point_expressed_in != GROUND:
            raise StorageError(f"{where}: force and point must be expressed in ground, got "
                               f"{load.force_expressed_in!r} and {load.point_expressed_in!r}")
        if load.point is None:
            raise StorageError(f"{where}: has no point_identifier (a point is needed)")
        if load.body not in segment_of:
            raise StorageError(f"{where}: applied to {load.body!r}, which the model lacks")
        t = load.time
        slack = (t[-1] - t[0]) / max(t.size - 1, 1)
        if time.min() < t[0] - slack or time.max() > t[-1] + slack:
            raise StorageError(f"{where}: data cover {t[0]:g}-{t[-1]:g} s, the motion "
                               f"{time.min():g}-{time.max():g} s")
        values = np.concatenate([load.force, load.point, load.torque], axis=1)
        zero = np.zeros(values.shape[1])
        at = make_interp_spline(t, values, k=3, bc_type=([(2, zero)], [(2, zero)]), axis=0)(time)
        per_segment.setdefault(segment_of[load.body], []).append(at)
    wrenches = {}
    for seg, items in per_segment.items():
        if len(items) == 1:
            (v,) = items
            wrenches[seg] = Wrench(v[:, 0:2], v[:, 3:5], v[:, 8])
        else:
            force = sum(v[:, 0:2] for v in items)
            moment = sum(v[:, 3] * v[:, 1] - v[:, 4] * v[:, 0] + v[:, 8] for v in items)
            wrenches[seg] = Wrench(force, np.zeros_like(force), moment)
    return wrenches


def opensim_generalized_forces(imp: SagittalImport, time, tau) -> Storage:
    """Generalised forces tau (n, 9) as OpenSim's InverseDynamicsTool writes them: columns
    ``<coordinate>_moment`` (rotational, N·m) or ``<coordinate>_force`` (N), OpenSim's signs
    (tau_osim = sign · tau), ready for :func:`animuscle.io.opensim_storage.write_storage`."""
    labels = [f"{name}_{'moment' if name in imp.rotational else 'force'}"
              for name in imp.osim_coordinates]
    return Storage(time, labels, np.asarray(tau) * imp.sign, in_degrees=False,
                   name="Inverse Dynamics Generalized Forces")


def inverse_dynamics_of_motion(imp: SagittalImport, motion: Storage, loads: Sequence[ExternalLoad],
                               *, correct_degrees: bool = False) -> Storage:
    """Inverse dynamics of an OpenSim motion with its external loads, in OpenSim's layout.

    q from :func:`motion_coordinates`, q̇ and q̈ from :func:`motion_derivatives` (OpenSim's
    spline; filter the motion beforehand if wanted), loads from :func:`external_wrenches`, then
    :func:`animuscle.skeleton.inverse_dynamics`; returned by :func:`opensim_generalized_forces`.
    """
    q = motion_coordinates(imp, motion, correct_degrees=correct_degrees)
    q, qd, qdd = motion_derivatives(motion.time, q)
    tau = inverse_dynamics(imp.model, q, qd, qdd, external_wrenches(imp, loads, motion.time))
    return opensim_generalized_forces(imp, motion.time, tau)
