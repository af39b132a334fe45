"""Joints that translate with a coordinate (``MovingJoint``): kinematics and inverse dynamics
against independent oracles, and the coordinate functions' second derivatives.

Oracles:

- closed form by computer algebra: sympy writes every segment's position as a function of q
  (the moving joint's path as the same polynomials), differentiates it along q(t) by the chain
  rule, and gives the generalised forces by d'Alembert's principle in Kane's form,
  tau_k = Σ_i m_i (c̈_i + g ŷ) · ∂c_i/∂q_k + I_i φ̈_i ∂φ_i/∂q_k − Σ_e (F_e · ∂r_e/∂q_k + M_e ∂φ_e/∂q_k),
  with nothing in common with the native recursion but the model's numbers;
- the power balance of an unloaded body: Σ_k tau_k q̇_k = d(KE + PE)/dt along a smooth
  trajectory, the energy's rate by a central difference of the energy over time;
- a moving joint whose path is constant is the fixed joint, to the last bit;
- second derivatives: closed forms (polynomials; a SimmSpline through a cubic's samples is that
  cubic) and central differences of the functions' own values.

The OpenSim comparison (gait10dof18musc's knee) is in tests/test_opensim_id.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from models import random_model, smooth_trajectory

from animuscle.errors import ModelError
from animuscle.muscles.functions import (
    Constant,
    LinearFunction,
    MultiplierFunction,
    PolynomialFunction,
    SimmSpline,
)
from animuscle.skeleton import MovingJoint, SagittalModel, Wrench, inverse_dynamics, segment_kinematics
from animuscle.skeleton.model import ANGLE_MAP, COORDINATES, PARENT, SEGMENTS

# Three moving joints: both knees (the right one's functions take minus the knee flexion, as
# OpenSim's knee angle), and the left ankle moving with the left hip, a coordinate other than
# the joint's own, so that the general case is exercised.
PATHS = (
    ("shank_r", "knee_flexion_r", -1.0, ([0.004, -0.01, 0.02, 0.003], [-0.002, 0.015, -0.005])),
    ("shank_l", "knee_flexion_l", 1.0, ([0.01, -0.03, 0.004], [0.006, 0.02, -0.01, 0.001])),
    ("foot_l", "hip_flexion_l", 1.3, ([0.02, -0.01], [0.01, 0.005, 0.0])),
)
AXES = np.array([[0.96, 0.28], [-0.28, 0.96]])  # a turned pair of directions in the parent's frame


def _moving_model(rng) -> SagittalModel:
    base = random_model(rng)
    moving = tuple(
        MovingJoint(seg, coord, base.joint[SEGMENTS.index(seg)], AXES,
                    tuple(PolynomialFunction(c) for c in coefficients), scale)
        for seg, coord, scale, coefficients in PATHS)
    return SagittalModel(mass=base.mass, inertia=base.inertia, com=base.com, joint=base.joint,
                         length=base.length, heel=base.heel, toe=base.toe, moving_joints=moving)


def _symbolic(model: SagittalModel):
    """Positions of every origin and centre of mass, angles, and the d'Alembert generalised
    forces of ``model`` as sympy expressions of q, q̇, q̈ (and loads), lambdified."""
    q = sp.symbols("q0:9")
    qd = sp.symbols("qd0:9")
    qdd = sp.symbols("qdd0:9")
    x = sp.Symbol("x")
    moving = {}
    for seg, coord, scale, coefficients in PATHS:
        theta = scale * q[COORDINATES.index(coord)]
        f = [sum(c * x ** (len(cs) - 1 - n) for n, c in enumerate(cs)).subs(x, theta) for cs in coefficients]
        offset = model.joint[SEGMENTS.index(seg)]
        moving[SEGMENTS.index(seg)] = sp.Matrix(offset) + sum(
            (sp.Matrix(AXES[a]) * f[a] for a in range(2)), sp.zeros(2, 1))

    def rot(phi):
        return sp.Matrix([[sp.cos(phi), -sp.sin(phi)], [sp.sin(phi), sp.cos(phi)]])

    phi = [sum(float(ANGLE_MAP[i, k]) * q[k] for k in range(9)) for i in range(7)]
    origin = [sp.Matrix([q[0], q[1]])]
    for i in range(1, 7):
        p = PARENT[i]
        local = moving.get(i, sp.Matrix(model.joint[i]))
        origin.append(origin[p] + rot(phi[p]) * local)
    com = [origin[i] + rot(phi[i]) * sp.Matrix(model.com[i]) for i in range(7)]

    def rate(e):
        return sum((sp.diff(e, q[k]) * qd[k] for k in range(9)), sp.S(0) * e)

    def accel(e):
        v = rate(e)
        return sum((sp.diff(v, q[k]) * qd[k] + sp.diff(v, qd[k]) * qdd[k] for k in range(9)), sp.S(0) * e)

    g = model.gravity
    tau = [sp.S(0)] * 9
    for i in range(7):
        a = accel(com[i])
        f = model.mass[i] * (a + sp.Matrix([0, g]))
        phi_dd = sum(float(ANGLE_MAP[i, k]) * qdd[k] for k in range(9))
        for k in range(9):
            tau[k] += (f.T * sp.diff(com[i], q[k]))[0] + model.inertia[i] * phi_dd * float(ANGLE_MAP[i, k])
    # one external load on the right foot at a body-fixed point (lx, ly) of the foot's frame
    lx, ly, fx, fy, mz = sp.symbols("lx ly fx fy mz")
    r = origin[3] + rot(phi[3]) * sp.Matrix([lx, ly])
    for k in range(9):
        tau[k] -= (sp.Matrix([fx, fy]).T * sp.diff(r, q[k]))[0] + mz * float(ANGLE_MAP[3, k])
    args = (q, qd, qdd)
    kin = {"origin": origin, "origin_vel": [rate(o) for o in origin],
           "origin_acc": [accel(o) for o in origin], "com": com, "com_vel": [rate(c) for c in com],
           "com_acc": [accel(c) for c in com]}
    kin_fn = {name: sp.lambdify(args, sp.Matrix.hstack(*v).T, "numpy", cse=True) for name, v in kin.items()}
    tau_fn = sp.lambdify((*args, (lx, ly), (fx, fy), mz), tau, "numpy", cse=True)
    return kin_fn, tau_fn


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(11)
    model = _moving_model(rng)
    t = np.linspace(0.0, 1.0, 17)
    q, qd, qdd = smooth_trajectory(rng, t)
    return model, q, qd, qdd, _symbolic(model)


def test_kinematics_against_the_closed_form(case):
    model, q, qd, qdd, (kin_fn, _) = case
    kin = segment_kinematics(model, q, qd, qdd)
    for name, fn in kin_fn.items():
        expected = np.stack([np.asarray(fn(q[n], qd[n], qdd[n]), dtype=float) for n in range(len(q))])
        ours = getattr(kin, name)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-12 * scale, err_msg=name)


def test_inverse_dynamics_against_the_closed_form(case):
    model, q, qd, qdd, (_, tau_fn) = case
    rng = np.random.default_rng(5)
    n = len(q)
    force = rng.normal(0.0, 400.0, (n, 2))
    local = rng.uniform(-0.1, 0.2, (n, 2))
    moment = rng.normal(0.0, 20.0, n)
    kin = segment_kinematics(model, q)
    point = kin.origin[:, 3] + np.einsum("nij,nj->ni", kin.rotation[:, 3], local)
    ours = inverse_dynamics(model, q, qd, qdd, {"foot_r": Wrench(force, point, moment)})
    expected = np.array([np.asarray(tau_fn(q[k], qd[k], qdd[k], local[k], force[k], moment[k]), dtype=float)
                         for k in range(n)])
    np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
    # the moving terms matter here: the same model with its joints held still differs
    rigid = inverse_dynamics(_without_moving(model), q, qd, qdd, {"foot_r": Wrench(force, point, moment)})
    assert np.abs(rigid - expected).max() > 1e-3 * np.abs(expected).max()


def _without_moving(model):
    return SagittalModel(mass=model.mass, inertia=model.inertia, com=model.com, joint=model.joint,
                         length=model.length, heel=model.heel, toe=model.toe, gravity=model.gravity)


def test_power_balance_of_the_unloaded_body():
    """Σ tau·q̇ = d(KE + PE)/dt: the joint force's work along the path is in tau."""
    rng = np.random.default_rng(3)
    model = _moving_model(rng)
    t = np.linspace(0.0, 1.0, 20001)
    q, qd, qdd = smooth_trajectory(rng, t)
    kin = segment_kinematics(model, q, qd, qdd)
    energy = (0.5 * (model.mass * (kin.com_vel**2).sum(-1)).sum(-1)
              + 0.5 * (model.inertia * kin.omega**2).sum(-1)
              + model.gravity * (model.mass * kin.com[..., 1]).sum(-1))
    dt = t[1] - t[0]
    rate = (energy[2:] - energy[:-2]) / (2 * dt)
    power = (inverse_dynamics(model, q, qd, qdd) * qd).sum(-1)[1:-1]
    np.testing.assert_allclose(power, rate, rtol=0, atol=1e-6 * np.abs(power).max())
    # and the energy itself is that of the closed-form velocities: positions differentiated
    vel = (kin.com[2:] - kin.com[:-2]) / (2 * dt)
    np.testing.assert_allclose(kin.com_vel[1:-1], vel, rtol=0, atol=1e-6 * np.abs(vel).max())


def test_a_constant_path_is_the_fixed_joint_to_the_last_bit():
    """Paths that do not move (p' = p'' = 0) give the fixed-joint model's numbers exactly; the
    model's ``joint`` rows of those segments (here wrong on purpose) are not read."""
    rng = np.random.default_rng(8)
    base = random_model(rng)
    moving = tuple(MovingJoint(SEGMENTS[i], "knee_flexion_r", np.zeros(2), np.eye(2),
                               (Constant(base.joint[i, 0]), Constant(base.joint[i, 1])))
                   for i in (2, 6))
    joint = base.joint.copy()
    joint[[2, 6]] *= 7.0
    model = SagittalModel(mass=base.mass, inertia=base.inertia, com=base.com, joint=joint,
                          length=base.length, heel=base.heel, toe=base.toe, moving_joints=moving)
    q, qd, qdd = smooth_trajectory(rng, np.linspace(0, 1, 300))
    ours, ref = segment_kinematics(model, q, qd, qdd), segment_kinematics(base, q, qd, qdd)
    for name in ("angle", "omega", "alpha", "origin", "origin_vel", "origin_acc", "com", "com_vel",
                 "com_acc", "rotation"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(ref, name), err_msg=name)
    load = {"foot_r": Wrench(rng.normal(0, 300, (300, 2)), rng.normal(0, 1, (300, 2)))}
    np.testing.assert_array_equal(inverse_dynamics(model, q, qd, qdd, load),
                                  inverse_dynamics(base, q, qd, qdd, load))


def test_moving_joints_are_checked():
    base = random_model(np.random.default_rng(0))
    f = (Constant(0.0), Constant(0.0))
    with pytest.raises(ModelError, match="segment must be one of"):
        MovingJoint("hat", "pelvis_pitch", np.zeros(2), np.eye(2), f)
    with pytest.raises(ModelError, match="coordinate 'knee_r' is not one of"):
        MovingJoint("shank_r", "knee_r", np.zeros(2), np.eye(2), f)
    with pytest.raises(ModelError, match=r"axes must have shape \(2, 2\)"):
        MovingJoint("shank_r", "knee_flexion_r", np.zeros(2), np.eye(3), f)
    with pytest.raises(ModelError, match="has no value_and_derivatives"):
        MovingJoint("shank_r", "knee_flexion_r", np.zeros(2), np.eye(2), (np.sin, np.cos))
    with pytest.raises(ModelError, match="scale must be finite and non-zero"):
        MovingJoint("shank_r", "knee_flexion_r", np.zeros(2), np.eye(2), f, scale=0.0)
    m = MovingJoint("shank_r", "knee_flexion_r", np.zeros(2), np.eye(2), f)
    with pytest.raises(ModelError, match="more than one for a segment"):
        SagittalModel(mass=base.mass, inertia=base.inertia, com=base.com, joint=base.joint,
                      length=base.length, heel=base.heel, toe=base.toe, moving_joints=(m, m))
    with pytest.raises(ModelError, match="must hold MovingJoint"):
        SagittalModel(mass=base.mass, inertia=base.inertia, com=base.com, joint=base.joint,
                      length=base.length, heel=base.heel, toe=base.toe, moving_joints=("knee",))
    with pytest.raises(ValueError, match="read-only"):
        m.offset[0] = 1.0
    class UndefinedAbove5:  # a function of the coordinate defined up to 5 only
        def value_and_derivatives(self, x):
            f = np.where(x > 5.0, np.nan, 0.0)
            return f, f, f

    blows_up = MovingJoint("shank_r", "knee_flexion_r", np.zeros(2), np.eye(2),
                           (UndefinedAbove5(), Constant(0.0)))
    model = SagittalModel(mass=base.mass, inertia=base.inertia, com=base.com, joint=base.joint,
                          length=base.length, heel=base.heel, toe=base.toe, moving_joints=(blows_up,))
    q = np.zeros((4, 9))
    q[2, 4] = 10.0
    with pytest.raises(ModelError, match=r"MovingJoint of 'shank_r': its path is not finite at frame 2 "
                                         r"\(knee_flexion_r = 10\)"):
        segment_kinematics(model, q)


def test_second_derivatives_closed_form():
    x = np.linspace(-2.0, 2.0, 41)
    np.testing.assert_array_equal(Constant(3.0).second_derivative(x), 0.0)
    np.testing.assert_array_equal(LinearFunction(3.0, 1.0).second_derivative(x), 0.0)
    poly = PolynomialFunction([0.5, 2.0, -1.0, 0.5])
    np.testing.assert_allclose(poly.second_derivative(x), 3.0 * x + 4.0, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(PolynomialFunction([2.0, 1.0]).second_derivative(x), 0.0)
    scaled = MultiplierFunction(poly, -0.25)
    np.testing.assert_allclose(scaled.second_derivative(x), -0.25 * (3.0 * x + 4.0), rtol=0, atol=1e-13)
    value, slope, curvature = scaled.value_and_derivatives(x)
    np.testing.assert_array_equal(value, scaled.value(x))
    np.testing.assert_array_equal(slope, scaled.derivative(x))
    np.testing.assert_array_equal(curvature, scaled.second_derivative(x))
    # a SimmSpline through a cubic's samples is that cubic; linear beyond its ends
    knots = np.array([-1.0, -0.4, 0.1, 0.5, 1.2])
    spline = SimmSpline(knots, 2 * knots**3 - knots**2 + 0.3)
    inside = np.linspace(-1.0, 1.2, 45)
    np.testing.assert_allclose(spline.second_derivative(inside), 12 * inside - 2, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(spline.second_derivative(np.array([-3.0, 2.0])), 0.0)


def test_simmspline_second_derivative_against_its_values():
    """Central second differences of the values, away from the knots, for splines of every
    end-condition case; the second derivative is continuous at the inner knots (a C² spline)."""
    rng = np.random.default_rng(4)
    for n in (3, 4, 6, 11):
        x = np.sort(rng.uniform(-2.0, 2.0, n)) + np.arange(n) * 1e-2
        spline = SimmSpline(x, rng.normal(size=n))
        mid = np.linspace(x[0], x[-1], 211)
        mid = mid[np.min(np.abs(mid[:, None] - x[None]), axis=1) > 1e-3]
        h = 1e-4
        second = (spline.value(mid + h) - 2 * spline.value(mid) + spline.value(mid - h)) / h**2
        value, slope, curvature = spline.value_and_derivatives(mid)
        np.testing.assert_allclose(curvature, second, rtol=0, atol=1e-5 * max(1.0, np.abs(second).max()))
        np.testing.assert_array_equal(value, spline.value(mid))
        np.testing.assert_array_equal(slope, spline.derivative(mid))
        eps = 1e-9
        inner = x[1:-1]
        np.testing.assert_allclose(spline.second_derivative(inner - eps),
                                   spline.second_derivative(inner + eps), rtol=0,
                                   atol=1e-6 * max(1.0, np.abs(curvature).max()))
