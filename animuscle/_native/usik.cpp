// See usik.hpp and animuscle/usik/reference.py: the same scheme, operation for operation, except
// the point loops' exponential (exp_nonpositive, within 2 ulp of std::exp).
#include "usik.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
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

// exp(x) for x <= 0 from arithmetic alone, so that the point loops vectorise: x = n ln2 + r,
// |r| <= ln2/2 (n by the 1.5 2^52 rounding trick, ln2 split in two, Cody and Waite), e^r by
// its Taylor polynomial to r^13 (truncation below 4e-18), times 2^n built in the exponent
// bits. Within 2 ulp of std::exp for -700 <= x <= 0 (below, the bits trick underflows:
// animuscle.usik.integrate.substeps keeps (k_a + k_d) h <= 700).
inline double exp_nonpositive(double x) {
    const double shifter = 6755399441055744.0;  // 1.5 2^52
    const double t = x * 1.4426950408889634 + shifter;
    const double n = t - shifter;
    const double r = (x - n * 6.93147180369123816490e-01) - n * 1.90821492927058770002e-10;
    double p = 1.0 / 6227020800.0;  // 1/13!
    p = p * r + 1.0 / 479001600.0;
    p = p * r + 1.0 / 39916800.0;
    p = p * r + 1.0 / 3628800.0;
    p = p * r + 1.0 / 362880.0;
    p = p * r + 1.0 / 40320.0;
    p = p * r + 1.0 / 5040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    std::int64_t bits;
    std::memcpy(&bits, &t, sizeof bits);
    bits = (bits - std::int64_t{0x4338000000000000} + 1023) << 52;  // 2^n from t's low bits
    double scale;
    std::memcpy(&scale, &bits, sizeof scale);
    return p * scale;
}

// The points of one head over one substep (see reference.py): pass A the per-point divided
// differences (Newton's recursion with x_k added last, e_ba = e[x_b, x_a] and e_ba0 =
// e[x_b, x_a, 0] from the head) and a flag where x_k lies within kTaylorSpread of a head
// node; those few are redone by the general routine; pass B the update.
struct PointArrays {
    const double *fl0, *fl1, *kd0, *kd1;
    double *cm, *cam, *ct, *cp, *x2, *x3, *x4;
    double *kappa, *dk, *theta, *ek, *d1, *d2, *d3;
    unsigned char* slow;
};

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
int point_pass_a(const UsikCoefficients& c, const HeadStep& g, double h, double f, std::int64_t n,
                 const PointArrays& a) {
    int n_slow = 0;
    const double* __restrict kd0 = a.kd0;
    const double* __restrict kd1 = a.kd1;
    const double* __restrict ct = a.ct;
    double* __restrict theta_out = a.theta;
    double* __restrict dk_out = a.dk;
    double* __restrict kappa_out = a.kappa;
    double* __restrict ek_out = a.ek;
    double* __restrict d1_out = a.d1;
    double* __restrict d2_out = a.d2;
    double* __restrict d3_out = a.d3;
    unsigned char* __restrict slow_out = a.slow;
    const double km = c.km, pool = c.pool, ka = c.k_a, xa = g.xa, xb = g.xb, eb = g.eb;
    const double e_ba = g.e_ba, e_ba0 = g.e_ba0;
#pragma omp simd reduction(+ : n_slow)
    for (std::int64_t p = 0; p < n; ++p) {
        const double kdi = kd0[p] + f * (kd1[p] - kd0[p]);
        const double theta = ct[p] * (km + pool) / (pool * (km + ct[p]));
        const double dk = kdi * theta;
        const double kappa = ka + dk;
        const double xk = -kappa * h;
        const double ek = exp_nonpositive(xk);
        const double db = xk - xb, da = xk - xa;
        const double d1 = (ek - eb) / db;
        const double d2 = (d1 - e_ba) / da;
        const double d3 = (d2 - e_ba0) / xk;
        // no short-circuit (&&): branch-free, so that the loop vectorises
        const int slow = (std::fabs(db) < kTaylorSpread) | (std::fabs(da) < kTaylorSpread) |
                         (-xk < kTaylorSpread);
        theta_out[p] = theta;
        dk_out[p] = dk;
        kappa_out[p] = kappa;
        ek_out[p] = ek;
        d1_out[p] = d1;
        d2_out[p] = d2;
        d3_out[p] = d3;
        slow_out[p] = static_cast<unsigned char>(slow);
        n_slow += slow;
    }
    return n_slow;
}

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void point_pass_b(const UsikCoefficients& c, const HeadStep& g, double h, double f, double er,
                  double pr, std::int64_t n, const PointArrays& a) {
    const double c1 = g.a0 * h, c2 = g.s0 * g.beta * h * h, c3 = g.u * g.alpha * g.beta * (h * h * h);
    const double q4_per_theta = c.r4 * g.int_s;
    const double ka_heads = c.k_a * c.heads, int_a = g.int_a;
    const double* __restrict fl0 = a.fl0;
    const double* __restrict fl1 = a.fl1;
    const double* __restrict d1 = a.d1;
    const double* __restrict d2 = a.d2;
    const double* __restrict d3 = a.d3;
    const double* __restrict ek = a.ek;
    const double* __restrict kappa = a.kappa;
    const double* __restrict dk = a.dk;
    const double* __restrict theta = a.theta;
    double* __restrict cm = a.cm;
    double* __restrict cam = a.cam;
    double* __restrict ct = a.ct;
    double* __restrict cp = a.cp;
    double* __restrict x2 = a.x2;
    double* __restrict x3 = a.x3;
    double* __restrict x4 = a.x4;
#pragma omp simd
    for (std::int64_t p = 0; p < n; ++p) {
        const double fli = fl0[p] + f * (fl1[p] - fl0[p]);
        const double ff = ka_heads * fli;
        const double drive = c1 * d1[p] + c2 * d2[p] + c3 * d3[p];
        const double cam1 = cam[p] * ek[p] + ff * drive;
        const double dy = cam1 - cam[p];
        const double int_y = (ff * int_a - dy) / kappa[p];
        const double q2 = dk[p] * int_y;
        const double q4 = theta[p] * q4_per_theta;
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

void slow_points(const HeadStep& g, double h, std::int64_t n, const PointArrays& a) {
    for (std::int64_t p = 0; p < n; ++p) {
        if (!a.slow[p]) continue;
        const double xk = -a.kappa[p] * h, ek = a.ek[p];
        a.d1[p] = dd2(g.xb, g.eb, xk, ek);
        a.d2[p] = dd3(g.xa, g.ea, g.xb, g.eb, xk, ek);
        a.d3[p] = dd4(0.0, 1.0, g.xa, g.ea, g.xb, g.eb, xk, ek);
    }
}

}  // namespace

void usik_integrate(const UsikCoefficients& c, const UsikInputs& in, const UsikStates& out) {
    const std::int64_t nh = in.n_heads, np = in.n_points;
    const double h = in.dt / in.n_sub;
    const double er = std::exp(-c.k_r * h);
    const double pr = dd2(0.0, 1.0, -c.k_r * h, er);
    // points grouped by head (internal order), back in the caller's order on output
    std::vector<std::int64_t> order(np);
    std::iota(order.begin(), order.end(), std::int64_t{0});
    std::stable_sort(order.begin(), order.end(),
                     [&in](std::int64_t x, std::int64_t y) { return in.head[x] < in.head[y]; });
    const bool identity = std::is_sorted(in.head, in.head + np);  // then order[p] == p
    std::vector<std::int64_t> begin(nh + 1, 0);
    for (std::int64_t p = 0; p < np; ++p) ++begin[in.head[p] + 1];
    for (std::int64_t k = 0; k < nh; ++k) begin[k + 1] += begin[k];
    enum { CM, CAM, CT, CP, X2, X3, X4, FL0, FL1, KD0, KD1, KAPPA, DK, THETA, EK, D1, D2, D3, N_ARR };
    std::vector<double> buf(static_cast<std::size_t>(N_ARR) * np, 0.0);
    auto arr = [&buf, np](int k) { return buf.data() + static_cast<std::size_t>(k) * np; };
    std::vector<unsigned char> slow(np);
    const double* state0[4] = {out.c_m, out.c_am, out.c_t, out.c_p};
    for (int k = 0; k < 4; ++k)
        for (std::int64_t p = 0; p < np; ++p) arr(CM + k)[p] = state0[k][order[p]];
    for (std::int64_t p = 0; p < np; ++p) out.x2[p] = out.x3[p] = out.x4[p] = 0.0;
    std::vector<double> s(out.s, out.s + nh), a(out.a, out.a + nh);
    std::vector<HeadStep> hs(nh);
    double* outs[7] = {out.c_m, out.c_am, out.c_t, out.c_p, out.x2, out.x3, out.x4};
    for (std::int64_t i = 0; i + 1 < in.n_frames; ++i) {
        const double* u0 = in.u + i * nh;
        const double* u1 = u0 + nh;
        const double* src[4] = {in.fl + i * np, in.fl + (i + 1) * np, in.kd + i * np,
                                in.kd + (i + 1) * np};
        for (int k = 0; k < 4; ++k)
            if (identity)
                std::copy(src[k], src[k] + np, arr(FL0 + k));
            else
                for (std::int64_t p = 0; p < np; ++p) arr(FL0 + k)[p] = src[k][order[p]];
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
                const std::int64_t b = begin[k], n = begin[k + 1] - b;
                const PointArrays pa{arr(FL0) + b, arr(FL1) + b, arr(KD0) + b,  arr(KD1) + b,
                                     arr(CM) + b,  arr(CAM) + b, arr(CT) + b,   arr(CP) + b,
                                     arr(X2) + b,  arr(X3) + b,  arr(X4) + b,   arr(KAPPA) + b,
                                     arr(DK) + b,  arr(THETA) + b, arr(EK) + b, arr(D1) + b,
                                     arr(D2) + b,  arr(D3) + b,  slow.data() + b};
                if (point_pass_a(c, g, h, f, n, pa) > 0) slow_points(g, h, n, pa);
                point_pass_b(c, g, h, f, er, pr, n, pa);
            }
        }
        const std::int64_t oh = (i + 1) * nh, op = (i + 1) * np;
        std::copy(s.begin(), s.end(), out.s + oh);
        std::copy(a.begin(), a.end(), out.a + oh);
        for (int k = 0; k < 7; ++k) {
            const double* from = arr(CM + k);
            double* to = outs[k] + op;
            if (identity)
                std::copy(from, from + np, to);
            else
                for (std::int64_t p = 0; p < np; ++p) to[order[p]] = from[p];
        }
    }
}

}  // namespace animuscle
