// Mindlin (no-slip) tangential spring, incremental form with history.
//   S_t = 8 G* sqrt(R* delta),   G* = 1/((2-nu1)/G1 + (2-nu2)/G2)
//   F_t,elastic(t+dt) = rotate(F_t,elastic(t)) - S_t * v_t * dt
// The stored elastic force is kept in the current tangent plane: each step its normal component is
// removed and its magnitude restored (as LAMMPS GRANULAR does), so a rotating contact keeps its load.
//
// Tangential model "mindlin_rescale" (opt-in; "mindlin" is the default): on unloading, when the contact
// radius a = sqrt(R* delta) falls, the stored force is first scaled by a(t)/a(t-dt), so a shrinking contact
// does not keep a spring force its smaller area could not have built (Walton 1993; LAMMPS pair granular,
// tangential mindlin_rescale/force: the force-history form, which is the form stored here). S_t = 8 G* a is
// proportional to a, so the ratio is taken as S_t(t)/S_t(t-dt), the previous S_t being kept in the
// history (ContactHistory::tangential_stiffness_prev). Loading (a rising) leaves the stored force as is.
#pragma once
#include "vec3.hpp"

namespace yadeext::contact {

// Registered in registry.hpp (kTangentialModels); a pair's choice is PairSpec::tangential_model.
enum class TangentialModel : int { Mindlin = 0, MindlinRescale = 1 };

struct MindlinParams {
    double effective_shear_modulus = 0.0;  // G*, Pa
    TangentialModel model = TangentialModel::Mindlin;
};

// The stored force as the step starts: scaled by S_t/S_t,prev (= a/a_prev) when the contact unloads
// (S_t < S_t,prev); the previous stiffness then becomes S_t. A fresh contact has S_t,prev = 0: no scaling.
YE_HD inline Vec3 mindlin_rescale(const Vec3& stored_force, double tangential_stiffness,
                                  double& tangential_stiffness_prev) {
    Vec3 f = stored_force;
    if (tangential_stiffness < tangential_stiffness_prev) f = (tangential_stiffness / tangential_stiffness_prev) * f;
    tangential_stiffness_prev = tangential_stiffness;
    return f;
}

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
