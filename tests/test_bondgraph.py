"""The bond-graph engine against independent oracles.

Closed-form responses (mass-spring-damper, series RLC built node by node), energy
conservation and power balance of a conservative graph, central differences for the
linearisation, and causality errors that name the bonds.
"""

import numpy as np
import pytest

from animuscle import AnimuscleError, ModelError
from animuscle.bondgraph import (
    GY,
    INPUT,
    MTF,
    TF,
    AlgebraicLoopError,
    BondGraph,
    BondGraphError,
    C,
    CausalityError,
    DifferentialCausalityError,
    Effort,
    Flow,
    I,
    Integrator,
    One,
    R,
    Se,
    Sf,
    Signal,
    SignalOf,
    State,
    StateEquations,
    Zero,
    bode,
    bond_values,
    draw,
    linearise,
    simulate,
    to_text,
)

TIGHT = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-14}


def underdamped(t, m, b, k, force, x0, v0):
    """x(t) of m x'' + b x' + k x = force (constant), closed form."""
    alpha = b / (2 * m)
    wd = np.sqrt(k / m - alpha**2)
    xs = force / k
    A = x0 - xs
    B = (v0 + alpha * A) / wd
    x = xs + np.exp(-alpha * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))
    v = np.exp(-alpha * t) * ((B * wd - alpha * A) * np.cos(wd * t)
                              - (A * wd + alpha * B) * np.sin(wd * t))
    return x, v


# ----------------------------------------------------------------------------- closed forms

def mass_spring_damper(m, b, k, force):
    g = BondGraph("msd")
    g.add(Se("F", force), One("v"), I("m", m), C("k", 1 / k), R("b", b))
    g.connect("F", "v")
    for el in ("m", "k", "b"):
        g.connect("v", el)
    return StateEquations(g, outputs={"x": State("k"), "v": Flow("m")})


def test_mass_spring_damper_matches_closed_form():
    m, b, k, F = 2.0, 3.0, 50.0, 4.0
    eq = mass_spring_damper(m, b, k, F)
    x0, v0 = 0.05, -0.3
    t = np.linspace(0, 10, 501)
    sim = simulate(eq, {"k": x0, "m": m * v0}, (0, 10), t_eval=t, **TIGHT)
    x, v = underdamped(t, m, b, k, F, x0, v0)
    scale = np.abs(x).max()
    assert np.abs(sim.output("x") - x).max() <= 1e-8 * scale
    assert np.abs(sim.output("v") - v).max() <= 1e-8 * np.abs(v).max()


def series_rlc_by_nodes(Rv, L, Cv, V):
    """Series RLC built the circuit way: nodes are 0-junctions, elements sit on
    1-junctions between them, the ground node is dropped. Bonds point along the current."""
    g = BondGraph("rlc")
    g.add(Se("V", V), Zero("n1"), One("iR"), R("R", Rv), Zero("n2"), One("iL"), I("L", L),
          Zero("n3"), One("iC"), C("C", Cv), One("i_source"))
    # source between ground and n1
    g.chain("V", "i_source", "n1")
    g.chain("n1", "iR", "n2")
    g.connect("iR", "R")
    g.chain("n2", "iL", "n3")
    g.connect("iL", "L")
    g.chain("n3", "iC")
    g.connect("iC", "C")
    return StateEquations(g, outputs={"q": State("C"), "i": Flow("L"), "vC": Effort("C")})


def test_series_rlc_matches_closed_form():
    Rv, L, Cv, V = 0.8, 0.5, 0.02, 12.0
    eq = series_rlc_by_nodes(Rv, L, Cv, V)
    assert set(eq.state_names) == {"C", "L"}
    q0, i0 = 0.01, 0.2
    t = np.linspace(0, 10, 801)
    sim = simulate(eq, {"C": q0, "L": L * i0}, (0, 10), t_eval=t, **TIGHT)
    q, i = underdamped(t, L, Rv, 1 / Cv, V, q0, i0)
    assert np.abs(sim.output("q") - q).max() <= 1e-8 * np.abs(q).max()
    assert np.abs(sim.output("i") - i).max() <= 1e-8 * np.abs(i).max()
    assert np.allclose(sim.output("vC"), sim.output("q") / Cv, rtol=1e-14)


def test_overdamped_and_sinusoidal_source():
    # m x'' + b x' + k x = A sin(w t): steady-state amplitude A / |k - m w^2 + i b w|
    m, b, k, A, w = 1.0, 4.0, 9.0, 2.0, 1.3
    g = BondGraph()
    g.add(Se("F", lambda view, t: A * np.sin(w * t)), One("v"), I("m", m), C("k", 1 / k),
          R("b", b))
    g.chain("F", "v", "m")
    g.connect("v", "k")
    g.connect("v", "b")
    eq = StateEquations(g, outputs={"x": State("k")})
    H = 1 / (k - m * w**2 + 1j * b * w)
    x0 = (A * H * np.exp(0j)).imag          # start exactly on the periodic solution
    v0 = (A * H * 1j * w).imag
    t = np.linspace(0, 10, 201)
    sim = simulate(eq, {"k": x0, "m": m * v0}, (0, 10), t_eval=t, **TIGHT)
    x = (A * H * np.exp(1j * w * t)).imag
    assert np.abs(sim.output("x") - x).max() <= 1e-8 * np.abs(x).max()


# ----------------------------------------------------------------------------- conservation

def lossless_graph() -> BondGraph:
    """Three inertias and three compliances through a 0-junction, a transformer and a
    gyrator: no resistor, no source."""
    g = BondGraph("lossless")
    g.add(One("a"), I("m1", 1.0), C("k1", 0.5), Zero("b"), C("k2", 0.2), TF("tf", 2.0),
          One("c"), I("m2", 3.0), GY("gy", 1.5), One("d"), I("L", 0.7), C("cap", 0.4))
    g.connect("a", "m1")
    g.connect("a", "k1")
    g.chain("a", "b", "k2")
    g.chain("b", "tf", "c", "m2")
    g.chain("c", "gy", "d", "L")
    g.connect("d", "cap")
    return g


def conservative_graph():
    return StateEquations(lossless_graph())


def test_conservative_graph_keeps_energy_and_balances_power():
    eq = conservative_graph()
    assert eq.n_states == 6
    x0 = eq.state_vector({"m1": 0.7, "k1": -0.2, "k2": 0.3, "m2": -0.4, "L": 0.25, "cap": 0.1})
    t = np.linspace(0, 10, 2001)
    sim = simulate(eq, x0, (0, 10), t_eval=t, **TIGHT)
    H = eq.stored_energy(sim.x.T)
    drift = np.abs(H - H[0]).max() / H[0]
    assert drift <= 1e-8, drift
    values = bond_values(eq, sim)
    labels, residual = eq.power_balance(values)
    _, scale = eq.power_scale(values)
    assert {"1:a", "0:b", "TF:tf", "1:c", "GY:gy", "1:d"} == set(labels)
    assert np.all(np.abs(residual) <= 1e-12 * (1 + scale))
    # and energy changes only through the storage ports: dH/dt = sum of power into them
    assert np.allclose(np.gradient(H, t), 0, atol=1e-8 * H[0])


def test_storage_power_equals_energy_rate():
    """dH/dt from the chain rule equals the power delivered by the source into the graph."""
    eq = mass_spring_damper(2.0, 3.0, 50.0, 4.0)
    x = np.array([[0.05, -0.02], [0.4, 1.0]])   # two instants in a batch
    vals = eq.evaluate(0.0, x)
    dHdx = np.array([x[0] * 50.0, x[1] / 2.0])
    dH = (dHdx * vals.derivative).sum(axis=0)
    p_source = vals.power[0]                     # Se -> v
    p_damper = vals.power[3]                     # v -> b
    assert np.allclose(dH, p_source - p_damper, rtol=1e-14)


# ----------------------------------------------------------------------------- linearise

def nonlinear_graph():
    """A driven pendulum on an MTF, a cubic damper in conductance, a hardening spring."""
    g = BondGraph("nonlinear")
    g.add(Se("tau", INPUT), One("joint"), I("J", 0.8),
          C("gravity", law=lambda q, view, t: -3.0 * np.sin(q)),
          MTF("arm", lambda view, t: 0.3 + 0.1 * np.cos(view.state("gravity"))),
          Zero("tendon"), C("spring", law=lambda q, view, t: 40 * q + 300 * q**3),
          One("fibre"), R("damper", law=lambda f, view, t: 5 * f + 2 * f**3),
          Se("drive", lambda view, t: 1.5 * np.sin(2 * t)))
    g.chain("tau", "joint", "J")
    g.connect("joint", "gravity")
    g.chain("joint", "arm", "tendon", "spring")
    g.chain("tendon", "fibre", "damper")
    g.connect("fibre", "drive")
    return StateEquations(g, outputs={"angle": State("gravity"), "force": Effort("tendon")})


def central(fun, z0, h=1e-6):
    cols = []
    for j in range(z0.size):
        dz = np.zeros_like(z0)
        dz[j] = h * (1 + abs(z0[j]))
        cols.append((fun(z0 + dz) - fun(z0 - dz)) / (2 * dz[j]))
    return np.array(cols).T


def test_linearise_matches_central_differences():
    eq = nonlinear_graph()
    assert eq.causality.resistors == {"damper": "conductance"}
    rng = np.random.default_rng(5)
    for _ in range(3):
        x0 = rng.normal(size=eq.n_states) * 0.5
        u0 = rng.normal(size=eq.n_inputs)
        t0 = float(rng.uniform(0, 3))
        lin = linearise(eq, x0, u0, t0)
        A = central(lambda x, t0=t0, u0=u0: eq.rhs(t0, x, u0), x0)
        B = central(lambda u, t0=t0, x0=x0: eq.rhs(t0, x0, u), u0)
        Cm = central(lambda x, t0=t0, u0=u0: eq.outputs(t0, x, u0), x0)
        D = central(lambda u, t0=t0, x0=x0: eq.outputs(t0, x0, u), u0)
        for got, want in ((lin.A, A), (lin.B, B), (lin.C, Cm), (lin.D, D)):
            assert np.abs(got - want).max() <= 1e-6 * (1 + np.abs(want).max())
        fd = linearise(eq, x0, u0, t0, method="central")
        assert np.allclose(fd.A, lin.A, atol=1e-6 * (1 + np.abs(lin.A).max()))


def test_linear_graph_matrices_are_exact():
    m, b, k = 2.0, 3.0, 50.0
    g = BondGraph()
    g.add(Se("F"), One("v"), I("m", m), C("k", 1 / k), R("b", b))
    g.connect("F", "v")
    for el in ("m", "k", "b"):
        g.connect("v", el)
    eq = StateEquations(g, outputs={"x": State("k")})
    lin = linearise(eq)
    assert eq.state_names == ("k", "m") and eq.input_names == ("F",)
    np.testing.assert_allclose(lin.A, [[0, 1 / m], [-k, -b / m]], rtol=1e-15)
    np.testing.assert_allclose(lin.B, [[0], [1]], rtol=1e-15)
    np.testing.assert_allclose(lin.C, [[1, 0]], rtol=1e-15)
    _, mag, phase = bode(lin, "F", "x", w=np.array([1e-3, np.sqrt(k / m)]))
    assert mag[0] == pytest.approx(20 * np.log10(1 / k), abs=1e-6)
    assert phase[1] == pytest.approx(-90, abs=1e-6)
    assert lin.is_stable


# ----------------------------------------------------------------------------- causality

def test_two_effort_sources_on_a_zero_junction_conflict():
    g = BondGraph()
    g.add(Se("a", 1.0), Se("b", 2.0), Zero("node"), R("r", 1.0))
    g.connect("a", "node")
    g.connect("b", "node")
    g.connect("node", "r")
    with pytest.raises(CausalityError) as err:
        StateEquations(g)
    assert "bond 0 (Se:a -> 0:node)" in str(err.value)
    assert "bond 1 (Se:b -> 0:node)" in str(err.value)
    assert isinstance(err.value, ModelError) and isinstance(err.value, AnimuscleError)


def test_rigidly_coupled_inertias_need_differential_causality():
    g = BondGraph()
    g.add(Se("F", 1.0), One("v"), I("m1", 1.0), TF("lever", 2.0), One("w"), I("m2", 1.0))
    g.chain("F", "v", "m1")
    g.chain("v", "lever", "w", "m2")
    with pytest.raises(DifferentialCausalityError, match=r"I:m2 on bond \d+ \(1:w -> I:m2\)"):
        StateEquations(g)


def test_spring_in_series_with_an_effort_source_needs_differential_causality():
    g = BondGraph()
    g.add(Se("F", 1.0), Zero("f"), C("k", 1.0), One("v"), I("m", 1.0))
    g.chain("F", "f", "k")
    g.chain("f", "v", "m")
    with pytest.raises(DifferentialCausalityError, match=r"C:k on bond"):
        StateEquations(g)


def test_algebraic_loop_is_reported():
    """A resistor in parallel with a resistor-capacitor branch: the efforts of r1 and r2
    depend on each other with no state between them (a zero-order causal path)."""
    g = BondGraph()
    g.add(Sf("s", 1.0), Zero("n"), R("r1", 1.0), One("j"), R("r2", 2.0), C("c", 1.0),
          Zero("m"), R("r3", 3.0))
    g.chain("s", "n", "r1")
    g.chain("n", "j", "r2")
    g.chain("j", "m", "c")
    g.connect("m", "r3")
    eq = StateEquations(g)   # causality itself is complete
    with pytest.raises(AlgebraicLoopError, match=r"bond 3 \(1:j -> R:r2\).*bond 1 \(0:n -> R:r1\)"):
        eq.rhs(0.0, np.array([0.5]))


def test_unknown_names_and_bad_ports_are_clear():
    g = BondGraph("g")
    g.add(One("v"), I("m", 1.0))
    with pytest.raises(BondGraphError, match="no element 'nope'"):
        g.connect("v", "nope")
    g.connect("v", "m")
    with pytest.raises(BondGraphError, match="needs 1 bond"):
        g2 = BondGraph()
        g2.add(C("k", 1.0))
        StateEquations(g2)
    with pytest.raises(BondGraphError, match="compliance must be positive"):
        C("k", -1.0)
    with pytest.raises(BondGraphError, match="exactly one of"):
        R("r")


# ----------------------------------------------------------------------------- modules

def oscillator(m, k):
    mod = BondGraph("oscillator")
    mod.add(One("v"), I("m", m), C("k", 1 / k))
    mod.connect("v", "m")
    mod.connect("v", "k")
    mod.expose("body", "v")
    return mod


def test_modules_compose_through_ports():
    """Two oscillator modules coupled by a spring equal the hand-built flat graph."""
    g = BondGraph("pair")
    g.add_module("left", oscillator(1.0, 10.0))
    g.add_module("right", oscillator(2.0, 20.0))
    g.add(Zero("coupling"), C("kc", 1 / 5.0))
    g.connect("left.body", "coupling")
    g.connect("coupling", "right.body")
    g.connect("coupling", "kc")
    eq = StateEquations(g)
    assert eq.state_names == ("kc", "left.k", "right.k", "left.m", "right.m")
    lin = linearise(eq)
    # oracle: the flat two-mass chain
    #   q_kc' = v1 - v2, q1' = v1, q2' = v2
    #   p1' = -10 q1 - 5 q_kc, p2' = -20 q2 + 5 q_kc
    A = np.array([[0, 0, 0, 1 / 1.0, -1 / 2.0],
                  [0, 0, 0, 1 / 1.0, 0],
                  [0, 0, 0, 0, 1 / 2.0],
                  [-5, -10, 0, 0, 0],
                  [5, 0, -20, 0, 0]])
    np.testing.assert_allclose(lin.A, A, atol=1e-14)


def test_signal_inputs_bind_and_free_inputs_become_u():
    mod = BondGraph("driven")
    mod.declare_input("force", "N")
    mod.add(Se("push", lambda view, t: view.input("force")), One("v"), I("m", 1.0),
            R("b", 1.0))
    mod.chain("push", "v", "m")
    mod.connect("v", "b")
    mod.expose("body", "v")

    free = StateEquations(mod)
    assert free.input_names == ("force",)
    assert free.rhs(0.0, np.array([0.0]), np.array([3.0]))[0] == pytest.approx(3.0)

    top = BondGraph("top")
    top.add_module("a", mod)
    top.add(Integrator("clock", lambda view, t: 1.0),
            Signal("cmd", lambda view, t: 2.0 * view.state("clock")), C("wall", 1.0))
    top.connect("a.body", "wall")
    top.bind("a", "force", lambda view, t: view.signal("cmd"))
    eq = StateEquations(top, outputs={"cmd": SignalOf("cmd")})
    assert eq.input_names == ()
    x = eq.state_vector({"clock": 1.5})
    assert eq.rhs(0.0, x)[eq.state_index("a.m")] == pytest.approx(3.0)
    with pytest.raises(BondGraphError, match="no signal input 'torque'"):
        top.bind("a", "torque", lambda v, t: 0)


def test_text_and_png(tmp_path):
    eq = conservative_graph()
    text = to_text(eq)
    assert "6 states" in text and "GY:gy" in text and text.count("-->") == len(eq.graph.bonds)
    out = draw(eq, tmp_path / "g.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
