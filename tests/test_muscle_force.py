"""Muscle curves and force against OpenSim 4.6 (a test-only peer) and against equilibrium."""

from __future__ import annotations

import numpy as np
import opensim as osim
import pytest

from animuscle.bondgraph.library import hill
from animuscle.errors import ModelError
from animuscle.io.osim import read_osim
from animuscle.muscles import muscle_set_from_osim
from animuscle.muscles.force import muscle_force, muscle_set_curves

GAIT10 = "opensim_models/Gait10dof18musc/gait10dof18musc.osim"


def _close(ours, theirs, rtol=1e-6):
    """Relative agreement, the scale floored at 1e-3 of F_max (curves are O(1))."""
    return np.max(np.abs(ours - theirs) / np.maximum(np.abs(theirs), 1e-3)) <= rtol


def _sweep(curve_ours, curve_theirs, xs):
    values = np.array([curve_theirs.calcValue(float(x)) for x in xs])
    slopes = np.array([curve_theirs.calcDerivative(float(x), 1) for x in xs])
    assert _close(curve_ours(xs), values)
    assert _close(curve_ours.derivative(xs), slopes)


def test_millard_curves_default_parameters():
    _sweep(hill.millard_active_force_length_curve(), osim.ActiveForceLengthCurve(),
           np.linspace(0.2, 2.0, 1801))
    _sweep(hill.millard_force_velocity_curve(), osim.ForceVelocityCurve(),
           np.linspace(-1.3, 1.3, 1301))
    _sweep(hill.millard_fibre_force_length_curve(), osim.FiberForceLengthCurve(),
           np.linspace(0.5, 2.2, 1701))
    _sweep(hill.millard_tendon_force_length_curve(), osim.TendonForceLengthCurve(),
           np.linspace(0.95, 1.12, 1701))


def test_millard_curves_other_parameters():
    """Parameters away from the defaults, through OpenSim's own constructors."""
    _sweep(hill.millard_active_force_length_curve(0.5, 0.8, 1.7, 0.7, 0.05),
           osim.ActiveForceLengthCurve(0.5, 0.8, 1.7, 0.7, 0.05), np.linspace(0.3, 1.9, 1601))
    _sweep(hill.millard_force_velocity_curve(0.05, 0.3, 4.0, 0.1, 0.2, 1.6, 0.4, 0.7),
           osim.ForceVelocityCurve(0.05, 0.3, 4.0, 0.1, 0.2, 1.6, 0.4, 0.7),
           np.linspace(-1.2, 1.2, 1201))
    _sweep(hill.millard_fibre_force_length_curve(0.1, 0.6, 0.3, 3.0, 0.5),
           osim.FiberForceLengthCurve(0.1, 0.6, 0.3, 3.0, 0.5), np.linspace(0.9, 1.9, 1001))
    _sweep(hill.millard_tendon_force_length_curve(0.04, 40.0, 0.5, 0.6),
           osim.TendonForceLengthCurve(0.04, 40.0, 0.5, 0.6), np.linspace(0.98, 1.08, 1001))


def _gait10(data_dir):
    model = osim.Model(str(data_dir / GAIT10))
    return model, model.getMuscles()


def _family(muscle):
    """Our curves built from the parameters OpenSim reads for this muscle."""
    mu = osim.Millard2012EquilibriumMuscle.safeDownCast(muscle)
    fal, fv = mu.getActiveForceLengthCurve(), mu.getForceVelocityCurve()
    fpe, ft = mu.getFiberForceLengthCurve(), mu.getTendonForceLengthCurve()
    return hill.MillardCurves(
        active=hill.millard_active_force_length_curve(
            fal.getMinActiveFiberLength(), fal.getTransitionFiberLength(),
            fal.getMaxActiveFiberLength(), fal.getShallowAscendingSlope(), fal.getMinValue()),
        velocity=hill.millard_force_velocity_curve(
            fv.getConcentricSlopeAtVmax(), fv.getConcentricSlopeNearVmax(), fv.getIsometricSlope(),
            fv.getEccentricSlopeAtVmax(), fv.getEccentricSlopeNearVmax(),
            fv.getMaxEccentricVelocityForceMultiplier(), fv.getConcentricCurviness(),
            fv.getEccentricCurviness()),
        passive=hill.millard_fibre_force_length_curve(
            fpe.getStrainAtZeroForce(), fpe.getStrainAtOneNormForce(),
            fpe.getStiffnessAtLowForceInUse(), fpe.getStiffnessAtOneNormForceInUse(),
            fpe.getCurvinessInUse()),
        tendon=hill.millard_tendon_force_length_curve(
            ft.getStrainAtOneNormForce(), ft.getStiffnessAtOneNormForceInUse(),
            ft.getNormForceAtToeEndInUse(), ft.getCurvinessInUse())), mu


def _parameters(muscles):
    def each(f):
        return np.array([f(muscles.get(i)) for i in range(muscles.getSize())])
    return {"max_isometric_force": each(lambda m: m.getMaxIsometricForce()),
            "optimal_fibre_length": each(lambda m: m.getOptimalFiberLength()),
            "tendon_slack_length": each(lambda m: m.getTendonSlackLength()),
            "pennation_at_optimal": each(lambda m: m.getPennationAngleAtOptimalFiberLength()),
            "max_contraction_velocity": each(lambda m: m.getMaxContractionVelocity())}


@pytest.mark.realdata
def test_millard_curves_of_gait10dof18musc(data_dir):
    """Each of the 18 muscles' four curves, with the parameters its .osim gives."""
    _, muscles = _gait10(data_dir)
    for i in range(muscles.getSize()):
        fam, mu = _family(muscles.get(i))
        _sweep(fam.active, mu.getActiveForceLengthCurve(), np.linspace(0.3, 1.9, 321))
        _sweep(fam.velocity, mu.getForceVelocityCurve(), np.linspace(-1.1, 1.1, 221))
        _sweep(fam.passive, mu.getFiberForceLengthCurve(), np.linspace(0.8, 2.0, 241))
        _sweep(fam.tendon, mu.getTendonForceLengthCurve(), np.linspace(0.98, 1.1, 241))


@pytest.mark.realdata
def test_curves_of_an_imported_set_are_opensims(data_dir):
    """muscle_set_curves builds each muscle's four curves from the parameters read_osim found
    in the file (not from OpenSim's API): they agree with OpenSim's own curves."""
    _, muscles = _gait10(data_dir)
    ours = muscle_set_curves(muscle_set_from_osim(read_osim(data_dir / GAIT10)))
    assert len(ours) == muscles.getSize()
    for i, fam in enumerate(ours):
        mu = osim.Millard2012EquilibriumMuscle.safeDownCast(muscles.get(i))
        _sweep(fam.active, mu.getActiveForceLengthCurve(), np.linspace(0.3, 1.9, 81))
        _sweep(fam.velocity, mu.getForceVelocityCurve(), np.linspace(-1.1, 1.1, 81))
        _sweep(fam.passive, mu.getFiberForceLengthCurve(), np.linspace(0.8, 2.0, 81))
        _sweep(fam.tendon, mu.getTendonForceLengthCurve(), np.linspace(0.98, 1.1, 81))


def _random_states(model, muscles, n, seed, speeds=True):
    rng = np.random.default_rng(seed)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    out = {k: [] for k in ("l", "v", "lm", "alpha", "fl", "fv", "fa")}
    for _ in range(n):
        for j in range(coords.getSize()):
            c = coords.get(j)
            name = c.getName()
            if name.startswith(("hip", "knee", "ankle", "lumbar")):
                c.setValue(state, rng.uniform(-1.2, 0.0) if name.startswith("knee")
                           else rng.uniform(-0.6, 0.4), False)
                c.setSpeedValue(state, rng.uniform(-4, 4) if speeds else 0.0)
        model.assemble(state)
        model.realizeDynamics(state)
        ms = [muscles.get(i) for i in range(muscles.getSize())]
        out["l"].append([m.getLength(state) for m in ms])
        out["v"].append([m.getLengtheningSpeed(state) for m in ms])
        out["lm"].append([m.getFiberLength(state) for m in ms])
        out["alpha"].append([m.getPennationAngle(state) for m in ms])
        out["fl"].append([m.getActiveForceLengthMultiplier(state) for m in ms])
        out["fv"].append([m.getForceVelocityMultiplier(state) for m in ms])
        out["fa"].append([m.calcInextensibleTendonActiveFiberForce(state, 1.0) for m in ms])
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.realdata
def test_rigid_tendon_force_matches_opensim(data_dir):
    """gait10dof18musc at 40 random poses and speeds, tendons rigid (OpenSim's static
    optimisation): fibre length, pennation, f_L, f_V, and F_a as OpenSim's static
    optimisation computes it (calcInextensibleTendonActiveFiberForce, opensim_pennation)."""
    model, muscles = _gait10(data_dir)
    for i in range(muscles.getSize()):
        osim.Millard2012EquilibriumMuscle.safeDownCast(muscles.get(i)).set_ignore_tendon_compliance(True)
    ref = _random_states(model, muscles, 40, seed=1)
    families = [_family(muscles.get(i))[0] for i in range(muscles.getSize())]
    params = _parameters(muscles)
    ours = muscle_force(ref["l"], ref["v"], curves=families, opensim_pennation=True, **params)
    assert _close(ours.fibre_length, ref["lm"], 1e-9)
    assert np.abs(ours.pennation - ref["alpha"]).max() <= 1e-9
    assert _close(ours.active_force_length, ref["fl"], 1e-9)
    assert _close(ours.force_velocity, ref["fv"], 1e-9)
    assert np.max(np.abs(ours.active_force_per_activation - ref["fa"])
                  / params["max_isometric_force"]) <= 1e-9
    # Without the compatibility switch, F_a uses the fibre's true pennation.
    physical = muscle_force(ref["l"], ref["v"], curves=families, **params)
    expected = (params["max_isometric_force"] * ref["fl"] * ref["fv"] * np.cos(ref["alpha"])
                * (ref["lm"] > np.array([f.minimum_normalised_fibre_length for f in families])
                   * params["optimal_fibre_length"] * (1 + 1e-12)))
    assert np.max(np.abs(physical.active_force_per_activation - expected)
                  / params["max_isometric_force"]) <= 1e-9


@pytest.mark.realdata
def test_compliant_tendon_equilibrium_matches_opensim(data_dir):
    """Static equilibrium (zero speeds) at activation 0.4, against OpenSim's
    equilibrateMuscles (its tolerance: 1e-8 F_max)."""
    model, muscles = _gait10(data_dir)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    rng = np.random.default_rng(2)
    lengths, fibres, forces = [], [], []
    for _ in range(10):
        for name in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r"):
            coords.get(name).setValue(state, rng.uniform(-1.0, 0.0) if name.startswith("knee")
                                      else rng.uniform(-0.4, 0.4), False)
        model.assemble(state)
        for i in range(muscles.getSize()):
            muscles.get(i).setActivation(state, 0.4)
        model.equilibrateMuscles(state)
        model.realizeDynamics(state)
        ms = [muscles.get(i) for i in range(muscles.getSize())]
        lengths.append([m.getLength(state) for m in ms])
        fibres.append([m.getFiberLength(state) for m in ms])
        forces.append([m.getTendonForce(state) for m in ms])
    lengths, fibres, forces = map(np.array, (lengths, fibres, forces))
    families = [_family(muscles.get(i))[0] for i in range(muscles.getSize())]
    params = _parameters(muscles)
    ours = muscle_force(lengths, np.zeros_like(lengths), curves=families, activation=0.4,
                        tendon="compliant", **params)
    assert _close(ours.fibre_length, fibres, 1e-6)
    assert np.max(np.abs(ours.force - forces) / params["max_isometric_force"]) <= 1e-6
    assert np.max(ours.equilibrium_error / params["max_isometric_force"]) <= 1e-8


def test_compliant_tendon_balances_thelen_curves():
    """With the project's Thelen curves: the tendon force, computed here from the returned
    tendon length, equals the fibre's force along it, and the unit's length adds up."""
    rng = np.random.default_rng(3)
    n = 200
    fmax, lopt, lts, alpha0 = 1500.0, 0.09, 0.25, 0.2
    lmt = lts + lopt * rng.uniform(0.6, 1.3, (n, 1))
    a = rng.uniform(0.0, 1.0, (n, 1))
    res = muscle_force(lmt, np.zeros_like(lmt), activation=a, tendon="compliant",
                       max_isometric_force=fmax, optimal_fibre_length=lopt,
                       tendon_slack_length=lts, pennation_at_optimal=alpha0,
                       curves=hill.HillCurves())
    cos_a = np.cos(res.pennation)
    tendon = fmax * hill.tendon_force_strain(res.tendon_length / lts - 1.0)
    fibre = fmax * (a * hill.active_force_length(res.fibre_length / lopt)
                    + hill.passive_force_length(res.fibre_length / lopt)) * cos_a
    assert np.max(np.abs(tendon - fibre)) <= 1e-6 * fmax
    assert np.allclose(res.tendon_length + res.fibre_length * cos_a, lmt, rtol=0, atol=1e-12)
    assert np.allclose(np.sin(res.pennation) * res.fibre_length, lopt * np.sin(alpha0), atol=1e-12)
    # The tendon stretches: its length lies above slack wherever the muscle pulls.
    assert (res.tendon_length[res.force[:, 0] > 1.0] > lts).all()


def test_bad_input_names_the_muscle_and_frame():
    lmt = np.full((3, 2), 0.3)
    kw = {"max_isometric_force": [1000.0, 800.0], "optimal_fibre_length": 0.1,
          "tendon_slack_length": 0.2, "curves": hill.HillCurves()}
    with pytest.raises(ModelError, match="max_isometric_force of muscle 1"):
        muscle_force(lmt, 0 * lmt, **{**kw, "max_isometric_force": [1000.0, -1.0]})
    bad = lmt.copy()
    bad[2, 1] = np.inf
    with pytest.raises(ModelError, match="frame 2, muscle 1"):
        muscle_force(bad, 0 * lmt, **kw)
    with pytest.raises(ModelError, match="tendon must be"):
        muscle_force(lmt, 0 * lmt, tendon="elastic", **kw)
