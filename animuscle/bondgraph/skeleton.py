"""The planar 7-segment skeleton as a bond graph: one multiport inertia field (DESIGN 4.5).

**Choice: a Hamiltonian IC-field, not segments with joint constraints.** The skeleton is a
tree with nine independent coordinates q (:data:`~animuscle.skeleton.model.COORDINATES`), so
its dynamics need no constraint forces at all once written in q: a field of nine ports, one per
coordinate, each a 1-junction whose common flow is q̇_k. Segments joined by joint constraints
would put rigidly coupled inertias on shared velocities, which is differential causality (the
engine refuses it) or needs stiff joint springs that add fast modes and drift; the field
reuses the compiled kinematics and inverse-dynamics kernels instead.

With the kinetic co-energy T = ½ q̇ᵀ M(q) q̇, the potential V(q) = Σ_i m_i g y_ci and the
generalised momenta p = M(q) q̇ (the field's states, with q), the Hamiltonian
H(q, p) = ½ pᵀ M⁻¹ p + V gives Hamilton's equations

    q̇ = M(q)⁻¹ p,         ṗ = τ + ∂T/∂q|_q̇ − ∂V/∂q,

τ (9,) the generalised forces of everything bonded to the ports (muscles through their
moment arms, contact, actuators). Per coordinate k the field is three elements on the port's
1-junction ``k`` (all bonds pointing out of the junction except the source's):

* ``I:p_<k>``: state p_k (kg·m/s or kg·m²/s), law q̇_k = (M⁻¹ p)_k (the field couples the
  ports: each law reads every state);
* ``C:q_<k>``: state q_k (m or rad; dq_k/dt = q̇_k, the junction's flow), effort
  g_k(q) = ∂V/∂q_k = ID(q, 0, 0)_k (N or N·m);
* ``Se:dT_<k>``: effort ∂T/∂q_k|_q̇ (the velocity-dependent part of the field's q-port).

The efforts into the junction then sum to ṗ_k = τ_k + ∂T/∂q_k − g_k, i.e. Lagrange's
M q̈ + h(q, q̇) = τ with h = ID(q, q̇, 0) (the identity Ṁq̇ − ∂T/∂q + g = h). Power: the
sources deliver Σ_k q̇_k ∂T/∂q_k = ½ q̇ᵀṀq̇, exactly the rate at which T changes at constant p
beyond q̇ᵀṗ, so H is conserved when nothing else is bonded.

The kernels (no Python loop over frames): M(q) column by column from the inverse dynamics with
unit accelerations, M e_j = ID(q, 0, e_j) − ID(q, 0, 0); and, for the fixed joints of the
7-segment model,

    ∂T/∂q_j|_q̇ = Σ_i m_i v_ci · ∂v_ci/∂q_j,    ∂v_ci/∂q_j = s_ij z × (v_ci − v_pj)

for an angle coordinate j turning segment i (s_ij = ANGLE_MAP[i, j] = ±1) about its joint point
p_j, and 0 for the pelvis translations (v_ci, v_pj from
:func:`~animuscle.skeleton.model.segment_kinematics`; ω does not depend on q in the plane).
A model with moving joints (:class:`~animuscle.skeleton.model.MovingJoint`) is refused: the
formula assumes fixed joint points.

Causality: every I must be in integral causality, so nothing else may impose a coordinate's
velocity (a flow source, or another inertia on the same 1-junction). Use
:func:`skeleton_equations` to compile a graph holding the skeleton: it names the coordinate
when that fails, and how to prescribe a coordinate instead (a stiff spring-damper).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from ..skeleton.dynamics import inverse_dynamics
from ..skeleton.model import ANGLE_MAP, COORDINATES, JOINT_SEGMENT, SagittalModel, segment_kinematics
from .elements import C, I, One, Se, Signal
from .equations import StateEquations
from .errors import DifferentialCausalityError
from .graph import BondGraph

__all__ = ["SkeletonField", "skeleton_equations", "skeleton_graph", "skeleton_state"]

_N = len(COORDINATES)


def _perp(v):
    """z × v for (..., 2) vectors."""
    return np.stack([-v[..., 1], v[..., 0]], -1)


@dataclass(frozen=True, eq=False)
class SkeletonField:
    """The inertia field's constitutive relations for one :class:`SagittalModel`, batched over
    frames: every method takes (n, 9) arrays and returns SI arrays (see the module docstring)."""

    model: SagittalModel

    def __post_init__(self):
        if not isinstance(self.model, SagittalModel):
            raise ModelError(f"skeleton field: model must be a SagittalModel, got "
                             f"{type(self.model).__name__}")
        if self.model.moving_joints:
            raise ModelError("skeleton field: ∂T/∂q assumes fixed joint points; this model moves "
                             f"the joint of {', '.join(m.segment for m in self.model.moving_joints)}")

    def gravity(self, q) -> np.ndarray:
        """g(q) = ∂V/∂q = ID(q, 0, 0): (n, 9) N, N·m."""
        z = np.zeros_like(q)
        return inverse_dynamics(self.model, q, z, z)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q): (n, 9, 9), kg / kg·m / kg·m², from ID with unit accelerations."""
        q = np.atleast_2d(q)
        n = q.shape[0]
        qq = np.repeat(q, _N + 1, axis=0)
        acc = np.tile(np.vstack([np.zeros((1, _N)), np.eye(_N)]), (n, 1))
        tau = inverse_dynamics(self.model, qq, np.zeros_like(qq), acc).reshape(n, _N + 1, _N)
        m = tau[:, 1:] - tau[:, :1]          # row j: M e_j (M symmetric)
        return 0.5 * (m + m.transpose(0, 2, 1))

    def kinetic_gradient(self, q, qd) -> np.ndarray:
        """∂T/∂q at constant q̇: (n, 9) N, N·m (module docstring)."""
        kin = segment_kinematics(self.model, q, qd)
        mv = self.model.mass[None, :, None] * kin.com_vel            # (n, 7, 2)
        out = np.zeros(np.shape(kin.com_vel)[:1] + (_N,))
        for j in range(2, _N):  # nine coordinates: a loop over columns, each over all frames
            s = ANGLE_MAP[:, j]
            rel = kin.com_vel - kin.origin_vel[:, JOINT_SEGMENT[j], None, :]
            out[:, j] = np.einsum("i,nik,nik->n", s, mv, _perp(rel))
        return out

    def kinetic_energy(self, q, qd) -> np.ndarray:
        """T = ½ q̇ᵀ M q̇ from the segments' velocities: (n,) J."""
        kin = segment_kinematics(self.model, q, qd)
        return 0.5 * (np.einsum("i,nik,nik->n", self.model.mass, kin.com_vel, kin.com_vel)
                      + np.einsum("i,ni->n", self.model.inertia, kin.omega ** 2))

    def potential_energy(self, q) -> np.ndarray:
        """V = Σ m_i g y_ci: (n,) J (zero at y = 0)."""
        kin = segment_kinematics(self.model, q)
        return self.model.gravity * kin.com[..., 1] @ self.model.mass

    def velocities(self, q, p) -> np.ndarray:
        """q̇ = M(q)⁻¹ p: (n, 9)."""
        return np.linalg.solve(self.mass_matrix(q), np.atleast_2d(p)[..., None])[..., 0]

    def momenta(self, q, qd) -> np.ndarray:
        """p = M(q) q̇: (n, 9)."""
        return np.einsum("nij,nj->ni", self.mass_matrix(q), np.atleast_2d(qd))


def _field_signal(field: SkeletonField):
    """The Signal law evaluating the field once per evaluation: (q̇, ∂T/∂q, g), each (9, ...)."""
    def value(view, t):
        q = np.stack([np.real(view.state(f"q_{c}")) for c in COORDINATES])
        p = np.stack([np.real(view.state(f"p_{c}")) for c in COORDINATES])
        batch = q.shape[1:]
        q2, p2 = q.reshape(_N, -1).T, p.reshape(_N, -1).T
        if not (np.all(np.isfinite(q2)) and np.all(np.isfinite(p2))):
            bad = int(np.flatnonzero(~np.all(np.isfinite(np.hstack([q2, p2])), axis=0))[0])
            raise ModelError(f"skeleton state is not finite at t = {np.ravel(t)[0]:.6g} s "
                             f"({'q' if bad < _N else 'p'} of {COORDINATES[bad % _N]})")
        qd = field.velocities(q2, p2)
        out = (qd, field.kinetic_gradient(q2, qd), field.gravity(q2))
        return tuple(a.T.reshape((_N,) + batch) for a in out)
    return value


def skeleton_graph(model: SagittalModel, name: str = "skeleton") -> BondGraph:
    """The skeleton's inertia field as a bond-graph module (module docstring).

    Power ports: one per coordinate, named as :data:`COORDINATES` (``"hip_flexion_r"``...), the
    coordinate's 1-junction: bond *out of* a port to load the skeleton (the port's flow is q̇_k,
    an effort e on that bond acts on the skeleton as the generalised force −e), *into* it to drive
    it (+e). States (relative names): ``q_<k>`` (C) and ``p_<k>`` (I).
    """
    field = SkeletonField(model)
    g = BondGraph(name)
    g.add(Signal("field", _field_signal(field)))
    for k, c in enumerate(COORDINATES):
        g.add(One(c),
              I(f"p_{c}", law=lambda p, view, t, k=k: view.signal("field")[0][k]),
              C(f"q_{c}", law=lambda q, view, t, k=k: view.signal("field")[2][k]),
              Se(f"dT_{c}", lambda view, t, k=k: view.signal("field")[1][k]))
        g.connect(c, f"p_{c}")
        g.connect(c, f"q_{c}")
        g.connect(f"dT_{c}", c)
        g.expose(c, c)
    g.field = field  # the constitutive relations, for state construction and energy checks
    return g


def skeleton_state(equations: StateEquations, model: SagittalModel, q, qd,
                   prefix: str = "skeleton", x=None) -> np.ndarray:
    """The state vector (n_states,) with the skeleton's states set to q, p = M(q) q̇ (others from
    ``x``, default zeros). ``prefix``: the skeleton module's instance name ("" at the top)."""
    q = np.asarray(q, dtype=float).reshape(_N)
    qd = np.asarray(qd, dtype=float).reshape(_N)
    p = SkeletonField(model).momenta(q[None], qd[None])[0]
    x = np.zeros(equations.n_states) if x is None else np.array(x, dtype=float)
    pre = f"{prefix}." if prefix else ""
    for k, c in enumerate(COORDINATES):
        x[equations.state_index(f"{pre}q_{c}")] = q[k]
        x[equations.state_index(f"{pre}p_{c}")] = p[k]
    return x


def skeleton_equations(graph: BondGraph, outputs=None) -> StateEquations:
    """:class:`StateEquations` of a graph holding the skeleton module, with a causality failure
    on the field explained: which coordinate's velocity something else imposes, and the remedy."""
    try:
        return StateEquations(graph, outputs)
    except DifferentialCausalityError as exc:
        text = str(exc)
        hit = sorted(set(re.findall(r"I:(?:\S+\.)?p_(\w+) on", text)))
        what = (f"coordinate(s) {', '.join(hit)}" if hit else "a coordinate")
        raise DifferentialCausalityError(
            f"the skeleton's inertia field needs integral causality on every coordinate, but the "
            f"velocity of {what} is imposed by another element (a flow source, or a second inertia "
            "on its port). Prescribe a coordinate through a stiff spring and damper (C and R on a "
            f"1-junction with a flow source) instead of imposing its velocity. Engine: {text}") from exc
