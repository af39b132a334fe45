// Usik mechanochemistry: the exact per-substep integrator of animuscle/usik/reference.py (its
// docstring states the equations), the time loop inside, vectorised over the belly points.
// The caller validates every array; this kernel trusts them.
#pragma once

#include <cstdint>

namespace animuscle {

struct UsikCoefficients {
    double tau_s_up, tau_s_down, tau_a_up, tau_a_down;  // s
    double k_a;     // attachment, 1/s
    double heads;   // H, mM
    double km;      // K_m, mM
    double pool;    // c_N, mM
    double k_r;     // regeneration, 1/s
    double r4;      // r_act k_d0 c*, mM/s
};

struct UsikInputs {
    std::int64_t n_frames;
    std::int64_t n_heads;
    std::int64_t n_points;
    const double* u;            // (n_frames, n_heads) excitation
    const double* fl;           // (n_frames, n_points) f_L
    const double* kd;           // (n_frames, n_points) k_d, 1/s
    const std::int64_t* head;   // (n_points,) each point's head
    double dt;                  // s between frames
    int n_sub;                  // substeps per frame interval
};

// Outputs, frame 0 = the initial state already written by the caller:
// s, a (n_frames, n_heads); c_m, c_am, c_t, c_p, x2, x3, x4 (n_frames, n_points).
struct UsikStates {
    double* s;
    double* a;
    double* c_m;
    double* c_am;
    double* c_t;
    double* c_p;
    double* x2;
    double* x3;
    double* x4;
};

void usik_integrate(const UsikCoefficients& c, const UsikInputs& in, const UsikStates& out);

// e[x_0, ..., x_{n-1}] of exp, from the nodes and their exponentials (n <= 5).
double exp_divided_difference(const double* x, const double* e, int n);

}  // namespace animuscle
