"""The default muscle set on the 7-segment skeleton (animuscle.muscles.sagittal).

Oracles: OpenSim 4.6 (a test-only peer) for the geometry of gait10dof18musc, the set's source, on
that model's own skeleton; similarity (a skeleton scaled by s has every length and moment arm
scaled by s) and mirror symmetry for the scaling; finite differences of positions for the
skeleton's twists; anatomy for the signs of the actions on a subject built from markers.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import opensim as osim
import pytest
from models import random_model

from animuscle.errors import ModelError
from animuscle.io.osim import read_osim
from animuscle.io.osim_skeleton import sagittal_model_from_osim
from animuscle.muscles import path_geometry
from animuscle.muscles.emg import DEFAULT_MUSCLES
from animuscle.muscles.sagittal import default_muscle_set, sagittal_body_kinematics
from animuscle.skeleton.model import COORDINATES

GAIT10 = "opensim_models/Gait10dof18musc/gait10dof18musc.osim"
OPENSIM_NAME = {"iliopsoas": "iliopsoas", "gluteus_maximus": "glut_max", "hamstrings": "hamstrings",
                "rectus_femoris": "rect_fem", "vasti": "vasti", "biceps_femoris_short_head": "bifemsh",
                "gastrocnemius": "gastroc", "soleus": "soleus", "tibialis_anterior": "tib_ant"}
RMS_MM, MAX_MM = 0.5, 2.0
LEG = [k for k, c in enumerate(COORDINATES) if not c.startswith("pelvis")]


@pytest.fixture(scope="module")
def gait10(data_dir):
    path = data_dir / GAIT10
    imp = sagittal_model_from_osim(read_osim(path))
    # the pin-knee skeleton (the knee at its knee-angle-0 point): the set carries the translation
    assert imp.pose["knee_angle_r"] == imp.pose["knee_angle_l"] == 0.0
    imp = replace(imp, model=replace(imp.model, moving_joints=()))
    peer = osim.Model(str(path))
    state = peer.initSystem()
    return imp, peer, state


def _opensim_geometry(peer, state, imp, q, names):
    """OpenSim's lengths (n, m) and moment arms (n, m, 9) in animuscle's coordinates and signs."""
    coords = peer.getCoordinateSet()
    paths = [peer.getMuscles().get(n).getGeometryPath() for n in names]
    n = len(q)
    length, arm = np.empty((n, len(names))), np.zeros((n, len(names), len(COORDINATES)))
    q_osim = q * imp.sign
    for f in range(n):
        for name, value in zip(imp.osim_coordinates, q_osim[f], strict=True):
            coords.get(name).setValue(state, float(value), False)
        peer.realizePosition(state)
        for m, gp in enumerate(paths):
            length[f, m] = gp.getLength(state)
            for k in LEG:
                arm[f, m, k] = imp.sign[k] * gp.computeMomentArm(state, coords.get(imp.osim_coordinates[k]))
    return length, arm


def _compare(ours, length, arm, where):
    dl = (ours.length - length) * 1e3
    dr = (ours.moment_arm - arm) * 1e3
    worst = {"length_rms": np.sqrt(np.mean(dl**2, axis=0)).max(), "length_max": np.abs(dl).max(),
             "arm_rms": np.sqrt(np.mean(dr**2, axis=0)).max(), "arm_max": np.abs(dr).max()}
    assert worst["length_rms"] <= RMS_MM and worst["length_max"] <= MAX_MM, (where, worst)
    assert worst["arm_rms"] <= RMS_MM and worst["arm_max"] <= MAX_MM, (where, worst)
    return worst


@pytest.mark.realdata
def test_on_its_source_skeleton_the_set_is_gait10dof18musc(gait10):
    """On gait10dof18musc's own skeleton (pin knee at the knee angle 0 point), the default set's
    lengths and moment arms equal OpenSim's (whose knee translates) over sweeps of every leg
    coordinate across its range, the others at 0, and at random poses of all six at once;
    and its parameters are the file's (scale 1, body mass equal). Measured: lengths within 4e-5 mm,
    moment arms within 0.012 mm (printed; the bounds are the issue's 0.5 mm RMS, 2 mm max)."""
    imp, peer, state = gait10
    muscles = default_muscle_set(imp.model)
    names = [f"{OPENSIM_NAME[m.rsplit('_', 1)[0]]}_{m.rsplit('_', 1)[1]}" for m in muscles.names]
    for m, name in enumerate(names):
        theirs = peer.getMuscles().get(name)
        assert muscles.f_max[m] == pytest.approx(theirs.getMaxIsometricForce(), rel=1e-9)
        assert muscles.optimal_fibre_length[m] == pytest.approx(theirs.getOptimalFiberLength(), rel=1e-9)
        assert muscles.tendon_slack_length[m] == pytest.approx(theirs.getTendonSlackLength(), rel=1e-9)
        assert muscles.pennation_at_optimum[m] == pytest.approx(
            theirs.getPennationAngleAtOptimalFiberLength(), rel=1e-9)
    coords = peer.getCoordinateSet()
    report = {}
    for k in LEG:
        c = coords.get(imp.osim_coordinates[k])
        sweep = np.sort(imp.sign[k] * np.linspace(c.getRangeMin(), c.getRangeMax(), 41))
        q = np.zeros((sweep.size, len(COORDINATES)))
        q[:, k] = sweep
        ours = path_geometry(muscles, sagittal_body_kinematics(imp.model, q))
        report[COORDINATES[k]] = _compare(ours, *_opensim_geometry(peer, state, imp, q, names),
                                          COORDINATES[k])
    rng = np.random.default_rng(5)
    lo = np.array([min(imp.sign[k] * coords.get(imp.osim_coordinates[k]).getRangeMin(),
                       imp.sign[k] * coords.get(imp.osim_coordinates[k]).getRangeMax()) for k in LEG])
    hi = np.array([max(imp.sign[k] * coords.get(imp.osim_coordinates[k]).getRangeMin(),
                       imp.sign[k] * coords.get(imp.osim_coordinates[k]).getRangeMax()) for k in LEG])
    q = np.zeros((100, len(COORDINATES)))
    q[:, LEG] = rng.uniform(lo, hi, (100, len(LEG)))
    ours = path_geometry(muscles, sagittal_body_kinematics(imp.model, q))
    report["random"] = _compare(ours, *_opensim_geometry(peer, state, imp, q, names), "random poses")
    print({k: {s: f"{v:.1e}" for s, v in w.items()} for k, w in report.items()})


def test_a_similar_skeleton_scales_every_length_and_moment_arm():
    """Closed form: scaling every segment vector by s scales lengths, moment arms, l_opt and l_TS
    by s; F_max and PCSA follow body mass."""
    base = random_model(np.random.default_rng(2))
    s, mass = 1.13, 1.4
    big = replace(base, joint=s * base.joint, heel=s * base.heel, toe=s * base.toe, mass=mass * base.mass)
    q = np.random.default_rng(3).uniform(-0.6, 0.6, (50, len(COORDINATES)))
    a, b = default_muscle_set(base), default_muscle_set(big)
    ga = path_geometry(a, sagittal_body_kinematics(base, q))
    gb = path_geometry(b, sagittal_body_kinematics(big, q))
    np.testing.assert_allclose(gb.length, s * ga.length, rtol=1e-9)
    np.testing.assert_allclose(gb.moment_arm, s * ga.moment_arm, rtol=1e-9, atol=1e-9)  # m; spline round-off
    np.testing.assert_allclose(b.optimal_fibre_length, s * a.optimal_fibre_length, rtol=1e-12)
    np.testing.assert_allclose(b.tendon_slack_length, s * a.tendon_slack_length, rtol=1e-12)
    np.testing.assert_allclose(b.f_max, mass * a.f_max, rtol=1e-12)
    np.testing.assert_allclose(b.pcsa, mass * a.pcsa, rtol=1e-12)


def test_left_mirrors_right():
    model = random_model(np.random.default_rng(4))
    model = replace(model, joint=np.vstack([model.joint[:4], model.joint[1:4]]),
                    heel=model.heel[[0, 0]], toe=model.toe[[0, 0]])
    muscles = default_muscle_set(model)
    q = np.random.default_rng(6).uniform(-0.8, 0.8, (30, len(COORDINATES)))
    q[:, 6:9] = q[:, 3:6]
    g = path_geometry(muscles, sagittal_body_kinematics(model, q))
    n = len(DEFAULT_MUSCLES)
    np.testing.assert_allclose(g.length[:, n:], g.length[:, :n], rtol=1e-12)
    np.testing.assert_allclose(g.moment_arm[:, n:, 6:9], g.moment_arm[:, :n, 3:6], rtol=1e-9, atol=1e-15)


def test_twists_are_the_pose_derivatives():
    """∂p/∂q_k = v_k + ω_k × p for a point fixed in each segment, against central differences of
    the positions, and ∂R/∂q_k = [ω_k]× R."""
    model = random_model(np.random.default_rng(7))
    q = np.random.default_rng(8).uniform(-1.0, 1.0, (5, len(COORDINATES)))
    kin = sagittal_body_kinematics(model, q)
    local = np.array([0.03, -0.11, 0.02])
    h = 1e-6
    for k in range(len(COORDINATES)):
        dq = np.zeros_like(q)
        dq[:, k] = h
        plus, minus = sagittal_body_kinematics(model, q + dq), sagittal_body_kinematics(model, q - dq)
        x = lambda kk: kk.origin + np.einsum("nbij,j->nbi", kk.rotation, local)  # noqa: E731
        numeric = (x(plus) - x(minus)) / (2 * h)
        w, v = kin.twist_angular[:, k], kin.twist_linear[:, k]
        analytic = kin.moves[None, :, k, None] * (v[:, None] + np.cross(w[:, None], x(kin)))
        np.testing.assert_allclose(numeric, analytic, atol=1e-8)


@pytest.mark.realdata
def test_on_a_subject_from_markers_each_muscle_acts_as_anatomy_says(data_dir):
    """A Schreiber–Moissenet subject's skeleton at the neutral pose: flexors have positive moment
    arms about their flexion coordinates, extensors negative (knee flexion is + flexion, ankle
    dorsiflexion + dorsiflexion), the Achilles moment arm is 4–6.5 cm (Maganaris et al. 1998
    measure about 5 cm at rest), and no muscle has a moment arm about a joint it does not cross."""
    from animuscle.analysis import analyze_trial
    from animuscle.trial import load_trial

    trial = load_trial(data_dir / "schreiber_moissenet_2019/2014001/dynamic/2014001_C4_05.c3d")
    model = analyze_trial(trial).model
    muscles = default_muscle_set(model)
    g = path_geometry(muscles, sagittal_body_kinematics(model, np.zeros((1, len(COORDINATES)))))
    r = {(name, c): g.moment_arm[0, m, k] for m, name in enumerate(muscles.names)
         for k, c in enumerate(COORDINATES)}
    for side in "rl":
        hip, knee, ankle = (f"{j}_{side}" for j in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"))
        signs = {("iliopsoas", hip): 1, ("gluteus_maximus", hip): -1, ("hamstrings", hip): -1,
                 ("hamstrings", knee): 1, ("rectus_femoris", hip): 1, ("rectus_femoris", knee): -1,
                 ("vasti", knee): -1, ("biceps_femoris_short_head", knee): 1, ("gastrocnemius", knee): 1,
                 ("gastrocnemius", ankle): -1, ("soleus", ankle): -1, ("tibialis_anterior", ankle): 1}
        for (muscle, coord), sign in signs.items():
            arm = r[(f"{muscle}_{side}", coord)]
            assert np.sign(arm) == sign, (muscle, coord, arm)
        for muscle in DEFAULT_MUSCLES:
            for coord in COORDINATES:
                if (muscle, coord) not in signs:
                    assert r[(f"{muscle}_{side}", coord)] == 0.0, (muscle, coord)
        assert 0.040 <= -r[(f"soleus_{side}", ankle)] <= 0.065
    assert np.all(g.length > 0)


@pytest.mark.realdata
def test_moving_knee_twists_are_the_pose_derivatives(data_dir):
    """On gait10dof18musc's skeleton with its translating knees the knee's twist carries the
    slide: central differences of the posed points equal v_k + ω_k × x."""
    model = sagittal_model_from_osim(read_osim(data_dir / GAIT10)).model
    assert model.moving_joints
    q = np.random.default_rng(8).uniform(-1.0, 1.0, (5, len(COORDINATES)))
    q[:, [4, 7]] = np.abs(q[:, [4, 7]]) + 0.1                     # flexed knees
    kin = sagittal_body_kinematics(model, q)
    local = np.array([0.03, -0.11, 0.02])
    x = lambda kk: kk.origin + np.einsum("nbij,j->nbi", kk.rotation, local)  # noqa: E731
    for k in range(len(COORDINATES)):
        dq = np.zeros_like(q)
        dq[:, k] = 1e-6
        plus, minus = sagittal_body_kinematics(model, q + dq), sagittal_body_kinematics(model, q - dq)
        numeric = (x(plus) - x(minus)) / 2e-6
        w, v = kin.twist_angular[:, k], kin.twist_linear[:, k]
        analytic = kin.moves[None, :, k, None] * (v[:, None] + np.cross(w[:, None], x(kin)))
        np.testing.assert_allclose(numeric, analytic, atol=1e-8)
    with pytest.raises(ModelError, match="needs pin joints"):
        default_muscle_set(model)


def test_bad_input():
    model = random_model(np.random.default_rng(9))
    with pytest.raises(ModelError, match="no muscle 'deltoid'"):
        default_muscle_set(model, muscles=("soleus", "deltoid"))
    with pytest.raises(ModelError, match="SagittalModel"):
        default_muscle_set("model")
    with pytest.raises(ModelError, match="shape"):
        sagittal_body_kinematics(model, np.zeros((3, 7)))
