// Mindlin (no-slip) tangential spring, incremental form with history.
//   S_t = 8 G* sqrt(R* delta),   G* = 1/((2-nu1)/G1 + (2-nu2)/G2)
//   F_t,elastic(t+dt) = rotate(F_t,elastic(t)) - S_t * v_t * dt
// The stored elastic force is kept in the current tangent plane: each step its normal component is
// removed and its magnitude restored (as LAMMPS GRANULAR does), so a rotating contact keeps its load.
#pragma once
#include "vec3.hpp"

namespace yadeext::contact {

struct MindlinParams {
    double effective_shear_modulus = 0.0;  // G*, Pa
};

YE_HD inline double mindlin_stiffness(const MindlinParams& p, double effective_radius, double overlap) {
    if (overlap <= 0.0) return 0.0;
    return 8.0 * p.effective_shear_modulus * std::sqrt(effective_radius * overlap);
}

// Project a history vector into the plane normal to n (unit), preserving its length.
YE_HD inline Vec3 rotate_into_tangent_plane(const Vec3& history, const Vec3& n) {
    const double len2 = norm2(history);
    if (len2 == 0.0) return history;
    Vec3 t = history - dot(history, n) * n;
    const double t2 = norm2(t);
    if (t2 == 0.0) return Vec3{};  // history parallel to the new normal: nothing tangential survives
    return std::sqrt(len2 / t2) * t;
}

}  // namespace yadeext::contact
