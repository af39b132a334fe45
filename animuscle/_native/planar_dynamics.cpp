#include "planar_dynamics.hpp"

#include <algorithm>
#include <vector>

namespace animuscle {

namespace {

inline double cross(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }

}  // namespace

void planar_inverse_dynamics(const PlanarTree& t, const MassProperties& masses,
                             double gravity, const ExternalLoads& loads, std::int64_t n_frames,
                             const double* q, const double* qd, const double* qdd,
                             const JointPaths& paths, double* tau) {
    const int ns = t.n_segments, nq = t.n_coordinates;
    const PlanarForwardPass pass(t);
    const auto& entries = pass.entries();
    // The kinematics of one block of frames at a time, so that they stay in cache.
    constexpr std::int64_t block = PlanarForwardPass::block;
    const std::size_t one = static_cast<std::size_t>(block * ns), two = 2 * one;
    std::vector<double> angle(one), cos(one), sin(one), omega(one), alpha(one);
    std::vector<double> origin(two), origin_vel(two), origin_acc(two);
    std::vector<double> com(two), com_vel(two), com_acc(two);
    const KinematicsArrays kin{angle.data(),      cos.data(),        sin.data(),
                               omega.data(),      alpha.data(),      origin.data(),
                               origin_vel.data(), origin_acc.data(), com.data(),
                               com_vel.data(),    com_acc.data()};
    std::vector<double> fx(ns), fy(ns), torque(ns);
    const bool moving = t.joint_coordinate != nullptr;
    std::vector<double> jx(moving ? ns : 0), jy(moving ? ns : 0);  // joint forces on each segment
    for (std::int64_t n0 = 0; n0 < n_frames; n0 += block) {
        const std::int64_t m = std::min(block, n_frames - n0);
        const JointPaths block_paths{moving ? paths.path + n0 * ns * 6 : nullptr};
        pass.run(m, q + n0 * nq, qd + n0 * nq, qdd + n0 * nq, block_paths, kin);
        for (std::int64_t f = 0; f < m; ++f) {
            const std::int64_t n = n0 + f;
            const double* o = kin.origin + f * ns * 2;
            const double* c = kin.com + f * ns * 2;
            const double* ca = kin.com_acc + f * ns * 2;
            const double* al = kin.alpha + f * ns;
            double* out = tau + n * nq;
            std::fill(out, out + nq, 0.0);
            for (int i = 0; i < ns; ++i) {
                fx[i] = masses.mass[i] * ca[2 * i];
                fy[i] = masses.mass[i] * (ca[2 * i + 1] + gravity);
                torque[i] = masses.inertia[i] * al[i];
                out[0] += fx[i];
                out[1] += fy[i];
            }
            for (const auto& e : entries) {
                const std::int64_t j = t.joint_segment[e.coordinate];
                const int i = e.segment;
                out[e.coordinate] += e.value * (cross(c[2 * i] - o[2 * j], c[2 * i + 1] - o[2 * j + 1],
                                                      fx[i], fy[i]) + torque[i]);
            }
            for (int e = 0; e < loads.n_loads; ++e) {
                const std::int64_t seg = loads.segment[e];
                const double Fx = loads.force[(n * loads.n_loads + e) * 2];
                const double Fy = loads.force[(n * loads.n_loads + e) * 2 + 1];
                const double px = loads.point[(n * loads.n_loads + e) * 2];
                const double py = loads.point[(n * loads.n_loads + e) * 2 + 1];
                const double M = loads.moment[n * loads.n_loads + e];
                out[0] -= Fx;
                out[1] -= Fy;
                for (const auto& en : entries) {
                    if (en.segment != seg) continue;
                    const std::int64_t j = t.joint_segment[en.coordinate];
                    out[en.coordinate] -= en.value * (cross(px - o[2 * j], py - o[2 * j + 1], Fx, Fy) + M);
                }
            }
            if (!moving) continue;
            // Joint forces, leaves first (parents come before their children).
            for (int i = 0; i < ns; ++i) {
                jx[i] = fx[i];
                jy[i] = fy[i];
            }
            for (int e = 0; e < loads.n_loads; ++e) {
                jx[loads.segment[e]] -= loads.force[(n * loads.n_loads + e) * 2];
                jy[loads.segment[e]] -= loads.force[(n * loads.n_loads + e) * 2 + 1];
            }
            for (int i = ns - 1; i > 0; --i) {
                const std::int64_t p = t.parent[i];
                if (p < 0) continue;
                jx[p] += jx[i];
                jy[p] += jy[i];
            }
            const double* cs = kin.cos + f * ns;
            const double* sn = kin.sin + f * ns;
            for (int i = 0; i < ns; ++i) {
                const std::int64_t k = t.joint_coordinate[i];
                if (k < 0) continue;
                const std::int64_t p = t.parent[i];
                const double* slope = paths.path + (n * ns + i) * 6 + 2;
                const double ux = cs[p] * slope[0] - sn[p] * slope[1];
                const double uy = sn[p] * slope[0] + cs[p] * slope[1];
                out[k] += ux * jx[i] + uy * jy[i];
            }
        }
    }
}

}  // namespace animuscle
