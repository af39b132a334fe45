// See usik.hpp and animuscle/usik/reference.py (the same operations in the same order).
#include "usik.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace animuscle {

namespace {

constexpr double kTaylorSpread = 0.1;  // reference.TAYLOR_SPREAD
constexpr int kTaylorTerms = 14;

struct InverseFactorials {
    double v[kTaylorTerms + 4];
    InverseFactorials() {
        v[0] = 1.0;
        for (int k = 1; k < kTaylorTerms + 4; ++k) v[k] = v[k - 1] / k;
    }
};
const InverseFactorials kInvFact;

// sum_q h_q(d) / (q + k)!, d_j = x_j - x_i over the sorted nodes x[i..i+k]
double taylor(const double* x, int i, int k) {
    double hq[kTaylorTerms + 1] = {1.0};
    for (int j = i + 1; j <= i + k; ++j) {
        const double d = x[j] - x[i];
        for (int q = 1; q <= kTaylorTerms; ++q) hq[q] = hq[q] + d * hq[q - 1];
    }
    double out = 0.0;
    for (int q = kTaylorTerms; q >= 0; --q) out = out + hq[q] * kInvFact.v[q + k];
    return out;
}

}  // namespace

double exp_divided_difference(const double* xin, const double* ein, int n) {
    double x[5], e[5], t[5];
    int order[5];
    for (int i = 0; i < n; ++i) order[i] = i;
    std::stable_sort(order, order + n, [xin](int a, int b) { return xin[a] < xin[b]; });
    for (int i = 0; i < n; ++i) {
        x[i] = xin[order[i]];
        e[i] = ein[order[i]];
        t[i] = e[i];
    }
    for (int k = 1; k < n; ++k) {
        for (int i = 0; i + k < n; ++i) {
            const double span = x[i + k] - x[i];
            t[i] = span < kTaylorSpread ? e[i] * taylor(x, i, k) : (t[i + 1] - t[i]) / span;
        }
    }
    return t[0];
}

namespace {

double dd2(double x0, double e0, double x1, double e1) {
    const double x[2] = {x0, x1}, e[2] = {e0, e1};
    return exp_divided_difference(x, e, 2);
}
double dd3(double x0, double e0, double x1, double e1, double x2, double e2) {
    const double x[3] = {x0, x1, x2}, e[3] = {e0, e1, e2};
    return exp_divided_difference(x, e, 3);
}
double dd4(double x0, double e0, double x1, double e1, double x2, double e2, double x3, double e3) {
    const double x[4] = {x0, x1, x2, x3}, e[4] = {e0, e1, e2, e3};
    return exp_divided_difference(x, e, 4);
}

struct HeadStep {
    double u, alpha, beta, xa, xb, ea, eb, s0, a0, int_s, int_a;
    double e_ba, e_ba0;  // e[x_b, x_a], e[x_b, x_a, 0]
};

// e[x_b, x_k], e[x_a, x_b, x_k], e[0, x_a, x_b, x_k]: Newton's recursion with x_k last when
// x_k is at least kTaylorSpread from each head node (reference._point_differences), else the
// general routine.
inline void point_differences(const HeadStep& g, double xk, double ek, double* d1, double* d2,
                              double* d3) {
    const double db = xk - g.xb, da = xk - g.xa;
    if (std::fabs(db) >= kTaylorSpread && std::fabs(da) >= kTaylorSpread && -xk >= kTaylorSpread) {
        *d1 = (ek - g.eb) / db;
        *d2 = (*d1 - g.e_ba) / da;
        *d3 = (*d2 - g.e_ba0) / xk;
    } else {
        *d1 = dd2(g.xb, g.eb, xk, ek);
        *d2 = dd3(g.xa, g.ea, g.xb, g.eb, xk, ek);
        *d3 = dd4(0.0, 1.0, g.xa, g.ea, g.xb, g.eb, xk, ek);
    }
}

}  // namespace

void usik_integrate(const UsikCoefficients& c, const UsikInputs& in, const UsikStates& out) {
    const std::int64_t nh = in.n_heads, np = in.n_points;
    const double h = in.dt / in.n_sub;
    const double er = std::exp(-c.k_r * h);
    const double pr = dd2(0.0, 1.0, -c.k_r * h, er);
    std::vector<double> s(out.s, out.s + nh), a(out.a, out.a + nh);
    std::vector<double> cm(out.c_m, out.c_m + np), cam(out.c_am, out.c_am + np);
    std::vector<double> ct(out.c_t, out.c_t + np), cp(out.c_p, out.c_p + np);
    std::vector<double> x2(np, 0.0), x3(np, 0.0), x4(np, 0.0);
    std::vector<HeadStep> hs(nh);
    for (std::int64_t p = 0; p < np; ++p) out.x2[p] = out.x3[p] = out.x4[p] = 0.0;
    for (std::int64_t i = 0; i + 1 < in.n_frames; ++i) {
        const double* u0 = in.u + i * nh;
        const double* u1 = u0 + nh;
        const double* fl0 = in.fl + i * np;
        const double* fl1 = fl0 + np;
        const double* kd0 = in.kd + i * np;
        const double* kd1 = kd0 + np;
        for (int j = 0; j < in.n_sub; ++j) {
            const double f = (j + 0.5) / in.n_sub;
            for (std::int64_t k = 0; k < nh; ++k) {
                HeadStep& g = hs[k];
                g.u = u0[k] + f * (u1[k] - u0[k]);
                const bool up = g.u > s[k];
                g.alpha = 1.0 / (up ? c.tau_s_up : c.tau_s_down);
                g.beta = 1.0 / (up ? c.tau_a_up : c.tau_a_down);
                g.xa = -g.alpha * h;
                g.xb = -g.beta * h;
                g.ea = std::exp(g.xa);
                g.eb = std::exp(g.xb);
                const double d0a = dd2(0.0, 1.0, g.xa, g.ea);
                const double d00a = dd3(0.0, 1.0, 0.0, 1.0, g.xa, g.ea);
                const double d0b = dd2(0.0, 1.0, g.xb, g.eb);
                const double dab = dd2(g.xa, g.ea, g.xb, g.eb);
                const double d0ab = dd3(0.0, 1.0, g.xa, g.ea, g.xb, g.eb);
                const double d00ab = dd4(0.0, 1.0, 0.0, 1.0, g.xa, g.ea, g.xb, g.eb);
                g.e_ba = dab;
                g.e_ba0 = d0ab;
                g.s0 = s[k];
                g.a0 = a[k];
                g.int_s = g.s0 * h * d0a + g.u * g.alpha * h * h * d00a;
                g.int_a = g.a0 * h * d0b + g.s0 * g.beta * h * h * d0ab +
                          g.u * g.alpha * g.beta * (h * h * h) * d00ab;
                s[k] = g.s0 * g.ea + g.u * g.alpha * h * d0a;
                a[k] = g.a0 * g.eb + g.s0 * g.beta * h * dab + g.u * g.alpha * g.beta * h * h * d0ab;
            }
            for (std::int64_t p = 0; p < np; ++p) {
                const HeadStep& g = hs[in.head[p]];
                const double fli = fl0[p] + f * (fl1[p] - fl0[p]);
                const double kdi = kd0[p] + f * (kd1[p] - kd0[p]);
                const double theta = ct[p] * (c.km + c.pool) / (c.pool * (c.km + ct[p]));
                const double dk = kdi * theta;
                const double kappa = c.k_a + dk;
                const double xk = -kappa * h;
                const double ek = std::exp(xk);
                const double ff = c.k_a * fli * c.heads;
                double d1, d2, d3;
                point_differences(g, xk, ek, &d1, &d2, &d3);
                const double drive = g.a0 * h * d1 + g.s0 * g.beta * h * h * d2 +
                                     g.u * g.alpha * g.beta * (h * h * h) * d3;
                const double cam1 = cam[p] * ek + ff * drive;
                const double dy = cam1 - cam[p];
                const double int_y = (ff * g.int_a - dy) / kappa;
                const double q2 = dk * int_y;
                const double q4 = theta * c.r4 * g.int_s;
                const double q = q2 + q4;
                const double cp1 = cp[p] * er + q * pr;
                const double q3 = cp[p] + q - cp1;
                cm[p] = cm[p] - dy;
                cam[p] = cam1;
                ct[p] = ct[p] - q + q3;
                cp[p] = cp1;
                x2[p] = x2[p] + q2;
                x3[p] = x3[p] + q3;
                x4[p] = x4[p] + q4;
            }
        }
        const std::int64_t oh = (i + 1) * nh, op = (i + 1) * np;
        std::copy(s.begin(), s.end(), out.s + oh);
        std::copy(a.begin(), a.end(), out.a + oh);
        std::copy(cm.begin(), cm.end(), out.c_m + op);
        std::copy(cam.begin(), cam.end(), out.c_am + op);
        std::copy(ct.begin(), ct.end(), out.c_t + op);
        std::copy(cp.begin(), cp.end(), out.c_p + op);
        std::copy(x2.begin(), x2.end(), out.x2 + op);
        std::copy(x3.begin(), x3.end(), out.x3 + op);
        std::copy(x4.begin(), x4.end(), out.x4 + op);
    }
}

}  // namespace animuscle
