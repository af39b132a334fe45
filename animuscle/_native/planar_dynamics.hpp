// Batched inverse dynamics of a planar tree of rigid bodies on a floating base.
//
// The tree and its coordinates are those of planar_kinematics.hpp. Generalised forces
// follow from the d'Alembert wrenches of the segments and the external loads (see
// animuscle/skeleton/dynamics.py for the equations and signs).
// The caller validates every array; this kernel trusts them.
#pragma once

#include <cstdint>

#include "planar_kinematics.hpp"

namespace animuscle {

struct MassProperties {
    const double* mass;     // (n_segments,) kg
    const double* inertia;  // (n_segments,) kg m², about the centre of mass
};

struct ExternalLoads {
    int n_loads;
    const std::int64_t* segment;  // (n_loads,)
    const double* force;          // (n_frames, n_loads, 2)
    const double* point;          // (n_frames, n_loads, 2)
    const double* moment;         // (n_frames, n_loads)
};

// tau (n_frames, n_coordinates) for q, qd, qdd (n_frames, n_coordinates), C order, with the
// moving joints' paths of those frames (planar_kinematics.hpp); gravity (m/s²) acts along -y.
// A moving joint i driven by q_k adds the work of its joint force along its path,
// (R_parent p'_i) · F_i, to tau_k, where F_i = sum over the subtree of i of the d'Alembert
// forces minus the external forces on it (the force the parent exerts on segment i).
void planar_inverse_dynamics(const PlanarTree& tree, const MassProperties& masses,
                             double gravity, const ExternalLoads& loads, std::int64_t n_frames,
                             const double* q, const double* qd, const double* qdd,
                             const JointPaths& paths, double* tau);

}  // namespace animuscle
