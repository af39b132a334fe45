#include "planar_kinematics.hpp"

#include "vector_math.hpp"

#include <algorithm>

namespace animuscle {

namespace {

// Position, velocity and acceleration (each xy) of the point at `local` in a segment
// turned by (c, s) = (cos, sin) of its angle, with angular velocity w and acceleration
// al, whose frame origin is at o with velocity v and acceleration a:
// r = R local, p = o + r, p' = v + w z × r, p'' = a + al z × r - w² r.
inline void fixed_point(double c, double s, double w, double al, const double* local,
                        const double* o, const double* v, const double* a, double* po,
                        double* pv, double* pa) {
    const double rx = c * local[0] - s * local[1];
    const double ry = s * local[0] + c * local[1];
    const double w2 = w * w;
    po[0] = o[0] + rx;
    po[1] = o[1] + ry;
    pv[0] = v[0] - w * ry;
    pv[1] = v[1] + w * rx;
    pa[0] = a[0] - al * ry - w2 * rx;
    pa[1] = a[1] + al * rx - w2 * ry;
}

// The same for a moving joint of a segment turned by (c, s), at `path` = (p, p', p'') in that
// segment's frame, driven by a coordinate with rate qd and acceleration qdd (see the header):
// r = R p, u = R p' qd, po = o + r, pv = v + w z × r + u,
// pa = a + al z × r - w² r + 2 w z × u + R (p'' qd² + p' qdd).
inline void moving_point(double c, double s, double w, double al, const double* path, double qd,
                         double qdd, const double* o, const double* v, const double* a,
                         double* po, double* pv, double* pa) {
    fixed_point(c, s, w, al, path, o, v, a, po, pv, pa);
    const double ux = qd * (c * path[2] - s * path[3]);
    const double uy = qd * (s * path[2] + c * path[3]);
    const double bx = path[4] * qd * qd + path[2] * qdd;
    const double by = path[5] * qd * qd + path[3] * qdd;
    pv[0] += ux;
    pv[1] += uy;
    pa[0] += -2.0 * w * uy + c * bx - s * by;
    pa[1] += 2.0 * w * ux + s * bx + c * by;
}

}  // namespace

PlanarForwardPass::PlanarForwardPass(const PlanarTree& tree) : tree_(tree) {
    // The angle map is sparse (a segment turns with the few coordinates above it), so
    // the loops below walk its non-zero entries only.
    const int ns = tree.n_segments, nq = tree.n_coordinates;
    for (int i = 0; i < ns; ++i)
        for (int k = 2; k < nq; ++k)
            if (tree.angle_map[i * nq + k] != 0.0)
                entries_.push_back({i, k, tree.angle_map[i * nq + k]});
}

void PlanarForwardPass::run(std::int64_t m, const double* q, const double* qd,
                            const double* qdd, const JointPaths& paths,
                            const KinematicsArrays& out) const {
    const PlanarTree& t = tree_;
    const int ns = t.n_segments, nq = t.n_coordinates;
    // First the angles of all m frames, so that their trigonometry runs vectorised.
    std::fill(out.angle, out.angle + m * ns, 0.0);
    for (std::int64_t f = 0; f < m; ++f)
        for (const Entry& e : entries_)
            out.angle[f * ns + e.segment] += e.value * q[f * nq + e.coordinate];
    cos_sin(m * ns, out.angle, out.cos, out.sin);
    for (std::int64_t f = 0; f < m; ++f) {
        const double* qf = q + f * nq;
        const double* qdf = qd + f * nq;
        const double* qddf = qdd + f * nq;
        const double* c = out.cos + f * ns;
        const double* s = out.sin + f * ns;
        double* omega = out.omega + f * ns;
        double* alpha = out.alpha + f * ns;
        double* o = out.origin + f * ns * 2;
        double* v = out.origin_vel + f * ns * 2;
        double* a = out.origin_acc + f * ns * 2;
        double* co = out.com + f * ns * 2;
        double* cv = out.com_vel + f * ns * 2;
        double* ca = out.com_acc + f * ns * 2;
        std::fill(omega, omega + ns, 0.0);
        std::fill(alpha, alpha + ns, 0.0);
        for (const Entry& e : entries_) {
            omega[e.segment] += e.value * qdf[e.coordinate];
            alpha[e.segment] += e.value * qddf[e.coordinate];
        }
        // Frame origins, parents first: each is a point fixed in its parent.
        for (int i = 0; i < ns; ++i) {
            const std::int64_t p = t.parent[i];
            if (p < 0) {
                o[2 * i] = qf[0];
                o[2 * i + 1] = qf[1];
                v[2 * i] = qdf[0];
                v[2 * i + 1] = qdf[1];
                a[2 * i] = qddf[0];
                a[2 * i + 1] = qddf[1];
                continue;
            }
            const std::int64_t k = t.joint_coordinate ? t.joint_coordinate[i] : -1;
            if (k < 0)
                fixed_point(c[p], s[p], omega[p], alpha[p], t.joint + 2 * i, o + 2 * p, v + 2 * p,
                            a + 2 * p, o + 2 * i, v + 2 * i, a + 2 * i);
            else
                moving_point(c[p], s[p], omega[p], alpha[p], paths.path + (f * ns + i) * 6, qdf[k],
                             qddf[k], o + 2 * p, v + 2 * p, a + 2 * p, o + 2 * i, v + 2 * i,
                             a + 2 * i);
        }
        // Centres of mass: points fixed in their own segments.
        for (int i = 0; i < ns; ++i)
            fixed_point(c[i], s[i], omega[i], alpha[i], t.com + 2 * i, o + 2 * i, v + 2 * i,
                        a + 2 * i, co + 2 * i, cv + 2 * i, ca + 2 * i);
    }
}

void planar_kinematics(const PlanarTree& tree, std::int64_t n_frames, const double* q,
                       const double* qd, const double* qdd, const JointPaths& paths,
                       const SegmentKinematics& out) {
    const PlanarForwardPass pass(tree);
    const int ns = tree.n_segments, nq = tree.n_coordinates;
    constexpr std::int64_t block = PlanarForwardPass::block;
    // Everything but cos and sin goes straight into the outputs; those two live for one
    // block and become the rotation matrices.
    std::vector<double> cos_block(static_cast<std::size_t>(block * ns)), sin_block(cos_block.size());
    for (std::int64_t n0 = 0; n0 < n_frames; n0 += block) {
        const std::int64_t m = std::min(block, n_frames - n0);
        const std::int64_t one = n0 * ns, two = 2 * one;
        const KinematicsArrays view{out.angle + one,      cos_block.data(),     sin_block.data(),
                                    out.omega + one,      out.alpha + one,      out.origin + two,
                                    out.origin_vel + two, out.origin_acc + two, out.com + two,
                                    out.com_vel + two,    out.com_acc + two};
        const JointPaths block_paths{paths.path ? paths.path + n0 * ns * 6 : nullptr};
        pass.run(m, q + n0 * nq, qd + n0 * nq, qdd + n0 * nq, block_paths, view);
        double* rot = out.rotation + 4 * one;
        for (std::int64_t k = 0; k < m * ns; ++k) {
            rot[4 * k] = cos_block[k];
            rot[4 * k + 1] = -sin_block[k];
            rot[4 * k + 2] = sin_block[k];
            rot[4 * k + 3] = cos_block[k];
        }
    }
}

}  // namespace animuscle
