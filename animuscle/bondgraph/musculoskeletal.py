"""The musculoskeletal bond graph (seed 000, Fig. 4; DESIGN 4.5): the skeleton's inertia field
(:mod:`animuscle.bondgraph.skeleton`) with one Hill module per muscle of a
:class:`~animuscle.muscles.MuscleSet`, each bonded to every coordinate it crosses through a
modulated transformer of its moment arm.

**Attachment.** Muscle m, crossing coordinates j (``crossed_coordinates``: a biarticular muscle
two), gets one ``MTF:<muscle>@<coordinate>`` per j between the skeleton's port j and the
muscle's ``end`` (its tendon 0-junction), with modulus ∂L_m/∂q_j = −r_mj (m/rad;
:func:`~animuscle.bondgraph.library.hill.attach_muscle`'s convention). The 0-junction sums the
transformers' flows, so the unit lengthens at L̇_m = Σ_j ∂L_m/∂q_j q̇_j, and its tension F_m acts on
coordinate j as the generalised force r_mj F_m (N·m), the sign of
:func:`~animuscle.muscles.path_geometry`. The moment arms come from one ``Signal:paths`` per
evaluation (:func:`~animuscle.muscles.path_geometry` at the skeleton's q, all muscles at once).

**The Hill module** (:func:`set_muscle`) is the second canonical form of
:mod:`animuscle.bondgraph.library.hill` (tendon in series outside the fibre and its parallel
elastic element) with the force law of :func:`animuscle.muscles.muscle_force`, so that the graph
and the static optimisation speak of the same muscle: the set's curve family (Millard 2012),
F_max, l_opt, l_TS, v_max, and its constant-width pennation, h = l_opt sin α_opt. States:
``PE`` = x, the fibre's length along the tendon (m; fibre length l_M = √(x² + h²),
cos α = x / l_M) and ``SE`` = l_T, the tendon length (m); so L = x + l_T. Efforts along the
tendon (N):

* ``Se:CE``      a F_max f_L(l_M/l_opt) cos α,
* ``C:PE``       F_max f_PE(l_M/l_opt) cos α (the gradient of ∫F_max f_PE dl_M: conservative),
* ``R:damper``   F_max cos α [a f_L (f_V(ṽ) − 1) + β ṽ], ṽ = ẋ cos α / (v_max l_opt),
* ``C:SE``       F_max f_T(l_T / l_TS),

so the tension is F = F_max cos α (a f_L f_V + f_PE + β ṽ) = F_max f_T: muscle_force's compliant
tendon plus the fibre damping β (Millard et al. 2013's 0.1, which keeps the damper invertible at
zero activation; the damper takes conductance causality, its flow from inverting its law).
Activation a ∈ [0, 1] is the module's signal input ``activation``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError
from ..muscles import MuscleSet, crossed_coordinates, path_geometry, sagittal_body_kinematics
from ..muscles.force import muscle_set_curves
from ..skeleton.model import COORDINATES, SagittalModel
from .elements import C, R, Se, Signal
from .graph import BondGraph
from .library.hill import HillForm, _assemble, attach_muscle
from .skeleton import skeleton_graph

__all__ = ["FIBRE_DAMPING", "muscle_state", "musculoskeletal_graph", "set_muscle"]

#: β, fibre damping in F_max per v_max l_opt (Millard, Uchida, Seth & Delp 2013).
FIBRE_DAMPING = 0.1


def set_muscle(muscles: MuscleSet, m: int, *, fibre_damping: float = FIBRE_DAMPING) -> BondGraph:
    """Muscle ``m`` of ``muscles`` as a Hill module (module docstring); port ``end``."""
    curves = muscle_set_curves(muscles)[m]
    f0 = float(muscles.f_max[m])
    lopt = float(muscles.optimal_fibre_length[m])
    lts = float(muscles.tendon_slack_length[m])
    vmax = float(muscles.v_max[m]) * lopt
    height = lopt * np.sin(float(muscles.pennation_at_optimum[m]))
    beta = float(fibre_damping)

    def fibre(view):
        x = view.state("PE")
        lm = np.sqrt(x * x + height * height)
        return lm / lopt, x / lm

    def ce(view, t):
        ln, cos_a = fibre(view)
        return view.input("activation") * f0 * curves.active_force_length(ln) * cos_a

    def damper(v, view, t):
        ln, cos_a = fibre(view)
        vn = v * cos_a / vmax
        a_fl = view.input("activation") * curves.active_force_length(ln)
        return f0 * cos_a * (a_fl * (curves.force_velocity(vn) - 1.0) + beta * vn)

    def pe(x, view, t):
        ln, cos_a = fibre(view)
        return f0 * curves.passive_force_length(ln) * cos_a

    def se(lt, view, t):
        return f0 * curves.tendon_force_length(lt / lts)

    return _assemble(muscles.names[m], HillForm.SERIES_OUTSIDE, Se("CE", ce), R("damper", law=damper),
                     C("PE", law=pe), C("SE", law=se), None, "activation", "activation a in [0, 1]")


def _paths_signal(model: SagittalModel, muscles: MuscleSet, skeleton: str):
    """Signal law: the moment arms r (n_muscles, 9, ...) at the skeleton's q."""
    names = [f"{skeleton}.q_{c}" for c in COORDINATES]

    def value(view, t):
        q = np.stack([np.real(view.state(n)) for n in names])
        batch = q.shape[1:]
        geo = path_geometry(muscles, sagittal_body_kinematics(model, q.reshape(len(names), -1).T))
        return geo.moment_arm.transpose(1, 2, 0).reshape((muscles.n_muscles, len(names)) + batch)
    return value


def musculoskeletal_graph(model: SagittalModel, muscles: MuscleSet, *, name: str = "body",
                          fibre_damping: float = FIBRE_DAMPING) -> BondGraph:
    """The skeleton (module ``skeleton``) with every muscle of ``muscles`` (modules named as the
    muscles) attached through ``MTF:<muscle>@<coordinate>``; the muscles' ``activation`` inputs are
    left free (inputs of the state equations, in the set's order) unless a parent binds them."""
    if not isinstance(muscles, MuscleSet) or muscles.n_muscles == 0:
        raise ModelError("musculoskeletal graph: give a MuscleSet with at least one muscle")
    g = BondGraph(name)
    g.add_module("skeleton", skeleton_graph(model))
    g.add(Signal("paths", _paths_signal(model, muscles, "skeleton")))
    crossed = crossed_coordinates(muscles, sagittal_body_kinematics(model, np.zeros((1, len(COORDINATES)))))
    for m, (muscle, coords) in enumerate(zip(muscles.names, crossed, strict=True)):
        if not coords:
            raise ModelError(f"musculoskeletal graph: muscle {muscle!r} crosses no coordinate")
        g.add_module(muscle, set_muscle(muscles, m, fibre_damping=fibre_damping))
        for c in coords:
            j = COORDINATES.index(c)
            attach_muscle(g, muscle, f"skeleton.{c}",
                          lambda view, t, m=m, j=j: -view.signal("paths")[m, j],
                          name=f"{muscle}@{c}")
    g.muscles = muscles
    g.crossed = crossed
    return g


def muscle_state(equations, muscles: MuscleSet, fibre_along_tendon, tendon_length, prefix: str = "",
                 x=None) -> np.ndarray:
    """The state vector with each muscle's ``PE`` (x, m) and ``SE`` (l_T, m) set; ``prefix``: the
    instance name of the graph holding the muscle modules ("" at the top)."""
    x = np.zeros(equations.n_states) if x is None else np.array(x, dtype=float)
    pre = f"{prefix}." if prefix else ""
    for m, muscle in enumerate(muscles.names):
        x[equations.state_index(f"{pre}{muscle}.PE")] = fibre_along_tendon[m]
        x[equations.state_index(f"{pre}{muscle}.SE")] = tendon_length[m]
    return x
