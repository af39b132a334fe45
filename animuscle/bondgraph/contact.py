"""Foot-floor contact as bond-graph elements: a spring and a damper that act only below the floor,
and regularised Coulomb friction (seed 000: "springs that only work when each foot rests on the
floor"; DESIGN 4.2, 4.5).

**One contact point** (:func:`contact_point`, a module with power ports ``normal`` and
``tangential``, 0-junctions whose flows are the point's upward and forward velocities v_y, v_x in
m/s, bonds pointing *into* the ports from the body):

* ``C:spring``, state y (m, the point's height above the floor, dy/dt = v_y), effort
  e_C = k min(y, 0): with δ = max(−y, 0) the penetration, the spring pushes up with k δ and stores
  ½ k δ²; nothing above the floor (no adhesion);
* ``R:damper``, e_R = k δ min(c v_y, 1): Hunt & Crossley's (1975, J Appl Mech 42:440) damping,
  proportional to the penetration so that the force starts from zero at touch-down, clipped so
  that the total upward force N = −(e_C + e_R) = k δ (1 − min(c v_y, 1)) never pulls (N ≥ 0);
  e_R v_y ≥ 0, so it only dissipates;
* ``R:friction`` on the tangential port, e_F = μ N tanh(v_x / v_s): Coulomb friction regularised
  by a tanh (|e_F| < μ N everywhere, the force opposing sliding), v_s the sliding velocity at which
  it reaches 76 % of μ N.

The body feels the forces −e on the ports' bonds: N up and −e_F along x (against the sliding).

Parameters (:class:`ContactParameters`; our choices, not fitted, stated here): k = 1e5 N/m per
point (a heel-pad order of stiffness: a 75 kg subject standing on two points sinks
mg/2k ≈ 3.7 mm), c = 1 s/m (the damping force equals the spring force at a compression speed of
1 m/s, about a heel's landing speed in walking), μ = 0.8 (rubber
soles on a dry floor: dynamic friction coefficients of 0.5-1 are typical in slip research),
v_s = 0.05 m/s.

**The feet** (:func:`attach_feet`): heel and toe (metatarsal head) of each foot
(``SagittalModel.heel``/``toe``, foot frame) bonded to the skeleton's coordinate ports through
MTFs of the point's Jacobian, ∂x_c/∂q_k = v_k + ω_k × x_c (the coordinates' twists of
:func:`~animuscle.muscles.sagittal_body_kinematics`), for each coordinate that moves the foot.
Points: ``heel_r``, ``toe_r``, ``heel_l``, ``toe_l``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ModelError
from ..muscles import sagittal_body_kinematics
from ..skeleton.model import COORDINATES, SagittalModel
from .elements import MTF, C, One, R, Signal, Zero
from .graph import BondGraph

__all__ = ["CONTACT_POINTS", "ContactParameters", "attach_feet", "contact_force", "contact_point",
           "contact_state"]

CONTACT_POINTS = ("heel_r", "toe_r", "heel_l", "toe_l")
_FOOT_BODY = {"r": 4, "l": 7}          # index in sagittal_body_kinematics' bodies (ground first)


@dataclass(frozen=True)
class ContactParameters:
    """k (N/m), c (s/m, Hunt–Crossley), μ, v_s (m/s), the floor height (m); module docstring."""

    stiffness: float = 1e5
    damping: float = 1.0
    friction: float = 0.8
    sliding_velocity: float = 0.05
    floor: float = 0.0

    def __post_init__(self):
        for name in ("stiffness", "sliding_velocity"):
            if not getattr(self, name) > 0:
                raise ModelError(f"ContactParameters.{name} must be positive, got {getattr(self, name)}")
        for name in ("damping", "friction"):
            if not getattr(self, name) >= 0:
                raise ModelError(f"ContactParameters.{name} must be >= 0, got {getattr(self, name)}")


def _penetration(view, floor):
    return np.maximum(floor - view.state("spring"), 0.0)


def contact_point(params: ContactParameters = ContactParameters(), name: str = "contact") -> BondGraph:
    """One contact point (module docstring): ports ``normal``, ``tangential``; state ``spring``."""
    k, c, mu, vs, floor = (params.stiffness, params.damping, params.friction, params.sliding_velocity,
                           params.floor)
    g = BondGraph(name)

    def damper(v, view, t):
        depth = _penetration(view, floor)
        return k * depth * np.minimum(c * v, 1.0)

    def friction(v, view, t):
        normal = -(view.effort("spring") + view.effort("damper"))
        return mu * normal * np.tanh(v / vs)

    g.add(Zero("normal"), One("normal_motion"), Zero("tangential"),
          C("spring", law=lambda y, view, t: -k * np.maximum(floor - y, 0.0),
            energy=lambda y: 0.5 * k * np.maximum(floor - y, 0.0) ** 2),
          R("damper", law=damper, inverse=None), R("friction", law=friction))
    g.connect("normal", "normal_motion")
    g.connect("normal_motion", "spring")
    g.connect("normal_motion", "damper")
    g.connect("tangential", "friction")
    g.expose("normal", "normal")
    g.expose("tangential", "tangential")
    return g


def _points_signal(model: SagittalModel, skeleton: str):
    """Signal law: (positions (4, 2, ...), Jacobians (4, 2, 9, ...)) of the contact points."""
    names = [f"{skeleton}.q_{c}" for c in COORDINATES]
    local = np.stack([model.heel[0], model.toe[0], model.heel[1], model.toe[1]])
    bodies = [_FOOT_BODY["r"]] * 2 + [_FOOT_BODY["l"]] * 2

    def value(view, t):
        q = np.stack([np.real(view.state(n)) for n in names])
        batch = q.shape[1:]
        kin = sagittal_body_kinematics(model, q.reshape(len(names), -1).T)
        rot = kin.rotation[:, bodies, :2, :2]                        # (n, 4, 2, 2)
        x = kin.origin[:, bodies, :2] + np.einsum("npij,pj->npi", rot, local)
        w = kin.twist_angular[:, :, 2]                               # (n, 9)
        jac = kin.twist_linear[:, None, :, :2] + w[:, None, :, None] * np.stack(
            [-x[..., 1], x[..., 0]], -1)[:, :, None, :]              # (n, 4, 9, 2): v_k + ω_k × x
        jac = jac * kin.moves[bodies][None, :, :, None]
        return (x.transpose(1, 2, 0).reshape((4, 2) + batch),
                jac.transpose(1, 3, 2, 0).reshape((4, 2, len(names)) + batch))
    return value


def attach_feet(graph: BondGraph, model: SagittalModel, params: ContactParameters = ContactParameters(),
                skeleton: str = "skeleton", floors=None) -> None:
    """Add the four contact points (modules named as :data:`CONTACT_POINTS`) and their Jacobian MTFs
    ``MTF:<point>_<x|y>@<coordinate>`` to ``graph``, which holds the skeleton module ``skeleton``.
    ``floors`` (4,) m: each point's own floor height (e.g. where a marker-built model's heel and toe
    points sit when the foot is flat), in place of ``params.floor``."""
    graph.add(Signal("contact_points", _points_signal(model, skeleton)))
    moves = sagittal_body_kinematics(model, np.zeros((1, len(COORDINATES)))).moves
    floors = np.full(len(CONTACT_POINTS), params.floor) if floors is None else np.asarray(floors, float)
    if floors.shape != (len(CONTACT_POINTS),) or not np.all(np.isfinite(floors)):
        raise ModelError(f"attach_feet: floors must be 4 finite heights {CONTACT_POINTS}, got {floors}")
    for p, point in enumerate(CONTACT_POINTS):
        graph.add_module(point, contact_point(replace(params, floor=float(floors[p])), point))
        body = _FOOT_BODY[point[-1]]
        for d, port in ((0, "tangential"), (1, "normal")):
            for j, c in enumerate(COORDINATES):
                if not moves[body, j]:
                    continue
                arm = MTF(f"{point}_{'xy'[d]}@{c}",
                          lambda view, t, p=p, d=d, j=j: view.signal("contact_points")[1][p, d, j])
                graph.add(arm)
                graph.connect(f"{skeleton}.{c}", arm)
                graph.connect(arm, f"{point}.{port}")


def contact_state(equations, model: SagittalModel, q, prefix: str = "", x=None) -> np.ndarray:
    """The state vector with each contact spring's height set to its point's height at q (9,)."""
    x = np.zeros(equations.n_states) if x is None else np.array(x, dtype=float)
    kin = sagittal_body_kinematics(model, np.asarray(q, dtype=float).reshape(1, len(COORDINATES)))
    local = np.stack([model.heel[0], model.toe[0], model.heel[1], model.toe[1]])
    bodies = [_FOOT_BODY["r"]] * 2 + [_FOOT_BODY["l"]] * 2
    heights = kin.origin[0, bodies, 1] + np.einsum("pj,pj->p", kin.rotation[0, bodies, 1, :2], local)
    pre = f"{prefix}." if prefix else ""
    for point, y in zip(CONTACT_POINTS, heights, strict=True):
        x[equations.state_index(f"{pre}{point}.spring")] = y
    return x


def contact_force(view, point: str):
    """The floor's force on a contact point (2, ...) N: (friction along x, normal up), read through
    a view of the scope holding the point module."""
    normal = -(view.effort(f"{point}.spring") + view.effort(f"{point}.damper"))
    return np.stack(np.broadcast_arrays(-view.effort(f"{point}.friction"), normal))
