"""Mass → inertia: the gastrocnemius heads' mass moving with the deforming solids in inverse
dynamics, instead of lumped rigidly in the segment tables (issue 14, DESIGN 4.7).

The body-segment tables count the calf's muscles in the shank (and the part above the knee in
the thigh), rigid with the segment. Here each head's mass is the quadrature of its solid,
point masses m_q = ρ det J_rest,q w_q at the nodes of the exact volume quadrature
(:func:`animuscle.spline_solid.lattices.volume_grid`) of the rest lattice, carried by the
material: at frame t the node sits at x_q(t) of the deformed lattice. Each node loads the
segment it lies in at rest (the thigh if above the knee joint at q = 0, else the shank) with
the force a mass exerts on what carries it, m_q (g − a_q) (g = (0, −g) m/s²), at x_q.

The correction to the generalised forces (n, 9), :func:`head_inertia_correction`, is what the
moving mass adds minus what the same mass, frozen in its rest place on the segment (the
tables' assumption), adds:

    Δτ = τ(external = moving nodes) − τ(external = frozen nodes)

(inverse dynamics is affine in its external loads, so the model's own terms cancel). The
frozen nodes move with their segment (exact rigid-body accelerations from q, q̇, q̈, as
:func:`animuscle.skeleton.model.points_on_segment`); the moving nodes' accelerations are the chain
rule through the deformation, a = (∂x/∂q) q̈ + ∂²x/∂q² [q̇, q̇], by central differences along q̈ and q̇ in q
(step ``eps`` on the unit direction; error O(eps²)), so that a solid riding rigidly on its
segment gives Δτ = 0 to the step's error whatever the frame rate. Δτ[:, :2] (N) is the change
of the total external force the ground must supply, Σ_q m_q (a_q − a_q,frozen), and Δτ[:, 2]
(N·m) that of its moment about the mid-hip point: the top-down GRF prediction takes it through
:func:`animuscle.skeleton.contact.predict_ground_reactions` (``tau_correction``).
The deformation is the kinematic one (:func:`deform_gastrocnemius` without force).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..bspline import tensor_grid
from ..skeleton.dynamics import Wrench, inverse_dynamics
from ..skeleton.model import SEGMENTS, SagittalModel, segment_kinematics
from ..spline_solid.gastrocnemius.anatomy import FOOT, THIGH
from ..spline_solid.gastrocnemius.deformation import Gastrocnemius, deform_gastrocnemius, rest_control_points
from ..spline_solid.lattices import blocks, det_columns, volume_grid

__all__ = ["HeadMassPoints", "frozen_points", "grf_with_head_inertia", "head_inertia_correction",
           "head_mass_points", "head_point_loads", "moving_points"]


@dataclasses.dataclass(frozen=True)
class HeadMassPoints:
    """The heads' mass as point masses (P nodes over the four heads).

    mass : (P,) kg; head : (P,) int (HEADS order); segment : (P,) int, the segment (SEGMENTS
    index) each node lies in at rest; local : (P, 2) m, its rest place in that segment's frame;
    nodes : the (u, v, w) parameter grids of the volume quadrature.
    """

    mass: np.ndarray
    head: np.ndarray
    segment: np.ndarray
    local: np.ndarray
    nodes: tuple


def _positions(g: Gastrocnemius, control_points, nodes) -> np.ndarray:
    """(n, P, 2) world (x, y) of the quadrature nodes of every head's lattice (n, 4, ...)."""
    cp = np.asarray(control_points)
    n = cp.shape[0]
    out = np.empty((n, len(g.names)) + tuple(len(a) for a in nodes) + (2,))
    for blk in blocks(n):
        out[blk] = tensor_grid(g.knots, g.degree, cp[blk][..., :2], nodes, [(0, 0, 0)])[0]
    return out.reshape(n, -1, 2)


def head_mass_points(g: Gastrocnemius, model: SagittalModel) -> HeadMassPoints:
    """The heads' point masses at rest (module docstring); Σ m_q = ρ V_rest per head."""
    nodes, weight = volume_grid(g.knots, g.degree)
    rest = rest_control_points(g, model)
    _, ju, jv, jw = tensor_grid(g.knots, g.degree, rest, nodes, [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)])
    mass = (g.density * np.abs(det_columns(ju, jv, jw)) * weight).reshape(-1)
    head = np.repeat(np.arange(len(g.names)), weight.size)
    x = _positions(g, rest[None], nodes)[0]
    sk = segment_kinematics(model, np.zeros(9))
    thigh, shank = THIGH[head], FOOT[head] - 1
    knee_y = sk.origin[0, shank, 1]
    segment = np.where(x[:, 1] > knee_y, thigh, shank)
    local = x - sk.origin[0, segment]  # at q = 0 every segment frame is the world's, turned by 0
    return HeadMassPoints(mass, head, segment, local, tuple(nodes))


def head_point_loads(points: HeadMassPoints, position, acceleration, gravity: float) -> dict:
    """{segment name: Wrench} of point masses at ``position`` (n, P, 2) m with ``acceleration``
    (n, P, 2) m/s²: force Σ m_q (g − a_q) on each node's segment, applied at the mid-hip origin
    of coordinates with the moment Σ x_q × m_q (g − a_q) about it."""
    g_vec = np.array([0.0, -gravity])
    f = points.mass[None, :, None] * (g_vec - np.asarray(acceleration))
    x = np.asarray(position)
    moment = x[..., 0] * f[..., 1] - x[..., 1] * f[..., 0]
    out = {}
    for seg in np.unique(points.segment):
        sel = points.segment == seg
        force = f[:, sel].sum(1)
        out[SEGMENTS[seg]] = Wrench(force, np.zeros_like(force), moment[:, sel].sum(1))
    return out


def frozen_points(points: HeadMassPoints, model: SagittalModel, q, qd, qdd) -> tuple:
    """(x, a) (n, P, 2): the nodes frozen in their rest places on their segments (the tables'
    assumption), exact rigid-body positions and accelerations."""
    kin = segment_kinematics(model, q, qd, qdd)
    seg = points.segment
    rot = kin.rotation[:, seg]  # (n, P, 2, 2)
    r = np.einsum("npij,pj->npi", rot, points.local)
    perp = np.stack([-r[..., 1], r[..., 0]], -1)  # z × r
    x = kin.origin[:, seg] + r
    a = kin.origin_acc[:, seg] + kin.alpha[:, seg, None] * perp - (kin.omega[:, seg] ** 2)[..., None] * r
    return x, a


def moving_points(g: Gastrocnemius, model: SagittalModel, points: HeadMassPoints, q, qd, qdd,
                  eps: float = 1e-4) -> tuple:
    """(x, a) (n, P, 2): the nodes carried by the deforming solids; a by the chain rule,
    (∂x/∂q) q̈ + ∂²x/∂q² [q̇, q̇], central differences along unit q̈ and q̇ (module docstring)."""
    q, qd, qdd = (np.asarray(v, dtype=np.float64) for v in (q, qd, qdd))

    def x_at(qq):
        return _positions(g, deform_gastrocnemius(g, model, qq).control_points, points.nodes)

    x0 = x_at(q)
    acc = np.zeros_like(x0)
    for direction, second in ((qdd, False), (qd, True)):
        size = np.linalg.norm(direction, axis=1)
        unit = direction / np.where(size > 0, size, 1.0)[:, None]
        xp, xm = x_at(q + eps * unit), x_at(q - eps * unit)
        if second:
            acc += (xp - 2 * x0 + xm) / eps ** 2 * (size ** 2)[:, None, None]
        else:
            acc += (xp - xm) / (2 * eps) * size[:, None, None]
    return x0, acc


def head_inertia_correction(g: Gastrocnemius, model: SagittalModel, q, qd, qdd, *,
                            points: HeadMassPoints | None = None, eps: float = 1e-4) -> np.ndarray:
    """Δτ (n, 9): generalised forces of the heads' mass moving with the deforming solids minus
    those of the same mass frozen on the segments (module docstring). q, qd, qdd : (n, 9)."""
    points = head_mass_points(g, model) if points is None else points
    x, a = moving_points(g, model, points, q, qd, qdd, eps)
    xf, af = frozen_points(points, model, q, qd, qdd)
    moving = inverse_dynamics(model, q, qd, qdd, head_point_loads(points, x, a, model.gravity))
    frozen = inverse_dynamics(model, q, qd, qdd, head_point_loads(points, xf, af, model.gravity))
    return moving - frozen


def grf_with_head_inertia(analysis, *, gastrocnemius: Gastrocnemius | None = None, rule: str = "smooth"):
    """A :class:`~animuscle.analysis.TrialAnalysis` whose top-down inverse dynamics and
    predicted ground reactions include the heads' moving mass (Δτ of
    :func:`head_inertia_correction` on its kinematics; the default pipeline is unchanged and
    this is an option). gastrocnemius : default built from the analysis' model; rule : the
    sharing rule the analysis used. Returns (analysis', Δτ)."""
    from ..analysis import _loads
    from ..skeleton.contact import predict_ground_reactions
    from ..spline_solid.gastrocnemius.deformation import build_gastrocnemius

    a = analysis
    g = build_gastrocnemius(a.model) if gastrocnemius is None else gastrocnemius
    kin = a.kin
    dtau = head_inertia_correction(g, a.model, kin.q, kin.qd, kin.qdd)
    predicted = predict_ground_reactions(a.model, kin.q, kin.qd, kin.qdd, a.phases, rule,
                                         hat_com=kin.points.hat_com, rate=kin.rate,
                                         tau_correction=dtau)
    top_down = inverse_dynamics(a.model, kin.q, kin.qd, kin.qdd,
                                _loads(predicted.force, predicted.foot_cop)) + dtau
    return dataclasses.replace(a, predicted=predicted, top_down=top_down), dtau
