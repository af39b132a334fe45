"""Hill-type muscle force from musculotendon length and velocity, batched over frames.

For each muscle m and frame k (DESIGN §4.4; the curves are those of
:mod:`animuscle.bondgraph.library.hill`, one implementation for the project):

    F = (a · F_max · f_L(l̃) · f_V(ṽ) + F_max · f_PE(l̃)) · cos α      (N, along the tendon)

with the normalised fibre length l̃ = l_M / l_opt and the normalised fibre lengthening
velocity ṽ = v_M / (v_max · l_opt) (v_max in optimal fibre lengths per second, as in
OpenSim; shortening is negative). The pennation follows the constant-thickness rule
(OpenSim's MuscleFixedWidthPennationModel): the fibres keep the height h = l_opt sin α_opt,
so sin α = h / l_M, and the fibre's projection on the tendon is l_M cos α = √(l_M² − h²).
The fibre length is never shorter than l_min = max(h / sin α_max, l̃_min l_opt) with
α_max = acos 0.1 (the largest pennation of OpenSim's Millard2012EquilibriumMuscle) and
l̃_min the curve family's ``minimum_normalised_fibre_length`` (Millard: the start of the
active force-length curve); where it is held there it does not move (v_M = 0, f_V = 1)
and, as in OpenSim, produces no active force (F_a = 0).

``opensim_pennation=True`` reproduces OpenSim 4.6's
``Millard2012EquilibriumMuscle::calcActiveFiberForceAlongTendon``, which static
optimisation calls: it evaluates the pennation at the *normalised* fibre length
(sin α' = h / l̃, with h in metres), so its cos α' is close to 1 for every muscle; F_a then
uses cos α' in place of cos α. Only F_a changes; use it to compare with OpenSim's Static
Optimization, not as physics.

Tendon models:

* ``"rigid"`` (OpenSim's static-optimisation assumption): the tendon stays at its slack
  length l_TS, so l_M cos α = l_MT − l_TS, l_M = √(h² + (l_MT − l_TS)²), and
  v_M = v_MT cos α (the time derivative of l_M² = h² + (l_MT − l_TS)²).
* ``"compliant"``: the fibre length solves the equilibrium of the tendon and the fibre
  along it, F_max f_T((l_MT − l_M cos α)/l_TS) = F per frame (vectorised regula falsi,
  Illinois variant, inside the bracket [shortest fibre, rigid-tendon fibre], where the
  tendon is respectively stretched most and slack). The fibre velocity is the rigid-tendon
  estimate v_M = v_MT cos α: the tendon's share of the velocity is neglected (a
  quasi-static equilibrium; OpenSim shares it by the two stiffnesses when it initialises
  a muscle).

The quantities static optimisation needs are the active force per unit activation
F_a = F_max f_L f_V cos α and the passive force F_p = F_max f_PE cos α, both (n_frames,
n_muscles) in N; the force with activation a is then a F_a + F_p (rigid tendon). OpenSim's
Static Optimization uses F_a (``calcInextensibleTendonActiveFiberForce``) and leaves F_p
out of its moment balance.

:func:`muscle_set_curves` builds each muscle's curve family from a :class:`MuscleSet`'s
``curve_parameters`` and :func:`muscle_set_force` applies :func:`muscle_force` with a set's
parameters to its path geometry.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..bondgraph.library import hill
from ..errors import ModelError

__all__ = ["MAX_PENNATION", "MuscleForces", "muscle_force", "muscle_set_curves", "muscle_set_force"]

MAX_PENNATION = float(np.arccos(0.1))   # rad, OpenSim Millard2012EquilibriumMuscle's default

_EQUILIBRIUM_ITERATIONS = 200


@dataclass(frozen=True)
class MuscleForces:
    """Fibre state and forces, every array (n_frames, n_muscles).

    ``fibre_length`` l_M (m), ``fibre_velocity`` v_M (m/s, lengthening +),
    ``normalised_fibre_length`` l̃, ``normalised_fibre_velocity`` ṽ, ``pennation`` α (rad),
    ``tendon_length`` l_T (m), the multipliers ``active_force_length`` f_L,
    ``force_velocity`` f_V, ``passive_force_length`` f_PE (F_max units),
    ``active_force_per_activation`` F_a = F_max f_L f_V cos α (N), ``passive_force``
    F_p = F_max f_PE cos α (N), ``force`` = a F_a + F_p (N, along the tendon),
    ``equilibrium_error`` the compliant tendon's |F_T − F| left (N; zeros for a rigid one).
    """

    fibre_length: np.ndarray
    fibre_velocity: np.ndarray
    normalised_fibre_length: np.ndarray
    normalised_fibre_velocity: np.ndarray
    pennation: np.ndarray
    tendon_length: np.ndarray
    active_force_length: np.ndarray
    force_velocity: np.ndarray
    passive_force_length: np.ndarray
    active_force_per_activation: np.ndarray
    passive_force: np.ndarray
    force: np.ndarray
    equilibrium_error: np.ndarray


def _per_muscle(name: str, value, n_muscles: int, positive: bool) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n_muscles,)).copy() \
        if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.shape != (n_muscles,):
        raise ModelError(f"muscle_force: {name} has shape {arr.shape}, expected ({n_muscles},)")
    bad = ~np.isfinite(arr) | ((arr <= 0) if positive else (arr < 0))
    if bad.any():
        m = int(np.flatnonzero(bad)[0])
        raise ModelError(f"muscle_force: {name} of muscle {m} is {arr[m]}, expected a "
                         f"{'positive' if positive else 'non-negative'} finite number")
    return arr


def _grouped(curves, n_muscles: int):
    """(family, muscle indices) pairs: muscles sharing one curve family are evaluated together."""
    if not isinstance(curves, Sequence):
        return [(curves, np.arange(n_muscles))]
    if len(curves) != n_muscles:
        raise ModelError(f"muscle_force: {len(curves)} curve families for {n_muscles} muscles")
    groups: dict[int, tuple[object, list[int]]] = {}
    for m, fam in enumerate(curves):
        groups.setdefault(id(fam), (fam, []))[1].append(m)
    return [(fam, np.array(idx)) for fam, idx in groups.values()]


def _families(groups, n_muscles: int) -> list:
    fams: list = [None] * n_muscles
    for fam, idx in groups:
        for m in idx:
            fams[m] = fam
    return fams


def _apply(groups, method: str, x: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    for fam, idx in groups:
        out[..., idx] = getattr(fam, method)(x[..., idx])
    return out


def muscle_force(musculotendon_length, musculotendon_velocity, *, max_isometric_force,
                 optimal_fibre_length, tendon_slack_length, pennation_at_optimal=0.0,
                 max_contraction_velocity=10.0, curves, activation=None,
                 tendon: str = "rigid", opensim_pennation: bool = False) -> MuscleForces:
    """Fibre state and force of every muscle in every frame (equations: module docstring).

    ``musculotendon_length`` l_MT (m) and ``musculotendon_velocity`` v_MT (m/s, lengthening
    +): (n_frames, n_muscles). Per muscle (n_muscles,) or one number for all:
    ``max_isometric_force`` F_max (N), ``optimal_fibre_length`` l_opt (m),
    ``tendon_slack_length`` l_TS (m), ``pennation_at_optimal`` α_opt (rad, in [0, π/2)),
    ``max_contraction_velocity`` v_max (l_opt/s). ``curves``: a curve family
    (:class:`~animuscle.bondgraph.library.hill.HillCurves`,
    :class:`~animuscle.bondgraph.library.hill.MillardCurves`) or one per muscle.
    ``activation`` a in [0, 1], (n_frames, n_muscles) or a number; None means 0 (the
    rigid tendon's F_a and F_p do not depend on it; a compliant tendon's do).
    ``tendon``: ``"rigid"`` or ``"compliant"``. ``opensim_pennation``: F_a as OpenSim 4.6's
    static optimisation computes it (module docstring).
    """
    lmt = np.asarray(musculotendon_length, dtype=float)
    vmt = np.asarray(musculotendon_velocity, dtype=float)
    if lmt.ndim != 2 or vmt.shape != lmt.shape:
        raise ModelError(f"muscle_force: musculotendon length {lmt.shape} and velocity "
                         f"{vmt.shape} must both be (n_frames, n_muscles)")
    for name, arr in (("musculotendon_length", lmt), ("musculotendon_velocity", vmt)):
        bad = ~np.isfinite(arr)
        if bad.any():
            k, m = np.argwhere(bad)[0]
            raise ModelError(f"muscle_force: {name} is not finite at frame {k}, muscle {m}")
    if tendon not in ("rigid", "compliant"):
        raise ModelError(f"muscle_force: tendon must be 'rigid' or 'compliant', got {tendon!r}")
    n_muscles = lmt.shape[1]
    fmax = _per_muscle("max_isometric_force", max_isometric_force, n_muscles, True)
    lopt = _per_muscle("optimal_fibre_length", optimal_fibre_length, n_muscles, True)
    lts = _per_muscle("tendon_slack_length", tendon_slack_length, n_muscles, True)
    alpha0 = _per_muscle("pennation_at_optimal", pennation_at_optimal, n_muscles, False)
    vmax = _per_muscle("max_contraction_velocity", max_contraction_velocity, n_muscles, True)
    if (alpha0 >= 0.5 * np.pi).any():
        m = int(np.flatnonzero(alpha0 >= 0.5 * np.pi)[0])
        raise ModelError(f"muscle_force: pennation_at_optimal of muscle {m} is {alpha0[m]} rad, "
                         "expected less than pi/2")
    a = np.zeros_like(lmt) if activation is None else np.broadcast_to(
        np.asarray(activation, dtype=float), lmt.shape)
    if not np.all((a >= 0) & (a <= 1)):
        k, m = np.argwhere(~((a >= 0) & (a <= 1)))[0]
        raise ModelError(f"muscle_force: activation {a[k, m]} at frame {k}, muscle {m} is "
                         "outside [0, 1]")
    groups = _grouped(curves, n_muscles)

    height = lopt * np.sin(alpha0)
    l_min_norm = _per_muscle("minimum normalised fibre length",
                             [getattr(fam, "minimum_normalised_fibre_length", 0.0)
                              for fam in _families(groups, n_muscles)], n_muscles, False)
    l_min = np.maximum(np.maximum(height / np.sin(MAX_PENNATION), l_min_norm * lopt), 1e-3 * lopt)
    l_rigid = np.sqrt(height ** 2 + (lmt - lts) ** 2)
    along_rigid = lmt - lts
    # The rigid-tendon fibre: held at l_min where the path is too short (or shorter than l_TS).
    held = (l_rigid < l_min) | (along_rigid <= 0)

    def fibre(l_m):
        sin_a = np.minimum(height / l_m, 1.0)
        cos_a = np.sqrt(1.0 - sin_a ** 2)
        return cos_a, np.arcsin(sin_a)

    lm = np.where(held, l_min, l_rigid)
    cos_a, alpha = fibre(lm)
    vm = np.where(held, 0.0, vmt * cos_a)
    v_norm = vm / (vmax * lopt)
    fv = _apply(groups, "force_velocity", v_norm)
    error = np.zeros_like(lmt)

    if tendon == "compliant":
        def imbalance(l_m):
            c, _ = fibre(l_m)
            l_t = lmt - l_m * c
            f_t = fmax * _apply(groups, "tendon_force_length", l_t / lts)
            ln = l_m / lopt
            f_m = fmax * (a * _apply(groups, "active_force_length", ln) * fv
                          + _apply(groups, "passive_force_length", ln)) * c
            return f_t - f_m

        lo, hi = np.broadcast_to(l_min, lmt.shape).copy(), np.maximum(l_rigid, l_min)
        g_lo, g_hi = imbalance(lo), imbalance(hi)
        # Tendon slack even at the shortest fibre, or no room: the fibre is held at l_min.
        solvable = (g_lo > 0) & (g_hi < 0) & (hi > lo)
        tol = 1e-9 * fmax
        root = np.where(g_hi >= 0, hi, lo)
        x = hi.copy()
        side = np.zeros(lmt.shape, dtype=int)
        for _ in range(_EQUILIBRIUM_ITERATIONS):
            x = np.where(solvable, (lo * g_hi - hi * g_lo) / np.where(solvable, g_hi - g_lo, 1.0),
                         root)
            g = imbalance(x)
            done = ~solvable | (np.abs(g) <= tol)
            if done.all():
                break
            right = g < 0      # the root is to the left of x
            # Illinois: halve the kept end's value when the same end is kept twice.
            g_lo = np.where(right & (side == -1), 0.5 * g_lo, g_lo)
            g_hi = np.where(~right & (side == 1), 0.5 * g_hi, g_hi)
            hi, g_hi = np.where(right, x, hi), np.where(right, g, g_hi)
            lo, g_lo = np.where(right, lo, x), np.where(right, g_lo, g)
            side = np.where(right, -1, 1)
        lm = x
        cos_a, alpha = fibre(lm)
        error = np.abs(imbalance(lm))
        l_tendon = lmt - lm * cos_a
        held = lm <= l_min * (1.0 + 1e-12)
    else:
        l_tendon = np.broadcast_to(lts, lmt.shape).copy()

    l_norm = lm / lopt
    fl = _apply(groups, "active_force_length", l_norm)
    fpe = _apply(groups, "passive_force_length", l_norm)
    cos_active = np.sqrt(1.0 - np.minimum(height / l_norm, 1.0) ** 2) if opensim_pennation else cos_a
    f_active = np.where(held, 0.0, fmax * fl * fv * cos_active)
    f_passive = fmax * fpe * cos_a
    return MuscleForces(fibre_length=lm, fibre_velocity=vm, normalised_fibre_length=l_norm,
                        normalised_fibre_velocity=v_norm, pennation=alpha, tendon_length=l_tendon,
                        active_force_length=fl, force_velocity=fv, passive_force_length=fpe,
                        active_force_per_activation=f_active, passive_force=f_passive,
                        force=a * f_active + f_passive, equilibrium_error=error)


# OpenSim's Millard2012 curve elements -> the hill module's constructors. The properties an
# .osim states are named as the constructors' keyword arguments; absent ones keep the defaults
# (OpenSim 4.6's).
_MILLARD = {"ActiveForceLengthCurve": ("active", hill.millard_active_force_length_curve),
            "ForceVelocityCurve": ("velocity", hill.millard_force_velocity_curve),
            "FiberForceLengthCurve": ("passive", hill.millard_fibre_force_length_curve),
            "TendonForceLengthCurve": ("tendon", hill.millard_tendon_force_length_curve)}


def _millard(parameters: Mapping) -> hill.MillardCurves:
    kwargs = {}
    for element, (field, make) in _MILLARD.items():
        given = dict(parameters.get(element, {}))
        try:
            kwargs[field] = make(**given)
        except TypeError as exc:
            raise ModelError(f"{element}: unsupported property ({exc})") from None
    return hill.MillardCurves(**kwargs)


@lru_cache(maxsize=16)
def muscle_set_curves(muscles) -> tuple:
    """One curve family per muscle of ``muscles`` (a :class:`~animuscle.muscles.MuscleSet`), from
    its ``curve_family`` and ``curve_parameters``; muscles with equal parameters share one object
    (so :func:`muscle_force` evaluates them together). Only ``"Millard2012"`` is supported;
    another family raises :class:`ModelError` naming it."""
    if muscles.curve_family != "Millard2012":
        raise ModelError(f"muscle curve family {muscles.curve_family!r} is not supported "
                         "(supported: Millard2012)")
    shared: dict = {}
    out = []
    for name, params in zip(muscles.names, muscles.curve_parameters, strict=True):
        key = repr(sorted((k, sorted(v.items())) for k, v in params.items() if k in _MILLARD))
        if key not in shared:
            try:
                shared[key] = _millard(params)
            except ModelError as exc:
                raise ModelError(f"muscle {name!r}: {exc}") from None
        out.append(shared[key])
    return tuple(out)


def muscle_set_force(muscles, geometry, *, activation=None, tendon: str = "rigid",
                     opensim_pennation: bool = False) -> MuscleForces:
    """:func:`muscle_force` of every muscle of ``muscles`` along ``geometry`` (a
    :class:`~animuscle.muscles.PathGeometry` with lengthening velocities), with the set's
    F_max, l_opt, l_TS, α_opt, v_max and curves."""
    if geometry.lengthening_velocity is None:
        raise ModelError("muscle_set_force needs the lengthening velocity: give path_geometry qdot")
    if tuple(geometry.muscles) != muscles.names:
        raise ModelError("muscle_set_force: the geometry's muscles are not the set's")
    return muscle_force(geometry.length, geometry.lengthening_velocity,
                        max_isometric_force=muscles.f_max,
                        optimal_fibre_length=muscles.optimal_fibre_length,
                        tendon_slack_length=muscles.tendon_slack_length,
                        pennation_at_optimal=muscles.pennation_at_optimum,
                        max_contraction_velocity=muscles.v_max, curves=list(muscle_set_curves(muscles)),
                        activation=activation, tendon=tendon, opensim_pennation=opensim_pennation)
