"""Batched Newton–Euler inverse dynamics of the sagittal model.

For generalised coordinates q (DESIGN 3, :mod:`animuscle.skeleton.model`) the
generalised forces are

    tau = M(q) q̈ + h(q, q̇) - J(q)^T f_ext,

computed without forming M: each segment i contributes its d'Alembert wrench,
f_i = m_i (a_ci - g) at its centre of mass c_i and n_i = I_i phî_i, and each
external load subtracts its own. For the pelvis translations, tau_x and tau_y are
the sums of the forces; for an angle coordinate k, which turns the segments distal to
its joint point p_k by d phi_i / d q_k = s_ik (±1 or 0),

    tau_k = sum_i s_ik [ (c_i - p_k) × f_i + n_i ] - sum_e s_ek [ (r_e - p_k) × F_e + M_e ].

A moving joint (:class:`animuscle.skeleton.model.MovingJoint`) of segment j at p_j(q_l) in
its parent's frame R moves every point of j's subtree by R p_j' per unit of q_l, so q_l also
receives the work of the joint force along that path:

    tau_l += (R p_j') · F_j,   F_j = sum_{i in subtree(j)} f_i - sum_{e on subtree(j)} F_e,

F_j (N) being the force the parent exerts on segment j (p_j' in m per unit of q_l: tau_l
stays N·m for an angle). The kinematics carry the path's velocity and acceleration (see
:mod:`animuscle.skeleton.model`).

Meaning and signs of tau (n, 9):
- tau[:, 0:2] (N) and tau[:, 2] (N·m, about the mid-hip point): the force and moment
  that an actuator on the pelvis would have to supply. With the measured ground
  reactions as ``external`` it is the residual left on the HAT; with no external loads
  it is the total external load the ground must supply (top-down).
- tau[:, 3:9] (N·m): internal joint moments, each acting on the distal segment
  about +z times the sign of its coordinate: positive = hip flexor, knee flexor,
  ankle dorsiflexor moment (negative = extensor / plantarflexor).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .. import _native
from ..errors import ModelError
from .model import (
    ANGLE_MAP,
    JOINT_SEGMENT,
    PARENT,
    SEGMENTS,
    SagittalModel,
    _check_state,
    _joint_paths,
    segment_kinematics,
)

__all__ = ["Wrench", "centre_of_mass", "inverse_dynamics"]


@dataclass(frozen=True)
class Wrench:
    """An external load on one segment, all frames, world frame.

    force : (n, 2) N, acting on the body.
    point : (n, 2) m, point of application (e.g. the centre of pressure).
    moment : (n,) N·m, free moment about +z (zero for a sagittal ground reaction
        applied at its centre of pressure).
    """

    force: np.ndarray
    point: np.ndarray
    moment: np.ndarray | None = None


def _external_loads(external, n):
    """Validate ``external`` (segment name -> Wrench) into the kernel's arrays."""
    names = list(dict(external or {}))
    segment = np.array([SEGMENTS.index(name) if name in SEGMENTS else -1 for name in names],
                       dtype=np.int64)
    for name, seg in zip(names, segment, strict=True):
        if seg < 0:
            raise ModelError(f"external load on unknown segment {name!r}; segments: {SEGMENTS}")
    force = np.zeros((n, len(names), 2))
    point = np.zeros((n, len(names), 2))
    moment = np.zeros((n, len(names)))
    for e, name in enumerate(names):
        w = external[name]
        try:
            force[:, e] = np.broadcast_to(np.asarray(w.force, dtype=np.float64), (n, 2))
            point[:, e] = np.broadcast_to(np.asarray(w.point, dtype=np.float64), (n, 2))
            if w.moment is not None:
                moment[:, e] = np.broadcast_to(np.asarray(w.moment, dtype=np.float64), (n,))
        except ValueError as exc:
            raise ModelError(f"external load on {name}: force and point must be (n_frames, 2) "
                             f"and moment (n_frames,) for {n} frames") from exc
    if not (np.all(np.isfinite(force)) and np.all(np.isfinite(point)) and np.all(np.isfinite(moment))):
        bad = [name for e, name in enumerate(names)
               if not (np.all(np.isfinite(force[:, e])) and np.all(np.isfinite(point[:, e]))
                       and np.all(np.isfinite(moment[:, e])))]
        raise ModelError(f"external load on {', '.join(bad)} has non-finite values")
    return segment, force, point, moment


def inverse_dynamics(model: SagittalModel, q, qd, qdd,
                     external: Mapping[str, Wrench] | None = None) -> np.ndarray:
    """Generalised forces tau (n, 9) for all frames at once (see the module docstring).

    q, qd, qdd : (n, 9) rad / m and their first and second time derivatives.
    external : segment name -> :class:`Wrench`, e.g. ``{"foot_r": Wrench(F, cop)}``.

    Computed in the native module (one pass over the frames, GIL released).
    """
    q = _check_state("q", q)
    n = q.shape[0]
    qd, qdd = _check_state("qd", qd, n), _check_state("qdd", qdd, n)
    for name, a in (("q", q), ("qd", qd), ("qdd", qdd)):
        if not np.all(np.isfinite(a)):
            raise ModelError(f"{name} has non-finite values")
    segment, force, point, moment = _external_loads(external, n)
    return _native.planar_inverse_dynamics(
        PARENT, JOINT_SEGMENT, ANGLE_MAP, model.mass, model.inertia, model.com, model.joint,
        model.gravity, q, qd, qdd, segment, force, point, moment, **_joint_paths(model, q))


def centre_of_mass(model: SagittalModel, q, qd=None, qdd=None):
    """Whole-body centre of mass, its velocity and acceleration, each (n, 2)."""
    kin = segment_kinematics(model, q, qd, qdd)
    w = model.mass / model.mass.sum()
    return (np.einsum("i,nij->nj", w, kin.com), np.einsum("i,nij->nj", w, kin.com_vel),
            np.einsum("i,nij->nj", w, kin.com_acc))
