"""The NumPy reference of the exact per-substep integrator (the C++ kernel does the same).

Within a substep of length h every input is held at its value at the substep's midpoint
(excitation u per head; f_L and k_d per point, linear between frames) and θ(c_T) at the
substep's start. The activation cascade and the cross-bridge state are then linear with
constant coefficients, a chain u → s → a → c_AM with rates α = 1/τ_s, β = 1/τ_a,
κ = k_a + k_d θ, and is solved exactly through divided differences of the exponential
(Opitz's formula for the exponential of a bidiagonal matrix), x_r = −r h:

    s₁    = s₀ e^{x_α} + u α h e[0, x_α]
    a₁    = a₀ e^{x_β} + s₀ β h e[x_α, x_β] + u α β h² e[0, x_α, x_β]
    c_AM₁ = c_AM₀ e^{x_κ} + F (a₀ h e[x_β, x_κ] + s₀ β h² e[x_α, x_β, x_κ]
            + u α β h³ e[0, x_α, x_β, x_κ]),                       F = k_a f_L H
    ∫s dt = s₀ h e[0, x_α] + u α h² e[0, 0, x_α]
    ∫a dt = a₀ h e[0, x_β] + s₀ β h² e[0, x_α, x_β] + u α β h³ e[0, 0, x_α, x_β]
    ∫c_AM dt = (F ∫a dt − Δc_AM) / κ                      (the c_AM equation integrated)

Every divided difference of exp is positive, and so is every term: s, a ∈ [0, 1] and
c_AM ∈ [0, H] without clipping. c_M changes by −Δc_AM (heads conserved to round-off).
The ATP used in the substep is Q = θ (k_d ∫c_AM dt + R₄ ∫s dt) (reactions 2 and 4,
R₄ = r_act k_d0 c*); it enters c_P as a uniform production over the substep (ours: the
rephosphorylation is slow, k_r h = 0.05), c_P₁ = c_P₀ e^{−k_r h} + Q φ₁(−k_r h), the
regenerated amount (reaction 3) is c_P₀ + Q − c_P₁ ≥ 0 and c_T changes by the opposite of
c_P (nucleotides conserved to round-off). c_T stays ≥ 0 when h·g_max (k_d,max H + R₄) ≤ 1,
g_max = (K_m + c_N) / (c_N K_m), which :func:`animuscle.usik.integrate.substeps` ensures.

Divided differences (:func:`exp_divided_difference`): nodes sorted, Newton's table; a
range of nodes closer than 0.1 is summed as its Taylor series about its smallest node
(all terms positive), wider ranges by the recursion (at most 3 digits lost over 4 nodes).
The three per-point differences add x_k to the head's table (:func:`_point_differences`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TAYLOR_SPREAD", "exp_divided_difference", "integrate_reference"]

TAYLOR_SPREAD = 0.1      # ranges of nodes narrower than this use the Taylor series
_TAYLOR_TERMS = 14       # 0.1^14 / 14! is far below round-off
_INV_FACT = np.array([1.0 / math.factorial(k) for k in range(_TAYLOR_TERMS + 4)])


def _taylor(x: np.ndarray, i: int, k: int) -> np.ndarray:
    """Σ_q h_q(d)/(q + k)! for the nodes x[i..i+k] (sorted), d_j = x_j − x_i ≥ 0."""
    hq = [np.ones_like(x[0])] + [np.zeros_like(x[0]) for _ in range(_TAYLOR_TERMS)]
    for j in range(i + 1, i + k + 1):
        d = x[j] - x[i]
        for q in range(1, _TAYLOR_TERMS + 1):
            hq[q] = hq[q] + d * hq[q - 1]
    out = np.zeros_like(x[0])
    for q in range(_TAYLOR_TERMS, -1, -1):
        out = out + hq[q] * _INV_FACT[q + k]
    return out


def exp_divided_difference(nodes, exps) -> np.ndarray:
    """e[x_0, ..., x_n] for arrays of nodes (n + 1, ...) and their exponentials (n + 1, ...)."""
    x = np.asarray(nodes, dtype=np.float64)
    e = np.asarray(exps, dtype=np.float64)
    order = np.argsort(x, axis=0, kind="stable")
    x = np.take_along_axis(x, order, axis=0)
    t = list(np.take_along_axis(e, order, axis=0))
    e0 = list(t)
    n = x.shape[0]
    for k in range(1, n):
        for i in range(n - k):
            span = x[i + k] - x[i]
            narrow = span < TAYLOR_SPREAD
            rec = (t[i + 1] - t[i]) / np.where(narrow, 1.0, span)
            t[i] = np.where(narrow, e0[i] * _taylor(x, i, k), rec) if np.any(narrow) else rec
    return t[0]


def _dd(*pairs):
    nodes, exps = zip(*pairs, strict=True)
    return exp_divided_difference(np.broadcast_arrays(*nodes), np.broadcast_arrays(*exps))


def _point_differences(xa, ea, xb, eb, e_ba, e_ba0, xk, ek):
    """e[x_b, x_k], e[x_a, x_b, x_k], e[0, x_a, x_b, x_k] (per point): Newton's recursion with
    x_k added last, e_ba = e[x_b, x_a] and e_ba0 = e[x_b, x_a, 0] known, where x_k is at least
    TAYLOR_SPREAD from every other node; :func:`exp_divided_difference` elsewhere."""
    db, da = xk - xb, xk - xa
    fast = (np.abs(db) >= TAYLOR_SPREAD) & (np.abs(da) >= TAYLOR_SPREAD) & (-xk >= TAYLOR_SPREAD)
    with np.errstate(divide="ignore", invalid="ignore"):
        d1 = (ek - eb) / db
        d2 = (d1 - e_ba) / da
        d3 = (d2 - e_ba0) / xk
    if not fast.all():
        slow = ~fast
        z = (0.0, 1.0)
        sa, sea, sb, seb, sk, sek = (x[slow] for x in (xa, ea, xb, eb, xk, ek))
        d1[slow] = _dd((sb, seb), (sk, sek))
        d2[slow] = _dd((sa, sea), (sb, seb), (sk, sek))
        d3[slow] = _dd(z, (sa, sea), (sb, seb), (sk, sek))
    return d1, d2, d3


def integrate_reference(coefficients: dict, u, fl, kd, point_head, dt: float, n_sub: int,
                        initial: dict) -> dict:
    """Integrate every frame interval in ``n_sub`` exact substeps (see the module docstring).

    coefficients : {tau_s_up, tau_s_down, tau_a_up, tau_a_down, k_a, heads, km, pool, k_r,
        r4} (floats; r4 = r_act k_d0 c*).
    u : (n, H) excitation per head; fl, kd : (n, P) f_L and k_d (1/s) per point;
    point_head : (P,) int, each point's head; dt : s between frames; initial : {s, a (H,),
    c_m, c_am, c_t, c_p (P,)}.

    Returns {s, a (n, H); c_m, c_am, c_t, c_p, x2, x3, x4 (n, P)}, frame 0 the initial
    state; x2, x3, x4 the amounts (mM) of reactions 2, 3, 4 since frame 0.
    """
    c = coefficients
    n = u.shape[0]
    h = dt / n_sub
    ka, heads, km, pool, kr, r4 = (c["k_a"], c["heads"], c["km"], c["pool"], c["k_r"], c["r4"])
    er = math.exp(-kr * h)
    pr = float(_dd((0.0, 1.0), (-kr * h, er)))
    s, a = (np.array(initial[k], dtype=np.float64) for k in ("s", "a"))
    cm, cam, ct, cp = (np.array(initial[k], dtype=np.float64) for k in ("c_m", "c_am", "c_t", "c_p"))
    x2, x3, x4 = np.zeros_like(cam), np.zeros_like(cam), np.zeros_like(cam)
    names = ("s", "a", "c_m", "c_am", "c_t", "c_p", "x2", "x3", "x4")
    out = {k: np.empty((n,) + (s.shape if k in ("s", "a") else cam.shape)) for k in names}
    for k, v in zip(names, (s, a, cm, cam, ct, cp, x2, x3, x4), strict=True):
        out[k][0] = v
    ph = np.asarray(point_head)
    for i in range(n - 1):
        for j in range(n_sub):
            f = (j + 0.5) / n_sub
            uu = u[i] + f * (u[i + 1] - u[i])
            fli = fl[i] + f * (fl[i + 1] - fl[i])
            kdi = kd[i] + f * (kd[i + 1] - kd[i])
            up = uu > s
            alpha = 1.0 / np.where(up, c["tau_s_up"], c["tau_s_down"])
            beta = 1.0 / np.where(up, c["tau_a_up"], c["tau_a_down"])
            xa, xb = -alpha * h, -beta * h
            ea, eb = np.exp(xa), np.exp(xb)
            z = (0.0, 1.0)
            d0a = _dd(z, (xa, ea))
            d00a = _dd(z, z, (xa, ea))
            d0b = _dd(z, (xb, eb))
            dab = _dd((xa, ea), (xb, eb))
            d0ab = _dd(z, (xa, ea), (xb, eb))
            d00ab = _dd(z, z, (xa, ea), (xb, eb))
            int_s = s * h * d0a + uu * alpha * h * h * d00a
            int_a = a * h * d0b + s * beta * h * h * d0ab + uu * alpha * beta * h ** 3 * d00ab
            s1 = s * ea + uu * alpha * h * d0a
            a1 = a * eb + s * beta * h * dab + uu * alpha * beta * h * h * d0ab
            # per point
            sp, ap, up_ = s[ph], a[ph], uu[ph]
            al, be = alpha[ph], beta[ph]
            xap, eap, xbp, ebp = xa[ph], ea[ph], xb[ph], eb[ph]
            theta = ct * (km + pool) / (pool * (km + ct))
            dk = kdi * theta
            kappa = ka + dk
            xk = -kappa * h
            ek = np.exp(xk)
            ff = (ka * heads) * fli
            d1, d2, d3 = _point_differences(xap, eap, xbp, ebp, dab[ph], d0ab[ph], xk, ek)
            drive = ap * h * d1 + sp * be * h * h * d2 + up_ * al * be * h ** 3 * d3
            cam1 = cam * ek + ff * drive
            dy = cam1 - cam
            int_y = (ff * int_a[ph] - dy) / kappa
            q2 = dk * int_y
            q4 = theta * r4 * int_s[ph]
            q = q2 + q4
            cp1 = cp * er + q * pr
            q3 = cp + q - cp1
            cm = cm - dy
            cam = cam1
            ct = ct - q + q3
            cp = cp1
            x2, x3, x4 = x2 + q2, x3 + q3, x4 + q4
            s, a = s1, a1
        for k, v in zip(names, (s, a, cm, cam, ct, cp, x2, x3, x4), strict=True):
            out[k][i + 1] = v
    return out
