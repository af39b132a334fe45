// Batched forward kinematics of a planar tree of rigid bodies on a floating base.
//
// Coordinates: q[0], q[1] translate the root body's origin along x and y; every
// other coordinate k is an angle, and segment i's absolute angle is
// phi_i = sum_k angle_map[i, k] q_k. Segment i's frame origin sits at joint[i] in
// its parent's frame; its centre of mass at com[i] in its own frame. A point r fixed
// in a segment (r in the world frame, from the segment's origin) moves with
// v = omega z × r and a = alpha z × r - omega² r on top of its origin.
//
// A moving joint (joint_coordinate[i] = k >= 0) sits instead at p(q_k) in its parent's
// frame, given per frame with p' = dp/dq_k and p'' = d²p/dq_k² (JointPaths). With R the
// parent's rotation, r = R p and u = R p' q̇_k (the joint's velocity relative to the
// parent), on top of the rigid terms above:
//   v += u,   a += 2 omega z × u + R (p'' q̇_k² + p' q̈_k).
// The caller validates every array; these kernels trust them.
#pragma once

#include <cstdint>
#include <vector>

namespace animuscle {

// What the tree is: topology, the map from coordinates to angles, and the geometry the
// kinematics needs (masses and inertias are the dynamics' business, not the tree's).
struct PlanarTree {
    int n_segments;
    int n_coordinates;
    const std::int64_t* parent;         // (n_segments,), -1 for the root; parents come first
    const std::int64_t* joint_segment;  // (n_coordinates,), segment whose origin is coordinate k's joint
    const double* angle_map;            // (n_segments, n_coordinates)
    const double* com;                  // (n_segments, 2) m, centre of mass in the segment frame
    const double* joint;                // (n_segments, 2) m, origin in the parent's frame
    // (n_segments,) the coordinate that moves segment i's joint in its parent's frame, -1 for
    // a fixed joint (then joint[i]); null when every joint is fixed.
    const std::int64_t* joint_coordinate = nullptr;
};

// Per frame, the moving joints' points in their parents' frames: (n_frames, n_segments, 3, 2),
// C order, [f, i, 0] = p (m), [f, i, 1] = dp/dq_k (m per unit of q_k), [f, i, 2] = d²p/dq_k²;
// read only where joint_coordinate[i] >= 0. Null when every joint is fixed.
struct JointPaths {
    const double* path = nullptr;
};

// Kinematics of consecutive frames, C order: angle, cos, sin, omega, alpha are
// (n_frames, n_segments); the rest (n_frames, n_segments, 2), x and y interleaved.
struct KinematicsArrays {
    double *angle, *cos, *sin, *omega, *alpha;
    double *origin, *origin_vel, *origin_acc;
    double *com, *com_vel, *com_acc;
};

// The forward recursion shared by planar_kinematics and planar_inverse_dynamics, so
// that both read the same positions, velocities and accelerations.
class PlanarForwardPass {
public:
    // Frames per call of run(): its arrays (~25 doubles a segment a frame) stay in cache.
    static constexpr std::int64_t block = 256;

    // One non-zero entry of the angle map: d phi_segment / d q_coordinate = value.
    struct Entry {
        int segment, coordinate;
        double value;
    };

    // Keeps a reference to tree, which must outlive the pass.
    explicit PlanarForwardPass(const PlanarTree& tree);

    // Kinematics of m frames q, qd, qdd (m, n_coordinates), C order, into out; paths points
    // at the same m frames (null path when every joint is fixed).
    void run(std::int64_t m, const double* q, const double* qd, const double* qdd,
             const JointPaths& paths, const KinematicsArrays& out) const;

    // The angle map's non-zero entries over the angle coordinates (k >= 2), by segment.
    const std::vector<Entry>& entries() const { return entries_; }

private:
    const PlanarTree& tree_;
    std::vector<Entry> entries_;
};

// Outputs of planar_kinematics, C order: angle, omega, alpha (n_frames, n_segments)
// rad, rad/s, rad/s²; origin*, com* (n_frames, n_segments, 2) m, m/s, m/s²;
// rotation (n_frames, n_segments, 2, 2), segment-to-world.
struct SegmentKinematics {
    double *angle, *omega, *alpha;
    double *origin, *origin_vel, *origin_acc;
    double *com, *com_vel, *com_acc;
    double* rotation;
};

// Forward kinematics of every segment for q, qd, qdd (n_frames, n_coordinates), C order, with
// the moving joints' paths of those frames.
void planar_kinematics(const PlanarTree& tree, std::int64_t n_frames, const double* q,
                       const double* qd, const double* qdd, const JointPaths& paths,
                       const SegmentKinematics& out);

}  // namespace animuscle
