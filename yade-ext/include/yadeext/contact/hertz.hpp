// Hertz normal contact (elastic part).
//   F_n = (4/3) E* sqrt(R*) delta^(3/2)          force, N
//   S_n = dF_n/d(delta) = 2 E* sqrt(R* delta)    tangent (loading) stiffness, N/m
//   U_n = (8/15) E* sqrt(R*) delta^(5/2)         stored elastic energy, J
// E* = 1/((1-nu1^2)/E1 + (1-nu2^2)/E2), R* = R1 R2/(R1+R2) (R2 -> inf for a wall).
#pragma once
#include "vec3.hpp"

namespace yadeext::contact {

struct HertzParams {
    double effective_modulus = 0.0;  // E*, Pa
};

struct HertzResult {
    double force = 0.0;      // elastic normal force, N (>= 0)
    double stiffness = 0.0;  // tangent stiffness S_n, N/m
    double energy = 0.0;     // stored elastic energy, J
};

YE_HD inline HertzResult hertz_normal(const HertzParams& p, double effective_radius, double overlap) {
    HertzResult r;
    if (overlap <= 0.0) return r;
    const double root = std::sqrt(effective_radius * overlap);  // contact radius a = sqrt(R* delta)
    r.stiffness = 2.0 * p.effective_modulus * root;
    r.force = (2.0 / 3.0) * r.stiffness * overlap;              // = 4/3 E* sqrt(R*) delta^1.5
    r.energy = 0.4 * r.force * overlap;                         // = 8/15 E* sqrt(R*) delta^2.5
    return r;
}

}  // namespace yadeext::contact
